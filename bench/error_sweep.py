#!/usr/bin/env python3
"""Error against run time: how much geometric accuracy each mode and leaf size gives up for speed.

Usage:
  python3 bench/error_sweep.py [--build build] [--work DIR] [--meshes armadillo bunny00 ...]
                               [--docs DIR] [--quick]

For every mesh (CGAL's .off meshes under BUILD/cgal-data/data/meshes/), every mode in (paper,
watertight) on node pairs at leaf sizes 2, 4, 8, 16, 32 quads; watertight on wide nodes (`wide`,
the compiler's default) and with clustered leaves (`clusters`, format 1.4) at leaf sizes 2, 4,
6, 8, 16 quads (a slot's; a cluster is a node's slots), and clusters at the default leaf size
under error budgets (--max-error-relative 3e-6, 1e-5, 3e-5, 1e-4: the bits a coordinate); and
float mode at 1, 2, 4, 8 triangles (float mode with 4 triangles per leaf, the compiler's default
for float mode, is the reference), it measures

  - vertex decode error: every decoded triangle corner against its source vertex (files compiled
    with --keep-ids; python/qbvh16_reader.py decodes; the .off is parsed here), max and RMS over
    all corners of all stored triangles, relative to the source mesh's bounding-box diagonal;
  - hit-point error: 1M diffuse rays (`qbvh16 rays REF --kind diffuse`, made once on the
    reference file) traced on every file; for rays that hit in both, |p - p_ref| with
    p = o + t d, relative to the diagonal: max and 99.9th percentile; and the share of rays that
    hit in one of the two files only;
  - image error: `qbvh16 render FILE -o X.exr --width 512 --height 384` against the reference's
    render, by bench/image_diff.cpp (BUILD/bench/qbvh16_image_diff): RMSE and PSNR (peak 1.0);
    it also writes an absolute-difference EXR, scaled by 1 / (99th percentile of the differing
    pixels' difference) and clamped to 1.0, so that small differences show;
  - Mrays/s: `qbvh16 trace --threads 2` on the diffuse rays, median of 3 runs (the trace's own
    summary line: trace time alone);
  - bytes/triangle: `qbvh16 compile --json`.

Writes WORK/error_sweep.csv (one row per mesh, mode and leaf size), WORK/error_sweep.json,
WORK/error_sweep_errors.png (error against Mrays/s, log scale) and WORK/error_sweep_bytes.png
(bytes/triangle against Mrays/s), and prints the Markdown section "## Error against run time".
With --docs DIR the plots are also copied to DIR/figures/ and the section links them there.
bench/run_bench.py can call markdown_section(build_dir, work_dir, docs_dir, quick).

--quick (a smoke test for CI; its numbers mean nothing): bunny00 only, leaf sizes 4 and 16
(float: 4 only; wide and clusters: 4; one budget, 1e-4), 20000 rays, 128x96 renders, one trace
run per file.
"""
import argparse
import csv
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
import qbvh16_reader  # noqa: E402

DEFAULT_MESHES = ["armadillo", "bunny00"]
QUANTIZED_MODES = ["paper", "watertight"]  # on node pairs
QUANTIZED_LEAVES = [2, 4, 8, 16, 32]
WIDE_MODES = ["wide", "clusters"]  # watertight on wide nodes, quad or clustered leaves
WIDE_LEAVES = [2, 4, 6, 8, 16]
DEFAULT_WIDE_LEAF = 6
CLUSTER_BUDGETS = [3e-6, 1e-5, 3e-5, 1e-4]  # --max-error-relative of the clustered files
MODE_OPTIONS = {"float": ["--mode", "float", "--nodes", "pairs"],
                "paper": ["--mode", "paper", "--nodes", "pairs"],
                "watertight": ["--mode", "watertight", "--nodes", "pairs"],
                "wide": ["--mode", "watertight", "--nodes", "wide"],
                "clusters": ["--mode", "watertight", "--nodes", "wide", "--leaves", "clusters"]}
FLOAT_LEAVES = [1, 2, 4, 8]
REFERENCE_LEAF = 4  # float mode, triangles per leaf
INVALID = 0xFFFFFFFF

