#!/usr/bin/env python3
"""stl2sdf against OpenVDB's own mesh-to-level-set (vdb_tool -mesh2ls), side by side.

Both tools get the same STL, the same voxel size and the same band half-width,
and run alternately REPEATS times each (so machine noise hits both alike); the
median wall time, CPU time (user + sys) and peak resident memory of each are
compared as ratios. Also checks stl2sdf's memory target: peak RSS within twice
the output grids' in-memory size plus the input.

Usage: bench/stl2sdf_vs_vdb_tool.py [--bin BUILD/bin] [--resolutions 512,1024]
                                    [--repeats 3] [--markdown OUT.md]
"""
import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile

from benchlib import HERE, timed, unpack_blade


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=os.path.join(HERE, "..", "build", "bin"))
    ap.add_argument("--resolutions", default="512,1024")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--band", type=float, default=5.0)
    ap.add_argument("--markdown", help="write the result table (Markdown) here too")
    args = ap.parse_args()
    vdb_tool = shutil.which("vdb_tool")
    if not vdb_tool:
        sys.exit("vdb_tool not found: apt-get install libopenvdb-tools")
    stl2sdf = os.path.join(args.bin, "stl2sdf")

    work = tempfile.mkdtemp(prefix="lm_bench_")
    stl, extent, triangles = unpack_blade(work)  # both tools read the same uncompressed file
    rows = []
    for res in [int(r) for r in args.resolutions.split(",")]:
        voxel = extent / res
        ours_cmd = [stl2sdf, stl, "--voxel", repr(voxel), "--band", str(args.band), "-q",
                    "--report", os.path.join(work, "r.json"), "-o", os.path.join(work, "ours.vdb")]
        peer_cmd = [vdb_tool, "-quiet", "-read", stl, "-mesh2ls", "voxel=%r" % voxel,
                    "width=%g" % args.band, "-write", os.path.join(work, "peer.vdb")]
        ours, peer = [], []
        for _ in range(args.repeats):
            ours.append(timed(ours_cmd))
            peer.append(timed(peer_cmd))
        report = json.load(open(os.path.join(work, "r.json")))
        med = lambda runs, i: statistics.median(r[i] for r in runs)
        target = 2 * report["grid_bytes"] + report["input_bytes"]
        rows.append({
            "resolution": res, "voxel": voxel, "band_voxels": report["active_voxels"],
            "ours_wall": med(ours, 0), "peer_wall": med(peer, 0),
            "ours_cpu": med(ours, 1), "peer_cpu": med(peer, 1),
            "ours_rss": med(ours, 2), "peer_rss": med(peer, 2),
            "memory_target": target,
        })
    shutil.rmtree(work)

    mib = lambda b: b / 2 ** 20
    lines = [
        "| resolution | band voxels | wall s (stl2sdf / vdb_tool) | wall ratio | CPU s (stl2sdf / vdb_tool) | CPU ratio | peak MiB (stl2sdf / vdb_tool) | memory ratio | stl2sdf peak / (2 grid + input) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append("| %d | %d | %.2f / %.2f | %.2f | %.2f / %.2f | %.2f | %.0f / %.0f | %.2f | %.2f |" % (
            r["resolution"], r["band_voxels"], r["ours_wall"], r["peer_wall"],
            r["ours_wall"] / r["peer_wall"], r["ours_cpu"], r["peer_cpu"],
            r["ours_cpu"] / r["peer_cpu"], mib(r["ours_rss"]), mib(r["peer_rss"]),
            r["ours_rss"] / r["peer_rss"], r["ours_rss"] / r["memory_target"]))
    table = "\n".join(lines)
    print("turbine_blade_vtk.stl.gz (%d triangles), band %g voxels, median of %d alternating runs"
          % (triangles, args.band, args.repeats))
    print(table)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(table + "\n")


if __name__ == "__main__":
    main()
