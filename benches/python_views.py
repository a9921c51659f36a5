"""Many views of one scene: the Python package (load once, render N times) against N
`raytree render` processes (each loading the file and building the BVH again).

    .venv/bin/python benches/python_views.py [--views 100] [--width 320 --height 240]
        [--raytree target/release/raytree] [SCENE]

Prints the seconds of each side and their ratio; the views circle the scene at its framing
distance, the same cameras on both sides, alternated in one run (CLI view k, then Python view
k) so that the noise of a shared machine falls on both."""

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import raytree

ROOT = Path(__file__).resolve().parents[1]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", nargs="?", default=str(ROOT / "scenes/gltf/DamagedHelmet/glTF/DamagedHelmet.gltf"))
    p.add_argument("--views", type=int, default=100)
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    p.add_argument("--raytree", default=str(ROOT / "target/release/raytree"))
    a = p.parse_args()

    start = time.perf_counter()
    scene = raytree.load(a.scene)
    load = time.perf_counter() - start
    b = scene.info()["bounds"]
    lo, hi = b["min"], b["max"]
    centre = [(x + y) / 2 for x, y in zip(lo, hi)]
    radius = math.dist(lo, hi) / 2
    distance = radius / math.sin(math.radians(20)) * 1.05

    def eye(k):
        angle = 2 * math.pi * k / a.views
        return (centre[0] + distance * math.sin(angle), centre[1] + 0.3 * distance, centre[2] + distance * math.cos(angle))

    py_seconds, cli_seconds = load, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.views):
            e = eye(k)
            cmd = [a.raytree, "render", a.scene, "--width", str(a.width), "--height", str(a.height),
                   "--look-from", ",".join(map(repr, e)), "--look-at", ",".join(map(repr, centre)),
                   "-q", "-o", f"{tmp}/cli.exr"]
            t = time.perf_counter()
            subprocess.run(cmd, check=True)
            cli_seconds += time.perf_counter() - t
            t = time.perf_counter()
            img = scene.render(width=a.width, height=a.height, look_from=e, look_at=centre)
            img.write_exr(f"{tmp}/py.exr")
            py_seconds += time.perf_counter() - t
    print(f"{a.views} views of {Path(a.scene).name} at {a.width}×{a.height}")
    print(f"  raytree render, one process a view: {cli_seconds:8.2f} s  ({cli_seconds / a.views * 1e3:.1f} ms a view)")
    print(f"  Python, loaded once ({load:.2f} s of it): {py_seconds:8.2f} s  ({py_seconds / a.views * 1e3:.1f} ms a view)")
    print(f"  Python costs {py_seconds / cli_seconds:.3f} of the command line (1/{cli_seconds / py_seconds:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
