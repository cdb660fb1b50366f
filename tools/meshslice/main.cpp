// meshslice — a PNG of a cut plane through a levelmesh mesh (.lmsh).
//
// Usage:  meshslice [IN.lmsh|-] [--axis x|y|z] [--at POS] [--window U0,V0,U1,V1]
//                   [--width PX] [--colour FIELD | --values FILE] [--range LO,HI] [-o OUT.png]
// Colours: cut cells orange, other cells grey-blue (or --colour FIELD, or the
// per-cell numbers of --values FILE, on a blue-white-red map), mesh lines dark
// grey, no cell white.
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include <string>

#include "libcommon/memory.hpp"
#include "tools/meshslice/meshslice.hpp"

int main(int argc, char** argv) {
  lm::restart_with_huge_page_malloc();  // it reads whole meshes: libcommon/memory.hpp
  lm::MeshSliceOptions options;
  lm::Tool tool("meshslice", "A PNG of a cut plane through a levelmesh mesh (.lmsh)",
                "meshslice [IN.lmsh|-] [--axis x|y|z] [--at POS] [--window U0,V0,U1,V1] [--width PX] "
                "[--colour FIELD | --values FILE] [--range LO,HI] [-o OUT.png]",
                "Fills every cell the plane crosses (cut cells orange, the others grey-blue, or the cell "
                "field of --colour, or the per-cell numbers of --values, from blue through white to red "
                "over their range in the slice or --range) and draws "
                "the mesh lines where the plane meets the faces in dark grey; white where there is no "
                "cell. A z cut shows x across and y up, an x cut y and z, a y cut x and z.");
  lm::declare_meshslice_options(tool, options);
  tool.add_version_text(lm::lmsh_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  meshslice blade.lmsh --axis x --at -2.2 --window=-3,140,8,150 -o tip.png\n"
      "  meshslice blade.lmsh --axis z --at 147.1 --colour level -o levels.png\n"
      "  meshslice blade.lmsh --values blade.flow/speed.txt --range 0,3 --axis y --at 2.4 -o speed.png");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_meshslice(options, ctx); });
}
