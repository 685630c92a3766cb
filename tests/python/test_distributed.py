"""qbvh16.distributed on a LocalCluster of worker processes: the file is the one-machine build's,
byte for byte, through lost workers and retries, and bad input fails with the compiler's message.

Run by ctest with the rest of tests/python (test `python_package`).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import qbvh16

distributed = pytest.importorskip("distributed", reason="Dask's distributed is the driver's engine")
from distributed import Client, LocalCluster  # noqa: E402
from distributed.diagnostics.plugin import WorkerPlugin  # noqa: E402

from qbvh16.distributed import compile_scene, compile_scene_locally, local_cluster, read_description  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
CLI = os.environ.get("QBVH16_CLI", str(REPO / "build/cli/qbvh16"))
MESHES = Path(os.environ.get("QBVH16_CGAL_DATA", str(REPO / "build/cgal-data/data/meshes")))


@pytest.fixture(scope="module")
def client():
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = Client(cluster)
    yield c
    c.close(timeout=60)
    cluster.close(timeout=60)


@pytest.fixture(scope="module")
def description(tmp_path_factory):
    """Four objects: three meshes to compile (one with options of its own, one subdivided) and
    one compiled already; six instances."""
    work = tmp_path_factory.mktemp("distributed")
    subprocess.run([CLI, "compile", MESHES / "fandisk.off", "-o", work / "fandisk.qbvh16", "-q"], check=True)
    scene = {
        "options": {"mode": "watertight"},
        "objects": [str(MESHES / "bunny00.off"),
                    {"mesh": str(MESHES / "armadillo.off"), "options": {"leaves": "clusters"}},
                    {"mesh": str(MESHES / "elephant.off"), "options": {"subdivide": 1, "mode": "float"}},
                    "fandisk.qbvh16"],
        "instances": [{"object": 0}, {"object": 1, "transform": [[0.005, 0, 0, 0.4], [0, 0.005, 0, 0], [0, 0, 0.005, 0]]},
                      {"object": 2, "transform": [[0.3, 0, 0, -0.4], [0, 0.3, 0, 0], [0, 0, 0.3, 0]], "id": 9},
                      {"object": 3, "transform": [[0.1, 0, 0, 0], [0, 0.1, 0, 0.4], [0, 0, 0.1, 0]]},
                      {"object": 0, "transform": [[0, -1, 0, 0], [1, 0, 0, -0.4], [0, 0, 1, 0]]},
                      {"object": 2, "transform": [[0.2, 0, 0, 0.2], [0, 0.2, 0, 0.3], [0, 0, -0.2, 0.1]]}],
    }
    path = work / "scene.json"
    path.write_text(json.dumps(scene))
    return path


@pytest.fixture(scope="module")
def reference(description):
    return compile_scene_locally(description)


def test_the_one_machine_build_is_the_objects_linked(description, reference):
    """The reference itself: each mesh compiled by the package with its options, then linked."""
    spec = read_description(description)
    objects = [o.source if o.compiled else qbvh16.compile(o.source, **o.options).data for o in spec.objects]
    assert qbvh16.link(objects, spec.instances, names=[o.name for o in spec.objects]) == reference
    scene = qbvh16.Scene.from_bytes(reference)
    assert scene.instanced and scene.object_count == 4 and scene.instance_count == 6
    assert [o["mode"] for o in scene.info["objects"]] == ["watertight", "watertight", "float", "watertight"]
    assert scene.info["metadata"]["objects"] == ["bunny00.off", "armadillo.off", "elephant.off", "fandisk.qbvh16"]
    assert qbvh16.validate(reference)["valid"]


def _temporary_folders():
    import tempfile

    return {p for p in os.listdir(tempfile.gettempdir()) if p.startswith("qbvh16-objects-")}


def test_the_cluster_builds_the_same_bytes(client, description, reference, tmp_path):
    # The LocalCluster's workers are on this machine: the objects come back as files in a
    # temporary folder, removed afterwards; or, asked, through Dask.
    from qbvh16.distributed import _workers_are_here

    assert _workers_are_here(client)
    before = _temporary_folders()
    assert compile_scene(description, client=client) == reference
    assert _temporary_folders() == before
    assert compile_scene(description, client=client, work_dir=False) == reference
    # Objects written to a shared folder and streamed into the file: the same bytes.
    out = tmp_path / "scene.qbvh16"
    assert compile_scene(description, out, client=client, work_dir=tmp_path / "objects") is None
    assert out.read_bytes() == reference
    assert sorted(p.name for p in (tmp_path / "objects").iterdir()) == [
        "00000-bunny00.off.qbvh16", "00001-armadillo.off.qbvh16", "00002-elephant.off.qbvh16"]


def test_an_object_listed_twice_is_compiled_for_each(client, tmp_path):
    """Two objects of one mesh and the same options: two tasks (their keys are their places),
    two objects in the file."""
    spec = tmp_path / "twice.json"
    mesh = str(MESHES / "bunny00.off")
    spec.write_text(json.dumps({"objects": [mesh, mesh], "instances": [{"object": 0}, {"object": 1}]}))
    data = compile_scene(spec, client=client)
    assert data == compile_scene_locally(spec)
    assert qbvh16.Scene.from_bytes(data).object_count == 2


def _worker_settings():
    import dask

    return (os.environ.get("MALLOC_TRIM_THRESHOLD_"), dask.config.get("distributed.worker.profile.enabled"),
            dask.config.get("distributed.scheduler.work-stealing"))


def test_the_default_cluster_is_tuned_and_builds_the_same_bytes(description, reference):
    """compile_scene's own LocalCluster (local_cluster): its workers run without Dask's malloc
    trim setting (which slowed compiles by a fifth) and without the profiler, and build the
    same file."""
    with local_cluster(1) as cluster, Client(cluster) as c:
        assert set(c.run(_worker_settings).values()) == {(None, False, False)}
        assert compile_scene(description, client=c) == reference
    # Dask's defaults, which the driver overrides, still set it (else this test proves nothing).
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as c:
        assert [v[0] for v in c.run(_worker_settings).values()] == ["65536"]


class KillCompiles(WorkerPlugin):
    """Kills the first `count` worker processes that start a compile task, as machines lost in
    the middle of a build: a worker dies if it claims one of the `count` marker files
    (created exclusively, so that two workers starting at once cannot both claim the same
    one); a worker started after them finds them all claimed."""

    def __init__(self, folder, count):
        self.folder, self.count = str(folder), count

    def transition(self, key, start, finish, **kwargs):
        if finish != "executing" or not str(key).startswith("qbvh16-compile"):
            return
        for n in range(self.count):
            try:
                fd = os.open(os.path.join(self.folder, f"killed-{n}"), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                continue
            os.write(fd, str(key).encode())
            os.close(fd)
            os._exit(1)


@pytest.mark.parametrize("lost", [1, 2], ids=["one worker lost", "every worker lost"])
def test_lost_workers_change_nothing(description, reference, tmp_path, lost):
    """One of two workers lost at its first compile; or both, so that for a while the cluster
    has no worker and the tasks wait for any (a build whose tasks named their workers waited
    forever there: Dask does not hand such a task to a worker that joins later)."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as c:
        c.register_plugin(KillCompiles(tmp_path, lost))
        assert compile_scene(description, client=c) == reference
        # The killed workers' nannies start new ones; the build may finish first. A cluster
        # closed while a worker is still starting can wait on it: close once they are back.
        c.wait_for_workers(2, timeout=120)
    killed = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("killed-"))
    assert killed == [f"killed-{n}" for n in range(lost)], f"{killed}: not the workers meant to be lost"


