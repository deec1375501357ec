"""What each material and light feature costs per camera sample (issue 13, item 6).

    .venv/bin/python bench/feature_cost.py [--resolution W H] [--samples S] [--rounds N]

Builds the demo scenes through Blender (bpy module) and renders them through the same
``pipeline.build.build_job`` path as F12, on ONE core (``RenderJob.run(workers=1)``),
switching one feature on at a time. Every configuration is timed in the same run, in
interleaved rounds (best of N), so the ratios hold although this machine is shared; the table gives the compute time per 1000
camera samples and each configuration's ratio to the first row of its scene.
Writes bench/feature_cost.json.

Room (Schwarzschild demo, orbital-plane tracer; secondary rays use it too):
  diffuse walls, hard point light -> + image textures -> + soft shadow (sphere light
  r = 0.1 m) -> + mirror ball -> + glass ball -> the mirror made rough (0.3) -> + indirect
  light with 1, then 4 diffuse bounces, and both with the specular layer's reflections
  traced (Specular Reflections). Bent shadow rays are on in every row (they are
  whenever a camera gives the pixel footprint).
Road (heat-shimmer demo, general tracer through the turbulent layer):
  Lambert only -> + Principled's specular layer -> + its reflections traced -> +
  indirect light (1 and 4 bounces) -> both.
"""
import argparse
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "scripts"))


def one_core_render(ext, scene):
    """(cpu seconds, samples) of a whole render of ``scene`` on one core."""
    import bpy
    depsgraph = bpy.context.evaluated_depsgraph_get()
    job, _warnings = ext.package.pipeline.build.build_job(scene, depsgraph)
    job.run(workers=1)
    return job.cpu_seconds, job.width * job.height * job.samples


def best_of_rounds(ext, scene, configs, rounds):
    """[(label, cpu seconds, samples)] of each ``(label, apply)`` configuration: the
    best of ``rounds`` one-core renders, the rounds interleaving the configurations (so
    a slow spell of the shared machine hits them all alike)."""
    best = [None] * len(configs)
    for _round in range(rounds):
        for k, (_label, apply) in enumerate(configs):
            apply()
            cpu, samples = one_core_render(ext, scene)
            if best[k] is None or cpu < best[k][0]:
                best[k] = (cpu, samples)
    return [(label, cpu, samples) for (label, _a), (cpu, samples) in zip(configs, best)]


def demo_rows(ext, render_script, demo, configs_of, resolution, samples, rounds):
    """Build demo ``demo`` at ``resolution`` x ``samples``, time ``configs_of(scene)``
    (:func:`best_of_rounds`), print and return the table rows, remove the scene."""
    import bpy
    scene = render_script.build_demo(demo)
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.symplectic.samples = samples
    print(f"{demo} {resolution[0]}x{resolution[1]}, {samples} samples, one core, best of "
          f"{rounds} rounds", flush=True)
    rows, first = [], None
    for label, cpu, n in best_of_rounds(ext, scene, configs_of(scene), rounds):
        per_k = 1000 * 1000 * cpu / n          # ms per 1000 samples
        first = per_k if first is None else first
        rows.append({"scene": demo, "config": label, "cpu_s": cpu, "samples": n,
                     "ms_per_1k_samples": per_k, "ratio": per_k / first})
        print(f"   {label:40s} {per_k:8.2f} ms / 1k samples  x{per_k / first:5.2f}",
              flush=True)
    bpy.data.scenes.remove(scene)
    return rows


def principled(mat):
    return next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")


