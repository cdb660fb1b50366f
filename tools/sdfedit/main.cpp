// sdfedit — sculpt a distance field (.vdb) with virtual tools: CSG with spheres,
// boxes, cylinders, capsules, cones, tori, half-spaces, STL surfaces and other
// fields, patterns of copies along curves, offset, smoothing and rebuilding.
//
// Usage:  sdfedit [IN.vdb|-] OPERATION... [-o OUT.vdb|-]
// Operations run in the order given; the tool's surface becomes its own zone.
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "formats/vdb_version.hpp"
#include "tools/sdfedit/sdfedit.hpp"

int main(int argc, char** argv) {
  lm::SdfeditOptions options;
  lm::Tool tool("sdfedit", "Sculpt a distance field (.vdb) with virtual tools",
                "sdfedit [IN.vdb|-] OPERATION... [-o OUT.vdb|-]",
                "CSG is voxel-wise: union min(phi, tool), subtraction max(phi, -tool), intersection "
                "max(phi, tool); where the tool's surface wins, the zone grid takes the tool's zone. "
                "Each edit re-distances the blocks it changed, so the band is an exact distance field "
                "again. TOOL is one word of kind and key=value fields, e.g. "
                "'cylinder r=0.5 h=4 at=1,2,3 axis=0,0,1 zone=dust_hole:wall' (tools/sdfedit/README.md).");
  lm::declare_sdfedit_options(tool, options);
  tool.add_version_text(lm::vdb_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  sdfedit part.vdb --subtract 'cylinder r=0.5 h=10 axis=1,0,0 zone=hole' -o drilled.vdb\n"
      "  stl2sdf part.stl | sdfedit --union 'sphere r=2 at=0,0,5' --offset 0.1 > out.vdb\n"
      "  sdfedit blade.vdb --script holes.txt -o cooled.vdb");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_sdfedit(options, ctx); });
}
