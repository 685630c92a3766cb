// meshlet_compare.cpp - the clusters of `qbvh16 compile --leaves clusters` against the meshlets
// of meshoptimizer's builder (meshopt_buildMeshlets) on the same triangles (issue 15: "measure
// the project's own builder against meshoptimizer's and keep what gives fewer bytes").
//
//   qbvh16_meshlet_compare MESH... [--leaf-size N]   (one JSON object a mesh on stdout)
//
// It also measures, without writing such a file, what the reconciling step would give:
// clusters that span the groups of a subtree of up to T triangles (several nodes' leaves
// naming one cluster's vertex table). Each such cluster stores its distinct lattice points once
// at the finest step of its groups and the fewest bits an axis, its quads' indices at the bits
// of its vertex count, a 16-byte header, and each group keeps 8 bytes (its index stream's word
// and its cluster); against today's one cluster a group (16-byte header each).
//
// Ours are the groups of the SAH tree's wide nodes (each node's leaf quads), so they are as
// compact in space as the tree needs; meshoptimizer's are grown for vertex reuse. For each, at
// about the same number of triangles a cluster: the distinct vertices a triangle (what the
// vertex streams cost), the index bits a triangle, and the summed surface area of the clusters'
// boxes over the scene box's (what a ray pays to reach them: the SAH's leaf term). The bytes of
// meshlets are estimated with our clusters' mean bits a vertex, since both would store the same
// lattice points.
#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "compile.h"
#include "import/import.h"
#include "qbvh16/detail/decode.h"
#include "qbvh16/scene.h"

namespace {

struct Box {
  double lo[3] = {INFINITY, INFINITY, INFINITY};
  double hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  void add(const double p[3]) {
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  }
  double area() const {
    const double d[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    return 2 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0]);
  }
};

struct Summary {
  uint64_t clusters = 0, triangles = 0, vertices = 0;
  double index_bits = 0, box_area = 0;
  nlohmann::json json(double scene_area, double bits_per_vertex) const {
    const double t = double(std::max<uint64_t>(1, triangles));
    return {{"clusters", clusters},
            {"triangles_per_cluster", t / double(std::max<uint64_t>(1, clusters))},
            {"vertices_per_triangle", double(vertices) / t},
            {"index_bytes_per_triangle", index_bits / 8 / t},
            {"vertex_bytes_per_triangle", double(vertices) * bits_per_vertex / 8 / t},
            {"box_area_over_scene", box_area / scene_area}};
  }
};

// Our clusters, read back from the clustered file: triangles, distinct vertices (one past the
// largest index its quads name), index bits, and each cluster's box in source coordinates.
Summary ours(const qbvh16::Scene& scene, double& bits_per_vertex) {
  const qbvh16::SceneView& v = scene.view();
  Summary s;
  double vertex_bits = 0;
  for (uint32_t l = 0; l < v.leaf_count; ++l) {
    const qbvh16::ClusterDecode c = qbvh16::open_cluster(v, l);
    uint32_t count = 0;
    Box box;
    for (uint32_t q = v.leaf_begin[l]; q < v.leaf_begin[l + 1]; ++q) {
      const uint32_t j = q - v.leaf_begin[l];
      for (uint32_t k = 0; k < 4; ++k) count = std::max(count, qbvh16::cluster_corner_index(c, j, k) + 1);
      for (uint32_t id = 2 * q; id < 2 * q + 2; ++id) {
        if (scene.is_absent(id)) continue;
        ++s.triangles;
        const qbvh16::Triangle t = scene.triangle(id);
        for (const float* p : t.p) {
          const std::array<double, 3> w = scene.to_world(p);
          box.add(w.data());
        }
      }
      s.index_bits += 4.0 * c.index_width;
    }
    s.vertices += count;
    vertex_bits += double(count) * c.stride;
    s.box_area += box.area();
  }
  s.clusters = v.leaf_count;
  bits_per_vertex = vertex_bits / double(std::max<uint64_t>(1, s.vertices));
  return s;
}

