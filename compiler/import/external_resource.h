// external_resource.h - the one way an importer reads a file that an asset names.
//
// Assets come from anywhere: a glTF's buffer URI is text its author chose, and a pipeline that
// converts uploaded assets must not turn it into a way of reading the server's files. So an
// asset may name only
//  - `data:` URIs (base64), decoded with the declared length as the bound, or
//  - relative paths that, after percent-decoding, both as written (`..` applied as text) and
//    after resolving every symlink, name a regular file inside the asset's own folder or inside
//    a resource root the caller allowed.
// Everything else is refused before any file is opened: absolute paths, `..` that leaves the
// allowed folders, any scheme but `data:` (`file://`, `http:`, a drive letter), backslashes, NUL bytes,
// FIFOs, devices, sockets, directories. The file's type is checked before it is opened and
// opening never blocks; a declared length is checked against the real size before anything
// is allocated. (glTF buffers are the only external files any importer reads: images are
// never read, and OBJ's `mtllib` files are never opened.)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace qbvh16::compiler::detail {

// Where an asset's external files may come from. Paths are canonical (symlinks resolved).
class ResourcePolicy {
 public:
  // `asset_path`: the file being imported; its folder is always allowed. `extra_roots`: the
  // caller's --resource-root folders (each must exist; the file system root is refused, as it
  // would allow everything). Throws ImportError naming the asset or the root.
  ResourcePolicy(const std::string& asset_path, const std::vector<std::string>& extra_roots);

  // Checks that the resource `uri` (as written in the asset) may be read and holds at least
  // `declared_length` bytes, reading nothing: so that a caller can check every resource before
  // it allocates for any. `what` names the referring object in messages ("buffer 0"). Throws
  // ImportError naming the asset, the object and the URI.
  void check(const std::string& uri, uint64_t declared_length, const std::string& what) const;

  // Checks again, then reads the first `declared_length` bytes of the resource into `dest`.
  void read_into(const std::string& uri, uint64_t declared_length, const std::string& what,
                 unsigned char* dest) const;

 private:
  // What check() found: a data: URI's base64 payload, or a regular file's canonical path.
  struct Located {
    bool is_data = false;
    size_t payload_begin = 0, payload_end = 0;  // in the URI, when is_data
    std::string path;                           // when !is_data
    uint64_t dev = 0, ino = 0;                  // the file stat() saw
  };
  Located locate(const std::string& uri, uint64_t declared_length, const std::string& what) const;
  Located locate_data_uri(const std::string& uri, uint64_t declared_length, const std::string& what) const;
  std::string resolve(const std::string& uri, const std::string& what) const;
  bool is_allowed(const std::string& canonical_path) const;
  void decode_base64(const std::string& uri, const Located& at, uint64_t length, const std::string& what,
                     unsigned char* dest) const;
  void read_file(const std::string& uri, const Located& at, uint64_t length, const std::string& what,
                 unsigned char* dest) const;
  [[noreturn]] void refuse(const std::string& what, const std::string& uri, const std::string& why) const;

  std::string asset_path_;           // as given, for messages
  std::string asset_folder_;         // canonical
  std::vector<std::string> roots_;   // canonical, asset_folder_ first
};

// RFC 3986 percent-decoding; false on a malformed escape or an escaped NUL.
bool percent_decode(const std::string& in, std::string& out);

}  // namespace qbvh16::compiler::detail
