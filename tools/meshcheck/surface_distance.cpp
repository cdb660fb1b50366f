// surface_distance.cpp — the two-sided wall/surface distance of surface_distance.hpp.
//
// Both directions are nearest-point queries against a CGAL AABB tree of
// triangles. Simple_cartesian<double> is enough: a closest-point query only
// compares and constructs in doubles whatever the kernel, and the exact
// predicates of Epick would buy nothing here while compiling slower.
#include "tools/meshcheck/surface_distance.hpp"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <array>
#include <cstddef>
#include <limits>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "libcommon/errors.hpp"

namespace lm {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using TriangleIterator = std::vector<Triangle>::const_iterator;
// CGAL 5.5 names these AABB_traits and AABB_triangle_primitive (6.0 adds the _3 names).
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, CGAL::AABB_triangle_primitive<Kernel, TriangleIterator>>>;
using V3 = std::array<double, 3>;

inline Point point(const V3& p) { return {p[0], p[1], p[2]}; }

// A point at T of the way from A to B.
inline V3 along(const V3& a, const V3& b, double t) {
  return {a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])};
}

// Both orientations of an edge give one key, so an edge shared by two faces
// (or triangles) is sampled once; the smaller index is the high half, which
// also fixes which end "1/4 of the way" starts from.
inline std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t{a} << 32) | b;
}
inline std::uint32_t edge_from(std::uint64_t key) { return std::uint32_t(key >> 32); }
inline std::uint32_t edge_to(std::uint64_t key) { return std::uint32_t(key & 0xffffffffu); }

std::vector<std::uint64_t> sorted_unique(std::vector<std::uint64_t> keys) {
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

// Triangles and the tree over them. The tree holds iterators into the vector,
// so the two live and die together and neither is copied.
class NearestTriangle {
 public:
  explicit NearestTriangle(std::vector<Triangle> triangles)
      : triangles_(std::move(triangles)), tree_(triangles_.begin(), triangles_.end()) {
    // Both are built lazily on the first query otherwise; building them here
    // leaves the queries read-only, so threads can share the tree.
    tree_.build();
    tree_.accelerate_distance_queries();
  }
  NearestTriangle(const NearestTriangle&) = delete;
  NearestTriangle& operator=(const NearestTriangle&) = delete;

  // Distance of every point to the nearest triangle. Each entry depends on its
  // point alone, so the result is the same for any number of threads.
  std::vector<double> distances(const std::vector<V3>& points) const {
    std::vector<double> result(points.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 1024),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t i = range.begin(); i != range.end(); ++i)
                          result[i] = std::sqrt(CGAL::to_double(tree_.squared_distance(point(points[i]))));
                      });
    return result;
  }

 private:
  std::vector<Triangle> triangles_;
  Tree tree_;
};

// The statistics of the distances below REACH, in sample order (a serial sum
// and a strict '>' for the max: the same figures and worst point every run).
DistanceFigures summarize(const std::vector<V3>& points, const std::vector<double>& distances, double reach) {
  DistanceFigures figures;
  std::vector<double> kept;
  kept.reserve(distances.size());
  double sum = 0;
  for (std::size_t i = 0; i < distances.size(); ++i) {
    if (!(distances[i] < reach)) continue;
    if (kept.empty() || distances[i] > figures.max) {
      figures.max = distances[i];
      figures.worst_point = points[i];
    }
    kept.push_back(distances[i]);
    sum += distances[i];
  }
  if (kept.empty()) return figures;
  figures.samples = kept.size();
  figures.mean = sum / double(kept.size());
  const std::size_t rank = std::size_t(std::floor(0.99 * double(kept.size() - 1)));
  std::nth_element(kept.begin(), kept.begin() + std::ptrdiff_t(rank), kept.end());
  figures.p99 = kept[rank];
  return figures;
}

// One line naming the boundary zones there are, so the message says what to retype.
std::string boundary_zones_text(const Mesh& mesh) {
  std::string text;
  for (const MeshZone& zone : mesh.zones) {
    if (zone.kind != ZoneKind::Boundary) continue;
    text += (text.empty() ? "" : ", ") + zone.name + " (" + zone.bc_type + ")";
  }
  return text.empty() ? "it has no boundary zones" : "its boundary zones: " + text;
}

