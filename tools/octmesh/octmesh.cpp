// octmesh.cpp — from the distance field to the LMSH mesh (the heavy part: OpenVDB).
//
// Surface cells. A point where phi = 0 lies in the cube of some voxel v with
// |phi(v)| <= h*sqrt(3)/2 (phi is a distance). Seeding every level-L octant
// that overlaps such a voxel's cube therefore refines every cell the surface
// passes through to level L (the zone's level), whatever the ratio of cell to
// voxel; a leaf coarser than every surface level never holds the surface.
//
// Cut cells. A leaf is cut when the surface may pass through it: it is split
// into sub-boxes no larger than a voxel, and it is cut when their centres'
// phi change sign or one of them lies closer to the surface than its sub-box's
// half-diagonal (plus a quarter voxel for interpolation). Conservative: no
// leaf called fluid or solid holds any of the surface, so the fluid volume is
// bracketed by the fluid cells and the fluid plus cut cells.
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <limits>
#include <memory>

#include "formats/lmsh.hpp"
#include "formats/vdb_file.hpp"
#include "formats/vtk_mesh.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/memory.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/version.hpp"
#include "libcommon/parallel.hpp"
#include "tools/octmesh/conformal_mesh.hpp"
#include "tools/octmesh/distributed.hpp"
#include "tools/octmesh/octmesh.hpp"
#include "tools/octmesh/octree.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;
using Sampler = openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler>;

enum CellState : std::uint8_t { kSolid = 0, kFluid = 1, kCut = 2 };

Vec parse_point(const std::string& text, const std::string& what) {
  const auto v = parse_number_list(text, what);
  if (v.size() != 3) throw UsageError(what + " '" + text + "': give three numbers X,Y,Z");
  return {v[0], v[1], v[2]};
}

// One pass over the band: the box of the surface (centres of the voxels within
// half a voxel of it, grown by half a voxel) and how many of those voxels each
// zone has (each stands for about h^2 of surface: the cell budget's estimate).
struct SurfaceSample {
  bool any = false;
  Vec lo{0, 0, 0}, hi{0, 0, 0};
  std::map<std::int32_t, std::uint64_t> voxels_by_zone;
};

SurfaceSample sample_surface(const SdfFile& file) {
  const openvdb::FloatGrid& phi = *file.surface;
  const float h = float(phi.voxelSize()[0]);
  using LeafManager = openvdb::tree::LeafManager<const openvdb::FloatTree>;
  LeafManager leaves(phi.tree());
  struct Part {
    openvdb::Coord lo{std::numeric_limits<int>::max()}, hi{std::numeric_limits<int>::min()};
    bool any = false;
    std::map<std::int32_t, std::uint64_t> zones;
  };
  tbb::enumerable_thread_specific<Part> parts;
  tbb::enumerable_thread_specific<openvdb::Int32Grid::ConstAccessor> zone_access(
      [&] { return file.zone->getConstAccessor(); });
  leaves.foreach([&](const openvdb::FloatTree::LeafNodeType& leaf, std::size_t) {
    Part& part = parts.local();
    auto& zones = zone_access.local();
    for (auto it = leaf.cbeginValueOn(); it; ++it) {
      if (std::fabs(*it) > 0.5f * h) continue;
      part.lo.minComponent(it.getCoord());
      part.hi.maxComponent(it.getCoord());
      part.any = true;
      ++part.zones[zones.getValue(it.getCoord())];
    }
  });
  SurfaceSample sample;
  openvdb::Coord lo{std::numeric_limits<int>::max()}, hi{std::numeric_limits<int>::min()};
  for (const Part& part : parts) {
    if (!part.any) continue;
    lo.minComponent(part.lo);
    hi.maxComponent(part.hi);
    sample.any = true;
    for (const auto& [zone, count] : part.zones) sample.voxels_by_zone[zone] += count;
  }
  if (!sample.any) return sample;
  const openvdb::Vec3d a = phi.indexToWorld(lo), b = phi.indexToWorld(hi);
  for (int k = 0; k < 3; ++k) {
    sample.lo[k] = a[k] - 0.5 * h;
    sample.hi[k] = b[k] + 0.5 * h;
  }
  return sample;
}

// Per-zone surface levels as a table indexed by zone id.
struct ZoneLevels {
  std::vector<int> level;  // by zone id; -1 for ids not in the table
  int min_level = kMaxLevel, max_level = 0;
  int of(std::int32_t zone) const {
    if (zone < 0 || std::size_t(zone) >= level.size() || level[zone] < 0) return min_level;
    return level[zone];
  }
};

ZoneLevels zone_levels(const LevelSpec& spec, const ZoneTable& zones) {
  ZoneLevels z;
  std::string names;
  for (const Zone& zone : zones.zones()) names += (names.empty() ? "" : ", ") + zone.name;
  for (const auto& [name, level] : spec.by_zone)
    if (!zones.find(name)) throw UsageError("--level: the field has no zone '" + name + "' (its zones: " + names + ")");
  std::int32_t max_id = 0;
  for (const Zone& zone : zones.zones()) max_id = std::max(max_id, zone.id);
  z.level.assign(std::size_t(max_id) + 1, -1);
  for (const Zone& zone : zones.zones()) {
    const auto it = spec.by_zone.find(zone.name);
    const int level = it != spec.by_zone.end() ? it->second : spec.default_level;
    if (level < 0)
      throw UsageError("--level: zone '" + zone.name + "' has no level; give a default, e.g. --level 6," +
                       spec.by_zone.begin()->first + "=" + std::to_string(spec.by_zone.begin()->second));
    if (zone.id >= 0) z.level[zone.id] = level;
    z.min_level = std::min(z.min_level, level);
    z.max_level = std::max(z.max_level, level);
  }
  if (zones.zones().empty()) {
    if (spec.default_level < 0) throw UsageError("--level: the field has no zones; give one level, e.g. --level 6");
    z.min_level = z.max_level = spec.default_level;
  }
  return z;
}

// Refinement from the field's shape at the surface (the paper's feature
// recognition), per voxel near the surface.
struct FeatureRefinement {
  double curvature = 0;     // threshold on |laplacian(phi)| * cell edge; 0: off
  int curvature_level = 0;  // at most this level
  int gap_cells = 0;        // cells across a gap; 0: off
  int gap_level = 0;        // at most this level
  float gap_side = 1;       // +1: gaps in the fluid (phi > 0), -1: in the solid
  double root_edge = 1;     // longest root edge
};

