// mesh2fluent.cpp — read LMSH, write FLUENT (formats/fluent_msh.hpp has the rules).
#include "tools/mesh2fluent/mesh2fluent.hpp"

#include "formats/fluent_msh.hpp"
#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/provenance.hpp"

namespace lm {

void declare_mesh2fluent_options(Tool& tool, Mesh2FluentOptions& o) {
  tool.option("input", o.input, "Input mesh (.lmsh); none or '-' is stdin", "path");
  tool.option("-o,--output", o.output, "Output FLUENT mesh (.msh; '-' is stdout)", "path");
  tool.flag("--binary", o.binary,
            "Write the binary section forms (double-precision nodes, 32-bit indices): smaller and faster "
            "for FLUENT; OpenFOAM's fluent3DMeshToFoam reads only ASCII");
}

int run_mesh2fluent(const Mesh2FluentOptions& o, RunContext& ctx) {
  AtomicOutput out(o.output, o.binary);
  log::Stopwatch clock;
  Provenance provenance = run_provenance(ctx);
  Mesh mesh = read_lmsh(o.input, provenance);
  const std::string name = display_name(o.input);
  if (mesh.cell_count() == 0) throw BadInputError(name + ": the mesh has no cells; there is nothing to export");
  const double read_seconds = clock.seconds();

  // Provenance as comment lines: this run, its input, and the tools before it.
  FluentWriteOptions options;
  options.binary = o.binary;
  options.comments.push_back("levelmesh " + provenance.tool + " " + provenance.version + ": " + provenance.command_line);
  options.comments.push_back("input " + name + " sha256 " + provenance.inputs.front().sha256);
  if (!mesh.provenance.empty()) {
    try {
      const Provenance before = Provenance::from_json(mesh.provenance);
      for (const std::string& step : before.history) {
        try {
          const Provenance p = Provenance::from_json(step);
          options.comments.push_back("made by " + p.tool + " " + p.version + ": " + p.command_line);
        } catch (const BadInputError&) {
          // an older record the reader cannot parse: the file is still right without it
        }
      }
      options.comments.push_back("made by " + before.tool + " " + before.version + ": " + before.command_line);
    } catch (const BadInputError&) {
      log::warning(name + ": its provenance record is not readable; the FLUENT file carries only this run's");
    }
  }

  const FluentZoneNames names = fluent_zone_names(mesh);
  if (!names.renamed.empty()) {
    std::string list;
    for (const auto& [from, to] : names.renamed) list += (list.empty() ? "" : ", ") + from + " -> " + to;
    log::warning("FLUENT does not tell zone names apart by case; renamed " + list);
  }
  clock = log::Stopwatch();
  write_fluent_msh(mesh, out.stream(), options, names);
  out.commit();
  const double write_seconds = clock.seconds();

  auto& r = ctx.report;
  r["input"] = {{"path", o.input}, {"sha256", provenance.inputs.front().sha256}};
  r["format"] = o.binary ? "binary" : "ascii";
  r["nodes"] = mesh.nodes.size();
  r["faces"] = mesh.face_count();
  r["cells"] = mesh.cell_count();
  Report renamed = Report::object();
  for (const auto& [from, to] : names.renamed) renamed[from] = to;
  r["renamed_zones"] = renamed;
  r["phase_seconds"] = {{"read", read_seconds}, {"write", write_seconds}};
  log::info(std::to_string(mesh.cell_count()) + " cells, " + std::to_string(mesh.face_count()) + " faces, " +
            std::to_string(mesh.nodes.size()) + " nodes written as FLUENT " + (o.binary ? "binary" : "ASCII") +
            " in " + shown_number(write_seconds) + " s");
  return 0;
}

}  // namespace lm
