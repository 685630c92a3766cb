#!/usr/bin/env python3
"""Regenerates docs/results.md: every figure of the benchmarks, measured on this machine.

Usage:
  python3 bench/run_bench.py [--build build] [--out docs/results.md] [--no-large] [--quick] [--reuse]

Runs build/bench/qbvh16_bench on CGAL's meshes and on armadillo subdivided to 3.3M and 13.3M
triangles (storage, build, CPU speed at 1 and 2 threads, Embree 3 beside it), the path tracer
(build/bench/pathtrace/qbvh16_pathtrace, if built), the SAH and crack figures, and folds in the
GPU results committed under bench/gpu/ (made on the GPU machine by tests/gpu/run_gpu_checks.sh,
see the GPU section). --quick measures one small scene briefly (CI runs it so that the harness
cannot rot); its numbers mean nothing.
"""
import argparse
import datetime
import glob
import json
import os
import platform
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CGAL_MESHES = ["armadillo", "bunny00", "refined_elephant", "fandisk_large", "ChineseDragon-10kv"]
LARGE = [("armadillo", 3), ("armadillo", 4)]  # 3.3M and 13.3M triangles
# wide: watertight on wide nodes (1.3); clusters: the same with clustered leaves (1.4)
MODES = ["float", "paper", "watertight", "wide", "clusters"]
KINDS = ["camera", "shadow", "diffuse"]


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        sys.exit(f"run_bench: {' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
    return p.stdout


def bench_scene(a, mesh, levels, work):
    name = mesh + (f"-s{levels}" if levels else "")
    out = os.path.join(work, name + ".json")
    cmd = [os.path.join(a.build, "bench", "qbvh16_bench"), os.path.join(a.meshes, mesh + ".off"),
           "--name", name, "--subdivide", str(levels), "--qbvh16", a.qbvh16, "--work", work, "--out", out]
    if a.quick:
        cmd += ["--width", "160", "--height", "120", "--rays", "20000", "--repeats", "1"]
    if a.reuse and os.path.exists(out):
        print(f"run_bench: {name}: reusing {out}", file=sys.stderr, flush=True)
    else:
        print(f"run_bench: {name} ...", file=sys.stderr, flush=True)
        run(cmd)
    with open(out) as f:
        r = json.load(f)
    # The harness must have measured something real: a broken build fails here, in CI too.
    for m in r["modes"]:
        assert m["bytes_per_triangle"] > 0 and all(m["speed"][k]["hits"] > 0 for k in KINDS), name
    return r


def f2(x):
    return f"{x:.2f}"


def machine_section(results):
    m = results[0]["machine"]
    e = results[0].get("embree", [{}])[0].get("version", "-")
    return [
        "## Machine",
        "",
        f"CPU: {m['cpu']}, {m['hardware_threads']} hardware threads; {platform.system()} "
        f"{platform.release()}; compiler: {m['compiler']} (`-O3 -ffp-contract=off`); Embree {e} "
        "(Debian's libembree-dev). Run on " + datetime.date.today().isoformat() + ".",
        ""]


def stage(m, name):
    return m["seconds"].get(name, 0.0)


def storage_section(results):
    out = ["## Storage and build", "",
           "Per scene and mode: bytes per source triangle, in all and by section; build seconds by",
           "stage (import excluded) and the build's peak memory (the compiling process's maximum",
           "resident set, import included). Float mode = 4 triangles per leaf, paper and watertight",
           "= 16 quads per leaf. Embree: its own count of what it keeps (device memory monitor), with",
           "and without its vertex and index buffers, and its build time (commit).", "",
           "| scene | triangles | mode | B/tri | MB | nodes | leaf decode | primitives | build s: quads / SAH / quantize / write | peak MB |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        tris = r["triangles"]
        for m in r["modes"]:
            sec = m["bytes_by_section"]
            nodes = sec.get("NodePairsQ16", 0) + sec.get("NodePairsF32", 0) + sec.get("WideNodesQ8", 0)
            decode = sum(sec.get(k, 0) for k in ("LeafDecodeQ16", "VertexLattice", "LeafDecodeLattice",
                                                   "LeafPrimitiveBegin", "SceneFrame", "ClusterHeaders"))
            prims = sum(sec.get(k, 0) for k in ("QuadsQ16", "TrianglesF32", "QuadsHigh16", "LeafWideBegin",
                                                "ClusterData"))
            build = " / ".join(f"{stage(m, s):.3f}" for s in ("quads", "build", "quantize", "serialize"))
            out.append(f"| {r['scene']} | {tris} | {m['mode']} | {f2(m['bytes_per_triangle'])} | "
                       f"{m['bytes_total'] / 1e6:.1f} | {nodes / tris:.2f} | {decode / tris:.2f} | {prims / tris:.2f} | "
                       f"{build} | {m['peak_rss_mb']:.0f} |")
        for e in r.get("embree", []):
            out.append(f"| {r['scene']} | {tris} | Embree {e['config']} | {f2(e['bytes_per_triangle'])} "
                       f"({f2(e['bytes_per_triangle_with_buffers'])} with buffers) | "
                       f"{e['bytes_with_buffers'] / 1e6:.1f} | | | | {e['build_seconds']:.3f} (commit) | |")
    return out + [""]


def speed_section(results):
    out = ["## CPU trace speed against Embree", "",
           "Mrays/s at 1 / 2 threads, median of 5 runs, trace time only, the same rays for everyone:",
           "camera (1024x768, closest hit), shadow (1M any-hit rays from the camera hits to random",
           "points near the scene centre: rtcOccluded for Embree), diffuse (1M cosine bounces from",
           "the camera hits, closest hit). Embree i1 = rtcIntersect1/rtcOccluded1 per ray, i8 =",
           "packets of 8 consecutive rays. The last columns are wide (watertight mode on wide nodes, the",
           "default) and clusters (the same tree with clustered leaves) over Embree high i1, 2 threads.", "",
           "| scene | rays | float | paper | watertight | wide | clusters | Embree high i1 | high i8 | compact i1 | compact i8 | wide / high i1 | clusters / high i1 |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        modes = {m["mode"]: m for m in r["modes"]}
        embree = {e["config"]: e for e in r.get("embree", [])}
        for kind in KINDS:
            cells = []
            for mode in MODES:
                if mode not in modes:  # results from before the mode existed
                    cells.append("-")
                    continue
                t = modes[mode]["speed"][kind]["mrays"]
                cells.append(f"{t['1']:.2f} / {t['2']:.2f}" if "1" in t else f"- / {t['2']:.2f}")
            for config in ("high", "compact"):
                for packet in ("intersect1", "intersect8"):
                    t = embree[config]["speed"][kind]["mrays"][packet] if config in embree else None
                    cells.append(f"{t['1']:.2f} / {t['2']:.2f}" if t else "-")
            ratios = []
            for mode in ("wide", "clusters"):
                ratio = "-"
                if "high" in embree and mode in modes:
                    ratio = f"{modes[mode]['speed'][kind]['mrays']['2'] / embree['high']['speed'][kind]['mrays']['intersect1']['2']:.2f}"
                ratios.append(ratio)
            out.append(f"| {r['scene']} | {kind} | " + " | ".join(cells + ratios) + " |")
    return out + [""]


def targets_section(results):
    out = ["## Targets", ""]
    worst = max(results, key=lambda r: next(m for m in r["modes"] if m["mode"] == "paper")["bytes_per_triangle"])
    w = next(m for m in worst["modes"] if m["mode"] == "paper")["bytes_per_triangle"]
    out.append(f"- **Paper mode at most 15.5 bytes/triangle on every scene:** the largest is {w:.2f} "
               f"({worst['scene']}): {'met' if w <= 15.5 else 'missed'}.")
    big = max(results, key=lambda r: r["triangles"])
    modes = {m["mode"]: m for m in big["modes"]}
    e = next((e for e in big.get("embree", []) if e["config"] == "high"), None)
    if e:
        ours = modes["paper"]["speed"]["diffuse"]["mrays"]["2"]
        theirs = e["speed"]["diffuse"]["mrays"]["intersect1"]["2"]
        # The CPU runtime's memory: the file it walks (Scene::memory_bytes).
        mem = modes["paper"].get("runtime_bytes_per_triangle", modes["paper"]["bytes_per_triangle"])
        mem_ratio = mem / e["bytes_per_triangle_with_buffers"]
        out.append(f"- **CPU, 2 threads, diffuse rays, {big['scene']} ({big['triangles']} triangles): at least half of "
                   f"Embree's rtcIntersect1 with a fifth of its memory:** paper mode {ours:.2f} Mrays/s against "
                   f"{theirs:.2f} ({ours / theirs:.2f}x; target 0.5x: {'met' if ours >= 0.5 * theirs else 'missed'}), "
                   f"{mem:.2f} against {e['bytes_per_triangle_with_buffers']:.2f} bytes/triangle in memory (the file's "
                   f"{modes['paper']['bytes_per_triangle']:.2f} and what the CPU runtime adds; "
                   f"{mem_ratio:.2f}x; target 0.2x: {'met' if mem_ratio <= 0.2 else 'missed'}).")
    # Issue 14: the default (wide) against Embree high rtcIntersect1 at 2 threads on each large
    # scene, and its memory; bytes per triangle no higher than watertight mode on pairs.
    for r in sorted(results, key=lambda r: r["triangles"]):
        modes = {m["mode"]: m for m in r["modes"]}
        e = next((e for e in r.get("embree", []) if e["config"] == "high"), None)
        if r["triangles"] < 1_000_000 or not e or "wide" not in modes:
            continue
        parts = []
        for kind, target in (("diffuse", 1.0), ("camera", 1.0), ("shadow", 0.8)):
            x = modes["wide"]["speed"][kind]["mrays"]["2"] / e["speed"][kind]["mrays"]["intersect1"]["2"]
            parts.append(f"{kind} {x:.2f}x (target {target}x: {'met' if x >= target else 'missed'})")
        mem = modes["wide"].get("runtime_bytes_per_triangle", modes["wide"]["bytes_per_triangle"])
        mem_ratio = mem / e["bytes_per_triangle_with_buffers"]
        parts.append(f"memory {mem_ratio:.2f}x (target 0.2x: {'met' if mem_ratio <= 0.2 else 'missed'})")
        wt = modes["watertight"]["bytes_per_triangle"]
        wb = modes["wide"]["bytes_per_triangle"]
        parts.append(f"{wb:.2f} bytes/triangle against watertight mode on pairs' {wt:.2f} "
                     f"({'no higher' if wb <= wt else 'higher'}; the issue's bound, about 15: {'met' if wb <= 15.0 else 'missed'})")
        out.append(f"- **CPU, 2 threads, {r['scene']} ({r['triangles']} triangles), wide nodes (the default) against "
                   f"Embree high rtcIntersect1:** " + "; ".join(parts) + ".")
    out.append("- **GPU, wide nodes at least 1.3x float mode on diffuse rays (paper mode: at least 1.0x):** see the GPU section.")
    return out + [""]


def pathtrace_section(a, work):
    exe = os.path.join(a.build, "bench", "pathtrace", "qbvh16_pathtrace")
    if not os.path.exists(exe):
        return []
    out = ["## Path tracer (the paper's workload), CPU", "",
           "`qbvh16_pathtrace FILE --passes 4 --threads T --json`: progressive 1024x768, 3 area lights,",
           "paths of up to 3 bounces, one sample per pixel per pass; median ms per pass.", "",
           "| scene | mode | ms/pass 1 thread | ms/pass 2 threads | Mrays/s 2 threads |", "|---|---|---|---|---|"]
    scenes = ["bunny00"] if a.quick else ["armadillo", "bunny00"]
    for scene in scenes:
        for mode in MODES:
            f = os.path.join(work, f"{scene}.{mode}.qbvh16")
            if not os.path.exists(f):
                continue
            row = {}
            for t in (1, 2):
                cmd = [exe, f, "--threads", str(t), "--json"]
                cmd += ["--passes", "1", "--width", "128", "--height", "96"] if a.quick else ["--passes", "4"]
                row[t] = json.loads(run(cmd))
            ms = lambda j: j.get("ms_per_pass", j.get("median_ms_per_pass", float("nan")))
            out.append(f"| {scene} | {mode} | {ms(row[1]):.1f} | {ms(row[2]):.1f} | {row[2].get('mrays', float('nan')):.2f} |")
    return out + [""]


def sah_section(a):
    out = ["## SAH build: binned against full sweep", "",
           "`qbvh16 compile MESH --mode paper --sah-bins B --threads 1 --json`: SAH cost of the written tree",
           "(decoded boxes) and build seconds.", "",
           "| mesh | 8 bins | 32 bins (default) | sweep | build s: 8 / 32 / sweep |", "|---|---|---|---|---|"]
    for mesh in CGAL_MESHES:
        cost, secs = [], []
        for bins in (8, 32, 0):
            j = json.loads(run([a.qbvh16, "compile", os.path.join(a.meshes, mesh + ".off"), "-o",
                                os.path.join(a.work, "sah.qbvh16"), "--mode", "paper", "--sah-bins", str(bins),
                                "--threads", "1", "--json"]))
            cost.append(j["sah_cost"])
            secs.append(j["seconds"]["build"])
        out.append(f"| {mesh} | {cost[0]:.2f} | {cost[1]:.2f} | {cost[2]:.2f} | " + " / ".join(f"{s:.3f}" for s in secs) + " |")
    return out + [""]


def cracks_section(a):
    table = run([sys.executable, os.path.join(HERE, "crack_figures.py"), "--build", a.build])
    return ["## Cracks: paper against watertight mode (CGAL meshes)", "",
            "`python3 bench/crack_figures.py`. Gaps: source vertices shared by several triangles whose",
            "decoded copies are not bit-identical; leaks: of 100000 rays aimed exactly at interior shared",
            "edges and vertices (crossing the surface there), those that pass through without a hit. The",
            "budget rows keep leaves whose 16-bit step would exceed the budget at 32-bit offsets.", "",
            table.strip(), ""]


RESULT = re.compile(r"RESULT label=(\S+) .*?rays=(\d+) hits=(\d+) differ=(\d+) gpu_ms=\S+ gpu_mrays=(\S+) "
                    r"cpu_mrays=(\S+) (?:cpu_threads=\d+ )?device_bytes=(\d+) triangles=(\d+) bytes_per_triangle=(\S+)")


def gpu_tables(folder):
    out = []
    notes = sorted(glob.glob(os.path.join(folder, "*.md")))
    files = sorted(glob.glob(os.path.join(folder, "*.txt")))
    for path in files:
        head = [l[2:].strip() for l in open(path) if l.startswith("# ")]
        out += [f"`{os.path.relpath(path, ROOT)}`: " + "; ".join(head), "",
                "| scene | mode | GPU bytes/tri | camera | diffuse | shadow (any-hit) | edges | differing hits |",
                "|---|---|---|---|---|---|---|---|"]
        rows = {}
        for line in open(path):
            m = RESULT.search(line)
            if not m:
                continue
            label, rays, hits, differ, mrays, cpu, dev, tris, bpt = m.groups()
            scene_mode, kind = label.rsplit("-", 1)
            # An instanced scene's label names the scene alone (instanced-NAME, or NAME without a
            # mode: tests/gpu/run_gpu_checks.sh, bench/distributed/gpu_billion.sh).
            if scene_mode.startswith("instanced-") or "-" not in scene_mode:
                scene, mode = scene_mode.removeprefix("instanced-"), "instanced"
            else:
                scene, mode = scene_mode.rsplit("-", 1)
            r = rows.setdefault((scene, mode), {"bpt": bpt, "differ": 0, "rays": 0, "tris": tris})
            r[kind] = float(mrays)
            r["differ"] += int(differ)
            r["rays"] += int(rays)
        for (scene, mode), r in rows.items():
            out.append(f"| {scene} ({r['tris']} tri) | {mode} | {r['bpt']} | " +
                       " | ".join(f"{r.get(k, float('nan')):.0f}" for k in ("camera", "diffuse", "shadow", "edges")) +
                       f" | {r['differ']} of {r['rays']} |")
        out += [""]
        # Over float mode on diffuse rays: wide nodes (watertight, the default; issue 14's target
        # 1.3x) and the paper's layout (the seed's target, 1.0x).
        for mode, target in (("wide", "1.30"), ("paper", "1.00")):
            ratios = [(s, rows[(s, mode)]['diffuse'] / rows[(s, 'float')]['diffuse'])
                      for (s, m) in rows if m == mode and (s, "float") in rows and 'diffuse' in rows[(s, mode)]]
            if ratios:
                out += [f"{mode.capitalize()} over float mode on diffuse rays: " +
                        ", ".join(f"{s} {x:.2f}x" for s, x in ratios) + f" (target: at least {target}x).", ""]
    for path in notes:  # GPU runs recorded as prose and tables (bench/gpu/*.md), verbatim
        out += [open(path).read().strip(), ""]
    return out


def gpu_section():
    out = ["## GPU: CUDA runtime against the CPU runtime, Mrays/s", ""]
    current = gpu_tables(os.path.join(HERE, "gpu"))
    if not current:
        return out + ["No GPU results are committed (bench/gpu/ is empty).", ""]
    out += ["Made on the GPU machine by `tests/gpu/run_gpu_checks.sh` (after `bash tests/gpu/package_tools.sh`",
            "here; the device tool carries `gpu-tools/`), whose `results.txt` is committed as",
            "`bench/gpu/<gpu>-<date>.txt` and read from there; `bench/gpu/before_after.sh` times an earlier",
            "commit's kernels against the current ones on the same card. Each row: 1M rays (camera",
            "1000x1000), median of 10 kernel launches; `differ` = hits not bit-identical to the CPU",
            "runtime's. GPU bytes/tri = the file, uploaded as one block.", ""]
    out += current
    earlier = gpu_tables(os.path.join(HERE, "gpu", "earlier"))
    if earlier:
        out += ["### Earlier GPU runs (older code, kept for the record: bench/gpu/earlier/)", "",
                "Each file's first line names the commit it ran. These came before the persistent kernel",
                "and the other traversal changes of the runs above, so their Mrays/s are not today's.", ""]
        out += [l.replace("### ", "#### ") if l.startswith("### ") else l for l in earlier]
    return out


def python_section():
    """The Python package against its peers: the newest committed run of bench/python/peers.py
    (it needs the peers installed, so run_bench.py reads its record instead of running it)."""
    runs = sorted(p for p in glob.glob(os.path.join(HERE, "python", "peers-*.md"))
                  if re.fullmatch(r"peers-\d{4}-\d\d-\d\d\.md", os.path.basename(p)))
    out = ["## Python: the package, the C++ runtime and the peers", ""]
    if not runs:
        return out + ["No run is committed (bench/python/peers-*.md): `bench/python/setup_peers.sh`, then",
                      "`build/venv/bin/python bench/python/peers.py`.", ""]
    text = open(runs[-1]).read().strip().replace("### ", "#### ", 1)
    out += [f"From `{os.path.relpath(runs[-1], ROOT)}`, written by `bench/python/peers.py`:", "", text, ""]
    # Checks of the same day beside it (peers-DATE-*.md), verbatim.
    for extra in sorted(glob.glob(runs[-1][:-3] + "-*.md")):
        out += [f"From `{os.path.relpath(extra, ROOT)}`:", "", open(extra).read().strip().replace("### ", "#### ", 1), ""]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--out", default=None, help="default: docs/results.md (--quick: BUILD/bench-quick/results.md)")
    ap.add_argument("--no-large", action="store_true", help="skip the 3.3M and 13.3M triangle scenes")
    ap.add_argument("--reuse", action="store_true",
                    help="keep a scene's measurements from an earlier run (its JSON in the work folder)")
    ap.add_argument("--quick", action="store_true", help="one small scene, briefly: a smoke test of the harness")
    a = ap.parse_args()
    a.build = os.path.abspath(a.build)
    a.qbvh16 = os.path.join(a.build, "cli", "qbvh16")
    a.meshes = os.path.join(a.build, "cgal-data", "data", "meshes")
    a.work = os.path.join(a.build, "bench-quick" if a.quick else "bench-results")
    os.makedirs(a.work, exist_ok=True)
    out_path = a.out or (os.path.join(a.work, "results.md") if a.quick else os.path.join(ROOT, "docs", "results.md"))

    scenes = [("bunny00", 0)] if a.quick else [(m, 0) for m in CGAL_MESHES] + ([] if a.no_large else LARGE)
    results = [bench_scene(a, m, lv, a.work) for m, lv in scenes]
    lines = ["# Measured figures", "",
             "Regenerated by `python3 bench/run_bench.py` (after `scripts/build.sh`; about "
             "20 minutes on the machine below) and not edited by hand. Every table names the command",
             "behind it. The GPU section comes from committed GPU runs (see there).", ""]
    lines += machine_section(results)
    lines += storage_section(results)
    lines += speed_section(results)
    lines += targets_section(results)
    lines += pathtrace_section(a, a.work)
    sys.path.insert(0, HERE)
    import error_sweep  # noqa: E402 (bench/error_sweep.py)
    lines += error_sweep.markdown_section(a.build, os.path.join(a.work, "error-sweep"),
                                          None if a.quick else os.path.dirname(out_path), quick=a.quick)
    if not a.quick:
        lines += sah_section(a)
        lines += cracks_section(a)
    lines += python_section()
    lines += gpu_section()
    with open(out_path, "w") as f:
        f.write("\n".join(lines).rstrip() + "\n")
    print(f"run_bench: wrote {out_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
