// octmesh.hpp — the octmesh tool: a balanced octree mesh from a distance field.
// Light header (no OpenVDB): the command-line pieces the tests call, and run.
//
// The pipeline (octmesh.cpp): read the .vdb; choose the domain (the surface's
// box grown by --grow, or --domain) and a brick of nearly cubic roots; seed
// the finest cells from the band voxels (surface level per zone) and from the
// user regions; build the balanced linear octree bottom-up (octree.hpp);
// classify each leaf fluid, solid or cut from phi; keep the chosen region;
// build the conformal face-based mesh (conformal_mesh.hpp); give the faces
// their zones and write LMSH.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "formats/zones.hpp"
#include "libcommon/morton.hpp"
#include "libcommon/parallel.hpp"
#include "libcommon/tool.hpp"

namespace lm {

struct OctmeshOptions {
  std::vector<std::string> inputs;   // zero or one .vdb; none or "-": stdin
  std::string output = "-";          // .lmsh
  std::string level = "6";           // "L" or "L,zone=L,..." (surface level per zone)
  std::string domain;                // X0,Y0,Z0,X1,Y1,Z1; empty: grown surface box
  double grow = 1.5;                 // domain = surface box scaled about its centre
  int roots = 0;                     // root boxes along the domain's longest axis; 0: automatic
  std::string boundary;              // side=name[:bctype],... (sides xmin..zmax, all)
  std::string seed_point;            // X,Y,Z: keep the region containing it
  std::string keep = "fluid";        // fluid | solid
  int cells_between_levels = 1;      // grading, >= 1
  int surface_cells = 1;             // cells of the surface level out from the surface, the cut one counted; >= 1
  std::vector<std::string> regions;  // box:...:L, sphere:...:L, cylinder:...:L
  double curvature = 0;              // |laplacian(phi)| * cell edge above it: one level more; 0 off
  int curvature_level = -1;          // most the curvature may refine to; -1: surface level + 2
  int gap_cells = 0;                 // cells across thin gaps of the kept side; 0 off
  int gap_level = -1;                // most the gaps may refine to; -1: surface level + 2
  double max_cells = 0;              // 0: no budget
  std::string vtk;                   // optional .vtu for ParaView
  int threads = 0;                   // 0: all cores
};

void declare_octmesh_options(Tool& tool, OctmeshOptions& options);

// Surface levels: a default and per-zone overrides, e.g. "8,dust_hole=10".
struct LevelSpec {
  int default_level = -1;             // -1: not given (then every zone must be named)
  std::map<std::string, int> by_zone;  // zone name -> level
};
// Throws UsageError for a malformed spec or a level outside [0, kMaxLevel].
LevelSpec parse_level_spec(const std::string& text);

// The six domain sides' zones: default "farfield" (pressure-far-field) on all.
// "xmin=inlet:velocity-inlet,xmax=outlet:pressure-outlet,all=walls:wall" —
// "all" sets every side not named otherwise. Throws UsageError.
std::array<Zone, 6> parse_boundary_spec(const std::string& text);

// A refinement region: every cell whose centre lies inside gets at least LEVEL.
// A wake is the geometry's bounding box swept LENGTH along DIRECTION (a unit
// vector): the cells behind the body in the flow; run_octmesh sets its box
// (a, b) from the surface once the field is read.
struct RefinementRegion {
  enum Kind { Box, Sphere, Cylinder, Wake } kind = Box;
  std::array<double, 3> a{0, 0, 0};  // box min / sphere centre / cylinder axis start / wake: body box min
  std::array<double, 3> b{0, 0, 0};  // box max / cylinder axis end / wake: body box max
  double radius = 0;                 // sphere, cylinder
  std::array<double, 3> direction{1, 0, 0};  // wake: unit flow direction
  double length = 0;                         // wake: how far downstream
  int level = 0;
  bool contains(const std::array<double, 3>& p) const;
  // Axis-aligned bounds of the region.
  void bounds(std::array<double, 3>& lo, std::array<double, 3>& hi) const;
  double volume() const;
};
// "box:X0,Y0,Z0,X1,Y1,Z1:L", "sphere:CX,CY,CZ,R:L", "cylinder:X0,Y0,Z0,X1,Y1,Z1,R:L",
// "wake:DX,DY,DZ,LENGTH:L" (the body's box swept LENGTH along DX,DY,DZ).
RefinementRegion parse_region(const std::string& text);

// The domain and its brick of roots.
struct OctmeshDomain {
  std::array<double, 3> lo{0, 0, 0}, hi{1, 1, 1};  // the box
  Brick brick;                                     // roots per axis
  std::array<double, 3> root_extent{1, 1, 1};       // edge of one root box per axis
  // Edge of a level-LEVEL cell along AXIS.
  double cell_edge(int axis, int level) const;
};
// Roots: ROOTS along the longest side, round(extent / root) (>= 1) along the
// others, each root box = extent / count, so the box is honoured exactly and
// the roots are as close to cubes as whole counts allow.
OctmeshDomain make_domain(const std::array<double, 3>& lo, const std::array<double, 3>& hi, int roots);
// The fewest roots along the longest side (1..16) whose boxes have edges
// within a factor 1.25 of each other, else the count with the best ratio.
int automatic_roots(const std::array<double, 3>& lo, const std::array<double, 3>& hi);

// One process (all of the octree here), or one rank of COMM under mpirun:
// every rank runs this with the same options and the output is the same
// bytes for any number of ranks (tools/octmesh/distributed.hpp).
int run_octmesh(const OctmeshOptions& options, RunContext& ctx);
int run_octmesh(const OctmeshOptions& options, RunContext& ctx, const Comm& comm);

}  // namespace lm
