#!/usr/bin/env python3
"""Writes a multi-material glTF scene from a CGAL mesh, deterministically, for the byte counts
of multi-material files (issue 15: materials per cluster).

    multi_material_gltf.py MESH.off OUT.gltf [--by faces|orientation] [--angle DEG] [--materials K]

--by faces (the default): the mesh is cut into CAD-like faces along its feature edges (where
  neighbouring triangles' normals differ by more than --angle degrees, 30 by default), and face
  i gets material i mod K (K = --materials, 16 by default), as a CAD export colours its faces.
--by orientation: each triangle takes the axis and sign its normal leans to most (6 materials),
  which cuts smooth meshes too.

The glTF holds one mesh with one primitive a material (each primitive's triangles in the
source order, all of them sharing one position accessor), the buffer embedded as base64, so the
compiler's glTF importer (tinygltf) reads it as any exporter's file.
"""
import argparse
import base64
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from error_sweep import read_off  # noqa: E402


def normals(verts, tris):
    e1 = verts[tris[:, 1]] - verts[tris[:, 0]]
    e2 = verts[tris[:, 2]] - verts[tris[:, 0]]
    n = np.cross(e1, e2)
    length = np.linalg.norm(n, axis=1)
    return n / np.where(length > 0, length, 1)[:, None]


def orientation_materials(verts, tris):
    n = normals(verts, tris)
    axis = np.argmax(np.abs(n), axis=1)
    return 2 * axis + (n[np.arange(len(n)), axis] < 0)


def face_materials(verts, tris, angle_deg, k):
    """Flood fill over edges shared by two triangles whose normals are within angle_deg."""
    n = normals(verts, tris)
    cos_limit = np.cos(np.radians(angle_deg))
    edges = {}
    for t, (a, b, c) in enumerate(tris.tolist()):
        for u, v in ((a, b), (b, c), (c, a)):
            edges.setdefault((min(u, v), max(u, v)), []).append(t)
    neighbours = [[] for _ in range(len(tris))]
    for ts in edges.values():
        if len(ts) == 2 and float(np.dot(n[ts[0]], n[ts[1]])) >= cos_limit:
            neighbours[ts[0]].append(ts[1])
            neighbours[ts[1]].append(ts[0])
    face = np.full(len(tris), -1, dtype=np.int64)
    faces = 0
    for seed in range(len(tris)):
        if face[seed] >= 0:
            continue
        face[seed] = faces
        stack = [seed]
        while stack:
            t = stack.pop()
            for u in neighbours[t]:
                if face[u] < 0:
                    face[u] = faces
                    stack.append(u)
        faces += 1
    return face % k, faces


def write_gltf(path, verts, tris, material):
    positions = verts.astype(np.float32)
    blobs, views, accessors, primitives = [], [], [], []
    offset = 0

    def add(data, target, component, kind, count, lo=None, hi=None):
        nonlocal offset
        raw = data.tobytes()
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(raw), "target": target})
        accessor = {"bufferView": len(views) - 1, "componentType": component, "count": count, "type": kind}
        if lo is not None:
            accessor["min"], accessor["max"] = lo, hi
        accessors.append(accessor)
        blobs.append(raw + b"\0" * (-len(raw) % 4))
        offset += len(blobs[-1])
        return len(accessors) - 1

    pos = add(positions, 34962, 5126, "VEC3", len(positions),
              positions.min(axis=0).tolist(), positions.max(axis=0).tolist())
    used = sorted(set(material.tolist()))
    for m in used:
        idx = tris[material == m].astype(np.uint32).reshape(-1)
        primitives.append({"attributes": {"POSITION": pos}, "indices": add(idx, 34963, 5125, "SCALAR", len(idx)),
                           "material": len(primitives)})
    buffer = b"".join(blobs)
    doc = {
        "asset": {"version": "2.0", "generator": "qbvh16 bench/multi_material_gltf.py"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": primitives}],
        "materials": [{"name": f"material {m}"} for m in used],
        "buffers": [{"byteLength": len(buffer),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(buffer).decode()}],
        "bufferViews": views, "accessors": accessors,
    }
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(doc, fh)
    os.replace(tmp, path)
    return len(used)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh")
    ap.add_argument("out")
    ap.add_argument("--by", choices=("faces", "orientation"), default="faces")
    ap.add_argument("--angle", type=float, default=30.0)
    ap.add_argument("--materials", type=int, default=16)
    a = ap.parse_args()
    verts, tris = read_off(a.mesh)
    if a.by == "faces":
        material, faces = face_materials(verts, tris, a.angle, a.materials)
    else:
        material, faces = orientation_materials(verts, tris), 6
    used = write_gltf(a.out, verts, tris, material)
    print(json.dumps({"mesh": os.path.basename(a.mesh), "triangles": len(tris), "by": a.by,
                      "faces": int(faces), "materials": used}))


if __name__ == "__main__":
    main()
