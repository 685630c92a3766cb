// qbvh16/format.h - the on-disk layout of a .qbvh16 file, version 1.5.
//
// This header is the single source of truth for the bytes of the format; spec/qbvh16.md is
// the normative prose around it and names these structures. Every part of the project
// (compiler, both runtimes, validator) includes this file and nothing else defines the layout.
// It depends on nothing but <cstdint> and compiles as C++17 and as CUDA.
//
// All multi-byte values are little-endian. All structures are plain data with no padding that
// is not spelled out; the static_asserts at the end pin every size and offset to the spec.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qbvh16 {

// ---------------------------------------------------------------------------------------------
// Version and identification

// "QBVH16", then 0x1A and '\n' so that text-mode transfers and `type`/`cat` are caught early.
constexpr uint8_t kMagic[8] = {'Q', 'B', 'V', 'H', '1', '6', 0x1A, '\n'};
constexpr uint16_t kVersionMajor = 1;  // a reader rejects any other major version
constexpr uint16_t kVersionMinor = 5;  // a reader accepts any minor version of its major
                                       // 1.1 adds watertight mode (kFeatureWatertight),
                                       // 1.2 the scene frame (kFeatureFrame),
                                       // 1.3 wide nodes (kFeatureWideNodes),
                                       // 1.4 clustered leaves (kFeatureClusters),
                                       // 1.5 instanced scenes (kFeatureInstances)

// Every section starts at a multiple of this, so the file can be memory-mapped and uploaded
// to a GPU as one block with every section naturally aligned.
constexpr uint64_t kSectionAlignment = 64;

// ---------------------------------------------------------------------------------------------
// Limits. The writer refuses to exceed any of them (a hard error, never truncation); the
// loader rejects files that do.

constexpr uint32_t kMaxLeafPrimitives = 32;          // primitives (quads or triangles) per leaf
constexpr uint32_t kMaxTreeDepth = 64;               // pair levels below the root
constexpr uint32_t kMaxNodePairs = 0x7FFFFFFEu;      // pair indices fit in 31 bits
constexpr uint32_t kMaxLeaves = 0x7FFFFFFEu;         // leaf indices fit in 31 bits
constexpr uint64_t kMaxPrimitives = 0x7FFFFFFEull;   // hit ids (2*quad+1) stay below kInvalidId
constexpr uint32_t kMaxSections = 1024;             // entries in the section table
constexpr uint32_t kQuantizedVertexMax = 32767;      // |q| of a quantized vertex coordinate
constexpr uint32_t kQuantizedBoxMax = 65535;         // largest quantized box coordinate
constexpr uint32_t kMaxLatticeShift = 14;            // leaf step of 2^shift lattice cells
constexpr int32_t kMaxLatticeBase = 1 << 25;         // |LeafDecodeLattice::base|
constexpr int32_t kLatticeCells = 1 << 24;           // lattice coordinates of vertices: 0..2^24
constexpr int32_t kMaxFrameExponent = 160;           // |SceneFrame::exponent|

// ---------------------------------------------------------------------------------------------
// Feature flags (FileHeader::feature_flags). Bits 0..15 are required features: a reader that
// does not know a set bit there must reject the file. Bits 16..31 are optional hints that a
// reader may ignore.

enum FeatureFlag : uint32_t {
  kFeatureQuantized = 1u << 0,  // Q16 node boxes and Q16 quads (paper and watertight modes)
  kFeatureWatertight = 1u << 1, // with kFeatureQuantized: quads decode on the global vertex
                                // lattice (LeafDecodeLattice), so shared vertices agree
  kFeatureFrame = 1u << 2,      // (1.2) geometry is stored in the local space of a SceneFrame:
                                // readers move each ray into it before the query
  kFeatureWideNodes = 1u << 3,  // (1.3) with kFeatureWatertight: the tree is WideNodesQ8
                                // (eight children a node, 8-bit boxes in the node's frame)
                                // instead of NodePairsQ16
  kFeatureClusters = 1u << 4,   // (1.4) with kFeatureWideNodes: each leaf is a cluster, its
                                // vertices stored once at the fewest bits (ClusterHeaders,
                                // ClusterData) instead of QuadsQ16 and LeafDecodeLattice
  kFeatureInstances = 1u << 5,  // (1.5) a two-level scene: no geometry of its own, but objects
                                // (whole one-level files, ObjectFiles) placed by instances
                                // (Instances), under a float tree over the instances' boxes
};
constexpr uint32_t kRequiredFeatureMask = 0x0000FFFFu;
constexpr uint32_t kKnownRequiredFeatures =
    kFeatureQuantized | kFeatureWatertight | kFeatureFrame | kFeatureWideNodes | kFeatureClusters | kFeatureInstances;

