"""Embree intersector matching the ``core.paths.intersect`` protocol.

The whole scene is one triangle soup in one Embree ``TriangleMesh``: Embree's
``primID`` is then the scene-wide triangle index that shading uses, and the mesh
instance a triangle came from is looked up in a per-triangle array. embreex is
imported when an intersector is built, not when this module is imported, so that the
rest of the extension loads (and can report the problem) when the wheel is missing.
"""
from __future__ import annotations

import numpy as np

from ..core.paths.intersect import Hits

# Embree works in float32: an infinite tfar is replaced by this (finite) value and the
# direction normalised, so that t * |direction| cannot overflow.
FAR = np.float32(1e30)


class EmbreeIntersector:
    """``intersect(origins, vectors, tmax) -> Hits`` over a static triangle soup.

    ``triangles`` (T,3,3) world-space corners; ``geometry`` (T,) the mesh-instance
    index reported as ``Hits.geometry`` (defaults to 0 for every triangle);
    ``primitive`` (T,) the index reported as ``Hits.primitive`` for each triangle
    (default: its own): a scene of some of the triangles (ray visibility) then reports
    the whole scene's triangle indices, which shading looks materials up by.
    """

    def __init__(self, triangles, geometry=None, primitive=None):
        tri = np.ascontiguousarray(np.asarray(triangles, dtype=np.float32).reshape(-1, 3, 3))
        self.triangle_count = len(tri)
        if geometry is None:
            geometry = np.zeros(self.triangle_count, np.int32)
        self.geometry_of = np.asarray(geometry, dtype=np.int32).reshape(-1)
        if len(self.geometry_of) != self.triangle_count:
            raise ValueError(f"geometry must have one entry per triangle "
                             f"({self.triangle_count}), got {len(self.geometry_of)}")
        self.primitive_of = (None if primitive is None
                             else np.asarray(primitive, dtype=np.int32).reshape(-1))
        if self.primitive_of is not None and len(self.primitive_of) != self.triangle_count:
            raise ValueError(f"primitive must have one entry per triangle "
                             f"({self.triangle_count}), got {len(self.primitive_of)}")
        self._scene = None
        if self.triangle_count:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
            self._scene = rtcore_scene.EmbreeScene()
            # Keep a reference: the mesh owns the vertex buffer Embree points at.
            self._mesh = TriangleMesh(self._scene, tri)
            # embreex commits (builds the BVH) on the first query: do it here, so forked
            # workers share one built BVH instead of each building its own
            self._scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32),
                            dists=np.ones(1, np.float32), output=1)

    def __call__(self, origins, vectors, tmax) -> Hits:
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        vectors = np.asarray(vectors, dtype=np.float64).reshape(-1, 3)
        m = len(origins)
        if m == 0 or self._scene is None:
            return Hits.misses(m)
        tmax = np.asarray(tmax, dtype=np.float64)
        if tmax.ndim == 1 and len(tmax) == m and tmax.min() == 1.0 and tmax.max() == 1.0:
            return self._chords(origins, vectors)
        tmax = np.broadcast_to(tmax, (m,))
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
        return self._hits(out, usable, scale)

    def _chords(self, origins, vectors) -> Hits:
        """The tracer's common case: chords q_k -> q_k+1 (tmax = 1 for all): no
        normalisation, one cast per array, no masks unless a chord is unusable."""
        o32 = origins.astype(np.float32)
        v32 = vectors.astype(np.float32)
        # a fresh array each call: Embree writes each hit's distance back into it
        out = self._scene.run(o32, v32, dists=np.ones(len(o32), np.float32), output=1)
        return self._hits(out, None, None)

    def _hits(self, out, usable, scale) -> Hits:
        prim = np.asarray(out["primID"], dtype=np.int32)
        ok = prim >= 0
        if usable is not None:
            ok &= usable
        m = len(prim)
        if not ok.any():
            return Hits.misses(m)
        t = out["tfar"].astype(np.float64)
        if scale is not None:
            t *= scale
        return Hits(t=np.where(ok, t, np.inf),
                    geometry=np.where(ok, self.geometry_of[np.where(ok, prim, 0)], -1).astype(np.int32),
                    primitive=np.where(ok, prim if self.primitive_of is None
                                       else self.primitive_of[np.where(ok, prim, 0)],
                                       -1).astype(np.int32),
                    u=np.where(ok, out["u"].astype(np.float64), 0.0),
                    v=np.where(ok, out["v"].astype(np.float64), 0.0),
                    normal=np.where(ok[:, None], out["Ng"].astype(np.float64), 0.0))