// meshoptimizer's meshlets of at most `max_triangles` triangles and `max_vertices` vertices.
Summary meshlets(const qbvh16::compiler::SourceMesh& mesh, size_t max_vertices, size_t max_triangles) {
  std::vector<float> positions;
  positions.reserve(3 * mesh.positions.size());
  for (const auto& p : mesh.positions)
    for (int a = 0; a < 3; ++a) positions.push_back(float(p[a]));
  std::vector<uint32_t> indices;
  indices.reserve(3 * mesh.triangles.size());
  for (const auto& t : mesh.triangles) indices.insert(indices.end(), t.begin(), t.end());
  const size_t bound = meshopt_buildMeshletsBound(indices.size(), max_vertices, max_triangles);
  std::vector<meshopt_Meshlet> out(bound);
  std::vector<unsigned int> vertices(bound * max_vertices);
  std::vector<unsigned char> triangles(bound * max_triangles * 3);
  const size_t count = meshopt_buildMeshlets(out.data(), vertices.data(), triangles.data(), indices.data(),
                                             indices.size(), positions.data(), mesh.positions.size(),
                                             3 * sizeof(float), max_vertices, max_triangles, 0.0f);
  Summary s;
  s.clusters = count;
  for (size_t i = 0; i < count; ++i) {
    const meshopt_Meshlet& m = out[i];
    s.triangles += m.triangle_count;
    s.vertices += m.vertex_count;
    // three local indices a triangle, each of the bits that name its vertices
    s.index_bits += 3.0 * m.triangle_count * qbvh16::cluster_index_width_for(m.vertex_count);
    Box box;
    for (uint32_t k = 0; k < m.vertex_count; ++k) box.add(mesh.positions[vertices[m.vertex_offset + k]].data());
    s.box_area += box.area();
  }
  return s;
}

