// stl2sdf — STL/OBJ surfaces to a narrow-band signed distance field (.vdb).
//
// Usage:  stl2sdf [OPTIONS] SURFACE[:ZONE[:BCTYPE]]... [-o OUT.vdb]
// Writes the `surface` level set (inside negative) and the `zone` grid, signed
// correctly for leaky, self-intersecting, badly oriented and nested-shell input.
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "formats/vdb_version.hpp"
#include "tools/stl2sdf/stl2sdf.hpp"

int main(int argc, char** argv) {
  lm::Stl2SdfOptions options;
  lm::Tool tool("stl2sdf", "STL/OBJ surfaces to a narrow-band signed distance field (.vdb)",
                "stl2sdf [OPTIONS] SURFACE[:ZONE[:BCTYPE]]... [-o OUT.vdb]",
                "The sign is decided by voting the crossing parity of grid lines along x, y and z, "
                "so leaky, self-intersecting and inconsistently oriented surfaces and sealed internal "
                "cavities come out right (docs/sign.md).");
  lm::declare_stl2sdf_options(tool, options);
  tool.add_version_text(lm::vdb_version_text());
  tool.add_epilogue("Example:\n  stl2sdf blade.stl.gz:wall_blade:wall --resolution 256 -o blade.vdb");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_stl2sdf(options, ctx); });
}
