"""The Python package against the command line: the same EXR bits, the same numbers in numpy,
the same errors as exceptions, and a render that lets other Python threads run."""

import threading
import time

import numpy as np
import pytest

import raytree
from conftest import SCENES, same_pixels

BOX = SCENES / "gltf" / "BoxTextured" / "glTF" / "BoxTextured.gltf"
STUDIO = SCENES / "environments" / "studio_small_03_1k" / "studio_small_03_1k.hdr"


def test_the_quick_start_shape():
    scene = raytree.load(BOX)
    assert scene.render(width=64, height=48).rgba.shape == (48, 64, 4)


@pytest.mark.parametrize(
    "path, load_options, render_options, cli_options",
    [
        (None, {}, {"width": 96, "height": 54, "spp": 2}, ["--width", "96", "--height", "54", "--spp", "2"]),
        (
            BOX,
            {"environment": STUDIO},
            {"width": 80, "height": 60, "spp": 4, "aovs": "all", "max_depth": 3},
            ["--environment", STUDIO, "--width", "80", "--height", "60", "--spp", "4", "--aov", "all", "--max-depth", "3"],
        ),
    ],
)
def test_a_render_writes_the_exr_of_the_command_line(tmp_path, cli, oiiotool, path, load_options, render_options, cli_options):
    scene = raytree.load(path, **load_options)
    img = scene.render(**render_options)
    ours = tmp_path / "python.exr"
    img.write_exr(ours)
    theirs = tmp_path / "cli.exr"
    cli("render", *([] if path is None else [path]), *cli_options, "-q", "-o", theirs)
    same, report = same_pixels(oiiotool, ours, theirs)
    assert same, report
    # The numpy beauty is the film the file was written from.
    assert img.rgba.dtype == np.float32 and img.rgba.shape == (img.height, img.width, 4)
    assert np.isfinite(img.rgba).all() and img.rgba[..., :3].max() > 0.05, "a black picture"


def test_many_views_of_one_loaded_scene_keep_the_loaded_scene(tmp_path):
    scene = raytree.load(BOX)
    a = scene.render(width=48, height=36, look_from=(2, 1.5, 3), look_at=(0, 0, 0))
    b = scene.render(camera=raytree.Camera(look_from=(2, 1.5, 3), look_at=(0, 0, 0)), width=48, height=36)
    c = scene.render(width=48, height=36, look_from=(-2, 1.5, 3), look_at=(0, 0, 0))
    assert np.array_equal(a.rgba, b.rgba)
    assert not np.array_equal(a.rgba, c.rgba)


def test_layers_come_as_numpy_arrays_of_their_kind():
    img = raytree.load(BOX).render(width=40, height=30, aovs="all")
    assert img["depth"].shape == (30, 40) and img["depth"].dtype == np.float32
    assert img["normal"].shape == (30, 40, 3)
    assert img["object_id"].dtype == np.uint32 and img["object_id"].max() >= 1
    covered = img["object_id"] > 0
    assert np.isfinite(img["depth"][covered]).all() and np.isinf(img["depth"][~covered]).all()
    with pytest.raises(KeyError):
        img["no such layer"]


def test_info_is_the_json_of_raytree_info(cli):
    ours = raytree.load(BOX).info()
    import json

    theirs = json.loads(cli("info", BOX, "--json").stdout)
    for key in ("triangles", "materials", "plan", "bounds", "extensions"):
        assert ours[key] == theirs[key], key


def test_bad_files_and_options_raise_with_the_command_lines_messages(tmp_path):
    with pytest.raises(raytree.SceneError, match="nothing.gltf"):
        raytree.load(tmp_path / "nothing.gltf")
    broken = tmp_path / "broken.gltf"
    broken.write_text('{"asset": {"version": "2.0"}, "meshes": [')
    with pytest.raises(raytree.SceneError, match="broken.gltf"):
        raytree.load(broken)
    scene = raytree.load(BOX)
    with pytest.raises(ValueError, match="spp"):
        scene.render(spp=0)
    with pytest.raises(ValueError, match="--no-such-option"):
        scene.render(no_such_option=1)
    with pytest.raises(ValueError, match="render"):
        raytree.load(BOX, spp=4)
    with pytest.raises(OSError):
        scene.render(width=8, height=8).write_exr(tmp_path / "no" / "such" / "dir" / "x.exr")
    # The scene is still usable after the errors.
    assert scene.render(width=8, height=8).rgba.shape == (8, 8, 4)


