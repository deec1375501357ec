"""Object ray visibility (issue 13 item 2): which kinds of ray see which object.

Core tests on tiny analytic scenes (emitters and a mirror, glass of index 1 and an alpha
plane, a point light over a floor) whose pixels are exact: an emitter's colour, a
mirror of white metal (weight 1), glass of index 1 (Fresnel 0, weight 1), the point
light's P / (4 pi d^2) / pi on a white floor.
"""
import pickle

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import intersect as ci
from symplectic_raytracing.core.render.shading import Light, Material, ShadingScene, World
from symplectic_raytracing.pipeline.job import RenderJob
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Frame, Scene

BLACK = World(color=(0, 0, 0), strength=0.0)
RED = Material(name="red", base_color=(0, 0, 0), emission=(1.0, 0.0, 0.0))
BLUE = Material(name="blue", base_color=(0, 0, 0), emission=(0.0, 0.0, 1.0))
MIRROR = Material(name="mirror", base_color=(1, 1, 1), metallic=1.0, roughness=0.0)
CLEAR_GLASS = Material(name="glass", base_color=(1, 1, 1), transmission=1.0, roughness=0.0,
                       ior=1.0)
INVISIBLE = Material(name="cut-out", base_color=(1, 1, 1), alpha=0.0)


class Shapes:
    """Nearest hit of analytic shapes; shape k is geometry k and primitive k (so it has
    material k)."""

    def __init__(self, *shapes):
        self.shapes = shapes

    def __call__(self, origins, vectors, tmax):
        best = ci.Hits.misses(len(origins))
        for k, shape in enumerate(self.shapes):
            h = shape(origins, vectors, tmax)
            h.primitive[h.hit] = k
            h.geometry[h.hit] = k
            best = best.nearest(h)
        return best


def scene_of(*materials, lights=()):
    return ShadingScene(materials=list(materials),
                        triangle_material=np.arange(len(materials), dtype=np.int32),
                        lights=list(lights), world=BLACK)


def visibility(g, **hidden):
    """All of ``g`` geometries visible, except ``ray=[ids]`` hidden from that ray."""
    vis = ci.RayVisibility.everywhere(g)
    for ray, ids in hidden.items():
        getattr(vis, ray)[list(ids)] = False
    return vis


