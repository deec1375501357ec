"""Embree intersector matching the ``core.intersect`` protocol.

The whole scene is one triangle soup in one Embree ``TriangleMesh``: Embree's
``primID`` is then the scene-wide triangle index that shading uses, and the mesh
instance a triangle came from is looked up in a per-triangle array. embreex is
imported when an intersector is built, not when this module is imported, so that the
rest of the extension loads (and can report the problem) when the wheel is missing.
"""
from __future__ import annotations

import numpy as np

from ..core.intersect import Hits

# Embree works in float32: an infinite tfar is replaced by this (finite) value and the
# direction normalised, so that t * |direction| cannot overflow.
FAR = np.float32(1e30)


class EmbreeIntersector:
    """``intersect(origins, vectors, tmax) -> Hits`` over a static triangle soup.

    ``triangles`` (T,3,3) world-space corners; ``geometry`` (T,) the mesh-instance
    index reported as ``Hits.geometry`` (defaults to 0 for every triangle).
    """

    def __init__(self, triangles, geometry=None):
        tri = np.ascontiguousarray(np.asarray(triangles, dtype=np.float32).reshape(-1, 3, 3))
        self.triangle_count = len(tri)
        if geometry is None:
            geometry = np.zeros(self.triangle_count, np.int32)
        self.geometry_of = np.asarray(geometry, dtype=np.int32).reshape(-1)
        if len(self.geometry_of) != self.triangle_count:
            raise ValueError(f"geometry must have one entry per triangle "
                             f"({self.triangle_count}), got {len(self.geometry_of)}")
        self._scene = None
        if self.triangle_count:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
            self._scene = rtcore_scene.EmbreeScene()
            # Keep a reference: the mesh owns the vertex buffer Embree points at.
            self._mesh = TriangleMesh(self._scene, tri)

    def __call__(self, origins, vectors, tmax) -> Hits:
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        vectors = np.asarray(vectors, dtype=np.float64).reshape(-1, 3)
        m = len(origins)
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (m,))
        if m == 0 or self._scene is None:
            return Hits.misses(m)
        length = np.linalg.norm(vectors, axis=1)
        usable = (length > 0) & np.isfinite(length) & (tmax >= 0)
        # Rays to infinity (or very far) travel along the unit direction with a large
        # finite tfar; chords keep their vector so tfar = tmax (= 1) covers them exactly.
        far = usable & (tmax * length >= FAR)
        scale = np.where(far, 1.0 / np.where(usable, length, 1.0), 1.0)
        direction = np.ascontiguousarray(vectors * scale[:, None], dtype=np.float32)
        tfar = np.where(far, FAR, np.where(usable, tmax, 0.0)).astype(np.float32)
        out = self._scene.run(np.ascontiguousarray(origins, dtype=np.float32), direction,
                              dists=tfar, output=1)
        prim = np.asarray(out["primID"], dtype=np.int32)
        ok = usable & (prim >= 0)
        hits = Hits.misses(m)
        hits.t[ok] = out["tfar"][ok].astype(np.float64) * scale[ok]
        hits.primitive[ok] = prim[ok]
        hits.geometry[ok] = self.geometry_of[prim[ok]]
        hits.u[ok] = out["u"][ok]
        hits.v[ok] = out["v"][ok]
        hits.normal[ok] = out["Ng"][ok]
        return hits
