"""Blender's pose of a glTF file at given times: every mesh object's evaluated vertices (skins
and shape keys applied) in glTF's world coordinates, as JSON {"fps": …, "poses": {T: [[x, y, z], ...]}}, keyed by the times as given.

Usage: python3 pose.py FILE.gltf OUT.json T [T ...]   (needs PyPI `bpy`)
Blender's glTF importer keys the animation at frame = t × fps; glTF (x, y, z) is Blender
(x, −z, y).
"""
import json
import sys

from posing import import_file, posed_meshes


def main(argv):
    path, out, times = argv[0], argv[1], argv[2:]
    scene, fps = import_file(path)
    result = {}
    for arg in times:
        result[arg] = [list(v) for verts, _ in posed_meshes(scene, fps, arg) for v in verts]
    with open(out, "w") as f:
        json.dump({"fps": fps, "poses": result}, f)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
