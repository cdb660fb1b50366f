// Tests for libcommon/morton, each checked against a deliberately naive
// reference written here: bit-by-bit interleaving, and neighbours computed by
// stepping in the brick's global integer coordinates.
#include "libcommon/morton.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include "libcommon/errors.hpp"

namespace {

using lm::Brick;
using lm::kMaxLevel;
using lm::kRootLength;
using lm::OctKey;

// ---- Naive reference -------------------------------------------------------

std::uint64_t naive_encode(std::uint32_t x, std::uint32_t y, std::uint32_t z) {
  std::uint64_t m = 0;
  for (int bit = 0; bit < kMaxLevel; ++bit) {
    m |= std::uint64_t{(x >> bit) & 1u} << (3 * bit);
    m |= std::uint64_t{(y >> bit) & 1u} << (3 * bit + 1);
    m |= std::uint64_t{(z >> bit) & 1u} << (3 * bit + 2);
  }
  return m;
}

void naive_decode(std::uint64_t m, std::uint32_t& x, std::uint32_t& y, std::uint32_t& z) {
  x = y = z = 0;
  for (int bit = 0; bit < kMaxLevel; ++bit) {
    x |= static_cast<std::uint32_t>((m >> (3 * bit)) & 1) << bit;
    y |= static_cast<std::uint32_t>((m >> (3 * bit + 1)) & 1) << bit;
    z |= static_cast<std::uint32_t>((m >> (3 * bit + 2)) & 1) << bit;
  }
}

std::uint32_t naive_size(int level) { return kRootLength >> level; }

// A cell in plain coordinates, independent of the Morton machinery.
struct PlainCell {
  std::uint32_t tree;
  std::uint32_t x, y, z;
  int level;
};

PlainCell to_plain(const OctKey& key) {
  PlainCell cell{key.tree, 0, 0, 0, key.level};
  naive_decode(key.morton, cell.x, cell.y, cell.z);
  return cell;
}

OctKey from_plain(const PlainCell& cell) {
  return OctKey{cell.tree, naive_encode(cell.x, cell.y, cell.z),
                static_cast<std::uint8_t>(cell.level)};
}

// The sequence of child indices from the root down to the cell. Lexicographic
// comparison of (tree, path), with a prefix first, is exactly the preorder.
std::vector<int> naive_path(const PlainCell& cell) {
  std::vector<int> path;
  for (int depth = 1; depth <= cell.level; ++depth) {
    const int bit = kMaxLevel - depth;
    path.push_back(static_cast<int>(((cell.x >> bit) & 1) | (((cell.y >> bit) & 1) << 1) |
                                    (((cell.z >> bit) & 1) << 2)));
  }
  return path;
}

bool naive_preorder_less(const OctKey& a, const OctKey& b) {
  if (a.tree != b.tree) return a.tree < b.tree;
  return naive_path(to_plain(a)) < naive_path(to_plain(b));
}

// d strictly inside a, by coordinate containment.
bool naive_is_ancestor(const OctKey& a, const OctKey& d) {
  const PlainCell pa = to_plain(a);
  const PlainCell pd = to_plain(d);
  if (pa.tree != pd.tree || pa.level >= pd.level) return false;
  const std::uint32_t size = naive_size(pa.level);
  return pd.x >= pa.x && pd.x < pa.x + size && pd.y >= pa.y && pd.y < pa.y + size && pd.z >= pa.z &&
         pd.z < pa.z + size;
}

// Neighbour by stepping in global coordinates of the brick, with plain
// division and remainder to split them back into tree and local parts.
std::optional<OctKey> naive_neighbour(const Brick& brick, const OctKey& key, int dx, int dy,
                                      int dz) {
  const PlainCell cell = to_plain(key);
  const std::int64_t root = kRootLength;
  const std::int64_t tx = cell.tree % brick.nx;
  const std::int64_t ty = (cell.tree / brick.nx) % brick.ny;
  const std::int64_t tz = cell.tree / (std::int64_t{brick.nx} * brick.ny);
  const std::int64_t size = naive_size(cell.level);
  const std::int64_t gx = tx * root + cell.x + dx * size;
  const std::int64_t gy = ty * root + cell.y + dy * size;
  const std::int64_t gz = tz * root + cell.z + dz * size;
  if (gx < 0 || gy < 0 || gz < 0) return std::nullopt;
  if (gx >= brick.nx * root || gy >= brick.ny * root || gz >= brick.nz * root) return std::nullopt;
  PlainCell result;
  result.tree =
      static_cast<std::uint32_t>(gx / root + brick.nx * (gy / root + brick.ny * (gz / root)));
  result.x = static_cast<std::uint32_t>(gx % root);
  result.y = static_cast<std::uint32_t>(gy % root);
  result.z = static_cast<std::uint32_t>(gz % root);
  result.level = cell.level;
  return from_plain(result);
}

// ---- Random keys -------------------------------------------------------------

std::uint32_t random_aligned(std::mt19937_64& rng, int level) {
  return static_cast<std::uint32_t>(rng() % (std::uint64_t{1} << level)) << (kMaxLevel - level);
}

OctKey random_key(std::mt19937_64& rng, std::uint32_t tree_count, int level) {
  const auto tree = static_cast<std::uint32_t>(rng() % tree_count);
  return lm::make_key(tree, random_aligned(rng, level), random_aligned(rng, level),
                      random_aligned(rng, level), level);
}

int random_level(std::mt19937_64& rng) { return static_cast<int>(rng() % (kMaxLevel + 1)); }

// ---- Encoding ----------------------------------------------------------------

TEST(Morton, EncodeDecodeMatchNaive) {
  std::mt19937_64 rng(1);
  const std::uint32_t extremes[] = {0, 1, kRootLength / 2, kRootLength - 1};
  std::vector<std::array<std::uint32_t, 3>> inputs;
  for (std::uint32_t x : extremes)
    for (std::uint32_t y : extremes)
      for (std::uint32_t z : extremes) inputs.push_back({x, y, z});
  for (int i = 0; i < 100000; ++i) {
    inputs.push_back({static_cast<std::uint32_t>(rng() % kRootLength),
                      static_cast<std::uint32_t>(rng() % kRootLength),
                      static_cast<std::uint32_t>(rng() % kRootLength)});
  }
  for (const auto& in : inputs) {
    const std::uint64_t m = lm::morton_encode(in[0], in[1], in[2]);
    ASSERT_EQ(m, naive_encode(in[0], in[1], in[2])) << in[0] << " " << in[1] << " " << in[2];
    std::uint32_t x, y, z;
    lm::morton_decode(m, x, y, z);
    ASSERT_EQ(x, in[0]);
    ASSERT_EQ(y, in[1]);
    ASSERT_EQ(z, in[2]);
  }
}

TEST(Morton, DecodeMatchesNaiveOnArbitraryCodes) {
  std::mt19937_64 rng(2);
  for (int i = 0; i < 100000; ++i) {
    const std::uint64_t m = rng() & ((std::uint64_t{1} << (3 * kMaxLevel)) - 1);
    std::uint32_t x, y, z, nx, ny, nz;
    lm::morton_decode(m, x, y, z);
    naive_decode(m, nx, ny, nz);
    ASSERT_EQ(x, nx);
    ASSERT_EQ(y, ny);
    ASSERT_EQ(z, nz);
  }
}

TEST(Morton, BitLayout) {
  EXPECT_EQ(lm::morton_encode(1, 0, 0), 1u);
  EXPECT_EQ(lm::morton_encode(0, 1, 0), 2u);
  EXPECT_EQ(lm::morton_encode(0, 0, 1), 4u);
  EXPECT_EQ(lm::morton_encode(kRootLength - 1, kRootLength - 1, kRootLength - 1),
            (std::uint64_t{1} << (3 * kMaxLevel)) - 1);
  EXPECT_EQ(lm::cell_size(0), kRootLength);
  EXPECT_EQ(lm::cell_size(kMaxLevel), 1u);
}

TEST(Morton, MakeKeyAndAnchorRoundTrip) {
  std::mt19937_64 rng(3);
  for (int i = 0; i < 20000; ++i) {
    const int level = random_level(rng);
    const std::uint32_t x = random_aligned(rng, level), y = random_aligned(rng, level),
                        z = random_aligned(rng, level);
    const OctKey key = lm::make_key(5, x, y, z, level);
    ASSERT_EQ(key.tree, 5u);
    ASSERT_EQ(key.level, level);
    ASSERT_EQ(key.morton, naive_encode(x, y, z));
    const std::array<std::uint32_t, 3> a = lm::anchor(key);
    ASSERT_EQ(a[0], x);
    ASSERT_EQ(a[1], y);
    ASSERT_EQ(a[2], z);
  }
}

// ---- Tree navigation -----------------------------------------------------------

TEST(Morton, ParentChildAreInverse) {
  std::mt19937_64 rng(4);
  for (int i = 0; i < 20000; ++i) {
    const OctKey key = random_key(rng, 12, random_level(rng));
    const PlainCell cell = to_plain(key);
    if (key.level > 0) {
      const OctKey up = lm::parent(key);
      ASSERT_EQ(up.level, key.level - 1);
      ASSERT_TRUE(naive_is_ancestor(up, key));
      ASSERT_EQ(lm::child(up, lm::child_id(key)), key);
      ASSERT_EQ(lm::child_id(key), naive_path(cell).back());
    }
    if (key.level < kMaxLevel) {
      const std::uint32_t half = naive_size(key.level + 1);
      for (int which = 0; which < 8; ++which) {
        const OctKey down = lm::child(key, which);
        const PlainCell expected{cell.tree, cell.x + ((which & 1) ? half : 0),
                                 cell.y + ((which & 2) ? half : 0),
                                 cell.z + ((which & 4) ? half : 0), cell.level + 1};
        ASSERT_EQ(down, from_plain(expected));
        ASSERT_EQ(lm::child_id(down), which);
        ASSERT_EQ(lm::parent(down), key);
      }
    }
  }
}

TEST(Morton, IsAncestorMatchesContainment) {
  std::mt19937_64 rng(5);
  for (int i = 0; i < 20000; ++i) {
    const OctKey d = random_key(rng, 2, random_level(rng));
    // Half the time a real ancestor of d (or d itself), otherwise an unrelated key.
    OctKey a = d;
    if (i % 2 == 0) {
      const int up = static_cast<int>(rng() % (d.level + 1));
      for (int k = 0; k < up; ++k) a = lm::parent(a);
    } else {
      a = random_key(rng, 2, static_cast<int>(rng() % 4));
    }
    ASSERT_EQ(lm::is_ancestor(a, d), naive_is_ancestor(a, d));
    ASSERT_FALSE(lm::is_ancestor(d, d));
  }
}

TEST(Morton, FirstAndLastDescendant) {
  std::mt19937_64 rng(6);
  for (int i = 0; i < 20000; ++i) {
    const OctKey key = random_key(rng, 3, random_level(rng));
    const int level = key.level + static_cast<int>(rng() % (kMaxLevel - key.level + 1));
    const OctKey first = lm::first_descendant(key, level);
    const OctKey last = lm::last_descendant(key, level);
    const PlainCell cell = to_plain(key);
    const std::uint32_t far = naive_size(key.level) - naive_size(level);
    ASSERT_EQ(first, from_plain(PlainCell{cell.tree, cell.x, cell.y, cell.z, level}));
    ASSERT_EQ(last,
              from_plain(PlainCell{cell.tree, cell.x + far, cell.y + far, cell.z + far, level}));
    if (level > key.level) {
      ASSERT_TRUE(lm::is_ancestor(key, first));
      ASSERT_TRUE(lm::is_ancestor(key, last));
    } else {
      ASSERT_EQ(first, key);
      ASSERT_EQ(last, key);
    }
  }
}

// ---- Ordering ------------------------------------------------------------------

// Depth-first preorder of a complete tree, children in index order 0..7.
void visit_preorder(const PlainCell& cell, int max_level, std::vector<OctKey>& out) {
  out.push_back(from_plain(cell));
  if (cell.level == max_level) return;
  const std::uint32_t half = naive_size(cell.level + 1);
  for (int which = 0; which < 8; ++which) {
    visit_preorder(
        PlainCell{cell.tree, cell.x + ((which & 1) ? half : 0), cell.y + ((which & 2) ? half : 0),
                  cell.z + ((which & 4) ? half : 0), cell.level + 1},
        max_level, out);
  }
}

TEST(Morton, SortingCompleteTreesGivesPreorder) {
  std::vector<OctKey> preorder;
  for (std::uint32_t tree = 0; tree < 3; ++tree) {
    visit_preorder(PlainCell{tree, 0, 0, 0, 0}, 3, preorder);
  }
  std::vector<OctKey> sorted = preorder;
  std::mt19937_64 rng(7);
  std::shuffle(sorted.begin(), sorted.end(), rng);
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, preorder);
}

