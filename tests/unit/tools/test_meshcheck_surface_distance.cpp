// Tests of the wall/surface distance (tools/meshcheck/surface_distance.hpp): a
// cube meshed exactly measures 0 both ways; a shifted surface measures the
// shift; a corner the mesh cuts off shows as the surface vertex it lost; only
// wall faces are measured; REACH leaves out far surface parts; the figures do
// not depend on the thread count.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "formats/lmsh.hpp"
#include "formats/surface.hpp"
#include "libcommon/errors.hpp"
#include "tests/unit/tools/block_mesh.hpp"
#include "tools/meshcheck/surface_distance.hpp"

namespace lm {
namespace {

using V3 = std::array<double, 3>;
constexpr double kNoReach = std::numeric_limits<double>::infinity();

// The boundary of MESH as a triangle surface, each quad split along the
// diagonal from its first node: what an STL of the same shape holds.
Surface boundary_surface(const Mesh& mesh) {
  Surface s;
  s.vertices = mesh.nodes;
  s.zone_names = {"wall"};
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    if (mesh.face_neighbour[f] >= 0) continue;
    const std::uint64_t first = mesh.face_offsets[f], last = mesh.face_offsets[f + 1];
    for (std::uint64_t i = first + 1; i + 1 < last; ++i) {
      s.triangles.push_back({mesh.face_nodes[first], mesh.face_nodes[i], mesh.face_nodes[i + 1]});
      s.triangle_zone.push_back(0);
    }
  }
  return s;
}

// The unit cube [0,1]^3 as one hex, its six faces in the wall zone.
Mesh unit_cube() {
  Mesh m = test::block(1, 1, 1);
  EXPECT_EQ(mesh_problem(m), "");
  return m;
}

// The unit cube's surface with every vertex moved by MAP.
Surface cube_surface(const std::function<V3(const V3&)>& map) { return boundary_surface(test::block(1, 1, 1, map)); }

TEST(SurfaceDistance, CubeAgainstItselfIsZeroBothWays) {
  const SurfaceDistance d = surface_distance(unit_cube(), cube_surface({}), kNoReach);
  EXPECT_EQ(d.wall_faces, 6u);
  EXPECT_EQ(d.wall_to_surface.samples, 8u + 3u * 12u + 6u);  // nodes, 3 points on each edge, centroids: each once
  EXPECT_EQ(d.surface_to_wall.samples, 8u + 12u + 6u);    // vertices, cube edges and one diagonal per square
  EXPECT_LT(d.wall_to_surface.max, 1e-12);
  EXPECT_LT(d.surface_to_wall.max, 1e-12);
}

TEST(SurfaceDistance, ShiftedSurfaceMeasuresTheShift) {
  const SurfaceDistance d =
      surface_distance(unit_cube(), cube_surface([](const V3& p) { return V3{p[0] + 0.1, p[1], p[2]}; }), kNoReach);
  EXPECT_NEAR(d.wall_to_surface.max, 0.1, 1e-12);
  EXPECT_NEAR(d.surface_to_wall.max, 0.1, 1e-12);
  // 0.1 off: the 17 samples of the x = 0 face and the centroid of the x = 1
  // face (1/10 inside the shifted cube's x = 1.1 face); the other 32 lie on it.
  EXPECT_NEAR(d.wall_to_surface.mean, 18 * 0.1 / 50, 1e-12);
  EXPECT_NEAR(d.wall_to_surface.p99, 0.1, 1e-12);  // index floor(0.99 * 49) = 48 of 50 sorted
}

TEST(SurfaceDistance, CutCornerShowsAsTheLostSurfaceVertex) {
  const V3 corner{1.2, 1.2, 1.2};
  const Surface pulled = cube_surface([&](const V3& p) { return p == V3{1, 1, 1} ? corner : p; });
  const SurfaceDistance d = surface_distance(unit_cube(), pulled, kNoReach);
  // The mesh keeps the corner at (1,1,1): the surface vertex is that far from it.
  EXPECT_NEAR(d.surface_to_wall.max, std::sqrt(3 * 0.04), 1e-9);
  EXPECT_EQ(d.surface_to_wall.worst_point, corner);
  // The distance per vertex: the pulled corner's, the others on the mesh.
  ASSERT_EQ(d.vertex_distance.size(), pulled.vertices.size());
  for (std::size_t v = 0; v < pulled.vertices.size(); ++v)
    if (pulled.vertices[v] == corner) EXPECT_NEAR(d.vertex_distance[v], std::sqrt(3 * 0.04), 1e-9);
    else EXPECT_LT(d.vertex_distance[v], 1e-12);

  // Within a reach below that distance the corner no longer counts, and only it.
  const SurfaceDistance near = surface_distance(unit_cube(), pulled, 0.3);
  EXPECT_EQ(near.surface_to_wall.samples, d.surface_to_wall.samples - 1);
  EXPECT_LT(near.surface_to_wall.max, 0.3);
  EXPECT_NE(near.surface_to_wall.worst_point, corner);
}

TEST(SurfaceDistance, FacesOfOtherZonesAreNotMeasured) {
  // The cube mesh with its x = 1 face in a far-field zone, against a surface
  // that goes on to x = 1.5: the far-field face's centroid is 0.5 from it, but
  // only the five walls count, and they lie on the surface.
  Mesh m = unit_cube();
  constexpr std::int32_t kFarField = 3;
  m.zones.push_back({kFarField, ZoneKind::Boundary, "far", "pressure-far-field"});
  int moved = 0;
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    bool on_x1 = true;
    for (std::uint64_t i = m.face_offsets[f]; i < m.face_offsets[f + 1]; ++i) on_x1 &= m.nodes[m.face_nodes[i]][0] == 1;
    if (on_x1) m.face_zone[f] = kFarField, ++moved;
  }
  ASSERT_EQ(moved, 1);
  ASSERT_EQ(mesh_problem(m), "");
  const Surface longer = cube_surface([](const V3& p) { return V3{p[0] * 1.5, p[1], p[2]}; });
  const SurfaceDistance d = surface_distance(m, longer, kNoReach);
  EXPECT_EQ(d.wall_faces, 5u);
  EXPECT_LT(d.wall_to_surface.max, 1e-12);
  // Without the far-field face the surface's x = 1.5 square is far from every wall.
  EXPECT_GT(d.surface_to_wall.max, 0.5);
}

