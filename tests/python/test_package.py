"""The Python package against the qbvh16 program and the spec's reader, on CGAL's meshes.

Run by ctest (test `python_package`) with the package installed in the set-up's virtual
environment; QBVH16_CLI names the program and QBVH16_CGAL_DATA the meshes (both set by
tests/CMakeLists.txt). Every comparison is to the byte: the package must give what the program
gives, file bytes and hits alike.
"""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import qbvh16

REPO = Path(__file__).resolve().parents[2]
CLI = os.environ.get("QBVH16_CLI", str(REPO / "build/cli/qbvh16"))
MESHES = Path(os.environ.get("QBVH16_CGAL_DATA", str(REPO / "build/cgal-data/data/meshes")))

def _load_reader():
    """The repository's qbvh16_reader (the reader written from the spec alone), loaded from its
    file: putting python/ on sys.path would shadow the installed package with its sources (which
    have no _core), for this process and for every process it spawns, Dask's workers included."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("qbvh16_reader", REPO / "python" / "qbvh16_reader.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["qbvh16_reader"] = module
    spec.loader.exec_module(module)
    return module


qbvh16_reader = _load_reader()


def run(*args: str) -> str:
    return subprocess.run([CLI, *map(str, args)], check=True, capture_output=True, text=True).stdout


def read_off(path: Path):
    """An OFF file's vertices (float64, parsed as the importer parses ASCII) and faces."""
    words = [w for line in path.read_text().splitlines() if not line.startswith("#") for w in line.split()]
    assert words[0] == "OFF"
    nv, nf = int(words[1]), int(words[2])
    at = 4
    vertices = np.array([float(w) for w in words[at:at + 3 * nv]]).reshape(nv, 3)
    at += 3 * nv
    faces = []
    for _ in range(nf):
        k = int(words[at])
        faces.append([int(w) for w in words[at + 1:at + 1 + k]])
        at += 1 + k
    return vertices, faces


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("package")


@pytest.fixture(scope="module", params=["quads", "clusters", "float"])
def compiled(request, work):
    """bunny00 compiled by the program in one layout, its ray files, and their hits by the program."""
    layout = request.param
    f = work / f"bunny-{layout}.qbvh16"
    flags = ["--mode", "float"] if layout == "float" else ["--leaves", layout]
    run("compile", MESHES / "bunny00.off", "-o", f, "-q", *flags)
    rays = {}
    for kind in ("camera", "diffuse", "shadow", "edges"):
        r = work / f"{layout}-{kind}.npy"
        run("rays", f, "-o", r, "--kind", kind, "--count", "20000", "--width", "160", "--height", "120", "-q")
        rays[kind] = r
    return layout, flags, f, rays


def test_compile_gives_the_programs_bytes(compiled, work):
    layout, flags, f, _ = compiled
    kwargs = {"mode": "float"} if layout == "float" else {"leaves": layout}
    data, stats = qbvh16.compile(MESHES / "bunny00.off", **kwargs)
    assert data == f.read_bytes()
    assert stats["bytes_total"] == len(data)
    # To a path, the same bytes, and the statistics `--json` prints.
    out = work / f"package-{layout}.qbvh16"
    none, stats2 = qbvh16.compile(MESHES / "bunny00.off", out, **kwargs)
    assert none is None and out.read_bytes() == data
    cli_stats = json.loads(run("compile", MESHES / "bunny00.off", "-o", work / "x.qbvh16", "--json", "-q", *flags))
    for key in ("triangles", "quads", "bytes_total", "bytes_by_section", "mode", "leaf_size", "max_vertex_error"):
        assert stats2[key] == cli_stats[key], key


@pytest.mark.parametrize("kind", ["camera", "diffuse", "shadow", "edges"])
def test_trace_gives_the_programs_hits(compiled, work, kind):
    _, _, f, rays = compiled
    scene = qbvh16.Scene(f)
    r = np.load(rays[kind])
    for any_hit in (False, True):
        out = work / "hits.npy"
        run("trace", f, "--rays", rays[kind], "--out", out, "-q", *(["--any-hit"] if any_hit else []))
        expected = np.load(out)
        hits = scene.trace(r, any_hit=any_hit)
        assert hits.dtype == qbvh16.HIT_DTYPE == expected.dtype
        assert hits.tobytes() == expected.tobytes()
        if not any_hit:
            assert (hits["prim"] != qbvh16.INVALID_ID).sum() > len(r) // 20  # real hits were compared


