"""Heat shimmer that shimmers: the turbulence model, its jitter against the physics
estimate, its cost (issue 9, item 7; docs/physics.md "Heat shimmer")."""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.paths.dual import value, variables
from symplectic_raytracing.core.paths.fields.base import gradient
from symplectic_raytracing.core.paths.intersect import Hits, PlaneIntersector

# the heat_shimmer preset (presets/symplectic_raytracing/heat_shimmer.py)
PRESET = dict(ground_celsius=55.0, air_celsius=25.0, layer_height=0.15,
              turbulence_kelvin=2.0, turbulence_scale=2.7, wind=(3.0, 0.0))
EYE = np.array([1.5, 0.0, 1.0])            # the demo camera, 1 m above the road
PIXEL_480 = 36.0 / 600.0 / 480             # rad per pixel: 600 mm lens, 36 mm sensor, 480 px


def _rng_points(n, seed=0, top=1.5):
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-40, 40, n), rng.uniform(0, 400, n), rng.uniform(-0.05, top, n)]


def test_no_turbulence_is_exactly_the_mean_profile():
    prof = core.paths.profiles.heat_shimmer()
    assert prof.turbulence_kelvin == 0 and len(prof.wave_k) == 0
    assert prof.default_step == pytest.approx(0.9)
    q = _rng_points(200)
    h = q[:, 2]
    t_mean = prof.t_air + prof.dt_ground * np.exp(-h / prof.layer_height)
    np.testing.assert_array_equal(prof(q[:, 0], q[:, 1], q[:, 2], 7.0), 1.0 + prof.k / t_mean)
    assert prof.sin_evaluations == 0


def test_written_out_gradient_matches_generic_dual_arithmetic():
    prof = core.paths.profiles.heat_shimmer(**PRESET)
    q = _rng_points(3000, seed=1)
    for t in (0.0, 1.7, 40.0):
        v1, g1 = gradient(lambda d: prof(*d, t), q)
        v2, g2 = gradient(lambda d: prof.index_generic(*d, t), q)
        # float32 sinusoids: the turbulent part to ~1e-7 of itself
        np.testing.assert_allclose(v1, v2, rtol=0, atol=2e-12)
        scale = np.abs(g2).max()
        assert scale > 1e-5                      # the turbulence is there
        np.testing.assert_allclose(g1, g2, rtol=0, atol=1e-6 * scale)
    # nested duals (second derivatives) take the generic path: its first partials are
    # the written-out gradient's
    inner = variables(q[:5, 0], q[:5, 1], q[:5, 2])
    outer = variables(*inner)
    n = prof(*outer, 0.5)
    first = np.array([value(c) for c in n.parts]).T
    _, g = gradient(lambda d: prof(*d, 0.5), q[:5])
    np.testing.assert_allclose(first, g, rtol=0, atol=1e-6 * np.abs(g).max())


def test_a_point_gets_the_same_index_in_any_batch_to_a_stated_tolerance():
    """Split or parallel traces: BLAS and float32 SIMD sinusoids are not bit-for-bit
    the same across batch sizes; n agrees to 1e-12, its gradient to 1e-8 relative."""
    prof = core.paths.profiles.heat_shimmer(**PRESET)
    q = _rng_points(20000, seed=9, top=0.8)
    n, g = prof.index_and_gradient(*q.T, 1.3)
    scale = np.abs(g[2]).max()
    for a, b in ((0, 1), (3, 4000), (17, 8209), (5000, 20000), (7, 8)):
        n2, g2 = prof.index_and_gradient(*q[a:b].T, 1.3)
        np.testing.assert_allclose(n2, n[a:b], rtol=0, atol=1e-12)
        for i in range(3):
            np.testing.assert_allclose(g2[i], g[i][a:b], rtol=0, atol=1e-8 * scale)


