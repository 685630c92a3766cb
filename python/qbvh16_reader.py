"""An independent reader of the .qbvh16 file format (version 1.x), written from spec/qbvh16.md.

Only numpy and the standard library are used. Section numbers in comments (§n) and check
numbers (Rn) refer to spec/qbvh16.md.

    import qbvh16_reader
    f = qbvh16_reader.read("scene.qbvh16")      # raises QbvhFormatError on any failed check
    lo, hi = f.node_boxes()                      # (pairs, 2, 3) float32 each
    tris, present = f.decoded_triangles()        # (hit ids, 3, 3) float32, (hit ids,) bool

    g = qbvh16_reader.read("wide.qbvh16")       # format 1.3, wide nodes (feature bit 3)
    lo, hi = g.wide_child_boxes()                # (nodes, 8, 3) float32 each, §6.10
    g.check_conservative()                       # §6.10/§13.4 writer rule (not a §11 check)

    c = qbvh16_reader.read("clusters.qbvh16")   # format 1.4, clustered leaves (feature bit 4)
    n = c.lattice_points()                       # (quads, 4, 3) int64 lattice points, §6.11/§7.7
    tris, present = c.decoded_triangles()        # the same API as any quantized file

    s = qbvh16_reader.read("scene.qbvh16")      # format 1.5, an instanced scene (feature bit 5)
    s.objects[s.instances["object"][0]]          # instance 0's object: a QbvhFile of its own, §6.13
    rays0 = s.rays_to_instance(0, rays)          # world rays in instance 0's object, §7.8
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from dataclasses import dataclass

import numpy as np

# --------------------------------------------------------------------------------------------
# §2 Constants and limits

MAGIC = b"QBVH16\x1a\n"
VERSION_MAJOR = 1
HEADER_SIZE = 144
SECTION_ENTRY_SIZE = 32
SECTION_ALIGNMENT = 64
MAX_SECTIONS = 1024
MAX_LEAF_PRIMITIVES = 32
MAX_TREE_DEPTH = 64
MAX_COUNT = 0x7FFFFFFE  # kMaxNodePairs = kMaxLeaves = kMaxPrimitives
MAX_LATTICE_SHIFT = 14
MAX_LATTICE_BASE = 1 << 25
LEAF_BIT = 0x80000000
NODE_INDEX_MASK = 0x7FFFFFFF
EMPTY_NODE = 0xFFFFFFFF
INVALID_ID = 0xFFFFFFFF

# §4.2 feature flags
FEATURE_QUANTIZED = 1 << 0
FEATURE_WATERTIGHT = 1 << 1
FEATURE_FRAME = 1 << 2
FEATURE_WIDE_NODES = 1 << 3  # (1.3) the tree is WideNodesQ8, §6.10
FEATURE_CLUSTERS = 1 << 4    # (1.4) leaves are clusters: ClusterHeaders, ClusterData
FEATURE_INSTANCES = 1 << 5   # (1.5) an instanced scene: objects placed by instances, §5, §6.13
REQUIRED_FEATURE_MASK = 0x0000FFFF
KNOWN_REQUIRED_FEATURES = (FEATURE_QUANTIZED | FEATURE_WATERTIGHT | FEATURE_FRAME |
                           FEATURE_WIDE_NODES | FEATURE_CLUSTERS | FEATURE_INSTANCES)  # R6: 0x3F
MAX_FRAME_EXPONENT = 160
SCENE_FRAME_STRUCT = struct.Struct("<3diI")  # §3.3 type 14

# §3.2 section flags
SECTION_REQUIRED = 1 << 0

# §3.3 section types
NODE_PAIRS_Q16 = 1
NODE_PAIRS_F32 = 2
LEAF_DECODE_Q16 = 3
LEAF_PRIMITIVE_BEGIN = 4
QUADS_Q16 = 5
TRIANGLES_F32 = 6
MATERIAL_IDS = 7
METADATA = 8
VERTEX_LATTICE = 9
LEAF_DECODE_LATTICE = 10
SOURCE_TRIANGLE_IDS = 11
LEAF_WIDE_BEGIN = 12
QUADS_HIGH16 = 13
SCENE_FRAME = 14
WIDE_NODES_Q8 = 15
CLUSTER_HEADERS = 16  # (1.4) ClusterHeader[leaf_count]
CLUSTER_DATA = 17     # (1.4) u32 words: each cluster's index stream, then its vertex stream
CLUSTER_MATERIALS = 18  # (1.4) u32 words: a material or a palette a cluster (optional)
OBJECT_TABLE = 19     # (1.5) ObjectEntry[object_count]: where each object's file is
OBJECT_FILES = 20     # (1.5) the objects' whole files, each 64-byte aligned
INSTANCES = 21        # (1.5) InstanceRecord[leaf_count]
LAST_KNOWN_SECTION = INSTANCES  # R14: types 0 and above 21 are unknown in 1.5
SECTION_NAMES = {
    1: "NodePairsQ16", 2: "NodePairsF32", 3: "LeafDecodeQ16", 4: "LeafPrimitiveBegin",
    5: "QuadsQ16", 6: "TrianglesF32", 7: "MaterialIds", 8: "Metadata", 9: "VertexLattice",
    10: "LeafDecodeLattice", 11: "SourceTriangleIds", 12: "LeafWideBegin", 13: "QuadsHigh16",
    14: "SceneFrame", 15: "WideNodesQ8", 16: "ClusterHeaders", 17: "ClusterData",
    18: "ClusterMaterials", 19: "ObjectTable", 20: "ObjectFiles", 21: "Instances",
}
assert sorted(SECTION_NAMES) == list(range(1, LAST_KNOWN_SECTION + 1))
# §6.13 (1.5): the sections an instanced scene may hold; R36a refuses every other known one
INSTANCED_SECTIONS = (NODE_PAIRS_F32, OBJECT_TABLE, OBJECT_FILES, INSTANCES, METADATA)

# §6.10 wide nodes (1.3)
WIDE_NODE_WIDTH = 8
MAX_WIDE_LEAF_PRIMITIVES = 16  # leaf_meta: a leaf slot's quad count, 1..16
MAX_WIDE_GROUP_PRIMITIVES = WIDE_NODE_WIDTH * MAX_WIDE_LEAF_PRIMITIVES  # R17 with wide nodes
MIN_WIDE_EXPONENT = -126      # 2^exponent is a normal float32

# §6.11 clustered leaves (1.4)
LATTICE_CELLS = 1 << 24       # kLatticeCells: lattice coordinates of vertices, 0..2^24
CLUSTER_BASE_BITS = 24        # base[a] < 2^24 (bits 0..23 of its header word)
MAX_CLUSTER_WIDTH = 24        # bits of a vertex field
MAX_CLUSTER_INDEX_WIDTH = 9   # a group holds up to 128 quads, 512 corners
CLUSTER_PAD_WORDS = 2         # ClusterData's padding words after the last cluster's
CLUSTER_PALETTE_FLAG = 1 << 31  # §6.12: a ClusterMaterials entry naming a palette

# §6.13 instanced scenes (1.5)
MAX_OBJECTS = 1 << 24         # kMaxObjects: entries of ObjectTable

# --------------------------------------------------------------------------------------------
# Layouts (§3.1, §3.2, §6), all little-endian

HEADER_STRUCT = struct.Struct("<8sHHIQIIQ3d3dQQII3ffIIII")  # §3.1
SECTION_STRUCT = struct.Struct("<IIQQII")  # §3.2
assert HEADER_STRUCT.size == HEADER_SIZE and SECTION_STRUCT.size == SECTION_ENTRY_SIZE
HEADER_CRC_OFFSET = 140

NODE_PAIR_Q16 = np.dtype([("lo0", "<u2", 3), ("hi0", "<u2", 3), ("lo1", "<u2", 3),
                          ("hi1", "<u2", 3), ("info", "<u4", 2)])  # §6.1
NODE_PAIR_F32 = np.dtype([("lo0", "<f4", 3), ("hi0", "<f4", 3), ("lo1", "<f4", 3),
                          ("hi1", "<f4", 3), ("info", "<u4", 2), ("reserved", "<u4", 2)])  # §6.2
LEAF_DECODE_Q16_DT = np.dtype([("centre", "<f4", 3), ("scale", "<f4")])  # §6.4
VERTEX_LATTICE_DT = np.dtype([("origin", "<f4", 3), ("step", "<f4")])  # §6.4b
LEAF_DECODE_LATTICE_DT = np.dtype([("base", "<i4", 3), ("shift", "<u4")])  # §6.4b
QUAD_Q16_DT = np.dtype(("<i2", (4, 3)))  # §6.6
TRIANGLE_F32_DT = np.dtype(("<f4", (3, 3)))  # §6.7
WIDE_NODE_Q8_DT = np.dtype([("origin", "<f4", 3), ("exponent", "i1", 3), ("inner_mask", "u1"),
                            ("child_base", "<u4"), ("group", "<u4"),
                            ("leaf_meta", "u1", WIDE_NODE_WIDTH),
                            ("lo", "u1", (3, WIDE_NODE_WIDTH)),
                            ("hi", "u1", (3, WIDE_NODE_WIDTH))])  # §6.10
CLUSTER_HEADER_DT = np.dtype([("axis", "<u4", 3), ("data_begin", "<u4")])  # §6.11
OBJECT_ENTRY_DT = np.dtype([("offset", "<u8"), ("size", "<u8")])  # §6.13: offset from the file's start
INSTANCE_RECORD_DT = np.dtype([("to_world", "<f4", (3, 4)), ("to_object", "<f4", (3, 4)),
                               ("object", "<u4"), ("user_id", "<u4")])  # §6.13, row-major 3x4 maps
assert CLUSTER_HEADER_DT.itemsize == 16
assert OBJECT_ENTRY_DT.itemsize == 16 and INSTANCE_RECORD_DT.itemsize == 104
assert INSTANCE_RECORD_DT.fields["to_object"][1] == 48 and INSTANCE_RECORD_DT.fields["object"][1] == 96
assert NODE_PAIR_Q16.itemsize == 32 and NODE_PAIR_F32.itemsize == 64
assert WIDE_NODE_Q8_DT.itemsize == 80 and WIDE_NODE_Q8_DT.fields["hi"][1] == 56
assert QUAD_Q16_DT.itemsize == 24 and TRIANGLE_F32_DT.itemsize == 36


class QbvhFormatError(ValueError):
    """A file failed one of the reader checks of spec §11."""


class OneLevelOnlyError(ValueError, AttributeError):
    """What a one-level file has and an instanced scene (1.5, §5) does not: its geometry, leaves
    and materials are its objects'. A ValueError; an AttributeError too, so hasattr() says
    False."""


# Attributes that read() sets on one-level files only (§5: an instanced scene has no
# LeafPrimitiveBegin, quads, triangles or decode sections of its own), and the properties that
# raise OneLevelOnlyError (an AttributeError raised by a property lands in __getattr__ too).
_ONE_LEVEL_ATTRIBUTES = frozenset({"begin", "quads", "triangles", "leaf_decode", "lattice",
                                   "leaf_lattice", "hit_id_count"})


@dataclass(frozen=True)
class ClusterFields:
    """The fields of every ClusterHeader (§6.11), int64 arrays: base, width (leaves, 3); shift,
    index_width, data_begin and reserved (bit 8 of `packed`, must be 0), (leaves,)."""
    base: np.ndarray
    width: np.ndarray
    shift: np.ndarray
    index_width: np.ndarray
    data_begin: np.ndarray
    reserved: np.ndarray


def cluster_palette_index_width(count):
    """§6.12 bits of a palette index for a palette of `count` materials: 1, 2, 4 or 8, a power
    of two, so no index straddles two words (decode.h cluster_palette_index_width)."""
    return 1 if count <= 2 else 2 if count <= 4 else 4 if count <= 16 else 8


def cluster_palette_head(word):
    """§6.12 a palette's first word: (its size c, bits 0..8; its materials' width e, bits
    9..13; T, bit 14: an index a triangle, else one a quad; the reserved bits 15..31)
    (decode.h cluster_palette_count and the others)."""
    return word & 0x1FF, (word >> 9) & 0x1F, (word >> 14) & 1, word >> 15


def cluster_palette_words(count, entry_width, quads, per_triangle):
    """§6.12 words of a palette of `count` materials `entry_width` bits wide for `quads` quads:
    its first word, its materials, then its indices (one a triangle, two a quad, with T; else
    one a quad), each part in whole words (decode.h cluster_palette_words)."""
    indices = (2 if per_triangle else 1) * quads
    return 1 + (count * entry_width + 31) // 32 + (indices * cluster_palette_index_width(count) + 31) // 32


def _palette_fields(m: np.ndarray, p: int, count: int, entry_width: int, per_triangle: int, quads: int):
    """§6.12 the palette at word p: its materials (int64, count) and the indices of its quads'
    triangles (int64, 2 quads: triangle k of quad j at 2 j + k; without T both a quad's one). Fields are little-endian bit streams (bit b is bit b % 32 of word b // 32); a
    material may straddle two words, an index never does."""
    words = np.append(m.astype(np.uint64), np.uint64(0))
    bit = np.arange(count, dtype=np.int64) * entry_width
    w = p + 1 + (bit >> 5)
    window = words[w] | (words[w + 1] << np.uint64(32))
    entries = ((window >> (bit & 31).astype(np.uint64)) & np.uint64((1 << entry_width) - 1)).astype(np.int64)
    width = cluster_palette_index_width(count)
    bit = (np.arange(2 * quads, dtype=np.int64) >> (1 - per_triangle)) * width
    stream = p + 1 + (count * entry_width + 31) // 32
    index = (m[stream + (bit >> 5)].astype(np.int64) >> (bit & 31)) & ((1 << width) - 1)
    return entries, index


def cluster_index_words(quads, index_width):
    """§6.11 I = ceil(4 Q index_width / 32): whole words of a cluster's index stream of Q quads
    (decode.h cluster_index_words)."""
    return (4 * np.asarray(quads, np.int64) * index_width + 31) // 32


@dataclass(frozen=True)
class Section:
    """One SectionEntry (§3.2) and its position in the table."""
    index: int
    type: int
    flags: int
    offset: int
    size: int
    crc32: int
    reserved: int

    @property
    def name(self) -> str:
        return SECTION_NAMES.get(self.type, f"unknown type {self.type}")

    @property
    def required(self) -> bool:
        return bool(self.flags & SECTION_REQUIRED)


HEADER_FIELDS = ("magic", "version_major", "version_minor", "header_size", "file_size",
                 "feature_flags", "section_count", "section_table_offset", "scene_min",
                 "scene_max", "triangle_count", "primitive_count", "node_pair_count",
                 "leaf_count", "box_grid_origin", "box_grid_step", "max_leaf_primitives",
                 "tree_depth", "reserved", "header_crc")


class QbvhFile:
    """A .qbvh16 file that passed every reader check. Header fields are attributes."""

    def __init__(self, data: bytes, name: str):
        self.data = data
        self.name = name
        self.sections: list[Section] = []
        self.known: dict[int, Section] = {}  # known section type -> its entry
        self.high_begin = self.quads_high = None  # §7.5 precise leaves (watertight only)
        self.node_pairs = None  # NodePairsQ16 or NodePairsF32 records (pair trees)
        self.wide_nodes = None  # WideNodesQ8 records (1.3, feature bit 3)
        self.cluster_headers = self.cluster_data = None  # (1.4, feature bit 4)
        self.cluster_materials = None  # ClusterMaterials words (1.4, optional)
        self.frame_origin, self.frame_exponent = (0.0, 0.0, 0.0), None  # §7.6, None: no frame
        # (1.5, §6.13) an instanced scene's ObjectTable entries, objects (each a QbvhFile, in
        # ObjectTable order) and InstanceRecords; None in a one-level file
        self.object_table = self.objects = self.instances = None

    def __getattr__(self, name):  # only for attributes not set: see _ONE_LEVEL_ATTRIBUTES
        if name in _ONE_LEVEL_ATTRIBUTES and self.__dict__.get("feature_flags", 0) & FEATURE_INSTANCES:
            self._require_one_level()
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    # -- helpers --------------------------------------------------------------------------
    def fail(self, message: str):
        raise QbvhFormatError(f"{self.name}: {message}" if self.name else message)

    @property
    def instanced(self) -> bool:
        """Format 1.5 instanced scene (feature bit 5, §5, §6.13): a float tree over instances
        of objects, each a whole one-level file (`objects`), placed by `instances`."""
        return bool(self.feature_flags & FEATURE_INSTANCES)

    def _require_one_level(self):
        if self.instanced:
            raise OneLevelOnlyError(
                "an instanced scene (feature bit 5) holds no geometry, leaves or materials of its "
                "own: its objects do (QbvhFile.objects, placed by QbvhFile.instances, §6.13)")

    @property
    def quantized(self) -> bool:
        return bool(self.feature_flags & FEATURE_QUANTIZED)

    @property
    def watertight(self) -> bool:
        return self.quantized and bool(self.feature_flags & FEATURE_WATERTIGHT)

    @property
    def wide(self) -> bool:
        """Format 1.3 wide nodes (feature bit 3): the tree is WideNodesQ8, not node pairs."""
        return bool(self.feature_flags & FEATURE_WIDE_NODES)

    @property
    def clustered(self) -> bool:
        """Format 1.4 clustered leaves (feature bit 4): each leaf is a cluster (ClusterHeaders,
        ClusterData) instead of QuadsQ16 and LeafDecodeLattice."""
        return bool(self.feature_flags & FEATURE_CLUSTERS)

    @property
    def mode(self) -> str:
        if self.instanced:
            return "instanced"
        return "watertight" if self.watertight else "paper" if self.quantized else "float"

    @property
    def hit_id_count(self) -> int:
        """§8.1 hit ids: 2*quad + k in the quantized modes, the triangle index in float mode. (An
        instanced scene's hits name an instance and a hit id of its object, §8.9.)"""
        self._require_one_level()
        return 2 * self.primitive_count if self.quantized else self.primitive_count

    def payload(self, section_type: int) -> bytes | None:
        s = self.known.get(section_type)
        return None if s is None else self.data[s.offset:s.offset + s.size]

    def array(self, section_type: int, dtype) -> np.ndarray | None:
        p = self.payload(section_type)
        return None if p is None else np.frombuffer(p, dtype=dtype)

    # -- decoded values -------------------------------------------------------------------
    def node_boxes(self):
        """Decoded child boxes: (lo, hi), each float32 of shape (node_pair_count, 2, 3).

        Quantized modes (§7.1): coord(q) = box_grid_origin[a] + float(q) * box_grid_step,
        the product rounded to float32, then the sum rounded to float32. Float mode (§6.2): the
        stored values, as in an instanced scene's tree over its instances (1.5, §6.13). The empty
        child of a one-leaf scene (§6.3 rule 6) is decoded like any other box; callers skip it by
        its NodeInfo (see node_info()). Pair trees only: a wide-node file has
        wide_child_boxes()."""
        self._require_pairs()
        if self.quantized:
            p = self.node_pairs
            q_lo = np.stack([p["lo0"], p["lo1"]], axis=1).astype(np.float32)  # exact
            q_hi = np.stack([p["hi0"], p["hi1"]], axis=1).astype(np.float32)
            origin = np.array(self.box_grid_origin, dtype=np.float32)
            step = np.float32(self.box_grid_step)
            lo = origin + (q_lo * step)  # float32 product, then float32 sum (§7, §9)
            hi = origin + (q_hi * step)
            assert lo.dtype == np.float32 and hi.dtype == np.float32
            return lo, hi
        p = self.node_pairs
        return (np.stack([p["lo0"], p["lo1"]], axis=1).astype(np.float32),
                np.stack([p["hi0"], p["hi1"]], axis=1).astype(np.float32))

    def node_info(self) -> np.ndarray:
        """NodeInfo words (§6.3), uint32 of shape (node_pair_count, 2). Pair trees only."""
        self._require_pairs()
        return np.array(self.node_pairs["info"], dtype=np.uint32)

    def _require_pairs(self):
        if self.wide:
            raise ValueError("a wide-node file (feature bit 3) has no node pairs: use "
                             "wide_child_boxes() and wide_slots()")

    # -- §6.10 wide nodes (1.3) -----------------------------------------------------------
    def _require_wide(self):
        if not self.wide:
            raise ValueError("not a wide-node file (feature bit 3 clear)")

    def wide_scales(self) -> np.ndarray:
        """float32 (nodes, 3): 2^exponent of every node's frame, built from its bits as
        (exponent + 127) << 23 (a normal float32 for the checked -126..127)."""
        self._require_wide()
        e = self.wide_nodes["exponent"].astype(np.int64)
        return ((e + 127) << 23).astype(np.uint32).view(np.float32)

    def wide_child_boxes(self):
        """Decoded child boxes of every wide node: (lo, hi), float32 of shape (nodes, 8, 3),
        indexed [node, slot, axis].

        §6.10 (as §7.1): coordinate = origin[a] + float(q) * 2^exponent[a], the product
        rounded to float32 (it is exact), then the sum rounded to float32, never fused. Empty
        slots decode like the others; callers skip them by wide_slots()."""
        self._require_wide()
        n = self.wide_nodes
        origin = n["origin"].astype(np.float32)[:, None, :]  # (nodes, 1, 3)
        scale = self.wide_scales()[:, None, :]
        q_lo = np.swapaxes(n["lo"], 1, 2).astype(np.float32)  # (nodes, slot, axis), exact
        q_hi = np.swapaxes(n["hi"], 1, 2).astype(np.float32)
        lo = origin + (q_lo * scale)  # float32 product, then float32 sum (§7, §9)
        hi = origin + (q_hi * scale)
        assert lo.dtype == np.float32 and hi.dtype == np.float32
        return lo, hi

    def wide_slots(self):
        """What each slot of each wide node holds (§6.10), as arrays of shape (nodes, 8):
        inner (bool), leaf (bool), child (int64 node index of an inner slot, else -1), and
        first, end (int64 quad range [first, end) of a leaf slot, else 0, 0). Slots neither
        inner nor leaf are empty. Meaningful once R35w has passed (read() checks it)."""
        self._require_wide()
        n = self.wide_nodes
        bits = np.arange(WIDE_NODE_WIDTH, dtype=np.uint32)
        mask = n["inner_mask"].astype(np.uint32)[:, None]
        inner = ((mask >> bits) & 1).astype(bool)
        meta = n["leaf_meta"].astype(np.int64)
        leaf = ~inner & (meta != 0)
        below = mask & ((np.uint32(1) << bits) - np.uint32(1))  # inner slots before slot c
        rank = np.zeros(below.shape, np.int64)
        for b in range(WIDE_NODE_WIDTH):  # popcount
            rank += ((below >> np.uint32(b)) & 1).astype(np.int64)
        child = np.where(inner, n["child_base"].astype(np.int64)[:, None] + rank, -1)
        group = n["group"].astype(np.int64)
        has = group != INVALID_ID
        start = np.zeros(len(n), np.int64)
        start[has] = self.begin.astype(np.int64)[group[has]]
        # a slot's quads follow those of the slots before it (§6.10)
        offset = np.cumsum(meta, axis=1) - meta
        first = start[:, None] + offset
        end = first + meta
        return inner, leaf, child, np.where(leaf, first, 0), np.where(leaf, end, 0)

    def quad_offsets(self) -> np.ndarray:
        """Quantized modes: int64 (primitive_count, 4, 3) offsets q of every quad vertex.

        For a precise leaf (§7.5) the offset is i32(u16(high) << 16 | u16(low)); elsewhere it is
        the i16 value of QuadsQ16. A clustered file stores no offsets: see lattice_points()."""
        self._require_one_level()
        if self.clustered:
            raise ValueError("a clustered file (feature bit 4) has no QuadsQ16: use "
                             "lattice_points() or cluster_corners()")
        q = self.quads.astype(np.int64)
        if self.high_begin is not None:
            for leaf in np.nonzero(self.high_begin != INVALID_ID)[0]:
                b, e = int(self.begin[leaf]), int(self.begin[leaf + 1])
                w = int(self.high_begin[leaf])
                low = self.quads[b:e].view(np.uint16).astype(np.uint32)
                high = self.quads_high[w:w + (e - b)].view(np.uint16).astype(np.uint32)
                q[b:e] = ((high << np.uint32(16)) | low).view(np.int32).astype(np.int64)
        return q

    def primitive_leaf(self) -> np.ndarray:
        """Leaf index of every primitive (§6.5)."""
        self._require_one_level()
        counts = np.diff(self.begin.astype(np.int64))
        return np.repeat(np.arange(self.leaf_count, dtype=np.int64), counts)

    def materials(self) -> np.ndarray:
        """uint32 (hit_id_count,): the material of each hit id (decode.h hit_material), from
        MaterialIds (§6.8: a primitive's, so both triangles of a quad share it) or, in a
        clustered file, ClusterMaterials (§6.12: a triangle's, hit id 2 q + k); 0 everywhere in
        a scene of one material."""
        self._require_one_level()
        ids = self.array(MATERIAL_IDS, "<u4")
        if ids is not None:
            return np.repeat(ids, 2) if self.quantized else ids.copy()
        m = self.cluster_materials
        out = np.zeros(self.hit_id_count, np.uint32)
        if m is None:
            return out
        for l in range(self.leaf_count):
            first, last = int(self.begin[l]), int(self.begin[l + 1])
            entry = int(m[l])
            if not entry & CLUSTER_PALETTE_FLAG:
                out[2 * first:2 * last] = entry  # a clustered file is quantized: 2 ids a quad
                continue
            p = entry & ~CLUSTER_PALETTE_FLAG
            count, entry_width, per_triangle, _ = cluster_palette_head(int(m[p]))
            entries, index = _palette_fields(m, p, count, entry_width, per_triangle, last - first)
            out[2 * first:2 * last] = entries[index]
        return out

    # -- §6.11, §7.7 clustered leaves (1.4) ------------------------------------------------
    def _require_clusters(self):
        self._require_one_level()
        if not self.clustered:
            raise ValueError("not a clustered file (feature bit 4 clear)")

    def cluster_fields(self) -> ClusterFields:
        """Every leaf's ClusterHeader fields (§6.11; decode.h cluster_base and the others)."""
        self._require_clusters()
        axis = self.cluster_headers["axis"].astype(np.int64)  # (leaves, 3)
        top = axis >> 29  # bits 29..31 of word a: bits 3a..3a+2 of `packed`
        packed = top[:, 0] | (top[:, 1] << 3) | (top[:, 2] << 6)
        return ClusterFields(base=axis & ((1 << CLUSTER_BASE_BITS) - 1), width=(axis >> 24) & 0x1F,
                             shift=packed & 0xF, index_width=(packed >> 4) & 0xF,
                             reserved=packed >> 8,
                             data_begin=self.cluster_headers["data_begin"].astype(np.int64))

    def cluster_field(self, bit, width) -> np.ndarray:
        """§6.11 (decode.h cluster_field) over arrays: the `width`-bit field at bit `bit` of
        ClusterData (bit b is bit b % 32 of word b // 32), read from the two aligned whole words
        holding it. int64 arrays (broadcast) in, int64 out. The caller keeps the field's bits
        inside the section (R33g does, for every index and every named vertex); the value
        depends on those bits alone (a word past the section, which the second word of a
        zero-width field at its very end would be, is taken as 0 rather than read)."""
        words = np.append(self.cluster_data.astype(np.uint64), np.uint64(0))
        bit = np.asarray(bit, np.int64)
        w = bit >> 5
        window = words[w] | (words[w + 1] << np.uint64(32))
        mask = (np.uint64(1) << np.asarray(width, np.int64).astype(np.uint64)) - np.uint64(1)
        return ((window >> (bit & 31).astype(np.uint64)) & mask).astype(np.int64)

    def cluster_corners(self, quads=None) -> np.ndarray:
        """int64 (quads, 4): index k of every quad j of its leaf's cluster (§6.11: index_width
        bits at bit (4 j + k) * index_width of the index stream, from data_begin),
        for every quad or for the quad numbers `quads` (an int array)."""
        c = self.cluster_fields()
        begin = self.begin.astype(np.int64)
        quad = np.arange(self.primitive_count) if quads is None else np.asarray(quads, np.int64)
        leaf = self.primitive_leaf()[quad]
        j = quad - begin[leaf]  # the quad's place in its leaf
        iw = c.index_width[leaf][:, None]
        bit = 32 * c.data_begin[leaf][:, None] + (4 * j[:, None] + np.arange(4)) * iw
        return self.cluster_field(bit, iw)

    def cluster_lattice_points(self, leaf, index) -> np.ndarray:
        """int64 (..., 3): §7.7 lattice point of vertex `index` of cluster `leaf` (arrays of one
        shape): n[a] = base[a] + (field << shift), the vertex at bit index * W of the vertex
        stream (from the next whole word after the index stream), fields x, y, z (§6.11)."""
        c = self.cluster_fields()
        leaf, index = np.asarray(leaf, np.int64), np.asarray(index, np.int64)
        quads = np.diff(self.begin.astype(np.int64))
        vertex_word = c.data_begin + cluster_index_words(quads, c.index_width)
        width = c.width[leaf]  # (..., 3)
        start = 32 * vertex_word[leaf] + index * width.sum(axis=-1)
        offset = np.cumsum(width, axis=-1) - width  # x first, then y, then z
        field = self.cluster_field(start[..., None] + offset, width)
        return c.base[leaf] + (field << c.shift[leaf][..., None])

    def lattice_points(self) -> np.ndarray:
        """Watertight mode: int64 (primitive_count, 4, 3) lattice coordinates n of every quad
        corner. Quad leaves (§7.5): n = base + q * 2^shift. Clusters (§7.7): the corner's vertex
        in its leaf's cluster, n = base + (field << shift). Both decode as origin + float(n) *
        step, so a clustered file and the quad-leaf file it was made from have the same n."""
        self._require_one_level()
        if not self.watertight:
            raise ValueError(f"a {self.mode}-mode file has no vertex lattice")
        leaf = self.primitive_leaf()
        if self.clustered:
            return self.cluster_lattice_points(leaf[:, None], self.cluster_corners())
        dec = self.leaf_lattice[leaf]
        base = dec["base"].astype(np.int64)[:, None, :]
        shift = dec["shift"].astype(np.int64)[:, None, None]
        return base + self.quad_offsets() * (np.int64(1) << shift)

    def decoded_vertices(self) -> np.ndarray:
        """Quantized modes: float32 (primitive_count, 4, 3), the four decoded quad vertices."""
        self._require_one_level()
        leaf = self.primitive_leaf()
        if self.watertight:
            # §7.5: n = base + q * 2^shift in int32 (exact within the checked limits), or a
            # cluster's base + (field << shift) (§7.7, 0..2^24 by R33g);
            # vertex = origin + float(n) * step, product then sum in float32.
            n64 = self.lattice_points()
            assert np.all(np.abs(n64) < 2**31)  # guaranteed by the §7.5 and R33g reader checks
            n = n64.astype(np.int32)
            origin = self.lattice["origin"][0].astype(np.float32)
            step = np.float32(self.lattice["step"][0])
            return origin + (n.astype(np.float32) * step)
        # §7.2: vertex = centre + float(q) * scale
        dec = self.leaf_decode[leaf]
        centre = dec["centre"].astype(np.float32)[:, None, :]
        scale = dec["scale"].astype(np.float32)[:, None, None]
        return centre + (self.quads.astype(np.float32) * scale)

    def lone(self) -> np.ndarray:
        """Quantized modes: bool per quad, True for a lone triangle (v3 = v2, §6.6, §7.5)."""
        self._require_one_level()
        if self.clustered:  # §6.11: index 3 repeats index 2
            corner = self.cluster_corners()
            return corner[:, 3] == corner[:, 2]
        q = self.quad_offsets()
        return np.all(q[:, 3, :] == q[:, 2, :], axis=1)

    def decoded_triangles(self):
        """Every hit id's triangle, in hit-id order (§8.1).

        Returns (tris, present): tris float32 (hit_id_count, 3, 3) as (p0, p1, p2) with the
        barycentric convention of §8.1; present bool (hit_id_count,), False for the absent
        second triangle of a lone quad (whose rows are NaN). One-level files only: an instanced
        scene's triangles are its objects'."""
        self._require_one_level()
        if not self.quantized:
            tris = np.array(self.triangles, dtype=np.float32)
            return tris, np.ones(len(tris), dtype=bool)
        v = self.decoded_vertices()
        tris = np.empty((2 * self.primitive_count, 3, 3), dtype=np.float32)
        tris[0::2] = v[:, [0, 1, 2], :]  # id 2q: (v0, v1, v2)
        tris[1::2] = v[:, [0, 2, 3], :]  # id 2q+1: (v0, v2, v3)
        present = np.ones(2 * self.primitive_count, dtype=bool)
        present[1::2] = ~self.lone()
        tris[~present] = np.nan
        return tris, present

    # -- §7.6 scene frame -----------------------------------------------------------------
    def world_points(self, local) -> np.ndarray:
        """float64 world coordinates of stored (local) float32 points, shape (..., 3)."""
        local = np.asarray(local, dtype=np.float64)
        if self.frame_exponent is None:
            return local
        return np.asarray(self.frame_origin) + local * math.ldexp(1.0, self.frame_exponent)

    def rays_to_local(self, rays) -> np.ndarray:
        """float32 (N, 8) world rays moved into the frame as §7.6 prescribes."""
        rays = np.asarray(rays, dtype=np.float32)
        if self.frame_exponent is None:
            return rays
        k = math.ldexp(1.0, -self.frame_exponent)
        out = rays.copy()
        out[:, 0:3] = ((rays[:, 0:3].astype(np.float64) - np.asarray(self.frame_origin)) * k).astype(np.float32)
        out[:, 3] = (rays[:, 3].astype(np.float64) * k).astype(np.float32)
        out[:, 7] = (rays[:, 7].astype(np.float64) * k).astype(np.float32)
        return out

    def t_to_world(self, t, rays) -> np.ndarray:
        """§7.6: a local hit distance back in world units, clamped to the world ray's range."""
        t = np.asarray(t, dtype=np.float32)
        if self.frame_exponent is None:
            return t
        w = (t.astype(np.float64) * math.ldexp(1.0, self.frame_exponent)).astype(np.float32)
        rays = np.asarray(rays, dtype=np.float32)
        return np.minimum(np.maximum(w, rays[:, 3]), rays[:, 7])

    # -- §7.8 instance transform (1.5) --------------------------------------------------------
    def rays_to_instance(self, i: int, rays) -> np.ndarray:
        """float32 (N, 8) world rays moved into instance i's object as §7.8 prescribes, with
        M = its to_object: org'[a] = ((M[a][0]*org[0] + M[a][1]*org[1]) + M[a][2]*org[2]) +
        M[a][3] and dir'[a] = (M[a][0]*dir[0] + M[a][1]*dir[1]) + M[a][2]*dir[2] (no
        translation term), each product and each sum rounded to float32 in this order (NumPy
        never fuses them); tmin and tmax are kept. The object's own frame
        (its rays_to_local, §7.6) applies after this. A non-finite result is returned as it is:
        §7.8 makes such a ray miss the object."""
        if not self.instanced:
            raise ValueError("not an instanced scene (feature bit 5 clear): no instances")
        rays = np.asarray(rays, dtype=np.float32)
        m = np.asarray(self.instances["to_object"][i], dtype=np.float32)  # (3, 4)
        org, d = rays[:, 0:3], rays[:, 4:7]
        out = rays.copy()
        with np.errstate(over="ignore", invalid="ignore"):
            for a in range(3):
                r = m[a]  # np.float32 scalars: float32 products and sums
                out[:, a] = ((r[0] * org[:, 0] + r[1] * org[:, 1]) + r[2] * org[:, 2]) + r[3]
                out[:, 4 + a] = (r[0] * d[:, 0] + r[1] * d[:, 1]) + r[2] * d[:, 2]
        assert out.dtype == np.float32
        return out

    def metadata(self):
        """§6.9: the Metadata JSON object, or None."""
        import json
        p = self.payload(METADATA)
        return None if p is None else json.loads(p.decode("utf-8"))

    def check_tree(self) -> int:
        """§6.3 structural rules as checked by R35 (R35w for wide nodes, §6.10; R36b in an
        instanced scene, 1.5, whose leaf indices are instances); returns the largest depth."""
        if self.wide:
            return self.check_wide_tree()
        rule = "R36b" if self.instanced else "R35"
        info = self.node_info().tolist()
        n, leaves = self.node_pair_count, self.leaf_count
        depth = [0] * n
        depth[0] = 1
        pair_referenced = [False] * n
        leaf_referenced = [False] * leaves
        for i in range(n):
            if i > 0 and not pair_referenced[i]:
                self.fail(f"{rule}: pair {i} is not referenced by an earlier pair")
            for slot in (0, 1):
                word = info[i][slot]
                where = f"pair {i} slot {slot}"
                if word == EMPTY_NODE:
                    if not (i == 0 and slot == 1 and n == 1 and leaves == 1):
                        self.fail(f"{rule}: empty node at {where} (only pair 0 slot 1 of a "
                                  f"one-leaf scene may be empty)")
                    continue
                index = word & NODE_INDEX_MASK
                if word & LEAF_BIT:
                    if index >= leaves:
                        self.fail(f"{rule}: {where} names leaf {index} >= leaf_count {leaves}")
                    if leaf_referenced[index]:
                        self.fail(f"{rule}: leaf {index} referenced twice ({where})")
                    leaf_referenced[index] = True
                else:
                    if not i < index < n:
                        self.fail(f"{rule}: {where} names pair {index}, not in ({i}, {n})")
                    if pair_referenced[index]:
                        self.fail(f"{rule}: pair {index} referenced twice ({where})")
                    if depth[i] >= MAX_TREE_DEPTH:
                        self.fail(f"{rule}: tree deeper than {MAX_TREE_DEPTH} at {where}")
                    pair_referenced[index] = True
                    depth[index] = depth[i] + 1
        missing = [l for l in range(leaves) if not leaf_referenced[l]]
        if missing:
            self.fail(f"{rule}: leaf {missing[0]} is not referenced ({len(missing)} leaves unreferenced)")
        return self._check_tree_depth(depth, rule)

    def _check_tree_depth(self, depth, rule: str) -> int:
        """The header's tree_depth against the largest depth the walk found; returns it."""
        largest = max(depth)
        if largest != self.tree_depth:
            self.fail(f"{rule}: tree_depth {self.tree_depth} but the largest depth is {largest}")
        return largest

    def check_wide_tree(self) -> int:
        """§6.10 structural rules as checked by R35w (1.3, instead of R35); returns the largest
        depth. Visits nodes in index order, as R35w does; needs R34 (the leaf sizes)."""
        nodes = self.wide_nodes
        n, leaves = self.node_pair_count, self.leaf_count
        begin = self.begin.tolist()
        finite = np.all(np.isfinite(nodes["origin"]), axis=1).tolist()
        origin, exponent = nodes["origin"].tolist(), nodes["exponent"].tolist()
        inner_mask, child_base = nodes["inner_mask"].tolist(), nodes["child_base"].tolist()
        group, leaf_meta = nodes["group"].tolist(), nodes["leaf_meta"].tolist()
        lo, hi = nodes["lo"].tolist(), nodes["hi"].tolist()
        depth = [0] * n  # 0: not referenced (yet)
        depth[0] = 1
        owner = [-1] * leaves  # the node whose group each leaf is
        for i in range(n):
            where = f"wide node {i}"
            if depth[i] == 0:
                self.fail(f"R35w: {where} is not referenced by an earlier node")
            if not finite[i] or min(exponent[i]) < MIN_WIDE_EXPONENT:
                self.fail(f"R35w: {where} has origin {origin[i]} exponent {exponent[i]} (a finite "
                          f"origin and exponents >= {MIN_WIDE_EXPONENT} required)")
            g = group[i]
            has_group = g != INVALID_ID
            group_size = begin[g + 1] - begin[g] if has_group and g < leaves else 0
            children = rank = covered = 0
            for c in range(WIDE_NODE_WIDTH):
                is_inner = (inner_mask[i] >> c) & 1
                meta = leaf_meta[i][c]
                if not is_inner and meta == 0:
                    continue  # empty slot
                children += 1
                slot = f"{where} slot {c}"
                box_lo, box_hi = [lo[i][a][c] for a in range(3)], [hi[i][a][c] for a in range(3)]
                if any(l > h for l, h in zip(box_lo, box_hi)):
                    self.fail(f"R35w: {slot} has an inverted box lo {box_lo} hi {box_hi}")
                if is_inner:
                    if meta != 0:
                        self.fail(f"R35w: {slot} is inner and has leaf_meta 0x{meta:02x} (must be 0)")
                    j = child_base[i] + rank
                    rank += 1
                    if not i < j < n:
                        self.fail(f"R35w: {slot} names node {j} (child_base {child_base[i]}), "
                                  f"not in ({i}, {n})")
                    if depth[j]:
                        self.fail(f"R35w: node {j} referenced twice ({slot})")
                    if depth[i] >= MAX_TREE_DEPTH:
                        self.fail(f"R35w: tree deeper than {MAX_TREE_DEPTH} at {slot}")
                    depth[j] = depth[i] + 1
                    continue
                if not has_group or g >= leaves:
                    self.fail(f"R35w: {slot} is a leaf slot, but the node's group {g} is not a "
                              f"leaf of the file (leaf_count {leaves})")
                if meta > MAX_WIDE_LEAF_PRIMITIVES:  # §6.10: 1..16 quads
                    self.fail(f"R35w: {slot} holds {meta} quads (1..{MAX_WIDE_LEAF_PRIMITIVES})")
                covered += meta  # slots take the group's quads one after another
            if children == 0:
                self.fail(f"R35w: {where} has no children")
            if has_group:
                if g >= leaves:
                    self.fail(f"R35w: {where} names group {g}, not a leaf (leaf_count {leaves})")
                if covered == 0:
                    self.fail(f"R35w: {where} names group {g} but has no leaf slot (group must be "
                              f"kInvalidId exactly when a node has no leaf slot)")
                if owner[g] >= 0:
                    self.fail(f"R35w: {where} names group {g}, which node {owner[g]} names too")
                owner[g] = i
                if covered != group_size:
                    self.fail(f"R35w: {where}: its leaf slots hold {covered} quads, group {g} "
                              f"(leaf {g}) has {group_size}")
        missing = [l for l in range(leaves) if owner[l] < 0]
        if missing:
            self.fail(f"R35w: leaf {missing[0]} is the group of no node ({len(missing)} such leaves)")
        return self._check_tree_depth(depth, "R35w")

    # -- conservativeness (a writer rule, §13.4, §13.5, §6.10; not a §11 reader check) ------
    def primitive_bounds(self):
        """float32 (primitive_count, 3) lower and upper bounds of every primitive's decoded
        vertices: the four of a quad (v3 too, §13.4) or the three of a float triangle."""
        self._require_one_level()
        v = np.asarray(self.triangles if not self.quantized else self.decoded_vertices(),
                       dtype=np.float32)
        return v.min(axis=1), v.max(axis=1)

    def check_conservative(self):
        """Raise QbvhFormatError unless every non-empty child box holds the decoded vertices of
        every primitive below it: a leaf child's own primitives, an inner child's whole subtree.

        Pair trees: §13.4 (quantized, §7.1 decode) and §13.5 (float). Wide nodes: §6.10, the boxes
        of wide_child_boxes(). §11 leaves this to writers (readers need not check it); it is what
        makes any culling traversal, §8.6 or §8.6b, find the closest hit of §8.4.

        Instanced scenes (1.5): every object as above, then the tree over the instances (§6.13):
        each leaf box holds its object's decoded vertices where to_world puts them, bounded (as
        qbvh16 validate does) by the eight corners of the object's world vertex box moved by
        to_world in double, compared exactly; each inner box holds those of its subtree."""
        if self.instanced:
            return self._check_conservative_instanced()
        pmin, pmax = self.primitive_bounds()
        if self.wide:
            return self._check_conservative_wide(pmin, pmax)
        rule = "§13.4" if self.quantized else "§13.5"
        begin = self.begin.astype(np.int64)
        leaf_min = np.minimum.reduceat(pmin, begin[:-1], axis=0)  # R34: no leaf is empty
        leaf_max = np.maximum.reduceat(pmax, begin[:-1], axis=0)
        self._check_conservative_pairs(rule, leaf_min, leaf_max, "leaf")

    def _check_conservative_pairs(self, rule, leaf_min, leaf_max, leaf_name):
        """Every non-empty child box of the pair tree holds the bounds below it: leaf_min/max[l]
        for leaf child l, the union of its subtree's for an inner child."""
        lo, hi = self.node_boxes()
        info = self.node_info().tolist()
        below = [None] * self.node_pair_count  # per pair: bounds of everything under it
        for i in reversed(range(self.node_pair_count)):  # children come after their parents
            bmin = np.full(3, np.inf, np.float32)
            bmax = np.full(3, -np.inf, np.float32)
            for slot in (0, 1):
                word = info[i][slot]
                if word == EMPTY_NODE:
                    continue
                index = word & NODE_INDEX_MASK
                cmin, cmax = ((leaf_min[index], leaf_max[index]) if word & LEAF_BIT
                              else below[index])
                what = f"{leaf_name} {index}" if word & LEAF_BIT else f"the subtree of pair {index}"
                if not (np.all(lo[i, slot] <= cmin) and np.all(cmax <= hi[i, slot])):
                    self.fail(f"{rule}: pair {i} slot {slot} box lo {lo[i, slot].tolist()} hi "
                              f"{hi[i, slot].tolist()} does not hold the decoded vertices of "
                              f"{what} (bounds {cmin.tolist()} {cmax.tolist()})")
                bmin, bmax = np.minimum(bmin, cmin), np.maximum(bmax, cmax)
            below[i] = (bmin, bmax)

    def _check_conservative_instanced(self):
        corners = np.array([[(c >> a) & 1 for a in range(3)] for c in range(8)], bool)  # (8, 3)
        world = []  # per object: the eight corners of its decoded vertices' box, in world space
        for o in self.objects:
            o.check_conservative()  # its errors name it: "FILE object k: ..."
            pmin, pmax = o.primitive_bounds()
            lo, hi = o.world_points(pmin.min(axis=0)), o.world_points(pmax.max(axis=0))
            world.append(np.where(corners, hi, lo))
        leaf_min = np.empty((self.leaf_count, 3))
        leaf_max = np.empty((self.leaf_count, 3))
        for i, inst in enumerate(self.instances):
            m = inst["to_world"].astype(np.float64)
            p = world[int(inst["object"])]
            # ((m0 x + m1 y) + m2 z) + m3 in double, as qbvh16 validate
            w = ((m[:, 0] * p[:, 0:1] + m[:, 1] * p[:, 1:2]) + m[:, 2] * p[:, 2:3]) + m[:, 3]
            leaf_min[i], leaf_max[i] = w.min(axis=0), w.max(axis=0)
        self._check_conservative_pairs("§6.13", leaf_min, leaf_max, "instance")

    def _check_conservative_wide(self, pmin, pmax):
        lo, hi = self.wide_child_boxes()
        inner, leaf, child, first, end = self.wide_slots()
        below = [None] * self.node_pair_count
        for i in reversed(range(self.node_pair_count)):  # inner children come after the node
            bmin = np.full(3, np.inf, np.float32)
            bmax = np.full(3, -np.inf, np.float32)
            for c in range(WIDE_NODE_WIDTH):
                if leaf[i, c]:
                    b, e = int(first[i, c]), int(end[i, c])
                    cmin, cmax = pmin[b:e].min(axis=0), pmax[b:e].max(axis=0)
                    what = f"quads [{b}, {e})"
                elif inner[i, c]:
                    cmin, cmax = below[int(child[i, c])]
                    what = f"the subtree of node {int(child[i, c])}"
                else:
                    continue
                if not (np.all(lo[i, c] <= cmin) and np.all(cmax <= hi[i, c])):
                    self.fail(f"§6.10: wide node {i} slot {c} box lo {lo[i, c].tolist()} hi "
                              f"{hi[i, c].tolist()} does not hold the decoded vertices of "
                              f"{what} (bounds {cmin.tolist()} {cmax.tolist()})")
                bmin, bmax = np.minimum(bmin, cmin), np.maximum(bmax, cmax)
            below[i] = (bmin, bmax)


# --------------------------------------------------------------------------------------------
# §11 reader checks, one function per group. Each stops at the first failure (allowed by §11).

def _check_header(f: QbvhFile):
    """R1-R10 (§3.1, §4, §12)."""
    data = f.data
    if len(data) < HEADER_SIZE:  # R1
        f.fail(f"R1: file is {len(data)} bytes, shorter than the {HEADER_SIZE}-byte header")
    v = HEADER_STRUCT.unpack_from(data, 0)  # flat: the f64[3]/f32[3] fields are regrouped
    grouped = list(v[:8]) + [v[8:11], v[11:14]] + list(v[14:18]) + [v[18:21]] + list(v[21:])
    for name, value in zip(HEADER_FIELDS, grouped, strict=True):
        setattr(f, name, value)
    if f.magic != MAGIC:  # R2
        f.fail(f"R2: bad magic {f.magic!r}, not a .qbvh16 file")
    if f.version_major != VERSION_MAJOR:  # R3, §4.1
        f.fail(f"R3: unsupported version {f.version_major}.{f.version_minor} "
               f"(this reader reads major version {VERSION_MAJOR})")
    if f.header_size != HEADER_SIZE:  # R4
        f.fail(f"R4: header_size {f.header_size}, expected {HEADER_SIZE}")
    if f.file_size != len(data):  # R5
        f.fail(f"R5: file_size {f.file_size} but the file is {len(data)} bytes "
               f"(truncated or padded)")
    unknown = f.feature_flags & REQUIRED_FEATURE_MASK & ~KNOWN_REQUIRED_FEATURES
    if unknown:  # R6, §4.2 (bits 16-31 are optional and ignored)
        f.fail(f"R6: unknown required feature bits 0x{unknown:04x}")
    if f.section_table_offset != HEADER_SIZE:  # R7
        f.fail(f"R7: section_table_offset {f.section_table_offset}, expected {HEADER_SIZE}")
    table_end = HEADER_SIZE + SECTION_ENTRY_SIZE * f.section_count
    if f.section_count > MAX_SECTIONS or table_end > len(data):  # R8
        f.fail(f"R8: section table of {f.section_count} entries does not fit "
               f"(limit {MAX_SECTIONS}, file {len(data)} bytes)")
    if f.reserved != 0:  # R9
        f.fail(f"R9: header reserved word is 0x{f.reserved:08x}, not 0")
    crc = header_crc(data, f.section_count)  # R10, §12
    if crc != f.header_crc:
        f.fail(f"R10: header CRC 0x{f.header_crc:08x}, computed 0x{crc:08x} "
               f"(damaged header or section table)")


def header_crc(data: bytes, section_count: int) -> int:
    """§12: crc32(table, crc32(header with header_crc = 0))."""
    header = bytearray(data[:HEADER_SIZE])
    header[HEADER_CRC_OFFSET:HEADER_CRC_OFFSET + 4] = b"\0\0\0\0"
    table = data[HEADER_SIZE:HEADER_SIZE + SECTION_ENTRY_SIZE * section_count]
    return zlib.crc32(table, zlib.crc32(bytes(header)))


def _check_section_table(f: QbvhFile, verify_checksums: bool):
    """R11-R16 (§3.2, §3.3, §4.3), for each entry in table order."""
    length = len(f.data)
    prev_end = HEADER_SIZE + SECTION_ENTRY_SIZE * f.section_count
    for i in range(f.section_count):
        s = Section(i, *SECTION_STRUCT.unpack_from(f.data, HEADER_SIZE + SECTION_ENTRY_SIZE * i))
        where = f"section {i} ({s.name})"
        if s.offset % SECTION_ALIGNMENT:  # R11
            f.fail(f"R11: {where} offset {s.offset} is not a multiple of {SECTION_ALIGNMENT}")
        if s.offset > length or s.size > length - s.offset:  # R12 (Python ints: no overflow)
            f.fail(f"R12: {where} [{s.offset}, +{s.size}) runs past the end ({length} bytes)")
        if s.offset < prev_end:  # R13
            f.fail(f"R13: {where} at {s.offset} overlaps the header, table or previous section "
                   f"(which end at {prev_end}) or is out of order")
        prev_end = s.offset + s.size
        f.sections.append(s)
        if s.type not in SECTION_NAMES:  # R14, §4.3: types 0 and above LAST_KNOWN_SECTION (21)
            if s.required:
                f.fail(f"R14: {where} is of unknown type {s.type} and marked required")
            continue  # an unknown optional section is skipped (not checksummed)
        if s.type in f.known:  # R15
            f.fail(f"R15: {where} duplicates section {f.known[s.type].index}")
        f.known[s.type] = s
        if verify_checksums:  # R16
            crc = zlib.crc32(f.data[s.offset:s.offset + s.size])
            if crc != s.crc32:
                f.fail(f"R16: {where} CRC 0x{s.crc32:08x}, computed 0x{crc:08x} "
                       f"(damaged payload)")


def _check_counts(f: QbvhFile):
    """R17-R19."""
    for name in ("node_pair_count", "leaf_count", "primitive_count"):  # R17
        value = getattr(f, name)
        if not 1 <= value <= MAX_COUNT:
            f.fail(f"R17: {name} {value} is not in 1..{MAX_COUNT}")
    max_leaf = MAX_WIDE_GROUP_PRIMITIVES if f.wide else MAX_LEAF_PRIMITIVES
    if not 1 <= f.max_leaf_primitives <= max_leaf:
        f.fail(f"R17: max_leaf_primitives {f.max_leaf_primitives} is not in 1..{max_leaf}")
    if not 1 <= f.tree_depth <= MAX_TREE_DEPTH:
        f.fail(f"R17: tree_depth {f.tree_depth} is not in 1..{MAX_TREE_DEPTH}")
    # R18, §6.3 rule 5; not with wide nodes (1.3), whose node count R17 bounds (1..2^31 - 2)
    # and R35w ties to the tree
    expected = f.leaf_count - 1 if f.leaf_count > 1 else 1
    if not f.wide and f.node_pair_count != expected:
        f.fail(f"R18: node_pair_count {f.node_pair_count} with {f.leaf_count} leaves "
               f"(expected {expected})")
    for a in range(3):  # R19
        lo, hi = f.scene_min[a], f.scene_max[a]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            f.fail(f"R19: scene bounds on axis {a} are [{lo}, {hi}]")


def _section_of_size(f: QbvhFile, section_type: int, size: int, rule: str) -> np.ndarray | bytes:
    """A required section, present with exactly `size` bytes."""
    s = f.known.get(section_type)
    if s is None:
        f.fail(f"{rule}: required section {SECTION_NAMES[section_type]} is missing "
               f"({f.mode} mode)")
    if s.size != size:
        f.fail(f"{rule}: section {SECTION_NAMES[section_type]} is {s.size} bytes, "
               f"expected {size}")
    return f.payload(section_type)


def _forbid(f: QbvhFile, types, rule: str, kind: str | None = None):
    for t in types:
        if t in f.known:
            f.fail(f"{rule}: section {SECTION_NAMES[t]} must not be present in "
                   f"{kind or f.mode + ' mode'}")


def _check_mode_sections(f: QbvhFile):
    """R20-R33, R33a-R33c, R33e, R33f: presence and sizes of the sections of each mode (§3.3,
    §5); and (1.5) none of an instanced scene's sections in a one-level file."""
    L, P = f.leaf_count, f.primitive_count
    # §3.3: sections 19-21 exactly when feature bit 5 is set (as check_file of
    # spec/src/file_check.cpp, before the modes' sections; §11 names no rule for a one-level
    # file's side of it: R36a, which lists them, is this reader's name for it)
    _forbid(f, (OBJECT_TABLE, OBJECT_FILES, INSTANCES), "R36a", "a one-level file (feature bit 5 clear)")
    if f.feature_flags & FEATURE_WATERTIGHT and not f.quantized:  # R33a, §4.2
        f.fail("R33a: feature bit 1 (watertight) set without bit 0 (quantized)")
    if f.wide and not f.feature_flags & FEATURE_WATERTIGHT:  # R33e, §4.2
        f.fail("R33e: feature bit 3 (wide nodes) set without bit 1 (watertight)")
    if not f.wide and WIDE_NODES_Q8 in f.known:  # R33e
        f.fail("R33e: section WideNodesQ8 without feature bit 3 (wide nodes)")
    if f.clustered and not f.wide:  # R33f (1.4)
        f.fail("R33f: feature bit 4 (clusters) set without bit 3 (wide nodes)")
    if not f.clustered:  # R33f
        _forbid(f, (CLUSTER_HEADERS, CLUSTER_DATA), "R33f",
                "a file without feature bit 4 (clusters)")
    _section_of_size(f, LEAF_PRIMITIVE_BEGIN, 4 * (L + 1), "R20")
    f.begin = f.array(LEAF_PRIMITIVE_BEGIN, "<u4")
    if f.quantized:
        # R21
        if not (math.isfinite(f.box_grid_step) and f.box_grid_step > 0):
            f.fail(f"R21: box_grid_step {f.box_grid_step} is not finite and > 0")
        if not all(math.isfinite(c) for c in f.box_grid_origin):
            f.fail(f"R21: box_grid_origin {f.box_grid_origin} is not finite")
        _forbid(f, (NODE_PAIRS_F32, TRIANGLES_F32), "R22")
        if f.wide:  # R33e (1.3): WideNodesQ8 in the place of NodePairsQ16
            if NODE_PAIRS_Q16 in f.known:
                f.fail("R33e: section NodePairsQ16 must not be present with wide nodes "
                       "(feature bit 3)")
            _section_of_size(f, WIDE_NODES_Q8, 80 * f.node_pair_count, "R33e")
            f.wide_nodes = f.array(WIDE_NODES_Q8, WIDE_NODE_Q8_DT)
        else:
            _section_of_size(f, NODE_PAIRS_Q16, 32 * f.node_pair_count, "R23")
            f.node_pairs = f.array(NODE_PAIRS_Q16, NODE_PAIR_Q16)
        if not f.clustered:
            _section_of_size(f, QUADS_Q16, 24 * P, "R23")
            f.quads = f.array(QUADS_Q16, QUAD_Q16_DT)
        if f.clustered:  # R33f (1.4, §6.11): clusters in the place of the quads' sections
            _forbid(f, (QUADS_Q16, LEAF_DECODE_Q16, LEAF_DECODE_LATTICE, LEAF_WIDE_BEGIN,
                        QUADS_HIGH16), "R33f", "a clustered file (feature bit 4)")
            _section_of_size(f, VERTEX_LATTICE, 16, "R33f")
            _section_of_size(f, CLUSTER_HEADERS, 16 * L, "R33f")
            data = f.known.get(CLUSTER_DATA)
            if data is None:
                f.fail("R33f: required section ClusterData is missing (clustered file)")
            if data.size % 4 or data.size < 4 * CLUSTER_PAD_WORDS:
                f.fail(f"R33f: section ClusterData is {data.size} bytes, not a whole number of "
                       f"32-bit words (at least the {CLUSTER_PAD_WORDS} of padding)")
            if data.size // 4 > 0xFFFFFFFF:
                f.fail(f"R33f: section ClusterData holds {data.size // 4} words, more than 32-bit "
                       f"word indices (data_begin) reach")
            f.lattice = f.array(VERTEX_LATTICE, VERTEX_LATTICE_DT)
            f.cluster_headers = f.array(CLUSTER_HEADERS, CLUSTER_HEADER_DT)
            f.cluster_data = f.array(CLUSTER_DATA, "<u4")
            f.high_begin = f.quads_high = None
        elif f.watertight:
            _forbid(f, (LEAF_DECODE_Q16,), "R33a")
            _section_of_size(f, VERTEX_LATTICE, 16, "R33a")
            _section_of_size(f, LEAF_DECODE_LATTICE, 16 * L, "R33a")
            f.lattice = f.array(VERTEX_LATTICE, VERTEX_LATTICE_DT)
            f.leaf_lattice = f.array(LEAF_DECODE_LATTICE, LEAF_DECODE_LATTICE_DT)
            # §3.3, §7.5: sections 12 and 13 together or not at all
            if (LEAF_WIDE_BEGIN in f.known) != (QUADS_HIGH16 in f.known):
                f.fail("R33b: LeafWideBegin and QuadsHigh16 must appear together")
            f.high_begin = f.quads_high = None
            if LEAF_WIDE_BEGIN in f.known:
                _section_of_size(f, LEAF_WIDE_BEGIN, 4 * L, "R33b")
                high = f.known[QUADS_HIGH16]
                if high.size % 24:
                    f.fail(f"R33b: QuadsHigh16 is {high.size} bytes, not a multiple of 24")
                f.high_begin = f.array(LEAF_WIDE_BEGIN, "<u4")
                f.quads_high = f.array(QUADS_HIGH16, QUAD_Q16_DT)
        else:
            _forbid(f, (VERTEX_LATTICE, LEAF_DECODE_LATTICE), "R33a")
            _forbid(f, (LEAF_WIDE_BEGIN, QUADS_HIGH16), "R33b")
            _section_of_size(f, LEAF_DECODE_Q16, 16 * L, "R23")
            f.leaf_decode = f.array(LEAF_DECODE_Q16, LEAF_DECODE_Q16_DT)
            f.high_begin = f.quads_high = None
    else:
        _forbid(f, (NODE_PAIRS_Q16, LEAF_DECODE_Q16, QUADS_Q16), "R28")
        _forbid(f, (VERTEX_LATTICE, LEAF_DECODE_LATTICE), "R33a")
        _forbid(f, (LEAF_WIDE_BEGIN, QUADS_HIGH16), "R33b")
        _section_of_size(f, NODE_PAIRS_F32, 64 * f.node_pair_count, "R29")
        _section_of_size(f, TRIANGLES_F32, 36 * P, "R29")
        f.node_pairs = f.array(NODE_PAIRS_F32, NODE_PAIR_F32)
        f.triangles = f.array(TRIANGLES_F32, TRIANGLE_F32_DT)
        if f.triangle_count != P:  # R30
            f.fail(f"R30: triangle_count {f.triangle_count} != primitive_count {P}")
    if f.clustered:  # R33h (1.4): a clustered file's materials are per cluster
        _forbid(f, (MATERIAL_IDS,), "R33h", "a clustered file (feature bit 4)")
        s = f.known.get(CLUSTER_MATERIALS)
        if s is not None:
            if s.size % 4 or s.size // 4 < L or s.size // 4 > CLUSTER_PALETTE_FLAG:
                f.fail(f"R33h: section ClusterMaterials is {s.size} bytes, not a whole number of "
                       f"words from {L} (one a cluster) to 2^31")
            f.cluster_materials = f.array(CLUSTER_MATERIALS, "<u4")
    else:
        _forbid(f, (CLUSTER_MATERIALS,), "R33h", "a file without feature bit 4 (clusters)")
    if MATERIAL_IDS in f.known:  # R33
        _section_of_size(f, MATERIAL_IDS, 4 * P, "R33")
    if SOURCE_TRIANGLE_IDS in f.known:  # R33c, §3.3 type 11
        _section_of_size(f, SOURCE_TRIANGLE_IDS, 4 * f.hit_id_count, "R33c")


def _check_frame(f: QbvhFile):
    """R33d (§7.6): SceneFrame exactly when feature bit 2 is set, and its values."""
    if not f.feature_flags & FEATURE_FRAME:
        if SCENE_FRAME in f.known:
            f.fail("R33d: section SceneFrame without feature bit 2")
        return
    payload = _section_of_size(f, SCENE_FRAME, 32, "R33d")
    ox, oy, oz, exponent, reserved = SCENE_FRAME_STRUCT.unpack(bytes(payload))
    if not all(math.isfinite(c) for c in (ox, oy, oz)) or abs(exponent) > MAX_FRAME_EXPONENT or reserved:
        f.fail(f"R33d: scene frame origin {[ox, oy, oz]} exponent {exponent} reserved {reserved} "
               f"(finite origin, |exponent| <= {MAX_FRAME_EXPONENT}, reserved 0 required)")
    f.frame_origin, f.frame_exponent = (ox, oy, oz), exponent


def _check_decode_parameters(f: QbvhFile):
    """R24 (paper mode) and the lattice checks of §7.5 (watertight mode)."""
    if not f.quantized:
        return
    if not f.watertight:  # R24
        d = f.leaf_decode
        bad = ~np.all(np.isfinite(d["centre"]), axis=1) | ~np.isfinite(d["scale"]) | \
              ~(d["scale"] > 0)
        if bad.any():
            leaf = int(np.nonzero(bad)[0][0])
            f.fail(f"R24: leaf {leaf} has centre {d['centre'][leaf].tolist()} scale "
                   f"{float(d['scale'][leaf])} (centre finite, scale finite > 0 required)")
        return
    # §7.5: origin finite, step a positive finite power of two
    origin = f.lattice["origin"][0]
    step = float(f.lattice["step"][0])
    if not np.all(np.isfinite(origin)):
        f.fail(f"R33a: lattice origin {origin.tolist()} is not finite")
    if not (math.isfinite(step) and step > 0 and math.frexp(step)[0] == 0.5):
        f.fail(f"R33a: lattice step {step} is not a positive finite power of two")
    if f.clustered:  # (1.4) each cluster's base and step are checked by R33g
        return
    # §7.5: per leaf shift <= 14, |base| <= 2^25, base a multiple of 2^shift
    base = f.leaf_lattice["base"].astype(np.int64)
    shift = f.leaf_lattice["shift"].astype(np.int64)
    for leaf in range(f.leaf_count):
        s = int(shift[leaf])
        if s > MAX_LATTICE_SHIFT:
            f.fail(f"R33a: leaf {leaf} shift {s} > {MAX_LATTICE_SHIFT}")
        b = base[leaf].tolist()
        if any(abs(c) > MAX_LATTICE_BASE for c in b):
            f.fail(f"R33a: leaf {leaf} base {b} exceeds 2^25 in magnitude")
        if any(c % (1 << s) for c in b):
            f.fail(f"R33a: leaf {leaf} base {b} is not a multiple of 2^{s}")


def _check_leaves(f: QbvhFile):
    """R34 (§6.5)."""
    begin = f.begin.astype(np.int64)
    if begin[0] != 0:
        f.fail(f"R34: begin[0] = {begin[0]}, not 0")
    if begin[-1] != f.primitive_count:
        f.fail(f"R34: begin[leaf_count] = {begin[-1]}, not primitive_count {f.primitive_count}")
    sizes = np.diff(begin)
    bad = (sizes < 1) | (sizes > f.max_leaf_primitives)
    if bad.any():
        leaf = int(np.nonzero(bad)[0][0])
        f.fail(f"R34: leaf {leaf} holds {sizes[leaf]} primitives, not 1..{f.max_leaf_primitives}")


def _check_precise_leaves(f: QbvhFile):
    """§7.5 precise leaves: LeafWideBegin takes QuadsHigh16 entries in leaf order, covering the
    section exactly, and |offset| <= 2^30 >> shift. Needs R34 (leaf sizes)."""
    if f.high_begin is None:
        return
    sizes = np.diff(f.begin.astype(np.int64))
    next_entry = 0
    for leaf in range(f.leaf_count):
        w = int(f.high_begin[leaf])
        if w == INVALID_ID:
            continue
        if w != next_entry:
            f.fail(f"R33b: LeafWideBegin[{leaf}] = {w}, expected {next_entry} (precise leaves "
                   f"take QuadsHigh16 entries one after another in leaf order)")
        next_entry += int(sizes[leaf])
    if next_entry != len(f.quads_high):
        f.fail(f"R33b: precise leaves use {next_entry} QuadsHigh16 entries, the section holds "
               f"{len(f.quads_high)}")
    offsets = f.quad_offsets()
    shift = f.leaf_lattice["shift"].astype(np.int64)[f.primitive_leaf()]
    limit = (np.int64(1) << 30) >> shift
    precise = f.high_begin[f.primitive_leaf()] != INVALID_ID
    bad = precise & np.any(np.abs(offsets) > limit[:, None, None], axis=(1, 2))
    if bad.any():
        p = int(np.nonzero(bad)[0][0])
        f.fail(f"R33b: quad {p} of a precise leaf has an offset beyond 2^30 >> shift")


def _check_quads(f: QbvhFile):
    """R25 and R26 (§6.6; in precise leaves the low halves may hold -32768, §7.5)."""
    if not f.quantized or f.clustered:  # clusters: R33g counts their triangles
        return
    has_min = np.any(f.quads == -32768, axis=(1, 2))
    if f.high_begin is not None:
        has_min &= f.high_begin[f.primitive_leaf()] == INVALID_ID
    if has_min.any():
        f.fail(f"R25: quad {int(np.nonzero(has_min)[0][0])} holds the coordinate -32768")
    triangles = int(np.sum(np.where(f.lone(), 1, 2)))
    if triangles != f.triangle_count:  # R26
        f.fail(f"R26: triangle_count {f.triangle_count}, the quads hold {triangles}")


def _check_clusters(f: QbvhFile):
    """R33g (1.4, §6.11, §7.7), leaf by leaf in leaf order (as check_clusters of
    spec/src/file_check.cpp); needs R34 (the leaf sizes). Each header's fields in range (bit 8
    of `packed` clear, shift <= 14, index width 1..9, field widths <= 24, base a multiple of
    2^shift); the clusters' words in leaf order from word 0, each holding at least its index
    stream, the section ending CLUSTER_PAD_WORDS (2) words past the last cluster's; every index
    below its cluster's capacity (whole vertices in its words), and each vertex so named with
    lattice point n <= 2^24 on every axis (so the 32-bit sum of §7.7 and float(n) are exact);
    and the triangles against the header's triangle_count. After them every index and named
    vertex lies inside ClusterData."""
    if not f.clustered:
        return
    c = f.cluster_fields()
    words = len(f.cluster_data)
    quads = np.diff(f.begin.astype(np.int64))
    bad_packed = ((c.reserved != 0) | (c.shift > MAX_LATTICE_SHIFT) | (c.index_width == 0) |
                  (c.index_width > MAX_CLUSTER_INDEX_WIDTH))
    bad_axis = (c.width > MAX_CLUSTER_WIDTH) | (c.base % (np.int64(1) << c.shift[:, None]) != 0)
    # a cluster's words run from its data_begin to the next one's (the last: to the padding)
    last = words - CLUSTER_PAD_WORDS  # one past the last cluster's words
    begin = c.data_begin
    end = np.append(c.data_begin[1:], last)
    vertex_begin = begin + cluster_index_words(quads, c.index_width)
    expected = np.append(0, end[:-1])
    bad_words = (begin != expected) | (end < vertex_begin) | (end > last)
    bad = bad_packed | np.any(bad_axis, axis=1) | bad_words
    first_bad = int(np.argmax(bad)) if bad.any() else f.leaf_count
    # Vertices whose every bit lies before `end`; with no bits (stride 0) any index reads the
    # vertex stream's first word and the next, so there must be one: then every index is good.
    stride = c.width.sum(axis=1)
    room = np.maximum(end - vertex_begin, 0) * 32
    vertices = np.where(stride > 0, room // np.maximum(stride, 1),
                        np.where(end > vertex_begin, np.iinfo(np.int64).max, 0))
    # The corners of the clusters before the first bad one (their index streams lie inside the
    # data), each naming a vertex inside its cluster's words whose lattice point is in 0..2^24.
    leaf = f.primitive_leaf()
    checked = np.arange(int(f.begin[first_bad]) if first_bad < f.leaf_count else f.primitive_count)
    corners = f.cluster_corners(checked)
    past = corners >= vertices[leaf[checked]][:, None]
    n = np.zeros(corners.shape + (3,), np.int64)
    inside = ~past  # read only the vertices inside their cluster's words
    corner_leaf = np.broadcast_to(leaf[checked][:, None], corners.shape)
    n[inside] = f.cluster_lattice_points(corner_leaf[inside], corners[inside])
    outside = np.any(n > LATTICE_CELLS, axis=2)  # n >= 0: base and fields are unsigned
    if (past | outside).any():  # the first, quad by quad and corner by corner
        p, k = (int(x) for x in np.argwhere(past | outside)[0])
        l = int(leaf[p])
        where = f"R33g: cluster {l} quad {p - int(f.begin[l])} (quad {p}) corner {k}"
        if past[p, k]:
            f.fail(f"{where} names vertex {int(corners[p, k])}, the cluster's words hold "
                   f"{int(vertices[l])} vertices")
        f.fail(f"{where} names vertex {int(corners[p, k])}, whose lattice point {n[p, k].tolist()} "
               f"is outside the lattice (0..2^24 on every axis)")
    if first_bad < f.leaf_count:
        f.fail(_cluster_problem(f, c, first_bad, begin[first_bad], expected[first_bad],
                                end[first_bad], vertex_begin[first_bad], words))
    triangles = int(np.sum(np.where(corners[:, 3] == corners[:, 2], 1, 2)))
    if triangles != f.triangle_count:
        f.fail(f"R33g: triangle_count {f.triangle_count}, the clusters hold {triangles} "
               f"(a quad whose index 3 repeats index 2 is one triangle)")


def _check_cluster_materials(f: QbvhFile):
    """R33h (1.4, §6.12), after R34 (as check_cluster_materials of spec/src/file_check.cpp):
    each palette right after the one before (the first after the entries), of 2..(2 quads)
    materials 1..31 bits wide, no reserved bit set, inside the section; every triangle's index
    inside its palette; the last palette
    ends at the section's end."""
    m = f.cluster_materials
    if m is None:
        return
    words = len(m)
    nxt = f.leaf_count
    for l in np.flatnonzero(m[:f.leaf_count] & CLUSTER_PALETTE_FLAG).tolist():
        p = int(m[l]) & ~CLUSTER_PALETTE_FLAG
        quads = int(f.begin[l + 1]) - int(f.begin[l])
        where = f"R33h: cluster {l}'s material palette"
        if p != nxt or p >= words:
            f.fail(f"{where} at word {p} is out of order or past the section (expected {nxt})")
        count, entry_width, per_triangle, reserved = cluster_palette_head(int(m[p]))
        if entry_width == 0 or reserved:
            f.fail(f"{where} has materials {entry_width} bits wide (1 to 31) or reserved bits set")
        size = cluster_palette_words(count, entry_width, quads, per_triangle)
        if count < 2 or count > 2 * quads or p + size > words:
            f.fail(f"{where} has {count} materials for {quads} quads (2 to one a triangle) or runs "
                   f"past the section")
        _, index = _palette_fields(m, p, count, entry_width, per_triangle, quads)
        if (index >= count).any():
            t = int(np.argmax(index >= count))
            f.fail(f"{where}: triangle {t % 2} of quad {t // 2} names entry {int(index[t])} of {count}")
        nxt = p + size
    if nxt != words:
        f.fail(f"R33h: section ClusterMaterials holds {words} words, its entries and palettes {nxt}")


def _cluster_problem(f: QbvhFile, c: ClusterFields, l: int, begin, expected, end, vertex_begin,
                     words) -> str:
    """What is wrong with cluster l's header or words: the first problem in check_clusters'
    order."""
    where = f"R33g: cluster {l}"
    s, iw = int(c.shift[l]), int(c.index_width[l])
    if c.reserved[l]:
        return f"{where} has bit 8 of its packed field (bit 31 of header word 2) set: reserved, 0"
    if s > MAX_LATTICE_SHIFT:
        return f"{where} has lattice shift {s}, above {MAX_LATTICE_SHIFT}"
    if not 1 <= iw <= MAX_CLUSTER_INDEX_WIDTH:
        return f"{where} has index width {iw}, not in 1..{MAX_CLUSTER_INDEX_WIDTH}"
    for a in range(3):
        b, w = int(c.base[l, a]), int(c.width[l, a])
        if w > MAX_CLUSTER_WIDTH:
            return f"{where} axis {a} has a field width of {w} bits, above {MAX_CLUSTER_WIDTH}"
        if b % (1 << s):
            return f"{where} axis {a} base {b} is not a multiple of its step 2^{s}"
    if begin != expected:
        return (f"{where} data_begin {int(begin)}, expected {int(expected)} (clusters take "
                f"ClusterData's words one after another in leaf order, from word 0)")
    if end > words - CLUSTER_PAD_WORDS:
        return (f"{where}: its words [{int(begin)}, {int(end)}) run past ClusterData ({words} "
                f"words, the last {CLUSTER_PAD_WORDS} past every cluster's)")
    return (f"{where}: its words [{int(begin)}, {int(end)}) do not hold its index stream of "
            f"{int(vertex_begin - begin)} words (the next cluster's data_begin is too small)")


def _check_boxes_and_triangles(f: QbvhFile):
    """R27 (quantized), R31 and R32 (float). A wide-node file's boxes are checked with its tree
    (R35w: no inverted child box), in QbvhFile.check_wide_tree."""
    if f.wide:
        return
    info = f.node_info()
    nonempty = info != EMPTY_NODE
    p = f.node_pairs
    lo = np.stack([p["lo0"], p["lo1"]], axis=1)
    hi = np.stack([p["hi0"], p["hi1"]], axis=1)
    if f.quantized:  # R27
        bad = nonempty & ~np.all(lo <= hi, axis=2)
        rule = "R27"
    else:
        if not np.all(np.isfinite(f.triangles)):  # R31
            t = int(np.nonzero(~np.all(np.isfinite(f.triangles), axis=(1, 2)))[0][0])
            f.fail(f"R31: triangle {t} has a non-finite coordinate")
        ok = np.all(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi), axis=2)  # R32
        bad = nonempty & ~ok
        rule = "R32"
    if bad.any():
        i, slot = (int(x) for x in np.argwhere(bad)[0])
        f.fail(f"{rule}: pair {i} slot {slot} box lo {lo[i, slot].tolist()} hi "
               f"{hi[i, slot].tolist()} is not valid (lo <= hi on every axis)")


def _check_instanced(f: QbvhFile, allow_instances: bool):
    """R36a-R36e (1.5, §5, §6.13), which an instanced scene takes instead of R20-R35, in the
    order of check_instanced and check_objects of spec/src/file_check.cpp. Each object is read
    by the same checks as a file of its own (R36d), without R16: ObjectFiles' checksum covered
    its bytes (or the caller asked to skip R16), as §11 allows and the C++ reader does."""
    if not allow_instances:  # (an object with bit 5 is refused before it is read: _check_objects)
        f.fail("R36d: an instanced scene cannot be an object of another (two levels at most)")
    other = f.feature_flags & REQUIRED_FEATURE_MASK & ~FEATURE_INSTANCES
    if other:  # R36a, §4.2
        f.fail(f"R36a: feature bit 5 (instances) stands alone, but required feature bits "
               f"0x{other:04x} are set too")
    _forbid(f, [t for t in sorted(SECTION_NAMES) if t not in INSTANCED_SECTIONS], "R36a",
            "an instanced scene (its geometry is in its objects)")
    if f.primitive_count != f.leaf_count:
        f.fail(f"R36a: primitive_count {f.primitive_count} differs from leaf_count {f.leaf_count} "
               f"(both count the instances)")
    if f.max_leaf_primitives != 1:
        f.fail(f"R36a: max_leaf_primitives {f.max_leaf_primitives}, not 1 (a leaf is one instance)")
    if f.box_grid_step != 0 or any(c != 0 for c in f.box_grid_origin):  # NaN is not 0
        f.fail(f"R36a: box grid origin {list(f.box_grid_origin)} step {f.box_grid_step}, not 0 "
               f"(an instanced scene has no box grid)")
    _section_of_size(f, NODE_PAIRS_F32, NODE_PAIR_F32.itemsize * f.node_pair_count, "R36a")
    _section_of_size(f, INSTANCES, INSTANCE_RECORD_DT.itemsize * f.leaf_count, "R36a")
    for t in (OBJECT_TABLE, OBJECT_FILES):
        if t not in f.known:
            f.fail(f"R36a: required section {SECTION_NAMES[t]} is missing (instanced scene)")
    table = f.known[OBJECT_TABLE]
    if table.size == 0 or table.size % OBJECT_ENTRY_DT.itemsize or \
            table.size // OBJECT_ENTRY_DT.itemsize > MAX_OBJECTS:
        f.fail(f"R36a: section ObjectTable is {table.size} bytes, not 1..{MAX_OBJECTS} entries of "
               f"{OBJECT_ENTRY_DT.itemsize} bytes")
    f.node_pairs = f.array(NODE_PAIRS_F32, NODE_PAIR_F32)
    f.instances = f.array(INSTANCES, INSTANCE_RECORD_DT)
    f.object_table = f.array(OBJECT_TABLE, OBJECT_ENTRY_DT)
    # R36b: the tree as R32 and R35, its leaf indices instances
    p = f.node_pairs
    lo = np.stack([p["lo0"], p["lo1"]], axis=1)
    hi = np.stack([p["hi0"], p["hi1"]], axis=1)
    ok = np.all(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi), axis=2)
    bad = (f.node_info() != EMPTY_NODE) & ~ok
    if bad.any():
        i, slot = (int(x) for x in np.argwhere(bad)[0])
        f.fail(f"R36b: pair {i} slot {slot} box lo {lo[i, slot].tolist()} hi {hi[i, slot].tolist()} "
               f"is not valid (finite, lo <= hi on every axis)")
    f.check_tree()
    # R36c: every instance's object in the table, its transforms finite
    count = len(f.object_table)
    inst = f.instances
    finite = np.all(np.isfinite(inst["to_world"]) & np.isfinite(inst["to_object"]), axis=(1, 2))
    bad = (inst["object"] >= count) | ~finite
    if bad.any():
        i = int(np.argmax(bad))
        if int(inst["object"][i]) >= count:
            f.fail(f"R36c: instance {i} names object {int(inst['object'][i])}, ObjectTable holds {count}")
        f.fail(f"R36c: instance {i} has a non-finite transform (to_world {inst['to_world'][i].tolist()}, "
               f"to_object {inst['to_object'][i].tolist()})")
    _check_objects(f)  # R36d
    # R36e: the triangles the scene draws (Python integers: no overflow)
    uses = np.bincount(inst["object"].astype(np.int64), minlength=count).tolist()
    triangles = sum(n * o.triangle_count for n, o in zip(uses, f.objects))
    if triangles != f.triangle_count:
        f.fail(f"R36e: triangle_count {f.triangle_count}, the instances draw {triangles} (the sum of "
               f"their objects' triangle_count)")


