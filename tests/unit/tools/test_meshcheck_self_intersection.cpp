// meshcheck's boundary_crossings(): a boundary that passes through itself is
// found, exactly, and a sound one (however its faces touch) is not.
#include <gtest/gtest.h>

#include <array>

#include "tests/unit/tools/block_mesh.hpp"
#include "tools/meshcheck/self_intersection.hpp"

namespace lm {
namespace {

// Two unit cubes as one mesh of two cells that share no face, the second
// moved by SHIFT.
Mesh two_cubes(const std::array<double, 3>& shift) {
  Mesh a = test::block(1, 1, 1);
  const Mesh b = test::block(1, 1, 1, [&](const std::array<double, 3>& p) {
    return std::array<double, 3>{p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]};
  });
  const std::uint32_t base = std::uint32_t(a.nodes.size());
  a.nodes.insert(a.nodes.end(), b.nodes.begin(), b.nodes.end());
  for (std::size_t f = 0; f < b.face_count(); ++f) {
    std::vector<std::uint32_t> nodes;
    for (std::uint64_t k = b.face_offsets[f]; k < b.face_offsets[f + 1]; ++k) nodes.push_back(b.face_nodes[k] + base);
    test::add(a, nodes, b.face_owner[f] + 1, -1);
  }
  test::finish(a, {CellType::Hex, CellType::Hex});
  return a;
}

TEST(MeshcheckSelfIntersection, CubesThatOverlapCrossAndCubesApartOrTouchingDoNot) {
  const BoundaryCrossings overlap = boundary_crossings(two_cubes({0.5, 0.25, 0.25}), 3);
  EXPECT_EQ(overlap.boundary_faces, 12u);
  EXPECT_EQ(overlap.triangles, 48u);
  // The overlap [0.5, 1] x [0.25, 1] x [0.25, 1] is bounded by the first cube's
  // +x, +y, +z faces and the second's -x, -y, -z ones; each of the first three
  // crosses the two of the others it is not parallel to: 6 pairs.
  EXPECT_EQ(overlap.face_pairs, 6u);
  ASSERT_EQ(overlap.first.size(), 3u);
  EXPECT_LT(overlap.first[0].a, overlap.first[0].b);
  EXPECT_LT(overlap.first[0].a, 6u);  // a face of the first cube first
  EXPECT_EQ(boundary_crossings(two_cubes({2, 0, 0})).face_pairs, 0u);
  // A block's boundary faces, which share nodes where they meet, never cross,
  // bent or not.
  EXPECT_EQ(boundary_crossings(test::block(3, 2, 2)).face_pairs, 0u);
  EXPECT_EQ(boundary_crossings(test::block(3, 2, 2, [](const std::array<double, 3>& p) {
              return std::array<double, 3>{p[0] + 0.3 * p[1] * p[1], p[1], p[2] + 0.1 * p[0]};
            })).face_pairs,
            0u);
}

// A cell whose node is pushed through its opposite side is folded over
// itself: its top face crosses its bottom face, which share no node. Cells
// bent however far without that are not, nor are those of a sound block.
TEST(MeshcheckSelfIntersection, ACellWithANodePushedThroughItsOppositeSideIsFolded) {
  const auto push_corner = [](const std::array<double, 3>& p) {
    const bool corner = p[0] == 1 && p[1] == 1 && p[2] == 1;
    return corner ? std::array<double, 3>{0.6, 0.6, -0.3} : p;
  };
  const Mesh folded = test::block(1, 1, 1, push_corner);
  const FoldedCells f = folded_cells(folded, cell_faces(folded));
  EXPECT_EQ(f.cells, 1u);
  ASSERT_EQ(f.first.size(), 1u);
  EXPECT_EQ(f.first[0], 0u);
  // The same corner pulled only halfway down (to z = 0.5): bent, not folded.
  const Mesh bent = test::block(1, 1, 1, [](const std::array<double, 3>& p) {
    const bool corner = p[0] == 1 && p[1] == 1 && p[2] == 1;
    return corner ? std::array<double, 3>{0.6, 0.6, 0.5} : p;
  });
  EXPECT_EQ(folded_cells(bent, cell_faces(bent)).cells, 0u);
  // The one-cell test layermesh's optimiser asks of the cells a move changes.
  EXPECT_TRUE(cell_folded(folded, cell_faces(folded).of(0)));
  EXPECT_FALSE(cell_folded(bent, cell_faces(bent).of(0)));
  const Mesh block = test::block(3, 2, 2, [](const std::array<double, 3>& p) {
    return std::array<double, 3>{p[0] + 0.3 * p[1] * p[1], p[1], p[2] + 0.1 * p[0]};
  });
  EXPECT_EQ(folded_cells(block, cell_faces(block)).cells, 0u);
  // KEEP bounds the cells listed, not the count: two folded cells of three.
  const Mesh row = test::block(3, 1, 1, [](const std::array<double, 3>& p) {
    if (p[1] == 1 && p[2] == 1 && (p[0] == 1 || p[0] == 3)) return std::array<double, 3>{p[0] - 0.4, 0.6, -0.3};
    return p;
  });
  const FoldedCells two = folded_cells(row, cell_faces(row), 1);
  EXPECT_EQ(two.cells, 2u);
  EXPECT_EQ(two.first.size(), 1u);
}

// A wall node moved so that its face lies across another: refused; a move
// that keeps a crossing there was before, or crosses nothing, is not.
TEST(MeshcheckSelfIntersection, AMoveThatLaysAFaceOverAnotherIsCaughtAndOnlyThat) {
  // Face 0: the unit square at z = 0. Face 1: the same square at z = 0.5,
  // nodes of its own; its node 4 is the one that moves.
  std::vector<std::array<double, 3>> points = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                               {0, 0, 0.5}, {1, 0, 0.5}, {1, 1, 0.5}, {0, 1, 0.5}};
  const std::vector<std::uint64_t> offsets = {0, 4, 8};
  const std::vector<std::uint32_t> nodes = {0, 1, 2, 3, 4, 5, 6, 7};
  const PolygonSet set{offsets.data(), nodes.data(), points.data()};
  const std::array<double, 3> start = points[4];
  // Node 4 pulled down through face 0: face 1 now pierces it.
  points[4] = {0.5, 0.5, -0.5};
  EXPECT_TRUE(move_crosses_anew(set, 4, start, {1}, {0}));
  // From there to another place through it: it crossed before, not anew.
  const std::array<double, 3> through = points[4];
  points[4] = {0.4, 0.6, -0.4};
  EXPECT_FALSE(move_crosses_anew(set, 4, through, {1}, {0}));
  // A move that stays clear of face 0.
  points[4] = {0, 0, 0.25};
  EXPECT_FALSE(move_crosses_anew(set, 4, start, {1}, {0}));
  // Faces listed as their own neighbours are not compared with themselves.
  points[4] = {0.5, 0.5, -0.5};
  EXPECT_FALSE(move_crosses_anew(set, 4, start, {1}, {1}));
}

