#include "tools/sdf2stl/sdf2stl.hpp"

#include <openvdb/tools/VolumeToMesh.h>

#include <cmath>
#include <sstream>

#include "formats/surface.hpp"
#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "tools/sdf2stl/isosurface.hpp"

namespace lm {

Surface isosurface(const openvdb::FloatGrid& grid, double isovalue, double adaptivity) {
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(grid, points, triangles, quads, isovalue, adaptivity);
  Surface s;
  s.zone_names = {"surface"};
  s.vertices.reserve(points.size());
  for (const auto& p : points) s.vertices.push_back({p[0], p[1], p[2]});
  // OpenVDB's polygons wind clockwise seen from outside (inside negative);
  // reverse them so normals point out of the solid.
  for (const auto& t : triangles) s.triangles.push_back({t[2], t[1], t[0]});
  for (const auto& q : quads) {
    s.triangles.push_back({q[2], q[1], q[0]});
    s.triangles.push_back({q[3], q[2], q[0]});
  }
  s.triangle_zone.assign(s.triangles.size(), 0);
  return s;
}

void declare_sdf2stl_options(Tool& tool, Sdf2StlOptions& o) {
  tool.option("input", o.input, "Input .vdb ('-' is stdin)", "path");
  tool.option("-o,--output", o.output, "Output binary STL ('-' is stdout)", "path");
  tool.option("--isovalue", o.isovalue, "Extract the surface phi = isovalue", "world units");
  tool.option("--adaptivity", o.adaptivity,
              "0 keeps one polygon per voxel; up to 1 merges flat regions into fewer triangles");
}

int run_sdf2stl(const Sdf2StlOptions& o, RunContext& ctx) {
  if (o.adaptivity < 0 || o.adaptivity > 1) throw UsageError("--adaptivity must be within 0..1");
  AtomicOutput out(o.output, true);
  const std::string bytes = read_input_bytes(o.input);
  const SdfFile file = read_sdf_bytes(bytes, display_name(o.input));
  const double bg = file.surface->background();
  if (!(std::abs(o.isovalue) < bg))
    throw UsageError("--isovalue " + std::to_string(o.isovalue) +
                     " lies outside the narrow band (|phi| < " + std::to_string(bg) +
                     "); choose a value inside it");

  const Surface s = isosurface(*file.surface, o.isovalue, o.adaptivity);
  if (s.triangles.empty())
    log::warning(display_name(o.input) + ": the field has no zero crossing; the STL is empty");

  std::ostringstream stl(std::ios::binary);
  write_stl_binary(s, stl, "levelmesh sdf2stl " + ctx.command_line);
  const std::string data = stl.str();
  out.stream().write(data.data(), static_cast<std::streamsize>(data.size()));
  out.commit();
  ctx.report["input"] = {{"path", o.input}};
  ctx.report["triangles"] = s.triangles.size();
  ctx.report["vertices"] = s.vertices.size();
  log::info("wrote " + std::to_string(s.triangles.size()) + " triangles");
  return 0;
}

}  // namespace lm
