#!/usr/bin/env python3
"""The Python package against the field's Python ray tracers, on the same rays, in one run.

    build/venv/bin/python bench/python/peers.py [--levels 3] [--rays 1000000] [--runs 5]

(after scripts/build.sh and bench/python/setup_peers.sh, which installs the peers into the
venv). Peers: embreex (Embree 4 for Python), Open3D's RaycastingScene and trimesh's ray queries
(its embreex backend, and its own ray_triangle on a subset: it is slow). The package's speed is
also compared with the C++ runtime's own (`qbvh16 trace`, which reports the trace's own time),
in alternating runs. Writes bench/python/peers-<date>.md (the table docs/results.md includes)
and prints it.

The scene is CGAL's armadillo subdivided LEVELS times, compiled by the package in the default
mode. The peers get the same triangles the qbvh16 file holds (its decoded vertices, welded back
into an indexed mesh), so every tracer sees one geometry. Every ray is given to every tracer as
the same segment: origin moved to tmin, and for shadow rays the direction scaled to the light
so that the segment is t in [0, 1] (Open3D's any-hit query takes one tfar for all rays).
Memory is each tracer's growth of the process's resident set while it builds or loads its
structure (the input arrays already in memory), measured in a process of its own.
"""

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def resident_bytes():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def median_seconds(fn, runs):
    times = []
    result = None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


# --- one tracer, in a process of its own (so that its memory is its own) ---------------------

def segment_rays(rays, shadow):
    """The rays as origins, directions and a far limit for t in [0, tfar] (see the module doc)."""
    o = rays[:, 0:3] + rays[:, 3:4] * rays[:, 4:7]
    d = rays[:, 4:7].copy()
    far = rays[:, 7] - rays[:, 3]
    if shadow:
        d *= far[:, None]
        far = np.ones_like(far)
    return np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32), far.astype(np.float32)


def worker(args):
    mesh = np.load(args.mesh)
    vertices, faces = mesh["vertices"], mesh["faces"]
    kinds = args.kinds.split(",")
    rays = {k: np.load(os.path.join(args.work, f"rays-{k}.npy")) for k in kinds}
    out = {"tracer": args.tracer, "threads": args.threads, "rays": {}}
    infinite_only = False  # a tracer whose queries take no ray length (trimesh)
    before = resident_bytes()
    t0 = time.perf_counter()
    if args.tracer.startswith("qbvh16"):
        import qbvh16
        scene = qbvh16.Scene(args.file)

        def closest(r, _):
            h = scene.trace(r, threads=args.threads)
            return h["prim"] != qbvh16.INVALID_ID, h["t"]

        def any_hit(r, _):
            return scene.trace(r, any_hit=True, threads=args.threads)["prim"] != qbvh16.INVALID_ID
        native = True
    elif args.tracer == "embreex":
        from embreex import mesh_construction, rtcore_scene
        scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(scene, vertices.astype(np.float32), faces.astype(np.int32))
        scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # builds the BVH, lazily

        def closest(seg, _):
            o, d, far = seg
            info = scene.run(o, d, dists=far, query="INTERSECT", output=1)
            return info["primID"] >= 0, info["tfar"]

        def any_hit(seg, _):
            o, d, far = seg
            return np.asarray(scene.run(o, d, dists=far, query="OCCLUDED")) >= 0
        native = False
    elif args.tracer == "open3d":
        import open3d as o3d
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
        scene.cast_rays(o3d.core.Tensor(np.zeros((1, 6), np.float32)))  # builds the BVH, lazily

        def closest(seg, _):
            o, d, far = seg
            a = scene.cast_rays(o3d.core.Tensor(np.concatenate([o, d], axis=1)), nthreads=args.threads)
            t = a["t_hit"].numpy()
            hit = np.isfinite(t) & (t <= far)
            return hit, np.where(hit, t, np.inf)

        def any_hit(seg, shadow):
            o, d, far = seg
            tfar = 1.0 if shadow else float("inf")
            return scene.test_occlusions(o3d.core.Tensor(np.concatenate([o, d], axis=1)), tfar=tfar,
                                         nthreads=args.threads).numpy().astype(bool)
        native = False
    elif args.tracer.startswith("trimesh"):
        import trimesh
        tm = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
        if args.tracer == "trimesh-embree":
            from trimesh.ray.ray_pyembree import RayMeshIntersector
        else:
            from trimesh.ray.ray_triangle import RayMeshIntersector
        scene = RayMeshIntersector(tm)
        scene.intersects_first(np.zeros((1, 3)), np.ones((1, 3)))  # builds its structure, lazily

        def closest(seg, _):
            o, d, _far = seg  # trimesh takes no ray length: infinite rays
            tri = scene.intersects_first(o, d)
            return tri >= 0, None

        def any_hit(seg, shadow):
            # No ray length either: the query of infinite rays, the same as the diffuse rays'
            # (tmax = inf) but not the shadow rays' (which end at the light).
            o, d, _far = seg
            return np.asarray(scene.intersects_any(o, d), dtype=bool)
        native = False
        infinite_only = True
    else:
        raise SystemExit(f"unknown tracer {args.tracer}")
    out["build_seconds"] = time.perf_counter() - t0
    out["memory_bytes"] = resident_bytes() - before
    for kind in kinds:
        # A subset spread over the whole set (the first rays of a camera are one image row).
        every = rays[kind]
        pick = np.arange(len(every)) if args.count >= len(every) else np.linspace(0, len(every) - 1, args.count).astype(np.int64)
        r = np.ascontiguousarray(every[pick])
        shadow = kind == "shadow"
        query = r if native else segment_rays(r, shadow)
        entry = {"count": len(r)}
        if kind != "shadow":
            s, (hit, t) = median_seconds(lambda: closest(query, shadow), args.runs)
            entry["closest_mrays"] = len(r) / s * 1e-6
            entry["closest_hits"] = int(hit.sum())
            np.save(os.path.join(args.work, f"hit-{args.tracer}-{kind}.npy"), hit)
            np.save(os.path.join(args.work, f"pick-{args.tracer}-{kind}.npy"), pick)
        if kind != "camera" and not (shadow and infinite_only):
            s, hit = median_seconds(lambda: any_hit(query, shadow), args.runs)
            entry["any_mrays"] = len(r) / s * 1e-6
            entry["any_hits"] = int(hit.sum())
        out["rays"][kind] = entry
    print(json.dumps(out))


