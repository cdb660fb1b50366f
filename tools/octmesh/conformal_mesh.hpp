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

// ---- The same mesh slice by slice (the parallel path) ----------------------
//
// A rank holds a VIEW: its local leaves [begin, end) of the Morton order and
// the ghost leaves of other ranks that touch them, all sorted; per view leaf
// KEEP, and after the first pass the node masks, the global id of each leaf's
// first node and the global cell id (-1: not kept), local ones computed here
// and ghost ones received from their ranks. The slices' meshes, written in
// rank order (formats/lmsh.hpp, LmshLayout), are byte for byte the whole mesh.

// Pass 1: the node masks of the local leaves (index i - begin), from the
// corners and sub-face corners of every kept leaf of the view.
std::vector<std::uint32_t> local_node_masks(const LinearOctree& view, const std::vector<std::uint8_t>& keep,
                                            std::size_t begin, std::size_t end);

// Throws ResourceError unless the node ids fit 32 bits and the cell ids 31
// (the per-leaf numbering arrays below hold them so, 8 bytes per leaf less
// than 64-bit ones, at the face pass's peak of memory).
void check_mesh_numbering(std::uint64_t nodes, std::uint64_t cells);

// The nodes (set bits of MASKS) and the kept cells of leaves [begin, end).
struct LeafCounts {
  std::uint64_t nodes = 0, cells = 0;
};
LeafCounts count_nodes_and_cells(const std::vector<std::uint32_t>& masks, const std::vector<std::uint8_t>& keep,
                                 std::size_t begin, std::size_t end);

// Numbers leaves [begin, end) in order from FIRST_NODE and FIRST_CELL:
// NODE_BASE[i] the id of leaf i's first node, CELL_ID[i] its cell's id (left
// as it is where the leaf is not kept). The totals must have passed
// check_mesh_numbering.
void number_leaves(const std::vector<std::uint32_t>& masks, const std::vector<std::uint8_t>& keep, std::size_t begin,
                   std::size_t end, std::uint64_t first_node, std::uint64_t first_cell,
                   std::vector<std::uint32_t>& node_base, std::vector<std::int32_t>& cell_id);

// Pass 2: the local kept cells' faces (node ids and cell ids global), the
// local leaves' nodes and the local cells, into PART; CELL_LEAF gets the view
// index of each local cell.
void build_slice_mesh(const LinearOctree& view, const std::vector<std::uint8_t>& keep,
                      const std::vector<std::uint32_t>& masks, const std::vector<std::uint32_t>& node_base,
                      const std::vector<std::int32_t>& cell_id, const ConformalMeshSpec& spec, std::size_t begin,
                      std::size_t end, Mesh& part, std::vector<std::uint32_t>& cell_leaf);

// The position of node NODE (a global id) of the view: the node of the view
// leaf whose ids hold it (MASKS and NODE_BASE per view leaf, as for
// build_slice_mesh), exactly as build_slice_mesh places it. Throws
// InternalError when no view leaf owns it.
std::array<double, 3> node_position(const LinearOctree& view, const std::vector<std::uint32_t>& masks,
                                    const std::vector<std::uint32_t>& node_base, const ConformalMeshSpec& spec,
                                    std::uint64_t node);

// The leaves outside [begin, end) that touch one inside (faces, edges,
// corners): a range's ghosts, found in a whole tree.
std::vector<std::size_t> touching_leaves(const LinearOctree& tree, std::size_t begin, std::size_t end);
// The same, looking only around the leaves NEAR_EDGE of [begin, end) (the
// others are known to touch none outside).
std::vector<std::size_t> touching_leaves(const LinearOctree& tree, std::size_t begin, std::size_t end,
                                         const std::vector<std::size_t>& near_edge);

}  // namespace lm
