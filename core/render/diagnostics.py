"""Per-pixel diagnostics of a trace: the paper's "error map" (its section 5, Fig. 9).

From a :class:`core.TraceResult` of a ``width x height`` image traced with ``samples``
rays per pixel (ray ``k * samples + s`` belongs to pixel ``k = j * width + i``, ``j``
counted from the bottom, as the render operator traces them), three images:

* ``"steps"``: integration steps per pixel, mean over its samples, log colour scale
  (viridis); rays that never entered the field's region took 0 steps and show the
  bottom colour, with 1 step;
* ``"hamiltonian_error"``: max |H - H0| along the ray, max over the samples, log10
  colour scale clipped to a range of decades (inferno; zero error shows the bottom
  colour);
* ``"status"``: why each ray stopped, categorical (:data:`STATUS_COLORS`): a pixel
  shows FAILED if any of its samples failed, else MAX_STEPS if any ran out of steps,
  else its most common status (ties to the smaller status value).

Each is an ``(height + strip, width, 4)`` float32 linear RGBA image, row 0 = bottom
(Blender's convention): the legend (a colour bar with decade ticks, or the status
swatches with ray counts) is drawn into a strip of :func:`strip_height` rows at the
bottom, with a tiny built-in 3x5 bitmap font (numpy only). Colours are given in
linear RGB: they show as intended through Blender's "Standard" view transform.
Pixels whose rays were never traced (status RUNNING, e.g. a cancelled render) are
transparent black in all three images.

Only ``steps``, ``status`` and ``hamiltonian_error`` (length ``width * height *
samples`` each) are read from ``result``, so a caller that accumulates those per ray
over slices can pass any object that has them.
"""
from __future__ import annotations

import math

import numpy as np

from ..paths.result import Status

__all__ = ["diagnostic_images", "STATUS_COLORS", "STATUS_LABELS", "strip_height",
           "font_scale", "pixel_statistics", "colormap", "render_text"]


def _srgb_to_linear(c):
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _linear_rgba(srgb):
    r, g, b = _srgb_to_linear(srgb)
    return (float(r), float(g), float(b), 1.0)


#: Linear RGBA of each termination reason (sRGB colours converted to linear).
STATUS_COLORS = {
    Status.RUNNING: (0.0, 0.0, 0.0, 0.0),                 # never traced: transparent
    Status.HIT: _linear_rgba((0.30, 0.69, 0.29)),          # green
    Status.ESCAPED: _linear_rgba((0.22, 0.49, 0.72)),      # blue
    Status.CAPTURED: _linear_rgba((0.12, 0.12, 0.12)),     # near black: the shadow
    Status.MAX_STEPS: _linear_rgba((1.00, 0.55, 0.00)),    # orange
    Status.FAILED: _linear_rgba((0.89, 0.10, 0.11)),       # red
}
STATUS_LABELS = {Status.RUNNING: "NOT TRACED", Status.HIT: "HIT", Status.ESCAPED: "ESCAPED",
                 Status.CAPTURED: "CAPTURED", Status.MAX_STEPS: "MAX_STEPS",
                 Status.FAILED: "FAILED"}

# matplotlib's viridis and inferno (CC0), 17 samples in sRGB; monotone in lightness
_VIRIDIS = np.array([
    (0.2670, 0.0049, 0.3294), (0.2823, 0.0950, 0.4173), (0.2788, 0.1755, 0.4834),
    (0.2590, 0.2515, 0.5247), (0.2297, 0.3224, 0.5457), (0.1994, 0.3876, 0.5546),
    (0.1727, 0.4488, 0.5579), (0.1490, 0.5081, 0.5573), (0.1276, 0.5669, 0.5506),
    (0.1206, 0.6258, 0.5335), (0.1579, 0.6838, 0.5017), (0.2461, 0.7389, 0.4520),
    (0.3692, 0.7889, 0.3829), (0.5160, 0.8312, 0.2943), (0.6785, 0.8637, 0.1895),
    (0.8456, 0.8873, 0.0997), (0.9932, 0.9062, 0.1439)])
