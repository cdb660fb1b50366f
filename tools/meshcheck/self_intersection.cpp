// self_intersection.cpp — boundary_crossings() (self_intersection.hpp) with
// CGAL's box intersection and exact triangle-triangle predicates.
#include "tools/meshcheck/self_intersection.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

#include <algorithm>
#include <utility>

namespace lm {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::size_t>;

}  // namespace

BoundaryCrossings boundary_crossings(const Mesh& mesh, std::size_t keep) {
  BoundaryCrossings out;
  // Each boundary face as triangles: itself when it is one, else a fan from
  // its nodes' mean (as OpenFOAM splits a face to measure it).
  std::vector<Triangle> triangles;
  std::vector<std::uint64_t> face_of;  // per triangle
  std::vector<std::array<double, 3>> mean;
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    if (mesh.face_neighbour[f] >= 0) continue;
    ++out.boundary_faces;
    const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
    const auto node = [&](std::uint64_t k) {
      const auto& p = mesh.nodes[mesh.face_nodes[k]];
      return Point(p[0], p[1], p[2]);
    };
    if (e - b == 3) {
      triangles.emplace_back(node(b), node(b + 1), node(b + 2));
      face_of.push_back(f);
      continue;
    }
    std::array<double, 3> m{0, 0, 0};
    for (std::uint64_t k = b; k < e; ++k)
      for (int a = 0; a < 3; ++a) m[a] += mesh.nodes[mesh.face_nodes[k]][a];
    for (double& x : m) x /= double(e - b);
    const Point centre(m[0], m[1], m[2]);
    for (std::uint64_t k = b; k < e; ++k) {
      triangles.emplace_back(centre, node(k), node(k + 1 < e ? k + 1 : b));
      face_of.push_back(f);
    }
  }
  out.triangles = triangles.size();
  std::vector<Box> boxes;
  boxes.reserve(triangles.size());
  for (std::size_t t = 0; t < triangles.size(); ++t) boxes.emplace_back(triangles[t].bbox(), t);

  // Faces that share a node are left out (their node lists are short: compared pairwise).
  const auto share_a_node = [&](std::uint64_t f, std::uint64_t g) {
    for (std::uint64_t i = mesh.face_offsets[f]; i < mesh.face_offsets[f + 1]; ++i)
      for (std::uint64_t j = mesh.face_offsets[g]; j < mesh.face_offsets[g + 1]; ++j)
        if (mesh.face_nodes[i] == mesh.face_nodes[j]) return true;
    return false;
  };
  std::vector<std::pair<std::uint64_t, std::uint64_t>> pairs;
  CGAL::box_self_intersection_d(boxes.begin(), boxes.end(), [&](const Box& x, const Box& y) {
    std::uint64_t f = face_of[x.info()], g = face_of[y.info()];
    if (f == g) return;
    if (f > g) std::swap(f, g);
    if (share_a_node(f, g)) return;
    if (CGAL::do_intersect(triangles[x.info()], triangles[y.info()])) pairs.emplace_back(f, g);
  });
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  out.face_pairs = pairs.size();
  for (std::size_t i = 0; i < pairs.size() && i < keep; ++i) {
    BoundaryCrossings::Pair p{pairs[i].first, pairs[i].second, {0, 0, 0}};
    const std::uint64_t b = mesh.face_offsets[p.a], e = mesh.face_offsets[p.a + 1];
    for (std::uint64_t k = b; k < e; ++k)
      for (int a = 0; a < 3; ++a) p.at[a] += mesh.nodes[mesh.face_nodes[k]][a] / double(e - b);
    out.first.push_back(p);
  }
  return out;
}

}  // namespace lm
