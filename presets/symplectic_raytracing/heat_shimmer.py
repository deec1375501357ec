import bpy
symplectic = bpy.context.scene.symplectic

symplectic.phenomenon = 'MEDIUM'
symplectic.profile = 'HEAT_SHIMMER'
symplectic.ground_celsius = 55.0
symplectic.air_celsius = 25.0
symplectic.layer_height = 0.15
symplectic.pressure_hpa = 1013.25
symplectic.ground_z = 0.0
symplectic.turbulence_kelvin = 2.0
symplectic.turbulence_scale = 2.7
symplectic.wind = (3.0, 0.0)
symplectic.emitter_velocity = 'REST'
symplectic.light_speed = 0.0
symplectic.integrator = 'STRANG'
symplectic.step = 0.0
symplectic.max_steps = 0
symplectic.samples = 1
symplectic.indirect_light = True
symplectic.diffuse_bounces = 4
# Specular Reflections off: at the demo's 1 sample the traced reflection's roulette
# speckles the surfaces (on for renders of 16 samples or more; README)
symplectic.coat_reflections = False
