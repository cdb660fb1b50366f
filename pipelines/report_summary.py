#!/usr/bin/env python3
"""report_summary.py REPORT.json... — the figures a mesher's user looks at first,
from the tools' --report JSON files (layermesh, meshcheck, octmesh, mesh2fluent,
and foam_solve.py's flow): cells, layer coverage, first-cell height, cells taken
out as solid and how far off the surface the wall they leave lies, quality
minima and maxima, the gates' verdict, the flow's speeds, the time of each step.
Prints them as a short table.

figures(reports) gives the same as one flat dict (name -> number, string or
bool), so a study can collect one row per case from the reports it made.
Each report is recognised by its "tool" field; files of other tools are ignored.
Exits 2 on a file that is not a tool's JSON report (with the file named).
"""
import json
import sys


def fail(message):
    print("report_summary: " + message, file=sys.stderr)
    sys.exit(2)


def load(paths, strict=True):
    """The reports at PATHS, by tool name (a later report of the same tool wins).
    STRICT: a file that is not a tool's report stops with exit 2; else it is skipped
    (a case folder's other JSON files)."""
    reports = {}
    for path in paths:
        try:
            with open(path) as f:
                report = json.load(f)
        except (OSError, ValueError) as e:
            if strict:
                fail("%s is not a readable JSON report (%s)" % (path, e))
            continue
        if not isinstance(report, dict) or "tool" not in report:
            if strict:
                fail("%s has no \"tool\" field: not a levelmesh tool's --report" % path)
            continue
        reports[report["tool"]] = report
    return reports


def figures(reports):
    """One flat dict of the figures in REPORTS (from load())."""
    out = {}
    oct_ = reports.get("octmesh")
    if oct_:
        out["octree_cells"] = oct_["cells"]
        out["cut_cells"] = oct_.get("cut_cells")
        out["seconds_octmesh"] = oct_.get("wall_seconds")
    lay = reports.get("layermesh")
    if lay:
        out["cells"] = lay["cells"]
        out["layer_cells"] = lay["layer_cells"]
        out["layers"] = lay["layers_requested"]
        out["first_height"] = lay["first_height"]["requested"]
        out["first_height_measured"] = lay["first_height"]["measured_mean"]
        out["wall_area_share_percent"] = lay["wall_area_share_percent"]
        out["coverage_full_percent"] = lay["coverage"]["full_stack_percent"]
        out["coverage_all_layers_percent"] = lay["coverage"].get("all_layers_percent")
        out["coverage_some_percent"] = lay["coverage"]["some_layers_percent"]
        for zone, c in sorted(lay["coverage"]["by_zone"].items()):
            out["coverage_full_percent_" + zone] = c["full_stack_percent"]
        # The wetted area of each wall zone (the mesh's wall faces in it).
        for zone, c in sorted(lay["coverage"]["by_zone"].items()):
            out["wall_area_" + zone] = c["wall_area"]
        out["thin_cells_filled"] = lay.get("thin_cells_filled", {}).get("cells", 0)
        # How far off the surface the wall those cells leave lies (in voxels of
        # the field; "beyond the band": farther than the figure).
        off = lay.get("thin_cells_filled", {}).get("wall_left_off_the_surface")
        if off:
            out["wall_left_off_surface_voxels"] = off["voxels"]
            out["wall_left_beyond_band"] = bool(off["beyond_the_band"])
        # Pairs of boundary faces that cross (a mesh folded over itself, which no gate sees).
        if "self_intersection" in lay:
            out["boundary_crossing_pairs"] = lay["self_intersection"]["crossing_face_pairs"]
        out["seconds_layermesh"] = lay.get("wall_seconds")
    check = reports.get("meshcheck") or (lay and lay.get("quality"))
    if check:
        m = check["metrics"]
        out.setdefault("cells", check["cells"])
        out["min_volume"] = m["volume"]["min"]
        out["min_orthogonal_quality"] = m["orthogonal_quality"]["min"]
        out["max_non_orthogonality"] = m["non_orthogonality"]["max"]
        out["max_skewness"] = m["skewness"]["max"]
        out["max_boundary_skewness"] = m["boundary_skewness"]["max"]
        out["topology_ok"] = check["topology"]["ok"]
        out["gates_failing"] = "; ".join("%s: %d cells" % (g["gate"], g["failing"]) for g in check["gates"] if g["failing"])
        out["gates_passed"] = bool(check["passed"])
        if "wall_seconds" in check:
            out["seconds_meshcheck"] = check["wall_seconds"]
    flow = reports.get("foam_solve")
    if flow and flow.get("ran"):
        out["flow_passed"] = bool(flow["passed"])
        out["flow_speed_max"] = flow.get("speed_max")
        out["flow_speed_mean"] = flow.get("speed_mean")
        out["flow_iterations_max"] = flow.get("iterations_max")
    exp = reports.get("mesh2fluent")
    if exp:
        out["seconds_mesh2fluent"] = exp.get("wall_seconds")
    return out


