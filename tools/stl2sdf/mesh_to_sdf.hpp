// mesh_to_sdf.hpp — the grid-level conversion of stl2sdf, for tools that make
// distance fields from surfaces (stl2sdf; sdfedit's STL tools).
//
// HEAVY HEADER (OpenVDB): include only from library translation units.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "formats/surface.hpp"
#include "formats/vdb_file.hpp"
#include "libcommon/report.hpp"
#include "tools/stl2sdf/parity_sign.hpp"

namespace lm {

struct MeshToSdfOptions {
  double voxel = 0;  // voxel size, world units (> 0)
  double band = 5;   // half width of the band, voxels (>= 1)
};

struct MeshToSdfStats {
  ParitySignStats sign;
  std::uint64_t active_voxels = 0;
  std::uint64_t contested_voxels = 0;    // lines through them disagreed or abstained
  std::uint64_t undecided_voxels = 0;    // of those, still tied after the neighbours' votes
  std::uint64_t propagated_voxels = 0;   // of those, signed from neighbours on their side
  std::uint64_t defaulted_voxels = 0;    // of those, signed by any neighbour or left outside
  std::uint64_t distance_evaluations = 0;  // point-triangle distances computed
  // Band voxels whose closest point lay on a piece of the surface with the
  // same side on both faces (a fin: see mesh_to_sdf.cpp), given their distance
  // to the surface that bounds the solid instead; of those, the ones that no
  // such surface reached within the band (left at the band's edge).
  std::uint64_t fin_voxels = 0, fin_voxels_beyond_band = 0;
  std::array<double, 3> first_fin_voxel{0, 0, 0};  // world position of the first, in voxel order
  double seconds_distance = 0, seconds_sign = 0, seconds_zones = 0;
};

// Signed distance field of SURFACE (world units) with per-voxel zones.
// triangle_zone_id[i] is the zone-table id of triangle i. The result's grids have
// the layout of vdb_file.hpp; zones and provenance are left for the caller.
// Throws BadInputError when the surface is empty or the grid would be absurdly
// large, ResourceError when it would not fit the memory limit.
SdfFile mesh_to_sdf(const Surface& surface, const std::vector<std::int32_t>& triangle_zone_id,
                    const MeshToSdfOptions& options, MeshToSdfStats* stats = nullptr);

}  // namespace lm
