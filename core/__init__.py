"""Symplectic ray tracing core: numpy only, in two layers.

``core.paths``: how light moves. Light rays follow Hamilton's equations for a
Hamiltonian H(q, p) written in dual arithmetic (:mod:`core.paths.dual`);
:mod:`core.paths.integrators` advances batches of rays with symplectic methods;
:func:`trace` hands each chord between steps to an intersector passed in by the caller
(Embree inside Blender, exact shapes in tests). Nothing in it knows materials or pixels.

``core.render``: how a picture is made from those paths: the camera's rays, materials,
lights and the world, reflections and bounces, the accretion disk's light, frequency
shifts and the diagnostics maps. It imports ``core.paths``; never the other way round.

    import numpy as np, core
    field = core.fields.schwarzschild(r_g=1.0, form="isotropic")
    res = core.trace(field, origins=[[0, -8, 0]], directions=[[0.3, 1, 0]])
    res.status, res.direction        # escaped rays: direction at infinity

The names below are the public entry points of the light-path layer, re-exported here.
"""
from . import paths, render  # noqa: F401
from .paths import fields  # noqa: F401
from .paths.expression import ExpressionError  # noqa: F401
from .paths.intersect import Hits  # noqa: F401
from .paths.orbital_plane import trace_plane  # noqa: F401
from .paths.result import Status, TraceResult  # noqa: F401
from .paths.tracer import Tracing, check_options, trace, trace_canonical  # noqa: F401

__all__ = ["paths", "render", "fields", "ExpressionError", "Hits", "trace_plane", "Status",
           "TraceResult", "Tracing", "check_options", "trace", "trace_canonical"]