def shown(x):
    return "%.4g" % x if isinstance(x, float) else str(x)


def summary(reports):
    """The table printed by the command line."""
    f = figures(reports)
    lines = []
    if "layer_cells" in f:
        lines.append("cells %d, %d of them in layers" % (f["cells"], f["layer_cells"]))
        lines.append("layers %d, first height %s (measured %s)" % (f["layers"], shown(f["first_height"]),
                                                                 shown(f["first_height_measured"])))
        all_layers = f.get("coverage_all_layers_percent")
        lines.append("coverage %s%% of the wall area with the full stack%s, %s%% with at least one "
                     "(the wall is %s%% of the surface)" % (
                         shown(f["coverage_full_percent"]),
                         "" if all_layers is None else ", %s%% with all %d layers (slower growth in narrow gaps)"
                         % (shown(all_layers), f["layers"]),
                         shown(f["coverage_some_percent"]), shown(f["wall_area_share_percent"])))
        zones = sorted(k for k in f if k.startswith("coverage_full_percent_"))
        if zones:
            lines.append("  by zone: " + ", ".join("%s %s%%" % (k[len("coverage_full_percent_"):], shown(f[k]))
                                                   for k in zones))
        if f.get("thin_cells_filled") and "wall_left_off_surface_voxels" in f:
            lines.append("cells taken out as solid %d, the wall they leave %s %s voxels off the surface" % (
                f["thin_cells_filled"], "more than" if f["wall_left_beyond_band"] else "up to",
                shown(f["wall_left_off_surface_voxels"])))
    if "min_orthogonal_quality" in f:
        lines.append("quality: min orthogonal quality %s, max non-orthogonality %s, max skewness %s "
                     "(boundary %s), min volume %s" % (shown(f["min_orthogonal_quality"]),
                                                       shown(f["max_non_orthogonality"]), shown(f["max_skewness"]),
                                                       shown(f["max_boundary_skewness"]), shown(f["min_volume"])))
        lines.append("gates: " + ("every gate passed" if f["gates_passed"] else "FAILED (" + f["gates_failing"] + ")") +
                     ", topology " + ("OK" if f["topology_ok"] else "NOT OK") +
                     ("" if "boundary_crossing_pairs" not in f else
                      ", the boundary does not cross itself" if f["boundary_crossing_pairs"] == 0 else
                      ", the boundary CROSSES ITSELF at %d pairs of faces" % f["boundary_crossing_pairs"]))
    if "flow_passed" in f:
        lines.append("flow (potentialFoam): " + ("solved" if f["flow_passed"] else "FAILED") +
                     ", largest speed %s times the stream's, mean %s" % (shown(f["flow_speed_max"]),
                                                                         shown(f["flow_speed_mean"])))
    times = [(k[len("seconds_"):], f[k]) for k in f if k.startswith("seconds_") and f[k] is not None]
    if times:
        lines.append("seconds: " + ", ".join("%s %.1f" % t for t in times))
    return "\n".join(lines)


def main(argv):
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if len(argv) >= 2 else 2
    print(summary(load(argv[1:])))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
