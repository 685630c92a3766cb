"""Compile a scene's objects on a Dask cluster and link them on the client (format 1.5).

A scene description names the objects (meshes to compile, or compiled .qbvh16 files to use as
they are) and places them by instances; see :func:`read_description`. The objects are compiled
by the cluster's workers, one task an object, the largest first and one a worker at a time
(the client hands the next largest to whichever worker finishes); the client then links them
(:func:`qbvh16.link`). The file is byte for byte the one a single machine makes from the same
description (:func:`compile_scene_locally`), whatever the cluster: an object's bytes do not
depend on the threads that compile it, and the link does not depend on the order in which the
objects come back.

    from qbvh16.distributed import compile_scene
    compile_scene("scene.json", "scene.qbvh16")                       # a LocalCluster
    compile_scene("scene.json", "scene.qbvh16", scheduler="tcp://head:8786")

or from a shell: ``python -m qbvh16.distributed scene.json -o scene.qbvh16 [--scheduler ADDR]``.

On a real cluster the workers read the meshes by the paths in the description, so the meshes
must be on a file system the workers share (or at the same paths on each). The compiled objects
come back to the client through Dask, or, with ``work_dir`` (also shared), as files there, which
the client streams into the linked file without holding them in memory. Where every worker is
on this machine (a LocalCluster), they come back as files in a temporary folder by default.

A worker that fails (its process dies, or the compile raises) has its task retried elsewhere:
Dask reschedules the tasks of a lost worker by itself, and ``retries`` more attempts are allowed
for a task that raises. A mesh that cannot be compiled still fails the whole compile after its
attempts, with the compiler's message naming the file.
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import os
import sys
import tempfile
import uuid
from typing import Any, Dict, List, Optional, Sequence, Union

import qbvh16

__all__ = ["ObjectSpec", "SceneSpec", "compile_scene", "compile_scene_locally", "local_cluster", "read_description"]

PathLike = Union[str, "os.PathLike[str]"]


class ObjectSpec:
    """One object of a scene: a mesh to compile with ``options`` (keywords of
    :func:`qbvh16.compile`), or a compiled one-level ``.qbvh16`` file used as it is."""

    __slots__ = ("source", "options")

    def __init__(self, source: PathLike, options: Optional[Dict[str, Any]] = None):
        self.source = os.fspath(source)
        self.options = dict(options or {})
        if "threads" in self.options:
            raise ValueError(f"{self.source}: 'threads' is the worker's to choose (the bytes do not depend on it)")

    @property
    def compiled(self) -> bool:
        return self.source.lower().endswith(".qbvh16")

    @property
    def name(self) -> str:
        """How the linked file's metadata names it: the file's name, without its folder, so that
        the bytes do not depend on where the files are."""
        return os.path.basename(self.source)

    def __repr__(self) -> str:
        return f"ObjectSpec({self.source!r}, {self.options!r})"


class SceneSpec:
    """A scene: its objects and the instances that place them (dicts as :func:`qbvh16.link`
    takes them)."""

    __slots__ = ("objects", "instances")

    def __init__(self, objects: Sequence[ObjectSpec], instances: Sequence[Dict[str, Any]]):
        if not objects:
            raise ValueError("a scene needs at least one object")
        if not instances:
            raise ValueError("a scene needs at least one instance")
        self.objects = list(objects)
        self.instances = list(instances)


def read_description(path: PathLike) -> SceneSpec:
    """Reads a scene description (JSON). Paths are relative to its folder::

        {"options": {"mode": "watertight", "subdivide": 2},          # for every object (optional)
         "objects": ["chair.glb",                                    # a mesh, compiled
                     {"mesh": "table.obj", "options": {"leaves": "clusters"}},
                     "lamp.qbvh16"],                                 # compiled already: as it is
         "instances": [{"object": 0, "transform": [[1,0,0,2],[0,1,0,0],[0,0,1,0]], "id": 7}, ...]}

    Each object's options are the scene's, updated by its own. The instances are those of
    ``qbvh16 link``'s descriptions: "transform" (3x4, 4x4 or 12 numbers) and "id" optional."""
    path = os.fspath(path)
    try:
        with open(path) as f:
            d = json.load(f)
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON: {e}") from None
    if not isinstance(d, dict) or not isinstance(d.get("objects"), list) or not isinstance(d.get("instances"), list):
        raise ValueError(f'{path}: expected an object with arrays "objects" and "instances"')
    unknown = set(d) - {"objects", "instances", "options"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}")
    folder = os.path.dirname(os.path.abspath(path))
    shared = d.get("options", {})
    if not isinstance(shared, dict):
        raise ValueError(f'{path}: "options" is not an object')
    objects = []
    for k, o in enumerate(d["objects"]):
        if isinstance(o, str):
            source, own = o, {}
        elif isinstance(o, dict) and isinstance(o.get("mesh"), str) and set(o) <= {"mesh", "options"}:
            source, own = o["mesh"], o.get("options", {})
            if not isinstance(own, dict):
                raise ValueError(f'{path}: object {k}: "options" is not an object')
        else:
            raise ValueError(f'{path}: object {k}: expected a file name or {{"mesh": file, "options": {{...}}}}')
        options = {**shared, **own}
        objects.append(ObjectSpec(os.path.join(folder, source), options))
    for i, e in enumerate(d["instances"]):
        if not isinstance(e, dict) or not isinstance(e.get("object"), int) or not 0 <= e["object"] < len(objects):
            raise ValueError(f"{path}: instance {i} names no object of the {len(objects)}")
    return SceneSpec(objects, d["instances"])