COLUMNS = ["mesh", "triangles", "mode", "leaf_size", "budget", "bytes_per_triangle", "mrays_per_s",
           "vertex_err_max_rel", "vertex_err_rms_rel", "hit_err_max_rel", "hit_err_p999_rel",
           "hit_err_same_tri_max_rel", "hit_other_tri_share", "hit_one_only_share", "image_rmse",
           "image_psnr_db"]
HEADINGS = {"mesh": "mesh", "triangles": "triangles", "mode": "mode", "leaf_size": "leaf", "budget": "budget",
            "bytes_per_triangle": "bytes/tri", "mrays_per_s": "Mrays/s",
            "vertex_err_max_rel": "vertex err max", "vertex_err_rms_rel": "vertex err RMS",
            "hit_err_max_rel": "hit err max", "hit_err_p999_rel": "hit err p99.9",
            "hit_err_same_tri_max_rel": "hit err max, same tri", "hit_other_tri_share": "other tri",
            "hit_one_only_share": "hit in one only", "image_rmse": "image RMSE",
            "image_psnr_db": "PSNR dB"}


def log(msg):
    print(f"error_sweep: {msg}", file=sys.stderr, flush=True)


def run(cmd):
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"error_sweep: {' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stderr}")
    return p


# -- the source mesh ---------------------------------------------------------------------------
def read_off(path):
    """ASCII OFF: (vertices float64 (n, 3), triangles int64 (m, 3)); polygons fan-triangulated
    as the compiler does ((0, i, i+1)), so that triangle k is the compiler's source triangle k."""
    with open(path) as fh:
        rows = [line.split("#", 1)[0].split() for line in fh]
    rows = [r for r in rows if r]
    if not rows or not rows[0][0].endswith("OFF"):
        raise ValueError(f"{path}: not an ASCII OFF file")
    if len(rows[0]) > 1:  # "OFF nv nf ne" on one line
        counts, start = rows[0][1:], 1
    else:
        counts, start = rows[1], 2
    nv, nf = int(counts[0]), int(counts[1])
    verts = np.array([[float(x) for x in r[:3]] for r in rows[start:start + nv]], dtype=np.float64)
    tris = []
    for r in rows[start + nv:start + nv + nf]:
        n = int(r[0])
        idx = [int(x) for x in r[1:1 + n]]
        tris.extend((idx[0], idx[i], idx[i + 1]) for i in range(1, n - 1))
    return verts, np.array(tris, dtype=np.int64).reshape(-1, 3)


def mesh_diagonal(verts, tris):
    used = verts[np.unique(tris)]
    return float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))


# -- measurements ------------------------------------------------------------------------------
def vertex_error(path, verts, tris, diag):
    """Decoded corners against source vertices (the decoded triangle's corners are a cyclic
    rotation of the source triangle's; the rotation with the smallest total distance is taken)."""
    f = qbvh16_reader.read(path)
    decoded, present = f.decoded_triangles()
    world = f.world_points(decoded)
    src = f.array(qbvh16_reader.SOURCE_TRIANGLE_IDS, "<u4")
    if src is None:
        raise RuntimeError(f"{path}: no SourceTriangleIds section (compile with --keep-ids)")
    keep = present & (src != INVALID)
    source = verts[tris[src[keep].astype(np.int64)]]  # (k, 3, 3)
    mine = world[keep]
    dist = np.stack([np.linalg.norm(mine - np.roll(source, -r, axis=1), axis=2) for r in range(3)])
    best = dist.sum(axis=2).argmin(axis=0)
    err = dist[best, np.arange(len(best))]  # (k, 3) per corner
    covered = len(np.unique(src[keep]))
    return {"vertex_err_max_rel": float(err.max() / diag),
            "vertex_err_rms_rel": float(np.sqrt(np.mean(err ** 2)) / diag),
            "stored_triangles": int(keep.sum()), "source_triangles_covered": covered}, src


SUMMARY = re.compile(r"(\d+) rays, (\d+) hits, ([\d.]+) s, ([\d.]+) Mrays/s")


