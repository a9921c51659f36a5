#!/usr/bin/env python3
"""The look judge: raytree's renders of glTF models against Blender's Cycles, the same camera,
the same environment map, object pixels compared with FLIP.

For each MODEL x ENVIRONMENT the script

1. renders with raytree (a subprocess):
   `raytree render MODEL --environment ENV --spp SPP --width W --height H
   -o OUT/<model>-<env>.raytree.exr --no-default-lights -q` (plus `--no-file-lights` when
   `raytree render --help` lists it, so the file's own KHR_lights_punctual lights are left out,
   as they are from Cycles; `--file-lights` keeps them in both) plus any extra arguments given
   after `--`;
2. reads raytree's camera from the EXR header (`cameraPosition` v3f, `worldToCamera` m44f in
   OpenEXR's convention — camera looking down +Z, left-handed, Imath row-vector layout —, and
   `fov`, the vertical field of view in degrees) and builds the same camera in Blender
   (glTF's Y-up world (x, y, z) is Blender's Z-up (x, -z, y); sensor fit vertical);
3. renders with Cycles in-process (bpy): factory settings, the model through Blender's own glTF
   importer, every imported light (unless `--file-lights`) and camera deleted, world = an Environment Texture of the
   same .hdr (not rotated: raytree's map convention is the one Blender shows), CPU, a fixed
   number of samples (adaptive sampling and the denoiser off), max bounces 8, the default pixel
   filter, view transform Standard, look None, exposure 0, gamma 1, film transparent (for the
   coverage alpha), a linear float EXR. A second, cheap Cycles render of the same camera with
   every object hidden and the film opaque gives the environment alone: it is the backdrop the
   Cycles object is composited over (so both images show the same environment behind the
   object and their edge pixels mix the same colours), and raytree's background pixels (camera
   rays that missed) are checked against it — that checks the map's orientation and the
   camera. Cycles renders are cached in OUT/cycles/, keyed by model, environment, size,
   samples, camera and the Cycles set-up, so a re-run after raytree changes re-renders only
   raytree;
4. compares on the object's pixels (Cycles' alpha > 0.5): both images in LDR sRGB (clamped to
   [0, 1], sRGB OETF), the FLIP (LDR) map over the whole image, its mean over the object mask =
   "object FLIP"; the luminance ratio = mean Rec.709 luminance (linear) of raytree's object
   pixels / Cycles'; the dark fraction = share of object pixels where raytree's luminance is
   below 10 % of Cycles' while Cycles' is above 0.05; the coverage IoU of the two alphas
   (> 0.5), which is > 0.95 when the cameras agree; the background check (mean absolute
   difference of raytree's missed pixels against Cycles' environment render, linear, and
   relative to the environment's mean);
5. writes OUT/sheet-<model>-<env>.png (raytree | Cycles | FLIP map, magma, with a label bar),
   OUT/results.json (every number, the settings, the command lines and, per model, how
   Blender's importer set up its materials) and prints a table.

Set-up (outside the repository; bpy needs CPython 3.11):

    python3.11 -m venv .venv-look
    .venv-look/bin/pip install -r benches/requirements-look.txt
    # i.e. bpy==5.0.1 "numpy<2" flip-evaluator OpenEXR Pillow

Usage (inside the venv, since it imports bpy; raytree is the subprocess):

    .venv-look/bin/python benches/look_vs_cycles.py --raytree target/release/raytree \\
        --out /tmp/look [--width 320 --height 240] [--spp 8] [--cycles-samples 256] \\
        [--environment FILE.hdr ...] MODEL.gltf [MODEL2.glb ...] [-- extra raytree args]

Without --environment: the two maps studio_small_03_1k and venice_sunset_1k of
../shared/scenes/environments/ (relative to the repository).
"""

import argparse
import contextlib
import hashlib
import json
import math
import os
import shlex
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_ENVIRONMENTS = [
    os.path.join(ROOT, "../shared/scenes/environments", name, name + ".hdr")
    for name in ("studio_small_03_1k", "venice_sunset_1k")
]

# Bump when the Cycles set-up below changes, so cached Cycles renders are not reused.
CYCLES_SETUP_VERSION = 1
MAX_BOUNCES = 8
BACKGROUND_SAMPLES = 16  # the environment-only render: no geometry, converges at once
OBJECT_ALPHA = 0.5  # a pixel belongs to the object when its alpha exceeds this
LABEL_HEIGHT = 18

