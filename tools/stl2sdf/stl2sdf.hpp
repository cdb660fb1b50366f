// stl2sdf.hpp — STL/OBJ surfaces to a narrow-band signed distance field (.vdb).
//
// The library behind the stl2sdf tool; light header (no OpenVDB), so mains and
// tests that drive it compile quickly. The grid-level API is mesh_to_sdf.hpp.
#pragma once

#include <string>
#include <vector>

#include "libcommon/tool.hpp"

namespace lm {

struct Stl2SdfOptions {
  std::vector<std::string> surfaces;  // "PATH[:ZONE[:BCTYPE]]", "-" for stdin
  std::string output = "-";           // .vdb path, "-" for stdout
  double voxel = 0;                   // voxel size in world units; 0: from resolution
  int resolution = 256;               // voxels across the largest extent (when voxel is 0)
  double band = 5;                    // narrow-band half width, in voxels, each side
  bool check_input = false;           // diagnose the input surfaces (open edges, ...)
  bool measure = false;               // add enclosed volume and area to the report
};

// Declares the options of stl2sdf on TOOL, bound to OPTIONS.
void declare_stl2sdf_options(Tool& tool, Stl2SdfOptions& options);

// Runs stl2sdf: reads, converts, writes atomically, fills ctx.report.
// Returns 0; throws lm::Error subclasses on failure.
int run_stl2sdf(const Stl2SdfOptions& options, RunContext& ctx);

}  // namespace lm
