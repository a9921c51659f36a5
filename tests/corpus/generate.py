#!/usr/bin/env python3
"""Writes the hostile-input corpus next to this script (tests/corpus/).

Run from anywhere: `python3 tests/corpus/generate.py [OUT_DIR]` (default: this folder). The
output is deterministic and the files are committed; `tests/hostile_input.rs` renders each one
through the `raytree` binary and checks the exit code and message listed in its table (keep the
two in step when adding a case: a test fails when a scene file here has no entry, and another
when this script's output differs from the committed files).

Every glTF case is a one-triangle scene broken in one way. Binary data goes into base64 data
URIs (one file per case) unless the case is about external files. Text cases (OBJ, MTL, PNG
that is not a PNG) are written as plain text.
"""

import base64
import json
import os
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = sys.argv[1] if len(sys.argv) > 1 else HERE

POSITIONS = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]


def f32s(points):
    return b"".join(struct.pack("<3f", *p) for p in points)


def u16s(values):
    data = b"".join(struct.pack("<H", v) for v in values)
    return data + b"\0" * (-len(data) % 4)


def data_uri(data):
    return "data:application/octet-stream;base64," + base64.b64encode(data).decode()


def triangle(positions=POSITIONS, indices=(0, 1, 2), uri=None):
    """A valid glTF document (dict) of one indexed triangle; the buffer is a data URI unless
    `uri` is given, in which case it names an external file of the same bytes."""
    pos = f32s(positions)
    idx = u16s(indices)
    data = pos + idx
    return {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(positions), "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": len(indices), "type": "SCALAR"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
            {"buffer": 0, "byteOffset": len(pos), "byteLength": 2 * len(indices)},
        ],
        "buffers": [{"byteLength": len(data), "uri": uri if uri is not None else data_uri(data)}],
    }, data


def glb(doc, binary):
    """A GLB container of `doc` (its buffer 0 becomes the BIN chunk) and `binary`."""
    doc = json.loads(json.dumps(doc))
    doc["buffers"][0].pop("uri", None)
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<I", len(text)) + b"JSON" + text
    chunks += struct.pack("<I", len(binary)) + b"BIN\0" + binary
    return b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks


