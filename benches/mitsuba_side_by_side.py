#!/usr/bin/env python3
"""raytree against Mitsuba 3's CLI (`scalar_rgb`) on the same job, side by side in one run.

The job: the Stanford bunny at 1920x1080, one camera sample per pixel, one point light,
direct lighting only (raytree `--max-depth 0`; Mitsuba's `direct` integrator with one emitter
sample and no BSDF sample), a linear EXR written to disk. Both run as a user runs them, a fresh
process each time, alternating, timed from outside (process start to exit); raytree with its
default AOVs (Z, N, albedo) unless --raytree-args says otherwise.

    pip install mitsuba            # 3.x wheels, scalar_rgb included
    cargo build --release
    python3 benches/mitsuba_side_by_side.py --runs 5 [--raytree-args "--half"]

Prints every run, the medians and raytree's median / Mitsuba's median.
"""

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUNNY = os.path.join(ROOT, "scenes/obj/stanford-bunny/stanford-bunny.obj")
EYE, TARGET, UP, FOV = (-0.017, 0.13, 0.33), (-0.017, 0.11, 0.0), (0, 1, 0), 30.0
LIGHT, POWER = (0.3, 0.5, 0.5), 0.4
WIDTH, HEIGHT = 1920, 1080

SCENE = """<scene version="3.0.0">
  <integrator type="direct"><integer name="emitter_samples" value="1"/>
    <integer name="bsdf_samples" value="0"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="{fov}"/><string name="fov_axis" value="y"/>
    <transform name="to_world"><lookat origin="{eye}" target="{target}" up="{up}"/></transform>
    <sampler type="independent"><integer name="sample_count" value="1"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/>
      <rfilter type="box"/><string name="pixel_format" value="rgba"/></film>
  </sensor>
  <emitter type="point"><point name="position" x="{lx}" y="{ly}" z="{lz}"/>
    <rgb name="intensity" value="{power}"/></emitter>
  <shape type="obj"><string name="filename" value="{obj}"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8"/></bsdf></shape>
</scene>
"""


def csv(v):
    return ",".join(str(x) for x in v)


def timed(cmd):
    start = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if out.returncode != 0:
        sys.exit(f"{shlex.join(cmd)} failed:\n{out.stderr}")
    return seconds, out.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--raytree", default=os.path.join(ROOT, "target/release/raytree"))
    ap.add_argument("--mitsuba", default="mitsuba")
    ap.add_argument("--raytree-args", default="", help="extra raytree render options")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="raytree-vs-mitsuba-")
    xml = os.path.join(tmp, "bunny.xml")
    with open(xml, "w") as f:
        f.write(
            SCENE.format(
                fov=FOV, eye=csv(EYE), target=csv(TARGET), up=csv(UP), w=WIDTH, h=HEIGHT,
                lx=LIGHT[0], ly=LIGHT[1], lz=LIGHT[2], power=POWER, obj=BUNNY,
            )
        )
    raytree = [
        a.raytree, "render", BUNNY, "--width", str(WIDTH), "--height", str(HEIGHT),
        "--max-depth", "0", "--look-from", csv(EYE), "--look-at", csv(TARGET),
        "--up", csv(UP), "--fov", str(FOV), "--attenuation", "0,0,1",
        "--light", f"point:{csv(LIGHT)}:{POWER},{POWER},{POWER}", "--ambient", "0,0,0",
        "--json", "-q", "-o", os.path.join(tmp, "raytree.exr"),
    ] + shlex.split(a.raytree_args)
    mitsuba = [a.mitsuba, "-m", "scalar_rgb", "-o", os.path.join(tmp, "mitsuba.exr"), xml]
    ours, theirs, stages = [], [], []
    for run in range(a.runs):
        t, out = timed(raytree)
        ours.append(t)
        stages.append(json.loads(out)["seconds"])
        m, _ = timed(mitsuba)
        theirs.append(m)
        s = stages[-1]
        print(
            f"run {run + 1}: raytree {t:.3f} s (load {s['load']:.3f}, bvh {s['bvh']:.3f}, "
            f"render {s['render']:.3f}, write {s['write']:.3f})   mitsuba {m:.3f} s"
        )
    r, mi = statistics.median(ours), statistics.median(theirs)
    size = lambda n: os.path.getsize(os.path.join(tmp, n)) / 1e6
    print(
        f"median: raytree {r:.3f} s ({size('raytree.exr'):.2f} MB)  mitsuba scalar_rgb "
        f"{mi:.3f} s ({size('mitsuba.exr'):.2f} MB)  ratio {r / mi:.2f}"
    )
    print(f"files in {tmp}")


if __name__ == "__main__":
    main()
