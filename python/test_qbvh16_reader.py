"""Tests of python/qbvh16_reader.py against the shared vectors of spec/vectors/.

Run from python/:  /usr/bin/python3 -m unittest -v test_qbvh16_reader

Also a helper for spec/vectors/regenerate.sh:
    python3 python/test_qbvh16_reader.py --make-rays FILE.qbvh16 OUT.rays.npy
"""

import glob
import json
import os
import random
import struct
import subprocess
import sys
import tempfile
import unittest
import zlib

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import qbvh16_reader as q  # noqa: E402

VECTORS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "spec", "vectors")
VECTOR_FILES = sorted(glob.glob(os.path.join(VECTORS, "*.qbvh16")))
WIDE_VECTOR_FILES = [p for p in VECTOR_FILES if ".wide-nodes" in os.path.basename(p)]
CLUSTER_VECTOR_FILES = [p for p in VECTOR_FILES if ".clusters" in os.path.basename(p)]
# Instanced scenes (1.5), linked from other vectors by regenerate.sh; the rest are one-level files
INSTANCED_VECTOR_FILES = [p for p in VECTOR_FILES if ".instances" in os.path.basename(p)]
ONE_LEVEL_VECTOR_FILES = [p for p in VECTOR_FILES if p not in INSTANCED_VECTOR_FILES]
REPOSITORY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
HIT_DTYPE = np.dtype([("t", "<f4"), ("u", "<f4"), ("v", "<f4"), ("prim", "<u4")])  # §14
INSTANCE_HIT_DTYPE = np.dtype(HIT_DTYPE.descr + [("instance", "<u4")])  # §14, instanced (1.5)


def read_bytes(path):
    with open(path, "rb") as fh:
        return fh.read()


def vector_bytes(name):
    return read_bytes(os.path.join(VECTORS, name))


def read_json(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def vector_name(path):
    return os.path.basename(path)[:-len(".qbvh16")]


def cluster_recipes():
    """{name: (source, options)} of the clustered vectors, from their lines in regenerate.sh
    (`compile NAME SOURCE OPTIONS...`, one line each)."""
    recipes = {}
    with open(os.path.join(VECTORS, "regenerate.sh"), encoding="utf-8") as fh:
        for line in fh:
            words = line.split()
            if len(words) > 3 and words[0] == "compile" and ".clusters" in words[1]:
                recipes[words[1]] = (words[2], words[3:])
    return recipes


def reference_cli():
    """The C++ reference tool, to compile twins and to ask its reader: $QBVH16_CLI, else
    build/cli/qbvh16 of this tree; None where neither is there (those tests are skipped)."""
    for path in (os.environ.get("QBVH16_CLI"), os.path.join(REPOSITORY, "build", "cli", "qbvh16")):
        if path and os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    return None


def compile_vector(cli, source, options, out):
    subprocess.run([cli, "-q", "compile", os.path.join(VECTORS, "src", source), "-o", out, *options],
                   check=True, capture_output=True)


def load_hits(path):
    """A §14 hit file: one-level records (t, u, v, prim) or, from an instanced scene (1.5), the
    same with the instance field; the dtype tells them apart, any other is refused."""
    hits = np.load(path)
    if hits.dtype not in (HIT_DTYPE, INSTANCE_HIT_DTYPE) or hits.ndim != 1:
        raise ValueError(f"{path}: not a qbvh16 hit file (dtype {hits.dtype}, shape {hits.shape})")
    return hits


def cpp_accepts(cli, data):
    """Whether the C++ reader (`qbvh16 info`) accepts the file `data`."""
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "file.qbvh16")
        with open(path, "wb") as fh:
            fh.write(data)
        return subprocess.run([cli, "info", path], capture_output=True).returncode == 0


# ----------------------------------------------------------------------------------------------
# Rays aimed at every decoded triangle, and a float32 re-implementation of the §8.2/§8.3 test

def aimed_rays(f):
    """float32 (N, 8) rays, one per present hit id, from outside along the triangle's normal
    towards its centroid (t = 1 at the centroid); and the aimed hit ids. For an instanced
    scene (1.5), aimed_instance_rays: the aims are then (instance, hit id) rows."""
    if f.instanced:
        rays, aims, _ = aimed_instance_rays(f)
        return rays, aims
    tris, present = f.decoded_triangles()
    ids = np.nonzero(present)[0]
    t = f.world_points(tris[ids])  # rays are world rays (§7.6: a framed file stores local ones)
    centroid = t.mean(axis=1)
    normal = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    diag = float(np.linalg.norm(np.subtract(f.scene_max, f.scene_min)))
    # Alternate the preferred side, so both windings of the two-sided test are exercised;
    # take the other side where another triangle would be hit first (closed meshes).
    preferred = np.where(ids % 2 == 0, 1.0, -1.0)
    rays = None
    for side in (preferred, -preferred):
        origin = (centroid + side[:, None] * normal * diag).astype(np.float32)
        direction = (centroid - origin.astype(np.float64)).astype(np.float32)
        r = np.zeros((len(ids), 8), np.float32)
        r[:, 0:3], r[:, 3], r[:, 4:7], r[:, 7] = origin, 0.0, direction, np.inf
        if rays is None:
            rays, clear = r, aimed_is_closest(f.rays_to_local(r), ids, tris, present)
        else:
            rays[~clear] = r[~clear]
    return rays, ids


def aimed_is_closest(rays, ids, tris, present):
    """Per ray: is the aimed id the unique closest hit among all present triangles?"""
    out = np.zeros(len(rays), bool)
    others = np.nonzero(present)[0]
    for i, (ray, aim) in enumerate(zip(rays, ids)):
        hit, t, _, _ = woop_intersect(np.repeat(ray[None], len(others), 0), tris[others])
        t = np.where(hit, t, np.inf)
        best = others[np.argmin(t)]
        out[i] = best == aim and np.sum(t == t.min()) == 1
    return out


def instance_to_world(inst, points):
    """float64 world coordinates of float64 object points (..., 3) under the instance record's
    to_world, as ((m0 x + m1 y) + m2 z) + m3 per row in double (the order of qbvh16 validate
    and check_conservative), so the result never depends on a BLAS."""
    m = inst["to_world"].astype(np.float64)
    p = np.asarray(points, np.float64)
    return np.stack([((m[a, 0] * p[..., 0] + m[a, 1] * p[..., 1]) + m[a, 2] * p[..., 2]) + m[a, 3]
                     for a in range(3)], axis=-1)


def first_of_identical(s):
    """Per instance of the instanced scene s, the smallest index of an instance of the same
    object and the same transforms (bit for bit): equal hits of such instances always tie, and
    §8.9 names the first."""
    key = [(int(r["object"]), r["to_world"].tobytes(), r["to_object"].tobytes()) for r in s.instances]
    return np.array([key.index(k) for k in key], np.int64)


def instance_hits_per_instance(s, rays):
    """For world rays and every instance j of s, the §8.4 closest hit of j's object for the ray
    moved by §7.8 (closest_hits, the runtime's arithmetic): t (rays, instances) in world units,
    inf where it misses (a non-finite moved ray misses), and prim (rays, instances)."""
    rays = np.asarray(rays, np.float32)
    t = np.full((len(rays), len(s.instances)), np.inf, np.float32)
    prim = np.full((len(rays), len(s.instances)), q.INVALID_ID, np.uint32)
    for j, inst in enumerate(s.instances):
        moved = s.rays_to_instance(j, rays)
        h = closest_hits(s.objects[int(inst["object"])], moved)
        ok = np.all(np.isfinite(moved[:, [0, 1, 2, 4, 5, 6]]), axis=1) & (h["prim"] != q.INVALID_ID)
        t[ok, j], prim[ok, j] = h["t"][ok], h["prim"][ok]
    return t, prim


def aimed_instance_rays(s):
    """The aimed rays of an instanced scene (1.5): one ray per present hit id of every
    instance's object, instances in index order and each one's ids in order, from outside along
    the world triangle's normal towards its world centroid (t = 1 there). The world triangle is
    the object's decode (its frame applied, world_points) moved by the instance's to_world in
    double (instance_to_world). As for one-level files the preferred side alternates (ray index
    parity) and the other side is taken where the preferred one does not make the aimed
    triangle the unique closest hit of the whole scene: every instance's object tested with the
    runtime's arithmetic (§7.8, §8.3, instance_hits_per_instance), a hit of an identical
    instance (first_of_identical) counting as the aimed one, since the two always tie. Where
    neither side is clear the preferred one stays (and make-rays says so on stderr).
    Returns (rays, aims, clear): aims int64 (N, 2) rows (instance, hit id); clear bool (N,)."""
    firsts = first_of_identical(s)
    world, aims = [], []
    for i, inst in enumerate(s.instances):
        o = s.objects[int(inst["object"])]
        tris, present = o.decoded_triangles()
        ids = np.nonzero(present)[0]
        world.append(instance_to_world(inst, o.world_points(tris[ids])))
        aims.append(np.stack([np.full(len(ids), i), ids], axis=1))
    t = np.concatenate(world)
    aims = np.concatenate(aims).astype(np.int64)
    centroid = t.mean(axis=1)
    normal = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    diag = float(np.linalg.norm(np.subtract(s.scene_max, s.scene_min)))
    preferred = np.where(np.arange(len(aims)) % 2 == 0, 1.0, -1.0)
    same = firsts[None, :] == firsts[aims[:, 0]][:, None]  # (rays, instances): identical to the aim
    rays = clear = None
    for side in (preferred, -preferred):
        origin = (centroid + side[:, None] * normal * diag).astype(np.float32)
        direction = (centroid - origin.astype(np.float64)).astype(np.float32)
        r = np.zeros((len(aims), 8), np.float32)
        r[:, 0:3], r[:, 3], r[:, 4:7], r[:, 7] = origin, 0.0, direction, np.inf
        th, prim = instance_hits_per_instance(s, r)
        best = th.min(axis=1, keepdims=True)
        at_best = th == best
        ok = (np.isfinite(best[:, 0]) & ~np.any(at_best & ~same, axis=1) &
              np.all(~(at_best & same) | (prim == aims[:, 1:2]), axis=1) & np.any(at_best & same, axis=1))
        if rays is None:
            rays, clear = r, ok
        else:
            take = ~clear & ok
            rays[take] = r[take]
            clear = clear | ok
    return rays, aims, clear


def woop_intersect(rays, tris):
    """§8.2 ray set-up and §8.3 triangle test, one ray against one triangle per row, in float32
    with every operation rounded (numpy never fuses). Returns (hit, t, u, v)."""
    f32 = np.float32
    org, d = rays[:, 0:3], rays[:, 4:7]
    rows = np.arange(len(rays))
    ad = np.abs(d)
    kz = np.zeros(len(rays), np.int64)
    kz = np.where(ad[rows, 1] > ad[rows, kz], 1, kz)
    kz = np.where(ad[rows, 2] > ad[rows, kz], 2, kz)
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    neg = d[rows, kz] < 0
    kx, ky = np.where(neg, ky, kx), np.where(neg, kx, ky)
    dz = d[rows, kz]
    sx, sy, sz = d[rows, kx] / dz, d[rows, ky] / dz, f32(1) / dz
    rel = tris - org[:, None, :]  # A, B, C
    Az, Bz, Cz = (rel[rows, i, kz] for i in range(3))
    ax, ay = rel[rows, 0, kx] - sx * Az, rel[rows, 0, ky] - sy * Az
    bx, by = rel[rows, 1, kx] - sx * Bz, rel[rows, 1, ky] - sy * Bz
    cx, cy = rel[rows, 2, kx] - sx * Cz, rel[rows, 2, ky] - sy * Cz
    U, V, W = cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax
    zero = (U == 0) | (V == 0) | (W == 0)
    if zero.any():  # the double fallback
        g = np.float64
        Ud = g(cx) * g(by) - g(cy) * g(bx)
        Vd = g(ax) * g(cy) - g(ay) * g(cx)
        Wd = g(bx) * g(ay) - g(by) * g(ax)
        U = np.where(zero, Ud.astype(f32), U)
        V = np.where(zero, Vd.astype(f32), V)
        W = np.where(zero, Wd.astype(f32), W)
    mixed = ((U < 0) | (V < 0) | (W < 0)) & ((U > 0) | (V > 0) | (W > 0))
    det = (U + V) + W
    T = (U * (sz * Az) + V * (sz * Bz)) + W * (sz * Cz)
    with np.errstate(divide="ignore", invalid="ignore"):  # det = 0 rows are no hit anyway
        inv_det = f32(1) / det
        t = T * inv_det
        hit = ~mixed & (det != 0) & (t >= rays[:, 3]) & (t <= rays[:, 7])
        return hit, t, V * inv_det, W * inv_det


def watertight_intersect(rays, tris):
    """§8.1-§8.3 exactly as intersect.h: ray i against triangle i in float32, every operation
    rounded (numpy never fuses), with the defined misses of §8.1, the "separated" line and the
    double fallback's own sign test (woop_intersect, which made the committed rays, has
    neither). Returns (hit, t, u, v)."""
    f32, f64 = np.float32, np.float64
    rays = np.asarray(rays, f32)
    tris = np.asarray(tris, f32)
    rows = np.arange(len(rays))
    org, d, tmin, tmax = rays[:, 0:3], rays[:, 4:7], rays[:, 3], rays[:, 7]
    ad = np.abs(d)
    kz = np.zeros(len(rays), np.int64)
    kz = np.where(ad[rows, 1] > ad[rows, kz], 1, kz)
    kz = np.where(ad[rows, 2] > ad[rows, kz], 2, kz)
    miss = np.isnan(rays).any(axis=1) | ~(tmin <= tmax) | (ad[rows, kz] == 0)
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    neg = d[rows, kz] < 0
    kx, ky = np.where(neg, ky, kx), np.where(neg, kx, ky)
    with np.errstate(all="ignore"):  # defined misses and degenerate rows give inf and NaN
        dz = d[rows, kz]
        sx, sy, sz = d[rows, kx] / dz, d[rows, ky] / dz, f32(1) / dz
        rel = tris - org[:, None, :]  # p - org per component, (rays, vertex, axis)
        pick = lambda k: rel[rows[:, None], np.arange(3)[None, :], k[:, None]]  # noqa: E731
        rz = pick(kz)
        x = pick(kx) - sx[:, None] * rz  # sheared vertices a, b, c in columns 0, 1, 2
        y = pick(ky) - sy[:, None] * rz
        z = sz[:, None] * rz
        separated = (np.all(x > 0, axis=1) | np.all(x < 0, axis=1) | np.all(y > 0, axis=1) |
                     np.all(y < 0, axis=1))
        (ax, bx, cx), (ay, by, cy) = x.T, y.T
        U, V, W = cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax
        zero = (U == 0) | (V == 0) | (W == 0)
        Ud = f64(cx) * f64(by) - f64(cy) * f64(bx)
        Vd = f64(ax) * f64(cy) - f64(ay) * f64(cx)
        Wd = f64(bx) * f64(ay) - f64(by) * f64(ax)
        mixed = np.where(zero, ((Ud < 0) | (Vd < 0) | (Wd < 0)) & ((Ud > 0) | (Vd > 0) | (Wd > 0)),
                         ((U < 0) | (V < 0) | (W < 0)) & ((U > 0) | (V > 0) | (W > 0)))
        U = np.where(zero, Ud.astype(f32), U)
        V = np.where(zero, Vd.astype(f32), V)
        W = np.where(zero, Wd.astype(f32), W)
        det = (U + V) + W
        T = (U * z[:, 0] + V * z[:, 1]) + W * z[:, 2]
        inv_det = f32(1) / det
        t = T * inv_det
        hit = ~miss & ~separated & ~mixed & (det != 0) & (t >= tmin) & (t <= tmax)
        return hit, t, V * inv_det, W * inv_det


