#!/usr/bin/env bash
# Set up the venv and run the main job with its defaults: evaluate the shipped agents on the held-out curves
# (extra arguments go to evaluate.py, e.g. --episodes 64 or --curves examples/curves.json).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python evaluate.py "$@"