def test_trace_in_place_and_from_other_layouts(compiled):
    _, _, f, rays = compiled
    scene = qbvh16.Scene.from_bytes(f.read_bytes())
    r = np.load(rays["camera"])
    reference = scene.trace(r)
    out = np.empty(len(r), dtype=qbvh16.HIT_DTYPE)
    assert scene.trace(r, out=out) is out and out.tobytes() == reference.tobytes()
    # Float64 and Fortran-ordered rays are converted (copied); the hits do not change.
    assert scene.trace(np.asfortranarray(r.astype(np.float64))).tobytes() == reference.tobytes()
    # intersect() builds the same rows.
    hits = scene.intersect(r[:, 0:3], r[:, 4:7], r[:, 3], r[:, 7])
    assert hits.tobytes() == reference.tobytes()


def test_the_thread_count_changes_nothing(work):
    f = work / "elephant.qbvh16"
    a, _ = qbvh16.compile(MESHES / "elephant.off", f, threads=1)
    b, _ = qbvh16.compile(MESHES / "elephant.off", threads=3)
    assert b == f.read_bytes()
    scene = qbvh16.Scene(f)
    r = work / "elephant-diffuse.npy"
    run("rays", f, "-o", r, "--kind", "diffuse", "--count", "50000", "-q")
    rays = np.load(r)
    one = scene.trace(rays, threads=1)
    for threads in (2, 5, 0):
        assert scene.trace(rays, threads=threads).tobytes() == one.tobytes()


def python_steps_during(call):
    """How many times another Python thread ran during the middle half of call(): none can while
    the GIL is held. Also returns the call's duration, which must be long enough to tell."""
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())

    ticker = threading.Thread(target=tick)
    ticker.start()
    try:
        time.sleep(0.05)
        start = time.perf_counter()
        call()
        end = time.perf_counter()
    finally:
        stop.set()
        ticker.join()
    quarter = 0.25 * (end - start)
    return sum(start + quarter < t < end - quarter for t in ticks), end - start


def test_trace_compile_and_validate_release_the_gil(work):
    """While one thread traces (compiles, validates), another runs Python code."""
    f = work / "armadillo.qbvh16"
    steps, seconds = python_steps_during(lambda: qbvh16.compile(MESHES / "armadillo.off", f, subdivide=1, threads=1))
    assert seconds > 0.05 and steps > 100, f"compile: {steps} Python steps in the middle half of {seconds:.2f} s"
    scene = qbvh16.Scene(f)
    lo, hi = (np.array(b, dtype=np.float32) for b in scene.bounds)
    n = 1_500_000
    rng = np.random.default_rng(1)
    origins = lo + (hi - lo) * rng.random((n, 3), dtype=np.float32)
    rays = qbvh16.make_rays(origins, rng.standard_normal((n, 3)).astype(np.float32))
    steps, seconds = python_steps_during(lambda: scene.trace(rays, threads=1))
    assert seconds > 0.05 and steps > 100, f"trace: {steps} Python steps in the middle half of {seconds:.2f} s"
    plain = work / "armadillo-plain.qbvh16"
    qbvh16.compile(MESHES / "armadillo.off", plain)
    steps, seconds = python_steps_during(
        lambda: qbvh16.validate(plain, source=MESHES / "armadillo.off", leak_rays=400000))
    assert seconds > 0.05 and steps > 100, f"validate: {steps} Python steps in the middle half of {seconds:.2f} s"


def test_arrays_compile_to_the_files_bytes():
    """An OFF file's arrays compile to the file's own bytes when named as the file is."""
    for mesh in ("bunny00.off", "fandisk.off"):
        vertices, faces = read_off(MESHES / mesh)
        from_file, _ = qbvh16.compile(MESHES / mesh)
        from_arrays, stats = qbvh16.compile_mesh(vertices, np.array(faces), name=mesh)
        assert from_arrays == from_file, mesh
        assert stats["triangles"] == len(faces)