def _compile_object(source: str, options: Dict[str, Any], work_dir: Optional[str], name: str) -> Union[bytes, str]:
    """A worker's task: the object compiled with all of the worker's threads; its bytes, or the
    path of the file it wrote in work_dir (atomically, so a retried task never sees half a file)."""
    threads = 0
    try:
        from distributed import get_worker

        threads = get_worker().state.nthreads
    except (ImportError, ValueError, AttributeError):
        pass  # not on a Dask worker: all cores
    if work_dir is None:
        data, _ = qbvh16.compile(source, threads=threads, **options)
        return data
    out = os.path.join(work_dir, name)
    qbvh16.compile(source, out, threads=threads, **options)
    return out


def _worker_versions() -> str:
    """What a worker runs: qbvh16's version and format (checked before any compile)."""
    return f"qbvh16 {qbvh16.__version__}, format {qbvh16.FORMAT_VERSION}"


def _check_workers(client: Any) -> None:
    """Every worker must import this qbvh16, of this version: an object compiled by another
    version could have other bytes, and a worker that cannot import it would fail every task."""
    mine = _worker_versions()
    try:
        theirs = client.run(_worker_versions)
    except Exception as e:  # the worker's own exception, e.g. an ImportError
        raise RuntimeError(f"a worker of the cluster cannot run qbvh16 ({type(e).__name__}: {e}); install the "
                           f"same qbvh16 ({mine}) on every worker") from None
    if not theirs:
        raise RuntimeError("the cluster has no workers")
    for worker, version in sorted(theirs.items()):
        if version != mine:
            raise RuntimeError(f"worker {worker} runs {version}, this client {mine}: the objects' bytes could differ")


def _workers_are_here(client: Any) -> bool:
    """Whether every worker listens on a loopback address over TCP: then it is on this machine
    and shares its file system (a LocalCluster's workers are tcp://127.0.0.1:port)."""
    from distributed.comm.addressing import get_address_host, parse_address

    workers = client.nthreads()  # every worker: scheduler_info() may list only some (its n_workers)
    if not workers:
        return False
    for address in workers:
        if parse_address(address)[0] != "tcp":
            return False  # inproc:// (threads of this process: nothing to copy) or other transports
        host = get_address_host(address)
        try:
            if not ipaddress.ip_address(host).is_loopback:
                return False
        except ValueError:  # a host name
            if host != "localhost":
                return False
    return True


def _object_names(spec: SceneSpec) -> List[str]:
    """Unique names for the objects' files in a work folder, and for the linked file's metadata."""
    return [f"{k:05d}-{o.name}" + ("" if o.compiled else ".qbvh16") for k, o in enumerate(spec.objects)]


def _link(spec: SceneSpec, objects: List[Union[bytes, str]], output: Optional[PathLike]) -> Optional[bytes]:
    return qbvh16.link(objects, spec.instances, output, names=[o.name for o in spec.objects])


def _spec(scene: Union[PathLike, SceneSpec]) -> SceneSpec:
    return scene if isinstance(scene, SceneSpec) else read_description(scene)


def compile_scene_locally(scene: Union[PathLike, SceneSpec], output: Optional[PathLike] = None, *,
                          threads: int = 0) -> Optional[bytes]:
    """The same scene compiled on this machine alone, object after object: the reference that
    :func:`compile_scene`'s file equals byte for byte."""
    spec = _spec(scene)
    objects: List[Union[bytes, str]] = []
    for o in spec.objects:
        objects.append(o.source if o.compiled else qbvh16.compile(o.source, threads=threads, **o.options).data)
    return _link(spec, objects, output)


