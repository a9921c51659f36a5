"""A synthetic dataset of a glTF scene from random cameras, as Kubric or BlenderProc make one.

    python examples/python/dataset.py --views 8 --seed 0 --out dataset/
    python examples/python/dataset.py scenes/gltf/BoxTextured/glTF/BoxTextured.gltf --views 100 --out box/

The scene is loaded once; each of K cameras (seeded: the same --seed gives the same cameras)
is placed at a random direction and distance around the centre of the scene's bounds and
looks at it. Every view is one render with every layer (``aovs="all"``), saved as
``view_NNNN.npz`` holding

    rgb          H×W×3 float32  scene-linear colour (Rec. 709 primaries)
    depth        H×W   float32  distance along the camera's viewing axis (z-depth); +inf on a miss
    normal       H×W×3 float32  world-space shading normal, facing the camera; 0 on a miss
    object_id    H×W   uint32   instance index + 1; 0 on a miss
    material_id  H×W   uint32   material index + 1; 0 on a miss
    look_from, look_at, up (3,) float64 and fov () float64 (vertical, degrees): the camera
                 as ``Scene.render`` takes it, to render the view again
    K            3×3   float64  pinhole intrinsics in pixels, OpenCV's convention (pixel
                 centres at integer coordinates, so cx = (W − 1)/2)
    cam_to_world 4×4   float64  camera-to-world transform in OpenCV's camera axes
                 (x right, y down, z forward): a pixel (u, v) with depth z is the world point
                 cam_to_world @ [z·(u − cx)/fx, z·(v − cy)/fy, z, 1]

and ``metadata.json`` lists the views (file, camera) with the scene, image size and seed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

import raytree

ROOT = Path(__file__).resolve().parents[2]
HELMET = ROOT / "scenes" / "gltf" / "DamagedHelmet" / "glTF" / "DamagedHelmet.gltf"
STUDIO = ROOT / "scenes" / "environments" / "studio_small_03_1k" / "studio_small_03_1k.hdr"

#: glTF's up axis.
UP = np.array([0.0, 1.0, 0.0])
#: Cameras stay between a little below the model's equator and well above it (degrees), as
#: a photographer walking round an object on a table would: never straight down the up axis,
#: where "up" would not define the picture's orientation.
ELEVATION_RANGE = (-10.0, 60.0)
#: Distance as a multiple of the one at which the bounding sphere just fits the picture:
#: from filling the frame to a third smaller, so the model is seen at several scales.
DISTANCE_RANGE = (1.0, 1.5)


def fitting_distance(radius: float, fov_degrees: float, aspect: float) -> float:
    """How far from its centre a camera must stand for a sphere of ``radius`` to fit both the
    vertical field of view and the horizontal one."""
    half_vertical = math.radians(fov_degrees) / 2
    half_horizontal = math.atan(math.tan(half_vertical) * aspect)
    return radius / math.sin(min(half_vertical, half_horizontal))


def random_cameras(scene: raytree.Scene, views: int, seed: int, fov: float, aspect: float):
    """``views`` cameras (look_from, look_at) around the centre of the scene's bounds: a
    direction uniform in azimuth and in elevation within ELEVATION_RANGE, a distance within
    DISTANCE_RANGE of the fitting one."""
    bounds = scene.info()["bounds"]
    lo, hi = np.array(bounds["min"]), np.array(bounds["max"])
    centre = (lo + hi) / 2
    fit = fitting_distance(float(np.linalg.norm(hi - lo)) / 2, fov, aspect)
    rng = np.random.default_rng(seed)
    for _ in range(views):
        azimuth = rng.uniform(0.0, 2 * math.pi)
        elevation = math.radians(rng.uniform(*ELEVATION_RANGE))
        distance = fit * rng.uniform(*DISTANCE_RANGE)
        direction = np.array(
            [math.cos(elevation) * math.sin(azimuth), math.sin(elevation), math.cos(elevation) * math.cos(azimuth)]
        )
        yield centre + distance * direction, centre


def intrinsics(width: int, height: int, fov: float) -> np.ndarray:
    """The pinhole matrix K of a camera with vertical field of view ``fov`` (square pixels,
    the principal point at the picture's centre), in OpenCV's pixel convention."""
    f = (height / 2) / math.tan(math.radians(fov) / 2)
    return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])


def camera_to_world(look_from: np.ndarray, look_at: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The 4×4 camera-to-world matrix of a camera at ``look_from`` looking at ``look_at``,
    with OpenCV's camera axes (x right, y down, z forward)."""
    forward = (look_at - look_from) / np.linalg.norm(look_at - look_from)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, down, forward, look_from
    return m


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scene", nargs="?", default=str(HELMET), help="glTF (or OBJ/PLY/STL) file (default: DamagedHelmet)")
    parser.add_argument("--out", type=Path, required=True, help="directory for the views and metadata.json")
    parser.add_argument("--views", type=int, default=8, help="number of random cameras (default 8)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the cameras (default 0)")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--spp", type=int, default=16, help="samples per pixel (default 16)")
    parser.add_argument("--fov", type=float, default=40.0, help="vertical field of view, degrees (default 40)")
    parser.add_argument(
        "--environment", default=str(STUDIO), help="HDR environment map (default: the studio HDR; '' for none)"
    )
    args = parser.parse_args(argv)

    scene = raytree.load(args.scene, environment=args.environment or None)
    args.out.mkdir(parents=True, exist_ok=True)
    K = intrinsics(args.width, args.height, args.fov)

    views = []
    cameras = random_cameras(scene, args.views, args.seed, args.fov, args.width / args.height)
    for k, (look_from, look_at) in enumerate(cameras):
        # .tolist(): the options become command-line text, where a numpy scalar would print
        # as "np.float64(…)".
        camera = raytree.Camera(look_from=look_from.tolist(), look_at=look_at.tolist(), up=UP.tolist(), fov=args.fov)
        img = scene.render(camera=camera, width=args.width, height=args.height, spp=args.spp, aovs="all")
        name = f"view_{k:04d}.npz"
        np.savez_compressed(
            args.out / name,
            rgb=img.rgba[..., :3],
            depth=img["depth"],
            normal=img["normal"],
            object_id=img["object_id"],
            material_id=img["material_id"],
            look_from=look_from,
            look_at=look_at,
            up=UP,
            fov=np.float64(args.fov),
            K=K,
            cam_to_world=camera_to_world(look_from, look_at, UP),
        )
        views.append({"file": name, "look_from": look_from.tolist(), "look_at": look_at.tolist(), "up": UP.tolist(), "fov": args.fov})
        print(f"{name}: from {np.round(look_from, 3).tolist()}", file=sys.stderr)

    metadata = {
        "scene": str(args.scene),
        "environment": args.environment or None,
        "width": args.width,
        "height": args.height,
        "spp": args.spp,
        "seed": args.seed,
        "K": K.tolist(),
        "views": views,
    }
    (args.out / "metadata.json").write_text(json.dumps(metadata, indent=2) + "\n")
    print(f"{len(views)} views of {args.width}×{args.height} into {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