TEST(Morton, SortingRandomKeysGivesPreorderWithAncestorsFirst) {
  std::mt19937_64 rng(8);
  std::vector<OctKey> keys;
  for (int i = 0; i < 3000; ++i) {
    OctKey key = random_key(rng, 3, random_level(rng));
    keys.push_back(key);
    // Add some ancestors too, so equal anchors at different levels occur.
    while (key.level > 0 && rng() % 3 != 0) {
      key = lm::parent(key);
      keys.push_back(key);
    }
  }
  std::vector<OctKey> by_operator = keys;
  std::sort(by_operator.begin(), by_operator.end());
  std::vector<OctKey> by_reference = keys;
  std::sort(by_reference.begin(), by_reference.end(), naive_preorder_less);
  ASSERT_EQ(by_operator, by_reference);

  for (std::size_t i = 0; i < by_operator.size(); ++i) {
    for (std::size_t j = i + 1; j < std::min(by_operator.size(), i + 50); ++j) {
      ASSERT_FALSE(lm::is_ancestor(by_operator[j], by_operator[i]))
          << "a descendant sorted before its ancestor";
    }
  }
}

TEST(Morton, EqualityOperators) {
  const OctKey a = lm::make_key(1, 0, 0, 0, 2);
  EXPECT_TRUE(a == lm::make_key(1, 0, 0, 0, 2));
  EXPECT_TRUE(a != lm::make_key(1, 0, 0, 0, 3));  // same anchor, other level
  EXPECT_TRUE(a != lm::make_key(0, 0, 0, 0, 2));
  EXPECT_TRUE(a < lm::make_key(1, 0, 0, 0, 3));
  EXPECT_FALSE(lm::make_key(1, 0, 0, 0, 3) < a);
}

