// self_intersection.cpp — boundary_crossings() (self_intersection.hpp) with
// CGAL's box intersection and exact triangle-triangle predicates.
#include "tools/meshcheck/self_intersection.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <utility>

namespace lm {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::size_t>;

// How many triangles split_polygon() makes of a polygon of CORNERS corners.
std::size_t triangles_of(std::size_t corners) { return corners == 3 ? 1 : corners; }

// POLYGON as triangles: itself when it is one, else a fan from its corners'
// mean (as OpenFOAM splits a face to measure it), appended to OUT.
template <class Corner>
void split_polygon(std::size_t corners, const Corner& corner, std::vector<Triangle>& out) {
  const auto point = [&](std::size_t k) {
    const auto& p = corner(k);
    return Point(p[0], p[1], p[2]);
  };
  if (triangles_of(corners) == 1) {
    out.emplace_back(point(0), point(1), point(2));
    return;
  }
  std::array<double, 3> m{0, 0, 0};
  for (std::size_t k = 0; k < corners; ++k)
    for (int a = 0; a < 3; ++a) m[a] += corner(k)[a];
  for (double& x : m) x /= double(corners);
  const Point centre(m[0], m[1], m[2]);
  for (std::size_t k = 0; k < corners; ++k) out.emplace_back(centre, point(k), point(k + 1 < corners ? k + 1 : 0));
}

// Whether polygons P and Q of SET have a node in common (their node lists are
// short: compared pairwise).
bool share_a_node(const PolygonSet& set, std::uint64_t p, std::uint64_t q) {
  for (std::uint64_t i = set.offsets[p]; i < set.offsets[p + 1]; ++i)
    for (std::uint64_t j = set.offsets[q]; j < set.offsets[q + 1]; ++j)
      if (set.nodes[i] == set.nodes[j]) return true;
  return false;
}

// The box of polygon P of SET.
CGAL::Bbox_3 polygon_box(const PolygonSet& set, std::uint64_t p) {
  CGAL::Bbox_3 box;
  for (std::uint64_t k = set.offsets[p]; k < set.offsets[p + 1]; ++k) {
    const std::array<double, 3>& x = set.points[set.nodes[k]];
    box += CGAL::Bbox_3(x[0], x[1], x[2], x[0], x[1], x[2]);
  }
  return box;
}

// Corner K of polygon P of SET, for split_polygon().
auto corners_of(const PolygonSet& set, std::uint64_t p) {
  return [&set, b = set.offsets[p]](std::size_t k) -> const std::array<double, 3>& { return set.points[set.nodes[b + k]]; };
}

// Whether a triangle of TA meets one of TB (exactly; boxes first).
bool triangles_meet(const std::vector<Triangle>& ta, const std::vector<Triangle>& tb) {
  CGAL::Bbox_3 box_b;
  for (const Triangle& t : tb) box_b += t.bbox();
  for (const Triangle& s : ta) {
    if (!CGAL::do_overlap(s.bbox(), box_b)) continue;
    for (const Triangle& t : tb)
      if (CGAL::do_overlap(s.bbox(), t.bbox()) && CGAL::do_intersect(s, t)) return true;
  }
  return false;
}

}  // namespace

bool polygons_cross(const std::vector<std::array<double, 3>>& a, const std::vector<std::array<double, 3>>& b) {
  std::vector<Triangle> ta, tb;
  split_polygon(a.size(), [&](std::size_t k) -> const std::array<double, 3>& { return a[k]; }, ta);
  split_polygon(b.size(), [&](std::size_t k) -> const std::array<double, 3>& { return b[k]; }, tb);
  return triangles_meet(ta, tb);
}

bool move_crosses_anew(const PolygonSet& set, std::uint32_t moved, const std::array<double, 3>& before,
                       const std::vector<std::uint64_t>& own, const std::vector<std::uint64_t>& near) {
  const auto corners = [&](std::uint64_t p, const std::array<double, 3>* at) {
    std::vector<std::array<double, 3>> c;
    for (std::uint64_t k = set.offsets[p]; k < set.offsets[p + 1]; ++k)
      c.push_back(at != nullptr && set.nodes[k] == moved ? *at : set.points[set.nodes[k]]);
    return c;
  };
  for (std::uint64_t p : own) {
    const std::vector<std::array<double, 3>> now = corners(p, nullptr);
    std::vector<std::array<double, 3>> earlier;
    for (std::uint64_t q : near) {
      if (q == p || share_a_node(set, p, q)) continue;
      const std::vector<std::array<double, 3>> other = corners(q, nullptr);
      if (!polygons_cross(now, other)) continue;
      if (earlier.empty()) earlier = corners(p, &before);
      if (!polygons_cross(earlier, other)) return true;
    }
  }
  return false;
}

