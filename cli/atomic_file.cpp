// atomic_file.cpp - write to a temporary beside the target, then rename over it.
#include "qbvh16/atomic_file.h"

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace qbvh16 {

void write_file(const std::vector<uint8_t>& bytes, const std::string& path) {
  namespace fs = std::filesystem;
  if (path == "-") {
    if (std::fwrite(bytes.data(), 1, bytes.size(), stdout) != bytes.size() || std::fflush(stdout) != 0)
      throw WriteFileError("standard output: write failed");
    return;
  }
  const fs::path target(path);
  fs::path temp = target;
  temp += ".tmp-qbvh16";
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) throw WriteFileError(path + ": cannot create " + temp.string());
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      std::error_code ignored;
      fs::remove(temp, ignored);
      throw WriteFileError(path + ": write failed (disk full?)");
    }
  }
  std::error_code ec;
  fs::rename(temp, target, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(temp, ignored);
    throw WriteFileError(path + ": cannot rename the finished file into place: " + ec.message());
  }
}

}  // namespace qbvh16
