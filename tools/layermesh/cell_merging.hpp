// cell_merging.hpp — the last resort for a cell that no node position brings
// inside meshcheck's gates (a sliver where the front met a concave corner, a
// cell folded in a gap narrower than itself): it is merged with a face
// neighbour into one polyhedron, the faces between them dropped. Finite-volume
// solvers take polyhedra (FLUENT's type 7, OpenFOAM's polyMesh), and the union
// of a sliver and a sound neighbour is usually sound. Light header.
#pragma once

#include <cstdint>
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
// large cavity cut off by holes too thin to mesh is not thin and stays.
// SURVIVOR and FACE_TO as below.
struct DroppedParts {
  std::uint64_t parts = 0, cells = 0;
};
DroppedParts drop_failing_detached_parts(Mesh& mesh, const std::vector<std::uint8_t>& may_drop,
                                         const QualityGates& gates, std::vector<std::int64_t>& survivor,
                                         std::vector<std::int64_t>& face_to);

CellMerging merge_outside_cells(Mesh& mesh, const std::vector<std::uint8_t>& may_merge, const QualityGates& gates,
                                int max_rounds, std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to);

}  // namespace lm
