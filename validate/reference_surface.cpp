// reference_surface.cpp - CGAL's AABB tree over double-precision triangles.
#include "reference_surface.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>

#include <cmath>
#include <limits>

namespace qbvh16::validate {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Triangle = Kernel::Triangle_3;
using Iterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, Iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

Kernel::Point_3 point(const ReferenceSurface::Point& p) { return {p[0], p[1], p[2]}; }

}  // namespace

struct ReferenceSurface::Impl {
  std::vector<Triangle> triangles;
  Tree tree;
};

ReferenceSurface::ReferenceSurface(const std::vector<std::array<Point, 3>>& triangles) : impl_(new Impl) {
  impl_->triangles.reserve(triangles.size());
  for (const auto& t : triangles) {
    const Triangle tri(point(t[0]), point(t[1]), point(t[2]));
    if (!tri.is_degenerate()) impl_->triangles.push_back(tri);
  }
  impl_->tree.insert(impl_->triangles.begin(), impl_->triangles.end());
  impl_->tree.accelerate_distance_queries();
}

ReferenceSurface::~ReferenceSurface() = default;

double ReferenceSurface::distance(const Point& p) const {
  return std::sqrt(impl_->tree.squared_distance(point(p)));
}

double ReferenceSurface::first_hit(const Point& org, const Point& dir) const {
  const Kernel::Ray_3 ray(point(org), Kernel::Vector_3(dir[0], dir[1], dir[2]));
  const auto hit = impl_->tree.first_intersection(ray);
  if (!hit) return -1.0;
  const Kernel::Point_3* p = boost::get<Kernel::Point_3>(&hit->first);
  if (!p) return 0.0;  // the ray runs inside a triangle's plane from its origin
  const Kernel::Vector_3 d(dir[0], dir[1], dir[2]);
  return ((*p - ray.source()) * d) / d.squared_length();
}

}  // namespace qbvh16::validate