def _check_objects(f: QbvhFile):
    """R36d (§6.13), object by object in ObjectTable order: a 64-byte aligned range of
    ObjectFiles starting at or after the end of the object before it (the first: at or after
    ObjectFiles' start), holding a complete one-level file that passes §11 on its own. An object
    with feature bit 5 set is refused from its header word before it is read, so no file nests
    deeper than two levels. ObjectEntry offsets count from the start of the file."""
    files = f.known[OBJECT_FILES]
    files_end = files.offset + files.size
    previous_end = files.offset
    objects = []
    for k, (offset, size) in enumerate(f.object_table.tolist()):
        if offset % SECTION_ALIGNMENT or offset < previous_end or offset > files_end or \
                size > files_end - offset:
            f.fail(f"R36d: object {k} [{offset}, +{size}) is not a {SECTION_ALIGNMENT}-byte aligned "
                   f"range of ObjectFiles [{files.offset}, {files_end}) at or after the end of the "
                   f"object before it ({previous_end})")
        previous_end = offset + size
        data = f.data[offset:offset + size]
        if len(data) >= 28 and data[:8] == MAGIC and \
                struct.unpack_from("<I", data, 24)[0] & FEATURE_INSTANCES:
            f.fail(f"R36d: object {k} has feature bit 5 set: an instanced scene cannot be an object "
                   f"of another (two levels at most)")
        problem = None
        try:
            o = _read(data, "", verify_checksums=False, allow_instances=False)
        except QbvhFormatError as e:
            problem = str(e)
        if problem is not None:
            f.fail(f"R36d: object {k}: {problem}")
        o.name = f"{f.name} object {k}" if f.name else f"object {k}"
        objects.append(o)
    f.objects = objects


