#!/usr/bin/env python3
"""sdfedit and ffd on the blade's field: edit times against grid size, side by side with OpenVDB.

Cases, on turbine_blade_vtk.stl.gz converted by stl2sdf at each resolution:
  - a small sphere cut into the tip: sdfedit against vdb_tool's own CSG difference
    (-sphere ... -difference), whole runs (read, edit, write) timed for both;
  - a small cylinder cut into the tip (vdb_tool has no cylinder): sdfedit's edit time
    (from its report) and its whole run, at every resolution, to show that the edit
    follows the tool's size, not the grid's;
  - a 10-hole pattern along the tip's camber line (one operation, ten copies);
  - ffd of the whole tip region, with the share of its time spent inverting the map.
Median of REPEATS alternating runs. Prints a Markdown table (and writes it with --markdown).

Usage: bench/sdfedit_ffd.py [--bin BUILD/bin] [--resolutions 256,512,1024] [--repeats 3]
"""
import argparse
import json
import os
import shutil
import statistics
import tempfile

from benchlib import HERE, timed, unpack_blade

SPHERE = "sphere r=0.5 at=0,2.75,148.4 zone=pocket"
CYLINDER = "cylinder r=0.3 h=2 at=-1.5,3.06,148.3 zone=dust_hole"
PATTERN = ("cylinder r=0.25 h=2 zone=dust_hole pattern count=10 degree=3 align=0,0,1 "
           "fit=-7,2.9,148;-4.5,3.29,148;-1.5,3.06,148;1.5,2.29,148;4.5,0.97,148;6.5,-0.35,148")
FFD = ["--lattice", "4,4,3", "--box", "-11,-6,140,12,9.1,149", "--move", "*,*,1=0,0,-0.3"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=os.path.join(HERE, "..", "build", "bin"))
    ap.add_argument("--resolutions", default="256,512,1024")
    ap.add_argument("--ffd-resolution", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--markdown", help="write the result tables (Markdown) here too")
    args = ap.parse_args()
    vdb_tool = shutil.which("vdb_tool")
    if not vdb_tool:
        raise SystemExit("vdb_tool not found: apt-get install libopenvdb-tools")
    tool = lambda name: os.path.join(args.bin, name)

    work = tempfile.mkdtemp(prefix="lm_bench_")
    stl, extent, _ = unpack_blade(work)
    out = os.path.join(work, "out.vdb")
    report = os.path.join(work, "r.json")
    med = statistics.median

    rows = []
    for res in [int(r) for r in args.resolutions.split(",")]:
        voxel = extent / res
        field = os.path.join(work, "blade%d.vdb" % res)
        timed([tool("stl2sdf"), stl, "--voxel", repr(voxel), "-q", "-o", field])
        ours_sphere, peer_sphere, cyl_edit, cyl_run, pat_edit, pat_run = [], [], [], [], [], []
        peer_cmd = [vdb_tool, "-quiet", "-read", field, "grids=surface", "-sphere", "r=0.5",
                    "center=(0,2.75,148.4)", "voxel=%r" % voxel, "width=5", "-difference",
                    "-write", out]
        for _ in range(args.repeats):
            ours_sphere.append(timed([tool("sdfedit"), field, "--subtract", SPHERE, "-q", "-o", out]))
            peer_sphere.append(timed(peer_cmd))
            cyl_run.append(timed([tool("sdfedit"), field, "--subtract", CYLINDER, "-q", "-o", out,
                                  "--report", report]))
            cyl_edit.append(json.load(open(report))["seconds"]["edit"])
            pat_run.append(timed([tool("sdfedit"), field, "--subtract", PATTERN, "-q", "-o", out,
                                  "--report", report]))
            pat_edit.append(json.load(open(report))["seconds"]["edit"])
        voxels = json.load(open(report))["active_voxels"]
        rows.append({
            "res": res, "voxels": voxels,
            "ours_wall": med(r[0] for r in ours_sphere), "peer_wall": med(r[0] for r in peer_sphere),
            "ours_cpu": med(r[1] for r in ours_sphere), "peer_cpu": med(r[1] for r in peer_sphere),
            "cyl_edit": med(cyl_edit), "cyl_run": med(r[0] for r in cyl_run),
            "pat_edit": med(pat_edit), "pat_run": med(r[0] for r in pat_run),
        })
        if res != args.ffd_resolution:
            os.remove(field)

    ffd_field = os.path.join(work, "blade%d.vdb" % args.ffd_resolution)
    ffd_rows = None
    if os.path.exists(ffd_field):
        runs, inverse, redistance = [], [], []
        for _ in range(args.repeats):
            runs.append(timed([tool("ffd"), ffd_field] + FFD + ["-q", "-o", out, "--report", report]))
            s = json.load(open(report))["seconds"]
            inverse.append(s["inverse"])
            redistance.append(s["redistance"])
        r = json.load(open(report))
        ffd_rows = {"res": args.ffd_resolution, "wall": med(x[0] for x in runs), "cpu": med(x[1] for x in runs),
                    "inverse": med(inverse), "redistance": med(redistance),
                    "calls": r["inverse_calls"], "blocks": r["blocks_evaluated"]}
    shutil.rmtree(work)

    lines = [
        "| resolution | band voxels | sphere cut, whole run: wall s (sdfedit / vdb_tool) | wall ratio | CPU s (sdfedit / vdb_tool) | CPU ratio | cylinder cut: edit s / whole run s | 10-hole pattern: edit s / whole run s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append("| %d | %d | %.2f / %.2f | %.2f | %.2f / %.2f | %.2f | %.3f / %.2f | %.3f / %.2f |" % (
            r["res"], r["voxels"], r["ours_wall"], r["peer_wall"], r["ours_wall"] / r["peer_wall"],
            r["ours_cpu"], r["peer_cpu"], r["ours_cpu"] / r["peer_cpu"], r["cyl_edit"], r["cyl_run"],
            r["pat_edit"], r["pat_run"]))
    if ffd_rows:
        f = ffd_rows
        lines += ["", "| ffd at resolution | wall s | CPU s | inversion + sampling s | re-distancing s | inversion share | Newton inversions | blocks sampled |",
                  "|---|---|---|---|---|---|---|---|",
                  "| %d | %.2f | %.2f | %.2f | %.2f | %.0f%% | %d | %d |" % (
                      f["res"], f["wall"], f["cpu"], f["inverse"], f["redistance"],
                      100 * f["inverse"] / (f["inverse"] + f["redistance"]), f["calls"], f["blocks"])]
    table = "\n".join(lines)
    print("turbine_blade_vtk.stl.gz, median of %d alternating runs" % args.repeats)
    print(table)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(table + "\n")


if __name__ == "__main__":
    main()
