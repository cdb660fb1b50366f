// mesh2fluent — an LMSH mesh as an ANSYS FLUENT mesh file (.msh).
//
// Usage:  mesh2fluent [IN.lmsh|-] [-o OUT.msh|-] [--binary]
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "formats/lmsh.hpp"
#include "libcommon/memory.hpp"
#include "tools/mesh2fluent/mesh2fluent.hpp"

int main(int argc, char** argv) {
  lm::restart_with_huge_page_malloc();  // it reads whole meshes: libcommon/memory.hpp
  lm::Mesh2FluentOptions options;
  lm::Tool tool("mesh2fluent", "An LMSH mesh as an ANSYS FLUENT mesh file (.msh)",
                "mesh2fluent [IN.lmsh|-] [-o OUT.msh|-] [--binary]",
                "Writes the mesh in FLUENT's mesh format: nodes, cells (hex, wedge, pyramid, tet, polyhedral; "
                "mixed zones), faces (triangles, quadrilaterals, polygons) grouped by zone, and a zone section "
                "per cell and face zone with its FLUENT type (wall, velocity-inlet, pressure-outlet, interior, "
                "fluid, ...). Each face's node order follows FLUENT's right-hand rule toward its first cell; "
                "coordinates are written so they read back exactly. The provenance of the mesh goes into "
                "comment lines. OpenFOAM's fluent3DMeshToFoam reads the ASCII form; --binary writes the "
                "binary sections FLUENT and VTK read.");
  lm::declare_mesh2fluent_options(tool, options);
  tool.add_version_text(lm::lmsh_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  mesh2fluent blade.lmsh -o blade.msh\n"
      "  octmesh part.vdb --level 6 | mesh2fluent --binary -o part.msh");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_mesh2fluent(options, ctx); });
}
