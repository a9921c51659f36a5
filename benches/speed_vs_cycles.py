#!/usr/bin/env python3
"""raytree's whole process against Blender's Cycles' at equal error, side by side in one run.

The look judge (`look_vs_cycles.py`) finds Cycles at about 16 samples as far from its own
converged image as raytree at `--spp 8` is (object FLIP ~0.10). This script times both whole
processes on the same file, camera, size and environment map, alternated round by round so a
slow phase of a noisy machine hits both:

- raytree: `raytree render MODEL --environment ENV --spp 8 --width W --height H -o OUT.exr -q`
  (its defaults otherwise: the file's lights, none here for DamagedHelmet, and the map), the
  wall time of the process;
- Cycles: a fresh Python process that imports bpy (Blender's start-up), imports the glTF with
  Blender's own importer, sets the same camera (raytree's, read from its EXR header), the same
  map as the world, CPU, 16 samples, adaptive sampling and the denoiser off, 8 bounces, and
  writes a float EXR: the wall time of that process, and of its render call alone.

It prints the medians, each run, and the ratio Cycles ÷ raytree of the whole processes.

Usage (in the look judge's venv: bpy needs CPython 3.11, see look_vs_cycles.py):

    .venv-look/bin/python benches/speed_vs_cycles.py --raytree target/release/raytree \\
        [--runs 3] [--width 960 --height 720] [--spp 8] [--cycles-samples 16] \\
        [--environment FILE.hdr] [MODEL.gltf]
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import look_vs_cycles as look  # noqa: E402  (the camera and Cycles set-up are the judge's)
from mitsuba_side_by_side import timed  # noqa: E402  (a command's wall time and stdout)

DEFAULT_MODEL = os.path.join(look.ROOT, "scenes/gltf/DamagedHelmet/glTF/DamagedHelmet.gltf")
DEFAULT_ENVIRONMENT = os.path.join(
    look.ROOT, "scenes/environments/studio_small_03_1k/studio_small_03_1k.hdr"
)


def cycles_child(spec_path):
    """The Cycles process: everything from `import bpy` to the EXR on disk."""
    with open(spec_path) as f:
        spec = json.load(f)
    import numpy as np

    start = time.perf_counter()
    with look.redirect_fds(spec["log"]):
        import bpy  # noqa: F401  (Blender's start-up is part of the process)

        scene, _ = look.setup_cycles_scene(
            spec["model"], spec["environment"], np.asarray(spec["camera"]), spec["fov"],
            tuple(spec["clip"]), spec["width"], spec["height"],
        )
        render = look.cycles_render(scene, spec["samples"], False, spec["out"])
    print(json.dumps({"render": render, "inside": time.perf_counter() - start}))


def main(argv):
    if len(argv) == 2 and argv[0] == "--cycles-child":
        cycles_child(argv[1])
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default=DEFAULT_MODEL)
    ap.add_argument("--raytree", required=True)
    ap.add_argument("--environment", default=DEFAULT_ENVIRONMENT)
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--spp", type=int, default=8)
    ap.add_argument("--cycles-samples", type=int, default=16)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args(argv)
    for path in (a.model, a.environment, a.raytree):
        if not os.path.exists(path):
            sys.exit(f"{path}: not found")
    if a.runs < 1:
        sys.exit("--runs must be at least 1")

    tmp = tempfile.mkdtemp(prefix="speed_vs_cycles.")
    rt_out = os.path.join(tmp, "raytree.exr")
    rt_cmd = [
        a.raytree, "render", a.model, "--environment", a.environment, "--spp", str(a.spp),
        "--width", str(a.width), "--height", str(a.height), "-o", rt_out, "-q",
    ]
    # A first, untimed render gives the camera (and warms the file cache for both).
    timed(rt_cmd)
    _, header = look.read_exr(rt_out)
    camera, fov, eye = look.camera_from_header(header, a.width, a.height)
    # The judge's clipping range: wide enough for anything in front of the camera.
    scale = max(float(sum(float(x) ** 2 for x in eye) ** 0.5), 1e-2)
    clip = (scale * 1e-4, scale * 1e5)
    spec = {
        "model": os.path.abspath(a.model), "environment": os.path.abspath(a.environment),
        "camera": camera.tolist(), "fov": fov, "clip": clip, "width": a.width,
        "height": a.height, "samples": a.cycles_samples,
        "out": os.path.join(tmp, "cycles.exr"), "log": os.path.join(tmp, "blender.log"),
    }
    spec_path = os.path.join(tmp, "spec.json")
    with open(spec_path, "w") as f:
        json.dump(spec, f)
    cy_cmd = [sys.executable, os.path.abspath(__file__), "--cycles-child", spec_path]

    rt_times, cy_times, cy_renders = [], [], []
    for run in range(a.runs):
        rt, _ = timed(rt_cmd)
        cy, out = timed(cy_cmd)
        inner = json.loads(out.strip().splitlines()[-1])
        rt_times.append(rt)
        cy_times.append(cy)
        cy_renders.append(inner["render"])
        look.log(f"run {run + 1}: raytree {rt:.2f} s, Cycles {cy:.2f} s "
                 f"(its render call {inner['render']:.2f} s): {cy / rt:.1f}x")
    rt_med, cy_med = statistics.median(rt_times), statistics.median(cy_times)
    look.log(
        f"{os.path.basename(a.model)} {a.width}x{a.height}, {os.path.basename(a.environment)}: "
        f"raytree --spp {a.spp} {rt_med:.2f} s, Cycles {a.cycles_samples} samples "
        f"{cy_med:.2f} s (render call {statistics.median(cy_renders):.2f} s), whole processes, "
        f"medians of {a.runs}: Cycles / raytree = {cy_med / rt_med:.1f}x"
    )


if __name__ == "__main__":
    main(sys.argv[1:])