def _size_hint(o: ObjectSpec) -> float:
    """What the compile of an object costs, roughly: its file's size, times 4 a subdivision."""
    try:
        size = os.path.getsize(o.source)
    except OSError:
        return 0.0
    return float(size) * 4.0 ** int(o.options.get("subdivide", 0))


# The LocalCluster's own periodic work, turned down. A compile task is one call into the
# compiler with the GIL released, so none of these watches anything useful while it runs; their
# cost is taken from the compiles, since the client, the scheduler and the workers share the
# machine's cores. Measured on the 2-core machine, a LocalCluster of 2 idle workers used 8% of a
# core with Dask's defaults and 1.4% with these.
_LOCAL_CLUSTER_CONFIG = {
    # The statistical profiler samples each worker's Python stacks every 10 ms.
    "distributed.worker.profile.enabled": False,
    # psutil's readings of CPU, memory and network every 500 ms, for the dashboard (not started).
    "distributed.admin.system-monitor.interval": "5s",
    # The check every 20 ms that the event loop is not blocked (a warning when it is).
    "distributed.admin.tick.interval": "1s",
    # The worker's memory watch (spill, pause, restart past its limit): every second, not every
    # 100 ms; a compile's memory grows over seconds.
    "distributed.worker.memory.monitor-interval": "1s",
    # Stealing balances queues of many tasks; compile_scene hands out one task a worker.
    "distributed.scheduler.work-stealing": False,
    # Dask's nanny starts each worker with MALLOC_TRIM_THRESHOLD_=65536, so that freed memory
    # goes back to the system at once. Setting any malloc threshold turns off glibc's own tuning
    # of the mmap threshold: every allocation above 128 KiB is then a fresh mapping, faulted in
    # and zeroed page by page, at each of a compile's many buffers. Four compiles one after
    # another in one process (CGAL's armadillo, bunny00, refined_elephant, ChineseDragon-10kv at
    # 3.3M-triangle scale, one thread) took 21.7 and 22.8 s with it, 21.0 and 20.0 s without,
    # alternating on the 2-core machine: 14% more page faults, the later compiles the slower.
    # None unsets it.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}


def local_cluster(workers: Optional[int] = None, threads_per_worker: int = 1) -> Any:
    """The LocalCluster :func:`compile_scene` starts when given no cluster: ``workers``
    processes (default: one a core) of ``threads_per_worker`` threads, no dashboard, Dask's
    periodic diagnostics (the workers' profiler, the system monitor, the event-loop tick) off or
    slowed (``_LOCAL_CLUSTER_CONFIG``), and the workers' malloc left to tune itself (below).
    Workers started by hand (``dask worker``) compile as fast when their machine's Dask
    configuration unsets it too (see the README's multi-machine run)."""
    import dask
    from distributed import LocalCluster

    # The nanny also leaves its pre-spawn variables in this process's own environment (it
    # updates os.environ before each spawn), where every later worker inherits them: the value
    # a LocalCluster with Dask's defaults, started earlier in this process, left there is taken
    # back.
    if os.environ.get("MALLOC_TRIM_THRESHOLD_") == "65536":
        del os.environ["MALLOC_TRIM_THRESHOLD_"]
    with dask.config.set(_LOCAL_CLUSTER_CONFIG):
        return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=threads_per_worker,
                            processes=True, dashboard_address=":0")


