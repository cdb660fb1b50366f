#include "tools/sdfedit/edit_grid.hpp"

#include <openvdb/tools/LevelSetFilter.h>
#include <openvdb/tools/Morphology.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "formats/surface.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "tools/sdf2stl/isosurface.hpp"
#include "tools/stl2sdf/band_distance.hpp"
#include "tools/stl2sdf/mesh_to_sdf.hpp"

namespace lm {
namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using FloatTree = openvdb::FloatTree;
using FloatLeaf = FloatTree::LeafNodeType;
using ZoneLeaf = openvdb::Int32Tree::LeafNodeType;

constexpr int kBlock = kBlockEdge;
static_assert(kBlock == FloatLeaf::DIM, "blocks are the trees' leaves");
// A block's voxel centres lie within this many voxels of its centre.
const double kHalfDiagonal = 0.5 * (kBlock - 1) * std::sqrt(3.0);



// How a tool relates to one block: far outside (every voxel beyond the band),
// far inside, or near (voxel values needed).
enum class Side { FarOutside, FarInside, Near };

// A tool's signed distance (world units) at the object's voxel centres.
class ToolField {
 public:
  virtual ~ToolField() = default;
  virtual Side classify(const Coord& block_origin, double band) const = 0;
  virtual void block_values(const Coord& block_origin, float* out) const = 0;
  // Index box of voxels within PAD (world) of the solid; false when unbounded.
  virtual bool bounds(double pad, CoordBBox& box) const = 0;
};

// Analytic shapes (all copies of a pattern): φ = min over the copies. Each copy is
// an exact distance, hence 1-Lipschitz, which makes the block test sound.
class AnalyticTool : public ToolField {
 public:
  AnalyticTool(std::vector<ShapeSpec> copies, const openvdb::math::Transform& transform, double band)
      : copies_(std::move(copies)), transform_(transform), dx_(transform.voxelSize()[0]) {
    for (const auto& s : copies_) {
      CoordBBox box;
      const bool bounded = copy_bounds(s, band, box);
      boxes_.push_back(box);
      bounded_.push_back(bounded);
    }
  }
  Side classify(const Coord& o, double band) const override {
    const Vec3 centre = world(o.offsetBy(kBlock / 2).asVec3d() - openvdb::Vec3d(0.5));
    double nearest = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < copies_.size(); ++k) {
      if (bounded_[k] && !boxes_[k].hasOverlap(CoordBBox(o, o.offsetBy(kBlock - 1)))) continue;
      nearest = std::min(nearest, copies_[k].distance(centre));
    }
    const double reach = (kHalfDiagonal + 1e-6) * dx_;
    if (nearest - reach >= band) return Side::FarOutside;
    if (nearest + reach <= -band) return Side::FarInside;
    return Side::Near;
  }
  void block_values(const Coord& o, float* out) const override {
    std::vector<std::size_t> relevant;
    for (std::size_t k = 0; k < copies_.size(); ++k)
      if (!bounded_[k] || boxes_[k].hasOverlap(CoordBBox(o, o.offsetBy(kBlock - 1)))) relevant.push_back(k);
    for (int i = 0; i < kBlockVoxels; ++i) {
      const Vec3 p = world(voxel_in_block(o, i).asVec3d());
      double d = std::numeric_limits<double>::infinity();
      for (std::size_t k : relevant) d = std::min(d, copies_[k].distance(p));
      out[i] = static_cast<float>(std::min(d, 1e30));
    }
  }
  bool bounds(double pad, CoordBBox& box) const override {
    box = CoordBBox();
    for (std::size_t k = 0; k < copies_.size(); ++k) {
      CoordBBox b;
      if (!copy_bounds(copies_[k], pad, b)) return false;
      box.expand(b);
    }
    return true;
  }

 private:
  Vec3 world(const openvdb::Vec3d& index) const {
    const openvdb::Vec3d w = transform_.indexToWorld(index);
    return {w[0], w[1], w[2]};
  }
  bool copy_bounds(const ShapeSpec& s, double pad, CoordBBox& box) const {
    if (!s.bounded()) return false;
    Vec3 lo, hi;
    s.bounds(pad, lo, hi);
    const openvdb::Vec3d a = transform_.worldToIndex(openvdb::Vec3d(lo[0], lo[1], lo[2]));
    const openvdb::Vec3d b = transform_.worldToIndex(openvdb::Vec3d(hi[0], hi[1], hi[2]));
    box = CoordBBox(Coord::floor(a), Coord::ceil(b));
    return true;
  }
  std::vector<ShapeSpec> copies_;
  std::vector<CoordBBox> boxes_;
  std::vector<bool> bounded_;
  const openvdb::math::Transform& transform_;
  double dx_;
};