def test_polygons_are_split_as_the_importers_split_them():
    # A grid of convex quads: as (F, 4), as a ragged list, and as the fan triangles they become.
    n = 12
    xs, ys = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    vertices = np.stack([xs.ravel(), ys.ravel(), np.sin(xs.ravel() * 0.7) * np.cos(ys.ravel() * 0.4)], axis=1)
    idx = lambda i, j: i * (n + 1) + j  # noqa: E731
    quads = np.array([[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for i in range(n) for j in range(n)])
    fan = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)
    as_quads, stats = qbvh16.compile_mesh(vertices, quads)
    as_list, _ = qbvh16.compile_mesh(vertices, [list(q) for q in quads])
    as_fan, _ = qbvh16.compile_mesh(vertices, fan)
    assert as_quads == as_list == as_fan
    assert stats["triangles"] == 2 * n * n
    # Mixed sizes: a triangle beside a pentagon.
    five = np.array([[0, 0, 0], [2, 0, 0], [3, 1, 0], [1, 2, 0], [-1, 1, 0], [4, 0, 0]], dtype=np.float64)
    _, mixed = qbvh16.compile_mesh(five, [[0, 1, 2, 3, 4], [1, 5, 2]])
    assert mixed["triangles"] == 3 + 1


def test_materials_are_the_ids_given(work):
    vertices, faces = read_off(MESHES / "bunny00.off")
    faces = np.array(faces)
    # Sparse, large ids in bands across the mesh, so that a leaf may hold several.
    materials = np.array([7, 100, 2**20 + 3, 42])[(vertices[faces[:, 0], 1] * 37).astype(np.int64) % 4]
    for leaves in ("quads", "clusters"):
        data, _ = qbvh16.compile_mesh(vertices, faces, materials, leaves=leaves, keep_ids=True)
        scene = qbvh16.Scene.from_bytes(data)
        ids = np.arange(scene.id_count, dtype=np.uint32)
        source = scene.source_triangles(ids)
        present = source != qbvh16.INVALID_ID
        assert present.sum() == len(faces)
        assert np.array_equal(scene.materials(ids[present]), materials[source[present]]), leaves
        assert scene.materials([qbvh16.INVALID_ID])[0] == qbvh16.INVALID_ID


def test_decoded_triangles_agree_with_the_reader(compiled):
    _, _, f, _ = compiled
    scene = qbvh16.Scene(f)
    spec = qbvh16_reader.read(str(f))
    tris, present = spec.decoded_triangles()
    ids = np.arange(scene.id_count, dtype=np.uint32)
    ours = scene.triangles(ids)
    assert ours.shape == tris.shape
    assert np.array_equal(np.isnan(ours[:, 0, 0]), ~present)
    assert np.array_equal(ours[present], tris[present].astype(np.float64))  # unframed: world = local float
    assert np.array_equal(scene.materials(ids), spec.materials())


def test_info_is_the_programs(compiled):
    _, _, f, _ = compiled
    info = qbvh16.Scene(f).info
    assert info == json.loads(run("info", f, "--json"))
    spec = qbvh16_reader.read(str(f))
    assert info["triangles"] == spec.triangle_count
    assert info["leaves"] == spec.leaf_count
    assert info["mode"] == spec.mode
    assert [s["type"] for s in info["sections"]] == [s.name for s in spec.sections]


