"""pipeline/settings.py: scene settings (a plain dict) -> core objects, without bpy."""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.pipeline import settings as st


def base(**changes):
    """A settings dict as settings_from_scene makes it, with the properties' defaults."""
    s = {
        "phenomenon": "BLACK_HOLE", "bh_radius": 1.0, "bh_form": "KERR_SCHILD",
        "bh_influence": 0.0, "profile": "HEAT_SHIMMER", "ground_celsius": 55.0,
        "air_celsius": 25.0, "layer_height": 0.15, "pressure_hpa": 1013.25, "ground_z": 0.0,
        "turbulence_kelvin": 0.0, "turbulence_scale": 0.5, "wind": (1.0, 0.0),
        "mirage_camera_height": 0.0, "expression": "1 + 0.01*exp(-z)",
        "integrator": "AUTO", "step": 0.0, "max_steps": 0, "samples": 1, "seed": 0,
        "image_name": "Symplectic Render", "diagnostics": False,
        "center": (0.0, 0.0, 0.0), "time": 0.0,
    }
    s.update(changes)
    return s


def test_straight_rays_are_the_flat_field():
    assert isinstance(st.build_field(base(phenomenon="NONE")), core.fields.Flat)


@pytest.mark.parametrize("form, cls", [("KERR_SCHILD", core.fields.KerrSchild),
                                       ("ISOTROPIC", core.fields.Isotropic)])
def test_black_hole_form_radius_centre_and_influence(form, cls):
    field = st.build_field(base(bh_radius=2.0, bh_form=form, center=(1.0, 2.0, 3.0),
                                bh_influence=10.0))
    assert isinstance(field, cls)
    assert field.r_g == 2.0
    np.testing.assert_array_equal(field.center, (1.0, 2.0, 3.0))
    assert field.influence_radius == 20.0          # a multiple of r_g


def test_influence_zero_means_the_core_default():
    default = core.fields.schwarzschild(1.5).influence_radius
    assert st.build_field(base(bh_radius=1.5)).influence_radius == default


def test_massless_hole_is_passed_to_core_and_bends_nothing():
    field = st.build_field(base(bh_radius=0.0))
    assert field.r_g == 0.0
    assert isinstance(field.region, core.paths.regions.Nowhere)


def test_too_small_influence_radius_is_a_value_error():
    with pytest.raises(ValueError, match="influence_radius"):
        st.build_field(base(bh_influence=1.0))


def test_heat_shimmer_gets_every_physical_parameter():
    field = st.build_field(base(phenomenon="MEDIUM", ground_celsius=60.0, air_celsius=20.0,
                                layer_height=0.3, pressure_hpa=900.0, ground_z=2.0,
                                turbulence_kelvin=1.5, turbulence_scale=0.7, wind=(2.0, -1.0),
                                seed=5, time=1.25))
    p = field.profile
    assert isinstance(p, core.paths.profiles.HeatShimmer)
    assert (p.ground_celsius, p.air_celsius, p.layer_height, p.pressure_hpa, p.ground_z,
            p.turbulence_kelvin, p.turbulence_scale) == (60.0, 20.0, 0.3, 900.0, 2.0, 1.5, 0.7)
    np.testing.assert_array_equal(p.wind, (2.0, -1.0))
    assert field.time == 1.25


def test_turbulence_follows_its_own_seed_and_the_time_not_the_render_seed():
    """Issue 21: the air is part of the scene; a new render Seed or more samples must
    not change the shimmer's pattern, only the scene time moves it."""
    def profile(**kw):
        return st.build_field(base(phenomenon="MEDIUM", turbulence_kelvin=1.5,
                                   **kw)).profile
    np.testing.assert_array_equal(profile(seed=5).wave_k, profile(seed=6).wave_k)
    np.testing.assert_array_equal(profile(seed=5, samples=16).wave_k, profile(seed=0).wave_k)
    np.testing.assert_array_equal(profile(turbulence_seed=5).wave_k,
                                  profile(turbulence_seed=5, seed=9).wave_k)
    assert not np.allclose(profile(turbulence_seed=5).wave_k, profile(turbulence_seed=6).wave_k)
    x = np.array([0.3, -1.0]), np.array([0.2, 0.5]), np.array([0.05, 0.1])
    early = st.build_field(base(phenomenon="MEDIUM", turbulence_kelvin=1.5, time=0.0))
    late = st.build_field(base(phenomenon="MEDIUM", turbulence_kelvin=1.5, time=1.0, seed=3))
    assert np.max(np.abs(early.profile(*x, early.time) - late.profile(*x, late.time))) > 1e-7