def closest_hits(f, rays):
    """§8.4 closest hits of the one-level file f by brute force: every present triangle tested
    (§8.3, in f's frame, §7.6), the smallest t and among equal t the smallest hit id. HIT_DTYPE
    records, t back in the rays' units."""
    rays = np.asarray(rays, np.float32)
    tris, present = f.decoded_triangles()
    ids = np.nonzero(present)[0]
    n, m = len(rays), len(ids)
    hit, t, u, v = watertight_intersect(np.repeat(f.rays_to_local(rays), m, axis=0),
                                        np.tile(tris[ids], (n, 1, 1)))
    hit, t, u, v = (a.reshape(n, m) for a in (hit, t, u, v))
    t = np.where(hit, t, np.float32(np.inf))
    j = np.argmin(t, axis=1)  # the first of equal t (+0 and -0 too): the smallest id
    rows = np.arange(n)
    found = hit[rows, j]
    out = np.zeros(n, HIT_DTYPE)
    out["t"] = np.where(found, f.t_to_world(t[rows, j], rays), np.float32(np.inf))
    out["u"] = np.where(found, u[rows, j], 0)
    out["v"] = np.where(found, v[rows, j], 0)
    out["prim"] = np.where(found, ids[j], q.INVALID_ID)
    return out


def instanced_closest_hits(s, rays):
    """§8.9 closest hits of the instanced scene s by brute force: for each instance, its
    object's closest hit (§8.4) for the ray moved by §7.8 (s.rays_to_instance) with the ray's
    own tmax, a non-finite moved ray missing; then the smallest t, and among equal t the
    smallest instance index. INSTANCE_HIT_DTYPE records."""
    rays = np.asarray(rays, np.float32)
    best = np.zeros(len(rays), INSTANCE_HIT_DTYPE)
    best["t"], best["prim"], best["instance"] = np.inf, q.INVALID_ID, q.INVALID_ID
    defined_miss = np.isnan(rays).any(axis=1) | ~(rays[:, 3] <= rays[:, 7]) | np.all(rays[:, 4:7] == 0, axis=1)
    for i, inst in enumerate(s.instances):
        moved = s.rays_to_instance(i, rays)
        h = closest_hits(s.objects[int(inst["object"])], moved)
        finite = np.all(np.isfinite(moved[:, [0, 1, 2, 4, 5, 6]]), axis=1)
        better = ~defined_miss & finite & (h["prim"] != q.INVALID_ID) & (h["t"] < best["t"])
        for name in HIT_DTYPE.names:  # instances in increasing order: a tie keeps the first
            best[name][better] = h[name][better]
        best["instance"][better] = i
    return best


# ----------------------------------------------------------------------------------------------
# A writer of the §3 layout (§13.2), to make damaged files whose CRCs are right

