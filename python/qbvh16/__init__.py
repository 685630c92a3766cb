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
    "INSTANCE_DTYPE",
    "INSTANCE_HIT_DTYPE",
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
    "link",
    "make_rays",
    "validate",
]

#: A hit: distance ``t`` (+inf on a miss), barycentrics ``u`` and ``v`` of the triangle's second
#: and third corners, and the hit id ``prim`` (:data:`INVALID_ID` on a miss). The records of
#: ``qbvh16 trace``'s hit files, byte for byte.
HIT_DTYPE = np.dtype([("t", "<f4"), ("u", "<f4"), ("v", "<f4"), ("prim", "<u4")])

#: A hit of an instanced scene (format 1.5): :data:`HIT_DTYPE`'s fields, ``prim`` a hit id of
#: the instance's object, and ``instance``, the instance's index (INVALID_ID on a miss). The
#: records of ``qbvh16 trace``'s hit files for such a scene.
INSTANCE_HIT_DTYPE = np.dtype([("t", "<f4"), ("u", "<f4"), ("v", "<f4"), ("prim", "<u4"), ("instance", "<u4")])

#: An instanced scene's instance: the object it places, the application's id for it, and its
#: object-to-world map (3x4, row-major: world = M @ (p, 1)).
INSTANCE_DTYPE = np.dtype([("object", "<u4"), ("user_id", "<u4"), ("to_world", "<f4", (3, 4))])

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
    flatten: bool = False,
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
        "flatten": bool(flatten),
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
    flatten: bool = False,
) -> CompileResult:
    """Compiles a mesh file (OBJ, PLY, OFF, STL, glTF, GLB, Draco), or several placed side by
    side, as ``qbvh16 compile`` does with the same options.

    A glTF that draws a mesh more than once becomes an instanced scene (each mesh compiled
    once, each draw an instance; ``stats["instances"]``), unless ``flatten``.

    ``output``: the file to write (atomically: nothing is left behind on failure); without it
    the bytes are returned. ``threads=0`` uses all cores; the bytes do not depend on it.
    ``leaf_size=0`` takes the mode's default. ``memory_limit``: bytes, or a size such as "12G".
    Raises :class:`CompileError` naming the file and the problem, :class:`WriteError` where the
    output cannot be written, ``ValueError`` for an option out of its range.
    """
    options = _compile_options(mode, nodes, leaves, node_width, leaf_size, threads, sah_bins, subdivide, keep_ids,
                               max_error, max_error_relative, frame, memory_limit, resource_roots, flatten)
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

    @property
    def instanced(self) -> bool:
        """An instanced scene (format 1.5): objects placed by instances. Its hits are
        :data:`INSTANCE_HIT_DTYPE` records, and :meth:`triangles` and :meth:`materials` take the
        hits' instances too."""
        return self._scene.instanced

    @property
    def instance_count(self) -> int:
        """The instances (1 for a one-level file, its own instance 0)."""
        return self._scene.instance_count

    @property
    def object_count(self) -> int:
        return self._scene.object_count

    @property
    def instances(self) -> np.ndarray:
        """An instanced scene's instances, :data:`INSTANCE_DTYPE` records in index order (empty
        for a one-level file)."""
        objects, users, maps = self._scene.instance_records()
        out = np.empty(len(objects), dtype=INSTANCE_DTYPE)
        out["object"], out["user_id"], out["to_world"] = objects, users, maps
        return out

    def trace(self, rays: Any, *, any_hit: bool = False, threads: int = 0, out: Optional[np.ndarray] = None) -> np.ndarray:
        """Traces rays, (N, 8) float32 rows ``ox oy oz tmin dx dy dz tmax`` (other types and
        layouts are converted, which copies), and returns N :data:`HIT_DTYPE` records.

        An instanced scene's hits are :data:`INSTANCE_HIT_DTYPE` records (``out`` of that type).
        ``any_hit``: stop at the first hit found (shadow rays). ``threads=0`` uses all cores;
        the hits do not depend on it. ``out``: a C-contiguous HIT_DTYPE array of N records to
        fill instead of allocating one. The hits are those of ``qbvh16 trace``, to the bit.
        """
        r = _rows(rays, 8, "rays")
        instanced = self._scene.instanced
        dtype = INSTANCE_HIT_DTYPE if instanced else HIT_DTYPE
        if out is None:
            out = np.empty(r.shape[0], dtype=dtype)
        elif out.dtype != dtype or out.shape != (r.shape[0],) or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous {'INSTANCE_' if instanced else ''}HIT_DTYPE array of shape "
                             f"({r.shape[0]},)")
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
            raise ValueError(f"threads must be a non-negative integer, not {threads!r}")
        if instanced:
            self._scene.trace_instances(r, out.view(np.float32).reshape(-1, 5), bool(any_hit), int(threads))
        else:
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

    def triangles(self, ids: Any, instances: Any = None) -> np.ndarray:
        """The world-space corners (N, 3, 3) float64 of each hit id's triangle, as the traversal
        intersected it (the decoded vertices); NaN for a miss or an absent triangle. An
        instanced scene's hit ids are its objects': give the hits' ``instances`` too (or pass
        the hit records themselves as ``ids``), and each triangle is moved by its instance."""
        ids, instances = self._hit_ids(ids, instances)
        if instances is not None:
            return self._scene.world_triangles(instances, ids)
        return self._scene.triangles(ids)

    def materials(self, ids: Any, instances: Any = None) -> np.ndarray:
        """The material id of each hit id, uint32 (0 in a scene of one material; INVALID_ID for
        a miss). An instanced scene's: with the hits' ``instances``, as for :meth:`triangles`."""
        ids, instances = self._hit_ids(ids, instances)
        if instances is not None:
            return self._scene.instance_materials(instances, ids)
        return self._scene.materials(ids)

    def _hit_ids(self, ids: Any, instances: Any) -> "tuple[np.ndarray, Optional[np.ndarray]]":
        """Hit ids and, for an instanced scene, their instances (from INSTANCE_HIT_DTYPE records
        given as ids, or given apart)."""
        if isinstance(ids, np.ndarray) and ids.dtype == INSTANCE_HIT_DTYPE:
            ids, instances = ids["prim"], ids["instance"] if instances is None else instances
        elif isinstance(ids, np.ndarray) and ids.dtype == HIT_DTYPE:
            ids = ids["prim"]
        ids = _ids(ids)
        if not self._scene.instanced:
            return ids, None
        if instances is None:
            raise ValueError("an instanced scene's hit ids need their instances (pass the hits, or instances=)")
        instances = _ids(instances)
        if instances.shape != ids.shape:
            raise ValueError(f"{instances.shape[0]} instances for {ids.shape[0]} hit ids")
        return ids, instances

    def source_triangles(self, ids: Any) -> np.ndarray:
        """The source mesh's triangle index of each hit id (files compiled with keep_ids)."""
        return self._scene.source_triangles(_ids(ids))

    def __repr__(self) -> str:
        i = self.info
        return f"<qbvh16.Scene {self._name!r}: {i['triangles']} triangles, {i['mode']}, {i['bytes_total']} bytes>"


