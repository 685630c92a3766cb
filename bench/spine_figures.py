#!/usr/bin/env python3
"""Per-mesh figures of the v1 spine: size, quad share, build time, decode error, CPU speed.

Usage: bench/spine_figures.py [--build build] [--rays 1000000] [--threads 2]
Runs the qbvh16 program on CGAL's acceptance meshes in paper mode (16 quads per leaf) and float
mode (4 triangles per leaf) and prints a Markdown table. Mrays/s is the trace time alone
(printed by `qbvh16 trace`), for camera rays (the render camera) and random rays.
"""
import argparse
import json
import math
import os
import platform
import re
import subprocess

MESHES = ["armadillo", "bunny00", "refined_elephant", "fandisk_large", "ChineseDragon-10kv"]


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return p.stdout, p.stderr


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--rays", type=int, default=1000000)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    exe = os.path.join(a.build, "cli", "qbvh16")
    data = os.path.join(a.build, "cgal-data", "data", "meshes")
    work = os.path.join(a.build, "figures")
    os.makedirs(work, exist_ok=True)
    side = int(math.sqrt(a.rays))
    cpu = "unknown CPU"
    try:
        cpu = re.search(r"model name\s*:\s*(.*)", open("/proc/cpuinfo").read()).group(1)
    except (OSError, AttributeError):
        pass
    print(f"Machine: {cpu}, {os.cpu_count()} cores, {platform.system()}; {a.threads} trace threads; "
          f"{side * side} camera rays, {a.rays} random rays\n")
    print("| mesh | triangles | quad share | mode | bytes/tri | build s | max error (rel. diagonal) | camera Mrays/s | random Mrays/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for m in MESHES:
        for mode, leaf in (("paper", 16), ("float", 4)):
            out = os.path.join(work, f"{m}.{mode}.qbvh16")
            stdout, _ = run([exe, "compile", os.path.join(data, m + ".off"), "-o", out, "--mode", mode,
                             "--leaf-size", str(leaf), "--threads", str(a.threads), "--json"])
            s = json.loads(stdout)
            build = sum(v for k, v in s["seconds"].items() if k not in ("total", "import", "write"))
            speeds = []
            for kind in ("camera", "random"):
                rays = os.path.join(work, f"{m}.{kind}.npy")
                if not os.path.exists(rays):
                    extra = ["--width", str(side), "--height", str(side)] if kind == "camera" else ["--count", str(a.rays)]
                    run([exe, "rays", out, "-o", rays, "--kind", kind] + extra)
                _, err = run([exe, "trace", out, "--rays", rays, "--out", os.path.join(work, "hits.npy"),
                              "--threads", str(a.threads)])
                speeds.append(float(re.search(r"([\d.]+) Mrays/s", err).group(1)))
            share = f"{100 * s['quad_share']:.1f}%" if mode == "paper" else "-"
            print(f"| {m} | {s['triangles']} | {share} | {mode} | {s['bytes_per_triangle']:.2f} | {build:.3f} | "
                  f"{s['max_vertex_error']:.3g} ({s['max_vertex_error_relative']:.2g}) | {speeds[0]:.2f} | {speeds[1]:.2f} |")


if __name__ == "__main__":
    main()