# --- the driver -------------------------------------------------------------------------------

def run_worker(a, tracer, threads, count=None, runs=None):
    cmd = [sys.executable, __file__, "--worker", "--tracer", tracer, "--threads", str(threads), "--work", a.work,
           "--mesh", a.mesh_npz, "--file", a.file, "--kinds", "camera,diffuse,shadow",
           "--count", str(count or a.rays), "--runs", str(runs or a.runs)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:  # recorded, not fatal: a peer that cannot run this scene is a result
        why = "killed (out of memory)" if p.returncode == -9 else (p.stderr.strip().splitlines() or ["?"])[-1]
        print(f"peers: {tracer} failed: {why}", file=sys.stderr)
        return {"tracer": tracer, "threads": threads, "error": why, "count": count or a.rays}
    return json.loads(p.stdout.strip().splitlines()[-1])


def merge_rounds(runs):
    """One tracer's rounds as one result: each figure the median over the rounds."""
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return runs[0]
    merged = dict(ok[0])
    merged["build_seconds"] = statistics.median(r["build_seconds"] for r in ok)
    merged["memory_bytes"] = statistics.median(r["memory_bytes"] for r in ok)
    merged["rounds"] = len(ok)
    merged["rays"] = {}
    for kind, entry in ok[0]["rays"].items():
        merged["rays"][kind] = {key: (statistics.median(r["rays"][kind][key] for r in ok) if key.endswith("mrays")
                                      else value) for key, value in entry.items()}
    return merged


def cli_mrays(a, kind, threads):
    cmd = [a.cli, "trace", a.file, "--rays", os.path.join(a.work, f"rays-{kind}.npy"), "--out",
           os.path.join(a.work, "cli-hits.npy"), "--threads", str(threads)] + (["--any-hit"] if kind == "shadow" else [])
    err = subprocess.run(cmd, capture_output=True, text=True, check=True).stderr
    return float(err.split(",")[-1].split()[0])  # "..., X Mrays/s"


def package_mrays(a, kind, threads):
    """One trace in a new process, as `qbvh16 trace` does: the hits' memory allocated and written
    with zeros before the clock starts (the program's std::vector<Hit> is), so that both time the
    trace alone. (np.zeros would not do: calloc's fresh pages are mapped at their first write,
    inside the trace: 4M hits are 16,000 page faults.)"""
    code = (f"import numpy as np, qbvh16, time\ns = qbvh16.Scene({a.file!r})\n"
            f"r = np.load({os.path.join(a.work, f'rays-{kind}.npy')!r})\n"
            f"out = np.empty(len(r), dtype=qbvh16.HIT_DTYPE)\nout.view(np.uint8)[:] = 0\n"
            f"t0 = time.perf_counter(); s.trace(r, any_hit={kind == 'shadow'}, threads={threads}, out=out)\n"
            f"print(len(r) / (time.perf_counter() - t0) * 1e-6)")
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--tracer"), ap.add_argument("--mesh"), ap.add_argument("--file"), ap.add_argument("--kinds")
    ap.add_argument("--count", type=int), ap.add_argument("--work")
    ap.add_argument("--threads", type=int, default=2, help="threads where a tracer takes a count (default 2)")
    ap.add_argument("--levels", type=int, default=3, help="subdivision levels of armadillo (3: 3.3M triangles)")
    ap.add_argument("--rays", type=int, default=1000000)
    ap.add_argument("--trimesh-rays", type=int, default=200,
                    help="rays for trimesh's own ray_triangle (2,000 diffuse rays took 23 GB at 3.3M triangles)")
    ap.add_argument("--runs", type=int, default=5, help="calls a tracer makes per query, the median taken")
    ap.add_argument("--pairs", type=int, default=21, help="alternating pairs of the package and the program")
    ap.add_argument("--rounds", type=int, default=3, help="rounds over the tracers, the median taken")
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    if a.worker:
        return worker(a)

    import qbvh16
    a.cli = os.path.join(a.build, "cli", "qbvh16")
    a.work = os.path.join(a.build, "bench-python")
    os.makedirs(a.work, exist_ok=True)
    mesh = os.path.join(a.build, "cgal-data", "data", "meshes", "armadillo.off")
    a.file = os.path.join(a.work, f"armadillo-{a.levels}.qbvh16")
    _, stats = qbvh16.compile(mesh, a.file, subdivide=a.levels)
    scene = qbvh16.Scene(a.file)
    # The file's own triangles, welded back into an indexed mesh (watertight mode: a vertex
    # shared by several leaves decodes to the same bits in each).
    ids = np.arange(scene.id_count, dtype=np.uint32)
    tris = scene.triangles(ids)
    tris = tris[~np.isnan(tris[:, 0, 0])]
    vertices, faces = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
    a.mesh_npz = os.path.join(a.work, f"armadillo-{a.levels}-mesh.npz")
    np.savez(a.mesh_npz, vertices=vertices, faces=faces.reshape(-1, 3).astype(np.int64))
    for kind in ("camera", "diffuse", "shadow"):
        extra = ["--width", "1000", "--height", "1000"] if kind == "camera" else ["--count", str(a.rays)]
        subprocess.run([a.cli, "rays", a.file, "-o", os.path.join(a.work, f"rays-{kind}.npy"), "--kind", kind, "-q",
                        *extra], check=True)
    # Against the C++ runtime, camera rays at 2000x2000: a trace of 1M camera rays takes about
    # 60 ms here, short enough for the machine's noise to swamp a 5% difference.
    subprocess.run([a.cli, "rays", a.file, "-o", os.path.join(a.work, "rays-camera4m.npy"), "--kind", "camera", "-q",
                    "--width", "2000", "--height", "2000"], check=True)

    # The package against the C++ runtime: alternating runs, medians.
    versus = {}
    for kind in ("camera4m", "diffuse", "shadow"):
        cli, pkg = [], []
        for i in range(a.pairs):
            # Which runs first alternates: the first of a pair was measured faster or slower
            # here depending on the spell, and the same order every time bent the ratio by up to 10%.
            if i % 2 == 0:
                cli.append(cli_mrays(a, kind, a.threads))
                pkg.append(package_mrays(a, kind, a.threads))
            else:
                pkg.append(package_mrays(a, kind, a.threads))
                cli.append(cli_mrays(a, kind, a.threads))
        # The median of each pair's ratio: a pair's two runs are seconds apart, so the machine's
        # slower and faster spells (minutes long here) cancel in it.
        versus[kind] = (statistics.median(cli), statistics.median(pkg),
                        statistics.median(p / c for p, c in zip(pkg, cli)))

    # Every tracer in its own process, in rounds whose order reverses each time; each figure is
    # the median over the rounds, so that no tracer is measured only in a slow spell of the machine.
    tracers = [("qbvh16", a.threads, None, None), ("qbvh16", 1, None, None), ("embreex", 1, None, None),
               ("open3d", a.threads, None, None), ("trimesh-embree", 1, None, None),
               ("trimesh-triangle", 1, a.trimesh_rays, 1)]
    rounds = {i: [] for i in range(len(tracers))}
    for r in range(a.rounds):
        order = list(range(len(tracers)))[:: 1 if r % 2 == 0 else -1]
        for i in order:
            name, threads, count, runs = tracers[i]
            if name == "trimesh-triangle" and r > 0:
                continue  # minutes a round for 200 rays: once is enough to place it
            rounds[i].append(run_worker(a, name, threads, count, runs))
    results = [merge_rounds(rounds[i]) for i in range(len(tracers))]
    ours = results[0]
    # Hit or miss agreement with qbvh16, per ray (closest hits), where both traced the same rays.
    for r in results[1:]:
        for kind, e in r.get("rays", {}).items():
            mine = os.path.join(a.work, f"hit-{r['tracer']}-{kind}.npy")
            if "closest_hits" in e and os.path.exists(mine):
                theirs = np.load(mine)
                pick = np.load(os.path.join(a.work, f"pick-{r['tracer']}-{kind}.npy"))
                base = np.load(os.path.join(a.work, f"hit-qbvh16-{kind}.npy"))[pick]
                e["agree"] = float((theirs == base).mean())

    today = datetime.date.today().isoformat()
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    lines = [f"### Python: the package against its peers ({today})", "",
             f"`build/venv/bin/python bench/python/peers.py --levels {a.levels} --rays {a.rays} --runs {a.runs} --pairs {a.pairs} "
             f"--rounds {a.rounds}`, "
             f"one run on {os.cpu_count()} cores of {cpu}, Python {platform.python_version()}, NumPy {np.__version__}. "
             f"Scene: armadillo subdivided {a.levels} times, {stats['triangles']:,} triangles; qbvh16 file "
             f"{stats['bytes_per_triangle']:.2f} B/tri (default mode). Rays: camera 1000x1000, diffuse and shadow "
             f"{a.rays:,}; Mrays/s are medians of {a.runs} calls from Python in each of {a.rounds} rounds over the "
             "tracers (each tracer in a process of its own, the order reversed each round), then the median over the "
             "rounds; memory = growth of the process while the tracer builds or loads its structure.", "",
             "**The package against the C++ runtime** (`qbvh16 trace`, its own trace time; the same rays and "
             f"{a.threads} threads, {a.pairs} pairs of runs, which of a pair goes first alternating; one trace a process, "
             "each into hits allocated and written with zeros before the clock starts, as the program's are):", "",
             "| rays | C++ runtime | package | package / C++ (median of the pairs' ratios) |", "|---|---|---|---|"]
    labels = {"camera4m": "camera (2000x2000)", "diffuse": f"diffuse ({a.rays:,})", "shadow": f"shadow, any hit ({a.rays:,})"}
    for kind, (c, p, ratio) in versus.items():
        lines.append(f"| {labels[kind]} | {c:.2f} | {p:.2f} | {ratio:.3f} |")
    lines += ["", "**Against the peers** (closest hit on camera and diffuse rays, any hit on diffuse and shadow rays; "
              "`agree` = share of rays whose hit or miss matches qbvh16's):", "",
              "| tracer | threads | memory MB | build s | camera | diffuse | diffuse any | shadow any | agree (diffuse) |",
              "|---|---|---|---|---|---|---|---|---|"]
    names = {"qbvh16": "qbvh16 (this package)", "embreex": "embreex (Embree 4)", "open3d": "Open3D RaycastingScene",
             "trimesh-embree": "trimesh (embreex backend)", "trimesh-triangle": "trimesh (ray_triangle)"}

    def cell(e, key):
        return f"{e[key]:.3f}" if key in e else "n/a"

    for r in results:
        if "error" in r:
            lines.append(f"| {names[r['tracer']]} ({r['count']:,} rays) | {r['threads']} | failed: {r['error']} "
                         "| | | | | | |")
            continue
        rr = r["rays"]
        note = f" ({rr['camera']['count']:,} rays)" if rr["camera"]["count"] != a.rays and r["tracer"] != "qbvh16" else ""
        lines.append(f"| {names[r['tracer']]}{note} | {r['threads']} | {r['memory_bytes'] / 1e6:.0f} | "
                     f"{r['build_seconds']:.2f} | {cell(rr['camera'], 'closest_mrays')} | "
                     f"{cell(rr['diffuse'], 'closest_mrays')} | {cell(rr['diffuse'], 'any_mrays')} | "
                     f"{cell(rr['shadow'], 'any_mrays')} | {rr['diffuse'].get('agree', 1.0) if r is not ours else 1:.4f} |")
    lines += ["", "embreex traces on one thread (its `run` calls rtcIntersect1 ray by ray). trimesh's queries take "
              "no ray length: its any-hit query is timed on the diffuse rays, which are infinite, and not on the "
              "shadow rays, which end at the light.", ""]
    text = "\n".join(lines) + "\n"
    out = a.out or os.path.join(HERE, f"peers-{today}.md")
    with open(out, "w") as f:
        f.write(text)
    with open(os.path.join(a.work, "peers.json"), "w") as f:
        json.dump({"versus": versus, "results": results}, f, indent=1)
    print(text)
    print(f"peers: wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
