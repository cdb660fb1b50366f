// layermesh's mesh side (tools/layermesh/layers.hpp): the front of a block of
// hexahedra with its middle removed, its repair where it is not a manifold,
// and columns of layers on it, full, partial and ending, always closed and
// positive, conformal, and of the volume the geometry says.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "libcommon/errors.hpp"
#include "tests/unit/tools/mesh_checks.hpp"
#include "tools/layermesh/layers.hpp"
#include "tools/meshcheck/meshcheck.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

// N x N x N unit hexahedra filling [0, N]^3: faces owner -> neighbour along
// +x, +y, +z (right-hand normal so), the domain's sides as zone 1, interior 0.
Mesh block(int n) {
  Mesh m;
  const auto node = [&](int i, int j, int k) { return std::uint32_t((k * (n + 1) + j) * (n + 1) + i); };
  const auto cell = [&](int i, int j, int k) { return std::int64_t((k * n + j) * n + i); };
  for (int k = 0; k <= n; ++k)
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) m.nodes.push_back({double(i), double(j), double(k)});
  for (int c = 0; c < n * n * n; ++c) {
    m.cell_type.push_back(CellType::Hex);
    m.cell_key.push_back(OctKey{0, 0, kNoLevel});
    m.cell_zone.push_back(2);
  }
  // Faces normal to axis A at plane p, spanning cells (u, v) of the other two.
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    for (int p = 0; p <= n; ++p)
      for (int v = 0; v < n; ++v)
        for (int u = 0; u < n; ++u) {
          const auto at = [&](int pa, int pb, int pc) {
            int ijk[3];
            ijk[a] = pa, ijk[b] = pb, ijk[c] = pc;
            return node(ijk[0], ijk[1], ijk[2]);
          };
          const auto cell_at = [&](int pa) {
            int ijk[3];
            ijk[a] = pa, ijk[b] = u, ijk[c] = v;
            return cell(ijk[0], ijk[1], ijk[2]);
          };
          // (b, c) counter-clockwise seen from +a: the normal is +a.
          std::vector<std::uint32_t> loop = {at(p, u, v), at(p, u + 1, v), at(p, u + 1, v + 1), at(p, u, v + 1)};
          std::int64_t owner, neighbour;
          if (p == 0) {  // the low side: normal out of the domain is -a
            std::reverse(loop.begin(), loop.end());
            owner = cell_at(0), neighbour = -1;
          } else if (p == n) {
            owner = cell_at(n - 1), neighbour = -1;
          } else {
            owner = cell_at(p - 1), neighbour = cell_at(p);
          }
          m.face_nodes.insert(m.face_nodes.end(), loop.begin(), loop.end());
          m.face_offsets.push_back(m.face_nodes.size());
          m.face_owner.push_back(owner);
          m.face_neighbour.push_back(neighbour);
          m.face_zone.push_back(neighbour < 0 ? 1 : 0);
        }
  }
  m.zones = {MeshZone{0, ZoneKind::Interior, "interior", "interior"},
             MeshZone{1, ZoneKind::Boundary, "farfield", "pressure-far-field"},
             MeshZone{2, ZoneKind::Cell, "fluid", "fluid"}};
  return m;
}

std::vector<std::uint8_t> remove_box(const Mesh& m, int n, int lo, int hi) {
  std::vector<std::uint8_t> removed(m.cell_count(), 0);
  for (int k = lo; k < hi; ++k)
    for (int j = lo; j < hi; ++j)
      for (int i = lo; i < hi; ++i) removed[(k * n + j) * n + i] = 1;
  return removed;
}

std::vector<MeshZone> zones_with_wall(const Mesh& m) {
  std::vector<MeshZone> zones = m.zones;
  zones.push_back(MeshZone{7, ZoneKind::Boundary, "body", "wall"});
  return zones;
}

// Columns on the front of a removed cube [lo, hi]^3 standing on the cube
// shrunk about its centre to half-width W, normals pointing out of it along
// the node's direction from the centre (a rounded body).
ColumnSpec cube_columns(const Mesh& m, const LayerFront& front, double centre, double w, int layers) {
  ColumnSpec spec;
  for (std::uint32_t v : front.nodes) {
    const Vec& p = m.nodes[v];
    Vec d{p[0] - centre, p[1] - centre, p[2] - centre};
    const double inf = std::max({std::fabs(d[0]), std::fabs(d[1]), std::fabs(d[2])});
    spec.surface.push_back({centre + d[0] / inf * w, centre + d[1] / inf * w, centre + d[2] / inf * w});
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    spec.normal.push_back({d[0] / len, d[1] / len, d[2] / len});
  }
  spec.wall_zone.assign(front.face_count(), 7);
  spec.layers.assign(front.face_count(), layers);
  spec.heights = layer_heights(layers, 0.05, 1.2);
  return spec;
}

