"""One frame rendered in tiles over a Ray cluster, merged bit for bit into the full frame.

    pip install ray
    python examples/python/ray_cluster.py --tiles 8 --width 1920 --height 1080 --spp 16 --out frame/
    python examples/python/ray_cluster.py --address auto --tiles 64 ...    # an existing cluster

Each Ray task renders one tile (``Scene.render(tile=(i, n))``: a band of whole rows, as
``raytree render --tile i/n``) and returns its part EXR's bytes; the driver writes the parts
to ``OUT/parts/`` and joins them with ``raytree.merge`` into ``OUT/frame.exr``, the same file,
pixel for pixel, as one process rendering the whole frame (every pixel's samples depend only
on the pixel and the options, never on the tile, the thread count or the machine).

The tasks run on a pool of Ray actors, one per worker process: an actor loads the scene (textures
decoded, BVH built) once when it starts and renders every tile it is handed from it, so a worker
that renders ten tiles loads once, not ten times. Tiles are handed out as actors fall idle, so
more tiles than workers evens out bands that cost more (the subject) against cheap ones (sky).

On a real cluster every node needs raytree installed and the scene and environment files at the
same path (a shared file system), because the workers open them by name. The default,
without --address, starts a local cluster of two CPUs.
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

import ray
from ray.util import ActorPool

import raytree

ROOT = Path(__file__).resolve().parents[2]
HELMET = ROOT / "scenes" / "gltf" / "DamagedHelmet" / "glTF" / "DamagedHelmet.gltf"
STUDIO = ROOT / "scenes" / "environments" / "studio_small_03_1k" / "studio_small_03_1k.hdr"

#: CPUs of the local cluster started when no --address is given (a laptop's share).
LOCAL_CPUS = 2


@ray.remote
class TileRenderer:
    """One worker process: the scene, loaded once, and the tiles rendered from it."""

    def __init__(self, scene: str, environment: str | None, threads: int):
        self.scene = raytree.load(scene, environment=environment)
        # Render with as many threads as Ray gave this actor CPUs, so that actors sharing
        # a node do not oversubscribe it.
        self.threads = threads

    def render_tile(self, i: int, n: int, options: dict) -> dict:
        start = time.perf_counter()
        img = self.scene.render(tile=(i, n), threads=self.threads, **options)
        # The part file carries what raytree.merge checks (the job's digest, the tile's
        # window), so ship the file itself, not the pixels.
        with tempfile.TemporaryDirectory() as tmp:
            part = Path(tmp) / "part.exr"
            img.write_exr(part)
            data = part.read_bytes()
        worker = f"{socket.gethostname()}:{os.getpid()}"  # pids alone repeat across nodes
        return {"tile": i, "exr": data, "worker": worker, "seconds": time.perf_counter() - start}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scene", nargs="?", default=str(HELMET), help="glTF (or OBJ/PLY/STL) file (default: DamagedHelmet)")
    parser.add_argument("--address", help="Ray cluster to join ('auto', or ray://HOST:PORT); default: start a local one")
    parser.add_argument("--tiles", type=int, default=4, help="tiles (bands of rows), one Ray task each (default 4)")
    parser.add_argument("--workers", type=int, help="actors, each loading the scene once (default: the cluster's CPUs / --cpus-per-worker)")
    parser.add_argument("--cpus-per-worker", type=int, default=1, help="CPUs (render threads) per actor (default 1)")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--spp", type=int, default=16, help="samples per pixel (default 16)")
    parser.add_argument("--aovs", help="layers besides the beauty, as `raytree render --aov` (default: the command's)")
    parser.add_argument(
        "--environment", default=str(STUDIO), help="HDR environment map (default: the studio HDR; '' for none)"
    )
    parser.add_argument("--out", type=Path, default=Path("ray_frame"), help="directory for parts/ and frame.exr")
    args = parser.parse_args(argv)
    if args.tiles < 1:
        parser.error("--tiles must be at least 1")

    # Workers open the files by name, from their own working directory: absolute paths.
    scene = os.path.abspath(args.scene)
    environment = os.path.abspath(args.environment) if args.environment else None
    # Every tile must be rendered with the same options (merge refuses parts of different jobs).
    options = {"width": args.width, "height": args.height, "spp": args.spp, "aovs": args.aovs}

    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=LOCAL_CPUS, include_dashboard=False)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        workers = args.workers or max(1, cpus // args.cpus_per_worker)
        workers = min(workers, args.tiles)  # an actor with no tile would load the scene for nothing
        actors = [
            TileRenderer.options(num_cpus=args.cpus_per_worker).remote(scene, environment, args.cpus_per_worker)
            for _ in range(workers)
        ]

        start = time.perf_counter()
        parts_dir = args.out / "parts"
        parts_dir.mkdir(parents=True, exist_ok=True)
        parts, tiles_by_worker = [], {}
        pool = ActorPool(actors)
        tasks = pool.map_unordered(lambda actor, i: actor.render_tile.remote(i, args.tiles, options), range(args.tiles))
        for result in tasks:
            path = parts_dir / f"part.{result['tile']:03d}.exr"
            path.write_bytes(result["exr"])
            parts.append(path)
            tiles_by_worker.setdefault(result["worker"], []).append(result["tile"])
            print(f"tile {result['tile']}/{args.tiles}: {result['seconds']:.2f} s on {result['worker']}", file=sys.stderr)
    finally:
        ray.shutdown()

    frame = args.out / "frame.exr"
    raytree.merge(sorted(parts), frame)
    seconds = time.perf_counter() - start
    spread = ", ".join(f"{worker}: tiles {sorted(t)}" for worker, t in sorted(tiles_by_worker.items()))
    print(f"{args.tiles} tiles of {args.width}×{args.height} on {workers} workers ({spread}) in {seconds:.2f} s → {frame}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
