"""Run by Blender's Python (the ``bpy`` wheel), not by pytest: imports a USD scene, prints what Blender made.

    PYTHON_WITH_BPY tests/blender_probe.py SCENE.usda OUT.json FRAME [FRAME ...]

OUT.json holds the scene's frame range and rate, every mesh object with the person and part
(``Sim``/``Ghost``) of the USD prims above it and its material names, and for every armature the
person it belongs to and the world position of each bone's head at the given frames.
"""

import json
import sys

import bpy


def _ancestors(obj):
    names = []
    a = obj.parent
    while a is not None:
        names.append(a.name.split(".")[0])  # Blender suffixes repeated names: Sim.001
        a = a.parent
    return names


def _role(obj):
    up = _ancestors(obj)
    person = next((n.lower() for n in up if n in ("Actor", "Reactor")), "")
    part = next((n for n in up if n in ("Sim", "Ghost")), "")
    return person, part


def main(argv):
    scene_path, out_path, frames = argv[0], argv[1], [int(f) for f in argv[2:]]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.wm.usd_import(filepath=scene_path)
    scene = bpy.context.scene
    out = {"result": sorted(result), "frame_start": scene.frame_start, "frame_end": scene.frame_end,
           "fps": scene.render.fps / scene.render.fps_base, "blender": bpy.app.version_string,
           "meshes": [], "armatures": []}
    for obj in bpy.data.objects:
        if obj.type == "MESH":
            person, part = _role(obj)
            out["meshes"].append({"name": obj.name, "person": person, "part": part,
                                  "materials": [s.material.name if s.material else None for s in obj.material_slots]})
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    heads = {o.name: {} for o in arms}
    for f in frames:
        scene.frame_set(f)
        for o in arms:
            heads[o.name][str(f)] = {pb.name: list(o.matrix_world @ pb.head) for pb in o.pose.bones}
    for o in arms:
        out["armatures"].append({"name": o.name, "person": _role(o)[0], "heads": heads[o.name]})
    with open(out_path, "w") as fh:
        json.dump(out, fh)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
