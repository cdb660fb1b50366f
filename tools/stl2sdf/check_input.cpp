#include "tools/stl2sdf/check_input.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <utility>
#include <vector>

#include "libcommon/errors.hpp"
#include "libcommon/union_find.hpp"

namespace lm {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Segment = Kernel::Segment_3;
using CgalTriangle = Kernel::Triangle_3;
using TriangleIndices = std::array<std::uint32_t, 3>;


// Both orientations of an edge map to one key: smaller index in the high half.
inline std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t{a} << 32) | b;
}

inline bool has_repeated_index(const TriangleIndices& t) {
  return t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
}

// One side of one triangle. Sorting these by key brings the uses of each edge together:
// a flat sort of 3 records per triangle beats a node-based hash map several times over
// at 200k triangles, and the order (hence union-find roots) is deterministic.
struct EdgeUse {
  std::uint64_t key;       // edge_key() of the side
  std::uint32_t triangle;  // the triangle it is a side of
  bool ascending;          // traversed from the smaller vertex index to the larger
  bool operator<(const EdgeUse& o) const {
    return key < o.key || (key == o.key && triangle < o.triangle);
  }
};

// The edge pass: edge uses, components (through shared edges), orientation, and the
// open-edge graph's cycle rank.
void count_edges(const std::vector<TriangleIndices>& triangles, std::size_t vertex_count,
                 CheckInputReport& report) {
  std::vector<EdgeUse> uses;
  uses.reserve(triangles.size() * 3);
  for (std::uint32_t t = 0; t < triangles.size(); ++t) {
    const TriangleIndices& tri = triangles[t];
    if (has_repeated_index(tri)) continue;  // has no proper edges (header: definitions)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t from = tri[k], to = tri[(k + 1) % 3];
      uses.push_back({edge_key(from, to), t, from < to});
    }
  }
  std::sort(uses.begin(), uses.end());

  UnionFind triangle_groups(triangles.size());
  // Loops of open edges as the cycle rank E - V + C: unlike counting connected pieces,
  // it still sees two loops where boundaries touch at a vertex.
  UnionFind boundary(vertex_count);
  std::uint64_t boundary_merges = 0;
  for (std::size_t first = 0, last = 0; first < uses.size(); first = last) {
    while (last < uses.size() && uses[last].key == uses[first].key) ++last;
    ++report.edges;
    for (std::size_t i = first + 1; i < last; ++i) {
      triangle_groups.unite(uses[first].triangle, uses[i].triangle);
    }
    const std::size_t count = last - first;
    if (count == 1) {
      ++report.open_edges;
      const std::uint64_t key = uses[first].key;
      const auto a = static_cast<std::uint32_t>(key >> 32), b = static_cast<std::uint32_t>(key);
      if (boundary.unite(a, b)) ++boundary_merges;
    } else if (count == 2) {
      if (uses[first].ascending == uses[first + 1].ascending) ++report.inconsistent_edges;
    } else {
      ++report.nonmanifold_edges;
    }
  }
  // Over the boundary vertices, connected pieces C = V - merges, so E - V + C = E - merges.
  report.open_loops = report.open_edges - boundary_merges;

  // A triangle with a repeated index joins nothing, so it is a component of its own.
  for (std::uint32_t t = 0; t < triangles.size(); ++t) {
    if (triangle_groups.find(t) == t) ++report.components;
  }
}

