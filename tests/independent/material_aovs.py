#!/usr/bin/env python3
"""An independent check of raytree's albedo and N AOVs on a glTF model.

Written from the glTF 2.0 specification and raytree's README (its documented PBR -> Phong
mapping and camera conventions), not from raytree's code: it reads the glTF itself (JSON,
buffers, node tree, accessors, images decoded by Pillow), casts the camera rays itself
(Moeller-Trumbore in float64 over every triangle), evaluates the material at each hit and holds
the result against the EXR raytree writes for the same camera.

    material_aovs.py RAYTREE MODEL.gltf [--size W H] [--work DIR]

Albedo = the diffuse reflectance kd the README gives: base colour (factor x texture (sRGB) x
COLOR_0) x (1 - metallic) x (1 - transmission) for metallic-roughness; diffuse x
(1 - max(specular)) for specular-glossiness; the base colour for unlit; x (1 - 0.04 clearcoat)
under a clear coat; x alpha for BLEND materials; 0.8 grey for primitives without a material (raytree's default material,
README "Materials"). N = the interpolated normal (normal-mapped with the file's TANGENTs where
the material has a normal texture; pixels of normal-mapped materials on meshes without TANGENT
are skipped: their tangents are MikkTSpace's; so are meshes without NORMAL, whose normals
raytree generates), turned to the side the ray comes from.

Pixels are compared where both agree on what was hit (depth within 1e-4 relative, the hit not
within 1e-4 of a triangle edge, the material id equal). Exit 0 when at least 99 % of compared
pixels agree within 0.02 (JPEG decoders differ by a level or two) and the median error is below
0.002; 1 otherwise; 2 when the check cannot run (no numpy or Pillow: the caller skips).
"""

import argparse
import base64
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import zlib  # noqa: F401  (EXR parsing below reads uncompressed files only)

try:
    import numpy as np
    from PIL import Image
except ImportError as e:  # the test skips with this reason
    print(f"cannot run: {e}", file=sys.stderr)
    sys.exit(2)


# --- glTF reading -----------------------------------------------------------------------

COMPONENT = {5120: ("b", 1), 5121: ("B", 1), 5122: ("h", 2), 5123: ("H", 2), 5125: ("I", 4), 5126: ("f", 4)}
NORMALISE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def load_uri(folder, uri):
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    from urllib.parse import unquote

    with open(os.path.join(folder, unquote(uri)), "rb") as f:
        return f.read()


class Gltf:
    def __init__(self, path):
        self.folder = os.path.dirname(path)
        with open(path, "rb") as f:
            data = f.read()
        self.glb_bin = None
        if data[:4] == b"glTF":
            length = struct.unpack_from("<I", data, 12)[0]
            self.json = json.loads(data[20 : 20 + length])
            off = 20 + length
            if off + 8 <= len(data):
                blen = struct.unpack_from("<I", data, off)[0]
                self.glb_bin = data[off + 8 : off + 8 + blen]
        else:
            self.json = json.loads(data)
        self.buffers = [
            self.glb_bin if "uri" not in b else load_uri(self.folder, b["uri"])
            for b in self.json.get("buffers", [])
        ]
        self.images = {}

    def accessor(self, index):
        a = self.json["accessors"][index]
        if "sparse" in a:
            raise SystemExit("sparse accessors are not read by this checker")
        fmt, size = COMPONENT[a["componentType"]]
        n = WIDTH[a["type"]]
        view = self.json["bufferViews"][a["bufferView"]]
        buf = self.buffers[view["buffer"]]
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = view.get("byteStride", size * n)
        dt = np.dtype("<" + fmt)
        count = a["count"]
        if count == 0:
            return np.zeros((0, n))
        # Element i's components start at start + i·stride: a strided view of the buffer.
        raw = np.frombuffer(buf, dtype=np.uint8, count=(count - 1) * stride + size * n, offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, size * n), strides=(stride, 1))
        out = np.ascontiguousarray(rows).view(dt).reshape(count, n).astype(np.float64)
        if a.get("normalized") and a["componentType"] in NORMALISE:
            out = np.maximum(out / NORMALISE[a["componentType"]], -1.0)
        return out

    def image(self, index):
        if index not in self.images:
            im = self.json["images"][index]
            if "bufferView" in im:
                v = self.json["bufferViews"][im["bufferView"]]
                raw = self.buffers[v["buffer"]][v.get("byteOffset", 0) : v.get("byteOffset", 0) + v["byteLength"]]
            else:
                raw = load_uri(self.folder, im["uri"])
            import io

            rgba = np.asarray(Image.open(io.BytesIO(raw)).convert("RGBA"), dtype=np.float64) / 255.0
            self.images[index] = rgba
        return self.images[index]


