// layermesh's last steps on cells outside the gates (node_optimiser.hpp,
// cell_merging.hpp), and the one-cell gate standing they share with meshcheck:
// a displaced node comes back inside the gates (a wall node staying on its
// wall), a cell too small for the gate merges into a neighbour, a failing
// part cut off from the rest goes whole, cells taken out near the wall come
// back where they cut a part off, and a thin failing cell is taken out
// as solid (within a budget) — each leaving a valid, closed mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <random>

#include "tests/unit/tools/block_mesh.hpp"
#include "tests/unit/tools/mesh_checks.hpp"
#include "tools/layermesh/cell_merging.hpp"
#include "tools/layermesh/node_optimiser.hpp"
#include "tools/meshcheck/meshcheck.hpp"
#include "tools/meshcheck/metrics.hpp"
#include "tools/meshcheck/self_intersection.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

std::size_t outside(const Mesh& m, const QualityGates& gates) {
  const std::vector<std::uint8_t> bad = cells_outside_gates(m, compute_quality(m), gates);
  return std::size_t(std::count(bad.begin(), bad.end(), 1));
}

std::uint32_t node_at(const Mesh& m, const Vec& p) {
  for (std::uint32_t v = 0; v < m.nodes.size(); ++v)
    if (m.nodes[v] == p) return v;
  ADD_FAILURE() << "no node at " << p[0] << " " << p[1] << " " << p[2];
  return 0;
}

// Nodes on the block's sides are fixed, the others free.
std::vector<NodeFreedom> interior_free(const Mesh& m) {
  std::vector<NodeFreedom> freedom(m.nodes.size(), NodeFreedom::Free);
  for (std::size_t f = 0; f < m.face_count(); ++f)
    if (m.face_neighbour[f] < 0)
      for (std::uint64_t k = m.face_offsets[f]; k < m.face_offsets[f + 1]; ++k)
        freedom[m.face_nodes[k]] = NodeFreedom::Fixed;
  return freedom;
}

TEST(LayermeshRepair, StandingOfOneCellIsMeshchecksVerdict) {
  // A block shaken hard enough that some cells fail: the one-cell functions
  // give compute_quality()'s numbers to the bit and cells_outside_gates()'s verdict.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  const Mesh m = test::block(6, 6, 6, [&](const Vec& p) {
    Vec q = p;
    if (p[0] > 0 && p[0] < 6 && p[1] > 0 && p[1] < 6 && p[2] > 0 && p[2] < 6)
      for (double& x : q) x += u(rng);
    return q;
  });
  const QualityMetrics q = compute_quality(m);
  const CellFaces cf = cell_faces(m);
  FaceGeometry fg;
  fg.centre.resize(m.face_count());
  fg.area.resize(m.face_count());
  for (std::size_t f = 0; f < m.face_count(); ++f) update_face_geometry(m, f, fg);
  CellGeometry cg;
  cg.centre.resize(m.cell_count());
  cg.volume.resize(m.cell_count());
  for (std::size_t c = 0; c < m.cell_count(); ++c) update_cell_geometry(m, fg, c, cf.of(c), cg);
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    ASSERT_EQ(fg.centre[f], q.face_centre[f]);
    ASSERT_EQ(fg.area[f], q.face_area_vector[f]);
    ASSERT_EQ(face_skewness(m, fg, cg, f), q.skewness[f]);
    ASSERT_GE(FaceSkewness(m, fg, cg, f).at_most(), q.skewness[f]);
    ASSERT_EQ(face_orthogonality(m, fg, cg, f), q.face_orthogonality[f]);
  }
  // Two sets of gates: orthogonal quality deciding, then skewness (whose
  // margins cell_standing() leaves out where a bound puts them above the
  // smallest, as it does angles).
  QualityGates by_quality;
  by_quality.min_orthogonal_quality = 0.5;
  QualityGates by_skewness;
  by_skewness.max_skewness = 0.35;
  by_skewness.max_boundary_skewness = 0.5;
  for (const QualityGates* judged_by : {&by_quality, &by_skewness}) {
    const QualityGates& gates = *judged_by;
    const std::vector<std::uint8_t> bad = cells_outside_gates(m, q, gates);
    std::size_t failing = 0, decided_by_skewness = 0;
    for (std::size_t c = 0; c < m.cell_count(); ++c) {
      ASSERT_EQ(cg.centre[c], q.cell_centre[c]);
      ASSERT_EQ(cg.volume[c], q.volume[c]);
      ASSERT_EQ(orthogonal_quality(m, fg, cg, c, cf.of(c)), q.fluent_orthogonal_quality[c]);
      const GateStanding s = cell_standing(m, fg, cg, c, cf.of(c), gates);
      ASSERT_EQ(s.outside > 0, bad[c] != 0) << "cell " << c;
      ASSERT_EQ(s.outside > 0, s.worst < 0) << "cell " << c;
      // Every margin of the cell's tests, each measured in full (cell_standing
      // leaves out angles and skewnesses that cannot be the smallest): the same
      // failing count and the same smallest margin, to the bit.
      std::uint64_t failing_tests = 0;
      double smallest = 1, smallest_skewness = 1;
      const auto take = [&](double margin) {
        failing_tests += !(margin >= 0);
        smallest = std::min(smallest, margin);
      };
      if (!(q.volume[c] > gates.min_volume)) take(-1);
      take(orthogonal_quality_margin(q.fluent_orthogonal_quality[c], gates));
      for (const std::size_t f : cf.of(c)) {
        const bool internal = m.face_neighbour[f] >= 0;
        if (internal) take(non_orthogonality_margin(q.non_orthogonality_deg[f], gates));
        const double skewness = skewness_margin(q.skewness[f], internal, gates);
        take(skewness);
        smallest_skewness = std::min(smallest_skewness, skewness);
      }
      ASSERT_EQ(s.outside, failing_tests) << "cell " << c;
      ASSERT_EQ(s.worst, smallest) << "cell " << c;
      failing += bad[c];
      decided_by_skewness += smallest_skewness == smallest && smallest >= 0;
    }
    EXPECT_EQ(cells_outside_gates(m, gates), bad);  // the geometry-only verdict is the same
    EXPECT_GT(failing, 5u);  // the test means something only if some fail
    EXPECT_LT(failing, m.cell_count());
    if (judged_by == &by_skewness) {
      EXPECT_GT(decided_by_skewness, 5u);  // passing cells whose smallest margin is a skewness
    }
  }
}

