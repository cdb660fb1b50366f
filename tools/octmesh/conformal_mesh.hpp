// conformal_mesh.hpp — the face-based conformal mesh of a balanced linear octree
// (light header: no OpenVDB).
//
// Where a coarse cell meets four finer ones, its side becomes four faces, and
// every node that lies on the edge of a face (the corner of a finer cell) is in
// that face's node loop, so no node hangs: the coarse cell is a polyhedron,
// every other cell a hexahedron. Nodes are the corners of the leaves; each is
// owned by the leaf whose half-open box contains it (clamped at the domain's
// maximum sides), which numbers the nodes in leaf order without any global
// sort or hash. Requires the 2:1 balance across faces, edges and corners that
// build_balanced_octree() guarantees.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "formats/lmsh.hpp"
#include "tools/octmesh/octree.hpp"

namespace lm {

// The six sides of the domain and of a cell, in this order.
enum Side : int { kXMin = 0, kXMax, kYMin, kYMax, kZMin, kZMax };

struct ConformalMeshSpec {
  // Position of the brick: minimum corner and the edge of one root box per
  // axis (roots may be slightly non-cubic so that an exact box is honoured).
  std::array<double, 3> origin{0, 0, 0};
  std::array<double, 3> root_extent{1, 1, 1};
  std::array<std::int32_t, 6> side_zone{0, 0, 0, 0, 0, 0};  // zone of each domain side
  std::int32_t interior_zone = 0;  // faces between two kept cells
  std::int32_t wall_zone = 0;      // faces between a kept and a dropped cell (refined later by the caller)
};

// Builds the conformal mesh of the leaves with KEEP[i] != 0 into MESH (nodes,
// faces, cell types and keys; zones, cell zones and fields are left to the
// caller) and CELL_LEAF (the leaf index of each cell). Cells are the kept
// leaves in Morton order; faces are grouped by the cell that creates them in
// that order; each face's owner is the lower cell index and its node loop's
// right-hand normal points from owner to neighbour (out of the kept region on
// boundary faces). Nodes are the corners of kept cells and the corners of
// the sub-faces where a kept cell meets finer ones: every node is used.
// Deterministic whatever the number of threads.
void build_conformal_mesh(const LinearOctree& tree, const std::vector<std::uint8_t>& keep,
                          const ConformalMeshSpec& spec, Mesh& mesh,
                          std::vector<std::uint32_t>& cell_leaf);

}  // namespace lm