def test_paper_mirage_uses_the_camera_height_unless_set():
    s = base(phenomenon="MEDIUM", profile="PAPER_MIRAGE", ground_z=0.5)
    assert st.build_field(s, camera_height=0.8).profile.z_camera == pytest.approx(1.3)
    s["mirage_camera_height"] = 1.0
    assert st.build_field(s, camera_height=0.8).profile.z_camera == pytest.approx(1.5)


def test_paper_mirage_with_the_camera_below_the_ground_is_refused():
    s = base(phenomenon="MEDIUM", profile="PAPER_MIRAGE")
    with pytest.raises(ValueError, match="above Ground Z"):
        st.build_field(s, camera_height=-1.0)
    with pytest.raises(ValueError, match="above Ground Z"):
        st.build_field(s)


def test_expression_profile_is_the_parsed_text():
    field = st.build_field(base(phenomenon="MEDIUM", profile="EXPRESSION",
                                expression="1 + 0.5*exp(-z)"))
    assert field.profile(0.0, 0.0, 0.0) == pytest.approx(1.5)


@pytest.mark.parametrize("text", ["1 + ", "__import__('os').system('true')", "x = 1", "",
                                  "open('f')", "1 + q"])
def test_broken_expressions_are_reported_not_run(text):
    message = st.expression_error(text)
    assert message and "expression" in message
    with pytest.raises(ValueError):
        st.build_field(base(phenomenon="MEDIUM", profile="EXPRESSION", expression=text))
    problem = st.check_settings(base(phenomenon="MEDIUM", profile="EXPRESSION", expression=text))
    assert problem.startswith("Invalid refractive-index expression")


def test_valid_expression_has_no_error():
    assert st.expression_error("1 + 0.0003*exp(-z/0.2) + 0*sin(x + t)") == ""


def test_expression_is_only_checked_when_it_is_used():
    assert st.check_settings(base(phenomenon="MEDIUM", expression="1 +")) is None


@pytest.mark.parametrize("changes, fragment", [
    ({"step": -1.0}, "Step must be >= 0"),
    ({"step": math.nan}, "Step must be >= 0"),
    ({"max_steps": -3}, "Max steps must be >= 0"),
    ({"samples": 0}, "Samples must be >= 1"),
    ({"integrator": "LEAPFROG"}, "Unknown integrator"),
])
def test_check_settings_refuses_nonsense(changes, fragment):
    assert fragment in st.check_settings(base(**changes))


@pytest.mark.parametrize("resolution", [(0, 10), (10, 0), (16385, 10), (10, 20000)])
def test_check_settings_refuses_absurd_resolutions(resolution):
    assert "out of range" in st.check_settings(base(), resolution=resolution)


def test_check_settings_accepts_defaults_and_limits():
    assert st.check_settings(base(), resolution=(1, 1)) is None
    assert st.check_settings(base(), resolution=(16384, 16384)) is None


def test_trace_options_zero_means_field_default():
    assert st.trace_options(base()) == {"method": "yoshida4", "step": None, "max_steps": None}
    assert st.trace_options(base(integrator="RK4", step=0.1, max_steps=50)) == {
        "method": "rk4", "step": 0.1, "max_steps": 50}


