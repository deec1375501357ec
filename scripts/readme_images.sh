#!/usr/bin/env bash
# Regenerate the pictures in the README (docs/images/): the four demos, the road with
# straight rays, and the per-pixel diagnostics of the black-hole room side by side.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out=docs/images
mkdir -p "$out"
# the gallery: each demo at 1280x720 with enough samples to be clean; the summary line
# of each render (its time on this machine, both cores) goes to docs/images/gallery.txt
: > "$out/gallery.txt"
for spec in "schwarzschild 8" "heat_shimmer 4" "paper_mirage 4" "kerr_disk 1"; do
    set -- $spec
    .venv/bin/python scripts/render.py --preset "$1" --resolution 1280 720 --samples "$2" \
        --output "$out/$1.png" | tail -n 1 | sed "s#$PWD/##" | tee -a "$out/gallery.txt"
    # 8 bits per channel for the README (the 16-bit PNG is three times the size)
    .venv/bin/python -c "import sys; from PIL import Image; \
Image.open(sys.argv[1]).convert('RGB').save(sys.argv[1], optimize=True)" "$out/$1.png"
done
# the room lit as Cycles would light it (Indirect Light, 2 bounces, and the specular
# layer's traced reflections; the preset has both off for its 1-sample speed target)
.venv/bin/python scripts/render.py --preset schwarzschild --resolution 640 360 --samples 16 \
    --indirect-light on --diffuse-bounces 2 --specular-reflections on \
    --output "$out/schwarzschild_cycles_light.png" | tail -n 1 | sed "s#$PWD/##" \
    | tee -a "$out/gallery.txt"
.venv/bin/python -c "import sys; from PIL import Image; \
Image.open(sys.argv[1]).convert('RGB').save(sys.argv[1], optimize=True)" \
    "$out/schwarzschild_cycles_light.png"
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
