#!/usr/bin/env python3
"""workers.py - the "all together" scene as four objects, compiled by qbvh16.distributed on a
LocalCluster of 1 worker process and of 2 (or --workers ...), alternating, with the bytes checked
equal to the one-machine build's.

    build/venv/bin/python bench/distributed/workers.py [--subdivide 4] [--rounds 3] [--out FILE.md]

The scene: CGAL's armadillo, bunny00, refined_elephant and ChineseDragon-10kv, each subdivided
--subdivide times (60.5M triangles at 4, the paper's largest scene's size), placed side by side
(a uniform scale to a largest extent of 1, as the program's side-by-side scenes), one instance
each. Each worker has one thread, and each object is compiled with its worker's threads, so a
worker is a core; the clusters are qbvh16.distributed.local_cluster's, the default's. Times are the wall time of compile_scene with the cluster already started
(its start is reported apart), median over the rounds; the order of the worker counts is
reversed every round.
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import qbvh16
from distributed import Client

from qbvh16.distributed import compile_scene, compile_scene_locally, local_cluster

REPO = Path(__file__).resolve().parents[2]
MESHES = REPO / "build/cgal-data/data/meshes"
MODELS = ["armadillo", "bunny00", "refined_elephant", "ChineseDragon-10kv"]


def off_bounds(path):
    words = path.read_text().split()
    nv = int(words[1])
    xyz = [float(w) for w in words[4:4 + 3 * nv]]
    lo = [min(xyz[a::3]) for a in range(3)]
    hi = [max(xyz[a::3]) for a in range(3)]
    return lo, hi


def description(subdivide, folder, models=MODELS, meshes=MESHES, name="all-together.json"):
    """Each model scaled to a largest extent of 1, laid out along +x with gaps of 0.1, centred on
    y = z = 0 (the layout of compiler/side_by_side.h)."""
    objects, instances, x = [], [], 0.0
    for k, m in enumerate(models):
        path = Path(meshes).resolve() / f"{m}.off"
        lo, hi = off_bounds(path)
        s = 1.0 / max(h - l for l, h in zip(lo, hi))
        c = [(l + h) / 2 for l, h in zip(lo, hi)]
        width = s * (hi[0] - lo[0])
        t = [x + width / 2 - s * c[0], -s * c[1], -s * c[2]]
        objects.append({"mesh": str(path), "options": {"subdivide": subdivide}})
        instances.append({"object": k, "transform": [[s, 0, 0, t[0]], [0, s, 0, t[1]], [0, 0, s, t[2]]]})
        x += width + 0.1
    spec = Path(folder) / name
    spec.write_text(json.dumps({"objects": objects, "instances": instances}))
    return spec


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--subdivide", type=int, default=4)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--out", help="write the result as Markdown here too")
    p.add_argument("--models", nargs="+", default=MODELS, help="CGAL meshes (names without .off)")
    p.add_argument("--meshes", default=str(MESHES), help="the folder of the .off files")
    p.add_argument("--describe", metavar="FILE.json",
                   help="only write the scene description there (for python -m qbvh16.distributed) and stop")
    a = p.parse_args()
    if a.describe:
        out = Path(a.describe).resolve()
        description(a.subdivide, out.parent, a.models, a.meshes, out.name)
        return 0
    with tempfile.TemporaryDirectory() as work:
        spec = description(a.subdivide, work, a.models, a.meshes)
        t0 = time.perf_counter()
        reference = compile_scene_locally(spec)
        local_s = time.perf_counter() - t0
        info = qbvh16.Scene.from_bytes(reference).info
        clusters, starts = {}, {}
        for n in a.workers:
            t0 = time.perf_counter()
            cluster = local_cluster(n, 1)  # what compile_scene starts by default
            clusters[n] = (cluster, Client(cluster))
            starts[n] = time.perf_counter() - t0
        times = {n: [] for n in a.workers}
        same = True
        for r in range(a.rounds):
            for n in (a.workers if r % 2 == 0 else list(reversed(a.workers))):
                t0 = time.perf_counter()
                data = compile_scene(spec, client=clusters[n][1])
                times[n].append(time.perf_counter() - t0)
                same = same and data == reference
                print(f"round {r}: {n} worker(s) {times[n][-1]:.2f} s", file=sys.stderr, flush=True)
        for cluster, client in clusters.values():
            client.close()
            cluster.close()
    cpu = subprocess.run(["sh", "-c", "lscpu | grep 'Model name' | sed 's/.*: *//'"], capture_output=True,
                         text=True).stdout.strip()
    base = statistics.median(times[a.workers[0]])
    lines = [
        f"# qbvh16.distributed: the all-together scene as four objects, by worker count",
        "",
        f"Machine: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"distributed {__import__('distributed').__version__}.",
        f"Command: `build/venv/bin/python bench/distributed/workers.py --subdivide {a.subdivide} --rounds {a.rounds}"
        f" --workers {' '.join(map(str, a.workers))}`",
        "",
        f"Scene: {', '.join(a.models)}, each subdivided {a.subdivide} times, one instance each: "
        f"{info['triangles']:,} triangles, {info['bytes_total']:,} bytes (default mode, watertight). "
        f"The one-machine build (compile_scene_locally, all cores, object after object): {local_s:.2f} s. "
        f"Every cluster build was byte-identical to it: {same}.",
        "",
        "| workers (1 thread each) | cluster start s | compile_scene s (median) | runs | speed-up |",
        "|---|---|---|---|---|",
    ]
    for n in a.workers:
        m = statistics.median(times[n])
        lines.append(f"| {n} | {starts[n]:.2f} | {m:.2f} | {', '.join(f'{t:.2f}' for t in times[n])} | "
                     f"{base / m:.2f}x |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