TEST(LayermeshRepair, DisplacedNodeComesBackInsideTheGates) {
  // The middle node of a 4^3 block pushed almost onto a corner of its cells.
  Mesh m = test::block(4, 4, 4);
  const std::uint32_t middle = node_at(m, {2, 2, 2});
  m.nodes[middle] = {2.92, 2.9, 2.95};
  const QualityGates gates;
  ASSERT_GT(outside(m, gates), 0u);
  const Mesh before = m;
  const NodeOptimisation r = optimise_nodes(m, interior_free(m), [](Vec&) { return true; }, gates, 10);
  EXPECT_EQ(r.outside_after, 0u);
  EXPECT_GT(r.outside_before, 0u);
  EXPECT_GT(r.moves, 0u);
  EXPECT_EQ(outside(m, gates), 0u);
  for (std::uint32_t v = 0; v < m.nodes.size(); ++v)
    if (interior_free(before)[v] == NodeFreedom::Fixed) {
      EXPECT_EQ(m.nodes[v], before.nodes[v]) << "a fixed node moved";
    }
  const test::MeshCheck check = test::check_mesh(m);
  EXPECT_EQ(check.non_positive_cells, 0u);
  EXPECT_NEAR(check.total_volume, 64, 1e-9);
}

TEST(LayermeshRepair, WallNodeMovesOnlyOnItsWall) {
  // A node of the z = 0 side pushed sideways along it: it may move, but only
  // to points the wall accepts (here: the plane z = 0).
  Mesh m = test::block(4, 4, 4);
  const std::uint32_t wall_node = node_at(m, {2, 2, 0});
  m.nodes[wall_node] = {2.97, 2.96, 0};
  QualityGates gates;
  gates.min_orthogonal_quality = 0.6;
  gates.max_boundary_skewness = 1;
  ASSERT_GT(outside(m, gates), 0u);
  std::vector<NodeFreedom> freedom = interior_free(m);
  freedom[wall_node] = NodeFreedom::OnWall;
  std::size_t wall_calls = 0;
  const auto onto_plane = [&](Vec& p) {
    ++wall_calls;
    p[2] = 0;
    return true;
  };
  const NodeOptimisation r = optimise_nodes(m, freedom, onto_plane, gates, 10);
  EXPECT_EQ(r.outside_after, 0u);
  EXPECT_EQ(outside(m, gates), 0u);
  EXPECT_GT(wall_calls, 0u);
  EXPECT_EQ(m.nodes[wall_node][2], 0.0);
  EXPECT_NE(m.nodes[wall_node], (Vec{2.97, 2.96, 0}));
}