// ---------------------------------------------------------------------------------------------
// Sections. Values are never reused; new sections get new numbers.

enum class SectionType : uint32_t {
  NodePairsQ16 = 1,         // NodePairQ16[node_pair_count]          (quantized mode)
  NodePairsF32 = 2,         // NodePairF32[node_pair_count]          (float mode)
  LeafDecodeQ16 = 3,        // LeafDecodeQ16[leaf_count]             (quantized mode)
  LeafPrimitiveBegin = 4,   // uint32_t[leaf_count + 1]              (both modes)
  QuadsQ16 = 5,             // QuadQ16[primitive_count]              (quantized mode)
  TrianglesF32 = 6,         // TriangleF32[primitive_count]          (float mode)
  MaterialIds = 7,          // uint32_t[primitive_count]             (optional)
  Metadata = 8,             // UTF-8 JSON text, not NUL-terminated   (optional)
  VertexLattice = 9,        // VertexLattice (one)                   (watertight mode)
  LeafDecodeLattice = 10,   // LeafDecodeLattice[leaf_count]         (watertight mode)
  SourceTriangleIds = 11,   // uint32_t[hit id count]                (optional, --keep-ids)
  LeafWideBegin = 12,       // uint32_t[leaf_count]                  (watertight, error budget)
  QuadsHigh16 = 13,         // QuadQ16[precise leaves' quads]       (watertight, error budget)
  SceneFrame = 14,          // SceneFrame (one)                      (with kFeatureFrame)
  WideNodesQ8 = 15,         // WideNodeQ8[node_pair_count]           (with kFeatureWideNodes)
  ClusterHeaders = 16,      // ClusterHeader[leaf_count]             (with kFeatureClusters)
  ClusterData = 17,         // uint32_t words: indices and vertices  (with kFeatureClusters)
  ClusterMaterials = 18,    // uint32_t words: materials per cluster (kFeatureClusters, optional)
  ObjectTable = 19,         // ObjectEntry[object_count]             (with kFeatureInstances)
  ObjectFiles = 20,         // the objects' files, 64-byte aligned   (with kFeatureInstances)
  Instances = 21,           // InstanceRecord[leaf_count]            (with kFeatureInstances)
};
constexpr uint32_t kLastKnownSection = uint32_t(SectionType::Instances);

enum SectionFlag : uint32_t {
  kSectionRequired = 1u << 0,  // a reader that does not know the type must reject the file
};

// ---------------------------------------------------------------------------------------------
// File header, at offset 0.

struct FileHeader {
  uint8_t magic[8];               // kMagic
  uint16_t version_major;         // kVersionMajor
  uint16_t version_minor;         // kVersionMinor
  uint32_t header_size;           // sizeof(FileHeader)
  uint64_t file_size;             // total bytes, equal to the file's length
  uint32_t feature_flags;         // FeatureFlag bits
  uint32_t section_count;         // entries in the section table
  uint64_t section_table_offset;  // sizeof(FileHeader): the table follows the header
  double scene_min[3];            // bounds of the source triangles, before any quantization
  double scene_max[3];
  uint64_t triangle_count;        // source triangles the file holds
  uint64_t primitive_count;       // quads (quantized mode) or triangles (float mode)
  uint32_t node_pair_count;       // stored sibling pairs; pair 0 holds the root's children
  uint32_t leaf_count;
  float box_grid_origin[3];       // global box grid: coordinate(q) = origin + float(q) * step
  float box_grid_step;            //   (quantized mode; all four are 0 in float mode)
  uint32_t max_leaf_primitives;   // the largest leaf, 1..max_leaf_primitives_limit(wide)
  uint32_t tree_depth;            // pair levels (1 = only pair 0), 1..kMaxTreeDepth
  uint32_t reserved;              // 0
  uint32_t header_crc;            // CRC-32 of this header (with header_crc = 0) + section table
};

