// layermesh's tetrahedra where cells were taken out (cavity_fill.hpp): TetGen
// fills a closed surface and keeps it, refuses one that is not closed without
// taking the process down, and the room of a cell taken out gets tetrahedra
// joined to the cells around it and to the wall it stood on — a valid,
// closed mesh of the whole volume — or, where they would fall outside the
// gates or the caller rules the cell out, stays as the taking out left it.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/unit/tools/block_mesh.hpp"
#include "tests/unit/tools/mesh_checks.hpp"
#include "tools/layermesh/cavity_fill.hpp"
#include "tools/layermesh/cell_merging.hpp"
#include "tools/meshcheck/meshcheck.hpp"
#include "tools/meshcheck/metrics.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;
using Triangle = std::array<std::uint32_t, 3>;

// The unit cube's corners and its faces as twelve triangles facing out.
std::vector<Vec> cube_points() {
  std::vector<Vec> p;
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) p.push_back({double(i), double(j), double(k)});
  return p;
}
std::vector<Triangle> cube_triangles() {
  // Quads facing out, corners numbered i + 2j + 4k.
  const std::vector<std::array<std::uint32_t, 4>> quads{{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                                        {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  std::vector<Triangle> t;
  for (const auto& q : quads) t.push_back({q[0], q[1], q[2]}), t.push_back({q[0], q[2], q[3]});
  return t;
}

double tet_volume(const Tetrahedra& t, std::size_t i) {
  return tetrahedron_volume(t.points[t.tets[i][0]], t.points[t.tets[i][1]], t.points[t.tets[i][2]], t.points[t.tets[i][3]]);
}

TEST(LayermeshCavity, TetGenFillsAClosedSurfaceAndKeepsIt) {
  const std::vector<Vec> points = cube_points();
  const std::optional<Tetrahedra> t = tetrahedralise_closed_surface(points, cube_triangles());
  ASSERT_TRUE(t.has_value());
  ASSERT_GE(t->tets.size(), 5u);
  for (std::size_t i = 0; i < points.size(); ++i) EXPECT_EQ(t->points[i], points[i]);
  double volume = 0;
  for (std::size_t i = 0; i < t->tets.size(); ++i) {
    EXPECT_GT(tet_volume(*t, i), 0) << "tetrahedron " << i;
    volume += tet_volume(*t, i);
  }
  EXPECT_NEAR(volume, 1.0, 1e-12);
}

TEST(LayermeshCavity, ASurfaceThatDoesNotCloseGetsNoTetrahedraAndTheProcessLives) {
  std::vector<Triangle> open = cube_triangles();
  open.pop_back();
  EXPECT_FALSE(tetrahedralise_closed_surface(cube_points(), open).has_value());
  // One corner pushed through the opposite face: the surface crosses itself.
  std::vector<Vec> folded = cube_points();
  folded[7] = {0.5, 0.5, -0.5};
  EXPECT_FALSE(tetrahedralise_closed_surface(folded, cube_triangles()).has_value());
  // Still working afterwards.
  EXPECT_TRUE(tetrahedralise_closed_surface(cube_points(), cube_triangles()).has_value());
}

TEST(LayermeshCavity, SurfacesGoToTetGenTogetherAndOneRefusedCostsOnlyItself) {
  std::vector<Vec> folded = cube_points();
  folded[7] = {0.5, 0.5, -0.5};
  std::vector<Vec> larger = cube_points();
  for (Vec& p : larger)
    for (double& x : p) x *= 2;
  const std::vector<std::optional<Tetrahedra>> t = tetrahedralise_closed_surfaces(
      {{cube_points(), cube_triangles()}, {folded, cube_triangles()}, {{}, {}}, {larger, cube_triangles()}});
  ASSERT_EQ(t.size(), 4u);
  EXPECT_TRUE(t[0].has_value());
  EXPECT_FALSE(t[1].has_value());
  EXPECT_FALSE(t[2].has_value());  // no surface at all
  ASSERT_TRUE(t[3].has_value());
  double volume = 0;
  for (std::size_t i = 0; i < t[3]->tets.size(); ++i) volume += tet_volume(*t[3], i);
  EXPECT_NEAR(volume, 8.0, 1e-12);
  EXPECT_TRUE(tetrahedralise_closed_surfaces({}).empty());
}

// A 3 x 3 x 1 block (walls on every side) with its middle cell taken out by
// fill_outside_cells (as lying in the body: taken out whatever the gates).
struct TakenOut {
  Mesh before, mesh;
  std::vector<std::int64_t> survivor, face_to;
};
TakenOut middle_taken_out() {
  TakenOut t;
  t.before = test::block(3, 3, 1);
  // A cell field and a node field (their height), to follow.
  t.before.fields.push_back({"mark", FieldLocation::Cell, 1, std::vector<double>(9, 7.0)});
  MeshField height{"height", FieldLocation::Node, 1, {}};
  for (const Vec& p : t.before.nodes) height.values.push_back(p[2]);
  t.before.fields.push_back(height);
  t.mesh = t.before;
  std::vector<std::uint8_t> in_body(9, 0);
  in_body[4] = 1;
  std::vector<std::uint64_t> per_zone;
  const FilledCells r = fill_outside_cells(t.mesh, std::vector<std::uint8_t>(9, 1), std::vector<std::uint8_t>(9, 1),
                                           std::vector<std::int32_t>(9, test::kWall), QualityGates{}, 6, 100,
                                           t.survivor, t.face_to, per_zone, in_body);
  EXPECT_EQ(r.cells, 1u);
  EXPECT_EQ(t.mesh.cell_count(), 8u);
  return t;
}

TEST(LayermeshCavity, TheRoomOfACellTakenOutGetsTetrahedraJoinedToTheCellsAround) {
  TakenOut t = middle_taken_out();
  // The middle's top and bottom wall faces: which BEFORE faces.
  std::vector<std::size_t> middle_walls;
  for (std::size_t f = 0; f < t.before.face_count(); ++f)
    if (t.before.face_owner[f] == 4 && t.before.face_neighbour[f] < 0) middle_walls.push_back(f);
  ASSERT_EQ(middle_walls.size(), 2u);
  std::size_t tets_begin = 0;
  const CavityFill r = fill_cavities_with_tetrahedra(t.before, t.mesh, t.survivor, t.face_to, {}, QualityGates{}, 100,
                                                     tets_begin);
  EXPECT_EQ(r.cavities, 1u);
  EXPECT_EQ(r.filled, 1u);
  EXPECT_EQ(r.cells, 1u);
  EXPECT_EQ(tets_begin, 8u);
  ASSERT_GE(r.tets, 5u);
  ASSERT_EQ(t.mesh.cell_count(), 8u + r.tets);
  EXPECT_EQ(mesh_problem(t.mesh), "");
  const test::MeshCheck check = test::check_mesh(t.mesh);
  EXPECT_EQ(check.open_cells, 0u);
  EXPECT_EQ(check.non_manifold_cells, 0u);
  EXPECT_EQ(check.non_positive_cells, 0u);
  EXPECT_EQ(check.open_boundary_edges, 0u);
  EXPECT_NEAR(check.total_volume, 9.0, 1e-12);  // the whole block again
  EXPECT_EQ(cells_outside_gates(t.mesh, QualityGates{}), std::vector<std::uint8_t>(t.mesh.cell_count(), 0));
  // The four cells beside (odd in BEFORE) gained triangles: polyhedra; the
  // corners are hexahedra still.
  for (std::size_t c = 0; c < 8; ++c)
    EXPECT_EQ(t.mesh.cell_type[c], t.survivor[c] % 2 == 1 ? CellType::Polyhedron : CellType::Hex) << "cell " << c;
  for (std::size_t c = 8; c < t.mesh.cell_count(); ++c) {
    EXPECT_EQ(t.mesh.cell_type[c], CellType::Tet);
    EXPECT_EQ(t.mesh.cell_key[c].level, kNoLevel);
    EXPECT_EQ(t.survivor[c], -1);
  }
  // Every boundary face a wall, the middle's top and bottom as triangles of
  // tetrahedra (their area the two faces'); those faces and its four sides
  // are gone from FACE_TO, every other face of BEFORE is where it maps.
  double tet_wall_area = 0;
  for (std::size_t f = 0; f < t.mesh.face_count(); ++f) {
    if (t.mesh.face_neighbour[f] >= 0) continue;
    EXPECT_EQ(t.mesh.face_zone[f], test::kWall);
    if (std::size_t(t.mesh.face_owner[f]) >= 8) {
      const Vec a = test::face_area_vector(t.mesh, f);
      EXPECT_EQ(t.mesh.face_offsets[f + 1] - t.mesh.face_offsets[f], 3u);
      tet_wall_area += std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    }
  }
  EXPECT_NEAR(tet_wall_area, 2.0, 1e-12);
  std::size_t lost = 0;
  for (std::size_t f = 0; f < t.before.face_count(); ++f) {
    const bool of_middle = t.before.face_owner[f] == 4 || t.before.face_neighbour[f] == 4;
    if (t.face_to[f] < 0) {
      ++lost;
      EXPECT_TRUE(of_middle) << "face " << f;
    } else {
      const std::size_t g = std::size_t(t.face_to[f]);
      ASSERT_EQ(t.mesh.face_offsets[g + 1] - t.mesh.face_offsets[g], t.before.face_offsets[f + 1] - t.before.face_offsets[f]);
      for (std::uint64_t k = 0; k < t.before.face_offsets[f + 1] - t.before.face_offsets[f]; ++k)
        EXPECT_EQ(t.mesh.nodes[t.mesh.face_nodes[t.mesh.face_offsets[g] + k]],
                  t.before.nodes[t.before.face_nodes[t.before.face_offsets[f] + k]]);
    }
  }
  EXPECT_EQ(lost, 6u);
  // The cell field's new entries 0, the old ones kept; every node's height
  // its own (none lost, and those TetGen added inside are at their place).
  ASSERT_EQ(t.mesh.fields.size(), 2u);
  ASSERT_EQ(t.mesh.fields[0].values.size(), t.mesh.cell_count());
  for (std::size_t c = 0; c < t.mesh.cell_count(); ++c) EXPECT_EQ(t.mesh.fields[0].values[c], c < 8 ? 7.0 : 0.0);
  ASSERT_EQ(t.mesh.fields[1].values.size(), t.mesh.nodes.size());
  for (std::size_t v = 0; v < t.before.nodes.size(); ++v) EXPECT_EQ(t.mesh.fields[1].values[v], t.mesh.nodes[v][2]);
}

TEST(LayermeshCavity, ACavityStaysWhereTheTetrahedraWouldFailOrTheCallerRulesItOut) {
  // Gates no tetrahedron passes (the cubes around do: orthogonal quality 1).
  QualityGates strict;
  strict.min_orthogonal_quality = 0.99;
  TakenOut t = middle_taken_out();
  const Mesh taken = t.mesh;
  std::size_t tets_begin = 0;
  CavityFill r = fill_cavities_with_tetrahedra(t.before, t.mesh, t.survivor, t.face_to, {}, strict, 100, tets_begin);
  EXPECT_EQ(r.cavities, 1u);
  EXPECT_EQ(r.filled, 0u);
  EXPECT_EQ(r.outside_gates, 1u);
  EXPECT_EQ(write_lmsh_bytes(t.mesh), write_lmsh_bytes(taken));
  // Ruled out by the caller, or larger than allowed.
  std::vector<std::uint8_t> may(9, 1);
  may[4] = 0;
  r = fill_cavities_with_tetrahedra(t.before, t.mesh, t.survivor, t.face_to, may, QualityGates{}, 100, tets_begin);
  EXPECT_EQ(r.not_refillable, 1u);
  EXPECT_EQ(r.filled, 0u);
  r = fill_cavities_with_tetrahedra(t.before, t.mesh, t.survivor, t.face_to, {}, QualityGates{}, 0, tets_begin);
  EXPECT_EQ(r.too_large, 1u);
  EXPECT_EQ(write_lmsh_bytes(t.mesh), write_lmsh_bytes(taken));
}

}  // namespace
}  // namespace lm