// A tool that is itself a level set in the object's index space (stl and vdb tools,
// converted by stl2sdf's library at the object's voxel size, or a field on the same
// grid), with a band at least as wide as the object's: a block without a leaf is
// then wholly beyond the band, on the side its tile value says.
class GridTool : public ToolField {
 public:
  explicit GridTool(openvdb::FloatGrid::Ptr grid) : grid_(std::move(grid)) {}
  Side classify(const Coord& o, double) const override {
    auto acc = grid_->getConstAccessor();
    if (acc.probeConstLeaf(o)) return Side::Near;
    return acc.getValue(o) < 0 ? Side::FarInside : Side::FarOutside;
  }
  void block_values(const Coord& o, float* out) const override {
    auto acc = grid_->getConstAccessor();
    for (int i = 0; i < kBlockVoxels; ++i) out[i] = acc.getValue(voxel_in_block(o, i));
  }
  bool bounds(double, CoordBBox& box) const override {
    box = grid_->evalActiveVoxelBoundingBox();
    return true;
  }

 private:
  openvdb::FloatGrid::Ptr grid_;
};

// A surface file as a tool: read, placed, converted at the object's voxel size.
std::unique_ptr<ToolField> surface_tool(const Surface& local, const std::vector<ShapeSpec>& copies,
                                        double voxel, double band_voxels) {
  Surface placed_surface;
  for (const auto& copy : copies) {
    const auto base = static_cast<std::uint32_t>(placed_surface.vertices.size());
    for (const auto& v : local.vertices) placed_surface.vertices.push_back(copy.placement.to_world(v));
    for (const auto& t : local.triangles)
      placed_surface.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  }
  std::vector<std::int32_t> zones(placed_surface.triangles.size(), 0);
  // The same band as the object's: a block without a leaf is then beyond the band.
  SdfFile tool = mesh_to_sdf(placed_surface, zones, {voxel, band_voxels});
  return std::make_unique<GridTool>(tool.surface);
}

// The tool of a CSG operation, with every pattern copy placed.
std::unique_ptr<ToolField> make_tool(const EditOperation& op, const SdfFile& file, Provenance& provenance) {
  std::vector<ShapeSpec> copies;
  if (op.pattern) {
    for (const Frame& f : pattern_frames(*op.pattern)) {
      Placement outer;
      outer.translation = f.origin;
      outer.rotation = f.rotation;
      copies.push_back(placed(op.tool, outer));
    }
  } else {
    copies.push_back(op.tool);
  }
  const double voxel = file.voxel_size();
  const double band_voxels = file.surface->background() / voxel;
  if (op.tool.kind == ShapeKind::Stl || op.tool.kind == ShapeKind::Vdb) {
    const std::string bytes = read_input_bytes(op.tool.path);
    provenance.add_input(op.tool.path, bytes);
    Surface local;
    if (op.tool.kind == ShapeKind::Stl) {
      local = read_surface_from_bytes(bytes, display_name(op.tool.path), {});
    } else {
      const SdfFile tool_file = read_sdf_bytes(bytes, display_name(op.tool.path));
      // A field on the object's own grid, unmoved, is the tool as it is.
      const bool same_grid = tool_file.surface->transform() == file.surface->transform() &&
                             tool_file.surface->background() >= file.surface->background() &&
                             !op.pattern && op.tool.placement.scale == 1 &&
                             op.tool.placement.translation == Vec3{0, 0, 0} &&
                             op.tool.placement.rotation == Placement().rotation;
      if (same_grid) return std::make_unique<GridTool>(tool_file.surface);
      local = isosurface(*tool_file.surface);
      if (local.triangles.empty())
        throw BadInputError(op.source + ": " + display_name(op.tool.path) +
                            " has no zero level set to use as a tool");
    }
    return surface_tool(local, copies, voxel, band_voxels);
  }
  return std::make_unique<AnalyticTool>(copies, file.surface->transform(), file.surface->background());
}