struct SectionEntry {
  uint32_t type;    // SectionType
  uint32_t flags;   // SectionFlag bits
  uint64_t offset;  // from the start of the file, a multiple of kSectionAlignment
  uint64_t size;    // bytes of payload (padding to the next section is not counted)
  uint32_t crc32;   // CRC-32 of the payload
  uint32_t reserved;  // 0
};

// ---------------------------------------------------------------------------------------------
// BVH nodes. The tree is binary; siblings are stored together as a pair and the root is not
// stored and never tested: traversal starts with the two boxes of pair 0.
//
// A NodeInfo word describes one child:
//   bit 31 clear: inner node; bits 0..30 = index of the pair holding its two children, which
//                 must be greater than the index of the pair holding this word;
//   bit 31 set:   leaf; bits 0..30 = leaf index into LeafPrimitiveBegin (and LeafDecodeQ16);
//   kEmptyNode:   no child (only a scene of one leaf has one: pair 0 slot 1). Its box is
//                 empty (lo > hi on every axis) so no ray can enter it.

using NodeInfo = uint32_t;
constexpr NodeInfo kLeafBit = 0x80000000u;
constexpr NodeInfo kNodeIndexMask = 0x7FFFFFFFu;
constexpr NodeInfo kEmptyNode = 0xFFFFFFFFu;

// 16-bit box on the global box grid, rounded outward when written.
struct BoxQ16 {
  uint16_t lo[3];
  uint16_t hi[3];
};

struct NodePairQ16 {  // 32 bytes: two boxes and two NodeInfo words
  BoxQ16 box[2];
  NodeInfo info[2];
};

struct BoxF32 {
  float lo[3];
  float hi[3];
};

struct NodePairF32 {  // 64 bytes, the layout of the paper's uncompressed baseline
  BoxF32 box[2];
  NodeInfo info[2];
  uint32_t reserved[2];  // 0
};

// ---------------------------------------------------------------------------------------------
// Leaves and primitives.
//
// LeafPrimitiveBegin[i] is the first primitive of leaf i; leaf i holds primitives
// [begin[i], begin[i+1]). begin[0] = 0, begin[leaf_count] = primitive_count, and every leaf
// holds 1..max_leaf_primitives of them.

// Per-leaf decode of quantized vertices: vertex = centre + float(q) * scale, per axis, in
// IEEE single precision, the product rounded before the sum (no fused multiply-add).
struct LeafDecodeQ16 {
  float centre[3];
  float scale;  // > 0, finite
};

// A quad of four 16-bit vertices, each coordinate in [-32767, 32767]. It is traced as the two
// triangles (v0, v1, v2) and (v0, v2, v3), which share the diagonal v0-v2. A lone triangle is
// stored with v3 equal to v2 (all three coordinates), and has no second triangle.
struct QuadQ16 {
  int16_t v[4][3];
};

struct TriangleF32 {
  float v[3][3];
};

// Watertight mode. Every vertex lies on one global lattice: world = float(n) * step + origin,
// with integer lattice coordinates n in [0, kLatticeCells], so float(n) is exact, and step a
// power of two, so the product is exact too; only the final sum rounds. A leaf stores its
// quads' QuadQ16 values as offsets on its own coarser step of 2^shift cells from a base point:
//   n = base + q * 2^shift   (32-bit integer arithmetic, exact within the limits)
// The writer snaps a vertex shared by leaves of different shift to the coarsest of their
// steps, so every leaf holding it computes the same n, hence the bit-identical float triple.
struct VertexLattice {
  float origin[3];  // finite
  float step;       // a positive power of two
};