def test_fluctuations_have_the_stated_rms_envelope_and_cutoff():
    prof = core.paths.profiles.heat_shimmer(**PRESET)
    rng = np.random.default_rng(3)
    n = 40000
    xy = np.c_[rng.uniform(-500, 500, n), rng.uniform(-500, 500, n)]
    L = prof.layer_height
    for h, expect in ((0.0, 2.0), (2 * L, 2.0 * math.exp(-1)), (5 * L, 2.0 * math.exp(-2.5) * 0.5)):
        z = np.full(n, h)
        dT = prof.temperature(xy[:, 0], xy[:, 1], z, 0.0) - (prof.t_air + prof.dt_ground * np.exp(-h / L))
        assert np.std(dT) == pytest.approx(expect, rel=0.06)
    # the variance follows the mean excess exp(-h/L) up to 4 L, then fades out by 6 L;
    # above 6 L nothing is evaluated and n is the mean
    before = prof.sin_evaluations
    z = np.full(100, prof.cutoff + 0.01)
    mean = core.paths.profiles.heat_shimmer(**{**PRESET, "turbulence_kelvin": 0.0})
    np.testing.assert_array_equal(prof(xy[:100, 0], xy[:100, 1], z, 3.0), mean(xy[:100, 0], xy[:100, 1], z, 3.0))
    assert prof.sin_evaluations == before
    assert prof.cutoff <= prof.top - prof.ground_z


def test_spectrum_spans_the_stated_sizes_with_kolmogorov_weights():
    prof = core.paths.profiles.heat_shimmer(**PRESET)
    k = prof.wave_k
    lam_h = 2 * np.pi / np.hypot(k[:, 0], k[:, 1])
    lam_z = 2 * np.pi / np.abs(k[:, 2])
    np.testing.assert_allclose([lam_h.min(), lam_h.max()], [2.7, 2.7 * 32], rtol=1e-12)
    np.testing.assert_allclose([lam_z.min(), lam_z.max()], [0.15 / 4, 0.3], rtol=1e-12)
    var = prof.wave_unit ** 2 / 2
    assert var.sum() == pytest.approx(1.0)
    kmag = np.linalg.norm(k, axis=1)
    np.testing.assert_allclose(var / var[0], (kmag / kmag[0]) ** (-2 / 3), rtol=1e-12)
    # directions spread over half a turn, one per sector
    ang = np.sort(np.mod(np.arctan2(k[:, 1], k[:, 0]), np.pi))
    assert np.all(np.floor(ang / (np.pi / len(k))) == np.arange(len(k)))
    # the step resolves the shortest horizontal wavelength (k h = 2 pi / 3)
    assert prof.default_step == pytest.approx(0.9)
    assert core.paths.profiles.heat_shimmer(turbulence_kelvin=1.0, turbulence_scale=0.6).default_step == pytest.approx(0.2)


def test_pattern_is_frozen_and_carried_by_the_wind():
    prof = core.paths.profiles.heat_shimmer(**{**PRESET, "wind": (3.0, -1.0)})
    q = _rng_points(500, seed=4, top=0.6)
    t = 2.5
    a = prof(q[:, 0], q[:, 1], q[:, 2], t)
    b = prof(q[:, 0] - 3.0 * t, q[:, 1] + 1.0 * t, q[:, 2], 0.0)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)
    assert np.abs(a - prof(q[:, 0], q[:, 1], q[:, 2], 0.0)).max() > 1e-7


# ---------------------------------------------------------------- jitter of an edge

def _union(*its):
    def intersect(o, v, tmax):
        hits = its[0](o, v, tmax)
        for it in its[1:]:
            hits = hits.nearest(it(o, v, tmax))
        return hits
    return intersect


def _fan_at_times(prof, elevations, times, wall_y):
    """Hit heights on a wall at y = wall_y for a vertical fan from the camera, at each
    time. Taylor's hypothesis with a crosswind along x and a mean profile uniform in x:
    the field at time t seen from x0 is the field at time 0 seen from x0 - wx t, so all
    times go in one trace (checked against a trace at the time itself below)."""
    assert prof.wind[1] == 0
    d = np.stack([np.zeros_like(elevations), np.cos(elevations), np.sin(elevations)], 1)
    o = np.repeat(EYE[None], len(d), 0)
    O = np.concatenate([o - [prof.wind[0] * t, 0, 0] for t in times])
    Dd = np.tile(d, (len(times), 1))
    scene = _union(PlaneIntersector([0, 0, 1], 0.0, 0), PlaneIntersector([0, 1, 0], wall_y, 1))
    r = core.trace(core.fields.medium(prof, time=0.0), O, Dd, method="strang", intersect=scene)
    z = np.where(r.hit.geometry == 1, r.position[:, 2], np.nan)
    return z.reshape(len(times), len(d)), r, scene


