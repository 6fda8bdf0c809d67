#!/usr/bin/env bash
# Set up the venv and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# numba's on-disk cache does not notice when a kernel's callee in another module changes; start clean so the
# tests always run the code in the tree (compiling costs a few seconds).
find wheelrail_env -name '*.nbi' -delete -o -name '*.nbc' -delete
.venv/bin/python -m mypy  # the type check of wheelrail_env and agents ([tool.mypy] in pyproject.toml)
.venv/bin/python -m pytest -q "$@"
