import bpy
symplectic = bpy.context.scene.symplectic

symplectic.phenomenon = 'MEDIUM'
symplectic.profile = 'PAPER_MIRAGE'
symplectic.mirage_camera_height = 0.0
symplectic.ground_z = 0.0
symplectic.emitter_velocity = 'REST'
symplectic.light_speed = 0.0
symplectic.integrator = 'YOSHIDA4'
symplectic.step = 0.0
symplectic.max_steps = 0
symplectic.samples = 1
# Indirect Light off: the paper's exaggerated gradient bends every bounce ray, x2 per
# sample already at 0 bounces, past the 30 s target (docs/indirect.md)
symplectic.indirect_light = False
symplectic.diffuse_bounces = 4
# Specular Reflections off: at the demo's 1 sample the traced reflection's roulette
# speckles the surfaces (on for renders of 16 samples or more; README)
symplectic.coat_reflections = False
