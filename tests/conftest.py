"""Test session set-up shared by every test module.

Blender writes preferences, caches and extensions into the user's home unless told
otherwise: point it at throw-away folders *before* anything imports bpy.
"""
import os
import sys
import tempfile

_TMP = tempfile.mkdtemp(prefix="symplectic-tests-")
os.environ.setdefault("BLENDER_USER_RESOURCES", os.path.join(_TMP, "blender"))
os.environ.setdefault("XDG_CACHE_HOME", os.path.join(_TMP, "cache"))
os.makedirs(os.environ["BLENDER_USER_RESOURCES"], exist_ok=True)
os.makedirs(os.environ["XDG_CACHE_HOME"], exist_ok=True)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
