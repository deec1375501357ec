"""Hamiltonians that bend light, one module per family.

Every field follows the contract of :class:`base.Field` (written down once in
:mod:`core.fields.base`); the tracer codes against it and nothing else.

=================  =========================================================
``flat``           empty space, straight rays (the classical ray tracer)
``schwarzschild``  a non-rotating black hole, Kerr-Schild or isotropic form
``medium``         a refractive medium n(x, y, z, t), H = (|p|^2 - n^2)/2
``custom``         any Hamiltonian written in dual arithmetic (scripts, tests)
=================  =========================================================

A new phenomenon is one new module here (a :class:`Field` subclass and its
constructor function) plus its test, and one example instance in
``tests/test_field_contract.py``, which fails for a Field subclass it has no example of
and checks every written-out derivative against the dual-number one.
"""
from .base import Field, gradient
from .custom import Custom, custom
from .flat import Flat, flat
from .kerr import Kerr, kerr, outer_horizon_radius, photon_orbit_radius
from .medium import Medium, medium
from .schwarzschild import (FORMS, Isotropic, KerrSchild, asymptote, horizon_radius,
                            photon_sphere_radius, schwarzschild, swept_angle)

__all__ = ["Field", "gradient", "Custom", "custom", "Flat", "flat", "Medium", "medium",
           "Kerr", "kerr", "outer_horizon_radius", "photon_orbit_radius",
           "FORMS", "Isotropic", "KerrSchild", "asymptote", "horizon_radius",
           "photon_sphere_radius", "schwarzschild", "swept_angle"]