// ---- Brick and neighbours ------------------------------------------------------

const Brick kBrick{3, 2, 2};
constexpr std::uint32_t kBrickTrees = 12;

void expect_all_neighbours_match(const OctKey& key) {
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const std::optional<OctKey> got = lm::neighbour(kBrick, key, dx, dy, dz);
        const std::optional<OctKey> want = naive_neighbour(kBrick, key, dx, dy, dz);
        ASSERT_EQ(got.has_value(), want.has_value())
            << "tree " << key.tree << " level " << int{key.level} << " d " << dx << dy << dz;
        if (got) {
          ASSERT_EQ(*got, *want);
        }
      }
    }
  }
}

TEST(Morton, TreeIdAndPosition) {
  std::uint32_t expected = 0;
  for (std::uint32_t tz = 0; tz < kBrick.nz; ++tz) {
    for (std::uint32_t ty = 0; ty < kBrick.ny; ++ty) {
      for (std::uint32_t tx = 0; tx < kBrick.nx; ++tx) {
        EXPECT_EQ(lm::tree_id(kBrick, tx, ty, tz), expected);
        const std::array<std::uint32_t, 3> pos = lm::tree_position(kBrick, expected);
        EXPECT_EQ(pos, (std::array<std::uint32_t, 3>{tx, ty, tz}));
        ++expected;
      }
    }
  }
}