def _mean_path(prof, a, y_end, dtau=0.05):
    q = EYE.astype(float).copy()
    p = prof(q[0:1], q[1:2], q[2:3], 0.0)[0] * np.array([0, math.cos(a), math.sin(a)])
    pts = [q.copy()]
    while q[1] < y_end:
        for half in (0, 1):
            if half:
                q = q + dtau * p
            n, g = prof.index_and_gradient(q[0:1], q[1:2], q[2:3])
            p = p + 0.5 * dtau * n[0] * np.array([g[0][0], g[1][0], g[2][0]])
        pts.append(q.copy())
    return np.array(pts)


def _predicted(mean, turb, path, y_end, times):
    """First-order displacement on the wall: the Jacobi equation along the unperturbed
    ray, dz'' = n0''(z) dz + d(n - n0)/dz (the path integral of the transverse index
    gradient, with the mean layer's lensing)."""
    x, y, z = path.T
    ds = np.linalg.norm(np.diff(path, axis=0), axis=1)
    _, g0 = mean.index_and_gradient(x, y, z)
    e = np.exp(-(z - mean.ground_z) / mean.layer_height)
    T = mean.t_air + mean.dt_ground * e
    T1 = -mean.dt_ground * e / mean.layer_height
    T2 = mean.dt_ground * e / mean.layer_height ** 2
    n_zz = -mean.k * (T2 / T ** 2 - 2 * T1 ** 2 / T ** 3)
    src = np.array([turb.index_and_gradient(x, y, z, t)[1][2] - g0[2] for t in times])
    dz = np.zeros(len(times))
    v = np.zeros(len(times))
    for k in range(len(ds)):                 # semi-implicit Euler, all times at once
        v += (n_zz[k] * dz + src[:, k]) * ds[k]
        dz += v * ds[k]
    return dz - v * (y[-1] - y_end)          # back onto the plane y = y_end


def test_time_shift_trick_equals_tracing_at_the_time():
    turb = core.paths.profiles.heat_shimmer(**PRESET)
    elev = np.radians([-0.15, -0.1])
    z, _, scene = _fan_at_times(turb, elev, [0.0, 4.0], 300.0)
    d = np.stack([0 * elev, np.cos(elev), np.sin(elev)], 1)
    r = core.trace(core.fields.medium(turb, time=4.0), np.repeat(EYE[None], 2, 0), d,
                   method="strang", intersect=scene)
    # equal up to the float32 rounding of the phases (1e-7 of the turbulent index)
    np.testing.assert_allclose(r.position[:, 2], z[1], rtol=0, atol=1e-7)


def test_distant_edge_jitters_as_the_path_integral_predicts():
    """A fan of rays grazing over the hot road to a wall (a distant edge) 300 m away,
    traced at 80 times over 240 s, against the first-order estimate (Jacobi equation
    along the unperturbed ray). Where the ray stays above 4 L (weak fluctuations) the
    two time series agree (correlation > 0.85, rms within 25 %); lower, the ray is
    displaced by more than the shortest vertical wavelength (3.75 cm) inside the layer,
    the first-order estimate keeps only the size (rms within 2.5x per ray, 1.5x over
    the fan). Rays into the layer jitter by more than 0.8 px rms in the demo's 480-pixel
    image."""
    mean = core.paths.profiles.heat_shimmer(**{**PRESET, "turbulence_kelvin": 0.0})
    turb = core.paths.profiles.heat_shimmer(**PRESET)
    wall = 300.0
    elev = np.radians(np.linspace(-0.2, -0.05, 7))
    times = np.linspace(0.0, 240.0, 80)
    z0 = _fan_at_times(mean, elev, [0.0], wall)[0][0]
    zt = _fan_at_times(turb, elev, times, wall)[0]
    assert np.all(np.isfinite(zt))
    meas, pred, weak = [], [], []
    for i, a in enumerate(elev):
        path = _mean_path(mean, a, wall)
        assert abs(path[-1, 2] - z0[i]) < 2e-3          # the same unperturbed ray
        p = _predicted(mean, turb, path, wall, times)
        m = zt[:, i] - z0[i]
        meas.append(np.std(m) / wall)
        pred.append(np.std(p) / wall)
        if path[:, 2].min() > 4 * mean.layer_height:
            weak.append(i)
            assert np.corrcoef(m, p)[0, 1] > 0.85, (i, np.corrcoef(m, p)[0, 1])
    meas, pred = np.array(meas), np.array(pred)
    ratio = meas / pred
    assert len(weak) >= 2
    assert np.all(np.abs(np.log(ratio[weak])) < np.log(1.25)), ratio
    assert np.all(np.abs(np.log(ratio)) < np.log(2.5)), ratio
    assert 1 / 1.5 < np.sqrt(np.mean(meas ** 2) / np.mean(pred ** 2)) < 1.5
    # visible: the rays that dip below 4 L (into the fluctuations) jitter by > 0.8 px rms
    deep = np.array([i not in weak for i in range(len(elev))])
    assert np.all(meas[deep] > 0.8 * PIXEL_480) and np.mean(meas) > 0.6 * PIXEL_480, meas / PIXEL_480


