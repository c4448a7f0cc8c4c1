#!/usr/bin/env bash
# Install the project with its test and cluster extras and run the whole suite (the README's test command).
#
# --oldest: the same in a virtual environment of its own (.venv-oldest), on the oldest versions pyproject.toml
# allows (scripts/oldest-versions.txt), so that both ends of the dependency bounds are tested.
set -euo pipefail
cd "$(dirname "$0")/.."
constraints=()
if [[ "${1:-}" == "--oldest" ]]; then
  shift
  python -m venv .venv-oldest
  # shellcheck disable=SC1091
  . .venv-oldest/bin/activate
  constraints=(-c scripts/oldest-versions.txt)
fi
python -m pip install -q torch==2.13.0 ${constraints[@]+"${constraints[@]}"} -e ".[test,cluster]"
export OMP_NUM_THREADS=1 MUJOCO_GL=egl PYTHONHASHSEED=0
ruff check .
ruff format --check .
python -m pytest -q -n 2 "$@"
