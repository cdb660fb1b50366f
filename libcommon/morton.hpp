// morton.hpp — 64-bit Morton (Z-order) keys for a linear octree on a "brick":
// an nx x ny x nz block of equal root cubes (cf. p4est's brick connectivity),
// each root cube being the root of one octree.
//
// Coordinates: inside one tree, a cell is named by its anchor (minimum corner)
// in units of the finest cell, i.e. integers in [0, kRootLength) per axis. The
// brick's global coordinate along an axis is tree_position * kRootLength +
// anchor; neighbour() and cell_box() work in those global coordinates.
//
// Errors: every misuse (bad level, misaligned or out-of-range coordinates, an
// invalid key, a tree outside the brick) throws lm::InternalError, since it
// is a bug in the caller, never a property of user input.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include "libcommon/errors.hpp"

namespace lm {

// Finest refinement level. Why 19: 3 * 19 = 57 bits of interleaved code leave
// room for the level (0..19, 5 bits) next to it, so a packed preorder sort key
// (morton << 5 | level) still fits in 62 bits of a signed 64-bit integer; and
// global coordinates 2^19 * brick dimension (< 2^51 for any uint32 dimension)
// fit int64 index arithmetic with ample headroom, and are exact in a double.
constexpr int kMaxLevel = 19;

// Edge length of one root tree in finest-cell units (2^kMaxLevel).
constexpr std::uint32_t kRootLength = std::uint32_t{1} << kMaxLevel;

// One octree cell. Invariants (checked by every function taking a key):
// level is in [0, kMaxLevel]; morton < 2^(3 * kMaxLevel); and the low
// 3 * (kMaxLevel - level) bits of morton are zero (the anchor is aligned).
// Made as OctKey{tree, morton, level}; the members are laid out widest
// first, so that a key takes 16 bytes instead of 24 (meshes hold one per
// cell: 8 bytes per cell less in every tool).
struct OctKey {
  constexpr OctKey() = default;
  constexpr OctKey(std::uint32_t tree_id, std::uint64_t morton_code, std::uint8_t cell_level)
      : morton(morton_code), tree(tree_id), level(cell_level) {}
  std::uint64_t morton = 0;  // interleaved anchor: x bit i at bit 3i, y at 3i+1, z at 3i+2
  std::uint32_t tree = 0;    // root cube id within the brick, see tree_id()
  std::uint8_t level = 0;    // 0 = the whole root cube, kMaxLevel = finest cell
};
static_assert(sizeof(OctKey) == 16, "a key is 16 bytes: the mesh holds one per cell");

namespace morton_detail {

// Spreads the low kMaxLevel bits of v so that bit i lands on bit 3i. Each step
// halves the width of the bit groups and moves them apart; the mask keeps
// exactly the groups of that step.
inline std::uint64_t spread_by_three(std::uint32_t v) {
  std::uint64_t x = v & (kRootLength - 1);
  x = (x | (x << 32)) & 0x001f00000000ffffULL;  // groups of 16 (and the top 5 bits)
  x = (x | (x << 16)) & 0x001f0000ff0000ffULL;  // groups of 8
  x = (x | (x << 8)) & 0x100f00f00f00f00fULL;   // groups of 4
  x = (x | (x << 4)) & 0x10c30c30c30c30c3ULL;   // groups of 2
  x = (x | (x << 2)) & 0x1249249249249249ULL;   // single bits, 3 apart
  return x;
}

// Inverse of spread_by_three: gathers bits 0, 3, 6, ... of m into bits 0, 1, 2, ...
inline std::uint32_t compact_by_three(std::uint64_t m) {
  std::uint64_t x = m & 0x1249249249249249ULL;
  x = (x | (x >> 2)) & 0x10c30c30c30c30c3ULL;
  x = (x | (x >> 4)) & 0x100f00f00f00f00fULL;
  x = (x | (x >> 8)) & 0x001f0000ff0000ffULL;
  x = (x | (x >> 16)) & 0x001f00000000ffffULL;
  x = (x | (x >> 32)) & (kRootLength - 1);
  return static_cast<std::uint32_t>(x);
}

}  // namespace morton_detail

// Interleaves x, y, z (each meant to be < kRootLength) into a Morton code.
// Bits at or above kMaxLevel are discarded without a check, to keep this hot
// path branch-free; use make_key() for validated construction.
inline std::uint64_t morton_encode(std::uint32_t x, std::uint32_t y, std::uint32_t z) {
  return morton_detail::spread_by_three(x) | (morton_detail::spread_by_three(y) << 1) |
         (morton_detail::spread_by_three(z) << 2);
}

// Splits a Morton code back into x, y, z. Bits of m at or above 3 * kMaxLevel
// are ignored. morton_decode(morton_encode(x, y, z)) round-trips for inputs
// below kRootLength.
inline void morton_decode(std::uint64_t m, std::uint32_t& x, std::uint32_t& y, std::uint32_t& z) {
  x = morton_detail::compact_by_three(m);
  y = morton_detail::compact_by_three(m >> 1);
  z = morton_detail::compact_by_three(m >> 2);
}

// Edge length of a level-`level` cell in finest-cell units: 2^(kMaxLevel - level).
// Throws lm::InternalError unless 0 <= level <= kMaxLevel.
inline std::uint32_t cell_size(int level) {
  if (level < 0 || level > kMaxLevel) {
    throw InternalError("cell_size: level " + std::to_string(level) + " is outside [0, " +
                        std::to_string(kMaxLevel) + "]");
  }
  return std::uint32_t{1} << (kMaxLevel - level);
}

// The key of the level-`level` cell of tree `tree` anchored at (x, y, z).
// Throws lm::InternalError if level is outside [0, kMaxLevel], a coordinate is
// >= kRootLength, or a coordinate is not a multiple of cell_size(level).
// The tree id is not checked here (no brick is given); neighbour() checks it.
OctKey make_key(std::uint32_t tree, std::uint32_t x, std::uint32_t y, std::uint32_t z, int level);

// The anchor (minimum corner) of key as {x, y, z} in finest-cell units.
std::array<std::uint32_t, 3> anchor(const OctKey& key);

// The cell one level coarser that contains key. Throws lm::InternalError for a
// level-0 key (a root has no parent) or an invalid key.
OctKey parent(const OctKey& key);

// Child `which` of key, one level finer: bit 0 of which selects the upper half
// in x, bit 1 in y, bit 2 in z. Throws lm::InternalError if which is outside
// [0, 7], key is at kMaxLevel, or key is invalid.
OctKey child(const OctKey& key, int which);

// Which child of its parent key is, so that child(parent(k), child_id(k)) == k.
// Throws lm::InternalError for a level-0 key or an invalid key.
int child_id(const OctKey& key);

// Total order of a linear octree: by tree, then Morton code, then level. A
// cell sorts immediately before its descendants and all of them before its
// next sibling, i.e. sorting a set of keys yields a depth-first preorder.
inline bool operator<(const OctKey& a, const OctKey& b) {
  if (a.tree != b.tree) return a.tree < b.tree;
  if (a.morton != b.morton) return a.morton < b.morton;
  return a.level < b.level;
}

// Keys are equal when tree, Morton code and level all match.
inline bool operator==(const OctKey& a, const OctKey& b) {
  return a.tree == b.tree && a.morton == b.morton && a.level == b.level;
}

// Negation of ==.
inline bool operator!=(const OctKey& a, const OctKey& b) { return !(a == b); }

// True if a is a strict ancestor of d: same tree, coarser level, and d lies
// inside a. A key is not its own ancestor. Throws lm::InternalError if either
// key is invalid.
bool is_ancestor(const OctKey& a, const OctKey& d);

// The first (minimum-corner) descendant of key at `level`, in the order of
// operator<; key itself when level == key.level. Throws lm::InternalError
// unless key.level <= level <= kMaxLevel, or if key is invalid.
OctKey first_descendant(const OctKey& key, int level);

// The last descendant of key at `level` (the one at its maximum corner), in
// the order of operator<; same preconditions as first_descendant().
OctKey last_descendant(const OctKey& key, int level);

// The arrangement of root cubes: nx * ny * nz trees. Preconditions, checked
// by every function taking a Brick: each dimension >= 1 and nx * ny * nz <=
// 2^32, so that every tree id fits a uint32_t.
struct Brick {
  std::uint32_t nx = 1;  // root cubes along x
  std::uint32_t ny = 1;  // root cubes along y
  std::uint32_t nz = 1;  // root cubes along z
};

// Id of the root cube at brick position (tx, ty, tz): tx + nx * (ty + ny * tz).
// Throws lm::InternalError if the position is outside the brick.
std::uint32_t tree_id(const Brick& brick, std::uint32_t tx, std::uint32_t ty, std::uint32_t tz);

// Inverse of tree_id(): the brick position {tx, ty, tz} of a tree. Throws
// lm::InternalError if tree >= nx * ny * nz.
std::array<std::uint32_t, 3> tree_position(const Brick& brick, std::uint32_t tree);

// The same-level cell offset from key by (dx, dy, dz) cell sizes, each in
// {-1, 0, 1}: 6 face, 12 edge and 8 corner neighbours (and key itself for
// (0, 0, 0)). Crosses into the adjacent root tree where needed; std::nullopt
// if the neighbour would lie outside the brick. Throws lm::InternalError for
// an offset outside {-1, 0, 1}, an invalid key or a tree outside the brick.
std::optional<OctKey> neighbour(const Brick& brick, const OctKey& key, int dx, int dy, int dz);

// The axis-aligned box of key in space, where the brick's minimum corner is at
// origin and each root cube has edge length root_size (> 0, finite). Writes
// the minimum corner to lo and the maximum corner to hi. Cells that share a
// face get bit-identical coordinates on it, because both sides are computed
// from the same exact integer global coordinate. Throws lm::InternalError for
// a bad root_size, an invalid key or a tree outside the brick.
void cell_box(const Brick& brick, const OctKey& key, const double origin[3], double root_size,
              double lo[3], double hi[3]);

}  // namespace lm