// Writes one recomputed block into the trees: a tile when nothing in it is in the
// band (so untouched interiors stay sparse), else a leaf.
}  // namespace

void write_block(SdfFile& file, const BlockValues& r) {
  const float background = file.surface->background();
  int active = 0, negative = 0;
  for (int i = 0; i < kBlockVoxels; ++i) active += r.active[i], negative += r.value[i] < 0;
  auto& surface = file.surface->tree();
  auto& zone = file.zone->tree();
  if (active == 0 && (negative == 0 || negative == kBlockVoxels)) {
    surface.addTile(1, r.origin, negative ? -background : background, false);
    zone.addTile(1, r.origin, -1, false);
    return;
  }
  FloatLeaf* leaf = surface.touchLeaf(r.origin);
  ZoneLeaf* zone_leaf = zone.touchLeaf(r.origin);
  for (int i = 0; i < kBlockVoxels; ++i) {
    const auto offset = static_cast<openvdb::Index>(i);
    if (r.active[i]) {
      leaf->setValueOn(offset, r.value[i]);
      zone_leaf->setValueOn(offset, r.zone[i]);
    } else {
      leaf->setValueOff(offset, r.value[i] < 0 ? -background : background);
      zone_leaf->setValueOff(offset, -1);
    }
  }
}

void write_block_tile(SdfFile& file, const Coord& origin, bool inside) {
  const float background = file.surface->background();
  file.surface->tree().addTile(1, origin, inside ? -background : background, false);
  file.zone->tree().addTile(1, origin, -1, false);
}

// Re-distances the voxels of BLOCKS: φ = ±(exact distance to the zero isosurface of
// the field around them) − SHIFT, signed as φ was, computed out to REACH voxels
// (at least the band, plus |SHIFT| for an offset); voxels that end within the band
// are active. Each takes the zone of its closest isosurface triangle. Returns the
// number of active voxels set.
std::uint64_t redistance_blocks(SdfFile& file, const std::vector<Coord>& blocks, double reach,
                                float shift, std::uint64_t* triangle_count) {
  if (blocks.empty()) return 0;
  const float background = file.surface->background();
  const double voxel = file.voxel_size();
  const float isovalue = 0.0f;
  // The isosurface is needed within BAND (+1 for marching cubes) of the blocks;
  // triangles from a copy of the field 2 rings of blocks wider are trusted one ring
  // in (the copy's edge makes a false surface of its own).
  const int trusted_rings = static_cast<int>(std::ceil((reach + 1) / kBlock));
  BlockMask trusted;
  for (const Coord& b : blocks) trusted.insert(b);
  trusted.dilate(trusted_rings);
  BlockMask copied = trusted;
  copied.dilate(1);

  auto local = openvdb::FloatGrid::create(background);
  local->setTransform(file.surface->transform().copy());
  {
    auto acc = file.surface->getConstAccessor();
    for (const Coord& b : copied.blocks()) {
      if (const FloatLeaf* leaf = acc.probeConstLeaf(b)) {
        local->tree().addLeaf(new FloatLeaf(*leaf));
      } else {
        const float v = acc.getValue(b);
        if (v < isovalue) local->tree().addTile(1, b, -background, false);
      }
    }
  }
  // Index space; only triangles whose corners all lie in trusted blocks.
  Surface iso = isosurface(*local, isovalue);
  local.reset();
  {
    for (auto& p : iso.vertices) p = {p[0] / voxel, p[1] / voxel, p[2] / voxel};
    std::vector<std::array<std::uint32_t, 3>> kept;
    openvdb::tree::ValueAccessor<const openvdb::MaskTree> trusted_acc(trusted.tree());
    for (const auto& t : iso.triangles) {
      bool ok = true;
      for (int v = 0; v < 3 && ok; ++v) {
        const auto& p = iso.vertices[t[v]];
        ok = trusted_acc.isValueOn(BlockMask::key(block_of(Coord::round(openvdb::Vec3d(p[0], p[1], p[2])))));
      }
      if (ok) kept.push_back(t);
    }
    iso.triangles.swap(kept);
  }
  if (triangle_count) *triangle_count += iso.triangles.size();

  // Each triangle's zone: that of the band voxel nearest its centre.
  std::vector<std::int32_t> triangle_zone(iso.triangles.size(), -1);
  {
    auto zacc = file.zone->getConstAccessor();
    for (std::size_t t = 0; t < iso.triangles.size(); ++t) {
      openvdb::Vec3d centre(0.0);
      for (int v = 0; v < 3; ++v) {
        const auto& p = iso.vertices[iso.triangles[t][v]];
        centre += openvdb::Vec3d(p[0], p[1], p[2]) / 3.0;
      }
      const Coord c = Coord::round(centre);
      std::int32_t z = zacc.getValue(c);
      for (int n = 0; n < 26 && z < 0; ++n) {
        const Coord q = c.offsetBy(n % 3 - 1, (n / 3) % 3 - 1, n / 9 - 1);
        z = zacc.getValue(q);
      }
      triangle_zone[t] = z;
    }
  }

  BandDistance exact;
  if (!iso.triangles.empty()) exact = band_distance(iso.vertices, iso.triangles, reach, voxel);
  std::vector<BlockValues> results(blocks.size());
  std::uint64_t set = 0;
  {
    auto acc = file.surface->getConstAccessor();
    auto zacc = file.zone->getConstAccessor();
    std::unique_ptr<openvdb::FloatGrid::ConstAccessor> dacc;
    std::unique_ptr<openvdb::Int32Grid::ConstAccessor> cacc;
    if (exact.distance) {
      dacc = std::make_unique<openvdb::FloatGrid::ConstAccessor>(exact.distance->getConstAccessor());
      cacc = std::make_unique<openvdb::Int32Grid::ConstAccessor>(exact.closest->getConstAccessor());
    }
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      BlockValues& r = results[b];
      r.origin = blocks[b];
      for (int i = 0; i < kBlockVoxels; ++i) {
        const Coord c = voxel_in_block(r.origin, i);
        const float old = acc.getValue(c);
        const bool inside = old < isovalue;
        float d = 0;
        const bool near = dacc && dacc->probeValue(c, d);
        const float v = near ? (inside ? -d : d) - shift : (inside ? -background : background);
        r.active[i] = near && std::abs(v) < background;
        if (r.active[i]) {
          r.value[i] = v;
          const std::int32_t tri = cacc->getValue(c);
          const std::int32_t z = tri >= 0 ? triangle_zone[static_cast<std::size_t>(tri)] : -1;
          r.zone[i] = z >= 0 ? z : zacc.getValue(c);
          if (r.zone[i] < 0) r.zone[i] = 0;
          ++set;
        } else {
          r.value[i] = v < 0 ? -background : background;
          r.zone[i] = -1;
        }
      }
    }
  }
  for (const auto& r : results) write_block(file, r);
  return set;
}