def test_every_integrator_choice_is_a_core_method():
    identifiers = [item[0] for item in core.paths.integrators.enum_items()]
    assert identifiers == ["EULER", "STRANG", "YOSHIDA4", "NINESTAGE4", "RK4", "SPLIT9", "SPLIT4"]
    assert [st.method_name({"integrator": i}) for i in identifiers] == list(core.paths.integrators.METHODS)
    # Automatic: the field's measured best method
    assert core.paths.integrators.enum_items(automatic=True)[0][0] == "AUTO"
    for form, method in (("KERR_SCHILD", "split9"), ("ISOTROPIC", "ninestage4")):
        s = base(bh_form=form, integrator="AUTO", bh_tracer="GENERAL")
        assert st.plan_render(s).options["method"] == method
    assert st.plan_render(base(phenomenon="MEDIUM", integrator="AUTO")).options["method"] == "yoshida4"


# ----------------------------------------------------------------------------- presets

def test_shipped_presets_are_the_demos():
    from symplectic_raytracing.bridge.demo_scenes import DEMO_NAMES
    assert set(st.preset_names()) == set(DEMO_NAMES)


@pytest.mark.parametrize("name", ["schwarzschild", "heat_shimmer", "paper_mirage"])
def test_shipped_presets_are_valid_settings(name):
    values = st.read_preset(st.preset_path(name))
    assert values, name
    assert set(values) <= set(st.PRESET_PROPERTIES)
    s = base(**values)
    assert st.check_settings(s) is None
    st.build_field(s, camera_height=1.0)


def test_read_preset_never_runs_the_file(tmp_path):
    path = tmp_path / "evil.py"
    marker = tmp_path / "ran"
    path.write_text("import bpy\nsymplectic = bpy.context.scene.symplectic\n"
                    "open({!r}, 'w')\nsymplectic.step = 0.5\n"
                    "symplectic.wind = [1.0, 2.0]\n".format(str(marker)))
    assert st.read_preset(str(path)) == {"step": 0.5, "wind": (1.0, 2.0)}
    assert not marker.exists()
    path.write_text("symplectic.step = __import__('os').getcwd()\n")
    with pytest.raises(ValueError):
        st.read_preset(str(path))


def test_apply_values_sets_attributes():
    class Target:
        pass
    t = Target()
    st.apply_values(t, {"step": 0.25, "integrator": "RK4"})
    assert (t.step, t.integrator) == (0.25, "RK4")


def test_settings_from_scene_reads_a_duck_typed_scene():
    class Props:
        class bl_rna:
            class properties:
                @staticmethod
                def keys():
                    return ["rna_type", "name", "phenomenon", "wind", "bh_center",
                            "expression_error", "samples"]
        phenomenon = "MEDIUM"
        wind = [1.0, 2.0]
        samples = 4
        expression_error = ""
        name = ""
        rna_type = None

        class bh_center:
            class matrix_world:
                translation = (1.0, 2.0, 3.0)

    class Scene:
        symplectic = Props()

        class render:
            fps, fps_base = 24, 1.0
        frame_current = 48

    s = st.settings_from_scene(Scene())
    assert s == {"phenomenon": "MEDIUM", "wind": (1.0, 2.0), "samples": 4,
                 "center": (1.0, 2.0, 3.0), "axis": (0.0, 0.0, 1.0), "time": 2.0}


@pytest.mark.parametrize("form, inside, outside", [("KERR_SCHILD", 0.99, 1.01),
                                                   ("ISOTROPIC", 0.24, 0.26)])
def test_camera_inside_the_horizon_is_refused(form, inside, outside):
    s = base(bh_form=form, center=(1.0, 0.0, 0.0))
    assert "inside the black hole's horizon" in st.check_settings(
        s, camera_location=(1.0 + inside, 0.0, 0.0))
    assert st.check_settings(s, camera_location=(1.0, outside, 0.0)) is None
    assert st.check_settings(base(bh_radius=0.0), camera_location=(0.0, 0.0, 0.0)) is None
    assert st.check_settings(base(phenomenon="NONE"), camera_location=(0.0, 0.0, 0.0)) is None


