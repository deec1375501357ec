#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite, slow cases included, on bpy 5.0.1
# (Blender 5.0) and, where .venv-5.2 exists, on bpy 5.2.3 (Blender 5.2 LTS).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
status=0
echo "== bpy 5.0.1 (Blender 5.0, Python 3.11)"
.venv/bin/python -m pytest -q tests "$@" || status=$?
if [ -x .venv-5.2/bin/python ]; then
  echo "== bpy 5.2.3 (Blender 5.2 LTS, Python 3.13)"
  .venv-5.2/bin/python -m pytest -q tests "$@" || status=$?
fi
exit $status
