// octree.hpp — the bottom-up, Morton-ordered, 2:1-balanced linear octree on a
// brick of root cubes (light header: no OpenVDB).
//
// Codes. Within one run every octant of level l is named by one 64-bit code:
//   code = tree << 3l | morton_l,
// morton_l being the interleaved anchor in level-l units inside its tree (as
// libcommon/morton.hpp, x at bit 0). So parent = code >> 3, the children are
// code << 3 | i, and sorting the codes of one level gives the tree-major Morton
// order of libcommon's OctKey. A leaf is stored by its anchor's code at the
// finest level of the run, which sorts leaves into the linear octree's order.
// This needs tree_count << 3 * finest_level to fit in 64 bits (max_level_for()).
//
// Construction (build_balanced_octree): seeds are octants that must exist, at
// any level. Going from the finest level up, the internal (refined) octants of
// level l-1 are the parents of the seeds of level l and of the octants that
// must exist around each internal octant of level l: all same-level octants
// within `grading` cells of it (faces, edges and corners). That rule makes
// every leaf touching a child of an internal octant at most one level coarser
// than the child, i.e. 2:1 balance across faces, edges and corners for
// grading 1, and `grading` cells of each level between two level changes for
// more (snappyHexMesh's nCellsBetweenLevels). No recursion from a root, no
// top-down splitting: work and memory follow the number of cells.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "libcommon/morton.hpp"

namespace lm {

// Octant codes of one level (see above), in any order until sorted.
using LevelCodes = std::vector<std::uint64_t>;

// Finest level whose codes fit 64 bits on BRICK: 3 * level + bits(tree count) <= 64,
// and at most kMaxLevel.
int max_level_for(const Brick& brick);

// Number of octants of level LEVEL along each axis of the brick: n_axis << level.
std::array<std::uint64_t, 3> cells_per_axis(const Brick& brick, int level);

// The level-LEVEL code of the octant whose anchor is G (global coordinates in
// level-LEVEL units, each < cells_per_axis(brick, level)). Not checked.
// Inline, as decode_code: the mesher's neighbour searches call them a score
// of times per cell (as calls, 9% of octmesh's samples at 6M cells).
inline std::uint64_t encode_code(const Brick& brick, int level, std::uint64_t gx, std::uint64_t gy,
                                 std::uint64_t gz) {
  const std::uint64_t mask = (std::uint64_t{1} << level) - 1;
  const std::uint64_t tree = (gx >> level) + brick.nx * ((gy >> level) + std::uint64_t{brick.ny} * (gz >> level));
  const std::uint64_t local = morton_encode(std::uint32_t(gx & mask), std::uint32_t(gy & mask),
                                            std::uint32_t(gz & mask));
  return (tree << (3 * level)) | local;
}

// Inverse of encode_code: the anchor of CODE in global level-LEVEL units.
inline std::array<std::uint64_t, 3> decode_code(const Brick& brick, int level, std::uint64_t code) {
  const std::uint64_t tree = code >> (3 * level);
  const std::uint64_t local = code & ((std::uint64_t{1} << (3 * level)) - 1);
  std::uint32_t x, y, z;
  morton_decode(local, x, y, z);
  // Tree ids are below 2^32: 32-bit divisions, several times cheaper than
  // 64-bit ones, and none along an axis one tree wide (most bricks).
  const std::uint32_t t = std::uint32_t(tree);
  const std::uint32_t row = brick.nx == 1 ? t : t / brick.nx;
  const std::uint64_t tx = t - row * brick.nx;
  const std::uint64_t ty = brick.ny == 1 ? 0 : row % brick.ny, tz = brick.ny == 1 ? row : row / brick.ny;
  return {(tx << level) | x, (ty << level) | y, (tz << level) | z};
}

// A complete linear octree over the brick: the leaves partition the domain.
struct LinearOctree {
  Brick brick;
  int finest_level = 0;               // codes are anchors at this level
  std::vector<std::uint64_t> code;    // per leaf, strictly increasing
  std::vector<std::uint8_t> level;    // per leaf