# glTF's world (right-handed, +Y up) to Blender's (right-handed, +Z up): (x, y, z) -> (x, -z, y).
GLTF_TO_BLENDER = np.array(
    [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64
)
# raytree's camera space (looking down -Z, +Y up, right-handed; Blender's camera space too) <->
# OpenEXR's (looking down +Z, left-handed): flip z. Its own inverse.
FLIP_Z = np.diag([1.0, 1.0, -1.0, 1.0])


# ----------------------------------------------------------------------------------------------
# Small helpers


def log(msg):
    print(msg, flush=True)


def srgb_oetf(linear):
    """Linear [0, 1] -> sRGB-encoded [0, 1] (the piecewise sRGB curve)."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055).astype(
        np.float32
    )


def luminance(rgb):
    """Rec.709 luminance of linear RGB (last axis)."""
    return rgb[..., 0] * 0.2126 + rgb[..., 1] * 0.7152 + rgb[..., 2] * 0.0722


def read_exr(path):
    """(RGBA float32 HxWx4, header dict) of a single-part EXR, via the OpenEXR package."""
    import OpenEXR

    with OpenEXR.File(path) as f:
        header = dict(f.header())
        channels = f.channels()
        if "RGBA" in channels:
            rgba = np.asarray(channels["RGBA"].pixels, dtype=np.float32)
        else:  # channels stored separately
            planes = []
            for name, fill in (("R", 0.0), ("G", 0.0), ("B", 0.0), ("A", 1.0)):
                ch = channels.get(name)
                if ch is None and name != "A":
                    sys.exit(f"{path}: no {name} channel")
                planes.append(
                    None if ch is None else np.asarray(ch.pixels, dtype=np.float32)
                )
            shape = planes[0].shape
            planes = [np.full(shape, 1.0, np.float32) if p is None else p for p in planes]
            rgba = np.stack(planes, axis=-1)
    return rgba, header


def file_key(path):
    st = os.stat(path)
    return {"path": os.path.abspath(path), "size": st.st_size, "mtime": int(st.st_mtime)}


def unique_names(paths):
    """Short names (file stems) for the given files, made unique with a suffix if needed."""
    names, seen = [], {}
    for p in paths:
        stem = os.path.splitext(os.path.basename(p))[0]
        seen[stem] = seen.get(stem, 0) + 1
        names.append(stem if seen[stem] == 1 else f"{stem}_{seen[stem]}")
    return names


@contextlib.contextmanager
def redirect_fds(log_path):
    """Sends the process's stdout and stderr (file descriptors, so C code's output too: Blender
    prints its import and render progress) to log_path for the duration."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(log_path, "a") as f:
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


# ----------------------------------------------------------------------------------------------
# raytree