TEST(LayermeshRepair, AColumnMovesWholeWithItsWallNode) {
  // A wall node of the z = 0 side and the node above it (a column's layer
  // node, its follower) shifted together along the wall: the follower may not
  // move by itself, the pair comes back as one, the follower by the leader's
  // displacement (so the column's height stays).
  Mesh m = test::block(4, 4, 4);
  const std::uint32_t wall_node = node_at(m, {2, 2, 0}), layer_node = node_at(m, {2, 2, 1});
  m.nodes[wall_node] = {2.9, 2.85, 0};
  m.nodes[layer_node] = {2.9, 2.85, 1};
  QualityGates gates;
  gates.min_orthogonal_quality = 0.6;
  gates.max_boundary_skewness = 1;
  ASSERT_GT(outside(m, gates), 0u);
  std::vector<NodeFreedom> freedom(m.nodes.size(), NodeFreedom::Fixed);
  freedom[wall_node] = NodeFreedom::OnWall;
  std::vector<std::uint32_t> leaders(m.nodes.size());
  for (std::uint32_t v = 0; v < m.nodes.size(); ++v) leaders[v] = v;
  leaders[layer_node] = wall_node;
  const auto onto_plane = [](Vec& p) {
    p[2] = 0;
    return true;
  };
  const Mesh before = m;
  const NodeOptimisation r = optimise_nodes(m, freedom, onto_plane, gates, 10, nullptr, &leaders);
  EXPECT_EQ(r.outside_after, 0u);
  EXPECT_EQ(outside(m, gates), 0u);
  EXPECT_EQ(m.nodes[wall_node][2], 0.0);
  EXPECT_NE(m.nodes[layer_node], before.nodes[layer_node]);
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(m.nodes[layer_node][a] - m.nodes[wall_node][a], a == 2 ? 1.0 : 0.0, 1e-12) << "the column bent";
  for (std::uint32_t v = 0; v < m.nodes.size(); ++v)
    if (v != wall_node && v != layer_node) {
      EXPECT_EQ(m.nodes[v], before.nodes[v]) << "a fixed node moved";
    }
  // Without the leader only the wall node moves, and the column leans.
  Mesh alone = before;
  optimise_nodes(alone, freedom, onto_plane, gates, 10);
  EXPECT_EQ(alone.nodes[layer_node], before.nodes[layer_node]);
  EXPECT_NE(alone.nodes[wall_node], before.nodes[wall_node]);
  // A follower must be fixed, and follow a leader that follows no one.
  std::vector<std::uint32_t> chain = leaders;
  chain[wall_node] = layer_node;
  Mesh bad = before;
  EXPECT_THROW(optimise_nodes(bad, freedom, onto_plane, gates, 10, nullptr, &chain), InternalError);
}

TEST(LayermeshRepair, CellBelowTheGateMergesIntoANeighbour) {
  // Three cells in a row; the middle one thinned to 0.1 by moving the plane
  // x = 1 to x = 1.9, under a volume gate of 0.5: it merges, the result is two
  // closed positive cells, the merged one a polyhedron holding both volumes.
  Mesh m = test::block(3, 1, 1, [](const Vec& p) { return Vec{p[0] == 1 ? 1.9 : p[0], p[1], p[2]}; });
  QualityGates gates;
  gates.min_volume = 0.5;
  ASSERT_EQ(outside(m, gates), 1u);
  std::vector<std::int64_t> survivor, face_to;
  const std::size_t faces_before = m.face_count();
  const CellMerging r = merge_outside_cells(m, std::vector<std::uint8_t>(3, 1), gates, 4, survivor, face_to);
  EXPECT_EQ(r.merges, 1u);
  EXPECT_EQ(r.outside_before, 1u);
  EXPECT_EQ(r.outside_after, 0u);
  ASSERT_EQ(m.cell_count(), 2u);
  EXPECT_EQ(mesh_problem(m), "");
  EXPECT_EQ(outside(m, gates), 0u);
  // Into the third: merged with the first, the split sides' faces beyond the
  // long cell's middle would be more skewed (boundary skewness 4.75 against 2.5).
  EXPECT_EQ(survivor, (std::vector<std::int64_t>{0, 2}));
  EXPECT_EQ(m.cell_type[0], CellType::Hex);
  EXPECT_EQ(m.cell_type[1], CellType::Polyhedron);
  ASSERT_EQ(face_to.size(), faces_before);
  EXPECT_EQ(std::count(face_to.begin(), face_to.end(), -1), 1);  // the face between them
  const test::MeshCheck check = test::check_mesh(m);
  EXPECT_EQ(check.open_cells, 0u);
  EXPECT_EQ(check.non_manifold_cells, 0u);
  EXPECT_EQ(check.non_positive_cells, 0u);
  EXPECT_NEAR(check.volume[1], 1.1, 1e-12);
  EXPECT_NEAR(check.total_volume, 3.0, 1e-12);
  // A cell that may not merge stays as it was.
  Mesh kept = test::block(3, 1, 1, [](const Vec& p) { return Vec{p[0] == 1 ? 1.9 : p[0], p[1], p[2]}; });
  const CellMerging none = merge_outside_cells(kept, {1, 0, 1}, gates, 4, survivor, face_to);
  EXPECT_EQ(none.merges, 0u);
  EXPECT_EQ(kept.cell_count(), 3u);
}

