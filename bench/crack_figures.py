#!/usr/bin/env python3
"""Per mesh and mode: bytes/triangle, max decode error, gaps and leaks against the source mesh,
and what an error budget costs in watertight mode (leaves kept at 32-bit offsets).

Usage: bench/crack_figures.py [--build build] [--budget 4e-7]
Runs `qbvh16 compile` and `qbvh16 validate --source --json` (100000 leak rays) on CGAL's meshes
and prints a Markdown table.
"""
import argparse
import json
import os
import subprocess

MESHES = ["armadillo", "bunny00", "refined_elephant", "fandisk_large", "ChineseDragon-10kv"]


def run_json(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr}")
    return json.loads(p.stdout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--budget", type=float, default=4e-7, help="relative error budget for the last column")
    a = ap.parse_args()
    exe = os.path.join(a.build, "cli", "qbvh16")
    data = os.path.join(a.build, "cgal-data", "data", "meshes")
    work = os.path.join(a.build, "figures")
    os.makedirs(work, exist_ok=True)
    print("| mesh | mode | bytes/tri | max error (rel.) | gaps / shared vertices | max gap | leaks / rays | valid |")
    print("|---|---|---|---|---|---|---|---|")
    for m in MESHES:
        src = os.path.join(data, m + ".off")
        for mode, extra in (("paper", []), ("watertight", []), ("float", []),
                            (f"watertight, budget {a.budget:g}", ["--max-error-relative", str(a.budget)])):
            out = os.path.join(work, f"{m}.cracks.qbvh16")
            s = run_json([exe, "compile", src, "-o", out, "--mode", mode.split(",")[0], "--json"] + extra)
            v = run_json([exe, "validate", out, "--source", src, "--json"])
            precise = (f", {s['precise_leaves']} precise leaves (+{s['precise_bytes'] / s['triangles']:.2f} B/tri)"
                       if s.get("precise_leaves") else "")
            print(f"| {m} | {mode}{precise} | {s['bytes_per_triangle']:.2f} | {s['max_vertex_error']:.3g} "
                  f"({s['max_vertex_error_relative']:.2g}) | {v['gaps']} / {v['cracks']['shared_vertices']} | "
                  f"{v['max_gap']:.3g} | {v['leaks']} / {v['rays_tested']} | {v['valid']} |")


if __name__ == "__main__":
    main()
