"""Blender's silhouette of a glTF file at given times: which of the given rays hit the file's
meshes as Blender's glTF importer poses them (skins and shape keys evaluated at frame
t × fps), cast with Blender's own BVH (mathutils.bvhtree) against the evaluated triangles.

Usage: python3 silhouette.py FILE.gltf RAYS.json OUT.json T [T ...]   (needs PyPI `bpy`)
RAYS.json: {"origins": [[x, y, z], ...], "directions": [[x, y, z], ...]} in glTF's world
coordinates (glTF (x, y, z) is Blender (x, -z, y)); OUT.json: {T: [0 or 1 per ray]}.
"""
import json
import sys

import bpy  # noqa: F401  (importing bpy makes mathutils importable)
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from posing import import_file, posed_meshes


def main(argv):
    path, rays_path, out, times = argv[0], argv[1], argv[2], argv[3:]
    with open(rays_path) as f:
        rays = json.load(f)
    scene, fps = import_file(path)
    result = {}
    for arg in times:
        verts, polys = [], []
        for v, p in posed_meshes(scene, fps, arg):
            base = len(verts)
            verts.extend(Vector(x) for x in v)
            polys.extend([base + i for i in poly] for poly in p)
        tree = BVHTree.FromPolygons(verts, polys, all_triangles=False)
        hits = []
        for o, d in zip(rays["origins"], rays["directions"]):
            loc, _, _, _ = tree.ray_cast(Vector(o), Vector(d))
            hits.append(0 if loc is None else 1)
        result[arg] = hits
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
