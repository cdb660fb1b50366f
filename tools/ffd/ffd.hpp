// ffd.hpp — Sederberg–Parry free-form deformation of fields (.vdb) and surfaces
// (STL/OBJ). Light header (no OpenVDB); the lattice is lattice.hpp, the field
// deformation deform_field.hpp.
#pragma once

#include <string>
#include <vector>

#include "formats/surface.hpp"
#include "libcommon/tool.hpp"
#include "tools/ffd/lattice.hpp"

namespace lm {

struct FfdOptions {
  std::vector<std::string> inputs;  // zero or one: .vdb, or STL/OBJ (optionally .gz); none or "-": stdin
  std::string output = "-";         // same kind as the input; a surface goes out as .obj or .stl by name
  std::string lattice = "4,4,4";    // control points per axis
  std::string box;                  // XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX; empty: the input's bounding box
  std::vector<std::string> moves;   // I,J,K=DX,DY,DZ ('*' for all of an axis)
  std::string moves_file;           // one move per line
};

void declare_ffd_options(Tool& tool, FfdOptions& options);

// Builds the lattice of OPTIONS over BOX_MIN..BOX_MAX, applying every move (the
// command line's, then MOVES_TEXT: the moves file's content, read by the caller). Throws UsageError, or BadInputError for a bad
// moves file, and BadInputError naming the control point when the map folds.
FfdLattice ffd_lattice(const FfdOptions& options, const std::string& moves_text, const Vec3& box_min,
                       const Vec3& box_max);

// Moves every vertex of SURFACE by LATTICE (zones kept).
void deform_surface(Surface& surface, const FfdLattice& lattice);

int run_ffd(const FfdOptions& options, RunContext& ctx);

}  // namespace lm
