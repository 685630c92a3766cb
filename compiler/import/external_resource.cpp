// external_resource.cpp - ResourcePolicy: confine what an asset may read (external_resource.h).
//
// The checks run in the order that lets each refusal happen before the thing it guards
// against: the URI's text first (scheme, backslash, escapes, absolute path, `..`), then the
// resolved path's place (inside an allowed folder, after every symlink), then its type (a
// regular file, by stat, before opening), then its size (before allocating). The file is
// opened with O_NONBLOCK and O_NOFOLLOW and checked again through its descriptor, so a FIFO or
// a symlink swapped in between the checks and the open can neither block nor redirect the read.

#include "external_resource.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <climits>
#include <cstdlib>
#include <cstring>

#include "import_internal.h"

namespace qbvh16::compiler::detail {
namespace {

// realpath(3) into a std::string; false with errno set on failure.
bool canonical_path(const std::string& path, std::string& out) {
  char* resolved = ::realpath(path.c_str(), nullptr);
  if (!resolved) return false;
  out = resolved;
  std::free(resolved);
  return true;
}

std::string folder_of(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// True if `path` is `root` or lies below it (both canonical). The root is "/" only for an asset
// that itself lies in "/", whose own folder is then everything.
bool is_inside(const std::string& path, const std::string& root) {
  if (root == "/") return true;
  return path == root || (path.size() > root.size() && path.compare(0, root.size(), root) == 0 &&
                          path[root.size()] == '/');
}

bool starts_with_scheme(const std::string& uri, std::string& scheme) {
  // RFC 3986: scheme = ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ), then ':'.
  if (uri.empty() || !std::isalpha(static_cast<unsigned char>(uri[0]))) return false;
  size_t i = 1;
  while (i < uri.size() && (std::isalnum(static_cast<unsigned char>(uri[i])) || uri[i] == '+' ||
                            uri[i] == '-' || uri[i] == '.'))
    ++i;
  if (i >= uri.size() || uri[i] != ':') return false;
  scheme = uri.substr(0, i);
  for (char& c : scheme) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return true;
}

const char* file_type_name(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  return "not a regular file";
}

int base64_value(unsigned char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '+') return 62;
  if (c == '/') return 63;
  return -1;
}

}  // namespace

bool percent_decode(const std::string& in, std::string& out) {
  out.clear();
  out.reserve(in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    if (in[i] != '%') {
      out.push_back(in[i]);
      continue;
    }
    if (i + 2 >= in.size() || !std::isxdigit(static_cast<unsigned char>(in[i + 1])) ||
        !std::isxdigit(static_cast<unsigned char>(in[i + 2])))
      return false;
    const int value = std::stoi(in.substr(i + 1, 2), nullptr, 16);
    if (value == 0) return false;
    out.push_back(static_cast<char>(value));
    i += 2;
  }
  return true;
}

ResourcePolicy::ResourcePolicy(const std::string& asset_path, const std::vector<std::string>& extra_roots)
    : asset_path_(asset_path) {
  if (!canonical_path(folder_of(asset_path), asset_folder_)) {
    fail(asset_path, std::string("cannot resolve the asset's folder: ") + std::strerror(errno));
  }
  roots_.push_back(asset_folder_);
  for (const std::string& root : extra_roots) {
    std::string canonical;
    if (!canonical_path(root, canonical)) {
      throw ImportError(root + ": resource root: " + std::strerror(errno));
    }
    struct stat st;
    if (::stat(canonical.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
      throw ImportError(root + ": resource root is not a directory");
    }
    if (canonical == "/") {
      throw ImportError(root + ": resource root resolves to '/', which would let an asset read any file");
    }
    roots_.push_back(canonical);
  }
}

bool ResourcePolicy::is_allowed(const std::string& path) const {
  for (const std::string& root : roots_)
    if (is_inside(path, root)) return true;
  return false;
}

void ResourcePolicy::refuse(const std::string& what, const std::string& uri, const std::string& why) const {
  // A data: URI can be megabytes long; the message shows its start only.
  const bool data = uri.size() > 5 && (uri.compare(0, 5, "data:") == 0 || uri.compare(0, 5, "DATA:") == 0);
  const size_t limit = data ? 60 : 4096;
  const std::string shown = uri.size() > limit ? uri.substr(0, limit) + "..." : uri;
  fail(asset_path_, what + " URI '" + shown + "' refused: " + why);
}

void ResourcePolicy::check(const std::string& uri, uint64_t declared_length, const std::string& what) const {
  locate(uri, declared_length, what);
}

void ResourcePolicy::read_into(const std::string& uri, uint64_t declared_length, const std::string& what,
                               unsigned char* dest) const {
  const Located at = locate(uri, declared_length, what);
  if (at.is_data) {
    decode_base64(uri, at, declared_length, what, dest);
  } else {
    read_file(uri, at, declared_length, what, dest);
  }
}

ResourcePolicy::Located ResourcePolicy::locate(const std::string& uri, uint64_t declared_length,
                                               const std::string& what) const {
  std::string scheme;
  if (starts_with_scheme(uri, scheme)) {
    if (scheme == "data") return locate_data_uri(uri, declared_length, what);
    refuse(what, uri, "the scheme '" + scheme + ":' is not allowed (only data: URIs and relative paths)");
  }
  Located at;
  at.path = resolve(uri, what);
  struct stat st;
  if (::stat(at.path.c_str(), &st) != 0) refuse(what, uri, std::strerror(errno));
  if (!S_ISREG(st.st_mode)) refuse(what, uri, std::string("it is ") + file_type_name(st.st_mode));
  if (static_cast<uint64_t>(st.st_size) < declared_length) {
    refuse(what, uri, "the buffer declares " + std::to_string(declared_length) + " bytes but the file has " +
                          std::to_string(st.st_size));
  }
  at.dev = st.st_dev;
  at.ino = st.st_ino;
  return at;
}

ResourcePolicy::Located ResourcePolicy::locate_data_uri(const std::string& uri, uint64_t declared_length,
                                                        const std::string& what) const {
  const size_t comma = uri.find(',');
  if (comma == std::string::npos) refuse(what, uri, "a data: URI without ','");
  const std::string header = uri.substr(0, comma);
  if (header.size() < 7 || header.compare(header.size() - 7, 7, ";base64") != 0) {
    refuse(what, uri, "only base64 data: URIs are supported");
  }
  // The decoded size follows from the payload's length: it is checked against the declared
  // length before anything is decoded or allocated.
  Located at;
  at.is_data = true;
  at.payload_begin = comma + 1;
  at.payload_end = uri.size();
  size_t padding = 0;
  while (at.payload_end > at.payload_begin && uri[at.payload_end - 1] == '=' && padding < 2) {
    --at.payload_end;
    ++padding;
  }
  const size_t chars = at.payload_end - at.payload_begin;
  if (chars % 4 == 1 || (padding && (chars + padding) % 4 != 0)) {
    refuse(what, uri, "malformed base64 (bad length or padding)");
  }
  for (size_t i = at.payload_begin; i < at.payload_end; ++i) {
    if (base64_value(static_cast<unsigned char>(uri[i])) < 0) {
      refuse(what, uri, "malformed base64 (a character outside base64 at position " + std::to_string(i) + ")");
    }
  }
  const uint64_t available = uint64_t(chars) / 4 * 3 + (chars % 4 ? chars % 4 - 1 : 0);
  if (available < declared_length) {
    refuse(what, uri, "the buffer declares " + std::to_string(declared_length) + " bytes but the data URI holds " +
                          std::to_string(available));
  }
  return at;
}

void ResourcePolicy::decode_base64(const std::string& uri, const Located& at, uint64_t length,
                                   const std::string& /*what*/,
                                   unsigned char* dest) const {
  uint32_t accumulator = 0;
  int bits = 0;
  uint64_t written = 0;
  for (size_t i = at.payload_begin; i < at.payload_end && written < length; ++i) {
    const int v = base64_value(static_cast<unsigned char>(uri[i]));  // checked by locate_data_uri
    accumulator = ((accumulator << 6) | static_cast<uint32_t>(v)) & 0xFFFFFF;
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      dest[written++] = static_cast<unsigned char>((accumulator >> bits) & 0xFF);
    }
  }
}

std::string ResourcePolicy::resolve(const std::string& uri, const std::string& what) const {
  if (uri.empty()) refuse(what, uri, "an empty URI");
  if (uri.find('\\') != std::string::npos) refuse(what, uri, "a backslash (URIs separate folders with '/')");
  std::string path;
  if (!percent_decode(uri, path)) refuse(what, uri, "malformed percent-encoding or an encoded NUL");
  if (path.find('\\') != std::string::npos) refuse(what, uri, "an encoded backslash");
  if (path[0] == '/') refuse(what, uri, "an absolute path (only paths relative to the asset are allowed)");
  // Where the path points before any symlink is followed, `..` applied as text: it must lie in
  // an allowed folder already, so that `..` cannot climb out whatever the folders hold.
  std::vector<std::string> parts;
  for (size_t start = 1; start <= asset_folder_.size();) {  // asset_folder_ is canonical: "/a/b"
    size_t slash = asset_folder_.find('/', start);
    if (slash == std::string::npos) slash = asset_folder_.size();
    if (slash > start) parts.push_back(asset_folder_.substr(start, slash - start));
    start = slash + 1;
  }
  for (size_t start = 0; start <= path.size();) {
    size_t slash = path.find('/', start);
    if (slash == std::string::npos) slash = path.size();
    const std::string part = path.substr(start, slash - start);
    if (part == "..") {
      if (parts.empty()) refuse(what, uri, "'..' climbs above the file system root");
      parts.pop_back();
    } else if (!part.empty() && part != ".") {
      parts.push_back(part);
    }
    start = slash + 1;
  }
  std::string lexical;
  for (const std::string& part : parts) lexical += "/" + part;
  if (lexical.empty()) lexical = "/";
  if (!is_allowed(lexical)) {
    refuse(what, uri, "the path leaves the asset's folder" +
                          std::string(roots_.size() > 1 ? " and the resource roots" : "") +
                          " (--resource-root allows another folder)");
  }
  std::string resolved;
  if (!canonical_path(asset_folder_ + "/" + path, resolved)) {
    const int e = errno;
    if (e == ENOENT) refuse(what, uri, "no such file");
    if (e == ELOOP) refuse(what, uri, "too many levels of symbolic links");
    refuse(what, uri, std::strerror(e));
  }
  if (!is_allowed(resolved)) {
    refuse(what, uri, "it resolves to '" + resolved + "', outside the asset's folder" +
                          (roots_.size() > 1 ? " and the resource roots" : "") +
                          " (--resource-root allows another folder)");
  }
  return resolved;
}

void ResourcePolicy::read_file(const std::string& uri, const Located& at, uint64_t length, const std::string& what,
                               unsigned char* dest) const {
  const int fd = ::open(at.path.c_str(), O_RDONLY | O_NONBLOCK | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) refuse(what, uri, std::string("cannot open: ") + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat opened;
  if (::fstat(fd, &opened) != 0 || !S_ISREG(opened.st_mode) || uint64_t(opened.st_dev) != at.dev ||
      uint64_t(opened.st_ino) != at.ino) {
    refuse(what, uri, "the file changed while it was being opened");
  }
  uint64_t done = 0;
  while (done < length) {
    const ssize_t n = ::read(fd, dest + done, static_cast<size_t>(std::min<uint64_t>(length - done, 1u << 30)));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) refuse(what, uri, n == 0 ? "the file ended early" : std::strerror(errno));
    done += static_cast<uint64_t>(n);
  }
}

}  // namespace qbvh16::compiler::detail
