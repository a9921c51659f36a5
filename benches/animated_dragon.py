#!/usr/bin/env python3
"""Writes dragon-spin.gltf (+ .bin) into a folder: the Stanford dragon (100k triangles, from
scenes/obj/stanford-dragon-100k) standing still beside a small cube that an animation turns
half around in 2 s. The benchmark of a sequence's per-frame BVH cost: only the cube moves, so
a frame should cost a top-level rebuild, not the dragon's BVH.

    python3 benches/animated_dragon.py /tmp/spin
    raytree render /tmp/spin/dragon-spin.gltf --frames 0..48:4 -o /tmp/spin/f.##.exr --json

numpy only; the dragon's licence is that of scenes/obj/stanford-dragon-100k.
"""
import json
import pathlib
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
OBJ = HERE.parent / "scenes/obj/stanford-dragon-100k/dragon.obj"


def read_obj(path):
    vs, fs = [], []
    for line in open(path):
        if line.startswith("v "):
            vs.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            idx = [int(t.split("/")[0]) for t in line.split()[1:]]
            fs.extend([idx[0] - 1, idx[k] - 1, idx[k + 1] - 1] for k in range(1, len(idx) - 1))
    v = np.array(vs, np.float32)
    lo, hi = v.min(0), v.max(0)
    return (v - (lo + hi) / 2) / (hi - lo).max() * 2, np.array(fs, np.uint32)


def main(out):
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    v, f = read_obj(OBJ)
    s = 0.15
    cube = np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)], np.float32)
    cube_faces = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.uint32)
    times = np.array([0, 1, 2], np.float32)
    turns = np.array([[0, 0, 0, 1], [0, 0.7071068, 0, 0.7071068], [0, 1, 0, 0]], np.float32)
    blobs = [v, f, cube, cube_faces, times, turns]
    data, views = b"", []
    for b in blobs:
        data += b"\0" * (-len(data) % 4)
        views.append({"buffer": 0, "byteOffset": len(data), "byteLength": b.nbytes})
        data += b.tobytes()
    (out / "dragon-spin.bin").write_bytes(data)
    vec3 = lambda view, a: {"bufferView": view, "componentType": 5126, "count": len(a),
                            "type": "VEC3", "min": a.min(0).tolist(), "max": a.max(0).tolist()}
    index = lambda view, a: {"bufferView": view, "componentType": 5125, "count": a.size,
                             "type": "SCALAR"}
    gltf = {
        "asset": {"version": "2.0", "generator": "raytree benches/animated_dragon.py"},
        "buffers": [{"uri": "dragon-spin.bin", "byteLength": len(data)}],
        "bufferViews": views,
        "accessors": [
            vec3(0, v), index(1, f), vec3(2, cube), index(3, cube_faces),
            {"bufferView": 4, "componentType": 5126, "count": 3, "type": "SCALAR",
             "min": [0], "max": [2]},
            {"bufferView": 5, "componentType": 5126, "count": 3, "type": "VEC4"},
        ],
        "meshes": [
            {"name": "dragon", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]},
            {"name": "cube", "primitives": [{"attributes": {"POSITION": 2}, "indices": 3}]},
        ],
        "nodes": [{"name": "dragon", "mesh": 0},
                  {"name": "cube", "mesh": 1, "translation": [0.9, 0.3, 0.3]}],
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0,
        "animations": [{
            "name": "spin",
            "samplers": [{"input": 4, "output": 5, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}}],
        }],
    }
    (out / "dragon-spin.gltf").write_text(json.dumps(gltf))
    print(out / "dragon-spin.gltf", f"{len(f)} dragon triangles")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