def read(source, verify_checksums: bool = True) -> QbvhFile:
    """Read and check a .qbvh16 file (a path, or the file's bytes); raise QbvhFormatError.

    Performs every reader check of spec §11 (R1-R35, R35w for wide nodes) and the 1.1 checks
    of §7.5 (lattice, precise leaves) and §3.3 (SourceTriangleIds size); for clustered leaves
    (1.4) R33f, R33g and R33h; for an instanced scene (1.5) R36a-R36e instead of R20-R35, each
    object read as a file of its own (QbvhFile.objects). R16 is skipped only if
    verify_checksums is False (and for an instanced scene's objects, whose bytes ObjectFiles'
    checksum covers, §11 R36d). Box conservativeness is a writer rule that §11 does not ask of
    readers: call QbvhFile.check_conservative() for it."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        data, name = bytes(source), ""
    else:
        name = os.fspath(source)
        with open(name, "rb") as fh:
            data = fh.read()
    return _read(data, name, verify_checksums, allow_instances=True)


def _read(data: bytes, name: str, verify_checksums: bool, allow_instances: bool) -> QbvhFile:
    """read() of the bytes `data`; allow_instances False for an instanced scene's objects."""
    f = QbvhFile(data, name)
    _check_header(f)                         # R1-R10
    _check_section_table(f, verify_checksums)  # R11-R16
    _check_counts(f)                         # R17-R19
    if f.instanced:
        _check_instanced(f, allow_instances)  # R36a-R36e (1.5), instead of R20-R35
        return f
    _check_mode_sections(f)                  # R20-R23, R28-R30, R33, R33a-R33c, R33e, R33f
    _check_frame(f)                          # R33d (1.2)
    _check_decode_parameters(f)              # R24, §7.5 lattice
    _check_leaves(f)                         # R34
    _check_precise_leaves(f)                 # §7.5 precise leaves (needs R34)
    _check_clusters(f)                       # R33g (1.4) clusters (needs R34)
    _check_cluster_materials(f)              # R33h (1.4) cluster materials (needs R34)
    _check_quads(f)                          # R25, R26 (quad leaves)
    _check_boxes_and_triangles(f)            # R27, R31, R32
    f.check_tree()                           # R35, or R35w with wide nodes (1.3)
    return f