# ------------------------------------------------------ one validation layer (issue 7)
@pytest.mark.parametrize("changes, fragment", [
    ({"seed": -2}, "Seed must be >= 0 and <= 2147483647, got -2"),
    ({"bh_form": "BOYER_LINDQUIST"}, "Unknown black hole form 'BOYER_LINDQUIST'"),
    ({"bh_influence": math.nan}, "Influence radius"),
    ({"bh_influence": 2.0}, "must be 0 (automatic) or >= 3 and <= 1e6 (multiples of r_g), got 2.0"),
    ({"bh_radius": -1.0}, "Black hole radius r_g must be >= 0 scene units, got -1"),
    ({"max_steps": 20_000_000}, "Max steps must be >= 0 and <= 10000000"),
    ({"phenomenon": "WORMHOLE"}, "Unknown phenomenon 'WORMHOLE'"),
])
def test_plan_render_names_the_setting_its_value_and_range(changes, fragment):
    with pytest.raises(st.SettingsError) as info:
        st.plan_render(base(**changes))
    assert fragment in str(info.value)
    assert fragment in st.check_settings(base(**changes))


def test_plan_render_gives_the_core_objects_once():
    plan = st.plan_render(base(bh_form="ISOTROPIC", integrator="NINESTAGE4", samples=3, seed=7,
                               bh_tracer="GENERAL"),
                          resolution=(64, 48), camera_location=(0.0, -8.0, 0.0))
    assert isinstance(plan.field, core.fields.Isotropic)
    assert plan.options == {"method": "ninestage4", "step": None, "max_steps": None}
    assert (plan.samples, plan.seed) == (3, 7)
    assert plan.trace is core.trace and plan.warnings == []


def test_a_black_hole_takes_the_orbital_plane_tracer_and_names_what_it_does_not_use():
    plan = st.plan_render(base(bh_form="ISOTROPIC"))
    assert plan.trace is core.paths.orbital_plane.trace_plane and plan.orbital_plane
    assert plan.warnings == []
    plan = st.plan_render(base(integrator="RK4", step=0.1, bh_influence=10.0))
    assert len(plan.warnings) == 1
    assert plan.warnings[0].startswith("Integrator, Step, Influence Radius: not used by the "
                                       "Orbital Plane tracer")
    assert "Unknown tracer 'FAST'" in st.check_settings(base(bh_tracer="FAST"))
    # media and straight rays keep the general tracer
    assert st.plan_render(base(phenomenon="MEDIUM")).trace is core.trace


def test_a_camera_where_the_medium_has_no_index_is_refused_before_any_work():
    s = base(phenomenon="MEDIUM", profile="EXPRESSION", expression="1 - z")
    assert st.check_settings(s, camera_location=(0.0, 0.0, 0.5)) is None
    assert "refractive index must be finite and > 0 at the camera" in st.check_settings(
        s, camera_location=(0.0, 0.0, 2.0))


def test_the_largest_influence_the_ui_allows_renders():
    plan = st.plan_render(base(bh_tracer="GENERAL", bh_influence=1.0e6))
    assert plan.field.default_max_steps == 10_000_000


def test_a_step_far_beyond_the_measured_default_is_refused():
    s = base(bh_tracer="GENERAL", bh_form="ISOTROPIC", step=100.0)
    message = st.check_settings(s)
    assert message.startswith("Step must be <= ") and "got 100" in message
    assert st.check_settings(base(bh_tracer="GENERAL", bh_form="ISOTROPIC", step=0.5)) is None


# --------------------------------------------------------------- Kerr (issue 12)
def test_a_spinning_hole_is_a_kerr_field_about_the_centre_objects_z():
    s = base(bh_spin=0.7, center=(1.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), bh_tracer="GENERAL",
             bh_form="KERR_SCHILD")
    plan = st.plan_render(s, camera_location=(1.0, -8.0, 0.0))
    assert isinstance(plan.field, core.fields.Kerr) and plan.field.spin == 0.7
    np.testing.assert_allclose(plan.field.axis, (0.0, 1.0, 0.0))
    assert plan.trace is core.trace and plan.warnings == []
    plan = st.plan_render(dict(s, bh_tracer="ORBITAL_PLANE", bh_form="ISOTROPIC"))
    assert plan.trace is core.trace and len(plan.warnings) == 2
    assert "General 3-D" in plan.warnings[0] and "Kerr-Schild" in plan.warnings[1]
    assert "Spin a/M must be >= 0 and < 1" in st.check_settings(base(bh_spin=1.0))
    assert isinstance(st.plan_render(base(bh_spin=0.0)).field, core.fields.KerrSchild)


