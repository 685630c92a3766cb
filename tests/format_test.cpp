// format_test.cpp - the reader's defences and the writer's limits: damaged, truncated, foreign
// and future files are rejected with a reason, never trusted; limits are hard errors.
#include <cstring>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "test_util.h"
#include "validate.h"
#include "writer.h"

namespace qbvh16::test {
namespace {

const std::vector<uint8_t>& fandisk(compiler::Mode mode) {
  static const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  static const std::vector<uint8_t> paper = compile_bytes(mesh, compiler::Mode::Paper);
  static const std::vector<uint8_t> flt = compile_bytes(mesh, compiler::Mode::Float);
  return mode == compiler::Mode::Paper ? paper : flt;
}

std::string load_error(const std::vector<uint8_t>& b, const CheckOptions& o = {}) {
  try {
    Scene::from_bytes(b.data(), b.size(), "damaged.qbvh16", o);
  } catch (const LoadError& e) {
    return e.what();
  }
  return "";
}

// The file re-laid with one more section in its table.
std::vector<uint8_t> with_extra_section(const std::vector<uint8_t>& b, uint32_t type, uint32_t flags,
                                        const std::string& payload) {
  FileHeader h = header_of(b);
  std::vector<SectionEntry> table(h.section_count);
  std::memcpy(table.data(), b.data() + sizeof h, table.size() * sizeof(SectionEntry));
  std::vector<std::vector<uint8_t>> payloads;
  for (const SectionEntry& e : table) payloads.emplace_back(b.begin() + e.offset, b.begin() + e.offset + e.size);
  table.push_back(SectionEntry{type, flags, 0, payload.size(), 0, 0});
  payloads.emplace_back(payload.begin(), payload.end());
  auto align = [](uint64_t x) { return (x + 63) / 64 * 64; };
  uint64_t offset = align(sizeof h + table.size() * sizeof(SectionEntry));
  for (SectionEntry& e : table) {
    e.offset = offset;
    offset = align(offset + e.size);
  }
  h.section_count = uint32_t(table.size());
  h.file_size = table.back().offset + table.back().size;
  std::vector<uint8_t> out(h.file_size, 0);
  std::memcpy(out.data(), &h, sizeof h);
  std::memcpy(out.data() + sizeof h, table.data(), table.size() * sizeof(SectionEntry));
  for (size_t i = 0; i < table.size(); ++i)
    if (!payloads[i].empty()) std::memcpy(out.data() + table[i].offset, payloads[i].data(), payloads[i].size());
  refresh_checksums(out);
  return out;
}

TEST(Crc32, MatchesZlib) {
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);  // the standard check value
  EXPECT_EQ(crc32("", 0), 0u);
  const char text[] = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(crc32(text, sizeof text - 1), 0x414FA339u);
  EXPECT_EQ(crc32(text + 10, sizeof text - 11, crc32(text, 10)), 0x414FA339u);
}

TEST(Crc32, CombinesPiecesAsTheWholeWouldBe) {
  const char text[] = "The quick brown fox jumps over the lazy dog";
  const size_t n = sizeof text - 1;
  for (size_t cut = 0; cut <= n; ++cut)
    EXPECT_EQ(crc32_combine(crc32(text, cut), crc32(text + cut, n - cut), n - cut), 0x414FA339u) << cut;
  // Long pieces (every bit of a length up to 2^20 used), and three pieces in two steps.
  std::vector<uint8_t> big(1u << 20);
  uint64_t x = 88172645463325252ull;
  for (uint8_t& b : big) b = uint8_t((x ^= x << 13, x ^= x >> 7, x ^= x << 17));
  const uint32_t whole = crc32(big.data(), big.size());
  for (size_t cut : {size_t(1), size_t(4095), size_t(65536), size_t(700001), big.size() - 1}) {
    EXPECT_EQ(crc32_combine(crc32(big.data(), cut), crc32(big.data() + cut, big.size() - cut), big.size() - cut), whole);
    const size_t mid = cut / 2;
    const uint32_t left = crc32_combine(crc32(big.data(), mid), crc32(big.data() + mid, cut - mid), cut - mid);
    EXPECT_EQ(crc32_combine(left, crc32(big.data() + cut, big.size() - cut), big.size() - cut), whole);
  }
  EXPECT_EQ(crc32_combine(0x12345678u, crc32("", 0), 0), 0x12345678u);
}

TEST(Reader, AcceptsWhatTheWriterWrites) {
  for (auto mode : {compiler::Mode::Paper, compiler::Mode::Float}) EXPECT_EQ(load_error(fandisk(mode)), "");
}

// `qbvh16 validate` on the same damage: not valid, with a reason.
void expect_validator_rejects(const std::vector<uint8_t>& b, const std::string& what) {
  const FileBuffer copy = FileBuffer::copy(b.data(), b.size());
  const validate::Report r = validate::validate_bytes(copy.data(), copy.size(), "damaged.qbvh16");
  EXPECT_FALSE(r.valid()) << what;
  EXPECT_FALSE(r.failures.empty()) << what << ": no reason given";
}

TEST(Reader, RejectsEveryTruncation) {
  const std::vector<uint8_t>& full = fandisk(compiler::Mode::Paper);
  std::vector<uint64_t> cuts = {0, 1, 7, 8, sizeof(FileHeader) - 1, sizeof(FileHeader), full.size() - 1};
  const FileHeader h = header_of(full);
  for (uint32_t i = 0; i < h.section_count; ++i) {
    const auto e = read_at<SectionEntry>(full, sizeof(FileHeader) + i * sizeof(SectionEntry));
    for (uint64_t c : {e.offset - 1, e.offset, e.offset + 1, e.offset + e.size - 1, e.offset + e.size})
      if (c < full.size()) cuts.push_back(c);
  }
  for (uint64_t c = 0; c < full.size(); c += full.size() / 97) cuts.push_back(c);
  for (uint64_t c : cuts) {
    const std::vector<uint8_t> cut(full.begin(), full.begin() + c);
    EXPECT_NE(load_error(cut), "") << "truncated to " << c << " bytes";
    expect_validator_rejects(cut, "truncated to " + std::to_string(c) + " bytes");
  }
}

TEST(Reader, RejectsEverySingleBitFlipInHeaderAndTable) {
  const std::vector<uint8_t>& full = fandisk(compiler::Mode::Paper);
  const uint64_t end = sizeof(FileHeader) + header_of(full).section_count * sizeof(SectionEntry);
  for (uint64_t byte = 0; byte < end; ++byte)
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> b = full;
      b[byte] ^= uint8_t(1u << bit);
      ASSERT_NE(load_error(b), "") << "bit " << bit << " of byte " << byte;
      expect_validator_rejects(b, "bit " + std::to_string(bit) + " of byte " + std::to_string(byte));
    }
}

