// meshcheck.hpp — the judge of a mesh: FLUENT's and OpenFOAM's quality metrics
// (metrics.hpp, exactly as METRICS.md defines them), topology checks, gates with
// an exit code, a table, a JSON report and the worst cells for ParaView.
// Light header: no VTK.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/lmsh.hpp"
#include "libcommon/report.hpp"
#include "libcommon/tool.hpp"
#include "tools/meshcheck/metrics.hpp"

namespace lm {

// The quality gates (defaults: DESIGN.md). A mesh passes when every cell and
// face is inside them and the topology is sound.
struct QualityGates {
  double min_volume = 0;                  // every cell's volume must be above it
  double min_orthogonal_quality = 0.01;   // FLUENT orthogonal quality, per cell
  double max_non_orthogonality = 65;      // OpenFOAM, degrees, internal faces
  double max_skewness = 4;                // OpenFOAM, internal faces
  double max_boundary_skewness = 20;      // OpenFOAM, boundary faces
};

struct MeshcheckOptions {
  std::string input = "-";  // .lmsh, "-" for stdin
  std::string vtk;          // the worst cells and their neighbours, as .vtu
  int worst = 10;           // how many worst cells the table lists
  QualityGates gates;
};

// Topology: what a mesh must be before its metrics mean anything.
struct TopologyCheck {
  std::uint64_t open_cells = 0;            // face area vectors do not sum to zero (checkMesh's test)
  bool boundary_open = false;              // the boundary's area vectors do not sum to zero
  std::uint64_t wrongly_oriented_faces = 0;  // a face pyramid of the wrong sign (owner/neighbour vs orientation)
  std::uint64_t unmatched_boundary_edges = 0;  // a boundary edge not used once each way by two boundary faces
  std::uint64_t duplicate_faces = 0;       // faces with the same node set as an earlier one
  // Nodes at exactly the position of an earlier one. Reported, not a fault in
  // itself: snappyHexMesh splits non-manifold points on purpose, and FLUENT
  // meshes may hold baffles. It is a fault when one cell uses two of them (the
  // cell is collapsed there): collapsed_cells.
  std::uint64_t duplicate_nodes = 0;
  std::uint64_t collapsed_cells = 0;
  std::uint64_t unused_nodes = 0;          // nodes no face uses
  bool ok() const {
    return open_cells == 0 && !boundary_open && wrongly_oriented_faces == 0 && unmatched_boundary_edges == 0 &&
           duplicate_faces == 0 && collapsed_cells == 0 && unused_nodes == 0;
  }
};
TopologyCheck check_topology(const Mesh& mesh, const QualityMetrics& q);

// One gate's outcome: the worst value found and how many entities are outside.
struct GateResult {
  std::string name;     // e.g. "orthogonal quality >= 0.01"
  double worst = 0;     // the worst value in the mesh (NaN when nothing was measured)
  std::uint64_t failing = 0;
  std::int64_t worst_cell = -1;  // a cell where the worst value is (the face's owner for face metrics)
};

struct Assessment {
  QualityMetrics metrics;
  TopologyCheck topology;
  std::vector<GateResult> gates;
  bool passed() const;
};
// Computes the metrics, the topology and the gates.
Assessment assess(const Mesh& mesh, const QualityGates& gates);

// Per cell, 1 when the cell is outside GATES by the same tests assess()
// applies: its volume or orthogonal quality, or one of its internal faces'
// non-orthogonality or skewness (both cells of the face), or one of its
// boundary faces' skewness. Q must be compute_quality(MESH).
std::vector<std::uint8_t> cells_outside_gates(const Mesh& mesh, const QualityMetrics& q, const QualityGates& gates);
// The same verdict from the geometry alone (face and cell centres, areas,
// volumes) and cell_standing(), without the rest of compute_quality(): for
// callers that judge a mesh again and again (layermesh's layer loop).
// Parallel over cells; the result does not depend on the thread count.
std::vector<std::uint8_t> cells_outside_gates(const Mesh& mesh, const QualityGates& gates);

// How far a value is inside its gate, scaled so that 0 is the gate and 1 the
// ideal (a right angle, no skewness, orthogonal quality 1); negative outside,
// NaN when the value is. A value passes its gate exactly when its margin is >= 0.
double orthogonal_quality_margin(double orthogonal_quality, const QualityGates& gates);
double non_orthogonality_margin(double degrees, const QualityGates& gates);
double skewness_margin(double skewness, bool internal_face, const QualityGates& gates);

// Cell C's standing against GATES, from the geometry in FG and CG (metrics.hpp's
// one-entity functions) and its faces FACES: the tests cells_outside_gates()
// applies to C and its faces, each failing test counted, and the smallest margin. A volume not above
// the gate counts as a failing test of margin -1. For optimisers, which compare
// these before and after moving a node; several cells judged together add up
// (failing tests summed, the smallest margin kept).
struct GateStanding {
  std::uint64_t outside = 0;
  double worst = 1;
  void add(const GateStanding& g) {
    outside += g.outside;
    worst = std::min(worst, g.worst);
  }
  // Fewer failing tests is better; with as many, a larger smallest margin
  // (by more than rounding) is.
  bool better_than(const GateStanding& o) const {
    if (outside != o.outside) return outside < o.outside;
    return worst > o.worst + 1e-12;
  }
};
GateStanding cell_standing(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                           FaceList faces, const QualityGates& gates);

// The report's data (the JSON of --report and the table print the same).
Report assessment_report(const Mesh& mesh, const Assessment& a, int worst);
// The plain table for stdout.
std::string assessment_table(const Report& report);

void declare_meshcheck_options(Tool& tool, MeshcheckOptions& options);
// Exit 0 when every gate passes, 1 (CheckFailed) when one does; the table on
// stdout, the report in ctx.report.
int run_meshcheck(const MeshcheckOptions& options, RunContext& ctx);

}  // namespace lm
