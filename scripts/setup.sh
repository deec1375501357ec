#!/usr/bin/env bash
# One-time set-up, idempotent: a virtual environment in .venv with bpy 5.0.1 (Python 3.11),
# embreex, pytest, scipy and matplotlib, and one in .venv-5.2 with bpy 5.2.3 (Blender 5.2
# LTS, Python 3.13). Re-running it is cheap once installed.
set -euo pipefail
cd "$(dirname "$0")/.."

# make_venv DIR PYTHON REQUIREMENTS: the venv, its packages, and the development install:
# the repository root *is* the extension package, so the venv sees it under the
# extension id (tests, benches and scripts write `from symplectic_raytracing import core`,
# exactly the relative imports Blender uses for bl_ext.<repo>.symplectic_raytracing).
# `import core` from the root still works.
make_venv() {
  local dir=$1 py=$2 requirements=$3
  if [ ! -x "$dir/bin/python" ]; then
    "$py" -m venv "$dir"
  fi
  if ! "$dir/bin/python" -c "import bpy, embreex, pytest, scipy, matplotlib, hypothesis" \
      >/dev/null 2>&1; then
    "$dir/bin/python" -m pip install --quiet --upgrade pip
    "$dir/bin/python" -m pip install --quiet -r "$requirements"
  fi
  local site
  site=$("$dir/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
  if [ "$(readlink "$site/symplectic_raytracing" 2>/dev/null)" != "$PWD" ]; then
    ln -sfn "$PWD" "$site/symplectic_raytracing"
  fi
}

# a Python 3.13 that runs (a pyenv shim may exist for a version that is not selected)
python313() {
  local candidate
  for candidate in "${PYTHON52:-}" python3.13 \
      "$(pyenv root 2>/dev/null || echo /nonexistent)"/versions/3.13*/bin/python3.13 \
      /usr/local/bin/python3.13 /usr/bin/python3.13; do
    [ -n "$candidate" ] || continue
    if "$candidate" -c "import sys; assert sys.version_info[:2] == (3, 13)" >/dev/null 2>&1
    then
      echo "$candidate"
      return
    fi
  done
}

make_venv .venv "${PYTHON:-python3.11}" requirements-dev.txt
PY52=$(python313)
if [ -n "$PY52" ]; then
  make_venv .venv-5.2 "$PY52" requirements-dev-5.2.txt
elif [ "${CI:-}" = "true" ]; then
  echo "setup.sh: python3.13 is needed for the Blender 5.2 test environment (.venv-5.2)" >&2
  exit 1
else
  echo "setup.sh: no python3.13 here: only Blender 5.0 (bpy 5.0.1) is tested" >&2
fi