def raytree_flags(raytree):
    out = subprocess.run([raytree, "render", "--help"], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{raytree} render --help failed:\n{out.stderr}")
    return out.stdout


def render_raytree(a, model, env, out_path, help_text):
    cmd = [
        a.raytree, "render", model, "--environment", env, "--spp", str(a.spp),
        "--width", str(a.width), "--height", str(a.height), "-o", out_path,
        "--no-default-lights", "-q",
    ]
    if "--no-file-lights" in help_text and not a.file_lights:
        cmd.append("--no-file-lights")
    cmd += a.raytree_args
    start = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if out.returncode != 0:
        sys.exit(f"{shlex.join(cmd)} failed ({out.returncode}):\n{out.stderr}")
    return cmd, seconds


def camera_from_header(header, width, height):
    """raytree's camera from its EXR header: Blender's camera-to-world matrix (4x4, rotation
    and translation only), the vertical fov in degrees, and the eye in glTF coordinates."""
    for name in ("worldToCamera", "fov", "cameraPosition"):
        if name not in header:
            sys.exit(f"raytree's EXR has no {name} attribute (an orthographic camera?)")
    # Imath's row-vector layout: p_cam = p_world @ M, so the column-vector matrix is M^T.
    exr_from_world = np.asarray(header["worldToCamera"], dtype=np.float64).reshape(4, 4).T
    camera_from_world = FLIP_Z @ exr_from_world  # raytree's convention: looking down -Z
    world_from_camera = np.linalg.inv(camera_from_world)
    eye = np.asarray(header["cameraPosition"], dtype=np.float64)
    if np.linalg.norm(world_from_camera[:3, 3] - eye) > 1e-3 * max(1.0, np.linalg.norm(eye)):
        sys.exit(f"worldToCamera's eye {world_from_camera[:3, 3]} != cameraPosition {eye}")
    rot = world_from_camera[:3, :3]
    if np.abs(rot.T @ rot - np.eye(3)).max() > 1e-4 or np.linalg.det(rot) < 0:
        sys.exit(f"worldToCamera is not a rotation and a translation:\n{world_from_camera}")
    blender_from_camera = GLTF_TO_BLENDER @ world_from_camera
    fov = float(header["fov"])
    dw = header.get("displayWindow")
    if dw is not None:
        size = (int(dw[1][0] - dw[0][0] + 1), int(dw[1][1] - dw[0][1] + 1))
        if size != (width, height):
            sys.exit(f"raytree rendered {size}, asked for {(width, height)}")
    return blender_from_camera, fov, eye


# ----------------------------------------------------------------------------------------------
# Cycles


def material_summary():
    """How Blender's glTF importer set up each material: the Principled BSDF's linked inputs and
    the values of the inputs that glTF extensions drive, and the glTF-only node group (where the
    importer puts the occlusion texture, which Cycles does not use)."""
    import bpy

    summary = {}
    watched = (
        "Metallic", "Roughness", "IOR", "Alpha", "Specular IOR Level", "Specular Tint",
        "Transmission Weight", "Coat Weight", "Sheen Weight", "Sheen Tint",
        "Emission Color", "Emission Strength",
    )
    for mat in bpy.data.materials:
        if not mat.node_tree:
            continue
        entry = {"linked": [], "values": {}, "other_nodes": []}
        for node in mat.node_tree.nodes:
            if node.bl_idname == "ShaderNodeBsdfPrincipled":
                for inp in node.inputs:
                    if inp.is_linked:
                        entry["linked"].append(f"{inp.name} <- {inp.links[0].from_node.name}")
                    elif inp.name in watched:
                        v = inp.default_value
                        v = round(float(v), 4) if isinstance(v, float) else [
                            round(float(x), 4) for x in v
                        ]
                        entry["values"][inp.name] = v
            elif node.bl_idname == "ShaderNodeGroup":
                used = [i.name for i in node.inputs if i.is_linked]
                entry["other_nodes"].append(
                    f"group {node.node_tree.name if node.node_tree else '?'} "
                    f"(inputs fed: {', '.join(used) or 'none'}; not connected to the BSDF)"
                )
            elif node.bl_idname not in (
                "ShaderNodeOutputMaterial", "ShaderNodeTexImage", "ShaderNodeMapping",
                "ShaderNodeUVMap", "ShaderNodeSeparateColor", "ShaderNodeNormalMap", "ShaderNodeMix",
            ):
                entry["other_nodes"].append(node.bl_idname)
        summary[mat.name] = entry
    return summary


def setup_cycles_scene(model, env, blender_from_camera, fov, clip, width, height,
                       keep_lights=False):
    """Fresh scene: the imported model (no cameras, and no lights unless `keep_lights`), the
    environment, our camera."""
    import bpy
    from mathutils import Matrix

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=model)
    removed = {"LIGHT": 0, "CAMERA": 0}
    for obj in list(bpy.data.objects):
        if obj.type in removed and not (keep_lights and obj.type == "LIGHT"):
            removed[obj.type] += 1
            bpy.data.objects.remove(obj, do_unlink=True)
    scene = bpy.context.scene

    world = bpy.data.worlds.new("environment")
    scene.world = world
    world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    nodes.clear()
    tex = nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(env, check_existing=True)
    tex.projection = "EQUIRECTANGULAR"
    background = nodes.new("ShaderNodeBackground")
    background.inputs["Strength"].default_value = 1.0
    output = nodes.new("ShaderNodeOutputWorld")
    links.new(tex.outputs["Color"], background.inputs["Color"])
    links.new(background.outputs["Background"], output.inputs["Surface"])

    cam_data = bpy.data.cameras.new("raytree")
    cam_data.type = "PERSP"
    cam_data.sensor_fit = "VERTICAL"
    cam_data.angle_y = math.radians(fov)
    cam_data.shift_x = cam_data.shift_y = 0.0
    cam_data.clip_start, cam_data.clip_end = clip
    cam = bpy.data.objects.new("raytree", cam_data)
    scene.collection.objects.link(cam)
    cam.matrix_world = Matrix(blender_from_camera.tolist())
    scene.camera = cam

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.max_bounces = MAX_BOUNCES
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    scene.render.use_border = False
    vs = scene.view_settings
    vs.view_transform, vs.look, vs.exposure, vs.gamma = "Standard", "None", 0.0, 1.0
    im = scene.render.image_settings
    im.file_format = "OPEN_EXR"
    im.color_mode = "RGBA"
    im.color_depth = "32"
    im.exr_codec = "ZIP"
    return scene, {"lights_removed": removed["LIGHT"], "cameras_removed": removed["CAMERA"]}


