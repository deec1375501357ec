"""Scene settings of the curved-ray renderer: ``scene.symplectic``.

Plain data only (saved in the .blend, read by the operators and by presets); the
meaning of each value lives in ``pipeline/settings.py``, which turns them into core
objects without bpy.
"""
import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from .core.paths import integrators
from .core.render.secondary import DEFAULT_COAT_REFLECTIONS
from .core.render.indirect import (DEFAULT_DIFFUSE_BOUNCES, DEFAULT_INDIRECT_LIGHT,
                            MAX_DIFFUSE_BOUNCES)

PHENOMENA = (
    ('NONE', "Straight Rays", "No curvature: ordinary straight rays (reference render)"),
    ('BLACK_HOLE', "Black Hole", "Schwarzschild black hole: rays follow null geodesics"),
    ('MEDIUM', "Medium", "Inhomogeneous air: rays bend along the refractive-index gradient"),
)

FORMS = (
    ('KERR_SCHILD', "Kerr-Schild",
     "Scene coordinates are Kerr-Schild coordinates: distance from the centre is the areal radius, "
     "horizon at r_g"),
    ('ISOTROPIC', "Isotropic",
     "Scene coordinates are isotropic coordinates: horizon at r_g/4, light speed the same in all "
     "directions"),
)

TRACERS = (
    ('ORBITAL_PLANE', "Orbital Plane",
     "Each ray in its orbital plane: the exact Binet orbit (6th-order symplectic map) and the "
     "exact sky at any distance; fastest. Integrator, Step and Influence do not apply"),
    ('GENERAL', "General 3-D",
     "The general dual-number tracer in 3-D phase space with the Integrator and Step below "
     "(the reference the orbital-plane tracer is tested against)"),
)

PROFILES = (
    ('HEAT_SHIMMER', "Heat Shimmer",
     "Hot road: physical refractive index of air from temperature and pressure, optional turbulence"),
    ('PAPER_MIRAGE', "Paper Mirage",
     "Exaggerated textbook mirage profile, scaled to the camera height"),
    ('EXPRESSION', "Expression", "Refractive index n(x, y, z, t) typed as a formula"),
)

EMITTER_VELOCITIES = (
    ('REST', "At Rest",
     "Surfaces emit and reflect light at rest in the scene (no Doppler shift)"),
    ('OBJECT', "Object Motion",
     "Each object's animation velocity (from the half frames around the current one) "
     "Doppler-shifts the light it emits and reflects, with the Light Speed below"),
)

#: generated from the integrator registry (core.paths.integrators.METHODS), led by Automatic
INTEGRATORS = tuple(integrators.enum_items(automatic=True))


def _expression_changed(self, _context):
    # Parsed by the safe expression parser, never evaluated as Python.
    from .pipeline.settings import expression_error
    self.expression_error = expression_error(self.expression)


