// sdf2stl.hpp — the zero isosurface of a levelmesh .vdb as a binary STL, for
// looking at and for reuse as a sculpting tool surface. Light header.
#pragma once

#include <string>

#include "libcommon/tool.hpp"

namespace lm {

struct Sdf2StlOptions {
  std::string input = "-";   // .vdb, "-" for stdin
  std::string output = "-";  // .stl, "-" for stdout
  double isovalue = 0;       // extract φ = isovalue (world units); 0 is the surface
  double adaptivity = 0;     // 0: every voxel; up to 1: merge flat regions into larger polygons
};

void declare_sdf2stl_options(Tool& tool, Sdf2StlOptions& options);
int run_sdf2stl(const Sdf2StlOptions& options, RunContext& ctx);

}  // namespace lm