def rebuild(f, sections=None, **header_changes):
    """The file `f` re-laid out from (type, flags, payload) triples (default: its sections)."""
    if sections is None:
        sections = [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]
    fields = {name: getattr(f, name) for name in q.HEADER_FIELDS}
    fields.update(header_changes)
    table_end = q.HEADER_SIZE + q.SECTION_ENTRY_SIZE * len(sections)
    body, entries, pos = bytearray(), [], table_end
    for stype, flags, payload in sections:
        pos = -(-pos // 64) * 64
        entries.append(q.SECTION_STRUCT.pack(stype, flags, pos, len(payload),
                                             zlib.crc32(payload), 0))
        body += b"\0" * (pos - table_end - len(body)) + payload
        pos += len(payload)
    fields["section_count"] = len(sections)
    if "file_size" not in header_changes:
        fields["file_size"] = table_end + len(body)
    fields["header_crc"] = 0
    values = [fields[n] for n in q.HEADER_FIELDS]
    header = q.HEADER_STRUCT.pack(*[v for v in values[:8]], *values[8], *values[9],
                                  *values[10:14], *values[14], *values[15:])
    table = b"".join(entries)
    if "header_crc" not in header_changes:
        crc = zlib.crc32(table, zlib.crc32(header))
        header = header[:140] + struct.pack("<I", crc)
    return header + table + bytes(body)


def with_payload(f, stype, payload):
    return rebuild(f, [(s.type, s.flags, payload if s.type == stype
                        else f.data[s.offset:s.offset + s.size]) for s in f.sections])


def sections_of(f):
    """The (type, flags, payload) triples of f's sections, for rebuild()."""
    return [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]


def with_objects(f, blobs, edit_entries=None, sections=None, **header_changes):
    """The instanced scene f (its sections, or `sections`) re-laid out with ObjectFiles holding
    the files `blobs` (bytes), each at the next multiple of 64 after the one before, and
    ObjectTable naming them; entries are absolute file offsets (§6.13), so they are computed
    where rebuild() places ObjectFiles. edit_entries(entries, files_offset) may change the
    (offset, size) pairs (not their number)."""
    rel, files = [], bytearray()
    for b in blobs:
        files += bytes(-len(files) % 64)
        rel.append((len(files), len(b)))
        files += b

    def laid_out(table):
        return rebuild(f, [(t, fl, table if t == q.OBJECT_TABLE else bytes(files) if t == q.OBJECT_FILES
                            else pl) for t, fl, pl in sections or sections_of(f)], **header_changes)

    first = laid_out(bytes(q.OBJECT_ENTRY_DT.itemsize * len(rel)))
    count = struct.unpack_from("<I", first, 28)[0]
    entries = [q.SECTION_STRUCT.unpack_from(first, q.HEADER_SIZE + q.SECTION_ENTRY_SIZE * i) for i in range(count)]
    files_offset = next(e[2] for e in entries if e[0] == q.OBJECT_FILES)
    table = [(files_offset + o, n) for o, n in rel]
    if edit_entries is not None:
        table = edit_entries(table, files_offset)
    assert len(table) == len(rel)
    return laid_out(np.array(table, q.OBJECT_ENTRY_DT).tobytes())


def set_header(data, offset, fmt, value):
    """Change one header field and recompute the header CRC as §12 defines it."""
    b = bytearray(data)
    struct.pack_into(fmt, b, offset, value)
    count = struct.unpack_from("<I", b, 28)[0]
    struct.pack_into("<I", b, 140, q.header_crc(bytes(b), count))
    return bytes(b)


# ----------------------------------------------------------------------------------------------

class TestVectors(unittest.TestCase):
    def test_vector_set_is_present(self):
        self.assertGreaterEqual(len(VECTOR_FILES), 16)
        modes = {q.read(p).mode for p in ONE_LEVEL_VECTOR_FILES}
        self.assertEqual(modes, {"paper", "watertight", "float"})
        # an instanced scene (1.5), and only the files named so are
        self.assertGreaterEqual(len(INSTANCED_VECTOR_FILES), 1)
        self.assertEqual([p for p in VECTOR_FILES if q.read(p).instanced], INSTANCED_VECTOR_FILES)
        self.assertEqual({q.read(p).mode for p in INSTANCED_VECTOR_FILES}, {"instanced"})
        self.assertTrue(any(q.SOURCE_TRIANGLE_IDS in q.read(p).known for p in VECTOR_FILES))
        self.assertTrue(any(q.QUADS_HIGH16 in q.read(p).known for p in VECTOR_FILES))
        # wide nodes (1.3): single-node trees, trees with inner nodes, and a framed one; and
        # the same with clustered leaves (1.4)
        self.assertEqual([p for p in VECTOR_FILES if q.read(p).wide],
                         sorted(WIDE_VECTOR_FILES + CLUSTER_VECTOR_FILES))
        self.assertEqual([p for p in VECTOR_FILES if q.read(p).clustered], CLUSTER_VECTOR_FILES)
        wide = [q.read(p) for p in WIDE_VECTOR_FILES]
        self.assertTrue(any(f.tree_depth > 1 for f in wide))
        self.assertTrue(any(f.frame_exponent is not None for f in wide))
        self.assertFalse(any(".wide." in os.path.basename(p) for p in VECTOR_FILES))

    def test_header_and_sections_match_cpp_info(self):
        for path in VECTOR_FILES:
            with self.subTest(os.path.basename(path)):
                f = q.read(path)
                e = read_json(path[:-len(".qbvh16")] + ".expected.json")
                self.assertEqual(f"{f.version_major}.{f.version_minor}", e["version"])
                self.assertEqual(f.mode, e["mode"])
                self.assertEqual(f.leaf_count, e["leaves"])
                self.assertEqual(e.get("tree", "pairs"), "wide" if f.wide else "pairs")
                self.assertEqual(f.node_pair_count, e["wide_nodes" if f.wide else "node_pairs"])
                self.assertEqual(f.primitive_count, e["primitives"])
                self.assertEqual(f.triangle_count, e["triangles"])
                self.assertEqual(f.tree_depth, e["tree_depth"])
                self.assertEqual(f.max_leaf_primitives, e["max_leaf_primitives"])
                self.assertEqual(f.file_size, e["bytes_total"])
                self.assertEqual(list(f.scene_min), e["scene_min"])
                self.assertEqual(list(f.scene_max), e["scene_max"])
                # float32 header values, bitwise: the JSON double is the float32 widened
                self.assertEqual(np.float32(e.get("box_grid_step", 0)).tobytes(),
                                 np.float32(f.box_grid_step).tobytes())
                self.assertEqual(np.float32(e.get("box_grid_origin", [0, 0, 0])).tobytes(),
                                 np.float32(f.box_grid_origin).tobytes())
                self.assertEqual([(s.name, s.offset, s.size, s.required) for s in f.sections],
                                 [(s["type"], s["offset"], s["size"], s["required"])
                                  for s in e["sections"]])
                self.assertEqual(f.metadata(), e.get("metadata"))
                self.assertEqual(f.check_tree(), f.tree_depth)

    def test_decode_is_stable(self):
        """The stored rays were aimed from this reader's decode: recomputing them gives the
        same bits, so the decode of every vector never changes (of an instanced scene: its
        objects' decode, placed by its instances)."""
        for path in VECTOR_FILES:
            with self.subTest(os.path.basename(path)):
                rays, _ = aimed_rays(q.read(path))
                stored = np.load(path[:-len(".qbvh16")] + ".rays.npy")
                self.assertEqual(rays.tobytes(), stored.tobytes())

    def test_decode_matches_cpp_hits(self):
        """The C++ runtime's hits for rays aimed at each decoded triangle: the aimed id is hit
        with bit-identical t, u, v to the §8.3 test run on this reader's decoded triangle.
        (Instanced scenes: TestInstancedVector.)"""
        for path in ONE_LEVEL_VECTOR_FILES:
            with self.subTest(os.path.basename(path)):
                f = q.read(path)
                tris, present = f.decoded_triangles()
                rays, ids = aimed_rays(f)
                hits = np.load(path[:-len(".qbvh16")] + ".hits.npy")
                self.assertEqual(hits.dtype, HIT_DTYPE)
                self.assertEqual(hits.shape, (len(rays),))
                self.assertTrue(np.all(hits["prim"] != q.INVALID_ID), "a ray missed")
                self.assertTrue(np.all(present[hits["prim"]]), "an absent triangle was hit")
                # every C++ hit lies on this reader's triangle of that id, at the C++ (u, v)
                diag = float(np.linalg.norm(np.subtract(f.scene_max, f.scene_min)))
                p = f.world_points(tris[hits["prim"]])
                u, v = hits["u"].astype(np.float64), hits["v"].astype(np.float64)
                bary = (1 - u - v)[:, None] * p[:, 0] + u[:, None] * p[:, 1] + v[:, None] * p[:, 2]
                point = rays[:, 0:3] + hits["t"][:, None].astype(np.float64) * rays[:, 4:7]
                self.assertLess(np.max(np.abs(bary - point)), 1e-5 * diag)
                self.assertTrue(np.all((u >= -1e-6) & (v >= -1e-6) & (u + v <= 1 + 1e-6)))
                # the aimed triangle is the one hit (ids never tie here), bit-exactly
                self.assertEqual(hits["prim"].tolist(), ids.tolist())
                hit, t, uu, vv = woop_intersect(f.rays_to_local(rays), tris[ids])
                t = f.t_to_world(t, rays)
                self.assertTrue(np.all(hit))
                for name, mine in (("t", t), ("u", uu), ("v", vv)):
                    self.assertEqual(hits[name].tobytes(), mine.astype("<f4").tobytes(), name)

    def test_node_boxes_contain_decoded_vertices(self):
        """§13.4/§13.5 (§6.10 for wide nodes) conservativeness, a check of both decodes: every
        decoded vertex of a leaf lies inside that leaf's decoded box; and, by
        check_conservative(), every child box holds everything below it. (Instanced scenes,
        whose leaves are instances: TestInstancedVector.)"""
        for path in ONE_LEVEL_VECTOR_FILES:
            with self.subTest(os.path.basename(path)):
                f = q.read(path)
                f.check_conservative()
                tris, present = f.decoded_triangles()
                if f.wide:
                    lo, hi = f.wide_child_boxes()
                    self.assertEqual((lo.dtype, hi.dtype), (np.float32, np.float32))
                    _, leaf, _, first, end = f.wide_slots()
                    for node, slot in zip(*np.nonzero(leaf)):
                        ids = range(2 * int(first[node, slot]), 2 * int(end[node, slot]))
                        pts = tris[[i for i in ids if present[i]]].reshape(-1, 3)
                        self.assertTrue(np.all(pts >= lo[node, slot]) and np.all(pts <= hi[node, slot]))
                    continue
                lo, hi = f.node_boxes()
                self.assertEqual((lo.dtype, hi.dtype), (np.float32, np.float32))
                info = f.node_info()
                for pair, slot in zip(*np.nonzero((info != q.EMPTY_NODE) & (info >= q.LEAF_BIT))):
                    leaf = int(info[pair, slot]) & q.NODE_INDEX_MASK
                    b, e = int(f.begin[leaf]), int(f.begin[leaf + 1])
                    ids = range(2 * b, 2 * e) if f.quantized else range(b, e)
                    pts = tris[[i for i in ids if present[i]]].reshape(-1, 3)
                    self.assertTrue(np.all(pts >= lo[pair, slot]) and np.all(pts <= hi[pair, slot]))

    def test_quantized_decode_arithmetic(self):
        """§7.4 worked example, with the float32 product-then-sum of this reader."""
        scale = np.frombuffer(struct.pack("<I", 0x38980131), "<f4")[0]
        centre = np.frombuffer(struct.pack("<3I", 0x41460000, 0xC0466666, 0x42C80000), "<f4")
        got = centre + np.float32(-12345) * scale
        self.assertEqual(got.view("<u4").tolist(), [0x4137AEF7, 0xC07FAA89, 0x42C635DF])
        y = centre[1] + np.float32(-12314) * scale
        self.assertEqual(int(np.float32(y).view("<u4")), 0xC07F85B8)
        step = np.frombuffer(struct.pack("<I", 0x39A000A1), "<f4")[0]
        origin = np.float32(-7.25)
        self.assertEqual(int((origin + np.float32(40000) * step).view("<u4")), 0x409EA18A)

    def test_source_ids(self):
        for path in ONE_LEVEL_VECTOR_FILES:
            f = q.read(path)
            ids = f.array(q.SOURCE_TRIANGLE_IDS, "<u4")
            if ids is None:
                continue
            with self.subTest(os.path.basename(path)):
                _, present = f.decoded_triangles()
                self.assertEqual(len(ids), f.hit_id_count)
                self.assertTrue(np.all((ids == q.INVALID_ID) == ~present))
                self.assertEqual(sorted(ids[present].tolist()), list(range(f.triangle_count)))


class TestDamage(unittest.TestCase):
    SAMPLE = ["strip.paper.qbvh16", "grid2x2.precise.qbvh16", "tetra.float.qbvh16",
              "lone.watertight.qbvh16", "strip.watertight-ids.qbvh16",
              "strip.wide-nodes-w2.qbvh16", "tetra.wide-nodes-framed.qbvh16",
              "strip.clusters-w2.qbvh16"]

    def assertRejected(self, data, *words):
        with self.assertRaises(q.QbvhFormatError) as cm:
            q.read(data)
        for w in words:
            self.assertIn(w, str(cm.exception))
        return str(cm.exception)

    def test_rebuild_reproduces_the_files(self):
        """The §13.2 layout rules pin every byte: re-laying out the sections gives the file."""
        for path in VECTOR_FILES:
            with self.subTest(os.path.basename(path)):
                data = read_bytes(path)
                self.assertEqual(rebuild(q.read(data)), data)

    def test_error_names_the_file(self):
        path = os.path.join(VECTORS, self.SAMPLE[0])
        f = q.read(path)
        self.assertEqual(f.name, path)
        import tempfile
        with tempfile.TemporaryDirectory() as d:
            bad = os.path.join(d, "bad.qbvh16")
            with open(bad, "wb") as fh:
                fh.write(f.data[:-1])
            with self.assertRaises(q.QbvhFormatError) as cm:
                q.read(bad)
            self.assertIn(bad, str(cm.exception))

    def test_truncation_at_section_boundaries(self):
        for name in self.SAMPLE:
            data = vector_bytes(name)
            f = q.read(data)
            cuts = {0, 8, 143, 144, 144 + 32 * f.section_count - 1, 144 + 32 * f.section_count}
            for s in f.sections:
                cuts |= {s.offset, s.offset + 1, s.offset + s.size - 1}
                cuts.add(s.offset + s.size)
            cuts.discard(len(data))
            for cut in sorted(cuts):
                with self.subTest(name, cut=cut):
                    self.assertRejected(data[:cut])
            self.assertRejected(data + b"\0", "R5")

    def test_bit_flips_in_header_and_table(self):
        rng = random.Random(1234)
        for name in self.SAMPLE:
            data = vector_bytes(name)
            f = q.read(data)
            end = 144 + 32 * f.section_count
            for bit in rng.sample(range(8 * end), 80):
                b = bytearray(data)
                b[bit // 8] ^= 1 << (bit % 8)
                with self.subTest(name, bit=bit):
                    self.assertRejected(bytes(b))

    def test_payload_bit_flips_fail_the_section_crc(self):
        data = vector_bytes("grid2x2.paper.qbvh16")
        for s in q.read(data).sections:
            b = bytearray(data)
            b[s.offset + s.size // 2] ^= 0x10
            with self.subTest(s.name):
                self.assertRejected(bytes(b), "R16", s.name)
                if s.type == q.METADATA:  # R16 may be skipped at the user's request
                    q.read(bytes(b), verify_checksums=False)

    def test_bad_magic(self):
        data = bytearray(vector_bytes(self.SAMPLE[0]))
        data[0:8] = b"QBVH16\r\n"
        self.assertRejected(bytes(data), "R2")

    def test_versions(self):
        data = vector_bytes(self.SAMPLE[0])
        msg = self.assertRejected(set_header(data, 8, "<H", 2), "R3")
        self.assertIn("2.", msg)  # names the version
        self.assertRejected(set_header(data, 8, "<H", 0), "R3")
        for minor in (0, 1, 7, 65535):  # every minor version of major 1 is read
            q.read(set_header(data, 10, "<H", minor))

    def test_feature_bits(self):
        for name in self.SAMPLE:
            data = vector_bytes(name)
            flags = q.read(data).feature_flags
            q.read(set_header(data, 24, "<I", flags | (1 << 16) | (1 << 31)))  # optional hints
            if not flags & q.FEATURE_FRAME:  # bit 2 (1.2) needs its section
                self.assertRejected(set_header(data, 24, "<I", flags | q.FEATURE_FRAME), "R33d")
            # bit 3 (1.3) needs bit 1 and WideNodesQ8 in the place of the pairs; a wide file
            # without it has a section of no place (or, with several nodes, the wrong count)
            msg = self.assertRejected(set_header(data, 24, "<I", flags ^ q.FEATURE_WIDE_NODES))
            self.assertTrue("R33e" in msg or (flags & q.FEATURE_WIDE_NODES and "R18" in msg), msg)
            # bit 4 (1.4) needs bit 3 and the cluster sections in the place of the quads'; a
            # clustered file without it has sections of no place
            self.assertRejected(set_header(data, 24, "<I", flags ^ q.FEATURE_CLUSTERS), "R33f")
            for bit in (6, 15):  # unassigned required bits in 1.5
                self.assertRejected(set_header(data, 24, "<I", flags | (1 << bit)), "R6")
            # bit 5 (1.5) makes it an instanced scene, which holds none of these sections
            self.assertRejected(set_header(data, 24, "<I", flags | q.FEATURE_INSTANCES), "R36a")
        # watertight without quantized
        data = vector_bytes("tetra.float.qbvh16")
        self.assertRejected(set_header(data, 24, "<I", q.FEATURE_WATERTIGHT))

    def test_unknown_sections(self):
        for name in self.SAMPLE:
            f = q.read(vector_bytes(name))
            base = [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]
            for t in (0, 22, 99, 0xFFFFFFFF):  # 15 is known in 1.3, 16 to 18 in 1.4, 19 to 21 in 1.5
                with self.subTest(name, type=t):
                    extra = (t, 0, b"opaque payload")
                    g = q.read(rebuild(f, base[:1] + [extra] + base[1:]))  # skipped
                    self.assertEqual(len(g.sections), len(base) + 1)
                    q.read(rebuild(f, base + [(t, 0x2, b"")]))  # other flag bits: still optional
                    self.assertRejected(rebuild(f, base + [(t, 1, b"x")]), "R14", str(t))
            # an unknown optional section is still subject to the bounds rules (§4.3)
            bad = bytearray(rebuild(f, base + [(99, 0, b"abc")]))
            struct.pack_into("<Q", bad, 144 + 32 * len(base) + 8, 1 << 40)
            struct.pack_into("<I", bad, 140, q.header_crc(bytes(bad), len(base) + 1))
            self.assertRejected(bytes(bad), "R12")

    def test_duplicate_and_missing_sections(self):
        f = q.read(vector_bytes("strip.paper.qbvh16"))
        base = [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]
        self.assertRejected(rebuild(f, base + [base[-1]]), "R15")
        for i, (t, _, _) in enumerate(base):
            if t != q.METADATA:
                with self.subTest(type=t):
                    self.assertRejected(rebuild(f, base[:i] + base[i + 1:]), "missing")
        self.assertRejected(rebuild(f, base + [(q.VERTEX_LATTICE, 1, bytes(16))]), "R33a")
        self.assertRejected(rebuild(f, base + [(q.TRIANGLES_F32, 1, bytes(36 * 3))]), "R22")
        self.assertRejected(rebuild(f, base + [(q.MATERIAL_IDS, 0, bytes(4))]), "R33")

    def test_semantic_damage(self):
        f = q.read(vector_bytes("grid2x2.paper.qbvh16"))
        self.assertRejected(rebuild(f, tree_depth=f.tree_depth + 1), "R35")
        self.assertRejected(rebuild(f, tree_depth=65), "R17")
        self.assertRejected(rebuild(f, triangle_count=f.triangle_count - 1), "R26")
        self.assertRejected(rebuild(f, max_leaf_primitives=33), "R17")
        self.assertRejected(rebuild(f, node_pair_count=f.node_pair_count + 1), "R18")
        self.assertRejected(rebuild(f, scene_min=(0.0, float("nan"), 0.0)), "R19")
        self.assertRejected(rebuild(f, box_grid_step=0.0), "R21")
        self.assertRejected(rebuild(f, reserved=1), "R9")
        quads = f.quads.copy()
        quads[0, 0, 0] = -32768
        self.assertRejected(with_payload(f, q.QUADS_Q16, quads.tobytes()), "R25")
        dec = f.leaf_decode.copy()
        dec["scale"][0] = 0
        self.assertRejected(with_payload(f, q.LEAF_DECODE_Q16, dec.tobytes()), "R24")
        pairs = f.node_pairs.copy()
        pairs["lo0"][0, 0], pairs["hi0"][0, 0] = 65535, 0
        self.assertRejected(with_payload(f, q.NODE_PAIRS_Q16, pairs.tobytes()), "R27")
        for word, rule in ((pairs["info"][0, 1], "R35"), (0x80000000 | 99, "R35"),
                           (0xFFFFFFFF, "R35"), (0, "R35")):
            p = f.node_pairs.copy()
            p["info"][0, 0] = word
            self.assertRejected(with_payload(f, q.NODE_PAIRS_Q16, p.tobytes()), rule)
        begin = f.begin.copy()
        begin[1] = begin[2]
        self.assertRejected(with_payload(f, q.LEAF_PRIMITIVE_BEGIN, begin.tobytes()), "R34")

    def test_watertight_damage(self):
        f = q.read(vector_bytes("strip.watertight.qbvh16"))
        lat = f.lattice.copy()
        lat["step"][0] *= np.float32(1.5)
        self.assertRejected(with_payload(f, q.VERTEX_LATTICE, lat.tobytes()), "power of two")
        for field, value, word in (("shift", 15, "shift"), ("base", 1 << 26, "2^25")):
            d = f.leaf_lattice.copy()
            d[field][0] = value
            self.assertRejected(with_payload(f, q.LEAF_DECODE_LATTICE, d.tobytes()), word)
        d = f.leaf_lattice.copy()
        d["shift"][0], d["base"][0, 0] = 3, 4
        self.assertRejected(with_payload(f, q.LEAF_DECODE_LATTICE, d.tobytes()), "multiple")

    def test_frame_damage(self):
        """R33d: the frame's exponent bound, a finite origin, the feature bit and the section go
        together."""
        f = q.read(vector_bytes("tetra.framed.qbvh16"))
        self.assertIsNotNone(f.frame_exponent)
        ox, oy, oz, e, r = q.SCENE_FRAME_STRUCT.unpack(f.payload(q.SCENE_FRAME))
        for bad in ((ox, oy, oz, 161, r), (float("nan"), oy, oz, e, r), (ox, oy, oz, e, 1)):
            self.assertRejected(with_payload(f, q.SCENE_FRAME, q.SCENE_FRAME_STRUCT.pack(*bad)), "R33d")

    def test_precise_leaf_damage(self):
        f = q.read(vector_bytes("strip.precise.qbvh16"))
        self.assertGreater(int(np.sum(f.high_begin != q.INVALID_ID)), 0)
        base = [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]
        no13 = [s for s in base if s[0] != q.QUADS_HIGH16]
        self.assertRejected(rebuild(f, no13), "together")
        w = f.high_begin.copy()
        w[np.nonzero(w != q.INVALID_ID)[0][-1]] += 1
        self.assertRejected(with_payload(f, q.LEAF_WIDE_BEGIN, w.tobytes()), "LeafWideBegin")
        extra = f.payload(q.QUADS_HIGH16) + bytes(24)
        self.assertRejected(with_payload(f, q.QUADS_HIGH16, extra), "QuadsHigh16")
        high = f.quads_high.copy()
        high[0, 0, 0] = 0x4000  # offset 2^30 or more
        self.assertRejected(with_payload(f, q.QUADS_HIGH16, high.tobytes()), "2^30")
        # -32768 is allowed in the low half of a precise leaf
        leaf = int(np.nonzero(f.high_begin != q.INVALID_ID)[0][0])
        p, e = int(f.begin[leaf]), int(f.high_begin[leaf])
        quads, high = f.quads.copy(), f.quads_high.copy()
        quads[p, 0, 0], high[e, 0, 0] = -32768, 0
        g = q.read(rebuild(f, [(t, fl, quads.tobytes() if t == q.QUADS_Q16 else
                                high.tobytes() if t == q.QUADS_HIGH16 else pl)
                               for t, fl, pl in base]))
        self.assertEqual(int(g.quad_offsets()[p, 0, 0]), 32768)


class TestWideNodes(unittest.TestCase):
    """Format 1.3 wide nodes (feature bit 3, WideNodesQ8, §6.10, R33e, R35w)."""

    assertRejected = TestDamage.assertRejected

    def test_reads_wide_files_and_reports_the_tree(self):
        self.assertGreaterEqual(len(WIDE_VECTOR_FILES), 6)
        for path in WIDE_VECTOR_FILES:
            with self.subTest(os.path.basename(path)):
                f = q.read(path)
                e = read_json(path[:-len(".qbvh16")] + ".expected.json")
                self.assertTrue(f.wide and f.watertight)
                self.assertEqual((f.version_major, f.version_minor), (1, 3))
                self.assertEqual((e["tree"], e["wide_nodes"], e["version"]),
                                 ("wide", f.node_pair_count, "1.3"))
                self.assertIn(q.WIDE_NODES_Q8, f.known)
                self.assertNotIn(q.NODE_PAIRS_Q16, f.known)
                self.assertEqual(len(f.wide_nodes), f.node_pair_count)
                self.assertEqual(f.check_tree(), f.tree_depth)
                with self.assertRaises(ValueError):
                    f.node_boxes()
                lo, hi = f.wide_child_boxes()
                self.assertEqual(lo.shape, (f.node_pair_count, q.WIDE_NODE_WIDTH, 3))
                self.assertEqual((lo.dtype, hi.dtype), (np.float32, np.float32))
                # the leaf slots reach every quad exactly once, each in its node's group
                inner, leaf, child, first, end = f.wide_slots()
                self.assertFalse(np.any(inner & leaf))
                reached = np.zeros(f.primitive_count, np.int64)
                for node, slot in zip(*np.nonzero(leaf)):
                    g = int(f.wide_nodes["group"][node])
                    b, e2 = int(first[node, slot]), int(end[node, slot])
                    self.assertTrue(f.begin[g] <= b < e2 <= f.begin[g + 1])
                    reached[b:e2] += 1
                self.assertTrue(np.all(reached == 1))
                # every node but the root is the inner child of one node
                self.assertEqual(sorted(child[inner].tolist()), list(range(1, f.node_pair_count)))
                # every box holds the decoded vertices below it
                f.check_conservative()
        # the trees of --node-width 2: a root with only inner slots (no group) and one with
        # both kinds
        g = q.read(vector_bytes("grid2x2.wide-nodes-w2.qbvh16"))
        self.assertEqual(int(g.wide_nodes["group"][0]), q.INVALID_ID)
        s = q.read(vector_bytes("strip.wide-nodes-w2.qbvh16"))
        inner, leaf, _, _, _ = s.wide_slots()
        self.assertTrue(inner[0].any() and leaf[0].any())

    def test_box_decode_arithmetic(self):
        """§6.10: origin + float(q) * 2^exponent, the product exact, the sum rounded once to
        float32 (round to nearest even); 2^exponent from its bits, down to 2^-126."""
        f = q.read(vector_bytes("tetra.wide-nodes.qbvh16"))
        n = f.wide_nodes.copy()
        n["origin"][0] = (1.0, -7.25, 0.0)
        n["exponent"][0] = (-24, 3, -126)
        n["lo"][0, :, 0], n["hi"][0, :, 0] = (1, 1, 1), (3, 255, 255)
        f.wide_nodes = n
        self.assertEqual(f.wide_scales()[0].view("<u4").tolist(), [0x33800000, 0x41000000, 0x00800000])
        lo, hi = f.wide_child_boxes()
        # 1 + 2^-24 ties to 1; 1 + 3 * 2^-24 ties to 1 + 2^-22 (even); in float64 neither rounds
        self.assertEqual(lo[0, 0].view("<u4").tolist()[0], 0x3F800000)
        self.assertEqual(hi[0, 0].view("<u4").tolist()[0], 0x3F800002)
        self.assertEqual(hi[0, 0].tolist()[1:], [-7.25 + 255 * 8, 255 * 2.0 ** -126])

    def _damaged(self, name, node, change):
        """The vector `name` with wide node `node` changed in place by `change(record)`,
        re-laid out with every CRC right."""
        f = q.read(vector_bytes(name))
        nodes = f.wide_nodes.copy()
        change(nodes[node])
        return with_payload(f, q.WIDE_NODES_Q8, nodes.tobytes())

    @staticmethod
    def _first_leaf_slot(f):
        for i, g in enumerate(f.wide_nodes["group"].tolist()):
            if g != q.INVALID_ID:
                meta = f.wide_nodes["leaf_meta"][i].tolist()
                return i, next(c for c, m in enumerate(meta) if m)
        raise AssertionError("no node with a leaf slot")

    def test_planted_damage_is_rejected(self):
        """As tests/format_test.cpp Reader.RejectsDamagedWideNodes, each naming R35w or R33e."""
        for name in ("grid2x2.wide-nodes-w2.qbvh16", "strip.wide-nodes-w2.qbvh16",
                     "grid2x2.wide-nodes.qbvh16"):
            f = q.read(vector_bytes(name))
            n_nodes = f.node_pair_count
            node, slot = self._first_leaf_slot(f)
            others = [c for c, m in enumerate(f.wide_nodes["leaf_meta"][node].tolist())
                      if m and c != slot]

            def set_field(field, value, index=None):
                def change(r):
                    if index is None:
                        r[field] = value
                    else:
                        r[field][index] = value
                return change

            def one_more(r):
                r["leaf_meta"][slot] += 1

            def invert(r):
                r["lo"][0][slot] = r["hi"][0][slot] + 1

            cases = [
                (0, set_field("exponent", -127, 1), ("exponent",)),
                (0, set_field("origin", np.nan, 2), ("origin",)),
                (node, one_more, ("quads, group",)),
                (node, set_field("leaf_meta", 0, slot), ("quads, group",) if others else ()),
                (node, set_field("group", q.INVALID_ID), ("not a leaf of the file",)),
                (node, set_field("leaf_meta", 17, slot), ("holds 17 quads",)),
            ]
            if f.wide_nodes["hi"][node][0][slot] < 255:
                cases.append((node, invert, ("inverted",)))
            if f.wide_nodes["inner_mask"][0]:  # the root has inner children
                cases += [(0, set_field("child_base", 0), ("names node 0",)),
                          (0, set_field("child_base", n_nodes), (f"names node {n_nodes}",))]
                inner_slot = int(np.nonzero(f.wide_slots()[0][0])[0][0])
                cases.append((0, set_field("leaf_meta", 0x21, inner_slot), ("inner and has leaf_meta",)))
            else:  # a single node: all leaf slots gone
                cases.append((0, lambda r: r["leaf_meta"].fill(0), ("has no children",)))
            for i, (where, change, words) in enumerate(cases):
                with self.subTest(name, case=i, words=words):
                    self.assertRejected(self._damaged(name, where, change), "R35w", *words)
        # a group named by two nodes; a group on a node without leaf slots
        f = q.read(vector_bytes("grid2x2.wide-nodes-w2.qbvh16"))
        self.assertRejected(with_payload(f, q.WIDE_NODES_Q8, self._set(f, 2, "group", 0)),
                            "R35w", "node 1 names too")
        self.assertRejected(with_payload(f, q.WIDE_NODES_Q8, self._set(f, 0, "group", 0)),
                            "R35w", "no leaf slot")
        self.assertRejected(rebuild(f, tree_depth=f.tree_depth + 1), "R35w", "tree_depth")

    @staticmethod
    def _set(f, node, field, value):
        nodes = f.wide_nodes.copy()
        nodes[node][field] = value
        return nodes.tobytes()

    def test_sections_and_feature_bits(self):
        """R33e: bit 3 with bit 1, WideNodesQ8 of 80 bytes a node, no NodePairsQ16; R18 not
        applied (several nodes over fewer leaves read)."""
        f = q.read(vector_bytes("grid2x2.wide-nodes-w2.qbvh16"))
        self.assertNotEqual(f.node_pair_count, max(f.leaf_count - 1, 1))  # R18 would reject it
        base = [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]
        # bit 3 without bit 1 (bit 0 stays: a paper-mode file would lack LeafDecodeQ16 too)
        self.assertRejected(rebuild(f, feature_flags=f.feature_flags & ~q.FEATURE_WATERTIGHT),
                            "R33e", "bit 1")
        self.assertRejected(rebuild(f, [s for s in base if s[0] != q.WIDE_NODES_Q8]),
                            "R33e", "WideNodesQ8", "missing")
        pairs = (q.NODE_PAIRS_Q16, 1, bytes(32 * f.node_pair_count))
        self.assertRejected(rebuild(f, [pairs] + base), "R33e", "NodePairsQ16")
        self.assertRejected(with_payload(f, q.WIDE_NODES_Q8, f.payload(q.WIDE_NODES_Q8) + bytes(80)),
                            "R33e", "WideNodesQ8")
        self.assertRejected(rebuild(f, node_pair_count=f.node_pair_count + 1), "R33e")
        self.assertRejected(rebuild(f, node_pair_count=0), "R17")
        # WideNodesQ8 in a pair-tree file
        g = q.read(vector_bytes("grid2x2.watertight.qbvh16"))
        extra = [(s.type, s.flags, g.data[s.offset:s.offset + s.size]) for s in g.sections]
        self.assertRejected(rebuild(g, extra + [(q.WIDE_NODES_Q8, 1, bytes(80))]), "R33e")

    def test_a_box_pulled_in_fails_conservativeness(self):
        """One step in on one side of any child box (hi -= 1 where hi > lo) leaves a decoded
        vertex outside: the file still reads (§11 does not check it), check_conservative()
        rejects it."""
        tried = 0
        for path in WIDE_VECTOR_FILES:
            f = q.read(path)
            inner, leaf, _, _, _ = f.wide_slots()
            for node, slot in zip(*np.nonzero(inner | leaf)):
                for axis in range(3):
                    if f.wide_nodes["hi"][node][axis][slot] <= f.wide_nodes["lo"][node][axis][slot]:
                        continue
                    nodes = f.wide_nodes.copy()
                    nodes[node]["hi"][axis][slot] -= 1
                    g = q.read(with_payload(f, q.WIDE_NODES_Q8, nodes.tobytes()))
                    with self.subTest(os.path.basename(path), node=int(node), slot=int(slot), axis=axis):
                        with self.assertRaises(q.QbvhFormatError) as cm:
                            g.check_conservative()
                        self.assertIn("§6.10", str(cm.exception))
                        self.assertIn(f"wide node {node} slot {slot}", str(cm.exception))
                    tried += 1
                    break
        self.assertGreater(tried, 10)
        # the same for a pair tree (§13.4)
        f = q.read(vector_bytes("grid2x2.watertight.qbvh16"))
        pairs = f.node_pairs.copy()
        axis = int(np.nonzero(pairs["hi0"][0] > pairs["lo0"][0])[0][0])
        pairs["hi0"][0, axis] -= 1
        g = q.read(with_payload(f, q.NODE_PAIRS_Q16, pairs.tobytes()))
        with self.assertRaises(q.QbvhFormatError) as cm:
            g.check_conservative()
        self.assertIn("§13.4", str(cm.exception))


def cluster_header(base, width, shift, index_width, data_begin, reserved=0):
    """A ClusterHeader of these fields (§6.11, as decode.h make_cluster_header), with the
    reserved bit 8 of `packed` too: one CLUSTER_HEADER_DT record."""
    packed = shift | index_width << 4 | reserved << 8
    h = np.zeros((), q.CLUSTER_HEADER_DT)
    h["axis"] = [base[a] | width[a] << 24 | ((packed >> (3 * a)) & 7) << 29 for a in range(3)]
    h["data_begin"] = data_begin
    return h


def bit_length(x):
    return int(x).bit_length()


class TestClusters(unittest.TestCase):
    """Format 1.4 clustered leaves (feature bit 4, ClusterHeaders, ClusterData, §6.11, §7.7,
    R33f, R33g)."""

    assertRejected = TestDamage.assertRejected

    def test_reads_clustered_files(self):
        self.assertGreaterEqual(len(CLUSTER_VECTOR_FILES), 8)
        self.assertEqual(sorted(cluster_recipes()),
                         sorted(vector_name(p) for p in CLUSTER_VECTOR_FILES))
        seen = set()
        for path in CLUSTER_VECTOR_FILES:
            with self.subTest(vector_name(path)):
                f = q.read(path)
                e = read_json(path[:-len(".qbvh16")] + ".expected.json")
                self.assertTrue(f.clustered and f.wide and f.watertight)
                self.assertEqual((f.version_minor, e["version"]), (4, "1.4"))
                self.assertEqual(f.feature_flags & 0xFFFF & ~q.FEATURE_FRAME,
                                 q.FEATURE_QUANTIZED | q.FEATURE_WATERTIGHT | q.FEATURE_WIDE_NODES |
                                 q.FEATURE_CLUSTERS)
                self.assertEqual(e["metadata"]["leaves"], "clusters")
                for t in (q.CLUSTER_HEADERS, q.CLUSTER_DATA, q.VERTEX_LATTICE, q.WIDE_NODES_Q8):
                    self.assertIn(t, f.known)
                for t in (q.QUADS_Q16, q.LEAF_DECODE_LATTICE, q.LEAF_DECODE_Q16, q.LEAF_WIDE_BEGIN,
                          q.QUADS_HIGH16, q.NODE_PAIRS_Q16):
                    self.assertNotIn(t, f.known)
                with self.assertRaises(ValueError):
                    f.quad_offsets()
                c = f.cluster_fields()
                quads = np.diff(f.begin.astype(np.int64))
                corners = f.cluster_corners()
                n = f.lattice_points()
                leaf = f.primitive_leaf()
                # The writer's layout (§6.11): each cluster's words right after the one
                # before, its index stream then its vertex stream of whole words, and the
                # padding words past the last, 0.
                stride = c.width.sum(axis=1)
                named = [np.unique(corners[leaf == l]) for l in range(f.leaf_count)]
                index_words = q.cluster_index_words(quads, c.index_width)
                vertex_words = np.array([(len(v) * s + 31) // 32 for v, s in zip(named, stride)])
                sizes = index_words + vertex_words
                self.assertEqual(c.data_begin.tolist(), (np.cumsum(sizes) - sizes).tolist())
                self.assertEqual(len(f.cluster_data), int(np.sum(sizes)) + q.CLUSTER_PAD_WORDS)
                self.assertEqual(f.cluster_data[-q.CLUSTER_PAD_WORDS:].tolist(),
                                 [0] * q.CLUSTER_PAD_WORDS)
                self.assertTrue(np.all(c.reserved == 0))
                for l in range(f.leaf_count):
                    points = n[leaf == l].reshape(-1, 3)
                    # every stored vertex is named, each distinct lattice point stored once, at
                    # the fewest bits per axis and the fewest index bits
                    self.assertEqual(named[l].tolist(), list(range(len(named[l]))))
                    self.assertEqual(len(np.unique(points, axis=0)), len(named[l]))
                    fields = (points - c.base[l]) >> c.shift[l]
                    self.assertEqual(c.base[l].tolist(), points.min(axis=0).tolist())
                    self.assertEqual(c.width[l].tolist(),
                                     [bit_length(fields[:, a].max()) for a in range(3)])
                    self.assertEqual(int(c.index_width[l]), max(1, bit_length(len(named[l]) - 1)))
                self.assertTrue(np.all((n >= 0) & (n <= q.LATTICE_CELLS)))
                self.assertEqual(f.check_tree(), f.tree_depth)
                f.check_conservative()
                _, present = f.decoded_triangles()
                seen |= {"several clusters"} if f.leaf_count > 1 else set()
                seen |= {"lone triangle"} if not present[1::2].all() else set()
                seen |= {"zero-width field"} if np.any(c.width == 0) else set()
                seen |= {"24-bit field"} if np.any(c.width == q.MAX_CLUSTER_WIDTH) else set()
                seen |= {"shift 0"} if np.any(c.shift == 0) else set()
                seen |= {"framed"} if f.frame_exponent is not None else set()
                seen |= {"inner nodes"} if f.tree_depth > 1 else set()
                m = f.cluster_materials
                seen |= {"palette"} if m is not None and np.any(m[:f.leaf_count] & q.CLUSTER_PALETTE_FLAG) else set()
        self.assertEqual(seen, {"several clusters", "lone triangle", "zero-width field",
                                "24-bit field", "shift 0", "framed", "inner nodes", "palette"})

    def test_bit_streams_against_plain_integers(self):
        """The vectorised decode against a reading of ClusterData as one little-endian integer:
        bit b of the stream is bit b of it (bit b % 32 of word b / 32)."""
        for path in CLUSTER_VECTOR_FILES:
            with self.subTest(vector_name(path)):
                f = q.read(path)
                c = f.cluster_fields()
                stream = int.from_bytes(f.payload(q.CLUSTER_DATA), "little")
                bits = lambda at, width: (stream >> at) & ((1 << width) - 1)  # noqa: E731
                corners, n = f.cluster_corners().tolist(), f.lattice_points().tolist()
                for l in range(f.leaf_count):
                    b, e = int(f.begin[l]), int(f.begin[l + 1])
                    iw, shift = int(c.index_width[l]), int(c.shift[l])
                    base, width = c.base[l].tolist(), c.width[l].tolist()
                    index_at = 32 * int(c.data_begin[l])
                    vertex_at = 32 * (int(c.data_begin[l]) + (4 * (e - b) * iw + 31) // 32)
                    for j in range(e - b):
                        for k in range(4):
                            i = bits(index_at + (4 * j + k) * iw, iw)
                            self.assertEqual(corners[b + j][k], i)
                            at = vertex_at + i * sum(width)
                            for a in range(3):
                                field = bits(at, width[a])
                                self.assertEqual(n[b + j][k][a], base[a] + (field << shift))
                                at += width[a]
                # the decode: float32(origin + float32(float32(n) * step)), as every lattice vertex
                origin = f.lattice["origin"][0].astype(np.float32)
                step = np.float32(f.lattice["step"][0])
                expected = (origin + np.asarray(n, np.float32) * step).astype(np.float32)
                self.assertEqual(f.decoded_vertices().tobytes(), expected.tobytes())

    def test_cluster_field_reads_across_words(self):
        """§6.11 fields (decode.h cluster_field): anywhere in two words, up to 24 bits."""
        f = q.read(vector_bytes("lone.clusters.qbvh16"))
        rng = random.Random(7)
        words = np.array([rng.getrandbits(32) for _ in range(9)], np.uint32)
        f.cluster_data = words
        stream = int.from_bytes(words.astype("<u4").tobytes(), "little")
        for bit in list(range(0, 8 * 32 - 24)) + [8 * 32 - 1]:
            for width in (0, 1, 7, 9, 17, 24):
                with self.subTest(bit=bit, width=width):
                    self.assertEqual(int(f.cluster_field(bit, width)),
                                     (stream >> bit) & ((1 << width) - 1))

    def test_zero_width_field_at_the_very_end(self):
        """grid2x2.clusters is flat in z (width 0): its last vertex's z field starts right
        after the cluster's words, at the first padding word (a two-word read of it, as
        cluster_field did with one padding word, took the word past ClusterData). Its value is
        base[2] all the same, and this reader reads nothing past the section."""
        f = q.read(vector_bytes("grid2x2.clusters.qbvh16"))
        c = f.cluster_fields()
        self.assertEqual(c.width[-1].tolist()[2], 0)
        stride = int(c.width[-1].sum())
        quads = int(f.begin[-1] - f.begin[-2])
        vertex_begin = int(c.data_begin[-1] + q.cluster_index_words(quads, c.index_width[-1]))
        last = int(f.cluster_corners().max())
        z_bit = 32 * vertex_begin + (last + 1) * stride  # the z field (no bits) after x and y
        self.assertEqual(z_bit // 32, len(f.cluster_data) - q.CLUSTER_PAD_WORDS)
        self.assertTrue(np.all(f.lattice_points()[..., 2] == c.base[-1, 2]))

    # -- the quad-leaf twin: the same options without --leaves clusters ---------------------
    # The committed wide-node vectors that are such twins (compiled with the same options and
    # the same quads; not tetra's, made before the compiler paired tetra's quads differently).
    COMMITTED_TWINS = {"grid2x2.clusters": "grid2x2.wide-nodes",
                       "strip.clusters": "strip.wide-nodes",
                       "lone.clusters": "lone.wide-nodes",
                       "grid2x2.clusters-w2": "grid2x2.wide-nodes-w2",
                       "strip.clusters-w2": "strip.wide-nodes-w2",
                       "grid2x2-materials.clusters": "grid2x2-materials.wide-nodes"}

    def assertTwins(self, clustered, quads):
        """The clustered file decodes bit for bit to the vertices, triangles and tree of the
        quad-leaf file it was made from."""
        self.assertTrue(clustered.clustered and quads.wide and not quads.clustered)
        for name in ("primitive_count", "triangle_count", "leaf_count", "node_pair_count",
                     "tree_depth", "max_leaf_primitives", "scene_min", "scene_max",
                     "box_grid_origin", "box_grid_step"):
            self.assertEqual(getattr(clustered, name), getattr(quads, name), name)
        for t in (q.WIDE_NODES_Q8, q.LEAF_PRIMITIVE_BEGIN, q.VERTEX_LATTICE, q.SCENE_FRAME):
            self.assertEqual(clustered.payload(t), quads.payload(t), q.SECTION_NAMES[t])
        self.assertEqual(clustered.lattice_points().tolist(), quads.lattice_points().tolist())
        self.assertEqual(clustered.decoded_vertices().tobytes(), quads.decoded_vertices().tobytes())
        self.assertEqual(clustered.lone().tolist(), quads.lone().tolist())
        # each primitive's material, from ClusterMaterials against MaterialIds (§6.12, §6.8)
        self.assertEqual(clustered.materials().tolist(), quads.materials().tolist())
        self.assertNotIn(q.MATERIAL_IDS, clustered.known)
        self.assertEqual(q.CLUSTER_MATERIALS in clustered.known, q.MATERIAL_IDS in quads.known)
        tc, pc = clustered.decoded_triangles()
        tq, pq = quads.decoded_triangles()
        self.assertEqual(pc.tolist(), pq.tolist())
        self.assertEqual(tc[pc].tobytes(), tq[pq].tobytes())

    def test_same_triangles_as_the_committed_twins(self):
        """Where a committed wide-node vector is the twin: the same decode, and the same rays
        and C++ hits (its traversal of clusters answers as of quads)."""
        for name, twin in self.COMMITTED_TWINS.items():
            with self.subTest(name):
                options = "--mode watertight --nodes wide --leaves clusters --leaf-size 1".split()
                if twin.endswith("-w2"):
                    options += ["--node-width", "2"]
                self.assertEqual(cluster_recipes()[name][1], options)
                self.assertTwins(q.read(vector_bytes(name + ".qbvh16")),
                                 q.read(vector_bytes(twin + ".qbvh16")))
                for suffix in (".rays.npy", ".hits.npy"):
                    self.assertEqual(vector_bytes(name + suffix), vector_bytes(twin + suffix),
                                     suffix)

    def test_same_triangles_as_a_compiled_twin(self):
        """Every clustered vector against its twin compiled now (its regenerate.sh options
        without --leaves clusters), where the compiler still makes the vector itself byte for
        byte (otherwise the twin made now need not be the vector's)."""
        cli = reference_cli()
        if cli is None:
            self.skipTest("no qbvh16 tool (set QBVH16_CLI)")
        compared = 0
        with tempfile.TemporaryDirectory() as d:
            for name, (source, options) in sorted(cluster_recipes().items()):
                with self.subTest(name):
                    self.assertIn("clusters", options)
                    at = options.index("--leaves")
                    self.assertEqual(options[at:at + 2], ["--leaves", "clusters"])
                    again = os.path.join(d, name + ".qbvh16")
                    twin = os.path.join(d, name + ".twin.qbvh16")
                    compile_vector(cli, source, options, again)
                    if read_bytes(again) != vector_bytes(name + ".qbvh16"):
                        continue  # the compiler has changed since the vector was made
                    compile_vector(cli, source, options[:at] + options[at + 2:], twin)
                    t = q.read(twin)
                    self.assertTwins(q.read(again), t)
                    if "--max-error-relative" in options:  # the twin keeps 32-bit offsets
                        self.assertIn(q.QUADS_HIGH16, t.known)
                    compared += 1
        self.assertGreaterEqual(compared, len(self.COMMITTED_TWINS))

    # -- damaged files ------------------------------------------------------------------------
    def _headers(self, f, leaf, **changes):
        """ClusterHeaders of `f` with cluster `leaf`'s fields changed (base, width: per-axis
        lists; shift, index_width, data_begin, reserved)."""
        c = f.cluster_fields()
        fields = dict(base=c.base[leaf].tolist(), width=c.width[leaf].tolist(),
                      shift=int(c.shift[leaf]), index_width=int(c.index_width[leaf]),
                      data_begin=int(c.data_begin[leaf]), reserved=int(c.reserved[leaf]))
        fields.update(changes)
        headers = f.cluster_headers.copy()
        headers[leaf] = cluster_header(**fields)
        return with_payload(f, q.CLUSTER_HEADERS, headers.tobytes())

    def _with_corner(self, f, quad, k, index):
        """ClusterData of `f` with index k of quad `quad` set to `index` (which must fit)."""
        c = f.cluster_fields()
        leaf = int(f.primitive_leaf()[quad])
        iw = int(c.index_width[leaf])
        assert index < 1 << iw
        stream = int.from_bytes(f.payload(q.CLUSTER_DATA), "little")
        at = 32 * int(c.data_begin[leaf]) + (4 * (quad - int(f.begin[leaf])) + k) * iw
        stream = stream & ~(((1 << iw) - 1) << at) | index << at
        return with_payload(f, q.CLUSTER_DATA, stream.to_bytes(4 * len(f.cluster_data), "little"))

    def _rejected_by_both(self, data, *words):
        """Rejected by this reader, naming `words`, and (where the tool is here) by the C++
        reader too."""
        message = self.assertRejected(data, *words)
        cli = reference_cli()
        if cli is not None:
            self.assertFalse(cpp_accepts(cli, data),
                             f"the C++ reader accepts what this one rejects: {message}")
        return message

    def test_damaged_headers_are_rejected(self):
        for name in ("grid2x2.clusters-w2.qbvh16", "strip.clusters-w2.qbvh16",
                     "strip.clusters-budget.qbvh16"):
            f = q.read(vector_bytes(name))
            c = f.cluster_fields()
            last = f.leaf_count - 1
            shifted = int(np.argmax(c.shift > 0)) if np.any(c.shift > 0) else None
            cases = [
                (0, dict(shift=15), ("R33g", "cluster 0", "shift 15")),
                (last, dict(shift=15), ("R33g", f"cluster {last}", "shift 15")),
                (0, dict(index_width=0), ("R33g", "index width 0")),
                (0, dict(index_width=10), ("R33g", "index width 10")),
                (0, dict(reserved=1), ("R33g", "reserved")),
                (0, dict(width=[25] + c.width[0].tolist()[1:]), ("R33g", "axis 0", "25 bits")),
                (0, dict(data_begin=1), ("R33g", "data_begin 1, expected 0")),
                (last, dict(data_begin=len(f.cluster_data)),
                 ("R33g", "run past ClusterData" if last else "data_begin")),
            ]
            if shifted is not None:
                base = c.base[shifted].tolist()
                cases.append((shifted, dict(base=[base[0] + 1] + base[1:]),
                              ("R33g", "multiple of its step")))
            if f.leaf_count > 1:  # cluster 1 starting inside cluster 0's index stream
                cases.append((1, dict(data_begin=0), ("R33g", "cluster 0", "index stream")))
            # a vertex with a field above 0 on an axis whose base is the lattice's last step
            axis = int(np.argmax(c.width[0] > 0))
            top = c.base[0].tolist()
            top[axis] = q.LATTICE_CELLS - (1 << int(c.shift[0]))
            cases.append((0, dict(base=top), ("R33g", "outside the lattice")))
            for leaf, changes, words in cases:
                with self.subTest(name, leaf=leaf, changes=changes):
                    self._rejected_by_both(self._headers(f, leaf, **changes), *words)

    def test_damaged_indices_are_rejected(self):
        for name in ("grid2x2.clusters.qbvh16", "strip.clusters-w2.qbvh16", "lone.clusters.qbvh16"):
            f = q.read(vector_bytes(name))
            c = f.cluster_fields()
            leaf = f.primitive_leaf()
            corners = f.cluster_corners()
            quad = int(f.begin[-2])  # the first quad of the last cluster
            stored = int(corners[leaf == leaf[quad]].max()) + 1
            # the cluster's words hold whole vertices up to the next cluster's data (or the
            # section's padding): an index at or past that count names bits outside them
            index_words = int(q.cluster_index_words(int(f.begin[-1]) - quad, c.index_width[-1]))
            last = len(f.cluster_data) - q.CLUSTER_PAD_WORDS  # one past the cluster's words
            room = (last - int(c.data_begin[-1]) - index_words) * 32
            capacity = room // int(c.width[-1].sum())
            iw = int(c.index_width[-1])
            with self.subTest(name, case="past the vertices"):
                self.assertLess(capacity, 1 << iw, "no index this wide reaches past the vertices")
                self._rejected_by_both(self._with_corner(f, quad, 1, capacity), "R33g",
                                       f"names vertex {capacity}", f"hold {capacity} vertices")
            with self.subTest(name, case="an unused vertex slot is fine"):
                if stored < capacity:  # the words' slack (under a word) may hold one more vertex
                    q.read(self._with_corner(f, quad, 1, stored))
            # quad 0 made a lone triangle (index 3 = index 2), or a lone one made whole: the
            # header's triangle count no longer holds
            lone = corners[0, 3] == corners[0, 2]
            with self.subTest(name, case="lone made whole" if lone else "made lone"):
                self.assertNotEqual(int(corners[0, 0]), int(corners[0, 2]))
                made = self._with_corner(f, 0, 3, int(corners[0, 0 if lone else 2]))
                self._rejected_by_both(made, "R33g", "triangle_count")
            with self.subTest(name, case="triangle_count"):
                self._rejected_by_both(rebuild(f, triangle_count=f.triangle_count + 1),
                                       "R33g", "triangle_count")

    def test_cluster_materials(self):
        """§6.12: grid2x2-materials.clusters keeps its three materials in one palette (its four
        quads in one cluster), each quad's the source's; R33h refuses damaged palettes and
        ClusterMaterials where it has no place, in this reader and the C++ one."""
        f = q.read(vector_bytes("grid2x2-materials.clusters.qbvh16"))
        m = f.cluster_materials
        self.assertNotIn(q.MATERIAL_IDS, f.known)
        self.assertEqual(f.leaf_count, 1)
        self.assertEqual(int(m[0]), q.CLUSTER_PALETTE_FLAG | 1)  # the palette after the entry
        # 3 materials, 2 bits each, an index a quad (no quad joins two materials)
        self.assertEqual(q.cluster_palette_head(int(m[1])), (3, 2, 0, 0))
        self.assertEqual(len(m), 1 + q.cluster_palette_words(3, 2, 4, 0))
        # each quad's material against the source's usemtl groups (red 0, green 1, blue 2 in
        # order of first use): decoded quad centres say which quad of the grid it is
        tri, _ = f.decoded_triangles()
        centre = tri[0::2].mean(axis=1)  # the quad's first triangle
        source = {(0, 0): 0, (1, 0): 1, (0, 1): 0, (1, 1): 2}
        expected = [source[(int(c[0] >= 1), int(c[1] >= 1))] for c in f.world_points(centre)]
        self.assertEqual(f.materials().tolist(), np.repeat(expected, 2).tolist())  # two hit ids a quad
        base = [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]
        words = m.copy()

        def with_words(**at):
            w = words.copy()
            for i, v in at.items():
                w[int(i[1:])] = v
            return with_payload(f, q.CLUSTER_MATERIALS, w.tobytes())

        cases = [
            (with_words(w0=q.CLUSTER_PALETTE_FLAG | 2), ("R33h", "out of order")),
            (with_words(w1=1 | 2 << 9), ("R33h", "1 materials for 4 quads")),
            (with_words(w1=9 | 2 << 9), ("R33h", "9 materials for 4 quads")),
            (with_words(w1=3), ("R33h", "0 bits wide")),
            (with_words(w1=3 | 2 << 9 | 1 << 15), ("R33h", "reserved bits")),
            (with_words(w1=3 | 31 << 9), ("R33h", "runs past the section")),
            (with_words(w3=int(words[3]) | 0xC0), ("R33h", "quad 3 names entry 3 of 3")),
            (with_payload(f, q.CLUSTER_MATERIALS, m.tobytes() + bytes(4)), ("R33h", "holds 5 words")),
            (with_payload(f, q.CLUSTER_MATERIALS, m.tobytes()[:-1]), ("R33h", "whole number")),
            (rebuild(f, [(q.MATERIAL_IDS if t == q.CLUSTER_MATERIALS else t, fl, d) for t, fl, d in base]),
             ("R33h", "MaterialIds")),
        ]
        g = q.read(vector_bytes("grid2x2.wide-nodes.qbvh16"))
        extra = [(s.type, s.flags, g.data[s.offset:s.offset + s.size]) for s in g.sections]
        cases.append((rebuild(g, extra + [(q.CLUSTER_MATERIALS, 0, bytes(4 * g.leaf_count))]),
                      ("R33h", "ClusterMaterials")))
        for i, (damaged, expect) in enumerate(cases):
            with self.subTest(case=i, words=expect):
                self._rejected_by_both(damaged, *expect)
        # a palette of one material named by every quad is no palette; an entry naming the
        # material itself (bit 31 clear, no palette) is a file this reader reads
        single = np.array([2], np.uint32)
        self.assertEqual(q.read(with_payload(f, q.CLUSTER_MATERIALS, single.tobytes())).materials().tolist(),
                         [2] * 8)

    def test_sections_and_feature_bits(self):
        """R33f: bit 4 with bit 3; ClusterHeaders of 16 bytes a leaf and ClusterData of whole
        words, at least the padding, in the place of QuadsQ16 and LeafDecodeLattice; and neither
        without bit 4."""
        f = q.read(vector_bytes("strip.clusters-w2.qbvh16"))
        base = [(s.type, s.flags, f.data[s.offset:s.offset + s.size]) for s in f.sections]
        data = f.payload(q.CLUSTER_DATA)
        without = lambda t: rebuild(f, [s for s in base if s[0] != t])  # noqa: E731
        headers = f.payload(q.CLUSTER_HEADERS)
        cases = [
            (rebuild(f, feature_flags=f.feature_flags & ~q.FEATURE_CLUSTERS),
             ("R33f", "ClusterHeaders")),
            (without(q.CLUSTER_HEADERS), ("R33f", "ClusterHeaders", "missing")),
            (without(q.CLUSTER_DATA), ("R33f", "ClusterData", "missing")),
            (without(q.VERTEX_LATTICE), ("R33f", "VertexLattice", "missing")),
            (with_payload(f, q.CLUSTER_HEADERS, headers[:-16]), ("R33f", "ClusterHeaders")),
            (with_payload(f, q.CLUSTER_DATA, data + b"\0"), ("R33f", "whole number")),
            (with_payload(f, q.CLUSTER_DATA, b""), ("R33f", "at least")),
            (with_payload(f, q.CLUSTER_DATA, bytes(4 * q.CLUSTER_PAD_WORDS - 4)),
             ("R33f", "at least")),
            (with_payload(f, q.CLUSTER_DATA, data[:-4]), ("R33g",)),  # a padding word short
            (rebuild(f, base + [(q.QUADS_Q16, 1, bytes(24 * f.primitive_count))]),
             ("R33f", "QuadsQ16")),
            (rebuild(f, base + [(q.LEAF_DECODE_LATTICE, 1, bytes(16 * f.leaf_count))]),
             ("R33f", "LeafDecodeLattice")),
        ]
        # cluster sections in a quad-leaf wide file, and bit 4 without bit 3 in a pair tree
        g = q.read(vector_bytes("strip.wide-nodes-w2.qbvh16"))
        extra = [(s.type, s.flags, g.data[s.offset:s.offset + s.size]) for s in g.sections]
        cases.append((rebuild(g, extra + [(q.CLUSTER_HEADERS, 1, bytes(16 * g.leaf_count))]),
                      ("R33f", "ClusterHeaders")))
        h = q.read(vector_bytes("strip.watertight.qbvh16"))
        cases.append((rebuild(h, feature_flags=h.feature_flags | q.FEATURE_CLUSTERS),
                      ("R33f", "bit 3")))
        for i, (damaged, words) in enumerate(cases):
            with self.subTest(case=i, words=words):
                self._rejected_by_both(damaged, *words)
        # the lattice's own checks hold in a clustered file too
        lat = f.lattice.copy()
        lat["step"][0] *= np.float32(1.5)
        self._rejected_by_both(with_payload(f, q.VERTEX_LATTICE, lat.tobytes()),
                               "R33a", "power of two")


class TestInstances(unittest.TestCase):
    """Format 1.5 instanced scenes (feature bit 5, ObjectTable, ObjectFiles, Instances, §5,
    §6.13, §7.8, §8.9, R36a-R36e), made by `qbvh16 link` from objects compiled now."""

    assertRejected = TestDamage.assertRejected
    _rejected_by_both = TestClusters._rejected_by_both

    # (name, source, compile options): objects of every mode and tree, one framed (§7.6)
    OBJECTS = [
        ("tetra.wide", "tetra.obj", "--mode watertight --nodes wide --leaf-size 1"),
        ("strip.paper", "strip.off", "--mode paper --leaf-size 1"),
        ("grid2x2.float", "grid2x2.obj", "--mode float --leaf-size 2"),
        ("tetra.clusters-framed", "tetra.obj",
         "--mode watertight --nodes wide --leaves clusters --leaf-size 1 --frame always"),
        ("strip.precise", "strip.off",
         "--mode watertight --nodes pairs --leaf-size 1 --max-error-relative 1e-6"),
    ]
    C30, S30 = 0.8660254037844387, 0.5  # a rotation whose entries round to float32
    INSTANCES = [  # close together, so that rays pass through several instances' boxes
        {"object": 0},
        {"object": 1, "transform": [[0.75, 0, 0, -1], [0, 0.75, 0, -1], [0, 0, 0.75, 0.3]], "id": 7},
        {"object": 2, "transform": [[C30, -S30, 0, -0.5], [S30, C30, 0, 0.1], [0, 0, 1, 0.3]]},
        {"object": 3, "transform": [[0.5, 0.1, 0, 0.6], [0, 0.5, 0, 0.2], [0, 0, 0.25, 1], [0, 0, 0, 1]],
         "id": 4000000000},
        {"object": 0, "transform": [[-1, 0, 0, 2], [0, 1, 0, 1], [0, 0, 1, 0]]},  # a mirror
        {"object": 4, "transform": [[1, 0, 0, -0.5], [0, 0, -1, 2.2], [0, 1, 0, -0.5]]},
        # instance 1 again: every hit ties with instance 1's, which §8.9 keeps
        {"object": 1, "transform": [[0.75, 0, 0, -1], [0, 0.75, 0, -1], [0, 0, 0.75, 0.3]], "id": 8},
    ]

    @classmethod
    def setUpClass(cls):
        cls.cli = reference_cli()
        if cls.cli is None:
            raise unittest.SkipTest("no qbvh16 tool (set QBVH16_CLI)")
        cls._dir = tempfile.TemporaryDirectory()
        d = cls.dir = cls._dir.name
        cls.object_paths = []
        for name, source, options in cls.OBJECTS:
            path = os.path.join(d, name + ".qbvh16")
            compile_vector(cls.cli, source, options.split(), path)
            cls.object_paths.append(path)
        scene = {"objects": [os.path.basename(p) for p in cls.object_paths], "instances": cls.INSTANCES}
        with open(os.path.join(d, "scene.json"), "w", encoding="utf-8") as fh:
            json.dump(scene, fh)
        cls.scene_path = os.path.join(d, "scene.qbvh16")
        cls.two_path = os.path.join(d, "two.qbvh16")
        cls.run_cli("link", os.path.join(d, "scene.json"), "-o", cls.scene_path)
        cls.run_cli("link", *cls.object_paths[:2], "-o", cls.two_path)

    @classmethod
    def tearDownClass(cls):
        cls._dir.cleanup()

    @classmethod
    def run_cli(cls, *args):
        return subprocess.run([cls.cli, "-q", *args], check=True, capture_output=True, text=True).stdout

    def info(self, path):
        return json.loads(self.run_cli("info", path, "--json"))

    def trace(self, path, rays, *options):
        rays_path, hits_path = os.path.join(self.dir, "rays.npy"), os.path.join(self.dir, "hits.npy")
        np.save(rays_path, np.asarray(rays, np.float32))
        self.run_cli("trace", path, "--rays", rays_path, "--out", hits_path, *options)
        return load_hits(hits_path)

    def ray_set(self, path, kind, count=1000):
        out = os.path.join(self.dir, f"{kind}.rays.npy")
        self.run_cli("rays", path, "--kind", kind, "--count", str(count), "--width", "64", "--height", "48",
                     "--seed", "5", "-o", out)
        return np.load(out)

    # -- reading ----------------------------------------------------------------------------
    def test_reads_a_linked_scene(self):
        s = q.read(self.scene_path)
        self.assertTrue(s.instanced)
        self.assertEqual((s.mode, s.version_major, s.version_minor), ("instanced", 1, 5))
        self.assertEqual(s.feature_flags & q.REQUIRED_FEATURE_MASK, q.FEATURE_INSTANCES)
        self.assertFalse(s.quantized or s.wide or s.clustered)
        self.assertEqual(set(s.known), {q.NODE_PAIRS_F32, q.INSTANCES, q.OBJECT_TABLE, q.OBJECT_FILES,
                                        q.METADATA})
        self.assertEqual((s.leaf_count, s.primitive_count, s.max_leaf_primitives),
                         (len(self.INSTANCES), len(self.INSTANCES), 1))
        self.assertEqual((s.box_grid_origin, s.box_grid_step), ((0.0, 0.0, 0.0), 0.0))
        # the objects: each the file compiled, byte for byte, where ObjectTable says (offsets from
        # the start of the file, 64-byte aligned, in order inside ObjectFiles)
        self.assertEqual(len(s.objects), len(self.OBJECTS))
        files = s.known[q.OBJECT_FILES]
        end = files.offset
        for k, (o, path) in enumerate(zip(s.objects, self.object_paths)):
            with self.subTest(object=k):
                self.assertIsInstance(o, q.QbvhFile)
                self.assertFalse(o.instanced)
                self.assertEqual(o.data, read_bytes(path))
                alone = q.read(path)
                self.assertEqual((o.mode, o.wide, o.clustered, o.triangle_count),
                                 (alone.mode, alone.wide, alone.clustered, alone.triangle_count))
                offset, size = (int(x) for x in s.object_table[k])
                self.assertEqual(s.data[offset:offset + size], o.data)
                self.assertEqual((offset % 64, size), (0, o.file_size))
                self.assertGreaterEqual(offset, end)
                end = offset + size
                self.assertEqual(o.name, f"{self.scene_path} object {k}")
        self.assertLessEqual(end, files.offset + files.size)
        self.assertIsNotNone(s.objects[3].frame_exponent)  # the framed one
        # the instances as linked: object, user id (default: the index), to_world rounded to float32
        inst = s.instances
        self.assertEqual(inst.dtype, q.INSTANCE_RECORD_DT)
        self.assertEqual(inst["object"].tolist(), [e["object"] for e in self.INSTANCES])
        self.assertEqual(inst["user_id"].tolist(), [e.get("id", i) for i, e in enumerate(self.INSTANCES)])
        for i, e in enumerate(self.INSTANCES):
            with self.subTest(instance=i):
                m = np.array(e.get("transform", np.eye(4)[:3]), np.float64)[:3]
                self.assertEqual(inst["to_world"][i].tobytes(), m.astype("<f4").tobytes())
                # to_object: the inverse of the stored to_world (in double, rounded to float)
                w = np.vstack([inst["to_world"][i].astype(np.float64), [0, 0, 0, 1]])
                o = np.vstack([inst["to_object"][i].astype(np.float64), [0, 0, 0, 1]])
                np.testing.assert_allclose(o, np.linalg.inv(w), rtol=2**-22, atol=2**-22)
        self.assertEqual(s.instances["to_object"][2].dtype, np.float32)
        self.assertEqual(s.triangle_count, sum(s.objects[e["object"]].triangle_count for e in self.INSTANCES))
        # the tree: a float pair tree over the instances, each reached once
        self.assertEqual(s.check_tree(), s.tree_depth)
        self.assertGreater(s.tree_depth, 1)
        lo, hi = s.node_boxes()
        self.assertEqual((lo.shape, lo.dtype), ((s.node_pair_count, 2, 3), np.float32))
        info = s.node_info()
        leaves = sorted(int(w) & q.NODE_INDEX_MASK for w in info.ravel() if w != q.EMPTY_NODE and w & q.LEAF_BIT)
        self.assertEqual(leaves, list(range(s.leaf_count)))
        s.check_conservative()  # every instance's box holds its object where to_world puts it
        # identity placements: `link a b`
        t = q.read(self.two_path)
        self.assertEqual(t.instances["object"].tolist(), [0, 1])
        self.assertEqual(t.instances["user_id"].tolist(), [0, 1])
        for i in range(2):
            self.assertEqual(t.instances["to_world"][i].tolist(), np.eye(4)[:3].tolist())
            self.assertEqual(t.instances["to_object"][i].tolist(), np.eye(4)[:3].tolist())
        self.assertEqual([o.data for o in t.objects], [read_bytes(p) for p in self.object_paths[:2]])

    def test_counts_match_cpp_info(self):
        for path in (self.scene_path, self.two_path):
            with self.subTest(os.path.basename(path)):
                s = q.read(path)
                e = self.info(path)
                self.assertEqual((e["mode"], e["version"], e["tree"]), ("instanced", "1.5", "pairs"))
                self.assertEqual(e["instances"], len(s.instances))
                self.assertEqual(e["leaves"], s.leaf_count)
                self.assertEqual(e["primitives"], s.primitive_count)
                self.assertEqual(e["node_pairs"], s.node_pair_count)
                self.assertEqual(e["tree_depth"], s.tree_depth)
                self.assertEqual(e["triangles"], s.triangle_count)
                self.assertEqual(e["max_leaf_primitives"], s.max_leaf_primitives)
                self.assertEqual(e["bytes_total"], s.file_size)
                self.assertEqual((e["scene_min"], e["scene_max"]), (list(s.scene_min), list(s.scene_max)))
                self.assertEqual(e["metadata"], s.metadata())
                self.assertEqual([(x.name, x.offset, x.size, x.required) for x in s.sections],
                                 [(x["type"], x["offset"], x["size"], x["required"]) for x in e["sections"]])
                self.assertEqual(e["object_bytes"], sum(o.file_size for o in s.objects))
                uses = np.bincount(s.instances["object"], minlength=len(s.objects)).tolist()
                self.assertEqual(len(e["objects"]), len(s.objects))
                for k, (o, eo) in enumerate(zip(s.objects, e["objects"])):
                    self.assertEqual((eo["mode"], eo["triangles"], eo["bytes"], eo["instances"],
                                      eo["version"], eo["tree"]),
                                     (o.mode, o.triangle_count, o.file_size, uses[k],
                                      f"{o.version_major}.{o.version_minor}", "wide" if o.wide else "pairs"), k)

    def test_one_level_api_refuses_an_instanced_scene(self):
        s = q.read(self.scene_path)
        for call in (lambda: s.triangles, lambda: s.quads, lambda: s.begin, lambda: s.lattice,
                     s.decoded_triangles, s.decoded_vertices, s.materials, s.quad_offsets, s.lone,
                     s.primitive_leaf, s.lattice_points, s.cluster_fields, s.primitive_bounds,
                     lambda: s.hit_id_count, s.wide_child_boxes):
            with self.assertRaises(ValueError):
                call()
        self.assertFalse(hasattr(s, "triangles"))  # an AttributeError too
        with self.assertRaises(AttributeError):
            s.no_such_attribute  # noqa: B018
        f = q.read(vector_bytes("tetra.float.qbvh16"))  # and one-level files keep their API
        self.assertFalse(f.instanced)
        self.assertEqual((f.objects, f.instances, f.object_table), (None, None, None))
        self.assertFalse(hasattr(f, "quads"))
        with self.assertRaises(ValueError):
            f.rays_to_instance(0, np.zeros((1, 8), np.float32))

    def test_conservativeness_of_the_instance_boxes(self):
        """§6.13: a leaf box one float step in from its object's moved box no longer holds it;
        the file still reads (§11 does not check it), check_conservative() says so."""
        s = q.read(self.scene_path)
        info = s.node_info()
        pair, slot = (int(x) for x in np.argwhere((info != q.EMPTY_NODE) & (info >= q.LEAF_BIT))[0])
        lo, hi = s.node_boxes()
        # the instance's box exceeds its object's by the writer's pad: pull it in past that
        pairs = s.node_pairs.copy()
        key = f"hi{slot}"
        pairs[key][pair, 0] = lo[pair, slot, 0] + np.float32(0.5) * (hi[pair, slot, 0] - lo[pair, slot, 0])
        g = q.read(with_payload(s, q.NODE_PAIRS_F32, pairs.tobytes()))
        with self.assertRaises(q.QbvhFormatError) as cm:
            g.check_conservative()
        self.assertIn("§6.13", str(cm.exception))
        self.assertIn(f"instance {int(info[pair, slot]) & q.NODE_INDEX_MASK}", str(cm.exception))

    # -- queries, §7.8 and §8.9 ---------------------------------------------------------------
    def test_ray_transform_arithmetic(self):
        """§7.8: float32 products and sums in the stated order, not fused, no translation on
        directions; a -0 direction component stays -0."""
        s = q.read(self.scene_path)
        rays = np.array([[0.1, -0.7, 3.3, 0.0, -0.0, 1e-3, -2.5, np.inf],
                         [1e30, 3.0, -1e-30, -1.0, 0.3, -0.0, 0.0, 7.0]], np.float32)
        for i, inst in enumerate(s.instances):
            m = inst["to_object"]
            got = s.rays_to_instance(i, rays)
            for r in range(len(rays)):
                o, d = rays[r, 0:3], rays[r, 4:7]
                for a in range(3):
                    x = np.float32(np.float32(np.float32(m[a, 0] * o[0]) + np.float32(m[a, 1] * o[1])) +
                                   np.float32(m[a, 2] * o[2])) + m[a, 3]
                    y = np.float32(np.float32(m[a, 0] * d[0]) + np.float32(m[a, 1] * d[1])) + np.float32(m[a, 2] * d[2])
                    self.assertEqual(np.float32(got[r, a]).tobytes(), np.float32(x).tobytes())
                    self.assertEqual(np.float32(got[r, 4 + a]).tobytes(), np.float32(y).tobytes())
                self.assertEqual(got[r, [3, 7]].tobytes(), rays[r, [3, 7]].tobytes())
        # the identity keeps every ray without a zero coordinate (-0 + +0 makes a -0 +0)
        t = q.read(self.two_path)
        rays[:, 3] = 0.25
        rays[rays == 0] = np.float32(0.125)
        self.assertEqual(t.rays_to_instance(0, rays).tobytes(), rays.tobytes())

    def test_closest_hits_match_cpp_bit_for_bit(self):
        """The §8.9 closest hit by brute force (every instance, every triangle, §7.8 and §8.3 in
        float32) against `qbvh16 trace`: t, u, v, prim and instance bit for bit, for camera,
        diffuse, shadow and random rays; and any-hit (§8.9) hits exactly where closest hits are,
        each the §8.3 hit of the triangle and instance it names."""
        s = q.read(self.scene_path)
        counts = {}
        for kind in ("camera", "diffuse", "shadow", "random"):
            with self.subTest(kind):
                rays = self.ray_set(self.scene_path, kind)
                hits = self.trace(self.scene_path, rays)
                self.assertEqual(hits.dtype, INSTANCE_HIT_DTYPE)
                mine = instanced_closest_hits(s, rays)
                found = mine["prim"] != q.INVALID_ID
                counts[kind] = (len(rays), int(found.sum()), sorted(set(mine["instance"][found].tolist())))
                for name in INSTANCE_HIT_DTYPE.names:
                    self.assertEqual(hits[name].tobytes(), mine[name].tobytes(), name)
                self.assertEqual(hits.tobytes(), mine.tobytes())
                any_hits = self.trace(self.scene_path, rays, "--any-hit")
                self.assertEqual((any_hits["prim"] != q.INVALID_ID).tolist(), found.tolist())
                for r in np.nonzero(found)[0]:
                    h = any_hits[r]
                    i = int(h["instance"])
                    o = s.objects[int(s.instances["object"][i])]
                    moved = o.rays_to_local(s.rays_to_instance(i, rays[r:r + 1]))
                    tris, _ = o.decoded_triangles()
                    hit, t, u, v = watertight_intersect(moved, tris[int(h["prim"])][None])
                    self.assertTrue(hit[0])
                    t = o.t_to_world(t, s.rays_to_instance(i, rays[r:r + 1]))
                    self.assertEqual(np.array([t[0], u[0], v[0]], "<f4").tobytes(),
                                     np.array([h["t"], h["u"], h["v"]], "<f4").tobytes())
        # every instance answered some ray, the tie of instances 1 and 6 always went to 1
        self.assertGreater(counts["camera"][1], 200, counts)
        self.assertGreater(sum(c[1] for c in counts.values()) - counts["camera"][1], 50, counts)
        seen = set().union(*(c[2] for c in counts.values()))
        self.assertEqual(seen, set(range(len(self.INSTANCES))) - {6}, counts)

    def test_one_level_hits_have_no_instance_field(self):
        """§14: the hit file's dtype tells the two kinds apart."""
        f = self.object_paths[0]
        rays = self.ray_set(f, "camera")
        hits = self.trace(f, rays)
        self.assertEqual(hits.dtype, HIT_DTYPE)
        self.assertEqual(hits.tobytes(), closest_hits(q.read(f), rays).tobytes())
        bad = os.path.join(self.dir, "bad.hits.npy")
        np.save(bad, np.zeros(3, [("t", "<f4"), ("prim", "<u4")]))
        with self.assertRaises(ValueError):
            load_hits(bad)

    # -- damaged files -----------------------------------------------------------------------
    def test_damaged_scenes_are_rejected(self):
        """Each R36 check, faults planted with right CRCs, refused by this reader naming the rule
        and (where the tool is here) by the C++ reader."""
        s = q.read(self.scene_path)
        base = sections_of(s)
        blobs = [o.data for o in s.objects]
        without = lambda t: rebuild(s, [x for x in base if x[0] != t])  # noqa: E731
        pairs, inst, table = s.node_pairs.copy(), s.instances.copy(), s.object_table.copy()
        flags = s.feature_flags
        leaf = np.argwhere((s.node_info() != q.EMPTY_NODE) & (s.node_info() >= q.LEAF_BIT))[0]

        def pairs_with(**at):
            p = s.node_pairs.copy()
            for field, (index, value) in at.items():
                p[field][index] = value
            return with_payload(s, q.NODE_PAIRS_F32, p.tobytes())

        def instances_with(i, field, value):
            x = s.instances.copy()
            x[field][i] = value
            return with_payload(s, q.INSTANCES, x.tobytes())

        def entry(k, offset=0, size=0):  # object k's entry moved by offset bytes, resized by size
            return lambda e, _: [(o + offset, n + size) if j == k else (o, n) for j, (o, n) in enumerate(e)]

        last = len(blobs) - 1
        cases = [
            # R36a
            (set_header(s.data, 24, "<I", flags | q.FEATURE_QUANTIZED), ("R36a", "stands alone")),
            (set_header(s.data, 24, "<I", flags | q.FEATURE_FRAME), ("R36a", "0x0004")),
            (rebuild(s, base + [(q.LEAF_PRIMITIVE_BEGIN, 1, bytes(4 * (s.leaf_count + 1)))]),
             ("R36a", "LeafPrimitiveBegin", "instanced scene")),
            (rebuild(s, base + [(q.TRIANGLES_F32, 1, bytes(36))]), ("R36a", "TrianglesF32")),
            (rebuild(s, base + [(q.MATERIAL_IDS, 0, bytes(4 * s.leaf_count))]), ("R36a", "MaterialIds")),
            (rebuild(s, primitive_count=s.primitive_count + 1), ("R36a", "primitive_count")),
            (rebuild(s, max_leaf_primitives=2), ("R36a", "max_leaf_primitives")),
            (rebuild(s, box_grid_step=1.0), ("R36a", "box grid")),
            (rebuild(s, box_grid_origin=(0.0, float("nan"), 0.0)), ("R36a", "box grid")),
            (with_payload(s, q.NODE_PAIRS_F32, s.payload(q.NODE_PAIRS_F32) + bytes(64)), ("R36a", "NodePairsF32")),
            (with_payload(s, q.INSTANCES, s.payload(q.INSTANCES)[:-104]), ("R36a", "Instances")),
            (without(q.NODE_PAIRS_F32), ("R36a", "NodePairsF32", "missing")),
            (without(q.INSTANCES), ("R36a", "Instances", "missing")),
            (without(q.OBJECT_TABLE), ("R36a", "ObjectTable", "missing")),
            (without(q.OBJECT_FILES), ("R36a", "ObjectFiles", "missing")),
            (with_payload(s, q.OBJECT_TABLE, b""), ("R36a", "ObjectTable is 0 bytes")),
            (with_payload(s, q.OBJECT_TABLE, s.payload(q.OBJECT_TABLE) + bytes(8)), ("R36a", "ObjectTable")),
            # R36b: the tree as R32 and R35
            (pairs_with(**{f"lo{leaf[1]}": ((leaf[0], 0), np.inf)}), ("R36b", "not valid")),
            (pairs_with(**{f"hi{leaf[1]}": ((leaf[0], 1), np.nan)}), ("R36b", "not valid")),
            (pairs_with(**{f"lo{leaf[1]}": ((leaf[0], 2), pairs[f"hi{leaf[1]}"][leaf[0], 2] + 1)}),
             ("R36b", "not valid")),
            (pairs_with(info=((leaf[0], leaf[1]), q.LEAF_BIT | s.leaf_count)), ("R36b", "names leaf")),
            (pairs_with(info=((0, 0), q.EMPTY_NODE)), ("R36b", "empty node")),
            (rebuild(s, tree_depth=s.tree_depth + 1), ("R36b", "tree_depth")),
            # R36c
            (instances_with(3, "object", len(blobs)), ("R36c", "instance 3 names object 5")),
            (instances_with(1, "to_world", np.where(np.eye(3, 4) > 0, np.nan, inst["to_world"][1])),
             ("R36c", "instance 1", "non-finite")),
            (instances_with(6, "to_object", np.full((3, 4), np.inf)), ("R36c", "instance 6", "non-finite")),
            # R36d: the objects' ranges
            (with_objects(s, blobs, entry(1, offset=8)), ("R36d", "object 1", "aligned")),
            (with_objects(s, blobs, lambda e, _: [e[0], e[0]] + e[2:]), ("R36d", "object 1", "after the end")),
            (with_objects(s, blobs, entry(0, offset=-64)), ("R36d", "object 0", "ObjectFiles")),
            (with_objects(s, blobs, entry(last, size=1)), ("R36d", f"object {last}", "ObjectFiles")),
            (with_objects(s, blobs, entry(last, offset=1 << 40)), ("R36d", f"object {last}")),
            # R36d: each object a file passing §11 on its own
            (with_objects(s, blobs, entry(2, size=-1)), ("R36d", "object 2: R5")),
            (with_objects(s, blobs[:1] + [b"\0" * 64] + blobs[2:]), ("R36d", "object 1: R1")),
            (with_objects(s, blobs[:1] + [b"\0" * 256] + blobs[2:]), ("R36d", "object 1: R2")),
            (with_objects(s, blobs[:2] + [set_header(blobs[2], 88, "<Q", 9)] + blobs[3:], triangle_count=s.triangle_count + 1),
             ("R36d", "object 2: R30")),
            (with_objects(s, [set_header(blobs[0], 136, "<I", 1)] + blobs[1:]), ("R36d", "object 0: R9")),
            (with_objects(s, [set_header(blobs[0], 24, "<I", q.read(blobs[0]).feature_flags | 1 << 6)] + blobs[1:]),
             ("R36d", "object 0: R6")),
            (with_objects(s, blobs[:3] + [rebuild(q.read(blobs[3]), [x for x in sections_of(q.read(blobs[3]))
                                                                     if x[0] != q.SCENE_FRAME])] + blobs[4:]),
             ("R36d", "object 3: R33d")),
            # R36e
            (rebuild(s, triangle_count=s.triangle_count + 1), ("R36e", "triangle_count")),
            (rebuild(s, triangle_count=s.triangle_count - s.objects[0].triangle_count), ("R36e",)),
            # the required sections of 1.5 are checksummed like any other (R16)
            (s.data[:-1] + bytes([s.data[-1] ^ 1]), ("R16", "ObjectFiles")),
        ]
        for i, (damaged, words) in enumerate(cases):
            with self.subTest(case=i, words=words):
                self._rejected_by_both(damaged, *words)
        # with_objects of the objects as they are is the file itself (§13 layout)
        self.assertEqual(with_objects(s, blobs), s.data)

    def test_instanced_objects_are_refused(self):
        """R36d: two levels at most. An object that is itself an instanced scene is refused
        from its feature bits, before it is read: here its own object is damaged, and that is
        not what the message names."""
        s = q.read(self.scene_path)
        t = q.read(self.two_path)
        inner_damaged = with_objects(t, [t.objects[0].data, t.objects[1].data[:-1]])
        self.assertRejected(inner_damaged, "R36d", "object 1")
        blobs = [o.data for o in s.objects]
        nested = with_objects(s, blobs[:1] + [inner_damaged] + blobs[2:],
                              triangle_count=s.triangle_count)
        message = self._rejected_by_both(nested, "R36d", "object 1", "feature bit 5", "two levels")
        self.assertNotIn("R5", message)
        self.assertEqual(message.count("R36d"), 1)
        # a scene whose object 1 is a good instanced scene: the same
        nested = with_objects(s, blobs[:1] + [t.data] + blobs[2:])
        self._rejected_by_both(nested, "R36d", "object 1", "two levels")

    def test_one_level_files_hold_no_instance_sections(self):
        """§3.3: sections 19 to 21 exactly when feature bit 5 is set (this reader's R36a)."""
        s = q.read(self.scene_path)
        for name in ("strip.paper.qbvh16", "tetra.float.qbvh16", "strip.clusters-w2.qbvh16"):
            f = q.read(vector_bytes(name))
            base = sections_of(f)
            for t in (q.OBJECT_TABLE, q.OBJECT_FILES, q.INSTANCES):
                for flags in (0, 1):
                    with self.subTest(name, type=t, flags=flags):
                        self._rejected_by_both(rebuild(f, base + [(t, flags, s.payload(t))]),
                                               "R36a", q.SECTION_NAMES[t], "one-level")

    def test_unknown_bits_and_types_in_1_5(self):
        """R6: bits 6 to 15 are unknown (bits 16 to 31 ignored); R14: types 0 and above 21."""
        s = q.read(self.scene_path)
        for bit in (6, 7, 15):
            self._rejected_by_both(set_header(s.data, 24, "<I", s.feature_flags | 1 << bit), "R6", f"0x{1 << bit:04x}")
        q.read(set_header(s.data, 24, "<I", s.feature_flags | 1 << 16 | 1 << 31))
        base = sections_of(s)
        for t in (0, 22, 0xFFFFFFFF):
            with self.subTest(type=t):
                g = q.read(with_objects(s, [o.data for o in s.objects],  # skipped
                                        sections=base[:1] + [(t, 0, b"opaque")] + base[1:]))
                self.assertEqual(len(g.sections), len(base) + 1)
                self._rejected_by_both(rebuild(s, base + [(t, 1, b"x")]), "R14", str(t))

    def test_checksums_of_objects(self):
        """R36d lets a reader skip R16 inside an object whose bytes ObjectFiles' checksum
        covered (so do both readers); ObjectFiles' own checksum is R16's."""
        s = q.read(self.scene_path)
        blobs = [o.data for o in s.objects]
        o = q.read(blobs[2])
        stale = bytearray(blobs[2])  # a section CRC of object 2 made wrong, its header CRC right
        entry_at = q.HEADER_SIZE + q.SECTION_ENTRY_SIZE * 0 + 24
        struct.pack_into("<I", stale, entry_at, o.sections[0].crc32 ^ 1)
        struct.pack_into("<I", stale, 140, q.header_crc(bytes(stale), o.section_count))
        self.assertRejected(bytes(stale), "R16")
        scene = with_objects(s, blobs[:2] + [bytes(stale)] + blobs[3:])
        self.assertEqual(q.read(scene).objects[2].data, bytes(stale))
        self.assertTrue(cpp_accepts(self.cli, scene))
        # a byte of ObjectFiles flipped (the last object's Metadata): R16, unless asked to skip it
        b = bytearray(s.data)
        b[-1] ^= 0x40
        self.assertRejected(bytes(b), "R16", "ObjectFiles")
        self.assertEqual(q.read(bytes(b), verify_checksums=False).objects[-1].data[-1], b[-1])


class TestInstancedVector(unittest.TestCase):
    """The committed instanced scene (1.5) of spec/vectors/, scene.instances.qbvh16: committed
    vectors of every kind placed by regenerate.sh's `qbvh16 link` of src/scene.instances.json
    (rotations, non-uniform scales, mirrors, overlapping boxes and one instance repeated
    exactly), with the expected values, rays and hits of every vector."""

    NAME = "scene.instances"

    @classmethod
    def setUpClass(cls):
        cls.path = os.path.join(VECTORS, cls.NAME + ".qbvh16")
        cls.description = read_json(os.path.join(VECTORS, "src", cls.NAME + ".json"))
        cls.s = q.read(cls.path)
        cls.expected = read_json(os.path.join(VECTORS, cls.NAME + ".expected.json"))
        cls.rays = np.load(os.path.join(VECTORS, cls.NAME + ".rays.npy"))
        cls.hits = load_hits(os.path.join(VECTORS, cls.NAME + ".hits.npy"))

    def instance_boxes(self):
        """Per instance, its leaf box in the tree (lo, hi), float32 (instances, 3) each."""
        s = self.s
        lo, hi = s.node_boxes()
        info = s.node_info()
        box_lo, box_hi = np.full((s.leaf_count, 3), np.nan, np.float32), np.full((s.leaf_count, 3), np.nan, np.float32)
        for pair, slot in zip(*np.nonzero((info != q.EMPTY_NODE) & (info >= q.LEAF_BIT))):
            i = int(info[pair, slot]) & q.NODE_INDEX_MASK
            box_lo[i], box_hi[i] = lo[pair, slot], hi[pair, slot]
        self.assertFalse(np.isnan(box_lo).any())
        return box_lo, box_hi

    def test_reads_and_is_linked_from_the_committed_vectors(self):
        s, d = self.s, self.description
        self.assertIn(self.path, INSTANCED_VECTOR_FILES)
        self.assertTrue(s.instanced)
        self.assertEqual((s.mode, s.version_major, s.version_minor), ("instanced", 1, 5))
        self.assertEqual(s.feature_flags & q.REQUIRED_FEATURE_MASK, q.FEATURE_INSTANCES)
        # its objects are the committed vector files it names, byte for byte, in table order
        self.assertEqual(len(s.objects), len(d["objects"]))
        end = s.known[q.OBJECT_FILES].offset
        for k, (o, rel) in enumerate(zip(s.objects, d["objects"])):
            with self.subTest(object=k, file=rel):
                source = os.path.normpath(os.path.join(VECTORS, "src", rel))
                self.assertEqual(os.path.dirname(source), os.path.normpath(VECTORS))
                self.assertIn(source, [os.path.normpath(p) for p in ONE_LEVEL_VECTOR_FILES])
                self.assertEqual(o.data, read_bytes(source))
                self.assertFalse(o.instanced)
                offset, size = (int(x) for x in s.object_table[k])
                self.assertEqual((offset % 64, size, s.data[offset:offset + size]), (0, o.file_size, o.data))
                self.assertGreaterEqual(offset, end)
                end = offset + size
        # the objects cover every kind of one-level file: wide quad leaves, clustered leaves,
        # float, paper, and a scene frame
        kinds = {(o.mode, o.wide, o.clustered) for o in s.objects}
        for kind in (("watertight", True, False), ("watertight", True, True), ("float", False, False),
                     ("paper", False, False)):
            self.assertIn(kind, kinds)
        self.assertTrue(any(o.frame_exponent is not None for o in s.objects))
        # the instances as described: object, user id, to_world rounded to float32, to_object
        # its inverse
        inst = s.instances
        self.assertEqual(len(inst), len(d["instances"]))
        self.assertEqual(inst["object"].tolist(), [e["object"] for e in d["instances"]])
        self.assertEqual(inst["user_id"].tolist(), [e["id"] for e in d["instances"]])
        for i, e in enumerate(d["instances"]):
            with self.subTest(instance=i):
                m = np.array(e["transform"], np.float64)[:3]
                self.assertEqual(inst["to_world"][i].tobytes(), m.astype("<f4").tobytes())
                w = np.vstack([inst["to_world"][i].astype(np.float64), [0, 0, 0, 1]])
                o = np.vstack([inst["to_object"][i].astype(np.float64), [0, 0, 0, 1]])
                np.testing.assert_allclose(o, np.linalg.inv(w), rtol=2**-22, atol=2**-22)
        self.assertEqual(s.triangle_count, sum(s.objects[k].triangle_count for k in inst["object"]))
        self.assertEqual(s.check_tree(), s.tree_depth)
        self.assertGreater(s.tree_depth, 1)
        s.check_conservative()  # every instance's box holds its object where to_world puts it
        # what it is made to exercise: user ids that are not the indices, rotations whose
        # entries float32 rounds, non-uniform scales, mirrors, overlapping instance boxes, and an
        # instance repeated exactly (same object and transform, its own id)
        self.assertEqual(len(set(inst["user_id"].tolist())), len(inst))
        self.assertTrue(np.all(inst["user_id"] != np.arange(len(inst))))
        linear = [np.array(e["transform"], np.float64)[:3, :3] for e in d["instances"]]
        self.assertTrue(any(np.any(m.astype(np.float32) != m) for m in linear))
        singular = [np.linalg.svd(m, compute_uv=False) for m in linear]
        self.assertTrue(any(v.max() - v.min() > 0.1 for v in singular))
        self.assertTrue(any(np.linalg.det(m) < 0 for m in linear))
        firsts = first_of_identical(s)
        repeated = np.nonzero(firsts != np.arange(len(inst)))[0]
        self.assertGreaterEqual(len(repeated), 1)
        self.assertTrue(all(inst["user_id"][r] != inst["user_id"][firsts[r]] for r in repeated))
        lo, hi = self.instance_boxes()
        overlapping = [(i, j) for i in range(len(inst)) for j in range(i + 1, len(inst))
                       if firsts[i] != firsts[j] and np.all(lo[i] <= hi[j]) and np.all(lo[j] <= hi[i])]
        self.assertGreaterEqual(len(overlapping), 2, overlapping)
        self.assertLess(len(overlapping), len(inst), overlapping)  # mostly apart

    def test_expected_json_agrees_with_the_reader(self):
        s, e = self.s, self.expected
        self.assertEqual(e["file"], self.NAME + ".qbvh16")
        self.assertEqual((e["mode"], e["version"], e["tree"]), ("instanced", "1.5", "pairs"))
        self.assertEqual(e["instances"], len(s.instances))
        self.assertEqual((e["leaves"], e["primitives"], e["node_pairs"], e["tree_depth"]),
                         (s.leaf_count, s.primitive_count, s.node_pair_count, s.tree_depth))
        self.assertEqual((e["triangles"], e["max_leaf_primitives"], e["bytes_total"]),
                         (s.triangle_count, s.max_leaf_primitives, s.file_size))
        self.assertEqual((e["scene_min"], e["scene_max"]), (list(s.scene_min), list(s.scene_max)))
        self.assertNotIn("box_grid_step", e)
        self.assertNotIn("frame", e)
        self.assertEqual([(x.name, x.offset, x.size, x.required) for x in s.sections],
                         [(x["type"], x["offset"], x["size"], x["required"]) for x in e["sections"]])
        object_bytes = sum(o.file_size for o in s.objects)
        self.assertEqual(e["object_bytes"], object_bytes)
        self.assertEqual(e["bytes_per_instance"], (s.file_size - object_bytes) / len(s.instances))
        self.assertEqual(e["bytes_per_triangle"], s.file_size / s.triangle_count)
        uses = np.bincount(s.instances["object"], minlength=len(s.objects)).tolist()
        self.assertEqual(len(e["objects"]), len(s.objects))
        for k, (o, eo) in enumerate(zip(s.objects, e["objects"])):
            self.assertEqual((eo["mode"], eo["triangles"], eo["bytes"], eo["instances"], eo["version"], eo["tree"]),
                             (o.mode, o.triangle_count, o.file_size, uses[k],
                              f"{o.version_major}.{o.version_minor}", "wide" if o.wide else "pairs"), k)
        self.assertEqual(e["metadata"], s.metadata())
        self.assertEqual(s.metadata()["generator"], "qbvh16 link")
        # Named as the description writes them (qbvh16 link), whatever path it was given by.
        self.assertEqual(s.metadata()["objects"], self.description["objects"])

    def test_committed_hits_are_the_reference_closest_hits(self):
        """The C++ runtime's committed hits are §8.9 by brute force (instanced_closest_hits: every
        instance's object, §7.8 then §8.3 in float32) bit for bit, t, u, v, prim and instance;
        each ray hits the triangle it was aimed at, named by the first of identical instances."""
        s, rays, hits = self.s, self.rays, self.hits
        self.assertEqual(hits.dtype, INSTANCE_HIT_DTYPE)
        self.assertEqual(rays.dtype, np.float32)
        self.assertEqual(hits.shape, (len(rays),))
        mine = instanced_closest_hits(s, rays)
        for name in INSTANCE_HIT_DTYPE.names:
            self.assertEqual(hits[name].tobytes(), mine[name].tobytes(), name)
        self.assertEqual(hits.tobytes(), mine.tobytes())
        # the rays are make-rays' (one per present hit id of each instance, in order), and
        # each one's aimed triangle is the unique closest hit but for identical instances
        again, aims, clear = aimed_instance_rays(s)
        self.assertEqual(again.tobytes(), rays.tobytes())
        self.assertTrue(clear.all(), aims[~clear].tolist())
        counts = [int(np.sum(s.objects[k].decoded_triangles()[1])) for k in s.instances["object"]]
        self.assertEqual(len(rays), sum(counts))
        firsts = first_of_identical(s)
        self.assertEqual(hits["instance"].tolist(), firsts[aims[:, 0]].tolist())
        self.assertEqual(hits["prim"].tolist(), aims[:, 1].tolist())
        # §8.9's tie rule decides the repeated instance's rays: its hit and its first's have the
        # same bits, and the first is named; every other instance answers its own rays
        repeated = set(np.nonzero(firsts != np.arange(len(firsts)))[0].tolist())
        self.assertEqual(set(hits["instance"].tolist()), set(range(len(firsts))) - repeated)
        t, prim = instance_hits_per_instance(s, rays)
        for r in repeated:
            both = (aims[:, 0] == r) | (aims[:, 0] == firsts[r])
            self.assertGreater(int(both.sum()), 0)
            self.assertTrue(np.all(np.isfinite(t[both, r])))
            self.assertEqual(t[both, r].tobytes(), t[both, firsts[r]].tobytes())
            self.assertEqual(prim[both, r].tolist(), prim[both, firsts[r]].tolist())
        # rays that cross more than one instance's object, identical ones aside
        distinct = [len({int(firsts[j]) for j in np.nonzero(np.isfinite(row))[0]}) for row in t]
        self.assertGreater(max(distinct), 1)
        # every hit lies on its instance's world triangle (the object's decode, placed by
        # to_world in double), at the hit's (u, v)
        diag = float(np.linalg.norm(np.subtract(s.scene_max, s.scene_min)))
        for r, h in enumerate(hits):
            inst = s.instances[int(h["instance"])]
            o = s.objects[int(inst["object"])]
            tris, present = o.decoded_triangles()
            self.assertTrue(present[int(h["prim"])])
            p = instance_to_world(inst, o.world_points(tris[int(h["prim"])]))
            u, v = float(h["u"]), float(h["v"])
            self.assertTrue(u >= 0 and v >= 0 and u + v <= 1 + 1e-6, (r, u, v))
            on_triangle = (1 - u - v) * p[0] + u * p[1] + v * p[2]
            on_ray = rays[r, 0:3].astype(np.float64) + float(h["t"]) * rays[r, 4:7].astype(np.float64)
            self.assertLess(np.max(np.abs(on_triangle - on_ray)), 1e-5 * diag, r)


class TestCrc(unittest.TestCase):
    def test_check_value(self):
        self.assertEqual(zlib.crc32(b"123456789"), 0xCBF43926)  # §12

    def test_crcs_of_every_vector(self):
        for path in VECTOR_FILES:
            with self.subTest(os.path.basename(path)):
                data = read_bytes(path)
                count = struct.unpack_from("<I", data, 28)[0]
                header = data[:140] + b"\0\0\0\0"
                table = data[144:144 + 32 * count]
                stored = struct.unpack_from("<I", data, 140)[0]
                self.assertEqual(zlib.crc32(table, zlib.crc32(header)), stored)
                self.assertEqual(zlib.crc32(header + table), stored)
                for i in range(count):
                    _, _, off, size, crc, _ = struct.unpack_from("<IIQQII", table, 32 * i)
                    self.assertEqual(zlib.crc32(data[off:off + size]), crc)


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--make-rays":
        f = q.read(sys.argv[2])
        if f.instanced:
            rays, aims, clear = aimed_instance_rays(f)
            if not clear.all():
                print(f"{sys.argv[2]}: {int((~clear).sum())} of {len(rays)} rays do not make the "
                      f"triangle they aim at the unique closest hit (instance, id: "
                      f"{aims[~clear].tolist()})", file=sys.stderr)
        else:
            rays, _ = aimed_rays(f)
        np.save(sys.argv[3], rays)
    else:
        unittest.main()