// The level a voxel near the surface asks for: its zone's, raised where the
// surface is curved (|laplacian(phi)| = the sum of the principal curvatures
// for a distance field: one level more while it times the cell edge exceeds
// the threshold) and where the kept side is a thin gap (marching from the
// surface along the gradient, phi stops growing at the gap's middle, with the
// opposite wall beyond: the gap is twice that far across, and it should hold
// gap_cells cells).
int voxel_level(const openvdb::Coord& ijk, float phi0, int zone_level, const FeatureRefinement& f,
                const openvdb::FloatGrid::ConstAccessor& access, Sampler& sample, const openvdb::FloatGrid& grid) {
  int level = zone_level;
  const double h = grid.voxelSize()[0];
  if (f.curvature > 0 && level < f.curvature_level) {
    // Second differences two voxels wide: a field re-distanced from a
    // triangulated surface is flat on each triangle and bends at its edges,
    // so the one-voxel stencil sees spikes where the wider one sees the shape.
    double laplacian = 0;
    for (int a = 0; a < 3; ++a) {
      openvdb::Coord e(0, 0, 0);
      e[a] = 2;
      laplacian += access.getValue(ijk + e) + access.getValue(ijk - e) - 2.0 * phi0;
    }
    laplacian = std::fabs(laplacian) / (4 * h * h);
    while (level < f.curvature_level && laplacian * std::ldexp(f.root_edge, -level) > f.curvature) ++level;
  }
  if (f.gap_cells > 0 && level < f.gap_level) {
    openvdb::Vec3d gradient;
    for (int a = 0; a < 3; ++a) {
      openvdb::Coord e(0, 0, 0);
      e[a] = 1;
      gradient[a] = (access.getValue(ijk + e) - access.getValue(ijk - e)) / (2 * h);
    }
    const double length = gradient.length();
    const double band = double(grid.background());
    if (length > 0.5) {
      const openvdb::Vec3d x = grid.indexToWorld(ijk), n = gradient * (f.gap_side / length);
      double previous = f.gap_side * phi0;
      for (double t = 0.5 * h; t < 2 * band; t += 0.5 * h) {
        const double v = f.gap_side * sample.wsSample(x + n * t);
        if (v >= band - h) break;  // left the band: no gap this narrow
        if (v <= previous) {  // past the middle
          // A gap only where the wall beyond faces this one (phi's gradient
          // there turned by more than 120 degrees); a concave corner's
          // bisector turns less.
          const openvdb::Vec3d p = x + n * (t + 0.5 * h);
          openvdb::Vec3d beyond;
          for (int a = 0; a < 3; ++a) {
            openvdb::Vec3d e(0.0);
            e[a] = 0.5 * h;
            beyond[a] = f.gap_side * (sample.wsSample(p + e) - sample.wsSample(p - e));
          }
          if (beyond.length() < 1e-12 || beyond.dot(n) / beyond.length() > -0.5) break;
          const double width = 2 * previous;
          const double cell = width / f.gap_cells;
          while (level < f.gap_level && std::ldexp(f.root_edge, -level) > cell) ++level;
          break;
        }
        previous = v;
      }
    }
  }
  return level;
}

// Surface seeds: for every voxel within reach of the surface, the octants of
// its zone's level that overlap its cube.
// Seeds the cells the surface passes through (each near voxel's box), at each
// voxel's level, and RINGS more cells of that level around them on every
// side: the room layermesh needs between the wall and a coarser cell.
void seed_surface(const SdfFile& file, const OctmeshDomain& d, const ZoneLevels& levels,
                  const FeatureRefinement& features, int rings, const Comm& comm, std::vector<LevelCodes>& seeds) {
  const openvdb::FloatGrid& phi = *file.surface;
  const double h = file.voxel_size();
  const float reach = float(0.9 * h);  // sqrt(3)/2 plus room for interpolation
  using LeafManager = openvdb::tree::LeafManager<const openvdb::FloatTree>;
  LeafManager leaves(phi.tree());
  struct Scratch {
    std::vector<LevelCodes> codes;  // this thread's seeds per level
    LevelCodes leaf;                 // one VDB leaf's, deduplicated before they join
  };
  tbb::enumerable_thread_specific<Scratch> local([&] { return Scratch{std::vector<LevelCodes>(seeds.size()), {}}; });
  tbb::enumerable_thread_specific<openvdb::Int32Grid::ConstAccessor> zone_access(
      [&] { return file.zone->getConstAccessor(); });
  tbb::enumerable_thread_specific<openvdb::FloatGrid::ConstAccessor> phi_access(
      [&] { return phi.getConstAccessor(); });
  // Each rank seeds from its share of the VDB leaves (any split gives the same octree).
  const std::size_t share_begin = leaves.leafCount() * std::size_t(comm.rank()) / std::size_t(comm.size());
  const std::size_t share_end = leaves.leafCount() * std::size_t(comm.rank() + 1) / std::size_t(comm.size());
  leaves.foreach([&](const openvdb::FloatTree::LeafNodeType& leaf, std::size_t index) {
    if (index < share_begin || index >= share_end) return;
    Scratch& mine = local.local();
    auto& zones = zone_access.local();
    auto& access = phi_access.local();
    Sampler sample(access, phi.transform());
    // The near voxels of this leaf with their levels; then, level by level,
    // the octants they seed, deduplicated before they join (neighbouring
    // voxels seed the same octants).
    std::vector<std::pair<openvdb::Coord, int>> near;
    bool leaf_levels[kMaxLevel + 1] = {false};
    for (auto it = leaf.cbeginValueOn(); it; ++it) {
      if (std::fabs(*it) > reach) continue;
      const openvdb::Coord ijk = it.getCoord();
      const int level = voxel_level(ijk, *it, levels.of(zones.getValue(ijk)), features, access, sample, phi);
      near.emplace_back(ijk, level);
      leaf_levels[level] = true;
    }
    for (int level = 0; level <= kMaxLevel; ++level) {
      if (!leaf_levels[level]) continue;
      mine.leaf.clear();
      const auto n = cells_per_axis(d.brick, level);
      for (const auto& [ijk, voxel_level_here] : near) {
        if (voxel_level_here != level) continue;
        const openvdb::Vec3d x = phi.indexToWorld(ijk);
        std::uint64_t lo[3], hi[3];
        bool inside = true;
        for (int a = 0; a < 3; ++a) {
          const double c = d.cell_edge(a, level);
          const double first = std::floor((x[a] - 0.5 * h - d.lo[a]) / c) - rings;
          const double last = std::floor((x[a] + 0.5 * h - d.lo[a]) / c) + rings;
          if (last < 0 || first >= double(n[a])) inside = false;
          lo[a] = std::uint64_t(std::max(0.0, first));
          hi[a] = std::uint64_t(std::min(double(n[a] - 1), last));
        }
        if (!inside) continue;
        for (std::uint64_t z = lo[2]; z <= hi[2]; ++z)
          for (std::uint64_t y = lo[1]; y <= hi[1]; ++y)
            for (std::uint64_t xx = lo[0]; xx <= hi[0]; ++xx) mine.leaf.push_back(encode_code(d.brick, level, xx, y, z));
      }
      std::sort(mine.leaf.begin(), mine.leaf.end());
      mine.leaf.erase(std::unique(mine.leaf.begin(), mine.leaf.end()), mine.leaf.end());
      mine.codes[level].insert(mine.codes[level].end(), mine.leaf.begin(), mine.leaf.end());
    }
  });
  for (auto& mine : local)
    for (std::size_t l = 0; l < mine.codes.size(); ++l) {
      seeds[l].insert(seeds[l].end(), mine.codes[l].begin(), mine.codes[l].end());
      LevelCodes().swap(mine.codes[l]);
    }
}

