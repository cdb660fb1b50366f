// fluent_msh.hpp — ANSYS FLUENT mesh files (.msh), written from an LMSH mesh.
//
// The rules (every one with its source, and checked against OpenFOAM's
// fluent3DMeshToFoam, VTK's reader and meshio) are ../shared/docs/FLUENT-MSH.md;
// this writer follows them as summarised here:
// - sections in the order comments, (2 3), the zone-0 declarations of nodes,
//   cells and faces, one node zone, the cell zones, the face zones (interior
//   first), then one (45 ...) section per cell and face zone;
// - every index hexadecimal except the zone ids of the 45 sections (decimal),
//   all 1-based; one face per line;
// - a face's right-hand normal points into its c0 cell, and boundary faces
//   have c1 = 0 (normals into the domain): LMSH's normals point from owner to
//   neighbour, so each face is written reversed with c0 = owner;
// - cells and faces are grouped by zone (FLUENT zones are index ranges), so
//   they are renumbered when the mesh's zones are interleaved;
// - cell element types hex 4, wedge 6, pyramid 5, tet 2, polyhedron 7; a zone
//   with several types is mixed (0) and lists one type per cell; face zones
//   are triangular (3), quadrilateral (4), mixed (0) or polygonal (5);
// - binary (--binary): the profile both VTK and meshio read — little-endian,
//   3010 float64 nodes, 2012/2013 int32 bodies, the body right after '(' on
//   the line after the header, and "End of Binary Section   N)" with three
//   spaces. OpenFOAM's converter reads ASCII only.
// Coordinates are written in the shortest form that reads back to the same
// double. The text is streamed in blocks: the writer never holds the file.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "formats/lmsh.hpp"

namespace lm {

struct FluentWriteOptions {
  bool binary = false;
  // Comment lines for the file's head, e.g. the provenance; characters
  // outside what FLUENT's and OpenFOAM's readers take ([A-Za-z0-9 _.:=,/+-])
  // become '_'.
  std::vector<std::string> comments;
};

// FLUENT names for the mesh's zones, by zone id. LMSH names are already in
// the safe set [A-Za-z0-9_.:-]; FLUENT compares names without regard to case,
// so names that differ only in case are made distinct ("Inlet" and "inlet" ->
// "inlet", "inlet_2"). RENAMED lists (old, new) for the warning.
struct FluentZoneNames {
  std::map<std::int32_t, std::string> name;
  std::vector<std::pair<std::string, std::string>> renamed;
};
FluentZoneNames fluent_zone_names(const Mesh& mesh);

// The FLUENT boundary-condition code of a zone type ("wall" -> 3,
// "velocity-inlet" -> 10, ...); InternalError for a type LMSH does not allow.
int fluent_bc_code(const std::string& bc_type);

// Writes MESH to OUT as a FLUENT .msh (ASCII, or binary sections with
// OPTIONS.binary). The mesh must satisfy mesh_problem() (as read_lmsh
// guarantees). Cells without a cell zone go into a zone "fluid". Throws
// ResourceError when a count does not fit FLUENT's 32-bit binary indices or
// the stream fails, InternalError for an invalid mesh.
void write_fluent_msh(const Mesh& mesh, std::ostream& out, const FluentWriteOptions& options,
                      const FluentZoneNames& names);

}  // namespace lm
