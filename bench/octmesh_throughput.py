#!/usr/bin/env python3
"""octmesh's throughput and memory per cell on the shipped blade, on one core.

The whole tool is measured (read the .vdb, seed, balance, classify, build the
conformal mesh, write LMSH) with --threads 1, at surface levels chosen to give
about 1M and 10M cells, so the growth of cost with size shows. The field is
made once by stl2sdf (untimed) at a voxel half the finest cell, the ratio the
snappyHexMesh comparison uses. Targets (issue 4): >= 1M cells per second,
<= 300 bytes of peak memory per cell.

    /usr/bin/python3 bench/octmesh_throughput.py --bin build/bin [--levels 7,8] [--repeats 1]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from benchlib import timed, unpack_blade  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", default="build/bin", help="directory of stl2sdf and octmesh")
    parser.add_argument("--levels", default="7,8", help="surface levels to mesh (blade: 7 ~ 1M, 8 ~ 6M cells)")
    parser.add_argument("--resolution", type=int, default=512, help="voxels across the blade for the field")
    parser.add_argument("--repeats", type=int, default=1, help="runs per level; medians are reported")
    parser.add_argument("--threads", type=int, default=1, help="octmesh --threads (1: the per-core figure)")
    parser.add_argument("--workdir", default=None, help="keep files here (default: a temporary directory)")
    args = parser.parse_args()
    work = args.workdir or tempfile.mkdtemp(prefix="octmesh_throughput_")
    os.makedirs(work, exist_ok=True)
    stl, _, triangles = unpack_blade(work)
    field = os.path.join(work, "blade.vdb")
    subprocess.run([os.path.join(args.bin, "stl2sdf"), stl, "--resolution", str(args.resolution), "-q",
                    "-o", field], check=True)
    rows = []
    for level in [int(x) for x in args.levels.split(",")]:
        runs = []
        for _ in range(args.repeats):
            report = os.path.join(work, "r%d.json" % level)
            cmd = [os.path.join(args.bin, "octmesh"), field, "--level", str(level), "--threads", str(args.threads),
                   "-q", "--report", report, "-o", os.path.join(work, "mesh%d.lmsh" % level)]
            wall, cpu, rss = timed(cmd)
            r = json.load(open(report))
            runs.append((wall, cpu, rss, r))
            os.remove(os.path.join(work, "mesh%d.lmsh" % level))
        wall = statistics.median(x[0] for x in runs)
        cpu = statistics.median(x[1] for x in runs)
        rss = statistics.median(x[2] for x in runs)
        r = runs[-1][3]
        cells = r["cells"]
        rows.append((level, cells, r["octree_cells"], wall, cpu, cells / cpu / 1e6, rss / cells, r["phase_seconds"]))
    print("octmesh on the blade (%d triangles, field %d voxels across), --threads %d, median of %d\n"
          % (triangles, args.resolution, args.threads, args.repeats))
    print("| level | cells | octree cells | wall s | CPU s | Mcells per CPU-second | peak bytes per cell |"
          " seconds: read / seed / balance / classify / mesh / write |")
    print("|---|---|---|---|---|---|---|---|")
    for level, cells, leaves, wall, cpu, rate, per_cell, p in rows:
        phases = " / ".join("%.2f" % p[k] for k in ["read", "seed", "balance", "classify", "mesh", "write"])
        print("| %d | %d | %d | %.2f | %.2f | %.2f | %.0f | %s |" % (level, cells, leaves, wall, cpu, rate, per_cell, phases))


if __name__ == "__main__":
    main()
