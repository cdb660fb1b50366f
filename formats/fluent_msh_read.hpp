// fluent_msh_read.hpp — reads ANSYS FLUENT mesh files (.msh) into an LMSH mesh.
//
// The format rules, with their sources, are ../shared/docs/FLUENT-MSH.md. The
// reader takes what write_fluent_msh() writes (ASCII and --binary), what
// OpenFOAM's foamMeshToFluent writes and what ANSYS-style writers write:
// - sections 0 and 1 (comments, anywhere between sections), (2 3), 4 (machine
//   configuration), 10 nodes, 12 cells, 13 faces, 18 periodic shadows
//   (skipped), 39 and 45 zones; any other section is skipped by matching
//   parentheses (quoted strings respected), or, in binary form, by its
//   "End of Binary Section N)" trailer;
// - the binary forms 2010 (float32) and 3010 (float64) nodes, and 2012/2013
//   and 3012/3013 with int32 bodies (what VTK reads), little-endian; the body
//   starts right after its '(' and ends with ')' and the trailer;
// - zone-0 declarations with 4 or 5 fields, which must precede the regular
//   sections of their index; face zones uniform (3, 4), mixed (0) or
//   polygonal (5), the last two with a leading node count per face; cell
//   zones uniform or mixed (0, with one element type per cell);
// - hexadecimal indices in the grid sections (either case), decimal zone ids
//   in 39/45 with an optional domain id, CRLF line ends.
// Refused, each with a message saying why and what to do: 2-D meshes, the
// hanging-node trees 58/59 and interface parents 61, binary data in a file
// whose section 4 says big-endian (its first value is not 60; an ASCII file's
// byte order does not matter).
//
// Conversion to LMSH conventions:
// - FLUENT node i, face i, cell i become LMSH node, face, cell i-1;
// - a face's FLUENT right-hand normal points into c0, and c1 = 0 on the
//   boundary. LMSH's normal points from owner to neighbour (out of the domain
//   on the boundary): a boundary face gets owner c0-1 (or c1-1 when c0 is the
//   zero one), neighbour -1, its loop pointing out; an interior face gets
//   owner min(c0,c1)-1, neighbour max(c0,c1)-1, its loop pointing to the
//   neighbour;
// - every face and cell zone keeps its FLUENT zone id; its name and type come
//   from its 39/45 section (lower-cased type; characters outside
//   [A-Za-z0-9_.:-] in names become '_'; repeated names get "_2", "_3", ...).
//   A zone without one is "zone_<id>" of type wall (boundary faces), interior
//   (interior faces) or fluid (cells). A face zone is Interior when all its
//   faces have two cells, else Boundary; the type "interior" on a zone with
//   boundary faces is an error. Face zone types LMSH lacks become interior
//   (Interior zones) or wall (Boundary zones), periodic-shadow becomes
//   periodic; cell zone types other than solid become fluid;
// - cell types from the element types (tet, hex, pyramid, wedge = Prism,
//   polyhedron); a cell whose face counts do not fit its claimed type (a hex
//   must have 6 faces, all quads; a tet 4 triangles; a pyramid 4 triangles
//   and a quad; a wedge 2 triangles and 3 quads) becomes a Polyhedron. Every
//   cell needs at least 4 faces. Cell keys have level kNoLevel; no fields; empty provenance.
#pragma once

#include <string>

#include "formats/lmsh.hpp"

namespace lm {

// Reads a FLUENT mesh from BYTES; NAME names it in messages. The result
// satisfies mesh_problem(). Every problem is one lm::BadInputError line
// "NAME: ..." naming the section and its byte offset and line, what is wrong
// and how to fix it (truncation, unbalanced parentheses, bad numbers, indices
// out of range or 0, zones that overlap or do not cover a declaration, faces
// with fewer than 3 nodes, binary bodies cut short or without their trailer,
// a missing (2 3) or declaration, ...). Counts are checked against the file's
// size before anything is allocated for them, so memory stays a small multiple
// of the bytes given. Only lm::Error types escape (ResourceError when memory
// runs out anyway).
Mesh read_fluent_msh_bytes(std::string_view bytes, const std::string& name);

}  // namespace lm
