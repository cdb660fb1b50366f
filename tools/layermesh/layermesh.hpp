// layermesh.hpp — the layermesh tool: a body-conformal mesh with viscous layers
// from octmesh's mesh and the distance field it was made from (the paper's
// section IV, Figure 7). Light header (no OpenVDB).
//
// The steps (layermesh.cpp): check that the mesh was made from this field
// (provenance); widen the field's band so that it reaches the front; remove
// the cut cells and every kept cell with a node closer to the wall than the
// layers' total thickness plus half its edge; take the front (layers.hpp,
// repaired to a closed manifold); project each front node onto phi = 0 along
// the gradient, iterated, and relax the surface nodes tangentially (each moved
// halfway to its neighbours' mean and projected again); give each front face
// as many layers as the gap above its nodes holds; build the columns; judge
// every cell with meshcheck's metrics and take a layer off each column with a
// cell outside the gates, until all pass or no layer is left to take; write
// LMSH with the report (coverage per zone, heights, cells by type, quality).
#pragma once

#include <string>

#include "libcommon/tool.hpp"

namespace lm {

struct LayermeshOptions {
  std::string input = "-";    // .lmsh from octmesh; "-": stdin
  std::string sdf;            // the .vdb octmesh read
  std::string output = "-";   // .lmsh
  int layers = 5;
  double first_height = 0;    // 0: from --yplus, else automatic
  double growth = 1.2;
  double yplus = 0;           // target y+ of the first cell (0: not used)
  double reynolds = 0;        // Reynolds number on --ref-length
  double ref_length = 0;      // reference length of the Reynolds number
  double velocity = 0;        // free-stream speed (with --viscosity: the Reynolds number)
  double viscosity = 0;       // kinematic viscosity
  int relax = 15;             // tangential relaxation sweeps of the surface nodes
  int edge_relax = 6;         // and after the creases are found, the crease nodes staying
  int smooth_front = 10;      // smoothing sweeps of the front before it is projected
  int optimise = 10;          // sweeps of node optimisation against the gates at the end
  int merge = 4;              // rounds of merging the cells still outside the gates
  int fill = 24;              // rounds of taking out thin cells still outside the gates, or whose walls cross
  bool no_tetrahedra = false;  // leave the room of the cells taken out empty (else TetGen fills it where it passes)
  double min_quality = 0.15;  // orthogonal quality every cell keeps
  double min_coverage = 0;    // percent of wall area with every layer; below it exit 1
  int threads = 0;
};

void declare_layermesh_options(Tool& tool, LayermeshOptions& options);

// First-cell height for a y+ target on a flat plate: Schlichting's skin
// friction Cf = (2 log10(Re) - 0.65)^-2.3, u_tau = U sqrt(Cf / 2), so
// y = y+ nu / u_tau = y+ L / (Re sqrt(Cf / 2)). Throws UsageError unless
// Re > 1 and L > 0.
double first_height_for_yplus(double yplus, double reynolds, double ref_length);

int run_layermesh(const LayermeshOptions& options, RunContext& ctx);

}  // namespace lm
