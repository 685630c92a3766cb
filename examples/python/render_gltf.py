#!/usr/bin/env python3
"""Load a glTF with trimesh, compile it with qbvh16, render it with NumPy, save a PNG.

    python examples/python/render_gltf.py MODEL.glb OUT.png [--width 640 --height 480]

(with the package installed: `pip install .`, or build/venv after scripts/setup.sh and
scripts/build.sh; trimesh from PyPI). Every mesh of the glTF becomes a material of its own, so
the image colours them apart. The camera looks at the scene's box from the front-right, one ray
a pixel; a hit is shaded by the angle of its triangle to a light at the camera, plus a shadow
ray towards a second light (an any-hit query).
"""

import argparse
import struct
import zlib

import numpy as np
import trimesh

import qbvh16


def write_png(path, rgb):
    """An 8-bit RGB image (H, W, 3) as a PNG, with zlib alone."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))  # filter type 0 on every row

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def load_gltf(path):
    """The glTF's meshes, placed by its node transforms, as one vertex array, one face array and
    a material id a face (the mesh it came from)."""
    scene = trimesh.load(path, force="scene")
    vertices, faces, materials = [], [], []
    base = 0
    for i, name in enumerate(scene.graph.nodes_geometry):
        transform, geometry = scene.graph[name]
        mesh = scene.geometry[geometry]
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        vertices.append(trimesh.transform_points(mesh.vertices, transform))
        faces.append(mesh.faces + base)
        materials.append(np.full(len(mesh.faces), i, dtype=np.int64))
        base += len(mesh.vertices)
    if not faces:
        raise SystemExit(f"{path}: no triangle meshes")
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(materials)


def camera_rays(lo, hi, width, height):
    """One ray a pixel from a camera at the front-right of the box, looking at its centre."""
    centre, size = (lo + hi) / 2, np.linalg.norm(hi - lo)
    eye = centre + size * np.array([0.6, 0.35, 1.1])
    forward = (centre - eye) / np.linalg.norm(centre - eye)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    aspect, half = width / height, np.tan(np.radians(40) / 2)
    x = (2 * (np.arange(width) + 0.5) / width - 1) * half * aspect
    y = (1 - 2 * (np.arange(height) + 0.5) / height) * half
    d = forward + x[None, :, None] * right + y[:, None, None] * up
    d = d.reshape(-1, 3)
    return eye, qbvh16.make_rays(np.broadcast_to(eye, d.shape), d / np.linalg.norm(d, axis=1, keepdims=True))


def render(scene, width, height):
    lo, hi = (np.array(b) for b in scene.bounds)
    eye, rays = camera_rays(lo, hi, width, height)
    hits = scene.trace(rays)
    hit = hits["prim"] != qbvh16.INVALID_ID
    image = np.tile(np.array([0.12, 0.13, 0.16]), (len(rays), 1))  # background
    if hit.any():
        tri = scene.triangles(hits["prim"][hit])  # world-space corners, as intersected
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
        point = rays[hit, 0:3] + hits["t"][hit, None] * rays[hit, 4:7]
        to_eye = eye - point
        lambert = np.abs(np.sum(normal * to_eye, axis=1)) / np.linalg.norm(to_eye, axis=1)
        # A shadow ray from each hit towards a light above the scene, off the surface by a
        # little of the scene's size.
        light = (lo + hi) / 2 + np.linalg.norm(hi - lo) * np.array([-0.5, 1.5, 0.6])
        to_light = light - point
        side = np.sign(np.sum(normal * to_eye, axis=1))[:, None]
        start = point + side * normal * 1e-4 * np.linalg.norm(hi - lo)
        shadow = qbvh16.make_rays(start, to_light, 0.0, 1.0)
        lit = scene.trace(shadow, any_hit=True)["prim"] == qbvh16.INVALID_ID
        facing = np.sum(normal * side * to_light, axis=1) > 0
        # A colour a material, from a golden-ratio walk around the hue circle.
        hue = (scene.materials(hits["prim"][hit]) * 0.618034) % 1.0
        colour = 0.55 + 0.35 * np.cos(2 * np.pi * (hue[:, None] + np.array([0.0, 1 / 3, 2 / 3])))
        image[hit] = colour * (0.25 + 0.55 * lambert[:, None] + 0.2 * (lit & facing)[:, None])
    return (np.clip(image, 0, 1) ** (1 / 2.2) * 255 + 0.5).astype(np.uint8).reshape(height, width, 3), hit.mean()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("out")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    a = ap.parse_args()
    vertices, faces, materials = load_gltf(a.model)
    data, stats = qbvh16.compile_mesh(vertices, faces, materials, name=a.model)
    scene = qbvh16.Scene.from_bytes(data, name=a.model)
    image, coverage = render(scene, a.width, a.height)
    write_png(a.out, image)
    print(f"{a.out}: {a.width}x{a.height}, {stats['triangles']:,} triangles in {len(np.unique(materials))} "
          f"materials, {stats['bytes_per_triangle']:.2f} bytes a triangle, {coverage:.0%} of the pixels hit")


if __name__ == "__main__":
    main()
