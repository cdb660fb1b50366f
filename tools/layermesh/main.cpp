// layermesh — a body-conformal mesh with viscous layers from octmesh's mesh and its field.
//
// Usage:  layermesh [IN.lmsh|-] --sdf IN.vdb [--layers N] [--first-height H | --yplus Y ...]
//                   [--growth G] [-o OUT.lmsh|-]
// Exit status: 0 success, 1 a gate or --min-coverage not met (mesh written), 2 usage,
// 3 bad input, 4 resource limit, 5 internal error.
#include "formats/lmsh.hpp"
#include "formats/vdb_version.hpp"
#include "libcommon/memory.hpp"
#include "tools/layermesh/layermesh.hpp"

int main(int argc, char** argv) {
  // No restart with huge-page malloc (libcommon/memory.hpp), unlike the tools
  // that only read a whole mesh: layermesh builds many mid-sized arrays, which
  // the tunable rounds up to 2 MiB pages each, and the exec loads OpenVDB's
  // libraries twice. Without it, by hand on the benchmark's flange: level 6
  // 2.49-2.67 -> 2.17-2.48 s, level 7 10.2-11.0 -> 8.9-9.3 s, half the system time.
  // What it frees it reuses instead (a dozen rebuilds of the layered mesh).
  lm::reuse_freed_heap();
  lm::LayermeshOptions options;
  lm::Tool tool("layermesh", "Viscous layers on octmesh's mesh, guided by the distance field",
                "layermesh [IN.lmsh|-] --sdf IN.vdb [--layers N] [--first-height H | --yplus Y --reynolds RE "
                "--ref-length L] [--growth G] [-o OUT.lmsh]",
                "Removes the cut cells and the cells too near the wall for the layers, projects the exposed "
                "front onto the surface (phi = 0) along the gradient of the distance field, relaxes the wall "
                "nodes along the surface and grows N layers (first height, growth) from the wall, with one "
                "transition cell from the top layer to the front. Every cell is judged by meshcheck's gates; "
                "where a cell falls outside, its column loses a layer, until every cell passes or none is left; "
                "then the nodes of cells still outside are moved (wall nodes on the surface), cells no move saves "
                "are merged with neighbours into polyhedra, thin cells still outside (where a slot or hole tapers "
                "out below the cells' size) are taken out as if solid, and failing parts cut off in slots go whole. "
                "Where layers end the mesh stays conformal (polyhedra). Wall faces take the zone of the surface they lie on. "
                "The mesh must have been made from this field (provenance).");
  lm::declare_layermesh_options(tool, options);
  tool.add_version_text(lm::vdb_version_text());
  tool.add_version_text(lm::lmsh_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  layermesh blade.lmsh --sdf blade.vdb --layers 5 --first-height 0.01 --growth 1.2 -o blade_layers.lmsh\n"
      "  layermesh wing.lmsh --sdf wing.vdb --yplus 1 --reynolds 3e6 --ref-length 1 --min-coverage 95 -o wing_layers.lmsh");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_layermesh(options, ctx); });
}