// A and B in one mesh, B's cells and nodes after A's, no face between them.
Mesh side_by_side(const Mesh& a, const Mesh& b) {
  Mesh m = a;
  const auto nodes = std::uint32_t(a.nodes.size());
  const auto cells = std::int64_t(a.cell_count());
  m.nodes.insert(m.nodes.end(), b.nodes.begin(), b.nodes.end());
  for (std::size_t f = 0; f < b.face_count(); ++f) {
    for (std::uint64_t k = b.face_offsets[f]; k < b.face_offsets[f + 1]; ++k) m.face_nodes.push_back(b.face_nodes[k] + nodes);
    m.face_offsets.push_back(m.face_nodes.size());
    m.face_owner.push_back(b.face_owner[f] + cells);
    m.face_neighbour.push_back(b.face_neighbour[f] < 0 ? -1 : b.face_neighbour[f] + cells);
    m.face_zone.push_back(b.face_zone[f]);
  }
  m.cell_type.insert(m.cell_type.end(), b.cell_type.begin(), b.cell_type.end());
  m.cell_key.insert(m.cell_key.end(), b.cell_key.begin(), b.cell_key.end());
  m.cell_zone.insert(m.cell_zone.end(), b.cell_zone.begin(), b.cell_zone.end());
  return m;
}

TEST(LayermeshRepair, FailingDetachedPartGoesWhole) {
  // A 4^3 block and, apart from it, a slab of 32 cells each 0.4 wide.
  const Mesh big = test::block(4, 4, 4);
  const Mesh small = test::block(4, 4, 2, [](const Vec& p) { return Vec{10 + 0.4 * p[0], p[1], p[2]}; });
  Mesh m = side_by_side(big, small);
  ASSERT_EQ(mesh_problem(m), "");
  QualityGates gates;
  std::vector<std::int64_t> survivor, face_to;
  const std::vector<std::uint8_t> thin(96, 1);
  // Inside the gates: nothing goes.
  Mesh passing = m;
  EXPECT_EQ(drop_detached_parts(passing, thin, gates, survivor, face_to).parts, 0u);
  EXPECT_EQ(passing.cell_count(), 96u);
  // Failing but not thin (a cavity with room in it, more than a speck): it stays.
  gates.min_volume = 0.5;
  Mesh roomy = m;
  std::vector<std::uint8_t> not_thin = thin;
  not_thin[64] = 0;
  EXPECT_EQ(drop_detached_parts(roomy, not_thin, gates, survivor, face_to).parts, 0u);
  EXPECT_EQ(roomy.cell_count(), 96u);
  // The thin slab under a volume gate of 0.5 goes, with its nodes; the block stays as it was.
  const DroppedParts d = drop_detached_parts(m, thin, gates, survivor, face_to);
  EXPECT_EQ(d.parts, 1u);
  EXPECT_EQ(d.cells, 32u);
  EXPECT_EQ(mesh_problem(m), "");
  EXPECT_EQ(m.cell_count(), 64u);
  EXPECT_EQ(m.nodes, big.nodes);
  EXPECT_EQ(m.face_nodes, big.face_nodes);
  EXPECT_EQ(survivor.size(), 64u);
  EXPECT_EQ(outside(m, gates), 0u);
  // A failing speck of one cell goes even when not thin: too small to carry any flow.
  Mesh speck = side_by_side(big, test::block(1, 1, 1, [](const Vec& p) { return Vec{10 + 0.4 * p[0], p[1], p[2]}; }));
  std::vector<std::uint8_t> speck_not_thin(65, 1);
  speck_not_thin[64] = 0;
  const DroppedParts s = drop_detached_parts(speck, speck_not_thin, gates, survivor, face_to);
  EXPECT_EQ(s.parts, 1u);
  EXPECT_EQ(speck.cell_count(), 64u);
  // And even when it passes the gates: sealed off, it carries no flow.
  Mesh sound_speck = side_by_side(big, test::block(1, 1, 1, [](const Vec& p) { return Vec{10 + p[0], p[1], p[2]}; }));
  ASSERT_EQ(outside(sound_speck, gates), 0u);
  EXPECT_EQ(drop_detached_parts(sound_speck, speck_not_thin, gates, survivor, face_to).parts, 1u);
  EXPECT_EQ(sound_speck.cell_count(), 64u);
}

// 3 x 3 x 1 cubes whose middle cell is squeezed to 0.4 wide in x (its
// neighbours in y become trapezoids of 0.7, those in x widen to 1.3).
Mesh squeezed_middle() {
  return test::block(3, 3, 1, [](const Vec& p) {
    Vec q = p;
    if (p[1] >= 1 && p[1] <= 2 && (p[0] == 1 || p[0] == 2)) q[0] = p[0] == 1 ? 1.3 : 1.7;
    return q;
  });
}

