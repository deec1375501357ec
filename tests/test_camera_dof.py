"""Depth of field in the camera model (core.render.camera), as Cycles defines it.

Formulas (see core/render/camera.py): aperture radius A = lens[mm] 1e-3 / (2 fstop) scene units
(orthographic: 1 / (2 fstop)); a lens point in the camera's x/y plane; the ray goes
through the pixel's point on the focal plane at depth f. A point at depth d is blurred
over a disk of radius A |1/d - 1/f| on the view plane at distance 1, i.e.
A |1/d - 1/f| / pix pixels (orthographic: A |d - f| / f / pix).
"""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.render.camera import CameraModel


def euler_matrix(rx, ry, rz, location=(0.0, 0.0, 0.0)):
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    rot_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rot_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rot_z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rot_z @ rot_y @ rot_x
    m[:3, 3] = location
    return m


POSE = euler_matrix(0.4, -0.3, 1.1, location=(1.0, -2.0, 0.5))


def camera(**kw):
    base = dict(resolution_x=12, resolution_y=9, matrix_world=POSE, lens=85.0,
                use_dof=True, aperture_fstop=1.8, focus_distance=3.7)
    base.update(kw)
    return CameraModel(**base)


def focal_points(cam, px, py):
    """World points where the pinhole ray of each raster position meets the focal plane
    (perspective: f (x, y, -1); orthographic: (x, y, -f) in camera space)."""
    x, y = cam.camera_points(px, py)
    f = cam.focal_distance
    if cam.type == "ORTHO":
        local = np.stack([x, y, np.full(x.shape, -f)], axis=1)
    else:
        local = np.stack([x * f, y * f, np.full(x.shape, -f)], axis=1)
    return local @ cam.rotation.T + cam.location


def at_depth(cam, origins, directions, depth):
    """Points of the rays at ``depth`` along the view axis from the camera plane."""
    forward = -cam.rotation[:, 2]
    t = (depth - (origins - cam.location) @ forward) / (directions @ forward)
    return origins + t[:, None] * directions


# --------------------------------------------------------------------------- (a) no DOF

@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
@pytest.mark.parametrize("samples", [1, 5])
def test_without_dof_the_rays_are_the_pinhole_rays_bit_for_bit(kind, samples):
    pinhole = CameraModel(resolution_x=12, resolution_y=9, matrix_world=POSE, type=kind)
    reference = pinhole.rays(samples, 11)
    for off in (dict(use_dof=False, aperture_fstop=0.7, aperture_blades=6),
                dict(use_dof=True, aperture_fstop=math.inf)):
        cam = CameraModel(resolution_x=12, resolution_y=9, matrix_world=POSE, type=kind,
                          focus_distance=2.0, **off)
        assert not cam.has_dof and cam.aperture_size == 0.0
        origins, directions = cam.rays(samples, 11)
        assert np.array_equal(origins, reference[0])
        assert np.array_equal(directions, reference[1])


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_a_huge_f_stop_gives_the_pinhole_rays(kind):
    pinhole = camera(type=kind, use_dof=False)
    cam = camera(type=kind, aperture_fstop=1e9)
    assert cam.has_dof and 0.0 < cam.aperture_size < 1e-9
    origins, directions = cam.rays(4, 3)
    ref_origins, ref_directions = pinhole.rays(4, 3)
    np.testing.assert_allclose(origins, ref_origins, atol=1e-9, rtol=0)
    np.testing.assert_allclose(directions, ref_directions, atol=1e-9, rtol=0)
    # ... while a real aperture moves them
    origins, directions = camera(type=kind).rays(4, 3)
    assert np.abs(directions - ref_directions).max() > 1e-4


def test_aperture_size_is_cycles():
    # intern/cycles/blender/camera.cpp: (lens * 1e-3) / (2 fstop); ortho 1 / (2 fstop)
    assert camera(lens=50.0, aperture_fstop=2.0).aperture_size == pytest.approx(0.0125)
    assert camera(lens=85.0, aperture_fstop=1.4).aperture_size == pytest.approx(
        0.085 / 2.8)
    assert camera(type="ORTHO", aperture_fstop=4.0).aperture_size == pytest.approx(0.125)
    assert camera(aperture_fstop=0.0).aperture_size == pytest.approx(0.085 / 2e-5)
    assert camera(use_dof=False).aperture_size == 0.0
    assert camera(focus_distance=0.0).focal_distance == 1e-5


