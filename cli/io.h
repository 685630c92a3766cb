// io.h - the program's inputs and outputs, where "-" means standard input or output.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "qbvh16/scene.h"

namespace qbvh16::cli {

// The whole of a file, or of standard input for "-". Throws std::runtime_error naming it.
std::vector<uint8_t> read_input(const std::string& path);

// A scene from a file, or from standard input for "-" (named "<stdin>" in messages).
Scene load_scene(const std::string& path);

inline std::string display_name(const std::string& path) { return path == "-" ? "<stdin>" : path; }

}  // namespace qbvh16::cli
