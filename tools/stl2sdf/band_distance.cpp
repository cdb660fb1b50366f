#include "tools/stl2sdf/band_distance.hpp"

#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "libcommon/log.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

Vec sub(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec cross(const Vec& a, const Vec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Tiles of 32³ voxels (4³ leaves): big enough that a triangle usually touches one or
// two, small enough that a tile's scratch buffers stay in cache.
constexpr int kTileLog2 = 5;
constexpr int kTile = 1 << kTileLog2;
constexpr int kTileVoxels = kTile * kTile * kTile;
constexpr int kLeaf = 8;  // OpenVDB's leaf edge for the 5-4-3 trees

// Floor division by the tile size, right for negative coordinates too.
int tile_of(int voxel) { return voxel >> kTileLog2; }

// Tile coordinates packed into one sortable key (21 bits each, offset to positive).
constexpr int kKeyBias = 1 << 20;
std::uint64_t tile_key(int tx, int ty, int tz) {
  return (std::uint64_t(tx + kKeyBias) << 42) | (std::uint64_t(ty + kKeyBias) << 21) |
         std::uint64_t(tz + kKeyBias);
}
openvdb::Coord tile_origin(std::uint64_t key) {
  const int mask = (1 << 21) - 1;
  return openvdb::Coord(((int(key >> 42) & mask) - kKeyBias) * kTile,
                        ((int(key >> 21) & mask) - kKeyBias) * kTile, ((int(key)&mask) - kKeyBias) * kTile);
}

// One triangle prepared for many point queries.
struct PreparedTriangle {
  Vec vertex[3];
  Vec edge[3];              // vertex[i] -> vertex[i+1]
  double inv_edge_len2[3];  // 0 for an edge of zero length
  Vec inward[3];            // in-plane normal of edge i, pointing into the triangle
  Vec unit_normal{0, 0, 0};
  bool has_plane = false;   // false for a degenerate (zero-area) triangle

  PreparedTriangle(const Vec& a, const Vec& b, const Vec& c) {
    vertex[0] = a, vertex[1] = b, vertex[2] = c;
    for (int i = 0; i < 3; ++i) {
      edge[i] = sub(vertex[(i + 1) % 3], vertex[i]);
      const double l2 = dot(edge[i], edge[i]);
      inv_edge_len2[i] = l2 > 0 ? 1.0 / l2 : 0.0;
    }
    const Vec n = cross(edge[0], sub(c, a));
    const double n2 = dot(n, n);
    // A triangle whose area is negligible against its edges has no trustworthy
    // plane; its edges alone give its distance.
    const double longest2 = std::max({dot(edge[0], edge[0]), dot(edge[1], edge[1]), dot(edge[2], edge[2])});
    has_plane = n2 > 1e-24 * longest2 * longest2 && n2 > 0;
    if (has_plane) {
      const double inv = 1.0 / std::sqrt(n2);
      unit_normal = {n[0] * inv, n[1] * inv, n[2] * inv};
      for (int i = 0; i < 3; ++i) inward[i] = cross(unit_normal, edge[i]);
    }
  }

  // Where the point of the triangle nearest P lies. Inside the prism over the
  // triangle it is P's foot on the plane (returns -1, H the height over the
  // plane); elsewhere on an edge (returns its index I, at vertex[I] + T
  // edge[I]). D2 is the squared distance either way.
  int nearest(const Vec& p, double& h, double& t, double& d2) const {
    Vec rel[3];
    for (int i = 0; i < 3; ++i) rel[i] = sub(p, vertex[i]);
    if (has_plane && dot(rel[0], inward[0]) >= 0 && dot(rel[1], inward[1]) >= 0 &&
        dot(rel[2], inward[2]) >= 0) {
      h = dot(rel[0], unit_normal);
      d2 = h * h;
      return -1;
    }
    int at = 0;
    d2 = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) {
      const double ti = std::clamp(dot(rel[i], edge[i]) * inv_edge_len2[i], 0.0, 1.0);
      const Vec d = {rel[i][0] - ti * edge[i][0], rel[i][1] - ti * edge[i][1], rel[i][2] - ti * edge[i][2]};
      if (dot(d, d) < d2) d2 = dot(d, d), at = i, t = ti;
    }
    return at;
  }

  // Squared distance from P.
  double distance2(const Vec& p) const {
    double h, t, d2;
    nearest(p, h, t, d2);
    return d2;
  }

  // The point nearest P.
  Vec closest_point(const Vec& p) const {
    double h, t, d2;
    const int i = nearest(p, h, t, d2);
    if (i < 0) return {p[0] - h * unit_normal[0], p[1] - h * unit_normal[1], p[2] - h * unit_normal[2]};
    return {vertex[i][0] + t * edge[i][0], vertex[i][1] + t * edge[i][1], vertex[i][2] + t * edge[i][2]};
  }
};

struct TileScratch {
  std::vector<double> distance2 = std::vector<double>(kTileVoxels);
  std::vector<double> distance = std::vector<double>(kTileVoxels);  // sqrt of distance2
  std::vector<std::int32_t> closest = std::vector<std::int32_t>(kTileVoxels);
};

using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using IndexLeaf = openvdb::Int32Tree::LeafNodeType;

struct TileLeaves {
  std::vector<std::unique_ptr<FloatLeaf>> distance;
  std::vector<std::unique_ptr<IndexLeaf>> closest;
};

}  // namespace

