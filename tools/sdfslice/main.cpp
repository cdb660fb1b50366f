// sdfslice — a PNG of a cut plane through a levelmesh distance field.
//
// Usage:  sdfslice [IN.vdb|-] [--axis x|y|z] [--at POS] [--width PX] [-o OUT.png]
// Colours: blue inside, red outside (pale beyond the narrow band); the zero
// contour in the colour of its zone (listed with -v and in --report).
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "formats/vdb_version.hpp"
#include "tools/sdfslice/sdfslice.hpp"

int main(int argc, char** argv) {
  lm::SdfSliceOptions options;
  lm::Tool tool("sdfslice", "A PNG of a cut plane through a levelmesh distance field",
                "sdfslice [IN.vdb|-] [OPTIONS] [-o OUT.png]",
                "Blue is inside, red outside, pale beyond the narrow band; the zero contour is "
                "drawn in the colour of the zone that owns it.");
  lm::declare_sdfslice_options(tool, options);
  tool.add_version_text(lm::vdb_version_text());
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_sdfslice(options, ctx); });
}