def test_validate_is_the_programs(compiled, work):
    _, _, f, _ = compiled
    report = qbvh16.validate(f)
    assert report["valid"] is True
    cli = json.loads(subprocess.run([CLI, "validate", str(f), "--json"], capture_output=True, text=True).stdout)
    assert report == cli
    # With the source mesh: the crack measurement too.
    with_source = qbvh16.validate(f, source=MESHES / "bunny00.off", leak_rays=2000)
    assert with_source["valid"] is True and "cracks" in with_source
    # A damaged copy is reported, not raised.
    data = bytearray(f.read_bytes())
    data[len(data) // 2] ^= 0xFF
    damaged = qbvh16.validate(bytes(data))
    assert damaged["valid"] is False and damaged["failures"]


def test_bad_input_raises_with_the_programs_message(work):
    missing = work / "no-such-mesh.obj"
    out = work / "never.qbvh16"
    with pytest.raises(qbvh16.CompileError, match="no-such-mesh.obj"):
        qbvh16.compile(missing, out)
    assert not out.exists()
    cli = subprocess.run([CLI, "compile", str(missing), "-o", str(out)], capture_output=True, text=True)
    assert cli.returncode == 2 and "no-such-mesh.obj" in cli.stderr
    with pytest.raises(qbvh16.CompileError, match=r"mine: face 1 corner 2: vertex index 9 is out of range"):
        qbvh16.compile_mesh(np.eye(3), [[0, 1, 2], [0, 1, 9]], name="mine")
    with pytest.raises(qbvh16.CompileError, match="non-finite"):
        qbvh16.compile_mesh(np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]]), [[0, 1, 2]])
    with pytest.raises(qbvh16.CompileError, match="vertex index -1"):
        qbvh16.compile_mesh(np.eye(3), [[0, 1, -1]])
    with pytest.raises(qbvh16.CompileError, match="material id -2"):
        qbvh16.compile_mesh(np.eye(3), [[0, 1, 2]], [-2])
    with pytest.raises(ValueError, match="mode 'fast' is not one of watertight, paper, float"):
        qbvh16.compile(MESHES / "bunny00.off", mode="fast")
    with pytest.raises(ValueError, match="not a size"):
        qbvh16.compile(MESHES / "bunny00.off", memory_limit="lots")
    with pytest.raises(ValueError):
        qbvh16.compile(MESHES / "bunny00.off", node_width=9)
    with pytest.raises(qbvh16.WriteError, match="missing-dir"):
        qbvh16.compile(MESHES / "bunny00.off", work / "missing-dir" / "x.qbvh16")
    with pytest.raises(TypeError):
        qbvh16.compile_mesh(np.eye(3), np.array([[0.0, 1.0, 2.0]]))
    # Files that cannot be used.
    with pytest.raises(qbvh16.LoadError, match="nothing.qbvh16"):
        qbvh16.Scene(work / "nothing.qbvh16")
    good = work / "bunny-good.qbvh16"
    qbvh16.compile(MESHES / "bunny00.off", good)
    data = bytearray(good.read_bytes())
    data[100] ^= 0x55
    with pytest.raises(qbvh16.LoadError, match="damaged"):
        qbvh16.Scene.from_bytes(bytes(data), name="damaged")
    assert issubclass(qbvh16.LoadError, qbvh16.Error) and issubclass(qbvh16.CompileError, qbvh16.Error)
    # Rays and ids of the wrong shape or range.
    scene = qbvh16.Scene(good)
    with pytest.raises(ValueError, match=r"\(N, 8\)"):
        scene.trace(np.zeros((4, 7), dtype=np.float32))
    with pytest.raises(ValueError, match="out must be"):
        scene.trace(np.zeros((4, 8), dtype=np.float32), out=np.empty(3, dtype=qbvh16.HIT_DTYPE))
    with pytest.raises(IndexError, match="out of range"):
        scene.triangles([scene.id_count])
    with pytest.raises(ValueError, match="SourceTriangleIds"):
        scene.source_triangles([0])


def read_png(path):
    """The RGB pixels of a PNG written by examples/python/render_gltf.py (8-bit, filter 0)."""
    import struct
    import zlib
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    at, idat, size = 8, b"", None
    while at < len(data):
        n, kind = struct.unpack(">I4s", data[at:at + 8])
        body = data[at + 8:at + 8 + n]
        if kind == b"IHDR":
            size = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        at += 12 + n
    w, h = size
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    assert (rows[:, 0] == 0).all()
    return rows[:, 1:].reshape(h, w, 3)


