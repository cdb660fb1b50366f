// morton.cpp — key construction, tree navigation and brick neighbours.
//
// Everything here is integer bit arithmetic on the Morton code, except
// neighbour() and cell_box(), which go through the brick's global integer
// coordinates (int64, see kMaxLevel) because tree crossings are simplest
// to get right there.
#include "libcommon/morton.hpp"

#include <cmath>
#include <string>

namespace lm {
namespace {

// Number of Morton bits below a level-`level` anchor that are always zero.
inline int free_bits(int level) { return 3 * (kMaxLevel - level); }

// Mask of the 3 * kMaxLevel bits a Morton code may use.
constexpr std::uint64_t kMortonMask = (std::uint64_t{1} << (3 * kMaxLevel)) - 1;

std::string describe(const OctKey& key) {
  return "key (tree " + std::to_string(key.tree) + ", morton " + std::to_string(key.morton) +
         ", level " + std::to_string(key.level) + ")";
}

// Enforces the OctKey invariants; every public function that receives a key
// calls this, so a corrupted key fails loudly at the first use rather than
// producing a plausible-looking wrong cell.
void check_key(const OctKey& key, const char* where) {
  if (key.level > kMaxLevel) {
    throw InternalError(std::string(where) + ": " + describe(key) + " has a level above " +
                        std::to_string(kMaxLevel));
  }
  const std::uint64_t low_bits = (std::uint64_t{1} << free_bits(key.level)) - 1;
  if ((key.morton & ~kMortonMask) != 0 || (key.morton & low_bits) != 0) {
    throw InternalError(std::string(where) + ": " + describe(key) +
                        " is out of range or not aligned to its level");
  }
}

void check_level(int level, const char* where) {
  if (level < 0 || level > kMaxLevel) {
    throw InternalError(std::string(where) + ": level " + std::to_string(level) +
                        " is outside [0, " + std::to_string(kMaxLevel) + "]");
  }
}

// Computed in 64 bits: a product above 2^32 would make tree ids wrap.
std::uint64_t tree_count(const Brick& brick, const char* where) {
  const std::uint64_t count = std::uint64_t{brick.nx} * brick.ny * brick.nz;
  if (brick.nx == 0 || brick.ny == 0 || brick.nz == 0 || count > (std::uint64_t{1} << 32)) {
    throw InternalError(std::string(where) + ": brick " + std::to_string(brick.nx) + "x" +
                        std::to_string(brick.ny) + "x" + std::to_string(brick.nz) +
                        " needs every dimension >= 1 and at most 2^32 trees");
  }
  return count;
}

}  // namespace

OctKey make_key(std::uint32_t tree, std::uint32_t x, std::uint32_t y, std::uint32_t z, int level) {
  check_level(level, "make_key");
  const std::uint32_t size = cell_size(level);
  const std::uint32_t coords[3] = {x, y, z};
  for (int axis = 0; axis < 3; ++axis) {
    // size is a power of two, so "multiple of size" is a mask test.
    if (coords[axis] >= kRootLength || (coords[axis] & (size - 1)) != 0) {
      throw InternalError("make_key: anchor (" + std::to_string(x) + ", " + std::to_string(y) +
                          ", " + std::to_string(z) + ") is not a level-" + std::to_string(level) +
                          " anchor (multiples of " + std::to_string(size) + " below " +
                          std::to_string(kRootLength) + ")");
    }
  }
  return OctKey{tree, morton_encode(x, y, z), static_cast<std::uint8_t>(level)};
}

std::array<std::uint32_t, 3> anchor(const OctKey& key) {
  std::array<std::uint32_t, 3> xyz;
  morton_decode(key.morton, xyz[0], xyz[1], xyz[2]);
  return xyz;
}

OctKey parent(const OctKey& key) {
  check_key(key, "parent");
  if (key.level == 0) throw InternalError("parent: " + describe(key) + " is a root");
  // Clearing the child's 3-bit digit aligns the anchor to the parent's size.
  const int parent_level = key.level - 1;
  const std::uint64_t keep = ~((std::uint64_t{1} << free_bits(parent_level)) - 1);
  return OctKey{key.tree, key.morton & keep, static_cast<std::uint8_t>(parent_level)};
}

OctKey child(const OctKey& key, int which) {
  check_key(key, "child");
  if (which < 0 || which > 7) {
    throw InternalError("child: child index " + std::to_string(which) + " is outside [0, 7]");
  }
  if (key.level == kMaxLevel) {
    throw InternalError("child: " + describe(key) + " is at the finest level");
  }
  // The child index is exactly the (x, y, z) digit of the next level, which
  // sits just above the child's free bits.
  const int child_level = key.level + 1;
  const std::uint64_t digit = static_cast<std::uint64_t>(which) << free_bits(child_level);
  return OctKey{key.tree, key.morton | digit, static_cast<std::uint8_t>(child_level)};
}

int child_id(const OctKey& key) {
  check_key(key, "child_id");
  if (key.level == 0) throw InternalError("child_id: " + describe(key) + " is a root");
  return static_cast<int>((key.morton >> free_bits(key.level)) & 7);
}

bool is_ancestor(const OctKey& a, const OctKey& d) {
  check_key(a, "is_ancestor");
  check_key(d, "is_ancestor");
  if (a.tree != d.tree || a.level >= d.level) return false;
  // d is inside a exactly when they agree on all of a's digits.
  const int shift = free_bits(a.level);
  return (a.morton >> shift) == (d.morton >> shift);
}

OctKey first_descendant(const OctKey& key, int level) {
  check_key(key, "first_descendant");
  check_level(level, "first_descendant");
  if (level < key.level) {
    throw InternalError("first_descendant: level " + std::to_string(level) + " is coarser than " +
                        describe(key));
  }
  // Same anchor; a finer level only admits more nonzero low bits.
  return OctKey{key.tree, key.morton, static_cast<std::uint8_t>(level)};
}

OctKey last_descendant(const OctKey& key, int level) {
  check_key(key, "last_descendant");
  check_level(level, "last_descendant");
  if (level < key.level) {
    throw InternalError("last_descendant: level " + std::to_string(level) + " is coarser than " +
                        describe(key));
  }
  // Set every digit between key's level and `level` to 7 (the upper child in
  // all axes); the digits finer than `level` stay zero.
  const std::uint64_t inside_key = (std::uint64_t{1} << free_bits(key.level)) - 1;
  const std::uint64_t below_level = (std::uint64_t{1} << free_bits(level)) - 1;
  return OctKey{key.tree, key.morton | (inside_key & ~below_level),
                static_cast<std::uint8_t>(level)};
}

std::uint32_t tree_id(const Brick& brick, std::uint32_t tx, std::uint32_t ty, std::uint32_t tz) {
  tree_count(brick, "tree_id");
  if (tx >= brick.nx || ty >= brick.ny || tz >= brick.nz) {
    throw InternalError("tree_id: position (" + std::to_string(tx) + ", " + std::to_string(ty) +
                        ", " + std::to_string(tz) + ") is outside the brick");
  }
  // Cannot overflow: every partial result is at most nx * ny * nz - 1 < 2^32.
  return tx + brick.nx * (ty + brick.ny * tz);
}

std::array<std::uint32_t, 3> tree_position(const Brick& brick, std::uint32_t tree) {
  if (tree >= tree_count(brick, "tree_position")) {
    throw InternalError("tree_position: tree " + std::to_string(tree) + " is outside the brick");
  }
  const std::uint32_t tx = tree % brick.nx;
  const std::uint32_t rest = tree / brick.nx;
  return {tx, rest % brick.ny, rest / brick.ny};
}

std::optional<OctKey> neighbour(const Brick& brick, const OctKey& key, int dx, int dy, int dz) {
  check_key(key, "neighbour");
  const int offsets[3] = {dx, dy, dz};
  for (int offset : offsets) {
    if (offset < -1 || offset > 1) {
      throw InternalError("neighbour: offset (" + std::to_string(dx) + ", " + std::to_string(dy) +
                          ", " + std::to_string(dz) + ") has a component outside {-1, 0, 1}");
    }
  }
  const std::array<std::uint32_t, 3> tree_xyz = tree_position(brick, key.tree);
  const std::array<std::uint32_t, 3> local = anchor(key);
  const std::int64_t size = cell_size(key.level);
  const std::uint32_t extents[3] = {brick.nx, brick.ny, brick.nz};

  // In global coordinates the tree boundaries disappear: step, range-check
  // against the whole brick, then split back into tree position and anchor.
  // The new anchor stays aligned because kRootLength is a multiple of size.
  std::uint32_t new_tree_xyz[3];
  std::uint32_t new_local[3];
  for (int axis = 0; axis < 3; ++axis) {
    const std::int64_t global =
        std::int64_t{tree_xyz[axis]} * kRootLength + local[axis] + offsets[axis] * size;
    if (global < 0 || global >= std::int64_t{extents[axis]} * kRootLength) return std::nullopt;
    new_tree_xyz[axis] = static_cast<std::uint32_t>(global / kRootLength);
    new_local[axis] = static_cast<std::uint32_t>(global % kRootLength);
  }
  return OctKey{tree_id(brick, new_tree_xyz[0], new_tree_xyz[1], new_tree_xyz[2]),
                morton_encode(new_local[0], new_local[1], new_local[2]), key.level};
}

void cell_box(const Brick& brick, const OctKey& key, const double origin[3], double root_size,
              double lo[3], double hi[3]) {
  check_key(key, "cell_box");
  if (!(root_size > 0.0) || !std::isfinite(root_size)) {
    throw InternalError("cell_box: root_size " + std::to_string(root_size) +
                        " must be positive and finite");
  }
  const std::array<std::uint32_t, 3> tree_xyz = tree_position(brick, key.tree);
  const std::array<std::uint32_t, 3> local = anchor(key);
  const std::int64_t size = cell_size(key.level);
  // Dividing by a power of two is exact, and global coordinates are < 2^53,
  // so the only rounding is in the final multiply-add, and it is the same for
  // every cell that touches a given global coordinate.
  const double unit = root_size / static_cast<double>(kRootLength);
  for (int axis = 0; axis < 3; ++axis) {
    const std::int64_t global = std::int64_t{tree_xyz[axis]} * kRootLength + local[axis];
    lo[axis] = origin[axis] + static_cast<double>(global) * unit;
    hi[axis] = origin[axis] + static_cast<double>(global + size) * unit;
  }
}

}  // namespace lm