def test_a_second_thread_runs_while_rendering():
    scene = raytree.load(BOX, environment=STUDIO)
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=tick)
    t.start()
    try:
        start = time.perf_counter()
        img = scene.render(width=320, height=240, spp=8)
        end = time.perf_counter()
    finally:
        stop.set()
        t.join()
    during = [x for x in ticks if start < x < end]
    # The GIL is released: the ticker kept ticking through the render (not one tick for it all).
    assert len(during) >= 5, f"{len(during)} ticks in a {end - start:.3f} s render"
    assert img.rgba[..., :3].max() > 0.05


def test_trace_finds_the_box_and_misses_beside_it():
    scene = raytree.load(BOX)
    origins = np.array([[0.0, 0.0, 5.0], [0.0, 5.0, 5.0]], np.float32)
    directions = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]], np.float32)
    hits = scene.trace(origins, directions)
    assert hits["t"][0] == pytest.approx(4.5, rel=1e-5) and np.isinf(hits["t"][1])
    assert hits["instance"][0] >= 0 and hits["instance"][1] == -1
    assert hits["triangle"][0] >= 0 and hits["triangle"][1] == -1
    assert np.allclose(hits["normal"][0], [0, 0, 1], atol=1e-5)
    assert list(scene.occluded(origins, directions)) == [True, False]
    assert list(scene.occluded(origins, directions, tmax=4.0)) == [False, False]
    with pytest.raises(ValueError):
        scene.trace(origins[:, :2], directions[:, :2])


def test_tiles_merge_into_the_full_render_bit_for_bit(tmp_path, oiiotool):
    scene = raytree.load(BOX, environment=STUDIO)
    options = dict(width=64, height=48, spp=2)
    parts = []
    for i in range(3):
        part = tmp_path / f"part{i}.exr"
        scene.render(tile=(i, 3), **options).write_exr(part)
        parts.append(part)
    raytree.merge(parts, tmp_path / "merged.exr")
    scene.render(**options).write_exr(tmp_path / "full.exr")
    same, report = same_pixels(oiiotool, tmp_path / "merged.exr", tmp_path / "full.exr")
    assert same, report
    with pytest.raises(raytree.SceneError):
        raytree.merge([tmp_path / "nothing.exr"], tmp_path / "x.exr")


def test_explain_gives_the_pixels_tree_as_dicts(cli):
    import json

    ours = raytree.load().explain(640, 300, max_depth=3)
    theirs = json.loads(cli("explain", "--pixel", "640,300", "--max-depth", "3", "--json").stdout)
    assert ours["nodes"] == theirs["nodes"]
    assert ours["pixel_value"] == theirs["pixel_value"] and len(ours["nodes"]) >= 2


def test_ctrl_c_cancels_a_render_promptly():
    import os
    import signal

    scene = raytree.load(BOX, environment=STUDIO)
    # Python turns SIGINT into KeyboardInterrupt only where its parent left the signal alone:
    # a job started in the background by a non-interactive shell inherits it ignored.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    # A render of several seconds; SIGINT (Ctrl-C) a fraction of a second into it.
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            scene.render(width=1280, height=720, spp=64)
    finally:
        timer.join()
        signal.signal(signal.SIGINT, previous)
    elapsed = time.perf_counter() - start
    assert elapsed < 2.0, f"the render went on for {elapsed:.2f} s after Ctrl-C"
    # The scene renders again afterwards.
    assert scene.render(width=16, height=12).rgba.shape == (12, 16, 4)


def test_a_crop_is_the_full_frames_pixels_and_numpy_values_are_options():
    scene = raytree.load(BOX)
    full = scene.render(width=40, height=30, look_from=np.array([2.0, 1.5, 3.0]), look_at=(0, 0, 0))
    part = scene.render(width=40, height=30, look_from=(2.0, 1.5, 3.0), look_at=(0, 0, 0), crop=(4, 6, 20, 18))
    assert part.rgba.shape == (12, 16, 4)
    assert np.array_equal(part.rgba, full.rgba[6:18, 4:20])