def cycles_render(scene, samples, transparent, path):
    import bpy

    scene.cycles.samples = samples
    scene.render.film_transparent = transparent
    scene.render.filepath = path
    scene.render.use_file_extension = False
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - start
    if not os.path.exists(path):
        sys.exit(f"Cycles wrote no {path}")
    return seconds


def cycles_renders(a, model, env, name, blender_from_camera, fov, clip):
    """The Cycles object render (film transparent) and the environment-only render, from the
    cache when they are there. Returns (object EXR, background EXR, info dict)."""
    import bpy

    key_src = {
        "model": file_key(model), "environment": file_key(env),
        "size": [a.width, a.height], "samples": a.cycles_samples,
        "camera": [round(float(x), 6) for x in blender_from_camera.flatten()],
        "fov": round(fov, 6), "clip": [float(f"{c:.6g}") for c in clip],
        "setup": CYCLES_SETUP_VERSION, "blender": bpy.app.version_string,
    }
    if a.file_lights:
        key_src["file_lights"] = True
    key = hashlib.sha256(json.dumps(key_src, sort_keys=True).encode()).hexdigest()[:16]
    cache = os.path.join(a.out, "cycles")
    os.makedirs(cache, exist_ok=True)
    obj_path = os.path.join(cache, f"{name}-{key}.exr")
    bg_path = os.path.join(cache, f"{name}-{key}.background.exr")
    info_path = os.path.join(cache, f"{name}-{key}.json")
    if all(os.path.exists(p) for p in (obj_path, bg_path, info_path)):
        with open(info_path) as f:
            info = json.load(f)
        info["cached"] = True
        return obj_path, bg_path, info

    blender_log = os.path.join(a.out, "blender.log")
    with redirect_fds(blender_log):
        scene, removed = setup_cycles_scene(
            model, env, blender_from_camera, fov, clip, a.width, a.height, a.file_lights)
        materials = material_summary()
        seconds = cycles_render(scene, a.cycles_samples, True, obj_path + ".tmp.exr")
        for obj in scene.objects:
            if obj.type != "CAMERA":
                obj.hide_render = True
        bg_seconds = cycles_render(scene, BACKGROUND_SAMPLES, False, bg_path + ".tmp.exr")
    os.replace(bg_path + ".tmp.exr", bg_path)
    os.replace(obj_path + ".tmp.exr", obj_path)
    info = {"seconds": seconds, "background_seconds": bg_seconds, "key": key_src,
            **removed, "materials": materials}
    with open(info_path, "w") as f:
        json.dump(info, f, indent=1)
    info["cached"] = False
    return obj_path, bg_path, info