def render(intersect, scene, directions, vis=None, origins=None):
    """Linear RGB of one-sample pixels, straight rays (flat space), rays from the origin."""
    d = np.asarray(directions, float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    o = np.zeros_like(d) if origins is None else np.asarray(origins, float)
    rays = None if vis is None else ci.RayIntersectors.build(intersect, vis)
    camera = intersect if rays is None else rays.camera
    job = RenderJob(Tracing(core.fields.flat(), None, {}), Scene(scene, camera, views=rays), Frame((o, d), len(d), 1, samples=1))
    job.run()
    return job.rgba[:, :3].astype(np.float64), job


# ---------------------------------------------------------------------- intersectors

def test_look_past_sees_what_is_behind_a_hidden_geometry():
    shapes = Shapes(ci.PlaneIntersector((0, 0, 1), 1.0), ci.PlaneIntersector((0, 0, 1), 2.0),
                    ci.PlaneIntersector((0, 0, 1), 3.0))
    o = np.zeros((2, 3))
    v = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    h = ci.LookPast(shapes, [0, 1])(o, v, np.array([np.inf, 2.5]))
    assert list(h.geometry) == [2, -1]            # the second segment ends before z = 3
    assert h.t[0] == pytest.approx(3.0, abs=1e-12)
    all_hidden = ci.LookPast(shapes, [0, 1, 2])(o, v, np.inf)
    assert not all_hidden.hit.any()


def test_ray_intersectors_share_and_cost_nothing_when_all_visible():
    shapes = Shapes(ci.PlaneIntersector((0, 0, 1), 1.0), ci.SphereIntersector((0, 0, 5), 1))
    rays = ci.RayIntersectors.build(shapes, ci.RayVisibility.everywhere(2))
    assert all(rays.of(r) is shapes for r in ci.RAY_TYPES)
    rays = ci.RayIntersectors.build(shapes, visibility(2, camera=[1], shadow=[1], glossy=[0]))
    assert rays.diffuse is shapes and rays.transmission is shapes
    assert rays.camera is rays.shadow and rays.camera is not shapes
    assert list(rays.glossy.hidden) == [0]
    with pytest.raises(ValueError, match="one entry per geometry"):
        ci.RayVisibility(np.ones(2), np.ones(2), np.ones(3), np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="ray must be one of"):
        rays.of("volume")


# -------------------------------------------------------------------- camera, glossy

def _mirror_scene():
    """Ceiling z = 10 (blue), red sphere at (3, 0, 5), a mirror through (3, 0, 0) that
    turns +x into +z. Ray 0 goes +x (mirror, then up into the sphere), ray 1 straight
    at the sphere."""
    shapes = Shapes(ci.PlaneIntersector((0, 0, 1), 10.0),
                    ci.SphereIntersector((3, 0, 5), 1.0),
                    ci.PlaneIntersector((-1, 0, 1), -3.0 / np.sqrt(2)))
    return shapes, scene_of(BLUE, RED, MIRROR), [[1.0, 0, 0], [3.0, 0, 5.0]]


@pytest.mark.parametrize("hidden,want", [
    ({}, ["red", "red"]),
    ({"camera": [1]}, ["red", "blue"]),        # hidden from the camera, seen in the mirror
    ({"glossy": [1]}, ["blue", "red"]),        # seen by the camera, not in the mirror
    ({"camera": [1], "glossy": [1]}, ["blue", "blue"]),
])
def test_camera_and_glossy_visibility(hidden, want):
    shapes, scene, d = _mirror_scene()
    rgb, _ = render(shapes, scene, d, visibility(3, **hidden))
    colours = {"red": [1.0, 0, 0], "blue": [0, 0, 1.0]}
    # float32 image of exact weights (1) and emissions
    np.testing.assert_allclose(rgb, [colours[w] for w in want], atol=1e-6)


def test_all_visible_renders_bit_identically_to_no_visibility():
    shapes, scene, d = _mirror_scene()
    plain, _ = render(shapes, scene, d)
    masked, job = render(shapes, scene, d, ci.RayVisibility.everywhere(3))
    assert np.array_equal(plain, masked)
    assert job.secondary.glossy is shapes and job.shadow_intersect is shapes


# ---------------------------------------------------------- transmission, alpha

@pytest.mark.parametrize("hidden,want", [
    ({}, [1.0, 0, 0]),
    ({"camera": [1]}, [1.0, 0, 0]),          # through glass it is a transmission ray
    ({"transmission": [1]}, [0, 0, 1.0]),
])
def test_transmission_visibility(hidden, want):
    """Up through clear glass (z = 2, index 1: straight on, weight 1) to a red sphere
    at (0, 0, 5) below a blue ceiling."""
    shapes = Shapes(ci.PlaneIntersector((0, 0, 1), 10.0), ci.SphereIntersector((0, 0, 5), 1),
                    ci.PlaneIntersector((0, 0, 1), 2.0))
    rgb, _ = render(shapes, scene_of(BLUE, RED, CLEAR_GLASS), [[0, 0, 1.0]],
                    visibility(3, **hidden))
    np.testing.assert_allclose(rgb[0], want, atol=1e-6)


@pytest.mark.parametrize("hidden,want", [({}, [1.0, 0, 0]), ({"camera": [1]}, [0, 0, 1.0]),
                                         ({"transmission": [1]}, [1.0, 0, 0])])
def test_a_camera_ray_through_an_alpha_surface_stays_a_camera_ray(hidden, want):
    """Cycles keeps the ray's kind through a Transparent BSDF: an alpha-0 plane in front
    of the sphere changes nothing about what the camera sees."""
    shapes = Shapes(ci.PlaneIntersector((0, 0, 1), 10.0), ci.SphereIntersector((0, 0, 5), 1),
                    ci.PlaneIntersector((0, 0, 1), 2.0))
    rgb, _ = render(shapes, scene_of(BLUE, RED, INVISIBLE), [[0, 0, 1.0]],
                    visibility(3, **hidden))
    np.testing.assert_allclose(rgb[0], want, atol=1e-6)


# ----------------------------------------------------------------------------- shadow

@pytest.mark.parametrize("hidden,lit", [({}, False), ({"shadow": [1]}, True),
                                        ({"camera": [1]}, False),
                                        ({"camera": [1], "glossy": [1]}, False)])
def test_shadow_visibility(hidden, lit):
    """A white floor (z = 0) under a point light of 200 W at (0, 0, 4), a ball of radius
    0.5 at (0, 0, 2) between them: the floor's centre is black, or lit with
    P / (4 pi 16) / pi when the ball casts no shadow."""
    shapes = Shapes(ci.PlaneIntersector((0, 0, 1), 0.0), ci.SphereIntersector((0, 0, 2), 0.5))
    white = Material(name="white", base_color=(1, 1, 1))
    scene = scene_of(white, Material(name="black", base_color=(0, 0, 0)),
                     lights=[Light("POINT", (0, 0, 4.0), power=200.0)])
    rgb, job = render(shapes, scene, [[-3.0, 0, -1.0]], visibility(2, **hidden),
                      origins=[[3.0, 0, 1.0]])
    want = 200.0 / (4 * np.pi * 16.0) / np.pi if lit else 0.0
    np.testing.assert_allclose(rgb[0], [want] * 3, rtol=1e-6)   # float32 image
    assert pickle.loads(pickle.dumps(job)).ray_intersectors is not None


def test_the_diffuse_mask_is_exposed_for_a_diffuse_bounce():
    shapes = Shapes(ci.PlaneIntersector((0, 0, 1), 0.0), ci.SphereIntersector((0, 0, 2), 0.5))
    vis = visibility(2, diffuse=[1])
    rays = ci.RayIntersectors.build(shapes, vis)
    job = RenderJob(Tracing(core.fields.flat(), None, {}), Scene(scene_of(RED, BLUE), rays.camera, views=rays), Frame((np.zeros((1, 3)), np.array([[0, 0, 1.0]])), 1, 1, samples=1))
    assert job.secondary.diffuse is rays.diffuse and rays.diffuse is not shapes
    up = np.array([[0, 0, 1.0]])
    h = rays.diffuse(np.array([[0, 0, 0.1]]), up, np.inf)
    assert list(h.geometry) == [-1]                # the ball is not there for it
    assert list(rays.camera(np.array([[0, 0, 0.1]]), up, np.inf).geometry) == [1]


def test_an_embree_scene_of_some_triangles_reports_the_whole_scenes_indices():
    embree = pytest.importorskip("symplectic_raytracing.bridge.embree")
    pytest.importorskip("embreex")
    tri = np.array([[[-1, -1, 1], [1, -1, 1], [0, 1, 1]],       # z = 1, instance 0
                    [[-1, -1, 2], [1, -1, 2], [0, 1, 2]]], float)  # z = 2, instance 1
    back = embree.EmbreeIntersector(tri[1:], geometry=[1], primitive=[1])
    h = back(np.zeros((1, 3)), np.array([[0, 0, 1.0]]), np.inf)
    assert (h.geometry[0], h.primitive[0]) == (1, 1)
    assert h.t[0] == pytest.approx(2.0, rel=1e-6)                 # float32 Embree
    with pytest.raises(ValueError, match="primitive must have one entry per triangle"):
        embree.EmbreeIntersector(tri, primitive=[0])