struct LeafDecodeLattice {
  int32_t base[3];  // lattice coordinates, |base| <= kMaxLatticeBase, multiples of 2^shift
  uint32_t shift;   // 0..kMaxLatticeShift
};

// Precise leaves (watertight mode under an error budget). A leaf whose 16-bit offsets would
// need a step too coarse for the budget stores 32-bit offsets instead: QuadsQ16 holds their low 16
// bits (as int16 bit patterns) and QuadsHigh16, at LeafWideBegin[leaf] + (primitive - first
// primitive of the leaf), their high 16 bits. LeafWideBegin is kInvalidId for a 16-bit leaf.
// (The section's name is older than the word: its "wide" means these 32-bit offsets, not a
// wide BVH node; the name is part of the format, spec/qbvh16.md §3.3.)
//   offset = int32(uint32(uint16(high)) << 16 | uint16(low)),   n = base + offset * 2^shift
// The writer keeps |n| within kLatticeCells, so no arithmetic overflows.

// Scene frame (1.2, with kFeatureFrame). Every coordinate the file stores (boxes, box grid,
// leaf decode, lattice, vertices) is in the frame's local space:
//   world = origin + 2^exponent * local     (in double)
// so a scene of any size and place is stored near the origin at unit size, where binary32 has
// its precision and the triangle test's products neither overflow (a 1e30 scene) nor vanish
// into denormals (a 1e-30 one). A reader moves each world ray into the frame, in double:
//   org_local = float((org - origin) * 2^-exponent), tmin/tmax_local = float(t * 2^-exponent),
// leaves dir as it is, and returns t_world = float(t_local * 2^exponent).
struct SceneFrame {
  double origin[3];  // finite
  int32_t exponent;  // |exponent| <= kMaxFrameExponent
  uint32_t reserved; // 0
};

// Wide nodes (1.3, with kFeatureWideNodes; watertight mode only). The tree is a list of
// WideNodeQ8, node 0 the root (stored and tested, unlike a pair tree's root); the header's
// node_pair_count counts them and tree_depth gives their levels (root = 1). A node has up to
// kWideNodeWidth children, each in a slot c:
//   inner:  bit c of inner_mask; the child is node child_base + (number of inner slots before
//           c), so a node's inner children are consecutive, and after the node itself;
//   leaf:   leaf_meta[c] != 0: the child's quad count, 1..kMaxWideLeafPrimitives; its quads
//           are quads [offset, offset + count) of leaf `group` (LeafPrimitiveBegin), decoded
//           with that leaf's LeafDecodeLattice, where offset is the sum of leaf_meta over the
//           slots before c (wide_leaf_offset, decode.h). A node's leaf children share its one
//           leaf (the "group"), in slot order, and together hold each of its quads exactly
//           once; group is kInvalidId for a node without leaf children;
//   empty:  neither (leaf_meta[c] == 0, bit c clear).
// Child box coordinates are 8-bit in the node's frame, decoded as a box grid coordinate
// (decode.h): origin[a] + float(q) * 2^exponent[a]; the writer rounds them outward, so the
// decoded box holds what the child decodes to.
constexpr uint32_t kWideNodeWidth = 8;
constexpr uint32_t kMaxWideLeafPrimitives = 16;  // quads of one leaf slot
// A wide file's leaves (groups) hold up to a node's worth of slots: its header's
// max_leaf_primitives is in 1..kMaxWideGroupPrimitives (a pair tree's, 1..kMaxLeafPrimitives).
constexpr uint32_t kMaxWideGroupPrimitives = kWideNodeWidth * kMaxWideLeafPrimitives;
// The bound on max_leaf_primitives (R17) for a file with or without wide nodes.
constexpr uint32_t max_leaf_primitives_limit(bool wide_nodes) {
  return wide_nodes ? kMaxWideGroupPrimitives : kMaxLeafPrimitives;
}
constexpr int32_t kMinWideExponent = -126;       // 2^exponent is a normal float
constexpr int32_t kMaxWideExponent = 127;