def trace(qbvh16, path, rays, hits):
    """One `qbvh16 trace --threads 2` run: its Mrays/s (the trace alone, from its summary)."""
    p = run([qbvh16, "trace", path, "--rays", rays, "--out", hits, "--threads", "2"])
    m = SUMMARY.search(p.stderr)
    if not m:
        raise RuntimeError(f"error_sweep: cannot parse the trace summary: {p.stderr!r}")
    return float(m.group(4))


def hit_points(rays, hits):
    hit = hits["prim"] != INVALID
    p = rays[:, 0:3].astype(np.float64) + hits["t"].astype(np.float64)[:, None] * rays[:, 4:7].astype(np.float64)
    return hit, p


def hit_error(rays, hits, src, ref_hits, ref_src, diag):
    """Hit points against the reference's. The max over all rays hitting in both is set by the
    few rays that hit another surface (grazing rays near silhouettes and cracks, where a tiny
    change of the geometry moves the hit far away); the max over the rays whose hit is on the same
    source triangle in both files (SourceTriangleIds) is the geometric error alone."""
    hit, p = hit_points(rays, hits)
    ref_hit, ref_p = hit_points(rays, ref_hits)
    both = hit & ref_hit
    err = np.linalg.norm(p[both] - ref_p[both], axis=1) / diag if both.any() else np.zeros(1)
    same = src[hits["prim"][both]] == ref_src[ref_hits["prim"][both]] if both.any() else np.ones(1, bool)
    return {"hit_err_max_rel": float(err.max()), "hit_err_p999_rel": float(np.percentile(err, 99.9)),
            "hit_err_same_tri_max_rel": float(err[same].max()) if same.any() else 0.0,
            "hit_other_tri_share": float(np.mean(~same)) if both.any() else 0.0,
            "hit_one_only_share": float(np.mean(hit != ref_hit)), "hits": int(hit.sum())}


def image_error(image_diff, ref_exr, exr, diff_exr):
    j = json.loads(run([image_diff, ref_exr, exr, "--out", diff_exr]).stdout)
    psnr = j["psnr_db"]
    return {"image_rmse": j["rmse"], "image_psnr_db": math.inf if psnr is None else psnr,
            "image_differing_pixels": j["differing_pixels"], "diff_scale": j.get("diff_scale")}


# -- the sweep ---------------------------------------------------------------------------------
def configurations(quick):
    """(mode, leaf size, error budget) triples; budget 0: the mode's default lattice."""
    q_leaves = [4, 16] if quick else QUANTIZED_LEAVES
    f_leaves = [REFERENCE_LEAF] if quick else FLOAT_LEAVES
    w_leaves = [4] if quick else WIDE_LEAVES
    budgets = [1e-4] if quick else CLUSTER_BUDGETS
    return ([("float", n, 0) for n in f_leaves] + [(m, n, 0) for m in QUANTIZED_MODES for n in q_leaves] +
            [(m, n, 0) for m in WIDE_MODES for n in w_leaves] +
            [("clusters", DEFAULT_WIDE_LEAF, b) for b in budgets])


def config_name(mode, leaf, budget):
    return f"{mode}-L{leaf}" + (f"-E{budget:g}" if budget else "")


