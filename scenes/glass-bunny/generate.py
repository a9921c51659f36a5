#!/usr/bin/env python3
"""Writes glass-bunny.glb: the Stanford bunny in refracting glass (KHR_materials_transmission,
_ior, _volume) on a checkered floor, with a camera and two KHR_lights_punctual point lights.

Run from this folder: python3 generate.py (reads ../obj/stanford-bunny/stanford-bunny.obj).
The output is committed; this script documents how it was made.
"""
import json
import struct

SCALE = 10.0  # the scan is in metres of a 15 cm bunny; make it 1.5 units tall

verts, faces = [], []
with open("../obj/stanford-bunny/stanford-bunny.obj") as f:
    for line in f:
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            verts.append([float(x) * SCALE for x in w[1:4]])
        elif w[0] == "f":
            idx = [int(c.split("/")[0]) - 1 for c in w[1:]]
            for i in range(1, len(idx) - 1):
                faces.append((idx[0], idx[i], idx[i + 1]))
miny = min(v[1] for v in verts)
cx = sum(v[0] for v in verts) / len(verts)
cz = sum(v[2] for v in verts) / len(verts)
verts = [[v[0] - cx, v[1] - miny, v[2] - cz] for v in verts]

# Checkered floor: N×N squares, two materials.
N, HALF = 8, 4.0
floor = {0: ([], []), 1: ([], [])}
step = 2 * HALF / N
for i in range(N):
    for j in range(N):
        p, t = floor[(i + j) % 2]
        b = len(p)
        x0, z0 = -HALF + i * step, -HALF + j * step
        p += [[x0, 0, z0], [x0, 0, z0 + step], [x0 + step, 0, z0 + step], [x0 + step, 0, z0]]
        t += [(b, b + 1, b + 2), (b, b + 2, b + 3)]

blob = bytearray()
views, accessors = [], []

def add(data, fmt, count, comp, kind, target, minmax=None):
    while len(blob) % 4:
        blob.append(0)
    off = len(blob)
    for item in data:
        blob.extend(struct.pack(fmt, *item))
    views.append({"buffer": 0, "byteOffset": off, "byteLength": len(blob) - off, "target": target})
    acc = {"bufferView": len(views) - 1, "componentType": comp, "count": count, "type": kind}
    if minmax:
        acc["min"], acc["max"] = minmax
    accessors.append(acc)
    return len(accessors) - 1

def mesh_prims(p, t, material):
    lo = [min(v[k] for v in p) for k in range(3)]
    hi = [max(v[k] for v in p) for k in range(3)]
    pa = add(p, "<3f", len(p), 5126, "VEC3", 34962, (lo, hi))
    ia = add(t, "<3I", len(t) * 3, 5125, "SCALAR", 34963)
    return {"attributes": {"POSITION": pa}, "indices": ia, "material": material}

meshes = [
    {"name": "bunny", "primitives": [mesh_prims(verts, faces, 0)]},
    {"name": "floor", "primitives": [mesh_prims(*floor[0], 1), mesh_prims(*floor[1], 2)]},
]
while len(blob) % 4:
    blob.append(0)

doc = {
    "asset": {"version": "2.0", "generator": "raytree scenes/glass-bunny/generate.py"},
    "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume",
                       "KHR_lights_punctual"],
    # Candela, as glTF has it: 683 cd are one unit of radiant intensity in Blender's (and
    # raytree's default) photometric conversion.
    "extensions": {"KHR_lights_punctual": {"lights": [
        {"name": "key", "type": "point", "color": [1.0, 0.95, 0.9], "intensity": 28.0 * 683},
        {"name": "fill", "type": "point", "color": [0.8, 0.9, 1.0], "intensity": 9.0 * 683},
    ]}},
    "scene": 0,
    "scenes": [{"nodes": [0, 1, 2, 3, 4],
                "extras": {"raytree": {"background": [0.35, 0.42, 0.55], "ambient": [0.03, 0.03, 0.03]}}}],
    "nodes": [
        {"name": "bunny", "mesh": 0},
        {"name": "floor", "mesh": 1},
        {"name": "camera", "camera": 0, "translation": [0.4, 1.5, 4.2],
         "rotation": [-0.1218693, 0.0, 0.0, 0.9925462]},
        {"name": "key light", "translation": [-2.5, 5.0, 3.0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"name": "fill light", "translation": [3.0, 2.5, 2.0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
    ],
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.6, "znear": 0.05}}],
    "materials": [
        {"name": "glass", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0,
                                                   "roughnessFactor": 0.0},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 0.92},
                        "KHR_materials_ior": {"ior": 1.5},
                        "KHR_materials_volume": {"thicknessFactor": 1.0}}},
        {"name": "tile dark", "pbrMetallicRoughness": {"baseColorFactor": [0.08, 0.1, 0.3, 1],
                                                       "metallicFactor": 0.0, "roughnessFactor": 1.0}},
        {"name": "tile light", "pbrMetallicRoughness": {"baseColorFactor": [0.85, 0.85, 0.8, 1],
                                                        "metallicFactor": 0.0, "roughnessFactor": 1.0}},
    ],
    "meshes": meshes,
    "accessors": accessors,
    "bufferViews": views,
    "buffers": [{"byteLength": len(blob)}],
}
js = json.dumps(doc, separators=(",", ":")).encode()
while len(js) % 4:
    js += b" "
total = 12 + 8 + len(js) + 8 + len(blob)
with open("glass-bunny.glb", "wb") as f:
    f.write(struct.pack("<III", 0x46546C67, 2, total))
    f.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
    f.write(struct.pack("<II", len(blob), 0x004E4942) + bytes(blob))
print(f"glass-bunny.glb: {len(faces)} bunny triangles, {total} bytes")