def _transform(value: Any, where: str) -> np.ndarray:
    """A 3x4 object-to-world map from 3x4, 4x4 (last row 0 0 0 1) or 12 numbers."""
    m = np.asarray(value, dtype=np.float64)
    if m.shape == (12,):
        m = m.reshape(3, 4)
    if m.shape == (4, 4):
        if not np.array_equal(m[3], [0, 0, 0, 1]):
            raise ValueError(f"{where}: a 4x4 transform's last row must be 0 0 0 1")
        m = m[:3]
    if m.shape != (3, 4):
        raise ValueError(f"{where}: a transform is 3x4, 4x4 or 12 numbers, not shape {m.shape}")
    return m


def link(
    objects: Sequence[Union[PathLike, bytes]],
    instances: Any,
    output: Optional[PathLike] = None,
    *,
    threads: int = 0,
    names: Optional[Sequence[str]] = None,
) -> Optional[bytes]:
    """Places compiled one-level files (paths or bytes) as instances in one instanced scene,
    as ``qbvh16 link`` does: the objects copied in unchanged, not recompiled.

    ``instances``: a sequence of dicts ``{"object": k, "transform": 3x4 or 4x4 (identity when
    absent), "id": user id (its index when absent)}``, as in a scene description, or an
    :data:`INSTANCE_DTYPE` array (``to_world`` in float32, as stored). Writes ``output``
    atomically (the objects streamed from their files) or returns the bytes. The bytes do not
    depend on ``threads``. ``names``: how the file's metadata (and messages) name the objects
    (default: their paths, or "object K" for bytes). Raises :class:`CompileError` naming the
    object or instance that cannot be linked."""
    if isinstance(instances, np.ndarray) and instances.dtype == INSTANCE_DTYPE:
        objects_of = instances["object"].astype(np.uint32)
        users = instances["user_id"].astype(np.uint32)
        maps = instances["to_world"].astype(np.float64)
    else:
        n = len(instances)
        objects_of = np.empty(n, np.uint32)
        users = np.empty(n, np.uint32)
        maps = np.empty((n, 3, 4), np.float64)
        for i, e in enumerate(instances):
            if not isinstance(e, dict) or "object" not in e:
                raise ValueError(f"instance {i}: expected a dict with an 'object'")
            unknown = set(e) - {"object", "transform", "id"}
            if unknown:
                raise ValueError(f"instance {i}: unknown keys {sorted(unknown)}")
            for key, default in (("object", None), ("id", i)):
                v = e.get(key, default)
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= 0xFFFFFFFF:
                    raise ValueError(f"instance {i}: {key!r} must be an unsigned 32-bit integer, not {v!r}")
            objects_of[i], users[i] = e["object"], e.get("id", i)
            maps[i] = _transform(e["transform"], f"instance {i}") if "transform" in e else np.eye(3, 4)
    sources = [bytes(o) if isinstance(o, (bytes, bytearray, memoryview)) else os.fspath(o) for o in objects]
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValueError(f"threads must be a non-negative integer, not {threads!r}")
    return _core.link(sources, objects_of, np.ascontiguousarray(maps), users, int(threads),
                      None if output is None else os.fspath(output), None if names is None else [str(n) for n in names])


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
