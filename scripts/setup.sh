#!/usr/bin/env bash
# One-time set-up, idempotent: a virtual environment in .venv with bpy 5.0.1 (Python 3.11),
# embreex, pytest, scipy and matplotlib. Re-running it is cheap once installed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import bpy, embreex, pytest, scipy, matplotlib, hypothesis" >/dev/null 2>&1; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -r requirements-dev.txt
fi
# The development install: the repository root *is* the extension package, so the venv
# sees it under the extension id (tests, benches and scripts write
# `from symplectic_raytracing import core`, exactly the relative imports Blender uses
# for bl_ext.<repo>.symplectic_raytracing). `import core` from the root still works.
SITE=$(.venv/bin/python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
if [ "$(readlink "$SITE/symplectic_raytracing" 2>/dev/null)" != "$PWD" ]; then
  ln -sfn "$PWD" "$SITE/symplectic_raytracing"
fi
