#!/usr/bin/env python3
"""Writes the importer fuzzer's seed corpora, fuzz/corpus/import-<ext>/, from a tetrahedron.

    fuzz/make_import_seeds.py        (needs Debian's draco_encoder for the Draco seeds)

The seeds are committed; rerun this only to change them. Each format gets the plain tetrahedron
plus a few variants that reach other branches of the readers (quads, negative OBJ indices, big
endian and double PLY, glTF strips, sparse accessors, quantized positions, node transforms,
Draco primitives, Draco's two connectivity codecs).
"""
import base64
import json
import os
import struct
import subprocess
import tempfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")
P = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
T = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def put(ext, name, data):
    folder = os.path.join(ROOT, "import-" + ext)
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)


def fmt(p):
    return " ".join("%.9g" % c for c in p)


# --- OBJ ----------------------------------------------------------------------------------------
put("obj", "tetra.obj", "".join("v %s\n" % fmt(p) for p in P) +
    "".join("f %d %d %d\n" % tuple(i + 1 for i in t) for t in T))
put("obj", "cube_quads_negative.obj",
    "# a cube of quads, faces with v/vt/vn and negative indices\n"
    "o cube\ng side\nusemtl red\n" +
    "".join("v %d %d %d\n" % (x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)) +
    "vt 0 0\nvt 1 0\nvn 0 0 1\n"
    "f 1/1/1 2/2/1 4/1/1 3/2/1\nf -8 -7 -3 -4\nf 5//1 7//1 8//1 6//1\n"
    "f 1 3 7 5\nf 2 6 8 4\nf 3 4 8 7\n")

# --- OFF ----------------------------------------------------------------------------------------
put("off", "tetra.off", "OFF\n%d %d 0\n" % (len(P), len(T)) +
    "".join(fmt(p) + "\n" for p in P) + "".join("3 %d %d %d\n" % t for t in T))
put("off", "coff_quad.off",
    "COFF\n5 2 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n"
    "0 1 0 9 9 9 255\n0.5 0.5 1e-3 1 1 1 255\n4 0 1 2 3\n3 0 1 4\n")

# --- PLY ----------------------------------------------------------------------------------------
def ply(fmtname, coord="float", index="int", extra=""):
    header = ("ply\nformat %s 1.0\ncomment seed\nelement vertex %d\n"
              "property %s x\nproperty %s y\nproperty %s z\n%s"
              "element face %d\nproperty list uchar %s vertex_indices\nend_header\n"
              % (fmtname, len(P), coord, coord, coord, extra, len(T), index))
    if fmtname == "ascii":
        body = "".join(fmt(p) + ("" if not extra else " 7") + "\n" for p in P)
        body += "".join("3 %d %d %d\n" % t for t in T)
        return (header + body).encode()
    e = "<" if fmtname == "binary_little_endian" else ">"
    c = "f" if coord == "float" else "d"
    i = "i" if index == "int" else "I" if index == "uint" else "H"
    body = b""
    for p in P:
        body += struct.pack(e + c * 3, *p)
        if extra:
            body += struct.pack(e + "B", 7)
    for t in T:
        body += struct.pack(e + "B" + i * 3, 3, *t)
    return header.encode() + body


put("ply", "tetra_ascii.ply", ply("ascii"))
put("ply", "tetra_binary.ply", ply("binary_little_endian"))
put("ply", "tetra_big_double.ply", ply("binary_big_endian", "double", "uint", "property uchar red\n"))
put("ply", "tetra_ascii_extra.ply", ply("ascii", "double", "ushort", "property uchar red\n"))

# --- STL ----------------------------------------------------------------------------------------
put("stl", "tetra_ascii.stl", "solid tetra\n" + "".join(
    "facet normal 0 0 0\nouter loop\n" + "".join("vertex %s\n" % fmt(P[v]) for v in t) +
    "endloop\nendfacet\n" for t in T) + "endsolid tetra\n")
binary = b"solid but binary".ljust(80, b" ") + struct.pack("<I", len(T))
for t in T:
    binary += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *P[v]) for v in t) + b"\0\0"
put("stl", "tetra_binary.stl", binary)


# --- Draco --------------------------------------------------------------------------------------
def draco(args, ply_bytes):
    with tempfile.TemporaryDirectory() as d:
        src, dst = os.path.join(d, "in.ply"), os.path.join(d, "out.drc")
        with open(src, "wb") as f:
            f.write(ply_bytes)
        subprocess.run(["draco_encoder", "-i", src, "-o", dst] + args, check=True,
                       stdout=subprocess.DEVNULL)
        with open(dst, "rb") as f:
            return f.read()


drc_edgebreaker = draco(["-cl", "10", "-qp", "0"], ply("ascii"))
drc_sequential = draco(["-cl", "0", "-qp", "11"], ply("ascii"))
put("drc", "tetra_edgebreaker.drc", drc_edgebreaker)
put("drc", "tetra_sequential.drc", drc_sequential)
put("drc", "tetra_points.drc", draco(["-point_cloud", "-qp", "0"], ply("ascii")))