TEST(Reader, NamesTheProblem) {
  std::vector<uint8_t> b = fandisk(compiler::Mode::Paper);
  b[0] = 'X';
  EXPECT_NE(load_error(b).find("damaged.qbvh16: not a qbvh16 file"), std::string::npos);

  b = fandisk(compiler::Mode::Paper);
  FileHeader h = header_of(b);
  h.version_major = 2;
  write_at(b, 0, h);
  refresh_checksums(b);
  EXPECT_NE(load_error(b).find("version 2." + std::to_string(h.version_minor) + " is not supported"), std::string::npos)
      << load_error(b);

  b = fandisk(compiler::Mode::Paper);
  const SectionEntry quads = section_entry(b, SectionType::QuadsQ16);
  b[quads.offset + 5] ^= 0x10;
  EXPECT_NE(load_error(b).find("QuadsQ16) checksum mismatch"), std::string::npos) << load_error(b);
  EXPECT_EQ(load_error(b, CheckOptions{false}), "") << "structure is intact; only the checksum differs";
}

TEST(Reader, VersionPolicy) {
  // A newer minor version of the same major is read.
  std::vector<uint8_t> b = fandisk(compiler::Mode::Paper);
  FileHeader h = header_of(b);
  h.version_minor = 7;
  write_at(b, 0, h);
  refresh_checksums(b);
  EXPECT_EQ(load_error(b), "");
  // Unknown required features are refused, unknown optional ones ignored.
  for (uint32_t bit : {1u << 6, 1u << 20}) {  // 1 << 6: the first required bit no version defines
    b = fandisk(compiler::Mode::Paper);
    h = header_of(b);
    h.feature_flags |= bit;
    write_at(b, 0, h);
    refresh_checksums(b);
    if (bit & kRequiredFeatureMask)
      EXPECT_NE(load_error(b).find("unknown required features"), std::string::npos);
    else
      EXPECT_EQ(load_error(b), "");
  }
  // Unknown sections: skipped when optional, refused when required.
  const std::vector<uint8_t> optional = with_extra_section(fandisk(compiler::Mode::Paper), 900, 0, "future data");
  EXPECT_EQ(load_error(optional), "");
  const std::vector<uint8_t> required =
      with_extra_section(fandisk(compiler::Mode::Paper), 900, kSectionRequired, "future data");
  EXPECT_NE(load_error(required).find("unknown section type 900 is marked required"), std::string::npos);
  // A known section twice, or one of the other mode, is refused.
  const SectionEntry leafs = section_entry(fandisk(compiler::Mode::Float), SectionType::LeafPrimitiveBegin);
  const std::string payload(reinterpret_cast<const char*>(fandisk(compiler::Mode::Float).data() + leafs.offset), leafs.size);
  EXPECT_NE(load_error(with_extra_section(fandisk(compiler::Mode::Float), uint32_t(SectionType::LeafPrimitiveBegin),
                                          kSectionRequired, payload)).find("appears twice"),
            std::string::npos);
  EXPECT_NE(load_error(with_extra_section(fandisk(compiler::Mode::Float), uint32_t(SectionType::QuadsQ16),
                                          kSectionRequired, "x")).find("has no place in a float file"),
            std::string::npos);
}

