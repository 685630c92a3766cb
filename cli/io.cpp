// io.cpp - reading files and standard input in binary.
#include "io.h"

#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace qbvh16::cli {

std::vector<uint8_t> read_input(const std::string& path) {
  std::vector<uint8_t> bytes;
  if (path == "-") {
    uint8_t buffer[1 << 16];
    size_t n;
    while ((n = std::fread(buffer, 1, sizeof buffer, stdin)) > 0) bytes.insert(bytes.end(), buffer, buffer + n);
    if (std::ferror(stdin)) throw std::runtime_error("<stdin>: read error");
    return bytes;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error(path + ": read error");
  return bytes;
}

Scene load_scene(const std::string& path) {
  if (path != "-") return Scene::load(path);
  const std::vector<uint8_t> bytes = read_input(path);
  return Scene::from_bytes(bytes.data(), bytes.size(), "<stdin>");
}

}  // namespace qbvh16::cli