# --- glTF and GLB -------------------------------------------------------------------------------
def pad4(b, fill=b"\0"):
    return b + fill * (-len(b) % 4)


def gltf_doc(variant):
    """A glTF document and its one binary buffer."""
    bin_ = b""
    views, accessors = [], []

    def view(data, stride=0):
        nonlocal bin_
        bin_ = pad4(bin_)
        v = {"buffer": 0, "byteOffset": len(bin_), "byteLength": len(data)}
        if stride:
            v["byteStride"] = stride
        bin_ += data
        views.append(v)
        return len(views) - 1

    def accessor(a):
        accessors.append(a)
        return len(accessors) - 1

    doc = {"asset": {"version": "2.0", "generator": "fuzz/make_import_seeds.py"}}
    flat = [v for t in T for v in t]
    if variant == "plain":
        pv = view(b"".join(struct.pack("<3f", *p) + b"\0" * 4 for p in P), 16)
        iv = view(struct.pack("<%dI" % len(flat), *flat))
        pa = accessor({"bufferView": pv, "componentType": 5126, "count": len(P), "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 1]})
        ia = accessor({"bufferView": iv, "componentType": 5125, "count": len(flat), "type": "SCALAR"})
        doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pa}, "indices": ia}]}]
        doc["nodes"] = [{"mesh": 0}]
        doc["scenes"] = [{"nodes": [0]}]
        doc["scene"] = 0
    elif variant == "quantized":
        # KHR_mesh_quantization: normalized SHORT positions, a sparse override, UBYTE indices,
        # a strip and a fan, two materials, and a node hierarchy with TRS and a matrix.
        q = [(0, 0, 0), (32767, 0, 0), (0, 32767, 0), (0, 0, -32768)]
        pv = view(b"".join(struct.pack("<3h", *p) + b"\0\0" for p in q), 8)
        iv = view(struct.pack("<%dB" % len(flat), *flat))
        sv_i = view(struct.pack("<H", 3))
        sv_v = view(struct.pack("<3h", 100, 100, 100))
        pa = accessor({"bufferView": pv, "componentType": 5122, "normalized": True, "count": 4,
                       "type": "VEC3", "sparse": {"count": 1,
                                                  "indices": {"bufferView": sv_i, "componentType": 5123},
                                                  "values": {"bufferView": sv_v}}})
        ia = accessor({"bufferView": iv, "componentType": 5121, "count": len(flat), "type": "SCALAR"})
        fa = accessor({"bufferView": pv, "componentType": 5122, "count": 4, "type": "VEC3"})
        doc["extensionsUsed"] = ["KHR_mesh_quantization", "KHR_materials_unlit"]
        doc["extensionsRequired"] = ["KHR_mesh_quantization"]
        doc["materials"] = [{"name": "a"}, {"name": "b"}]
        doc["meshes"] = [{"primitives": [
            {"attributes": {"POSITION": pa}, "indices": ia, "material": 1},
            {"attributes": {"POSITION": fa}, "mode": 5, "material": 0},
            {"attributes": {"POSITION": fa}, "mode": 6},
            {"attributes": {"POSITION": fa}, "mode": 1}]}]
        doc["nodes"] = [{"children": [1, 2], "translation": [1, 2, 3], "rotation": [0, 0, 0.7071068, 0.7071068],
                         "scale": [1, -1, 1]},
                        {"mesh": 0},
                        {"mesh": 0, "matrix": [2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 5, 0, 0, 1]}]
        doc["scenes"] = [{"nodes": [0]}, {"nodes": [2]}]
    elif variant == "draco":
        dv = view(drc_edgebreaker)
        pa = accessor({"componentType": 5126, "count": len(P), "type": "VEC3"})
        ia = accessor({"componentType": 5125, "count": len(flat), "type": "SCALAR"})
        doc["extensionsUsed"] = ["KHR_draco_mesh_compression"]
        doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
        doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pa}, "indices": ia,
                                          "extensions": {"KHR_draco_mesh_compression":
                                                         {"bufferView": dv, "attributes": {"POSITION": 0}}}}]}]
        doc["nodes"] = [{"mesh": 0}]
        doc["scenes"] = [{"nodes": [0]}]
    doc["bufferViews"] = views
    doc["accessors"] = accessors
    return doc, pad4(bin_)


def gltf_embedded(variant):
    doc, bin_ = gltf_doc(variant)
    doc["buffers"] = [{"byteLength": len(bin_),
                       "uri": "data:application/octet-stream;base64," + base64.b64encode(bin_).decode()}]
    return json.dumps(doc, indent=1)


def glb(variant):
    doc, bin_ = gltf_doc(variant)
    doc["buffers"] = [{"byteLength": len(bin_)}]
    js = pad4(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    total = 12 + 8 + len(js) + 8 + len(bin_)
    return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js +
            struct.pack("<II", len(bin_), 0x004E4942) + bin_)


for v in ("plain", "quantized", "draco"):
    put("gltf", "tetra_%s.gltf" % v, gltf_embedded(v))
    put("glb", "tetra_%s.glb" % v, glb(v))
