import bpy
symplectic = bpy.context.scene.symplectic

symplectic.phenomenon = 'BLACK_HOLE'
symplectic.bh_radius = 0.7
symplectic.bh_form = 'ISOTROPIC'
symplectic.bh_tracer = 'ORBITAL_PLANE'
symplectic.bh_influence = 0.0
symplectic.integrator = 'AUTO'
symplectic.step = 0.0
symplectic.max_steps = 0
symplectic.samples = 1
