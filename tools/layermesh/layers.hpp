// layers.hpp — the mesh side of layermesh (light header: no OpenVDB): the front
// left when cells are removed from an octree mesh, and the body-conformal mesh
// of columns built between that front and the surface.
//
// The picture (the paper's Figure 7): removing the cut cells (and the kept
// cells too close to the wall for the layers) exposes a front of faces. Each
// front node v has a surface point S_v (its projection onto phi = 0, found by
// the caller from the distance field) and a unit normal there. Each front face
// f becomes a column: n_f layer cells stacked on the surface face (the front
// face's loop through the S nodes), each layer's nodes at S_v + normal_v z_k
// (z_k the cumulative layer heights), and one transition cell from the top
// layer up to the front face itself, which stays as the octree left it. A
// face with n_f = 0 is one cell from the surface to the front.
//
// Layer counts may differ from face to face: a node carries the layers of
// its most layered face (n_v = max over its faces), and where two columns of
// different counts meet, their side is split at every level either column has,
// every face listing the layer nodes along its edges (as octmesh's coarse faces
// list the nodes of finer neighbours). So the mesh stays conformal with no
// hanging node wherever layers end: the cells there are polyhedra.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/lmsh.hpp"
#include "tools/meshcheck/meshcheck.hpp"

namespace lm {

// The faces between kept and removed cells.
struct LayerFront {
  std::vector<std::uint32_t> nodes;           // front node i is mesh node nodes[i] (ascending)
  std::vector<std::uint64_t> face_offsets{0};  // CSR over face_nodes
  std::vector<std::uint32_t> face_nodes;      // front-node indices; right-hand normal toward the removed side
  std::vector<std::uint64_t> mesh_face;       // the mesh face each front face is
  std::vector<std::int64_t> kept_cell;        // the kept cell on its other side
  // Each front edge once: its nodes (a, b) as they follow each other in
  // face[0]'s loop, and the two faces that share it (face[1] has b before a).
  struct Edge {
    std::uint32_t a = 0, b = 0;
    std::uint32_t face[2] = {0, 0};
  };
  std::vector<Edge> edges;

  std::size_t face_count() const { return mesh_face.size(); }
};

// Why a front cannot carry columns (what extract_front() refuses).
struct FrontRefusal {
  std::string reason;            // empty: none
  std::array<double, 3> at{0, 0, 0};  // where
};

// The front of MESH once the cells with REMOVED[c] != 0 are gone. Where the
// front is not a closed 2-manifold (an edge with four front faces, a node
// where two sheets of front touch), the kept cells at that place are removed
// too, repeatedly, so that every front edge has exactly two faces and every
// front node one fan of faces around it; REPAIRED counts those cells. A
// removed cell with a face on the domain's boundary (a boundary face on the
// mesh's bounding box: the wall region reaches the domain side) and a front
// edge with one face are refused (REFUSAL says where); the front is then
// empty. Deterministic.
LayerFront extract_front(const Mesh& mesh, std::vector<std::uint8_t>& removed, std::uint64_t& repaired,
                         FrontRefusal& refusal);

// Cumulative layer heights z_0 = 0, z_k = z_{k-1} + first * growth^(k-1), k = 1..layers.
std::vector<double> layer_heights(int layers, double first, double growth);

// The stack a column node has ROOM for (its gap to the front, less what the
// transition cell above needs): the most layers, up to LAYERS, whose FIRST
// height fits at a growth of at least 1; their growth the requested GROWTH
// where that whole stack fits, else the one at which the stack fills ROOM.
// The first height never changes (it sets y+): in a narrow gap the layers
// grow more slowly instead of ending. Cumulative heights z_0 = 0 .. z_n as
// layer_heights(); n = 0 (one value) when not even the first layer fits.
std::vector<double> fitted_layer_heights(int layers, double first, double growth, double room);

// Where the columns stand: per front node its surface point and unit normal
// (toward the kept side), per front face its wall zone and its layer count.
struct ColumnSpec {
  std::vector<std::array<double, 3>> surface, normal;  // per front node
  std::vector<std::int32_t> wall_zone;                 // per front face: its surface face's zone
  std::vector<int> layers;                             // per front face: n_f, 0..heights.size() - 1
  std::vector<double> heights;                         // layer_heights(): the requested stack
  // Optional, per front node: its own cumulative heights (heights.size()
  // values per node, node-major; those above the node's layer count unused),
  // where a gap holds the layers only at a smaller growth
  // (fitted_layer_heights). Empty: heights at every node.
  std::vector<double> node_heights;
  // Optional, per front node: the front node whose surface node it shares
  // (itself, or a lower index), where several front nodes land on one point
  // of a convex edge or corner. Nodes that share carry no layers. Empty: none.
  std::vector<std::uint32_t> same_as;