std::vector<std::pair<std::uint64_t, std::uint64_t>> crossing_polygons(const PolygonSet& set,
                                                                        const std::vector<std::uint64_t>& subset,
                                                                        const std::vector<std::uint64_t>* touching) {
  // Box against box per polygon first (a quarter of the boxes a quad's
  // triangles would make, and most pairs that meet are neighbours sharing a
  // node), then the triangles of each pair whose boxes meet: the same pairs
  // as comparing every triangle's box.
  std::vector<Box> all;
  all.reserve(subset.size());
  for (const std::uint64_t p : subset) all.emplace_back(polygon_box(set, p), p);
  std::vector<std::pair<std::uint64_t, std::uint64_t>> candidates;
  const auto candidate = [&](const Box& x, const Box& y) {
    std::uint64_t p = x.info(), q = y.info();
    if (p == q) return;
    if (p > q) std::swap(p, q);
    if (!share_a_node(set, p, q)) candidates.emplace_back(p, q);
  };
  if (touching == nullptr) {
    CGAL::box_self_intersection_d(all.begin(), all.end(), candidate);
  } else {
    // The touching polygons against all (pairs of two touching ones come twice).
    std::vector<Box> moved;
    for (const Box& x : all)
      if (std::binary_search(touching->begin(), touching->end(), std::uint64_t(x.info()))) moved.push_back(x);
    CGAL::box_intersection_d(moved.begin(), moved.end(), all.begin(), all.end(), candidate);
  }
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  std::vector<std::pair<std::uint64_t, std::uint64_t>> pairs;
  std::vector<Triangle> tp, tq;
  for (const auto& [p, q] : candidates) {
    tp.clear(), tq.clear();
    split_polygon(set.offsets[p + 1] - set.offsets[p], corners_of(set, p), tp);
    split_polygon(set.offsets[q + 1] - set.offsets[q], corners_of(set, q), tq);
    if (triangles_meet(tp, tq)) pairs.emplace_back(p, q);
  }
  return pairs;
}

bool cell_folded(const Mesh& mesh, FaceList faces) {
  const PolygonSet set{mesh.face_offsets.data(), mesh.face_nodes.data(), mesh.nodes.data()};
  // Per thread, so that callers in parallel loops allocate once.
  thread_local std::vector<CGAL::Bbox_3> boxes;
  thread_local std::vector<Triangle> tp, tq;
  boxes.clear();
  for (const std::uint32_t f : faces) boxes.push_back(polygon_box(set, f));
  for (std::size_t i = 0; i < faces.count; ++i)
    for (std::size_t j = i + 1; j < faces.count; ++j) {
      const std::uint32_t p = faces.first[i], q = faces.first[j];
      if (!CGAL::do_overlap(boxes[i], boxes[j]) || share_a_node(set, p, q)) continue;
      tp.clear(), tq.clear();
      split_polygon(set.offsets[p + 1] - set.offsets[p], corners_of(set, p), tp);
      split_polygon(set.offsets[q + 1] - set.offsets[q], corners_of(set, q), tq);
      if (triangles_meet(tp, tq)) return true;
    }
  return false;
}

FoldedCells folded_cells(const Mesh& mesh, const CellFaces& cf, std::size_t keep) {
  std::vector<std::uint8_t> folded(mesh.cell_count(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.cell_count(), 4096), [&](const auto& range) {
    for (std::size_t c = range.begin(); c != range.end(); ++c) folded[c] = cell_folded(mesh, cf.of(c));
  });
  FoldedCells out;
  for (std::size_t c = 0; c < folded.size(); ++c)
    if (folded[c] && out.cells++ < keep) out.first.push_back(c);
  return out;
}

BoundaryCrossings boundary_crossings(const Mesh& mesh, std::size_t keep) {
  BoundaryCrossings out;
  std::vector<std::uint64_t> boundary;
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    if (mesh.face_neighbour[f] >= 0) continue;
    boundary.push_back(f);
    const std::uint64_t corners = mesh.face_offsets[f + 1] - mesh.face_offsets[f];
    out.triangles += triangles_of(corners);
  }
  out.boundary_faces = boundary.size();
  const std::vector<std::pair<std::uint64_t, std::uint64_t>> pairs =
      crossing_polygons({mesh.face_offsets.data(), mesh.face_nodes.data(), mesh.nodes.data()}, boundary);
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
