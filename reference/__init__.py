"""Exact references that tests and benchmarks measure the extension against.

They may use scipy (the test environment's), never the extension at run time; the
folder is left out of the extension zip (blender_manifest.toml).
"""