// A vertex is non-manifold when its triangles, joined through the edges they share at
// it, fall into more than one group. Groups are found per vertex on a CSR of the
// (other corner, triangle) pairs around it, so the work is linear in the corner count.
void count_nonmanifold_vertices(const std::vector<TriangleIndices>& triangles,
                                std::size_t vertex_count, CheckInputReport& report) {
  std::vector<std::uint64_t> offsets(vertex_count + 1, 0);
  for (const TriangleIndices& tri : triangles) {
    if (has_repeated_index(tri)) continue;
    for (std::uint32_t v : tri) offsets[v + 1] += 2;
  }
  std::partial_sum(offsets.begin(), offsets.end(), offsets.begin());

  struct Neighbour {
    std::uint32_t other;     // the far end of an edge at this vertex
    std::uint32_t triangle;  // the triangle that uses that edge
  };
  std::vector<Neighbour> around(offsets.back());
  std::vector<std::uint64_t> fill(offsets.begin(), offsets.end() - 1);
  for (std::uint32_t t = 0; t < triangles.size(); ++t) {
    const TriangleIndices& tri = triangles[t];
    if (has_repeated_index(tri)) continue;
    for (int k = 0; k < 3; ++k) {
      around[fill[tri[k]]++] = {tri[(k + 1) % 3], t};
      around[fill[tri[k]]++] = {tri[(k + 2) % 3], t};
    }
  }

  std::vector<std::uint32_t> local_triangles, local_parent;
  auto local_find = [&](std::uint32_t x) {
    while (local_parent[x] != x) x = local_parent[x] = local_parent[local_parent[x]];
    return x;
  };
  auto local_index = [&](std::uint32_t triangle) {
    return static_cast<std::uint32_t>(
        std::lower_bound(local_triangles.begin(), local_triangles.end(), triangle) -
        local_triangles.begin());
  };
  for (std::size_t v = 0; v < vertex_count; ++v) {
    auto first = around.begin() + static_cast<std::ptrdiff_t>(offsets[v]);
    auto last = around.begin() + static_cast<std::ptrdiff_t>(offsets[v + 1]);
    if (last - first <= 4) continue;  // one or two triangles: at most two fans, checked below
    local_triangles.clear();
    for (auto it = first; it != last; ++it) local_triangles.push_back(it->triangle);
    std::sort(local_triangles.begin(), local_triangles.end());
    local_triangles.erase(std::unique(local_triangles.begin(), local_triangles.end()),
                          local_triangles.end());
    local_parent.resize(local_triangles.size());
    std::iota(local_parent.begin(), local_parent.end(), 0u);
    std::sort(first, last, [](const Neighbour& a, const Neighbour& b) {
      return a.other < b.other || (a.other == b.other && a.triangle < b.triangle);
    });
    std::size_t groups = local_triangles.size();
    for (auto it = first; it + 1 < last; ++it) {
      if (it->other != (it + 1)->other) continue;
      const std::uint32_t a = local_find(local_index(it->triangle));
      const std::uint32_t b = local_find(local_index((it + 1)->triangle));
      if (a != b) local_parent[std::max(a, b)] = std::min(a, b), --groups;
    }
    if (groups > 1) ++report.nonmanifold_vertices;
  }
  // Vertices with exactly two triangles (skipped above): two fans unless they share an edge.
  for (std::size_t v = 0; v < vertex_count; ++v) {
    if (offsets[v + 1] - offsets[v] != 4) continue;
    const Neighbour* n = &around[offsets[v]];
    const bool share_edge = n[0].other == n[2].other || n[0].other == n[3].other ||
                            n[1].other == n[2].other || n[1].other == n[3].other;
    if (!share_edge) ++report.nonmanifold_vertices;
  }
}

void count_duplicates(const std::vector<TriangleIndices>& triangles, CheckInputReport& report) {
  std::vector<TriangleIndices> sorted_sets(triangles);
  for (TriangleIndices& tri : sorted_sets) std::sort(tri.begin(), tri.end());
  std::sort(sorted_sets.begin(), sorted_sets.end());
  for (std::size_t i = 1; i < sorted_sets.size(); ++i) {
    if (sorted_sets[i] == sorted_sets[i - 1]) ++report.duplicate_triangles;
  }
}