// The block of N cells a side with the cube [2, 4)^3 removed, and its front.
struct CubeCase {
  int n = 6;
  Mesh mesh = block(6);
  std::vector<std::uint8_t> removed = remove_box(mesh, 6, 2, 4);
  std::uint64_t repaired = 99;
  FrontRefusal refusal;
  LayerFront front = extract_front(mesh, removed, repaired, refusal);
};

TEST(LayerFront, TheSurfaceOfARemovedCubeIsAClosedManifold) {
  const CubeCase c;
  const Mesh& m = c.mesh;
  const LayerFront& front = c.front;
  const std::uint64_t repaired = c.repaired;
  EXPECT_TRUE(c.refusal.reason.empty()) << c.refusal.reason;
  EXPECT_EQ(repaired, 0u);
  EXPECT_EQ(front.face_count(), 24u);  // 2 x 2 faces on each of 6 sides
  EXPECT_EQ(front.nodes.size(), 26u);  // the 3 x 3 x 3 lattice without its centre
  EXPECT_EQ(front.edges.size(), 48u);  // every face edge shared by two faces
  // Each loop's normal points into the removed cube.
  for (std::size_t f = 0; f < front.face_count(); ++f) {
    Vec c{0, 0, 0}, area{0, 0, 0};
    const auto b = front.face_offsets[f], e = front.face_offsets[f + 1];
    for (auto k = b; k < e; ++k)
      for (int a = 0; a < 3; ++a) c[a] += m.nodes[front.nodes[front.face_nodes[k]]][a] / 4;
    for (auto k = b; k < e; ++k) {
      const Vec& p = m.nodes[front.nodes[front.face_nodes[k]]];
      const Vec& q = m.nodes[front.nodes[front.face_nodes[k + 1 < e ? k + 1 : b]]];
      area[0] += (p[1] - q[1]) * (p[2] + q[2]), area[1] += (p[2] - q[2]) * (p[0] + q[0]), area[2] += (p[0] - q[0]) * (p[1] + q[1]);
    }
    EXPECT_LT(area[0] * (c[0] - 3) + area[1] * (c[1] - 3) + area[2] * (c[2] - 3), 0) << "face " << f;
  }
}

TEST(LayerFront, AnEdgeWithFourFacesIsRepairedByRemovingTheCellsThere) {
  const int n = 6;
  const Mesh m = block(n);
  std::vector<std::uint8_t> removed(m.cell_count(), 0);
  removed[(2 * n + 2) * n + 2] = 1;  // two cells that share only an edge
  removed[(2 * n + 3) * n + 3] = 1;
  std::uint64_t repaired = 0;
  FrontRefusal refusal;
  const LayerFront front = extract_front(m, removed, repaired, refusal);
  EXPECT_TRUE(refusal.reason.empty());
  EXPECT_GT(repaired, 0u);
  EXPECT_GT(front.face_count(), 0u);
  EXPECT_EQ(front.edges.size() * 2, front.face_nodes.size());  // every edge has exactly two faces
}

TEST(LayerFront, ARemovedCellOnTheDomainSideIsRefused) {
  const int n = 4;
  const Mesh m = block(n);
  std::vector<std::uint8_t> removed = remove_box(m, n, 0, 2);
  std::uint64_t repaired = 0;
  FrontRefusal refusal;
  const LayerFront front = extract_front(m, removed, repaired, refusal);
  EXPECT_FALSE(refusal.reason.empty());
  EXPECT_EQ(front.face_count(), 0u);
}

// Closed, positive, conformal (meshcheck's topology), and the volume of the
// block less the body: the columns fill the gap exactly.
void expect_sound(const Mesh& out, double body_volume, int n) {
  EXPECT_EQ(mesh_problem(out), "");
  const test::MeshCheck check = test::check_mesh(out);
  EXPECT_EQ(check.open_cells, 0u);
  EXPECT_EQ(check.non_manifold_cells, 0u);
  EXPECT_EQ(check.non_positive_cells, 0u);
  EXPECT_NEAR(check.total_volume, double(n * n * n) - body_volume, 1e-9);
  const TopologyCheck t = check_topology(out, closure_figures(compute_quality(out)));
  EXPECT_TRUE(t.ok()) << "open " << t.open_cells << " oriented " << t.wrongly_oriented_faces << " boundary edges "
                      << t.unmatched_boundary_edges << " unused " << t.unused_nodes;
}