def compile_scene(
    scene: Union[PathLike, SceneSpec],
    output: Optional[PathLike] = None,
    *,
    client: Any = None,
    scheduler: Optional[str] = None,
    workers: Optional[int] = None,
    threads_per_worker: int = 1,
    work_dir: Union[PathLike, None, bool] = None,
    retries: int = 2,
) -> Optional[bytes]:
    """Compiles the scene's objects on a Dask cluster and links them here.

    The cluster: ``client`` (a ``distributed.Client``), else the scheduler at ``scheduler``
    (e.g. ``"tcp://head:8786"``), else a ``LocalCluster`` of ``workers`` processes (default:
    one a core) of ``threads_per_worker`` threads, started and closed by this call. Each object
    is compiled with its worker's threads. ``work_dir``: a folder the workers and this machine
    share, where the objects are written instead of being sent back (for large scenes); by
    default, where every worker is on this machine (a LocalCluster), a temporary folder,
    removed at the end, else back through Dask; ``False``: back through Dask. ``retries``: more
    attempts for a task that raises; a lost worker's tasks are rescheduled by Dask in any case.
    Writes ``output`` atomically, or returns the bytes."""
    try:
        from distributed import Client
    except ImportError:
        raise ImportError("qbvh16.distributed needs Dask's distributed package: pip install 'qbvh16[distributed]'") from None
    spec = _spec(scene)
    closers = []  # what this call started, closed at the end in this order
    if client is None:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            cluster = local_cluster(workers, threads_per_worker)
            closers.append(cluster.close)
            client = Client(cluster)
        closers.insert(0, client.close)
    try:
        _check_workers(client)
        names = _object_names(spec)
        if work_dir is False:
            work_dir = None
        elif work_dir is None and _workers_are_here(client):
            # A file written and read back through the page cache costs a copy at each end;
            # through Dask an object is pickled, sent and received by this process, which the
            # compiles share the cores with: in a 2-worker build of the 60.5M-triangle scene on
            # the 2-core machine this process used 7.2 s of processor time that way, 3.6 s with
            # a folder.
            temporary = tempfile.TemporaryDirectory(prefix="qbvh16-objects-")
            closers.append(temporary.cleanup)  # after the workers are closed
            work_dir = temporary.name
        folder = None if work_dir is None else os.fspath(work_dir)
        if folder is not None:
            os.makedirs(folder, exist_ok=True)
        # Longest processing time first, kept by this client rather than left to the scheduler:
        # one task a worker at a time (a compile uses all of its worker's threads), and a worker
        # that finishes takes the largest object left. A scheduler alone would hand a worker
        # more than one root task at once (worker-saturation 1.1), so that it could hold two
        # large objects while another idles. The client submits one task a worker, then one for
        # each that finishes; the scheduler gives it to an idle worker, which is the one that
        # finished (or one that joined). No task names its worker: when every worker is lost
        # at once, a task restricted to one of them waits for a worker ("no-worker"), and Dask
        # (2026.11, bulk_schedule_unrunnable_after_adding_worker) hands it to none of those
        # that join later, allow_other_workers or not: the build waited forever (seen in the
        # test of lost workers, and in a CI run's timeout).
        # The results come back as they finish, beside the compiles still running.
        from distributed import as_completed

        order = sorted((k for k, o in enumerate(spec.objects) if not o.compiled),
                       key=lambda k: (-_size_hint(spec.objects[k]), k))
        compiled: Dict[int, Union[bytes, str]] = {}
        index_of: Dict[str, int] = {}
        # Each task's key is its object's place and name and this build's token: an object
        # listed twice is compiled twice (two keys), and a later build on the same client
        # (other arguments: its folder) never meets a key of this one, which the scheduler may
        # still be releasing, or whose result it could hand back.
        build = uuid.uuid4().hex[:12]

        def submit(k: int):
            o = spec.objects[k]
            future = client.submit(_compile_object, o.source, o.options, folder, names[k],
                                   key=f"qbvh16-compile-{names[k]}-{build}", retries=retries, pure=False)
            index_of[future.key] = k
            return future

        pending = list(order)
        workers = max(1, len(client.nthreads()))
        running = as_completed([submit(pending.pop(0)) for _ in range(min(workers, len(pending)))])
        for future in running:
            # The worker's next object first, then its result: fetching 300 MB through Dask
            # takes seconds, which the worker would otherwise spend idle (measured: 2.5 s an
            # object at 22.8M triangles).
            if pending:
                running.add(submit(pending.pop(0)))
            compiled[index_of[future.key]] = future.result()
            future.release()
        objects = [o.source if o.compiled else compiled[k] for k, o in enumerate(spec.objects)]
        return _link(spec, objects, output)
    finally:
        for close in closers:
            close()


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m qbvh16.distributed",
                                description="Compile a scene description's objects on a Dask cluster and link them.")
    p.add_argument("scene", help="scene description (.json)")
    p.add_argument("-o", "--output", required=True, help="the instanced .qbvh16 file")
    p.add_argument("--scheduler", help="a Dask scheduler's address (default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, help="LocalCluster: worker processes (default: one a core)")
    p.add_argument("--threads-per-worker", type=int, default=1, help="LocalCluster: threads a worker (default 1)")
    p.add_argument("--work-dir", help="a shared folder for the compiled objects (default: a temporary folder where every "
                        "worker is on this machine, else sent back through Dask)")
    p.add_argument("--retries", type=int, default=2, help="more attempts for a compile that raises (default 2)")
    p.add_argument("--local", action="store_true", help="no cluster: compile here, object after object")
    a = p.parse_args(argv)
    try:
        if a.local:
            compile_scene_locally(a.scene, a.output)
        else:
            compile_scene(a.scene, a.output, scheduler=a.scheduler, workers=a.workers,
                          threads_per_worker=a.threads_per_worker, work_dir=a.work_dir, retries=a.retries)
    except (ValueError, qbvh16.Error) as e:
        print(f"qbvh16.distributed: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
