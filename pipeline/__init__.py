"""The render pipeline: Blender settings and scene -> core records -> traced slices.

==============  ==============================================================
``settings``    settings -> core objects, validated once (no bpy): ``plan_render``
``build``       ``build_job``: the evaluated scene (through ``bridge``) -> the four
                records a job takes (Tracing, Scene, Frame, Transport)
``job``         ``RenderJob``: slices of whole pixels, traced, shaded, stored (no bpy)
``parallel``    ``ParallelRun``: the slices on every core, the caller polls (no bpy)
``report``      one-line summaries, report levels, progress text
==============  ==============================================================

The operators and the render engine (``operators/``) call this package; it calls
``bridge`` and ``core``; nothing here registers with Blender.
"""
