#include "tools/stl2sdf/stl2sdf.hpp"

#include <openvdb/tools/LevelSetMeasure.h>

#include <algorithm>
#include <cmath>

#include "formats/surface.hpp"
#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/version.hpp"
#include "tools/stl2sdf/check_input.hpp"
#include "tools/stl2sdf/mesh_to_sdf.hpp"

namespace lm {
namespace {

}  // namespace

void declare_stl2sdf_options(Tool& tool, Stl2SdfOptions& o) {
  tool.positionals("SURFACE", o.surfaces,
                   "Input surfaces as PATH[:ZONE[:BCTYPE]] (STL or OBJ, optionally .gz; '-' is stdin). "
                   "Without ZONE, STL solid names and OBJ groups name the zones, else the file name does",
                   1);
  tool.option("-o,--output", o.output, "Output .vdb ('-' is stdout)", "path");
  tool.option("--voxel", o.voxel, "Voxel size; 0 derives it from --resolution", "world units");
  tool.option("--resolution", o.resolution, "Voxels across the largest extent of the input", "voxels");
  tool.option("--band", o.band, "Half width of the narrow band on each side of the surface", "voxels");
  tool.flag("--check-input", o.check_input,
            "Diagnose the input: open and non-manifold edges, duplicate and degenerate triangles, "
            "self-intersecting pairs (into the report and on stderr)");
  tool.flag("--measure", o.measure, "Add the enclosed volume and the surface area to the report");
}

int run_stl2sdf(const Stl2SdfOptions& o, RunContext& ctx) {
  if (o.surfaces.empty()) throw UsageError("no input surface; give at least one STL or OBJ file");
  if (o.voxel < 0 || !std::isfinite(o.voxel)) throw UsageError("--voxel must be a positive number");
  if (o.voxel == 0 && o.resolution < 2)
    throw UsageError("--resolution must be at least 2 voxels across");
  if (!(o.band >= 1) || o.band > 64) throw UsageError("--band must be between 1 and 64 voxels");
  if (std::count(o.surfaces.begin(), o.surfaces.end(), std::string("-")) > 1)
    throw UsageError("stdin ('-') can be given only once");
  // Refuse early, before minutes of work, to write binary to a terminal.
  AtomicOutput out(o.output, true);

  log::Stopwatch clock;
  Provenance provenance = run_provenance(ctx);

  // Read every input into one triangle soup; zone ids index one zone table.
  Surface all;
  std::vector<std::int32_t> triangle_zone_id;
  ZoneTable zones;
  std::vector<CheckInputReport> checks;
  for (const auto& spec_text : o.surfaces) {
    const SurfaceSpec spec = parse_surface_spec(spec_text);
    const std::string bytes = read_input_bytes(spec.path);
    provenance.add_input(spec.path, bytes);
    SurfaceReadOptions ro;
    ro.default_zone = zone_name_from_path(spec.path);
    const Surface s = read_surface_from_bytes(bytes, display_name(spec.path), ro);
    if (o.check_input) {
      checks.push_back(check_input(s, display_name(spec.path)));
      log::info(checks.back().summary());
    }

    std::vector<std::int32_t> zone_of_local(s.zone_names.size());
    for (std::size_t z = 0; z < s.zone_names.size(); ++z)
      zone_of_local[z] = zones.add(spec.zone.empty() ? sanitized_zone_name(s.zone_names[z]) : spec.zone,
                                   spec.bc_type);
    const auto base = static_cast<std::uint32_t>(all.vertices.size());
    all.vertices.reserve(all.vertices.size() + s.vertices.size());
    all.triangles.reserve(all.triangles.size() + s.triangles.size());
    triangle_zone_id.reserve(triangle_zone_id.size() + s.triangles.size());
    all.vertices.insert(all.vertices.end(), s.vertices.begin(), s.vertices.end());
    for (std::size_t t = 0; t < s.triangles.size(); ++t) {
      const auto& tri = s.triangles[t];
      all.triangles.push_back({tri[0] + base, tri[1] + base, tri[2] + base});
      triangle_zone_id.push_back(zone_of_local[s.triangle_zone[t]]);
    }
    log::debug(display_name(spec.path) + ": " + std::to_string(s.triangles.size()) +
               " triangles, " + std::to_string(s.zone_names.size()) + " zone(s)");
  }
  const double seconds_read = clock.seconds();

  double voxel = o.voxel;
  if (voxel == 0) {
    double extent = 0;
    const auto lo = all.bbox_min(), hi = all.bbox_max();
    for (int a = 0; a < 3; ++a) extent = std::max(extent, hi[a] - lo[a]);
    if (!(extent > 0)) throw BadInputError("the input surfaces have no extent (all vertices coincide)");
    voxel = extent / o.resolution;
  }

  MeshToSdfStats stats;
  SdfFile file = mesh_to_sdf(all, triangle_zone_id, {voxel, o.band}, &stats);
  file.zones = zones;
  file.provenance = provenance;

  auto& r = ctx.report;
  r["inputs"] = Report::array();
  for (const auto& in : provenance.inputs) r["inputs"].push_back({{"path", in.path}, {"sha256", in.sha256}});
  r["triangles"] = all.triangles.size();
  r["zones"] = Report::parse(zones.to_json());
  r["voxel_size"] = voxel;
  r["band_voxels"] = o.band;
  r["active_voxels"] = stats.active_voxels;
  r["distance_evaluations"] = stats.distance_evaluations;
  // Memory the result and the input take while the tool runs: the yardstick of
  // the peak-memory target (bench/stl2sdf_vs_vdb_tool.py).
  r["grid_bytes"] = file.surface->memUsage() + file.zone->memUsage();
  r["input_bytes"] = all.vertices.size() * sizeof(all.vertices[0]) +
                     all.triangles.size() * (sizeof(all.triangles[0]) + sizeof(std::int32_t));
  r["sign"] = {{"components", stats.sign.components},
               {"non_orientable_components", stats.sign.non_orientable_pieces},
               {"bodies", stats.sign.bodies},
               {"nested_shell_pairs", stats.sign.nested_pairs},
               {"crossings", stats.sign.crossings},
               {"lines", {stats.sign.lines[0], stats.sign.lines[1], stats.sign.lines[2]}},
               {"abstaining_lines",
                {stats.sign.abstaining_lines[0], stats.sign.abstaining_lines[1],
                 stats.sign.abstaining_lines[2]}},
               {"contested_voxels", stats.contested_voxels},
               {"undecided_voxels", stats.undecided_voxels},
               {"propagated_voxels", stats.propagated_voxels},
               {"defaulted_voxels", stats.defaulted_voxels}};
  r["fin_voxels"] = stats.fin_voxels;
  r["fin_voxels_beyond_band"] = stats.fin_voxels_beyond_band;
  if (o.check_input) {
    r["check_input"] = Report::array();
    for (const auto& c : checks) r["check_input"].push_back(Report::parse(c.to_json()));
  }
  if (o.measure) {
    openvdb::tools::LevelSetMeasure<openvdb::FloatGrid> measure(*file.surface);
    r["volume"] = measure.volume(true);
    r["area"] = measure.area(true);
  }
  const std::uint64_t abstained = stats.sign.abstaining_lines[0] + stats.sign.abstaining_lines[1] +
                                  stats.sign.abstaining_lines[2];
  if (abstained > 0)
    log::info(std::to_string(abstained) + " grid lines pass through holes or gaps of the surface "
              "and were not used for the sign; " + std::to_string(stats.undecided_voxels) +
              " voxels were signed from their neighbours");

  if (stats.fin_voxels > 0)
    log::warning(std::to_string(stats.fin_voxels) + " band voxels, the first near " +
                 shown_point(stats.first_fin_voxel) +
                 ", were nearest to surface that has the outside (or the inside) on both faces, such as a cap "
                 "triangulated over a concave section or a stray sheet; they take their distance from the surface "
                 "that bounds the solid, so the field crosses zero only there (check the input with --check-input)");
  log::Stopwatch write_clock;
  write_sdf(file, out.stream());
  out.commit();
  r["seconds"] = {{"read", seconds_read},
                  {"distance", stats.seconds_distance},
                  {"sign", stats.seconds_sign},
                  {"zones", stats.seconds_zones},
                  {"write", write_clock.seconds()}};
  log::info("wrote " + display_name(o.output == "-" ? std::string("<stdout>") : o.output) + ": " +
            std::to_string(stats.active_voxels) + " band voxels of size " + std::to_string(voxel) +
            ", " + std::to_string(zones.zones().size()) + " zone(s)");
  return 0;
}

}  // namespace lm