def node_matrix(node):
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = node.get("translation", [0, 0, 0])
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    s = node.get("scale", [1, 1, 1])
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r * np.array(s)
    m[:3, 3] = t
    return m


def srgb_to_linear(c):
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def wrap_index(i, n, mode):
    if mode == 33071:  # CLAMP_TO_EDGE
        return np.clip(i, 0, n - 1)
    if mode == 33648:  # MIRRORED_REPEAT
        m = np.mod(i, 2 * n)
        return np.where(m < n, m, 2 * n - 1 - m)
    return np.mod(i, n)


def sample(img, uv, wrap_s, wrap_t, srgb):
    """Bilinear filtering, texel i's centre at (i + 1/2)/n, colour decoded before filtering."""
    h, w = img.shape[:2]
    tex = img.copy()
    if srgb:
        tex[..., :3] = srgb_to_linear(tex[..., :3])
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = wrap_index(x0, w, wrap_s), wrap_index(x0 + 1, w, wrap_s)
    ya, yb = wrap_index(y0, h, wrap_t), wrap_index(y0 + 1, h, wrap_t)
    top = tex[ya, xa] * (1 - fx) + tex[ya, xb] * fx
    bottom = tex[yb, xa] * (1 - fx) + tex[yb, xb] * fx
    return top * (1 - fy) + bottom * fy


def texture_transform(info, uv):
    t = (info.get("extensions") or {}).get("KHR_texture_transform")
    if not t:
        return uv
    off = np.array(t.get("offset", [0, 0]))
    r = t.get("rotation", 0.0)
    s = np.array(t.get("scale", [1, 1]))
    su = uv * s
    c, sn = math.cos(r), math.sin(r)
    return np.stack([c * su[:, 0] + sn * su[:, 1], -sn * su[:, 0] + c * su[:, 1]], axis=1) + off


# --- the scene's triangles --------------------------------------------------------------