TEST(Reader, RejectsCountsAndOffsetsPastTheEnd) {
  const std::vector<uint8_t>& full = fandisk(compiler::Mode::Paper);
  auto patched = [&](auto patch) {
    std::vector<uint8_t> b = full;
    patch(b);
    if (header_of(b).section_count == header_of(full).section_count) refresh_checksums(b);
    expect_validator_rejects(b, "a count or offset past the end");
    return load_error(b);
  };
  EXPECT_NE(patched([](std::vector<uint8_t>& b) {
              FileHeader h = header_of(b);
              h.primitive_count = 0xFFFFFFFFFull;
              write_at(b, 0, h);
            }), "");
  EXPECT_NE(patched([](std::vector<uint8_t>& b) {
              FileHeader h = header_of(b);
              h.section_count = 0x40000000u;
              write_at(b, 0, h);
            }).find("runs past the end"), std::string::npos);
  EXPECT_NE(patched([](std::vector<uint8_t>& b) {
              auto e = read_at<SectionEntry>(b, sizeof(FileHeader));
              e.offset = 0xFFFFFFFFFFFFFFC0ull;
              write_at(b, sizeof(FileHeader), e);
            }).find("runs past the end"), std::string::npos);
  EXPECT_NE(patched([](std::vector<uint8_t>& b) {
              auto e = read_at<SectionEntry>(b, sizeof(FileHeader));
              e.size = 0xFFFFFFFFFFFFFFFFull;
              write_at(b, sizeof(FileHeader), e);
            }).find("runs past the end"), std::string::npos);
}

TEST(Reader, RejectsCyclesSharedChildrenAndBadIndices) {
  const std::vector<uint8_t>& full = fandisk(compiler::Mode::Paper);
  const uint64_t pairs = section_entry(full, SectionType::NodePairsQ16).offset;
  const uint64_t info0 = pairs + offsetof(NodePairQ16, info);
  auto with_info = [&](uint64_t where, NodeInfo value) {
    std::vector<uint8_t> b = full;
    write_at(b, where, value);
    refresh_checksums(b);
    expect_validator_rejects(b, "node info " + std::to_string(value) + " at " + std::to_string(where));
    return load_error(b);
  };
  const NodeInfo child = read_at<NodeInfo>(full, info0);
  ASSERT_EQ(child & kLeafBit, 0u) << "fandisk's root has inner children";
  // Pair 1 pointing back at pair 1 (a cycle), pair 0 pointing twice at one pair (sharing).
  EXPECT_NE(with_info(pairs + sizeof(NodePairQ16) + offsetof(NodePairQ16, info), 1).find("must be after pair 1"),
            std::string::npos);
  EXPECT_NE(with_info(info0 + 4, child).find("a second time"), std::string::npos);
  EXPECT_NE(with_info(info0, kLeafBit | 0x7FFFFFF0u).find("references leaf"), std::string::npos);
  EXPECT_NE(with_info(info0, 0x7FFFFFF0u).find("references pair"), std::string::npos);
  EXPECT_NE(with_info(info0, kEmptyNode).find("is empty"), std::string::npos);
}

