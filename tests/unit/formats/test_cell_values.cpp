// formats/cell_values: a column of per-cell numbers as text.
#include <gtest/gtest.h>

#include <cmath>

#include "formats/cell_values.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

TEST(CellValues, NumbersInOrderAcrossLinesWithCommentsAndNan) {
  const std::vector<double> v = parse_cell_values("# speed\n1 2.5\n\n  nan\t-3e2 # the last\n0x10\n", "s.txt");
  ASSERT_EQ(v.size(), 5u);
  EXPECT_EQ(v[0], 1);
  EXPECT_EQ(v[1], 2.5);
  EXPECT_TRUE(std::isnan(v[2]));
  EXPECT_EQ(v[3], -300);
  EXPECT_EQ(v[4], 16);
  EXPECT_TRUE(parse_cell_values("", "s.txt").empty());
  EXPECT_TRUE(parse_cell_values("# nothing\n", "s.txt").empty());
  EXPECT_EQ(parse_cell_values("7#comment right after", "s.txt"), std::vector<double>{7});
}

TEST(CellValues, AWordThatIsNoNumberNamesItsLine) {
  try {
    parse_cell_values("1\n2\n# three\n3 4,5\n", "s.txt");
    FAIL() << "no error";
  } catch (const BadInputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("s.txt line 4: '4,5' is not a number", 0), 0u) << e.what();
  }
  EXPECT_THROW(parse_cell_values(std::string("1 \0 2", 5), "s.txt"), BadInputError);
}

}  // namespace
}  // namespace lm
