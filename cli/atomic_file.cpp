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

struct AtomicFile::State {
  std::string path;
  std::filesystem::path temp;
  std::ofstream out;
  bool committed = false;
};

AtomicFile::AtomicFile(const std::string& path) : state_(new State) {
  state_->path = path;
  state_->temp = std::filesystem::path(path);
  state_->temp += ".tmp-qbvh16";
  state_->out.open(state_->temp, std::ios::binary | std::ios::trunc);
  if (!state_->out) {
    const std::string temp = state_->temp.string();
    delete state_;
    throw WriteFileError(path + ": cannot create " + temp);
  }
}

AtomicFile::~AtomicFile() {
  if (!state_->committed) {
    state_->out.close();
    std::error_code ignored;
    std::filesystem::remove(state_->temp, ignored);
  }
  delete state_;
}

void AtomicFile::append(const uint8_t* data, uint64_t size) {
  state_->out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  if (!state_->out) throw WriteFileError(state_->path + ": write failed (disk full?)");
}

void AtomicFile::patch(uint64_t offset, const uint8_t* data, uint64_t size) {
  const auto end = state_->out.tellp();
  state_->out.seekp(std::streamoff(offset));
  append(data, size);
  state_->out.seekp(end);
}

void AtomicFile::commit() {
  state_->out.flush();
  if (!state_->out) throw WriteFileError(state_->path + ": write failed (disk full?)");
  state_->out.close();
  std::error_code ec;
  std::filesystem::rename(state_->temp, state_->path, ec);
  if (ec) throw WriteFileError(state_->path + ": cannot rename the finished file into place: " + ec.message());
  state_->committed = true;
}

}  // namespace qbvh16
