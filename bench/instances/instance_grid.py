#!/usr/bin/env python3
"""instance_grid.py - a scene description for `qbvh16 link`: many instances of a few objects.

    instance_grid.py OBJECT.qbvh16 [OBJECT.qbvh16 ...] --count N [--seed S] -o SCENE.json

Places N instances on a near-cubic grid, cycling through the objects; each gets a rotation about
a random axis, a scale that gives every object the largest one's diagonal times a uniform factor
in [0.6, 1.4], and a jitter of a tenth of a cell. The cell is 1.3 times the largest diagonal, so
neighbours rarely overlap. The objects' bounds are read
from their headers (spec/qbvh16.md 3.1), so nothing but the standard library is needed. The same
arguments give the same file, byte for byte (Python's random with a fixed seed is specified).
"""
import argparse
import json
import math
import os
import random
import struct
import sys


def bounds(path):
    """scene_min and scene_max of a .qbvh16 file's header (doubles at offsets 40 and 64)."""
    with open(path, "rb") as f:
        head = f.read(144)
    if len(head) < 144 or head[:6] != b"QBVH16":
        sys.exit(f"{path}: not a qbvh16 file")
    lo = struct.unpack_from("<3d", head, 40)
    hi = struct.unpack_from("<3d", head, 64)
    return lo, hi


def rotation(axis, angle):
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    return [[c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
            [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
            [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)]]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("objects", nargs="+")
    p.add_argument("--count", type=int, required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("-o", "--output", required=True)
    a = p.parse_args()
    if a.count < 1:
        sys.exit("--count must be at least 1")
    boxes = [bounds(o) for o in a.objects]
    centres = [[(lo[k] + hi[k]) / 2 for k in range(3)] for lo, hi in boxes]
    diagonals = [max(math.dist(lo, hi), 1e-30) for lo, hi in boxes]
    cell = 1.3 * max(diagonals)
    side = math.ceil(a.count ** (1 / 3))
    rng = random.Random(a.seed)
    instances = []
    for i in range(a.count):
        k = i % len(a.objects)
        g = (i % side, i // side % side, i // (side * side))
        u, v = rng.uniform(-1, 1), rng.uniform(0, 2 * math.pi)
        axis = (math.sqrt(1 - u * u) * math.cos(v), math.sqrt(1 - u * u) * math.sin(v), u)
        r = rotation(axis, rng.uniform(0, 2 * math.pi))
        s = rng.uniform(0.6, 1.4) * max(diagonals) / diagonals[k]
        place = [(g[j] + rng.uniform(-0.1, 0.1)) * cell for j in range(3)]
        # world = s R (p - centre) + place
        rows = []
        for j in range(3):
            m = [s * r[j][c] for c in range(3)]
            rows.append(m + [place[j] - sum(m[c] * centres[k][c] for c in range(3))])
        instances.append({"object": k, "transform": rows})
    folder = os.path.dirname(os.path.abspath(a.output))
    objects = [os.path.relpath(os.path.abspath(o), folder) for o in a.objects]
    with open(a.output, "w") as f:
        json.dump({"objects": objects, "instances": instances}, f)
        f.write("\n")


if __name__ == "__main__":
    main()