def imported_lights(model):
    """The KHR_lights_punctual lights a glTF file declares (only counted, for the report)."""
    if model.lower().endswith(".glb"):
        return None
    try:
        with open(model) as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return None
    return len(doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", []))


# ----------------------------------------------------------------------------------------------
# Comparison


def flip_maps(reference_ldr, test_ldr):
    """(raw FLIP map HxW, magma-coloured map HxWx3 in [0, 1]) of two LDR sRGB images."""
    import flip_evaluator as flip

    raw, _, _ = flip.evaluate(reference_ldr, test_ldr, "LDR", inputsRGB=True, applyMagma=False)
    coloured, _, _ = flip.evaluate(reference_ldr, test_ldr, "LDR", inputsRGB=True,
                                   applyMagma=True, computeMeanError=False)
    raw = np.asarray(raw, dtype=np.float32)
    if raw.ndim == 3:
        raw = raw[..., 0]
    return raw, np.asarray(coloured, dtype=np.float32)


def compare(rt_rgba, cy_rgba, bg_rgba):
    rt_rgb, rt_a = rt_rgba[..., :3], rt_rgba[..., 3]
    cy_a = cy_rgba[..., 3]
    # Cycles' colour is premultiplied by its coverage: over its own environment render it is
    # what a camera sees, as raytree's image is (its missed rays show the map).
    cy_rgb = cy_rgba[..., :3] + (1.0 - cy_a[..., None]) * bg_rgba[..., :3]
    mask = cy_a > OBJECT_ALPHA
    rt_mask = rt_a > OBJECT_ALPHA
    union = np.logical_or(mask, rt_mask).sum()
    iou = float(np.logical_and(mask, rt_mask).sum() / union) if union else float("nan")

    rt_ldr, cy_ldr = srgb_oetf(rt_rgb), srgb_oetf(cy_rgb)
    flip_raw, flip_magma = flip_maps(cy_ldr, rt_ldr)
    n = int(mask.sum())
    rt_lum, cy_lum = luminance(rt_rgb), luminance(cy_rgb)
    result = {
        "object_pixels": n,
        "coverage_iou": iou,
        "object_flip": float(flip_raw[mask].mean()) if n else float("nan"),
        "image_flip": float(flip_raw.mean()),
        "luminance_raytree": float(rt_lum[mask].mean()) if n else float("nan"),
        "luminance_cycles": float(cy_lum[mask].mean()) if n else float("nan"),
    }
    result["luminance_ratio"] = (
        result["luminance_raytree"] / result["luminance_cycles"]
        if n and result["luminance_cycles"] > 0 else float("nan")
    )
    dark = mask & (cy_lum > 0.05) & (rt_lum < 0.1 * cy_lum)
    result["dark_fraction"] = float(dark.sum() / n) if n else float("nan")

    # Background check: raytree's pixels that no sample hit show the map; Cycles' environment
    # render shows it everywhere.
    miss = rt_a <= 0.0
    if miss.any():
        diff = np.abs(rt_rgb[miss] - bg_rgba[..., :3][miss])
        env_mean = float(np.abs(bg_rgba[..., :3][miss]).mean())
        result["background_pixels"] = int(miss.sum())
        result["background_mad"] = float(diff.mean())
        result["background_mad_relative"] = float(diff.mean() / env_mean) if env_mean else None
    else:
        result["background_pixels"] = 0
        result["background_mad"] = result["background_mad_relative"] = None
    return result, rt_ldr, cy_ldr, flip_magma


def write_sheet(path, panels, labels, width, height):
    from PIL import Image, ImageDraw

    sheet = Image.new("RGB", (width * len(panels), height + LABEL_HEIGHT), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for i, (panel, label) in enumerate(zip(panels, labels)):
        img = Image.fromarray((np.clip(panel, 0, 1) * 255 + 0.5).astype(np.uint8), "RGB")
        sheet.paste(img, (i * width, LABEL_HEIGHT))
        draw.text((i * width + 4, 3), label, fill=(230, 230, 230))
    sheet.save(path)


# ----------------------------------------------------------------------------------------------


def parse_args(argv):
    extra = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Arguments after `--` are passed to `raytree render`.",
    )
    ap.add_argument("models", nargs="+", metavar="MODEL", help=".gltf or .glb files")
    ap.add_argument("--raytree", required=True, help="the raytree binary")
    ap.add_argument("--out", required=True, help="output directory (also the Cycles cache)")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=8, help="raytree's samples per pixel")
    ap.add_argument("--cycles-samples", type=int, default=256)
    ap.add_argument("--file-lights", action="store_true",
                    help="keep the files' own lights (KHR_lights_punctual) in both renders")
    ap.add_argument("--environment", action="append", metavar="FILE.hdr",
                    help="equirectangular map, repeatable (default: studio_small_03_1k and "
                    "venice_sunset_1k from ../shared/scenes/environments)")
    a = ap.parse_args(argv)
    a.raytree_args = extra
    a.environment = [os.path.abspath(e) for e in (a.environment or DEFAULT_ENVIRONMENTS)]
    a.models = [os.path.abspath(m) for m in a.models]
    a.raytree = os.path.abspath(a.raytree)
    for path in a.models + a.environment + [a.raytree]:
        if not os.path.exists(path):
            sys.exit(f"no such file: {path}")
    return a


