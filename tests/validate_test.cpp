// validate_test.cpp - the validator catches planted faults, and passes what the compiler writes.
#include <gtest/gtest.h>

#include <cmath>

#include "test_util.h"
#include "validate.h"

namespace qbvh16::test {
namespace {

validate::Report check(const std::vector<uint8_t>& b) {
  const FileBuffer copy = FileBuffer::copy(b.data(), b.size());
  return validate::validate_bytes(copy.data(), copy.size(), "planted.qbvh16");
}

bool mentions(const validate::Report& r, const std::string& text) {
  for (const std::string& f : r.failures)
    if (f.find(text) != std::string::npos) return true;
  return false;
}

const compiler::SourceMesh& elephant() {
  static const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("elephant.off"));
  return mesh;
}

TEST(Validate, PassesCompiledFilesAndReportsWhatItChecked) {
  for (auto mode : {compiler::Mode::Paper, compiler::Mode::Float}) {
    const validate::Report r = check(compile_bytes(elephant(), mode));
    EXPECT_TRUE(r.valid()) << (r.failures.empty() ? "" : r.failures.front());
    EXPECT_EQ(r.exit_code(), 0);
    EXPECT_EQ(r.primitives_reached, r.primitives);
    EXPECT_EQ(r.boxes_checked, 2 * r.node_pairs);
    EXPECT_EQ(r.to_json()["valid"], true);
  }
}

TEST(Validate, CatchesAPlantedNonConservativeQuantizedBox) {
  std::vector<uint8_t> b = compile_bytes(elephant(), compiler::Mode::Paper);
  const SectionEntry e = section_entry(b, SectionType::NodePairsQ16);
  const uint32_t pairs = header_of(b).node_pair_count;
  // The last pair holds at least one leaf; pull its box's upper x bound in by one grid step.
  const uint64_t at = e.offset + uint64_t(pairs - 1) * sizeof(NodePairQ16);
  NodePairQ16 p = read_at<NodePairQ16>(b, at);
  const int slot = (p.info[0] & kLeafBit) ? 0 : 1;
  ASSERT_TRUE(p.info[slot] & kLeafBit);
  ASSERT_GT(p.box[slot].hi[0], p.box[slot].lo[0]);
  p.box[slot].hi[0] -= 1;
  write_at(b, at, p);
  refresh_checksums(b);
  const validate::Report r = check(b);
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.exit_code(), 1);
  EXPECT_TRUE(mentions(r, "decoded vertices lie outside its box")) << r.to_json().dump();
  EXPECT_EQ(r.to_json()["valid"], false);
}

std::vector<uint8_t> wide_file(const compiler::SourceMesh& mesh) {
  compiler::CompileOptions o;
  o.mode = compiler::Mode::Watertight;
  o.nodes = compiler::NodeLayout::Wide;
  o.threads = 2;
  return compiler::compile_mesh(mesh, o, nullptr);
}

// Wide nodes (format 1.3): every child box must hold the geometry below it, exactly. Pulling the
// root's inner child's or a leaf child's upper x bound in by one step must be caught (the
// writer's step is the smallest that reaches the geometry).
TEST(Validate, WideNodesPassAndAPulledInChildBoxIsCaught) {
  const std::vector<uint8_t> good = wide_file(elephant());
  const validate::Report ok = check(good);
  ASSERT_TRUE(ok.valid()) << (ok.failures.empty() ? "" : ok.failures.front());
  EXPECT_EQ(ok.primitives_reached, ok.primitives);
  const SectionEntry e = section_entry(good, SectionType::WideNodesQ8);
  ASSERT_GT(e.size, 0u);
  for (const bool inner : {true, false}) {
    // The first node with a child of the kind, and that child.
    uint32_t node = 0, slot = kWideNodeWidth;
    for (; node < header_of(good).node_pair_count && slot == kWideNodeWidth; ++node) {
      const WideNodeQ8 n = read_at<WideNodeQ8>(good, e.offset + uint64_t(node) * sizeof(WideNodeQ8));
      for (uint32_t c = 0; c < kWideNodeWidth && slot == kWideNodeWidth; ++c)
        if ((inner ? (n.inner_mask >> c) & 1u : n.leaf_meta[c] != 0) && n.hi[0][c] > n.lo[0][c]) slot = c;
    }
    ASSERT_LT(slot, kWideNodeWidth);
    --node;
    std::vector<uint8_t> b = good;
    const uint64_t at = e.offset + uint64_t(node) * sizeof(WideNodeQ8);
    WideNodeQ8 n = read_at<WideNodeQ8>(b, at);
    n.hi[0][slot] -= 1;
    write_at(b, at, n);
    refresh_checksums(b);
    const validate::Report r = check(b);
    EXPECT_FALSE(r.valid()) << (inner ? "inner" : "leaf") << " child of node " << node;
    EXPECT_TRUE(mentions(r, inner ? "does not hold the geometry below it" : "decoded vertices lie outside its box"))
        << r.to_json().dump();
  }
}