@pytest.mark.parametrize("bad", [dict(aperture_fstop=-1.0), dict(aperture_fstop=math.nan),
                                 dict(aperture_blades=17), dict(aperture_blades=2.5),
                                 dict(aperture_ratio=0.0), dict(focus_distance=-0.1),
                                 dict(focus_distance=math.inf), dict(use_dof=1),
                                 dict(aperture_rotation=math.inf)])
def test_dof_settings_are_validated(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        camera(**bad)


def test_lens_samples_are_deterministic_and_their_own_stream():
    cam = camera()
    a = cam.lens_samples(16, 5)
    assert a.shape == (cam.width * cam.height * 16, 2)
    assert np.array_equal(a, cam.lens_samples(16, 5))
    assert not np.array_equal(a, cam.lens_samples(16, 6))
    assert a.min() >= 0.0 and a.max() < 1.0
    # the pixel jitter does not depend on DOF and is not the lens stream
    px, py = cam.raster_positions(16, 5)
    pinhole = camera(use_dof=False).raster_positions(16, 5)
    assert np.array_equal(px, pinhole[0]) and np.array_equal(py, pinhole[1])
    jitter_u = (px - np.floor(px))
    assert abs(np.corrcoef(jitter_u, a[:, 0])[0, 1]) < 0.05
    assert abs(np.corrcoef(jitter_u, a[:, 1])[0, 1]) < 0.05
    # stratified: each pixel's u values fall one per 1/S stratum
    u = a[:, 0].reshape(-1, 16)
    assert np.all(np.sort(np.floor(u * 16), axis=1) == np.arange(16))


# --------------------------------------------------------------------------- (b) geometry

@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_the_rays_of_one_pixel_meet_on_the_focal_plane(kind):
    cam = camera(type=kind, aperture_fstop=1.2 if kind == "PERSP" else 8.0)
    n = 400
    k = 4 * cam.width + 9                         # pixel (9, 4)
    px = np.full(n, k % cam.width + 0.5)
    py = np.full(n, k // cam.width + 0.5)
    lens = cam.lens_samples(n, 2)[:n]
    origins, directions = cam.rays_at(px, py, lens)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, rtol=1e-14)
    forward = -cam.rotation[:, 2]
    meet = at_depth(cam, origins, directions, cam.focal_distance)
    np.testing.assert_allclose(meet, focal_points(cam, px[:1], py[:1]).repeat(n, 0),
                               atol=1e-12, rtol=0)
    offsets = (origins - cam.location) @ cam.rotation        # camera-space origins
    if kind == "PERSP":
        np.testing.assert_allclose(offsets[:, 2], 0.0, atol=1e-14)   # the lens plane
        spread = np.linalg.norm(offsets[:, :2], axis=1)
        assert spread.max() <= cam.aperture_size * (1 + 1e-12)
        assert spread.max() > 0.95 * cam.aperture_size
    else:
        # orthographic: rays start on the near clipping plane
        np.testing.assert_allclose(offsets[:, 2], -cam.clip_start, atol=1e-14)
    # and the rays really differ: they only meet at the focal plane
    assert np.linalg.norm(at_depth(cam, origins, directions, 2 * cam.focal_distance)
                          - meet, axis=1).max() > 0.5 * cam.aperture_size
    assert np.all(directions @ forward > 0)


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_every_sample_goes_through_its_raster_positions_focal_point(kind):
    cam = camera(type=kind, aperture_blades=5)
    origins, directions = cam.rays(6, 9)
    px, py = cam.raster_positions(6, 9)
    np.testing.assert_allclose(at_depth(cam, origins, directions, cam.focal_distance),
                               focal_points(cam, px, py), atol=1e-12, rtol=0)


def polar(points, radius):
    r = np.linalg.norm(points, axis=1) / radius
    return r, np.arctan2(points[:, 1], points[:, 0])


def test_lens_samples_fill_the_aperture_disk():
    cam = camera(lens=50.0, aperture_fstop=2.0, resolution_x=40, resolution_y=25)
    a = cam.aperture_size
    assert a == pytest.approx(0.0125)
    points = cam.aperture_points(cam.lens_samples(16, 1))          # 16 000 points
    r, phi = polar(points, a)
    assert r.max() <= 1 + 1e-12 and r.max() > 0.999
    assert r.mean() == pytest.approx(2 / 3, abs=2e-3)               # uniform disk: 2/3
    assert (r ** 2).mean() == pytest.approx(0.5, abs=2e-3)           # and 1/2
    for sector in range(8):                                          # every direction
        share = np.mean(np.floor((phi + np.pi) / (np.pi / 4)) == sector)
        assert share == pytest.approx(1 / 8, abs=0.01)
    # stratified per pixel: each pixel's 16 points have a mean r^2 close to 1/2,
    # far closer than 16 independent points would (standard deviation 0.072)
    per_pixel = (r ** 2).reshape(-1, 16).mean(axis=1)
    assert np.std(per_pixel - 0.5) < 0.03


@pytest.mark.parametrize("blades, rotation", [(6, 0.3), (5, -1.0), (3, 0.0)])
def test_lens_samples_fill_the_polygon(blades, rotation):
    cam = camera(aperture_blades=blades, aperture_rotation=rotation,
                 resolution_x=60, resolution_y=50)
    a = cam.aperture_size
    points = cam.aperture_points(cam.lens_samples(15, 4)) / a      # 45 000 points
    # corners on the unit circle at rotation + (2k + 1) pi / N: edge normals at
    # rotation + 2 pi k / N, apothem cos(pi / N)
    normals = rotation + 2 * np.pi * np.arange(blades) / blades
    normals = np.stack([np.cos(normals), np.sin(normals)], axis=1)
    support = points @ normals.T
    apothem = math.cos(math.pi / blades)
    assert support.max() <= apothem + 1e-12                         # inside every edge
    assert np.all(support.max(axis=0) > apothem - 0.01)             # reaching each edge
    corners = rotation + (2 * np.arange(blades) + 1) * np.pi / blades
    corners = np.stack([np.cos(corners), np.sin(corners)], axis=1)
    nearest = np.linalg.norm(points[:, None, :] - corners[None], axis=2).min(axis=0)
    assert nearest.max() < 0.05                                     # reaching each corner
    # uniform over the polygon: E|p|^2 = (2 + cos(2 pi / N)) / 6 (R = 1)
    assert (points ** 2).sum(axis=1).mean() == pytest.approx(
        (2 + math.cos(2 * math.pi / blades)) / 6, abs=3.5e-3)     # 3.5 sigma
    # equal shares in the N triangles (centre, corner k, corner k + 1)
    sector = np.floor(np.mod(np.arctan2(points[:, 1], points[:, 0])
                             - (rotation + np.pi / blades), 2 * np.pi)
                      / (2 * np.pi / blades))
    shares = np.bincount(sector.astype(int), minlength=blades) / len(points)
    np.testing.assert_allclose(shares, 1 / blades, atol=0.01)


def test_anamorphic_ratio_squeezes_x():
    cam = camera(aperture_ratio=2.0, resolution_x=40, resolution_y=25)
    points = cam.aperture_points(cam.lens_samples(8, 0)) / cam.aperture_size
    assert np.abs(points[:, 0]).max() == pytest.approx(0.5, abs=2e-3)
    assert np.abs(points[:, 1]).max() == pytest.approx(1.0, abs=2e-3)
    assert (points[:, 0] ** 2 / 0.25 + points[:, 1] ** 2).max() <= 1 + 1e-12


def test_concentric_mapping_matches_cycles_at_known_points():
    # sample_uniform_disk: the middle of each side of the square is on the circle,
    # the corner (1, 1) goes to 45 degrees, a ring of the square is a ring of the disk
    cam = camera(aperture_fstop=0.5, lens=1000.0)                    # A = 1
    assert cam.aperture_size == pytest.approx(1.0)
    uv = np.array([[1.0, 0.5], [0.0, 0.5], [0.5, 1.0], [0.5, 0.0], [1.0, 1.0],
                   [0.75, 0.6], [0.5, 0.5]])
    p = cam.aperture_points(uv)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(p[:6], [[1, 0], [-1, 0], [0, 1], [0, -1], [s, s],
                                       [0.5 * math.cos(math.pi / 10),
                                        0.5 * math.sin(math.pi / 10)]], atol=1e-15)
    np.testing.assert_array_equal(p[6], [0.0, 0.0])


# --------------------------------------------------------------------------- (c) blur

class HalfPlanes:
    """The plane z = -depth (camera space = world space here): primitive 0 (white) where
    x < edge, primitive 1 (black) elsewhere."""

    def __init__(self, depth, edge=0.0):
        self.plane = core.paths.intersect.PlaneIntersector(normal=[0, 0, 1], offset=-depth)
        self.edge = edge

    def __call__(self, origins, vectors, tmax):
        hits = self.plane(origins, vectors, tmax)
        ok = hits.geometry >= 0
        x = origins[ok, 0] + hits.t[ok] * vectors[ok, 0]
        hits.primitive[ok] = np.where(x < self.edge, 0, 1)
        return hits


EDGE_SCENE = core.render.shading.ShadingScene(
    materials=[core.render.shading.Material(name="white", base_color=(0, 0, 0), emission=(1, 1, 1)),
               core.render.shading.Material(name="black", base_color=(0, 0, 0))],
    triangle_material=[0, 1], world=core.render.shading.World(color=(0, 0, 0)))


def render_edge(cam, depth, samples, seed=0):
    """Mean over rows of a rendered vertical black/white edge at ``depth`` (flat space)."""
    intersect = HalfPlanes(depth)
    origins, directions = cam.rays(samples, seed)
    result = core.trace(core.fields.flat(), origins, directions, intersect=intersect)
    assert np.all(result.status == core.Status.HIT)
    rgba = core.render.shading.shade(result, EDGE_SCENE, intersect, shadows=False)
    image = rgba[:, 0].reshape(cam.height, cam.width, samples).mean(axis=2)
    return image.mean(axis=0)


def blur_radius(profile):
    """The blur radius (pixels) of a rendered edge profile, model-free.

    Pixel i averages the edge over its width: its value is P(Z < x_edge - x_i) with
    Z = U + L (U uniform over the pixel, L the lens's spread, a uniform disk of radius R
    projected on x, variance R^2 / 4). The differences of neighbouring pixels are a
    unit-bin histogram of Z, whose variance is Var(Z) + 1/12 (Sheppard), so
    R = 2 sqrt(variance - 1/6).
    """
    lsf = profile[:-1] - profile[1:]
    x = np.arange(len(lsf), dtype=float)
    mean = (lsf * x).sum() / lsf.sum()
    variance = (lsf * (x - mean) ** 2).sum() / lsf.sum()
    return 2.0 * math.sqrt(variance - 1.0 / 6.0)


def ten_ninety(profile):
    """10 %-90 % rise width in pixels (linear interpolation)."""
    x = np.arange(len(profile)) + 0.5
    falling = profile[::-1]
    return np.interp(0.1, falling, x[::-1]) - np.interp(0.9, falling, x[::-1])


# a uniform disk's edge: 10-90 % width = 2 t R, 1/pi (acos t - t sqrt(1 - t^2)) = 0.1
DISK_TEN_NINETY = 2 * 0.687049


@pytest.mark.parametrize("depth, focus", [(2.5, 1.0), (0.6, 1.5)],
                         ids=["behind-focus", "in-front-of-focus"])
def test_defocused_edge_blur_is_the_circle_of_confusion(depth, focus):
    # 100 mm f/1: A = 0.05; 160 px over a 36 mm sensor: pix = 36 / 100 / 160
    cam = CameraModel(resolution_x=160, resolution_y=4, lens=100.0, use_dof=True,
                      aperture_fstop=1.0, focus_distance=focus)
    pix = 36.0 / 100.0 / 160.0
    assert cam.pixel_angle() == pytest.approx(pix)
    expected = 0.05 * abs(1 / depth - 1 / focus) / pix          # 13.3 px / 22.2 px
    assert cam.circle_of_confusion(depth) == pytest.approx(expected)
    profile = render_edge(cam, depth, samples=256)
    measured = blur_radius(profile)
    assert measured == pytest.approx(expected, rel=0.03)
    assert ten_ninety(profile) == pytest.approx(DISK_TEN_NINETY * expected, rel=0.05)
    # in focus the same edge is sharp: one pixel of box filter only
    sharp = render_edge(CameraModel(resolution_x=160, resolution_y=4, lens=100.0,
                                    use_dof=True, aperture_fstop=1.0,
                                    focus_distance=depth), depth, samples=64)
    assert np.count_nonzero((sharp > 0.01) & (sharp < 0.99)) <= 1


def test_orthographic_defocus_blur():
    # A = 1 / (2 * 8); 96 px over ortho_scale 1; d = 2, f = 1: A |d - f| / f = 6 px
    cam = CameraModel(type="ORTHO", ortho_scale=1.0, resolution_x=96, resolution_y=4,
                      use_dof=True, aperture_fstop=8.0, focus_distance=1.0)
    expected = (1 / 16) * 1.0 / 1.0 / (1 / 96)
    assert cam.circle_of_confusion(2.0) == pytest.approx(expected)
    measured = blur_radius(render_edge(cam, 2.0, samples=256))
    assert measured == pytest.approx(expected, rel=0.03)


def test_blades_blur_a_polygon():
    # a hexagon's x-projection: with corners on +-x (rotation 0 puts corners at 30
    # degrees + 60 k; edge normals along x) its x extent is the apothem R cos(30 deg)
    cam = CameraModel(resolution_x=160, resolution_y=4, lens=100.0, use_dof=True,
                      aperture_fstop=1.0, focus_distance=1.0, aperture_blades=6)
    radius = cam.circle_of_confusion(2.5)
    profile = render_edge(cam, 2.5, samples=192)
    inside = np.nonzero((profile > 1e-3) & (profile < 1 - 1e-3))[0]
    width = inside[-1] - inside[0] + 1
    assert width == pytest.approx(2 * radius * math.cos(math.pi / 6), abs=2.0)
    # its variance: x of a uniform hexagon with edge normals along x
    lsf = profile[:-1] - profile[1:]
    x = np.arange(len(lsf), dtype=float)
    mean = (lsf * x).sum() / lsf.sum()
    variance = (lsf * (x - mean) ** 2).sum() / lsf.sum() - 1 / 6
    # E[x^2] over a regular hexagon (circumradius R) = 5 R^2 / 24 (either axis)
    assert variance == pytest.approx(5 * radius ** 2 / 24, rel=0.05)


# --------------------------------------------------------------------------- (d) bpy

@pytest.fixture
def bpy_camera():
    bpy = pytest.importorskip("bpy")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    data = bpy.data.cameras.new("DofCamera")
    cam = bpy.data.objects.new("DofCamera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (0.7, -4.3, 1.4)
    cam.rotation_euler = (1.2, 0.15, 0.5)
    cam.scale = (2.0, 0.5, 1.5)                 # Cycles clears the scale
    scene.render.resolution_x = 64
    scene.render.resolution_y = 48
    yield bpy, scene, cam
    bpy.ops.wm.read_homefile(use_empty=True)


@pytest.mark.bpy
def test_from_blender_reads_the_aperture(bpy_camera):
    bpy, scene, cam = bpy_camera
    model = CameraModel.from_blender(cam, scene)
    assert not model.use_dof and not model.has_dof          # Blender's default: off
    dof = cam.data.dof
    dof.use_dof = True
    dof.aperture_fstop = 2.0
    dof.aperture_blades = 7
    dof.aperture_rotation = 0.4
    dof.aperture_ratio = 1.3
    dof.focus_distance = 4.2
    cam.data.lens = 85.0
    scene.unit_settings.system = 'METRIC'
    scene.unit_settings.scale_length = 0.01     # Cycles ignores the unit scale here
    bpy.context.view_layer.update()
    model = CameraModel.from_blender(cam, scene)
    assert model.has_dof and model.aperture_polygon
    assert model.aperture_size == pytest.approx(0.085 / 4.0, rel=1e-6)
    assert model.aperture_blades == 7
    assert model.aperture_rotation == pytest.approx(0.4, rel=1e-6)
    assert model.aperture_ratio == pytest.approx(1.3, rel=1e-6)
    assert model.focus_distance == pytest.approx(4.2, rel=1e-6)
    cam.data.type = 'ORTHO'
    assert CameraModel.from_blender(cam, scene).aperture_size == pytest.approx(0.25)


@pytest.mark.bpy
def test_from_blender_focuses_on_the_focus_object(bpy_camera):
    from mathutils import Vector

    bpy, scene, cam = bpy_camera
    target = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(target)
    target.location = (2.0, 3.0, -0.5)
    cam.data.dof.use_dof = True
    cam.data.dof.focus_distance = 99.0           # ignored once there is a focus object
    cam.data.dof.focus_object = target
    bpy.context.view_layer.update()
    # Cycles' blender_camera_focal_distance: |dot(view axis, camera - target)|
    matrix = cam.matrix_world.normalized()
    axis = Vector(matrix.col[2][:3]).normalized()
    expected = abs(axis.dot(matrix.translation - target.matrix_world.translation))
    model = CameraModel.from_blender(cam, scene)
    assert model.focus_distance == pytest.approx(expected, rel=1e-6)
    assert model.focus_distance < (matrix.translation - target.location).length - 0.1
    # the target's point projects on the focal plane: its pixel's rays all meet there
    forward = -model.rotation[:, 2]
    point = np.array(target.matrix_world.translation)
    assert (point - model.location) @ forward == pytest.approx(model.focus_distance)
    # the depsgraph-evaluated camera (the render operator's) reads the same
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = CameraModel.from_blender(cam.evaluated_get(depsgraph), scene)
    assert evaluated.focus_distance == pytest.approx(expected, rel=1e-6)
    # a parented target: its world location counts, not its local one
    parent = bpy.data.objects.new("Parent", None)
    scene.collection.objects.link(parent)
    parent.location = (0.0, 5.0, 1.0)
    target.parent = parent
    bpy.context.view_layer.update()
    expected = abs(axis.dot(matrix.translation - target.matrix_world.translation))
    assert CameraModel.from_blender(cam, scene).focus_distance == pytest.approx(
        expected, rel=1e-6)


@pytest.mark.bpy
def test_from_blender_focuses_on_a_bone(bpy_camera):
    from mathutils import Vector

    bpy, scene, cam = bpy_camera
    arm_data = bpy.data.armatures.new("Rig")
    rig = bpy.data.objects.new("Rig", arm_data)
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode='EDIT')
    bone = arm_data.edit_bones.new("Head")
    bone.head, bone.tail = (0.5, 2.0, 0.3), (0.5, 2.0, 1.3)
    bpy.ops.object.mode_set(mode='OBJECT')
    rig.location = (1.0, 1.0, 0.0)
    cam.data.dof.use_dof = True
    cam.data.dof.focus_object = rig
    cam.data.dof.focus_subtarget = "Head"
    bpy.context.view_layer.update()
    head = rig.matrix_world @ rig.pose.bones["Head"].head
    matrix = cam.matrix_world.normalized()
    axis = Vector(matrix.col[2][:3]).normalized()
    expected = abs(axis.dot(matrix.translation - head))
    model = CameraModel.from_blender(cam, scene)
    assert model.focus_distance == pytest.approx(expected, rel=1e-6)
    assert abs(expected - abs(axis.dot(matrix.translation - rig.location))) > 0.1


def cycles_edge(bpy, path, cam_settings, depth, focus_object=False, unit_scale=1.0,
                samples=256):
    """Cycles' render (box filter of one pixel, no bounces) of the same edge: an
    emitting half plane x < 0 at z = -depth seen by a camera at the origin looking
    down -z; returns the mean over rows and the CameraModel read from that camera."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    scene.cycles.pixel_filter_type = 'BOX'
    scene.cycles.filter_width = 1.0
    scene.unit_settings.scale_length = unit_scale
    render = scene.render
    render.resolution_x, render.resolution_y = cam_settings["resolution"]
    render.resolution_percentage = 100
    render.image_settings.file_format = 'OPEN_EXR'
    render.filepath = str(path)
    data = bpy.data.cameras.new("Cam")
    cam = bpy.data.objects.new("Cam", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    data.type = cam_settings.get("type", "PERSP")
    data.lens = cam_settings.get("lens", 50.0)
    data.ortho_scale = cam_settings.get("ortho_scale", 6.0)
    data.dof.use_dof = True
    data.dof.aperture_fstop = cam_settings["fstop"]
    if focus_object:
        target = bpy.data.objects.new("Focus", None)
        scene.collection.objects.link(target)
        target.location = (0.3, -0.2, -cam_settings["focus"])
        data.dof.focus_object = target
    else:
        data.dof.focus_distance = cam_settings["focus"]
    vertices = [(-50, -50, -depth), (0, -50, -depth), (0, 50, -depth), (-50, 50, -depth)]
    mesh = bpy.data.meshes.new("Half")
    mesh.from_pydata(vertices, [], [(0, 1, 2, 3)])
    plane = bpy.data.objects.new("Half", mesh)
    scene.collection.objects.link(plane)
    material = bpy.data.materials.new("Emit")
    nodes = material.node_tree.nodes
    nodes.clear()
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    material.node_tree.links.new(emission.outputs[0], output.inputs[0])
    mesh.materials.append(material)
    world = bpy.data.worlds.new("Black")
    world.node_tree.nodes["Background"].inputs[1].default_value = 0.0
    scene.world = world
    bpy.context.view_layer.update()
    model = CameraModel.from_blender(cam, scene)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(path))
    w, h = render.resolution_x, render.resolution_y
    pixels = np.array(image.pixels[:], dtype=float).reshape(h, w, 4)[:, :, 0]
    bpy.data.images.remove(image)
    return pixels.mean(axis=0), model


@pytest.mark.bpy
@pytest.mark.slow
@pytest.mark.parametrize("settings, depth", [
    (dict(resolution=(160, 4), lens=100.0, fstop=1.0, focus=1.0), 2.5),
    (dict(resolution=(96, 4), type="ORTHO", ortho_scale=1.0, fstop=8.0, focus=1.0), 2.0),
], ids=["perspective", "orthographic"])
def test_cycles_blurs_the_edge_as_the_model(bpy_camera, tmp_path, settings, depth):
    """Cycles' own render of the defocused edge: its blur is the model's circle of
    confusion, the focus object gives the same image as the focus distance, and the
    unit scale changes nothing (Cycles ignores it for the aperture)."""
    bpy = bpy_camera[0]
    profile, model = cycles_edge(bpy, tmp_path / "a.exr", settings, depth)
    expected = model.circle_of_confusion(depth)
    assert blur_radius(profile) == pytest.approx(expected, rel=0.03)
    ours = render_edge(model, depth, samples=256)
    assert blur_radius(ours) == pytest.approx(blur_radius(profile), rel=0.03)
    assert np.abs(ours - profile).max() < 0.05
    focused, by_object = cycles_edge(bpy, tmp_path / "b.exr", settings, depth,
                                     focus_object=True)
    assert by_object.focus_distance == pytest.approx(settings["focus"], rel=1e-6)
    assert np.abs(focused - profile).max() < 1e-3
    scaled, scaled_model = cycles_edge(bpy, tmp_path / "c.exr", settings, depth,
                                       unit_scale=0.01)
    assert scaled_model.aperture_size == model.aperture_size
    assert np.abs(scaled - profile).max() < 1e-3