_INFERNO = np.array([
    (0.0015, 0.0005, 0.0139), (0.0423, 0.0281, 0.1411), (0.1293, 0.0473, 0.2908),
    (0.2383, 0.0366, 0.3964), (0.3415, 0.0623, 0.4294), (0.4412, 0.0993, 0.4316),
    (0.5409, 0.1347, 0.4151), (0.6401, 0.1714, 0.3811), (0.7357, 0.2159, 0.3302),
    (0.8224, 0.2752, 0.2661), (0.8943, 0.3534, 0.1936), (0.9470, 0.4492, 0.1153),
    (0.9784, 0.5579, 0.0349), (0.9879, 0.6753, 0.0653), (0.9746, 0.7977, 0.2063),
    (0.9476, 0.9174, 0.4107), (0.9884, 0.9984, 0.6449)])
_MAPS = {"viridis": _VIRIDIS, "inferno": _INFERNO}

_BACKGROUND = (0.004, 0.004, 0.004, 1.0)   # the legend strip
_INK = (1.0, 1.0, 1.0, 1.0)                # its text and ticks
_INVALID = (1.0, 0.0, 1.0, 1.0)            # a non-finite value (should never happen)


def colormap(t, name="viridis"):
    """Linear RGBA (N, 4) float32 for positions ``t`` in [0, 1] (clipped), interpolated
    in sRGB between the map's samples, then converted to linear."""
    table = _MAPS[name]
    t = np.clip(np.asarray(t, float), 0.0, 1.0)
    x = t * (len(table) - 1)
    i = np.minimum(x.astype(int), len(table) - 2)
    f = (x - i)[..., None]
    srgb = table[i] * (1.0 - f) + table[i + 1] * f
    out = np.ones(t.shape + (4,), np.float32)
    out[..., :3] = _srgb_to_linear(srgb)
    return out


# --- a 3x5 bitmap font ---------------------------------------------------------------
_GLYPHS = {
    "0": ("###", "#.#", "#.#", "#.#", "###"), "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("###", "..#", "###", "#..", "###"), "3": ("###", "..#", ".##", "..#", "###"),
    "4": ("#.#", "#.#", "###", "..#", "..#"), "5": ("###", "#..", "###", "..#", "###"),
    "6": ("###", "#..", "###", "#.#", "###"), "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"), "9": ("###", "#.#", "###", "..#", "###"),
    "A": (".#.", "#.#", "###", "#.#", "#.#"), "B": ("##.", "#.#", "##.", "#.#", "##."),
    "C": (".##", "#..", "#..", "#..", ".##"), "D": ("##.", "#.#", "#.#", "#.#", "##."),
    "E": ("###", "#..", "##.", "#..", "###"), "F": ("###", "#..", "##.", "#..", "#.."),
    "G": (".##", "#..", "#.#", "#.#", ".##"), "H": ("#.#", "#.#", "###", "#.#", "#.#"),
    "I": ("###", ".#.", ".#.", ".#.", "###"), "J": ("..#", "..#", "..#", "#.#", ".#."),
    "K": ("#.#", "#.#", "##.", "#.#", "#.#"), "L": ("#..", "#..", "#..", "#..", "###"),
    "M": ("#.#", "###", "###", "#.#", "#.#"), "N": ("##.", "#.#", "#.#", "#.#", "#.#"),
    "O": (".#.", "#.#", "#.#", "#.#", ".#."), "P": ("##.", "#.#", "##.", "#..", "#.."),
    "Q": (".#.", "#.#", "#.#", "##.", ".##"), "R": ("##.", "#.#", "##.", "#.#", "#.#"),
    "S": (".##", "#..", ".#.", "..#", "##."), "T": ("###", ".#.", ".#.", ".#.", ".#."),
    "U": ("#.#", "#.#", "#.#", "#.#", "###"), "V": ("#.#", "#.#", "#.#", "#.#", ".#."),
    "W": ("#.#", "#.#", "###", "###", "#.#"), "X": ("#.#", "#.#", ".#.", "#.#", "#.#"),
    "Y": ("#.#", "#.#", ".#.", ".#.", ".#."), "Z": ("###", "..#", ".#.", "#..", "###"),
    "e": (".#.", "#.#", "###", "#..", ".##"),
    "-": ("...", "...", "###", "...", "..."), ".": ("...", "...", "...", "...", ".#."),
    "+": ("...", ".#.", "###", ".#.", "..."), "_": ("...", "...", "...", "...", "###"),
    "|": (".#.", ".#.", ".#.", ".#.", ".#."), "(": ("..#", ".#.", ".#.", ".#.", "..#"),
    ")": ("#..", ".#.", ".#.", ".#.", "#.."), "/": ("..#", "..#", ".#.", "#..", "#.."),
    ":": ("...", ".#.", "...", ".#.", "..."), "=": ("...", "###", "...", "###", "..."),
    "%": ("#.#", "..#", ".#.", "#..", "#.#"), ",": ("...", "...", "...", ".#.", "#.."),
    "<": ("..#", ".#.", "#..", ".#.", "..#"), ">": ("#..", ".#.", "..#", ".#.", "#.."),
    " ": ("...", "...", "...", "...", "..."), "?": ("###", "..#", ".#.", "...", ".#."),
}
_FONT = {c: np.array([[ch == "#" for ch in row] for row in rows]) for c, rows in _GLYPHS.items()}


