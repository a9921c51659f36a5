"""The scripts of examples/python, run as a user runs them (a subprocess of this interpreter) at
tiny sizes, and what they write checked: the turntable's frame array, the dataset's arrays and
cameras, the Ray cluster's merged frame against one process's render, pixel for pixel."""

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

import raytree
from conftest import ROOT, SCENES, same_pixels

EXAMPLES = ROOT / "examples" / "python"
HELMET = SCENES / "gltf" / "DamagedHelmet" / "glTF" / "DamagedHelmet.gltf"
STUDIO = SCENES / "environments" / "studio_small_03_1k" / "studio_small_03_1k.hdr"
WIDTH, HEIGHT = 32, 24
SIZE = ["--width", str(WIDTH), "--height", str(HEIGHT)]

# Runs a script with tqdm unimportable (a None in sys.modules makes `import tqdm` fail), as on
# a machine without it: python -c HIDE_TQDM SCRIPT ARGS...
HIDE_TQDM = (
    "import runpy, sys; sys.modules['tqdm'] = None; sys.argv = sys.argv[1:]; "
    "runpy.run_path(sys.argv[0], run_name='__main__')"
)


def run(script, *args, prefix=()):
    """Runs examples/python/SCRIPT ARGS with this interpreter; the completed process, checked."""
    command = [sys.executable, *prefix, str(EXAMPLES / script), *map(str, args)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"{' '.join(command)} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done


def not_black(rgb):
    return np.isfinite(rgb).all() and rgb.max() > 0.05


@pytest.mark.parametrize("tqdm", ["as installed", "hidden"])
def test_turntable_collects_the_frames_into_one_array(tmp_path, tqdm):
    hide = tqdm == "hidden"
    frames = 2
    done = run(
        "turntable.py", *SIZE, "--spp", "1", "--frames", frames, "--out", tmp_path,
        prefix=["-c", HIDE_TQDM] if hide else [],
    )
    has_tqdm = not hide and importlib.util.find_spec("tqdm") is not None
    assert ("pip install tqdm" in done.stderr) != has_tqdm, done.stderr
    array = np.load(tmp_path / "frames.npy")
    assert array.shape == (frames, HEIGHT, WIDTH, 4) and array.dtype == np.float32
    assert all(not_black(f[..., :3]) for f in array)
    assert not np.array_equal(array[0], array[1]), "the camera did not move between frames"
    assert all((tmp_path / f"frame_{f:03d}.png").is_file() for f in range(frames))


def test_dataset_writes_every_layer_and_the_camera_per_view(tmp_path):
    views = 2
    run("dataset.py", *SIZE, "--spp", "1", "--views", views, "--seed", "7", "--out", tmp_path)
    metadata = json.loads((tmp_path / "metadata.json").read_text())
    assert len(metadata["views"]) == views and metadata["seed"] == 7
    shapes = {
        "rgb": ((HEIGHT, WIDTH, 3), np.float32),
        "depth": ((HEIGHT, WIDTH), np.float32),
        "normal": ((HEIGHT, WIDTH, 3), np.float32),
        "object_id": ((HEIGHT, WIDTH), np.uint32),
        "material_id": ((HEIGHT, WIDTH), np.uint32),
        "look_from": ((3,), np.float64),
        "look_at": ((3,), np.float64),
        "fov": ((), np.float64),
        "K": ((3, 3), np.float64),
        "cam_to_world": ((4, 4), np.float64),
    }
    scene = raytree.load(HELMET)
    cameras = []
    for entry in metadata["views"]:
        view = np.load(tmp_path / entry["file"])
        for key, (shape, dtype) in shapes.items():
            assert view[key].shape == shape and view[key].dtype == dtype, (key, view[key].shape, view[key].dtype)
        assert not_black(view["rgb"])
        hit = view["object_id"] > 0
        assert hit.any() and (view["material_id"][hit] > 0).all()
        assert np.isfinite(view["depth"][hit]).all() and np.isinf(view["depth"][~hit]).all()
        assert np.allclose(entry["look_from"], view["look_from"])
        cameras.append(view["look_from"])

        # The camera matrices are the render's: the rays they give through the pixel centres
        # hit where the depth layer says (at 1 spp a pixel's sample is its centre).
        K, pose = view["K"], view["cam_to_world"]
        v, u = np.mgrid[0:HEIGHT, 0:WIDTH]
        rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(u.shape)], -1) @ pose[:3, :3].T
        origins = np.broadcast_to(pose[:3, 3], rays.shape).reshape(-1, 3)
        t = scene.trace(origins, rays.reshape(-1, 3))["t"].reshape(HEIGHT, WIDTH)  # z = 1: t is z-depth
        assert np.array_equal(np.isfinite(t), hit)
        assert np.allclose(t[hit], view["depth"][hit], rtol=1e-5)
    assert not np.allclose(cameras[0], cameras[1]), "two views from the same place"

    # Seeded: the same seed gives the same cameras.
    again = tmp_path / "again"
    run("dataset.py", *SIZE, "--spp", "1", "--views", views, "--seed", "7", "--out", again)
    assert json.loads((again / "metadata.json").read_text())["views"] == metadata["views"]


def test_ray_cluster_merges_its_tiles_into_the_single_process_render(tmp_path, oiiotool):
    pytest.importorskip(
        "ray", reason="ray (PyPI `ray`) is not installed in this environment, so the Ray example is not run"
    )
    out = tmp_path / "ray"
    tiles, spp, aovs = 2, 2, "all"
    run("ray_cluster.py", *SIZE, "--spp", spp, "--aovs", aovs, "--tiles", tiles, "--out", out)
    assert len(list((out / "parts").glob("part.*.exr"))) == tiles
    full = tmp_path / "full.exr"
    raytree.load(HELMET, environment=STUDIO).render(width=WIDTH, height=HEIGHT, spp=spp, aovs=aovs).write_exr(full)
    same, report = same_pixels(oiiotool, out / "frame.exr", full)
    assert same, report