struct WideNodeQ8 {  // 80 bytes
  float origin[3];                  // finite
  int8_t exponent[3];               // kMinWideExponent..kMaxWideExponent
  uint8_t inner_mask;
  uint32_t child_base;              // the first inner child, if any
  uint32_t group;                   // leaf holding the leaf children's quads, or kInvalidId
  uint8_t leaf_meta[kWideNodeWidth];
  uint8_t lo[3][kWideNodeWidth];    // per axis, per slot
  uint8_t hi[3][kWideNodeWidth];
};

// Clustered leaves (1.4, with kFeatureClusters, which needs kFeatureWideNodes). Each leaf of
// the file (a wide node's group) is a cluster: its distinct vertices stored once, as unsigned
// offsets on the leaf's step of the global vertex lattice (VertexLattice), with per axis the
// fewest bits that hold them; its quads as four small indices into those vertices. Vertex i of
// a cluster decodes, per axis a, to the lattice point
//   n = base[a] + field << shift      (field: width[a] bits; uint32 arithmetic, exact)
// and then as every watertight vertex does (decode_lattice_value): the same lattice point gives
// the same float in every cluster, so the mode stays watertight.
//
// A cluster's words in ClusterData, from data_begin: first its quads' indices, 4 per quad, each
// index_width bits, quad j's index k at bit (4 j + k) * index_width; then, from the next whole
// word, its vertices, vertex i at bit i * (width[0] + width[1] + width[2]) with its x field
// first, then y, then z. Bit b of a stream is bit (b mod 32) of word (b / 32), little-endian, so
// 57 bits from any bit on are read as eight bytes or three aligned words (cluster_window,
// decode.h). A quad whose index 3 repeats index 2 is a lone triangle. The section ends with
// kClusterPadWords words past the last cluster's data, so that such a read stays inside it;
// writers write them 0.
//
// The header packs its fields into four words:
//   word a (a = 0, 1, 2): bits 0..23 base[a], bits 24..28 width[a], bits 29..31 three bits of
//                         `packed` (word 0 its bits 0..2, word 1 bits 3..5, word 2 bits 6..8);
//   packed: bits 0..3 shift (0..kMaxLatticeShift), bits 4..7 index_width
//           (1..kMaxClusterIndexWidth), bit 8 zero;
//   word 3: data_begin, the cluster's first word in ClusterData.
// base[a] is a multiple of 2^shift, and every vertex a quad names decodes to n <= kLatticeCells
// on each axis, so the sum is exact in uint32 and float(n) is exact.
struct ClusterHeader {  // 16 bytes
  uint32_t axis[3];
  uint32_t data_begin;
};
constexpr uint32_t kClusterBaseBits = 24;        // base[a] < 2^24
constexpr uint32_t kMaxClusterWidth = 24;        // bits of a vertex field
constexpr uint32_t kMaxClusterIndexWidth = 9;    // a group holds up to 128 quads, 512 corners
constexpr uint32_t kClusterPadWords = 2;         // ClusterData's words after the last cluster's

// The accessors of these fields, and make_cluster_header, are in decode.h.

// Materials of clustered leaves (1.4; optional, present when the scene has several materials,
// instead of MaterialIds). A cluster keeps one material or a small palette of them, so a
// material costs about a word per cluster instead of one per primitive. ClusterMaterials is a
// uint32_t word array; word l (l < leaf_count) is cluster l's entry:
//   bit 31 clear: every quad of the cluster has material `entry` (so such ids are < 2^31);
//   bit 31 set:   bits 0..30 are p, the word where the cluster's palette starts. Word p holds
//                 the palette's size c (bits 0..8, 2..twice the cluster's quads), the width e of
//                 its materials (bits 9..13, 1..31), and a flag T (bit 14); bits 15..31 zero.
//                 From word p + 1 its c materials, material i the e-bit field at bit i * e (a
//                 field may straddle two words), in ceil(c * e / 32) words; then, from the next
//                 whole word, the palette indices: with T, one for each triangle of each quad,
//                 triangle k of quad j (hit id 2 q + k) at bit (2 j + k) * w (a lone triangle's
//                 second repeats its first); without T, one a quad, quad j's at bit j * w, for
//                 both its triangles. w is the power of two cluster_palette_index_width(c) (1, 2,
//                 4 or 8), so that no index straddles two words. Bit b of a stream is
//                 bit (b mod 32) of its word b / 32, as in ClusterData. Materials are per
//                 triangle so that a quad may join two triangles of different materials: a
//                 border between materials then leaves no triangle lone.
// The palettes follow the entries in cluster order, each right after the one before, and the
// last ends at the section's end. The writer gives e the fewest bits of the palette's largest
// material, so 16 CAD face materials take 4 bits each, not a word, and sets T only in a
// cluster with a quad of two materials.
constexpr uint32_t kClusterPaletteFlag = 1u << 31;
static_assert(2 * kMaxWideGroupPrimitives <= 0x1FF, "a palette's size (at most a cluster's triangles) fits its 9 bits");

