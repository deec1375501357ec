"""How light moves: Hamiltonians, dual numbers, integrators and the tracers (numpy only).

=================  ===========================================================
``dual``           forward-mode dual numbers: the Hamiltonian's derivatives
``expression``     the safe parser of refractive-index text (data, never run)
``profiles``       refractive-index profiles n(x, y, z, t)
``fields``         the field contract and one module per family of Hamiltonian
``integrators``    the integrator registry and its step kernels
``tracer``         ``trace``: pools of rays, chords, region exits, layered steps
``orbital_plane``  ``trace_plane``: Schwarzschild rays in their orbital plane
``dense_output``   the Hermite path of a step; chord hits moved onto it
``regions``        where a field bends light
``intersect``      the intersector contract (``Hits``), exact shapes, scene views
``result``         ``Status`` and ``TraceResult``
=================  ===========================================================

Nothing here knows materials, lights or pixels: ``core.render`` builds on this layer,
never the other way round (``tests/test_architecture.py`` keeps it so).
"""
from . import (dense_output, dual, expression, fields, integrators, intersect,  # noqa: F401
               orbital_plane, profiles, regions, result, tracer)

__all__ = ["dense_output", "dual", "expression", "fields", "integrators", "intersect",
           "orbital_plane", "profiles", "regions", "result", "tracer"]
