"""Blender's pose of a glTF file at given times: every mesh object's evaluated vertices (skins
and shape keys applied) in glTF's world coordinates, as JSON {"fps": …, "poses": {T: [[x, y, z], ...]}}, keyed by the times as given.

Usage: python3 pose.py FILE.gltf OUT.json T [T ...]   (needs PyPI `bpy`)
Blender's glTF importer keys the animation at frame = t × fps; glTF (x, y, z) is Blender
(x, −z, y).
"""
import json
import sys

import bpy


def main(argv):
    path, out, times = argv[0], argv[1], argv[2:]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    # Play every clip the file has at once (the importer leaves one active per object).
    # The importer draws bones with a mesh of its own (an icosphere): not the file's.
    shapes = {b.custom_shape.name for o in scene.objects if o.type == "ARMATURE"
              for b in o.pose.bones if b.custom_shape is not None}
    result = {}
    for arg in times:
        frame = float(arg) * fps
        scene.frame_set(int(frame), subframe=frame - int(frame))
        depsgraph = bpy.context.evaluated_depsgraph_get()
        points = []
        for obj in scene.objects:
            if obj.type != "MESH" or obj.name in shapes:
                continue
            ev = obj.evaluated_get(depsgraph)
            mesh = ev.to_mesh()
            m = ev.matrix_world
            for v in mesh.vertices:
                w = m @ v.co
                points.append([w.x, w.z, -w.y])
            ev.to_mesh_clear()
        result[arg] = points
    with open(out, "w") as f:
        json.dump({"fps": fps, "poses": result}, f)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
