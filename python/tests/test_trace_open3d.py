"""`Scene.trace` against an independent Embree: Open3D's `RaycastingScene` (PyPI `open3d-cpu`)
on the same mesh, the same rays: the same coverage and the same hit distances."""

import numpy as np
import pytest

import raytree
from conftest import SCENES

o3d = pytest.importorskip(
    "open3d",
    reason="Open3D (PyPI open3d-cpu) is not installed: the independent ray-query check skips",
)

BUNNY = SCENES / "obj" / "stanford-bunny" / "stanford-bunny.obj"


def rays_at(lo, hi, n):
    """An n×n grid of parallel rays down −Z over the box's face, and n² rays from a point in
    front of it towards random points of the box (seeded)."""
    xs = np.linspace(lo[0], hi[0], n)
    ys = np.linspace(lo[1], hi[1], n)
    gx, gy = np.meshgrid(xs, ys)
    z = hi[2] + 0.5 * (hi[2] - lo[2])
    grid_o = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)
    grid_d = np.tile([0.0, 0.0, -1.0], (gx.size, 1))
    rng = np.random.default_rng(7)
    centre, size = (lo + hi) / 2, hi - lo
    eye = centre + np.array([0.3, 0.4, 2.0]) * size.max()
    targets = lo + rng.random((n * n, 3)) * size
    point_o = np.tile(eye, (n * n, 1))
    point_d = targets - eye
    o = np.concatenate([grid_o, point_o]).astype(np.float32)
    d = np.concatenate([grid_d, point_d]).astype(np.float32)
    return o, d


def test_trace_agrees_with_open3ds_raycasting_scene():
    scene = raytree.load(BUNNY)
    b = scene.info()["bounds"]
    lo, hi = np.array(b["min"]), np.array(b["max"])
    o, d = rays_at(lo, hi, 160)
    ours = scene.trace(o, d)
    mesh = o3d.t.geometry.TriangleMesh.from_legacy(o3d.io.read_triangle_mesh(str(BUNNY)))
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(mesh)
    theirs = rs.cast_rays(o3d.core.Tensor(np.hstack([o, d]), dtype=o3d.core.Dtype.Float32))
    t_o3d = theirs["t_hit"].numpy()
    hit_ours, hit_o3d = np.isfinite(ours["t"]), np.isfinite(t_o3d)
    assert hit_ours.sum() > 0.2 * len(o), "the rays miss the bunny"
    # Coverage: a ray grazing a silhouette edge may fall either way in two builds.
    disagree = np.count_nonzero(hit_ours != hit_o3d)
    assert disagree <= 1e-3 * len(o), f"{disagree} of {len(o)} rays hit in one and miss in the other"
    both = hit_ours & hit_o3d
    rel = np.abs(ours["t"][both] - t_o3d[both]) / t_o3d[both]
    # Within 1e-5 relative, but for a ray slipping through a crack between two triangles in
    # one build and not the other, which then meets a farther surface (1 of 31 328 here).
    off = np.count_nonzero(rel > 1e-5)
    assert off <= 1e-4 * both.sum(), f"{off} of {both.sum()} hits differ by more than 1e-5 (max {rel.max():.2e})"
