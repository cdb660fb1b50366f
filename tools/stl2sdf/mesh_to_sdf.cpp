#include "tools/stl2sdf/mesh_to_sdf.hpp"

#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/combinable.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "libcommon/errors.hpp"
#include "libcommon/log.hpp"
#include "tools/stl2sdf/band_distance.hpp"

namespace lm {
namespace {

// The largest grid we agree to build: beyond this the band alone would not fit
// the machine, and a typo in --voxel is the likely cause.
constexpr double kMaxVoxelsAcross = 1 << 16;

// Distances from the surface that bounds the solid, not from every triangle.
//
// Why: the band's distances are to every triangle, and a piece of a surface
// with the same side on both of its faces bounds nothing. A cap triangulated
// as a fan over a concave section covers the hollow beside the section twice,
// with opposite turns (winding 0, outside); a stray sheet is outside on both
// faces. Such a fin gives |phi| near 0 with one sign on both sides: a crease
// of the field that touches zero without crossing it, on which a projection
// onto phi = 0 stalls (layermesh's front on the hub of the NASA blade), and
// octmesh takes the cells along it for cut cells.
//
// Which voxels: a sign change is a voxel with a face neighbour of the other
// sign; a voxel keeps its distance when the voxel nearest its closest point
// is a sign change or touches one (26-neighbourhood), which every point of a
// bounding surface does. The others (the fin's voxels) take the nearest of
// their neighbours' closest points, spread outward from the voxels that keep
// theirs one ring per sweep, as closest points are passed between voxels
// (within a voxel of exact near edges, which only fins' voxels get). A fin
// voxel that no bounding surface reaches within the band is set to the
// band's edge. Signs and the band's topology do not change; the closest
// triangle (the zone) follows the point. The same result for any thread
// count: every voxel is judged on its own, the sweeps are Jacobi sweeps in
// voxel order.
void distances_from_bounding_surface(openvdb::FloatGrid& field, openvdb::Int32Grid& closest,
                                     const std::vector<std::array<double, 3>>& points,
                                     const std::vector<std::array<std::uint32_t, 3>>& triangles,
                                     double band_voxels, double dx, MeshToSdfStats& stats) {
  using Point = std::array<double, 3>;
  const auto index_of = [](const openvdb::Coord& c) { return Point{double(c.x()), double(c.y()), double(c.z())}; };
  const auto nearest_voxel = [](const Point& p) {
    return openvdb::Coord(int(std::lround(p[0])), int(std::lround(p[1])), int(std::lround(p[2])));
  };
  const auto distance2 = [](const Point& a, const Point& b) {
    return (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]);
  };

  // The sign changes, grown by one voxel.
  openvdb::MaskGrid::Ptr near_change = openvdb::MaskGrid::create(false);
  near_change->tree().topologyUnion(field.tree());
  {
    openvdb::tree::LeafManager<openvdb::MaskTree> leaves(near_change->tree());
    leaves.foreach ([&](openvdb::MaskTree::LeafNodeType& leaf, std::size_t) {
      auto acc = field.getConstAccessor();
      for (auto it = leaf.beginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        const bool inside = std::signbit(acc.getValue(c));
        bool change = false;
        for (int n = 0; n < 6 && !change; ++n) {
          openvdb::Coord q = c;
          q[n / 2] += (n % 2) ? 1 : -1;
          float v;
          change = acc.probeValue(q, v) && std::signbit(v) != inside;
        }
        if (!change) leaf.setValueOff(it.pos());
      }
    });
  }
  openvdb::tools::dilateActiveValues(near_change->tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                     openvdb::tools::IGNORE_TILES);

  // The fin voxels.
  using FloatLeaf = openvdb::FloatTree::LeafNodeType;
  openvdb::tree::LeafManager<openvdb::FloatTree> field_leaves(field.tree());
  tbb::combinable<std::vector<openvdb::Coord>> fin_parts;
  field_leaves.foreach ([&](FloatLeaf& leaf, std::size_t) {
    auto& fins = fin_parts.local();
    auto near = near_change->getConstAccessor();
    auto tri = closest.getConstAccessor();
    for (auto it = leaf.beginValueOn(); it; ++it) {
      const openvdb::Coord c = it.getCoord();
      const std::int32_t t = tri.getValue(c);
      if (t < 0) continue;
      const Point p = closest_point_on_triangle(points, triangles[std::size_t(t)], index_of(c));
      if (!near.isValueOn(nearest_voxel(p))) fins.push_back(c);
    }
  });
  std::vector<openvdb::Coord> fins;
  fin_parts.combine_each([&](const std::vector<openvdb::Coord>& part) { fins.insert(fins.end(), part.begin(), part.end()); });
  if (fins.empty()) return;
  std::sort(fins.begin(), fins.end());
  stats.fin_voxels = fins.size();
  stats.first_fin_voxel = {fins.front().x() * dx, fins.front().y() * dx, fins.front().z() * dx};

