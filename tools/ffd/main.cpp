// ffd — free-form deformation (Sederberg–Parry) of a distance field or a surface.
//
// Usage:  ffd [IN.vdb|IN.stl|IN.obj|-] --lattice L,M,N [--box X0,Y0,Z0,X1,Y1,Z1]
//             --move I,J,K=DX,DY,DZ ... [--moves FILE] [-o OUT]
// A lattice of control points over the box; moving them deforms everything inside.
// A move that folds the map (Jacobian <= 0 somewhere) is refused, exit 3, no output.
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "formats/vdb_version.hpp"
#include "tools/ffd/ffd.hpp"

int main(int argc, char** argv) {
  lm::FfdOptions options;
  lm::Tool tool("ffd", "Free-form deformation of a distance field (.vdb) or a surface (STL/OBJ)",
                "ffd [IN.vdb|IN.stl|IN.obj|-] --lattice L,M,N [--box ...] --move I,J,K=DX,DY,DZ ... [-o OUT]",
                "A trivariate Bernstein lattice of L x M x N control points spans the box; each control "
                "point moved by a displacement drags the space around it. On a field, each voxel samples "
                "phi at its undeformed point (Newton inversion of the map) and the band is re-distanced; "
                "zones travel with phi. On a surface the vertices move and zones are kept. Control points "
                "are numbered from 0 along x, y, z; '*' stands for all of an axis.");
  lm::declare_ffd_options(tool, options);
  tool.add_version_text(lm::vdb_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  ffd tip.vdb --lattice 3,3,3 --box 0,0,9,4,1,10 --move '*,*,1=0,0,-0.2' -o deeper.vdb\n"
      "  ffd part.stl --lattice 2,2,2 --move 1,1,1=0.5,0,0 -o sheared.obj");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_ffd(options, ctx); });
}
