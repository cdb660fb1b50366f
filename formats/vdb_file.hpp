// vdb_file.hpp — the levelmesh .vdb file: a signed distance field and its zones.
//
// HEAVY HEADER: includes OpenVDB. Only the few library files that work on grids
// include it (tool logic, never mains or most tests).
//
// Layout of a levelmesh .vdb (DESIGN.md, "Files exchanged"):
//   grid "surface": FloatGrid, class level set, inside negative, narrow band of
//                   ±band voxels, background = band * voxel size;
//   grid "zone":    Int32Grid with the same active voxels, each the id of the
//                   boundary zone that owns it (inactive background -1);
//   file metadata:  "levelmesh:format" = "levelmesh-sdf 1",
//                   "levelmesh:zones"  = the zone table as JSON (formats/zones.hpp),
//                   "levelmesh:provenance" = provenance as JSON (libcommon/provenance.hpp).
// Read and written through openvdb::io::Stream, so stdin and stdout work (io::File
// cannot read a pipe).
#pragma once

#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "formats/zones.hpp"
#include "libcommon/provenance.hpp"

namespace lm {

constexpr const char* kSdfFormat = "levelmesh-sdf 1";

struct SdfFile {
  openvdb::FloatGrid::Ptr surface;
  openvdb::Int32Grid::Ptr zone;
  ZoneTable zones;
  Provenance provenance;

  double voxel_size() const { return surface->voxelSize()[0]; }
};

// The zone of the surface near voxel IJK: IJK's own when it is a band voxel,
// else that of the band voxel among its 26 neighbours with the smallest |phi|
// (the first in z, y, x order on a tie); -1 when none of them is in the band.
// ZONES and PHI are accessors of a file's zone and surface grids.
template <typename ZoneAccessor, typename PhiAccessor>
std::int32_t zone_near_voxel(const ZoneAccessor& zones, const PhiAccessor& phi, const openvdb::Coord& ijk) {
  if (zones.isValueOn(ijk)) return zones.getValue(ijk);
  std::int32_t zone = -1;
  float best = std::numeric_limits<float>::max();
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const openvdb::Coord q = ijk.offsetBy(dx, dy, dz);
        if (!zones.isValueOn(q)) continue;
        const float distance = std::fabs(phi.getValue(q));
        if (distance < best) best = distance, zone = zones.getValue(q);
      }
  return zone;
}

// Once per process (idempotent, thread-safe).
void initialize_openvdb();

// True when BYTES start with OpenVDB's magic number (0x56444220, little-endian).
bool looks_like_vdb(const std::string& bytes);

// Reads PATH ("-": stdin). Throws BadInputError for anything that is not a
// levelmesh distance field: not a VDB, no "surface" level set, non-uniform
// voxels, a zone grid of the wrong type, zone ids missing from the table.
SdfFile read_sdf(const std::string& path);
SdfFile read_sdf_bytes(const std::string& bytes, const std::string& display_name);

// Serialises FILE (grids uncompressed-Blosc where available). Throws InternalError
// when the grids break the layout above (a levelmesh bug, not bad input).
std::string write_sdf_bytes(const SdfFile& file);
// Serialises FILE onto OUT (no copy of the whole file in memory).
void write_sdf(const SdfFile& file, std::ostream& out);
// Writes atomically to PATH ("-": stdout, refused on a terminal).
void write_sdf(const SdfFile& file, const std::string& path);

}  // namespace lm