def test_a_bad_mesh_fails_with_its_name(client, tmp_path):
    bad = tmp_path / "broken.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps({"objects": [str(bad)], "instances": [{"object": 0}]}))
    with pytest.raises(qbvh16.CompileError, match="broken.off"):
        compile_scene(spec, client=client, retries=1)
    out = tmp_path / "out.qbvh16"
    r = subprocess.run([sys.executable, "-m", "qbvh16.distributed", str(spec), "-o", str(out), "--local"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "broken.off" in r.stderr and not out.exists()


def test_bad_descriptions_are_refused(tmp_path):
    cases = [
        ('{"objects": ["a.off"]}', 'arrays "objects" and "instances"'),
        ('{"objects": ["a.off"], "instances": [{"object": 3}]}', "instance 0 names no object of the 1"),
        ('{"objects": [{"file": "a.off"}], "instances": [{"object": 0}]}', "object 0: expected"),
        ('{"objects": ["a.off"], "instances": [{"object": 0}], "extra": 1}', "unknown keys"),
        ('{"objects": [{"mesh": "a.off", "options": {"threads": 4}}], "instances": [{"object": 0}]}',
         "'threads' is the worker's"),
        ("[", "not valid JSON"),
    ]
    for text, words in cases:
        path = tmp_path / "scene.json"
        path.write_text(text)
        with pytest.raises(ValueError, match=words):
            read_description(path)
