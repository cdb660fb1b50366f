#!/usr/bin/env python3
"""octmesh against OpenFOAM's snappyHexMesh castellation, side by side on the same geometry.

What is measured: the wall time, CPU time (user + sys) and peak resident memory of
octmesh (surface-level refinement of a level-set octree, keeping the fluid region) and
of snappyHexMesh with castellatedMesh only (snap and addLayers off), the closest thing
snappy does to what octmesh does. Both mesh the same STL to the same surface level L on
the same root brick, with the same number of buffer cells between levels, so their cell
counts come out about equal; because they are not identical, speed is also compared per
cell (cells per second). stl2sdf (octmesh's input preparation: STL to signed distance
field, voxel = surface cell size / 2) is timed separately and also counted in a second
ratio; blockMesh (snappy's background mesh) is timed separately and counted in neither.

How it is kept fair: octmesh runs first with --report; its brick (nx, ny, nz) and domain
box become snappy's background blockMesh exactly, so the level-L cells of both are the
same size. snappy gets refinementSurfaces level (L L), nCellsBetweenLevels K, no
features, no curvature refinement (resolveFeatureAngle 180), no refinement regions,
unlimited cell budgets, and a locationInMesh in the domain corner, outside the body and
off every cell face (the same point is octmesh's seed point). The tools run alternately
REPEATS times (so machine noise hits both alike; the background mesh is rebuilt before
every snappy run since -overwrite replaces it) and medians are compared. snappy's cell
count is read from its log and, with --checkmesh, cross-checked by checkMesh (untimed).

--snappy-only skips stl2sdf and octmesh (for when octmesh is not built): the brick and
domain are then --brick/--domain, or derived from the STL's bounding box by octmesh's
rule (box scaled by --grow about its centre, --roots cubic-ish roots along the longest
axis, round(extent / root) along the others).

Usage: bench/octmesh_vs_snappy.py [--bin BUILD/bin] [--geometry blade,flange]
                                  [--level 6,7] [--repeats 1] [--workdir DIR]
                                  [--markdown OUT.md] [--json OUT.json]
       bench/octmesh_vs_snappy.py --snappy-only --geometry blade --level 5
                                  [--brick 1,1,2 --domain X0,Y0,Z0,X1,Y1,Z1]
"""
import sys

sys.dont_write_bytecode = True  # leave no __pycache__ in the source tree

import argparse
import gzip
import json
import math
import os
import shutil
import statistics
import tempfile

import numpy as np

# The OpenFOAM case writer is shared with the tests (pipelines/).
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "pipelines"))
import openfoam_case as foam  # noqa: E402
from benchlib import BLADE, HERE, publish, timed  # noqa: E402

GEOMETRY_DIR = os.path.join(HERE, "..", "tests", "data", "geometry")
GEOMETRIES = {
    "blade": BLADE,
    "flange": os.path.join(GEOMETRY_DIR, "flange.stl.gz"),
}


def unpack(name, work):
    """Uncompresses geometry NAME (a key of GEOMETRIES) into WORK/NAME.stl, the one
    plain file both tools read; returns its path."""
    stl = os.path.join(work, name + ".stl")
    with gzip.open(GEOMETRIES[name], "rb") as src, open(stl, "wb") as dst:
        shutil.copyfileobj(src, dst)
    return stl


def stl_bbox(path):
    """Bounding box and triangle count of a binary or ASCII STL: (lo, hi, n), lo and hi
    numpy arrays. A file is binary when its size is exactly 84 + 50 * (the count in
    bytes 80..83), whatever its header says (binary headers may start with 'solid')."""
    data = open(path, "rb").read()
    if len(data) >= 84:
        n = int(np.frombuffer(data, "<u4", 1, 80)[0])
        if len(data) == 84 + 50 * n:
            record = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            v = np.frombuffer(data, record, n, 84)["v"].reshape(-1, 3).astype(np.float64)
            return v.min(axis=0), v.max(axis=0), n
    coords = []
    for line in data.decode("ascii", "replace").splitlines():
        words = line.split()
        if len(words) == 4 and words[0] == "vertex":
            coords.append([float(w) for w in words[1:]])
    if not coords:
        sys.exit("%s: neither a binary STL nor an ASCII STL with vertices" % path)
    v = np.array(coords)
    return v.min(axis=0), v.max(axis=0), len(coords) // 3


