#!/usr/bin/env python3
"""How load, BVH build, render and memory grow with triangles and pixels.

Scenes are made at bench time from the Stanford dragon (scenes/obj/stanford-dragon-100k,
100,000 triangles), as binary glTF in a temporary directory:

- instanced: one dragon placed N times on a grid through EXT_mesh_gpu_instancing
  (10^5 ... 10^9 triangles), and the dragon's first 10^3 and 10^4 triangles placed once;
- unique: N separate dragons, each its own mesh and buffers (10^5 ... 10^8 triangles);
- pixels: one dragon at 480x270 ... 3840x2160.

Each is rendered by a fresh `raytree render --json` process (1 spp, the default rig, the
default EXR layers), timed from raytree's own stage figures; peak memory is the process's
maximum resident set (getrusage of the child). Standard library only:

    cargo build --release
    python3 benches/scale.py [--max-unique 100000000] [--runs 3] [--svg docs/scale.svg]

Prints a Markdown table (medians of --runs; one run of scenes over 10^7 unique triangles) and
writes a log-log plot as SVG.
"""

import argparse
import json
import os
import resource
import statistics
import struct
import subprocess
import sys
import tempfile
from array import array

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DRAGON = os.path.join(ROOT, "scenes/obj/stanford-dragon-100k/dragon.obj")
SPACING = 16.0  # the dragon is 14.1 x 9.9 x 6.3 units
EXTRA = []  # --raytree-args


def read_obj(path):
    """Positions and triangle indices (0-based) of a triangulated OBJ."""
    positions, indices = array("f"), array("I")
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                positions.extend(float(x) for x in line.split()[1:4])
            elif line.startswith("f "):
                corners = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
                for k in range(1, len(corners) - 1):
                    indices.extend((corners[0], corners[k], corners[k + 1]))
    return positions, indices


