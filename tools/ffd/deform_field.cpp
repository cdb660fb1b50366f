#include "tools/ffd/deform_field.hpp"

#include <openvdb/tools/Interpolation.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "libcommon/log.hpp"
#include "tools/sdfedit/edit_grid.hpp"

namespace lm {

using openvdb::Coord;

DeformFieldStats deform_field(SdfFile& file, const FfdLattice& lattice) {
  DeformFieldStats stats;
  if (lattice.identity()) return stats;
  check_plain_transform(file);
  const double dx = file.voxel_size();
  const float background = file.surface->background();
  const auto& transform = file.surface->transform();
  auto world = [&](const openvdb::Vec3d& index) {
    const openvdb::Vec3d w = transform.indexToWorld(index);
    return Vec3{w[0], w[1], w[2]};
  };
  auto index = [&](const Vec3& w) { return transform.worldToIndex(openvdb::Vec3d(w[0], w[1], w[2])); };

  // The region the deformation can change: the box and its image, plus the band.
  Vec3 lo = lattice.box_min(), hi = lattice.box_max(), dlo, dhi;
  lattice.deformed_bounds(dlo, dhi);
  for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], dlo[a]), hi[a] = std::max(hi[a], dhi[a]);
  const int pad = static_cast<int>(std::ceil(background / dx)) + 1;
  const Coord region_lo = block_of(Coord::floor(index(lo)).offsetBy(-pad));
  const Coord region_hi = block_of(Coord::ceil(index(hi)).offsetBy(pad));
  auto in_region = [&](const Coord& b) {
    return b.x() >= region_lo.x() && b.y() >= region_lo.y() && b.z() >= region_lo.z() &&
           b.x() <= region_hi.x() && b.y() <= region_hi.y() && b.z() <= region_hi.z();
  };

  // Blocks sampled voxel by voxel: where the band was (inside the region) and where
  // it goes (the forward images of its voxels), one ring wider.
  log::Stopwatch clock;
  BlockMask sampled;
  {
    std::vector<const openvdb::FloatTree::LeafNodeType*> leaves;
    for (auto leaf = file.surface->tree().cbeginLeaf(); leaf; ++leaf)
      if (in_region(leaf->origin())) leaves.push_back(&*leaf);
    // Forward images of the band's voxels, block by block, in parallel.
    tbb::combinable<BlockMask> parts;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()), [&](const auto& r) {
      BlockMask& mine = parts.local();
      for (std::size_t l = r.begin(); l != r.end(); ++l) {
        const auto* leaf = leaves[l];
        mine.insert(leaf->origin());
        for (auto it = leaf->cbeginValueOn(); it; ++it) {
          const Vec3 y = lattice.map(world(it.getCoord().asVec3d()));
          mine.insert(block_of(Coord::round(index(y))));
        }
      }
    });
    for (const auto* leaf : leaves) sampled.insert(leaf->origin());
    parts.combine_each([&](const BlockMask& m) {
      for (const Coord& b : m.blocks()) sampled.insert(b);
    });
    sampled.dilate(1);
  }
  const std::vector<Coord> blocks = sampled.blocks();

  // The undeformed field stays readable while the deformed one is written.
  const openvdb::FloatGrid::ConstPtr old_surface = file.surface->deepCopy();
  const openvdb::Int32Grid::ConstPtr old_zone = file.zone->deepCopy();
  const double tolerance = 1e-4 * dx;

  std::vector<std::unique_ptr<BlockValues>> values(blocks.size());
  tbb::combinable<std::uint64_t> failures(0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size(), 4), [&](const auto& r) {
    auto acc = old_surface->getConstAccessor();
    auto zacc = old_zone->getConstAccessor();
    for (std::size_t b = r.begin(); b != r.end(); ++b) {
      auto block = std::make_unique<BlockValues>();
      block->origin = blocks[b];
      for (int i = 0; i < kBlockVoxels; ++i) {
        const Coord y = voxel_in_block(block->origin, i);
        Vec3 x;
        if (!lattice.inverse(world(y.asVec3d()), x, tolerance)) ++failures.local();
        const openvdb::Vec3d xi = index(x);
        const float v = openvdb::tools::BoxSampler::sample(acc, xi);
        block->active[i] = std::abs(v) < background;
        block->value[i] = block->active[i] ? v : (v < 0 ? -background : background);
        std::int32_t z = zacc.getValue(Coord::round(xi));
        for (int n = 0; n < 8 && z < 0; ++n) z = zacc.getValue(Coord::floor(xi).offsetBy(n & 1, (n >> 1) & 1, n >> 2));
        block->zone[i] = block->active[i] ? std::max(z, 0) : -1;
      }
      values[b] = std::move(block);
    }
  });
  failures.combine_each([&](std::uint64_t n) { stats.inverse_failures += n; });
  stats.blocks_evaluated = blocks.size();
  stats.inverse_calls = blocks.size() * kBlockVoxels;

  // Blocks of the region not sampled are far from the band before and after: only
  // their sign can change (when the surface swept across them).
  std::vector<std::pair<Coord, bool>> tiles;
  {
    auto acc = old_surface->getConstAccessor();
    for (int x = region_lo.x(); x <= region_hi.x(); x += kBlockEdge)
      for (int y = region_lo.y(); y <= region_hi.y(); y += kBlockEdge)
        for (int z = region_lo.z(); z <= region_hi.z(); z += kBlockEdge) {
          const Coord b(x, y, z);
          if (sampled.contains(b)) continue;
          const openvdb::Vec3d centre = b.asVec3d() + openvdb::Vec3d(0.5 * (kBlockEdge - 1));
          Vec3 pre;
          lattice.inverse(world(centre), pre, tolerance);
          ++stats.inverse_calls;
          const bool inside_now = acc.getValue(Coord::round(index(pre))) < 0;
          const bool inside_before = acc.getValue(Coord::round(centre)) < 0;
          if (inside_now != inside_before) tiles.emplace_back(b, inside_now);
        }
  }
  stats.seconds_inverse = clock.seconds();

  log::Stopwatch redistance_clock;
  for (const auto& block : values) write_block(file, *block);
  for (const auto& [b, inside] : tiles) write_block_tile(file, b, inside);
  values.clear();
  stats.voxels_redistanced = redistance_blocks(file, blocks, background / dx, 0.0f);
  finish_edit(file);
  stats.seconds_redistance = redistance_clock.seconds();
  return stats;
}

}  // namespace lm
