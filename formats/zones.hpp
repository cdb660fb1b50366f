// zones.hpp — the boundary-zone table that travels with the geometry.
//
// Each input surface (or sculpting tool) names the zone its surface becomes; the
// `zone` grid of a .vdb stores, per band voxel, the id of the zone that owns it;
// a mesh's wall faces later take that zone. The table maps ids to names and to a
// FLUENT boundary type, so a FLUENT user can set a condition on every named surface.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lm {

struct Zone {
  std::int32_t id = 0;
  std::string name;              // [A-Za-z0-9_.:-]+ (what FLUENT and OpenFOAM accept)
  std::string bc_type = "wall";  // a FLUENT boundary type (see fluent_bc_types())
};

// The FLUENT boundary types a zone may carry ("wall", "velocity-inlet", ...).
const std::vector<std::string>& fluent_bc_types();

// True when NAME uses only the characters FLUENT and OpenFOAM accept.
bool is_safe_zone_name(const std::string& name);

// NAME with every character FLUENT and OpenFOAM refuse replaced by '_'.
std::string sanitized_zone_name(const std::string& name);

// "parts/Blade v2.stl.gz" -> "Blade_v2": the zone a file's surface gets when
// nothing else names it (".gz", ".stl", ".obj", ".vdb" stripped; "-": "wall").
std::string zone_name_from_path(const std::string& path);

class ZoneTable {
 public:
  // Id of the zone called NAME, adding it (with BC_TYPE) when new. A known name
  // with a different non-empty bc_type throws UsageError (one zone, one type).
  std::int32_t add(const std::string& name, const std::string& bc_type = "wall");
  const Zone* find(std::int32_t id) const;
  const Zone* find(const std::string& name) const;
  const std::vector<Zone>& zones() const { return zones_; }
  bool empty() const { return zones_.empty(); }

  std::string to_json() const;
  // Throws BadInputError (naming SOURCE) for malformed tables, duplicate ids or names.
  static ZoneTable from_json(const std::string& json, const std::string& source);

 private:
  std::vector<Zone> zones_;
};

// Splits a command-line surface spec "PATH[:ZONE[:BCTYPE]]" (the format of
// stl2sdf's arguments). Validates the zone name and bc type (UsageError).
struct SurfaceSpec {
  std::string path;
  std::string zone;     // empty: from the file (solid/group names) or the file's stem
  std::string bc_type;  // empty: "wall"
};
SurfaceSpec parse_surface_spec(const std::string& spec);

}  // namespace lm
