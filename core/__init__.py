"""Symplectic ray tracing core: numpy only.

Light rays follow Hamilton's equations for a Hamiltonian H(q, p) written in dual
arithmetic (:mod:`core.dual`); :mod:`core.integrators` advances batches of rays with
symplectic methods; :func:`trace` hands each chord between steps to an intersector
passed in by the caller (Embree inside Blender, exact shapes in tests).

    import numpy as np, core
    field = core.fields.schwarzschild(r_g=1.0, form="isotropic")
    res = core.trace(field, origins=[[0, -8, 0]], directions=[[0.3, 1, 0]])
    res.status, res.direction        # escaped rays: direction at infinity
"""
from . import (camera, diagnostics, disk, dual, expression, fields,  # noqa: F401
               integrators, intersect, orbital_plane, profiles, regions, relativity, result,
               secondary, shading)
from .expression import ExpressionError  # noqa: F401
from .intersect import Hits  # noqa: F401
from .result import Status, TraceResult  # noqa: F401
from .tracer import check_options, trace, trace_canonical  # noqa: F401
from .orbital_plane import trace_plane  # noqa: F401

__all__ = ["camera", "diagnostics", "disk", "dual", "expression", "fields", "profiles", "integrators", "intersect",
           "orbital_plane", "regions", "relativity", "result", "secondary", "shading", "Hits", "Status", "TraceResult", "trace", "trace_canonical", "check_options", "trace_plane",
           "ExpressionError"]

