"""Reflected and refracted rays, traced through the same field as the camera's (issue 13).

A camera ray that ends on a metallic or transmissive surface spawns secondary rays at
the hit point; they are traced by the *same* tracer (``core.trace`` or
``core.paths.orbital_plane.trace_plane``, with the camera rays' keyword options) through the
*same* field and scene, so a mirror beside a black hole shows a lensed reflection and a
glass sphere in a mirage refracts a bent sky. What they reach is shaded as a camera ray
would be (:func:`core.render.shading.radiance`: surfaces, the world at infinity, black for a
capture, the unfinished colours), recursively up to ``max_depth`` generations.

The material model (Blender's Principled BSDF, reduced to what a ray tracer of this
kind traces; ``m`` = metallic, ``t`` = transmission, ``c`` = base colour or texture):

    L = emission + (1 - m)(1 - t) L_diffuse
          + [m F_metal(c) + (1 - m) t F] G_r L_reflected
          + (1 - m) t (1 - F) c G_t L_refracted

* ``L_diffuse``: the dielectric part of :mod:`core.render.shading` (Lambert lights, straight
  shadow rays, ambient world), with Principled's dielectric specular layer over it
  where the material has one (:mod:`core.render.principled`: Specular IOR Level > 0); with
  m = t = 0 a material looks exactly as :func:`core.render.shading.surface` shades it.
  With ``diffuse_bounces`` or ``pixel_angle`` set, :mod:`core.render.indirect` adds diffuse
  bounce rays (replacing the ambient world; under a specular layer they are dimmed as
  the base is) and bent shadow rays (:meth:`SecondaryRays.surface_indirect`).
* ``F_metal``: Schlick's Fresnel with F0 = the base colour, white at grazing incidence
  (Blender's "F82 tint" with a white tint is within a few percent of it).
* ``F``: the exact unpolarised Fresnel reflectance of a dielectric interface, with
  relative index ``ior`` entering a surface and ``1/ior`` leaving it (which side is
  inside comes from the surface's outward normal: Blender's normals, the analytic
  shapes' own); beyond the critical angle F = 1, total internal reflection, and no
  refracted ray is made. The refracted ray follows Snell's law and is tinted by the
  base colour at each crossing (as Cycles' glass). The index is relative to the space
  the field describes (inside the object the field goes on bending the light).
* Roughness: the microfacet normal is drawn from GGX's distribution of *visible*
  normals (Heitz 2018, alpha = roughness^2, Blender's mapping), from the ray's own
  seeded random numbers (:meth:`SecondaryRays.keys`: one stream per camera ray, so the
  pixel samples average the glossy lobe and a render is the same however it is
  sliced); the ray is mirrored or refracted about it and weighted by Smith's
  G2/G1 <= 1 (``G_r``, ``G_t`` above; 1 for roughness 0, the exact mirror). A sample
  that would go below the surface (or a refraction back above it) carries nothing.

Every weight is <= 1 per channel and the weights of one hit sum to <= 1 when the base
colour is <= 1: shading never creates energy. Secondary rays start
:data:`core.render.shading.SHADOW_EPSILON` (relative) off the surface, on the side they
leave to. A branch is traced only while the product of the weights along it (its
throughput, largest channel) is above ``min_weight`` (default :data:`MIN_WEIGHT`,
a step of an 8-bit display of a white sky); rays past ``max_depth``
generations (default :data:`DEFAULT_MAX_DEPTH`) are not traced and add nothing (as
Cycles' bounce limits). Only rays whose material needs them are traced, all of one
generation in one call of the tracer.

Alpha (Principled Alpha < 1, or an Image Texture's alpha): as in Cycles the surface
is alpha times the whole material plus 1 - alpha times a Transparent BSDF, whose ray
goes on in the same direction from just past the surface, through the same field
(:meth:`SecondaryRays.see_through`); up to ``transparent_depth`` surfaces per ray
(default :data:`core.render.shading.TRANSPARENT_MAX_BOUNCES`, Cycles' Transparent bounces),
counted apart from ``max_depth`` (a reflection starts its own count).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..paths.fields import flat
from ..paths.intersect import RayIntersectors
from ..paths.result import TraceResult
from ..paths.tracer import Tracing
from ..paths.tracer import trace as straight_trace
from . import indirect, sampling, shading
from .records import (DEFAULT_MAX_DEPTH, MAX_DEPTH_LIMIT, MIN_WEIGHT,  # noqa: F401
                      TRANSPARENT_DEPTH_LIMIT, PathState, Transport)
from .microfacet import (basis, dot, fresnel_dielectric, reflect, refract, sample_visible_normal,
                         schlick, smith_lambda)

#: Spawned.kind of diffuse bounce rays (0 reflected, 1 refracted, 2 through alpha)
BOUNCE_KIND = 3
#: the specular layer's reflection is traced at a hit with probability
#: min(1, A / COAT_SELECT) (A: the layer's albedo there, largest channel, times the
#: dielectric weight), its weight divided by that probability (Russian roulette: the
#: mean is unchanged): a layer at normal incidence (A = 0.04) sends a ray from one hit
#: in six, a grazing one (A >= 0.25) from every hit
COAT_SELECT = 0.25
#: random-stream dimensions of the layer's reflection: visible normal (2), selection
COAT_DIMENSIONS = (1002, 1003, 1004)
#: Specular Reflections of a new Blender scene: on, as Cycles traces the layer (the
#: core's own SecondaryRays default stays off: the world's mean, as before)
DEFAULT_COAT_REFLECTIONS = True
#: ``sampling.child`` branch of a layer reflection's stream (0, 1 reflected, refracted; 2 a
#: diffuse bounce, core.render.indirect.BOUNCE_BRANCH)
COAT_BRANCH = 4
#: ``sampling.child`` branch of the ray that goes on through an alpha surface (its own: the
#: bounce ray from the same hit must not share its stream)
ALPHA_BRANCH = 5


def outward(scene, hit) -> np.ndarray:
    """The surfaces' outward normals at hits (:func:`core.render.shading.outward_normals`):
    decides whether a ray enters or leaves glass."""
    return shading.outward_normals(scene, hit)


# ----------------------------------------------------------------- spawned rays

@dataclass
class Spawned:
    """Secondary rays of one generation, M of them: ``parent`` (M,) the hit row each
    came from, ``kind`` (M,) 0 reflected / 1 refracted / 2 straight on through an
    alpha surface, ``weight`` (M,3) what their radiance is multiplied by,
    ``throughput`` (M,) the largest channel of the product of the weights from the
    camera, ``keys`` (M,) their random streams, ``lobe`` (M,) the angular width (rad)
    of the lobe each ray was drawn from (1: a diffuse bounce's cosine lobe, alpha: the
    specular layer's GGX lobe, 0 or None: a mirror or refraction direction), which lets
    :mod:`core.render.indirect`'s criterion leave a ray straight where the field bends it less
    than its lobe's samples resolve."""

    parent: np.ndarray
    kind: np.ndarray
    origins: np.ndarray
    directions: np.ndarray
    weight: np.ndarray
    throughput: np.ndarray
    keys: np.ndarray
    lobe: Optional[np.ndarray] = None
    #: (M,) bool: drawn from a delta lobe (roughness 0: a mirror, smooth glass), so the
    #: lamps with a size it meets are seen in it (core.render.shading.lamps_seen); None:
    #: none is
    delta: Optional[np.ndarray] = None

    def lobes(self) -> np.ndarray:
        """(M,) :attr:`lobe`, zeros when None."""
        return np.zeros(len(self.parent)) if self.lobe is None else np.asarray(self.lobe)

    def __len__(self):
        return len(self.parent)


class SecondaryRays:
    """Traces the reflections and refractions of metallic and transmissive materials
    (and, with :attr:`active`, diffuse bounces and bent shadow rays) with ``tracing``,
    the camera rays' :class:`core.paths.tracer.Tracing` (field, tracer, options).

    ``scene``: what the secondary rays see, an intersector (every kind of ray the same
    scene: the one :func:`core.render.shading.shade` is given for shadow rays, never a
    camera's Clip Start) or a :class:`core.paths.intersect.RayIntersectors` (objects
    hidden from some kinds of ray: its ``camera`` member for the continuation through
    alpha surfaces, ``glossy``, ``transmission``, ``diffuse`` for each kind).
    ``transport``: a :class:`core.render.records.Transport` (depth limits, bounces,
    Specular Reflections). ``seed``: the random streams; ``pixel_angle`` (rad; None:
    straight shadow rays, else shadow and bounce segments are bent where the field
    bends them by more than the pixel footprint); ``bounds`` the (2,3) box of the scene,
    where straight segments end, default the tracing options'; ``samples`` per pixel,
    for the bounce criterion: see :mod:`core.render.indirect`. Holds only what the
    render job holds (picklable when the field is)."""

    def __init__(self, tracing: Tracing, scene=None, transport: Optional[Transport] = None,
                 seed: int = 0, pixel_angle=None, bounds=None, samples=1):
        if not isinstance(tracing, Tracing):
            raise ValueError("tracing must be a core.paths.tracer.Tracing (field, tracer, "
                             f"options), got {type(tracing).__name__}")
        transport = Transport() if transport is None else transport
        if not isinstance(transport, Transport):
            raise ValueError("transport must be a core.render.records.Transport, got "
                             f"{type(transport).__name__}")
        if isinstance(scene, RayIntersectors):
            intersect, glossy = scene.camera, scene.glossy
            transmission, diffuse = scene.transmission, scene.diffuse
        else:
            intersect, glossy = scene, None
            transmission = diffuse = None
        if intersect is not None and not callable(intersect):
            raise ValueError("intersect must be a callable (origins, vectors, tmax) -> Hits")
        if isinstance(seed, bool) or not float(seed).is_integer():
            raise ValueError(f"seed must be an integer, got {seed!r}")
        self.tracing = tracing
        self.field = tracing.field
        self.trace = tracing.trace
        self.trace_options = dict(tracing.options)
        for name, it in (("glossy", glossy), ("transmission", transmission),
                         ("diffuse", diffuse)):
            if it is not None and not callable(it):
                raise ValueError(f"{name} must be a callable (origins, vectors, tmax) -> Hits")
        self.intersect = intersect
        # ray visibility (core.paths.intersect.RayIntersectors): the scene reflected and
        # refracted rays see, None: ``intersect``'s; ``diffuse``: for a diffuse bounce
        self.glossy = glossy
        self.transmission = transmission
        self.diffuse = diffuse
        self.transport = transport
        self.max_depth = transport.max_depth
        self.transparent_depth = transport.transparent_depth
        self.min_weight = transport.min_weight
        self.diffuse_bounces = transport.diffuse_bounces
        self.coat_reflections = transport.coat_reflections
        self.seed = int(seed)
        if pixel_angle is not None:
            pixel_angle = float(pixel_angle)
            if not (np.isfinite(pixel_angle) and pixel_angle > 0):
                raise ValueError(f"pixel_angle must be a finite angle > 0 (rad), "
                                 f"got {pixel_angle!r}")
        self.pixel_angle = pixel_angle
        self.bent_shadows = pixel_angle is not None and getattr(self.field, "name", "") != "flat"
        self.bounds = (self.trace_options.get("bounds") if bounds is None
                       else np.asarray(bounds, float).reshape(2, 3))
        if isinstance(samples, bool) or not float(samples).is_integer() or samples < 1:
            raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
        self.samples = int(samples)

    def traces_coat(self, scene) -> bool:
        """Whether the specular layer's reflection is traced in ``scene`` (asked for, and
        some material has a layer); else the layer reflects the world's mean."""
        return self.coat_reflections and scene.coated

    @property
    def active(self) -> bool:
        """Whether diffuse hits need this object (bounces or bent shadows)."""
        return self.diffuse_bounces is not None or self.bent_shadows

    def keys(self, n: int, first: int = 0) -> np.ndarray:
        """(n,) uint64 random streams of rays ``first .. first + n - 1`` (the ray's
        index in its image, so every pixel sample has its own and slicing changes
        nothing)."""
        return sampling.ray_keys(self.seed, n, first)

    # ------------------------------------------------------------------ spawning
    def spawn(self, points, directions, hit, scene, keys, surf=None,
              throughput=None) -> Spawned:
        """The reflected and refracted rays of the hits whose material needs them
        (``surf``: their :func:`core.render.shading.surface`, computed when not given)."""
        points = np.asarray(points, float).reshape(-1, 3)
        directions = np.asarray(directions, float).reshape(-1, 3)
        n_hits = len(points)
        if surf is None:
            surf = shading.surface(points, directions, hit, scene, None, False)
        keys = np.asarray(keys, np.uint64).reshape(-1)
        throughput = (np.ones(n_hits) if throughput is None
                      else np.asarray(throughput, float).reshape(-1))
        mats = scene.materials
        metallic = np.array([m.metallic for m in mats])[surf.material]
        transmission = np.array([m.transmission for m in mats])[surf.material]
        rows = np.flatnonzero((metallic > 0) | (transmission > 0))
        coat = self._coat_rays(points, surf, keys, throughput, metallic, transmission)
        if not len(rows):
            return _no_rays() if coat is None else coat
        m = metallic[rows]
        t = transmission[rows]
        alpha = np.array([mat.roughness for mat in mats])[surf.material[rows]] ** 2
        ior = np.array([mat.ior for mat in mats])[surf.material[rows]]
        d = directions[rows] / np.linalg.norm(directions[rows], axis=1, keepdims=True)
        v = -d
        ng = surf.geometric[rows]
        n = surf.normal[rows].copy()
        back = dot(v, n) <= 1e-9              # a smooth normal turned away: use the face's
        n[back] = ng[back]
        entering = dot(outward(scene, hit.take(rows)), d) < 0
        eta = np.where(entering, ior, 1.0 / ior)
        albedo = np.clip(surf.albedo[rows], 0.0, None)

        h = n.copy()
        rough = np.flatnonzero(alpha > 0)
        if len(rough):
            tx, ty = basis(n[rough])
            vr = v[rough]
            v_local = np.stack([dot(vr, tx), dot(vr, ty), dot(vr, n[rough])], axis=1)
            u1 = sampling.uniform(keys[rows[rough]], 0)
            u2 = sampling.uniform(keys[rows[rough]], 1)
            hl = sample_visible_normal(v_local, alpha[rough], u1, u2)
            h[rough] = hl[:, :1] * tx + hl[:, 1:2] * ty + hl[:, 2:] * n[rough]
        cos_vh = np.clip(dot(v, h), 0.0, 1.0)
        lam_v = smith_lambda(dot(v, n), alpha)

        r_dir = reflect(d, h)
        g_r = np.where(alpha > 0, (1 + lam_v) / (1 + lam_v + smith_lambda(dot(r_dir, n), alpha)),
                       1.0)
        fresnel = fresnel_dielectric(cos_vh, eta)
        w_r = (m[:, None] * schlick(albedo, cos_vh)
               + ((1 - m) * t * fresnel)[:, None]) * (g_r * (dot(r_dir, ng) > 0))[:, None]

        t_dir, tir = refract(d, h, eta)
        g_t = np.where(alpha > 0, (1 + lam_v) / (1 + lam_v + smith_lambda(dot(t_dir, n), alpha)),
                       1.0)
        ok_t = ~tir & (dot(t_dir, ng) < 0)
        w_t = ((1 - m) * t * (1 - fresnel) * g_t * ok_t)[:, None] * albedo

        eps = shading.SHADOW_EPSILON * (1.0 + np.max(np.abs(points[rows]), axis=1))
        offset = eps[:, None] * ng
        parent = np.concatenate([rows, rows])
        weight = np.concatenate([w_r, w_t])
        through = throughput[parent] * np.max(weight, axis=1)
        keep = through > self.min_weight
        rays = Spawned(parent=parent[keep],
                       kind=np.repeat(np.array([0, 1], np.int8), len(rows))[keep],
                       origins=np.concatenate([points[rows] + offset,
                                               points[rows] - offset])[keep],
                       directions=np.concatenate([r_dir, t_dir])[keep],
                       weight=weight[keep], throughput=through[keep],
                       keys=np.concatenate([sampling.child(keys[rows], 0),
                                            sampling.child(keys[rows], 1)])[keep],
                       delta=np.concatenate([alpha == 0, alpha == 0])[keep])
        return rays if coat is None else _join(rays, coat)

    def _coat_rays(self, points, surf, keys, throughput, metallic, transmission):
        """The traced reflections of Principled's dielectric specular layer (kind 0, as
        a mirror's: Glossy visibility), or None when not asked for or no hit has a
        layer. A hit sends one with probability min(1, A / COAT_SELECT), weighted
        (1 - m)(1 - t) x the layer's sample weight (``principled.Layer.sample``) / that
        probability; the world's mean in the layer is then left out
        (``shading.surface(coat_world=False)``)."""
        layer = getattr(surf, "coat", None)
        if not self.coat_reflections or layer is None:
            return None
        dielectric = (1 - metallic) * (1 - transmission)
        a = np.max(layer.albedo, axis=1) * dielectric
        cand = np.flatnonzero(a > 0)
        if not len(cand):
            return None
        p = np.minimum(a[cand] / COAT_SELECT, 1.0)
        pick = sampling.uniform(keys[cand], COAT_DIMENSIONS[2]) < p
        cand, p = cand[pick], p[pick]
        if not len(cand):
            return None
        sub = layer.take(cand)              # every candidate has a layer (A > 0)
        d, w = sub.sample(sampling.uniform(keys[cand], COAT_DIMENSIONS[0]),
                          sampling.uniform(keys[cand], COAT_DIMENSIONS[1]))
        ng = surf.geometric[cand]
        w = w * ((dielectric[cand] / p) * (dot(d, ng) > 0))[:, None]
        eps = shading.SHADOW_EPSILON * (1.0 + np.max(np.abs(points[cand]), axis=1))
        through = throughput[cand] * np.max(w, axis=1)
        keep = through > self.min_weight
        return Spawned(parent=cand[keep], kind=np.zeros(int(keep.sum()), np.int8),
                       origins=(points[cand] + eps[:, None] * ng)[keep],
                       directions=d[keep], weight=w[keep], throughput=through[keep],
                       keys=sampling.child(keys[cand], COAT_BRANCH)[keep], lobe=sub.alpha[keep],
                       delta=(sub.alpha == 0)[keep])

    def trace_rays(self, rays: Spawned, intersect: Optional[Callable] = None,
                   offset=None):
        """Trace spawned rays through the field with the camera rays' tracer;
        ``offset`` (M,): their path length from the camera, for a tracer that sizes its
        chords by what the camera sees (``accepts_path_offset``: the orbital plane's)."""
        scene = self.intersect if self.intersect is not None else intersect
        options = self.trace_options
        if offset is not None and getattr(self.trace, "accepts_path_offset", False):
            options = dict(options, path_offset=offset)
        ok = (np.ones(len(rays.origins), bool) if getattr(self.field, "name", "") == "flat"
              else indirect.startable(self.field, rays.origins))
        if ok.all():
            return self.trace(self.field, rays.origins, rays.directions, intersect=scene,
                              **options)
        # a surface where no ray can start in the field (a medium's index undefined
        # there): its rays go on straight, as the diffuse bounces' do (core.render.indirect)
        result = TraceResult.empty(len(ok))
        bad = np.flatnonzero(~ok)
        indirect.merge_results(result, straight_trace(
            flat(), rays.origins[bad], rays.directions[bad], intersect=scene), bad)
        good = np.flatnonzero(ok)
        if len(good):
            if "path_offset" in options:
                options = dict(options, path_offset=np.asarray(offset)[good])
            indirect.merge_results(result, self.trace(
                self.field, rays.origins[good], rays.directions[good], intersect=scene,
                **options), good)
        return result

    # ------------------------------------------------------------------- shading
    def surface(self, points, directions, hit, scene, intersect=None, shadows=True,
                keys=None, depth: int = 0, throughput=None, diffuse_depth=None,
                distance=None) -> np.ndarray:
        """(N,3) radiance leaving hit points towards the rays that found them: the
        diffuse layer, emission, and the traced reflections and refractions (and,
        when :attr:`active`, diffuse bounces and bent shadows: ``diffuse_depth``,
        ``distance``, see :meth:`surface_indirect`)."""
        points = np.asarray(points, float).reshape(-1, 3)
        directions = np.asarray(directions, float).reshape(-1, 3)
        if keys is None:
            keys = self.keys(len(points))
        if self.active:
            return self.surface_indirect(points, directions, hit, scene, intersect, shadows,
                                         keys, depth, throughput, diffuse_depth, distance)
        # the layer's reflection is traced below the depth limit; at it (no ray is
        # spawned) the layer keeps the world's mean, as without tracing
        surf = shading.surface(points, directions, hit, scene, intersect, shadows, keys=keys,
                               coat_world=(not self.traces_coat(scene)
                                           or depth >= self.max_depth))
        mats = scene.materials
        metallic = np.array([m.metallic for m in mats])[surf.material]
        transmission = np.array([m.transmission for m in mats])[surf.material]
        colour = surf.diffuse * ((1 - metallic) * (1 - transmission))[:, None] + surf.emission
        if surf.glossy is not None:          # the lamps on metal and glass (core.render.glossy)
            colour += surf.glossy
        if depth >= self.max_depth:
            return colour
        rays = self.spawn(points, directions, hit, scene, keys, surf, throughput)
        for tracer, group in self._by_visibility(rays):
            result = tracer.trace_rays(group, intersect)
            light = shading.radiance(result, scene, intersect, shadows, tracer, PathState(
                keys=group.keys, depth=depth + 1, throughput=group.throughput,
                origins=group.origins, directions=group.directions,
                observer_geometry=np.asarray(hit.geometry)[group.parent]))
            self._add_lamps(light, group, result, scene)
            np.add.at(colour, group.parent, group.weight * light)
        return colour

    def _by_visibility(self, rays: Spawned):
        """(tracer, rays) pairs of :meth:`_kind_groups`: all of ``rays`` with ``self``
        when no object is hidden from them (the path of before); else each kind with a
        copy whose scene is what that kind sees (their own continuation through alpha
        surfaces, and their reflections, then see what that kind sees)."""
        if not len(rays):
            return []
        return [(tracer, rays if len(idx) == len(rays) else _take(rays, idx))
                for tracer, idx in self._kind_groups(rays)]

    def see_through(self, rgb, rows, alpha, result, scene, intersect=None, shadows=True,
                    path: Optional[PathState] = None, film=None,
                    world_transparent: bool = True) -> None:
        """Mix the surfaces hit by ``rows`` of ``result`` with a Transparent BSDF, in
        place: ``rgb[rows] = alpha rgb[rows] + (1 - alpha) L`` where L is what the ray
        sees when it goes on straight (same direction, from just past the surface, the
        same tracer and field), shaded by :func:`core.render.shading.radiance` one alpha
        layer further along ``path`` (a :class:`core.render.records.PathState`).
        Rows past ``transparent_depth`` layers, or whose throughput falls below
        ``min_weight``, add nothing behind. ``film`` (see ``radiance``): its ``rows``
        become (1 - alpha) times the continued rays' own."""
        path = PathState() if path is None else path
        keys, depth, throughput, layer = path.keys, path.depth, path.throughput, path.layer
        rows = np.asarray(rows, np.int64)
        alpha = np.asarray(alpha, float)
        rgb[rows] *= alpha[:, None]
        if layer >= self.transparent_depth:
            return
        n = len(np.asarray(result.status).reshape(-1))
        keys = self.keys(n) if keys is None else np.asarray(keys, np.uint64).reshape(-1)
        through = (1.0 - alpha) * (1.0 if throughput is None
                                   else np.asarray(throughput, float).reshape(-1)[rows])
        go = (alpha < 1) & (through > self.min_weight)
        if not np.any(go):
            return
        r = rows[go]
        weight = 1.0 - alpha[go]
        hits = result.hit.take(r)
        points = np.asarray(result.position, float).reshape(-1, 3)[r]
        d = np.asarray(result.direction, float).reshape(-1, 3)[r]
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        geometric, _ = shading.surface_normals(scene, hits, np.asarray(hits.primitive, np.int64), d)
        eps = shading.SHADOW_EPSILON * (1.0 + np.max(np.abs(points), axis=1))
        rays = Spawned(parent=r, kind=np.full(len(r), 2, np.int8),
                       origins=points - eps[:, None] * geometric, directions=d,
                       weight=np.repeat(weight[:, None], 3, axis=1),
                       throughput=through[go], keys=sampling.child(keys[r], ALPHA_BRANCH))
        traced = self.trace_rays(rays, intersect)
        behind = None if film is None else np.zeros(len(r))
        light = shading.radiance(traced, scene, intersect, shadows, self, PathState(
            keys=rays.keys, depth=depth, layer=layer + 1, throughput=rays.throughput,
            origins=rays.origins, directions=rays.directions,
            observer_geometry=np.asarray(hits.geometry)), film=behind,
            world_transparent=world_transparent)
        rgb[r] += rays.weight * light
        if film is not None:
            film[r] = weight * behind


    def surface_indirect(self, points, directions, hit, scene, intersect, shadows, keys,
                         depth=0, throughput=None, diffuse_depth=None,
                         distance=None) -> np.ndarray:
        """:meth:`surface` with diffuse bounces and bent shadows (:mod:`core.render.indirect`):
        ``diffuse_depth`` (N,) the diffuse bounces before each hit (default 0; a hit
        past ``diffuse_bounces`` adds only its emission), ``distance`` (N,) the path
        length from the camera (the pixel footprint of the straight criterion).
        Reflected, refracted and bounce rays of one generation share one tracer call
        (bounce rays the straight criterion passes go to Embree alone)."""
        n = len(points)
        keys = np.asarray(keys, np.uint64).reshape(-1)
        dd = (np.zeros(n, np.int64) if diffuse_depth is None
              else np.asarray(diffuse_depth, np.int64).reshape(-1))
        dist = np.zeros(n) if distance is None else np.asarray(distance, float).reshape(-1)
        through = np.ones(n) if throughput is None else np.asarray(throughput, float).reshape(-1)
        bounces = self.diffuse_bounces
        colour = np.zeros((n, 3))
        live = np.ones(n, bool) if bounces is None else dd <= bounces
        dead = np.flatnonzero(~live)
        if len(dead):        # reached after the last bounce: its emission only (Cycles)
            emission = np.array([m.emission for m in scene.materials], float)
            colour[dead] = emission[shading.material_index(
                scene, np.asarray(hit.primitive, np.int64)[dead])]
        rows = np.flatnonzero(live)
        if not len(rows):
            return colour
        occluded = None
        if self.bent_shadows and shadows and intersect is not None:
            occluded = indirect.BentShadows(self.field, self.trace, self.trace_options,
                                            intersect, self.pixel_angle * dist[rows],
                                            bounds=self.bounds, offset=dist[rows])
        lhit = hit.take(rows)
        spawns = (depth - dd[rows]) < self.max_depth        # below the specular limit
        surf = shading.surface(points[rows], directions[rows], lhit, scene, intersect,
                               shadows, keys=keys[rows], ambient=bounces is None,
                               occluded=occluded,
                               coat_world=~spawns if self.traces_coat(scene) else True)
        mats = scene.materials
        metallic = np.array([m.metallic for m in mats])[surf.material]
        transmission = np.array([m.transmission for m in mats])[surf.material]
        diffuse_w = (1 - metallic) * (1 - transmission)
        colour[rows] = surf.diffuse * diffuse_w[:, None] + surf.emission
        if surf.glossy is not None:          # the lamps on metal and glass (core.render.glossy)
            colour[rows] += surf.glossy
        parts = []
        specular = np.flatnonzero(spawns)
        if len(specular) and (scene.specular or self.traces_coat(scene)):
            rays = self.spawn(points[rows[specular]], directions[rows[specular]],
                              lhit.take(specular), scene, keys[rows[specular]],
                              _take_surface(surf, specular), through[rows[specular]])
            rays.parent = rows[specular][rays.parent]
            parts.append((rays, dd[rays.parent], False))
        if bounces is not None:
            w = np.clip(surf.albedo, 0.0, None) * diffuse_w[:, None]
            if surf.base is not None:         # under a specular layer (core.render.principled)
                w = w * surf.base[:, None]
            th = through[rows] * np.max(w, axis=1)
            b = np.flatnonzero(th > self.min_weight)
            if len(b):
                r = rows[b]
                d = indirect.cosine_directions(
                    surf.normal[b], sampling.uniform(keys[r], indirect.BOUNCE_DIMENSIONS[0]),
                    sampling.uniform(keys[r], indirect.BOUNCE_DIMENSIONS[1]))
                ng = surf.geometric[b]
                eps = shading.SHADOW_EPSILON * (1.0 + np.max(np.abs(points[r]), axis=1))
                rays = Spawned(parent=r, kind=np.full(len(r), BOUNCE_KIND, np.int8),
                               origins=points[r] + eps[:, None] * ng, directions=d,
                               weight=w[b] * ((dot(d, ng) > 0) if surf.smooth is None else
                                              (dot(d, ng) > 0) * shading.bump_shadowing(
                                                  surf.smooth[b], surf.normal[b], d)
                                              )[:, None], throughput=th[b],
                               keys=sampling.child(keys[r], indirect.BOUNCE_BRANCH),
                               lobe=np.ones(len(r)))
                parts.append((rays, dd[r] + 1, True))
        if not parts:
            return colour
        rays = _join(*(p[0] for p in parts))
        child_dd = np.concatenate([p[1] for p in parts])
        lobe = rays.lobes()
        bounce = lobe > 0                 # sampled from a lobe: may go straight
        groups = self._kind_groups(rays)
        traced = np.ones(len(rays), bool)
        result = TraceResult.empty(len(rays))
        if bounce.any() and getattr(self.field, "name", "") != "flat":
            for tracer, idx in groups:    # straight where allowed, in the scene it sees
                bi = idx[bounce[idx]]
                if not len(bi):
                    continue
                scene_isect = (tracer.intersect if tracer.intersect is not None
                               else intersect)
                ok = ~indirect.startable(self.field, rays.origins[bi])   # left straight
                if not (self.bent_shadows or ok.any()):
                    continue
                line = straight_trace(flat(), rays.origins[bi], rays.directions[bi],
                                      intersect=scene_isect)
                if self.bent_shadows:
                    ends = np.where(
                        (np.asarray(line.status) == shading.HIT)[:, None],
                        np.asarray(line.position, float),
                        indirect.segment_ends(rays.origins[bi], rays.directions[bi],
                                              np.full(len(bi), np.inf), self.bounds))
                    length = np.linalg.norm(ends - rays.origins[bi], axis=1)
                    allowed = np.maximum(self.pixel_angle * dist[rays.parent[bi]],
                                         np.where(np.isfinite(length), length, 0.0)
                                         * lobe[bi] * indirect.bounce_angle(self.samples))
                    ok |= indirect.straight_enough(self.field, rays.origins[bi], ends,
                                                   allowed)
                indirect.merge_results(result, _take_result(line, ok), bi[ok])
                traced[bi[ok]] = False
        geometry = np.asarray(hit.geometry)
        for tracer, idx in groups:       # each kind of ray sees what its visibility lets it
            ti = idx[traced[idx]]
            if len(ti):
                indirect.merge_results(result, tracer.trace_rays(
                    _take(rays, ti), intersect, offset=dist[rays.parent[ti]]), ti)
        for tracer, idx in groups:
            part = result if len(idx) == len(rays) else _take_result(
                result, np.isin(np.arange(len(rays)), idx))
            light = shading.radiance(part, scene, intersect, shadows, tracer, PathState(
                keys=rays.keys[idx], depth=depth + 1, throughput=rays.throughput[idx],
                diffuse_depth=child_dd[idx], distance=dist[rays.parent[idx]],
                origins=rays.origins[idx], directions=rays.directions[idx],
                observer_geometry=geometry[rays.parent[idx]]))
            self._add_lamps(light, rays if len(idx) == len(rays) else _take(rays, idx), part,
                            scene)
            np.add.at(colour, rays.parent[idx], rays.weight[idx] * light)
        return colour

    def _add_lamps(self, light, rays: Spawned, result, scene) -> None:
        """Add to ``light`` (M,3), in place, the lamps with a size that the delta-lobe
        ``rays`` (a mirror's, smooth glass') meet before what ``result`` found
        (:func:`core.render.shading.lamps_seen`; the rough lobes have them by next-event
        estimation instead, so nothing is counted twice). Straight rays only: in a bent
        field no lamp is seen in a mirror (docs/cycles.md)."""
        if rays.delta is None or getattr(self.field, "name", "") != "flat" or not any(
                lt.sampled for lt in scene.lights):
            return
        rows = np.flatnonzero(rays.delta & (rays.kind <= 1))
        if not len(rows):
            return
        status = np.asarray(result.status).reshape(-1)[rows]
        length = np.asarray(result.path_length, float).reshape(-1)[rows]
        tmax = np.where(status == shading.HIT, length, np.inf)
        light[rows] += shading.lamps_seen(scene.lights, rays.origins[rows],
                                          rays.directions[rows], tmax)

    def _kind_groups(self, rays: Spawned):
        """(tracer, row indices) of ``rays`` by the scene their kind sees (reflections
        ``glossy``, refractions ``transmission``, diffuse bounces ``diffuse``): one group
        with ``self`` when no object is hidden from any of them (the path of before)."""
        scenes = {0: self.glossy, 1: self.transmission, BOUNCE_KIND: self.diffuse}
        every = np.arange(len(rays))
        if all(it is None or it is self.intersect for it in scenes.values()):
            return [(self, every)]
        out = []
        for kind, scene in scenes.items():
            sel = np.flatnonzero(rays.kind == kind)
            if not len(sel):
                continue
            tracer = self
            if scene is not None and scene is not self.intersect:
                tracer = copy.copy(self)
                tracer.intersect = scene
            out.append((tracer, sel))
        return out


def _take(rays: Spawned, sel) -> Spawned:
    return Spawned(rays.parent[sel], rays.kind[sel], rays.origins[sel], rays.directions[sel],
                   rays.weight[sel], rays.throughput[sel], rays.keys[sel],
                   None if rays.lobe is None else rays.lobe[sel],
                   None if rays.delta is None else rays.delta[sel])


def _take_surface(surf, idx):
    """The rows ``idx`` of a :class:`core.render.shading.Surface`."""
    return shading.Surface(*(getattr(surf, f)[idx] for f in
                             ("diffuse", "emission", "albedo", "geometric", "normal",
                              "material")),
                           None if surf.base is None else surf.base[idx],
                           None if surf.smooth is None else surf.smooth[idx],
                           None if surf.coat is None else surf.coat.take(idx),
                           None if surf.glossy is None else surf.glossy[idx])


def _join(*parts) -> "Spawned":
    """One Spawned of several, in order."""
    return Spawned(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                     ("parent", "kind", "origins", "directions", "weight", "throughput",
                      "keys")),
                   lobe=(None if all(p.lobe is None for p in parts)
                         else np.concatenate([p.lobes() for p in parts])),
                   delta=(None if all(p.delta is None for p in parts)
                          else np.concatenate([np.zeros(len(p), bool) if p.delta is None
                                               else p.delta for p in parts])))


def _take_result(res, mask):
    """The rows ``mask`` of a TraceResult."""
    return TraceResult(res.position[mask], res.direction[mask], res.momentum[mask],
                       res.status[mask], res.steps[mask], res.hit.take(np.flatnonzero(mask)),
                       res.hamiltonian_error[mask], res.path_length[mask])


def _no_rays() -> Spawned:
    return Spawned(np.zeros(0, np.int64), np.zeros(0, np.int8), np.zeros((0, 3)),
                   np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.uint64))