def png(width, height, raw=b""):
    """A PNG of the given header size whose pixel data is `raw` (deflated); any size is allowed,
    so that headers can lie."""
    import zlib

    def chunk(kind, data):
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    def stored(data):
        # A zlib stream of one stored (uncompressed) deflate block, written out byte by byte:
        # zlib.compress's output depends on the zlib build (zlib-ng differs), this does not.
        assert len(data) < 65536
        block = b"\x01" + struct.pack("<HH", len(data), len(data) ^ 0xFFFF) + data
        return b"\x78\x01" + block + struct.pack(">I", zlib.adler32(data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", stored(raw))
            + chunk(b"IEND", b""))


def write(name, content):
    if isinstance(content, dict):
        content = json.dumps(content, indent=1).encode() + b"\n"
    elif isinstance(content, str):
        content = content.encode()
    with open(os.path.join(OUT, name), "wb") as f:
        f.write(content)


def main():
    ok, ok_bin = triangle()

    # 0-byte files of every format.
    for name in ["empty.obj", "empty.gltf", "empty.glb"]:
        write(name, b"")

    # Truncation: JSON cut mid-token; GLB cut in its header, in the JSON chunk, in the BIN chunk.
    text = json.dumps(ok, indent=1)
    write("truncated.gltf", text[: len(text) // 2])
    whole = glb(ok, ok_bin)
    write("truncated-header.glb", whole[:7])
    write("truncated-json.glb", whole[:40])
    write("truncated-bin.glb", whole[: len(whole) - 8])
    # A GLB whose header claims more bytes than it has (same bytes, larger declared length).
    write("overlong.glb", whole[:8] + struct.pack("<I", 1 << 30) + whole[12:])

    # Bad offsets and strides.
    d, _ = triangle()
    d["accessors"][0]["byteOffset"] = 4000
    write("accessor-offset.gltf", d)
    d, _ = triangle()
    d["bufferViews"][0]["byteOffset"] = 1 << 40
    write("view-offset.gltf", d)
    d, _ = triangle()
    d["bufferViews"][0]["byteStride"] = 4  # smaller than a VEC3 of f32 (12 bytes)
    write("stride-small.gltf", d)
    d, _ = triangle()
    d["bufferViews"][0]["byteStride"] = 252  # 3 elements 252 bytes apart: past the view
    write("stride-overrun.gltf", d)

    # Index out of range (vertex 7 of 3), and an attribute naming a missing accessor.
    d, _ = triangle(indices=(0, 1, 7))
    write("index-out-of-range.gltf", d)
    d, _ = triangle()
    d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 9
    write("accessor-missing.gltf", d)

    # 2^31 elements declared over a 36-byte view: positions, indices, and one without a view.
    d, _ = triangle()
    d["accessors"][0]["count"] = 2**31
    write("count-2e31-positions.gltf", d)
    d, _ = triangle()
    d["accessors"][1]["count"] = 2**31
    write("count-2e31-indices.gltf", d)
    d, _ = triangle()
    del d["accessors"][0]["bufferView"]
    d["accessors"][0]["count"] = 2**31
    write("count-2e31-no-view.gltf", d)
    d, _ = triangle()
    # A sparse accessor claiming 2^31 substitutions backed by 6 bytes of indices.
    d["accessors"][0]["sparse"] = {
        "count": 2**31,
        "indices": {"bufferView": 1, "componentType": 5123},
        "values": {"bufferView": 0},
    }
    write("count-2e31-sparse.gltf", d)
    d, _ = triangle()
    d["buffers"][0]["byteLength"] = 2**31
    write("buffer-length-2e31.gltf", d)

    # Buffer URIs: outside the folder, absolute, missing.
    for name, uri in [("uri-parent.gltf", "../../etc/passwd"),
                      ("uri-absolute.gltf", "/etc/passwd"),
                      ("uri-file-scheme.gltf", "file:///etc/passwd"),
                      ("uri-missing.gltf", "missing.bin")]:
        d, _ = triangle(uri=uri)
        write(name, d)

    # Non-finite positions in the binary buffer, as .gltf and as .glb.
    nan = float("nan")
    inf = float("inf")
    d, b = triangle(positions=[(0.0, 0.0, 0.0), (nan, 0.0, 0.0), (0.0, 1.0, 0.0)])
    write("nan-position.gltf", d)
    write("nan-position.glb", glb(d, b))
    d, b = triangle(positions=[(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, -inf, 0.0)])
    write("inf-position.gltf", d)

    # Zero-area triangles are dropped with a warning (documented); with nothing left it is an
    # error, else the render goes ahead.
    d, _ = triangle(positions=[(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0)])
    write("zero-area.gltf", d)
    d, _ = triangle(positions=POSITIONS + [(2.0, 0.0, 0.0)], indices=(0, 1, 2, 0, 1, 3))
    write("warn-zero-area.gltf", d)

    # 2^24 zeros without a buffer view (sparse-only accessor) from a 44-byte buffer: refused
    # before allocating, by the decoding budget (16 x buffer bytes + 1 MiB).
    d, _ = triangle()
    del d["accessors"][0]["bufferView"]
    d["accessors"][0]["count"] = 2**24
    d["accessors"][0]["sparse"] = {
        "count": 3,
        "indices": {"bufferView": 1, "componentType": 5123},
        "values": {"bufferView": 0},
    }
    del d["meshes"][0]["primitives"][0]["indices"]
    write("viewless-2e24.gltf", d)

    # An image that is not an image.
    write("not-an-image.png", "This is text, not a PNG.\n")
    d, _ = triangle()
    d["images"] = [{"uri": "not-an-image.png"}]
    d["textures"] = [{"source": 0}]
    d["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
    d["meshes"][0]["primitives"][0]["material"] = 0
    write("not-an-image.gltf", d)

    # Material, light and camera numbers too large for f32 (1e39 reads as infinity).
    d, _ = triangle()
    d["materials"] = [{"name": "hot", "pbrMetallicRoughness": {"baseColorFactor": [1e39, 1, 1, 1]}}]
    d["meshes"][0]["primitives"][0]["material"] = 0
    write("inf-material.gltf", d)
    d, _ = triangle()
    d["extensionsUsed"] = ["KHR_lights_punctual"]
    d["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 1e39,
                                                           "name": "sun"}]}}
    d["nodes"].append({"extensions": {"KHR_lights_punctual": {"light": 0}}})
    d["scenes"][0]["nodes"].append(1)
    write("inf-light.gltf", d)
    d, _ = triangle()
    d["cameras"] = [{"type": "perspective", "name": "eye",
                     "perspective": {"yfov": 1e39, "znear": 0.1}}]
    d["nodes"].append({"camera": 0})
    d["scenes"][0]["nodes"].append(1)
    write("inf-camera.gltf", d)

    # Images whose header lies: no pixels, and 100000 x 100000 (40 GB of RGBA) from 100 bytes.
    write("zero-size.png", png(0, 0))
    write("huge-size.png", png(100000, 100000, b"\0" * 100))
    for image in ["zero-size", "huge-size"]:
        d, _ = triangle()
        d["images"] = [{"uri": image + ".png"}]
        d["textures"] = [{"source": 0}]
        d["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        d["meshes"][0]["primitives"][0]["material"] = 0
        write(image + "-image.gltf", d)
        write(image + "-image.mtl", "newmtl t\nmap_Kd %s.png\n" % image)
        write(image + "-image.obj",
              "mtllib %s-image.mtl\nusemtl t\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n" % image)

    # OBJ: negative and huge indices, an index past isize, NaN/Inf text, a bad texcoord index.
    tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
    write("negative-index.obj", tri + "f -5 1 2\n")
    write("huge-index.obj", tri + "f 1 2 99999999999\n")
    write("index-past-isize.obj", tri + "f 1 2 99999999999999999999\n")
    write("zero-index.obj", tri + "f 0 1 2\n")
    write("nan-position.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    write("inf-position.obj", "v 0 0 0\nv 1 0 0\nv 0 -inf 0\nf 1 2 3\n")
    write("overflow-position.obj", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n")
    write("negative-texcoord-index.obj", tri + "vt 0 0\nf 1/-5 2/-5 3/-5\n")
    write("negative-normal-index.obj", tri + "vn 0 0 1\nf 1//-9 2//-9 3//-9\n")
    write("huge-normal-index.obj", tri + "vn 0 0 1\nf 1//7000000000000000000 2//1 3//1\n")
    write("zero-area.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    write("warn-zero-area.obj", tri + "v 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 2\n")
    # Colours with too few numbers (tobj unwraps a 3-array: found by the fuzzer).
    write("colour-two-numbers.mtl", "newmtl m\nKd 0.78 0.7878\n")
    write("colour-two-numbers.obj", "mtllib colour-two-numbers.mtl\nusemtl m\n" + tri + "f 1 2 3\n")
    write("colour-missing.mtl", "newmtl m\nKs\n")
    write("colour-missing.obj", "mtllib colour-missing.mtl\nusemtl m\n" + tri + "f 1 2 3\n")
    # One number is grey (the MTL format's rule): loads.
    write("warn-colour-one-number.mtl", "newmtl m\nKd 0.5\n")
    write("warn-colour-one-number.obj",
          "mtllib warn-colour-one-number.mtl\nusemtl m\nusemtl undeclared\n" + tri + "f 1 2 3\n")
    write("not-an-image.mtl", "newmtl t\nKd 1 1 1\nmap_Kd not-an-image.png\n")
    write("not-an-image.obj", "mtllib not-an-image.mtl\nusemtl t\n" + tri + "f 1 2 3\n")
    write("nan-colour.mtl", "newmtl m\nKd nan nan nan\n")
    write("nan-colour.obj", "mtllib nan-colour.mtl\nusemtl m\n" + tri + "f 1 2 3\n")
    write("bad-mtl.mtl", "newmtl m\nKd one two three\n")
    write("bad-mtl.obj", "mtllib bad-mtl.mtl\nusemtl m\n" + tri + "f 1 2 3\n")


if __name__ == "__main__":
    main()
