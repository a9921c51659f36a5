"""Writes an OBJ's mesh (its `v` and `f` lines: positions and faces, fan-triangulated for
STL) as binary little-endian PLY, big-endian PLY, ASCII PLY, binary STL and ASCII STL, with
the standard library only: an independent conversion for tests/ply_stl.rs.

Usage: python3 obj_to_ply_stl.py MODEL.obj OUT_STEM
Writes OUT_STEM.le.ply, OUT_STEM.be.ply, OUT_STEM.ascii.ply, OUT_STEM.stl, OUT_STEM.ascii.stl.
"""
import struct
import sys


def read_obj(path):
    verts, faces = [], []
    with open(path) as f:
        for line in f:
            w = line.split()
            if not w:
                continue
            if w[0] == "v":
                verts.append(tuple(float(x) for x in w[1:4]))
            elif w[0] == "f":
                idx = [int(t.split("/")[0]) for t in w[1:]]
                faces.append([i - 1 if i > 0 else len(verts) + i for i in idx])
    return verts, faces


def ply_header(fmt, verts, faces):
    return ("ply\nformat %s 1.0\ncomment converted by obj_to_ply_stl.py\n"
            "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
            "element face %d\nproperty list uchar int vertex_indices\nend_header\n"
            % (fmt, len(verts), len(faces))).encode()


def write_ply(path, verts, faces, endian):
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[endian]
    with open(path, "wb") as f:
        f.write(ply_header(fmt, verts, faces))
        for v in verts:
            f.write(struct.pack(endian + "3f", *v))
        for face in faces:
            f.write(struct.pack(endian + "B%di" % len(face), len(face), *face))


def write_ascii_ply(path, verts, faces):
    with open(path, "wb") as f:
        f.write(ply_header("ascii", verts, faces))
        for v in verts:
            # repr of the float32 value: round-trips exactly.
            f.write(("%r %r %r\n" % tuple(struct.unpack("<3f", struct.pack("<3f", *v)))).encode())
        for face in faces:
            f.write((" ".join(str(x) for x in [len(face)] + face) + "\n").encode())


def triangles(faces):
    for face in faces:
        for k in range(1, len(face) - 1):
            yield face[0], face[k], face[k + 1]


def write_stl(path, verts, faces):
    tris = list(triangles(faces))
    with open(path, "wb") as f:
        f.write(b"binary STL converted by obj_to_ply_stl.py".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            f.write(struct.pack("<3f", 0, 0, 0))
            for i in t:
                f.write(struct.pack("<3f", *verts[i]))
            f.write(b"\0\0")


def write_ascii_stl(path, verts, faces):
    with open(path, "w") as f:
        f.write("solid converted\n")
        for t in triangles(faces):
            f.write(" facet normal 0 0 0\n  outer loop\n")
            for i in t:
                v = struct.unpack("<3f", struct.pack("<3f", *verts[i]))
                f.write("   vertex %r %r %r\n" % v)
            f.write("  endloop\n endfacet\n")
        f.write("endsolid converted\n")


def main(obj, stem):
    verts, faces = read_obj(obj)
    write_ply(stem + ".le.ply", verts, faces, "<")
    write_ply(stem + ".be.ply", verts, faces, ">")
    write_ascii_ply(stem + ".ascii.ply", verts, faces)
    write_stl(stem + ".stl", verts, faces)
    write_ascii_stl(stem + ".ascii.stl", verts, faces)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