def sweep_mesh(build_dir, work_dir, mesh, quick):
    qbvh16 = os.path.join(build_dir, "cli", "qbvh16")
    image_diff = os.path.join(build_dir, "bench", "qbvh16_image_diff")
    if not os.path.exists(image_diff):
        raise RuntimeError(f"error_sweep: {image_diff} is missing: "
                           f"cmake --build {build_dir} --target qbvh16_image_diff")
    off = os.path.join(build_dir, "cgal-data", "data", "meshes", mesh + ".off")
    work = os.path.join(work_dir, mesh)
    os.makedirs(work, exist_ok=True)
    verts, tris = read_off(off)
    diag = mesh_diagonal(verts, tris)
    count = 20000 if quick else 1000000
    width, height = (128, 96) if quick else (512, 384)
    repeats = 1 if quick else 3

    configs = configurations(quick)
    configs.sort(key=lambda c: (c != ("float", REFERENCE_LEAF, 0)))  # the reference first
    rays_path = os.path.join(work, "diffuse.npy")
    rows, paths, ref_hits, rays = [], [], None, None
    for mode, leaf, budget in configs:
        name = config_name(mode, leaf, budget)
        log(f"{mesh} {name}")
        path = os.path.join(work, name + ".qbvh16")
        budget_options = ["--max-error-relative", budget] if budget else []
        c = json.loads(run([qbvh16, "compile", off, "-o", path, *MODE_OPTIONS[mode], "--leaf-size", leaf,
                            *budget_options, "--keep-ids", "--json", "-q"]).stdout)
        # bytes/triangle as the file would be without the optional --keep-ids section
        ids_bytes = c["bytes_by_section"].get("SourceTriangleIds", 0)
        row = {"mesh": mesh, "triangles": c["triangles"], "mode": mode, "leaf_size": leaf, "budget": budget,
               "bytes_per_triangle": (c["bytes_total"] - ids_bytes) / c["triangles"],
               "compiler_vertex_err_max_rel": c["max_vertex_error_relative"],
               "scene_diagonal": diag}
        if rays is None:  # the reference: make the rays once
            run([qbvh16, "rays", path, "-o", rays_path, "--kind", "diffuse", "--count", count, "-q"])
            rays = np.load(rays_path)
        hits_path = os.path.join(work, name + ".hits.npy")
        row["mrays_runs"] = [trace(qbvh16, path, rays_path, hits_path)]
        hits = np.load(hits_path)
        exr = os.path.join(work, name + ".exr")
        run([qbvh16, "render", path, "-o", exr, "--width", width, "--height", height, "--threads", "2", "-q"])
        errors, src = vertex_error(path, verts, tris, diag)
        if ref_hits is None:
            ref_hits, ref_src, ref_exr = hits, src, exr
        row.update(errors)
        row.update(hit_error(rays, hits, src, ref_hits, ref_src, diag))
        row.update(image_error(image_diff, ref_exr, exr, os.path.join(work, name + ".diff.exr")))
        rows.append(row)
        paths.append((path, hits_path))
    # The timed runs after the first go round-robin over the files, so that a change of the load
    # (this machine is shared) spreads over every file instead of landing on a few.
    for _ in range(repeats - 1):
        for row, (path, hits_path) in zip(rows, paths):
            row["mrays_runs"].append(trace(qbvh16, path, rays_path, hits_path))
    for row in rows:
        row["mrays_per_s"] = statistics.median(row["mrays_runs"])
    order = {c: i for i, c in enumerate(configurations(quick))}
    rows.sort(key=lambda r: order[(r["mode"], r["leaf_size"], r["budget"])])
    return rows


