// octree.cpp — codes, the bottom-up balanced build and point location.
//
// Every set of octants is a sorted, duplicate-free vector of codes: sorting is
// the only global operation, it parallelises, and its result does not depend
// on how the work was split, which keeps the output identical for any thread
// count.
#include "tools/octmesh/octree.hpp"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <string>

#include "libcommon/errors.hpp"
#include "libcommon/memory.hpp"

namespace lm {
namespace {

int bits_for(std::uint64_t count) {
  int bits = 0;
  while ((std::uint64_t{1} << bits) < count) ++bits;
  return bits;
}

void sort_unique(LevelCodes& codes) {
  tbb::parallel_sort(codes.begin(), codes.end());
  codes.erase(std::unique(codes.begin(), codes.end()), codes.end());
}

// Appends to OUT the level-(l-1) parents of every level-l octant within
// GRADING cells of P (P's own parent included): the octants that must be
// refined so that those neighbours exist. In each axis the neighbour range
// [x - g, x + g] (clipped to the brick) maps to at most g/2 + 2 parents.
void append_parent_block(const Brick& brick, int level, std::uint64_t p, int grading,
                         const std::array<std::uint64_t, 3>& extent, LevelCodes& out) {
  const auto g = decode_code(brick, level, p);
  std::uint64_t lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    const std::uint64_t first = g[a] >= std::uint64_t(grading) ? g[a] - grading : 0;
    const std::uint64_t last = std::min(g[a] + grading, extent[a] - 1);
    lo[a] = first >> 1;
    hi[a] = last >> 1;
  }
  for (std::uint64_t z = lo[2]; z <= hi[2]; ++z)
    for (std::uint64_t y = lo[1]; y <= hi[1]; ++y)
      for (std::uint64_t x = lo[0]; x <= hi[0]; ++x) out.push_back(encode_code(brick, level - 1, x, y, z));
}

}  // namespace

int max_level_for(const Brick& brick) {
  const std::uint64_t trees = std::uint64_t{brick.nx} * brick.ny * brick.nz;
  const int free_bits = 64 - bits_for(trees);
  return std::min(kMaxLevel, free_bits / 3);
}

std::array<std::uint64_t, 3> cells_per_axis(const Brick& brick, int level) {
  return {std::uint64_t{brick.nx} << level, std::uint64_t{brick.ny} << level,
          std::uint64_t{brick.nz} << level};
}

OctKey LinearOctree::key(std::size_t i) const {
  const int l = level[i];
  const std::uint64_t leaf_code = code[i] >> (3 * (finest_level - l));
  OctKey k;
  k.tree = std::uint32_t(leaf_code >> (3 * l));
  k.morton = (leaf_code & ((std::uint64_t{1} << (3 * l)) - 1)) << (3 * (kMaxLevel - l));
  k.level = std::uint8_t(l);
  return k;
}

std::size_t LinearOctree::locate(std::uint64_t gx, std::uint64_t gy, std::uint64_t gz,
                                 std::size_t hint) const {
  const std::uint64_t target = encode_code(brick, finest_level, gx, gy, gz);
  const std::size_t n = code.size();
  if (hint >= n) hint = n - 1;
  // The containing leaf is the last one whose anchor code is <= target.
  std::size_t lo, hi;  // answer in [lo, hi)
  if (code[hint] <= target) {
    std::size_t step = 1;
    lo = hint;
    hi = hint + 1;
    while (hi < n && code[hi] <= target) {
      lo = hi;
      hi = std::min(n, hi + step);
      step <<= 1;
    }
    hi = std::min(hi, n);
  } else {
    std::size_t step = 1;
    hi = hint;
    std::size_t probe = hint;
    for (;;) {
      probe = probe >= step ? probe - step : 0;
      if (code[probe] <= target || probe == 0) break;
      hi = probe;
      step <<= 1;
    }
    lo = probe;
  }
  // Binary search for the last code <= target in [lo, hi).
  const auto it = std::upper_bound(code.begin() + lo, code.begin() + hi, target);
  return std::size_t(it - code.begin()) - 1;
}

void LinearOctree::face_neighbours(std::size_t i, std::vector<std::size_t>& out) const {
  const auto g = anchor(i);
  const std::uint64_t w = edge(i);
  const auto extent = cells_per_axis(brick, finest_level);
  for (int s = 0; s < 6; ++s) {
    const int a = s / 2, u = (a + 1) % 3, v = (a + 2) % 3;
    const bool positive = s % 2 == 1;
    if (positive ? g[a] + w == extent[a] : g[a] == 0) continue;
    std::uint64_t p[3] = {g[0], g[1], g[2]};
    p[a] = positive ? g[a] + w : g[a] - 1;
    const std::size_t j = locate(p[0], p[1], p[2], i);
    if (level[j] <= level[i]) {
      out.push_back(j);
      continue;
    }
    for (int q = 0; q < 4; ++q) {
      p[u] = g[u] + std::uint64_t(q & 1) * (w / 2);
      p[v] = g[v] + std::uint64_t(q >> 1) * (w / 2);
      out.push_back(locate(p[0], p[1], p[2], j));
    }
  }
}

