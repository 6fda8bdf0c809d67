#!/usr/bin/env bash
# Create .venv (if missing) and install wheelrail with its test extras (which include the agents extra).
# Idempotent. constraints.txt holds torch to the CPU build; the package itself pins nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install --quiet -c constraints.txt -e ".[test]"
