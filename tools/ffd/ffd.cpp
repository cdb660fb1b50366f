#include "tools/ffd/ffd.hpp"

#include <cstdio>
#include <sstream>

#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/version.hpp"
#include "tools/ffd/deform_field.hpp"

namespace lm {
namespace {

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

void declare_ffd_options(Tool& tool, FfdOptions& o) {
  tool.positionals("IN", o.inputs, "Input .vdb, or STL/OBJ surface (optionally .gz); none or '-' is stdin");
  tool.option("-o,--output", o.output,
              "Output: a .vdb for a field; for a surface .obj (zones as groups) or .stl ('-' is stdout)", "path");
  tool.option("--lattice", o.lattice, "Control points per axis L,M,N (each 2..32; degree = count - 1)");
  tool.option("--box", o.box, "Lattice box XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX; empty: the input's bounding box",
              "world units");
  tool.option("--move", o.moves, "Move control point I,J,K by DX,DY,DZ (I,J,K from 0; '*' for all)");
  tool.option("--moves", o.moves_file, "File of moves, one I,J,K=DX,DY,DZ per line ('#' comments)", "path");
}

FfdLattice ffd_lattice(const FfdOptions& o, const std::string& moves_text, const Vec3& box_min,
                       const Vec3& box_max) {
  FfdLattice lattice(parse_lattice_counts(o.lattice), box_min, box_max);
  for (const auto& m : o.moves) {
    try {
      apply_move(lattice, m);
    } catch (const UsageError& e) {
      throw UsageError(std::string("--move: ") + e.what());
    }
  }
  if (!o.moves_file.empty()) apply_moves_file(lattice, moves_text, display_name(o.moves_file));
  const FfdLattice::FoldReport fold = lattice.check_folding();
  if (fold.folds) {
    const auto& c = fold.control_point;
    throw BadInputError("the moves fold the lattice near control point " + std::to_string(c[0]) + "," +
                        std::to_string(c[1]) + "," + std::to_string(c[2]) + " (Jacobian " +
                        std::to_string(fold.min_det) + " at " + shown_point(fold.where) +
                        "); move it less or use a finer lattice");
  }
  return lattice;
}

void deform_surface(Surface& surface, const FfdLattice& lattice) {
  for (auto& v : surface.vertices) v = lattice.map(v);
}

int run_ffd(const FfdOptions& o, RunContext& ctx) {
  if (o.inputs.size() > 1)
    throw UsageError("ffd deforms one input; give one .vdb or surface (got " + std::to_string(o.inputs.size()) + ")");
  const std::string input = o.inputs.empty() ? "-" : o.inputs.front();
  if (o.moves_file == "-" && input == "-")
    throw UsageError("stdin cannot carry both the input and the moves; give the moves as a file");
  parse_lattice_counts(o.lattice);  // a bad lattice is a usage error before any reading
  Vec3 box_min{}, box_max{};
  if (!o.box.empty()) parse_box(o.box, box_min, box_max);
  AtomicOutput out(o.output, true);

  log::Stopwatch clock;
  const std::string bytes = read_input_bytes(input);
  Provenance provenance = run_provenance(ctx);
  provenance.add_input(input, bytes);
  const std::string moves_text = o.moves_file.empty() ? std::string() : read_input_bytes(o.moves_file);
  if (!o.moves_file.empty()) provenance.add_input(o.moves_file, moves_text);

  auto& r = ctx.report;
  r["input"] = {{"path", input}, {"sha256", provenance.inputs.front().sha256}};
  if (looks_like_vdb(bytes)) {
    SdfFile file = read_sdf_bytes(bytes, display_name(input));
    if (o.box.empty()) {
      const openvdb::CoordBBox b = file.surface->evalActiveVoxelBoundingBox();
      const openvdb::Vec3d lo = file.surface->indexToWorld(b.min()), hi = file.surface->indexToWorld(b.max());
      box_min = {lo[0], lo[1], lo[2]}, box_max = {hi[0], hi[1], hi[2]};
    }
    const FfdLattice lattice = ffd_lattice(o, moves_text, box_min, box_max);
    const DeformFieldStats s = deform_field(file, lattice);
    provenance.history = file.provenance.history;
    provenance.history.push_back(file.provenance.to_json());
    file.provenance = provenance;
    r["kind"] = "field";
    r["active_voxels"] = file.surface->activeVoxelCount();
    r["blocks_evaluated"] = s.blocks_evaluated;
    r["inverse_calls"] = s.inverse_calls;
    r["inverse_failures"] = s.inverse_failures;
    r["seconds"] = {{"inverse", s.seconds_inverse}, {"redistance", s.seconds_redistance}};
    if (s.inverse_failures > 0)
      log::warning(std::to_string(s.inverse_failures) + " voxels found no exact undeformed point "
                   "(they lie where the deformed box does not reach); their nearest estimate was used");
    write_sdf(file, out.stream());
  } else {
    Surface surface = read_surface_from_bytes(bytes, display_name(input));
    if (o.box.empty()) box_min = surface.bbox_min(), box_max = surface.bbox_max();
    const FfdLattice lattice = ffd_lattice(o, moves_text, box_min, box_max);
    deform_surface(surface, lattice);
    r["kind"] = "surface";
    r["triangles"] = surface.triangles.size();
    // The provenance of a surface file is its comment line where the format has one.
    if (ends_with(o.output, ".obj")) {
      out.stream() << "# " << provenance.tool << " " << provenance.version << ": " << provenance.command_line << "\n";
      write_obj(surface, out.stream());
    } else if (surface.zone_names.size() > 1) {
      write_stl_ascii(surface, out.stream());
    } else {
      write_stl_binary(surface, out.stream(), "ffd " + provenance.version);
    }
  }
  r["box"] = {box_min[0], box_min[1], box_min[2], box_max[0], box_max[1], box_max[2]};
  r["lattice"] = o.lattice;
  r["wall_seconds_work"] = clock.seconds();
  out.commit();
  return 0;
}

}  // namespace lm
