#!/usr/bin/env bash
# One-time set-up, idempotent: a virtual environment in .venv with bpy 5.0.1 (Python 3.11),
# embreex, pytest, scipy and matplotlib. Re-running it is cheap once installed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import bpy, embreex, pytest, scipy, matplotlib" >/dev/null 2>&1; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -r requirements-dev.txt
fi
