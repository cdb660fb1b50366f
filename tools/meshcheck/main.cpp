// meshcheck — the quality of a mesh, by FLUENT's and OpenFOAM's own metrics, with gates.
//
// Usage:  meshcheck [IN.lmsh|IN.msh|-] [GATES] [--report R.json] [--vtk WORST.vtu]
// Exit status: 0 every gate passes, 1 a gate fails, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "formats/lmsh.hpp"
#include "libcommon/memory.hpp"
#include "tools/meshcheck/meshcheck.hpp"

int main(int argc, char** argv) {
  lm::restart_with_huge_page_malloc();  // it reads whole meshes: libcommon/memory.hpp
  lm::MeshcheckOptions options;
  lm::Tool tool("meshcheck", "The quality of a mesh by FLUENT's and OpenFOAM's metrics, with gates",
                "meshcheck [IN.lmsh|IN.msh|-] [--min-orthogonal-quality Q] [--max-non-orthogonality DEG] "
                "[--max-skewness S] [--max-boundary-skewness S] [--report R.json] [--vtk WORST.vtu]",
                "Computes per cell the volume, FLUENT's orthogonal quality, equiangle skewness (equivolume "
                "skewness for tets) and aspect ratio, and per face OpenFOAM's non-orthogonality and skewness, "
                "flatness and the volume ratio of neighbours, each exactly as the solver's own checker defines "
                "it; checks the topology (closed cells, a watertight and consistently oriented boundary, "
                "face orientation against owner and neighbour, no duplicate or unused nodes or faces); prints "
                "a table of counts, minima, means and maxima, histograms and the worst cells, and judges the "
                "gates. Reads LMSH and FLUENT .msh (ASCII and binary), so other meshers' meshes are judged on "
                "the same scale. Unlike OpenFOAM's checkMesh it exits 1 when a gate fails.");
  lm::declare_meshcheck_options(tool, options);
  tool.add_version_text(lm::lmsh_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  meshcheck blade.lmsh --report quality.json\n"
      "  meshcheck blade.lmsh --min-orthogonal-quality 0.1 --vtk worst.vtu");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_meshcheck(options, ctx); });
}
