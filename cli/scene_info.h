// scene_info.h - what `qbvh16 info --json` says of a loaded file, for the program and the
// Python package (Scene.info) alike.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "qbvh16/scene.h"

namespace qbvh16::tools {

// The header's fields, the section table, a clustered file's bytes by part and the metadata;
// `file` is the name recorded under "file".
nlohmann::json scene_info(const Scene& scene, const std::string& file);

// A clustered file's bytes by what they hold: the vertex and index streams (their bits, as
// bytes), the per-cluster headers and leaf ranges, the nodes, and the materials if several.
nlohmann::json cluster_parts(const Scene& scene);

}  // namespace qbvh16::tools
