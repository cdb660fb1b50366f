// layermesh.cpp — octmesh's mesh and its field to a body-conformal mesh with
// viscous layers (layermesh.hpp has the steps, layers.hpp the mesh side).
#include "tools/layermesh/layermesh.hpp"

#include <openvdb/openvdb.h>
#include <openvdb/tools/FastSweeping.h>
#include <openvdb/tools/LevelSetMeasure.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <numeric>

#include "formats/lmsh.hpp"
#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/provenance.hpp"
#include "tools/layermesh/cavity_fill.hpp"
#include "tools/layermesh/cell_merging.hpp"
#include "tools/layermesh/layers.hpp"
#include "tools/layermesh/node_optimiser.hpp"
#include "tools/meshcheck/meshcheck.hpp"
#include "tools/meshcheck/metrics.hpp"
#include "tools/meshcheck/self_intersection.hpp"

namespace lm {

void declare_layermesh_options(Tool& tool, LayermeshOptions& o) {
  tool.option("input", o.input, "Input mesh (.lmsh from octmesh, cut cells flagged); none or '-' is stdin", "path");
  tool.option("--sdf", o.sdf, "The distance field (.vdb) the mesh was made from (required)", "path");
  tool.option("-o,--output", o.output, "Output mesh (.lmsh; '-' is stdout)", "path");
  tool.option("--layers", o.layers, "Viscous layers on every wall (0: none, only the body-conformal mesh)");
  tool.option("--first-height", o.first_height,
              "Height of the first layer (0: from --yplus, else the layers' total is half the finest wall cell)",
              "world units");
  tool.option("--growth", o.growth, "Ratio of each layer's height to the one below it (1 to 3)");
  tool.option("--yplus", o.yplus,
              "Target y+ of the first cell: the first height from a flat plate's skin friction, with "
              "--reynolds and --ref-length, or --velocity, --viscosity and --ref-length (0: not used)");
  tool.option("--reynolds", o.reynolds, "Reynolds number on --ref-length (for --yplus)");
  tool.option("--ref-length", o.ref_length, "Reference length of the Reynolds number (for --yplus)", "world units");
  tool.option("--velocity", o.velocity, "Free-stream speed (for --yplus, with --viscosity)", "world units/s");
  tool.option("--viscosity", o.viscosity, "Kinematic viscosity (for --yplus, with --velocity)", "world units^2/s");
  tool.option("--smooth-front", o.smooth_front,
              "Smoothing sweeps of the front (the octree's faces toward the wall) before it is projected (0: none)");
  tool.option("--optimise", o.optimise,
              "Sweeps of node optimisation on the cells still outside the gates once layers are set (0: none)");
  tool.option("--merge", o.merge,
              "Rounds of merging cells still outside the gates into a neighbour, as polyhedra (0: none)");
  tool.option("--fill", o.fill,
              "Rounds of taking out, as if solid, cells still outside the gates that are thin (in slots or holes "
              "narrower than the layers and three cells) or at the wall (column cells, octree cells beside them), "
              "at most 1% of the cells: the slot ends blunter, but inside the gates (0: none, such cells stay and "
              "the gates fail); and so do those whose wall crosses another wall (across a gap or a wall thinner "
              "than the cells), until none does");
  tool.flag("--no-tetrahedra", o.no_tetrahedra,
            "Leave the room of the cells taken out (--fill) empty, the wall on the faces of the cells beside; by "
            "default TetGen fills it with tetrahedra, joined to those cells and to the wall the cells stood on, "
            "wherever every cell then passes the gates");
  tool.option("--relax", o.relax, "Tangential relaxation sweeps of the wall nodes on the surface (0: none)");
  tool.option("--edge-relax", o.edge_relax,
              "Relaxation sweeps after the nodes are put on the sharp edges: those stay, the others keep to their "
              "side of the edge (0: none)");
  tool.option("--min-quality", o.min_quality,
              "Orthogonal quality every cell must keep: layers are taken off where a cell would fall below it");
  tool.option("--min-coverage", o.min_coverage,
              "Percent of the wall area that must carry the full stack (every layer at the requested heights); below it exit 1 (the mesh is still written)");
  tool.option("--threads", o.threads, "Threads to use (0: all cores); the output is the same for any count");
}

double first_height_for_yplus(double yplus, double reynolds, double ref_length) {
  if (!(reynolds > 1)) throw UsageError("--yplus needs a Reynolds number above 1 (--reynolds, or --velocity and --viscosity)");
  if (!(ref_length > 0)) throw UsageError("--yplus needs --ref-length, the length the Reynolds number is based on");
  const double cf = std::pow(2 * std::log10(reynolds) - 0.65, -2.3);
  return yplus * ref_length / (reynolds * std::sqrt(cf / 2));
}

namespace {

using Vec = std::array<double, 3>;

Vec add(const Vec& a, const Vec& b, double s = 1) { return {a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]}; }
double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec& a) { return std::sqrt(dot(a, a)); }
Vec cross(const Vec& a, const Vec& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
Vec scaled(const Vec& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }

// The area vector of the polygon whose K-th of N corners is CORNER(k) (Newell).
template <typename Corner>
Vec loop_area(std::uint64_t n, const Corner& corner) {
  Vec sum{0, 0, 0};
  for (std::uint64_t k = 0; k < n; ++k) {
    const Vec& p = corner(k);
    const Vec& q = corner(k + 1 < n ? k + 1 : 0);
    sum = add(sum, Vec{(p[1] - q[1]) * (p[2] + q[2]), (p[2] - q[2]) * (p[0] + q[0]), (p[0] - q[0]) * (p[1] + q[1])});
  }
  return scaled(sum, 0.5);
}

// The widened distance field: trilinear values, central-difference gradients,
// and Newton's projection onto phi = 0. A value is known only where all eight
// voxels around it are in the band.
class Field {
 public:
  Field(openvdb::FloatGrid::Ptr grid, double side) : grid_(std::move(grid)), side_(side) {
    voxel_ = grid_->voxelSize()[0];
    // A scale (and translation) map, as stl2sdf writes, is applied here with
    // OpenVDB's own operations (ScaleMap's and ScaleTranslateMap's
    // applyInverseMap: subtract, then multiply), which spares a virtual call
    // per point and gives the same index to the bit; any other map through
    // the transform.
    const openvdb::math::MapBase::ConstPtr map = grid_->transform().baseMap();
    if (map->isType<openvdb::math::ScaleMap>() || map->isType<openvdb::math::UniformScaleMap>()) {
      const auto& scale = static_cast<const openvdb::math::ScaleMap&>(*map);
      inverse_scale_ = scale.getInvScale(), index_map_ = IndexMap::Scale;
    } else if (map->isType<openvdb::math::ScaleTranslateMap>() || map->isType<openvdb::math::UniformScaleTranslateMap>()) {
      const auto& scale = static_cast<const openvdb::math::ScaleTranslateMap&>(*map);
      inverse_scale_ = scale.getInvScale(), translation_ = scale.getTranslation(), index_map_ = IndexMap::ScaleTranslate;
    }
  }
  openvdb::Vec3d to_index(const Vec& p) const {
    switch (index_map_) {
      case IndexMap::Scale:
        return openvdb::Vec3d(p[0] * inverse_scale_.x(), p[1] * inverse_scale_.y(), p[2] * inverse_scale_.z());
      case IndexMap::ScaleTranslate:
        return openvdb::Vec3d((p[0] - translation_.x()) * inverse_scale_.x(), (p[1] - translation_.y()) * inverse_scale_.y(),
                              (p[2] - translation_.z()) * inverse_scale_.z());
      case IndexMap::Other: break;
    }
    return grid_->worldToIndex(openvdb::Vec3d(p[0], p[1], p[2]));
  }
  struct Probe {
    explicit Probe(const Field& field) : access(field.grid_->getConstAccessor()), field(field) {}
    openvdb::FloatGrid::ConstAccessor access;
    const Field& field;

    bool known(const Vec& p) { return cube_known(cube(openvdb::Coord::floor(field.to_index(p)))); }
    // Trilinear, as OpenVDB's BoxSampler computes it (the same float
    // operations in the same order, so the same value to the bit).
    double value(const Vec& p) {
      const openvdb::Vec3d x = field.to_index(p);
      const openvdb::Coord c = openvdb::Coord::floor(x);
      return interpolate(x, c, cube(c));
    }
    // known(P), and when so value(P) into V: the same answers, with P's
    // index and cube found once (most callers ask both at the same point).
    bool known_value(const Vec& p, double& v) {
      const openvdb::Vec3d x = field.to_index(p);
      const openvdb::Coord c = openvdb::Coord::floor(x);
      const unsigned i = cube(c);
      if (!cube_known(i)) return false;
      v = interpolate(x, c, i);
      return true;
    }
    // The central difference along axis A, half a voxel either side.
    double gradient_component(const Vec& p, int a) {
      const double h = field.voxel_;
      Vec lo = p, hi = p;
      lo[a] -= 0.5 * h;
      hi[a] += 0.5 * h;
      return (value(hi) - value(lo)) / h;
    }
    Vec gradient(const Vec& p) { return {gradient_component(p, 0), gradient_component(p, 1), gradient_component(p, 2)}; }

   private:
    // A block of 8x8x8 voxels, each read from the tree once: a value, its
    // gradient and whether it is known read 20 voxels around a point (64
    // times through the accessor otherwise), and the next point of a Newton
    // iteration or a march lies near. The grid does not change while a probe
    // lives (widening the band makes a new field and new probes).
    struct Voxel {
      float value;
      bool active;
    };
    // The offsets in the block of a voxel's cube of eight (x * 64 + y * 8 + z).
    static constexpr std::array<unsigned, 8> kCubeCorners{0, 1, 8, 9, 64, 65, 72, 73};
    // The block index of C, the block moved first so that C's cube of eight
    // (C to C + (1, 1, 1)) lies in it.
    unsigned cube(const openvdb::Coord& c) {
      unsigned dx = unsigned(c[0] - base_[0]), dy = unsigned(c[1] - base_[1]), dz = unsigned(c[2] - base_[2]);
      if (dx > 6 || dy > 6 || dz > 6) {
        base_ = c.offsetBy(-3, -3, -3);
        read_.fill(0);
        dx = dy = dz = 3;
      }
      return dx * 64 + dy * 8 + dz;
    }
    // Whether the cube of eight at block index I is all in the band.
    bool cube_known(unsigned i) {
      for (const unsigned d : kCubeCorners)
        if (!voxel(i + d).active) return false;
      return true;
    }
    // value()'s interpolation at index point X in the cube of eight at C (block index I).
    double interpolate(const openvdb::Vec3d& x, const openvdb::Coord& c, unsigned i) {
      const double u = x[0] - c[0], v = x[1] - c[1], w = x[2] - c[2];
      const auto at = [&](int a, int b, int d) { return voxel(i + unsigned(a * 64 + b * 8 + d)).value; };
      const auto lerp = [](float a, float b, double weight) { return float(a + float((b - a) * weight)); };
      return lerp(lerp(lerp(at(0, 0, 0), at(0, 0, 1), w), lerp(at(0, 1, 0), at(0, 1, 1), w), v),
                  lerp(lerp(at(1, 0, 0), at(1, 0, 1), w), lerp(at(1, 1, 0), at(1, 1, 1), w), v), u);
    }
    // The voxel at block index I, read from the tree the first time.
    const Voxel& voxel(unsigned i) {
      const std::uint64_t bit = std::uint64_t(1) << (i & 63);
      if (!(read_[i >> 6] & bit)) {
        const openvdb::Coord c = base_.offsetBy(int(i >> 6), int((i >> 3) & 7), int(i & 7));
        block_[i].active = access.probeValue(c, block_[i].value);
        read_[i >> 6] |= bit;
      }
      return block_[i];
    }
    openvdb::Coord base_{std::numeric_limits<std::int32_t>::min() / 2};
    std::array<std::uint64_t, 8> read_{};
    Voxel block_[512];

   public:
    enum Outcome { Projected = 0, Unknown, Stuck };
    // Moves P onto phi = 0 along the gradient (x - phi grad/|grad|^2,
    // repeated); NORMAL gets the unit normal there toward the kept side.
    // Unknown when the way leaves the band; Stuck when the gradient vanishes
    // (a ridge of the field, such as the axis of a hole) or no step converges.
    Outcome project(Vec& p, Vec& normal) { return project(p, &normal); }
    // The same without the normal (NORMAL null): the optimiser's wall nodes,
    // projected at every attempt. At the point found the gradient then only
    // tells a ridge (Stuck) from the wall, and its components are summed
    // only until their squares clear the ridge's bound: the same verdict,
    // without most of the last gradient's six samples.
    Outcome project(Vec& p, Vec* normal) {
      const double tolerance = 1e-5 * field.voxel_;
      for (int iteration = 0; iteration < 100; ++iteration) {
        double v;
        if (!known_value(p, v)) return Unknown;
        if (normal == nullptr && std::fabs(v) <= tolerance) {
          double g2 = 0;
          for (int a = 0; a < 3 && !(g2 > 1e-12); ++a) {
            const double g = gradient_component(p, a);
            g2 += g * g;
          }
          return g2 > 1e-12 ? Projected : Stuck;
        }
        const Vec g = gradient(p);
        const double g2 = dot(g, g);
        if (!(g2 > 1e-12)) return Stuck;
        if (std::fabs(v) <= tolerance) {
          const double s = field.side_ / std::sqrt(g2);
          *normal = {g[0] * s, g[1] * s, g[2] * s};
          return Projected;
        }
        // A Newton step on a distance field is the distance itself, but
        // near a ridge (a short gradient) it would overshoot the wall and
        // the band: steps of at most two voxels.
        double step = v / g2;
        const double length = std::fabs(step) * std::sqrt(g2);
        if (length > 2 * field.voxel_) step *= 2 * field.voxel_ / length;
        p = add(p, g, -step);
      }
      return Stuck;
    }
  };

 private:
  openvdb::FloatGrid::Ptr grid_;
  double voxel_ = 1;
  double side_ = 1;  // +1: the kept side is phi > 0
  enum class IndexMap { Other, Scale, ScaleTranslate };
  IndexMap index_map_ = IndexMap::Other;
  openvdb::Vec3d inverse_scale_{1, 1, 1}, translation_{0, 0, 0};
};

}  // namespace

