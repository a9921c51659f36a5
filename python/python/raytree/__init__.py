"""raytree from Python: load a glTF/OBJ/PLY/STL scene once, render it many times to numpy arrays.

    >>> import raytree
    >>> scene = raytree.load("scenes/gltf/DamagedHelmet/glTF/DamagedHelmet.gltf",
    ...                      environment="scenes/environments/studio_small_03_1k/studio_small_03_1k.hdr")
    >>> img = scene.render(width=320, height=240, spp=8)
    >>> img.rgba.shape
    (240, 320, 4)
    >>> img.write_exr("helmet.exr")      # the file `raytree render` writes with the same options

Every option is the command line's (``raytree render --help``): a keyword argument ``max_depth=3``
is ``--max-depth 3``, ``fresnel=True`` is ``--fresnel``, a tuple ``look_from=(0, 1, 3)`` is
``--look-from 0,1,3``, a list ``light=[...]`` repeats the flag. The defaults, the checks and
the messages are the command's, because the same Rust code parses and renders them.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from ._raytree import NativeImage, NativeScene, SceneError, __version__
from ._raytree import merge as _merge

__all__ = ["load", "merge", "Scene", "Image", "Camera", "SceneError", "__version__"]

PathLike = Union[str, "os.PathLike[str]"]

#: Options that decide how a scene loads: given to :func:`load` (or to :meth:`Scene.render`,
#: which then loads the scene again with them).
SCENE_OPTIONS = (
    "environment",
    "environment_rotate",
    "environment_intensity",
    "time",
    "animation",
    "variant",
    "backend",
    "quality",
    "robust",
    "bvh",
    "embree_config",
)


def _flag_value(value: Any) -> str:
    if isinstance(value, (tuple, list, np.ndarray)):
        return ",".join(_flag_value(v) for v in value)
    # numpy's scalars too (their repr is `np.float64(2.0)` on numpy 2); repr keeps every digit.
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    return os.fspath(value) if isinstance(value, os.PathLike) else str(value)


def _flags(options: Dict[str, Any]) -> List[str]:
    """Keyword arguments as command-line flags (``None`` and ``False`` leave a flag out)."""
    out: List[str] = []
    for name, value in options.items():
        if value is None or value is False:
            continue
        flag = "--" + name.replace("_", "-")
        if name == "tile" and isinstance(value, (tuple, list)):
            # Tile i of n is `--tile i/n`.
            index, count = value
            value = f"{index}/{count}"
        if value is True:
            out.append(flag)
        elif name == "light" and isinstance(value, (list, tuple)) and value and not isinstance(value[0], (int, float)):
            for v in value:
                out += [flag, _flag_value(v)]
        else:
            out += [flag, _flag_value(value)]
    return out


@dataclass(frozen=True)
class Camera:
    """A camera as the command line sets one: ``look_from``/``look_at``/``up`` (world
    points and direction), vertical ``fov`` in degrees, and the image size, or ``name`` (a
    camera of the file, by name or index). Anything left ``None`` is the command's default:
    the file's first camera, else the framing camera."""

    look_from: Optional[Sequence[float]] = None
    look_at: Optional[Sequence[float]] = None
    up: Optional[Sequence[float]] = None
    fov: Optional[float] = None
    width: Optional[int] = None
    height: Optional[int] = None
    name: Optional[Union[str, int]] = None

    def _options(self) -> Dict[str, Any]:
        return {
            "camera": self.name,
            "look_from": self.look_from,
            "look_at": self.look_at,
            "up": self.up,
            "fov": self.fov,
            "width": self.width,
            "height": self.height,
        }


class Image:
    """A rendered image: ``rgba`` (H×W×4 float32, scene-linear), the other layers by name
    (``img["depth"]``, ``"normal"``, ``"albedo"``, ``"object_id"``, ``"material_id"``,
    ``"tree_depth"``), and the EXR/PNG writers of ``raytree render``."""

    def __init__(self, native: NativeImage):
        self._native = native
        self._layers: Dict[str, np.ndarray] = {}

    @property
    def width(self) -> int:
        return self._native.width

    @property
    def height(self) -> int:
        return self._native.height

    def __getitem__(self, layer: str) -> np.ndarray:
        if layer not in self._layers:
            self._layers[layer] = self._native.layer(layer)
        return self._layers[layer]

    @property
    def rgba(self) -> np.ndarray:
        """Scene-linear RGB and coverage alpha, H×W×4 float32."""
        return self["rgba"]

    @property
    def stats(self) -> Dict[str, Any]:
        """Rays by kind, threads, seconds and samples per pixel of the render."""
        return self._native.stats()

    def write_exr(self, path: PathLike) -> None:
        """Writes the OpenEXR file ``raytree render`` writes with the same options (layers,
        half/float, compression and header as the render's options chose)."""
        self._native.write_exr(os.fspath(path))

    def preview_png(self, path: PathLike) -> None:
        """Writes the sRGB preview PNG of ``raytree render --preview``."""
        self._native.preview_png(os.fspath(path))

    def __repr__(self) -> str:
        return f"<raytree.Image {self.width}×{self.height}>"


