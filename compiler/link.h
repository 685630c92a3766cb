// link.h - an instanced scene (format 1.5) from compiled one-level files, without recompiling
// them: the objects are copied in as they are, the instances placed over them, and a float tree
// built over the instances' world boxes (spec/qbvh16.md, "Instanced scenes").
#pragma once

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace qbvh16::compiler {

// The objects or instances cannot be linked; what() names the object or instance and why.
class LinkError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One object: a whole one-level .qbvh16 file, read through `read` (its bytes [offset, offset +
// size) into out). The link holds one such object in memory at a time, read once: checked, then
// copied into the output from the same read.
struct LinkObject {
  std::string name;  // for messages and the metadata
  uint64_t size = 0;
  std::function<void(uint64_t offset, uint64_t size, uint8_t* out)> read;
  // The object's bytes where they are already in memory (8-byte aligned), or null: then they
  // are checked and copied from there, without going through read().
  const uint8_t* resident = nullptr;
};

struct LinkInstance {
  uint32_t object = 0;
  // Object to world, 3x4 row-major: world = M * (p, 1). Stored rounded to float; its inverse
  // (to_object, which the traversal applies to rays) is computed in double.
  double to_world[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
  uint32_t user_id = 0;
};

struct LinkOptions {
  unsigned threads = 0;  // the instance tree's build; the bytes do not depend on it
};

// Where the linked file's bytes go, in order; the header, the instance tree and the instance
// records are appended as zeros and patched in at the end (they depend on the objects, which are
// checked as they are copied).
struct LinkSink {
  std::function<void(const uint8_t* data, uint64_t size)> append;
  std::function<void(uint64_t offset, const uint8_t* data, uint64_t size)> patch;
  std::function<void(uint64_t size)> reserve;  // optional: the file's size, before the first append
};

// Writes the instanced scene. Each object is checked as a reader would (check_file) and must be
// a one-level file; each instance's transform must be finite and invertible. Throws LinkError.
// Returns the file's size.
uint64_t link_scene(const std::vector<LinkObject>& objects, const std::vector<LinkInstance>& instances,
                    const LinkOptions& options, const LinkSink& sink);

// The same into memory (objects given as bytes).
std::vector<uint8_t> link_scene_bytes(const std::vector<std::vector<uint8_t>>& objects,
                                      const std::vector<LinkInstance>& instances, const LinkOptions& options = {});

// A scene description (JSON): its object files, relative to the description's folder, and its
// instances.
//   {"objects": ["chair.qbvh16", "table.qbvh16"],
//    "instances": [{"object": 0, "transform": [[1,0,0,2], [0,1,0,0], [0,0,1,0]], "id": 7}, ...]}
// "transform" is 3 rows of 4 (or 4 rows, the last 0 0 0 1, or 12 numbers row-major), the
// identity when absent; "id" is the instance's user id, its index when absent.
struct SceneDescription {
  std::vector<std::string> object_paths;  // resolved against the description's folder
  std::vector<std::string> object_names;  // as the description writes them: the metadata's names,
                                          // so the bytes do not depend on where it is read from
  std::vector<LinkInstance> instances;
};
SceneDescription read_scene_description(const std::string& path);  // throws LinkError

// An object streamed from its file (the file is opened again for each read).
LinkObject object_file(const std::string& path);  // throws LinkError

}  // namespace qbvh16::compiler
