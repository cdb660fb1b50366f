// mesh2fluent.hpp — an LMSH mesh as an ANSYS FLUENT mesh file (.msh).
// Light header; the format itself is formats/fluent_msh.hpp.
#pragma once

#include <string>

#include "libcommon/tool.hpp"

namespace lm {

struct Mesh2FluentOptions {
  std::string input = "-";   // .lmsh, "-" for stdin
  std::string output = "-";  // .msh, "-" for stdout
  bool binary = false;       // binary sections (FLUENT and VTK read them; OpenFOAM's converter does not)
};

void declare_mesh2fluent_options(Tool& tool, Mesh2FluentOptions& options);
// Reads the mesh, writes the FLUENT file atomically, warns about renamed
// zones, and reports the counts and the rate.
int run_mesh2fluent(const Mesh2FluentOptions& options, RunContext& ctx);

}  // namespace lm