def _cost_rays(width=96, height=54):
    """The demo camera's pixel directions (600 mm, 36 mm sensor, 0.3 deg down), over the
    ground and a wall 800 m away."""
    pitch = math.radians(-0.3)
    f = 600.0 / 36.0 * width
    u, v = np.meshgrid(np.arange(width) - (width - 1) / 2, np.arange(height) - (height - 1) / 2)
    fwd = np.array([0.0, math.cos(pitch), math.sin(pitch)])
    up = np.array([0.0, -math.sin(pitch), math.cos(pitch)])
    d = fwd * f + u.reshape(-1, 1) * np.array([1.0, 0, 0]) + v.reshape(-1, 1) * up
    d /= np.linalg.norm(d, axis=1)[:, None]
    scene = _union(PlaneIntersector([0, 0, 1], 0.0, 0), PlaneIntersector([0, 1, 0], 800.0, 1))
    return np.repeat(EYE[None], len(d), 0), d, scene


def test_turbulence_costs_steps_only_where_its_waves_are_and_few_sinusoids():
    """Layered steps (issue 9): still air doubles its step every 2 order ln2 L of height;
    with turbulence the waves below the cutoff (6 L) keep the step that resolves the
    shortest one (2.7 m), and above it the layers are those of still air. Rays that stay
    above the cutoff take the same steps either way. 12 waves give 12 float32 sines per
    value and 12 sines + 12 cosines per gradient, only below the cutoff, and a step's
    closing force is the next step's opening one: counted here, per ray-step below the
    cutoff at most 24 + 12 / H_EVERY + the refills' and exits' share."""
    still = core.paths.profiles.heat_shimmer(**{**PRESET, "turbulence_kelvin": 0.0})
    turb = core.paths.profiles.heat_shimmer(**PRESET)
    assert turb.default_step == still.default_step
    L = turb.layer_height
    h = np.array([0.0, 2.0, 2.9, 4.0, 5.9, 6.1, 8.4, 11.0]) * L
    np.testing.assert_array_equal(still.step_layer(h, 2), [0, 0, 1, 1, 2, 2, 3, 3])
    np.testing.assert_array_equal(turb.step_layer(h, 2), [0, 0, 0, 0, 0, 2, 3, 3])
    np.testing.assert_array_equal(still.step_layer(h, 4), [0, 0, 0, 0, 1, 1, 1, 1])
    # a descending ray does not reach into a finer layer with a long step
    z = np.full(3, 8.4 * L)
    f = turb.step_factor(z, np.array([0.0, -0.01, -0.25]) * turb.default_step, 2)
    np.testing.assert_array_equal(f, [8.0, 4.0, 1.0])
    o, d, scene = _cost_rays()
    r0 = core.trace(core.fields.medium(still, time=1.0), o, d, method="strang", intersect=scene)
    before = turb.sin_evaluations
    r = core.trace(core.fields.medium(turb, time=1.0), o, d, method="strang", intersect=scene)
    up = d[:, 2] > 0.001                       # never below the camera's 6.7 L
    assert up.sum() > 100
    np.testing.assert_array_equal(r.steps[up], r0.steps[up])
    down = ~up
    assert r.steps[down].mean() > 1.3 * r0.steps[down].mean()     # the waves are resolved
    per_ray_step = (turb.sin_evaluations - before) / r.steps[down].sum()
    assert 12 <= per_ray_step <= 36, per_ray_step