def grid(n):
    """n translations on a near-cubic grid, SPACING apart."""
    side = max(1, round(n ** (1 / 3)))
    out = []
    for i in range(n):
        x, y, z = i % side, (i // side) % side, i // (side * side)
        out.append((x * SPACING, y * SPACING, z * SPACING))
    return out


def bounds(positions):
    xs, ys, zs = positions[0::3], positions[1::3], positions[2::3]
    return [min(xs), min(ys), min(zs)], [max(xs), max(ys), max(zs)]


class Glb:
    """A minimal binary glTF writer: one buffer, accessors appended to it."""

    def __init__(self):
        self.bin = bytearray()
        self.json = {
            "asset": {"version": "2.0", "generator": "raytree benches/scale.py"},
            "buffers": [],
            "bufferViews": [],
            "accessors": [],
            "meshes": [],
            "nodes": [],
            "scenes": [{"nodes": []}],
            "scene": 0,
        }

    def accessor(self, data, component, kind, count, target=None, lo=None, hi=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data) * 4}
        if target:
            view["target"] = target
        self.bin += data.tobytes()
        self.json["bufferViews"].append(view)
        acc = {"bufferView": len(self.json["bufferViews"]) - 1, "componentType": component,
               "count": count, "type": kind}
        if lo is not None:
            acc["min"], acc["max"] = lo, hi
        self.json["accessors"].append(acc)
        return len(self.json["accessors"]) - 1

    def mesh(self, positions, indices):
        lo, hi = bounds(positions)
        p = self.accessor(positions, 5126, "VEC3", len(positions) // 3, 34962, lo, hi)
        i = self.accessor(indices, 5125, "SCALAR", len(indices), 34963)
        self.json["meshes"].append({"primitives": [{"attributes": {"POSITION": p}, "indices": i}]})
        return len(self.json["meshes"]) - 1

    def node(self, node):
        self.json["nodes"].append(node)
        self.json["scenes"][0]["nodes"].append(len(self.json["nodes"]) - 1)

    def write(self, path):
        self.json["buffers"] = [{"byteLength": len(self.bin)}]
        text = json.dumps(self.json).encode()
        text += b" " * (-len(text) % 4)
        while len(self.bin) % 4:
            self.bin.append(0)
        total = 12 + 8 + len(text) + 8 + len(self.bin)
        with open(path, "wb") as f:
            f.write(struct.pack("<III", 0x46546C67, 2, total))
            f.write(struct.pack("<II", len(text), 0x4E4F534A) + text)
            f.write(struct.pack("<II", len(self.bin), 0x004E4942))
            f.write(self.bin)


def instanced(path, positions, indices, n):
    g = Glb()
    mesh = g.mesh(positions, indices)
    if n == 1:
        g.node({"mesh": mesh})
    else:
        t = array("f", [c for xyz in grid(n) for c in xyz])
        acc = g.accessor(t, 5126, "VEC3", n)
        g.node({"mesh": mesh, "extensions": {"EXT_mesh_gpu_instancing": {
            "attributes": {"TRANSLATION": acc}}}})
        g.json["extensionsUsed"] = ["EXT_mesh_gpu_instancing"]
    g.write(path)


def unique(path, positions, indices, n):
    """n dragons, each with its own copy of the vertices (moved into place) and indices."""
    g = Glb()
    for (dx, dy, dz) in grid(n):
        moved = array("f", positions)
        for k in range(0, len(moved), 3):
            moved[k] += dx
            moved[k + 1] += dy
            moved[k + 2] += dz
        g.node({"mesh": g.mesh(moved, indices)})
    g.write(path)


def measure(raytree, scene, width, height, runs, tmp, unique_triangles=0):
    # Scenes of over 10^7 unique triangles take a minute a run: one run each.
    if unique_triangles > 10**7:
        runs = 1
    rows = []
    peak = None
    for _ in range(runs):
        # A child of its own for each run so that its peak is its own (see run()).
        code = ("import json,resource,subprocess,sys;"
                "p=subprocess.run(sys.argv[1:],capture_output=True,text=True);"
                "sys.stderr.write(p.stderr);"
                "print(json.dumps({'rc':p.returncode,'out':p.stdout,"
                "'rss':resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss*1024}))")
        cmd = [sys.executable, "-c", code, raytree, "render", scene, "--width", str(width),
               "--height", str(height), "--json", "-o", os.path.join(tmp, "out.exr")] + EXTRA
        p = subprocess.run(cmd, capture_output=True, text=True)
        res = json.loads(p.stdout)
        if res["rc"] != 0:
            sys.exit(f"raytree failed on {scene}:\n{p.stderr}")
        rep = json.loads(res["out"])
        rows.append(rep)
        peak = max(peak or 0, res["rss"])
    med = lambda k: statistics.median(r["seconds"][k] for r in rows)
    return {"triangles": rows[0]["triangles"], "load": med("load"), "bvh": med("bvh"),
            "render": med("render"), "write": med("write"), "total": med("total"),
            "peak": peak, "file": os.path.getsize(scene)}


def svg(series, path):
    """A log-log plot: seconds (load, BVH, render) and peak MB against triangles."""
    import math
    w, h, m = 720, 420, 60
    pts = [(r["triangles"], v) for rows in series.values() for r in rows
           for v in (r["load"], r["bvh"], r["render"], r["peak"] / 1e9)]
    xs = [math.log10(x) for x, _ in pts]
    ys = [math.log10(max(y, 1e-4)) for _, y in pts]
    x0, x1 = math.floor(min(xs)), math.ceil(max(xs))
    y0, y1 = math.floor(min(ys)), math.ceil(max(ys))
    X = lambda x: m + (math.log10(x) - x0) / (x1 - x0) * (w - 2 * m)
    Y = lambda y: h - m - (math.log10(max(y, 1e-4)) - y0) / (y1 - y0) * (h - 2 * m)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
           f'font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/>']
    for e in range(x0, x1 + 1):
        out.append(f'<line x1="{X(10**e)}" y1="{m}" x2="{X(10**e)}" y2="{h-m}" stroke="#ddd"/>'
                   f'<text x="{X(10**e)}" y="{h-m+16}" text-anchor="middle">10^{e}</text>')
    for e in range(y0, y1 + 1):
        out.append(f'<line x1="{m}" y1="{Y(10**e)}" x2="{w-m}" y2="{Y(10**e)}" stroke="#ddd"/>'
                   f'<text x="{m-6}" y="{Y(10**e)+4}" text-anchor="end">10^{e}</text>')
    out.append(f'<text x="{w/2}" y="{h-14}" text-anchor="middle">triangles</text>'
               f'<text x="14" y="{h/2}" transform="rotate(-90 14 {h/2})" text-anchor="middle">'
               f'seconds; peak memory in GB</text>')
    colours = {"load": "#1f77b4", "bvh": "#2ca02c", "render": "#d62728", "peak": "#9467bd"}
    dashes = {"instanced": "", "unique": "6,4"}
    legend_y = m
    for name, rows in series.items():
        for key, colour in colours.items():
            val = (lambda r: r["peak"] / 1e9) if key == "peak" else (lambda r, k=key: r[k])
            line = " ".join(f"{X(r['triangles']):.1f},{Y(val(r)):.1f}" for r in rows)
            out.append(f'<polyline points="{line}" fill="none" stroke="{colour}" stroke-width="2" '
                       f'stroke-dasharray="{dashes[name]}"/>')
            out.append(f'<line x1="{w-m-150}" y1="{legend_y}" x2="{w-m-120}" y2="{legend_y}" '
                       f'stroke="{colour}" stroke-width="2" stroke-dasharray="{dashes[name]}"/>'
                       f'<text x="{w-m-114}" y="{legend_y+4}">{key} ({name})</text>')
            legend_y += 15
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--raytree", default=os.path.join(ROOT, "target/release/raytree"))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--max-instanced", type=int, default=2 * 10**9)
    ap.add_argument("--max-unique", type=int, default=10**8)
    ap.add_argument("--min-unique", type=int, default=10**6)
    ap.add_argument("--no-pixels", action="store_true", help="skip the frame-size series")
    ap.add_argument("--raytree-args", default="", help='e.g. "--bvh compact"')
    ap.add_argument("--svg", default=None, help="write the plot here")
    args = ap.parse_args()
    EXTRA.extend(args.raytree_args.split())

    positions, indices = read_obj(DRAGON)
    tris = len(indices) // 3
    series = {"instanced": [], "unique": []}
    with tempfile.TemporaryDirectory() as tmp:
        scene = os.path.join(tmp, "scene.glb")
        print("| scene | triangles | file | load | BVH | render | write | total | peak RSS "
              "| bytes per unique triangle |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        # The smallest scene's peak is the film, the binary and its libraries: what a scene
        # adds above it, per triangle stored once, is the geometry's cost.
        baseline = []

        def row(name, kind, r, unique_triangles):
            series.setdefault(kind, []).append(r)
            baseline.append(baseline[0] if baseline else r["peak"])
            per = (r["peak"] - baseline[0]) / unique_triangles if len(baseline) > 2 else None
            print(f"| {name} | {r['triangles']:,} | {r['file'] / 1e6:.1f} MB | {r['load']:.3f} s "
                  f"| {r['bvh']:.3f} s | {r['render']:.3f} s | {r['write']:.3f} s "
                  f"| {r['total']:.3f} s | {r['peak'] / 1e6:.0f} MB "
                  f"| {'' if per is None else f'{per:.0f}'} |", flush=True)

        for k in (1000, 10000):
            instanced(scene, positions, indices[: 3 * k], 1)
            row(f"dragon's first {k:,} triangles", "instanced",
                measure(args.raytree, scene, args.width, args.height, args.runs, tmp), k)
        for n in (1, 10, 100, 1024, 10240):
            if n * tris > args.max_instanced:
                break
            instanced(scene, positions, indices, n)
            row(f"{n:,} instanced dragon(s)", "instanced",
                measure(args.raytree, scene, args.width, args.height, args.runs, tmp), tris)
        # One dragon is both series' first point.
        if len(series["instanced"]) > 2:
            series["unique"].append(series["instanced"][2])
        n = 10
        while n * tris < args.min_unique:
            n *= 10
        while n * tris <= args.max_unique:
            unique(scene, positions, indices, n)
            row(f"{n:,} unique dragons", "unique",
                measure(args.raytree, scene, args.width, args.height, args.runs, tmp, n * tris),
                n * tris)
            n *= 10
        if not args.no_pixels:
            instanced(scene, positions, indices, 1)
            print()
            print("| pixels | render | write | total |")
            print("|---|---|---|---|")
            for (w, h) in ((480, 270), (960, 540), (1920, 1080), (3840, 2160)):
                r = measure(args.raytree, scene, w, h, args.runs, tmp)
                print(f"| {w}×{h} | {r['render']:.3f} s | {r['write']:.3f} s "
                      f"| {r['total']:.3f} s |", flush=True)
    if args.svg:
        svg({k: v for k, v in series.items() if v}, args.svg)
        print(f"\nplot: {args.svg}")


if __name__ == "__main__":
    main()
