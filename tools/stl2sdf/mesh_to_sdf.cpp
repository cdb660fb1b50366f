#include "tools/stl2sdf/mesh_to_sdf.hpp"

#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "libcommon/errors.hpp"
#include "libcommon/log.hpp"
#include "tools/stl2sdf/band_distance.hpp"

namespace lm {
namespace {

// The largest grid we agree to build: beyond this the band alone would not fit
// the machine, and a typo in --voxel is the likely cause.
constexpr double kMaxVoxelsAcross = 1 << 16;

}  // namespace

SdfFile mesh_to_sdf(const Surface& surface, const std::vector<std::int32_t>& triangle_zone_id,
                    const MeshToSdfOptions& options, MeshToSdfStats* stats_out) {
  initialize_openvdb();
  MeshToSdfStats stats;
  if (surface.triangles.empty()) throw BadInputError("the input has no triangles; give a surface");
  if (!(options.voxel > 0) || !std::isfinite(options.voxel))
    throw UsageError("voxel size must be a positive number");
  if (!(options.band >= 1)) throw UsageError("--band must be at least 1 voxel");

  const double dx = options.voxel;
  const auto lo = surface.bbox_min(), hi = surface.bbox_max();
  for (int a = 0; a < 3; ++a)
    if ((hi[a] - lo[a]) / dx > kMaxVoxelsAcross)
      throw UsageError("voxel size " + std::to_string(dx) + " gives more than 65536 voxels across "
                       "the surface; use a larger --voxel or a smaller --resolution");
  // Voxel coordinates are 32-bit in OpenVDB, and the band's tiles use 21 bits a side.
  constexpr double kMaxIndex = double(1 << 24);
  for (int a = 0; a < 3; ++a)
    if (std::max(std::abs(lo[a]), std::abs(hi[a])) / dx + options.band > kMaxIndex)
      throw UsageError("the surface lies more than 16.7 million voxels from the origin; translate it "
                       "nearer the origin or use a larger --voxel");

  // Index space: voxel (i,j,k) has its centre at world (i,j,k) * dx.
  std::vector<std::array<double, 3>> index_points(surface.vertices.size());
  for (std::size_t i = 0; i < surface.vertices.size(); ++i) {
    const auto& p = surface.vertices[i];
    index_points[i] = {p[0] / dx, p[1] / dx, p[2] / dx};
  }

  // 1. Exact unsigned distance in the band, and the closest triangle of each voxel.
  log::Stopwatch clock;
  BandDistance band = band_distance(index_points, surface.triangles, options.band, dx);
  openvdb::FloatGrid::Ptr field = band.distance;
  openvdb::Int32Grid::Ptr polygon_index = band.closest;
  stats.distance_evaluations = band.distance_evaluations;
  stats.seconds_distance = clock.seconds();

  // 2. Sign from the parity of line crossings, voted over three axes.
  log::Stopwatch sign_clock;
  const openvdb::CoordBBox box = field->evalActiveVoxelBoundingBox();
  ParitySign signer(index_points, surface.triangles, {box.min().x(), box.min().y(), box.min().z()},
                    {box.max().x(), box.max().y(), box.max().z()});
  stats.sign = signer.stats();

  using LeafT = openvdb::FloatTree::LeafNodeType;
  openvdb::tree::LeafManager<openvdb::FloatTree> leaves(field->tree());
  tbb::combinable<std::vector<openvdb::Coord>> undecided_parts;
  tbb::combinable<std::uint64_t> contested_parts(0);
  // A voxel whose three lines agree takes their verdict. One with a dissenting or
  // abstaining line (it lies in the shadow of a hole) also counts the votes of its
  // six neighbours that are certainly on its side — two voxel centres one voxel
  // apart with distances a + b > 1 voxel cannot have the surface between them —
  // since a line that passes through two holes is wrong yet looks consistent, and
  // the neighbours' lines mostly miss those holes.
  const float one_voxel = static_cast<float>(dx);
  log::Progress sign_progress("sign", leaves.leafCount());
  leaves.foreach ([&](LeafT& leaf, std::size_t) {
    sign_progress.advance();
    auto& undecided = undecided_parts.local();
    auto acc = field->getConstAccessor();
    for (auto it = leaf.beginValueOn(); it; ++it) {
      const openvdb::Coord c = it.getCoord();
      int in = 0, out = 0;
      signer.votes(c.x(), c.y(), c.z(), in, out);
      if (in != 3 && out != 3) {
        ++contested_parts.local();
        const float d = std::abs(*it);
        for (int n = 0; n < 6; ++n) {
          openvdb::Coord q = c;
          q[n / 2] += (n % 2) ? 1 : -1;
          float dq;
          if (!acc.probeValue(q, dq) || d + std::abs(dq) <= one_voxel) continue;
          int qi = 0, qo = 0;
          signer.votes(q.x(), q.y(), q.z(), qi, qo);
          in += qi, out += qo;
        }
      }
      if (in > out) it.setValue(-std::abs(*it));
      else if (in == out) undecided.push_back(c);
    }
  });
  contested_parts.combine_each([&](std::uint64_t n) { stats.contested_voxels += n; });
  std::vector<openvdb::Coord> undecided;
  undecided_parts.combine_each([&](const std::vector<openvdb::Coord>& part) {
    undecided.insert(undecided.end(), part.begin(), part.end());
  });
  std::sort(undecided.begin(), undecided.end());  // deterministic whatever the thread count
  stats.undecided_voxels = undecided.size();

  // Undecided voxels take the sign of a decided neighbour that is certainly on
  // their side: two voxel centres one voxel apart with distances a + b > 1 voxel
  // cannot have the surface between them. Repeat while that reaches further.
  if (!undecided.empty()) {
    openvdb::BoolGrid::Ptr pending = openvdb::BoolGrid::create(false);
    for (const auto& c : undecided) pending->tree().setValueOn(c, true);
    auto resolve = [&](bool require_same_side) {
      bool progress = true;
      while (progress && !undecided.empty()) {
        progress = false;
        std::vector<std::pair<openvdb::Coord, int>> decided;
        auto field_acc = field->getConstAccessor();
        auto pending_acc = pending->getConstAccessor();
        for (const auto& c : undecided) {
          const float d = std::abs(field_acc.getValue(c));
          int vote = 0;
          for (int n = 0; n < 6; ++n) {
            openvdb::Coord q = c;
            q[n / 2] += (n % 2) ? 1 : -1;
            if (!field_acc.isValueOn(q) || pending_acc.isValueOn(q)) continue;
            const float v = field_acc.getValue(q);
            if (require_same_side && d + std::abs(v) <= one_voxel) continue;
            vote += v < 0 ? -1 : 1;
          }
          if (vote != 0) decided.push_back({c, vote});
        }
        if (decided.empty()) break;
        progress = true;
        auto write = field->getAccessor();
        for (const auto& [c, vote] : decided) {
          if (vote < 0) write.setValue(c, -std::abs(write.getValue(c)));
          pending->tree().setValueOff(c);
        }
        std::vector<openvdb::Coord> rest;
        auto still = pending->getConstAccessor();
        for (const auto& c : undecided)
          if (still.isValueOn(c)) rest.push_back(c);
        (require_same_side ? stats.propagated_voxels : stats.defaulted_voxels) +=
            undecided.size() - rest.size();
        undecided.swap(rest);
      }
    };
    resolve(true);
    resolve(false);
    stats.defaulted_voxels += undecided.size();  // isolated from every decided voxel: outside
  }
  stats.seconds_sign = sign_clock.seconds();

  field->setGridClass(openvdb::GRID_LEVEL_SET);
  field->setName("surface");
  openvdb::tools::signedFloodFill(field->tree());
  // signedFloodFill signs the inactive voxels of a leaf from their active
  // neighbours in scan order, which goes wrong beside holes and thin walls; the
  // line votes know better wherever they are decisive.
  {
    const float background = field->background();
    openvdb::tree::LeafManager<openvdb::FloatTree> all_leaves(field->tree());
    all_leaves.foreach ([&](LeafT& leaf, std::size_t) {
      for (auto it = leaf.beginValueOff(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        int in = 0, out = 0;
        signer.votes(c.x(), c.y(), c.z(), in, out);
        if (in != out) it.setValue(in > out ? -background : background);
      }
    });
  }
  stats.active_voxels = field->activeVoxelCount();

  // 3. Zones: each band voxel takes the zone of its closest triangle. The
  // closest-triangle grid becomes the zone grid in place (one grid less at the
  // peak); band_distance built it with the band's exact topology, which the sign
  // step does not change.
  log::Stopwatch zone_clock;
  openvdb::Int32Grid::Ptr zone = polygon_index;
  zone->setName("zone");
  zone->setTransform(field->transform().copy());
  {
    openvdb::tree::LeafManager<openvdb::Int32Tree> zone_leaves(zone->tree());
    const std::int32_t fallback = triangle_zone_id.empty() ? 0 : triangle_zone_id.front();
    zone_leaves.foreach ([&](openvdb::Int32Tree::LeafNodeType& leaf, std::size_t) {
      for (auto it = leaf.beginValueOn(); it; ++it) {
        const std::int32_t tri = *it;
        it.setValue(tri >= 0 && static_cast<std::size_t>(tri) < triangle_zone_id.size()
                        ? triangle_zone_id[static_cast<std::size_t>(tri)]
                        : fallback);
      }
      for (auto it = leaf.beginValueOff(); it; ++it) it.setValue(-1);
    });
    zone->tree().root().setBackground(-1, /*updateChildNodes=*/true);
  }
  stats.seconds_zones = zone_clock.seconds();

  if (stats_out) *stats_out = stats;
  SdfFile file;
  file.surface = field;
  file.zone = zone;
  return file;
}

}  // namespace lm
