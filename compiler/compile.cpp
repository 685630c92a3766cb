// compile.cpp - runs the stages in order, timing each and collecting the statistics.
#include "compile.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "clusters.h"
#include "import/import.h"
#include "lattice.h"
#include "link.h"
#include "memory_plan.h"
#include "progress.h"
#include "qbvh16/detail/file_check.h"
#include "quads.h"
#include "quantize.h"
#include "sah_builder.h"
#include "side_by_side.h"
#include "subdivide.h"
#include "writer.h"

namespace qbvh16::compiler {
namespace {

class StageTimer {
 public:
  StageTimer(CompileStats* stats, bool progress) : stats_(stats), progress_(progress) {}
  void begin(const char* stage) {
    stage_ = stage;
    start_ = std::chrono::steady_clock::now();
  }
  void end() {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    if (stats_) stats_->seconds.emplace_back(stage_, s);
    if (progress_) std::fprintf(stderr, "qbvh16: %-9s %.3f s\n", stage_, s);
  }

 private:
  CompileStats* stats_;
  bool progress_;
  const char* stage_ = "";
  std::chrono::steady_clock::time_point start_;
};

std::vector<Aabb> primitive_boxes(const SourceMesh& mesh, const QuadPairing& pairing) {
  std::vector<Aabb> boxes(pairing.primitives.size());
  for (size_t i = 0; i < boxes.size(); ++i)
    for (uint32_t v : pairing.primitives[i].vertex) {
      const float p[3] = {float(mesh.positions[v][0]), float(mesh.positions[v][1]), float(mesh.positions[v][2])};
      boxes[i].grow(p);
    }
  return boxes;
}

}  // namespace

const char* mode_name(Mode mode) {
  switch (mode) {
    case Mode::Paper: return "paper";
    case Mode::Float: return "float";
    case Mode::Watertight: return "watertight";
  }
  return "unknown";
}

nlohmann::json CompileStats::to_json() const {
  nlohmann::json j;
  j["triangles"] = triangles;
  j["stored_triangles"] = stored_triangles;
  j["quads"] = quads;
  j["lone_triangles"] = lone_triangles;
  j["unpairable_triangles"] = unpairable_triangles;
  j["quad_share"] = quad_share();
  j["primitives"] = primitives;
  j["nodes"] = nodes;
  j["leaves"] = leaves;
  j["depth"] = depth;
  j["sah_cost"] = sah_cost;
  j["bytes_total"] = bytes_total;
  j["bytes_per_triangle"] = bytes_per_triangle();
  j["bytes_by_section"] = bytes_by_section;
  j["max_vertex_error"] = max_vertex_error;
  j["max_vertex_error_relative"] = max_vertex_error_relative;
  j["scene_diagonal"] = scene_diagonal;
  j["precise_leaves"] = precise_leaves;
  j["precise_bytes"] = precise_bytes;
  // The keys before precise leaves had their name, kept for the scripts that read them.
  j["wide_leaves"] = precise_leaves;
  j["wide_bytes"] = precise_bytes;
  if (clustered) {
    j["clusters"] = {{"vertices", cluster_vertices},
                     {"vertices_per_triangle", stored_triangles ? double(cluster_vertices) / double(stored_triangles) : 0.0},
                     {"vertex_bytes", cluster_vertex_bits / 8},
                     {"index_bytes", cluster_index_bits / 8},
                     {"palettes", cluster_palettes}};
  }
  if (instances) {
    j["objects"] = objects;
    j["instances"] = instances;
    j["instanced_triangles"] = instanced_triangles;
  }
  j["build_chunks"] = build_chunks;
  if (estimated_peak_bytes) j["estimated_peak_bytes"] = estimated_peak_bytes;
  j["framed"] = framed;
  if (framed) j["frame_exponent"] = frame_exponent;
  nlohmann::json s = nlohmann::json::object();
  double total = 0;
  for (const auto& [stage, t] : seconds) {
    s[stage] = t;
    total += t;
  }
  s["total"] = total;
  j["seconds"] = s;
  return j;
}

namespace {

// The pipeline. `owned`, when given, is world_mesh itself, which the compile may consume: its
// triangles are freed once paired (the primitives hold what the later stages need), and a
// framed scene's world copy once moved into the frame.
std::vector<uint8_t> compile(const SourceMesh& world_mesh, SourceMesh* owned, const CompileOptions& options,
                             CompileStats* stats) {
  const uint32_t leaf_size = options.effective_leaf_size();
  if (leaf_size < 1 || leaf_size > kMaxLeafPrimitives)
    throw WriteError("leaf size " + std::to_string(leaf_size) + " is outside the format's 1.." +
                     std::to_string(kMaxLeafPrimitives));
  if (world_mesh.triangles.empty()) throw WriteError("the scene has no triangles");
  if (options.wide_nodes()) {
    if (options.mode != Mode::Watertight) throw WriteError("wide nodes (--nodes wide) need --mode watertight");
    if (options.node_width < 2 || options.node_width > kWideNodeWidth)
      throw WriteError("node width " + std::to_string(options.node_width) + " is outside 2.." +
                       std::to_string(kWideNodeWidth));
    if (leaf_size > kMaxWideLeafPrimitives)
      throw WriteError("with wide nodes a leaf holds 1.." + std::to_string(kMaxWideLeafPrimitives) +
                       " quads (leaf size " + std::to_string(leaf_size) +
                       "); larger leaves need node pairs (--nodes pairs)");
  }
  StageTimer timer(stats, options.progress);

  // Every stage below works in the frame's local space when the scene has one.
  const SceneBox box = bounds_of(world_mesh);
  FrameChoice frame;
  try {
    frame = choose_frame(world_mesh, box, options.frame);
  } catch (const std::invalid_argument& e) {
    throw WriteError(e.what());
  }
  const uint64_t triangle_count = world_mesh.triangles.size();
  SourceMesh local_mesh;
  if (frame.framed) {
    local_mesh = to_local(world_mesh, frame.frame);
    if (owned) *owned = SourceMesh{};
  }
  const SourceMesh& mesh = frame.framed ? local_mesh : world_mesh;
  SourceMesh* consumable = frame.framed ? &local_mesh : owned;
  const double to_world = frame.framed ? std::ldexp(1.0, frame.frame.exponent) : 1.0;

  const MeshHolding holding{frame.framed, owned != nullptr};
  if (options.memory_limit) check_pairing_memory(mesh, holding, options);
  timer.begin("quads");
  QuadPairing pairing;
  {
    Progress bar("quads", mesh.triangles.size(), options.progress && is_quantized(options.mode), "tri");
    // Clustered leaves keep a material for each triangle (ClusterMaterials), so their quads
    // may join two materials, and a border between materials leaves no triangle lone.
    const bool across_materials = options.leaves == LeafLayout::Clusters;
    pairing = is_quantized(options.mode) ? pair_triangles(mesh, options.threads, &bar, across_materials)
                                         : lone_triangles(mesh);
  }
  timer.end();

  return_freed_memory();
  MemoryPlan memory;
  if (options.memory_limit)
    memory = plan_memory(mesh, holding, pairing.primitives.size(), options);
  if (consumable) {  // paired: only the positions are read from here on (and, for clusters of
                     // several materials, the materials of the quads' second triangles)
    std::vector<std::array<uint32_t, 3>>().swap(consumable->triangles);
    if (!keeps_triangle_materials(mesh, options)) std::vector<uint32_t>().swap(consumable->triangle_material);
  }
  if (options.build_chunk && options.wide_nodes()) memory.chunk_primitives = options.build_chunk;

  timer.begin("build");
  BuildOptions build;
  // Wide nodes: a binary tree down to single primitives, which the collapse regroups.
  build.max_leaf = options.wide_nodes() ? 1 : leaf_size;
  build.threads = options.threads;
  build.bins = options.sah_bins;
  CollapseOptions collapse;
  collapse.width = options.node_width;
  collapse.max_leaf = leaf_size;
  collapse.threads = options.threads;
  Bvh bvh;
  WideTree wide;  // a chunked build is collapsed in the build stage, chunk by chunk
  uint32_t build_chunks = 1;
  {
    // In chunks each but the first is built twice (collapse_wide_chunked); the bar counts both.
    Progress bar("build", (memory.chunk_primitives ? 2 : 1) * pairing.primitives.size(), options.progress, "prim");
    build.progress = &bar;
    if (memory.chunk_primitives) {
      const ChunkedBuild chunked(primitive_boxes(mesh, pairing), build, memory.chunk_primitives);
      build_chunks = chunked.chunk_count();
      bar.set_total(2 * pairing.primitives.size() - chunked.chunk_size(0));
      wide = collapse_wide_chunked(chunked, collapse);
    } else {
      bvh = build_sah(primitive_boxes(mesh, pairing), build);
    }
  }
  timer.end();
  return_freed_memory();

  timer.begin("quantize");
  QuantizeReport report;
  QuantizeOptions quantize_options;
  quantize_options.mode = options.mode;
  quantize_options.threads = options.threads;
  quantize_options.keep_ids = options.keep_ids;
  quantize_options.triangle_materials = options.leaves == LeafLayout::Clusters;
  double budget = options.max_error;
  if (options.max_error_relative > 0) {
    const double relative = options.max_error_relative * box.diagonal();
    budget = budget > 0 ? std::min(budget, relative) : relative;
  }
  if (budget > 0) {
    if (options.mode != Mode::Watertight)
      throw WriteError("an error budget (--max-error) needs --mode watertight");
    try {
      quantize_options.max_lattice_shift = shift_for_error(mesh, budget / to_world, to_world);
      if (options.leaves == LeafLayout::Clusters) quantize_options.min_lattice_shift = quantize_options.max_lattice_shift;
    } catch (const std::invalid_argument& e) {
      throw WriteError(e.what());
    }
  }
  EncodedScene scene;
  ClusterReport cluster_report;
  if (options.leaves == LeafLayout::Clusters && options.mode != Mode::Watertight)
    throw WriteError("clustered leaves need --mode watertight");
  if (options.leaves == LeafLayout::Clusters && !options.wide_nodes())
    throw WriteError("clustered leaves need wide nodes (--nodes wide, the default in watertight mode)");
  auto quantize_bar = std::make_unique<Progress>("quantize", pairing.primitives.size(), options.progress, "prim");
  quantize_options.progress = quantize_bar.get();
  if (options.wide_nodes()) {
    if (!memory.chunk_primitives) wide = collapse_wide(std::move(bvh), collapse);  // frees the binary tree
    scene = quantize_wide(mesh, pairing, wide, quantize_options, &report);
    wide = WideTree{};
    if (options.leaves == LeafLayout::Clusters) encode_clusters(scene, options.threads, &cluster_report);
  } else {
    scene = quantize(mesh, pairing, bvh, quantize_options, &report);
  }
  quantize_bar.reset();  // its line cleared before the stage's time is printed
  report.max_vertex_error *= to_world;
  scene.framed = frame.framed;
  scene.frame = frame.frame;
  for (int a = 0; a < 3; ++a) {  // the header's bounds are the source's, in world space
    scene.scene_min[a] = box.lo[a];
    scene.scene_max[a] = box.hi[a];
  }
  nlohmann::json meta;
  meta["generator"] = std::string("qbvh16 ") + QBVH16_VERSION;
  meta["mode"] = mode_name(options.mode);
  meta["leaf_size"] = leaf_size;
  if (options.wide_nodes()) meta["node_width"] = options.node_width;
  if (scene.clustered()) meta["leaves"] = "clusters";
  if (!options.source_name.empty()) meta["source"] = options.source_name;
  scene.metadata = meta.dump();
  timer.end();

  return_freed_memory();
  timer.begin("serialize");
  std::vector<uint8_t> bytes = serialize(scene);
  timer.end();

  if (stats) {
    stats->triangles = triangle_count;
    stats->build_chunks = build_chunks;
    stats->estimated_peak_bytes = memory.peak;
    stats->framed = frame.framed;
    stats->frame_exponent = frame.frame.exponent;
    stats->stored_triangles = scene.triangle_count;
    stats->quads = pairing.quads;
    stats->lone_triangles = pairing.lone_triangles;
    stats->unpairable_triangles = pairing.unpairable_triangles;
    stats->primitives = scene.primitive_count();
    stats->nodes = scene.wide() ? scene.node_pair_count() : 2 * scene.node_pair_count();
    stats->leaves = scene.leaf_count();
    stats->depth = scene.tree_depth;
    stats->sah_cost = report.sah_cost;
    stats->bytes_total = bytes.size();
    const FileCheck check = check_file(bytes.data(), bytes.size());
    // The reader's checks on what was just written (they run here for the statistics anyway):
    // a file that fails them is a bug of the writer, and is never handed on.
    if (!check.ok()) throw WriteError("internal error: the file written fails the reader's checks: " + check.problems.front());
    uint64_t counted = 0;
    for (const SectionInfo& s : check.sections) {
      stats->bytes_by_section[section_type_name(s.entry.type)] = s.entry.size;
      counted += s.entry.size;
    }
    stats->bytes_by_section["header_table_padding"] = bytes.size() - counted;
    stats->scene_diagonal = box.diagonal();
    stats->max_vertex_error = report.max_vertex_error;
    // Clusters hold any offset in wider fields: no leaf of theirs is "precise".
    stats->precise_leaves = scene.clustered() ? 0 : report.precise_leaves;
    stats->precise_bytes = uint64_t(scene.quads_high.size()) * sizeof(QuadQ16) + scene.leaf_high_begin.size() * 4;
    stats->clustered = scene.clustered();
    stats->cluster_vertices = cluster_report.vertices;
    stats->cluster_vertex_bits = cluster_report.vertex_bits;
    stats->cluster_index_bits = cluster_report.index_bits;
    stats->cluster_palettes = cluster_report.palettes;
    stats->max_vertex_error_relative = stats->scene_diagonal > 0 ? report.max_vertex_error / stats->scene_diagonal : 0;
  }
  return bytes;
}

}  // namespace

std::vector<uint8_t> compile_mesh(const SourceMesh& mesh, const CompileOptions& options, CompileStats* stats) {
  return compile(mesh, nullptr, options, stats);
}

std::vector<uint8_t> compile_mesh(SourceMesh&& mesh, const CompileOptions& options, CompileStats* stats) {
  return compile(mesh, &mesh, options, stats);
}

void CompileStats::add_object(const CompileStats& o) {
  triangles += o.triangles;
  stored_triangles += o.stored_triangles;
  quads += o.quads;
  lone_triangles += o.lone_triangles;
  unpairable_triangles += o.unpairable_triangles;
  primitives += o.primitives;
  nodes += o.nodes;
  leaves += o.leaves;
  depth = std::max(depth, o.depth);
  max_vertex_error = std::max(max_vertex_error, o.max_vertex_error);
  max_vertex_error_relative = std::max(max_vertex_error_relative, o.max_vertex_error_relative);
  scene_diagonal = std::max(scene_diagonal, o.scene_diagonal);
  precise_leaves += o.precise_leaves;
  precise_bytes += o.precise_bytes;
  clustered = clustered || o.clustered;
  cluster_vertices += o.cluster_vertices;
  cluster_vertex_bits += o.cluster_vertex_bits;
  cluster_index_bits += o.cluster_index_bits;
  cluster_palettes += o.cluster_palettes;
  framed = framed || o.framed;
  for (const auto& [stage, t] : o.seconds) {
    auto it = std::find_if(seconds.begin(), seconds.end(), [&](const auto& e) { return e.first == stage; });
    if (it == seconds.end())
      seconds.emplace_back(stage, t);
    else
      it->second += t;
  }
}

namespace {

// A glTF that reuses meshes: each mesh subdivided and compiled on its own, then linked with its
// draws as instances (link.h). The objects' compiles use every option of the scene's.
std::vector<uint8_t> compile_instances(SourceScene scene, const std::string& input, const CompileOptions& options,
                                       CompileStats& stats) {
  const std::string file = std::filesystem::path(input).filename().string();
  std::vector<std::vector<uint8_t>> objects;
  for (size_t k = 0; k < scene.meshes.size(); ++k) {
    const std::string name = input + " (" + scene.mesh_names[k] + ")";
    try {
      for (unsigned level = 0; level < options.subdivide; ++level) subdivide(scene.meshes[k], 1, options.threads);
    } catch (const std::invalid_argument& e) {
      throw WriteError(name + ": " + e.what());
    }
    CompileOptions named = options;
    named.source_name = file + " (" + scene.mesh_names[k] + ")";
    CompileStats object;
    try {
      objects.push_back(compile_mesh(std::move(scene.meshes[k]), named, &object));
    } catch (const WriteError& e) {
      throw WriteError(name + ": " + e.what());
    }
    stats.add_object(object);
  }
  std::vector<LinkInstance> instances;
  for (const MeshInstance& m : scene.instances) {
    LinkInstance inst;
    inst.object = m.mesh;
    inst.user_id = uint32_t(instances.size());
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) inst.to_world[r][c] = m.to_world[size_t(4 * r + c)];
    instances.push_back(inst);
  }
  StageTimer timer(&stats, options.progress);
  timer.begin("link");
  LinkOptions link_options;
  link_options.threads = options.threads;
  std::vector<uint8_t> bytes;
  try {
    bytes = link_scene_bytes(objects, instances, link_options);
  } catch (const LinkError& e) {
    throw WriteError(input + ": " + e.what());
  }
  timer.end();
  stats.objects = objects.size();
  stats.instances = instances.size();
  const FileCheck check = check_file(bytes.data(), bytes.size());
  if (!check.ok()) throw WriteError("internal error: the linked file fails the reader's checks: " + check.problems.front());
  stats.instanced_triangles = check.header.triangle_count;
  stats.bytes_total = bytes.size();
  for (const SectionInfo& s : check.sections) stats.bytes_by_section[section_type_name(s.entry.type)] += s.entry.size;
  return bytes;
}

}  // namespace

