// vtk_mesh.hpp — writes a levelmesh Mesh as a VTK XML unstructured grid (.vtu),
// through VTK's own writer, for viewing in ParaView.
//
// This header includes no VTK header: only vtk_mesh.cpp sees VTK, so code that
// writes .vtu files does not pay for VTK's headers.
//
// What the file holds:
//  - points: the mesh nodes, in mesh order (point i is node i);
//  - cells: one per mesh cell, in mesh order (VTK cell c is mesh cell c). Every
//    cell is a VTK_POLYHEDRON whose faces are the mesh faces it owns or
//    neighbours, in increasing face order, each node loop oriented outward from
//    the cell; its point list is the distinct nodes of those faces in order of
//    first use. A cell with no faces at all is written as VTK_EMPTY_CELL so that
//    cell indices still match. Hexes are written as polyhedra too: one cell type
//    for everything, and exact for hexes with hanging nodes on their faces;
//  - cell data, in this order: "cell_id" (Int64, the mesh cell index, so that a
//    cell picked in ParaView can be found in the mesh), "level" (Int32, octree
//    level, -1 for kNoLevel), "zone" (Int32, cell_zone, -1 for none), every
//    Cell field of the mesh (Float64, its component count), then every Cell
//    entry of EXTRA;
//  - point data: every Node field of the mesh (Float64), then every Node entry
//    of EXTRA.
// Array names: a field keeps its name unless that name is already used in the
// same data set (cell or point), as with a mesh field named "level": it is then
// written as "field:NAME" (mesh fields) or "extra:NAME" (EXTRA), with "~2",
// "~3", ... appended until the name is free. Names are deterministic.
//
// Encoding: appended raw binary, zlib-compressed, 64-bit block headers and ids,
// so arrays above 4 GiB and more than 2^31 ids are fine. Zones (the zone table),
// face zones and provenance are not written: the file is for looking at, LMSH
// stays the mesh of record.
#pragma once

#include <string>
#include <vector>

#include "formats/lmsh.hpp"
#include "formats/surface.hpp"

namespace lm {

// Writes MESH (as described above) to PATH, atomically via AtomicOutput: the
// grid goes to a temporary file beside PATH that replaces PATH only when the
// whole file is written; on any failure nothing is left behind.
//
// EXTRA: further arrays to show, each a MeshField with location Cell or Node,
// 1..9 components and one tuple per cell or node; its name need not be an LMSH
// field name (any non-empty string).
//
// Throws:
//  - UsageError when PATH is "-" or empty: VTK writes files, not streams;
//  - InternalError (a levelmesh bug) when mesh_problem(MESH) is not empty or
//    an EXTRA array is malformed (empty name, bad location or components, wrong
//    number of values);
//  - ResourceError "PATH: cannot ..." (one line, with the reason) when the file
//    cannot be created (missing or read-only folder), written (disk full) or
//    moved into place.
// Memory: about 8 bytes per face-stream entry (every interior face appears in
// two cells) plus 8 per cell point, on top of the mesh; fields, nodes and zones
// are handed to VTK without copies. VTK's writer makes its own copy of the face
// streams while writing.
void write_vtu(const Mesh& mesh, const std::string& path, const std::vector<MeshField>& extra = {});

// A named value per vertex of a surface.
struct PointValues {
  std::string name;
  std::vector<double> values;  // one per Surface::vertices entry (NaN where there is none)
};

// Writes SURFACE as a VTK XML poly data file (.vtp) to PATH, atomically as
// write_vtu(): its vertices as points (point i is vertex i), its triangles as
// cells in order with the cell array "zone" (Int32, the triangle's zone index
// into Surface::zone_names), and POINT_DATA as Float64 point arrays (a name
// already used gets "extra:" in front). Encoding and errors as write_vtu();
// InternalError when an array does not have one value per vertex or a
// triangle's index is out of range.
void write_vtp(const Surface& surface, const std::string& path, const std::vector<PointValues>& point_data = {});

}  // namespace lm
