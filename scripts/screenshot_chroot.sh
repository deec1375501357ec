#!/bin/sh
# README screenshots from a real Blender >= 4.2 window where the system's Blender is older
# (Debian bookworm ships 3.4.1): Blender runs headless under Xvfb in a Debian trixie chroot
# (Blender 4.3.2, Python 3.13, numpy from python3-numpy), the cropping runs here.
#
#   sudo scripts/screenshot_chroot.sh setup   # once: debootstrap + apt-get in $CHROOT
#   sudo scripts/screenshot_chroot.sh shots   # build the zip, take the shots, crop them
#   sudo scripts/screenshot_chroot.sh f12check  # F12 in the window bakes a Sky world
#   sudo scripts/screenshot_chroot.sh umount  # after an interrupted run
#
# Needs root (debootstrap, chroot, bind mounts), network to deb.debian.org, and the
# project's .venv (bpy for scripts/build_extension.py's packer, Pillow + numpy for the
# cropping). Environment: CHROOT (default /tmp/trixie), MIRROR, PY (default .venv/bin/python),
# OUT (default docs/images), SHOT_ARGS (more arguments for screenshot_panel.py inside,
# e.g. "--no-render" or "--render-size 320x180"), CROP_ARGS (e.g. "--keep-full": the
# uncropped screen too).
set -eu

CHROOT=${CHROOT:-/tmp/trixie}
MIRROR=${MIRROR:-http://deb.debian.org/debian}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PY=${PY:-$ROOT/.venv/bin/python}
OUT=${OUT:-$ROOT/docs/images}
SHOT_ARGS=${SHOT_ARGS:-}
CROP_ARGS=${CROP_ARGS:-}

mount_all() {
    for d in proc sys dev; do
        mountpoint -q "$CHROOT/$d" || mount --bind "/$d" "$CHROOT/$d"
    done
}

umount_all() {
    for d in dev sys proc; do
        if mountpoint -q "$CHROOT/$d"; then umount "$CHROOT/$d"; fi
    done
}

# prepare SCRIPT: a work folder in the chroot ($work; $inside as the chroot sees it) with
# the extension's zip ($zip) and scripts/SCRIPT, the chroot's mounts up until exit
prepare() {
    [ -x "$CHROOT/usr/bin/blender" ] || { echo "run '$0 setup' first" >&2; exit 1; }
    work=$(mktemp -d "$CHROOT/tmp/symplectic-run.XXXXXX")
    inside=${work#"$CHROOT"}
    "$PY" "$ROOT/scripts/build_extension.py" --output-dir "$work/zip" >/dev/null
    zip=$(ls "$work"/zip/symplectic_raytracing-*-linux_x64.zip)
    cp "$ROOT/scripts/$1" "$work/"
    trap 'umount_all; rm -rf "$work"' EXIT
    mount_all
}

case "${1:-}" in
setup)
    command -v debootstrap >/dev/null || apt-get install -y debootstrap
    [ -x "$CHROOT/bin/sh" ] || debootstrap --variant=minbase trixie "$CHROOT" "$MIRROR"
    cp /etc/resolv.conf "$CHROOT/etc/resolv.conf"
    trap umount_all EXIT
    mount_all
    chroot "$CHROOT" apt-get update
    DEBIAN_FRONTEND=noninteractive chroot "$CHROOT" apt-get install -y --no-install-recommends \
        blender xvfb xauth python3-numpy
    chroot "$CHROOT" blender --version | head -1
    ;;
shots)
    prepare screenshot_panel.py
    # shellcheck disable=SC2086
    chroot "$CHROOT" python3 "$inside/screenshot_panel.py" --blender blender \
        --zip "${zip#"$CHROOT"}" \
        --raw-dir "$inside/raw" $SHOT_ARGS
    "$PY" "$ROOT/scripts/screenshot_panel.py" --crop-from "$work/raw" --out-dir "$OUT" $CROP_ARGS
    ;;
f12check)
    # F12 in a real Blender window with a Sky Texture world: the threaded render bakes
    # the world in a separate Blender (scripts/f12_window_check.py prints F12CHECK lines)
    prepare f12_window_check.py
    chroot "$CHROOT" sh -c "
        set -e; T=$inside/t; mkdir -p \$T/tmp \$T/cache \$T/cfg \$T/res \$T/home
        export TMPDIR=\$T/tmp XDG_CACHE_HOME=\$T/cache XDG_CONFIG_HOME=\$T/cfg \
               BLENDER_USER_RESOURCES=\$T/res HOME=\$T/home
        blender --factory-startup -noaudio --command extension install-file \
            -r user_default -e ${zip#"$CHROOT"}
        blender --factory-startup -noaudio --background --python-expr \
            \"import bpy; bpy.ops.wm.save_as_mainfile(filepath='\$T/start.blend')\" >/dev/null
        xvfb-run -a -s '-screen 0 1280x720x24' blender --factory-startup -noaudio \
            --enable-event-simulate \$T/start.blend --python $inside/f12_window_check.py \
            | grep -E 'F12CHECK|Error|Traceback'"
    ;;
umount)
    umount_all
    ;;
*)
    echo "usage: $0 setup|shots|f12check|umount" >&2
    exit 2
    ;;
esac