def root_brick(lo, hi, grow, roots):
    """octmesh's domain rule: the box LO..HI scaled by GROW about its centre, ROOTS root
    cells along its longest axis and round(extent / root size), at least 1, along the
    others. Returns (domain lo, domain hi, brick [nx, ny, nz], root size along the
    longest axis). Rounding is half away from zero, like C++ std::round."""
    centre = (lo + hi) / 2
    half = (hi - lo) / 2 * grow
    dlo, dhi = centre - half, centre + half
    extent = dhi - dlo
    root = extent.max() / roots
    brick = [max(1, int(math.floor(e / root + 0.5))) for e in extent]
    brick[int(np.argmax(extent))] = roots
    return dlo, dhi, brick, root


def root_size(dlo, dhi, brick):
    """Root cell size along the longest axis of the domain DLO..DHI split into BRICK."""
    extent = np.asarray(dhi, dtype=float) - np.asarray(dlo, dtype=float)
    a = int(np.argmax(extent))
    return extent[a] / brick[a]


def location_in_mesh(dlo, dhi, brick, level, bbox_lo):
    """A point outside the body inside the domain, for snappy's locationInMesh and
    octmesh's seed point: halfway between the domain's low corner and the body's
    bounding box on every axis, moved to 0.6 of the way across a level-LEVEL cell (so
    never on a face of any cell of level <= LEVEL, nor on a cell centre)."""
    point = []
    for a in range(3):
        h = (dhi[a] - dlo[a]) / brick[a] / 2 ** level  # level-L cell size on this axis
        margin = max(bbox_lo[a] - dlo[a], 0.0)
        k = math.floor(margin / 2 / h)
        point.append(dlo[a] + (k + 0.6) * h)
    return point


def floats(text, n, what):
    """Parses N comma-separated numbers for option WHAT."""
    parts = text.split(",")
    if len(parts) != n:
        raise argparse.ArgumentTypeError("%s needs %d comma-separated numbers" % (what, n))
    return [float(p) for p in parts]


def run_logged(cmd, log):
    """benchlib.timed for a command whose output is wanted: CMD's stdout and stderr go to
    file LOG (the shell execs CMD, so what is timed is CMD alone). Returns (wall s, cpu s,
    peak RSS bytes), or None after printing the log's tail if CMD fails."""
    try:
        return timed(["/bin/sh", "-c", 'log=$1; shift; exec "$@" >"$log" 2>&1', "sh", log] + cmd)
    except SystemExit:
        tail = open(log, errors="replace").read()[-3000:] if os.path.exists(log) else ""
        print("FAILED: %s (log %s)\n%s" % (" ".join(cmd), log, tail), file=sys.stderr)
        return None


def run_quiet(cmd):
    """benchlib.timed, but a failure is printed and returned as None instead of ending
    the whole benchmark."""
    try:
        return timed(cmd)
    except SystemExit as e:
        print("FAILED: %s" % e, file=sys.stderr)
        return None


def median_run(runs):
    """Element-wise median (wall, cpu, rss) of a list of timed() results."""
    return tuple(statistics.median(r[i] for r in runs) for i in range(3))


def run_snappy_once(case):
    """One background mesh (blockMesh, timed separately) plus one castellation
    (snappyHexMesh -overwrite, timed). Returns (blockMesh timing, snappy timing) or None."""
    foam.clear_mesh(case)
    block = run_logged(["blockMesh", "-case", case], os.path.join(case, "log.blockMesh"))
    if block is None:
        return None
    snappy = run_logged(["snappyHexMesh", "-case", case, "-overwrite"],
                        os.path.join(case, "log.snappyHexMesh"))
    if snappy is None:
        return None
    return block, snappy