TEST(LayeredMesh, FullStacksOnACubeAreClosedAndFillTheGap) {
  const CubeCase c;
  const Mesh& m = c.mesh;
  const LayerFront& front = c.front;
  const ColumnSpec spec = cube_columns(m, front, 3.0, 0.5, 3);
  Mesh out;
  LayeredCells cells;
  build_layered_mesh(m, c.removed, front, spec, zones_with_wall(m), out, cells);
  EXPECT_EQ(out.cell_count(), m.cell_count() - 8 + 24 * 4);
  EXPECT_EQ(cells.first_column_cell, std::int64_t(m.cell_count() - 8));
  expect_sound(out, 1.0, c.n);  // the body is the cube of half-width 0.5
  std::size_t hexes = 0;
  for (CellType t : out.cell_type) hexes += t == CellType::Hex;
  EXPECT_EQ(hexes, out.cell_count());  // full stacks of quadrilaterals: every cell a hexahedron
  std::size_t walls = 0;
  for (std::int32_t z : out.face_zone) walls += z == 7;
  EXPECT_EQ(walls, 24u);
}

// The layer loop keeps the optimiser's moves of the octree mesh's own nodes
// by writing them back through kept_node_source: a rebuild must have them.
TEST(LayeredMesh, KeptNodesMapToTheOctreeMeshAndMovesSurviveARebuild) {
  const CubeCase c;
  Mesh m = c.mesh;
  const ColumnSpec spec = cube_columns(m, c.front, 3.0, 0.5, 3);
  Mesh out;
  LayeredCells cells;
  build_layered_mesh(m, c.removed, c.front, spec, zones_with_wall(m), out, cells);
  ASSERT_GT(cells.kept_node_source.size(), 0u);
  ASSERT_LT(cells.kept_node_source.size(), out.nodes.size());  // the columns' nodes come after
  for (std::size_t i = 0; i < cells.kept_node_source.size(); ++i)
    ASSERT_EQ(out.nodes[i], m.nodes[cells.kept_node_source[i]]) << i;
  // Move every front node a little, as the optimiser would, and keep the moves.
  std::vector<std::uint8_t> is_front(m.nodes.size(), 0);
  for (std::uint32_t v : c.front.nodes) is_front[v] = 1;
  std::size_t moved = 0;
  for (std::size_t i = 0; i < cells.kept_node_source.size(); ++i)
    if (is_front[cells.kept_node_source[i]]) out.nodes[i][0] += 0.01, ++moved;
  EXPECT_EQ(moved, c.front.nodes.size());
  for (std::size_t i = 0; i < cells.kept_node_source.size(); ++i) m.nodes[cells.kept_node_source[i]] = out.nodes[i];
  Mesh again;
  LayeredCells again_cells;
  build_layered_mesh(m, c.removed, c.front, spec, zones_with_wall(m), again, again_cells);
  EXPECT_EQ(again_cells.kept_node_source, cells.kept_node_source);
  for (std::size_t i = 0; i < cells.kept_node_source.size(); ++i) EXPECT_EQ(again.nodes[i], out.nodes[i]) << i;
  expect_sound(again, 1.0, c.n);
}

TEST(LayeredMesh, LayersThatEndStayConformal) {
  const CubeCase c;
  const Mesh& m = c.mesh;
  const LayerFront& front = c.front;
  ColumnSpec spec = cube_columns(m, front, 3.0, 0.5, 3);
  // Every count from 0 to 3 side by side, in a pattern no symmetry repeats.
  for (std::size_t f = 0; f < front.face_count(); ++f) spec.layers[f] = int((f * 7 + f / 5) % 4);
  Mesh out;
  LayeredCells cells;
  build_layered_mesh(m, c.removed, front, spec, zones_with_wall(m), out, cells);
  expect_sound(out, 1.0, c.n);
  std::size_t layer_cells = 0, polyhedra = 0;
  for (int l : cells.layer) layer_cells += l > 0;
  for (CellType t : out.cell_type) polyhedra += t == CellType::Polyhedron;
  std::size_t expected = 0;
  for (int l : spec.layers) expected += std::size_t(l);
  EXPECT_EQ(layer_cells, expected);
  EXPECT_GT(polyhedra, 0u);  // where stacks end the cells list the layer nodes on their sides
}