// Every block holding band voxels, sorted (deterministic order).
void finish_edit(SdfFile& file) {
  // The zone grid mirrors the band exactly.
  file.zone->tree().topologyIntersection(file.surface->tree());
  file.surface->tree().prune();
  file.zone->tree().prune();
}

std::vector<Coord> band_blocks(const openvdb::FloatGrid& grid, int rings) {
  BlockMask mask;
  for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf)
    if (!leaf->isEmpty()) mask.insert(leaf->origin());
  mask.dilate(rings);
  return mask.blocks();
}

void BlockMask::dilate(int rings) {
  if (rings > 0)
    openvdb::tools::dilateActiveValues(tree_, rings, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                       openvdb::tools::EXPAND_TILES);
}

std::vector<Coord> BlockMask::blocks() const {
  std::vector<Coord> out;
  for (auto it = tree_.cbeginValueOn(); it; ++it) {
    if (it.isVoxelValue()) {
      const Coord c = it.getCoord();
      out.emplace_back(c.x() * kBlock, c.y() * kBlock, c.z() * kBlock);
    } else {  // an active tile: every block it covers
      openvdb::CoordBBox box;
      it.getBoundingBox(box);
      for (auto c = box.begin(); c; ++c) out.emplace_back((*c).x() * kBlock, (*c).y() * kBlock, (*c).z() * kBlock);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The engine places tools and copies blocks in index space, voxel (i,j,k) centred
// at (i,j,k) * voxel: the layout stl2sdf writes.
void check_plain_transform(const SdfFile& file) {
  const auto& t = file.surface->transform();
  const double dx = t.voxelSize()[0];
  const openvdb::Vec3d origin = t.indexToWorld(openvdb::Vec3d(0.0));
  const openvdb::Vec3d unit = t.indexToWorld(openvdb::Vec3d(1.0));
  if (!t.isLinear() || origin.length() > 1e-9 * dx || (unit - openvdb::Vec3d(dx)).length() > 1e-9 * dx)
    throw BadInputError("the field's transform is not a plain voxel scale (rotated or offset grid); "
                        "make the field with stl2sdf");
}

namespace {

EditStats csg(SdfFile& file, const EditOperation& op, std::int32_t tool_zone, Provenance& provenance) {
  EditStats stats;
  stats.copies = op.pattern ? static_cast<std::uint64_t>(op.pattern->count) : 1;
  const float background = file.surface->background();
  const std::unique_ptr<ToolField> tool = make_tool(op, file, provenance);

  CoordBBox object = file.surface->evalActiveVoxelBoundingBox();
  const bool empty_object = file.surface->activeVoxelCount() == 0;
  CoordBBox reach;
  const bool bounded = tool->bounds(background, reach);
  if (!empty_object) object.expand(static_cast<int>(std::ceil(background / file.voxel_size())) + 1);
  if (!empty_object && bounded && !reach.hasOverlap(object)) {
    stats.missed = true;
    return stats;
  }
  CoordBBox region;
  if (op.kind == EditKind::Union) {
    region = bounded ? reach : object;
    if (!bounded && empty_object) { stats.missed = true; return stats; }
  } else {
    if (empty_object) { stats.missed = true; return stats; }
    region = object;
    if (bounded) region.intersect(reach);
    if (op.kind == EditKind::Intersect && bounded) {
      // Everything beyond the tool's reach is outside the intersection. What
      // is kept is the reach rounded out to whole blocks, exactly the blocks
      // visited below: a voxel kept outside them would keep the part's old
      // value (a sliver of solid beyond the tool).
      const CoordBBox keep(block_of(reach.min()), block_of(reach.max()).offsetBy(kBlock - 1));
      file.surface->tree().clip(keep);
      file.zone->tree().clip(keep);
      region = reach;
      region.intersect(object);
    }
  }
  const Coord lo = block_of(region.min()), hi = block_of(region.max());
  std::vector<Coord> origins;
  for (int x = lo.x(); x <= hi.x(); x += kBlock)
    for (int y = lo.y(); y <= hi.y(); y += kBlock)
      for (int z = lo.z(); z <= hi.z(); z += kBlock) origins.emplace_back(x, y, z);

  // Decide every block in parallel (reads only), then write serially.
  enum Action : std::uint8_t { Keep, Outside, Inside, Voxels };
  std::vector<Action> action(origins.size(), Keep);
  tbb::combinable<std::vector<std::unique_ptr<BlockValues>>> computed;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, origins.size(), 16),
                    [&](const tbb::blocked_range<std::size_t>& range) {
    auto acc = file.surface->getConstAccessor();
    auto zacc = file.zone->getConstAccessor();
    float tool_value[kBlockVoxels];
    for (std::size_t b = range.begin(); b != range.end(); ++b) {
      const Coord& o = origins[b];
      const FloatLeaf* leaf = acc.probeConstLeaf(o);
      const bool tile_outside = !leaf && acc.getValue(o) > 0;
      const bool tile_inside = !leaf && acc.getValue(o) < 0;
      const Side side = tool->classify(o, background);
      switch (op.kind) {
        case EditKind::Union:
          if (side == Side::FarOutside || tile_inside) continue;
          if (side == Side::FarInside) { action[b] = Inside; continue; }
          break;
        case EditKind::Subtract:
          if (side == Side::FarOutside || tile_outside) continue;
          if (side == Side::FarInside) { action[b] = Outside; continue; }
          break;
        default:  // intersect
          if (side == Side::FarInside || tile_outside) continue;
          if (side == Side::FarOutside) { action[b] = Outside; continue; }
          break;
      }
      action[b] = Voxels;
      auto r = std::make_unique<BlockValues>();
      r->origin = o;
      tool->block_values(o, tool_value);
      for (int i = 0; i < kBlockVoxels; ++i) {
        const Coord c = voxel_in_block(o, i);
        const float mine = acc.getValue(c);
        const float theirs = op.kind == EditKind::Subtract ? -tool_value[i] : tool_value[i];
        const bool tool_wins = op.kind == EditKind::Union ? theirs < mine : theirs > mine;
        const float v = tool_wins ? theirs : mine;
        r->active[i] = std::abs(v) < background;
        r->value[i] = r->active[i] ? v : (v < 0 ? -background : background);
        const std::int32_t own = zacc.getValue(c);
        r->zone[i] = !r->active[i] ? -1 : (tool_wins || own < 0) ? tool_zone : own;
      }
      computed.local().push_back(std::move(r));
    }
  });
  std::vector<std::unique_ptr<BlockValues>> results;
  computed.combine_each([&](auto& part) {
    for (auto& r : part) results.push_back(std::move(r));
  });
  std::sort(results.begin(), results.end(), [](const auto& a, const auto& b) { return a->origin < b->origin; });
  for (std::size_t b = 0; b < origins.size(); ++b)
    if (action[b] == Outside || action[b] == Inside) write_block_tile(file, origins[b], action[b] == Inside);
  std::vector<Coord> changed;
  for (const auto& r : results) {
    write_block(file, *r);
    changed.push_back(r->origin);
  }
  stats.blocks_changed = changed.size();
  stats.voxels_redistanced = redistance_blocks(file, changed, background / file.voxel_size(), 0.0f, &stats.triangles);
  return stats;
}

// Re-distances the whole band, moved outwards by SHIFT (world units; an offset).
EditStats rebuild(SdfFile& file, double shift) {
  EditStats stats;
  const double voxel = file.voxel_size();
  const double reach = file.surface->background() / voxel + std::abs(shift) / voxel;
  const std::vector<Coord> blocks = band_blocks(*file.surface, 1 + static_cast<int>(std::ceil(std::abs(shift) / voxel / kBlock)));
  stats.blocks_changed = blocks.size();
  stats.voxels_redistanced = redistance_blocks(file, blocks, reach, static_cast<float>(shift), &stats.triangles);
  return stats;
}

}  // namespace

EditStats apply_edit(SdfFile& file, const EditOperation& op, std::int32_t tool_zone, Provenance& provenance) {
  check_plain_transform(file);
  log::Stopwatch clock;
  EditStats stats;
  switch (op.kind) {
    case EditKind::Union:
    case EditKind::Subtract:
    case EditKind::Intersect:
      stats = csg(file, op, tool_zone, provenance);
      break;
    case EditKind::Offset:
      // One extraction of the surface, distances computed |D| further out, then
      // shifted: repeated re-extraction would shrink convex parts a little each time.
      stats = rebuild(file, op.offset);
      break;
    case EditKind::Smooth: {
      openvdb::tools::LevelSetFilter<openvdb::FloatGrid> filter(*file.surface);
      for (int i = 0; i < op.iterations; ++i) filter.meanCurvature();
      stats = rebuild(file, 0.0);
      break;
    }
    case EditKind::Rebuild:
      stats = rebuild(file, 0.0);
      break;
  }
  finish_edit(file);
  stats.seconds = clock.seconds();
  return stats;
}

double mean_eikonal_error(const openvdb::FloatGrid& surface) {
  const double dx = surface.voxelSize()[0];
  std::vector<const FloatLeaf*> leaves;
  for (auto leaf = surface.tree().cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
  struct Sum {
    double error = 0;
    std::uint64_t count = 0;
  };
  tbb::combinable<Sum> sums;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 64), [&](const auto& r) {
    auto acc = surface.getConstAccessor();
    Sum& sum = sums.local();
    for (std::size_t l = r.begin(); l != r.end(); ++l)
      for (auto it = leaves[l]->cbeginValueOn(); it; ++it) {
        const Coord c = it.getCoord();
        float v[6];
        bool ok = true;
        for (int n = 0; n < 6 && ok; ++n) {
          Coord q = c;
          q[n / 2] += (n % 2) ? 1 : -1;
          ok = acc.probeValue(q, v[n]);
        }
        if (!ok) continue;
        const double gx = (v[1] - v[0]) / (2 * dx), gy = (v[3] - v[2]) / (2 * dx), gz = (v[5] - v[4]) / (2 * dx);
        sum.error += std::abs(std::sqrt(gx * gx + gy * gy + gz * gz) - 1.0);
        ++sum.count;
      }
  });
  // Partial sums in a fixed order would need fixed chunks; the mean is a report
  // figure, compared with a tolerance, so the order of addition does not matter.
  Sum total;
  sums.combine_each([&](const Sum& s) { total.error += s.error, total.count += s.count; });
  return total.count ? total.error / total.count : 0.0;
}

}  // namespace lm