@pytest.mark.parametrize("kelvin, fewer", [(0.0, 0.6), (2.0, 0.85)])
def test_layered_steps_are_as_accurate_as_one_step_everywhere(kelvin, fewer):
    """Issue 9: the layered steps take fewer steps than one step everywhere (still air:
    0.4x here; turbulence 0.8x: its waves keep their step) at no loss of accuracy: hit points and sky directions of the demo camera's rays
    (ground, a wall 800 m away, rays that leave upwards) against yoshida4 at an eighth
    of the step, in pixels of the 960-pixel-wide demo."""
    prof = core.paths.profiles.heat_shimmer(**{**PRESET, "turbulence_kelvin": kelvin})
    o, d, _ = _cost_rays(64, 36)
    ground, wall = PlaneIntersector([0, 0, 1], 0.0, 0), PlaneIntersector([0, 1, 0], 800.0, 1)

    def scene(origins, vectors, tmax):       # the ground and a wall 1.2 m high
        hw = wall(origins, vectors, tmax)
        tall = hw.hit & (origins[:, 2] + hw.t * vectors[:, 2] > 1.2)
        hw.put(np.flatnonzero(tall), Hits.misses(int(tall.sum())))
        return ground(origins, vectors, tmax).nearest(hw)

    scene_box = np.array([[-100.0, -10.0, 0.0], [100.0, 800.0, 1.2]])
    px = PIXEL_480 / 2

    def trace(layered, **kw):
        field = core.fields.medium(prof, time=1.0)
        if not layered:
            field.step_factor = None
        return core.trace(field, o, d, intersect=scene, **kw)

    ref = trace(False, method="yoshida4", step=prof.default_step / 8, max_steps=100000)
    errors, steps = {}, {}
    for layered in (False, True):
        r = trace(layered, method="strang", bounds=scene_box)
        assert np.array_equal(r.status, ref.status)
        hit = r.status == Status.HIT
        dist = np.linalg.norm(ref.position[hit] - EYE, axis=1)
        e_hit = np.linalg.norm(r.position[hit] - ref.position[hit], axis=1) / dist / px
        esc = r.status == Status.ESCAPED
        e_sky = np.linalg.norm(r.direction[esc] - ref.direction[esc], axis=1) / px
        assert esc.sum() > 100 and hit.sum() > 100
        errors[layered] = (np.percentile(e_hit, 99), e_sky.max())
        steps[layered] = r.steps.mean()
    assert steps[True] < fewer * steps[False], steps
    assert errors[True][0] <= 1.1 * errors[False][0] + 0.01, errors
    assert errors[True][1] <= 1.1 * errors[False][1] + 0.01, errors


# ---------------------------------------------------------------- the animated demo

def _run_script(tmp_path, *args):
    import os
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender")   # its own user folders
    return subprocess.run([sys.executable, os.path.join(root, "scripts", "render.py"), *args],
                          capture_output=True, text=True, timeout=300, env=env, cwd=str(tmp_path))


@pytest.mark.slow
@pytest.mark.bpy
def test_render_script_writes_a_numbered_sequence_that_shimmers(tmp_path):
    pytest.importorskip("bpy")
    proc = _run_script(tmp_path, "--preset", "heat_shimmer", "--resolution", "48", "27",
                       "--frames", "1", "13", "--frame-step", "12", "--output", "seq/hs.png")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heat_shimmer frame 1: 48x27" in proc.stdout
    assert "heat_shimmer frame 13: 48x27" in proc.stdout
    a, b = (tmp_path / "seq" / "hs_0001.png"), (tmp_path / "seq" / "hs_0013.png")
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == ["hs_0001.png", "hs_0013.png"]
    for p in (a, b):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert a.read_bytes() != b.read_bytes()     # half a second later the road has moved
    proc = _run_script(tmp_path, "--preset", "heat_shimmer", "--frames", "1", "3")
    assert proc.returncode == 2 and "--frames needs --output" in proc.stderr