TEST(LayermeshRepair, ThinCellOutsideTheGatesIsTakenOutAsSolid) {
  Mesh m = squeezed_middle();
  QualityGates gates;
  gates.min_volume = 0.5;
  ASSERT_EQ(outside(m, gates), 1u);
  const std::vector<std::int32_t> zone(9, test::kWall);
  std::vector<std::int64_t> survivor, face_to;
  std::vector<std::uint64_t> per_zone;
  const FilledCells r = fill_outside_cells(m, std::vector<std::uint8_t>(9, 1), std::vector<std::uint8_t>(9, 1), zone, gates, 6, 100, survivor, face_to, per_zone);
  EXPECT_EQ(r.cells, 1u);
  EXPECT_EQ(r.outside_after, 0u);
  EXPECT_EQ(r.gave_up_after, 0u);
  ASSERT_EQ(per_zone.size(), std::size_t(test::kWall) + 1);
  EXPECT_EQ(per_zone[std::size_t(test::kWall)], 1u);
  ASSERT_EQ(m.cell_count(), 8u);
  EXPECT_EQ(survivor, (std::vector<std::int64_t>{0, 1, 2, 3, 5, 6, 7, 8}));
  EXPECT_EQ(mesh_problem(m), "");
  EXPECT_EQ(outside(m, gates), 0u);
  // The middle's four sides are now boundary faces of the cells around it,
  // in the zone given, facing out of them: every cell closed and positive,
  // the boundary (with the hole through the middle) watertight.
  std::size_t boundary = 0, in_wall = 0;
  for (std::size_t f = 0; f < m.face_count(); ++f)
    if (m.face_neighbour[f] < 0) ++boundary, in_wall += m.face_zone[f] == test::kWall;
  EXPECT_EQ(boundary, 3u * 3 * 2 + 3 * 4 - 2 + 4);  // 18 top and bottom less 2, 12 sides, 4 new
  EXPECT_EQ(in_wall, boundary);
  const test::MeshCheck check = test::check_mesh(m);
  EXPECT_EQ(check.open_cells, 0u);
  EXPECT_EQ(check.non_manifold_cells, 0u);
  EXPECT_EQ(check.non_positive_cells, 0u);
  EXPECT_EQ(check.open_boundary_edges, 0u);
  EXPECT_NEAR(check.total_volume, 9 - 0.4, 1e-12);
  // A cell that is not thin stays, outside the gates.
  Mesh roomy = squeezed_middle();
  std::vector<std::uint8_t> fillable(9, 1);
  fillable[4] = 0;
  EXPECT_EQ(fill_outside_cells(roomy, fillable, fillable, zone, gates, 6, 100, survivor, face_to, per_zone).cells, 0u);
  EXPECT_EQ(roomy.cell_count(), 9u);
  EXPECT_EQ(outside(roomy, gates), 1u);
}

// The largest boundary skewness of cell C's boundary faces.
double boundary_skewness_of(const Mesh& m, std::size_t c) {
  const QualityMetrics q = compute_quality(m);
  double worst = 0;
  for (std::size_t f = 0; f < m.face_count(); ++f)
    if (m.face_neighbour[f] < 0 && std::size_t(m.face_owner[f]) == c) worst = std::max(worst, q.skewness[f]);
  return worst;
}

TEST(LayermeshRepair, ACellLeftAtTheWallByTheFillingMayGoInTheNextRound) {
  // Three cells in a row; the first is thin (outside a volume gate), the
  // face it shares with the second slants. Once the first is taken out, that
  // face is a boundary face of the second, more skewed than the boundary
  // skewness gate allows: the second, not fillable at the start (not thin,
  // no wall face), is now at the wall and goes in the next round.
  const auto slanted = [] {
    return test::block(3, 1, 1, [](const Vec& p) {
      Vec q = p;
      if (p[0] == 1) q[0] = 0.3 + 0.25 * (2 * p[1] - 1);
      return q;
    });
  };
  QualityGates gates;
  gates.min_volume = 0.5;
  const std::vector<std::int32_t> zone(3, test::kWall);
  const std::vector<std::uint8_t> only_first{1, 0, 0};
  std::vector<std::int64_t> survivor, face_to;
  std::vector<std::uint64_t> per_zone;
  // Without a boundary skewness gate, the first goes alone; the second's new
  // wall face is skewed beyond anything the two kept cells had.
  Mesh alone = slanted();
  const double before = std::max(boundary_skewness_of(alone, 1), boundary_skewness_of(alone, 2));
  gates.max_boundary_skewness = 1e9;
  ASSERT_EQ(fill_outside_cells(alone, only_first, only_first, zone, gates, 6, 100, survivor, face_to, per_zone).cells, 1u);
  const double after = boundary_skewness_of(alone, 0);  // the second cell, now first
  ASSERT_GT(after, 1.2 * before);
  // With the gate between the two, the second follows the first.
  gates.max_boundary_skewness = std::sqrt(before * after);
  Mesh m = slanted();
  ASSERT_EQ(outside(m, gates), 1u);
  const FilledCells r = fill_outside_cells(m, only_first, only_first, zone, gates, 6, 100, survivor, face_to, per_zone);
  EXPECT_EQ(r.cells, 2u);
  EXPECT_EQ(r.rounds, 2);
  EXPECT_EQ(r.outside_after, 0u);
  EXPECT_EQ(survivor, (std::vector<std::int64_t>{2}));
  EXPECT_EQ(mesh_problem(m), "");
}

