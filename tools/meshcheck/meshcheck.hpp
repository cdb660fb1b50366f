// meshcheck.hpp — the judge of a mesh: FLUENT's and OpenFOAM's quality metrics
// (metrics.hpp, exactly as METRICS.md defines them), topology checks, gates with
// an exit code, a table, a JSON report and the worst cells for ParaView.
// Light header: no VTK.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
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
  std::string surface;      // STL/OBJ the mesh was made from: the wall's distance to it, both ways ("" none)
  double feature_angle = 30;  // with SURFACE: degrees between triangle normals that make an edge sharp
  std::string surface_vtk;  // with SURFACE: the surface coloured by its distance to the wall, as .vtp
  double max_surface_distance = 0;  // with SURFACE: gate on the wall's largest distance to it (0: none)
  // Gate: the boundary must not pass through itself (boundary_crossings():
  // boundary faces that share no node must not intersect).
  bool self_intersection = false;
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
// What the metric pass finds about closure and orientation, which the
// topology check reports beside its own findings.
struct ClosureFigures {
  std::uint64_t open_cells = 0;             // cells of openness > kClosedThreshold
  std::array<double, 3> boundary_openness{0, 0, 0};  // QualityMetrics::boundary_openness
  std::uint64_t pyramid_error_faces = 0;    // QualityMetrics::pyramid_error_faces
};
ClosureFigures closure_figures(const QualityMetrics& q);
// Boundary edges, duplicate faces, coincident and unused nodes, with CLOSURE's
// counts. Linear in the mesh's size: faces, nodes and edges are grouped by a
// hash (a counting sort) and only equal hashes are compared exactly.
TopologyCheck check_topology(const Mesh& mesh, const ClosureFigures& closure);
// The part of check_topology() that needs only the mesh (CLOSURE's fields
// left at zero), so that it can run beside the metric pass; then
// with_closure() adds what that pass found.
TopologyCheck check_mesh_topology(const Mesh& mesh);
TopologyCheck with_closure(TopologyCheck t, const ClosureFigures& closure);

// One gate's outcome: the worst value found and how many entities are outside.
struct GateResult {
  std::string name;     // e.g. "orthogonal quality >= 0.01"
  double worst = 0;     // the worst value in the mesh (NaN when nothing was measured)
  std::uint64_t failing = 0;
  std::int64_t worst_cell = -1;  // a cell where the worst value is (the face's owner for face metrics)
};

// A metric's finite values: min, mean, max (NaN when there are none).
struct MetricSummary {
  double min = std::numeric_limits<double>::quiet_NaN();
  double mean = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
  std::uint64_t count = 0;
};

// The statistics of every metric of QualityMetrics, reduced as they are
// computed: what the report shows, without keeping a value per face or cell.
struct QualitySummary {
  // Per cell, over every cell (equivolume skewness over tets only).
  MetricSummary volume, orthogonal_quality, equiangle_skewness, equivolume_skewness, fluent_aspect_ratio,
      checkmesh_aspect_ratio;
  // Per face: non-orthogonality, skewness and volume ratio over internal
  // faces, boundary skewness over boundary faces, flatness over all.
  MetricSummary non_orthogonality, skewness, boundary_skewness, face_flatness, volume_ratio;
  NonOrthogonalityStats non_orthogonality_stats;  // checkMesh's figures (its "average" is acos of the mean cosine)
  double total_volume = 0;                        // every cell's signed volume summed
  // Ten bins of 0.1 over [0, 1], values outside in the end bins, NaN left out.
  std::array<std::uint64_t, 10> orthogonal_quality_histogram{}, equiangle_skewness_histogram{};
  // The cells of lowest orthogonal quality, worst first (NaN before any
  // number, ties by cell index): as many as assess() was asked for.
  std::vector<std::size_t> worst_cells;
  ClosureFigures closure;
};

// Everything assess() finds. The geometry is kept (centres, areas, volumes
// and each cell's faces) for the callers that measure on the mesh afterwards
// and for the figures of single cells (cell_figures).
struct Assessment {
  FaceGeometry faces;
  CellGeometry cells;
  CellFaces cell_faces;
  QualitySummary summary;
  TopologyCheck topology;
  std::vector<GateResult> gates;
  // Wall seconds of each step: the geometry, the face metrics, the cell metrics,
  // the topology. The topology runs beside the other three (its own wall time
  // here), so the four overlap.
  std::array<double, 4> seconds{0, 0, 0, 0};
  bool passed() const;
};
// Computes the metrics, the topology and the gates in fixed blocks on TBB's
// threads: the same figures for any thread count. Keeps WORST_CELLS worst cells.
// The metrics are compute_quality()'s, value for value (the same functions);
// only the means' summation order differs from a serial sum.
Assessment assess(const Mesh& mesh, const QualityGates& gates, std::size_t worst_cells = 10);

// One cell's per-cell metrics (QualityMetrics' cell entries of the same names),
// from the assessment's geometry.
struct CellFigures {
  double orthogonal_quality = 0, equiangle_skewness = 0, non_orthogonality_deg = 0, skewness = 0, volume = 0,
         fluent_aspect_ratio = 0;
};
CellFigures cell_figures(const Mesh& mesh, const Assessment& a, std::size_t c);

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
// The same from geometry the caller already has (an Assessment's, for one).
std::vector<std::uint8_t> cells_outside_gates(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg,
                                              const CellFaces& cf, const QualityGates& gates);

// Per cell of CELLS, whether it is outside GATES (cells_outside_gates()'s
// verdict, by cell_standing()), measuring only those cells, the cells beside
// them and their faces, which is all that verdict reads: for callers that
// judge a few cells of a large mesh. CF must be cell_faces(MESH).
std::vector<std::uint8_t> cells_outside_gates_among(const Mesh& mesh, const CellFaces& cf,
                                                    const std::vector<std::size_t>& cells, const QualityGates& gates);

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
  // A standing summed over some cells only gets worse as cells are added
  // (more failing tests, a smaller smallest margin): once it is not
  // better_than(O), the whole sum will not be either.
};
GateStanding cell_standing(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                           FaceList faces, const QualityGates& gates);

// The report's data (the JSON of --report and the table print the same),
// listing the assessment's worst cells.
Report assessment_report(const Mesh& mesh, const Assessment& a);
// The plain table for stdout.
std::string assessment_table(const Report& report);

void declare_meshcheck_options(Tool& tool, MeshcheckOptions& options);
// Exit 0 when every gate passes, 1 (CheckFailed) when one does; the table on
// stdout, the report in ctx.report.
int run_meshcheck(const MeshcheckOptions& options, RunContext& ctx);

}  // namespace lm