def bench_case(name, stl, bbox, level, args, work, bins):
    """All runs of one geometry at one level; returns the result row (a dict)."""
    lo, hi, _ = bbox
    dlo, dhi, brick, root = root_brick(lo, hi, args.grow, args.roots)
    if args.brick:
        brick = args.brick
    if args.domain:
        dlo, dhi = np.array(args.domain[:3]), np.array(args.domain[3:])
    root = root_size(dlo, dhi, brick)
    voxel = root / 2 ** level / 2
    location = location_in_mesh(dlo, dhi, brick, level, lo)
    case_dir = os.path.join(work, name, "L%d" % level)
    oct_dir = os.path.join(case_dir, "octmesh")
    foam_dir = os.path.join(case_dir, "snappy")
    os.makedirs(oct_dir, exist_ok=True)
    row = {"geometry": name, "level": level, "voxel": voxel, "root": root,
           "brick": list(brick), "domain_min": list(dlo), "domain_max": list(dhi),
           "location": location, "notes": []}
    print("%s level %d: brick %s, root %.6g, voxel %.6g, location %s"
          % (name, level, brick, root, voxel, " ".join("%.6g" % x for x in location)),
          file=sys.stderr)

    if not args.snappy_only:
        vdb = os.path.join(oct_dir, "field.vdb")
        sdf_cmd = [bins["stl2sdf"], stl, "--voxel", repr(voxel), "-q",
                   "--report", os.path.join(oct_dir, "stl2sdf.json"), "-o", vdb]
        report_path = os.path.join(oct_dir, "r.json")
        oct_cmd = [bins["octmesh"], vdb, "--level", str(level), "--roots", str(args.roots),
                   "--grow", repr(args.grow),
                   "--cells-between-levels", str(args.cells_between_levels),
                   # '=' form: the value may start with '-'
                   "--seed-point=" + ",".join(repr(float(x)) for x in location),
                   "--report", report_path, "-o", os.path.join(oct_dir, "mesh.lmsh")]
        sdf = run_quiet(sdf_cmd)
        if sdf is None:
            row["notes"].append("stl2sdf failed")
            return row
        row["stl2sdf"] = sdf
        first = run_quiet(oct_cmd)
        if first is None:
            row["notes"].append("octmesh failed")
            return row
        try:
            report = json.load(open(report_path))
            brick = [int(n) for n in report["brick"]]
            dlo = np.array(report["domain_min"], dtype=float)
            dhi = np.array(report["domain_max"], dtype=float)
            row["octmesh_cells"] = int(report["cells"])
            row["octmesh_seconds"] = float(report.get("seconds", float("nan")))
        except (OSError, ValueError, KeyError, TypeError) as e:
            row["notes"].append("octmesh report unreadable: %s" % e)
            return row
        if brick != row["brick"] or not (np.allclose(dlo, row["domain_min"], rtol=0, atol=1e-9 * root)
                                         and np.allclose(dhi, row["domain_max"], rtol=0, atol=1e-9 * root)):
            row["notes"].append("octmesh's brick/domain differ from the bbox rule; snappy uses octmesh's")
        row["brick"], row["domain_min"], row["domain_max"] = brick, list(dlo), list(dhi)
        row["root"] = root_size(dlo, dhi, brick)
        # the location must stay valid for the brick snappy actually gets
        location = location_in_mesh(dlo, dhi, brick, level, lo)
        row["location"] = location
        oct_runs, sdf_runs = [first], [sdf]
    foam.make_case(foam_dir, stl, dlo, dhi, brick, level, args.cells_between_levels, location,
                   args.handle_snap_problems)

    block_runs, snappy_runs = [], []
    for r in range(args.repeats):
        if not args.snappy_only and r > 0:
            # alternate: stl2sdf + octmesh, then snappy, REPEATS times (run 0 of octmesh above)
            s, o = run_quiet(sdf_cmd), run_quiet(oct_cmd)
            if s is None or o is None:
                row["notes"].append("stl2sdf/octmesh failed on repeat %d" % r)
                break
            sdf_runs.append(s)
            oct_runs.append(o)
        pair = run_snappy_once(foam_dir)
        if pair is None:
            row["notes"].append("snappyHexMesh failed (see %s)" % foam_dir)
            break
        block_runs.append(pair[0])
        snappy_runs.append(pair[1])
    if not args.snappy_only:
        row["stl2sdf"] = median_run(sdf_runs)
        row["octmesh"] = median_run(oct_runs)
    if snappy_runs:
        row["blockmesh"] = median_run(block_runs)
        row["snappy"] = median_run(snappy_runs)
        log = foam.parse_snappy_log(open(os.path.join(foam_dir, "log.snappyHexMesh")).read())
        row["snappy_cells"] = log["cells"]
        row["snappy_own_seconds"] = log["seconds"]
        row["snappy_refine_seconds"] = log["refine_seconds"]
        if args.checkmesh or log["cells"] is None:
            cells, verdict = foam.checkmesh(foam_dir)
            row["checkmesh_cells"], row["checkmesh"] = cells, verdict
            if row["snappy_cells"] is None:
                row["snappy_cells"] = cells
            elif cells != row["snappy_cells"]:
                row["notes"].append("log says %s cells, checkMesh %s" % (row["snappy_cells"], cells))
    return row