TEST(Morton, NeighboursOfEveryCoarseCellMatchNaive) {
  for (int level = 0; level <= 3; ++level) {
    std::vector<OctKey> all;
    for (std::uint32_t tree = 0; tree < kBrickTrees; ++tree) {
      visit_preorder(PlainCell{tree, 0, 0, 0, 0}, level, all);
    }
    for (const OctKey& key : all) {
      if (key.level == level) expect_all_neighbours_match(key);
    }
  }
}

TEST(Morton, NeighboursOfFineCellsNearTreeBoundariesMatchNaive) {
  std::mt19937_64 rng(9);
  for (int level : {5, 10, 18, kMaxLevel}) {
    const std::uint32_t last = kRootLength - naive_size(level);
    for (int i = 0; i < 400; ++i) {
      // Per axis: on the low face, on the high face, or anywhere.
      std::uint32_t coords[3];
      for (std::uint32_t& c : coords) {
        const auto choice = rng() % 3;
        c = choice == 0 ? 0 : choice == 1 ? last : random_aligned(rng, level);
      }
      const auto tree = static_cast<std::uint32_t>(rng() % kBrickTrees);
      expect_all_neighbours_match(lm::make_key(tree, coords[0], coords[1], coords[2], level));
    }
  }
}

TEST(Morton, NeighbourCrossesIntoAdjacentTree) {
  const std::uint32_t last = kRootLength - lm::cell_size(4);
  // Max-x cell of tree 0 stepping +x lands at x = 0 of tree 1.
  const OctKey key = lm::make_key(0, last, 0, 0, 4);
  EXPECT_EQ(lm::neighbour(kBrick, key, 1, 0, 0), lm::make_key(1, 0, 0, 0, 4));
  // Corner of tree 0 stepping diagonally lands in tree (1, 1, 1) = 1 + 3 * (1 + 2 * 1) = 10.
  const OctKey corner = lm::make_key(0, last, last, last, 4);
  EXPECT_EQ(lm::neighbour(kBrick, corner, 1, 1, 1), lm::make_key(10, 0, 0, 0, 4));
  EXPECT_EQ(lm::neighbour(kBrick, corner, 0, 0, 0), corner);
}

