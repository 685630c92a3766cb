// cmd_info.cpp - `qbvh16 info FILE [--json]`.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "io.h"
#include "qbvh16/detail/decode.h"
#include "qbvh16/scene.h"
#include "scene_info.h"

namespace qbvh16::cli {

Command add_info(CLI::App& app, const GlobalOptions&) {
  struct Args {
    std::string file;
    bool json = false;
  };
  auto args = std::make_shared<Args>();
  app.add_option("file", args->file, ".qbvh16 scene (- for stdin)")->required();
  app.add_flag("--json", args->json, "One JSON object on stdout");
  return [args] {
    const Scene scene = load_scene(args->file);
    const nlohmann::json j = tools::scene_info(scene, args->file);
    const FileHeader& h = scene.header();
    const SceneView& v = scene.view();
    const bool wide = (h.feature_flags & kFeatureWideNodes) != 0;
    const int frame_exponent = v.framed ? std::ilogb(v.frame_to_world) : 0;
    const std::string meta = scene.metadata();
    if (args->json) {
      std::cout << j.dump(2) << std::endl;
      return 0;
    }
    std::printf("%s: qbvh16 %s, %s mode\n", args->file.c_str(), j["version"].get<std::string>().c_str(),
                j["mode"].get<std::string>().c_str());
    if (scene.instanced()) {
      std::printf("  instances %u of %u objects, drawing %llu triangles; tree of %u node pairs, depth %u\n",
                  scene.instance_count(), scene.object_count(), (unsigned long long)h.triangle_count, h.node_pair_count,
                  h.tree_depth);
      for (uint32_t k = 0; k < scene.object_count(); ++k) {
        const nlohmann::json& o = j["objects"][k];
        std::printf("    object %u: %s mode (%s), %llu triangles, %llu bytes (%.2f bytes/triangle), %llu instances\n", k,
                    o["mode"].get<std::string>().c_str(), o["tree"].get<std::string>().c_str(),
                    (unsigned long long)o["triangles"].get<uint64_t>(), (unsigned long long)o["bytes"].get<uint64_t>(),
                    o["bytes_per_triangle"].get<double>(), (unsigned long long)o["instances"].get<uint64_t>());
      }
      std::printf("  beyond the objects: %.1f bytes an instance\n", j["bytes_per_instance"].get<double>());
    } else {
    std::printf("  triangles %llu in %llu primitives, %u leaves (at most %u primitives), %u %s, depth %u\n",
                (unsigned long long)h.triangle_count, (unsigned long long)h.primitive_count, h.leaf_count,
                h.max_leaf_primitives, h.node_pair_count, wide ? "wide nodes" : "node pairs", h.tree_depth);
    }
    std::printf("  bounds    [%g %g %g] - [%g %g %g]\n", h.scene_min[0], h.scene_min[1], h.scene_min[2], h.scene_max[0],
                h.scene_max[1], h.scene_max[2]);
    if (v.framed)
      std::printf("  frame     world = (%.17g %.17g %.17g) + 2^%d * local\n", v.frame_origin[0], v.frame_origin[1],
                  v.frame_origin[2], frame_exponent);
    std::printf("  size      %llu bytes, %.2f bytes/triangle\n", (unsigned long long)scene.file_size(),
                j["bytes_per_triangle"].get<double>());
    for (const SectionInfo& s : scene.sections())
      std::printf("    %-20s %12llu bytes %-10s %s\n", section_type_name(s.entry.type), (unsigned long long)s.entry.size,
                  (s.entry.flags & kSectionRequired) ? "required" : "optional", section_purpose(s.entry.type));
    if (v.cluster_headers) {
      const nlohmann::json& c = j["clusters"];
      const double t = double(std::max<uint64_t>(1, h.triangle_count));
      std::printf("  clusters  %llu vertices (%.3f a triangle); bytes a triangle: vertices %.2f, indices %.2f, "
                  "cluster headers %.2f, nodes %.2f\n",
                  (unsigned long long)c["vertices"].get<uint64_t>(), c["vertices_per_triangle"].get<double>(),
                  c["vertex_bytes"].get<double>() / t, c["index_bytes"].get<double>() / t,
                  c["header_bytes"].get<double>() / t, c["node_bytes"].get<double>() / t);
      if (c["material_bytes"].get<double>() > 0)
        std::printf("            materials %.2f bytes a triangle\n", c["material_bytes"].get<double>() / t);
    }
    if (!meta.empty()) std::printf("  metadata  %s\n", meta.c_str());
    return 0;
  };
}

}  // namespace qbvh16::cli
