// cmd_compile.cpp - `qbvh16 compile INPUT -o OUT.qbvh16`.
#include <unistd.h>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>
#include <thread>

#include "commands.h"
#include "compile.h"
#include "option_names.h"
#include "qbvh16/atomic_file.h"

namespace qbvh16::cli {

namespace {

// This process's peak resident set in bytes (Linux: VmHWM), or 0 where unknown. Its own: a
// parent's rusage for it also counts the pages it shared with the parent before exec.
uint64_t peak_resident_bytes() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::strtoull(line.c_str() + 6, nullptr, 10) * 1024;
  return 0;
}

void print_stats(const compiler::CompileStats& s, const std::string& output, compiler::Mode mode) {
  std::printf("%s: %s mode\n", output.c_str(), compiler::mode_name(mode));
  if (s.instances)
    std::printf("  instanced scene  %llu objects drawn %llu times: %llu triangles drawn (--flatten: one mesh)\n",
                (unsigned long long)s.objects, (unsigned long long)s.instances,
                (unsigned long long)s.instanced_triangles);
  std::printf("  triangles        %llu (%.1f%% in %llu quads, %llu lone)\n", (unsigned long long)s.triangles,
              100.0 * s.quad_share(), (unsigned long long)s.quads, (unsigned long long)s.lone_triangles);
  std::printf("  nodes / leaves   %llu / %llu, depth %u, SAH cost %.2f\n", (unsigned long long)s.nodes,
              (unsigned long long)s.leaves, s.depth, s.sah_cost);
  std::printf("  size             %llu bytes, %.2f bytes/triangle\n", (unsigned long long)s.bytes_total,
              s.bytes_per_triangle());
  for (const auto& [name, bytes] : s.bytes_by_section)
    std::printf("    %-20s %12llu  %6.2f B/tri\n", name.c_str(), (unsigned long long)bytes,
                s.triangles ? double(bytes) / double(s.triangles) : 0.0);
  std::printf("  max vertex error %.3g (%.3g of the scene diagonal)\n", s.max_vertex_error,
              s.max_vertex_error_relative);
  if (s.framed) std::printf("  scene frame      local space at 2^%d world units\n", s.frame_exponent);
  if (s.estimated_peak_bytes)
    std::printf("  memory           estimated peak %.2f GiB, SAH build in %u chunk%s\n",
                double(s.estimated_peak_bytes) / double(1u << 30), s.build_chunks, s.build_chunks == 1 ? "" : "s");
  if (s.precise_leaves)
    std::printf("  error budget     %llu leaves keep 32-bit offsets, %llu bytes (%.2f B/tri)\n",
                (unsigned long long)s.precise_leaves, (unsigned long long)s.precise_bytes,
                s.triangles ? double(s.precise_bytes) / double(s.triangles) : 0.0);
  std::printf("  seconds         ");
  for (const auto& [stage, t] : s.seconds) std::printf(" %s %.3f", stage.c_str(), t);
  std::printf("\n");
}

}  // namespace

