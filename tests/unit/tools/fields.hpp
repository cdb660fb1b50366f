// fields.hpp — small helpers for tests of the field editors (sdfedit, ffd): an
// empty field of stl2sdf's layout and one-line edits.
//
// HEAVY HEADER (OpenVDB), for unit tests only.
#pragma once

#include <cstdint>
#include <string>

#include "formats/vdb_file.hpp"
#include "tools/sdfedit/edit_grid.hpp"
#include "tools/sdfedit/operations.hpp"

namespace lm::test {

// A field with no solid (everything outside): voxel (i,j,k) centred at (i,j,k) * VOXEL,
// band BAND voxels.
inline SdfFile empty_field(double voxel, double band = 5) {
  initialize_openvdb();
  SdfFile f;
  f.surface = openvdb::FloatGrid::create(static_cast<float>(band * voxel));
  f.surface->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  f.surface->setGridClass(openvdb::GRID_LEVEL_SET);
  f.surface->setName("surface");
  f.zone = openvdb::Int32Grid::create(-1);
  f.zone->setTransform(f.surface->transform().copy());
  f.zone->setName("zone");
  return f;
}

// Applies the sdfedit operation NAME ARGUMENT to F, as sdfedit would.
inline EditStats edit(SdfFile& f, const std::string& name, const std::string& argument) {
  const EditOperation op = parse_operation(name, argument, "test");
  const std::int32_t zone = op.is_csg() ? f.zones.add(tool_zone_name(op), op.tool.bc_type) : -1;
  Provenance p;
  return apply_edit(f, op, zone, p);
}

// φ at the voxel nearest the world point (X, Y, Z).
inline float phi(const SdfFile& f, double x, double y, double z) {
  const auto c = f.surface->transform().worldToIndexCellCentered(openvdb::Vec3d(x, y, z));
  return f.surface->getConstAccessor().getValue(c);
}

// Band voxels of A whose value, and whose zone, differ in B (for determinism tests).
struct FieldDifferences {
  std::uint64_t values = 0, zones = 0;
};
inline FieldDifferences field_differences(const SdfFile& a, const SdfFile& b) {
  FieldDifferences d;
  auto value_b = b.surface->getConstAccessor();
  auto zone_a = a.zone->getConstAccessor(), zone_b = b.zone->getConstAccessor();
  for (auto it = a.surface->cbeginValueOn(); it; ++it) {
    d.values += *it != value_b.getValue(it.getCoord());
    d.zones += zone_a.getValue(it.getCoord()) != zone_b.getValue(it.getCoord());
  }
  return d;
}

}  // namespace lm::test