def render_text(text, scale=1):
    """Boolean mask (5 scale, 4 scale len - scale) of ``text`` in the 3x5 font, top row
    first. Letters are drawn upper case except 'e' (as in 1e-12)."""
    glyphs = [_FONT.get(c if c == "e" else c.upper(), _FONT["?"]) for c in str(text)]
    if not glyphs:
        return np.zeros((5 * scale, 0), bool)
    gap = np.zeros((5, 1), bool)
    parts = []
    for k, g in enumerate(glyphs):
        if k:
            parts.append(gap)
        parts.append(g)
    mask = np.concatenate(parts, axis=1)
    return np.kron(mask, np.ones((scale, scale), bool))


def text_width(text, scale=1):
    return max(0, 4 * scale * len(str(text)) - scale)


def font_scale(width):
    """Pixels per font pixel for an image ``width`` pixels wide (1 up to 639 px)."""
    return max(1, int(width) // 640 + 1)


def _draw(canvas, mask, top, left, colour):
    """Paint ``mask`` into the top-down canvas at (top, left), clipped to it."""
    h, w = canvas.shape[:2]
    mh, mw = mask.shape
    r0, c0 = max(top, 0), max(left, 0)
    r1, c1 = min(top + mh, h), min(left + mw, w)
    if r1 <= r0 or c1 <= c0:
        return
    sub = mask[r0 - top:r1 - top, c0 - left:c1 - left]
    canvas[r0:r1, c0:c1][sub] = colour


def _fit(text, room, scale):
    """``text`` cut to fit ``room`` pixels."""
    n = max(0, (room + scale) // (4 * scale))
    return str(text)[:n]


# --- legend strips (drawn top-down, flipped by the caller) ------------------------
_BAR_ROWS = 4      # font pixels: colour bar height
_STRIP_ROWS = 1 + 5 + 1 + _BAR_ROWS + 1 + 5 + 1  # pad title pad bar tick labels pad


def strip_height(width):
    """Rows the legend strip adds at the bottom of an image ``width`` pixels wide
    (for a continuous colour bar; the status legend may wrap onto more rows)."""
    return _STRIP_ROWS * font_scale(width)


def _colour_bar(width, title, cmap, lo, hi, ticks):
    """Strip with a title, a colour bar spanning [lo, hi] (in the scale's own units)
    and tick labels at ``ticks`` = [(value, label), ...]."""
    s = font_scale(width)
    strip = np.empty((_STRIP_ROWS * s, width, 4), np.float32)
    strip[:] = _BACKGROUND
    margin = 2 * s
    x0, x1 = margin, max(margin + 1, width - margin)
    _draw(strip, render_text(_fit(title, width - 2 * margin, s), s), s, margin, _INK)
    bar_top = 7 * s
    t = (np.arange(x0, x1) - x0 + 0.5) / max(1, x1 - x0)
    strip[bar_top:bar_top + _BAR_ROWS * s, x0:x1] = colormap(t, cmap)[None, :, :]
    tick_top = bar_top + _BAR_ROWS * s
    label_top = tick_top + s
    span = hi - lo if hi > lo else 1.0
    # keep the end ticks when crowded: place the first and last, then greedily inside
    order = list(range(len(ticks)))
    if len(order) > 2:
        order = [order[0], order[-1]] + order[1:-1]
    placed = []
    for k in order:
        value, label = ticks[k]
        xc = x0 + int(round((value - lo) / span * (x1 - x0 - 1)))
        w = text_width(label, s)
        left = min(max(xc - w // 2, 0), width - w)
        if left < 0:
            continue
        if any(not (left + w + 2 * s <= a or b + 2 * s <= left) for a, b in placed):
            continue
        placed.append((left, left + w))
        strip[tick_top:tick_top + s, max(xc - (s // 2), 0):xc - (s // 2) + s] = _INK
        _draw(strip, render_text(label, s), label_top, left, _INK)
    return strip


def _status_legend(width, counts):
    """Swatches with labels and ray counts, wrapped onto as many rows as needed."""
    s = font_scale(width)
    items = [(st, f"{STATUS_LABELS[st]} {counts.get(st, 0)}") for st in
             (Status.HIT, Status.ESCAPED, Status.CAPTURED, Status.MAX_STEPS, Status.FAILED)]
    if counts.get(Status.RUNNING, 0):
        items.append((Status.RUNNING, f"{STATUS_LABELS[Status.RUNNING]} {counts[Status.RUNNING]}"))
    margin = 2 * s
    line = 7 * s
    rows, row, x = [], [], margin
    for st, label in items:
        w = 5 * s + 2 * s + text_width(label, s)
        if row and x + w > width - margin:
            rows.append(row)
            row, x = [], margin
        row.append((st, label, x))
        x += w + 4 * s
    rows.append(row)
    height = max(_STRIP_ROWS * s, line * (len(rows) + 1) + s)
    strip = np.empty((height, width, 4), np.float32)
    strip[:] = _BACKGROUND
    _draw(strip, render_text(_fit("STATUS (RAYS)", width - 2 * margin, s), s), s, margin, _INK)
    for r, row in enumerate(rows):
        top = line * (r + 1)
        for st, label, left in row:
            swatch = np.ones((5 * s, 5 * s), bool)
            colour = STATUS_COLORS[st] if st != Status.RUNNING else (0.2, 0.2, 0.2, 1.0)
            _draw(strip, swatch, top, left, colour)
            room = width - (left + 7 * s)
            _draw(strip, render_text(_fit(label, room, s), s), top, left + 7 * s, _INK)
    return strip


def _decade_label(e):
    if 0 <= e <= 3:
        return str(10 ** e)
    return f"1e{e}"


# --- per-pixel statistics ----------------------------------------------------------
def pixel_statistics(result, width, height, samples=1):
    """Per-pixel arrays, each (height, width), row 0 = bottom: ``steps`` (mean over the
    samples), ``hamiltonian_error`` (max), ``status`` (as described in the module
    docstring, uint8) and ``traced`` (bool: some sample was traced)."""
    width, height, samples = int(width), int(height), int(samples)
    if width < 1 or height < 1 or samples < 1:
        raise ValueError(f"width, height and samples must be >= 1, got {width}, {height}, "
                         f"{samples}")
    n = width * height * samples
    steps = np.asarray(result.steps)
    status = np.asarray(result.status)
    err = np.asarray(result.hamiltonian_error, float)
    for name, a in (("steps", steps), ("status", status), ("hamiltonian_error", err)):
        if a.shape != (n,):
            raise ValueError(f"result.{name} must have width * height * samples = {n} "
                             f"entries, got shape {a.shape}")
    st = status.reshape(-1, samples).astype(np.int64)
    traced = np.any(st != Status.RUNNING, axis=1)
    votes = np.stack([np.count_nonzero(st == s, axis=1) for s in Status], axis=1)
    votes[:, Status.RUNNING] = np.where(traced, 0, votes[:, Status.RUNNING])
    pixel_status = np.argmax(votes, axis=1)        # most common (ties: smaller value)
    pixel_status = np.where(votes[:, Status.MAX_STEPS] > 0, Status.MAX_STEPS, pixel_status)
    pixel_status = np.where(votes[:, Status.FAILED] > 0, Status.FAILED, pixel_status)
    with np.errstate(invalid="ignore"):
        e = err.reshape(-1, samples)
        bad = ~np.isfinite(e)
        emax = np.where(bad.any(axis=1), np.nan, np.max(np.where(bad, 0.0, e), axis=1))
    shape = (height, width)
    return {"steps": steps.reshape(-1, samples).mean(axis=1).reshape(shape),
            "hamiltonian_error": emax.reshape(shape),
            "status": pixel_status.astype(np.uint8).reshape(shape),
            "traced": traced.reshape(shape)}


def _compose(data_bottom_up, strip_top_down):
    """Image rows bottom-up: the strip's rows (flipped) first, then the data."""
    return np.ascontiguousarray(np.concatenate([strip_top_down[::-1], data_bottom_up], axis=0),
                                dtype=np.float32)


#: legend titles of what each tracer's records mean (``diagnostic_images(titles=...)``)
TITLES = {
    "general": ("STEPS PER PIXEL (MEAN OF {samples} RAYS), MAX {most:.0f}",
                "LOG10 |H - H0| (MAX OF SAMPLES)"),
    "orbital_plane": ("ORBIT STEPS PER PIXEL (0 = EXACT SKY), MAX {most:.0f}",
                      "LOG10 ORBIT ENERGY DRIFT |2B2K - 1|"),
}


def diagnostic_images(result, width, height, samples=1, steps_range=None, error_range=None,
                      legend=True, titles="general"):
    """``{"steps", "hamiltonian_error", "status"} -> (H', W, 4) float32`` linear RGBA.

    ``steps_range=(lo, hi)``: steps mapped to the ends of the log colour scale (default
    1 to the next power of ten above the largest pixel mean). ``error_range=(lo, hi)``:
    the log10 decades of |H - H0| at the ends of the scale (default: the decades the
    image's errors span, at most 14, at least 1). ``legend=False`` leaves the strip
    out (then H' = height). ``titles``: a key of :data:`TITLES` (what the records mean
    for the tracer that made them).
    """
    px = pixel_statistics(result, width, height, samples)
    traced = px["traced"]
    untraced = ~traced[..., None]
    out = {}

    # steps, log scale
    st = np.maximum(px["steps"], 1.0)
    if steps_range is None:
        top = float(st[traced].max()) if traced.any() else 10.0
        lo_s, hi_s = 1.0, 10.0 ** max(1, math.ceil(math.log10(max(top, 1.0)) - 1e-12))
    else:
        lo_s, hi_s = (float(v) for v in steps_range)
        if not (0 < lo_s < hi_s and math.isfinite(hi_s)):
            raise ValueError(f"steps_range must be (lo, hi) with 0 < lo < hi, got {steps_range!r}")
    llo, lhi = math.log10(lo_s), math.log10(hi_s)
    img = colormap((np.log10(st) - llo) / (lhi - llo), "viridis")
    img = np.where(untraced, 0.0, img).astype(np.float32)
    if legend:
        e0, e1 = math.ceil(llo - 1e-9), math.floor(lhi + 1e-9)
        ticks = [(float(e), _decade_label(e)) for e in range(e0, e1 + 1)]
        most = float(px["steps"][traced].max()) if traced.any() else 0.0
        title = TITLES[titles][0].format(samples=int(samples), most=most)
        img = _compose(img, _colour_bar(width, title, "viridis", llo, lhi, ticks))
    out["steps"] = img

    # Hamiltonian error, log10 decades
    err = px["hamiltonian_error"]
    finite = np.isfinite(err) & traced
    positive = finite & (err > 0)
    if error_range is None:
        if positive.any():
            hi_e = math.ceil(math.log10(float(err[positive].max())) - 1e-12)
            lo_e = max(math.floor(math.log10(float(err[positive].min())) + 1e-12), hi_e - 14)
            lo_e = min(lo_e, hi_e - 1)
        else:
            lo_e, hi_e = -16, -15
    else:
        lo_e, hi_e = (float(v) for v in error_range)
        if not (lo_e < hi_e and math.isfinite(lo_e) and math.isfinite(hi_e)):
            raise ValueError(f"error_range must be (lo, hi) decades with lo < hi, got "
                             f"{error_range!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.where(positive, np.log10(np.where(positive, err, 1.0)), -np.inf)
    img = colormap((np.clip(logs, lo_e, hi_e) - lo_e) / (hi_e - lo_e), "inferno")
    img = np.where((~np.isfinite(err) & traced)[..., None], np.float32(_INVALID), img)
    img = np.where(untraced, 0.0, img).astype(np.float32)
    if legend:
        decades = list(range(math.ceil(lo_e - 1e-9), math.floor(hi_e + 1e-9) + 1))
        ticks = [(float(e), _decade_label(e)) for e in decades]
        img = _compose(img, _colour_bar(width, TITLES[titles][1], "inferno",
                                        lo_e, hi_e, ticks))
    out["hamiltonian_error"] = img

    # termination reason, categorical
    table = np.array([STATUS_COLORS[s] for s in Status], np.float32)
    img = table[px["status"]]
    img = np.where(untraced, 0.0, img).astype(np.float32)
    if legend:
        status = np.asarray(result.status)
        counts = {s: int(np.count_nonzero(status == s)) for s in Status}
        img = _compose(img, _status_legend(width, counts))
    out["status"] = img
    return out
