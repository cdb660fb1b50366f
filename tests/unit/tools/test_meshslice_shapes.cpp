// meshslice on cells that are not convex (layermesh's merged and layered
// polyhedra): a cell's polygons follow its faces, and its fill leaves out what
// it wraps around.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "tests/unit/tools/block_mesh.hpp"
#include "tools/meshslice/meshslice.hpp"

namespace lm {
namespace {

// A 3 x 2 x 1 block whose cells other than the middle one of the top row
// (cell 4) are merged into one U-shaped cell 0 around it (cell 1): the faces
// between merged cells go, each remaining face keeps its nodes.
Mesh u_around_a_hex() {
  const Mesh block = test::block(3, 2, 1);
  const std::map<std::int64_t, std::int64_t> merged{{0, 0}, {1, 0}, {2, 0}, {3, 0}, {4, 1}, {5, 0}};
  Mesh m;
  m.nodes = block.nodes;
  for (std::size_t f = 0; f < block.face_count(); ++f) {
    const std::int64_t o = merged.at(block.face_owner[f]);
    const std::int64_t n = block.face_neighbour[f] < 0 ? -1 : merged.at(block.face_neighbour[f]);
    if (o == n) continue;
    std::vector<std::uint32_t> nodes(block.face_nodes.begin() + std::ptrdiff_t(block.face_offsets[f]),
                                     block.face_nodes.begin() + std::ptrdiff_t(block.face_offsets[f + 1]));
    // The owner must be the lower cell: the hex (1) owns no face toward the U (0).
    if (n >= 0 && n < o) {
      std::reverse(nodes.begin() + 1, nodes.end());
      test::add(m, nodes, n, o);
    } else {
      test::add(m, nodes, o, n);
    }
  }
  test::finish(m, {CellType::Polyhedron, CellType::Hex});
  return m;
}

double area(const MeshSlice& s, std::size_t polygon) {
  double a = 0;
  const std::uint64_t b = s.offsets[polygon], e = s.offsets[polygon + 1];
  for (std::uint64_t k = b; k < e; ++k) {
    const auto& p = s.points[k];
    const auto& q = s.points[k + 1 < e ? k + 1 : b];
    a += p[0] * q[1] - p[1] * q[0];
  }
  return a / 2;
}

TEST(MeshsliceShapes, ACellThatIsNotConvexIsDrawnAsItsFacesBoundIt) {
  const Mesh m = u_around_a_hex();
  const MeshSlice slice = slice_mesh(m, 2, 0.5);
  ASSERT_EQ(slice.cells_cut, 2u);
  ASSERT_EQ(slice.cells, (std::vector<std::int64_t>{0, 1}));
  // The U: its eight corners and the four points between the merged cells'
  // own outer faces, counter-clockwise, five unit squares; the hex: one.
  EXPECT_EQ(slice.offsets[1] - slice.offsets[0], 12u);
  EXPECT_DOUBLE_EQ(area(slice, 0), 5.0);
  EXPECT_EQ(slice.offsets[2] - slice.offsets[1], 4u);
  EXPECT_DOUBLE_EQ(area(slice, 1), 1.0);

  // Drawn 30 x 20 pixels over [0, 3] x [0, 2], the U blue, the hex red: the
  // hex's square is red, the U's arms and base blue, in every pixel (mesh
  // lines aside, which are drawn over the fill along the faces).
  const SliceColouring colours = colour_by_values(slice, {0.0, 1.0}, "v");
  const RgbImage image = draw_slice(slice, colours, SliceWindow{0, 0, 3, 2}, 30, 20);
  const auto pixel = [&](int col, int row) {
    const unsigned char* p = image.pixel(col, row);
    return std::array<unsigned char, 3>{p[0], p[1], p[2]};
  };
  // (The outline at the window's edges is drawn in its first and last rows and columns.)
  for (int row = 1; row < 19; ++row)
    for (int col = 1; col < 29; ++col) {
      if (row % 10 == 0 || col % 10 == 0) continue;  // on a mesh line
      const bool in_hex = col > 10 && col < 20 && row < 10;  // x in (1, 2), y in (1, 2): the image's top half
      EXPECT_EQ(pixel(col, row), in_hex ? colours.polygon[1] : colours.polygon[0]) << col << ", " << row;
    }
}

}  // namespace
}  // namespace lm