  // Spreading the bounding surface's closest points into them.
  openvdb::Int32Grid::Ptr slot = openvdb::Int32Grid::create(-1);
  {
    auto acc = slot->getAccessor();
    for (std::size_t i = 0; i < fins.size(); ++i) acc.setValue(fins[i], std::int32_t(i));
  }
  struct Best {
    Point point{0, 0, 0};
    double d2 = std::numeric_limits<double>::infinity();
    std::int32_t triangle = -1;
  };
  // Whether P, on TRIANGLE, has the same sign two voxels off it on both
  // sides: the root of a fin, which the test above keeps (it lies within a
  // voxel of the sign change where the fin meets the solid) but which is no
  // point of the bounding surface to pass on.
  const auto on_sheet = [&](const Point& p, const std::array<std::uint32_t, 3>& triangle, auto& values) {
    const Point &a = points[triangle[0]], &b = points[triangle[1]], &c = points[triangle[2]];
    const Point u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const Point n{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(length > 0)) return false;
    const double s = 2 / length;
    float front, back;
    if (!values.probeValue(nearest_voxel({p[0] + s * n[0], p[1] + s * n[1], p[2] + s * n[2]}), front) ||
        !values.probeValue(nearest_voxel({p[0] - s * n[0], p[1] - s * n[1], p[2] - s * n[2]}), back))
      return false;
    return std::signbit(front) == std::signbit(back);
  };
  std::vector<Best> best(fins.size()), next(fins.size());
  const int sweeps = int(std::ceil(2 * band_voxels)) + 2;
  for (int sweep = 0; sweep < sweeps; ++sweep) {
    tbb::combinable<bool> moved_parts(false);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, fins.size(), 1024), [&](const auto& range) {
      auto slots = slot->getConstAccessor();
      auto tri = closest.getConstAccessor();
      auto values = field.getConstAccessor();
      for (std::size_t i = range.begin(); i != range.end(); ++i) {
        const Point x = index_of(fins[i]);
        Best b = best[i];
        for (int n = 0; n < 27; ++n) {
          if (n == 13) continue;  // the voxel itself
          const openvdb::Coord q = fins[i].offsetBy(n % 3 - 1, (n / 3) % 3 - 1, n / 9 - 1);
          Point candidate;
          std::int32_t t;
          const std::int32_t j = slots.getValue(q);
          if (j >= 0) {
            if (!std::isfinite(best[std::size_t(j)].d2)) continue;
            candidate = best[std::size_t(j)].point, t = best[std::size_t(j)].triangle;
          } else {
            t = tri.getValue(q);
            if (t < 0 || !values.isValueOn(q)) continue;
            candidate = closest_point_on_triangle(points, triangles[std::size_t(t)], index_of(q));
            if (on_sheet(candidate, triangles[std::size_t(t)], values)) continue;
          }
          const double d2 = distance2(x, candidate);
          if (d2 < b.d2) b = {candidate, d2, t};
        }
        if (b.d2 < best[i].d2) moved_parts.local() = true;
        next[i] = b;
      }
    });
    best.swap(next);
    bool moved = false;
    moved_parts.combine_each([&](bool m) { moved = moved || m; });
    if (!moved) break;
  }
  auto values = field.getAccessor();
  auto tri = closest.getAccessor();
  const double edge = band_voxels * dx;
  for (std::size_t i = 0; i < fins.size(); ++i) {
    const bool inside = std::signbit(values.getValue(fins[i]));
    double d = edge;
    if (std::isfinite(best[i].d2)) {
      d = std::min(edge, std::sqrt(best[i].d2) * dx);
      tri.setValue(fins[i], best[i].triangle);
    } else {
      ++stats.fin_voxels_beyond_band;
    }
    values.setValue(fins[i], float(inside ? -d : d));
  }
}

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
  distances_from_bounding_surface(*field, *polygon_index, index_points, surface.triangles, options.band, dx, stats);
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
