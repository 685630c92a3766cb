// frame.h - the scene frame: where a scene far from the origin, or very large or very small,
// is stored instead of world space (format 1.2, spec/qbvh16.md "Scene frame").
//
// binary32 world coordinates fail such scenes in three ways: a small part 1e7 from the origin
// collapses onto float steps of 1; the triangle test's products of a 1e30 scene overflow; those
// of a 1e-30 scene vanish into denormals. In the frame the scene is centred at the origin at
// about unit size, so every later stage sees well-scaled coordinates; the runtimes move each ray
// into the frame (exactly, but for the rounding of its origin) before the query.
#pragma once

#include "import/source_mesh.h"
#include "qbvh16/detail/format.h"

namespace qbvh16::compiler {

enum class FramePolicy {
  Auto,    // a frame where world space would lose precision or range (frame_is_needed)
  Always,  // every file framed (tests, and apps that trace local rays)
  Never,   // world space; refused for a scene that needs a frame
};

struct FrameChoice {
  bool framed = false;
  SceneFrame frame{};  // origin: centre of the scene box; exponent: its largest extent <= 2^exponent
};

// The bounding box of the source positions, in double: computed once per compile and shared
// by the frame choice, the relative error budget and the header's scene bounds.
struct SceneBox {
  double lo[3], hi[3];
  double extent() const;  // the largest of the three
  double centre(int axis) const { return 0.5 * lo[axis] + 0.5 * hi[axis]; }
  double diagonal() const;
};
SceneBox bounds_of(const SourceMesh& mesh);

// Whether world-space binary32 would lose what the compiler keeps: an extent outside
// [2^-16, 2^16], or a centre more than 2^8 extents from the origin.
bool frame_is_needed(const SceneBox& box);

// `box` is bounds_of(mesh). Throws std::invalid_argument for coordinates that are not finite or
// exceed the float range, and for FramePolicy::Never on a scene that needs a frame.
FrameChoice choose_frame(const SourceMesh& mesh, const SceneBox& box, FramePolicy policy);

// The mesh with its positions in the frame's local space: (p - origin) * 2^-exponent.
SourceMesh to_local(const SourceMesh& mesh, const SceneFrame& frame);

}  // namespace qbvh16::compiler
