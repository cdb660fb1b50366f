#!/usr/bin/env python3
"""octmesh's strong scaling from 1 to 2 MPI ranks (one thread each), beside 2 threads in one process.

The same mesh (byte for byte: the tests check it) is made three ways in one
run, on the shipped blade: one process with one thread; `mpirun -np 2` with
one thread per rank; one process with two threads. Speed-up = time of the
first over the others, both for the wall time of the whole command (with
mpirun's start-up, about half a second) and for octmesh's own time. The field is made once by stl2sdf (untimed). On
this 2-core machine two ranks are the most that do not oversubscribe.

    /usr/bin/python3 bench/octmesh_scaling.py --bin build/bin [--levels 6,7] [--repeats 3]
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

MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", default="build/bin", help="directory of stl2sdf and octmesh")
    parser.add_argument("--levels", default="6,7", help="surface levels (blade: 6 ~ 0.4M, 7 ~ 2M cells)")
    parser.add_argument("--resolution", type=int, default=512, help="voxels across the blade for the field")
    parser.add_argument("--repeats", type=int, default=3, help="runs per setting; medians are reported")
    parser.add_argument("--workdir", default=None, help="keep files here (default: a temporary directory)")
    args = parser.parse_args()
    os.environ.update(MPI_ENV)
    work = args.workdir or tempfile.mkdtemp(prefix="octmesh_scaling_")
    os.makedirs(work, exist_ok=True)
    stl, _, triangles = unpack_blade(work)
    field = os.path.join(work, "blade.vdb")
    octmesh = os.path.join(args.bin, "octmesh")
    subprocess.run([os.path.join(args.bin, "stl2sdf"), stl, "--resolution", str(args.resolution), "-q",
                    "-o", field], check=True)
    settings = [("1 rank, 1 thread", [], 1), ("2 ranks, 1 thread each", ["mpirun", "-np", "2", "--bind-to", "core"], 1),
                ("1 rank, 2 threads", [], 2)]
    print("octmesh on the blade (%d triangles, field %d voxels across), median of %d\n"
          % (triangles, args.resolution, args.repeats))
    print("| level | cells | setting | wall s (with mpirun's start) | speed-up | octmesh's own s | speed-up |"
          " seconds: read / seed / balance / partition / classify / mesh / write | peak MiB (largest rank) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for level in [int(x) for x in args.levels.split(",")]:
        base = base_own = None
        for name, launcher, threads in settings:
            runs = []
            for _ in range(args.repeats):
                report = os.path.join(work, "r.json")
                mesh = os.path.join(work, "m.lmsh")
                cmd = launcher + [octmesh, field, "--level", str(level), "--threads", str(threads), "-q",
                                  "--report", report, "-o", mesh]
                wall, _, _ = timed(cmd)
                runs.append((wall, json.load(open(report))))
                os.remove(mesh)
            wall = statistics.median(w for w, _ in runs)
            own = statistics.median(r["seconds"] for _, r in runs)
            r = runs[-1][1]
            base = base or wall
            base_own = base_own or own
            p = r["phase_seconds"]
            phases = " / ".join("%.2f" % p.get(k, 0)
                                for k in ["read", "seed", "balance", "partition", "classify", "mesh", "write"])
            print("| %d | %d | %s | %.2f | %.2f | %.2f | %.2f | %s | %.0f |"
                  % (level, r["cells"], name, wall, base / wall, own, base_own / own, phases,
                     max(r["phase_peak_mib"].values())))


if __name__ == "__main__":
    main()
