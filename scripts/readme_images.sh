#!/usr/bin/env bash
# Regenerate the pictures in the README (docs/images/): the three demos, the road with
# straight rays, and the per-pixel diagnostics of the black-hole room side by side.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out=docs/images
mkdir -p "$out"
.venv/bin/python scripts/render.py --all-demos --output-dir "$out" --resolution 480 270
.venv/bin/python scripts/render.py --preset heat_shimmer --straight --resolution 480 270 \
    --output "$out/heat_shimmer_straight.png"
tmp=$(mktemp -d)
.venv/bin/python scripts/render.py --preset schwarzschild --diagnostics --resolution 320 180 \
    --output "$tmp/bh.png"
.venv/bin/python - "$tmp" "$out/diagnostics_schwarzschild.png" <<'PY'
import sys
from PIL import Image
src, dst = sys.argv[1], sys.argv[2]
ims = [Image.open(f"{src}/bh_{k}.png").convert("RGB") for k in ("steps", "hamiltonian_error", "status")]
gap = 8
sheet = Image.new("RGB", (sum(i.width for i in ims) + gap * (len(ims) - 1), max(i.height for i in ims)),
                  (255, 255, 255))
x = 0
for im in ims:
    sheet.paste(im, (x, 0))
    x += im.width + gap
sheet.save(dst)
print("wrote", dst)
PY
rm -rf "$tmp"