// Three unit squares, each with nodes of its own: 0 at z = 0, 1 standing
// upright through it (x = 0.5), 2 far off; then 2 moved through 0 as well.
// The restricted search finds exactly the pairs with a polygon it is given.
TEST(MeshcheckSelfIntersection, CrossingPolygonsFindsEveryPairOrThoseTouchingTheGivenOnes) {
  std::vector<std::array<double, 3>> points = {
      {0, 0, 0},      {1, 0, 0},      {1, 1, 0},     {0, 1, 0},        // square 0
      {0.5, -1, -0.5}, {0.5, 2, -0.5}, {0.5, 2, 0.5}, {0.5, -1, 0.5},  // square 1, through 0
      {5, 5, 5},      {6, 5, 5},      {6, 6, 5},     {5, 6, 5}};       // square 2, far off
  const std::vector<std::uint64_t> offsets = {0, 4, 8, 12};
  const std::vector<std::uint32_t> nodes = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  const PolygonSet set{offsets.data(), nodes.data(), points.data()};
  const std::vector<std::uint64_t> all = {0, 1, 2};
  using Pairs = std::vector<std::pair<std::uint64_t, std::uint64_t>>;
  EXPECT_EQ(crossing_polygons(set, all), (Pairs{{0, 1}}));
  const std::vector<std::uint64_t> just_two = {2}, just_one = {1};
  EXPECT_EQ(crossing_polygons(set, all, &just_two), Pairs{});
  EXPECT_EQ(crossing_polygons(set, all, &just_one), (Pairs{{0, 1}}));
  // Square 2 brought down across square 0 along y = 0.5.
  for (int k = 8; k < 12; ++k) points[std::size_t(k)] = {points[std::size_t(k)][0] - 5.3, 0.5, points[std::size_t(k)][1] - 5.5};
  EXPECT_EQ(crossing_polygons(set, all), (Pairs{{0, 1}, {0, 2}, {1, 2}}));
  EXPECT_EQ(crossing_polygons(set, all, &just_two), (Pairs{{0, 2}, {1, 2}}));
  // Polygons left out of the subset are not looked at.
  const std::vector<std::uint64_t> without_one = {0, 2};
  EXPECT_EQ(crossing_polygons(set, without_one), (Pairs{{0, 2}}));
}

}  // namespace
}  // namespace lm
