// edit_grid.hpp — sdfedit's engine: CSG with virtual tools, offset, smoothing and
// rebuilding on a levelmesh distance field, zones included.
//
// HEAVY HEADER (OpenVDB): include only from library translation units.
//
// CSG is voxel-wise (the paper, section II): union min(φ, φ_tool), subtraction
// max(φ, −φ_tool), intersection max(φ, φ_tool), where the tool's term wins the
// voxel takes the tool's zone. Work is confined to the 8³ blocks the tool's band
// reaches, so its cost follows the tool's size, not the grid's. min/max of two
// distance fields is exact on one side of the new surface and too small near its
// creases on the other, so every edit ends by re-distancing the blocks it changed:
// the exact distance to the new zero isosurface (marching cubes, then stl2sdf's
// scan conversion), keeping the CSG's sign. Afterwards the band holds exactly the
// voxels within its width of the new surface, with |∇φ| = 1.
#pragma once

#include <cstdint>
#include <string>

#include "formats/vdb_file.hpp"
#include "tools/sdfedit/operations.hpp"

namespace lm {

struct EditStats {
  std::uint64_t copies = 0;               // tool copies (pattern), 1 without
  std::uint64_t blocks_changed = 0;       // 8³ blocks whose voxels were recomputed
  std::uint64_t voxels_redistanced = 0;   // band voxels given their exact distance
  std::uint64_t triangles = 0;            // of the local isosurface used for that
  bool missed = false;                    // the tool does not reach the field: nothing done
  double seconds = 0;
};

// Applies OP to FILE in place. TOOL_ZONE is the zone-table id the tool's surface
// takes (CSG only). Stl and vdb tools are read from their paths (recorded in
// PROVENANCE). Throws BadInputError for unreadable tool files or a field whose
// transform is not a plain voxel scale, UsageError for an offset or tool that does
// not fit the band.
EditStats apply_edit(SdfFile& file, const EditOperation& op, std::int32_t tool_zone,
                     Provenance& provenance);

// Mean of | |∇φ| − 1 | over the band's voxels whose six neighbours are in the band
// too (central differences), for tests and reports.
double mean_eikonal_error(const openvdb::FloatGrid& surface);

}  // namespace lm