// Whether non-degenerate triangles A and B meet anywhere but in what they share by
// index. The same case analysis as CGAL's Polygon_mesh_processing::self_intersections,
// applied to indices rather than to halfedge connectivity, so it works on a soup.
bool triangles_intersect(const std::vector<Point>& points, const TriangleIndices& a,
                         const TriangleIndices& b) {
  int shared = 0, shared_in_a[3], shared_in_b[3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (a[i] == b[j]) shared_in_a[shared] = i, shared_in_b[shared] = j, ++shared;
    }
  }
  if (shared == 3) return true;  // the same triangle twice: they overlap entirely
  if (shared == 2) {
    // Two planes through the shared edge meet only in its line, so only a coplanar fold
    // (the opposite corners on the same side of the edge) overlaps beyond the edge.
    const int apex_a = 3 - shared_in_a[0] - shared_in_a[1];
    const int apex_b = 3 - shared_in_b[0] - shared_in_b[1];
    const Point& p = points[a[shared_in_a[0]]];
    const Point& q = points[a[shared_in_a[1]]];
    const Point& r = points[a[apex_a]];
    const Point& s = points[b[apex_b]];
    return CGAL::coplanar(p, q, r, s) && CGAL::coplanar_orientation(p, q, r, s) == CGAL::POSITIVE;
  }
  const CgalTriangle triangle_a(points[a[0]], points[a[1]], points[a[2]]);
  const CgalTriangle triangle_b(points[b[0]], points[b[1]], points[b[2]]);
  if (shared == 1) {
    // The intersection is convex and holds the shared corner; it reaches further exactly
    // when one triangle's side opposite that corner meets the other triangle.
    const int i = shared_in_a[0], j = shared_in_b[0];
    const Segment far_side_a(points[a[(i + 1) % 3]], points[a[(i + 2) % 3]]);
    const Segment far_side_b(points[b[(j + 1) % 3]], points[b[(j + 2) % 3]]);
    return CGAL::do_intersect(triangle_a, far_side_b) || CGAL::do_intersect(triangle_b, far_side_a);
  }
  return CGAL::do_intersect(triangle_a, triangle_b);
}

// Degenerate triangles (counted here, skipped by the pair test) and self-intersecting
// pairs. Box intersection runs sequentially and hands candidate pairs over in batches,
// which TBB tests in parallel: the count is a sum, so it is the same for any schedule.
void count_geometric_defects(const Surface& surface, const std::vector<TriangleIndices>& triangles,
                             CheckInputReport& report) {
  std::vector<Point> points;
  points.reserve(surface.vertices.size());
  for (const auto& v : surface.vertices) points.emplace_back(v[0], v[1], v[2]);

  // Box ids come from box addresses, so boxes stay put and the algorithm sorts pointers.
  using Box =
      CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::uint32_t,
                                                CGAL::Box_intersection_d::ID_FROM_BOX_ADDRESS>;
  std::vector<Box> boxes;
  boxes.reserve(triangles.size());
  for (std::uint32_t t = 0; t < triangles.size(); ++t) {
    const TriangleIndices& tri = triangles[t];
    const Point &p = points[tri[0]], &q = points[tri[1]], &r = points[tri[2]];
    if (has_repeated_index(tri) || CGAL::collinear(p, q, r)) {
      ++report.degenerate_triangles;
      continue;
    }
    boxes.emplace_back(p.bbox() + q.bbox() + r.bbox(), t);
  }
  std::vector<const Box*> box_pointers;
  box_pointers.reserve(boxes.size());
  for (const Box& box : boxes) box_pointers.push_back(&box);

  using Candidate = std::pair<std::uint32_t, std::uint32_t>;
  constexpr std::size_t kBatch = std::size_t{1} << 20;  // bounds memory on overlapping soups
  std::vector<Candidate> batch;
  batch.reserve(kBatch);
  std::uint64_t intersecting = 0;
  auto test_batch = [&] {
    intersecting += tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, batch.size(), 4096), std::uint64_t{0},
        [&](const tbb::blocked_range<std::size_t>& range, std::uint64_t found) {
          for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const TriangleIndices& a = triangles[batch[i].first];
            const TriangleIndices& b = triangles[batch[i].second];
            if (triangles_intersect(points, a, b)) ++found;
          }
          return found;
        },
        [](std::uint64_t x, std::uint64_t y) { return x + y; });
    batch.clear();
  };
  auto collect = [&](const Box* a, const Box* b) {
    batch.emplace_back(a->info(), b->info());
    if (batch.size() == kBatch) test_batch();
  };
  // Closed boxes: triangles that only touch still get tested.
  CGAL::box_self_intersection_d<CGAL::Sequential_tag>(box_pointers.begin(), box_pointers.end(),
                                                      collect, std::ptrdiff_t{2000},
                                                      CGAL::Box_intersection_d::CLOSED);
  test_batch();
  report.self_intersecting_pairs = intersecting;
}