// The centres of a mesh's cells: the mean of their faces' nodes, as layermesh takes them.
std::vector<std::array<double, 3>> node_means(const Mesh& m) {
  std::vector<std::array<double, 3>> centre(m.cell_count(), {0, 0, 0});
  std::vector<double> count(m.cell_count(), 0);
  for (std::size_t f = 0; f < m.face_count(); ++f)
    for (std::uint64_t k = m.face_offsets[f]; k < m.face_offsets[f + 1]; ++k)
      for (const std::int64_t c : {m.face_owner[f], m.face_neighbour[f]})
        if (c >= 0) {
          for (int i = 0; i < 3; ++i) centre[std::size_t(c)][i] += m.nodes[m.face_nodes[k]][i];
          ++count[std::size_t(c)];
        }
  for (std::size_t c = 0; c < centre.size(); ++c)
    for (double& x : centre[c]) x /= count[c];
  return centre;
}

TEST(LayermeshRepair, CellsAcrossAThinWallAreFoundInTheBody) {
  // Four unit cubes along x. A wall 0.1 thick at x 2.7 .. 2.8 lies inside
  // cell 2 (centre x 2.5, in the fluid): the way to its x = 3 nodes goes
  // into the wall and out again, so the cell spans it. Cell 3 (centre 3.5)
  // reaches its x = 3 side without meeting the body.
  const Mesh m = test::block(4, 1, 1);
  const CellFaces cf = cell_faces(m);
  const auto centre = node_means(m);
  const double voxel = 0.01;
  const auto thin_wall = [](const std::array<double, 3>& x, double& phi) {
    phi = std::abs(x[0] - 2.75) - 0.05;
    return true;
  };
  std::vector<std::uint8_t> in_body(4, 0);
  EXPECT_EQ(judge_cells_in_body(m, cf, centre, voxel, 0, 4, thin_wall, in_body), 1u);
  EXPECT_EQ(in_body, (std::vector<std::uint8_t>{0, 0, 1, 0}));

  // The body beyond x 2.95: cell 2's way to its x = 3 nodes goes in and stops
  // there (a face across a rounded edge would): not spanning. Cell 3's centre
  // is in the body.
  const auto half_space = [](const std::array<double, 3>& x, double& phi) {
    phi = 2.95 - x[0];
    return true;
  };
  std::fill(in_body.begin(), in_body.end(), 0);
  EXPECT_EQ(judge_cells_in_body(m, cf, centre, voxel, 0, 4, half_space, in_body), 0u);
  EXPECT_EQ(in_body, (std::vector<std::uint8_t>{0, 0, 0, 1}));

  // Where the distance is not known (outside the field's band) nothing is judged.
  const auto unknown = [](const std::array<double, 3>&, double&) { return false; };
  std::fill(in_body.begin(), in_body.end(), 0);
  EXPECT_EQ(judge_cells_in_body(m, cf, centre, voxel, 0, 4, unknown, in_body), 0u);
  EXPECT_EQ(in_body, (std::vector<std::uint8_t>(4, 0)));
  // Only the range asked for is judged.
  EXPECT_EQ(judge_cells_in_body(m, cf, centre, voxel, 0, 2, thin_wall, in_body), 0u);
}

TEST(LayermeshRepair, ACellLyingInTheBodyGoesWhateverTheGates) {
  // Every cell passes the gates, but the caller found the first one in the
  // body: it goes in the first round, as if solid, and the rest stay.
  Mesh m = test::block(4, 1, 1);
  const QualityGates gates;
  ASSERT_EQ(outside(m, gates), 0u);
  const std::vector<std::uint8_t> none(4, 0);
  const std::vector<std::int32_t> zone(4, test::kWall);
  std::vector<std::int64_t> survivor, face_to;
  std::vector<std::uint64_t> per_zone;
  const FilledCells r = fill_outside_cells(m, none, none, zone, gates, 6, 100, survivor, face_to, per_zone,
                                           std::vector<std::uint8_t>{1, 0, 0, 0});
  EXPECT_EQ(r.cells, 1u);
  EXPECT_EQ(r.in_solid, 1u);
  EXPECT_EQ(r.outside_after, 0u);
  EXPECT_EQ(survivor, (std::vector<std::int64_t>{1, 2, 3}));
  EXPECT_EQ(mesh_problem(m), "");
  // Without the judgement nothing goes.
  Mesh kept = test::block(4, 1, 1);
  EXPECT_EQ(fill_outside_cells(kept, none, none, zone, gates, 6, 100, survivor, face_to, per_zone).cells, 0u);
  EXPECT_EQ(kept.cell_count(), 4u);
}

