#!/usr/bin/env bash
# Render the three demo scenes into renders/<name>.png (bpy module, no Blender binary).
# The resolution keeps all three under about 5 minutes on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python scripts/render.py --all-demos --output-dir renders --resolution 480 270 "$@"