void seed_region(const RefinementRegion& region, const OctmeshDomain& d, const Comm& comm,
                 std::vector<LevelCodes>& seeds) {
  Vec lo, hi;
  region.bounds(lo, hi);
  const int level = region.level;
  const auto n = cells_per_axis(d.brick, level);
  std::int64_t first[3], last[3];
  for (int a = 0; a < 3; ++a) {
    const double c = d.cell_edge(a, level);
    first[a] = std::max<std::int64_t>(0, std::int64_t(std::floor((lo[a] - d.lo[a]) / c - 0.5)));
    last[a] = std::min<std::int64_t>(std::int64_t(n[a]) - 1, std::int64_t(std::ceil((hi[a] - d.lo[a]) / c - 0.5)));
    if (first[a] > last[a]) return;
  }
  // Each rank seeds its share of the layers.
  const std::int64_t layers = last[2] - first[2] + 1;
  const std::int64_t z_begin = first[2] + layers * comm.rank() / comm.size();
  const std::int64_t z_end = first[2] + layers * (comm.rank() + 1) / comm.size();
  for (std::int64_t z = z_begin; z < z_end; ++z)
    for (std::int64_t y = first[1]; y <= last[1]; ++y)
      for (std::int64_t x = first[0]; x <= last[0]; ++x) {
        const std::int64_t g[3] = {x, y, z};
        Vec centre;
        for (int a = 0; a < 3; ++a) centre[a] = d.lo[a] + (double(g[a]) + 0.5) * d.cell_edge(a, level);
        if (region.contains(centre)) seeds[level].push_back(encode_code(d.brick, level, x, y, z));
      }
}

// World position of a point given in finest-level units.
Vec world(const OctmeshDomain& d, int finest, double gx, double gy, double gz) {
  return {d.lo[0] + gx * d.cell_edge(0, finest), d.lo[1] + gy * d.cell_edge(1, finest),
          d.lo[2] + gz * d.cell_edge(2, finest)};
}

struct Classification {
  std::vector<std::uint8_t> state;
  std::vector<float> phi;  // at the centre
};

Classification classify(const LinearOctree& tree, const OctmeshDomain& d, const openvdb::FloatGrid& grid,
                        int min_surface_level) {
  const double h = grid.voxelSize()[0];
  const double margin = 0.25 * h;
  Classification c;
  c.state.resize(tree.size());
  c.phi.resize(tree.size());
  tbb::enumerable_thread_specific<openvdb::FloatGrid::ConstAccessor> access([&] { return grid.getConstAccessor(); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tree.size(), 2048), [&](const auto& r) {
    Sampler sample(access.local(), grid.transform());
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const auto g = tree.anchor(i);
      const double w = double(tree.edge(i));
      const Vec centre = world(d, tree.finest_level, g[0] + 0.5 * w, g[1] + 0.5 * w, g[2] + 0.5 * w);
      const double phi_c = sample.wsSample(openvdb::Vec3d(centre[0], centre[1], centre[2]));
      c.phi[i] = float(phi_c);
      std::uint8_t state = phi_c > 0 ? kFluid : kSolid;
      const int l = tree.level[i];
      if (l >= min_surface_level) {
        double edge[3], half_diagonal = 0, longest = 0;
        for (int a = 0; a < 3; ++a) {
          edge[a] = d.cell_edge(a, l);
          half_diagonal += 0.25 * edge[a] * edge[a];
          longest = std::max(longest, edge[a]);
        }
        half_diagonal = std::sqrt(half_diagonal);
        if (std::fabs(phi_c) <= half_diagonal + margin) {
          const int k = std::clamp(int(std::ceil(longest / h)), 2, 16);
          const double sub_radius = half_diagonal / k + margin;
          bool cut = false;
          for (int z = 0; z < k && !cut; ++z)
            for (int y = 0; y < k && !cut; ++y)
              for (int x = 0; x < k && !cut; ++x) {
                const Vec p = world(d, tree.finest_level, g[0] + (x + 0.5) * w / k, g[1] + (y + 0.5) * w / k,
                                    g[2] + (z + 0.5) * w / k);
                const double v = sample.wsSample(openvdb::Vec3d(p[0], p[1], p[2]));
                cut = (v > 0) != (phi_c > 0) || std::fabs(v) <= sub_radius;
              }
          if (cut) state = kCut;
        }
      }
      c.state[i] = state;
    }
  });
  return c;
}

struct Selection {
  std::vector<std::uint8_t> keep;  // per view leaf
  std::uint64_t leak_cells = 0;    // kept cut cells touching the kept side's cells outside the region (all ranks)
  Vec leak_at{0, 0, 0};
};

// A double through the integer reductions: one rank gives its bits, the others 0.
std::uint64_t bits_of(double x) {
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}
double double_of(std::uint64_t b) {
  double x;
  std::memcpy(&x, &b, sizeof x);
  return x;
}

