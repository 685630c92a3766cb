#!/usr/bin/env python3
"""Smoke test of bench/meshlet_compare.cpp on one mesh (CTest meshlet_compare_quick): its two
countings of our clusters agree (the distinct vertices a cluster's quads name, from the file,
against the distinct lattice points its merge step finds), every builder covers every
triangle, and merging clusters stores no more vertices than it did before merging.

    check_meshlet_compare.py TOOL MESH.off
"""
import json
import subprocess
import sys


def main():
    tool, mesh = sys.argv[1:3]
    j = json.loads(subprocess.run([tool, mesh], capture_output=True, text=True, check=True).stdout)
    failures = []
    ours, merged = j["qbvh16"], j["merged"]
    if merged[0]["limit_triangles"] != 0 or merged[0]["clusters"] != ours["clusters"]:
        failures.append(f"merged[0] is not today's clusters: {merged[0]} against {ours}")
    if abs(merged[0]["vertices_per_triangle"] - ours["vertices_per_triangle"]) > 1e-12:
        failures.append("the two countings of our clusters' vertices differ: "
                        f"{merged[0]['vertices_per_triangle']} against {ours['vertices_per_triangle']}")
    for key in ("qbvh16", "meshopt_same_size", "meshopt_64_124"):
        covered = j[key]["triangles_per_cluster"] * j[key]["clusters"]
        if abs(covered - j["triangles"]) > 1e-6 * j["triangles"]:
            failures.append(f"{key} covers {covered} triangles of {j['triangles']}")
    for before, after in zip(merged, merged[1:]):
        if after["vertices_per_triangle"] > before["vertices_per_triangle"] + 1e-12:
            failures.append(f"merging to {after['limit_triangles']} stores more vertices than to "
                            f"{before['limit_triangles']}")
    if failures:
        print("\n".join(failures))
        sys.exit(1)
    print("meshlet_compare: consistent on", mesh)


if __name__ == "__main__":
    main()