TEST(Morton, NeighbourIsNulloptOutsideTheBrick) {
  const std::uint32_t last = kRootLength - lm::cell_size(6);
  const OctKey low = lm::make_key(0, 0, 0, 0, 6);
  EXPECT_FALSE(lm::neighbour(kBrick, low, -1, 0, 0));
  EXPECT_FALSE(lm::neighbour(kBrick, low, 0, -1, 0));
  EXPECT_FALSE(lm::neighbour(kBrick, low, 0, 0, -1));
  EXPECT_FALSE(lm::neighbour(kBrick, low, -1, 1, 1));
  EXPECT_TRUE(lm::neighbour(kBrick, low, 1, 1, 1));
  const OctKey high = lm::make_key(lm::tree_id(kBrick, 2, 1, 1), last, last, last, 6);
  EXPECT_FALSE(lm::neighbour(kBrick, high, 1, 0, 0));
  EXPECT_FALSE(lm::neighbour(kBrick, high, 0, 1, 0));
  EXPECT_FALSE(lm::neighbour(kBrick, high, 0, 0, 1));
  EXPECT_TRUE(lm::neighbour(kBrick, high, -1, -1, -1));
  // A whole root cube has no neighbours beyond the brick on its outer sides.
  const OctKey root = lm::make_key(1, 0, 0, 0, 0);
  EXPECT_EQ(lm::neighbour(kBrick, root, 1, 0, 0), lm::make_key(2, 0, 0, 0, 0));
  EXPECT_FALSE(lm::neighbour(kBrick, root, 0, -1, 0));
}

