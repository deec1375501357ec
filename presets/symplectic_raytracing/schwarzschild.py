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
# Indirect Light off: the 1080p room keeps its 60 s target (on: x3.3 per sample at
# 1 bounce, x6.0 at 4; README, cost per feature)
symplectic.indirect_light = False
symplectic.diffuse_bounces = 4
# Specular Reflections off: at the demo's 1 sample the traced reflection's roulette
# speckles the surfaces (on for renders of 16 samples or more; README)
symplectic.coat_reflections = False
