"""Blender side of the extension: scene export, Embree, images and demo scenes.

Every module here imports ``bpy`` / ``embreex`` inside its functions, so that the
package imports (and its pure parts are testable) in a plain Python too; ``core`` is
imported relatively (``from ..core import ...``).
"""