TEST(LayeredMesh, NodesStandAtTheirOwnHeightsWhereTheyHaveThem) {
  const CubeCase c;
  const Mesh& m = c.mesh;
  const LayerFront& front = c.front;
  ColumnSpec spec = cube_columns(m, front, 3.0, 0.5, 3);
  // Every node's own stack: the requested one at odd nodes, a slower one
  // (growth 1, the same first height) at even ones.
  const std::vector<double> slow = layer_heights(3, 0.05, 1.0);
  for (std::size_t v = 0; v < front.nodes.size(); ++v)
    for (double z : v % 2 ? spec.heights : slow) spec.node_heights.push_back(z);
  Mesh out;
  LayeredCells cells;
  build_layered_mesh(m, c.removed, front, spec, zones_with_wall(m), out, cells);
  expect_sound(out, 1.0, c.n);
  // Node order: the kept nodes, then per front node its surface node and layers.
  const std::size_t base = out.nodes.size() - front.nodes.size() * 4;
  for (std::size_t v = 0; v < front.nodes.size(); ++v)
    for (std::size_t k = 0; k <= 3; ++k) {
      const Vec& p = out.nodes[base + 4 * v + k];
      const double z = (v % 2 ? spec.heights : slow)[k];
      for (int a = 0; a < 3; ++a) EXPECT_NEAR(p[a], spec.surface[v][a] + spec.normal[v][a] * z, 1e-12);
    }
  // A stack that lists fewer heights than the node's layers is refused.
  spec.node_heights.assign(front.nodes.size() * 4, std::numeric_limits<double>::quiet_NaN());
  EXPECT_THROW(build_layered_mesh(m, c.removed, front, spec, zones_with_wall(m), out, cells), InternalError);
  spec.node_heights.resize(3);
  EXPECT_THROW(build_layered_mesh(m, c.removed, front, spec, zones_with_wall(m), out, cells), InternalError);
}

TEST(LayeredMesh, ANarrowGapKeepsTheFirstHeightAndSlowsTheGrowth) {
  const std::vector<double> asked = layer_heights(5, 0.1, 1.2);
  // Room for the whole stack: the stack as asked.
  EXPECT_EQ(fitted_layer_heights(5, 0.1, 1.2, asked.back() + 0.01), asked);
  EXPECT_EQ(fitted_layer_heights(5, 0.1, 1.2, asked.back()), asked);
  // Less: all five layers, the first as asked, a growth between 1 and 1.2
  // (the same for every layer) at which the stack fills the room.
  const double room = 0.6;
  const std::vector<double> z = fitted_layer_heights(5, 0.1, 1.2, room);
  ASSERT_EQ(z.size(), 6u);
  EXPECT_DOUBLE_EQ(z[1], 0.1);
  EXPECT_NEAR(z.back(), room, 1e-12);
  const double g = (z[2] - z[1]) / z[1];
  EXPECT_GT(g, 1.0);
  EXPECT_LT(g, 1.2);
  for (int k = 2; k < 5; ++k) EXPECT_NEAR((z[k + 1] - z[k]) / (z[k] - z[k - 1]), g, 1e-9);
  // Exactly five first heights: growth 1. Less: fewer layers, as many as
  // fit, the last ones growing as fast as the room allows.
  const std::vector<double> flat = fitted_layer_heights(5, 0.1, 1.2, 0.5);
  ASSERT_EQ(flat.size(), 6u);
  EXPECT_NEAR(flat.back(), 0.5, 1e-12);
  const std::vector<double> four = fitted_layer_heights(5, 0.1, 1.2, 0.45);
  ASSERT_EQ(four.size(), 5u);
  EXPECT_DOUBLE_EQ(four[1], 0.1);
  EXPECT_LE(four.back(), 0.45 + 1e-12);
  EXPECT_GT(four.back(), 0.4 + 1e-9);  // not the flat 0.4 that fits: the room is used
  const std::vector<double> three_as_asked = fitted_layer_heights(3, 0.1, 1.2, 0.45);
  EXPECT_EQ(three_as_asked, layer_heights(3, 0.1, 1.2));  // 0.364 fits: as asked
  // Not even one layer, or nothing asked: no layers.
  EXPECT_EQ(fitted_layer_heights(5, 0.1, 1.2, 0.09), std::vector<double>{0.0});
  EXPECT_EQ(fitted_layer_heights(5, 0.1, 1.2, -1.0), std::vector<double>{0.0});
  EXPECT_EQ(fitted_layer_heights(0, 0.1, 1.2, 1.0), std::vector<double>{0.0});
}