def fmt(x, spec):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def main(argv):
    a = parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    open(os.path.join(a.out, "blender.log"), "w").close()  # Blender's output of this run
    help_text = raytree_flags(a.raytree)
    if "--no-file-lights" not in help_text:
        log("note: raytree has no --no-file-lights; files' own lights stay in its renders")
    model_names = unique_names(a.models)
    env_names = unique_names(a.environment)
    rows = []
    for model, mname in zip(a.models, model_names):
        for env, ename in zip(a.environment, env_names):
            name = f"{mname}-{ename}"
            rt_path = os.path.join(a.out, f"{name}.raytree.exr")
            cmd, rt_seconds = render_raytree(a, model, env, rt_path, help_text)
            rt_rgba, header = read_exr(rt_path)
            blender_from_camera, fov, eye = camera_from_header(header, a.width, a.height)
            # A clipping range wide enough for anything in front of the camera, from the camera
            # alone (so the Cycles cache key does not depend on what raytree rendered).
            scale = max(float(np.linalg.norm(eye)), 1e-2)
            clip = (scale * 1e-4, scale * 1e5)
            cy_path, bg_path, info = cycles_renders(
                a, model, env, name, blender_from_camera, fov, clip)
            cy_rgba, _ = read_exr(cy_path)
            bg_rgba, _ = read_exr(bg_path)
            if cy_rgba.shape != rt_rgba.shape:
                sys.exit(f"{name}: Cycles {cy_rgba.shape} vs raytree {rt_rgba.shape}")
            result, rt_ldr, cy_ldr, flip_magma = compare(rt_rgba, cy_rgba, bg_rgba)
            sheet = os.path.join(a.out, f"sheet-{name}.png")
            write_sheet(
                sheet, [rt_ldr, cy_ldr, flip_magma],
                [f"raytree {a.spp} spp  {rt_seconds:.1f} s",
                 f"Cycles {a.cycles_samples} spp  {info['seconds']:.1f} s",
                 f"FLIP  object {result['object_flip']:.3f}  lum {result['luminance_ratio']:.2f}x"],
                a.width, a.height,
            )
            row = {
                "model": mname, "environment": ename, "model_path": model, "environment_path": env,
                **result,
                "raytree_seconds": rt_seconds, "cycles_seconds": info["seconds"],
                "cycles_background_seconds": info["background_seconds"],
                "cycles_cached": info["cached"],
                "raytree_command": shlex.join(cmd),
                "file_lights_declared": imported_lights(model),
                "blender_lights_removed": info.get("lights_removed"),
                "camera": {"eye_gltf": eye.tolist(), "fov_vertical_degrees": fov,
                           "blender_from_camera": blender_from_camera.tolist(),
                           "clip": list(clip)},
                "files": {"raytree": rt_path, "cycles": cy_path, "cycles_background": bg_path,
                          "sheet": sheet},
                "blender_materials": info.get("materials"),
            }
            rows.append(row)
            log(f"{mname:<28} {ename:<20} FLIP {result['object_flip']:.3f}  "
                f"lum {result['luminance_ratio']:.2f}x  IoU {result['coverage_iou']:.3f}  "
                f"bg {fmt(result['background_mad_relative'], '.3f')}"
                f"{'  (Cycles cached)' if info['cached'] else ''}")

    import bpy

    summary = {
        "settings": {"width": a.width, "height": a.height, "spp": a.spp,
                     "cycles_samples": a.cycles_samples, "cycles_max_bounces": MAX_BOUNCES,
                     "cycles_background_samples": BACKGROUND_SAMPLES,
                     "raytree": a.raytree, "raytree_args": a.raytree_args,
                     "blender": bpy.app.version_string,
                     "no_file_lights": "--no-file-lights" in help_text and not a.file_lights,
                     "command": shlex.join([sys.executable] + sys.argv)},
        "results": rows,
    }
    with open(os.path.join(a.out, "results.json"), "w") as f:
        json.dump(summary, f, indent=1)

    head = (f"{'model':<28} {'env':<20} {'objFLIP':>7} {'lum':>6} {'dark':>6} {'IoU':>6} "
            f"{'bgMAD':>7} {'bgRel':>6} {'rt s':>6} {'cy s':>6}")
    log("")
    log(head)
    log("-" * len(head))
    for r in rows:
        log(f"{r['model']:<28} {r['environment']:<20} {r['object_flip']:7.3f} "
            f"{r['luminance_ratio']:5.2f}x {r['dark_fraction']:6.3f} {r['coverage_iou']:6.3f} "
            f"{fmt(r['background_mad'], '7.4f')} {fmt(r['background_mad_relative'], '6.3f')} "
            f"{r['raytree_seconds']:6.2f} {r['cycles_seconds']:6.1f}")
    log(f"\nresults: {os.path.join(a.out, 'results.json')}")


if __name__ == "__main__":
    main(sys.argv[1:])
