// cell_merging.hpp — the last resort for a cell that no node position brings
// inside meshcheck's gates (a sliver where the front met a concave corner, a
// cell folded in a gap narrower than itself): it is merged with a face
// neighbour into one polyhedron, the faces between them dropped. Finite-volume
// solvers take polyhedra (FLUENT's type 7, OpenFOAM's polyMesh), and the union
// of a sliver and a sound neighbour is usually sound. Light header.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <vector>

#include "formats/lmsh.hpp"
#include "tools/meshcheck/meshcheck.hpp"

namespace lm {

struct CellMerging {
  int rounds = 0;                    // rounds run
  std::uint64_t merges = 0;          // cells merged away
  std::uint64_t outside_before = 0;  // cells outside the gates before
  std::uint64_t outside_after = 0;   // and after
};

// Merges cells of MESH outside GATES, round after round (at most MAX_ROUNDS),
// each into the face neighbour that leaves the merged cell and every cell
// beside the two best inside the gates, when that is better than before
// (fewer tests failing, or as many and a larger smallest margin; the same
// measure as optimise_nodes()); then cells outside that touch each other (up
// to 12) where no pair helped, as one cluster or with the ring of cells around
// it, whichever stands better, if that beats leaving them. Only cells with
// MAY_MERGE[c] != 0 take part, on either side. A merged cell keeps the survivor's key, zone and field
// values and becomes a Polyhedron. Faces between the two go, and nodes no face
// uses any more. SURVIVOR gets, per cell of the result, the cell of the input
// it was (the one that took the other in); FACE_TO, per face of the input, its
// index in the result (-1: dropped; boundary faces are never dropped). Serial
// and in cell order: the same mesh gives the same result.
// A part of MESH that is not joined to the largest one by any face (a film
// of cells in a slot thinner than the cells, the neck of a hole: removal cut
// it off), that has a cell outside GATES and whose every cell has
// MAY_DROP[c] != 0 (the caller's "thin": no room for a cell anywhere in it) is
// dropped whole, so what stays is untouched and its boundary unchanged. A
// large cavity cut off by holes too thin to mesh is not thin and stays. A part
// with no boundary face at all (a bubble of cells whose wall faces collapsed
// to nothing) goes whether thin or not; one of at most kSpeckCells cells (a
// speck left where the cells around it went: too small to carry any flow, and
// sealed off, it would make a solver's system singular) goes even when it
// passes the gates.
// SURVIVOR and FACE_TO as below.
constexpr std::size_t kSpeckCells = 27;
struct DroppedParts {
  std::uint64_t parts = 0, cells = 0;
  std::map<std::int32_t, std::uint64_t> boundary_faces_by_zone;  // the boundary faces that went with them
};
DroppedParts drop_detached_parts(Mesh& mesh, const std::vector<std::uint8_t>& may_drop,
                                         const QualityGates& gates, std::vector<std::int64_t>& survivor,
                                         std::vector<std::int64_t>& face_to);

// The parts of MESH sealed off from the domain: when some part has a
// boundary face outside the body (a zone Z with BODY_ZONE[Z] == 0, or beyond
// BODY_ZONE's size: a side of octmesh's domain), every part with none goes
// whole. octmesh keeps one region, joined to the domain; a part of it that the
// cells taken out here cut off (a cavity whose holes are narrower than the
// cells) carries no flow from the domain, and with an inlet of its own it
// would make the solver's system unsolvable. A mesh with no such face at all
// (only the body's walls: the solid side of a part) is left as it is.
DroppedParts drop_sealed_parts(Mesh& mesh, const std::vector<std::uint8_t>& body_zone,
                               std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to);

// Taking cells out near the wall can cut the kept fluid apart: the coarse
// cells in front of a hole's mouth all lie near its rim and go, and the
// hole's fluid (kept inside, where its room is short) is sealed off, to be
// dropped later as a detached part with the hole's wall (the flange's bore at
// level 6: 9165 cells, 8% of its surface). Of the cells with REMOVED[c] != 0,
// those with MAY_RETURN[c] != 0 (taken out only for being near the wall, not
// cut nor with a wall face of their own) that lie on a shortest way through
// such cells between a part of the kept cells (REMOVED[c] == 0, joined by
// internal faces) and the largest part are kept again (REMOVED[c] = 0), the
// nearest parts first, every shortest way at once, until one part is left
// or no way of at most MAX_LENGTH cells joins another. Parts no such way
// joins (films in slots between cut cells) and specks (at most kSpeckCells
// cells, which go later whatever they hold) stay apart. Returns the cells
// kept again. Deterministic: no order matters.
std::uint64_t reconnect_kept_cells(const Mesh& mesh, std::vector<std::uint8_t>& removed,
                                   const std::vector<std::uint8_t>& may_return, int max_length);

// The very last resort, for cells still outside GATES after nodes moved and
// cells merged: those with FILLABLE[c] != 0 (the caller's choice: cells in a
// slot or hole narrower than the cells, where the slot tapers out or the
// hole's neck is, column cells, whose depth is the layers' thickness, and
// octree cells at the wall, whose going moves the wall by their size) are
// taken out as if they were solid. Each face such a cell shared with a kept
// cell becomes a boundary face of the kept cell, turned to face out of it,
// in the zone ZONE_OF_CELL gives for the cell taken out; the kept cell is
// then at the wall, fillable in the later rounds, with that zone. Round after round
// (at most MAX_ROUNDS), since a kept cell may fail once its neighbour went.
// Failing parts cut off from the rest go whole (drop_detached_parts,
// with THIN as its MAY_DROP), before the rounds and after them. The slot is then blunter, by the cells
// taken out, but no cell is left outside the gates there. When the rounds
// would take out more than MAX_CELLS cells, the gates do not suit the mesh
// (no slot tapering out holds that many): no cell is taken out, only the
// parts go, and GAVE_UP_AFTER says how many would have been. SURVIVOR
// and FACE_TO as below, for the whole sequence; FILLED_PER_ZONE counts the
// cells taken out by the zone given for them. Cells with IN_SOLID[c] != 0 (empty:
// none; the caller's judgement that a cell lies in the body, not the fluid)
// go in the first round whatever the gates, as if outside them and fillable.
// With CROSSING_WALLS, so do, in every round, the fillable cells with a
// boundary face that crosses another one it shares no node with
// (boundary_crossings()): a mesh folded over itself, where the walls on the
// two sides of a gap or of a wall thinner than the cells were laid through
// each other; each cell is inside the gates, the mesh is not sound.
struct FilledCells {
  int rounds = 0;
  std::uint64_t cells = 0;           // cells taken out in the rounds
  std::uint64_t in_solid = 0;        // of them, cells of IN_SOLID (taken out whatever the gates)
  std::uint64_t crossing = 0;        // of them, cells with a wall through another wall (CROSSING_WALLS)
  std::array<double, 3> first_crossing_at{0, 0, 0};  // with crossing > 0: the first such wall face's node mean
  std::uint64_t parts = 0;           // detached parts dropped after them
  std::uint64_t part_cells = 0;      // and their cells
  std::uint64_t outside_after = 0;   // cells still outside the gates
  std::uint64_t gave_up_after = 0;   // cells the rounds took out when over the budget (then none are)
};
FilledCells fill_outside_cells(Mesh& mesh, std::vector<std::uint8_t> thin, std::vector<std::uint8_t> fillable,
                               std::vector<std::int32_t> zone_of_cell,
                               const QualityGates& gates, int max_rounds, std::uint64_t max_cells,
                               std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to,
                               std::vector<std::uint64_t>& filled_per_zone,
                               std::vector<std::uint8_t> in_solid = {}, bool crossing_walls = false);

// The caller's judgement above, for cells FIRST .. END of MESH (each cell's
// faces in CF, its centre CENTRE[c], cells of no face skipped): a cell lies
// in the body when its centre is more than VOXEL inside the surface, and
// spans it when, its centre in the fluid, the way from the centre to one of
// its nodes (sampled every half voxel, at most 64 times) goes more than VOXEL
// into the body and out again more than VOXEL into the fluid: a cell across a
// wall thinner than itself. (Going in without coming out is a flat wall face
// across a rounded edge, a voxel or so deep: shape, left to the gates.)
// DISTANCE(x, phi) sets PHI to the signed distance at X, positive in the
// fluid, and says whether it is known there. Sets IN_BODY[c] to 1 for both
// kinds; returns how many spanned.
std::uint64_t judge_cells_in_body(const Mesh& mesh, const CellFaces& cf, const std::vector<std::array<double, 3>>& centre,
                                  double voxel, std::size_t first, std::size_t end,
                                  const std::function<bool(const std::array<double, 3>&, double&)>& distance,
                                  std::vector<std::uint8_t>& in_body);

// OUTSIDE_NOW, when given, is cells_outside_gates() of MESH as it is, which
// spares judging every cell again.
CellMerging merge_outside_cells(Mesh& mesh, const std::vector<std::uint8_t>& may_merge, const QualityGates& gates,
                                int max_rounds, std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to,
                                const std::vector<std::uint8_t>* outside_now = nullptr);

}  // namespace lm
