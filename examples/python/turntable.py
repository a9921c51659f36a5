"""A turntable of a glTF model, rendered from Python into one numpy array.

    python examples/python/turntable.py --frames 36 --out turntable/
    python examples/python/turntable.py scenes/gltf/BoxTextured/glTF/BoxTextured.gltf --frames 8 --spp 4

The scene is loaded and its BVH built once; each frame is one ``Scene.render`` from a camera on
a circle around the centre of the scene's bounds, far enough that the whole bounding sphere
fits in the picture. The frames are collected into an N×H×W×4 float32 array (scene-linear
RGBA), saved as ``frames.npy`` in ``--out`` together with an sRGB preview PNG per frame.

(``raytree render --turntable N`` does the same from the command line; this is the version to
start from when the frames go on into numpy, PyTorch or a video writer.)
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

import raytree

try:
    from tqdm import tqdm
except ImportError:  # a progress bar is a nicety, not a dependency

    def tqdm(iterable, **_kwargs):
        print("turntable: no progress bar (pip install tqdm for one)", file=sys.stderr)
        return iterable


ROOT = Path(__file__).resolve().parents[2]
HELMET = ROOT / "scenes" / "gltf" / "DamagedHelmet" / "glTF" / "DamagedHelmet.gltf"
STUDIO = ROOT / "scenes" / "environments" / "studio_small_03_1k" / "studio_small_03_1k.hdr"

#: Vertical field of view of the orbiting camera, in degrees (a normal lens; wider ones
#: distort the model at the distance that fits it).
FOV_DEGREES = 40.0
#: The camera looks down on the model from this far above its equator, so that the top
#: shows as well as the sides.
ELEVATION_DEGREES = 15.0
#: glTF's up axis, which the turntable turns about.
UP = (0.0, 1.0, 0.0)


def fitting_distance(radius: float, fov_degrees: float, aspect: float) -> float:
    """How far from its centre a camera must stand for a sphere of ``radius`` to fit the
    picture: the sphere's tangent cone must fit the narrower of the vertical field of view
    and the horizontal one (narrower than the vertical in a portrait picture)."""
    half_vertical = math.radians(fov_degrees) / 2
    half_horizontal = math.atan(math.tan(half_vertical) * aspect)
    return radius / math.sin(min(half_vertical, half_horizontal))


def orbit(scene: raytree.Scene, frames: int, aspect: float):
    """The cameras of the turntable: ``frames`` positions evenly around the up axis through
    the centre of the scene's bounds, looking at that centre."""
    bounds = scene.info()["bounds"]
    lo, hi = np.array(bounds["min"]), np.array(bounds["max"])
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo)) / 2
    distance = fitting_distance(radius, FOV_DEGREES, aspect)
    elevation = math.radians(ELEVATION_DEGREES)
    for f in range(frames):
        # Frame 0 looks from +Z, glTF's front; each frame turns 360°/N further.
        azimuth = 2 * math.pi * f / frames
        offset = distance * np.array(
            [math.cos(elevation) * math.sin(azimuth), math.sin(elevation), math.cos(elevation) * math.cos(azimuth)]
        )
        # Plain floats: the options become command-line text, and numpy scalars print as
        # "np.float64(…)" there.
        yield raytree.Camera(
            look_from=(centre + offset).tolist(), look_at=centre.tolist(), up=UP, fov=FOV_DEGREES
        )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scene", nargs="?", default=str(HELMET), help="glTF (or OBJ/PLY/STL) file (default: DamagedHelmet)")
    parser.add_argument("--frames", type=int, default=36, help="frames in the full turn (default 36: every 10°)")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--spp", type=int, default=16, help="samples per pixel (default 16)")
    parser.add_argument(
        "--environment", default=str(STUDIO), help="HDR environment map (default: the studio HDR; '' for none)"
    )
    parser.add_argument("--out", type=Path, help="directory for frames.npy and a preview PNG per frame")
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error("--frames must be at least 1")

    # Loading decodes the textures and builds the BVH: once, not once per frame.
    scene = raytree.load(args.scene, environment=args.environment or None)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)

    frames = np.empty((args.frames, args.height, args.width, 4), dtype=np.float32)
    start = time.perf_counter()
    cameras = orbit(scene, args.frames, args.width / args.height)
    for f, camera in enumerate(tqdm(cameras, total=args.frames, desc="turntable", unit="frame")):
        img = scene.render(camera=camera, width=args.width, height=args.height, spp=args.spp)
        frames[f] = img.rgba
        if args.out:
            img.preview_png(args.out / f"frame_{f:03d}.png")
    seconds = time.perf_counter() - start

    if args.out:
        np.save(args.out / "frames.npy", frames)
    where = f" into {args.out}" if args.out else ""
    print(
        f"{args.frames} frames of {args.width}×{args.height} at {args.spp} spp in {seconds:.2f} s "
        f"({seconds / args.frames:.3f} s a frame){where}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
