// cavity_fill.hpp — tetrahedra, by TetGen, where cells were taken out as if
// solid (fill_outside_cells()). Taking a cell out moves the wall onto the
// faces of the cells beside it: a step of a cell's size, off the surface the
// mesh was projected onto, with a convex edge a flow solver sees as
// singular. Where the room those cells left can be tetrahedralised with its
// own boundary kept (the surface faces of the cells taken out, the faces of
// the cells beside them, split into triangles), and every tetrahedron and
// every cell beside them passes the gates, the tetrahedra take the room and
// the wall is back on the surface. The issue's "TetGen fills any region that
// cannot be built from layered cells". Light header.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "formats/lmsh.hpp"
#include "tools/meshcheck/meshcheck.hpp"

namespace lm {

// A tetrahedral mesh of a closed surface: the surface's points first, in
// their order, then the points TetGen added inside; four points per
// tetrahedron, positively oriented (the fourth above the first three's
// right-hand normal).
struct Tetrahedra {
  std::vector<std::array<double, 3>> points;
  std::vector<std::array<std::uint32_t, 4>> tets;
};

// The signed volume of tetrahedron A B C D: positive when D lies on the side
// that the right-hand normal of A B C points to.
double tetrahedron_volume(const std::array<double, 3>& a, const std::array<double, 3>& b,
                          const std::array<double, 3>& c, const std::array<double, 3>& d);

// The corners of tetrahedron Q other than its corner SKIP (0-3), in Q's order.
std::array<std::uint32_t, 3> tetrahedron_face(const std::array<std::uint32_t, 4>& q, int skip);
// A triangle's corners in ascending order: the same key whichever way round it runs.
std::array<std::uint32_t, 3> triangle_key(std::array<std::uint32_t, 3> t);

// The inside of the closed triangulated surface POINTS / TRIANGLES (each
// triangle three indices into POINTS, all facing out or all in) as tetrahedra that
// keep every triangle as a face (TetGen "pY": no point added on the
// surface), with points added inside for a radius-edge ratio of at most
// RADIUS_EDGE (TetGen's q). TetGen runs in a child process: it cannot report
// some failures otherwise (an input that crosses itself can crash it, see
// DEPENDENCIES.md). Nothing when it fails, crashes, takes over TIME_LIMIT
// seconds, or its answer does not close: every triangle must be the face of
// exactly one tetrahedron and every other face shared by two, and the
// tetrahedra's volume must be the surface's. Deterministic.
std::optional<Tetrahedra> tetrahedralise_closed_surface(const std::vector<std::array<double, 3>>& points,
                                                        const std::vector<std::array<std::uint32_t, 3>>& triangles,
                                                        double radius_edge = 2.0, unsigned time_limit = 30);

// A closed triangulated surface, as tetrahedralise_closed_surface() takes it.
struct ClosedSurface {
  std::vector<std::array<double, 3>> points;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};
// The same for each of SURFACES, in one child process for all (forking a
// large process costs tens of milliseconds); when TetGen crashes on one,
// that one fails and a new child goes on with the next.
std::vector<std::optional<Tetrahedra>> tetrahedralise_closed_surfaces(const std::vector<ClosedSurface>& surfaces,
                                                                      double radius_edge = 2.0, unsigned time_limit = 30);

struct CavityFill {
  std::uint64_t cavities = 0;       // groups of cells taken out, joined through faces
  std::uint64_t filled = 0;         // of them, filled with tetrahedra
  std::uint64_t cells = 0;          // the cells taken out whose room the tetrahedra took
  std::uint64_t tets = 0;           // tetrahedra made
  std::uint64_t not_refillable = 0;  // cavities with a cell the caller ruled out
  std::uint64_t too_large = 0;       // with more than MAX_CELLS cells
  std::uint64_t not_joined = 0;      // beside no cell of MESH (a part dropped whole), or not as MESH has it
  std::uint64_t surface_crossing = 0;  // its surface crosses itself (two triangles with no node in common meet)
  std::uint64_t tetgen_failed = 0;   // TetGen gave no closed answer (a surface folded over itself, for one)
  std::uint64_t outside_gates = 0;   // a tetrahedron or a cell beside one was outside the gates
  std::uint64_t walls_crossing = 0;  // a new wall triangle crossed another wall face
};

// BEFORE is a mesh, MESH what fill_outside_cells() (and what else takes
// cells out, keeping every other cell and face as they were: nodes unmoved)
// made of it, SURVIVOR per cell of MESH its cell of BEFORE, FACE_TO per face
// of BEFORE its face in MESH or -1. The cells of BEFORE that are not in MESH,
// grouped into cavities through the faces they share, are filled with
// tetrahedra where every cell of the cavity has MAY_REFILL[c] != 0 (empty:
// all; the caller rules out cells that lay in the body), it has at most
// MAX_CELLS cells, and tetrahedralise_closed_surface() fills it. The cavity's
// boundary is the faces of its cells that BEFORE had on the domain's boundary
// (the wall they stood on, with its zone) and the faces MESH has on the cells
// beside (now boundary faces of those cells, again internal faces). A quad
// is split along its shorter diagonal, a larger polygon into a fan from its
// first node; a cell beside that gains triangles becomes a polyhedron. The
// tetrahedra get no octree key, the cell zone of the cavity's first cell,
// and 0 in every cell field (the caller knows what its fields mean; nodes
// added: the value BEFORE had at the node, 0 inside). A cavity whose
// tetrahedra, cells beside them or cells beside those (judged through the
// moved centres) are outside GATES, or whose new wall crosses another
// boundary face of the mesh, stays as it was, so every cell of MESH that
// passed still does.
// SURVIVOR and FACE_TO are updated to the result (-1 for a tetrahedron; -1
// for a face of BEFORE now split into triangles); TETS_BEGIN is the first
// tetrahedron's cell index (they come last). Serial, in cavity order:
// deterministic.
CavityFill fill_cavities_with_tetrahedra(const Mesh& before, Mesh& mesh, std::vector<std::int64_t>& survivor,
                                         std::vector<std::int64_t>& face_to,
                                         const std::vector<std::uint8_t>& may_refill, const QualityGates& gates,
                                         std::size_t max_cells, std::size_t& tets_begin);

}  // namespace lm
