// node_optimiser.hpp — moves the nodes of a finished mesh so that cells outside
// meshcheck's gates come inside them: the issue's "node positions optimised
// against orthogonal quality and skewness, constrained to the surface for wall
// nodes". Light header: no OpenVDB (the wall is a callback).
//
// The method is a local pattern search on each node of a failing cell, judged
// by meshcheck's own gate tests on every cell that uses the node
// (cell_standing(): the number of tests failing, then the smallest margin), so
// a move is taken only when it brings cells inside the gates or, with as many
// outside, lifts the worst of them. Derivative-free on purpose: the metrics are
// minima over faces and have no useful gradient where they fail. Measuring
// with the judge's code, not a proxy, means a move the optimiser takes cannot
// make meshcheck's verdict worse around that node.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "formats/lmsh.hpp"
#include "tools/meshcheck/meshcheck.hpp"

namespace lm {

// What a node may do.
enum class NodeFreedom : std::uint8_t {
  Fixed = 0,  // stays (domain sides, nodes of layer cells whose heights are promised)
  Free,       // anywhere
  OnWall,     // only to points the wall callback accepts (on the surface)
};

struct NodeOptimisation {
  int sweeps = 0;                   // sweeps run
  std::uint64_t moves = 0;          // node moves taken
  std::uint64_t patches = 0;        // patches whose smoothing was kept
  std::uint64_t outside_before = 0; // cells outside the gates before
  std::uint64_t outside_after = 0;  // and after
  std::vector<std::uint8_t> outside; // per cell of the result, 1 where it is outside the gates
};

// Moves, sweep after sweep (at most MAX_SWEEPS per phase), the non-fixed
// nodes of the cells of MESH outside GATES, each by its own search, in batches
// of nodes too far apart to affect each other's cells, each batch searched in
// parallel (batches chosen in node order, so the result does not depend on the
// number of threads); between phases, patches around the cells still outside
// are smoothed as a whole where that helps (tangles no single node undoes).
// ONTO_WALL(p) moves p onto the wall and returns false when it cannot; it is
// called from several threads at once. An OnWall node only goes to points it
// returned (patch smoothing leaves wall nodes), and only where none of its
// boundary faces then crosses a boundary face of the cells around (its cells
// and theirs beside them) that it did not cross before (polygons_cross(): the
// gates do not see a wall laid over another). Stops early when no cell is
// outside. FREEDOM has one entry per node. Topology is untouched.
// OUTSIDE_NOW, when given, is cells_outside_gates() of MESH as it is, which
// spares judging every cell again.
// LEADERS, when given, has per node the node whose moves it follows (itself
// when none): a follower is Fixed and moves by its leader's displacement, as
// the layer nodes of a column move with its wall node, so that the column is
// shifted along the wall whole and its heights stay as asked. A leader's
// search judges its followers' cells too; a leader follows no one.
NodeOptimisation optimise_nodes(Mesh& mesh, const std::vector<NodeFreedom>& freedom,
                                const std::function<bool(std::array<double, 3>&)>& onto_wall,
                                const QualityGates& gates, int max_sweeps,
                                const std::vector<std::uint8_t>* outside_now = nullptr,
                                const std::vector<std::uint32_t>* leaders = nullptr);

}  // namespace lm
