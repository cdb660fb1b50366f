// sdf2stl — the zero isosurface of a levelmesh .vdb as a binary STL.
//
// Usage:  sdf2stl [IN.vdb|-] [-o OUT.stl] [--isovalue D] [--adaptivity A]
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "formats/vdb_version.hpp"
#include "tools/sdf2stl/sdf2stl.hpp"

int main(int argc, char** argv) {
  lm::Sdf2StlOptions options;
  lm::Tool tool("sdf2stl", "The zero isosurface of a levelmesh .vdb as a binary STL",
                "sdf2stl [IN.vdb|-] [-o OUT.stl] [OPTIONS]",
                "Triangles face out of the solid. Use it to look at a field, or to reuse a "
                "sculpted shape as a tool surface.");
  lm::declare_sdf2stl_options(tool, options);
  tool.add_version_text(lm::vdb_version_text());
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_sdf2stl(options, ctx); });
}