def fmt_pair(a, b, f):
    """'A / B' with format F, '–' for a missing side."""
    side = lambda x: "–" if x is None else f % x
    return "%s / %s" % (side(a), side(b))


def ratio(a, b, f="%.2f"):
    """A / B formatted, or '–' if either is missing."""
    return "–" if a is None or b is None or b == 0 else f % (a / b)


def tables(rows):
    """The comparison table and the setup table (Markdown lines)."""
    mib = lambda b: None if b is None else b / 2 ** 20
    get = lambda row, tool, i: row[tool][i] if tool in row else None
    main = [
        "| geometry | level | cells (octmesh / snappy) | wall s (octmesh / snappy) | wall ratio snappy/octmesh "
        "| s per Mcell (octmesh / snappy) | throughput ratio (cells/s octmesh / snappy) "
        "| CPU s (octmesh / snappy) | CPU ratio | peak MiB (octmesh / snappy) | B/cell (octmesh / snappy) "
        "| stl2sdf wall s | wall ratio snappy / (stl2sdf + octmesh) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    setup = [
        "| geometry | level | brick | root size | voxel | stl2sdf CPU s / peak MiB | blockMesh wall s "
        "| snappy's own time s (refine / total) | checkMesh | notes |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        oc, sc = r.get("octmesh_cells"), r.get("snappy_cells")
        ow, sw = get(r, "octmesh", 0), get(r, "snappy", 0)
        ocpu, scpu = get(r, "octmesh", 1), get(r, "snappy", 1)
        orss, srss = get(r, "octmesh", 2), get(r, "snappy", 2)
        sdf_w = get(r, "stl2sdf", 0)
        per_m = lambda w, c: None if w is None or not c else w / (c / 1e6)
        rate = lambda w, c: None if w is None or not c or w == 0 else c / w
        per_cell = lambda b, c: None if b is None or not c else b / c
        main.append("| %s | %d | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            r["geometry"], r["level"], fmt_pair(oc, sc, "%d"), fmt_pair(ow, sw, "%.2f"),
            ratio(sw, ow), fmt_pair(per_m(ow, oc), per_m(sw, sc), "%.2f"),
            ratio(rate(ow, oc), rate(sw, sc)), fmt_pair(ocpu, scpu, "%.2f"), ratio(scpu, ocpu),
            fmt_pair(mib(orss), mib(srss), "%.0f"),
            fmt_pair(per_cell(orss, oc), per_cell(srss, sc), "%.0f"),
            "–" if sdf_w is None else "%.2f" % sdf_w,
            ratio(sw, None if ow is None or sdf_w is None else ow + sdf_w)))
        own = "%s / %s" % tuple("–" if r.get(k) is None else "%.2f" % r[k]
                                for k in ("snappy_refine_seconds", "snappy_own_seconds"))
        setup.append("| %s | %d | %s | %.6g | %.6g | %s | %s | %s | %s | %s |" % (
            r["geometry"], r["level"], " ".join(str(n) for n in r["brick"]), r["root"], r["voxel"],
            "–" if "stl2sdf" not in r else "%.2f / %.0f" % (r["stl2sdf"][1], mib(r["stl2sdf"][2])),
            "–" if "blockmesh" not in r else "%.2f" % r["blockmesh"][0], own,
            "–" if "checkmesh" not in r else "%s cells, %s" % (r["checkmesh_cells"], r["checkmesh"]),
            "; ".join(r["notes"]) or ""))
    return main, setup