TEST(Validate, CatchesAChildBoxOutsideItsParentInFloatMode) {
  std::vector<uint8_t> b = compile_bytes(elephant(), compiler::Mode::Float);
  const SectionEntry e = section_entry(b, SectionType::NodePairsF32);
  // Pair 0 holds the root's children; shrink child 0, whose subtree then pokes out of it.
  NodePairF32 p = read_at<NodePairF32>(b, e.offset);
  ASSERT_FALSE(p.info[0] & kLeafBit);
  p.box[0].hi[1] = std::nextafter(p.box[0].hi[1], -INFINITY);
  write_at(b, e.offset, p);
  refresh_checksums(b);
  const validate::Report r = check(b);
  EXPECT_FALSE(r.valid());
  EXPECT_TRUE(mentions(r, "not inside its parent") || mentions(r, "outside its box")) << r.to_json().dump();
}

TEST(Validate, CatchesAPlantedOutOfRangeIndex) {
  std::vector<uint8_t> b = compile_bytes(elephant(), compiler::Mode::Paper);
  const SectionEntry e = section_entry(b, SectionType::NodePairsQ16);
  const uint32_t leaves = header_of(b).leaf_count;
  const uint32_t pairs = header_of(b).node_pair_count;
  const uint64_t at = e.offset + uint64_t(pairs - 1) * sizeof(NodePairQ16);
  NodePairQ16 p = read_at<NodePairQ16>(b, at);
  const int slot = (p.info[0] & kLeafBit) ? 0 : 1;
  p.info[slot] = kLeafBit | (leaves + 3);
  write_at(b, at, p);
  refresh_checksums(b);
  const validate::Report r = check(b);
  EXPECT_EQ(r.exit_code(), 1);
  EXPECT_TRUE(mentions(r, "references leaf " + std::to_string(leaves + 3))) << r.to_json().dump();
  EXPECT_TRUE(mentions(r, "is not referenced by any node")) << "the orphaned leaf is listed too";
}

TEST(Validate, CatchesAPrimitiveRangeOutOfRange) {
  std::vector<uint8_t> b = compile_bytes(elephant(), compiler::Mode::Paper);
  const SectionEntry e = section_entry(b, SectionType::LeafPrimitiveBegin);
  const uint32_t leaves = header_of(b).leaf_count;
  write_at<uint32_t>(b, e.offset + 4ull * leaves, uint32_t(header_of(b).primitive_count + 10));
  refresh_checksums(b);
  const validate::Report r = check(b);
  EXPECT_EQ(r.exit_code(), 1);
  EXPECT_TRUE(mentions(r, "leaves end at primitive")) << r.to_json().dump();
}

TEST(Validate, GarbageIsUnusableNotInvalid) {
  const std::vector<uint8_t> garbage(4096, 0x5A);
  EXPECT_EQ(check(garbage).exit_code(), 2);
  EXPECT_EQ(check({}).exit_code(), 2);
  EXPECT_EQ(validate::validate_file(tmp_path("does-not-exist.qbvh16")).exit_code(), 2);
}

}  // namespace
}  // namespace qbvh16::test
