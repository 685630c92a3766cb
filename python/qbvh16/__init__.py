"""qbvh16: compile meshes into compressed BVH files, trace rays against them, validate them.

The compiler, the CPU runtime and the validator of the ``qbvh16`` program, from NumPy::

    import numpy as np, qbvh16

    qbvh16.compile("bunny.off", "bunny.qbvh16")             # or compile_mesh(vertices, faces)
    scene = qbvh16.Scene("bunny.qbvh16")
    hits = scene.trace(rays)                                 # rays: (N, 8) float32
    hits["t"], hits["prim"]                                  # a structured array, HIT_DTYPE
    qbvh16.validate("bunny.qbvh16")["valid"]

Everything gives what the program gives for the same input and options: the same file bytes,
the same hits to the bit, the same messages (as exceptions: :class:`Error` and below). Long calls
(compile, trace, validate) release the GIL, so threads of the caller run beside them.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _core
from ._core import (
    FORMAT_VERSION,
    HAVE_CUDA,
    INVALID_ID,
    CompileError,
    CudaError,
    Error,
    LoadError,
    WriteError,
)

__version__ = "1.0.0"

__all__ = [
    "FORMAT_VERSION",
    "HAVE_CUDA",
    "HIT_DTYPE",
    "INVALID_ID",
    "CompileError",
    "CompileResult",
    "CudaError",
    "Error",
    "LoadError",
    "Scene",
    "WriteError",
    "compile",
    "compile_mesh",
    "make_rays",
    "validate",
]

#: A hit: distance ``t`` (+inf on a miss), barycentrics ``u`` and ``v`` of the triangle's second
#: and third corners, and the hit id ``prim`` (:data:`INVALID_ID` on a miss). The records of
#: ``qbvh16 trace``'s hit files, byte for byte.
HIT_DTYPE = np.dtype([("t", "<f4"), ("u", "<f4"), ("v", "<f4"), ("prim", "<u4")])

PathLike = Union[str, "os.PathLike[str]"]


class CompileResult(NamedTuple):
    """What a compile gives: the file's bytes (None when it was written to ``output``) and the
    statistics ``qbvh16 compile --json`` prints (sizes by section, quads, timings by stage)."""

    data: Optional[bytes]
    stats: Dict[str, Any]


def _compile_options(
    mode: str,
    nodes: str,
    leaves: str,
    node_width: int,
    leaf_size: int,
    threads: int,
    sah_bins: int,
    subdivide: int,
    keep_ids: bool,
    max_error: Optional[float],
    max_error_relative: Optional[float],
    frame: str,
    memory_limit: Union[int, str, None],
    resource_roots: Sequence[PathLike],
) -> Dict[str, Any]:
    def count(name: str, value: int, low: int, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"{name} must be an integer, not {type(value).__name__}")
        if not low <= value <= high:
            raise ValueError(f"{name} {value} is outside {low}..{high}")
        return int(value)

    options: Dict[str, Any] = {
        "mode": mode,
        "nodes": nodes,
        "leaves": leaves,
        "frame": frame,
        # The program's ranges (`qbvh16 compile --help`).
        "node_width": count("node_width", node_width, 2, 8),
        "leaf_size": count("leaf_size", leaf_size, 0, 32),
        "threads": count("threads", threads, 0, 4096),
        "sah_bins": count("sah_bins", sah_bins, 0, 4096),
        "subdivide": count("subdivide", subdivide, 0, 10),
        "keep_ids": bool(keep_ids),
        "resource_roots": [os.fspath(r) for r in resource_roots],
    }
    for name, value in (("max_error", max_error), ("max_error_relative", max_error_relative)):
        if value is not None:
            if not float(value) > 0:
                raise ValueError(f"{name} must be positive, not {value}")
            options[name] = float(value)
    if memory_limit is not None:
        options["memory_limit"] = str(memory_limit)
    return options


def compile(
    source: Union[PathLike, Sequence[PathLike]],
    output: Optional[PathLike] = None,
    *,
    mode: str = "watertight",
    nodes: str = "auto",
    leaves: str = "quads",
    node_width: int = 8,
    leaf_size: int = 0,
    threads: int = 0,
    sah_bins: int = 32,
    subdivide: int = 0,
    keep_ids: bool = False,
    max_error: Optional[float] = None,
    max_error_relative: Optional[float] = None,
    frame: str = "auto",
    memory_limit: Union[int, str, None] = None,
    resource_roots: Sequence[PathLike] = (),
) -> CompileResult:
    """Compiles a mesh file (OBJ, PLY, OFF, STL, glTF, GLB, Draco), or several placed side by
    side, as ``qbvh16 compile`` does with the same options.

    ``output``: the file to write (atomically: nothing is left behind on failure); without it
    the bytes are returned. ``threads=0`` uses all cores; the bytes do not depend on it.
    ``leaf_size=0`` takes the mode's default. ``memory_limit``: bytes, or a size such as "12G".
    Raises :class:`CompileError` naming the file and the problem, :class:`WriteError` where the
    output cannot be written, ``ValueError`` for an option out of its range.
    """
    options = _compile_options(mode, nodes, leaves, node_width, leaf_size, threads, sah_bins, subdivide, keep_ids,
                               max_error, max_error_relative, frame, memory_limit, resource_roots)
    if isinstance(source, (str, os.PathLike)):
        inputs = [os.fspath(source)]
    else:
        inputs = [os.fspath(s) for s in source]
        if not inputs:
            raise ValueError("compile: no input files")
    options["source_name"] = os.path.basename(inputs[0])
    data, report = _core.compile_files(inputs, options, None if output is None else os.fspath(output))
    stats = json.loads(report)
    stats["input"] = inputs[0] if len(inputs) == 1 else inputs
    if output is not None:
        stats["output"] = os.fspath(output)
    return CompileResult(data, stats)


def _faces(faces: Any) -> "tuple[np.ndarray, Optional[np.ndarray]]":
    """Face corners as one int64 run, and the corners per face (None: all triangles)."""
    if isinstance(faces, np.ndarray) or (isinstance(faces, Sequence) and faces and not _is_ragged(faces)):
        array = np.asarray(faces)
        if array.ndim != 2 or array.shape[1] < 3:
            raise ValueError(f"faces must be (F, 3) or (F, K) with K >= 3, or a list of polygons; got shape {array.shape}")
        if array.dtype.kind not in "iu":
            raise TypeError(f"faces must hold integer vertex indices, not {array.dtype}")
        indices = np.ascontiguousarray(array, dtype=np.int64).reshape(-1)
        sizes = None if array.shape[1] == 3 else np.full(array.shape[0], array.shape[1], dtype=np.int64)
        return indices, sizes
    polygons = [np.asarray(f) for f in faces]
    for i, f in enumerate(polygons):
        if f.ndim != 1 or (f.size and f.dtype.kind not in "iu"):
            raise TypeError(f"face {i} must be a sequence of integer vertex indices")
    sizes = np.array([f.size for f in polygons], dtype=np.int64)
    indices = np.concatenate(polygons).astype(np.int64) if polygons else np.zeros(0, dtype=np.int64)
    return np.ascontiguousarray(indices), sizes


def _is_ragged(faces: Sequence[Any]) -> bool:
    first = len(faces[0]) if isinstance(faces[0], Sequence) or isinstance(faces[0], np.ndarray) else -1
    return any(len(f) != first for f in faces)


def compile_mesh(
    vertices: Any,
    faces: Any,
    materials: Any = None,
    output: Optional[PathLike] = None,
    *,
    name: str = "<arrays>",
    mode: str = "watertight",
    nodes: str = "auto",
    leaves: str = "quads",
    node_width: int = 8,
    leaf_size: int = 0,
    threads: int = 0,
    sah_bins: int = 32,
    subdivide: int = 0,
    keep_ids: bool = False,
    max_error: Optional[float] = None,
    max_error_relative: Optional[float] = None,
    frame: str = "auto",
    memory_limit: Union[int, str, None] = None,
) -> CompileResult:
    """Compiles a mesh given as arrays, checked and welded as a file's would be.

    ``vertices``: (V, 3) coordinates (any float type; kept as float64). ``faces``: (F, 3)
    triangles, (F, K) polygons of K corners, or a list of polygons of any sizes (split into
    triangles as the file importers split them). ``materials``: one integer id per face, kept
    as given (a hit's material is the id passed here). ``name`` names the mesh in messages and
    in the file's metadata. The other options, the result and the errors are :func:`compile`'s.
    """
    options = _compile_options(mode, nodes, leaves, node_width, leaf_size, threads, sah_bins, subdivide, keep_ids,
                               max_error, max_error_relative, frame, memory_limit, ())
    options["source_name"] = name
    positions = np.asarray(vertices)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"vertices must be (V, 3); got shape {positions.shape}")
    if positions.dtype.kind not in "fiu":
        raise TypeError(f"vertices must be numbers, not {positions.dtype}")
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    indices, sizes = _faces(faces)
    ids = None
    if materials is not None:
        ids = np.asarray(materials)
        if ids.ndim != 1 or (ids.size and ids.dtype.kind not in "iu"):
            raise TypeError("materials must be one integer id per face")
        ids = np.ascontiguousarray(ids, dtype=np.int64)
    data, report = _core.compile_arrays(positions, indices, sizes, ids, options,
                                        None if output is None else os.fspath(output), name)
    stats = json.loads(report)
    stats["input"] = name
    if output is not None:
        stats["output"] = os.fspath(output)
    return CompileResult(data, stats)


def _rows(array: Any, columns: int, what: str) -> np.ndarray:
    a = np.asarray(array)
    if a.ndim == 1 and a.shape[0] == columns:
        a = a.reshape(1, columns)
    if a.ndim != 2 or a.shape[1] != columns:
        raise ValueError(f"{what} must be an (N, {columns}) array; got shape {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float32)


def _ids(ids: Any) -> np.ndarray:
    a = np.asarray(ids)
    if a.dtype.kind not in "iu":
        raise TypeError(f"hit ids must be integers, not {a.dtype}")
    if a.size and a.dtype.kind == "i" and a.min() < 0:
        raise IndexError("hit ids must not be negative")
    return np.ascontiguousarray(a.reshape(-1), dtype=np.uint32)


def make_rays(origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf) -> np.ndarray:
    """The (N, 8) float32 rows ``ox oy oz tmin dx dy dz tmax`` from (N, 3) origins and
    directions (either may be one (3,) row for all) and scalar or (N,) ``tmin``/``tmax``."""
    o = np.atleast_2d(np.asarray(origins, dtype=np.float32))
    d = np.atleast_2d(np.asarray(directions, dtype=np.float32))
    if o.shape[-1] != 3 or d.shape[-1] != 3 or o.ndim != 2 or d.ndim != 2:
        raise ValueError(f"origins and directions must be (N, 3); got {o.shape} and {d.shape}")
    n = max(o.shape[0], d.shape[0])
    rays = np.empty((n, 8), dtype=np.float32)
    rays[:, 0:3] = o
    rays[:, 3] = tmin
    rays[:, 4:7] = d
    rays[:, 7] = tmax
    return rays


class Scene:
    """A loaded .qbvh16 file, checked before use (as the CPU runtime loads it) and immutable:
    any number of threads may trace it at once. Its memory is the file's size."""

    __slots__ = ("_scene", "_name", "_info")

    def __init__(self, path: PathLike):
        """Loads a file; raises :class:`LoadError` naming it and the first problem found."""
        self._name = os.fspath(path)
        self._scene = _core.Scene.load(self._name)
        self._info: Optional[Dict[str, Any]] = None

    @classmethod
    def from_bytes(cls, data: Union[bytes, bytearray, memoryview], name: str = "<bytes>") -> "Scene":
        """A scene from a file's bytes (a copy is kept); ``name`` is used in messages."""
        self = cls.__new__(cls)
        self._name = name
        self._scene = _core.Scene.from_bytes(bytes(data), name)
        self._info = None
        return self

    @property
    def info(self) -> Dict[str, Any]:
        """What ``qbvh16 info --json`` prints: version, mode, sizes, sections, metadata."""
        if self._info is None:
            self._info = json.loads(self._scene.info_json(self._name))
        return self._info

    @property
    def triangle_count(self) -> int:
        return self._scene.triangle_count

    @property
    def id_count(self) -> int:
        """The hit ids the scene can return (``prim`` values are below this or a miss)."""
        return self._scene.id_count

    @property
    def bounds(self) -> "tuple[tuple[float, float, float], tuple[float, float, float]]":
        """The scene's box, (min, max), in world space."""
        return self._scene.bounds

    @property
    def memory_bytes(self) -> int:
        """What the loaded scene holds in memory: the file, which the traversal walks as it is."""
        return self._scene.memory_bytes

    @property
    def file_size(self) -> int:
        return self._scene.file_size

    def trace(self, rays: Any, *, any_hit: bool = False, threads: int = 0, out: Optional[np.ndarray] = None) -> np.ndarray:
        """Traces rays, (N, 8) float32 rows ``ox oy oz tmin dx dy dz tmax`` (other types and
        layouts are converted, which copies), and returns N :data:`HIT_DTYPE` records.

        ``any_hit``: stop at the first hit found (shadow rays). ``threads=0`` uses all cores;
        the hits do not depend on it. ``out``: a C-contiguous HIT_DTYPE array of N records to
        fill instead of allocating one. The hits are those of ``qbvh16 trace``, to the bit.
        """
        r = _rows(rays, 8, "rays")
        if out is None:
            out = np.empty(r.shape[0], dtype=HIT_DTYPE)
        elif out.dtype != HIT_DTYPE or out.shape != (r.shape[0],) or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous HIT_DTYPE array of shape ({r.shape[0]},)")
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
            raise ValueError(f"threads must be a non-negative integer, not {threads!r}")
        self._scene.trace(r, out.view(np.float32).reshape(-1, 4), bool(any_hit), int(threads))
        return out

    def intersect(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf, *,
                  any_hit: bool = False, threads: int = 0) -> np.ndarray:
        """:meth:`trace` of the rays :func:`make_rays` builds from origins and directions."""
        return self.trace(make_rays(origins, directions, tmin, tmax), any_hit=any_hit, threads=threads)

    def rays(self, kind: str = "camera", *, width: int = 1024, height: int = 768, count: int = 1000000,
             seed: int = 1) -> np.ndarray:
        """The ray sets of ``qbvh16 rays`` for this scene, (N, 8) float32, the same to the bit:
        ``camera`` (width x height, one a pixel, rows from the top), ``random`` (count rays
        through the scene's box), ``diffuse`` and ``shadow`` (count bounce or light rays from
        the camera rays' hits), ``edges`` (count rays aimed at vertices and edge midpoints).
        The same seed gives the same rays on every machine."""
        for name, value, high in (("width", width, 1 << 15), ("height", height, 1 << 15)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= high:
                raise ValueError(f"{name} must be an integer in 1..{high}, not {value!r}")
        for name, value in (("count", count), ("seed", seed)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, not {value!r}")
        return self._scene.rays(kind, int(width), int(height), int(count), int(seed))

    def triangles(self, ids: Any) -> np.ndarray:
        """The world-space corners (N, 3, 3) float64 of each hit id's triangle, as the traversal
        intersected it (the decoded vertices); NaN for a miss or an absent triangle."""
        return self._scene.triangles(_ids(ids))

    def materials(self, ids: Any) -> np.ndarray:
        """The material id of each hit id, uint32 (0 in a scene of one material; INVALID_ID for
        a miss)."""
        return self._scene.materials(_ids(ids))

    def source_triangles(self, ids: Any) -> np.ndarray:
        """The source mesh's triangle index of each hit id (files compiled with keep_ids)."""
        return self._scene.source_triangles(_ids(ids))

    def __repr__(self) -> str:
        i = self.info
        return f"<qbvh16.Scene {self._name!r}: {i['triangles']} triangles, {i['mode']}, {i['bytes_total']} bytes>"


def validate(
    file: Union[PathLike, bytes],
    *,
    source: Optional[PathLike] = None,
    leak_rays: int = 100000,
    resource_roots: Sequence[PathLike] = (),
) -> Dict[str, Any]:
    """Checks a file as ``qbvh16 validate --json`` does and returns its report: ``valid``,
    ``usable``, ``failures`` and what was checked. With ``source`` (the mesh the file was
    compiled from), also the cracks: gaps at shared vertices and ``leak_rays`` rays aimed at
    shared edges and vertices. A damaged file is a report, not an exception; a source mesh
    that cannot be read raises :class:`CompileError`."""
    if isinstance(file, (bytes, bytearray, memoryview)):
        if source is not None:
            raise ValueError("validate: a source mesh needs the file as a path")
        return json.loads(_core.validate_bytes(bytes(file), "<bytes>"))
    if isinstance(leak_rays, bool) or not isinstance(leak_rays, (int, np.integer)) or leak_rays < 0:
        raise ValueError(f"leak_rays must be a non-negative integer, not {leak_rays!r}")
    return json.loads(_core.validate_file(os.fspath(file), None if source is None else os.fspath(source),
                                          int(leak_rays), [os.fspath(r) for r in resource_roots]))
