// fuzz_import.cpp - libFuzzer target for the compiler's mesh importers (import_mesh).
//
// The importers read from a path and choose the reader by extension, so each input is written
// to a per-process temporary file named input.<ext> and handed to import_mesh. The extension is
// taken from the environment variable QBVH16_FUZZ_EXT (obj ply off stl gltf glb drc), one format
// family per run, so that the corpus files stay plain files of that format:
//   QBVH16_FUZZ_EXT=ply build-fuzz/fuzz_import fuzz/corpus/import-ply
// An ImportError is the expected outcome for a malformed input; any crash, sanitizer report,
// leak, hang or huge allocation is a finding. Whatever is accepted must be a sane SourceMesh.
//
// Built by fuzz/run_fuzz_import.sh with clang's -fsanitize=fuzzer,address,undefined.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "import.h"

namespace {

std::string g_dir;   // the per-process temporary folder
std::string g_path;  // g_dir + "/input." + extension

void remove_temporaries() {
  if (!g_path.empty()) std::remove(g_path.c_str());
  if (!g_dir.empty()) rmdir(g_dir.c_str());
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* ext = std::getenv("QBVH16_FUZZ_EXT");
  static const char* const kKnown[] = {"obj", "ply", "off", "stl", "gltf", "glb", "drc"};
  bool known = false;
  for (const char* k : kKnown) known = known || (ext && std::strcmp(ext, k) == 0);
  if (!known) {
    std::fprintf(stderr, "fuzz_import: set QBVH16_FUZZ_EXT to one of obj ply off stl gltf glb drc\n");
    std::exit(2);
  }
  const char* base = std::getenv("TMPDIR");
  std::string pattern = std::string(base && *base ? base : "/tmp") + "/qbvh16-fuzz-import-XXXXXX";
  if (!mkdtemp(pattern.data())) {
    std::perror("fuzz_import: mkdtemp");
    std::exit(2);
  }
  g_dir = pattern;
  g_path = g_dir + "/input." + ext;
  std::atexit(remove_temporaries);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  {
    std::FILE* f = std::fopen(g_path.c_str(), "wb");
    if (!f) std::abort();
    if (size && std::fwrite(data, 1, size, f) != size) std::abort();
    if (std::fclose(f) != 0) std::abort();
  }
  try {
    const qbvh16::compiler::SourceMesh mesh = qbvh16::compiler::import_mesh(g_path);
    // What import_mesh promises for an accepted file.
    if (mesh.triangles.empty() || mesh.material_count == 0 ||
        mesh.triangle_material.size() != mesh.triangles.size()) {
      std::abort();
    }
    for (const auto& t : mesh.triangles)
      for (uint32_t v : t)
        if (v >= mesh.positions.size()) std::abort();
    for (uint32_t m : mesh.triangle_material)
      if (m >= mesh.material_count) std::abort();
    for (const auto& p : mesh.positions)
      for (double c : p)
        if (!std::isfinite(c)) std::abort();
  } catch (const qbvh16::compiler::ImportError& e) {
    // Rejected with a reason: the expected outcome for most inputs. It must name the file.
    if (std::strstr(e.what(), g_path.c_str()) == nullptr) std::abort();
  }
  return 0;
}
