"""qbvh16.cuda: the CUDA runtime, where the package was built with it.

    pip install . -C cmake.define.QBVH16_CUDA=ON

    import qbvh16.cuda
    gpu = qbvh16.cuda.DeviceScene("scene.qbvh16")   # or DeviceScene.upload(qbvh16.Scene(...))
    hits = gpu.trace(rays)                           # NumPy in, NumPy out (copies, synchronous)
    hits = gpu.trace(device_rays)                    # CuPy, PyTorch, Numba, JAX: stays on the GPU

Device arrays are read in place through ``__cuda_array_interface__`` (CuPy, PyTorch, Numba) or
DLPack (``__dlpack__``: JAX and the others), as (N, 8) float32 C-contiguous rows. Their hits are
written to ``out`` (a device array of (N, 4) float32, whose fourth column holds ``prim``'s bits:
view it as uint32) or to a new one, returned as a DLPack array (``cupy.from_dlpack(hits)``,
``torch.from_dlpack(hits)``). A device trace is asynchronous on ``stream`` (a CUDA stream handle
as an integer; 0, the legacy default stream, unless given), as a CUDA library call is: read the
hits after synchronizing that stream. The hits are the CPU runtime's, to the bit.
"""

from __future__ import annotations

import os
from typing import Any, Optional

import numpy as np

from . import HIT_DTYPE, INSTANCE_HIT_DTYPE, Scene, _core, _rows

if not _core.HAVE_CUDA:
    raise ImportError("qbvh16 was built without the CUDA runtime: pip install . -C cmake.define.QBVH16_CUDA=ON")

__all__ = ["DeviceScene"]


def _device_rows(array: Any, columns: int, what: str) -> "tuple[int, int]":
    """The device pointer and row count of an (N, columns) float32 C-contiguous device array,
    from its __cuda_array_interface__ or its DLPack capsule."""
    if hasattr(array, "__cuda_array_interface__"):
        cai = array.__cuda_array_interface__
        shape, typestr, strides = tuple(cai["shape"]), cai["typestr"], cai.get("strides")
        if len(shape) != 2 or shape[1] != columns or np.dtype(typestr) != np.float32:
            raise ValueError(f"{what} must be an (N, {columns}) float32 device array; got shape {shape}, type {typestr}")
        if strides is not None and tuple(strides) != (4 * columns, 4):
            raise ValueError(f"{what} must be C-contiguous")
        return int(cai["data"][0]), shape[0]
    try:
        pointer, rows, cols = _core.dlpack_rows(array)
    except TypeError:
        raise ValueError(f"{what} must be an (N, {columns}) float32 C-contiguous device array") from None
    if cols != columns:
        raise ValueError(f"{what} must be an (N, {columns}) float32 device array; got {cols} columns")
    return pointer, rows


class DeviceScene:
    """A .qbvh16 file in GPU memory (one allocation: the file as it is), traced by the same
    traversal code as the CPU runtime."""

    __slots__ = ("_scene",)

    def __init__(self, path: "str | os.PathLike[str]"):
        """Memory-maps the file, checks it there and uploads it in chunks (no host copy)."""
        self._scene = _core.DeviceScene.load(os.fspath(path))

    @classmethod
    def upload(cls, scene: Scene) -> "DeviceScene":
        """A scene the CPU runtime has loaded, copied to the GPU as it is."""
        self = cls.__new__(cls)
        self._scene = _core.DeviceScene.upload(scene._scene)
        return self

    @property
    def device_bytes(self) -> int:
        return self._scene.device_bytes

    @property
    def instanced(self) -> bool:
        """An instanced scene (format 1.5): its hits are :data:`INSTANCE_HIT_DTYPE` records
        (device arrays: five 4-byte columns, the fifth the instance's index)."""
        return self._scene.instanced

    def trace(self, rays: Any, *, any_hit: bool = False, out: Any = None, stream: int = 0) -> Any:
        """Traces (N, 8) float32 rays. NumPy (or any host array): returns N HIT_DTYPE records,
        as :meth:`qbvh16.Scene.trace` does. A device array: hits on the device (see the module's
        notes), asynchronous on ``stream``."""
        on_device = hasattr(rays, "__cuda_array_interface__") or (
            hasattr(rays, "__dlpack_device__") and rays.__dlpack_device__()[0] != 1)  # 1: kDLCPU
        instanced = self._scene.instanced
        dtype, columns = (INSTANCE_HIT_DTYPE, 5) if instanced else (HIT_DTYPE, 4)
        if not on_device:
            r = _rows(rays, 8, "rays")
            hits = np.empty(r.shape[0], dtype=dtype) if out is None else out
            if hits.dtype != dtype or hits.shape != (r.shape[0],) or not hits.flags.c_contiguous:
                raise ValueError(f"out must be a C-contiguous {'INSTANCE_' if instanced else ''}HIT_DTYPE array "
                                 f"of shape ({r.shape[0]},)")
            rows = hits.view(np.float32).reshape(-1, columns)
            if instanced:
                self._scene.trace_instances_host(r, rows, bool(any_hit))
            else:
                self._scene.trace_host(r, rows, bool(any_hit))
            return hits
        ray_pointer, n = _device_rows(rays, 8, "rays")
        hits = _core.device_hits(n, columns) if out is None else out
        hit_pointer, m = _device_rows(hits, columns, "out")
        if m != n:
            raise ValueError(f"out has {m} rows for {n} rays")
        if instanced:
            self._scene.trace_instances_pointers(ray_pointer, hit_pointer, n, bool(any_hit), int(stream))
        else:
            self._scene.trace_pointers(ray_pointer, hit_pointer, n, bool(any_hit), int(stream))
        return hits