def triangles(g):
    """World-space triangles with their per-corner attributes, one entry per triangle."""
    doc = g.json
    scene = doc["scenes"][doc.get("scene", 0)]
    out = {k: [] for k in ("p", "n", "uv0", "uv1", "col", "tan", "mat", "has_tan", "has_n")}

    def visit(i, parent):
        node = doc["nodes"][i]
        m = parent @ node_matrix(node)
        if "mesh" in node:
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                if prim.get("mode", 4) != 4:
                    continue
                attr = prim["attributes"]
                pos = g.accessor(attr["POSITION"])
                idx = (
                    g.accessor(prim["indices"])[:, 0].astype(np.int64)
                    if "indices" in prim
                    else np.arange(len(pos))
                )
                idx = idx[: len(idx) // 3 * 3].reshape(-1, 3)
                count = len(pos)

                def get(name, width, default):
                    if name in attr:
                        a = g.accessor(attr[name])
                        if a.shape[1] < width:  # COLOR_0 as VEC3
                            a = np.concatenate([a, np.ones((count, width - a.shape[1]))], axis=1)
                        return a
                    return np.tile(default, (count, 1))

                lin = m[:3, :3]
                wp = pos @ lin.T + m[:3, 3]
                nrm = get("NORMAL", 3, [0.0, 0.0, 0.0]) @ np.linalg.inv(lin)
                tan = get("TANGENT", 4, [0.0, 0.0, 0.0, 0.0])
                tan_w = np.concatenate([tan[:, :3] @ lin.T, tan[:, 3:4]], axis=1)
                out["p"].append(wp[idx])
                out["n"].append(nrm[idx])
                out["uv0"].append(get("TEXCOORD_0", 2, [0.0, 0.0])[idx])
                out["uv1"].append(get("TEXCOORD_1", 2, [0.0, 0.0])[idx])
                out["col"].append(get("COLOR_0", 4, [1.0, 1.0, 1.0, 1.0])[idx])
                out["tan"].append(tan_w[idx])
                k = len(idx)
                out["mat"].append(np.full(k, prim.get("material", -1)))
                out["has_tan"].append(np.full(k, "TANGENT" in attr))
                out["has_n"].append(np.full(k, "NORMAL" in attr))
        for c in node.get("children", []):
            visit(c, m)

    for i in scene["nodes"]:
        visit(i, np.eye(4))
    return {k: np.concatenate(v) for k, v in out.items() if v}


# --- the camera and the rays ------------------------------------------------------------


def camera_rays(eye, target, fov_deg, w, h):
    """README "Camera conventions": +Y up, vertical fov, ray of pixel (x, y) through its centre."""
    eye, target = np.array(eye), np.array(target)
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    tan = math.tan(math.radians(fov_deg) / 2)
    ys, xs = np.mgrid[0:h, 0:w]
    sx = (2 * (xs + 0.5) / w - 1) * tan * (w / h)
    sy = (1 - 2 * (ys + 0.5) / h) * tan
    d = fwd + sx[..., None] * right + sy[..., None] * up
    return eye, d.reshape(-1, 3)


def intersect(eye, dirs, p, tile=64, cluster=256):
    """Nearest hit per ray: (t, triangle, u, v), t = inf for a miss (Moeller-Trumbore).

    Triangles are grouped into clusters of `cluster` along a Morton curve of their centroids,
    each with its bounding box; each tile of `tile` rays tests only the triangles of the
    clusters whose box one of its rays enters (a one-level hierarchy: exact, just faster)."""
    centroid = p.mean(axis=1)
    lo, hi = centroid.min(axis=0), centroid.max(axis=0)
    q = ((centroid - lo) / np.maximum(hi - lo, 1e-30) * 1023).astype(np.int64)
    code = np.zeros(len(p), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    order = np.argsort(code, kind="stable")
    p = p[order]
    starts = np.arange(0, len(p), cluster)
    box_lo = np.minimum.reduceat(p.min(axis=1), starts)
    box_hi = np.maximum.reduceat(p.max(axis=1), starts)
    v0, e1, e2 = p[:, 0], p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    s = eye - v0
    q = np.cross(s, e1)
    n = len(dirs)
    best_t = np.full(n, np.inf)
    best_i = np.full(n, -1)
    best_u = np.zeros(n)
    best_v = np.zeros(n)
    for a in range(0, n, tile):
        d = dirs[a : a + tile]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_d = 1.0 / d
            t0 = (box_lo[None] - eye) * inv_d[:, None]
            t1 = (box_hi[None] - eye) * inv_d[:, None]
        near = np.nanmax(np.minimum(t0, t1), axis=2)
        far = np.nanmin(np.maximum(t0, t1), axis=2)
        entered = ((near <= far * (1 + 1e-9)) & (far >= 0)).any(axis=0)
        if not entered.any():
            continue
        idx = np.concatenate([np.arange(c, min(c + cluster, len(p))) for c in starts[entered]])
        pv = np.cross(d[:, None, :], e2[idx][None])
        det = np.einsum("tk,rtk->rt", e1[idx], pv)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = 1.0 / det
            u = np.einsum("tk,rtk->rt", s[idx], pv) * inv
            v = np.einsum("rk,tk->rt", d, q[idx]) * inv
            t = np.einsum("tk,tk->t", e2[idx], q[idx])[None] * inv
            ok = (np.abs(det) > 1e-30) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        t = np.where(ok, t, np.inf)
        i = np.argmin(t, axis=1)
        r = np.arange(len(d))
        found = np.isfinite(t[r, i])
        best_t[a : a + tile] = t[r, i]
        best_i[a : a + tile] = np.where(found, order[idx[i]], -1)
        best_u[a : a + tile] = u[r, i]
        best_v[a : a + tile] = v[r, i]
    return best_t, best_i, best_u, best_v


# --- materials --------------------------------------------------------------------------


def expected(g, tris, hit, u, v, dirs):
    """Albedo and N at each hit; N is NaN where this checker does not know it."""
    doc = g.json
    w = 1 - u - v
    bary = np.stack([w, u, v], axis=1)[:, :, None]

    def interp(key):
        return (tris[key][hit] * bary).sum(axis=1)

    uv = {0: interp("uv0"), 1: interp("uv1")}
    col = interp("col")
    mats = tris["mat"][hit]
    albedo = np.zeros((len(hit), 3))
    p = tris["p"][hit]
    ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    ng = np.where((np.einsum("rk,rk->r", ng, dirs) > 0)[:, None], -ng, ng)
    ns = interp("n")
    ln = np.linalg.norm(ns, axis=1, keepdims=True)
    ns = np.where(ln > 0, ns / np.where(ln > 0, ln, 1), ng)
    # Without NORMAL raytree generates normals its own way: N is not compared there.
    ns[~tris["has_n"][hit]] = np.nan
    for mi in np.unique(mats):
        sel = mats == mi
        if mi < 0:
            # README "Materials": raytree's default material is a light grey diffuse, Kd 0.8
            # (not glTF's default, a rough white metal).
            albedo[sel] = 0.8
            continue
        m = doc["materials"][mi]
        ext = m.get("extensions", {})
        pbr = m.get("pbrMetallicRoughness", {})

        def tex(info, srgb):
            if info is None:
                return np.ones((sel.sum(), 4))
            texture = doc["textures"][info["index"]]
            src = (texture.get("extensions", {}).get("EXT_texture_webp") or {}).get("source", texture.get("source"))
            sampler = doc.get("samplers", [{}])[texture["sampler"]] if "sampler" in texture else {}
            t = (info.get("extensions") or {}).get("KHR_texture_transform") or {}
            coords = uv[t.get("texCoord", info.get("texCoord", 0))][sel]
            coords = texture_transform(info, coords)
            return sample(g.image(src), coords, sampler.get("wrapS", 10497), sampler.get("wrapT", 10497), srgb)

        sg = ext.get("KHR_materials_pbrSpecularGlossiness")
        if sg is not None:
            diffuse = np.array(sg.get("diffuseFactor", [1, 1, 1, 1]))[:3] * tex(sg.get("diffuseTexture"), True)[:, :3]
            spec = np.array(sg.get("specularFactor", [1, 1, 1])) * tex(sg.get("specularGlossinessTexture"), True)[:, :3]
            kd = np.clip(diffuse * col[sel, :3], 0, 1) * (1 - np.clip(spec, 0, 1).max(axis=1, keepdims=True))
            alpha = np.array(sg.get("diffuseFactor", [1, 1, 1, 1]))[3] * tex(sg.get("diffuseTexture"), True)[:, 3:4]
        else:
            base4 = np.array(pbr.get("baseColorFactor", [1, 1, 1, 1])) * tex(pbr.get("baseColorTexture"), True)
            base = np.clip(base4[:, :3] * col[sel, :3], 0, 1)
            alpha = base4[:, 3:4]
            if "KHR_materials_unlit" in ext:
                kd = base
            else:
                mr = tex(pbr.get("metallicRoughnessTexture"), False)
                metallic = np.clip(pbr.get("metallicFactor", 1.0) * mr[:, 2:3], 0, 1)
                tr = ext.get("KHR_materials_transmission", {})
                trans = np.clip(tr.get("transmissionFactor", 0.0) * tex(tr.get("transmissionTexture"), False)[:, 0:1], 0, 1)
                kd = base * (1 - metallic) * (1 - trans)
        if m.get("alphaMode") == "BLEND":
            # README "Materials": BLEND scales the surface terms by alpha (and lets 1 − alpha
            # through).
            kd = kd * np.clip(alpha * col[sel, 3:4], 0, 1)
        cc = ext.get("KHR_materials_clearcoat")
        if cc is not None and "KHR_materials_unlit" not in ext:
            coat = np.clip(cc.get("clearcoatFactor", 0.0) * tex(cc.get("clearcoatTexture"), False)[:, 0:1], 0, 1)
            kd = kd * (1 - 0.04 * coat)
        albedo[sel] = kd
        normal_tex = m.get("normalTexture")
        if normal_tex is not None and "KHR_materials_unlit" not in ext:
            known = sel & tris["has_tan"][hit]
            ns[sel & ~tris["has_tan"][hit]] = np.nan
            if known.any():
                tan = (tris["tan"][hit][known] * bary[known]).sum(axis=1)
                n = ns[known]
                t = tan[:, :3] - n * np.einsum("rk,rk->r", n, tan[:, :3])[:, None]
                t /= np.linalg.norm(t, axis=1, keepdims=True)
                handed = np.where(tris["tan"][hit][known][:, 0, 3] < 0, -1.0, 1.0)[:, None]
                b = np.cross(n, t) * handed
                sub = known[sel]
                texel = tex(normal_tex, False)[sub]
                scale = normal_tex.get("scale", 1.0)
                local = np.stack([(2 * texel[:, 0] - 1) * scale, (2 * texel[:, 1] - 1) * scale, 2 * texel[:, 2] - 1], axis=1)
                bent = t * local[:, 0:1] + b * local[:, 1:2] + n * local[:, 2:3]
                ns[known] = bent / np.linalg.norm(bent, axis=1, keepdims=True)
    # Turned to the side the ray comes from.
    flip = np.einsum("rk,rk->r", ns, ng) < 0
    ns[flip] = -ns[flip]
    return albedo, ns, mats


# --- raytree's EXR (uncompressed scanlines) ---------------------------------------------


def read_exr(path):
    with open(path, "rb") as f:
        data = f.read()
    pos = 8
    channels, window = [], None
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        pos = end + 1
        end = data.index(b"\0", pos)
        pos = end + 1
        size = struct.unpack_from("<i", data, pos)[0]
        pos += 4
        value = data[pos : pos + size]
        pos += size
        if name == "channels":
            q = 0
            while value[q] != 0:
                e = value.index(b"\0", q)
                cname = value[q:e].decode()
                ptype = struct.unpack_from("<i", value, e + 1)[0]
                channels.append((cname, ptype))
                q = e + 1 + 16
        elif name == "dataWindow":
            window = struct.unpack("<4i", value)
        elif name == "compression" and value[0] != 0:
            raise SystemExit("the checker reads uncompressed EXRs (--compression none)")
    pos += 1
    x0, y0, x1, y1 = window
    w, h = x1 - x0 + 1, y1 - y0 + 1
    pos += 8 * h  # offset table
    size = {0: 4, 1: 2, 2: 4}
    dt = {0: "<u4", 1: "<f2", 2: "<f4"}
    out = {c: np.zeros((h, w)) for c, _ in channels}
    for _ in range(h):
        y = struct.unpack_from("<i", data, pos)[0] - y0
        pos += 8
        for c, t in channels:
            out[c][y] = np.frombuffer(data, dtype=dt[t], count=w, offset=pos)
            pos += size[t] * w
    return out


# --- the check --------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("raytree")
    ap.add_argument("model")
    ap.add_argument("--size", nargs=2, type=int, default=[64, 48])
    ap.add_argument("--work", default=None)
    args = ap.parse_args()
    g = Gltf(args.model)
    tris = triangles(g)
    lo, hi = tris["p"].reshape(-1, 3).min(axis=0), tris["p"].reshape(-1, 3).max(axis=0)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    direction = np.array([0.3, 0.25, 1.0]) / np.linalg.norm([0.3, 0.25, 1.0])
    eye = centre + direction * radius * 2.4
    fov = 48.0
    w, h = args.size
    work = args.work or tempfile.mkdtemp()
    exr = os.path.join(work, "aovs.exr")
    fmt = lambda v: ",".join(f"{x:.9g}" for x in v)  # noqa: E731
    # The check samples each texture at the hit point (bilinearly): raytree reads colour
    # textures over each ray's footprint unless told to do the same.
    subprocess.run(
        [args.raytree, "render", args.model, "--width", str(w), "--height", str(h),
         "--look-from", fmt(eye), "--look-at", fmt(centre), "--fov", str(fov),
         "--aov", "depth,normal,albedo,ids", "--float-aovs", "--texture-filter", "bilinear",
         "--compression", "none", "--quiet", "-o", exr],
        check=True,
    )
    aov = read_exr(exr)
    origin, dirs = camera_rays(eye, centre, fov, w, h)
    t, tri, u, v = intersect(origin, dirs, tris["p"])
    depth = aov["Z"].reshape(-1)
    hit = tri >= 0
    # raytree's Z is the distance along the camera's view axis or along the ray: accept either.
    fwd = (centre - eye) / np.linalg.norm(centre - eye)
    dist = t * np.linalg.norm(dirs, axis=1)
    along = t * (dirs @ fwd)
    with np.errstate(invalid="ignore"):
        close_depth = (np.abs(depth - dist) <= 1e-4 * dist) | (
            np.abs(depth - along) <= 1e-4 * np.abs(along)
        )
    same = hit & close_depth
    w_b = 1 - u - v
    inner = same & (np.minimum(np.minimum(u, v), w_b) > 1e-4)
    idx = np.nonzero(inner)[0]
    albedo, normal, mats = expected(g, tris, tri[idx], u[idx], v[idx], dirs[idx] / np.linalg.norm(dirs[idx], axis=1, keepdims=True))
    got_albedo = np.stack([aov[f"albedo.{c}"].reshape(-1)[idx] for c in "RGB"], axis=1)
    got_n = np.stack([aov[f"N.{c}"].reshape(-1)[idx] for c in "XYZ"], axis=1)
    got_mat = aov["materialId"].reshape(-1)[idx].astype(np.int64)
    count = len(g.json.get("materials", []))
    agree_mat = got_mat == np.where(mats >= 0, mats + 1, count + 1)
    ea = np.abs(got_albedo - albedo).max(axis=1)[agree_mat]
    known_n = agree_mat & np.isfinite(normal).all(axis=1)
    en = np.abs(got_n - normal).max(axis=1)[known_n]
    name = os.path.basename(args.model)
    if os.environ.get("MATERIAL_AOVS_DEBUG"):
        bad = np.nonzero(agree_mat)[0][ea > 0.02]
        for b in bad[:10]:
            y, x = divmod(idx[b], w)
            print(f"  pixel ({x}, {y}) material {mats[b]}: want {albedo[b]}, got {got_albedo[b]}")
    ok = True
    for what, e in (("albedo", ea), ("N", en)):
        if len(e) == 0:
            print(f"{name}: {what}: no pixels to compare")
            continue
        within = float((e <= 0.02).mean())
        med = float(np.median(e))
        print(f"{name}: {what}: {len(e)} pixels, {within * 100:.2f} % within 0.02, median error {med:.2e}, max {e.max():.3g}")
        ok &= within >= 0.99 and med < 2e-3
    print(f"{name}: {hit.sum()} of {w * h} rays hit, {len(idx)} compared ({agree_mat.sum()} with the same material)")
    if len(idx) < 0.3 * hit.sum() or agree_mat.mean() < 0.98:
        ok = False
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
