// self_intersection.hpp — whether a mesh's boundary passes through itself.
//
// The gates judge each cell on its own and the topology checks that cells fit
// together face by face; neither sees a mesh folded over itself, where a wall
// runs through cells (or through another wall) that share no face with it:
// every cell positive and inside the gates, checkMesh "Mesh OK.", and yet the
// geometry is wrong for any solver. When the boundary (a closed surface, as
// the topology check makes sure) does not cross itself and no cell is
// inverted, the cells cover the inside once; so this looks at the boundary.
// Light header: CGAL lives in self_intersection.cpp.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "formats/lmsh.hpp"
#include "tools/meshcheck/metrics.hpp"

namespace lm {

struct BoundaryCrossings {
  std::uint64_t boundary_faces = 0;
  std::uint64_t triangles = 0;  // the boundary faces split into triangles at their node means
  // Pairs of boundary faces that share no node and whose triangles intersect
  // (exact predicates). Faces that share a node are not compared: a fold
  // across a shared edge shows as a wrongly oriented or skewed face instead.
  std::uint64_t face_pairs = 0;
  struct Pair {
    std::uint64_t a = 0, b = 0;              // the faces, a < b
    std::array<double, 3> at{0, 0, 0};       // the mean of a's nodes
  };
  std::vector<Pair> first;  // the first pairs by (a, b), at most as many as asked for
};

// The crossings of MESH's boundary faces (face_neighbour < 0) with each other,
// keeping the first KEEP pairs. Deterministic. Work: O(F log F) for F faces
// (CGAL's box intersection of the faces' boxes), plus exact tests of the
// triangles of each pair of faces whose boxes overlap and that share no node.
BoundaryCrossings boundary_crossings(const Mesh& mesh, std::size_t keep = 10);

// Cells folded over themselves: two faces of the same cell that share no
// node cross (split and compared exactly as above). A node pushed through
// the cell's opposite side does it while the cell's volume, every face's
// pyramid and every metric can still pass (no gate sees it, nor checkMesh),
// and the cell then overlaps the cells beyond that side: the boundary check
// above cannot see it either, since the faces are internal. CF is
// cell_faces(MESH) (the check has it already). Deterministic; in parallel
// over the cells.
struct FoldedCells {
  std::uint64_t cells = 0;
  std::vector<std::uint64_t> first;  // the first such cells by index, at most as many as asked for
};
FoldedCells folded_cells(const Mesh& mesh, const CellFaces& cf, std::size_t keep = 10);

// Whether the cell whose faces are FACES (of MESH) is folded over itself, the
// test folded_cells() makes of each cell: for callers that move nodes and
// must not fold a cell (layermesh's optimiser). Safe to call from several
// threads at once.
bool cell_folded(const Mesh& mesh, FaceList faces);

// Whether the polygons A and B (corner lists of at least 3, split into
// triangles as above) intersect, exactly. For callers that move nodes and
// must not make faces cross (layermesh); the polygons should share no corner
// (shared corners count as meeting).
bool polygons_cross(const std::vector<std::array<double, 3>>& a, const std::vector<std::array<double, 3>>& b);

// Polygons as a CSR over node indices into POINTS (a mesh's faces, or
// layermesh's wall loops), for move_crosses_anew().
struct PolygonSet {
  const std::uint64_t* offsets = nullptr;  // polygon p: nodes[offsets[p] .. offsets[p + 1])
  const std::uint32_t* nodes = nullptr;
  const std::array<double, 3>* points = nullptr;
};

// The pairs (p, q), p < q, sorted, of the polygons SUBSET of SET that share
// no node and intersect (split and compared as in boundary_crossings()). With
// TOUCHING given (polygons of SUBSET, ascending), only pairs with at least one
// polygon in it: for callers that moved those and know the other pairs.
std::vector<std::pair<std::uint64_t, std::uint64_t>> crossing_polygons(const PolygonSet& set,
                                                                        const std::vector<std::uint64_t>& subset,
                                                                        const std::vector<std::uint64_t>* touching = nullptr);

// Whether node MOVED, now at points[MOVED] and before at BEFORE, makes one of
// the polygons OWN (those around it) cross one of NEAR that it shares no node
// with and did not cross from BEFORE: for optimisers that move wall nodes and
// must not lay one wall over another, which no cell's gates see.
bool move_crosses_anew(const PolygonSet& polygons, std::uint32_t moved, const std::array<double, 3>& before,
                       const std::vector<std::uint64_t>& own, const std::vector<std::uint64_t>& near);

}  // namespace lm