class SymplecticSettings(bpy.types.PropertyGroup):
    """Everything the Symplectic render needs besides the scene itself."""

    phenomenon: EnumProperty(
        name="Phenomenon", items=PHENOMENA, default='BLACK_HOLE',
        description="What bends the light",
    )

    # Black hole --------------------------------------------------------------------
    bh_radius: FloatProperty(
        name="Radius r_g", default=1.0, min=0.0, soft_max=20.0, unit='LENGTH', precision=3,
        description="Schwarzschild radius r_g = 2GM/c^2 in scene metres (0 = no hole: straight rays)",
    )
    bh_center: PointerProperty(
        name="Centre", type=bpy.types.Object,
        description="Object whose location is the centre of the hole (empty = world origin)",
    )
    bh_form: EnumProperty(
        name="Coordinates", items=FORMS, default='ISOTROPIC',
        description="How scene coordinates map to the curved space-time",
    )
    bh_spin: FloatProperty(
        name="Spin a/M", default=0.0, min=0.0, max=0.999, soft_max=0.99, precision=3,
        description="Rotation of the hole, a/M in [0, 1) about the centre object's local Z "
                    "(0 = Schwarzschild). A spinning hole is traced by the General 3-D "
                    "tracer in Kerr-Schild coordinates",
    )
    bh_frequency_shift: BoolProperty(
        name="Frequency Shift", default=True,
        description="Gravitational blue/redshift: a camera near the hole sees the sky and "
                    "the scene shifted in colour and brightness (I_nu/nu^3 invariant). Off: "
                    "the colours as they are, for artistic use",
    )
    bh_disk: BoolProperty(
        name="Accretion Disk", default=False,
        description="A thin Novikov-Thorne disk in the hole's equatorial plane (normal = the "
                    "centre object's local Z), from the innermost stable circular orbit "
                    "outwards: blackbody light, Doppler and gravitational shifts",
    )
    bh_disk_outer: FloatProperty(
        name="Outer Radius", default=12.0, min=1.0, soft_max=100.0, max=1.0e5, precision=2,
        description="The disk's outer edge, areal radius in multiples of r_g (its inner edge "
                    "is the innermost stable circular orbit: 3 r_g without spin)",
    )
    bh_disk_retrograde: BoolProperty(
        name="Retrograde", default=False,
        description="Gas orbiting against the hole's spin (inner edge farther out: 4.5 r_g "
                    "as the spin goes to 1)",
    )
    bh_disk_temperature: FloatProperty(
        name="Peak Temperature", default=8000.0, min=500.0, max=1.0e7, soft_max=5.0e4,
        precision=0, description="Artistic: the hottest ring's temperature in kelvin (the "
                                "physical profile fixes the shape T(r)/T_peak; this sets "
                                "the colour scale)",
    )
    bh_disk_brightness: FloatProperty(
        name="Brightness", default=1.0, min=0.0, soft_max=20.0,
        description="Artistic: a multiplier of the disk's light (1: the peak blackbody at "
                    "rest has luminance 1)",
    )
    bh_disk_texture: FloatProperty(
        name="Texture", default=0.0, min=0.0, max=0.95,
        description="Artistic: depth of a log-spiral modulation of the disk's light "
                    "(0 = the smooth physical disk)",
    )
    bh_tracer: EnumProperty(
        name="Tracer", items=TRACERS, default='ORBITAL_PLANE',
        description="How rays around the hole are traced",
    )
    bh_influence: FloatProperty(
        name="Influence Radius", default=0.0, min=0.0, soft_max=200.0, max=1.0e6,
        description="Radius, as a multiple of r_g, beyond which rays are traced straight "
                    "(0 = automatic)",
    )

    # Moving emitters (issue 12) ------------------------------------------------------
    emitter_velocity: EnumProperty(
        name="Emitter Velocity", items=EMITTER_VELOCITIES, default='REST',
        description="How fast the surfaces that emit and reflect light move, for the "
                    "Doppler shift of their light",
    )
    light_speed: FloatProperty(
        name="Light Speed", default=0.0, min=0.0, soft_max=1.0e9, precision=3,
        description="Speed of light in scene units per second for the Doppler shift of "
                    "moving emitters (0 = physical: 299 792 458 m/s through the scene's "
                    "Unit Scale). Artistic when lowered: everyday motion becomes "
                    "relativistic",
    )

    # Medium --------------------------------------------------------------------
    profile: EnumProperty(
        name="Profile", items=PROFILES, default='HEAT_SHIMMER',
        description="Refractive-index profile of the medium",
    )
    ground_celsius: FloatProperty(
        name="Ground", default=55.0, min=-60.0, max=200.0,
        description="Temperature of the ground surface in °C",
    )
    air_celsius: FloatProperty(
        name="Air", default=25.0, min=-60.0, max=80.0,
        description="Temperature of the air well above the hot layer in °C",
    )
    layer_height: FloatProperty(
        name="Layer Height", default=0.15, min=0.001, max=100.0, unit='LENGTH',
        description="Thickness of the hot air layer above the ground in metres",
    )
    pressure_hpa: FloatProperty(
        name="Pressure", default=1013.25, min=100.0, max=1200.0,
        description="Air pressure in hPa (sea level: 1013.25)",
    )
    ground_z: FloatProperty(
        name="Ground Z", default=0.0, unit='LENGTH', soft_min=-100.0, soft_max=100.0,
        description="Height of the hot ground plane in scene metres",
    )
    turbulence_kelvin: FloatProperty(
        name="Turbulence", default=0.0, min=0.0, max=50.0,
        description="RMS temperature fluctuation at the ground in kelvin, fading with height "
                    "like the hot layer (0 = still air)",
    )
    turbulence_scale: FloatProperty(
        name="Turbulence Scale", default=2.7, min=0.001, max=1000.0, unit='LENGTH',
        description="Shortest horizontal wavelength of the fluctuations in metres (the "
                    "automatic step is a third of it: smaller costs more)",
    )
    turbulence_seed: IntProperty(
        name="Turbulence Seed", default=0, min=0,
        description="Which pattern of warm and cool air the turbulence is: part of the "
                    "scene, so it depends on the scene time only, not on the render's Seed "
                    "or samples",
    )
    wind: FloatVectorProperty(
        name="Wind", size=2, default=(1.0, 0.0), soft_min=-50.0, soft_max=50.0,
        description="Wind velocity (x, y) in m/s carrying the turbulence along (animates with time)",
    )
    mirage_camera_height: FloatProperty(
        name="Camera Height", default=0.0, min=0.0, max=1.3, unit='LENGTH',
        description="Eye height above Ground Z that the (dimensionless) paper-mirage profile "
                    "is centred on, at most 1.3 (0 = the scene camera's height above Ground Z)",
    )
    expression: StringProperty(
        name="n(x, y, z, t)", default="1 + 0.01*exp(-z)",
        description="Refractive index as a formula of x, y, z (metres) and t (seconds); "
                    "parsed by a safe parser, never run as Python",
        update=_expression_changed,
    )
    expression_error: StringProperty(
        name="Expression Error", default="",
        description="Why the expression cannot be used (empty when it is valid)",
    )

    # Integration --------------------------------------------------------------------
    integrator: EnumProperty(
        name="Integrator", items=INTEGRATORS, default='AUTO',
        description="Method that advances each ray along Hamilton's equations",
    )
    step: FloatProperty(
        name="Step", default=0.0, min=0.0, soft_max=10.0, unit='LENGTH', precision=4,
        description="Integration step (affine parameter, about metres along the ray far "
                    "from a black hole; 0 = automatic: the step measured to keep errors far "
                    "below a pixel for this field and method)",
    )
    max_steps: IntProperty(
        name="Max Steps", default=0, min=0, max=10_000_000, soft_max=100_000,
        description="Steps after which a ray is given up (0 = automatic from the field)",
    )

    # Output --------------------------------------------------------------------
    samples: IntProperty(
        name="Samples", default=1, min=1, max=4096, soft_max=64,
        description="Rays per pixel (jittered inside the pixel, averaged)",
    )
    use_denoising: BoolProperty(
        name="Denoise", default=True,
        description="Denoise the finished image with Open Image Denoise (the one Blender "
                    "ships), guided by the first hits' albedo and normal, as Cycles does",
    )
    denoising_input_passes: EnumProperty(
        name="Passes", default='RGB_ALBEDO_NORMAL',
        items=[('RGB', "None", "Don't use utility passes for denoising"),
               ('RGB_ALBEDO', "Albedo", "Use albedo pass for denoising"),
               ('RGB_ALBEDO_NORMAL', "Albedo and Normal",
                "Use albedo and normal passes for denoising")],
        description="Passes used by the denoiser to distinguish noise from shader and "
                    "geometry detail",
    )
    denoising_prefilter: EnumProperty(
        name="Prefilter", default='ACCURATE',
        items=[('NONE', "None", "No prefiltering, use when guiding passes are noise-free"),
               ('FAST', "Fast", "Denoise color and guiding passes together"),
               ('ACCURATE', "Accurate", "Prefilter noisy guiding passes before denoising "
                                        "color")],
        description="Prefilter noisy guiding (albedo and normal) passes to improve "
                    "denoising quality",
    )
    denoising_quality: EnumProperty(
        name="Quality", default='HIGH',
        items=[('HIGH', "High", "High quality"), ('BALANCED', "Balanced", "Balanced "
               "between performance and quality"), ('FAST', "Fast", "High performance")],
        description="Overall denoising quality",
    )
    denoising_store_passes: BoolProperty(
        name="Denoising Data", default=False,
        description="Write the denoiser's guides as the Denoising Albedo and Denoising "
                    "Normal passes (for the compositor's Denoise node), as Cycles does",
    )
    indirect_light: BoolProperty(
        name="Indirect Light", default=DEFAULT_INDIRECT_LIGHT,
        description="Trace diffuse bounce rays, as Cycles' light paths: surfaces are lit "
                    "by the world only where they see it and by each other, along paths "
                    "bent like the camera rays (on by default, as in Cycles). Off: the "
                    "world lights every surface with its mean radiance where one "
                    "occlusion ray per sample sees it (no bounce rays: faster in a room "
                    "or a mirage at 0 bounces, much faster at 4)",
    )
    coat_reflections: BoolProperty(
        name="Specular Reflections", default=DEFAULT_COAT_REFLECTIONS,
        description="Trace what Principled's dielectric specular layer (Specular IOR "
                    "Level) reflects, through the same field as the camera rays: the sky, "
                    "the sun and other objects show in glossy paint and floors, lensed, "
                    "as in Cycles. Off: the layer reflects the world's mean radiance (no "
                    "extra rays)",
    )
    diffuse_bounces: IntProperty(
        name="Diffuse Bounces", default=DEFAULT_DIFFUSE_BOUNCES, min=0,
        max=MAX_DIFFUSE_BOUNCES, soft_max=8,
        description="With Indirect Light: diffuse bounces, as Cycles' Light Paths > Max "
                    "Bounces > Diffuse (the same default; each costs about one ray per "
                    "sample). 0 lights surfaces by the world and emitting objects they "
                    "see (occluded), as Cycles does",
    )
    seed: IntProperty(
        name="Seed", default=0, min=0,
        description="Seed of the pixel jitter, lens and light samples and of rough and "
                    "diffuse bounces (the heat shimmer's air has its own Turbulence Seed)",
    )
    image_name: StringProperty(
        name="Image", default="Symplectic Render",
        description="Name of the image datablock the render is written to",
    )
    diagnostics: BoolProperty(
        name="Diagnostics", default=False,
        description="Also store per-pixel diagnostics (Hamiltonian error, steps)",
    )
    last_render_warnings: StringProperty(
        name="Last Render's Warnings", default="",
        description="What the last F12 render warned about, one warning a line (written "
                    "by the engine, cleared when a render starts)",
    )


