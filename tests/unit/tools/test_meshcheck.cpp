// Tests of meshcheck's judgement (tools/meshcheck/meshcheck.hpp): a clean block
// of hexes passes; each kind of broken mesh is caught by the check meant for
// it; gates fail exactly the cells beyond them; the report and the table agree.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "formats/lmsh.hpp"
#include "tools/meshcheck/meshcheck.hpp"

namespace lm {
namespace {

constexpr std::int32_t kWall = 1, kInterior = 2;

// NX unit hexes in a row along x, faces oriented from owner to neighbour
// (outward on the boundary).
Mesh block(int nx) {
  Mesh m;
  const auto id = [&](int i, int j, int k) { return std::uint32_t(i + (nx + 1) * (j + 2 * k)); };
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i <= nx; ++i) m.nodes.push_back({double(i), double(j), double(k)});
  const auto face = [&](std::vector<std::uint32_t> loop, bool reverse, std::int64_t owner, std::int64_t neighbour) {
    if (reverse) std::reverse(loop.begin(), loop.end());
    m.face_nodes.insert(m.face_nodes.end(), loop.begin(), loop.end());
    m.face_offsets.push_back(m.face_nodes.size());
    m.face_owner.push_back(owner);
    m.face_neighbour.push_back(neighbour);
    m.face_zone.push_back(neighbour < 0 ? kWall : kInterior);
  };
  for (int i = 0; i <= nx; ++i)  // x faces, +x loops
    face({id(i, 0, 0), id(i, 1, 0), id(i, 1, 1), id(i, 0, 1)}, i == 0, i == 0 ? 0 : i - 1, i == 0 || i == nx ? -1 : i);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < 2; ++j) face({id(i, j, 0), id(i, j, 1), id(i + 1, j, 1), id(i + 1, j, 0)}, j == 0, i, -1);
  for (int i = 0; i < nx; ++i)
    for (int k = 0; k < 2; ++k) face({id(i, 0, k), id(i + 1, 0, k), id(i + 1, 1, k), id(i, 1, k)}, k == 0, i, -1);
  m.cell_type.assign(std::size_t(nx), CellType::Hex);
  OctKey none;
  none.level = kNoLevel;
  m.cell_key.assign(std::size_t(nx), none);
  m.cell_zone.assign(std::size_t(nx), -1);
  m.zones = {{kWall, ZoneKind::Boundary, "walls", "wall"}, {kInterior, ZoneKind::Interior, "interior", "interior"}};
  return m;
}

void reverse_face(Mesh& m, std::size_t f) {
  std::reverse(m.face_nodes.begin() + std::ptrdiff_t(m.face_offsets[f]),
               m.face_nodes.begin() + std::ptrdiff_t(m.face_offsets[f + 1]));
}

TEST(Meshcheck, CleanBlockPasses) {
  const Mesh m = block(3);
  ASSERT_EQ(mesh_problem(m), "");
  const Assessment a = assess(m, QualityGates{}, 2);
  EXPECT_TRUE(a.topology.ok());
  EXPECT_TRUE(a.passed());
  for (const GateResult& g : a.gates) EXPECT_EQ(g.failing, 0u) << g.name;
  const Report r = assessment_report(m, a);
  EXPECT_DOUBLE_EQ(r["total_volume"].get<double>(), 3.0);
  EXPECT_EQ(r["cells_by_type"]["hex"].get<int>(), 3);
  EXPECT_EQ(r["worst_cells"].size(), 2u);
  EXPECT_NE(assessment_table(r).find("Mesh passes every gate."), std::string::npos);
}

TEST(Meshcheck, ReversedBoundaryFaceFailsTheTopology) {
  Mesh m = block(3);
  reverse_face(m, 0);  // x = 0, now pointing into the mesh
  const Assessment a = assess(m, QualityGates{});
  EXPECT_GE(a.topology.wrongly_oriented_faces, 1u);
  EXPECT_GT(a.topology.unmatched_boundary_edges, 0u);
  EXPECT_TRUE(a.topology.boundary_open);
  EXPECT_FALSE(a.passed());
  EXPECT_NE(assessment_table(assessment_report(m, a)).find("topology: FAILED"), std::string::npos);
}

TEST(Meshcheck, ReversedInternalFaceFailsOrientationAndNonOrthogonality) {
  Mesh m = block(3);
  reverse_face(m, 1);  // the face between cells 0 and 1
  const Assessment a = assess(m, QualityGates{});
  EXPECT_EQ(a.topology.wrongly_oriented_faces, 1u);
  EXPECT_EQ(a.topology.unmatched_boundary_edges, 0u);  // the boundary is untouched
  EXPECT_EQ(a.gates[2].failing, 1u);                   // non-orthogonality 180 degrees
  EXPECT_NEAR(a.gates[2].worst, 180.0, 1e-9);
  EXPECT_FALSE(a.passed());
}

TEST(Meshcheck, DuplicateAndUnusedNodesAndDuplicateFaces) {
  Mesh m = block(2);
  m.nodes.push_back(m.nodes[0]);  // same place as node 0, and used by no face
  Assessment a = assess(m, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_nodes, 1u);
  EXPECT_EQ(a.topology.collapsed_cells, 0u);  // no cell uses the copy
  EXPECT_EQ(a.topology.unused_nodes, 1u);
  EXPECT_FALSE(a.passed());

  // Two nodes of one cell at one place: the cell is collapsed there.
  Mesh c = block(2);
  c.nodes[1] = c.nodes[0];  // corner (1,0,0) of cell 0 moved onto (0,0,0)
  a = assess(c, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_nodes, 1u);
  EXPECT_EQ(a.topology.collapsed_cells, 1u);
  EXPECT_FALSE(a.passed());

  Mesh d = block(2);
  const std::vector<std::uint32_t> copy(d.face_nodes.begin() + std::ptrdiff_t(d.face_offsets[0]),
                                        d.face_nodes.begin() + std::ptrdiff_t(d.face_offsets[1]));
  d.face_nodes.insert(d.face_nodes.end(), copy.rbegin(), copy.rend());  // the x = 0 face again, as cell 1's
  d.face_offsets.push_back(d.face_nodes.size());
  d.face_owner.push_back(1);
  d.face_neighbour.push_back(-1);
  d.face_zone.push_back(kWall);
  a = assess(d, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_faces, 1u);
  EXPECT_GE(a.topology.open_cells, 1u);
  EXPECT_FALSE(a.passed());
}

TEST(Meshcheck, GatesFailExactlyTheCellsBeyondThem) {
  Mesh m = block(3);
  // Stretch the last cell's far side: cell 2 becomes 1 x 1 x 1 -> its x = 3 corners move to x = 5.
  for (auto& x : m.nodes)
    if (x[0] == 3) x[0] = 5;
  QualityGates g;
  g.min_volume = 1.5;  // only cell 2 (volume 3) is above it
  const Assessment a = assess(m, g);
  EXPECT_EQ(a.gates[0].failing, 2u);
  EXPECT_DOUBLE_EQ(a.gates[0].worst, 1.0);
  EXPECT_TRUE(a.topology.ok());
  g = QualityGates{};
  g.max_skewness = -1;  // every internal face fails
  EXPECT_EQ(assess(m, g).gates[3].failing, 2u);
  g = QualityGates{};
  g.min_orthogonal_quality = 1.01;
  EXPECT_EQ(assess(m, g).gates[1].failing, 3u);
}

}  // namespace
}  // namespace lm