// Clusters merged over subtrees of at most `limit` triangles (see the top): bytes a triangle
// of the leaves (vertex and index streams, cluster headers, per-group references).
nlohmann::json merged(const qbvh16::Scene& scene, uint64_t limit) {
  using namespace qbvh16;
  const SceneView& v = scene.view();
  const uint32_t nodes = uint32_t(v.node_pair_count);
  auto inner_children = [&](uint32_t n, auto visit) {
    const WideNodeQ8& node = v.wide_nodes[n];
    uint32_t next = node.child_base;
    for (uint32_t c = 0; c < kWideNodeWidth; ++c)
      if (node.inner_mask >> c & 1) visit(next++);
  };
  // Triangles below each node (children are stored after their parents).
  std::vector<uint64_t> below(nodes, 0);
  for (uint32_t n = nodes; n-- > 0;) {
    const uint32_t g = v.wide_nodes[n].group;
    if (g != kInvalidId) {
      const ClusterDecode c = open_cluster(v, g);
      for (uint32_t j = 0; j < v.leaf_begin[g + 1] - v.leaf_begin[g]; ++j) below[n] += is_lone_cluster_quad(c, j) ? 1 : 2;
    }
    inner_children(n, [&](uint32_t child) { below[n] += below[child]; });
  }
  double bits = 0;
  uint64_t clusters = 0, groups = 0, vertices = 0;
  std::vector<std::array<int32_t, 3>> points;
  std::vector<uint32_t> members;
  // One cluster of the groups in `member`: its points, step, widths and indices.
  auto emit = [&]() {
    if (members.empty()) return;
    points.clear();
    uint32_t shift = kMaxLatticeShift;
    uint64_t quads = 0;
    for (uint32_t g : members) {
      const ClusterDecode c = open_cluster(v, g);
      shift = std::min(shift, c.shift);
      const uint32_t count = v.leaf_begin[g + 1] - v.leaf_begin[g];
      quads += count;
      for (uint32_t j = 0; j < count; ++j)
        for (uint32_t k = 0; k < 4; ++k) {
          std::array<int32_t, 3> n;
          cluster_lattice_point(c, cluster_corner_index(c, j, k), n.data());
          points.push_back(n);
        }
    }
    std::sort(points.begin(), points.end());
    points.erase(std::unique(points.begin(), points.end()), points.end());
    uint32_t stride = 0;
    for (int a = 0; a < 3; ++a) {
      int32_t lo = points[0][a], hi = lo;
      for (const auto& p : points) lo = std::min(lo, p[a]), hi = std::max(hi, p[a]);
      stride += bit_length(uint32_t(hi - lo) >> shift);  // decode.h
    }
    const uint32_t index_width = cluster_index_width_for(uint32_t(points.size()));
    // Today's layout (limit 0) needs no references: its clusters are the groups.
    const double references = limit == 0 ? 0.0 : 8 * 8.0 * double(members.size());
    bits += double(points.size()) * stride + 4.0 * double(quads) * index_width + 8 * 16.0 + references;
    vertices += points.size();
    groups += members.size();
    ++clusters;
    members.clear();
  };
  // Top down: a subtree of at most `limit` triangles is one cluster; above, a node's own group
  // is one.
  auto gather = [&](uint32_t n, auto&& self) -> void {
    if (v.wide_nodes[n].group != kInvalidId) members.push_back(v.wide_nodes[n].group);
    inner_children(n, [&](uint32_t child) { self(child, self); });
  };
  auto walk = [&](uint32_t n, auto&& self) -> void {
    if (below[n] <= limit) {
      gather(n, gather);
      emit();
      return;
    }
    if (v.wide_nodes[n].group != kInvalidId) {
      members.push_back(v.wide_nodes[n].group);
      emit();
    }
    inner_children(n, [&](uint32_t child) { self(child, self); });
  };
  walk(0, walk);
  const double t = double(std::max<uint64_t>(1, scene.header().triangle_count));
  return {{"limit_triangles", limit},
          {"clusters", clusters},
          {"groups", groups},
          {"triangles_per_cluster", t / double(std::max<uint64_t>(1, clusters))},
          {"vertices_per_triangle", double(vertices) / t},
          {"leaf_bytes_per_triangle", bits / 8 / t}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Clusters of qbvh16 against meshoptimizer's meshlets"};
  std::vector<std::string> meshes;
  unsigned leaf_size = 0;
  app.add_option("meshes", meshes, "source meshes")->required();
  app.add_option("--leaf-size", leaf_size, "qbvh16's --leaf-size (0: its default)");
  CLI11_PARSE(app, argc, argv);
  for (const std::string& path : meshes) {
    try {
      const qbvh16::compiler::SourceMesh mesh = qbvh16::compiler::import_mesh(path);
      qbvh16::compiler::CompileOptions o;
      o.leaves = qbvh16::compiler::LeafLayout::Clusters;
      if (leaf_size) o.leaf_size = leaf_size;
      qbvh16::compiler::CompileStats stats;
      const std::vector<uint8_t> bytes = qbvh16::compiler::compile_mesh(mesh, o, &stats);
      const qbvh16::Scene scene = qbvh16::Scene::from_bytes(bytes.data(), bytes.size(), path);
      Box all;
      for (const auto& p : mesh.positions) all.add(p.data());
      double bits_per_vertex = 0;
      const Summary a = ours(scene, bits_per_vertex);
      nlohmann::json j;
      j["mesh"] = path;
      j["triangles"] = mesh.triangles.size();
      j["bits_per_vertex"] = bits_per_vertex;
      j["file_bytes_per_triangle"] = double(bytes.size()) / double(mesh.triangles.size());
      j["qbvh16"] = a.json(all.area(), bits_per_vertex);
      // At our mean cluster size (meshoptimizer 0.18: at most 512 triangles, 255 vertices, and
      // triangle counts in multiples of 4), and at its usual 64 vertices / 124 triangles.
      const double mean = double(a.triangles) / double(std::max<uint64_t>(1, a.clusters));
      const size_t max_triangles = std::clamp<size_t>(size_t(std::lround(mean / 4)) * 4, 4, 512);
      j["meshopt_same_size"] = meshlets(mesh, 255, max_triangles).json(all.area(), bits_per_vertex);
      j["meshopt_same_size"]["max_triangles"] = max_triangles;
      j["meshopt_64_124"] = meshlets(mesh, 64, 124).json(all.area(), bits_per_vertex);
      // Today's leaves in the same terms (limit 0: a cluster a group), then merged ones.
      for (const uint64_t limit : {0, 96, 192, 384, 768}) j["merged"].push_back(merged(scene, limit));
      std::printf("%s\n", j.dump().c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s: %s\n", path.c_str(), e.what());
      return 1;
    }
  }
  return 0;
}
