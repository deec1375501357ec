"""How a picture is made from light paths (numpy only; uses ``core.paths``).

================  ============================================================
``records``       what a render needs, as plain records (transport options, path state)
``sampling``      per-ray random streams (keys), deterministic across slices
``microfacet``    mirror, Snell, Fresnel and GGX helpers shared by every lobe
``camera``        Blender-exact primary rays, depth of field, per-slice rays
``view_camera``   the Rendered viewport's rays from a 3D View's matrices
``shading``       materials, lights, world: the radiance along a traced ray
``principled``    Principled BSDF's dielectric specular layer
``glossy``        lamps on metal and glass lobes (GGX next-event estimation)
``secondary``     reflections, refractions and alpha surfaces: rays traced again
``indirect``      diffuse bounces and bent shadow rays
``disk``          the thin accretion disk: geometry, flux, blackbody light
``relativity``    observers and emitters: chained frequency shifts, Doppler
``diagnostics``   per-pixel maps of steps, Hamiltonian error and termination
================  ============================================================
"""
from . import (camera, diagnostics, disk, glossy, indirect, microfacet,  # noqa: F401
               principled, records, relativity, sampling, secondary, shading, view_camera)

__all__ = ["camera", "diagnostics", "disk", "glossy", "indirect", "microfacet",
           "principled", "records", "relativity", "sampling", "secondary", "shading",
           "view_camera"]