def common_arguments(tools, geometry, level):
    """The options every snappy benchmark takes; TOOLS names the binaries --bin
    holds, GEOMETRY and LEVEL are the defaults of --geometry and --level."""
    ap = argparse.ArgumentParser(
        description=sys.modules["__main__"].__doc__.splitlines()[0],
        epilog="Runs every command in per-case directories under --workdir (default: a "
               "temporary directory, removed afterwards unless --keep). OpenFOAM tools get "
               "WM_PROJECT_DIR=%s unless it is set." % foam.FOAM_DIR)
    ap.add_argument("--bin", default=os.path.join(HERE, "..", "build", "bin"),
                    help="directory holding %s (default: build/bin)" % tools)
    ap.add_argument("--geometry", default=geometry,
                    help="comma-separated, of: %s (default: %s)" % (", ".join(GEOMETRIES), geometry))
    ap.add_argument("--level", default=level,
                    help="comma-separated surface refinement levels (default: %s)" % level)
    ap.add_argument("--roots", type=int, default=2,
                    help="root cells along the domain's longest axis (default: 2)")
    ap.add_argument("--grow", type=float, default=1.5,
                    help="domain = bounding box scaled about its centre by this (default: 1.5)")
    ap.add_argument("--cells-between-levels", type=int, default=1,
                    help="buffer cells between refinement levels, both tools (default: 1)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="alternating runs of each tool; medians are reported (default: 1)")
    return ap


def main():
    ap = common_arguments("stl2sdf and octmesh", "blade,flange", "6,7")
    ap.add_argument("--workdir", help="keep the cases here (default: a temporary directory)")
    ap.add_argument("--keep", action="store_true", help="do not remove the temporary workdir")
    ap.add_argument("--markdown", help="write the result tables (Markdown) here too")
    ap.add_argument("--json", help="write the raw results (JSON) here")
    ap.add_argument("--checkmesh", action="store_true",
                    help="also run checkMesh (untimed) on snappy's mesh to cross-check its cell count")
    ap.add_argument("--handle-snap-problems", action="store_true",
                    help="let snappy also remove/baffle cells that would be hard to snap (its "
                         "default; off here, so snappy does refinement and region selection only)")
    ap.add_argument("--snappy-only", action="store_true",
                    help="skip stl2sdf and octmesh; brick and domain from --brick/--domain or the "
                         "bounding-box rule")
    ap.add_argument("--brick", type=lambda s: [int(x) for x in floats(s, 3, "--brick")],
                    help="NX,NY,NZ root cells (only with --snappy-only)")
    ap.add_argument("--domain", type=lambda s: floats(s, 6, "--domain"),
                    help="X0,Y0,Z0,X1,Y1,Z1 domain box (only with --snappy-only)")
    args = ap.parse_args()

    names = [g.strip() for g in args.geometry.split(",") if g.strip()]
    unknown = [g for g in names if g not in GEOMETRIES]
    if unknown:
        ap.error("unknown geometry %s (known: %s)" % (", ".join(unknown), ", ".join(GEOMETRIES)))
    levels = [int(x) for x in args.level.split(",")]
    if (args.brick or args.domain) and not args.snappy_only:
        ap.error("--brick and --domain are for --snappy-only (else octmesh's report decides)")
    if args.domain and len(names) > 1:
        ap.error("--domain fits one geometry only")
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    bins = {t: os.path.join(args.bin, t) for t in ("stl2sdf", "octmesh")}
    if not args.snappy_only:
        missing = [p for p in bins.values() if not os.access(p, os.X_OK)]
        if missing:
            sys.exit("not built: %s (build them, or run with --snappy-only)" % ", ".join(missing))
    foam.foam_env()
    for tool in ("blockMesh", "snappyHexMesh") + (("checkMesh",) if args.checkmesh else ()):
        if not shutil.which(tool):
            sys.exit("%s not found: apt-get install openfoam" % tool)

    work = os.path.abspath(args.workdir) if args.workdir else tempfile.mkdtemp(prefix="lm_snappy_")
    os.makedirs(work, exist_ok=True)
    rows, geometry_info = [], []
    for name in names:
        os.makedirs(os.path.join(work, name), exist_ok=True)
        stl = unpack(name, os.path.join(work, name))
        bbox = stl_bbox(stl)
        geometry_info.append("%s: %d triangles, bounding box %s .. %s" % (
            name, bbox[2], " ".join("%.6g" % x for x in bbox[0]), " ".join("%.6g" % x for x in bbox[1])))
        for level in levels:
            rows.append(bench_case(name, stl, bbox, level, args, work, bins))

    main_table, setup_table = tables(rows)
    title = ("octmesh vs snappyHexMesh castellation: roots %d, grow %g, nCellsBetweenLevels %d, "
             "median of %d alternating run(s)%s" % (
                 args.roots, args.grow, args.cells_between_levels, args.repeats,
                 " (snappy only)" if args.snappy_only else ""))
    text = "\n".join([title, ""] + ["- " + g for g in geometry_info] + [""] + main_table
                     + [""] + setup_table)
    publish(text, rows, args, work)


if __name__ == "__main__":
    main()