// The layer loop judges, after its first round, only the columns around those
// whose count changed: the verdict must be the whole mesh's, cell for cell.
TEST(LayeredMesh, JudgingAgainAroundChangedColumnsGivesTheWholeVerdict) {
  const int n = 14;
  const Mesh m = block(n);
  std::vector<std::uint8_t> removed = remove_box(m, n, 3, 11);  // extract_front may add repairs
  std::uint64_t repaired = 0;
  FrontRefusal refusal;
  const LayerFront front = extract_front(m, removed, repaired, refusal);
  ASSERT_TRUE(refusal.reason.empty()) << refusal.reason;
  ASSERT_EQ(front.face_count(), 6u * 8 * 8);
  ColumnSpec spec = cube_columns(m, front, 7.0, 3.0, 3);
  std::vector<std::uint32_t> at_offsets, at_nodes;
  front_faces_at_nodes(front, at_offsets, at_nodes);
  // Full stacks first; each column that then loses layers makes steps
  // beside it, where its neighbours' layer cells fail non-orthogonality: the
  // verdict of cells around a change changes, not only the changed column's.
  QualityGates gates;
  gates.max_non_orthogonality = 20;  // a step here leans about 25 degrees
  const auto build = [&](Mesh& out, LayeredCells& cells) {
    build_layered_mesh(m, removed, front, spec, zones_with_wall(m), out, cells);
  };
  Mesh before;
  LayeredCells cells_before;
  build(before, cells_before);
  std::vector<std::uint8_t> verdict = cells_outside_gates(before, gates);
  std::vector<int> layers_before = spec.layers;
  // Rounds as the layer loop makes them: a few columns lose layers, once a
  // handful far apart, once a patch, once none.
  const std::vector<std::vector<std::size_t>> rounds = {{3, 101, 250, 377}, {40, 41, 42, 48, 49, 50, 56, 57, 58}, {}};
  for (const auto& lower : rounds) {
    for (std::size_t f : lower) spec.layers[f] = std::max(0, spec.layers[f] - 1 - int(f % 2));
    Mesh now;
    LayeredCells cells;
    build(now, cells);
    const std::vector<std::uint8_t> whole = cells_outside_gates(now, gates);
    const std::vector<std::uint8_t> again =
        rejudge_layered_mesh(now, cells, front, at_offsets, at_nodes, removed, spec.layers, layers_before, verdict, gates);
    ASSERT_EQ(again.size(), whole.size());
    std::size_t failing = 0, differ = 0, failing_in_changed = 0;
    for (std::size_t c = 0; c < whole.size(); ++c) {
      failing += whole[c], differ += whole[c] != again[c];
      if (whole[c] && cells.column[c] >= 0 && spec.layers[cells.column[c]] != layers_before[cells.column[c]]) ++failing_in_changed;
    }
    EXPECT_EQ(differ, 0u);
    EXPECT_LT(failing, whole.size());
    // Cells fail outside the changed columns too (the steps beside them).
    if (!lower.empty()) {
      EXPECT_GT(failing, failing_in_changed);
    }
    verdict = again;
    layers_before = spec.layers;
  }
  // Counts that do not fit the mesh are refused.
  std::vector<int> wrong = spec.layers;
  wrong[0] = wrong[0] == 0 ? 1 : 0;
  Mesh now;
  LayeredCells cells;
  build(now, cells);
  EXPECT_THROW(rejudge_layered_mesh(now, cells, front, at_offsets, at_nodes, removed, spec.layers, wrong, verdict, gates),
               InternalError);
}

TEST(LayeredMesh, HeightsAreCumulative) {
  const std::vector<double> z = layer_heights(3, 0.1, 2.0);
  ASSERT_EQ(z.size(), 4u);
  EXPECT_DOUBLE_EQ(z[1], 0.1);
  EXPECT_DOUBLE_EQ(z[2], 0.3);
  EXPECT_DOUBLE_EQ(z[3], 0.7);
}

}  // namespace
}  // namespace lm