BandDistance band_distance(const std::vector<std::array<double, 3>>& points,
                           const std::vector<std::array<std::uint32_t, 3>>& triangles,
                           double band, double voxel) {
  const float background = static_cast<float>(band * voxel);
  BandDistance result;
  result.distance = openvdb::FloatGrid::create(background);
  result.closest = openvdb::Int32Grid::create(-1);
  result.distance->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  result.closest->setTransform(result.distance->transform().copy());
  const double band2 = band * band;

  // The voxel box a triangle can reach: voxel centres within BAND of its box.
  auto voxel_range = [&](const PreparedTriangle& tri, int axis, int& lo, int& hi) {
    const double mn = std::min({tri.vertex[0][axis], tri.vertex[1][axis], tri.vertex[2][axis]});
    const double mx = std::max({tri.vertex[0][axis], tri.vertex[1][axis], tri.vertex[2][axis]});
    lo = static_cast<int>(std::ceil(mn - band));
    hi = static_cast<int>(std::floor(mx + band));
  };
  auto prepare = [&](std::size_t t) {
    const auto& v = triangles[t];
    return PreparedTriangle(points[v[0]], points[v[1]], points[v[2]]);
  };

  // 1. Bin triangles into the tiles their reach overlaps (skipping tiles that are
  // farther from the triangle's plane than the band), sorted so each tile's
  // triangles are contiguous and in index order.
  std::vector<std::pair<std::uint64_t, std::uint32_t>> bins;
  {  // (scoped: the per-thread parts are freed before the band is built)
    tbb::combinable<std::vector<std::pair<std::uint64_t, std::uint32_t>>> bins_parts;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, triangles.size(), 1024),
                      [&](const tbb::blocked_range<std::size_t>& r) {
      auto& mine = bins_parts.local();
      const double tile_half_diagonal = 0.5 * (kTile - 1) * std::sqrt(3.0);
      for (std::size_t t = r.begin(); t != r.end(); ++t) {
        const PreparedTriangle tri = prepare(t);
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a) voxel_range(tri, a, lo[a], hi[a]);
        for (int tx = tile_of(lo[0]); tx <= tile_of(hi[0]); ++tx)
          for (int ty = tile_of(lo[1]); ty <= tile_of(hi[1]); ++ty)
            for (int tz = tile_of(lo[2]); tz <= tile_of(hi[2]); ++tz) {
              if (tri.has_plane) {
                const double half = 0.5 * (kTile - 1);
                const Vec centre = {tx * kTile + half, ty * kTile + half, tz * kTile + half};
                if (std::abs(dot(sub(centre, tri.vertex[0]), tri.unit_normal)) > band + tile_half_diagonal)
                  continue;
              }
              mine.emplace_back(tile_key(tx, ty, tz), static_cast<std::uint32_t>(t));
            }
      }
    });
    std::size_t total = 0;
    bins_parts.combine_each([&](const auto& part) { total += part.size(); });
    bins.reserve(total);
    bins_parts.combine_each([&](const auto& part) { bins.insert(bins.end(), part.begin(), part.end()); });
  }
  tbb::parallel_sort(bins.begin(), bins.end());
  std::vector<std::size_t> tile_begin;  // start of each tile's run in BINS, then bins.size()
  for (std::size_t i = 0; i < bins.size(); ++i)
    if (i == 0 || bins[i].first != bins[i - 1].first) tile_begin.push_back(i);
  const std::size_t tile_count = tile_begin.size();
  tile_begin.push_back(bins.size());

  // 2. Each tile: every triangle visits the voxels of its slab inside the tile, rows
  // along the axis its normal is closest to, so a row crosses the slab in at most
  // 2·band·√3 voxels. Triangles in index order with a strict comparison: the lowest
  // index wins ties, whatever the threads.
  std::vector<TileLeaves> tile_leaves(tile_count);
  tbb::enumerable_thread_specific<TileScratch> scratch;
  tbb::combinable<std::uint64_t> evaluations(0);
  log::Progress progress("distance band", tile_count);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tile_count, 1),
                    [&](const tbb::blocked_range<std::size_t>& r) {
    TileScratch& buffer = scratch.local();
    std::uint64_t& evaluated = evaluations.local();
    for (std::size_t tile = r.begin(); tile != r.end(); ++tile) {
      const openvdb::Coord origin = tile_origin(bins[tile_begin[tile]].first);
      std::fill(buffer.distance2.begin(), buffer.distance2.end(), band2);
      std::fill(buffer.distance.begin(), buffer.distance.end(), band);
      std::fill(buffer.closest.begin(), buffer.closest.end(), -1);
      for (std::size_t b = tile_begin[tile]; b < tile_begin[tile + 1]; ++b) {
        const std::uint32_t t = bins[b].second;
        const PreparedTriangle tri = prepare(t);
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
          voxel_range(tri, a, lo[a], hi[a]);
          lo[a] = std::max(lo[a], origin[a]);
          hi[a] = std::min(hi[a], origin[a] + kTile - 1);
        }
        const Vec& n = tri.unit_normal;
        int row = 0;  // the row axis
        for (int a = 1; a < 3; ++a)
          if (std::abs(n[a]) > std::abs(n[row])) row = a;
        const int u = (row + 1) % 3, v = (row + 2) % 3;
        const double plane = dot(n, tri.vertex[0]);
        Vec centre;
        for (int a = 0; a < 3; ++a)
          centre[a] = (tri.vertex[0][a] + tri.vertex[1][a] + tri.vertex[2][a]) / 3.0;
        double radius = 0;
        for (const Vec& corner : tri.vertex) radius = std::max(radius, std::sqrt(dot(sub(corner, centre), sub(corner, centre))));
        radius *= 1 + 1e-12;  // rounding must not make the bound exceed the distance
        for (int iu = lo[u]; iu <= hi[u]; ++iu)
          for (int iv = lo[v]; iv <= hi[v]; ++iv) {
            int first = lo[row], last = hi[row];
            if (tri.has_plane) {
              // |n·p − plane| ≤ band along the row, solved for the row coordinate.
              const double rest = plane - n[u] * iu - n[v] * iv;
              const double a0 = (rest - band) / n[row], a1 = (rest + band) / n[row];
              first = std::max(first, static_cast<int>(std::ceil(std::min(a0, a1))));
              last = std::min(last, static_cast<int>(std::floor(std::max(a0, a1))));
            }
            // Only voxels within BAND of the triangle's bounding sphere can be in
            // its band: clip the row to that sphere as well.
            const double du = iu - centre[u], dv = iv - centre[v];
            const double chord2 = (band + radius) * (band + radius) - du * du - dv * dv;
            if (chord2 < 0) continue;
            const double half_chord = std::sqrt(chord2);
            first = std::max(first, static_cast<int>(std::ceil(centre[row] - half_chord)));
            last = std::min(last, static_cast<int>(std::floor(centre[row] + half_chord)));
            Vec p;
            p[u] = iu, p[v] = iv;
            for (int ir = first; ir <= last; ++ir) {
              p[row] = ir;
              const int x = (row == 0 ? ir : u == 0 ? iu : iv) - origin[0];
              const int y = (row == 1 ? ir : u == 1 ? iu : iv) - origin[1];
              const int z = (row == 2 ? ir : u == 2 ? iu : iv) - origin[2];
              const int cell = (x * kTile + y) * kTile + z;
              // |p − centre| − radius bounds the distance from below: a voxel that
              // already has a closer triangle is skipped for the price of a dot.
              const Vec to_centre = sub(p, centre);
              const double reach = buffer.distance[cell] + radius;
              if (dot(to_centre, to_centre) >= reach * reach) continue;
              ++evaluated;
              const double d2 = tri.distance2(p);
              if (d2 < buffer.distance2[cell]) {
                buffer.distance2[cell] = d2;
                buffer.distance[cell] = std::sqrt(d2);
                buffer.closest[cell] = static_cast<std::int32_t>(t);
              }
            }
          }
      }
      // Leaves with at least one voxel in the band.
      TileLeaves& out = tile_leaves[tile];
      for (int lx = 0; lx < kTile; lx += kLeaf)
        for (int ly = 0; ly < kTile; ly += kLeaf)
          for (int lz = 0; lz < kTile; lz += kLeaf) {
            std::unique_ptr<FloatLeaf> dist_leaf;
            std::unique_ptr<IndexLeaf> index_leaf;
            for (int x = lx; x < lx + kLeaf; ++x)
              for (int y = ly; y < ly + kLeaf; ++y)
                for (int z = lz; z < lz + kLeaf; ++z) {
                  const int cell = (x * kTile + y) * kTile + z;
                  if (buffer.closest[cell] < 0) continue;
                  if (!dist_leaf) {
                    const openvdb::Coord leaf_origin = origin + openvdb::Coord(lx, ly, lz);
                    dist_leaf = std::make_unique<FloatLeaf>(leaf_origin, background, false);
                    index_leaf = std::make_unique<IndexLeaf>(leaf_origin, -1, false);
                  }
                  const openvdb::Index offset = static_cast<openvdb::Index>(
                      ((x - lx) << 6) | ((y - ly) << 3) | (z - lz));
                  dist_leaf->setValueOn(offset, static_cast<float>(std::sqrt(buffer.distance2[cell]) * voxel));
                  index_leaf->setValueOn(offset, buffer.closest[cell]);
                }
            if (dist_leaf) {
              out.distance.push_back(std::move(dist_leaf));
              out.closest.push_back(std::move(index_leaf));
            }
          }
      progress.advance();
    }
  });
  evaluations.combine_each([&](std::uint64_t n) { result.distance_evaluations += n; });

  // 3. Hand the leaves to the trees (serial: tree insertion is not thread-safe).
  for (auto& tile : tile_leaves) {
    for (auto& leaf : tile.distance) result.distance->tree().addLeaf(leaf.release());
    for (auto& leaf : tile.closest) result.closest->tree().addLeaf(leaf.release());
  }
  return result;
}

std::array<double, 3> closest_point_on_triangle(const std::vector<std::array<double, 3>>& points,
                                                const std::array<std::uint32_t, 3>& triangle,
                                                const std::array<double, 3>& p) {
  return PreparedTriangle(points[triangle[0]], points[triangle[1]], points[triangle[2]]).closest_point(p);
}

}  // namespace lm
