// meshslice's colourings: values given per cell colour the slice exactly as the
// same values stored as a cell field do, and a given range clamps.
#include <gtest/gtest.h>

#include "tests/unit/tools/block_mesh.hpp"
#include "tools/meshslice/meshslice.hpp"

namespace lm {
namespace {

TEST(MeshsliceColour, ValuesPerCellColourAsTheSameCellField) {
  Mesh m = test::block(4, 3, 2);
  std::vector<double> per_cell(m.cell_count());
  for (std::size_t c = 0; c < per_cell.size(); ++c) per_cell[c] = 0.5 * double(c) - 3;
  m.fields.push_back({"f", FieldLocation::Cell, 1, per_cell});
  const MeshSlice slice = slice_mesh(m, 2, 0.5);
  ASSERT_EQ(slice.cells.size(), 12u);
  const SliceColouring field = colour_by_field(m, slice, "f");
  const SliceColouring values = colour_by_values(slice, per_cell, "f.txt");
  EXPECT_EQ(values.polygon, field.polygon);
  EXPECT_EQ(values.lo, field.lo);
  EXPECT_EQ(values.hi, field.hi);
  EXPECT_EQ(values.lo, -3);
  EXPECT_EQ(values.hi, 0.5 * 11 - 3);
  EXPECT_EQ(values.by, "f.txt");
  // Over a range half as wide, the upper half of the cells all take the red end.
  const double range[2] = {-3, 0.5 * 5.5 - 3};
  const SliceColouring clamped = colour_by_values(slice, per_cell, "f.txt", range);
  EXPECT_EQ(clamped.lo, range[0]);
  EXPECT_EQ(clamped.hi, range[1]);
  for (std::size_t i = 6; i < 12; ++i) EXPECT_EQ(clamped.polygon[i], clamped.polygon[11]) << i;
  EXPECT_NE(clamped.polygon[0], clamped.polygon[11]);
  EXPECT_EQ(colour_by_field(m, slice, "f", range).polygon, clamped.polygon);
}

}  // namespace
}  // namespace lm