TEST(LayermeshRepair, CellsWhoseWallsCrossOtherWallsGo) {
  // A block of 48 cubes and one of 32 laid half a cell into it (a
  // mesh folded over itself, as where the walls on both sides of a thin gap
  // were laid through each other): every cell is inside the gates, but the
  // walls cross. With crossing walls asked for, the cells of the first
  // block's last layer that may go (the fillable ones) go, round after round
  // as their neighbours' walls come to cross, until no wall crosses; the
  // second block stays whole. Without, nothing goes.
  const auto folded = [] {
    return side_by_side(test::block(6, 4, 2), test::block(4, 4, 2, [](const Vec& p) {
                          return Vec{p[0] + 5.5, p[1] + 0.25, p[2] + 0.25};
                        }));
  };
  Mesh m = folded();
  ASSERT_EQ(mesh_problem(m), "");
  ASSERT_EQ(m.cell_count(), 80u);
  const QualityGates gates;
  ASSERT_EQ(outside(m, gates), 0u);
  ASSERT_GT(boundary_crossings(m).face_pairs, 0u);
  // Fillable: the first block's cells between x = 5 and 6.
  const QualityMetrics q = compute_quality(m);
  std::vector<std::uint8_t> last_layer(80, 0);
  for (std::size_t c = 0; c < 48; ++c) last_layer[c] = q.cell_centre[c][0] > 5;
  ASSERT_EQ(std::count(last_layer.begin(), last_layer.end(), 1), 8);
  const std::vector<std::uint8_t> thin(80, 0);
  const std::vector<std::int32_t> zone(80, test::kWall);
  std::vector<std::int64_t> survivor, face_to;
  std::vector<std::uint64_t> per_zone;
  const FilledCells r =
      fill_outside_cells(m, thin, last_layer, zone, gates, 12, 100, survivor, face_to, per_zone, {}, true);
  EXPECT_GT(r.cells, 0u);
  EXPECT_LE(r.cells, 8u);
  EXPECT_EQ(r.crossing, r.cells);
  // The place given is a wall face of the first block's last layer, which ends at x = 6.
  EXPECT_GE(r.first_crossing_at[0], 5.0);
  EXPECT_LE(r.first_crossing_at[0], 6.0);
  EXPECT_EQ(r.parts, 0u);
  EXPECT_EQ(mesh_problem(m), "");
  EXPECT_EQ(boundary_crossings(m).face_pairs, 0u);
  // What went is of the last layer; everything else stays.
  ASSERT_EQ(survivor.size(), 80 - r.cells);
  std::vector<std::uint8_t> stays(80, 0);
  for (const std::int64_t c : survivor) stays[std::size_t(c)] = 1;
  for (std::size_t c = 0; c < 80; ++c) EXPECT_TRUE(stays[c] || last_layer[c]) << "cell " << c;
  Mesh kept = folded();
  EXPECT_EQ(fill_outside_cells(kept, thin, last_layer, zone, gates, 12, 100, survivor, face_to, per_zone).cells, 0u);
  EXPECT_GT(boundary_crossings(kept).face_pairs, 0u);
}

TEST(LayermeshRepair, APartSealedOffFromTheDomainGoes) {
  // Two blocks apart: the first has a face on a side of the domain (zone 5,
  // not the body's), the second only the body's walls: the second goes.
  Mesh m = side_by_side(test::block(2, 2, 2), test::block(1, 1, 2, [](const Vec& p) { return Vec{5 + p[0], p[1], p[2]}; }));
  ASSERT_EQ(m.cell_count(), 10u);
  std::vector<std::uint8_t> body(std::size_t(test::kWall) + 1, 0);
  body[std::size_t(test::kWall)] = 1;
  std::vector<std::int64_t> survivor, face_to;
  // Only the body's walls anywhere: nothing to tell the domain by, all stays.
  Mesh walls_only = m;
  EXPECT_EQ(drop_sealed_parts(walls_only, body, survivor, face_to).parts, 0u);
  EXPECT_EQ(walls_only.cell_count(), 10u);
  m.zones.push_back({5, ZoneKind::Boundary, "side", "symmetry"});
  for (std::size_t f = 0; f < m.face_count(); ++f)
    if (m.face_neighbour[f] < 0 && m.face_owner[f] == 0) {
      m.face_zone[f] = 5;
      break;
    }
  const DroppedParts d = drop_sealed_parts(m, body, survivor, face_to);
  EXPECT_EQ(d.parts, 1u);
  EXPECT_EQ(d.cells, 2u);
  EXPECT_EQ(m.cell_count(), 8u);
  EXPECT_EQ(survivor, (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5, 6, 7}));
  EXPECT_EQ(mesh_problem(m), "");
  // One part: nothing to drop.
  EXPECT_EQ(drop_sealed_parts(m, body, survivor, face_to).parts, 0u);
}