// The boundary faces in zones of bc_type "wall", in face order.
std::vector<std::size_t> wall_faces(const Mesh& mesh) {
  std::unordered_map<std::int32_t, bool> is_wall;
  for (const MeshZone& zone : mesh.zones) is_wall[zone.id] = zone.kind == ZoneKind::Boundary && zone.bc_type == "wall";
  std::vector<std::size_t> faces;
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    if (mesh.face_neighbour[f] >= 0) continue;
    const auto zone = is_wall.find(mesh.face_zone[f]);
    if (zone != is_wall.end() && zone->second) faces.push_back(f);
  }
  return faces;
}

V3 face_centroid(const Mesh& mesh, std::size_t f) {
  V3 sum{0, 0, 0};
  const std::uint64_t first = mesh.face_offsets[f], last = mesh.face_offsets[f + 1];
  for (std::uint64_t i = first; i < last; ++i)
    for (int c = 0; c < 3; ++c) sum[c] += mesh.nodes[mesh.face_nodes[i]][c];
  const double count = double(last - first);
  return {sum[0] / count, sum[1] / count, sum[2] / count};
}

void check_mesh_indices(const Mesh& mesh) {
  if (mesh.face_offsets.empty() || mesh.face_offsets.back() != mesh.face_nodes.size() ||
      mesh.face_neighbour.size() != mesh.face_count() || mesh.face_zone.size() != mesh.face_count())
    throw InternalError("surface_distance: the mesh's face arrays do not fit together (mesh_problem() says why)");
  for (std::uint32_t node : mesh.face_nodes)
    if (node >= mesh.nodes.size())
      throw InternalError("surface_distance: a face uses node " + std::to_string(node) + " of " +
                          std::to_string(mesh.nodes.size()));
}

void check_surface_indices(const Surface& surface) {
  for (const auto& triangle : surface.triangles)
    for (std::uint32_t v : triangle)
      if (v >= surface.vertices.size())
        throw InternalError("surface_distance: a triangle uses vertex " + std::to_string(v) + " of " +
                            std::to_string(surface.vertices.size()));
}

}  // namespace

