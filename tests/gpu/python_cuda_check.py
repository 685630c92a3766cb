#!/usr/bin/env python3
"""On the GPU machine: the Python package's CUDA runtime (qbvh16.cuda) against its CPU runtime.

    python3 tests/gpu/python_cuda_check.py QBVH16_PROGRAM MESH... [--work DIR]

With the package on the path (tests/gpu/package_tools.sh builds a CUDA wheel for the GPU
machine's Python into gpu-tools/python; run_gpu_checks.sh installs it). For each mesh: compiled
by the package (quads and clusters), rays made by the program (camera, diffuse, shadow), traced
by qbvh16.Scene on the CPU and by qbvh16.cuda.DeviceScene from NumPy (copies), from CuPy and
PyTorch arrays (__cuda_array_interface__, in place), from a DLPack-only array, into a given
`out`, and into the DLPack array the package allocates. Every GPU hit must equal the CPU's to
the bit. Prints one RESULT line per case; exits 1 on any difference.
"""

import argparse
import os
import subprocess
import sys

import numpy as np

import qbvh16
import qbvh16.cuda


class DlpackOnly:
    """A device array seen only through DLPack (as JAX's are), not __cuda_array_interface__."""

    def __init__(self, tensor):
        self._tensor = tensor

    def __dlpack__(self, **kwargs):
        return self._tensor.__dlpack__(**kwargs)

    def __dlpack_device__(self):
        return self._tensor.__dlpack_device__()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("program")
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--work", default="/tmp/python-cuda-check")
    ap.add_argument("--time", nargs=3, action="append", default=[], metavar=("FILE", "RAYS", "LABEL"),
                    help="also time DeviceScene.trace from Python on these rays (CuPy arrays in and out), as "
                         "qbvh16_gpu_compare times the C++ call: one warm-up, then the median of 10, by CUDA events")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    import cupy
    import torch

    failures = 0

    def report(case, hits, expected):
        nonlocal failures
        h = np.ascontiguousarray(hits).view(np.uint8).reshape(-1)
        e = expected.view(np.uint8).reshape(-1)
        differ = int((h.reshape(-1, 16) != e.reshape(-1, 16)).any(axis=1).sum()) if h.size == e.size else -1
        failures += differ != 0
        print(f"RESULT {case} rays={len(expected)} hits={int((expected['prim'] != qbvh16.INVALID_ID).sum())} "
              f"differ={differ}", flush=True)

    for mesh in a.meshes:
        name = os.path.splitext(os.path.basename(mesh))[0]
        for leaves in ("quads", "clusters"):
            f = os.path.join(a.work, f"{name}-{leaves}.qbvh16")
            qbvh16.compile(mesh, f, leaves=leaves)
            scene = qbvh16.Scene(f)
            gpu = qbvh16.cuda.DeviceScene(f)
            uploaded = qbvh16.cuda.DeviceScene.upload(scene)
            for kind in ("camera", "diffuse", "shadow"):
                r = os.path.join(a.work, f"{name}-{leaves}-{kind}.npy")
                subprocess.run([a.program, "rays", f, "-o", r, "--kind", kind, "--count", "200000", "--width", "500",
                                "--height", "400", "-q"], check=True)
                rays = np.load(r)
                any_hit = kind == "shadow"
                expected = scene.trace(rays, any_hit=any_hit)
                case = f"{name} {leaves} {kind}"
                report(f"{case} numpy", gpu.trace(rays, any_hit=any_hit), expected)
                report(f"{case} numpy-uploaded", uploaded.trace(rays, any_hit=any_hit), expected)
                # CuPy: __cuda_array_interface__, hits into the package's own DLPack array.
                device_rays = cupy.asarray(rays)
                hits = gpu.trace(device_rays, any_hit=any_hit)
                cupy.cuda.Device().synchronize()
                report(f"{case} cupy", cupy.asnumpy(cupy.from_dlpack(hits)).view(qbvh16.HIT_DTYPE).reshape(-1),
                       expected)
                # PyTorch on its own stream, into a given `out`.
                stream = torch.cuda.Stream()
                with torch.cuda.stream(stream):
                    t_rays = torch.from_numpy(rays).cuda()
                    t_out = torch.empty((len(rays), 4), dtype=torch.float32, device="cuda")
                stream.synchronize()
                gpu.trace(t_rays, any_hit=any_hit, out=t_out, stream=stream.cuda_stream)
                stream.synchronize()
                report(f"{case} torch-stream-out", t_out.cpu().numpy().view(qbvh16.HIT_DTYPE).reshape(-1), expected)
                # DLPack only, both ways.
                d_out = torch.empty((len(rays), 4), dtype=torch.float32, device="cuda")
                gpu.trace(DlpackOnly(t_rays), any_hit=any_hit, out=DlpackOnly(d_out))
                torch.cuda.synchronize()
                report(f"{case} dlpack", d_out.cpu().numpy().view(qbvh16.HIT_DTYPE).reshape(-1), expected)
            # A wrong shape is refused with a message, not traced.
            try:
                gpu.trace(cupy.zeros((4, 7), dtype=cupy.float32))
                print("RESULT refusal: a (4, 7) device array was traced", flush=True)
                failures += 1
            except ValueError as e:
                print(f"RESULT refusal ok: {e}", flush=True)
    # The package's own speed on the GPU, for comparison with qbvh16_gpu_compare's gpu_mrays on the
    # same file and rays: the events enclose the Python call, so its overhead is counted.
    for file, rays_path, label in a.time:
        gpu = qbvh16.cuda.DeviceScene(file)
        rays = np.load(rays_path)
        any_hit = "shadow" in label
        d_rays = cupy.asarray(rays)
        d_out = cupy.empty((len(rays), 4), dtype=cupy.float32)
        gpu.trace(d_rays, any_hit=any_hit, out=d_out)  # warm-up
        start, stop = cupy.cuda.Event(), cupy.cuda.Event()
        ms = []
        for _ in range(10):
            start.record()
            gpu.trace(d_rays, any_hit=any_hit, out=d_out)
            stop.record()
            stop.synchronize()
            ms.append(cupy.cuda.get_elapsed_time(start, stop))
        median = sorted(ms)[len(ms) // 2]
        print(f"TIMING label={label} rays={len(rays)} python_gpu_ms={median:.3f} python_gpu_mrays={len(rays) / (median * 1e3):.1f}",
              flush=True)
    print(f"python_cuda_check: {'all hits identical' if failures == 0 else f'{failures} cases differ'}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