TEST(Morton, CellBoxSharesFacesExactly) {
  const double origin[3] = {-1.0, 0.25, 3.0};
  const double root_size = 0.7;  // not a power of two, so rounding happens
  std::mt19937_64 rng(10);
  for (int i = 0; i < 5000; ++i) {
    const int level = random_level(rng);
    const OctKey key = random_key(rng, kBrickTrees, level);
    double lo[3], hi[3];
    lm::cell_box(kBrick, key, origin, root_size, lo, hi);
    const std::array<std::uint32_t, 3> tree_xyz = lm::tree_position(kBrick, key.tree);
    const std::array<std::uint32_t, 3> a = lm::anchor(key);
    for (int axis = 0; axis < 3; ++axis) {
      const double expected_lo =
          origin[axis] + root_size * (tree_xyz[axis] + a[axis] / double(kRootLength));
      EXPECT_NEAR(lo[axis], expected_lo, 1e-12);
      EXPECT_NEAR(hi[axis] - lo[axis], root_size * lm::cell_size(level) / kRootLength, 1e-12);
    }
    for (int axis = 0; axis < 3; ++axis) {
      const int d[3] = {axis == 0, axis == 1, axis == 2};
      const std::optional<OctKey> next = lm::neighbour(kBrick, key, d[0], d[1], d[2]);
      if (!next) continue;
      double next_lo[3], next_hi[3];
      lm::cell_box(kBrick, *next, origin, root_size, next_lo, next_hi);
      EXPECT_EQ(next_lo[axis], hi[axis]);  // bit-identical, not just close
    }
  }
}

// ---- Errors --------------------------------------------------------------------

TEST(Morton, MisuseThrowsInternalError) {
  using lm::InternalError;
  EXPECT_THROW(lm::make_key(0, 1, 0, 0, 18), InternalError);  // not aligned
  EXPECT_THROW(lm::make_key(0, 0, 0, kRootLength / 4, 1), InternalError);
  EXPECT_NO_THROW(lm::make_key(0, 0, 0, kRootLength / 4, 2));
  EXPECT_THROW(lm::make_key(0, kRootLength, 0, 0, kMaxLevel), InternalError);  // out of range
  EXPECT_THROW(lm::make_key(0, 0, 0, 0, -1), InternalError);
  EXPECT_THROW(lm::make_key(0, 0, 0, 0, kMaxLevel + 1), InternalError);
  EXPECT_THROW(lm::cell_size(kMaxLevel + 1), InternalError);

  const OctKey root = lm::make_key(0, 0, 0, 0, 0);
  const OctKey finest = lm::make_key(0, 7, 9, 11, kMaxLevel);
  EXPECT_THROW(lm::parent(root), InternalError);
  EXPECT_THROW(lm::child_id(root), InternalError);
  EXPECT_THROW(lm::child(finest, 0), InternalError);
  EXPECT_THROW(lm::child(root, 8), InternalError);
  EXPECT_THROW(lm::child(root, -1), InternalError);
  EXPECT_THROW(lm::first_descendant(lm::child(root, 3), 0), InternalError);
  EXPECT_THROW(lm::last_descendant(root, kMaxLevel + 1), InternalError);

  const OctKey misaligned{0, 1, 3};  // morton bit 0 set at level 3
  EXPECT_THROW(lm::parent(misaligned), InternalError);
  EXPECT_THROW(lm::neighbour(kBrick, misaligned, 1, 0, 0), InternalError);
  const OctKey too_fine{0, 0, kMaxLevel + 1};
  EXPECT_THROW(lm::child(too_fine, 0), InternalError);

  EXPECT_THROW(lm::neighbour(kBrick, root, 2, 0, 0), InternalError);
  EXPECT_THROW(lm::neighbour(kBrick, lm::make_key(kBrickTrees, 0, 0, 0, 0), 1, 0, 0),
               InternalError);
  EXPECT_THROW(lm::tree_id(kBrick, 3, 0, 0), InternalError);
  EXPECT_THROW(lm::tree_position(kBrick, kBrickTrees), InternalError);
  EXPECT_THROW(lm::tree_id(Brick{0, 1, 1}, 0, 0, 0), InternalError);
  EXPECT_THROW(lm::tree_id(Brick{1u << 16, 1u << 16, 2}, 0, 0, 0), InternalError);

  const double origin[3] = {0, 0, 0};
  double lo[3], hi[3];
  EXPECT_THROW(lm::cell_box(kBrick, root, origin, 0.0, lo, hi), InternalError);
}

}  // namespace