  std::size_t size() const { return code.size(); }
  // Anchor of leaf I in global finest-level units.
  std::array<std::uint64_t, 3> anchor(std::size_t i) const {
    return decode_code(brick, finest_level, code[i]);
  }
  // Edge of leaf I in finest-level units.
  std::uint64_t edge(std::size_t i) const { return std::uint64_t{1} << (finest_level - level[i]); }
  // libcommon's key of leaf I (Morton code at kMaxLevel).
  OctKey key(std::size_t i) const;
  // Index of the leaf that contains the finest cell G (global finest units,
  // inside the domain). HINT is any index; the search gallops from it, so a
  // hint near the answer (a neighbour's index) makes it cheap.
  std::size_t locate(std::uint64_t gx, std::uint64_t gy, std::uint64_t gz, std::size_t hint) const;
  // Appends to OUT the leaves that share a face (or part of one) with leaf I:
  // per side one leaf of the same or the next coarser level, or the four of
  // the next finer level (needs 2:1 balance). Sides on the domain boundary
  // contribute nothing.
  void face_neighbours(std::size_t i, std::vector<std::size_t>& out) const;
  // Calls VISIT(first, end) for each of leaf I's 26 same-size neighbour
  // octants inside the domain (faces, edges, corners) with the run of
  // finest-level codes it covers: an aligned octant is one contiguous run.
  template <typename Visit>
  void for_each_neighbour_octant(std::size_t i, Visit&& visit) const;
};

template <typename Visit>
void LinearOctree::for_each_neighbour_octant(std::size_t i, Visit&& visit) const {
  const auto g = anchor(i);
  const std::uint64_t w = edge(i);
  const std::uint64_t volume = std::uint64_t{1} << (3 * (finest_level - level[i]));
  const auto extent = cells_per_axis(brick, finest_level);
  for (int d = 0; d < 27; ++d) {
    if (d == 13) continue;  // the leaf itself
    const int off[3] = {d % 3 - 1, (d / 3) % 3 - 1, d / 9 - 1};
    std::uint64_t n[3];
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
      if (off[a] < 0 && g[a] < w) inside = false;
      if (off[a] > 0 && g[a] + w >= extent[a]) inside = false;
      n[a] = off[a] < 0 ? g[a] - w : g[a] + std::uint64_t(off[a]) * w;
    }
    if (!inside) continue;
    const std::uint64_t first = encode_code(brick, finest_level, n[0], n[1], n[2]);
    visit(first, first + volume);
  }
}

// Where octants live when several ranks build one octree (the MPI path,
// tools/octmesh/distributed.hpp). Every octant belongs to the rank whose range
// of finest-level codes holds its anchor; the build asks the owners to move
// codes to their ranks level by level. Without one (nullptr), this process
// owns everything.
class OctantOwners {
 public:
  virtual ~OctantOwners() = default;
  // The finest level over all ranks, given this rank's.
  virtual int finest(int local_finest) = 0;
  // Moves every code of LEVEL in CODES to the rank that owns its anchor and
  // returns the codes all ranks sent here (any order, duplicates possible).
  // Collective.
  virtual LevelCodes route(int level, int finest, LevelCodes codes) = 0;
  // Whether this rank owns the octant CODE of LEVEL.
  virtual bool owns(int level, int finest, std::uint64_t code) const = 0;
};

// Builds the balanced octree that contains every seed as a leaf or a refined
// octant. SEEDS[l] holds level-l codes (duplicates and any order allowed) for
// l = 0 .. seeds.size()-1; it is consumed. GRADING >= 1 is the number of cells
// of each level kept between level changes (1: plain 2:1 balance). The finest
// level is the highest level with a seed (0 when there is none: the roots).
// Deterministic: the result depends only on the set of seeds, never on the
// number of threads. Throws InternalError if seeds.size() - 1 > max_level_for().
// With OWNERS, each rank passes its share of the seeds (any split) and gets
// the leaves it owns: together, in rank order, the same octree — whatever
// the number of ranks.
LinearOctree build_balanced_octree(const Brick& brick, std::vector<LevelCodes> seeds, int grading,
                                   OctantOwners* owners = nullptr);

}  // namespace lm
