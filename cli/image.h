// image.h - writing rendered images: PNG (8-bit sRGB, stb) or OpenEXR (linear half float).
#pragma once

#include <string>
#include <vector>

namespace qbvh16::tools {

// rgb: width * height * 3 linear values, rows from the top. The format follows the extension
// (.png or .exr); the file is written atomically. Throws std::runtime_error naming the file.
void write_image(const std::string& path, int width, int height, const std::vector<float>& rgb);

}  // namespace qbvh16::tools
