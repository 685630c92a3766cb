// reference_surface.h - exact-arithmetic reference queries on a triangle soup (CGAL).
//
// The validator and the tests measure decoded geometry against it: the distance from a point
// to the nearest triangle, and the nearest hit of a ray. CGAL stays inside
// reference_surface.cpp, so only one translation unit pays for its headers.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace qbvh16::validate {

class ReferenceSurface {
 public:
  using Point = std::array<double, 3>;
  explicit ReferenceSurface(const std::vector<std::array<Point, 3>>& triangles);
  ~ReferenceSurface();
  ReferenceSurface(const ReferenceSurface&) = delete;
  ReferenceSurface& operator=(const ReferenceSurface&) = delete;

  // Euclidean distance from p to the nearest point of any triangle.
  double distance(const Point& p) const;

  // Parameter t of the first intersection of the ray org + t * dir with t >= 0, computed by
  // CGAL's exactly-predicated AABB tree; a negative value for no hit.
  double first_hit(const Point& org, const Point& dir) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace qbvh16::validate