int run_layermesh(const LayermeshOptions& o, RunContext& ctx) {
  log::Stopwatch total_clock, clock;
  // ---- Options ----------------------------------------------------------
  if (o.sdf.empty()) throw UsageError("--sdf is required: give the .vdb the mesh was made from (octmesh's input)");
  if (o.sdf == "-" && o.input == "-") throw UsageError("the mesh and --sdf cannot both come from stdin; give the field a file");
  if (o.layers < 0 || o.layers > 100) throw UsageError("--layers must be from 0 to 100 (got " + std::to_string(o.layers) + ")");
  if (!(o.growth >= 1 && o.growth <= 3)) throw UsageError("--growth must be from 1 to 3 (got " + shown_number(o.growth) + ")");
  if (!(o.first_height >= 0)) throw UsageError("--first-height must be positive (or 0: automatic)");
  if (!(o.yplus >= 0)) throw UsageError("--yplus must be positive (or 0: not used)");
  if (o.yplus > 0 && o.first_height > 0) throw UsageError("give --first-height or --yplus, not both");
  if (o.relax < 0 || o.relax > 100) throw UsageError("--relax must be from 0 to 100 sweeps");
  if (o.edge_relax < 0 || o.edge_relax > 100) throw UsageError("--edge-relax must be from 0 to 100 sweeps");
  if (o.smooth_front < 0 || o.smooth_front > 100) throw UsageError("--smooth-front must be from 0 to 100 sweeps");
  if (!(o.min_quality > 0 && o.min_quality < 1)) throw UsageError("--min-quality must lie between 0 and 1");
  if (!(o.min_coverage >= 0 && o.min_coverage <= 100)) throw UsageError("--min-coverage is a percentage, 0 to 100");
  if (o.threads < 0) throw UsageError("--threads must be 0 (all cores) or positive");
  double reynolds = o.reynolds;
  if (o.yplus > 0) {
    if (o.velocity > 0 || o.viscosity > 0) {
      if (!(o.velocity > 0 && o.viscosity > 0 && o.ref_length > 0))
        throw UsageError("--yplus with --velocity needs --viscosity and --ref-length too");
      if (o.reynolds > 0) throw UsageError("give --reynolds or --velocity and --viscosity, not both");
      reynolds = o.velocity * o.ref_length / o.viscosity;
    }
  }
  const double yplus_height = o.yplus > 0 ? first_height_for_yplus(o.yplus, reynolds, o.ref_length) : 0;
  std::unique_ptr<tbb::global_control> thread_limit;
  if (o.threads > 0)
    thread_limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);
  AtomicOutput out(o.output, true);

  // ---- Inputs, and whether they belong together --------------------------
  auto& r = ctx.report;
  Report seconds;
  Provenance provenance = run_provenance(ctx);
  Mesh mesh = read_lmsh(o.input, provenance);
  const std::string mesh_name = display_name(o.input), sdf_name = display_name(o.sdf);
  std::string bytes = read_input_bytes(o.sdf);
  provenance.add_input(o.sdf, bytes);
  SdfFile file = read_sdf_bytes(bytes, sdf_name);
  std::string().swap(bytes);
  const std::string& sdf_digest = provenance.inputs.back().sha256;
  {
    Provenance made;
    try {
      made = Provenance::from_json(mesh.provenance);
    } catch (const BadInputError&) {
      throw BadInputError(mesh_name + ": the mesh has no readable provenance, so it cannot be matched with " + sdf_name +
                          "; mesh the field again with octmesh");
    }
    if (made.tool != "octmesh")
      throw BadInputError(mesh_name + ": layermesh takes octmesh's meshes (cut cells flagged), and this one was written by " +
                          (made.tool.empty() ? std::string("an unknown tool") : made.tool));
    const bool same = std::any_of(made.inputs.begin(), made.inputs.end(),
                                  [&](const InputRecord& i) { return i.sha256 == sdf_digest; });
    if (!same) {
      const std::string from = made.inputs.empty() ? std::string("another field")
                                                   : made.inputs.front().path + " (sha256 " +
                                                         made.inputs.front().sha256.substr(0, 12) + "...)";
      throw BadInputError(mesh_name + " was made from " + from + ", not from " + sdf_name + " (sha256 " +
                          sdf_digest.substr(0, 12) + "...); pass the .vdb that octmesh read, or mesh this field again");
    }
    provenance.history = made.history;
    provenance.history.push_back(mesh.provenance);
  }
  if (mesh.cell_count() == 0) throw BadInputError(mesh_name + ": the mesh has no cells");
  const MeshField* cut = nullptr;
  for (const MeshField& f : mesh.fields)
    if (f.name == "cut" && f.location == FieldLocation::Cell && f.components == 1) cut = &f;
  if (!cut) throw BadInputError(mesh_name + ": no cell field 'cut' (octmesh flags its cut cells in it); mesh the field with octmesh");
  double side = 1;
  for (const MeshZone& z : mesh.zones)
    if (z.kind == ZoneKind::Cell && z.id == mesh.cell_zone[0] && z.bc_type == "solid") side = -1;
  r["input"] = {{"path", o.input}, {"sha256", provenance.inputs.front().sha256}};
  r["sdf"] = {{"path", o.sdf}, {"sha256", sdf_digest}};
  seconds["read"] = clock.seconds();

  // ---- Cell sizes, heights ------------------------------------------------
  clock = log::Stopwatch();
  const std::size_t cells = mesh.cell_count(), faces = mesh.face_count();
  std::vector<Vec> box_lo(cells, Vec{1e300, 1e300, 1e300}), box_hi(cells, Vec{-1e300, -1e300, -1e300});
  for (std::size_t f = 0; f < faces; ++f)
    for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k) {
      const Vec& p = mesh.nodes[mesh.face_nodes[k]];
      for (std::int64_t c : {mesh.face_owner[f], mesh.face_neighbour[f]})
        if (c >= 0)
          for (int a = 0; a < 3; ++a) box_lo[c][a] = std::min(box_lo[c][a], p[a]), box_hi[c][a] = std::max(box_hi[c][a], p[a]);
    }
  std::vector<double> edge(cells);
  double finest_wall = std::numeric_limits<double>::infinity(), coarsest_wall = 0;
  std::uint64_t cut_cells = 0;
  for (std::size_t c = 0; c < cells; ++c) {
    edge[c] = std::max({box_hi[c][0] - box_lo[c][0], box_hi[c][1] - box_lo[c][1], box_hi[c][2] - box_lo[c][2]});
    if (cut->values[c] != 0) {
      ++cut_cells;
      finest_wall = std::min(finest_wall, edge[c]);
      coarsest_wall = std::max(coarsest_wall, edge[c]);
    }
  }
  if (cut_cells == 0)
    throw BadInputError(mesh_name + ": no cut cells, so no wall to grow layers on (is the surface inside the domain?)");
  const double growth_sum = o.growth == 1 ? o.layers : (std::pow(o.growth, o.layers) - 1) / (o.growth - 1);
  double first = o.first_height > 0 ? o.first_height : yplus_height;
  if (first == 0 && o.layers > 0) first = 0.5 * finest_wall / growth_sum;
  if (o.layers > 0 && first >= finest_wall)
    throw UsageError("first layer height " + shown_number(first) + " is not below the finest wall cell's edge (" +
                     shown_number(finest_wall) + "); give a smaller --first-height or --yplus, or refine the wall (octmesh --level)");
  const std::vector<double> heights = layer_heights(o.layers, first, o.growth);
  const double thickness = heights.back();
  if (thickness > 4 * coarsest_wall)
    throw UsageError("the layers' total thickness " + shown_number(thickness) + " is more than four of the coarsest wall cells (" +
                     shown_number(coarsest_wall) + "); give fewer layers, a smaller first height or growth");

  // ---- The field, widened to reach the front ------------------------------
  const double voxel = file.voxel_size();
  const double band = file.surface->background() / voxel;
  const double reach = thickness + 4 * coarsest_wall;  // the front lies within it (see the removal below)
  int dilation = std::max(0, int(std::ceil(reach / voxel - band)) + 2);
  const auto widen = [&](int voxels) {
    if (voxels <= 0) return std::make_unique<Field>(file.surface, side);
    // On every thread: the values do not depend on their number. Each of
    // OpenVDB's sweeps goes through the voxels by planes i+j+k (or i+j-k,
    // ...) = const, in order, and a voxel's update reads only its six axis
    // neighbours, which lie in the planes before and after: the voxels of one
    // plane, the ones updated in parallel, never read each other.
    // (tests/tools/layermesh.test compares one core with all.)
    openvdb::FloatGrid::Ptr grid =
        openvdb::tools::dilateSdf(*file.surface, voxels, openvdb::tools::NN_FACE_EDGE_VERTEX, 1,
                                  side > 0 ? openvdb::tools::FastSweepingDomain::SWEEP_GREATER_THAN_ISOVALUE
                                           : openvdb::tools::FastSweepingDomain::SWEEP_LESS_THAN_ISOVALUE);
    return std::make_unique<Field>(grid, side);
  };
  std::unique_ptr<Field> field = widen(dilation);
  seconds["widen"] = clock.seconds();

  // ---- Remove the cut cells and those too near the wall; the front --------
  clock = log::Stopwatch();
  std::vector<double> node_distance(mesh.nodes.size());
  tbb::enumerable_thread_specific<std::unique_ptr<Field::Probe>> probes;
  const auto probe = [&]() -> Field::Probe& {
    auto& p = probes.local();
    if (!p) p = std::make_unique<Field::Probe>(*field);
    return *p;
  };
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.nodes.size(), 4096), [&](const auto& range) {
    Field::Probe& p = probe();
    for (std::size_t v = range.begin(); v != range.end(); ++v) {
      double phi;
      node_distance[v] = p.known_value(mesh.nodes[v], phi) ? side * phi : std::numeric_limits<double>::infinity();
    }
  });
  std::vector<double> nearest(cells, std::numeric_limits<double>::infinity());
  for (std::size_t f = 0; f < faces; ++f)
    for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
      for (std::int64_t c : {mesh.face_owner[f], mesh.face_neighbour[f]})
        if (c >= 0) nearest[c] = std::min(nearest[c], node_distance[mesh.face_nodes[k]]);
  // Room: from a candidate cell's centre march up the gradient until phi
  // stops growing (the middle of a hole, slot or gap, where walls meet) or
  // the layers plus three of its edges are passed (room enough: infinite).
  std::vector<double> room(cells, std::numeric_limits<double>::infinity());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cells, 256), [&](const auto& range) {
    Field::Probe& p = probe();
    for (std::size_t c = range.begin(); c != range.end(); ++c) {
      if (cut->values[c] != 0 || !(nearest[c] < thickness + 3 * edge[c])) continue;
      Vec x{0.5 * (box_lo[c][0] + box_hi[c][0]), 0.5 * (box_lo[c][1] + box_hi[c][1]), 0.5 * (box_lo[c][2] + box_hi[c][2])};
      double best;
      if (!p.known_value(x, best)) continue;
      best *= side;
      const double enough = thickness + 3 * edge[c];
      for (int step = 0; step < 200 && best < enough; ++step) {
        const Vec g = p.gradient(x);
        const double length = norm(g);
        if (!(length > 1e-6)) break;
        const Vec next = add(x, g, side * 0.5 * voxel / length);
        double value;
        if (!p.known_value(next, value)) break;
        value *= side;
        if (value <= best) break;
        best = value, x = next;
      }
      room[c] = best < enough ? best : std::numeric_limits<double>::infinity();
    }
  });
  std::vector<std::uint8_t> removed(cells, 0);
  // A kept cell with a wall face of its own (octmesh's wall zones are the
  // field's) touches the surface whatever its classification: it goes too.
  for (std::size_t f = 0; f < faces; ++f)
    if (mesh.face_neighbour[f] < 0 && file.zones.find(mesh.face_zone[f])) removed[mesh.face_owner[f]] = 1;
  std::uint64_t near_cells = 0, narrow_cells = 0;
  for (std::size_t c = 0; c < cells; ++c) {
    // Half an edge above the layers: the transition cell between the top
    // layer and the front is never thinner than that.
    // In a gap narrower than the layers and three cells no cell goes but the
    // cut ones: the gap must stay open, and its columns get what layers fit.
    if (cut->values[c] != 0) removed[c] = 1;
    else if (nearest[c] < thickness + 0.5 * edge[c] && std::isinf(room[c])) removed[c] = 1, ++near_cells;
    else if (nearest[c] < thickness + 0.5 * edge[c]) ++narrow_cells;
  }
  // Kept cells half wrapped by removed ones (three sides of a hexahedron, or
  // as much area) stick into the layer region, and the front around them
  // folds when it is projected: they go too, repeatedly, but only within an
  // edge of the cells taken out for nearness (which reach half an edge above
  // the layers). Without that bound a tube with a closed end lost a cell a
  // pass from each corner of its end, down its whole length: on the tests'
  // flange (64 voxels, level 6) its 9 mm bore went, and the wall capped it
  // at the mouth, 5.5 voxels from the STL.
  std::uint64_t wrapped = 0;
  {
    std::vector<double> area(faces);
    for (std::size_t f = 0; f < faces; ++f) {
      const std::uint64_t b = mesh.face_offsets[f];
      area[f] = norm(loop_area(mesh.face_offsets[f + 1] - b,
                               [&](std::uint64_t k) -> const Vec& { return mesh.nodes[mesh.face_nodes[b + k]]; }));
    }
    std::vector<double> total(cells, 0.0), toward(cells, 0.0);
    for (std::size_t f = 0; f < faces; ++f) {
      total[mesh.face_owner[f]] += area[f];
      if (mesh.face_neighbour[f] >= 0) total[mesh.face_neighbour[f]] += area[f];
    }
    // A bounded number of passes: without a bound it could eat into slots
    // cell by cell.
    for (int pass = 0; pass < 20; ++pass) {
      bool changed = false;
      std::fill(toward.begin(), toward.end(), 0.0);
      for (std::size_t f = 0; f < faces; ++f) {
        const std::int64_t a = mesh.face_owner[f], b = mesh.face_neighbour[f];
        if (b >= 0 && removed[a] != removed[b]) toward[removed[a] ? b : a] += area[f];
      }
      for (std::size_t c = 0; c < cells; ++c)
        if (!removed[c] && toward[c] >= 0.499 * total[c] && std::isinf(room[c]) &&
            nearest[c] < thickness + 1.5 * edge[c])
          removed[c] = 1, ++wrapped, changed = true;
      if (!changed) break;
    }
  }
  // Taking cells out must not cut the fluid apart (reconnect_kept_cells
  // says how it can): cells taken out only for their nearness to the wall
  // come back where they join a part cut off to the rest, through at most
  // four of them.
  std::uint64_t kept_to_join = 0;
  {
    std::vector<std::uint8_t> may_return(cells, 0);
    for (std::size_t c = 0; c < cells; ++c) may_return[c] = removed[c] && cut->values[c] == 0;
    for (std::size_t f = 0; f < faces; ++f)
      if (mesh.face_neighbour[f] < 0 && file.zones.find(mesh.face_zone[f])) may_return[mesh.face_owner[f]] = 0;
    kept_to_join = reconnect_kept_cells(mesh, removed, may_return, 4);
  }
  std::uint64_t repaired = 0;
  FrontRefusal refusal;
  const LayerFront front = extract_front(mesh, removed, repaired, refusal);
  if (!refusal.reason.empty())
    throw BadInputError(mesh_name + ": " + refusal.reason + " at " + shown_point(refusal.at) +
                        "; layermesh grows layers on walls inside the domain: enlarge it (octmesh --grow or --domain)");
  if (front.face_count() == 0) throw BadInputError(mesh_name + ": removing the cut cells leaves no front; nothing to layer");
  seconds["front"] = clock.seconds();

  // ---- Smooth the front, project it onto the surface, relax, normals -------
  clock = log::Stopwatch();
  const std::size_t front_nodes = front.nodes.size(), front_faces = front.face_count();
  std::vector<std::uint32_t> nb_offsets, nb;
  front_neighbours(front, nb_offsets, nb);
  // The front faces around each front node (CSR).
  std::vector<std::uint32_t> node_face_offsets, node_faces;
  front_faces_at_nodes(front, node_face_offsets, node_faces);
  // The mean of POSITION over front node V's neighbours (V has at least one).
  const auto neighbour_mean = [&](std::uint32_t v, const auto& position) {
    Vec mean{0, 0, 0};
    for (std::uint32_t k = nb_offsets[v]; k < nb_offsets[v + 1]; ++k) mean = add(mean, position(nb[k]));
    const double count = double(nb_offsets[v + 1] - nb_offsets[v]);
    return Vec{mean[0] / count, mean[1] / count, mean[2] / count};
  };
  // The front is a staircase of octree faces; where the wall slopes across
  // the steps, neighbouring treads project onto the wall out of order and
  // the columns between fold. Smoothing the front first (each front node
  // moved halfway to its neighbours' mean, at most a quarter of its shortest
  // front edge per sweep, the octree cells around it following) turns the
  // steps into a ramp that projects in order (the paper's "optimizer that
  // minimises the distance of the front to the body").
  for (int sweep = 0; sweep < o.smooth_front; ++sweep) {
    std::vector<Vec> next(front_nodes);
    for (std::size_t v = 0; v < front_nodes; ++v) {
      const Vec& x = mesh.nodes[front.nodes[v]];
      next[v] = x;
      const std::uint32_t count = nb_offsets[v + 1] - nb_offsets[v];
      if (count == 0) continue;
      double shortest = std::numeric_limits<double>::infinity();
      for (std::uint32_t k = nb_offsets[v]; k < nb_offsets[v + 1]; ++k)
        shortest = std::min(shortest, norm(add(mesh.nodes[front.nodes[nb[k]]], x, -1)));
      Vec step = scaled(add(neighbour_mean(std::uint32_t(v), [&](std::uint32_t u) -> const Vec& { return mesh.nodes[front.nodes[u]]; }), x, -1), 0.5);
      const double length = norm(step);
      if (length > 0.25 * shortest)
        for (double& c : step) c *= 0.25 * shortest / length;
      next[v] = add(x, step);
    }
    for (std::size_t v = 0; v < front_nodes; ++v) mesh.nodes[front.nodes[v]] = next[v];
  }
  ColumnSpec spec;
  spec.surface.resize(front_nodes);
  spec.normal.resize(front_nodes);
  std::vector<std::uint8_t> outcome(front_nodes, 0);
  const auto project_front = [&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front_nodes, 1024), [&](const auto& range) {
      Field::Probe& p = probe();
      for (std::size_t v = range.begin(); v != range.end(); ++v) {
        spec.surface[v] = mesh.nodes[front.nodes[v]];
        outcome[v] = std::uint8_t(p.project(spec.surface[v], spec.normal[v]));
      }
    });
  };
  project_front();
  seconds["project_first"] = clock.seconds();
  // Removal may reach further than the first widening foresaw (cells wrapped
  // around, repairs): widen more and project again. Not for a few nodes
  // (at most one in a thousand), which start from their neighbours' wall
  // points as below: on the flange at level 7 two nodes of 92,000 cost a
  // second widening, 3 s of the 15. Only if that leaves some unprojected is
  // the band widened after all.
  int widenings = 0;
  const auto widen_more = [&] {
    log::debug(std::to_string(std::count(outcome.begin(), outcome.end(), Field::Probe::Unknown)) +
               " front nodes beyond the widened band: widening it more");
    ++widenings;
    dilation = 2 * dilation + 4;
    probes.clear();
    field = widen(dilation);
    project_front();
  };
  const auto unprojected = [&] {
    return std::size_t(std::count_if(outcome.begin(), outcome.end(), [](std::uint8_t r) { return r != Field::Probe::Projected; }));
  };
  if (std::size_t(std::count(outcome.begin(), outcome.end(), Field::Probe::Unknown)) > front_nodes / 1000) widen_more();
  // A node whose way leaves the band, or that sits on a ridge of the field
  // (the gradient vanishes: the axis of a hole), starts again from the mean of
  // its projected neighbours' wall points, round after round.
  const auto start_from_neighbours = [&] {
    Field::Probe& p = probe();
    // First, from points a voxel off the node in each direction: off the
    // ridge, the nearer wall wins.
    for (std::size_t v = 0; v < front_nodes; ++v) {
      if (outcome[v] != Field::Probe::Stuck) continue;
      double best = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 6; ++a) {
        Vec x = mesh.nodes[front.nodes[v]], n;
        x[a / 2] += (a % 2 ? 1 : -1) * voxel;
        if (p.project(x, n) != Field::Probe::Projected) continue;
        const double d = norm(add(x, mesh.nodes[front.nodes[v]], -1));
        if (d < best) best = d, spec.surface[v] = x, spec.normal[v] = n, outcome[v] = Field::Probe::Projected;
      }
    }
    for (int round = 0; round < 8; ++round) {
      bool left = false, progress = false;
      for (std::size_t v = 0; v < front_nodes; ++v) {
        if (outcome[v] == Field::Probe::Projected) continue;
        Vec mean{0, 0, 0};
        double count = 0;
        for (std::uint32_t k = nb_offsets[v]; k < nb_offsets[v + 1]; ++k)
          if (outcome[nb[k]] == Field::Probe::Projected) mean = add(mean, spec.surface[nb[k]]), ++count;
        if (count > 0) {
          Vec x = {mean[0] / count, mean[1] / count, mean[2] / count};
          const auto result = p.project(x, spec.normal[v]);
          if (result == Field::Probe::Projected) {
            spec.surface[v] = x, outcome[v] = std::uint8_t(result), progress = true;
            continue;
          }
        }
        left = true;
      }
      if (!left || !progress) break;
    }
  };
  start_from_neighbours();
  if (unprojected() > 0 && widenings == 0) {
    widen_more();
    start_from_neighbours();
  }
  {
    Field::Probe& p = probe();
    // The closing to suggest: wide enough to fill the widest gap a node is
    // stuck in. A node stuck between two walls sits about midway, so its
    // distance to the wall is about half the gap's width; a voxel more, and
    // never less than two (on the NASA blade at 256 voxels, two voxels left
    // the gaps open and six closed them).
    double closing = 2 * voxel;
    std::size_t first_left = front_nodes;
    for (std::size_t v = 0; v < front_nodes; ++v) {
      if (outcome[v] == Field::Probe::Projected) continue;
      if (first_left == front_nodes) first_left = v;
      const Vec& x = mesh.nodes[front.nodes[v]];
      double phi;
      if (p.known_value(x, phi)) closing = std::max(closing, std::fabs(phi) + voxel);
    }
    if (first_left < front_nodes) {
      const std::size_t v = first_left;
      closing = std::ceil(closing / voxel) * voxel;
      throw BadInputError(mesh_name + ": the front at " + shown_point(mesh.nodes[front.nodes[v]]) +
                          " finds no wall to project onto (" +
                          (outcome[v] == Field::Probe::Unknown ? "the way leaves the field's band" : "it sits between two walls") +
                          "): the cells there are too coarse for the gap; refine it (octmesh --gap-cells or --region), "
                          "or, where the surface folds over itself in slivers thinner than a voxel (stl2sdf "
                          "--check-input counts its self-intersecting pairs), close them in the field first "
                          "(sdfedit --offset " + shown_number(closing) + " --offset=-" + shown_number(closing) + ")");
    }
  }
  // Wall node V moved WEIGHT of the way to the mean of its neighbours' wall
  // points and projected again, into X and N; false (X, N undefined) where
  // it has no neighbours or the projection fails.
  const auto toward_neighbours = [&](Field::Probe& p, std::uint32_t v, double weight, Vec& x, Vec& n) {
    if (nb_offsets[v + 1] == nb_offsets[v]) return false;
    const Vec mean = neighbour_mean(v, [&](std::uint32_t u) -> const Vec& { return spec.surface[u]; });
    x = add(spec.surface[v], add(mean, spec.surface[v], -1), weight);
    return p.project(x, n) == Field::Probe::Projected;
  };
  // Relaxation: each node of MOVING moves WEIGHT of the way to the mean of its
  // neighbours' wall points and is projected again (all at once per sweep, so
  // the order of the nodes does not matter).
  const auto relax = [&](const std::vector<std::uint32_t>& moving, int sweeps, double weight) {
    std::vector<Vec> next(moving.size()), next_normal(moving.size());
    for (int sweep = 0; sweep < sweeps; ++sweep) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, moving.size(), 512), [&](const auto& range) {
        Field::Probe& p = probe();
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
          const std::uint32_t v = moving[i];
          Vec x, n;
          if (toward_neighbours(p, v, weight, x, n)) next[i] = x, next_normal[i] = n;
          else next[i] = spec.surface[v], next_normal[i] = spec.normal[v];
        }
      });
      for (std::size_t i = 0; i < moving.size(); ++i) spec.surface[moving[i]] = next[i], spec.normal[moving[i]] = next_normal[i];
    }
  };
  {
    std::vector<std::uint32_t> every(front_nodes);
    std::iota(every.begin(), every.end(), 0u);
    relax(every, o.relax, 0.5);
  }
  // Untangling: where a wall face came out folded (its loop turns against
  // the surface's normal, as where many front nodes land on one convex edge),
  // its nodes and the ring around them are smoothed onto the surface until
  // the loop opens (a mesh whose every node sits at its neighbours' mean is
  // untangled on a plane: Tutte's theorem), growing the patch if need be.
  const auto face_folded = [&](std::size_t f) {
    const std::uint64_t b = front.face_offsets[f], e = front.face_offsets[f + 1];
    const Vec area = loop_area(e - b, [&](std::uint64_t k) -> const Vec& { return spec.surface[front.face_nodes[b + k]]; });
    Vec normal{0, 0, 0};
    for (std::uint64_t k = b; k < e; ++k) normal = add(normal, spec.normal[front.face_nodes[k]]);
    // The loop's normal points into the body, the nodes' normals out of it.
    return -dot(area, normal) <= 0.2 * norm(area) * norm(normal);
  };
  const auto folded_faces = [&] {
    std::vector<std::uint32_t> folded;
    for (std::size_t f = 0; f < front_faces; ++f)
      if (face_folded(f)) folded.push_back(std::uint32_t(f));
    return folded;
  };
  // The untangling's way back and the creases below move wall nodes, and no
  // move may lay one of the node's wall faces over another wall face near it
  // (three rings of nodes around it) that it shares no node with: folds of
  // that kind turn no face over (slivers along a convex edge, side by side,
  // overlapping), and the mesh would cross itself there.
  std::vector<std::uint32_t> ring_nodes;
  std::vector<std::uint64_t> own_faces, near_faces;
  std::vector<std::uint32_t> seen(front_nodes, std::numeric_limits<std::uint32_t>::max()), seen_face(front_faces, std::numeric_limits<std::uint32_t>::max());
  // Whether V, now at spec.surface[v] and before at BEFORE, makes one of
  // its faces cross a face near it that it did not cross before.
  const auto crosses_anew = [&](std::uint32_t v, const Vec& before) {
    ring_nodes.assign(1, v), near_faces.clear();
    seen[v] = v;
    for (std::size_t begin = 0, ring = 0; ring < 3; ++ring) {
      const std::size_t end = ring_nodes.size();
      for (std::size_t i = begin; i < end; ++i)
        for (std::uint32_t k = nb_offsets[ring_nodes[i]]; k < nb_offsets[ring_nodes[i] + 1]; ++k)
          if (seen[nb[k]] != v) seen[nb[k]] = v, ring_nodes.push_back(nb[k]);
      begin = end;
    }
    for (std::uint32_t u : ring_nodes)
      for (std::uint32_t j = node_face_offsets[u]; j < node_face_offsets[u + 1]; ++j)
        if (seen_face[node_faces[j]] != v) seen_face[node_faces[j]] = v, near_faces.push_back(node_faces[j]);
    own_faces.assign(node_faces.begin() + node_face_offsets[v], node_faces.begin() + node_face_offsets[v + 1]);
    return move_crosses_anew({front.face_offsets.data(), front.face_nodes.data(), spec.surface.data()}, v, before,
                             own_faces, near_faces);
  };
  // Moves wall node V to X (normal N) where that folds none of its faces
  // that are open and lays none over a face near it (crosses_anew), and ALSO()
  // holds there; else leaves it. Whether it moved. The creases and the parting
  // below move nodes so.
  std::vector<std::uint8_t> was_folded;
  const auto move_wall_node = [&](std::uint32_t v, const Vec& x, const Vec& n, const auto& also) {
    const Vec before = spec.surface[v], before_normal = spec.normal[v];
    was_folded.clear();
    for (std::uint32_t j = node_face_offsets[v]; j < node_face_offsets[v + 1]; ++j) was_folded.push_back(face_folded(node_faces[j]));
    spec.surface[v] = x, spec.normal[v] = n;
    bool refused = !also();
    for (std::uint32_t j = node_face_offsets[v]; j < node_face_offsets[v + 1] && !refused; ++j)
      refused = !was_folded[j - node_face_offsets[v]] && face_folded(node_faces[j]);
    if (!refused && !crosses_anew(v, before)) return true;
    spec.surface[v] = before, spec.normal[v] = before_normal;
    return false;
  };
  std::uint64_t folded_first = 0, folded_left = 0, untangled_nodes = 0, untangled_back = 0;
  {
    const std::vector<Vec> relaxed_surface = spec.surface, relaxed_normal = spec.normal;
    std::vector<std::uint32_t> folded = folded_faces();
    folded_first = folded.size();
    // A round that leaves more faces folded than the best one so far is
    // undone, and the untangling ends there: smoothing a grown patch onto a
    // wall thinner than the cells can drag its nodes across to the other side
    // or millimetres along it (the blade study's passage: 360 folded faces
    // after projection, 406 after six rounds, and columns 5 mm long).
    std::vector<Vec> best_surface = spec.surface, best_normal = spec.normal;
    std::size_t best_folded = folded.size();
    std::vector<std::uint8_t> patch(front_nodes, 0);
    for (int round = 0; round < 6 && !folded.empty(); ++round) {
      for (std::uint32_t f : folded)
        for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k) patch[front.face_nodes[k]] = 1;
      for (int ring = 0; ring <= round; ++ring) {
        std::vector<std::uint8_t> grown = patch;
        for (std::size_t v = 0; v < front_nodes; ++v)
          if (patch[v])
            for (std::uint32_t k = nb_offsets[v]; k < nb_offsets[v + 1]; ++k) grown[nb[k]] = 1;
        patch.swap(grown);
      }
      std::vector<std::uint32_t> moving;
      for (std::uint32_t v = 0; v < front_nodes; ++v)
        if (patch[v]) moving.push_back(v);
      relax(moving, 20, 1.0);
      folded = folded_faces();
      if (folded.size() > best_folded) {
        spec.surface = best_surface, spec.normal = best_normal;
        folded = folded_faces();
        break;
      }
      best_folded = folded.size(), best_surface = spec.surface, best_normal = spec.normal;
    }
    // The rounds smooth every node of their grown patches, and most of them
    // move much further than opening the folds needs. A wall point moved
    // along the wall leaves its front node behind, and the transition cell
    // between the layers and the front shears: on the benchmark's flange at
    // level 6, with its thin transition cells, a tenth of the front nodes
    // ended more than 1.8 stacks aside of their wall points, thousands of
    // those cells' faces failed non-orthogonality, and the layer loop took
    // the full stack off 17% of the wall. So each moved node goes back where
    // the relaxation left it, or halfway, wherever that folds none of its
    // faces that are open now (in node order, a few passes).
    {
      std::vector<std::uint8_t> open(front_faces, 0);
      for (std::size_t f = 0; f < front_faces; ++f) open[f] = !face_folded(f);
      for (std::uint32_t v = 0; v < front_nodes; ++v) untangled_nodes += spec.surface[v] != relaxed_surface[v];
      Field::Probe& p = probe();
      for (int pass = 0; pass < 3; ++pass) {
        bool moved_back = false;
        for (std::uint32_t v = 0; v < front_nodes; ++v) {
          if (spec.surface[v] == relaxed_surface[v]) continue;
          const Vec now = spec.surface[v], now_normal = spec.normal[v];
          for (const double t : {1.0, 0.5}) {
            Vec x = t == 1.0 ? relaxed_surface[v] : add(now, add(relaxed_surface[v], now, -1), t);
            Vec n = relaxed_normal[v];
            if (t != 1.0 && p.project(x, n) != Field::Probe::Projected) continue;
            spec.surface[v] = x, spec.normal[v] = n;
            bool folds = false;
            for (std::uint32_t j = node_face_offsets[v]; j < node_face_offsets[v + 1] && !folds; ++j)
              folds = open[node_faces[j]] && face_folded(node_faces[j]);
            if (!folds) folds = crosses_anew(v, now);
            if (!folds) {
              moved_back = true;
              untangled_back += t == 1.0;  // at its relaxed place: no further pass moves it
              break;
            }
            spec.surface[v] = now, spec.normal[v] = now_normal;
          }
        }
        if (!moved_back) break;
      }
      folded = folded_faces();
    }
    folded_left = folded.size();
  }
  // Creases: closest-point projection never lands on a concave edge (every
  // front node is nearer one of its walls), and lands on a convex one only
  // from the wedge outside it; a wall face whose nodes lie on two walls
  // meeting at an edge cuts across it, leaving out (concave) or taking in
  // (convex) a prism of the domain: on the benchmark's flange, faces across
  // its inner corners bridged them with their middle four voxels out in the
  // fluid. Where a front edge's two wall points lie on planes that meet at
  // more than kCreaseAngle, its middle is off the wall by more than a third
  // of a voxel, and the planes meet near it, the nearer of its nodes moves
  // onto the crease (the planes' meeting line nearest the edge's middle,
  // projected onto the wall), so a row of nodes follows the edge. The
  // planes' normals come from a voxel out into the kept side, where the
  // field is the distance to the nearest wall and its gradient is the wall's
  // normal (at the wall itself an edge's rounding tilts it).
  std::vector<std::uint8_t> on_crease(front_nodes, 0);
  std::uint64_t crease_nodes = 0;
  {
    constexpr double kCreaseAngle = 40 * 3.14159265358979323846 / 180;
    Field::Probe& p = probe();
    std::vector<Vec> plane_normal(spec.normal);
    for (std::uint32_t v = 0; v < front_nodes; ++v) {
      const Vec x = add(spec.surface[v], spec.normal[v], voxel);
      if (!p.known(x)) continue;
      const Vec g = p.gradient(x);
      const double length = norm(g);
      if (length > 1e-6) plane_normal[v] = scaled(g, side / length);
    }
    struct Crease {
      double off;  // |phi| at the edge's middle
      std::uint32_t a, b;
      Vec at;
    };
    std::vector<Crease> creases;
    for (const auto& e : front.edges) {
      const Vec &sa = spec.surface[e.a], &sb = spec.surface[e.b], &na = plane_normal[e.a], &nb = plane_normal[e.b];
      const double c = dot(na, nb);
      if (!(c < std::cos(kCreaseAngle))) continue;
      const Vec middle = scaled(add(sa, sb), 0.5);
      double off;
      if (!p.known_value(middle, off)) continue;
      off = std::fabs(off);
      if (off < voxel / 3) continue;
      // The point of both planes nearest the middle: middle + alpha na + beta nb.
      const double ra = dot(na, sa) - dot(na, middle), rb = dot(nb, sb) - dot(nb, middle), det = 1 - c * c;
      if (!(det > 1e-6)) continue;
      const double alpha = (ra - c * rb) / det, beta = (rb - c * ra) / det;
      Vec at = add(add(middle, na, alpha), nb, beta);
      const double span = norm(add(sa, sb, -1));
      if (!(norm(add(at, middle, -1)) <= 0.75 * span)) continue;
      creases.push_back({off, e.a, e.b, at});
    }
    std::stable_sort(creases.begin(), creases.end(), [](const Crease& x, const Crease& y) { return x.off > y.off; });
    for (const Crease& k : creases) {
      if (on_crease[k.a] || on_crease[k.b]) continue;
      Vec x = k.at, n;
      if (p.project(x, n) != Field::Probe::Projected) continue;
      const double to_a = norm(add(x, spec.surface[k.a], -1)), to_b = norm(add(x, spec.surface[k.b], -1));
      const std::uint32_t v = to_a <= to_b ? k.a : k.b;
      if (std::min(to_a, to_b) > 0.75 * norm(add(spec.surface[k.a], spec.surface[k.b], -1))) continue;
      if (move_wall_node(v, x, n, [] { return true; })) on_crease[v] = 1, ++crease_nodes;
    }
  }
  // Relaxation again, the edges kept: the crease nodes stay, and every
  // other wall node moves halfway to its neighbours' mean on the wall where
  // its normal turns by less than kEdgeSide there (it stays on its side of
  // an edge). Snapping nodes onto creases leaves the faces beside them
  // sheared, and sheared wall faces make side faces of the columns that
  // their cells' centres look along (non-orthogonal): on the flange at level
  // 6 most of the layers the gates took off were there. Each sweep moves all
  // nodes at once (any thread count, the same result); a face a sweep folds
  // that was open gets all its nodes back, until no such face is left. The
  // parting below finds any wall faces laid over others.
  std::uint64_t edge_relaxed = 0;
  {
    constexpr double kEdgeSide = 20 * 3.14159265358979323846 / 180;
    std::vector<Vec> target(front_nodes), target_normal(front_nodes), before(front_nodes), before_normal(front_nodes);
    std::vector<std::uint8_t> moves(front_nodes), open_before(front_faces);
    const std::vector<Vec> side_normal = spec.normal;  // the side each node keeps to, however many sweeps
    for (int sweep = 0; sweep < o.edge_relax; ++sweep) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front_nodes, 512), [&](const auto& range) {
        Field::Probe& p = probe();
        for (std::size_t v = range.begin(); v != range.end(); ++v) {
          moves[v] = 0;
          Vec x, n;
          if (on_crease[v] || !toward_neighbours(p, std::uint32_t(v), 0.5, x, n) ||
              dot(n, side_normal[v]) < std::cos(kEdgeSide))
            continue;
          target[v] = x, target_normal[v] = n, moves[v] = 1;
        }
      });
      tbb::parallel_for(std::size_t(0), front_faces, [&](std::size_t f) { open_before[f] = !face_folded(f); });
      before = spec.surface, before_normal = spec.normal;
      for (std::size_t v = 0; v < front_nodes; ++v)
        if (moves[v]) spec.surface[v] = target[v], spec.normal[v] = target_normal[v];
      for (bool reverted = true; reverted;) {
        reverted = false;
        for (std::size_t f = 0; f < front_faces; ++f) {
          if (!open_before[f] || !face_folded(f)) continue;
          for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k) {
            const std::uint32_t v = front.face_nodes[k];
            if (moves[v]) moves[v] = 0, spec.surface[v] = before[v], spec.normal[v] = before_normal[v], reverted = true;
          }
        }
      }
      for (std::size_t v = 0; v < front_nodes; ++v) edge_relaxed += moves[v];
    }
  }
  // Wall faces that cross others they share no node with (slivers along a
  // convex edge lying over each other; no fold test sees them, and the
  // layered mesh would pass through itself there): a node of the pair moves
  // to the mean of its neighbours on the wall, or halfway or a quarter of the
  // way, where that parts the two and folds or lays over nothing else (in
  // pair order, three rounds; on the tests' meshes 27 pairs became 9 and 0,
  // 10 became 0, 33 became 11).
  std::uint64_t crossing_loops_first = 0, crossing_loops_left = 0;
  {
    const PolygonSet loops{front.face_offsets.data(), front.face_nodes.data(), spec.surface.data()};
    std::vector<std::uint64_t> every_face(front_faces);
    std::iota(every_face.begin(), every_face.end(), std::uint64_t{0});
    const auto corners = [&](std::uint64_t f) {
      std::vector<std::array<double, 3>> c;
      for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k) c.push_back(spec.surface[front.face_nodes[k]]);
      return c;
    };
    Field::Probe& p = probe();
    std::vector<std::pair<std::uint64_t, std::uint64_t>> pairs = crossing_polygons(loops, every_face);
    crossing_loops_first = pairs.size();
    // After each round the pairs are searched for again: crosses_anew looks
    // three rings of nodes around a moved node, and along a convex edge,
    // where many nodes land close together, a face further in rings can be
    // near in space (on the benchmark's flange, 16 pairs made in a round).
    std::vector<std::uint32_t> moved_nodes;
    for (int round = 0; round < 3 && !pairs.empty(); ++round) {
      bool moved = false;
      for (const auto& [fa, fb] : pairs) {
        if (!polygons_cross(corners(fa), corners(fb))) continue;
        bool parted = false;
        for (const std::uint64_t f : {fa, fb}) {
          for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1] && !parted; ++k) {
            const std::uint32_t v = front.face_nodes[k];
            if (on_crease[v] || nb_offsets[v + 1] == nb_offsets[v]) continue;
            const Vec before = spec.surface[v];
            const Vec mean = neighbour_mean(v, [&](std::uint32_t u) -> const Vec& { return spec.surface[u]; });
            for (const double t : {1.0, 0.5, 0.25}) {
              Vec x = add(before, add(mean, before, -1), t), n;
              if (p.project(x, n) != Field::Probe::Projected) continue;
              if (move_wall_node(v, x, n, [&] { return !polygons_cross(corners(fa), corners(fb)); })) {
                parted = moved = true;
                moved_nodes.push_back(v);
                break;
              }
            }
          }
          if (parted) break;
        }
      }
      if (!moved) break;
      // Pairs of faces no move touched stand as they were.
      std::vector<std::uint64_t> touched;
      for (std::uint32_t v : moved_nodes)
        for (std::uint32_t j = node_face_offsets[v]; j < node_face_offsets[v + 1]; ++j) touched.push_back(node_faces[j]);
      std::sort(touched.begin(), touched.end());
      touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
      moved_nodes.clear();
      std::vector<std::pair<std::uint64_t, std::uint64_t>> still;
      for (const auto& [fa, fb] : pairs)
        if (!std::binary_search(touched.begin(), touched.end(), fa) && !std::binary_search(touched.begin(), touched.end(), fb))
          still.emplace_back(fa, fb);
      for (const auto& q : crossing_polygons(loops, every_face, &touched)) still.push_back(q);
      std::sort(still.begin(), still.end());
      still.erase(std::unique(still.begin(), still.end()), still.end());
      pairs.swap(still);
    }
    crossing_loops_left = pairs.size();
  }
  // Joins: where the projection brought the two ends of a front edge within a
  // tenth of the edge's length of each other (front faces in the wedge of a
  // convex edge all land on the edge), they become one surface node, and the
  // face between them collapses: its column's cell is a prism-like polyhedron
  // standing on the edge instead of a sliver. Such nodes carry no layers:
  // the layers give way at sharp edges. A join that would leave a loop with a
  // repeated node is not made.
  std::vector<std::uint32_t> same_as(front_nodes);
  std::uint64_t joined_nodes = 0;
  {
    std::vector<std::uint8_t> no_join(front_nodes, 0);
    const auto find = [&](std::uint32_t v) {
      while (same_as[v] != v) v = same_as[v] = same_as[same_as[v]];
      return v;
    };
    // Wall faces the untangling could not open are folded over an edge:
    // all their nodes become one, and the column's cell a pyramid on it.
    const std::vector<std::uint32_t> still_folded = folded_faces();
    for (int round = 0; round < 20; ++round) {
      std::iota(same_as.begin(), same_as.end(), 0u);
      for (std::uint32_t f : still_folded) {
        const std::uint32_t first = front.face_nodes[front.face_offsets[f]];
        for (std::uint64_t k = front.face_offsets[f] + 1; k < front.face_offsets[f + 1]; ++k) {
          const std::uint32_t v = front.face_nodes[k];
          if (no_join[v] || no_join[first]) continue;
          const std::uint32_t x = find(first), y = find(v);
          if (x != y) same_as[std::max(x, y)] = std::min(x, y);
        }
      }
      for (const auto& e : front.edges) {
        if (no_join[e.a] || no_join[e.b]) continue;
        const double front_length = norm(add(mesh.nodes[front.nodes[e.a]], mesh.nodes[front.nodes[e.b]], -1));
        if (norm(add(spec.surface[e.a], spec.surface[e.b], -1)) < 0.1 * front_length) {
          const std::uint32_t x = find(e.a), y = find(e.b);
          if (x != y) same_as[std::max(x, y)] = std::min(x, y);
        }
      }
      for (std::uint32_t v = 0; v < front_nodes; ++v) same_as[v] = find(v);
      // A group whose members lie far apart on the wall (chained along a hole
      // thinner than the cells, say) would put its node far from most of them:
      // such groups are not joined.
      bool spread = false;
      {
        std::vector<Vec> centre(front_nodes, Vec{0, 0, 0});
        std::vector<double> count(front_nodes, 0), reach(front_nodes, 0), length(front_nodes, 0);
        for (std::uint32_t v = 0; v < front_nodes; ++v) centre[same_as[v]] = add(centre[same_as[v]], spec.surface[v]), ++count[same_as[v]];
        for (const auto& e : front.edges)
          if (same_as[e.a] == same_as[e.b])
            length[same_as[e.a]] = std::max(length[same_as[e.a]], norm(add(mesh.nodes[front.nodes[e.a]], mesh.nodes[front.nodes[e.b]], -1)));
        for (std::uint32_t v = 0; v < front_nodes; ++v) {
          const std::uint32_t g = same_as[v];
          if (count[g] < 2) continue;
          const Vec c{centre[g][0] / count[g], centre[g][1] / count[g], centre[g][2] / count[g]};
          reach[g] = std::max(reach[g], norm(add(spec.surface[v], c, -1)));
        }
        for (std::uint32_t v = 0; v < front_nodes; ++v)
          if (count[same_as[v]] > 1 && reach[same_as[v]] > 0.5 * length[same_as[v]]) no_join[v] = 1, spread = true;
      }
      const std::vector<std::uint32_t> bad = faces_badly_joined(front, same_as);
      if (bad.empty() && !spread) break;
      for (std::uint32_t f : bad)
        for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k) no_join[front.face_nodes[k]] = 1;
      if (round == 19) std::iota(same_as.begin(), same_as.end(), 0u);
    }
    // Each group's node: the mean of its members, on the surface.
    std::vector<Vec> sum(front_nodes, Vec{0, 0, 0});
    std::vector<std::uint32_t> members(front_nodes, 0);
    for (std::uint32_t v = 0; v < front_nodes; ++v) sum[same_as[v]] = add(sum[same_as[v]], spec.surface[v]), ++members[same_as[v]];
    Field::Probe& p = probe();
    for (std::uint32_t v = 0; v < front_nodes; ++v) {
      if (members[v] < 2) continue;
      Vec x{sum[v][0] / members[v], sum[v][1] / members[v], sum[v][2] / members[v]};
      Vec n;
      if (p.project(x, n) == Field::Probe::Projected) spec.surface[v] = x, spec.normal[v] = n;
    }
    for (std::uint32_t v = 0; v < front_nodes; ++v)
      if (members[same_as[v]] > 1) {
        ++joined_nodes;
        spec.surface[v] = spec.surface[same_as[v]], spec.normal[v] = spec.normal[same_as[v]];
      }
  }
  // Normals: the gradient at a wall point itself is interpolated from voxels
  // on both sides of the wall, and near a convex edge those inside carry the
  // ridge of the solid's distance: a node on a flat face a voxel from the edge
  // gets a normal tilted halfway to the bisector, and its column fans out with
  // its neighbours'. A voxel out into the kept side the field is the distance
  // to the nearest wall point and smooth: its gradient there is the face's
  // normal off an edge and the direction from the edge in its wedge. Used
  // where that point is a voxel from this wall and no nearer to another (a
  // gap narrower than that keeps the normal at the wall).
  {
    Field::Probe& p = probe();
    for (std::uint32_t v = 0; v < front_nodes; ++v) {
      if (same_as[v] != v) continue;
      const Vec x = add(spec.surface[v], spec.normal[v], voxel);
      double phi;
      if (!p.known_value(x, phi) || std::fabs(side * phi - voxel) > 0.25 * voxel) continue;
      const Vec g = p.gradient(x);
      const double length = norm(g);
      if (length > 1e-6) spec.normal[v] = scaled(g, side / length);
    }
    for (std::uint32_t v = 0; v < front_nodes; ++v) spec.normal[v] = spec.normal[same_as[v]];
  }
  spec.same_as = same_as;
  seconds["project"] = clock.seconds();

  // ---- Wall zones of the surface faces -------------------------------------
  clock = log::Stopwatch();
  spec.wall_zone.assign(front_faces, -1);
  std::int32_t fallback_zone = -1;
  for (const Zone& z : file.zones.zones())
    if (fallback_zone < 0) fallback_zone = z.id;
  std::uint64_t zone_misses = 0;
  {
    tbb::enumerable_thread_specific<openvdb::Int32Grid::ConstAccessor> zone_access(
        [&] { return file.zone->getConstAccessor(); });
    tbb::enumerable_thread_specific<openvdb::FloatGrid::ConstAccessor> phi_access(
        [&] { return file.surface->getConstAccessor(); });
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front_faces, 1024), [&](const auto& range) {
      Field::Probe& p = probe();
      for (std::size_t f = range.begin(); f != range.end(); ++f) {
        Vec c{0, 0, 0};
        const std::uint64_t b = front.face_offsets[f], e = front.face_offsets[f + 1];
        for (std::uint64_t k = b; k < e; ++k) c = add(c, spec.surface[front.face_nodes[k]]);
        for (double& x : c) x /= double(e - b);
        Vec normal;
        p.project(c, normal);
        const openvdb::Coord ijk = openvdb::Coord::round(file.surface->worldToIndex(openvdb::Vec3d(c[0], c[1], c[2])));
        spec.wall_zone[f] = zone_near_voxel(zone_access.local(), phi_access.local(), ijk);
      }
    });
  }
  for (std::int32_t& z : spec.wall_zone)
    if (z < 0) {
      if (fallback_zone < 0) fallback_zone = 0;
      z = fallback_zone, ++zone_misses;
    }
  std::vector<MeshZone> zones = mesh.zones;
  {
    std::int32_t next_id = 0;
    for (const MeshZone& z : zones) next_id = std::max(next_id, z.id + 1);
    for (const Zone& z : file.zones.zones())
      if (std::none_of(zones.begin(), zones.end(), [&](const MeshZone& m) { return m.id == z.id; }))
        zones.push_back(MeshZone{z.id, ZoneKind::Boundary, z.name, z.bc_type});
    if (std::none_of(zones.begin(), zones.end(), [&](const MeshZone& m) { return m.id == fallback_zone; }))
      zones.push_back(MeshZone{fallback_zone, ZoneKind::Boundary, "wall", "wall"});
  }
  seconds["zones"] = clock.seconds();

  // ---- Layer counts: the gap above each node, then the gates ----------------
  clock = log::Stopwatch();
  std::vector<int> allowed(front_nodes, o.layers);
  // Each node's stack: the requested one, or where the gap above it is too
  // narrow, as many layers as fit with the first height kept.
  spec.node_heights.assign(front_nodes * heights.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t v = 0; v < front_nodes; ++v) spec.node_heights[v * heights.size()] = 0;
  std::vector<std::uint8_t> slower_growth(front_nodes, 0);
  // Nodes joined on an edge (a group of more than one) carry no layers.
  std::vector<std::uint32_t> join_members(front_nodes, 0);
  for (std::uint32_t v = 0; v < front_nodes; ++v) ++join_members[same_as[v]];
  for (std::uint32_t v = 0; v < front_nodes; ++v)
    if (join_members[same_as[v]] > 1) allowed[v] = 0;
  constexpr double kFrontPush = 0.35;
  std::uint64_t pushed_nodes = 0;
  Field::Probe& push_probe = probe();
  for (std::size_t v = 0; v < front_nodes; ++v) {
    if (allowed[v] == 0) continue;
    const Vec top = mesh.nodes[front.nodes[v]];
    double spacing = 0;
    for (std::uint32_t k = nb_offsets[v]; k < nb_offsets[v + 1]; ++k)
      spacing += norm(add(mesh.nodes[front.nodes[nb[k]]], top, -1));
    spacing /= std::max<std::uint32_t>(1, nb_offsets[v + 1] - nb_offsets[v]);
    double gap = dot(add(top, spec.surface[v], -1), spec.normal[v]);
    // Where the front is nearer the wall than the stack and the transition
    // cell need (in narrow gaps, where no cell went for the layers' sake,
    // the front stays where the octree left it), the node moves off the
    // wall along its normal, by at most kFrontPush of the front's spacing,
    // squeezing the octree cells above it, while the field says it still
    // moves away from the wall (never past the gap's middle). Serial, in
    // node order: a node's spacing sees its neighbours as already moved.
    // On the benchmark's flange that gave the full stack on 74% of the wall
    // instead of 63 (0.2: 70%, 0.5: 75% but more taken off for the gates);
    // where no gap is narrow nothing moves.
    const double want = thickness + 0.25 * spacing;
    if (gap < want) {
      const double push = std::min(want - gap, kFrontPush * spacing);
      const Vec pushed = add(top, spec.normal[v], push);
      if (push_probe.known(top) && push_probe.known(pushed) &&
          side * (push_probe.value(pushed) - push_probe.value(top)) >= 0.5 * push) {
        mesh.nodes[front.nodes[v]] = pushed;
        gap += push;
        ++pushed_nodes;
      }
    }
    // A quarter of the front's spacing is left for the transition cell.
    const std::vector<double> z = fitted_layer_heights(o.layers, first, o.growth, gap - 0.25 * spacing);
    allowed[v] = int(z.size()) - 1;
    std::copy(z.begin(), z.end(), spec.node_heights.begin() + std::ptrdiff_t(v * heights.size()));
    slower_growth[v] = allowed[v] > 0 && z.back() < heights[std::size_t(allowed[v])];
  }
  spec.layers.assign(front_faces, o.layers);
  for (std::size_t f = 0; f < front_faces; ++f)
    for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k)
      spec.layers[f] = std::min(spec.layers[f], allowed[front.face_nodes[k]]);
  spec.heights = heights;
  // A column with a node whose layers grow more slowly than asked (a narrow
  // gap) does not have the requested heights: it counts as all layers, not
  // as a full stack, and its heights are not measured against the request.
  std::vector<std::uint8_t> slower_column(front_faces, 0);
  for (std::size_t f = 0; f < front_faces; ++f)
    for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k)
      slower_column[f] |= slower_growth[front.face_nodes[k]];
  // What each column was given before the gates were asked, for the report's
  // account of where the full stack is missing and why.
  const std::vector<int> planned_layers = spec.layers;
  std::vector<std::uint8_t> at_joined_node(front_faces, 0);
  for (std::size_t f = 0; f < front_faces; ++f)
    for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k)
      at_joined_node[f] |= join_members[same_as[front.face_nodes[k]]] > 1;
  std::uint64_t limited_by_gap = 0, growth_reduced = 0;
  for (std::size_t f = 0; f < front_faces; ++f) {
    limited_by_gap += spec.layers[f] < o.layers;
    growth_reduced += spec.layers[f] > 0 && slower_column[f];
  }
  // Lean: a column grows along its nodes' normals, but a layer's height is
  // its thickness across the wall faces, and where the normal at a node leans
  // from the faces around it (curved walls, rims) the layers come out thinner
  // by the cosine. Each node's step is stretched by 1 / (n . m), m the mean
  // normal of the wall faces around it (area-weighted), at most by 1.25 so a
  // rim's nodes do not shoot off; the layers then keep their heights on the
  // faces (the report measures them there).
  {
    std::vector<Vec> around(front_nodes, Vec{0, 0, 0});
    for (std::size_t f = 0; f < front_faces; ++f) {
      const std::uint64_t b = front.face_offsets[f], e = front.face_offsets[f + 1];
      const Vec area = loop_area(e - b, [&](std::uint64_t k) -> const Vec& { return spec.surface[front.face_nodes[b + k]]; });
      for (std::uint64_t k = b; k < e; ++k) around[front.face_nodes[k]] = add(around[front.face_nodes[k]], area);
    }
    for (std::size_t v = 0; v < front_nodes; ++v) {
      const double length = norm(around[v]);
      if (!(length > 0)) continue;
      // The loops' right-hand normals point toward the removed side, away from
      // the kept one: the mean face normal toward the kept side is -around.
      const double c = -dot(spec.normal[v], around[v]) / length;
      if (c > 0.8) spec.normal[v] = scaled(spec.normal[v], 1 / c);
    }
  }

  // Steps: a column beside one with fewer layers has a layer cell beside the
  // other's transition cell, whose centre stands far higher; across their
  // side face the line between the centres then runs along the face more
  // than across it (non-orthogonal), both fail, and the layer loop strips
  // the column, after which its next neighbour stands beside a bare column
  // in turn: on the blade at level 7 such waves ran along the rims for 40
  // rounds, each rebuilding and judging the whole mesh. Here each round
  // follows a wave to its end at once: a column is stripped of the layers
  // above its neighbour's where the estimated non-orthogonality of that step
  // exceeds the gate (centres as the mean of the corners, the side face from
  // the wall edge and the mean normal). The gates still judge every cell.
  // The mean of column F's corners between the heights of levels LO and HI
  // of its nodes (HI < 0: the front node).
  const auto column_centre = [&](std::size_t f, int lo, int hi) {
    Vec c{0, 0, 0};
    const std::uint64_t b = front.face_offsets[f], e = front.face_offsets[f + 1];
    for (std::uint64_t k = b; k < e; ++k) {
      const std::uint32_t v = front.face_nodes[k];
      const Vec bottom = add(spec.surface[v], spec.normal[v], spec.height(v, lo));
      const Vec top = hi < 0 ? mesh.nodes[front.nodes[v]] : add(spec.surface[v], spec.normal[v], spec.height(v, hi));
      c = add(c, add(bottom, top));
    }
    return scaled(c, 0.5 / double(e - b));
  };
  // The estimate's threshold, above the gate's 65 degrees: where the estimate
  // errs, the gates still take the layers off (on the benchmark's four cases
  // 68 degrees kept the coverage within 0.2 points of the rounds' own, in 9
  // rounds instead of 31 and 47 at level 7; 65 cost up to 1.4 points).
  const double step_cosine = std::cos(68.0 * 3.14159265358979323846 / 180);
  // Whether the step from column HIGH (more layers) to LOW across edge E
  // (nodes A, B) is estimated to fail.
  const auto step_fails = [&](const LayerFront::Edge& e, std::size_t high, std::size_t low) {
    const int k = spec.layers[low];
    const Vec centre_high = column_centre(high, k, k + 1), centre_low = column_centre(low, k, -1);
    const Vec& sa = spec.surface[e.a];
    const Vec& sb = spec.surface[e.b];
    const Vec up = add(spec.normal[e.a], spec.normal[e.b]);
    Vec n = cross(add(sb, sa, -1), up);
    // Toward LOW: away from HIGH's wall face's centre.
    Vec wall_centre{0, 0, 0};
    for (std::uint64_t j = front.face_offsets[high]; j < front.face_offsets[high + 1]; ++j)
      wall_centre = add(wall_centre, spec.surface[front.face_nodes[j]]);
    wall_centre = scaled(wall_centre, 1.0 / double(front.face_offsets[high + 1] - front.face_offsets[high]));
    if (dot(n, add(scaled(add(sa, sb), 0.5), wall_centre, -1)) < 0) n = scaled(n, -1);
    const Vec d = add(centre_low, centre_high, -1);
    const double length = norm(d) * norm(n);
    return length > 0 && dot(d, n) < step_cosine * length;
  };
  const auto strip_failing_steps = [&] {
    std::uint64_t taken = 0;
    for (bool changed = true; changed;) {
      changed = false;
      for (const auto& e : front.edges) {
        const std::size_t f0 = e.face[0], f1 = e.face[1];
        if (spec.layers[f0] == spec.layers[f1]) continue;
        const std::size_t high = spec.layers[f0] > spec.layers[f1] ? f0 : f1, low = high == f0 ? f1 : f0;
        if (!step_fails(e, high, low)) continue;
        taken += std::uint64_t(spec.layers[high] - spec.layers[low]);
        spec.layers[high] = spec.layers[low];
        changed = true;
      }
    }
    return taken;
  };

  QualityGates gates;
  gates.min_orthogonal_quality = o.min_quality;
  // checkMesh fails boundary faces above the same skewness as internal ones
  // (meshcheck's default allows 20, as snappyHexMesh does); layermesh keeps
  // to checkMesh's 4 so that the export is "Mesh OK." there too.
  gates.max_boundary_skewness = kSkewThreshold;
  Mesh layered;
  LayeredCells info;
  std::uint64_t taken_off = 0, taken_at_steps = 0, failing_left = 0;
  std::vector<std::uint8_t> outside_now;  // the verdict on LAYERED as it is, for the optimiser and merging
  std::vector<int> judged_layers;         // the layer counts LAYERED had when OUTSIDE_NOW was found
  // Which zones are the body's surface: those the front was projected onto,
  // whatever their boundary type (a coolant inlet cut into the body is as much
  // on the level set as a wall). The domain's sides, walls or not, are not:
  // their nodes stay where octmesh put them.
  std::vector<std::uint8_t> body_zone_ids;
  for (const std::int32_t z : spec.wall_zone)
    if (z >= 0) {
      if (std::size_t(z) >= body_zone_ids.size()) body_zone_ids.resize(std::size_t(z) + 1, 0);
      body_zone_ids[std::size_t(z)] = 1;
    }
  const auto on_body = [&](std::int32_t zone) {
    return zone >= 0 && std::size_t(zone) < body_zone_ids.size() && body_zone_ids[std::size_t(zone)];
  };
  // What the node optimiser may move in LAYERED: not the nodes of layer
  // cells by themselves (their heights are what was asked for), nor those
  // on the domain's sides; wall nodes on the surface. With KEPT_ONLY only
  // the octree mesh's own nodes (the front and the kept cells'), which a
  // rebuild keeps, and the columns too (below): only while LAYERED and INFO
  // are build_layered_mesh()'s, which says where each column's nodes are.
  // A column moves whole: its wall node along the wall, its layer nodes by
  // the same displacement (their leader), so its heights stay as asked and a
  // rebuild from the moved surface point makes the same nodes. Where layer
  // cells fail against their neighbours, it is mostly the wall's quads that
  // are sheared along the surface (the staircase projected), which only
  // moving the columns undoes. Not the columns on a crease (the edge stays),
  // joined, or touching the domain's sides. COLUMN_BASE[v]: front node v's
  // surface node in LAYERED, or kNoColumn where its column may not move.
  struct Freedom {
    std::vector<NodeFreedom> freedom;
    std::vector<std::uint32_t> leaders;
    std::vector<std::uint32_t> column_base;
  };
  constexpr std::uint32_t kNoColumn = std::numeric_limits<std::uint32_t>::max();
  const auto node_freedom = [&](bool kept_only) {
    Freedom out;
    std::vector<NodeFreedom>& freedom = out.freedom;
    freedom.assign(layered.nodes.size(), NodeFreedom::Free);
    std::vector<std::uint8_t> on_wall(layered.nodes.size(), 0), on_side(layered.nodes.size(), 0);
    const auto set_face = [&](std::size_t f, NodeFreedom to) {
      for (std::uint64_t k = layered.face_offsets[f]; k < layered.face_offsets[f + 1]; ++k) {
        NodeFreedom& n = freedom[layered.face_nodes[k]];
        if (n != NodeFreedom::Fixed) n = to;
      }
    };
    for (std::size_t f = 0; f < layered.face_count(); ++f)
      if (layered.face_neighbour[f] < 0) {
        const bool wall = on_body(layered.face_zone[f]);
        set_face(f, wall ? NodeFreedom::OnWall : NodeFreedom::Fixed);
        std::vector<std::uint8_t>& on = wall ? on_wall : on_side;
        for (std::uint64_t k = layered.face_offsets[f]; k < layered.face_offsets[f + 1]; ++k) on[layered.face_nodes[k]] = 1;
      }
    for (std::size_t f = 0; f < layered.face_count(); ++f) {
      const std::int64_t a = layered.face_owner[f], b = layered.face_neighbour[f];
      if (info.layer[std::size_t(a)] > 0 || (b >= 0 && info.layer[std::size_t(b)] > 0)) set_face(f, NodeFreedom::Fixed);
    }
    if (!kept_only) return out;
    std::fill(freedom.begin() + std::ptrdiff_t(info.kept_node_source.size()), freedom.end(), NodeFreedom::Fixed);
    if (info.surface_node.size() != front_nodes) throw InternalError("layermesh: the layered mesh's columns are not known");
    out.column_base.assign(front_nodes, kNoColumn);
    out.leaders.resize(layered.nodes.size());
    for (std::uint32_t u = 0; u < layered.nodes.size(); ++u) out.leaders[u] = u;
    const std::vector<int> n_node = node_layers(front, spec.layers);
    for (std::uint32_t v = 0; v < front_nodes; ++v) {
      const std::uint32_t base = info.surface_node[v], top = base + std::uint32_t(n_node[v]);
      if (same_as[v] != v || on_crease[v] || join_members[v] > 1 || !on_wall[base]) continue;
      bool touches_side = false;
      for (std::uint32_t u = base; u <= top; ++u) touches_side = touches_side || on_side[u];
      if (touches_side) continue;
      out.column_base[v] = base;
      freedom[base] = NodeFreedom::OnWall;
      for (std::uint32_t u = base + 1; u <= top; ++u) freedom[u] = NodeFreedom::Fixed, out.leaders[u] = base;
    }
    return out;
  };
  const auto onto_wall = [&](Vec& p) {  // a probe per thread
    return probe().project(p, nullptr) == Field::Probe::Projected;
  };
  // Two passes. Many cells that fail here, the node optimiser, moving the
  // front's nodes (the tops of the transition cells), brings inside, but the
  // layers taken off for them were never given back. So the first pass lets
  // faces up to kLoopEase degrees beyond the non-orthogonality gate pass; the
  // optimiser then moves the octree mesh's own nodes (which every rebuild
  // keeps) against the true gates; the second pass judges by the true gates
  // and takes layers off where the optimiser did not save the cells. On the
  // benchmark's flange at level 6: 673 cells outside after the first pass,
  // 272 after the optimiser, full-stack coverage 92.2 -> 94.6% (the blade
  // 94.8 -> 96.3%). Easing alone left the rest to be taken out as solid, and
  // the wall up to 7.6 voxels off the STL; 5 degrees gave 94.3%, 12 94.6%.
  // Then the optimiser moves whole columns too (optimise_in_loop), and runs
  // on the first build as well, before any layer comes off: on the flange
  // 2097 cells outside there, 230 after; full stack 94.4 -> 97.6%, the
  // blade 96.3 -> 99.5%. (Between the passes alone: 95.1%.)
  constexpr double kLoopEase = 8;
  // Two sweeps do as well as ten (94.6% on the flange, 98.3% on the demo's
  // blade); most of the optimiser's time there is its setup on the whole mesh.
  constexpr int kInLoopSweeps = 2;
  // On the first build one sweep a phase: two gave 97.55% on the flange
  // against 97.34 (before the tangential steps), for 0.6 s more.
  constexpr int kFirstSweeps = 1;
  QualityGates eased = gates;
  eased.max_non_orthogonality = gates.max_non_orthogonality + kLoopEase;
  // The optimiser on LAYERED as built, against the true gates: the octree
  // mesh's own nodes and the columns move (node_freedom(true)), and
  // the moves are kept in the octree mesh and the columns' surface points,
  // so that every rebuild has them.
  const auto optimise_in_loop = [&](int sweeps) {
    const Freedom free = node_freedom(true);
    NodeOptimisation run = optimise_nodes(layered, free.freedom, onto_wall, gates, sweeps, nullptr, &free.leaders);
    for (std::size_t i = 0; i < info.kept_node_source.size(); ++i) mesh.nodes[info.kept_node_source[i]] = layered.nodes[i];
    for (std::uint32_t v = 0; v < front_nodes; ++v)
      if (free.column_base[v] != kNoColumn) spec.surface[v] = layered.nodes[free.column_base[v]];
    return run;
  };
  NodeOptimisation at_start;  // the optimiser's run on the first build
  // One pass of rounds, each judged by JUDGE_BY; the rounds it ran. With
  // OPTIMISE_FIRST, the optimiser runs on the first round's mesh before it
  // is judged.
  const auto layer_rounds = [&](const QualityGates& judge_by, bool optimise_first) {
    // Per column: it lost a layer in the last round with none of its layer
    // cells failing (for its transition cell, or an octree cell beside it).
    std::vector<std::uint8_t> took_for_cell_above(front_faces, 0);
    for (int round = 0;; ++round) {
      taken_at_steps += strip_failing_steps();
      build_layered_mesh(mesh, removed, front, spec, zones, layered, info);
      if (round == 0 && optimise_first) at_start = optimise_in_loop(kFirstSweeps);
      // After the first round only the columns around those that changed are
      // judged again (most rounds change a few hundred).
      outside_now = judged_layers.empty()
                        ? cells_outside_gates(layered, judge_by)
                        : rejudge_layered_mesh(layered, info, front, node_face_offsets, node_faces, removed, spec.layers,
                                               judged_layers, outside_now, judge_by);
      judged_layers = spec.layers;
      const std::vector<std::uint8_t>& bad = outside_now;
      // A failing column loses a layer, or where one of its layer cells fails,
      // that layer and every layer above it (taking layers off the top never
      // mends a cell below them: on the flange, columns failing at layer 1 lost
      // one layer a round for five rounds before); a kept octree cell that fails
      // takes one off each column under its faces.
      std::vector<std::uint8_t> reduce(front_faces, 0);
      std::vector<int> lowest(front_faces, std::numeric_limits<int>::max());  // per column, its lowest failing layer
      failing_left = 0;
      for (std::size_t c = 0; c < layered.cell_count(); ++c) {
        if (!bad[c]) continue;
        ++failing_left;
        if (info.column[c] >= 0) {
          reduce[info.column[c]] = 1;
          if (info.layer[c] > 0) lowest[info.column[c]] = std::min(lowest[info.column[c]], info.layer[c]);
        }
      }
      if (failing_left > 0)
        for (std::size_t f = 0; f < layered.face_count(); ++f) {
          const std::int64_t a = layered.face_owner[f], b = layered.face_neighbour[f];
          if (b < 0) continue;
          if (bad[a] && info.column[a] < 0 && info.column[b] >= 0) reduce[info.column[b]] = 1;
          if (bad[b] && info.column[b] < 0 && info.column[a] >= 0) reduce[info.column[a]] = 1;
        }
      // One layer at a time at first; after as many rounds as there are
      // layers, a column still failing loses all it has left, which bounds the
      // rounds (each builds and judges the whole mesh). So does a column that
      // lost a layer for a cell above its layers and fails again with its
      // layer cells passing: on the benchmark's flange at level 6 the same
      // 35-40 transition cells failed round after round while their columns
      // went down one layer a round to none. With this rule: 10 rounds instead
      // of 15 there, the same full-stack coverage on the benchmark's and the
      // tests' cases, the tests' flange's and fandisk's meshes and the demo's
      // the same to the byte, at most 0.04 points less wall with a layer.
      bool changed = false;
      for (std::size_t f = 0; f < front_faces; ++f) {
        const bool only_above = lowest[f] == std::numeric_limits<int>::max();
        if (reduce[f] && spec.layers[f] > 0) {
          int take = round < o.layers && !(only_above && took_for_cell_above[f]) ? 1 : spec.layers[f];
          if (lowest[f] <= spec.layers[f]) take = std::max(take, spec.layers[f] - lowest[f] + 1);
          spec.layers[f] -= take, taken_off += std::uint64_t(take), changed = true;
        }
        took_for_cell_above[f] = reduce[f] && only_above;
      }
      if (!changed) return round + 1;
    }
  };
  const int first_rounds = layer_rounds(eased, o.optimise > 0);
  // Between the passes: the true verdict, and the optimiser on it. The
  // optimiser finds that verdict itself, on the geometry it measures anyway
  // (it moves nothing where no cell is outside).
  NodeOptimisation in_loop;  // the optimiser's run between the passes
  if (o.optimise > 0) {
    in_loop = optimise_in_loop(std::min(o.optimise, kInLoopSweeps));
    failing_left = in_loop.outside_before;
    outside_now = std::move(in_loop.outside);
  } else {
    outside_now = cells_outside_gates(layered, gates);
    failing_left = std::uint64_t(std::count(outside_now.begin(), outside_now.end(), std::uint8_t(1)));
  }
  const int second_rounds = failing_left > 0 ? layer_rounds(gates, false) : 0;
  log::debug("layers: the optimiser on the first build (cells outside " + std::to_string(at_start.outside_before) + " -> " +
             std::to_string(at_start.outside_after) + ", " + std::to_string(at_start.moves) + " node moves), " +
             std::to_string(first_rounds) + " rounds with the eased gate, then the optimiser (cells outside " +
             std::to_string(in_loop.outside_before) + " -> " + std::to_string(in_loop.outside_after) + ", " +
             std::to_string(in_loop.moves) + " node moves), then " + std::to_string(second_rounds) + " rounds");
  seconds["layers"] = clock.seconds();
  // The caps of every full stack, bottom up (the face above layer k, k = 1..N),
  // found while each column's cells still follow each other; the heights are
  // measured on them once cells have merged or gone.
  const std::size_t stack = std::size_t(std::max(o.layers, 0));
  std::vector<std::uint64_t> caps(front_faces * stack, kNoWallFace);
  {
    std::vector<std::uint64_t> cap_face(layered.cell_count(), kNoWallFace);  // the face below each cell above layer 1
    for (std::size_t f = 0; f < layered.face_count(); ++f) {
      const std::int64_t a = layered.face_owner[f], b = layered.face_neighbour[f];
      if (b >= 0 && info.column[a] >= 0 && info.column[a] == info.column[b] && info.layer[a] > 0) cap_face[b] = f;
    }
    for (std::size_t f = 0; f < front_faces; ++f) {
      if (spec.layers[f] != o.layers || o.layers == 0 || info.wall_face[f] == kNoWallFace) continue;
      const std::int64_t first_cell = layered.face_owner[info.wall_face[f]];
      for (std::size_t k = 0; k < stack; ++k) caps[f * stack + k] = cap_face[std::size_t(first_cell) + k + 1];
    }
  }

  // ---- Node optimisation and merging on the cells still outside the gates --
  // Nodes of layer cells stay (their heights are what was asked for), and so
  // do nodes on the domain's sides; wall nodes move on the surface. Layer
  // cells keep their shape; the others (octree cells, transition cells,
  // columns without layers) may merge. Twice: a merged cell gives its
  // neighbours' nodes room the first optimisation did not have.
  clock = log::Stopwatch();
  // The cell of the octree mesh each kept octree cell is (the layered mesh
  // lists them first, in order), -1 for column cells.
  std::vector<std::int64_t> octree_source(layered.cell_count(), -1);
  for (std::size_t c = 0, k = 0; c < cells; ++c)
    if (!removed[c]) octree_source[k++] = std::int64_t(c);
  // What each cell and wall face is, after cells went (SURVIVOR: new cell ->
  // old, FACE_TO: old face -> new or -1).
  const auto follow = [&](const std::vector<std::int64_t>& survivor, const std::vector<std::int64_t>& face_to) {
    // A cell of no source (-1: a tetrahedron where cells were taken out) is
    // neither an octree cell nor a column's.
    std::vector<std::int64_t> source;
    for (std::int64_t c : survivor) source.push_back(c < 0 ? -1 : octree_source[std::size_t(c)]);
    octree_source = std::move(source);
    LayeredCells kept;
    kept.first_column_cell = 0;
    for (std::int64_t c : survivor) {
      kept.column.push_back(c < 0 ? -1 : info.column[std::size_t(c)]);
      kept.layer.push_back(c < 0 ? 0 : info.layer[std::size_t(c)]);
      kept.first_column_cell += c >= 0 && info.column[std::size_t(c)] < 0;
    }
    const auto moved = [&](std::uint64_t f) {
      return f == kNoWallFace || face_to[f] < 0 ? kNoWallFace : std::uint64_t(face_to[f]);
    };
    for (std::uint64_t f : info.wall_face) kept.wall_face.push_back(moved(f));
    info = std::move(kept);
    for (std::uint64_t& f : caps) f = moved(f);
  };
  NodeOptimisation optimised;
  CellMerging merging;
  double optimise_seconds = 0, merge_seconds = 0;  // the step's two parts, for the report
  for (int cycle = 0; cycle < 2 && failing_left > 0; ++cycle) {
    log::Stopwatch part_clock;
    if (o.optimise > 0) {
      // The second time round only the cells beside merged ones have moved
      // on: a few sweeps.
      NodeOptimisation n = optimise_nodes(layered, node_freedom(false).freedom, onto_wall, gates,
                                          cycle == 0 ? o.optimise : std::min(o.optimise, 3),
                                          outside_now.empty() ? nullptr : &outside_now);
      outside_now = std::move(n.outside);
      if (cycle == 0) optimised.outside_before = n.outside_before;
      optimised.sweeps += n.sweeps, optimised.moves += n.moves, optimised.patches += n.patches;
      optimised.outside_after = n.outside_after;
      failing_left = n.outside_after;
    }
    optimise_seconds += part_clock.seconds();
    part_clock = log::Stopwatch();
    if (o.merge > 0 && failing_left > 0) {
      std::vector<std::uint8_t> may_merge(layered.cell_count());
      for (std::size_t c = 0; c < layered.cell_count(); ++c) may_merge[c] = info.layer[c] == 0;
      std::vector<std::int64_t> survivor, face_to;
      const CellMerging m = merge_outside_cells(layered, may_merge, gates, o.merge, survivor, face_to,
                                                outside_now.empty() ? nullptr : &outside_now);
      // Merged cells' face lists are in another order now, which can move
      // their centres' last bits: the next step judges afresh.
      outside_now.clear();
      if (cycle == 0) merging.outside_before = m.outside_before;
      merging.rounds += m.rounds, merging.merges += m.merges;
      merging.outside_after = m.outside_after;
      follow(survivor, face_to);
      failing_left = merging.outside_after;
    }
    merge_seconds += part_clock.seconds();
  }
  log::debug("node optimisation: " + std::to_string(optimised.sweeps) + " sweeps, " +
             std::to_string(optimised.moves) + " moves, " + std::to_string(optimised.patches) +
             " patches smoothed; merging: " + std::to_string(merging.merges) + " cells merged; cells outside the gates " +
             std::to_string(optimised.outside_before) + " -> " + std::to_string(failing_left));
  seconds["optimise_and_merge"] = clock.seconds();
  seconds["optimise"] = optimise_seconds;
  seconds["merge"] = merge_seconds;
  clock = log::Stopwatch();
  // What no move or merge saved, where it is thin (in a slot or hole narrower
  // than the layers and three cells, where it tapers out; or a column cell),
  // is taken out as if solid; parts cut off that fail go whole, and specks cut
  // off go even when every cell passes (the step runs on every mesh).
  FilledCells filled;
  CavityFill tetrahedra;  // the room of cells taken out, filled again
  // A cavity of more cells than this is not a slot tapering out, and TetGen
  // takes the time of a mesher for it.
  constexpr std::size_t kMaxCavityCells = 2000;
  std::uint64_t spanning_solid = 0;  // cells with their centre in the fluid that span the body (judge_cells_in_body)
  std::vector<std::uint64_t> filled_per_zone;
  {
    std::vector<std::int64_t> survivor, face_to;
    // Thin: an octree cell with room for the layers and three cells (or
    // far from the wall) is not; columns are. The cells that may be taken
    // out: thin ones, and octree cells at the wall (beside a column, or with
    // a wall face of their own), whose going moves the wall by their size.
    std::vector<std::uint8_t> thin(layered.cell_count(), 1);
    for (std::size_t c = 0; c < layered.cell_count(); ++c)
      if (octree_source[c] >= 0 && std::isinf(room[std::size_t(octree_source[c])])) thin[c] = 0;
    std::vector<std::uint8_t> fillable = thin;
    for (std::size_t f = 0; f < layered.face_count(); ++f) {
      const std::size_t a = std::size_t(layered.face_owner[f]);
      const std::int64_t b = layered.face_neighbour[f];
      if (b < 0) {
        if (on_body(layered.face_zone[f])) fillable[a] = 1;
      } else if (info.column[a] >= 0 || info.column[std::size_t(b)] >= 0) {
        fillable[a] = fillable[std::size_t(b)] = 1;
      }
    }
    // The zone of a cell taken out: its column's, else the surface's nearest
    // to the mean of its faces' nodes (a cell's place, enough to find a zone).
    // Wanted for every mesh: cells inside the gates go too where their
    // walls cross (below).
    std::vector<std::int32_t> zone_of_cell(layered.cell_count(), fallback_zone);
    std::vector<Vec> centre(layered.cell_count(), Vec{0, 0, 0});
    std::vector<double> count(layered.cell_count(), 0);
    for (std::size_t f = 0; f < layered.face_count(); ++f)
      for (std::uint64_t k = layered.face_offsets[f]; k < layered.face_offsets[f + 1]; ++k) {
        const Vec& p = layered.nodes[layered.face_nodes[k]];
        for (const std::int64_t c : {layered.face_owner[f], layered.face_neighbour[f]})
          if (c >= 0) centre[std::size_t(c)] = add(centre[std::size_t(c)], p), count[std::size_t(c)] += 1;
      }
    for (std::size_t c = 0; c < layered.cell_count(); ++c)
      if (count[c] > 0) centre[c] = scaled(centre[c], 1 / count[c]);
    // Cells in the body (their centre more than a voxel inside) or spanning
    // it (judge_cells_in_body). Every cell of a sound mesh lies on the fluid
    // side (wall nodes lie on the surface, cells are convex or nearly), so
    // such a cell is a fault, however good its shape: where a wall thinner
    // than a few cells lies between two surfaces (the blade study's 0.4 mm
    // floor between the passage and the trench, the 0.5 mm wall between the
    // passage and the stream), front nodes of one cell can be projected onto
    // different surfaces, and the cell spans the solid. It goes, as if it
    // were solid, before anything else is taken out.
    std::vector<std::uint8_t> in_solid(layered.cell_count(), 0);
    {
      const double voxel = file.voxel_size();
      const CellFaces faces_of = cell_faces(layered);
      spanning_solid = tbb::parallel_reduce(
          tbb::blocked_range<std::size_t>(0, layered.cell_count(), 4096), std::uint64_t(0),
          [&](const auto& range, std::uint64_t spanning) {
            Field::Probe& p = probe();
            const auto distance = [&](const Vec& x, double& phi) {
              if (!p.known_value(x, phi)) return false;
              phi *= side;
              return true;
            };
            return spanning + judge_cells_in_body(layered, faces_of, centre, voxel, range.begin(), range.end(),
                                                  distance, in_solid);
          },
          std::plus<>());
    }
    if (spanning_solid > 0)
      log::debug(std::to_string(spanning_solid) + " cells span the body: their centre in the fluid, a way to a node through the body into fluid again");
    {
      openvdb::Int32Grid::ConstAccessor zone_access = file.zone->getConstAccessor();
      openvdb::FloatGrid::ConstAccessor phi_access = file.surface->getConstAccessor();
      for (std::size_t c = 0; c < layered.cell_count(); ++c) {
        if (info.column[c] >= 0) {
          zone_of_cell[c] = spec.wall_zone[std::size_t(info.column[c])];
          continue;
        }
        if (!(fillable[c] || in_solid[c]) || count[c] == 0) continue;
        const Vec& s = centre[c];
        const openvdb::Coord ijk = openvdb::Coord::round(file.surface->worldToIndex(openvdb::Vec3d(s[0], s[1], s[2])));
        const std::int32_t z = zone_near_voxel(zone_access, phi_access, ijk);
        if (z >= 0) zone_of_cell[c] = z;
      }
    }
    // At most 1% of the cells: a slot tapering out holds far fewer.
    const std::uint64_t budget = std::max<std::uint64_t>(100, layered.cell_count() / 100);
    const Mesh before_filling = o.no_tetrahedra ? Mesh{} : layered;
    filled = fill_outside_cells(layered, thin, fillable, zone_of_cell, gates, o.fill, budget, survivor, face_to,
                                filled_per_zone, in_solid, true);
    // The room the cells taken out left, tetrahedralised where the result
    // passes (cavity_fill.hpp): the wall is back on the surface there. Not
    // where a cell lay in the body or spanned it: that room is not fluid.
    if (!o.no_tetrahedra && filled.cells + filled.part_cells > 0) {
      const log::Stopwatch tet_clock;
      std::vector<std::uint8_t> may_refill(in_solid.size());
      for (std::size_t c = 0; c < in_solid.size(); ++c) may_refill[c] = !in_solid[c];
      std::size_t tets_begin = 0;
      tetrahedra = fill_cavities_with_tetrahedra(before_filling, layered, survivor, face_to, may_refill, gates,
                                                 kMaxCavityCells, tets_begin);
      // The tetrahedra have no octree level (the "layer" field's 0 is
      // right: not a layer cell).
      for (MeshField& field : layered.fields)
        if (field.name == "level" && field.location == FieldLocation::Cell)
          std::fill(field.values.begin() + std::ptrdiff_t(tets_begin), field.values.end(), -1.0);
      seconds["tetrahedra"] = tet_clock.seconds();
    }
    // The zones given to the new boundary faces join the mesh's table, which
    // stays in the order of the full one.
    {
      std::vector<MeshZone> in_use;
      for (const MeshZone& m : zones) {
        const bool used = std::any_of(layered.zones.begin(), layered.zones.end(), [&](const MeshZone& u) { return u.id == m.id; });
        const bool given = m.id >= 0 && std::size_t(m.id) < filled_per_zone.size() && filled_per_zone[std::size_t(m.id)] > 0;
        if (used || given) in_use.push_back(m);
      }
      layered.zones = std::move(in_use);
    }
    if (filled.cells + filled.part_cells > 0) {
      follow(survivor, face_to);
      log::debug("took out " + std::to_string(filled.cells) + " thin cells outside the gates in " +
                 std::to_string(filled.rounds) + " rounds, and " + std::to_string(filled.parts) +
                 " detached parts of " + std::to_string(filled.part_cells) + " cells");
    }
  }
  // What the filling cut off from the domain goes (drop_sealed_parts says why);
  // the warning names the walls it held.
  DroppedParts sealed;
  {
    std::vector<std::int64_t> survivor, face_to;
    sealed = drop_sealed_parts(layered, body_zone_ids, survivor, face_to);
    if (sealed.parts > 0) follow(survivor, face_to);
  }
  seconds["thin_parts"] = clock.seconds();

  // ---- The judgement, the report, the file --------------------------------
  clock = log::Stopwatch();
  const Assessment assessment = assess(layered, gates, 5);
  const FaceGeometry& judged = assessment.faces;
  // Coverage per wall zone: the share of surface area under full and partial stacks.
  struct Coverage {
    double area = 0, full = 0, all_layers = 0, some = 0;
    // The wall area without the full stack, by the first reason that holds:
    // the column stands at a node joined on a sharp edge (such nodes carry no
    // layers), the gap above it holds fewer layers or only at a slower
    // growth, or the gates took layers off; and the wall that cells taken
    // out as solid left, where no column stands.
    double at_sharp_edges = 0, in_narrow_gaps = 0, for_quality = 0, taken_out_as_solid = 0, in_tetrahedra = 0;
  };
  std::map<std::int32_t, Coverage> coverage;
  Coverage all;
  double squeezed_under_coarser = 0;
  for (std::size_t f = 0; f < front_faces; ++f) {
    const double a = info.wall_face[f] == kNoWallFace ? 0.0 : norm(judged.area[info.wall_face[f]]);
    Coverage& c = coverage[spec.wall_zone[f]];
    c.area += a, all.area += a;
    if (spec.layers[f] == o.layers && o.layers > 0) {
      c.all_layers += a, all.all_layers += a;
      if (!slower_column[f]) c.full += a, all.full += a;
    }
    if (spec.layers[f] > 0) c.some += a, all.some += a;
    if (spec.layers[f] == o.layers && !slower_column[f]) continue;
    double Coverage::*reason = at_joined_node[f]                                  ? &Coverage::at_sharp_edges
                               : planned_layers[f] < o.layers || slower_column[f] ? &Coverage::in_narrow_gaps
                                                                                  : &Coverage::for_quality;
    c.*reason += a, all.*reason += a;
    // A column squeezed under a kept cell coarser than the wall there (its
    // front face a part of the cell's side): no gap, but the surface level
    // ending right at the wall (octmesh --surface-cells).
    if (reason == &Coverage::in_narrow_gaps) {
      const std::uint64_t g = front.mesh_face[f], b = mesh.face_offsets[g];
      const double side_area = norm(loop_area(mesh.face_offsets[g + 1] - b,
                                              [&](std::uint64_t k) -> const Vec& { return mesh.nodes[mesh.face_nodes[b + k]]; }));
      if (std::sqrt(side_area) < 0.75 * edge[std::size_t(front.kept_cell[f])]) squeezed_under_coarser += a;
    }
  }
  // The wall without a column: where cells were taken out as solid (a
  // column's first cell among them, or an octree cell above), the faces of
  // the cells beside them are the wall now. They carry no layers, and they
  // count in the wall area, or the shares would leave them out. How far off
  // the surface that wall lies is measured, not assumed: a cell taken out
  // can be a sliver reaching a millimetre into the fluid, or an 8-voxel
  // octree cell (the benchmark's flange and blade at level 7: 6.3 and 11.5
  // voxels), and the user needs to know where to refine.
  struct OffTheSurface {
    double distance = 0;           // |phi| at the farthest node, in world units
    Vec at{0, 0, 0};               // that node, or the first beyond the band
    bool beyond_the_band = false;  // some node lies beyond the field's band: farther than DISTANCE
  } off_surface;
  Vec farthest_known{0, 0, 0};
  {
    Field::Probe& p = probe();
    std::vector<std::uint8_t> under_column(layered.face_count(), 0);
    for (std::size_t f = 0; f < front_faces; ++f)
      if (info.wall_face[f] != kNoWallFace) under_column[info.wall_face[f]] = 1;
    for (std::size_t g = 0; g < layered.face_count(); ++g) {
      if (layered.face_neighbour[g] >= 0 || under_column[g] || !on_body(layered.face_zone[g])) continue;
      const double a = norm(judged.area[g]);
      Coverage& c = coverage[layered.face_zone[g]];
      c.area += a, all.area += a;
      // A tetrahedron's (no octree cell, no column's): the room of cells
      // taken out, filled again.
      const std::size_t owner = std::size_t(layered.face_owner[g]);
      double Coverage::*reason = octree_source[owner] < 0 && info.column[owner] < 0 ? &Coverage::in_tetrahedra
                                                                                    : &Coverage::taken_out_as_solid;
      c.*reason += a, all.*reason += a;
      for (std::uint64_t k = layered.face_offsets[g]; k < layered.face_offsets[g + 1]; ++k) {
        const Vec& x = layered.nodes[layered.face_nodes[k]];
        double phi;
        if (!p.known_value(x, phi)) {
          if (!off_surface.beyond_the_band) off_surface.beyond_the_band = true, off_surface.at = x;
        } else if (std::fabs(phi) > off_surface.distance) {
          off_surface.distance = std::fabs(phi), farthest_known = x;
        }
      }
    }
  }
  // "up to 0.00133093 (8.73322 voxels) off the surface, at (x, y, z)"; where
  // a node lies beyond the widened band, "more than" what the band surely
  // reaches: it holds every voxel within about band + dilation - 1 voxels of
  // the surface, and a point is known where its cube of eight voxels is, so
  // such a node lies more than band + dilation - 3 voxels away.
  if (off_surface.beyond_the_band)
    off_surface.distance = std::max(off_surface.distance, (band + dilation - 3) * voxel);
  else
    off_surface.at = farthest_known;
  const auto off_surface_text = [&] {
    return std::string(off_surface.beyond_the_band ? "more than " : "up to ") + shown_number(off_surface.distance) + " (" +
           shown_number(off_surface.distance / voxel) + " voxels) off the surface, " +
           (off_surface.beyond_the_band ? "near " : "at ") + shown_point(off_surface.at);
  };
  const auto percent = [](double part, double whole) { return whole > 0 ? 100 * part / whole : 0.0; };
  const auto zone_name = [&](std::int32_t id) {
    for (const MeshZone& z : layered.zones)
      if (z.id == id) return z.name;
    return std::to_string(id);
  };
  const auto without_full_stack = [&](const Coverage& c) {
    return Report{{"at_sharp_edges", percent(c.at_sharp_edges, c.area)},
                  {"in_narrow_gaps", percent(c.in_narrow_gaps, c.area)},
                  {"for_quality", percent(c.for_quality, c.area)},
                  {"taken_out_as_solid", percent(c.taken_out_as_solid, c.area)},
                  {"in_tetrahedra", percent(c.in_tetrahedra, c.area)}};
  };
  Report coverage_report = Report::object();
  for (const auto& [id, c] : coverage)
    coverage_report[zone_name(id)] = {{"wall_area", c.area},
                                      {"full_stack_percent", percent(c.full, c.area)},
                                      {"all_layers_percent", percent(c.all_layers, c.area)},
                                      {"some_layers_percent", percent(c.some, c.area)},
                                      {"without_full_stack_percent", without_full_stack(c)}};
  // Heights as built, measured on the mesh: the distance along the wall
  // face's normal between the centres of consecutive caps of full stacks.
  // The first height is measured apart on the columns with all layers that
  // grow more slowly in gaps: they keep it (it sets y+).
  std::vector<double> measured(std::size_t(o.layers), 0.0);
  double first_slower = 0;
  std::uint64_t full_columns = 0, slower_columns = 0;
  {
    for (std::size_t f = 0; f < front_faces; ++f) {
      if (spec.layers[f] != o.layers || o.layers == 0 || info.wall_face[f] == kNoWallFace) continue;
      // A column with a cell taken out (fill_outside_cells) has a cap missing.
      if (std::any_of(caps.begin() + std::ptrdiff_t(f * stack), caps.begin() + std::ptrdiff_t((f + 1) * stack),
                      [](std::uint64_t cap) { return cap == kNoWallFace; }))
        continue;
      const std::uint64_t wall = info.wall_face[f];
      const Vec n = judged.area[wall];
      const double area = norm(n);
      // Layer k's height: from the face below it to its cap, along the wall
      // face's normal (which points into the body).
      const auto height = [&](std::size_t k) {
        const Vec& below = k == 0 ? judged.centre[wall] : judged.centre[caps[f * stack + k - 1]];
        return -dot(add(judged.centre[caps[f * stack + k]], below, -1), n) / area;
      };
      if (slower_column[f]) {
        ++slower_columns;
        first_slower += height(0);
        continue;
      }
      ++full_columns;
      for (std::size_t k = 0; k < stack; ++k) measured[k] += height(k);
    }
    for (double& m : measured) m = full_columns ? m / double(full_columns) : 0.0;
    if (slower_columns) first_slower /= double(slower_columns);
  }
  Report heights_report = Report::array();
  for (int k = 0; k < o.layers; ++k)
    heights_report.push_back({{"layer", k + 1}, {"requested", heights[k + 1] - heights[k]}, {"measured_mean", measured[k]}});
  std::map<std::string, std::uint64_t> by_type;
  for (CellType t : layered.cell_type) {
    const char* name = t == CellType::Hex ? "hex" : t == CellType::Prism ? "prism" : t == CellType::Pyramid ? "pyramid"
                       : t == CellType::Tet ? "tet" : "polyhedron";
    ++by_type[name];
  }
  // How far the wall nodes are from phi = 0, in voxels: the original field
  // sampled at every node of a wall face of the result.
  double wall_offset_voxels = 0;
  {
    std::vector<std::uint8_t> wall_node(layered.nodes.size(), 0);
    for (std::size_t f = 0; f < front_faces; ++f) {
      if (info.wall_face[f] == kNoWallFace) continue;
      for (std::uint64_t k = layered.face_offsets[info.wall_face[f]]; k < layered.face_offsets[info.wall_face[f] + 1]; ++k)
        wall_node[layered.face_nodes[k]] = 1;
    }
    const Field unwidened(file.surface, side);
    Field::Probe sample(unwidened);
    for (std::size_t v = 0; v < layered.nodes.size(); ++v)
      if (wall_node[v]) wall_offset_voxels = std::max(wall_offset_voxels, std::fabs(sample.value(layered.nodes[v])) / voxel);
  }
  std::uint64_t layer_cells = 0;
  for (int l : info.layer) layer_cells += l > 0;

  r["cells"] = layered.cell_count();
  r["faces"] = layered.face_count();
  r["nodes"] = layered.nodes.size();
  r["cells_by_type"] = by_type;
  r["layer_cells"] = layer_cells;
  r["octree_cells_kept"] = info.first_column_cell;
  r["removed_cells"] = {{"cut", cut_cells}, {"near_wall", near_cells}, {"wrapped", wrapped}, {"front_repairs", repaired}};
  r["cells_kept_to_join_parts"] = kept_to_join;
  r["kept_in_narrow_gaps"] = narrow_cells;
  // Of the wall: columns squeezed under cells coarser than the wall there.
  r["squeezed_under_coarser_cells_percent"] = 100 * squeezed_under_coarser / std::max(all.area, 1e-300);
  r["front"] = {{"faces", front_faces}, {"nodes", front_nodes}};
  r["layers_requested"] = o.layers;
  r["first_height"] = {{"requested", first},
                       {"measured_mean", o.layers > 0 ? measured[0] : 0.0},
                       {"measured_mean_slower_growth", first_slower}};
  if (o.yplus > 0) r["yplus"] = {{"target", o.yplus}, {"reynolds", reynolds}, {"ref_length", o.ref_length}};
  r["growth"] = o.growth;
  r["total_thickness"] = thickness;
  r["layer_heights"] = heights_report;
  // The wall the mesh has against the surface the field holds: features
  // thinner than the cells (holes, slots) have no fluid cells, hence no wall.
  double surface_area = 0;
  tbb::task_arena(1).execute([&] { surface_area = openvdb::tools::levelSetArea(*file.surface); });
  r["surface_area"] = surface_area;
  r["wall_area_share_percent"] = percent(all.area, surface_area);
  r["coverage"] = {{"wall_area", all.area},
                   {"full_stack_percent", percent(all.full, all.area)},
                   {"all_layers_percent", percent(all.all_layers, all.area)},
                   {"some_layers_percent", percent(all.some, all.area)},
                   {"without_full_stack_percent", without_full_stack(all)},
                   {"by_zone", coverage_report}};
  r["front_nodes_moved_off_the_wall_in_gaps"] = pushed_nodes;
  r["columns"] = {{"limited_by_gap", limited_by_gap}, {"growth_reduced_in_gaps", growth_reduced},
                  {"layers_taken_off_for_quality", taken_off + taken_at_steps},
                  {"layers_taken_off_at_estimated_steps", taken_at_steps},
                  {"quality_iterations", first_rounds + second_rounds},
                  {"rounds_eased", first_rounds},
                  {"rounds_after_optimising", second_rounds},
                  {"optimised_first", {{"cells_outside_before", at_start.outside_before},
                                       {"cells_outside_after", at_start.outside_after},
                                       {"moves", at_start.moves}}},
                  {"optimised_between", {{"cells_outside_before", in_loop.outside_before},
                                         {"cells_outside_after", in_loop.outside_after},
                                         {"moves", in_loop.moves}}}};
  r["node_optimisation"] = {{"sweeps", optimised.sweeps},
                            {"moves", optimised.moves},
                            {"patches_smoothed", optimised.patches},
                            {"cells_outside_before", optimised.outside_before},
                            {"cells_outside_after", optimised.outside_after}};
  {
    Report by_zone = Report::object();
    for (std::size_t z = 0; z < filled_per_zone.size(); ++z)
      if (filled_per_zone[z]) by_zone[zone_name(std::int32_t(z))] = filled_per_zone[z];
    r["thin_cells_filled"] = {{"rounds", filled.rounds}, {"cells", filled.cells}, {"by_zone", by_zone},
                              {"in_solid", filled.in_solid}, {"spanning_the_body", spanning_solid},
                              {"walls_crossing", filled.crossing},
                              {"gave_up_after", filled.gave_up_after},
                              // The wall the cells taken out (and dropped
                              // parts) leave, where no column stands: its
                              // node farthest from the surface.
                              {"wall_left_off_the_surface",
                               {{"distance", off_surface.distance},
                                {"voxels", off_surface.distance / voxel},
                                {"at", off_surface.at},
                                {"beyond_the_band", off_surface.beyond_the_band}}},
                              {"room_filled_with_tetrahedra",
                               {{"cavities", tetrahedra.cavities},
                                {"filled", tetrahedra.filled},
                                {"cells_replaced", tetrahedra.cells},
                                {"tetrahedra", tetrahedra.tets},
                                {"not_filled",
                                 {{"in_the_body", tetrahedra.not_refillable},
                                  {"too_large", tetrahedra.too_large},
                                  {"not_joined", tetrahedra.not_joined},
                                  {"surface_crossing_itself", tetrahedra.surface_crossing},
                                  {"tetgen_failed", tetrahedra.tetgen_failed},
                                  {"outside_gates", tetrahedra.outside_gates},
                                  {"walls_crossing", tetrahedra.walls_crossing}}}}}};
  }
  r["detached_parts_dropped"] = {{"parts", filled.parts}, {"cells", filled.part_cells}};
  {
    Report walls = Report::object();
    for (const auto& [zone, faces] : sealed.boundary_faces_by_zone) walls[zone_name(zone)] = faces;
    r["sealed_parts_dropped"] = {{"parts", sealed.parts}, {"cells", sealed.cells}, {"wall_faces_by_zone", walls}};
  }
  r["cell_merging"] = {{"rounds", merging.rounds},
                       {"cells_merged", merging.merges},
                       {"cells_outside_before", merging.outside_before},
                       {"cells_outside_after", merging.outside_after}};
  r["field_band_dilated_voxels"] = dilation;
  r["wall_nodes_joined_on_edges"] = joined_nodes;
  r["wall_nodes_moved_onto_creases"] = crease_nodes;
  r["wall_node_moves_after_creases"] = edge_relaxed;
  r["field_band_widenings"] = widenings;
  r["wall_faces_folded"] = {{"after_projection", folded_first}, {"after_untangling", folded_left}};
  r["wall_face_pairs_crossing"] = {{"before_parting", crossing_loops_first}, {"after_parting", crossing_loops_left}};
  r["untangling"] = {{"wall_nodes_moved", untangled_nodes}, {"wall_nodes_moved_all_the_way_back", untangled_back}};
  r["wall_nodes_max_phi_voxels"] = wall_offset_voxels;
  r["wall_faces_without_zone"] = zone_misses;
  r["quality"] = assessment_report(layered, assessment);
  // Whether the boundary passes through itself (meshcheck --self-intersection):
  // no gate of a cell sees it, and a user should not have to ask.
  log::Stopwatch crossing_clock;
  const BoundaryCrossings crossings = boundary_crossings(layered, 1);
  seconds["self_intersection"] = crossing_clock.seconds();
  {
    Report first = Report::array();
    for (const BoundaryCrossings::Pair& p : crossings.first) first.push_back({{"faces", {p.a, p.b}}, {"at", p.at}});
    r["self_intersection"] = {{"crossing_face_pairs", crossings.face_pairs}, {"first", first}};
  }
  // Where the cells outside the gates are: by the wall zone of their column
  // (octree cells apart), so a user sees which surface the mesh cannot follow.
  std::map<std::string, std::uint64_t> where;
  {
    const std::vector<std::uint8_t> bad = cells_outside_gates(layered, judged, assessment.cells, assessment.cell_faces, gates);
    for (std::size_t c = 0; c < layered.cell_count(); ++c)
      if (bad[c]) ++where[info.column[c] >= 0 ? zone_name(spec.wall_zone[info.column[c]]) : std::string("(octree cells)")];
    r["failing_cells_by_zone"] = where;
    // The same cells as a field (1 outside, 0 inside), so they can be found in
    // a slice (meshslice --colour outside_gates) or in ParaView.
    MeshField outside{"outside_gates", FieldLocation::Cell, 1, std::vector<double>(bad.begin(), bad.end())};
    layered.fields.push_back(std::move(outside));
  }

  layered.provenance = provenance.to_json();
  write_lmsh(layered, out.stream());
  out.commit();
  seconds["write"] = clock.seconds();
  seconds["total"] = total_clock.seconds();
  r["seconds"] = seconds;

  // The summary: on stdout, unless the mesh is going there.
  std::ostream& table = o.output == "-" ? std::cerr : std::cout;
  if (log::level() != log::Level::Quiet) {
    table << "layermesh: " << layered.cell_count() << " cells (" << layer_cells << " in layers), "
          << layered.face_count() << " faces, " << layered.nodes.size() << " nodes\n";
    table << "  layers " << o.layers << ", first height " << shown_number(first) << " (measured "
          << shown_number(o.layers > 0 ? measured[0] : 0.0) << "), growth " << shown_number(o.growth)
          << ", total " << shown_number(thickness) << "\n";
    table << "  wall area " << shown_number(all.area) << " (" << shown_number(percent(all.area, surface_area))
          << "% of the field's surface)\n";
    table << "  coverage: " << shown_number(percent(all.full, all.area)) << "% of the wall area with the full stack, "
          << shown_number(percent(all.all_layers, all.area)) << "% with all " << o.layers
          << " layers (growth slower in narrow gaps), " << shown_number(percent(all.some, all.area))
          << "% with at least one\n";
    table << "  without the full stack: " << shown_number(percent(all.at_sharp_edges, all.area))
          << "% at sharp edges (nodes joined there carry no layers), "
          << shown_number(percent(all.in_narrow_gaps, all.area)) << "% in narrow gaps, "
          << shown_number(percent(all.for_quality, all.area)) << "% taken off for the gates, "
          << shown_number(percent(all.taken_out_as_solid, all.area)) << "% where cells were taken out as solid, "
          << shown_number(percent(all.in_tetrahedra, all.area)) << "% on tetrahedra where they were\n";
    for (const auto& [id, c] : coverage)
      table << "    " << zone_name(id) << ": " << shown_number(percent(c.full, c.area)) << "% full, "
            << shown_number(percent(c.all_layers, c.area)) << "% all layers, " << shown_number(percent(c.some, c.area))
            << "% some\n";
    for (const GateResult& g : assessment.gates)
      table << "  " << (g.failing == 0 ? "pass" : "FAIL") << "  " << g.name << ": worst " << shown_number(g.worst)
            << (g.failing ? ", " + std::to_string(g.failing) + " failing" : std::string()) << "\n";
    if (filled.cells > 0) {
      table << "  thin cells outside the gates or with crossing walls taken out as solid: " << filled.cells << " (";
      bool first_zone = true;
      for (std::size_t z = 0; z < filled_per_zone.size(); ++z)
        if (filled_per_zone[z]) {
          table << (first_zone ? "" : ", ") << zone_name(std::int32_t(z)) << " " << filled_per_zone[z];
          first_zone = false;
        }
      table << ")";
      if (filled.in_solid > 0) table << ", of them " << filled.in_solid << " lying in the body (centre over a voxel inside) or spanning it (a way from the centre to a node through it)";
      if (filled.crossing > 0) table << ", " << filled.crossing << " inside the gates but with a wall through another wall";
      table << "; the wall they leave is " << off_surface_text() << "\n";
      if (tetrahedra.cavities > 0)
        table << "  their room filled again with tetrahedra (TetGen): " << tetrahedra.filled << " of "
              << tetrahedra.cavities << " cavities, " << tetrahedra.cells << " cells replaced by " << tetrahedra.tets
              << " tetrahedra\n";
    }
    if (!where.empty()) {
      table << "  cells outside the gates, by the wall zone of their column:";
      for (const auto& [zone, count] : where) table << " " << zone << " " << count;
      table << "\n";
    }
    table.flush();
  }
  if (percent(all.area, surface_area) < 98)
    log::warning("the mesh's wall is " + shown_number(percent(all.area, surface_area)) +
                 "% of the field's surface area: features thinner than the cells (holes, slots) have no cells and "
                 "are missing; refine them (octmesh --gap-cells, --region, --level)");
  if (percent(squeezed_under_coarser, all.area) >= 1)
    log::warning(shown_number(percent(squeezed_under_coarser, all.area)) +
                 "% of the wall has fewer or thinner layers under cells coarser than the wall's, which lie within the "
                 "layers' reach of it (the surface level ends at the wall): give octmesh --surface-cells 2 so that "
                 "it reaches past the layers");
  if (filled.gave_up_after > 0)
    log::warning(std::to_string(filled.gave_up_after) + " thin cells outside the gates or with crossing walls would "
                 "have had to be taken out, more than 1% of the mesh: the gates do not suit this mesh, so none were "
                 "(look at the quality floor, or refine where the cells fail or the walls cross)");
  if (sealed.parts > 0) {
    std::string walls;
    for (const auto& [zone, faces] : sealed.boundary_faces_by_zone) walls += (walls.empty() ? "" : ", ") + zone_name(zone);
    log::warning(std::to_string(sealed.cells) + " cells in " + std::to_string(sealed.parts) +
                 (sealed.parts == 1 ? " part" : " parts") + " sealed off from the domain's sides by the cells "
                 "taken out (their walls: " + walls + ") were dropped: what joined them to the rest is narrower "
                 "than the cells; refine it (octmesh --level ZONE=N) to keep them");
  }
  if (filled.crossing > 0)
    log::warning(std::to_string(filled.crossing) + " cells whose walls crossed other walls were taken out as solid "
                 "(the first near " + shown_point(filled.first_crossing_at) + "), so that the mesh does not overlap "
                 "itself: the wall where cells were taken out is " + off_surface_text() + "; refine there "
                 "(octmesh --region, --level) to keep that fluid");
  if (crossings.face_pairs > 0)
    log::warning("the mesh's boundary passes through itself at " + std::to_string(crossings.face_pairs) +
                 " pairs of faces that share no node (the first near " + shown_point(crossings.first.front().at) +
                 "): folds along sharp edges or where cells were taken out, which no cell's gate sees; "
                 "meshcheck --self-intersection lists them");
  if (zone_misses > 0)
    log::warning(std::to_string(zone_misses) + " wall faces found no zone in the field and were given '" +
                 zone_name(fallback_zone) + "'");
  bool failed = false;
  if (!assessment.passed()) {
    std::string places;
    for (const auto& [zone, count] : where) places += (places.empty() ? "" : ", ") + zone + " " + std::to_string(count);
    std::uint64_t outside = 0;
    for (const auto& [zone, count] : where) outside += count;
    log::warning("the layered mesh fails a quality gate: " + std::to_string(outside) +
                 " cells outside after taking layers off, moving nodes and merging cells (" + places + ")" +
                 (narrow_cells > 0 ? "; " + std::to_string(narrow_cells) +
                                         " cells stand in gaps narrower than the layers and three cells, which "
                                         "usually fail: refine them (octmesh --gap-cells, --region) or give fewer "
                                         "or thinner layers"
                                   : std::string()));
    failed = true;
  }
  if (o.min_coverage > 0 && percent(all.full, all.area) < o.min_coverage) {
    log::warning("coverage " + shown_number(percent(all.full, all.area)) + "% of the wall area with all layers is below --min-coverage " +
                 shown_number(o.min_coverage) + "%");
    failed = true;
  }
  return failed ? int(ExitCode::CheckFailed) : 0;
}

}  // namespace lm
