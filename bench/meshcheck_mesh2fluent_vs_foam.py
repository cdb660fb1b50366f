#!/usr/bin/env python3
"""meshcheck and mesh2fluent against OpenFOAM's checkMesh and foamMeshToFluent on the same mesh, in one run.

The blade is meshed by octmesh (untimed) at the given levels. meshcheck judges
it; mesh2fluent writes it as ASCII and as binary FLUENT. OpenFOAM's
fluent3DMeshToFoam reads the ASCII file into an OpenFOAM case (untimed: it
is the set-up of the peer); then checkMesh checks that case and
foamMeshToFluent writes it back as a FLUENT file — the peer's check and
export of the same mesh. Rates: cells per wall-second for the checkers,
output megabytes (10^6 bytes) per wall-second for the exporters, whole
commands (reading the input included). Targets (issue 5): meshcheck >= 2M
cells/s, ASCII >= 50 MB/s, binary >= 200 MB/s, on at least 5M cells.

    /usr/bin/python3 bench/meshcheck_mesh2fluent_vs_foam.py --bin build/bin [--levels 7,8] [--foam-levels 7,8]
        [--repeats N]

Our tools run N times each (median wall time: single runs on a shared machine
vary by up to 3x); the peers, minutes per run, once.
"""
import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "pipelines"))
from benchlib import timed, unpack_blade  # noqa: E402
from openfoam_case import foam_env  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", default="build/bin", help="directory of stl2sdf, octmesh, meshcheck and mesh2fluent")
    parser.add_argument("--levels", default="7,8", help="octmesh surface levels (blade: 7 ~ 1.2M, 8 ~ 6M cells)")
    parser.add_argument("--foam-levels", default="7", help="levels at which foamMeshToFluent runs too")
    parser.add_argument("--resolution", type=int, default=512, help="voxels across the blade for the field")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each of our commands (median reported)")
    parser.add_argument("--workdir", default=None, help="keep files here (default: a temporary directory)")
    args = parser.parse_args()
    foam_env()
    # Without --workdir the files (1.3 GB of mesh at level 8, and the exports)
    # go with the temporary directory, whatever happens.
    if args.workdir:
        os.makedirs(args.workdir, exist_ok=True)
        run(args, args.workdir)
    else:
        with tempfile.TemporaryDirectory(prefix="mesh2fluent_bench_") as work:
            run(args, work)


def run(args, work):
    """Every measurement of main(), its files in WORK."""
    stl, _, triangles = unpack_blade(work)
    field = os.path.join(work, "blade.vdb")
    subprocess.run([os.path.join(args.bin, "stl2sdf"), stl, "--resolution", str(args.resolution), "-q",
                    "-o", field], check=True)
    foam_levels = {int(x) for x in args.foam_levels.split(",") if x}
    print("mesh2fluent and foamMeshToFluent on the blade (%d triangles); ours: median of %d runs, the peers: one\n"
          % (triangles, args.repeats))

    def median_timed(cmd):
        runs = [timed(cmd) for _ in range(max(1, args.repeats))]
        return statistics.median(r[0] for r in runs), None, max(r[2] for r in runs)

    print("| level | cells | tool | what | MB written | wall s | rate | peak MiB |")
    print("|---|---|---|---|---|---|---|---|")
    for level in [int(x) for x in args.levels.split(",")]:
        lmsh = os.path.join(work, "blade%d.lmsh" % level)
        subprocess.run([os.path.join(args.bin, "octmesh"), field, "--level", str(level), "-q", "-o", lmsh], check=True)
        report = os.path.join(work, "mc.json")
        wall, _, rss = median_timed([os.path.join(args.bin, "meshcheck"), lmsh, "-q", "--report", report])
        cells = json.load(open(report))["cells"]
        print("| %d | %d | meshcheck | check | - | %.2f | %.2fM cells/s | %.0f |"
              % (level, cells, wall, cells / wall / 1e6, rss / 2**20))
        outputs = {}
        for form, extra in [("ASCII", []), ("binary", ["--binary"])]:
            msh = os.path.join(work, "blade%d_%s.msh" % (level, form))
            report = os.path.join(work, "m2f.json")
            wall, _, rss = median_timed([os.path.join(args.bin, "mesh2fluent"), lmsh, "-q", "--report", report,
                                         "-o", msh] + extra)
            cells = json.load(open(report))["cells"]
            size = os.path.getsize(msh) / 1e6
            outputs[form] = msh
            print("| %d | %d | mesh2fluent | %s | %.0f | %.2f | %.0f MB/s | %.0f |"
                  % (level, cells, form, size, wall, size / wall, rss / 2**20))
        if level in foam_levels:
            case = os.path.join(work, "foam%d" % level)
            # The peer's input: our ASCII file read into an OpenFOAM case (and checked).
            subprocess.run([os.path.join(HERE, "..", "pipelines", "foam_check.sh"), outputs["ASCII"], case],
                           check=True, stdout=subprocess.DEVNULL)
            wall, _, rss = timed(["checkMesh", "-case", case])
            print("| %d | %d | checkMesh | check | - | %.2f | %.2fM cells/s | %.0f |"
                  % (level, cells, wall, cells / wall / 1e6, rss / 2**20))
            wall, _, rss = timed(["foamMeshToFluent", "-case", case])
            written = glob.glob(os.path.join(case, "fluentInterface", "*.msh"))
            size = os.path.getsize(written[0]) / 1e6
            print("| %d | %d | foamMeshToFluent | ASCII | %.0f | %.2f | %.0f MB/s | %.0f |"
                  % (level, cells, size, wall, size / wall, rss / 2**20))
        for msh in outputs.values():
            os.remove(msh)


if __name__ == "__main__":
    main()