// Instanced scenes (1.5, with kFeatureInstances, which no other feature bit may join). The file
// holds no geometry of its own. Its objects are whole one-level .qbvh16 files of any mode (an
// object may not be instanced itself), stored one after another in ObjectFiles, each at a
// multiple of kSectionAlignment from the start of the file, so that each one's own sections keep
// their alignment; ObjectTable gives each one's place. Its instances place objects in the world:
//   world point = to_world * (object point, 1)     (3x4, row-major)
// and to_object is that map's inverse, computed by the writer in double and rounded to float.
// A reader moves a world ray into an instance's object by to_object (instance_ray, instances.h),
// in float, in one fixed order, leaving tmin and tmax as they are: an affine map keeps the ray's
// parameter, so the object's hit distance is the world hit's.
// The tree is NodePairsF32 over the instances: a leaf child's index is an instance index (leaf i
// is instance i, so the header's leaf_count and primitive_count count the instances and
// max_leaf_primitives is 1), and its box holds the instance's object in world space, rounded
// outward and padded (spec/qbvh16.md 10.4). The header's triangle_count counts the triangles
// the instances draw; its bounds are the instances' boxes'. A hit names its instance.
constexpr uint32_t kMaxObjects = 1u << 24;       // entries of ObjectTable

struct ObjectEntry {  // 16 bytes
  uint64_t offset;    // of the object's file, from the start of this file, inside ObjectFiles
  uint64_t size;      // the object's file_size
};

struct InstanceRecord {  // 104 bytes
  float to_world[3][4];   // object to world; finite
  float to_object[3][4];  // world to object, the inverse; finite
  uint32_t object;        // index into ObjectTable
  uint32_t user_id;       // the application's own name for the instance (the writer's default:
                          // its index)
};

// Hit ids. In quantized mode the id of triangle k (0 or 1) of quad q is 2*q + k; in float mode
// it is the triangle's index. kInvalidId marks a miss.
constexpr uint32_t kInvalidId = 0xFFFFFFFFu;

// ---------------------------------------------------------------------------------------------
// Layout checks: these numbers are the ones spec/qbvh16.md gives.

static_assert(sizeof(FileHeader) == 144, "FileHeader size");
static_assert(offsetof(FileHeader, version_major) == 8, "FileHeader layout");
static_assert(offsetof(FileHeader, header_size) == 12, "FileHeader layout");
static_assert(offsetof(FileHeader, file_size) == 16, "FileHeader layout");
static_assert(offsetof(FileHeader, feature_flags) == 24, "FileHeader layout");
static_assert(offsetof(FileHeader, section_count) == 28, "FileHeader layout");
static_assert(offsetof(FileHeader, section_table_offset) == 32, "FileHeader layout");
static_assert(offsetof(FileHeader, scene_min) == 40, "FileHeader layout");
static_assert(offsetof(FileHeader, scene_max) == 64, "FileHeader layout");
static_assert(offsetof(FileHeader, triangle_count) == 88, "FileHeader layout");
static_assert(offsetof(FileHeader, primitive_count) == 96, "FileHeader layout");
static_assert(offsetof(FileHeader, node_pair_count) == 104, "FileHeader layout");
static_assert(offsetof(FileHeader, leaf_count) == 108, "FileHeader layout");
static_assert(offsetof(FileHeader, box_grid_origin) == 112, "FileHeader layout");
static_assert(offsetof(FileHeader, box_grid_step) == 124, "FileHeader layout");
static_assert(offsetof(FileHeader, max_leaf_primitives) == 128, "FileHeader layout");
static_assert(offsetof(FileHeader, tree_depth) == 132, "FileHeader layout");
static_assert(offsetof(FileHeader, reserved) == 136, "FileHeader layout");
static_assert(offsetof(FileHeader, header_crc) == 140, "FileHeader layout");