def room_configs(scene):
    """(label, apply) for the room; each apply sets the whole state (so the rounds can
    take them in any order), each row adding one feature to the row before."""
    import bpy
    objects = {ob.name: ob for ob in scene.objects}
    walls = [m for m in bpy.data.materials if " Wall " in m.name]
    sources = {}
    for m in walls:
        link = next(lk for lk in m.node_tree.links if lk.to_socket.name == "Base Color")
        sources[m.name] = link.from_socket
    mirror_bsdf = principled(objects["Mirror Ball"].material_slots[0].material)

    def state(textures=False, soft=False, mirror=False, glass=False, rough=False,
              bounces=None, coat=False):
        def apply():
            scene.symplectic.coat_reflections = coat
            scene.symplectic.indirect_light = bounces is not None
            if bounces is not None:
                scene.symplectic.diffuse_bounces = bounces
            for m in walls:        # the chequer textures linked, or plain base colours
                tree = m.node_tree
                link = next((lk for lk in tree.links if lk.to_socket.name == "Base Color"),
                            None)
                if textures and link is None:
                    tree.links.new(sources[m.name], principled(m).inputs["Base Color"])
                elif not textures and link is not None:
                    tree.links.remove(link)
            objects["Room Light"].data.shadow_soft_size = 0.1 if soft else 0.0
            for name, ob in objects.items():
                if name.startswith("Mirror Ball"):
                    ob.hide_render = not mirror
                if name.startswith("Glass Ball"):
                    ob.hide_render = not glass
            mirror_bsdf.inputs["Roughness"].default_value = 0.3 if rough else 0.02
        return apply

    return [("diffuse walls, hard point light", state()),
            ("+ image textures", state(textures=True)),
            ("+ soft shadow (sphere light)", state(textures=True, soft=True)),
            ("+ mirror ball", state(textures=True, soft=True, mirror=True)),
            ("+ glass ball", state(textures=True, soft=True, mirror=True, glass=True)),
            ("mirror made rough (0.3)", state(True, True, True, True, rough=True)),
            ("+ specular layer reflections traced", state(True, True, True, True, True,
                                                          coat=True)),
            ("+ indirect light, 1 diffuse bounce", state(True, True, True, True, True, 1)),
            ("+ indirect light, 4 diffuse bounces", state(True, True, True, True, True, 4)),
            ("+ both: 4 bounces and traced reflections", state(True, True, True, True, True,
                                                               4, coat=True))]


def road_configs(scene):
    """The road without, then with Principled's specular layer (Blender's default
    Specular IOR Level 0.5: the demo), then with indirect light."""
    import bpy
    levels = {m.name: principled(m).inputs["Specular IOR Level"].default_value
              for m in bpy.data.materials if m.node_tree is not None
              and any(n.type == "BSDF_PRINCIPLED" for n in m.node_tree.nodes)}

    def state(layer, bounces=None, coat=False):
        def apply():
            scene.symplectic.coat_reflections = coat
            scene.symplectic.indirect_light = bounces is not None
            if bounces is not None:
                scene.symplectic.diffuse_bounces = bounces
            for name, level in levels.items():
                bsdf = principled(bpy.data.materials[name])
                bsdf.inputs["Specular IOR Level"].default_value = level if layer else 0.0
        return apply

    return [("Lambert only (Specular IOR Level 0)", state(False)),
            ("+ specular layer (the demo)", state(True)),
            ("+ specular layer reflections traced", state(True, coat=True)),
            ("+ indirect light, 1 diffuse bounce", state(True, 1)),
            ("+ indirect light, 4 diffuse bounces", state(True, 4)),
            ("+ both: 4 bounces and traced reflections", state(True, 4, coat=True))]


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", nargs=2, type=int, default=(320, 180), metavar=("W", "H"))
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=3, help="best of this many rounds")
    ap.add_argument("--scene", choices=("schwarzschild", "heat_shimmer"), action="append",
                    help="only these scenes (default both)")
    args = ap.parse_args()
    import render as render_script
    render_script.isolate_user_folders()
    import bpy  # noqa: F401  (first: Blender's addon_utils needs it)
    ext = render_script.Extension()
    rows = []
    try:
        for demo, configs_of in (("schwarzschild", room_configs),
                                 ("heat_shimmer", road_configs)):
            if args.scene and demo not in args.scene:
                continue
            rows += demo_rows(ext, render_script, demo, configs_of, args.resolution,
                              args.samples, args.rounds)
    finally:
        ext.close()
    with open(os.path.join(HERE, "feature_cost.json"), "w") as fh:
        json.dump({"resolution": list(args.resolution), "samples": args.samples,
                   "note": "one core (RenderJob.run(workers=1)), same run", "rows": rows},
                  fh, indent=1)


if __name__ == "__main__":
    main()