# -- outputs -----------------------------------------------------------------------------------
MARKERS = {"float": "^", "paper": "o", "watertight": "s", "wide": "D", "clusters": "P", "clusters, budget": "x"}
COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def _plot(rows, path, panels, title, repeats):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.2), squeeze=False)
    for ax, (key, label, log_y) in zip(axes[0], panels):
        values = [r[key] for r in rows]
        positive = [v for v in values if v > 0]
        floor = min(positive) / 10 if positive else 1e-12
        for mi, mesh in enumerate(meshes):
            for mode in ["float"] + QUANTIZED_MODES + WIDE_MODES + ["clusters, budget"]:
                budgeted = mode == "clusters, budget"
                sel = [r for r in rows if r["mesh"] == mesh and r["mode"] == mode.split(",")[0]
                       and bool(r["budget"]) == budgeted]
                if not sel:
                    continue
                x = [r["mrays_per_s"] for r in sel]
                y = [r[key] if (r[key] > 0 or not log_y) else floor for r in sel]
                ax.plot(x, y, marker=MARKERS[mode], color=COLORS[mi % len(COLORS)], linestyle=":",
                        linewidth=0.8, markersize=6, markerfacecolor="none" if mode == "paper" else None,
                        label=f"{mesh} {mode}")
                for r, xi, yi in zip(sel, x, y):
                    tag = f"{r['budget']:g}" if budgeted else str(r["leaf_size"])
                    ax.annotate(tag, (xi, yi), textcoords="offset points", xytext=(4, 3),
                                fontsize=7, color=COLORS[mi % len(COLORS)])
        if log_y:
            ax.set_yscale("log")
            if any(v <= 0 for v in values):
                ax.axhline(floor, color="grey", linewidth=0.6, linestyle="--")
                ax.text(0.01, floor, " 0 (exact), drawn here", transform=ax.get_yaxis_transform(),
                        fontsize=7, color="grey", va="bottom")
        ax.set_xlabel("Mrays/s (diffuse rays, CPU, 2 threads" + (", median of 3)" if repeats == 3 else ", one run)"))
        ax.set_ylabel(label)
        ax.grid(True, which="major", linewidth=0.4, alpha=0.5)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(title + "\n(numbers: leaf size, quads or float triangles; x: the clusters' error budget)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _finite(x):
    """JSON has no infinity: an infinite PSNR (identical images) is written as null."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return None if isinstance(x, float) and math.isinf(x) else x


def write_outputs(rows, work_dir, repeats):
    os.makedirs(work_dir, exist_ok=True)
    csv_path = os.path.join(work_dir, "error_sweep.csv")
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("inf" if isinstance(r[k], float) and math.isinf(r[k]) else r[k]) for k in COLUMNS})
    with open(os.path.join(work_dir, "error_sweep.json"), "w") as fh:
        json.dump(_finite(rows), fh, indent=1)
    errors_png = os.path.join(work_dir, "error_sweep_errors.png")
    bytes_png = os.path.join(work_dir, "error_sweep_bytes.png")
    _plot(rows, errors_png, [("hit_err_max_rel", "max hit-point error / scene diagonal", True),
                             ("hit_err_same_tri_max_rel", "max hit-point error, same source triangle", True),
                             ("vertex_err_max_rel", "max vertex decode error / scene diagonal", True)],
          "Error against speed", repeats)
    _plot(rows, bytes_png, [("bytes_per_triangle", "bytes per triangle", False)], "Size against speed", repeats)
    return csv_path, errors_png, bytes_png


def _fmt(key, v):
    if key in ("mesh", "mode", "triangles", "leaf_size"):
        return str(v)
    if key == "budget":
        return "-" if not v else f"{v:g}"
    if key == "image_psnr_db":
        return "inf" if math.isinf(v) else f"{v:.1f}"
    if key in ("bytes_per_triangle", "mrays_per_s"):
        return f"{v:.2f}"
    return "0" if v == 0 else f"{v:.2e}"


def _where(path):
    p = os.path.abspath(path)
    return os.path.relpath(p, ROOT) if p.startswith(ROOT + os.sep) else p


def section_lines(rows, work_dir, csv_path, figure_links, quick):
    count = "20000" if quick else "1000000"
    size = "128x96" if quick else "512x384"
    out = ["## Error against run time", ""]
    if quick:
        out += ["(--quick: a smoke test; its numbers mean nothing.)", ""]
    out += [
        "`python3 bench/error_sweep.py`: each mesh compiled in every mode and leaf size with `--keep-ids`;",
        "float mode with 4 triangles per leaf is the reference. Errors are relative to the source mesh's",
        "bounding-box diagonal. *Vertex err*: every decoded triangle corner (python/qbvh16_reader.py)",
        "against its source vertex, max and RMS over all corners. *Hit err*: "
        f"`qbvh16 rays REF --kind diffuse --count {count}`",
        "traced on every file; for rays that hit in both files, |p − p_ref| with p = o + t·d, max and",
        "99.9th percentile; *same tri*: max over the rays whose hits lie on the same source triangle",
        "(SourceTriangleIds) in both files, the geometric error alone; *other tri*: share of the rays",
        "hitting in both whose hits lie on different source triangles (near edges, or another surface:",
        "these few grazing rays set the plain max); *hit in one only*: share of all rays that hit in",
        "one of the two files only.",
        f"*Image*: `qbvh16 render FILE -o X.exr --width {size.split('x')[0]} --height {size.split('x')[1]}` against the reference render",
        "(`build/bench/qbvh16_image_diff`, linear RGB, PSNR with peak 1.0). *Mrays/s*: `qbvh16 trace --threads 2`",
        "on those diffuse rays, " + ("one run" if quick else "median of 3 runs") + " (trace time alone). "
        "*Bytes/tri*: `qbvh16 compile --json`, without the",
        "SourceTriangleIds section that `--keep-ids` adds. Leaf sizes are quads (paper, watertight on node",
        "pairs; a slot's quads on wide nodes: `wide`, the compiler's default, and `clusters`, format 1.4,",
        "whose cluster is a node's slots) or triangles (float). *Budget*: `--max-error-relative` of a",
        "clustered file, which then stores every coordinate at the budget's step, in the fewest bits.", "",
        "| " + " | ".join(HEADINGS[k] for k in COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|"]
    for r in rows:
        out.append("| " + " | ".join(_fmt(k, r[k]) for k in COLUMNS) + " |")
    out.append("")
    for title, link in figure_links:
        out += [f"![{title}]({link})", ""]
    out += [f"The CSV is written to `{_where(csv_path)}` (all figures, with the trace runs, in "
            "`error_sweep.json` beside it); the renders and their error images (`MESH/MODE-LN.exr`,",
            "`MESH/MODE-LN.diff.exr`: |image − reference| times 1 / (99th percentile of the differing pixels'",
            "difference), clamped to 1.0; the scale is in `error_sweep.json`) to "
            f"`{_where(work_dir)}/`.", ""]
    return out


def markdown_section(build_dir, work_dir, docs_dir, quick=False, meshes=None):
    """Runs the sweep; returns the lines of the Markdown section "## Error against run time".

    The two plots are copied into docs_dir/figures/ and linked relative to docs_dir (so the
    section belongs in a Markdown file in docs_dir). docs_dir None: they are linked in work_dir."""
    build_dir, work_dir = os.path.abspath(build_dir), os.path.abspath(work_dir)
    meshes = (["bunny00"] if quick else DEFAULT_MESHES) if meshes is None else list(meshes)
    rows = []
    load = [os.getloadavg()[0]]
    for mesh in meshes:
        rows += sweep_mesh(build_dir, work_dir, mesh, quick)
        load.append(os.getloadavg()[0])
    csv_path, errors_png, bytes_png = write_outputs(rows, work_dir, 1 if quick else 3)
    figures = [("Error against Mrays/s", errors_png), ("Bytes per triangle against Mrays/s", bytes_png)]
    links = []
    for title, png in figures:
        if docs_dir is not None:
            fig_dir = os.path.join(docs_dir, "figures")
            os.makedirs(fig_dir, exist_ok=True)
            shutil.copyfile(png, os.path.join(fig_dir, os.path.basename(png)))
            links.append((title, "figures/" + os.path.basename(png)))
        else:
            links.append((title, png))
    lines = section_lines(rows, work_dir, csv_path, links, quick)
    # Mrays/s of a shared machine: say how busy it was (1-minute load average, per mesh).
    note = (f"1-minute load average while this ran ({os.cpu_count()} cores): " +
            ", ".join(f"{x:.1f}" for x in load) + " (at the start and after each mesh); the Mrays/s "
            "are only as steady as that.")
    return lines[:-1] + [note, ""]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--work", default=None, help="output folder (default: BUILD/error-sweep, --quick: BUILD/error-sweep-quick)")
    ap.add_argument("--meshes", nargs="+", default=None,
                    help="CGAL mesh names (default: armadillo bunny00; --quick: bunny00)")
    ap.add_argument("--docs", default=None, help="also copy the plots to DOCS/figures/ and link them there")
    ap.add_argument("--quick", action="store_true", help="bunny00, leaf sizes 4 and 16, 20000 rays, 128x96")
    a = ap.parse_args()
    work = a.work or os.path.join(os.path.abspath(a.build), "error-sweep-quick" if a.quick else "error-sweep")
    try:
        lines = markdown_section(a.build, work, a.docs, quick=a.quick, meshes=a.meshes)
    except RuntimeError as e:
        sys.exit(str(e))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