std::vector<uint8_t> compile_files(const std::vector<std::string>& inputs, const CompileOptions& options,
                                   CompileStats* stats_out) {
  if (inputs.empty()) throw WriteError("no input mesh");
  CompileStats stats;
  StageTimer timer(&stats, options.progress);
  timer.begin("import");
  std::vector<SourceMesh> models;
  ImportOptions import_options;
  import_options.resource_roots = options.resource_roots;
  if (inputs.size() == 1 && !options.flatten) {
    std::optional<SourceScene> scene = import_instances(inputs[0], import_options);
    if (scene) {
      timer.end();
      std::vector<uint8_t> bytes = compile_instances(std::move(*scene), inputs[0], options, stats);
      if (stats_out) *stats_out = std::move(stats);
      return bytes;
    }
  }
  for (const std::string& input : inputs) models.push_back(import_mesh(input, import_options));
  timer.end();
  if (options.subdivide) {
    timer.begin("subdivide");
    {
      uint64_t made = 0;  // the bar counts the triangles each level makes
      for (const SourceMesh& m : models)
        for (unsigned level = 1; level <= options.subdivide; ++level) made += m.triangles.size() << (2 * level);
      Progress bar("subdivide", made, options.progress, "tri");
      for (size_t i = 0; i < models.size(); ++i) {
        try {
          for (unsigned level = 0; level < options.subdivide; ++level) {
            subdivide(models[i], 1, options.threads);
            bar.advance(models[i].triangles.size());
          }
        } catch (const std::invalid_argument& e) {
          throw WriteError(inputs[i] + ": " + e.what());
        }
      }
    }
    timer.end();
  }
  // One name for messages and the metadata: the file, or the files joined by '+'.
  std::string label, names;
  for (const std::string& input : inputs) {
    label += (label.empty() ? "" : "+") + input;
    names += (names.empty() ? "" : "+") + std::filesystem::path(input).filename().string();
  }
  SourceMesh mesh;
  if (models.size() == 1) {
    mesh = std::move(models[0]);
  } else {
    try {
      mesh = side_by_side(models);
    } catch (const std::invalid_argument& e) {
      throw WriteError(label + ": " + e.what());
    }
  }
  models.clear();
  CompileOptions named = options;
  if (named.source_name.empty()) named.source_name = names;
  std::vector<uint8_t> bytes;
  try {
    bytes = compile_mesh(std::move(mesh), named, &stats);
  } catch (const WriteError& e) {
    throw WriteError(label + ": " + e.what());
  }
  if (stats_out) *stats_out = std::move(stats);
  return bytes;
}

}  // namespace qbvh16::compiler
