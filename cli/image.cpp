// image.cpp - PNG through stb_image_write into memory, EXR through OpenEXR to a temporary
// file; both then land under their name only when complete.
#include "image.h"

#include <ImfRgbaFile.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#include <stb/stb_image_write.h>

#include "qbvh16/atomic_file.h"

namespace qbvh16::tools {
namespace {

std::string lower_extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

uint8_t to_srgb8(float linear) {
  const float c = std::min(1.0f, std::max(0.0f, linear));
  const float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
  return uint8_t(std::lround(s * 255.0f));
}

void append_bytes(void* context, void* data, int size) {
  auto* out = static_cast<std::vector<uint8_t>*>(context);
  const auto* p = static_cast<const uint8_t*>(data);
  out->insert(out->end(), p, p + size);
}

}  // namespace

void write_image(const std::string& path, int width, int height, const std::vector<float>& rgb) {
  const std::string ext = lower_extension(path);
  if (ext == ".png") {
    std::vector<uint8_t> pixels(rgb.size());
    for (size_t i = 0; i < rgb.size(); ++i) pixels[i] = to_srgb8(rgb[i]);
    std::vector<uint8_t> png;
    if (!stbi_write_png_to_func(append_bytes, &png, width, height, 3, pixels.data(), width * 3))
      throw std::runtime_error(path + ": PNG encoding failed");
    write_file(png, path);
    return;
  }
  if (ext == ".exr") {
    std::vector<Imf::Rgba> pixels(size_t(width) * size_t(height));
    for (size_t i = 0; i < pixels.size(); ++i)
      pixels[i] = Imf::Rgba(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2], 1.0f);
    const std::string temp = path + ".tmp-qbvh16.exr";
    try {
      Imf::RgbaOutputFile file(temp.c_str(), width, height, Imf::WRITE_RGBA);
      file.setFrameBuffer(pixels.data(), 1, size_t(width));
      file.writePixels(height);
    } catch (const std::exception& e) {
      std::remove(temp.c_str());
      throw std::runtime_error(path + ": EXR write failed: " + e.what());
    }
    std::error_code ec;
    std::filesystem::rename(temp, path, ec);
    if (ec) {
      std::remove(temp.c_str());
      throw std::runtime_error(path + ": cannot rename the finished image into place: " + ec.message());
    }
    return;
  }
  throw std::runtime_error(path + ": unknown image format '" + ext + "' (use .png or .exr)");
}

}  // namespace qbvh16::tools