class Scene:
    """A scene loaded and built once (:func:`load`); render it as often as you like."""

    def __init__(self, native: NativeScene, path: Optional[str]):
        self._native = native
        self.path = path

    def info(self) -> Dict[str, Any]:
        """What ``raytree info --json`` says of the scene, as a dict."""
        return json.loads(self._native.info_json())

    @property
    def warnings(self) -> List[str]:
        """The loader's warnings (the command line prints them on stderr)."""
        return self._native.warnings()

    def camera(self, **kwargs: Any) -> Camera:
        """A :class:`Camera` (same keywords) to pass to :meth:`render`."""
        return Camera(**kwargs)

    def render(
        self,
        camera: Optional[Union[Camera, str, int]] = None,
        width: Optional[int] = None,
        height: Optional[int] = None,
        spp: Optional[int] = None,
        max_depth: Optional[int] = None,
        aovs: Optional[Union[str, Iterable[str]]] = None,
        time: Optional[float] = None,
        crop: Optional[Tuple[int, int, int, int]] = None,
        tile: Optional[Tuple[int, int]] = None,
        **options: Any,
    ) -> Image:
        """Renders as ``raytree render`` would with these options; every one is optional and
        defaults to the command's (the framing camera, 1280×720, 1 spp; the EXR's layers
        depth, normal and albedo besides RGBA — every layer is in the image either way).
        ``camera`` is a :class:`Camera` or the name/index of a file's camera; ``width`` and
        ``height`` override the camera's; ``aovs`` a list or comma-separated string
        (``["depth", "normal"]``, ``"all"``) of the layers the EXR gets; ``crop`` (x0, y0,
        x1, y1), the pixels x0 ≤ x < x1, y0 ≤ y < y1, as ``--crop``; ``tile`` (i, n), band i
        of n for :func:`merge`. The GIL is released while rendering, and Ctrl-C
        (KeyboardInterrupt) cancels it."""
        opts: Dict[str, Any] = {}
        if isinstance(camera, Camera):
            opts.update(camera._options())
        elif camera is not None:
            opts["camera"] = camera
        if width is not None:
            opts["width"] = width
        if height is not None:
            opts["height"] = height
        opts.update(spp=spp, max_depth=max_depth, time=time)
        if aovs is not None:
            opts["aov"] = aovs if isinstance(aovs, str) else ",".join(aovs)
        opts["crop"] = crop
        opts["tile"] = tile
        opts.update(options)
        return Image(self._native.render(_flags(opts)))

    def explain(self, x: int, y: int, **options: Any) -> Dict[str, Any]:
        """The ray tree of pixel (x, y) as nested dicts: ``raytree explain --pixel X,Y
        --json`` (every node with its kind, depth, hit, local term, children's weights and
        share of the pixel, the lights' and the sky's terms). ``options`` are the render's
        (``width``, ``height``, ``max_depth``, a camera's ``look_from``…)."""
        args = _flags(dict(options, pixel=f"{x},{y}", json=True))
        return json.loads(self._native.explain_json(args))

    def trace(
        self, origins: np.ndarray, directions: np.ndarray, tmin: float = 0.0, tmax: float = float("inf")
    ) -> Dict[str, np.ndarray]:
        """Closest hits of N rays (N×3 origins and directions, float32): ``t`` (in units of
        the direction, ∞ for a miss), ``triangle`` (its index within the mesh primitive),
        ``primitive`` (the mesh's primitive), ``instance`` (the placed mesh; −1 for a miss in
        all three), ``uv`` (barycentrics of the triangle's second and third vertices) and
        ``normal`` (geometric, world space) — the query of Open3D's
        ``RaycastingScene.cast_rays``."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        return self._native.trace(o, d, float(tmin), float(tmax))

    def occluded(
        self, origins: np.ndarray, directions: np.ndarray, tmax: float = float("inf"), tmin: float = 0.0
    ) -> np.ndarray:
        """Whether anything lies on each of N rays within [tmin, tmax] (bool array)."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        return self._native.occluded(o, d, float(tmin), float(tmax))

    def __repr__(self) -> str:
        return f"<raytree.Scene {self.path or 'built-in'}>"


def merge(parts: Iterable[PathLike], output: PathLike) -> None:
    """Joins the part EXRs of one tiled or cropped render (``Scene.render(tile=(i, n))``,
    written with ``write_exr``, or ``raytree render --tile``) into ``output`` as ``raytree
    merge`` does: bit for bit the full render's pixels."""
    _merge([os.fspath(p) for p in parts], os.fspath(output))


def load(path: Optional[PathLike] = None, **options: Any) -> Scene:
    """Loads and builds a scene once (no ``path``: the built-in scene), with the command
    line's scene options: ``environment="map.hdr"``, ``environment_rotate``,
    ``environment_intensity``, ``time``, ``animation``, ``variant``, ``backend``
    (``"embree"``/``"obvhs"``), ``quality``, ``robust``, ``bvh``, ``embree_config``. Bad files raise
    :class:`SceneError`, bad options ``ValueError``, with the command line's messages."""
    unknown = sorted(set(options) - set(SCENE_OPTIONS))
    if unknown:
        raise ValueError(
            f"load() takes the scene options {', '.join(SCENE_OPTIONS)}; "
            f"{', '.join(unknown)} belong to render()"
        )
    args = [] if path is None else [os.fspath(path)]
    # A scene file named like a flag must not read as one.
    if args and args[0].startswith("-"):
        args[0] = os.path.join(".", args[0])
    args += _flags(options)
    return Scene(NativeScene(args), None if path is None else os.fspath(path))