  // Front node V's cumulative height of level K (0 .. heights.size() - 1):
  // its own where node_heights is given, else the requested stack's.
  double height(std::size_t v, int k) const {
    return node_heights.empty() ? heights[std::size_t(k)] : node_heights[v * heights.size() + std::size_t(k)];
  }
};

// The faces of FRONT whose surface loop, with the nodes SAME_AS joins, would
// keep a repeated node after dropping consecutive repeats (a loop the join
// cannot collapse cleanly); build_layered_mesh refuses those joins.
std::vector<std::uint32_t> faces_badly_joined(const LayerFront& front, const std::vector<std::uint32_t>& same_as);

// The loop LOOP with consecutive repeats dropped (cyclically).
void drop_repeats(std::vector<std::uint32_t>& loop);

// A front face whose surface loop collapsed (joined nodes) has no wall face.
constexpr std::uint64_t kNoWallFace = ~std::uint64_t(0);

// What each cell of the layered mesh is.
struct LayeredCells {
  std::vector<std::int64_t> column;      // per cell: its front face, -1 for the octree cells kept
  std::vector<std::int32_t> layer;       // per cell: 1..n_f for layer cells, 0 transition and octree cells
  std::vector<std::uint64_t> wall_face;  // per front face: its surface face in the mesh, kNoWallFace where it collapsed
  std::int64_t first_column_cell = 0;    // cells before it are the octree's
  // Per kept node (the layered mesh's first nodes): its node in the octree
  // mesh, through which the layer loop keeps moves of those nodes for the
  // next rebuild. build_layered_mesh() fills it; nothing after it keeps it.
  std::vector<std::uint32_t> kept_node_source;
  // Per front node: its surface node in the layered mesh (a joined node: the
  // one it shares), its layer k's node that plus k. Filled and kept as
  // kept_node_source is.
  std::vector<std::uint32_t> surface_node;
};

// The layered mesh: MESH's kept cells (in order, faces unchanged) and the
// columns of every front face (in front order). ZONES is the zone table to
// choose from: every zone that a face or cell of the result uses is listed in
// OUT.zones, in ZONES' order. Node order: the kept nodes in order, then per
// front node its surface node and its layer nodes. Fields: cell "layer" (as
// LayeredCells::layer) and "level" (octree level, -1 for column cells).
// OUT.provenance is left to the caller. Throws InternalError when SPEC does not
// fit FRONT.
void build_layered_mesh(const Mesh& mesh, const std::vector<std::uint8_t>& removed, const LayerFront& front,
                        const ColumnSpec& spec, const std::vector<MeshZone>& zones, Mesh& out,
                        LayeredCells& cells);

// The layer count each front node carries: the most of its faces'.
std::vector<int> node_layers(const LayerFront& front, const std::vector<int>& face_layers);

// The front's nodes' neighbours along front edges (CSR: offsets per front node).
void front_neighbours(const LayerFront& front, std::vector<std::uint32_t>& offsets,
                      std::vector<std::uint32_t>& neighbours);

// The front faces around each front node, in face order (CSR: offsets per front node).
void front_faces_at_nodes(const LayerFront& front, std::vector<std::uint32_t>& offsets,
                          std::vector<std::uint32_t>& faces);

// cells_outside_gates() of LAYERED (build_layered_mesh() of MESH, REMOVED and
// FRONT with layer counts LAYERS, its cells described by CELLS), from
// BEFORE, the verdict on the mesh built from the same with LAYERS_BEFORE
// instead. Only cells whose geometry or whose neighbours' centres can differ
// are judged again: the cells of every column within two rings of nodes of
// one whose count changed, and the octree cells on the front faces of those
// within one ring. Everything else is the same to the bit: octree cells keep
// their faces and numbers, a column's cells are its own nodes' stacks and its
// neighbours', and each list of faces keeps its order. FACE_OFFSETS and
// FACES_AT_NODES are front_faces_at_nodes() of FRONT.
std::vector<std::uint8_t> rejudge_layered_mesh(const Mesh& layered, const LayeredCells& cells, const LayerFront& front,
                                               const std::vector<std::uint32_t>& face_offsets,
                                               const std::vector<std::uint32_t>& faces_at_nodes,
                                               const std::vector<std::uint8_t>& removed,
                                               const std::vector<int>& layers, const std::vector<int>& layers_before,
                                               const std::vector<std::uint8_t>& before, const QualityGates& gates);

}  // namespace lm
