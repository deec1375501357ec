"""Per-ray random streams: every camera ray of an image owns a 64-bit key, and every
random decision along its path draws from that key (no global generator), so a render
is the same however it is sliced across workers, and each sample of a pixel differs.

A stream's numbers are ``uniform(keys, dimension)``; a branch of the path (a
reflection, a refraction, a bounce, the ray through an alpha surface) gets its own
stream with ``child(keys, branch)``. The scramble is splitmix64's finaliser.
"""
from __future__ import annotations

import numpy as np

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def mix(x) -> np.ndarray:
    """The splitmix64 finaliser: a bijective scramble of uint64 values (vectorised)."""
    x = np.asarray(x, np.uint64)
    with np.errstate(over="ignore"):
        x = (x ^ (x >> np.uint64(30))) * _M1
        x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def uniform(keys, dimension: int) -> np.ndarray:
    """A uniform number in [0, 1) per key for the given dimension."""
    with np.errstate(over="ignore"):
        k = np.asarray(keys, np.uint64) + np.uint64(dimension + 1) * _M2
    return (mix(k) >> np.uint64(11)).astype(np.float64) * (1.0 / 2.0 ** 53)


def child(keys, branch: int) -> np.ndarray:
    """The streams of a branch of the path (``branch`` a small integer per kind)."""
    with np.errstate(over="ignore"):
        return mix(np.asarray(keys, np.uint64) + np.uint64(branch + 1) * GOLDEN)


def ray_keys(seed: int, n: int, first: int = 0) -> np.ndarray:
    """(n,) uint64 streams of rays ``first .. first + n - 1`` of an image rendered with
    ``seed`` (the ray's index in its image, so slicing changes nothing)."""
    base = mix(np.uint64(seed % 2 ** 64) ^ GOLDEN)
    with np.errstate(over="ignore"):
        return mix(base + np.arange(first, first + n, dtype=np.uint64) * GOLDEN)