def test_the_example_renders_a_gltf_by_its_materials(work):
    import trimesh  # noqa: F401  (the example loads the glTF with it; scripts/setup_python.sh installs it)
    gltf, png = work / "fandisk.gltf", work / "fandisk.png"
    subprocess.run([sys.executable, str(REPO / "bench/multi_material_gltf.py"), str(MESHES / "fandisk.off"), str(gltf),
                    "--materials", "8"], check=True, capture_output=True)
    out = subprocess.run([sys.executable, str(REPO / "examples/python/render_gltf.py"), str(gltf), str(png),
                          "--width", "160", "--height", "120"], check=True, capture_output=True, text=True).stdout
    assert "in 8 materials" in out
    image = read_png(png)
    assert image.shape == (120, 160, 3)
    background = image[0, 0]
    covered = (image != background).any(axis=2)
    assert 0.05 < covered.mean() < 0.95
    # Eight materials, eight hues: the brightest channel's pattern tells them apart under shading.
    pixels = image[covered].astype(int)
    hues = {tuple(np.argsort(p)) for p in pixels[pixels.max(axis=1) > 60]}
    assert len(hues) >= 4


def test_ray_sets_are_the_programs(compiled, work):
    _, _, f, rays = compiled
    scene = qbvh16.Scene(f)
    for kind in ("camera", "diffuse", "shadow", "edges"):
        ours = scene.rays(kind, width=160, height=120, count=20000)
        assert ours.dtype == np.float32 and ours.shape[1] == 8
        assert ours.tobytes() == np.load(rays[kind]).tobytes(), kind
    random = scene.rays("random", count=5000, seed=7)
    out = work / "random.npy"
    run("rays", f, "-o", out, "--kind", "random", "--count", "5000", "--seed", "7", "-q")
    assert random.tobytes() == np.load(out).tobytes()
    assert scene.rays("random", count=5000, seed=8).tobytes() != random.tobytes()
    with pytest.raises(ValueError, match="kind 'sideways' is not one of"):
        scene.rays("sideways")
    with pytest.raises(ValueError, match="width"):
        scene.rays("camera", width=0)


@pytest.fixture(scope="module")
def instanced(work):
    """Two objects compiled by the program, linked by the program from a scene description, and
    the same instances as the package's link takes them."""
    objects = [work / "inst-bunny.qbvh16", work / "inst-fandisk.qbvh16"]
    run("compile", MESHES / "bunny00.off", "-o", objects[0], "-q")
    run("compile", MESHES / "fandisk.off", "-o", objects[1], "-q", "--mode", "float")
    instances = [
        {"object": 0},
        {"object": 1, "transform": [[0.2, 0, 0, 0.3], [0, 0.2, 0, 0], [0, 0, 0.2, 0]], "id": 7},
        {"object": 0, "transform": [[0, -0.8, 0, -0.3], [0.8, 0, 0, 0.1], [0, 0, 0.8, 0], [0, 0, 0, 1]]},
        {"object": 1, "transform": [0.1, 0, 0, 0, 0, 0.1, 0, 0.3, 0, 0, -0.1, 0.1]},
    ]
    description = work / "inst.json"
    description.write_text(json.dumps({"objects": [str(o) for o in objects], "instances": instances}))
    scene = work / "inst.qbvh16"
    run("link", description, "-o", scene, "-q")
    return objects, instances, scene


def test_link_gives_the_programs_bytes(instanced, work):
    objects, instances, scene = instanced
    data = qbvh16.link([str(o) for o in objects], instances)
    assert data == scene.read_bytes()
    out = work / "inst-package.qbvh16"
    assert qbvh16.link(objects, instances, out, threads=1) is None
    assert out.read_bytes() == data
    # Objects as bytes: the same file but for their names in the metadata.
    from_bytes = qbvh16.Scene.from_bytes(qbvh16.link([o.read_bytes() for o in objects], instances))
    assert from_bytes.info["objects"] == qbvh16.Scene(scene).info["objects"]
    # The records as an INSTANCE_DTYPE array link the same instances.
    records = qbvh16.Scene(scene).instances
    assert list(records["object"]) == [0, 1, 0, 1] and list(records["user_id"]) == [0, 7, 2, 3]
    assert qbvh16.link([str(o) for o in objects], records) == data
    with pytest.raises(qbvh16.CompileError, match="instance 1 names object 5 of 2"):
        qbvh16.link(objects, [{"object": 0}, {"object": 5}])
    with pytest.raises(qbvh16.CompileError, match="instance 0: its transform is singular"):
        qbvh16.link(objects, [{"object": 0, "transform": np.zeros((3, 4))}])
    with pytest.raises(ValueError, match="last row must be 0 0 0 1"):
        qbvh16.link(objects, [{"object": 0, "transform": np.ones((4, 4))}])