// Wide nodes (format 1.3): the tree's structure is checked as a pair tree's is, node by node.
TEST(Reader, RejectsDamagedWideNodes) {
  static const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  compiler::CompileOptions o;
  o.mode = compiler::Mode::Watertight;
  o.nodes = compiler::NodeLayout::Wide;
  const std::vector<uint8_t> full = compiler::compile_mesh(mesh, o, nullptr);
  ASSERT_EQ(load_error(full), "");
  const FileHeader h = header_of(full);
  EXPECT_EQ(h.version_minor, 3);
  EXPECT_TRUE(h.feature_flags & kFeatureWideNodes);
  const uint64_t nodes = section_entry(full, SectionType::WideNodesQ8).offset;
  const WideNodeQ8 root = read_at<WideNodeQ8>(full, nodes);
  ASSERT_NE(root.inner_mask, 0) << "fandisk's root has inner children";
  auto with_node = [&](uint32_t index, const std::function<void(WideNodeQ8&)>& change) {
    std::vector<uint8_t> b = full;
    WideNodeQ8 n = read_at<WideNodeQ8>(b, nodes + uint64_t(index) * sizeof(WideNodeQ8));
    change(n);
    write_at(b, nodes + uint64_t(index) * sizeof(WideNodeQ8), n);
    refresh_checksums(b);
    return load_error(b);
  };
  // The first node with a leaf child, and that slot.
  uint32_t with_leaf = 0, leaf_slot = 0;
  for (;; ++with_leaf) {
    const WideNodeQ8 n = read_at<WideNodeQ8>(full, nodes + uint64_t(with_leaf) * sizeof(WideNodeQ8));
    if (n.group == kInvalidId) continue;
    while (n.leaf_meta[leaf_slot] == 0) ++leaf_slot;
    break;
  }
  EXPECT_NE(with_node(0, [](WideNodeQ8& n) { n.child_base = 0; }).find("must be after 0"), std::string::npos);
  EXPECT_NE(with_node(0, [&](WideNodeQ8& n) { n.child_base = h.node_pair_count; }).find("references node"),
            std::string::npos);
  EXPECT_NE(with_node(0, [](WideNodeQ8& n) { n.exponent[1] = -127; }).find("exponent below -126"), std::string::npos);
  EXPECT_NE(with_node(0, [](WideNodeQ8& n) { n.origin[2] = NAN; }).find("non-finite origin"), std::string::npos);
  // A leaf child holding more quads than its group has, or fewer (a quad unreached), or more
  // than a slot may.
  EXPECT_NE(with_node(with_leaf, [&](WideNodeQ8& n) { ++n.leaf_meta[leaf_slot]; }).find("quads, leaf"),
            std::string::npos);
  EXPECT_NE(with_node(with_leaf, [&](WideNodeQ8& n) { n.leaf_meta[leaf_slot] = 0; }).find("quads, leaf"),
            std::string::npos);
  EXPECT_NE(with_node(with_leaf, [&](WideNodeQ8& n) { n.leaf_meta[leaf_slot] = uint8_t(kMaxWideLeafPrimitives + 1); })
                .find("more than 16"),
            std::string::npos);
  EXPECT_NE(with_node(with_leaf, [&](WideNodeQ8& n) { n.lo[0][leaf_slot] = uint8_t(n.hi[0][leaf_slot] + 1); })
                .find("inverted box"),
            std::string::npos);
  EXPECT_NE(with_node(with_leaf, [&](WideNodeQ8& n) { n.group = kInvalidId; }).find("is not a leaf of the file"),
            std::string::npos);
  // The feature without watertight mode, and pairs in a wide file's place.
  std::vector<uint8_t> b = full;
  FileHeader flags = header_of(b);
  flags.feature_flags &= ~uint32_t(kFeatureWatertight);
  write_at(b, 0, flags);
  refresh_checksums(b);
  EXPECT_NE(load_error(b).find("needs the watertight one"), std::string::npos) << load_error(b);
  b = fandisk(compiler::Mode::Paper);
  flags = header_of(b);
  flags.feature_flags |= kFeatureWideNodes | kFeatureWatertight;
  write_at(b, 0, flags);
  refresh_checksums(b);
  EXPECT_NE(load_error(b), "");
}