LinearOctree build_balanced_octree(const Brick& brick, std::vector<LevelCodes> seeds, int grading,
                                   OctantOwners* owners) {
  if (grading < 1) throw InternalError("build_balanced_octree: grading must be >= 1");
  int finest = 0;
  for (int l = int(seeds.size()) - 1; l > 0; --l) {
    if (!seeds[l].empty()) {
      finest = l;
      break;
    }
  }
  if (owners) finest = owners->finest(finest);
  if (finest > max_level_for(brick)) {
    throw InternalError("build_balanced_octree: level " + std::to_string(finest) +
                        " does not fit the 64-bit code on this brick");
  }
  seeds.resize(finest + 1);
  // Codes whose anchors another rank owns go there; alone, everything stays.
  const auto route = [&](int level, LevelCodes codes) {
    return owners ? owners->route(level, finest, std::move(codes)) : codes;
  };

  // internal[l]: the refined octants of level l, sorted.
  std::vector<LevelCodes> internal(finest + 1);
  for (int l = finest; l >= 1; --l) {
    const auto extent = cells_per_axis(brick, l);
    LevelCodes candidates;
    reserve_huge(candidates, seeds[l].size() + internal[l].size() * (grading == 1 ? 8 : 27));
    for (std::uint64_t s : seeds[l]) candidates.push_back(s >> 3);
    LevelCodes().swap(seeds[l]);
    // Parent blocks in parallel, in fixed-size chunks so the concatenation
    // order (and therefore the sort input) does not depend on the threads.
    const std::size_t chunk = 1 << 14;
    const std::size_t chunks = (internal[l].size() + chunk - 1) / chunk;
    std::vector<LevelCodes> parts(chunks);
    tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
      const std::size_t begin = c * chunk, end = std::min(internal[l].size(), begin + chunk);
      parts[c].reserve((end - begin) * 8);
      for (std::size_t i = begin; i < end; ++i)
        append_parent_block(brick, l, internal[l][i], grading, extent, parts[c]);
    });
    for (auto& part : parts) {
      candidates.insert(candidates.end(), part.begin(), part.end());
      LevelCodes().swap(part);
    }
    candidates = route(l - 1, std::move(candidates));
    sort_unique(candidates);
    internal[l - 1] = std::move(candidates);
  }

  // Leaves of level l: children of internal[l-1] that are not internal[l];
  // roots that are not internal[0].
  // A child belongs to the rank owning its anchor, which may not be its
  // parent's: those children are sent there and checked against that rank's
  // refined octants (binary search; they are few, at the range's ends).
  std::vector<std::pair<std::uint64_t, std::uint8_t>> leaves;
  std::size_t expected = 0;
  const std::uint64_t trees = std::uint64_t{brick.nx} * brick.ny * brick.nz;
  for (int l = 1; l <= finest; ++l) expected += 8 * internal[l - 1].size() - std::min(8 * internal[l - 1].size(), internal[l].size());
  expected += trees - std::min<std::uint64_t>(trees, finest > 0 ? internal[0].size() : 0);
  reserve_huge(leaves, expected);
  const auto is_refined = [](const LevelCodes& refined, std::uint64_t c) {
    return std::binary_search(refined.begin(), refined.end(), c);
  };
  {
    const LevelCodes none;
    const LevelCodes& refined_roots = finest > 0 ? internal[0] : none;
    std::size_t r = 0;
    for (std::uint64_t t = 0; t < trees; ++t) {
      if (owners && !owners->owns(0, finest, t)) continue;
      while (r < refined_roots.size() && refined_roots[r] < t) ++r;
      if (r < refined_roots.size() && refined_roots[r] == t) continue;
      leaves.emplace_back(t << (3 * finest), std::uint8_t(0));
    }
  }
  for (int l = 1; l <= finest; ++l) {
    const LevelCodes& parents = internal[l - 1];
    const LevelCodes& refined = internal[l];
    const int shift = 3 * (finest - l);
    std::size_t r = 0;
    LevelCodes elsewhere;
    for (std::uint64_t p : parents) {
      for (std::uint64_t i = 0; i < 8; ++i) {
        const std::uint64_t c = (p << 3) | i;
        if (owners && !owners->owns(l, finest, c)) {
          elsewhere.push_back(c);
          continue;
        }
        while (r < refined.size() && refined[r] < c) ++r;
        if (r < refined.size() && refined[r] == c) continue;
        leaves.emplace_back(c << shift, std::uint8_t(l));
      }
    }
    if (owners)
      for (std::uint64_t c : route(l, std::move(elsewhere)))
        if (!is_refined(refined, c)) leaves.emplace_back(c << shift, std::uint8_t(l));
    if (l >= 2) LevelCodes().swap(internal[l - 2]);
  }
  internal.clear();
  tbb::parallel_sort(leaves.begin(), leaves.end());

  LinearOctree tree;
  tree.brick = brick;
  tree.finest_level = finest;
  reserve_huge(tree.code, leaves.size());
  reserve_huge(tree.level, leaves.size());
  tree.code.resize(leaves.size());
  tree.level.resize(leaves.size());
  for (std::size_t i = 0; i < leaves.size(); ++i) {
    tree.code[i] = leaves[i].first;
    tree.level[i] = leaves[i].second;
  }
  return tree;
}

}  // namespace lm