Selection select_region(const Comm& comm, const RankView& v, const Halo& halo, const OctmeshDomain& d,
                        const Classification& c, std::uint8_t side, const std::string& seed_text) {
  Selection s;
  const LinearOctree& tree = v.leaves;
  const std::size_t n = tree.size();
  s.keep.assign(n, 0);
  if (seed_text.empty()) {
    for (std::size_t i = 0; i < n; ++i) s.keep[i] = c.state[i] == side || c.state[i] == kCut;
    return s;
  }
  const Vec seed = parse_point(seed_text, "--seed-point");
  for (int a = 0; a < 3; ++a)
    if (!(seed[a] >= d.lo[a] && seed[a] <= d.hi[a]))
      throw UsageError("--seed-point " + shown_point(seed) + " is outside the domain " + shown_point(d.lo) + " - " +
                       shown_point(d.hi) + "; give a point inside it");
  // The finest cell of the seed, and the rank whose range holds it.
  const auto extent = cells_per_axis(tree.brick, tree.finest_level);
  std::uint64_t g[3];
  for (int a = 0; a < 3; ++a) {
    const double f = std::floor((seed[a] - d.lo[a]) / d.cell_edge(a, tree.finest_level));
    g[a] = std::uint64_t(std::clamp(f, 0.0, double(extent[a] - 1)));
  }
  const std::uint64_t seed_code = encode_code(tree.brick, tree.finest_level, g[0], g[1], g[2]);
  const bool here = v.begin < v.end && seed_code >= v.range_start[comm.rank()] &&
                    seed_code < v.range_start[comm.rank() + 1];
  const std::size_t start = here ? tree.locate(g[0], g[1], g[2], v.begin) : n;
  std::vector<std::uint64_t> probe{0, 0};
  if (here) probe = {std::uint64_t(c.state[start]) + 1, bits_of(c.phi[start])};
  comm.sum(probe);
  const int start_state = int(probe[0]) - 1;
  const char* side_name = side == kFluid ? "fluid" : "solid";
  if (start_state == kCut)
    throw UsageError("--seed-point " + shown_point(seed) + " is in a cell the surface passes through; move it at "
                     "least one cell away from the surface");
  if (start_state != side)
    throw UsageError("--seed-point " + shown_point(seed) + " is on the " + (side == kFluid ? "solid" : "fluid") +
                     " side (phi = " + std::to_string(float(double_of(probe[1]))) + "), but --keep is " + side_name +
                     "; give a point in the " + side_name);
  // The region: the kept side's cells joined to the seed's through faces.
  std::vector<std::uint8_t> in_region(n, 0), admit(n, 0);
  if (here) in_region[start] = 1;
  for (std::size_t i = 0; i < n; ++i) admit[i] = c.state[i] == side;
  grow_over_faces(comm, v, halo, admit, in_region);
  // The cut cells joined to the region through cut cells: the surface layer
  // around it. One of them that also touches the kept side outside the region
  // means the two regions are not separated at this resolution (a leak).
  std::vector<std::uint8_t> in_layer(n, 0);
  std::vector<std::size_t> around;
  for (std::size_t i = 0; i < n; ++i) admit[i] = c.state[i] == kCut;
  for (std::size_t i = v.begin; i < v.end; ++i) {
    if (!admit[i]) continue;
    around.clear();
    tree.face_neighbours(i, around);
    for (std::size_t j : around) in_layer[i] = in_layer[i] || in_region[j];
  }
  grow_over_faces(comm, v, halo, admit, in_layer);
  for (std::size_t i = 0; i < n; ++i) s.keep[i] = in_region[i] || in_layer[i];
  std::uint64_t leaks = 0, first_leak = std::numeric_limits<std::uint64_t>::max();
  for (std::size_t i = v.begin; i < v.end; ++i) {
    if (!in_layer[i]) continue;
    around.clear();
    tree.face_neighbours(i, around);
    bool touches_other = false;
    for (std::size_t j : around) touches_other = touches_other || (c.state[j] == side && !in_region[j]);
    if (touches_other) {
      ++leaks;
      first_leak = std::min<std::uint64_t>(first_leak, v.first_global + (i - v.begin));
    }
  }
  s.leak_cells = comm.sum(leaks);
  first_leak = comm.min(first_leak);
  if (s.leak_cells > 0) {
    std::vector<std::uint64_t> at{0, 0, 0};
    if (first_leak >= v.first_global && first_leak < v.first_global + (v.end - v.begin)) {
      const std::size_t i = v.begin + std::size_t(first_leak - v.first_global);
      const auto a = tree.anchor(i);
      const double w = double(tree.edge(i));
      const Vec p = world(d, tree.finest_level, a[0] + 0.5 * w, a[1] + 0.5 * w, a[2] + 0.5 * w);
      at = {bits_of(p[0]), bits_of(p[1]), bits_of(p[2])};
    }
    comm.sum(at);
    s.leak_at = {double_of(at[0]), double_of(at[1]), double_of(at[2])};
  }
  return s;
}

// Gives each wall face (zone == WALL) the zone of the nearest surface: the face
// centre is moved onto phi = 0 along the gradient and reads the zone grid
// there (or the nearest active voxel around). Returns the count of faces that
// found no zone and took FALLBACK.
// CELL_BOX(c, lo, hi) gives a cell's box, searched voxel by voxel when the
// projection lands outside the band (cells much larger than voxels).
// NODE_AT(id) gives the position of any node a face uses (on a rank, some
// belong to ghost leaves).
template <typename NodeAt, typename CellBox>
std::uint64_t assign_wall_zones(Mesh& mesh, const SdfFile& file, std::int32_t wall, std::int32_t fallback,
                                const NodeAt& node_at, const CellBox& cell_box) {
  const openvdb::FloatGrid& grid = *file.surface;
  const double h = file.voxel_size();
  tbb::enumerable_thread_specific<openvdb::FloatGrid::ConstAccessor> access([&] { return grid.getConstAccessor(); });
  tbb::enumerable_thread_specific<openvdb::Int32Grid::ConstAccessor> zone_access(
      [&] { return file.zone->getConstAccessor(); });
  tbb::enumerable_thread_specific<std::uint64_t> missed(0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.face_count(), 4096), [&](const auto& r) {
    Sampler sample(access.local(), grid.transform());
    auto& zones = zone_access.local();
    for (std::size_t f = r.begin(); f != r.end(); ++f) {
      if (mesh.face_zone[f] != wall) continue;
      openvdb::Vec3d p(0.0);
      const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
      for (std::uint64_t k = b; k < e; ++k) {
        const Vec x = node_at(mesh.face_nodes[k]);
        p += openvdb::Vec3d(x[0], x[1], x[2]);
      }
      p /= double(e - b);
      for (int iteration = 0; iteration < 2; ++iteration) {
        const double v = sample.wsSample(p);
        openvdb::Vec3d gradient;
        for (int a = 0; a < 3; ++a) {
          openvdb::Vec3d dp(0.0);
          dp[a] = 0.5 * h;
          gradient[a] = (sample.wsSample(p + dp) - sample.wsSample(p - dp)) / h;
        }
        const double length = gradient.length();
        if (length < 1e-6) break;
        p -= gradient * (v / (length * length));
      }
      const openvdb::Coord centre = openvdb::Coord::round(grid.worldToIndex(p));
      auto& phi_access = access.local();
      std::int32_t zone = zone_near_voxel(zones, phi_access, centre);
      float best = std::numeric_limits<float>::max();
      if (zone < 0) {
        // The cell that keeps this face holds the surface (it is cut): take
        // the zone of its voxel nearest to the surface.
        Vec lo, hi;
        cell_box(mesh.face_owner[f], lo, hi);
        const openvdb::Coord a = openvdb::Coord::round(grid.worldToIndex(openvdb::Vec3d(lo[0], lo[1], lo[2])));
        const openvdb::Coord b = openvdb::Coord::round(grid.worldToIndex(openvdb::Vec3d(hi[0], hi[1], hi[2])));
        const int stride = std::max(1, (b - a).x() / 32);
        for (int z = a.z(); z <= b.z(); z += stride)
          for (int y = a.y(); y <= b.y(); y += stride)
            for (int x = a.x(); x <= b.x(); x += stride) {
              const openvdb::Coord q(x, y, z);
              if (!zones.isValueOn(q)) continue;
              const float distance = std::fabs(phi_access.getValue(q));
              if (distance < best) best = distance, zone = zones.getValue(q);
            }
      }
      if (zone < 0) {
        zone = fallback;
        ++missed.local();
      }
      mesh.face_zone[f] = zone;
    }
  });
  std::uint64_t total = 0;
  for (auto m : missed) total += m;
  return total;
}

}  // namespace