TEST(Writer, LimitsAreHardErrors) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  EXPECT_THROW(compile_bytes(mesh, compiler::Mode::Paper, 33), compiler::WriteError);
  EXPECT_THROW(compile_bytes(compiler::SourceMesh{}, compiler::Mode::Paper), compiler::WriteError);
  compiler::CompileOptions o;
  const std::vector<uint8_t> ok = compiler::compile_mesh(mesh, o, nullptr);
  // Encoded scenes that break a limit are refused by the serializer itself.
  compiler::EncodedScene s;
  s.mode = compiler::Mode::Float;
  s.triangles.resize(1);
  s.leaf_begin = {0, 1};
  s.pairs_f32.resize(1);
  s.tree_depth = 1;
  s.max_leaf_primitives = 33;
  EXPECT_THROW(compiler::serialize(s), compiler::WriteError);
  s.max_leaf_primitives = 1;
  s.tree_depth = kMaxTreeDepth + 1;
  EXPECT_THROW(compiler::serialize(s), compiler::WriteError);
  s.tree_depth = 1;
  s.material_ids = {1, 2};
  EXPECT_THROW(compiler::serialize(s), compiler::WriteError);
  s.material_ids.clear();
  EXPECT_NO_THROW(compiler::serialize(s));
  EXPECT_FALSE(ok.empty());
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

// In a file with some precise leaves, a 16-bit leaf's quads must still stay in [-32767, 32767];
// only the precise leaves' low halves may use -32768.
TEST(Reader, RejectsMinus32768InANarrowLeafOfAFileWithPreciseLeaves) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("armadillo.off"));
  compiler::CompileOptions o;
  o.mode = compiler::Mode::Watertight;
  o.max_error_relative = 5e-7;
  compiler::CompileStats stats;
  std::vector<uint8_t> b = compiler::compile_mesh(mesh, o, &stats);
  ASSERT_GT(stats.precise_leaves, 0u);
  ASSERT_LT(stats.precise_leaves, stats.leaves);
  EXPECT_EQ(load_error(b), "");
  const SectionEntry high_begin = section_entry(b, SectionType::LeafWideBegin);
  const SectionEntry begin = section_entry(b, SectionType::LeafPrimitiveBegin);
  const SectionEntry quads = section_entry(b, SectionType::QuadsQ16);
  for (uint32_t l = 0; l < header_of(b).leaf_count; ++l) {
    if (read_at<uint32_t>(b, high_begin.offset + 4ull * l) != kInvalidId) continue;
    const uint32_t first = read_at<uint32_t>(b, begin.offset + 4ull * l);
    write_at<int16_t>(b, quads.offset + uint64_t(first) * sizeof(QuadQ16), int16_t(-32768));
    refresh_checksums(b);
    EXPECT_NE(load_error(b).find("-32768"), std::string::npos) << load_error(b);
    return;
  }
  FAIL() << "no 16-bit leaf found";
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

// R33d: the scene frame's section and feature bit go together, and its values are bounded.
TEST(Reader, RejectsADamagedSceneFrame) {
  static const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  compiler::CompileOptions o;
  o.mode = compiler::Mode::Watertight;
  o.frame = compiler::FramePolicy::Always;
  const std::vector<uint8_t> framed = compiler::compile_mesh(mesh, o, nullptr);
  ASSERT_EQ(load_error(framed), "");
  const SectionEntry e = section_entry(framed, SectionType::SceneFrame);
  ASSERT_EQ(e.size, sizeof(SceneFrame));
  const SceneFrame good = read_at<SceneFrame>(framed, e.offset);
  auto with_frame = [&](const SceneFrame& f) {
    std::vector<uint8_t> b = framed;
    write_at(b, e.offset, f);
    refresh_checksums(b);
    return b;
  };
  SceneFrame f = good;
  f.exponent = kMaxFrameExponent + 1;
  EXPECT_NE(load_error(with_frame(f)).find("scene frame"), std::string::npos);
  f = good;
  f.origin[1] = std::numeric_limits<double>::infinity();
  EXPECT_NE(load_error(with_frame(f)).find("scene frame"), std::string::npos);
  f = good;
  f.reserved = 7;
  EXPECT_NE(load_error(with_frame(f)).find("scene frame"), std::string::npos);
  // The feature bit without the section, and the section without the bit.
  std::vector<uint8_t> b = framed;
  FileHeader h = header_of(b);
  h.feature_flags &= ~uint32_t(kFeatureFrame);
  write_at(b, 0, h);
  refresh_checksums(b);
  EXPECT_NE(load_error(b).find("SceneFrame"), std::string::npos);
  o.frame = compiler::FramePolicy::Never;
  b = compiler::compile_mesh(mesh, o, nullptr);
  h = header_of(b);
  h.feature_flags |= kFeatureFrame;
  write_at(b, 0, h);
  refresh_checksums(b);
  EXPECT_NE(load_error(b).find("missing required section SceneFrame"), std::string::npos);
}

}  // namespace
}  // namespace qbvh16::test