TEST(LayermeshRepair, CellsTakenOutThatCutAPartOffComeBackOnTheShortestWays) {
  // A 9 x 5 x 2 plate, cell (i, j, k) = i + 9 j + 45 k. Taken out: column
  // i = 4 whole (it cuts the plate in two) and column i = 6 at j = 0..3 (a
  // wall beside a part that cuts nothing off).
  const Mesh m = test::block(9, 5, 2);
  const auto cell = [](int i, int j, int k) { return std::size_t(i + 9 * j + 45 * k); };
  const auto take_out = [&](std::vector<std::uint8_t>& r, int i, int j_end) {
    for (int k = 0; k < 2; ++k)
      for (int j = 0; j < j_end; ++j) r[cell(i, j, k)] = 1;
  };
  std::vector<std::uint8_t> removed(m.cell_count(), 0);
  take_out(removed, 4, 5);
  take_out(removed, 6, 4);
  const std::vector<std::uint8_t> all_may_return(m.cell_count(), 1);
  // The left part (40 cells, the largest) and the right one (32: the cells
  // of column 6 that went leave it joined along j = 4) are joined through
  // column 4: each of its ten cells is a shortest way of one cell, so all
  // ten come back; column 6 cut nothing off and stays out.
  {
    std::vector<std::uint8_t> r = removed;
    EXPECT_EQ(reconnect_kept_cells(m, r, all_may_return, 4), 10u);
    for (int k = 0; k < 2; ++k)
      for (int j = 0; j < 5; ++j) {
        EXPECT_EQ(r[cell(4, j, k)], 0) << j << " " << k;
        if (j < 4) {
          EXPECT_EQ(r[cell(6, j, k)], 1) << j << " " << k;
        }
      }
  }
  // Cells that may not come back (cut cells, cells with a wall face) make
  // no way: only (4, 4, 0) may, so only it returns.
  {
    std::vector<std::uint8_t> r = removed, may_return(m.cell_count(), 0);
    may_return[cell(4, 4, 0)] = 1;
    EXPECT_EQ(reconnect_kept_cells(m, r, may_return, 4), 1u);
    EXPECT_EQ(r[cell(4, 4, 0)], 0);
    EXPECT_EQ(std::count(r.begin(), r.end(), 1), 17);
  }
  // A cut two cells deep (columns 3 and 4) and ways of at most one cell:
  // nothing comes back; with two, the twenty cells of both columns.
  {
    std::vector<std::uint8_t> r = removed;
    take_out(r, 3, 5);
    const std::vector<std::uint8_t> before = r;
    EXPECT_EQ(reconnect_kept_cells(m, r, all_may_return, 1), 0u);
    EXPECT_EQ(r, before);
    EXPECT_EQ(reconnect_kept_cells(m, r, all_may_return, 2), 20u);
  }
  // A speck cut off (column 8 alone, 10 cells) is left to go later; and
  // where nothing is cut off, nothing comes back.
  {
    std::vector<std::uint8_t> r(m.cell_count(), 0);
    take_out(r, 7, 5);
    EXPECT_EQ(reconnect_kept_cells(m, r, all_may_return, 4), 0u);
    std::fill(r.begin(), r.end(), 0);
    take_out(r, 6, 4);
    EXPECT_EQ(reconnect_kept_cells(m, r, all_may_return, 4), 0u);
  }
}

TEST(LayermeshRepair, FillingOverItsBudgetTakesNothingOut) {
  // Under a floor no cell keeps, taking out every failing cell would empty
  // the mesh: over the budget nothing is taken out and the mesh stays.
  Mesh m = squeezed_middle();
  const Mesh before = m;
  QualityGates gates;
  gates.min_volume = 2;
  std::vector<std::int64_t> survivor, face_to;
  std::vector<std::uint64_t> per_zone;
  const FilledCells r = fill_outside_cells(m, std::vector<std::uint8_t>(9, 1), std::vector<std::uint8_t>(9, 1), std::vector<std::int32_t>(9, test::kWall),
                                           gates, 6, 3, survivor, face_to, per_zone);
  EXPECT_EQ(r.cells, 0u);
  EXPECT_GT(r.gave_up_after, 3u);
  EXPECT_EQ(m.cell_count(), 9u);
  EXPECT_EQ(m.nodes, before.nodes);
  EXPECT_EQ(m.face_nodes, before.face_nodes);
  EXPECT_EQ(survivor, (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8}));
}

}  // namespace
}  // namespace lm
