import bpy
symplectic = bpy.context.scene.symplectic

symplectic.phenomenon = 'BLACK_HOLE'
symplectic.bh_radius = 1.0
symplectic.bh_spin = 0.95
symplectic.bh_form = 'KERR_SCHILD'
symplectic.bh_tracer = 'GENERAL'
symplectic.bh_influence = 0.0
symplectic.bh_frequency_shift = True
symplectic.bh_disk = True
symplectic.bh_disk_outer = 12.0
symplectic.bh_disk_retrograde = False
symplectic.bh_disk_temperature = 6500.0
symplectic.bh_disk_brightness = 1.0
symplectic.bh_disk_texture = 0.3
symplectic.emitter_velocity = 'REST'
symplectic.light_speed = 0.0
symplectic.integrator = 'AUTO'
symplectic.step = 0.0
symplectic.max_steps = 0
symplectic.samples = 1
symplectic.indirect_light = True
symplectic.diffuse_bounces = 4
# Specular Reflections off: at the demo's 1 sample the traced reflection's roulette
# speckles the surfaces (on for renders of 16 samples or more; README)
symplectic.coat_reflections = False