// The triangles with every vertex replaced by the first vertex at the same position.
// OBJ files repeat positions along patch seams; without this every seam would read as
// two open boundaries touching everywhere.
std::vector<TriangleIndices> welded_triangles(const Surface& surface, CheckInputReport& report) {
  // Sorting indices by position puts equal positions next to each other; == on doubles
  // (through std::array's <) treats -0.0 and +0.0 as one position, as a weld should.
  const auto& positions = surface.vertices;
  std::vector<std::uint32_t> by_position(positions.size());
  std::iota(by_position.begin(), by_position.end(), 0u);
  std::sort(by_position.begin(), by_position.end(), [&](std::uint32_t a, std::uint32_t b) {
    return positions[a] < positions[b] || (positions[a] == positions[b] && a < b);
  });
  std::vector<std::uint32_t> canonical(positions.size());
  for (std::size_t i = 0; i < by_position.size(); ++i) {
    const std::uint32_t v = by_position[i];
    const bool repeats = i > 0 && positions[by_position[i - 1]] == positions[v];
    canonical[v] = repeats ? canonical[by_position[i - 1]] : v;  // the run's smallest index
    if (repeats) ++report.coincident_vertices;
  }
  std::vector<TriangleIndices> triangles(surface.triangles);
  for (TriangleIndices& tri : triangles) {
    for (std::uint32_t& v : tri) v = canonical[v];
  }
  return triangles;
}

}  // namespace

CheckInputReport check_input(const Surface& surface, const std::string& source) {
  CheckInputReport report;
  report.source = source;
  report.vertices = surface.vertices.size();
  report.triangles = surface.triangles.size();
  // Every later pass indexes vertices directly, so a bad index must stop us first.
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    for (std::uint32_t v : surface.triangles[t]) {
      if (v >= surface.vertices.size()) {
        throw BadInputError(source + ": triangle " + std::to_string(t) + " uses vertex " +
                            std::to_string(v) + " but there are only " +
                            std::to_string(surface.vertices.size()) +
                            " vertices; fix the file's vertex indices");
      }
    }
  }
  const std::vector<TriangleIndices> triangles = welded_triangles(surface, report);
  count_edges(triangles, surface.vertices.size(), report);
  count_nonmanifold_vertices(triangles, surface.vertices.size(), report);
  count_duplicates(triangles, report);
  count_geometric_defects(surface, triangles, report);
  return report;
}

std::string CheckInputReport::to_json() const {
  nlohmann::ordered_json j;  // ordered: the keys come out in field order, stable for diffs
  j["source"] = source;
  j["vertices"] = vertices;
  j["triangles"] = triangles;
  j["coincident_vertices"] = coincident_vertices;
  j["edges"] = edges;
  j["components"] = components;
  j["open_edges"] = open_edges;
  j["nonmanifold_edges"] = nonmanifold_edges;
  j["inconsistent_edges"] = inconsistent_edges;
  j["open_loops"] = open_loops;
  j["nonmanifold_vertices"] = nonmanifold_vertices;
  j["degenerate_triangles"] = degenerate_triangles;
  j["duplicate_triangles"] = duplicate_triangles;
  j["self_intersecting_pairs"] = self_intersecting_pairs;
  j["closed"] = closed();
  return j.dump();
}

std::string CheckInputReport::summary() const {
  std::ostringstream line;
  line << source << ": " << triangles << " triangles in " << components << " components; "
       << open_edges << " open edges";
  if (open_loops != 0) line << " (" << open_loops << " loops)";
  line << ", " << nonmanifold_edges << " non-manifold edges";
  if (nonmanifold_vertices != 0) line << ", " << nonmanifold_vertices << " non-manifold vertices";
  if (inconsistent_edges != 0)
    line << ", " << inconsistent_edges << " inconsistently oriented edges";
  line << ", " << degenerate_triangles << " degenerate, " << duplicate_triangles << " duplicate, "
       << self_intersecting_pairs << " self-intersecting pairs";
  return line.str();
}

}  // namespace lm