SurfaceDistance surface_distance(const Mesh& mesh, const Surface& surface, double reach, double feature_angle_deg) {
  check_mesh_indices(mesh);
  check_surface_indices(surface);
  const std::vector<std::size_t> walls = wall_faces(mesh);
  if (walls.empty())
    throw BadInputError("the mesh has no wall boundary faces to compare with the surface (" + boundary_zones_text(mesh) +
                        "); give the zones that lie on the surface the FLUENT type wall");
  if (surface.triangles.empty())
    throw BadInputError("the surface has no triangles to compare the mesh with; give a surface with at least one");

  // Wall samples: nodes, then edges, then centroids; a node or edge shared by
  // several wall faces once (see the header).
  std::vector<char> node_used(mesh.nodes.size(), 0);
  std::vector<std::uint64_t> wall_edges;
  std::vector<V3> centroids;
  std::vector<Triangle> wall_fan;
  centroids.reserve(walls.size());
  for (std::size_t f : walls) {
    const std::uint64_t first = mesh.face_offsets[f], last = mesh.face_offsets[f + 1];
    const V3 centroid = face_centroid(mesh, f);
    centroids.push_back(centroid);
    for (std::uint64_t i = first; i < last; ++i) {
      const std::uint32_t a = mesh.face_nodes[i], b = mesh.face_nodes[i + 1 < last ? i + 1 : first];
      node_used[a] = 1;
      // A repeated node has no edge between its copies, but the fan triangle
      // is kept: degenerate triangles are measured as the segments they are.
      if (a != b) wall_edges.push_back(edge_key(a, b));
      wall_fan.push_back({point(mesh.nodes[a]), point(mesh.nodes[b]), point(centroid)});
    }
  }
  wall_edges = sorted_unique(std::move(wall_edges));
  std::vector<V3> mesh_points;
  mesh_points.reserve(mesh.nodes.size() + 3 * wall_edges.size() + centroids.size());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    if (node_used[n]) mesh_points.push_back(mesh.nodes[n]);
  for (std::uint64_t key : wall_edges) {
    const V3 &a = mesh.nodes[edge_from(key)], &b = mesh.nodes[edge_to(key)];
    mesh_points.push_back(along(a, b, 0.5));
    mesh_points.push_back(along(a, b, 0.25));
    mesh_points.push_back(along(a, b, 0.75));
  }
  mesh_points.insert(mesh_points.end(), centroids.begin(), centroids.end());

  // Each triangle side as (edge, triangle, whether it runs from the lower
  // index to the higher), grouped by edge: the surface's edges in key order,
  // and the pairs of triangles the feature edges are found from.
  struct Side {
    std::uint64_t edge;
    std::uint32_t triangle;
    bool forward;
    bool operator<(const Side& o) const { return edge != o.edge ? edge < o.edge : triangle < o.triangle; }
  };
  std::vector<Side> sides;
  sides.reserve(3 * surface.triangles.size());
  for (std::size_t t = 0; t < surface.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = surface.triangles[t][k], b = surface.triangles[t][(k + 1) % 3];
      if (a != b) sides.push_back({edge_key(a, b), std::uint32_t(t), a < b});
    }
  std::sort(sides.begin(), sides.end());

  // Surface samples: vertices in index order, then edge midpoints.
  std::vector<char> vertex_used(surface.vertices.size(), 0);
  std::vector<Triangle> surface_triangles;
  surface_triangles.reserve(surface.triangles.size());
  for (const auto& t : surface.triangles) {
    surface_triangles.push_back({point(surface.vertices[t[0]]), point(surface.vertices[t[1]]), point(surface.vertices[t[2]])});
    for (std::uint32_t v : t) vertex_used[v] = 1;
  }
  std::vector<V3> surface_points;
  surface_points.reserve(surface.vertices.size() + sides.size() / 2);
  for (std::size_t v = 0; v < surface.vertices.size(); ++v)
    if (vertex_used[v]) surface_points.push_back(surface.vertices[v]);
  for (std::size_t i = 0; i < sides.size(); ++i)
    if (i == 0 || sides[i].edge != sides[i - 1].edge)
      surface_points.push_back(along(surface.vertices[edge_from(sides[i].edge)], surface.vertices[edge_to(sides[i].edge)], 0.5));

  // Feature edges.
  const auto normal_of = [&](std::uint32_t t) {
    const V3 &p = surface.vertices[surface.triangles[t][0]], &q = surface.vertices[surface.triangles[t][1]],
             &r = surface.vertices[surface.triangles[t][2]];
    const V3 u{q[0] - p[0], q[1] - p[1], q[2] - p[2]}, v{r[0] - p[0], r[1] - p[1], r[2] - p[2]};
    return V3{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  };
  const double feature_cos = std::cos(feature_angle_deg * 3.14159265358979323846 / 180);
  std::vector<V3> edge_points;
  std::uint64_t feature_edges = 0;
  for (std::size_t i = 0; i < sides.size();) {
    std::size_t j = i;
    while (j < sides.size() && sides[j].edge == sides[i].edge) ++j;
    if (j - i == 2) {
      const V3 n1 = normal_of(sides[i].triangle);
      V3 n2 = normal_of(sides[i + 1].triangle);
      // Consistent neighbours run along their shared edge in opposite directions.
      if (sides[i].forward == sides[i + 1].forward) n2 = {-n2[0], -n2[1], -n2[2]};
      const double l1 = std::sqrt(n1[0] * n1[0] + n1[1] * n1[1] + n1[2] * n1[2]);
      const double l2 = std::sqrt(n2[0] * n2[0] + n2[1] * n2[1] + n2[2] * n2[2]);
      const double c = (n1[0] * n2[0] + n1[1] * n2[1] + n1[2] * n2[2]) / (l1 * l2);
      if (l1 > 0 && l2 > 0 && c < feature_cos) {
        ++feature_edges;
        const V3 &a = surface.vertices[edge_from(sides[i].edge)], &b = surface.vertices[edge_to(sides[i].edge)];
        for (double t : {0.1, 0.3, 0.5, 0.7, 0.9}) edge_points.push_back(along(a, b, t));
      }
    }
    i = j;
  }

  const double no_limit = std::numeric_limits<double>::infinity();
  SurfaceDistance result;
  result.wall_faces = walls.size();
  result.feature_edges = feature_edges;
  {
    const NearestTriangle nearest_surface(std::move(surface_triangles));
    result.wall_to_surface = summarize(mesh_points, nearest_surface.distances(mesh_points), no_limit);
  }
  {
    const NearestTriangle nearest_wall(std::move(wall_fan));
    const std::vector<double> surface_distances = nearest_wall.distances(surface_points);
    result.surface_to_wall = summarize(surface_points, surface_distances, reach);
    // The vertices are the first samples, in index order.
    result.vertex_distance.assign(surface.vertices.size(), std::numeric_limits<double>::quiet_NaN());
    for (std::size_t v = 0, i = 0; v < surface.vertices.size(); ++v)
      if (vertex_used[v]) result.vertex_distance[v] = surface_distances[i++];
    result.sharp_edges_to_wall = summarize(edge_points, nearest_wall.distances(edge_points), reach);
  }
  return result;
}

}  // namespace lm
