// pathtrace.h - the benchmark's host side: the scene set-up shared by both devices and one
// render function per device. Both return the per-pixel sums of the passes, so the averaging
// (and the image statistics) happen once, on the host, the same way for both.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "path_tracer.h"
#include "qbvh16/scene.h"

namespace qbvh16::pathtrace {

// Camera from tools::auto_camera and three lights around the scene bounds, all in the file's
// local space; grey surfaces, a dim sky.
Params make_params(const Scene& scene, int width, int height, int max_bounces);

struct RenderResult {
  std::vector<float> sum;         // width * height * 3: the sum of the passes' samples, rows from the top
  std::vector<double> pass_ms;    // wall time of each pass
  std::vector<uint64_t> pass_rays;  // rays traced in each pass
  std::string device;             // e.g. "CPU: AMD EPYC ... (2 threads)"
};

// `threads` = 0: all cores. Row y goes to thread y % threads.
RenderResult render_cpu(const Scene& scene, const Params& params, int passes, unsigned threads);

#if defined(QBVH16_PATHTRACE_CUDA)
// On the current CUDA device; the scene is uploaded first (not timed).
RenderResult render_cuda(const Scene& scene, const Params& params, int passes);
#endif

}  // namespace qbvh16::pathtrace
