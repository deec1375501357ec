# transitional re-export (removed once every test imports symplectic_raytracing.reference)
from symplectic_raytracing.reference.schwarzschild import *  # noqa: F401,F403
from symplectic_raytracing.reference.schwarzschild import (closest_approach, deflection,  # noqa: F401
                                                          fan, impact_ray, measured_deflection,
                                                          wrapped_error)