TEST(SurfaceDistance, MeshWithoutWallZoneIsBadInput) {
  Mesh m = unit_cube();
  for (MeshZone& zone : m.zones)
    if (zone.kind == ZoneKind::Boundary) zone.bc_type = "pressure-far-field";
  ASSERT_EQ(mesh_problem(m), "");
  EXPECT_THROW(surface_distance(m, cube_surface({}), kNoReach), BadInputError);
}

TEST(SurfaceDistance, SameFiguresForAnyThreadCount) {
  // A wavy block of 12^3 hexes against the flat block's surface: enough
  // samples for the work to be split between threads.
  const auto scaled = [](const V3& p) { return V3{p[0] / 12, p[1] / 12, p[2] / 12}; };
  const Mesh wavy = test::block(12, 12, 12, [&](const V3& p) {
    const V3 q = scaled(p);
    return V3{q[0] + 0.01 * std::sin(7 * q[1]), q[1] + 0.01 * std::sin(5 * q[2]), q[2] + 0.01 * std::sin(3 * q[0])};
  });
  const Surface flat = boundary_surface(test::block(12, 12, 12, scaled));
  const SurfaceDistance many = surface_distance(wavy, flat, kNoReach);
  SurfaceDistance one;
  {
    tbb::global_control only(tbb::global_control::max_allowed_parallelism, 1);
    one = surface_distance(wavy, flat, kNoReach);
  }
  EXPECT_GT(many.wall_to_surface.max, 0.005);  // the waves are measured at all
  EXPECT_EQ(many.wall_to_surface.samples, one.wall_to_surface.samples);
  EXPECT_EQ(many.wall_to_surface.max, one.wall_to_surface.max);
  EXPECT_EQ(many.wall_to_surface.mean, one.wall_to_surface.mean);
  EXPECT_EQ(many.wall_to_surface.p99, one.wall_to_surface.p99);
  EXPECT_EQ(many.wall_to_surface.worst_point, one.wall_to_surface.worst_point);
  EXPECT_EQ(many.surface_to_wall.samples, one.surface_to_wall.samples);
  EXPECT_EQ(many.surface_to_wall.max, one.surface_to_wall.max);
  EXPECT_EQ(many.surface_to_wall.mean, one.surface_to_wall.mean);
  EXPECT_EQ(many.surface_to_wall.p99, one.surface_to_wall.p99);
  EXPECT_EQ(many.surface_to_wall.worst_point, one.surface_to_wall.worst_point);
  EXPECT_EQ(many.sharp_edges_to_wall.samples, one.sharp_edges_to_wall.samples);
  EXPECT_EQ(many.sharp_edges_to_wall.max, one.sharp_edges_to_wall.max);
  EXPECT_EQ(many.sharp_edges_to_wall.mean, one.sharp_edges_to_wall.mean);
  EXPECT_EQ(many.sharp_edges_to_wall.worst_point, one.sharp_edges_to_wall.worst_point);
}

