import bpy
symplectic = bpy.context.scene.symplectic

symplectic.phenomenon = 'BLACK_HOLE'
symplectic.bh_radius = 0.7
symplectic.bh_form = 'ISOTROPIC'
symplectic.bh_tracer = 'ORBITAL_PLANE'
symplectic.bh_influence = 0.0
symplectic.emitter_velocity = 'REST'
symplectic.light_speed = 0.0
symplectic.integrator = 'AUTO'
symplectic.step = 0.0
symplectic.max_steps = 0
symplectic.samples = 1
# Indirect Light on, 1 bounce: the room is closed, so with it off (the world occluded,
# as Cycles at 0 bounces) what the lamp does not reach is black; 1 bounce lights it, and
# Denoise cleans the 1 sample (1080p: 71 s wall on 2 cores, 43 s off; README dashboard)
symplectic.indirect_light = True
symplectic.diffuse_bounces = 1
# Specular Reflections off: at the demo's 1 sample the traced reflection's roulette
# speckles the surfaces (on for renders of 16 samples or more; README)
symplectic.coat_reflections = False
