#!/usr/bin/env bash
# Install the project with its test extras and run the whole suite (the README's test command).
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip install -q torch==2.13.0 -e ".[test]"
export OMP_NUM_THREADS=1 MUJOCO_GL=egl PYTHONHASHSEED=0
ruff check .
python -m pytest -q -n 2 "$@"
