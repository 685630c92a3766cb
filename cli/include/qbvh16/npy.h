// npy.h - the ray and hit files of the spec (spec/qbvh16.md, "Ray and hit files"), as
// NumPy .npy arrays: what `qbvh16 trace` reads and writes, and what apps may exchange.
//
// Rays: a float32 array of shape (N, 8), C order: ox, oy, oz, tmin, dx, dy, dz, tmax.
// Hits: a structured array of shape (N,) with fields t '<f4', u '<f4', v '<f4', prim '<u4';
// an instanced scene's (format 1.5) add instance '<u4' (InstanceHit). The fields name the
// version: a reader tells the two apart by the descr.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "qbvh16/ray.h"

namespace qbvh16 {

class NpyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::vector<Ray> read_rays_npy(const std::string& path);  // throws NpyError naming the file
std::vector<Ray> parse_rays_npy(const std::vector<uint8_t>& bytes, const std::string& name);
std::vector<uint8_t> rays_npy_bytes(const std::vector<Ray>& rays);
std::vector<uint8_t> hits_npy_bytes(const std::vector<Hit>& hits);
std::vector<Hit> parse_hits_npy(const std::vector<uint8_t>& bytes, const std::string& name);
std::vector<uint8_t> instance_hits_npy_bytes(const std::vector<InstanceHit>& hits);
std::vector<InstanceHit> parse_instance_hits_npy(const std::vector<uint8_t>& bytes, const std::string& name);

}  // namespace qbvh16
