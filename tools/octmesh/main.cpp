// octmesh — a bottom-up, Morton-ordered, 2:1-balanced octree mesh from a distance field.
//
// Usage:  octmesh [IN.vdb|-] [--level L,zone=L,...] [--domain ...|--grow F] [--boundary ...]
//                 [--seed-point X,Y,Z] [--region ...] [-o OUT.lmsh|-] [--vtk OUT.vtu]
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit (cell budget), 5 internal error.
#include <algorithm>
#include <thread>

#include "formats/lmsh.hpp"
#include "formats/vdb_version.hpp"
#include "libcommon/memory.hpp"
#include "tools/octmesh/octmesh.hpp"

int main(int argc, char** argv) {
  lm::use_one_malloc_arena();  // before MPI's and TBB's threads: libcommon/memory.hpp
  lm::reuse_freed_heap();
  lm::MpiSession mpi(argc, argv);  // under mpirun: one rank of the job
  lm::OctmeshOptions options;
  lm::Tool tool("octmesh", "Octree mesh (LMSH) from a distance field (.vdb)",
                "octmesh [IN.vdb|-] [--level L,zone=L,...] [--domain X0,Y0,Z0,X1,Y1,Z1 | --grow F] "
                "[--boundary side=zone:type,...] [--seed-point X,Y,Z] [-o OUT.lmsh]",
                "Refines a brick of root cubes bottom-up: every cell the surface passes through gets the "
                "surface level of its zone, regions get theirs, and the octree is balanced 2:1 across faces, "
                "edges and corners (with --cells-between-levels cells of each level between changes). Each "
                "cell is fluid, solid or cut by phi; the kept side (or the region of --seed-point) is written "
                "as a conformal face-based mesh: where a coarse cell meets four finer ones its side becomes "
                "four faces, so no node hangs. Cut cells are kept and flagged (field 'cut') for layermesh; "
                "faces toward the dropped side take the zone of the surface nearest to them.");
  lm::declare_octmesh_options(tool, options);
  tool.add_version_text(lm::vdb_version_text());
  tool.add_version_text(lm::lmsh_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  octmesh blade.vdb --level 7,tip=8 --boundary zmin=inlet:velocity-inlet,zmax=outlet:pressure-outlet -o blade.lmsh\n"
      "  octmesh part.vdb --level 6 --seed-point 0,0,50 --region box:-1,-1,0,1,1,20:7 --vtk part.vtu -o part.lmsh");
  const int code = tool.run(argc, argv, [&](lm::RunContext& ctx) {
    // Ranks on one machine share its cores unless --threads says otherwise.
    if (options.threads == 0 && mpi.local_ranks() > 1)
      options.threads = std::max(1, int(std::thread::hardware_concurrency()) / mpi.local_ranks());
    return lm::run_octmesh(options, ctx, mpi.world());
  });
  return mpi.finish(code);
}
