#include "tools/sdfedit/sdfedit.hpp"

#include <openvdb/tools/LevelSetMeasure.h>

#include <future>

#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/version.hpp"
#include "tools/sdfedit/edit_grid.hpp"

namespace lm {

void declare_sdfedit_options(Tool& tool, SdfeditOptions& o) {
  tool.positionals("IN", o.inputs, "Input .vdb (levelmesh distance field); none or '-' is stdin");
  tool.option("-o,--output", o.output, "Output .vdb ('-' is stdout)", "path");
  tool.ordered("--union", o.events, "tool spec", "Add the tool's solid: min(phi, tool) [TOOL [pattern PATTERN]]");
  tool.ordered("--subtract", o.events, "tool spec", "Cut the tool's solid away: max(phi, -tool)");
  tool.ordered("--intersect", o.events, "tool spec", "Keep only what is inside the tool: max(phi, tool)");
  tool.ordered("--offset", o.events, "world units", "Grow the solid by D (negative shrinks); --offset=-D for negative values");
  tool.ordered("--smooth", o.events, "steps", "N steps of mean-curvature flow, then rebuild");
  tool.ordered("--rebuild", o.events, "", "Restore a unit gradient (an exact distance) through the band");
  tool.ordered("--script", o.events, "path", "Run the operations in FILE, one per line ('#' comments)");
  tool.flag("--measure", o.measure,
            "Add the enclosed volume, surface area and eikonal error (mean of abs(norm(grad phi) - 1) over the band) to the report");
}

std::vector<EditOperation> sdfedit_operations(const SdfeditOptions& o) {
  std::vector<EditOperation> ops;
  for (const auto& [name, value] : o.events) {
    if (name == "script") {
      const std::string text = read_input_bytes(value);
      for (auto& op : parse_script(text, display_name(value))) ops.push_back(std::move(op));
    } else {
      ops.push_back(parse_operation(name, value, "--" + name));
    }
  }
  return ops;
}

int run_sdfedit(const SdfeditOptions& o, RunContext& ctx) {
  if (o.inputs.size() > 1)
    throw UsageError("sdfedit edits one field; give one input .vdb (got " + std::to_string(o.inputs.size()) + ")");
  const std::string input = o.inputs.empty() ? "-" : o.inputs.front();
  for (const auto& [name, value] : o.events)
    if (name == "script" && value == "-" && input == "-")
      throw UsageError("stdin cannot carry both the field and the script; give the field as a file");
  const std::vector<EditOperation> ops = sdfedit_operations(o);
  AtomicOutput out(o.output, true);

  log::Stopwatch clock;
  const std::string bytes = read_input_bytes(input);
  // The input's SHA-256 (for provenance) is computed while OpenVDB parses the field.
  auto digest = std::async(std::launch::async, [&] {
    Provenance p;
    p.add_input(input, bytes);
    return p.inputs.front();
  });
  SdfFile file = read_sdf_bytes(bytes, display_name(input));
  Provenance provenance = run_provenance(ctx);
  provenance.inputs.push_back(digest.get());
  provenance.history = file.provenance.history;
  provenance.history.push_back(file.provenance.to_json());
  const double seconds_read = clock.seconds();

  auto& r = ctx.report;
  r["input"] = {{"path", input}, {"sha256", provenance.inputs.front().sha256}};
  r["voxel_size"] = file.voxel_size();
  r["band_voxels"] = file.surface->background() / file.voxel_size();
  r["operations"] = Report::array();
  double seconds_edit = 0;
  for (const EditOperation& op : ops) {
    std::int32_t zone = -1;
    if (op.is_csg()) {
      try {
        zone = file.zones.add(tool_zone_name(op), op.tool.bc_type);
      } catch (const UsageError& e) {
        throw UsageError(op.source + ": " + e.what());
      }
    }
    const EditStats s = apply_edit(file, op, zone, provenance);
    seconds_edit += s.seconds;
    if (s.missed)
      log::warning(op.source + ": the tool does not reach the field (" + op.text +
                "); nothing changed — check its position and units");
    Report entry = {{"operation", op.text},
                    {"source", op.source},
                    {"missed", s.missed},
                    {"copies", s.copies},
                    {"blocks_changed", s.blocks_changed},
                    {"voxels_redistanced", s.voxels_redistanced},
                    {"isosurface_triangles", s.triangles},
                    {"seconds", s.seconds}};
    if (zone >= 0) entry["zone"] = file.zones.find(zone)->name;
    r["operations"].push_back(entry);
    log::debug(op.source + ": " + op.text + ": " + std::to_string(s.blocks_changed) + " blocks in " +
               std::to_string(s.seconds) + " s");
  }
  file.provenance = provenance;
  r["zones"] = Report::parse(file.zones.to_json());
  r["active_voxels"] = file.surface->activeVoxelCount();
  if (o.measure) {  // whole-grid passes: only on request
    openvdb::tools::LevelSetMeasure<openvdb::FloatGrid> measure(*file.surface);
    r["volume"] = measure.volume(true);
    r["area"] = measure.area(true);
    r["mean_eikonal_error"] = mean_eikonal_error(*file.surface);
  }

  log::Stopwatch write_clock;
  write_sdf(file, out.stream());
  out.commit();
  r["seconds"] = {{"read", seconds_read}, {"edit", seconds_edit}, {"write", write_clock.seconds()}};
  return 0;
}

}  // namespace lm