TEST(SurfaceDistance, SharpEdgesOfACubeAreItsTwelveEdges) {
  // The squares' diagonals are flat (0 degrees) and no feature; the cube's
  // edges are 90 degrees; each is sampled five times.
  const SurfaceDistance d = surface_distance(unit_cube(), cube_surface({}), kNoReach);
  EXPECT_EQ(d.feature_edges, 12u);
  EXPECT_EQ(d.sharp_edges_to_wall.samples, 60u);
  EXPECT_LT(d.sharp_edges_to_wall.max, 1e-12);
  // Above 90 degrees nothing of the cube is sharp.
  EXPECT_EQ(surface_distance(unit_cube(), cube_surface({}), kNoReach, 95).feature_edges, 0u);
}

TEST(SurfaceDistance, SharpEdgesTheMeshCutsAreMeasured) {
  // The surface stands 0.1 taller than the mesh: its four top edges are 0.1
  // from the mesh's top face, the vertical edges' samples above z = 1 less.
  const Surface taller = cube_surface([](const V3& p) { return V3{p[0], p[1], 1.1 * p[2]}; });
  const SurfaceDistance d = surface_distance(unit_cube(), taller, kNoReach);
  EXPECT_EQ(d.feature_edges, 12u);
  EXPECT_NEAR(d.sharp_edges_to_wall.max, 0.1, 1e-12);
  EXPECT_NEAR(d.sharp_edges_to_wall.worst_point[2], 1.1, 1e-12);
  // The top edges' 4 x 5 samples are 0.1 off; the vertical edges' samples
  // (z = 0.11 ... 0.99) and the bottom edges' lie on the mesh (distance 0).
  EXPECT_NEAR(d.sharp_edges_to_wall.mean, 20 * 0.1 / 60, 1e-12);
}

TEST(SurfaceDistance, BadlyOrientedTrianglesHaveTheSameSharpEdges) {
  // One triangle turned round: its edges are traversed the same way as its
  // neighbours', which would read as a fold of 180 - 90 degrees everywhere
  // without the flip.
  Surface flipped = cube_surface({});
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  const SurfaceDistance d = surface_distance(unit_cube(), flipped, kNoReach);
  EXPECT_EQ(d.feature_edges, 12u);
}

}  // namespace
}  // namespace lm