Command add_compile(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::vector<std::string> inputs;
    std::string output, mode = "watertight", frame = "auto", nodes = "auto", leaves = "quads";
    uint32_t node_width = 8;
    uint32_t leaf_size = 0;
    unsigned threads = 0;
    uint32_t sah_bins = 32;
    unsigned subdivide = 0;
    bool keep_ids = false;
    double max_error = 0, max_error_relative = 0;
    bool json = false;
    std::vector<std::string> resource_roots;
    std::string memory_limit;
    uint32_t build_chunk = 0;
    bool flatten = false;
  };
  auto args = std::make_shared<Args>();
  app.add_option("input", args->inputs,
                 "Mesh file: .obj .ply .off .stl .gltf .glb .drc; several: placed side by side along x in one scene")
      ->required();
  app.add_option("-o,--output", args->output, "Output .qbvh16 file (- for stdout)")->required();
  app.add_option("--mode", args->mode,
                 "watertight (the default: 16-bit offsets on one global lattice, shared vertices decode "
                 "identically), paper (16-bit per-leaf cubes, as in the paper; cracks can open between leaves) "
                 "or float (uncompressed)")
      ->check(CLI::IsMember({"paper", "watertight", "float"}));
  app.add_option("--nodes", args->nodes,
                 "auto (the default: wide in watertight mode, pairs in the others), wide (format 1.3, watertight "
                 "mode: nodes of up to 8 children with 8-bit boxes in each node's frame, small leaves) or pairs "
                 "(format 1.2: binary nodes, sibling boxes 16-bit on one global grid, leaves of up to 32 quads)")
      ->check(CLI::IsMember({"auto", "pairs", "wide"}));
  app.add_option("--leaves", args->leaves,
                 "With wide nodes: quads (the default: four 16-bit offsets a quad, format 1.3) or clusters (format "
                 "1.4: each leaf's distinct vertices stored once at the fewest bits, quads as small indices; the "
                 "same vertices and hits, fewer bytes)")
      ->check(CLI::IsMember({"quads", "clusters"}));
  app.add_option("--node-width", args->node_width, "With --nodes wide: children per node, 2..8 (default 8)")
      ->check(CLI::Range(2, 8));
  app.add_option("--leaf-size,--leaf-quads", args->leaf_size,
                 "Primitives per leaf, 1..32: quads on node pairs (default 16), quads per leaf child on wide "
                 "nodes (1..16, default 6), triangles in float mode (default 4)")
      ->check(CLI::Range(1, 32));
  app.add_option("--threads", args->threads,
                 "Worker threads (default: all cores); the output is the same for any count");
  app.add_option("--sah-bins", args->sah_bins, "SAH bins per axis (default 32); 0 sweeps every object split exactly")
      ->check(CLI::Range(0, 4096));
  app.add_option("--subdivide", args->subdivide,
                 "Generate a larger scene: split every triangle into 4 at its edge midpoints, this many times")
      ->check(CLI::Range(0, 10));
  app.add_option("--max-error", args->max_error,
                 "Watertight mode: largest decode error allowed, in world units; leaves that cannot meet it with "
                 "16-bit offsets keep 32-bit ones")
      ->check(CLI::PositiveNumber);
  app.add_option("--max-error-relative", args->max_error_relative,
                 "The same budget as a fraction of the scene diagonal (with --max-error too: the smaller)")
      ->check(CLI::PositiveNumber);
  app.add_option(
         "--frame", args->frame,
         "Store the scene in a local frame (format 1.2): auto (the default: where world-space float would lose "
         "precision or range: an extent outside 2^-16..2^16 or a centre over 256 extents away), always, or never")
      ->check(CLI::IsMember({"auto", "always", "never"}));
  app.add_flag("--keep-ids", args->keep_ids,
               "Store which source triangle each hit id came from (4 bytes per triangle; section SourceTriangleIds)");
  app.add_option("--resource-root", args->resource_roots,
                 "A folder (besides the asset's own) from which the asset may read the files it names (glTF "
                 "buffers); may be given several times. Never '/'")
      ->type_name("DIR");
  app.add_option("--memory-limit", args->memory_limit,
                 "Most memory the compile may hold, in bytes or with a suffix K, M, G or T (powers of 1024), e.g. "
                 "12G. A scene whose SAH build would not fit is built in chunks, more slowly, to the same file; below "
                 "what the scene needs at least, the compile stops and says how much")
      ->type_name("SIZE");
  app.add_option("--build-chunk", args->build_chunk,
                 "With wide nodes: build the SAH tree in chunks of at most this many primitives, whatever "
                 "--memory-limit says (for measurements)")
      ->group("");
  app.add_flag("--flatten", args->flatten,
               "A glTF that draws a mesh more than once: flatten every draw into one mesh (as before format 1.5) "
               "instead of an instanced scene (each mesh compiled once, its draws instances)");
  app.add_flag("--json", args->json, "Print the statistics as one JSON object on stdout");
  return [args, &global] {
    const bool to_stdout = args->output == "-";
    if (to_stdout && args->json) throw std::runtime_error("--json and -o - would both write to stdout; choose one");
    compiler::CompileOptions o;
    o.mode = compiler::parse_mode(args->mode);
    o.leaf_size = args->leaf_size;
    o.nodes = compiler::parse_node_layout(args->nodes);
    o.node_width = args->node_width;
    o.leaves = compiler::parse_leaf_layout(args->leaves);
    o.sah_bins = args->sah_bins;
    o.subdivide = args->subdivide;
    o.keep_ids = args->keep_ids;
    o.frame = compiler::parse_frame_policy(args->frame);
    o.max_error = args->max_error;
    o.max_error_relative = args->max_error_relative;
    o.resource_roots = args->resource_roots;
    o.build_chunk = args->build_chunk;
    o.flatten = args->flatten;
    if (!args->memory_limit.empty()) o.memory_limit = compiler::parse_size(args->memory_limit, "--memory-limit");
    o.threads = args->threads ? args->threads : std::max(1u, std::thread::hardware_concurrency());
    o.progress = !global.quiet && isatty(STDERR_FILENO);
    compiler::CompileStats stats;
    const std::vector<uint8_t> bytes = compiler::compile_files(args->inputs, o, &stats);
    const auto t0 = std::chrono::steady_clock::now();
    write_file(bytes, args->output);
    stats.seconds.emplace_back("write", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (args->json) {
      nlohmann::json j = compiler::compile_report(stats, o);
      j["input"] = args->inputs.size() == 1 ? nlohmann::json(args->inputs[0]) : nlohmann::json(args->inputs);
      j["output"] = args->output;
      if (const uint64_t peak = peak_resident_bytes()) j["peak_resident_bytes"] = peak;
      std::cout << j.dump(2) << std::endl;
    } else if (!global.quiet && !to_stdout) {
      print_stats(stats, args->output, o.mode);
    }
    return 0;
  };
}

}  // namespace qbvh16::cli