def test_instanced_hits_are_the_programs(instanced, work):
    _, _, scene_file = instanced
    scene = qbvh16.Scene(scene_file)
    assert scene.instanced and scene.instance_count == 4 and scene.object_count == 2
    assert scene.info["mode"] == "instanced"
    for kind, any_hit in (("camera", False), ("diffuse", False), ("shadow", True)):
        rays = scene.rays(kind, width=160, height=120, count=20000)
        r = work / f"inst-{kind}.npy"
        np.save(r, rays)
        out = work / f"inst-{kind}.hits.npy"
        run("trace", scene_file, "--rays", r, "--out", out, "-q", *(["--any-hit"] if any_hit else []))
        want = np.load(out)
        assert want.dtype == qbvh16.INSTANCE_HIT_DTYPE
        hits = scene.trace(rays, any_hit=any_hit, threads=3)
        assert hits.dtype == qbvh16.INSTANCE_HIT_DTYPE
        assert hits.tobytes() == want.tobytes(), kind
    # World triangles through the instances: the hit points lie on them.
    rays = scene.rays("camera", width=80, height=60)
    hits = scene.trace(rays)
    hit = hits["prim"] != qbvh16.INVALID_ID
    assert hit.sum() > 100
    corners = scene.triangles(hits[hit])
    u, v = hits["u"][hit, None].astype(np.float64), hits["v"][hit, None].astype(np.float64)
    on_triangle = (1 - u - v) * corners[:, 0] + u * corners[:, 1] + v * corners[:, 2]
    along_ray = rays[hit, :3].astype(np.float64) + hits["t"][hit, None] * rays[hit, 4:7].astype(np.float64)
    assert np.abs(on_triangle - along_ray).max() < 1e-4
    assert (scene.materials(hits[hit]) == 0).all()
    with pytest.raises(ValueError, match="need their instances"):
        scene.triangles(hits["prim"][hit])
    with pytest.raises(ValueError, match="instanced scene"):
        scene.id_count


def test_gltf_reuse_compiles_to_instances(work):
    """A glTF whose nodes draw one mesh three times: an instanced scene, or one mesh with
    flatten=True; both draw the same triangles."""
    vertices, faces = read_off(MESHES / "bunny00.off")
    positions = vertices.astype("<f4")
    indices = np.array(faces, dtype="<u4").ravel()
    blob = positions.tobytes() + indices.tobytes()
    gltf = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(blob), "uri": "reuse.bin"}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": positions.nbytes},
                        {"buffer": 0, "byteOffset": positions.nbytes, "byteLength": indices.nbytes}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(positions), "type": "VEC3",
                       "min": positions.min(0).tolist(), "max": positions.max(0).tolist()},
                      {"bufferView": 1, "componentType": 5125, "count": len(indices), "type": "SCALAR"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "nodes": [{"mesh": 0}, {"mesh": 0, "translation": [0.3, 0, 0]}, {"mesh": 0, "scale": [0.5, 0.5, 0.5]}],
        "scenes": [{"nodes": [0, 1, 2]}], "scene": 0,
    }
    (work / "reuse.bin").write_bytes(blob)
    path = work / "reuse.gltf"
    path.write_text(json.dumps(gltf))
    data, stats = qbvh16.compile(path)
    flat, flat_stats = qbvh16.compile(path, flatten=True)
    assert stats["instances"] == 3 and stats["objects"] == 1 and "instances" not in flat_stats
    scene, one = qbvh16.Scene.from_bytes(data), qbvh16.Scene.from_bytes(flat)
    assert scene.instanced and not one.instanced
    assert scene.triangle_count == one.triangle_count == 3 * stats["triangles"]
    assert len(data) < len(flat) / 2