classes = (SymplecticSettings,)

# ---------------------------------------------------------------- versioning of files
#: stamped on every scene's settings when a file is saved; files without it were saved
#: before Indirect Light and Specular Reflections became on by default (version 2),
#: files stamped 2 before Denoise became on by default (version 3)
DEFAULTS_VERSION = 3
_STAMP = "defaults_version"
#: per version, the settings whose default it changed, and what a file saved before
#: then meant by leaving them alone (Blender stores only the values a user set)
DEFAULT_CHANGES = {2: {"indirect_light": False, "coat_reflections": False},
                   3: {"use_denoising": False}}


def keep_old_defaults(scene) -> list:
    """For a scene saved before :data:`DEFAULTS_VERSION` that used this renderer (its
    engine, or any setting of ours stored), set the settings whose default changed to
    what they then meant, so an existing file renders as it did. Returns the names set.
    Nothing else is written (the stamp is written on save, :func:`_stamp_on_save`), so
    opening a file that needs no change leaves it unmodified; scenes of files that never
    used the renderer, stamped ones and library-linked ones (read-only, their own
    file's business) are left as they are."""
    if getattr(scene, "library", None) is not None:
        return []
    props = scene.symplectic
    stored = set(props.keys())
    saved = int(props.get(_STAMP, 0))
    if saved >= DEFAULTS_VERSION:
        return []
    changed = []
    if scene.render.engine == "SYMPLECTIC" or stored - {_STAMP}:
        for version, defaults in sorted(DEFAULT_CHANGES.items()):
            if version <= saved:
                continue
            for name, value in defaults.items():
                if name not in stored and getattr(props, name) != value:
                    setattr(props, name, value)
                    changed.append(name)
    return changed


@bpy.app.handlers.persistent
def _keep_old_defaults_on_load(_file):
    for scene in bpy.data.scenes:
        keep_old_defaults(scene)


@bpy.app.handlers.persistent
def _stamp_on_save(_file):
    for scene in bpy.data.scenes:
        if scene.library is None:         # a linked scene is saved by its own file
            scene.symplectic[_STAMP] = DEFAULTS_VERSION


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.symplectic = PointerProperty(
        type=SymplecticSettings, name="Symplectic Ray Tracing",
        description="Settings of the curved-ray renderer",
    )
    bpy.app.handlers.load_post.append(_keep_old_defaults_on_load)
    bpy.app.handlers.save_pre.append(_stamp_on_save)


def unregister():
    for handlers, fn in ((bpy.app.handlers.load_post, _keep_old_defaults_on_load),
                         (bpy.app.handlers.save_pre, _stamp_on_save)):
        while fn in handlers:
            handlers.remove(fn)
    del bpy.types.Scene.symplectic
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
