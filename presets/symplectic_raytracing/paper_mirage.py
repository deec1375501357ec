import bpy
symplectic = bpy.context.scene.symplectic

symplectic.phenomenon = 'MEDIUM'
symplectic.profile = 'PAPER_MIRAGE'
symplectic.mirage_camera_height = 0.0
symplectic.ground_z = 0.0
symplectic.integrator = 'YOSHIDA4'
symplectic.step = 0.0
symplectic.max_steps = 0
symplectic.samples = 1
