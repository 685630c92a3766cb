// image_diff.cpp - compare two EXR images (a render against the float-mode reference).
//
//   qbvh16_image_diff REFERENCE.exr TEST.exr [--out DIFF.exr] [--scale S]
//
// Prints one JSON object on stdout: RMSE over every pixel's R, G and B (linear values, alpha
// ignored), PSNR = 20 log10(peak / RMSE) with peak 1.0 (null when the images are identical),
// the largest absolute channel difference and how many pixels differ at all. With --out it
// writes the error image: per channel |test - reference| * scale, alpha 1, RGBA half float.
// The scale is S if given (values unclamped); otherwise (auto) 1 / (99th percentile of the
// differing pixels' largest channel difference), values clamped to 1.0: the few silhouette or
// crack pixels (differences up to ~0.5) would otherwise hide the small shading differences
// everywhere else. The JSON says which scale was used.
// Used by bench/error_sweep.py, since Python cannot read EXR here. Exit 2 on a bad input.
#include <ImfRgbaFile.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

struct Image {
  int width = 0, height = 0;
  std::vector<Imf::Rgba> pixels;
};

Image read_exr(const std::string& path) {
  Image im;
  try {
    Imf::RgbaInputFile file(path.c_str());
    const Imath::Box2i dw = file.dataWindow();
    im.width = dw.max.x - dw.min.x + 1;
    im.height = dw.max.y - dw.min.y + 1;
    im.pixels.resize(size_t(im.width) * size_t(im.height));
    file.setFrameBuffer(im.pixels.data() - dw.min.x - ptrdiff_t(dw.min.y) * im.width, 1, size_t(im.width));
    file.readPixels(dw.min.y, dw.max.y);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot read EXR: " + e.what());
  }
  return im;
}

void write_exr(const std::string& path, const Image& im) {
  try {
    Imf::RgbaOutputFile file(path.c_str(), im.width, im.height, Imf::WRITE_RGBA);
    file.setFrameBuffer(im.pixels.data(), 1, size_t(im.width));
    file.writePixels(im.height);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write EXR: " + e.what());
  }
}

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

int usage() {
  std::fprintf(stderr, "usage: qbvh16_image_diff REFERENCE.exr TEST.exr [--out DIFF.exr] [--scale S]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> positional;
  std::string out_path;
  double scale = 0.0;  // 0: auto
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--out" || a == "-o") && i + 1 < argc) {
      out_path = argv[++i];
    } else if (a == "--scale" && i + 1 < argc) {
      char* end = nullptr;
      scale = std::strtod(argv[++i], &end);
      if (*end != '\0' || !(scale > 0.0) || !std::isfinite(scale)) {
        std::fprintf(stderr, "qbvh16_image_diff: error: --scale must be a positive number\n");
        return 2;
      }
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      return usage();
    } else {
      positional.push_back(a);
    }
  }
  if (positional.size() != 2) return usage();

  try {
    const Image ref = read_exr(positional[0]);
    const Image test = read_exr(positional[1]);
    if (ref.width != test.width || ref.height != test.height)
      throw std::runtime_error("image sizes differ: " + std::to_string(ref.width) + "x" + std::to_string(ref.height) +
                               " against " + std::to_string(test.width) + "x" + std::to_string(test.height));

    const size_t n = ref.pixels.size();
    std::vector<float> diff(3 * n);
    double sum_sq = 0.0, max_abs = 0.0;
    size_t differing = 0;
    for (size_t i = 0; i < n; ++i) {
      const float r[3] = {ref.pixels[i].r, ref.pixels[i].g, ref.pixels[i].b};
      const float t[3] = {test.pixels[i].r, test.pixels[i].g, test.pixels[i].b};
      bool differs = false;
      for (int c = 0; c < 3; ++c) {
        const double d = double(t[c]) - double(r[c]);
        sum_sq += d * d;
        max_abs = std::max(max_abs, std::fabs(d));
        diff[3 * i + c] = float(std::fabs(d));
        differs |= d != 0.0;
      }
      differing += differs;
    }
    const double rmse = n ? std::sqrt(sum_sq / double(3 * n)) : 0.0;
    const double peak = 1.0;
    const bool auto_scale = scale == 0.0;
    if (auto_scale) {
      std::vector<float> per_pixel;  // largest channel difference of each differing pixel
      for (size_t i = 0; i < n; ++i) {
        const float m = std::max({diff[3 * i], diff[3 * i + 1], diff[3 * i + 2]});
        if (m > 0.0f) per_pixel.push_back(m);
      }
      scale = 1.0;
      if (!per_pixel.empty()) {
        const size_t k = std::min(per_pixel.size() - 1, size_t(0.99 * double(per_pixel.size())));
        std::nth_element(per_pixel.begin(), per_pixel.begin() + ptrdiff_t(k), per_pixel.end());
        scale = 1.0 / double(per_pixel[k]);
      }
    }

    if (!out_path.empty()) {
      Image d;
      d.width = ref.width;
      d.height = ref.height;
      d.pixels.resize(n);
      const float limit = auto_scale ? 1.0f : HUGE_VALF;
      auto value = [&](float x) { return std::min(limit, float(double(x) * scale)); };
      for (size_t i = 0; i < n; ++i)
        d.pixels[i] = Imf::Rgba(value(diff[3 * i]), value(diff[3 * i + 1]), value(diff[3 * i + 2]), 1.0f);
      write_exr(out_path, d);
    }

    char buf[256];
    std::string j = "{";
    j += "\"reference\": " + json_string(positional[0]) + ", \"test\": " + json_string(positional[1]);
    j += ", \"width\": " + std::to_string(ref.width) + ", \"height\": " + std::to_string(ref.height);
    std::snprintf(buf, sizeof buf, ", \"rmse\": %.9g, \"peak\": %.1f", rmse, peak);
    j += buf;
    if (rmse > 0.0) {
      std::snprintf(buf, sizeof buf, ", \"psnr_db\": %.4f", 20.0 * std::log10(peak / rmse));
      j += buf;
    } else {
      j += ", \"psnr_db\": null";
    }
    std::snprintf(buf, sizeof buf, ", \"max_abs_diff\": %.9g, \"differing_pixels\": %zu, \"differing_share\": %.9g",
                  max_abs, differing, n ? double(differing) / double(n) : 0.0);
    j += buf;
    if (!out_path.empty()) {
      std::snprintf(buf, sizeof buf, ", \"diff_scale\": %.9g", scale);
      j += ", \"diff_image\": " + json_string(out_path) + buf;
      j += ", \"diff_note\": " +
           json_string(std::string("pixel = |test - reference| per channel (linear) times diff_scale") +
                       (auto_scale ? " = 1 / (99th percentile of the differing pixels' largest channel"
                                     " difference) (auto), clamped to 1.0"
                                   : " (given by --scale), unclamped") +
                       "; alpha 1");
    }
    j += "}";
    std::printf("%s\n", j.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qbvh16_image_diff: error: %s\n", e.what());
    return 2;
  }
  return 0;
}