static_assert(sizeof(SectionEntry) == 32, "SectionEntry size");
static_assert(offsetof(SectionEntry, offset) == 8, "SectionEntry layout");
static_assert(offsetof(SectionEntry, size) == 16, "SectionEntry layout");
static_assert(offsetof(SectionEntry, crc32) == 24, "SectionEntry layout");

static_assert(sizeof(BoxQ16) == 12, "BoxQ16 size");
static_assert(sizeof(NodePairQ16) == 32, "NodePairQ16 size");
static_assert(offsetof(NodePairQ16, info) == 24, "NodePairQ16 layout");
static_assert(sizeof(BoxF32) == 24, "BoxF32 size");
static_assert(sizeof(NodePairF32) == 64, "NodePairF32 size");
static_assert(offsetof(NodePairF32, info) == 48, "NodePairF32 layout");
static_assert(sizeof(LeafDecodeQ16) == 16, "LeafDecodeQ16 size");
static_assert(sizeof(QuadQ16) == 24, "QuadQ16 size");
static_assert(sizeof(TriangleF32) == 36, "TriangleF32 size");
static_assert(sizeof(VertexLattice) == 16, "VertexLattice size");
static_assert(sizeof(LeafDecodeLattice) == 16, "LeafDecodeLattice size");
static_assert(sizeof(SceneFrame) == 32, "SceneFrame size");
static_assert(offsetof(SceneFrame, exponent) == 24, "SceneFrame layout");
static_assert(offsetof(LeafDecodeLattice, shift) == 12, "LeafDecodeLattice layout");
static_assert(sizeof(WideNodeQ8) == 80, "WideNodeQ8 size");
static_assert(offsetof(WideNodeQ8, exponent) == 12, "WideNodeQ8 layout");
static_assert(offsetof(WideNodeQ8, inner_mask) == 15, "WideNodeQ8 layout");
static_assert(offsetof(WideNodeQ8, child_base) == 16, "WideNodeQ8 layout");
static_assert(offsetof(WideNodeQ8, group) == 20, "WideNodeQ8 layout");
static_assert(offsetof(WideNodeQ8, leaf_meta) == 24, "WideNodeQ8 layout");
static_assert(offsetof(WideNodeQ8, lo) == 32, "WideNodeQ8 layout");
static_assert(offsetof(WideNodeQ8, hi) == 56, "WideNodeQ8 layout");
static_assert(sizeof(ObjectEntry) == 16, "ObjectEntry size");
static_assert(sizeof(InstanceRecord) == 104, "InstanceRecord size");
static_assert(offsetof(InstanceRecord, to_object) == 48, "InstanceRecord layout");
static_assert(offsetof(InstanceRecord, object) == 96, "InstanceRecord layout");
static_assert(sizeof(ClusterHeader) == 16, "ClusterHeader size");
static_assert(offsetof(ClusterHeader, data_begin) == 12, "ClusterHeader layout");
// A read of 57 bits (cluster_window) holds any field, and a quad's four indices.
static_assert(kMaxClusterWidth <= 57 && 4 * kMaxClusterIndexWidth <= 57, "cluster fields fit one window");

// The lattice arithmetic stays inside int32: |base| + 32767 * 2^kMaxLatticeShift < 2^31.
static_assert(int64_t(kMaxLatticeBase) + int64_t(32767) * (int64_t(1) << kMaxLatticeShift) < (int64_t(1) << 31),
              "lattice limits overflow int32");

}  // namespace qbvh16