def test_spin_axis_is_the_local_z_of_the_matrix():
    m = np.eye(4)
    m[:3, :3] = [[1, 0, 0], [0, 0, -2], [0, 2, 0]]          # rotated 90 deg about x, scaled
    np.testing.assert_allclose(st.spin_axis(m), (0.0, -1.0, 0.0))


def test_a_step_the_orbital_plane_tracer_does_not_use_is_only_named():
    plan = st.plan_render(base(bh_form="ISOTROPIC", step=1000.0))
    assert plan.orbital_plane and "Step" in plan.warnings[0]


def test_scene_box_is_padded_per_axis_by_its_own_extent():
    """A 4 km road 1.75 m high gets a box ~1.75 m high (rays above it and rising are
    finished there), not one padded by a thousandth of its diagonal (5.7 m)."""
    tris = np.array([[[-2000, -2000, 0], [2000, -2000, 0], [2000, 2000, 1.75]]], float)
    lo, hi = st.padded_bounds(tris)
    assert hi[2] == pytest.approx(1.75, abs=0.01) and lo[2] == pytest.approx(0.0, abs=0.01)
    assert hi[0] > 2000 and lo[0] < -2000 and hi[0] - 2000 < 5
    np.testing.assert_array_less(tris.reshape(-1, 3).max(0), hi)
    np.testing.assert_array_less(lo, tris.reshape(-1, 3).min(0))
    flat = st.padded_bounds(np.zeros((1, 3, 3)))        # a point still gets a box
    assert np.all(flat[1] > flat[0])


# ------------------------------------------------------------ Diffuse Bounces (issue 13)
def test_diffuse_bounces_are_checked_and_off_without_indirect_light():
    assert st.diffuse_bounces({}) == core.render.indirect.DEFAULT_DIFFUSE_BOUNCES  # on by default
    assert st.diffuse_bounces({"indirect_light": False}) is None
    assert st.diffuse_bounces({"indirect_light": True}) == core.render.indirect.DEFAULT_DIFFUSE_BOUNCES
    assert st.diffuse_bounces({"indirect_light": False, "diffuse_bounces": 3}) is None
    assert st.diffuse_bounces({"indirect_light": True, "diffuse_bounces": 3}) == 3
    assert st.diffuse_bounces({"indirect_light": True, "diffuse_bounces": 0}) == 0
    for bad, message in ((-1, "Diffuse Bounces must be >= 0 and <= 16, got -1"),
                         (17, "Diffuse Bounces must be >= 0 and <= 16, got 17"),
                         (1.5, "Diffuse Bounces must be a whole number >= 0 and <= 16, "
                               "got 1.5"),
                         ("x", "Diffuse Bounces must be a number, got 'x'")):
        assert st.check_settings({"diffuse_bounces": bad}) == message
    assert st.indirect_warnings({"diffuse_bounces": 4}) == []
    assert st.indirect_warnings({"diffuse_bounces": 2, "indirect_light": True}) == []
    assert st.indirect_warnings({"diffuse_bounces": 2, "indirect_light": False})[0].startswith(
        "Diffuse Bounces: not used while Indirect Light is off")


def test_a_disk_too_cold_to_draw_is_refused_by_name():
    """Issue 23.4: a Peak Temperature under ~40 K (from a .blend: the property's own
    minimum is 500 K) divided by zero in core/render/disk.py; it is one line now."""
    s = base(phenomenon="BLACK_HOLE", bh_disk=True, bh_disk_temperature=5.0)
    with pytest.raises(st.SettingsError, match="Disk Peak Temperature must be >= 100 K, "
                                               "got 5 K"):
        st.plan_render(s, resolution=(8, 6), camera_location=(0.0, -20.0, 0.0))
    s["bh_disk_temperature"] = 100.0
    assert st.plan_render(s, resolution=(8, 6), camera_location=(0.0, -20.0, 0.0)).disk