int run_octmesh(const OctmeshOptions& o, RunContext& ctx) { return run_octmesh(o, ctx, Comm()); }

int run_octmesh(const OctmeshOptions& o, RunContext& ctx, const Comm& comm) {
  log::Stopwatch total_clock;
  if (o.inputs.size() > 1)
    throw UsageError("octmesh meshes one field; give one .vdb (got " + std::to_string(o.inputs.size()) + ")");
  const std::string input = o.inputs.empty() ? "-" : o.inputs.front();
  const LevelSpec level_spec = parse_level_spec(o.level);
  const std::array<Zone, 6> side_zones = parse_boundary_spec(o.boundary);
  std::vector<RefinementRegion> regions;
  for (const auto& text : o.regions) regions.push_back(parse_region(text));
  if (!(o.grow >= 1)) throw UsageError("--grow must be at least 1 (got " + shown_number(o.grow) + ")");
  if (o.cells_between_levels < 1) throw UsageError("--cells-between-levels must be at least 1");
  if (o.surface_cells < 1 || o.surface_cells > 16)
    throw UsageError("--surface-cells must be from 1 to 16 (cells of the surface level out from the surface)");
  if (o.roots < 0) throw UsageError("--roots must be 0 (automatic) or positive");
  if (!(o.curvature >= 0)) throw UsageError("--curvature must be 0 (off) or positive");
  if (o.gap_cells < 0) throw UsageError("--gap-cells must be 0 (off) or positive");
  for (const auto& [name, value] : {std::pair<const char*, int>{"--curvature-level", o.curvature_level},
                                    {"--gap-level", o.gap_level}})
    if (value < -1 || value > kMaxLevel)
      throw UsageError(std::string(name) + " must be -1 (automatic) or a level from 0 to " + std::to_string(kMaxLevel));
  if (!(o.max_cells >= 0)) throw UsageError("--max-cells must be 0 (no budget) or positive");
  if (!o.seed_point.empty()) parse_point(o.seed_point, "--seed-point");
  std::vector<double> domain_numbers;
  if (!o.domain.empty()) {
    domain_numbers = parse_number_list(o.domain, "--domain");
    if (domain_numbers.size() != 6) throw UsageError("--domain takes 6 numbers X0,Y0,Z0,X1,Y1,Z1");
    for (int a = 0; a < 3; ++a)
      if (!(domain_numbers[a] < domain_numbers[a + 3]))
        throw UsageError("--domain: the minimum must be below the maximum on every axis");
  }
  if (o.threads < 0) throw UsageError("--threads must be 0 (all cores) or positive");
  std::unique_ptr<tbb::global_control> thread_limit;
  if (o.threads > 0)
    thread_limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);
  if (o.vtk == "-") throw UsageError("--vtk needs a file name (VTK writes files, not stdout)");
  if (o.output == "-" && comm.size() > 1)
    throw UsageError("under mpirun give the mesh a file, -o OUT.lmsh: mpirun relays the ranks' stdout through a "
                     "terminal, which is no place for binary data");
  if (!o.vtk.empty() && comm.size() > 1)
    throw UsageError("--vtk writes the whole mesh from one process; under mpirun leave it out and look at the "
                     "LMSH file with meshslice, or run octmesh without mpirun");
  // One output, made by rank 0; the other ranks write into it (MPI-IO).
  std::unique_ptr<AtomicOutput> out;
  comm.on_root([&] { out = std::make_unique<AtomicOutput>(o.output, true); });

  log::Stopwatch clock;
  auto& r = ctx.report;
  Report seconds, peak_mib;  // per phase: its time, and the peak memory once it is done
  // Under mpirun only rank 0 gets stdin: it reads the field and sends it on.
  std::string bytes;
  if (input == "-" && comm.size() > 1) {
    comm.on_root([&] { bytes = read_input_bytes(input); });
    bytes = comm.broadcast(bytes);
  } else {
    bytes = read_input_bytes(input);
  }
  Provenance provenance = run_provenance(ctx);
  provenance.add_input(input, bytes);
  r["input"] = {{"path", input}, {"sha256", provenance.inputs.front().sha256}};
  SdfFile file = read_sdf_bytes(bytes, display_name(input));
  std::string().swap(bytes);  // hashed and parsed: not needed again
  provenance.history = file.provenance.history;
  provenance.history.push_back(file.provenance.to_json());
  const double h = file.voxel_size();
  seconds["read"] = clock.seconds();
  peak_mib["read"] = double(log::peak_rss_bytes()) / (1 << 20);

  clock = log::Stopwatch();
  const SurfaceSample surface = sample_surface(file);
  const Vec& box_lo = surface.lo;
  const Vec& box_hi = surface.hi;
  if (!surface.any)
    throw BadInputError(display_name(input) + ": the field has no surface (no voxel near phi = 0); is it empty?");
  Vec lo, hi;
  if (domain_numbers.empty()) {
    for (int a = 0; a < 3; ++a) {
      const double centre = 0.5 * (box_lo[a] + box_hi[a]), half = 0.5 * (box_hi[a] - box_lo[a]) * o.grow;
      lo[a] = centre - half;
      hi[a] = centre + half;
    }
  } else {
    lo = {domain_numbers[0], domain_numbers[1], domain_numbers[2]};
    hi = {domain_numbers[3], domain_numbers[4], domain_numbers[5]};
    for (int a = 0; a < 3; ++a)
      if (box_lo[a] < lo[a] || box_hi[a] > hi[a])
        throw UsageError("--domain " + shown_point(lo) + " - " + shown_point(hi) + " does not contain the surface's box " +
                         shown_point(box_lo) + " - " + shown_point(box_hi) + "; enlarge it");
  }
  for (auto& region : regions)
    if (region.kind == RefinementRegion::Wake) region.a = box_lo, region.b = box_hi;
  const OctmeshDomain d = make_domain(lo, hi, o.roots > 0 ? o.roots : automatic_roots(lo, hi));
  const ZoneLevels levels = zone_levels(level_spec, file.zones);
  FeatureRefinement features;
  features.curvature = o.curvature;
  features.curvature_level = o.curvature_level >= 0 ? o.curvature_level : std::min(kMaxLevel, levels.max_level + 2);
  features.gap_cells = o.gap_cells;
  features.gap_level = o.gap_level >= 0 ? o.gap_level : std::min(kMaxLevel, levels.max_level + 2);
  features.gap_side = o.keep == "solid" ? -1.0f : 1.0f;
  features.root_edge = std::max({d.root_extent[0], d.root_extent[1], d.root_extent[2]});
  int finest = levels.max_level;
  if (features.curvature > 0) finest = std::max(finest, features.curvature_level);
  if (features.gap_cells > 0) finest = std::max(finest, features.gap_level);
  for (const auto& region : regions) finest = std::max(finest, region.level);
  const int key_limit = max_level_for(d.brick);
  const std::string brick_text =
      std::to_string(d.brick.nx) + "x" + std::to_string(d.brick.ny) + "x" + std::to_string(d.brick.nz);
  if (finest > key_limit)
    throw UsageError("level " + std::to_string(finest) + " is beyond what the 64-bit octree key holds on a " +
                     brick_text + " brick of roots (at most level " + std::to_string(key_limit) +
                     "); use a coarser level or fewer roots");
  for (int l = levels.min_level; l <= levels.max_level; ++l) {
    double edge = 0;
    for (int a = 0; a < 3; ++a) edge = std::max(edge, d.cell_edge(a, l));
    if (edge < h && l == levels.max_level)
      log::warning("level " + std::to_string(l) + " cells (edge " + shown_number(edge) + ") are smaller than the field's voxels (" +
                   shown_number(h) + "): the field cannot resolve them; make the field with stl2sdf --voxel " + shown_number(edge));
  }

  // The cell budget, from the surface's area (voxels within half a voxel of it,
  // each about h^2 of it) and the regions' volumes, before any big allocation.
  {
    std::vector<double> area(finest + 1, 0.0);
    for (const auto& [zone, voxels] : surface.voxels_by_zone) area[levels.of(zone)] += double(voxels) * h * h;
    double estimate = double(d.brick.nx) * d.brick.ny * d.brick.nz;
    for (int l = 0; l <= finest; ++l) {
      const double edge = d.cell_edge(0, l) * d.cell_edge(1, l) * d.cell_edge(2, l);
      // A shell about two cells thick at the surface level (and its rings on
      // both sides), and the graded shells around it (each coarser level a
      // quarter as many cells).
      estimate += area[l] / std::pow(edge, 2.0 / 3.0) *
                  (2.0 * o.surface_cells + 1.0 / 3.0 * 2.0 * o.cells_between_levels);
    }
    for (const auto& region : regions)
      estimate += region.volume() / (d.cell_edge(0, region.level) * d.cell_edge(1, region.level) *
                                     d.cell_edge(2, region.level));
    r["estimated_cells"] = std::uint64_t(estimate);
    if (o.max_cells > 0 && estimate > o.max_cells)
      throw ResourceError("about " + std::to_string(std::uint64_t(estimate)) + " cells estimated, over --max-cells " +
                          std::to_string(std::uint64_t(o.max_cells)) + "; use a coarser --level or raise the budget");
  }

  // Phase figures: the time here, and the largest peak memory of any rank.
  const auto phase_done = [&](const char* name) {
    seconds[name] = clock.seconds();
    peak_mib[name] = double(comm.max(log::peak_rss_bytes())) / (1 << 20);
  };

  std::vector<LevelCodes> seeds(finest + 1);
  seed_surface(file, d, levels, features, o.surface_cells - 1, comm, seeds);
  for (const auto& region : regions) seed_region(region, d, comm, seeds);
  phase_done("seed");

  // The octree, built over ranges of the Morton curve chosen from the seeds,
  // then evened out by leaf count.
  clock = log::Stopwatch();
  LinearOctree local_tree;
  if (comm.size() == 1) {
    local_tree = build_balanced_octree(d.brick, std::move(seeds), o.cells_between_levels);
  } else {
    int seeded = 0;
    for (int l = finest; l > 0 && seeded == 0; --l)
      if (!seeds[l].empty()) seeded = l;
    const int global_finest = int(comm.max(std::uint64_t(seeded)));
    RangeOwners owners(comm, choose_seed_bounds(comm, seeds, global_finest));
    local_tree = build_balanced_octree(d.brick, std::move(seeds), o.cells_between_levels, &owners);
  }
  const std::uint64_t octree_cells = comm.sum(std::uint64_t(local_tree.size()));
  const int tree_finest = local_tree.finest_level;
  phase_done("balance");
  if (o.max_cells > 0 && double(octree_cells) > o.max_cells)
    throw ResourceError("the octree has " + std::to_string(octree_cells) + " cells, over --max-cells " +
                        std::to_string(std::uint64_t(o.max_cells)) + "; use a coarser --level or raise the budget");
  clock = log::Stopwatch();
  repartition(comm, local_tree);
  RankView view = make_rank_view(comm, std::move(local_tree));  // not const: its codes go before the fields
  const Halo halo(comm, view);
  const LinearOctree& tree = view.leaves;
  phase_done("partition");

  clock = log::Stopwatch();
  const Classification classes = classify(tree, d, *file.surface, levels.min_level);
  const std::uint8_t side = o.keep == "solid" ? kSolid : kFluid;
  const Selection selection = select_region(comm, view, halo, d, classes, side, o.seed_point);
  phase_done("classify");
  // A field of one zone gives that zone to every wall face (assign_wall_zones'
  // answer, found or fallen back to, is the one zone there is): its grids are
  // not needed after the classification, and go before the mesh's arrays come
  // (about 50 MiB at 512 voxels, a seventh of the peak at 1M cells), and the
  // wall zones need no search.
  const bool one_zone = file.zones.zones().size() == 1;
  if (one_zone) {
    file.surface.reset();
    file.zone.reset();
    release_free_heap();
  }
  if (selection.leak_cells > 0)
    log::warning("the kept region touches " + std::to_string(selection.leak_cells) +
                 " cut cells that also touch another " + (side == kFluid ? "fluid" : "solid") +
                 " region, first at " + shown_point(selection.leak_at) +
                 ": the wall there is thinner than the cells; refine it (--level) to keep the regions apart");

  // Zones: the field's, the domain sides', one interior and one cell zone.
  clock = log::Stopwatch();
  ZoneTable table = file.zones;
  std::array<std::int32_t, 6> side_id;
  for (int s = 0; s < 6; ++s) side_id[s] = table.add(side_zones[s].name, side_zones[s].bc_type);
  std::int32_t next_id = 0;
  for (const Zone& z : table.zones()) next_id = std::max(next_id, z.id + 1);
  const auto free_name = [&](std::string name) {
    while (table.find(name)) name += "_mesh";
    return name;
  };
  const MeshZone interior{next_id, ZoneKind::Interior, free_name("interior"), "interior"};
  const MeshZone cells_zone{next_id + 1, ZoneKind::Cell, free_name(side == kFluid ? "fluid" : "solid"),
                            side == kFluid ? "fluid" : "solid"};
  const std::int32_t wall_placeholder = next_id + 2;
  std::int32_t fallback_wall = -1;
  for (const Zone& z : file.zones.zones())
    if (fallback_wall < 0) fallback_wall = z.id;
  if (fallback_wall < 0) fallback_wall = table.add("wall", "wall");

  ConformalMeshSpec spec;
  spec.origin = d.lo;
  spec.root_extent = d.root_extent;
  spec.side_zone = side_id;
  spec.interior_zone = interior.id;
  spec.wall_zone = wall_placeholder;

  // Numbering: nodes and cells in Morton order, each rank's after the ranks
  // before it; the ghosts' numbers come from their owners.
  const std::size_t leaves = tree.size();
  std::vector<std::uint32_t> masks(leaves, 0);
  std::vector<std::uint32_t> node_base(leaves, 0);  // 32 bits: check_mesh_numbering
  std::vector<std::int32_t> cell_id(leaves, -1);
  std::uint64_t first_node = 0;
  std::int64_t first_cell = 0;
  // The mesh phase's steps, timed apart, with the peak memory once each is done
  // (the report's mesh_step_seconds and mesh_step_peak_mib).
  Report step_seconds, step_peak_mib;
  log::Stopwatch step_clock;
  const auto step_done = [&](const char* name) {
    step_seconds[name] = step_clock.seconds();
    step_peak_mib[name] = double(comm.max(log::peak_rss_bytes())) / (1 << 20);
    step_clock = log::Stopwatch();
  };
  {
    const std::vector<std::uint32_t> local_masks = local_node_masks(tree, selection.keep, view.begin, view.end);
    std::copy(local_masks.begin(), local_masks.end(), masks.begin() + std::ptrdiff_t(view.begin));
    const LeafCounts local = count_nodes_and_cells(masks, selection.keep, view.begin, view.end);
    first_node = comm.exclusive_sum(local.nodes);
    first_cell = std::int64_t(comm.exclusive_sum(local.cells));
    check_mesh_numbering(comm.sum(local.nodes), comm.sum(local.cells));
    number_leaves(masks, selection.keep, view.begin, view.end, first_node, std::uint64_t(first_cell), node_base,
                  cell_id);
  }
  halo.share(masks);
  halo.share(node_base);
  halo.share(cell_id);
  step_done("numbering");
  // What the classification and numbering freed (their temporaries, about
  // 8 MB at 1.2M cells) goes back before the mesh's arrays come.
  release_free_heap();
  Mesh mesh;  // this rank's slice: its cells, the faces they make, its leaves' nodes
  std::vector<std::uint32_t> cell_leaf;
  build_slice_mesh(tree, selection.keep, masks, node_base, cell_id, spec, view.begin, view.end, mesh, cell_leaf);
  step_done("faces");
  const std::uint64_t cells_total = comm.sum(std::uint64_t(mesh.cell_count()));
  if (cells_total == 0)
    throw BadInputError(display_name(input) + ": no cell is on the kept (" + o.keep + ") side of the surface");
  // The view leaf of any cell a face names (owners may be ghosts).
  std::vector<std::pair<std::int64_t, std::size_t>> ghost_cells;
  for (std::size_t i = 0; i < leaves; ++i)
    if (!view.local(i) && cell_id[i] >= 0) ghost_cells.emplace_back(cell_id[i], i);
  const auto leaf_of_cell = [&](std::int64_t cell) -> std::size_t {
    if (cell >= first_cell && cell < first_cell + std::int64_t(mesh.cell_count()))
      return cell_leaf[std::size_t(cell - first_cell)];
    const auto it = std::lower_bound(ghost_cells.begin(), ghost_cells.end(), std::make_pair(cell, std::size_t(0)));
    if (it == ghost_cells.end() || it->first != cell) throw InternalError("octmesh: a face names a cell this rank cannot see");
    return it->second;
  };
  if (one_zone)
    for (std::int32_t& z : mesh.face_zone)
      if (z == wall_placeholder) z = fallback_wall;
  const std::uint64_t zone_misses_here = one_zone ? 0 : assign_wall_zones(
      mesh, file, wall_placeholder, fallback_wall,
      [&](std::uint64_t id) -> Vec {
        if (id >= first_node && id - first_node < mesh.nodes.size()) return mesh.nodes[id - first_node];
        return node_position(tree, masks, node_base, spec, id);
      },
      [&](std::int64_t cell, Vec& box_lo, Vec& box_hi) {
        const std::size_t leaf = leaf_of_cell(cell);
        const auto g = tree.anchor(leaf);
        const double w = double(tree.edge(leaf));
        box_lo = world(d, tree.finest_level, double(g[0]), double(g[1]), double(g[2]));
        box_hi = world(d, tree.finest_level, g[0] + w, g[1] + w, g[2] + w);
      });
  const std::uint64_t zone_misses = comm.sum(zone_misses_here);
  step_done("wall_zones");
  // The numbering is in the faces now; its arrays go before the fields come.
  std::vector<std::uint32_t>().swap(masks);
  std::vector<std::uint32_t>().swap(node_base);
  std::vector<std::int32_t>().swap(cell_id);
  // So are the octree's codes (8 bytes per leaf): from here on only its
  // levels are read, for the fields.
  std::vector<std::uint64_t>().swap(view.leaves.code);
  // Arrays of this size may come from the heap (glibc raises its mmap
  // threshold after big frees), whose freed pages stay resident unless given
  // back; the fields would otherwise be added on top of them.
  release_free_heap();
  // Faces per zone over all ranks: the zone table lists the zones in use.
  std::vector<std::uint64_t> faces_in_zone(std::size_t(next_id + 2), 0);
  for (std::int32_t z : mesh.face_zone) ++faces_in_zone[z];
  comm.sum(faces_in_zone);
  for (const Zone& z : table.zones())
    if (faces_in_zone[z.id]) mesh.zones.push_back(MeshZone{z.id, ZoneKind::Boundary, z.name, z.bc_type});
  mesh.zones.push_back(interior);
  mesh.zones.push_back(cells_zone);
  std::fill(mesh.cell_zone.begin(), mesh.cell_zone.end(), cells_zone.id);

  // Fields, and the figures of the report (sums over the ranks).
  const std::size_t cells = mesh.cell_count();
  MeshField level_field{"level", FieldLocation::Cell, 1, std::vector<double>(cells)};
  MeshField cut_field{"cut", FieldLocation::Cell, 1, std::vector<double>(cells)};
  MeshField phi_field{"phi", FieldLocation::Cell, 1, std::vector<double>(cells)};
  // Per level: cells, cut cells, hexahedra (three counts each).
  std::vector<std::uint64_t> by_level(3 * std::size_t(finest + 1), 0);
  for (std::size_t c = 0; c < cells; ++c) {
    const std::size_t leaf = cell_leaf[c];
    const int l = tree.level[leaf];
    const bool cut = classes.state[leaf] == kCut;
    level_field.values[c] = l;
    cut_field.values[c] = cut ? 1 : 0;
    phi_field.values[c] = classes.phi[leaf];
    ++by_level[3 * l];
    by_level[3 * l + 1] += cut;
    by_level[3 * l + 2] += mesh.cell_type[c] == CellType::Hex;
  }
  comm.sum(by_level);
  std::uint64_t cut_cells = 0, hexes = 0;
  double kept_volume = 0, cut_volume = 0;
  for (int l = 0; l <= finest; ++l) {
    const double volume = d.cell_edge(0, l) * d.cell_edge(1, l) * d.cell_edge(2, l);
    cut_cells += by_level[3 * l + 1];
    hexes += by_level[3 * l + 2];
    kept_volume += double(by_level[3 * l] - by_level[3 * l + 1]) * volume;
    cut_volume += double(by_level[3 * l + 1]) * volume;
  }
  // Moved in one by one: a braced list would copy them (its elements are const),
  // 24 bytes per cell at the peak.
  mesh.fields.clear();
  mesh.fields.reserve(3);
  mesh.fields.push_back(std::move(level_field));
  mesh.fields.push_back(std::move(cut_field));
  mesh.fields.push_back(std::move(phi_field));
  mesh.provenance = provenance.to_json();
  std::uint64_t boundary_faces = 0;
  for (std::int64_t nb : mesh.face_neighbour) boundary_faces += nb < 0;
  boundary_faces = comm.sum(boundary_faces);
  const LmshCounts counts{comm.sum(std::uint64_t(mesh.nodes.size())), comm.sum(std::uint64_t(mesh.face_count())),
                          comm.sum(std::uint64_t(mesh.face_nodes.size())), cells_total};
  step_done("fields");
  phase_done("mesh");

  clock = log::Stopwatch();
  if (comm.size() == 1) {
    write_lmsh(mesh, out->stream());
    out->commit();
    if (!o.vtk.empty()) write_vtu(mesh, o.vtk);
  } else {
    // Every rank writes its slice at its offsets of one file; rank 0 adds the
    // frame (headers, zones, provenance, checksums joined from the slices').
    Mesh metadata;
    metadata.zones = mesh.zones;
    for (const MeshField& f : mesh.fields) metadata.fields.push_back(MeshField{f.name, f.location, f.components, {}});
    metadata.provenance = mesh.provenance;
    const LmshLayout layout(counts, metadata);
    const LmshSlice slice{&mesh, first_node, comm.exclusive_sum(mesh.face_count()),
                          comm.exclusive_sum(mesh.face_nodes.size()), std::uint64_t(first_cell)};
    const std::string path = comm.broadcast(comm.rank() == 0 ? out->temporary_path() : std::string());
    ParallelFile target(comm, path);
    const LmshSink sink = [](void* context, std::uint64_t offset, const char* data, std::size_t size) {
      static_cast<ParallelFile*>(context)->write_at(offset, data, size);
    };
    std::vector<std::uint64_t> words;
    for (const LmshPiece& piece : layout.write_slice(slice, sink, &target))
      words.insert(words.end(), {piece.offset, piece.length, std::uint64_t(piece.crc)});
    words = comm.gather_all(words);
    if (comm.rank() == 0) {
      std::vector<LmshPiece> pieces;
      for (std::size_t k = 0; k + 3 <= words.size(); k += 3)
        pieces.push_back(LmshPiece{words[k], words[k + 1], std::uint32_t(words[k + 2])});
      layout.write_frame(pieces, sink, &target);
    }
    target.close();
    if (comm.rank() == 0) out->commit();
  }
  phase_done("write");

  Report faces_by_zone = Report::object();
  for (const MeshZone& z : mesh.zones)
    if (z.kind != ZoneKind::Cell) faces_by_zone[z.name] = faces_in_zone[z.id];
  r["ranks"] = comm.size();
  r["brick"] = {d.brick.nx, d.brick.ny, d.brick.nz};
  r["domain_min"] = {d.lo[0], d.lo[1], d.lo[2]};
  r["domain_max"] = {d.hi[0], d.hi[1], d.hi[2]};
  r["root_extent"] = {d.root_extent[0], d.root_extent[1], d.root_extent[2]};
  r["voxel_size"] = h;
  r["levels"] = {{"min_surface", levels.min_level}, {"max_surface", levels.max_level}, {"finest", tree_finest}};
  r["octree_cells"] = octree_cells;
  r["cells"] = cells_total;
  r["cells_by_type"] = {{"hex", hexes}, {"polyhedron", cells_total - hexes}};
  Report per_level = Report::object();
  for (int l = 0; l <= finest; ++l)
    if (by_level[3 * l]) per_level[std::to_string(l)] = by_level[3 * l];
  r["cells_by_level"] = per_level;
  r["cut_cells"] = cut_cells;
  r["faces"] = counts.faces;
  r["boundary_faces"] = boundary_faces;
  r["faces_by_zone"] = faces_by_zone;
  r["nodes"] = counts.nodes;
  r["volume"] = {{"uncut", kept_volume}, {"cut", cut_volume},
                 {"domain", (d.hi[0] - d.lo[0]) * (d.hi[1] - d.lo[1]) * (d.hi[2] - d.lo[2])}};
  r["leak_cells"] = selection.leak_cells;
  r["wall_faces_without_zone"] = zone_misses;
  seconds["total"] = total_clock.seconds();
  r["phase_seconds"] = seconds;
  r["phase_peak_mib"] = peak_mib;
  r["mesh_step_seconds"] = step_seconds;
  r["mesh_step_peak_mib"] = step_peak_mib;
  r["seconds"] = total_clock.seconds();
  if (zone_misses > 0)
    log::warning(std::to_string(zone_misses) + " wall faces found no zone in the field near them and were given '" +
                 table.find(fallback_wall)->name + "'");
  log::info(std::to_string(cells_total) + " cells (" + std::to_string(cut_cells) + " cut), " +
            std::to_string(counts.faces) + " faces, " + std::to_string(counts.nodes) + " nodes in " +
            shown_number(total_clock.seconds()) + " s" +
            (comm.size() > 1 ? " on " + std::to_string(comm.size()) + " ranks" : std::string()));
  return 0;
}

}  // namespace lm
