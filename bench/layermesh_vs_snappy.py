#!/usr/bin/env python3
"""layermesh against OpenFOAM's snappyHexMesh snap + addLayers, side by side on the same geometry.

What is measured: the wall time of layermesh (5 viscous layers on octmesh's mesh, guided
by the distance field: cut cells out, front projected onto the surface, layers grown,
columns thinned where a cell fails the quality gates) and of snappyHexMesh's snap and
addLayers phases (5 layers on the surface's patches after castellation), and for both the
layer coverage: the share of the wall that carries all 5 layers. Ours is timed as the
whole layermesh command (reading and writing its mesh included); snappy runs as one
command with castellatedMesh, snap and addLayers true, is timed whole too, and its snap
and layer phases are its own "Mesh snapped in" and "Layers added in" times from the log,
which include writing the intermediate meshes; castellation, which octmesh does for us,
is counted on neither side. snappy's phase times are CPU seconds of a serial run: about
wall seconds on an idle machine, less than them on a busy one, so the details table
gives layermesh's CPU seconds too. Also recorded: cells, layermesh's quality gates and
minimum orthogonal quality (from its --report), its exit status (1 when a gate fails:
recorded, not fatal), and checkMesh's cell count and verdict on snappy's result
(untimed).

Coverage: ours is layermesh's coverage.full_stack_percent (share of the wall area with
every layer at the requested heights), all_layers_percent (every layer, the first at the
requested height, where a narrow gap holds them only at a slower growth) and
some_layers_percent (with at least one). snappy's is read from its
nSurfaceLayers field (writeFlags (layerFields); the per-face number of layers on the
wall patch): the share of wall faces with all 5 layers and with at least one, by face
count and, from the mesh's points and faces, by area; its log's layer table (faces,
average layers, overall thickness [m] [%]) is kept as well, and if the field cannot be
read the average layers / 5 stands in (the table says which). The wall areas the two
shares are taken of are recorded next to the surface's own (stl2sdf --measure), since a
mesher that drops part of the wall would otherwise look better covered.

How close each mesh stays to the geometry (untimed, a third table): meshcheck --surface on
layermesh's mesh and on snappy's (through foamMeshToFluent), exact distances to the STL in
voxels of the field: the wall to the STL, the STL to the wall (surface a mesh lost: cut
corners, dropped parts) and the STL's sharp edges to the wall, 99th percentile and max; and
how many pairs of boundary faces cross (meshcheck --self-intersection: a mesh folded over
itself, which no per-cell gate sees).

How it is kept fair: the castellation is octmesh_vs_snappy.py's, with its helpers:
stl2sdf (voxel = surface cell size / 2) and octmesh (--level L --roots 2 --grow 1.5
--cells-between-levels 1 --surface-cells N, seed point = snappy's locationInMesh) run first; octmesh's
brick and domain from its report become snappy's background blockMesh exactly, with
refinementSurfaces level (L L), nCellsBetweenLevels 1, no features, and the same
locationInMesh, so the level-L wall cells of both are the same size. octmesh gets
--surface-cells N (default 2: the layers need cells of the wall's level above them) and
snappy a shell of level L as a refinementRegions entry of mode distance, 2N wall cells
(about octmesh's castellated cell count). Both grow 5 layers
with expansion ratio 1.2 and the same nominal stack: snappy's layers are sized
relative to the local cell (finalLayerThickness 0.3, minThickness 0.1), and layermesh
gets --first-height 0.3 h / 1.2^4 for the wall cell edge h, so its final layer is 0.3 h
too (the JSON records both totals: snappy's as reached, which is less where it
shrinks layers). snappy's other layer, snap and
mesh-quality controls are v1912's usual values (meshQualityDict), and handleSnapProblems
is true, snappy's default before a snap (octmesh_vs_snappy.py turns it off for a pure
castellation; --no-handle-snap-problems does so here). The tools run
alternately REPEATS times (the background mesh is rebuilt before every snappy run) and
medians are compared. A snappy run longer than --timeout is stopped and recorded.

Usage: bench/layermesh_vs_snappy.py [--bin BUILD/bin] [--geometry flange,blade]
                                    [--level 6] [--repeats 1] [--workdir DIR]
                                    [--markdown OUT.md] [--json OUT.json]
"""
import sys

sys.dont_write_bytecode = True  # leave no __pycache__ in the source tree

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import tempfile
import time

import numpy as np

# octmesh_vs_snappy puts pipelines/ on sys.path: its openfoam_case is ours too
import octmesh_vs_snappy as ovs  # noqa: E402
from octmesh_vs_snappy import foam  # noqa: E402
from benchlib import HERE, publish, timed  # noqa: E402

LAYERS = 5
EXPANSION = 1.2
FINAL_THICKNESS = 0.3  # relative to the local cell size (relativeSizes true)
MIN_THICKNESS = 0.1

def wall_patch(surface):
    """Regex of the patches snappy makes from surface SURFACE: SURFACE itself (one
    region) or SURFACE_REGION (one per STL solid)."""
    return r"%s(?:_\w+)?" % re.escape(surface)


def parse_layers_log(text, surface):
    """From a snappyHexMesh log with snap and addLayers: snappy's own phase times
    ("Mesh refined in", "Mesh snapped in", "Layers added in", "Finished meshing in"),
    the cell counts after castellation, snapping and layering ("Refined mesh : cells:N",
    "Snapped mesh : ...", "Layer mesh : ..."), whether it found layers to add at all,
    and the final layer table (the last one; its columns: patch, faces, layers
    (average), overall thickness [m] and [%]) summed over SURFACE's patches: faces,
    face-weighted average layers and thickness %, per patch too. Missing items are None."""
    def last(pattern, conv=float):
        found = re.findall(pattern, text, re.M)
        return conv(found[-1]) if found else None
    num = r"([0-9.eE+-]+)"
    out = {
        "refine_seconds": last(r"Mesh refined in\s*=\s*%s\s*s" % num),
        "snap_seconds": last(r"Mesh snapped in\s*=\s*%s\s*s" % num),
        "layer_seconds": last(r"Layers added in\s*=\s*%s\s*s" % num),
        "seconds": last(r"Finished meshing in\s*=\s*%s\s*s" % num),
        "castellated_cells": last(r"^Refined mesh\s*:\s*cells:(\d+)", int),
        "snapped_cells": last(r"^Snapped mesh\s*:\s*cells:(\d+)", int),
        "layer_cells": last(r"^Layer mesh\s*:\s*cells:(\d+)", int),
        "no_layers": "No layers to generate" in text,
        "warnings": len(re.findall(r"FOAM Warning", text)),
        "layer_iterations": len(re.findall(r"^Layer addition iteration \d+", text, re.M)),
        "table": None,
    }
    header = list(re.finditer(r"^patch\s+faces\s+layers\s+overall thickness\s*\n.*\n-----.*\n", text, re.M))
    if header:
        rows = []
        for line in text[header[-1].end():].splitlines():
            words = line.split()
            if len(words) != 5:
                break
            if re.fullmatch(wall_patch(surface), words[0]):
                rows.append({"patch": words[0], "faces": int(words[1]), "average_layers": float(words[2]),
                             "thickness_m": float(words[3]), "thickness_percent": float(words[4])})
        if rows:
            faces = sum(r["faces"] for r in rows)
            weighted = lambda k: sum(r[k] * r["faces"] for r in rows) / faces if faces else None
            out["table"] = {"faces": faces, "average_layers": weighted("average_layers"),
                            "thickness_m": weighted("thickness_m"),
                            "thickness_percent": weighted("thickness_percent"), "patches": rows}
    return out


def read_binary_list(path, dtype, lists=1):
    """The first LISTS Lists of a binary OpenFOAM file (as openfoam_case's controlDict
    writes the mesh) as one numpy array of DTYPE ('label' or '<f8'; a vectorField comes
    back flattened); a faceCompactList is two lists (offsets, then labels). Raises
    ValueError if the file is not binary."""
    data = open(path, "rb").read()
    head_end = data.index(b"}", data.index(b"FoamFile")) + 1
    head = data[:head_end]
    if not re.search(rb"format\s+binary", head):
        raise ValueError("%s is not binary" % path)
    if dtype == "label":
        dtype = "<i8" if b"label=64" in head else "<i4"
    width = 3 if re.search(rb"class\s+vectorField", head) else 1
    out, pos = [], head_end
    for _ in range(lists):
        m = re.compile(rb"\s(\d+)\s*\(").search(data, pos)
        n = int(m.group(1)) * width
        out.append(np.frombuffer(data, dtype, n, m.end()))
        pos = m.end() + n * np.dtype(dtype).itemsize + 1
    return np.concatenate(out)


def snappy_field_coverage(case, surface):
    """Per-face layer counts on SURFACE's patches from snappy's nSurfaceLayers field
    (writeFlags (layerFields) writes it into a time directory of CASE): faces, faces
    with all LAYERS layers and with at least one, their shares by face count and by
    area (face areas from constant/polyMesh). None if the field cannot be read."""
    fields = [d for d in os.listdir(case) if os.path.isfile(os.path.join(case, d, "nSurfaceLayers"))]
    if not fields:
        return None
    data = open(os.path.join(case, sorted(fields)[-1], "nSurfaceLayers"), "rb").read()
    binary = re.search(rb"format\s+binary", data[:1000]) is not None
    mesh = os.path.join(case, "constant", "polyMesh")
    boundary = open(os.path.join(mesh, "boundary"), errors="replace").read()
    patches = re.findall(r"^\s*(%s)\s*\n\s*\{[^}]*?nFaces\s+(\d+);[^}]*?startFace\s+(\d+);"
                         % wall_patch(surface), boundary, re.M)
    if not patches:
        return None
    bf = data.index(b"boundaryField")
    layers, faces = [], []
    for name, n_faces, start in patches:
        n_faces, start = int(n_faces), int(start)
        m = re.compile(rb"\n\s*%s\s*\n\s*\{" % re.escape(name.encode())).search(data, bf)
        if not m:
            return None
        v = re.compile(rb"value\s+(?:uniform\s+([0-9.eE+-]+)\s*;|nonuniform\s+List<scalar>\s*(\d+)\s*\()"
                       ).search(data, m.end())
        if not v:
            return None
        if v.group(1) is not None:
            values = np.full(n_faces, float(v.group(1)))
        elif binary:
            values = np.frombuffer(data, "<f8", int(v.group(2)), v.end())
        else:
            values = np.array(data[v.end():data.index(b")", v.end())].split(), dtype=float)
        if len(values) != n_faces:
            return None
        layers.append(values)
        faces.append(np.arange(start, start + n_faces))
    layers, faces = np.concatenate(layers), np.concatenate(faces)
    full_stack, some = layers >= LAYERS - 0.5, layers >= 0.5
    n = len(layers)
    result = {"faces": n, "full_stack_faces": int(full_stack.sum()), "some_layers_faces": int(some.sum()),
              "full_stack_percent_faces": 100.0 * full_stack.sum() / n,
              "some_layers_percent_faces": 100.0 * some.sum() / n,
              "faces_by_layers": {str(k): int((np.rint(layers) == k).sum()) for k in range(LAYERS + 1)}}
    try:
        points = read_binary_list(os.path.join(mesh, "points"), "<f8").reshape(-1, 3)
        compact = read_binary_list(os.path.join(mesh, "faces"), "label", lists=2)
        n_all = len(read_binary_list(os.path.join(mesh, "owner"), "label"))
        offsets, labels = compact[:n_all + 1], compact[n_all + 1:]
        area = np.empty(n)
        for i, f in enumerate(faces):
            p = points[labels[offsets[f]:offsets[f + 1]]]
            area[i] = np.linalg.norm(np.cross(p[1:-1] - p[0], p[2:] - p[0]).sum(axis=0)) / 2
        result["wall_area"] = float(area.sum())
        result["full_stack_percent"] = 100.0 * area[full_stack].sum() / area.sum()
        result["some_layers_percent"] = 100.0 * area[some].sum() / area.sum()
    except (OSError, ValueError, IndexError, AttributeError) as e:
        result["area_error"] = str(e)
    return result


def run_layermesh(cmd, log):
    """benchlib.timed for layermesh, whose exit 1 (a quality gate failed, the mesh is
    written) is a result, not a failure: returns (wall s, cpu s, peak RSS bytes, exit
    status), output in file LOG, or None if it exits above 1."""
    rc_file = log + ".rc"
    try:
        t = timed(["/bin/sh", "-c", 'log=$1; rc=$2; shift 2; "$@" >"$log" 2>&1; s=$?; '
                   'echo $s >"$rc"; [ $s -le 1 ]', "sh", log, rc_file] + cmd)
    except SystemExit:
        tail = open(log, errors="replace").read()[-3000:] if os.path.exists(log) else ""
        print("FAILED: %s (log %s)\n%s" % (" ".join(cmd), log, tail), file=sys.stderr)
        return None
    return t + (int(open(rc_file).read()),)


def run_snappy_once(case, timeout):
    """One background mesh (blockMesh, untimed here) plus one snappyHexMesh -overwrite
    (castellation, snap, layers; timed, stopped after TIMEOUT s). Returns (snappy
    timing or None, "ok" / "timed out" / "failed")."""
    foam.clear_mesh(case)
    for d in os.listdir(case):  # the previous run's layer fields
        if re.fullmatch(r"[0-9.eE+-]+", d):
            shutil.rmtree(os.path.join(case, d), ignore_errors=True)
    if ovs.run_logged(["blockMesh", "-case", case], os.path.join(case, "log.blockMesh")) is None:
        return None, "blockMesh failed"
    start = time.monotonic()
    t = ovs.run_logged(["timeout", str(timeout), "snappyHexMesh", "-case", case, "-overwrite"],
                       os.path.join(case, "log.snappyHexMesh"))
    if t is None:
        return None, "timed out" if time.monotonic() - start >= timeout - 1 else "failed"
    return t, "ok"


def checkmesh_details(case):
    """Max non-orthogonality and max skewness from CASE/log.checkMesh (written by
    foam.checkmesh)."""
    text = open(os.path.join(case, "log.checkMesh"), errors="replace").read()
    non_ortho = re.search(r"Mesh non-orthogonality Max:\s*([0-9.eE+-]+)", text)
    skew = re.search(r"Max skewness\s*=\s*([0-9.eE+-]+)", text)
    return {"max_non_orthogonality": float(non_ortho.group(1)) if non_ortho else None,
            "max_skewness": float(skew.group(1)) if skew else None,
            "failed_checks": re.findall(r"^\s*\*\*\*(.*)$", text, re.M)}


def surface_distance(meshcheck, mesh, stl, voxel, report):
    """The wall's distance to STL (meshcheck --surface; exact, CGAL's AABB tree) in voxels:
    {"wall": (p99, max), "stl": (p99, max), "edges": (p99, max), "crossings": n} for wall -> STL,
    STL -> wall, the STL's sharp edges -> wall, and the pairs of boundary faces that cross
    (--self-intersection); None when meshcheck could not measure. MESH is LMSH or
    FLUENT; meshcheck's exit 1 (a gate failed) still measures."""
    done = subprocess.run([meshcheck, mesh, "--surface", stl, "--self-intersection", "--report", report, "-q"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode not in (0, 1):
        print("FAILED: meshcheck --surface on %s: %s" % (mesh, done.stderr.strip()[-300:]), file=sys.stderr)
        return None
    try:
        j = json.load(open(report))
        d, crossings = j["surface_distance"], j["self_intersection"]["crossing_face_pairs"]
    except (OSError, ValueError, KeyError) as e:
        print("FAILED: meshcheck report %s: %s" % (report, e), file=sys.stderr)
        return None
    pick = lambda k: (d[k]["p99"] / voxel, d[k]["max"] / voxel)
    return {"wall": pick("wall_to_surface"), "stl": pick("surface_to_wall"), "edges": pick("sharp_edges_to_wall"),
            "crossings": crossings}


def mtime(path):
    """PATH's modification time, to the second (a build in progress replaces binaries)."""
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(os.stat(path).st_mtime))


def bench_case(name, stl, bbox, level, args, work, bins):
    """All runs of one geometry at one level; returns the result row (a dict)."""
    lo, hi, _ = bbox
    dlo, dhi, brick, _ = ovs.root_brick(lo, hi, args.grow, args.roots)
    root = ovs.root_size(dlo, dhi, brick)
    voxel = root / 2 ** level / 2
    location = ovs.location_in_mesh(dlo, dhi, brick, level, lo)
    case_dir = os.path.join(work, name, "L%d" % level)
    our_dir = os.path.join(case_dir, "levelmesh")
    foam_dir = os.path.join(case_dir, "snappy")
    os.makedirs(our_dir, exist_ok=True)
    row = {"geometry": name, "level": level, "voxel": voxel, "layers": LAYERS, "notes": []}
    print("%s level %d: voxel %.6g, location %s" % (name, level, voxel,
          " ".join("%.6g" % x for x in location)), file=sys.stderr)

    # castellation, untimed here (octmesh_vs_snappy.py times it): the input of layermesh
    vdb = os.path.join(our_dir, "g.vdb")
    lmsh = os.path.join(our_dir, "g.lmsh")
    oct_report = os.path.join(our_dir, "oct.json")
    sdf_report = os.path.join(our_dir, "stl2sdf.json")
    if ovs.run_quiet([bins["stl2sdf"], stl, "--voxel", repr(voxel), "-q", "--measure",
                      "--report", sdf_report, "-o", vdb]) is None:
        row["notes"].append("stl2sdf failed")
        return row
    try:  # the surface's area, for the wall areas the two coverages are shares of
        row["stl_area"] = float(json.load(open(sdf_report))["area"])
    except (OSError, ValueError, KeyError, TypeError):
        row["stl_area"] = None
    oct_time = ovs.run_quiet([bins["octmesh"], vdb, "--level", str(level), "--roots", str(args.roots),
                              "--grow", repr(args.grow),
                              "--cells-between-levels", str(args.cells_between_levels),
                              "--surface-cells", str(args.surface_cells),
                              "--seed-point=" + ",".join(repr(float(x)) for x in location),
                              "--report", oct_report, "-o", lmsh])
    if oct_time is None:
        row["notes"].append("octmesh failed")
        return row
    try:
        report = json.load(open(oct_report))
        brick = [int(n) for n in report["brick"]]
        dlo = np.array(report["domain_min"], dtype=float)
        dhi = np.array(report["domain_max"], dtype=float)
        row["octmesh_cells"] = int(report["cells"])
        row["octmesh_cut_cells"] = report.get("cut_cells")
    except (OSError, ValueError, KeyError, TypeError) as e:
        row["notes"].append("octmesh report unreadable: %s" % e)
        return row
    row["octmesh_wall"] = oct_time[0]
    row["brick"], row["domain_min"], row["domain_max"] = brick, list(dlo), list(dhi)
    row["root"] = ovs.root_size(dlo, dhi, brick)
    # the seed point octmesh used, checked against the brick snappy actually gets
    if ovs.location_in_mesh(dlo, dhi, brick, level, lo) != location:
        location = ovs.location_in_mesh(dlo, dhi, brick, level, lo)
        row["notes"].append("seed point recomputed for octmesh's brick, octmesh rerun with it")
        if ovs.run_quiet([bins["octmesh"], vdb, "--level", str(level), "--roots", str(args.roots),
                          "--grow", repr(args.grow),
                          "--cells-between-levels", str(args.cells_between_levels),
                          "--surface-cells", str(args.surface_cells),
                          "--seed-point=" + ",".join(repr(float(x)) for x in location),
                          "--report", oct_report, "-o", lmsh]) is None:
            row["notes"].append("octmesh failed")
            return row
        row["octmesh_cells"] = int(json.load(open(oct_report))["cells"])
    row["location"] = location

    # LAYERS layers on the surface's patches (one per STL solid: NAME or NAME_REGION)
    layers = {"patches": "%s(_.*)?" % foam.surface_name(stl), "n": LAYERS, "expansion": EXPANSION,
              "final": FINAL_THICKNESS, "min": MIN_THICKNESS}
    # octmesh's --surface-cells N keeps level L up to N - 1 cells out from the cut cells;
    # snappy gets a distance region of 2N wall cells, which gives it about octmesh's
    # castellated cell count (flange, level 6, N = 2: 93097 cells against octmesh's
    # 92768; 1.5 cells gave 46309, hardly more than none, 46113: v1912 marks few cells
    # for a distance below the coarser cells' size).
    wall_cell = row["root"] / 2 ** level
    distance = 2 * args.surface_cells * wall_cell if args.surface_cells > 1 else None
    row["snappy_surface_distance"] = distance
    surface = foam.make_case(foam_dir, stl, dlo, dhi, brick, level, args.cells_between_levels,
                             location, args.handle_snap_problems, snap=True, layers=layers,
                             surface_distance=distance)

    lm_report = os.path.join(our_dir, "lm.json")
    # The same nominal stack as snappy's: its final layer is FINAL_THICKNESS of the wall
    # cell (relativeSizes), so the first is FINAL / EXPANSION^(LAYERS - 1) of it.
    first_height = FINAL_THICKNESS * wall_cell / EXPANSION ** (LAYERS - 1)
    row["first_height_asked"] = first_height
    lm_cmd = [bins["layermesh"], lmsh, "--sdf", vdb, "--layers", str(LAYERS), "--growth", repr(EXPANSION),
              "--first-height", repr(first_height),
              "--report", lm_report, "-o", os.path.join(our_dir, "layers.lmsh")]
    lm_runs, snappy_runs, phases = [], [], []
    row["layermesh_mtime"] = mtime(bins["layermesh"])  # each run must see this build
    rebuilt = False
    for r in range(args.repeats):
        t = run_layermesh(lm_cmd, os.path.join(our_dir, "log.layermesh"))
        rebuilt = rebuilt or mtime(bins["layermesh"]) != row["layermesh_mtime"]
        if t is None:
            row["notes"].append("layermesh failed on run %d" % r)
        else:
            lm_runs.append(t)
        t, status = run_snappy_once(foam_dir, args.timeout)
        if t is None:
            row["notes"].append("snappyHexMesh %s on run %d (see %s)" % (status, r, foam_dir))
            row["snappy_status"] = status
        else:
            snappy_runs.append(t)
            log = parse_layers_log(open(os.path.join(foam_dir, "log.snappyHexMesh"),
                                        errors="replace").read(), surface)
            phases.append(log)
        if not lm_runs and not snappy_runs:
            break
    if rebuilt:
        row["notes"].append("layermesh was rebuilt while it was being run (results may mix builds)")

    if lm_runs:
        row["layermesh"] = ovs.median_run([t[:3] for t in lm_runs])
        row["layermesh_exit"] = [t[3] for t in lm_runs]
        try:
            lm = json.load(open(lm_report))
            row["ours_cells"] = int(lm["cells"])
            row["ours_full_stack_percent"] = float(lm["coverage"]["full_stack_percent"])
            row["ours_all_layers_percent"] = lm["coverage"].get("all_layers_percent")
            row["ours_some_layers_percent"] = float(lm["coverage"]["some_layers_percent"])
            row["ours_passed"] = bool(lm["quality"]["passed"])
            row["ours_min_orthogonal_quality"] = float(
                lm["quality"]["metrics"]["orthogonal_quality"]["min"])
            row["ours_own_seconds"] = float(lm["seconds"]["total"])
            row["ours_log"] = open(os.path.join(our_dir, "log.layermesh"), errors="replace").read()[-3000:]
            row["ours_wall_area"] = lm["coverage"].get("wall_area")
            row["ours_total_thickness"] = lm.get("total_thickness")
            row["ours_first_height"] = lm.get("first_height", {}).get("requested")
            row["ours_failed_gates"] = ["%s (worst %.4g, %d cells)" % (g["gate"], g["worst"], g["failing"])
                                        for g in lm["quality"].get("gates", []) if not g["passed"]]
            row["ours_distance"] = surface_distance(bins["meshcheck"], os.path.join(our_dir, "layers.lmsh"), stl,
                                                    voxel, os.path.join(our_dir, "distance.json"))
            topo = lm["quality"].get("topology", {})
            if topo and not topo.get("ok", True):
                row["ours_topology"] = {k: v for k, v in topo.items() if v not in (0, False, True)}
        except (OSError, ValueError, KeyError, TypeError) as e:
            row["notes"].append("layermesh report unreadable: %s" % e)
    if snappy_runs:
        row["snappy_status"] = "ok"
        row["snappy"] = ovs.median_run(snappy_runs)
        for key in ("refine_seconds", "snap_seconds", "layer_seconds", "seconds"):
            values = [p[key] for p in phases if p[key] is not None]
            row["snappy_" + key] = statistics.median(values) if values else None
        if row["snappy_snap_seconds"] is not None and row["snappy_layer_seconds"] is not None:
            row["snappy_snap_layer_seconds"] = statistics.median(
                p["snap_seconds"] + p["layer_seconds"] for p in phases
                if p["snap_seconds"] is not None and p["layer_seconds"] is not None)
        last = phases[-1]
        row["snappy_castellated_cells"] = last["castellated_cells"]
        row["snappy_snapped_cells"] = last["snapped_cells"]
        row["snappy_cells"] = last["layer_cells"]
        row["snappy_layer_table"] = last["table"]
        row["snappy_layer_iterations"] = last["layer_iterations"]
        row["snappy_warnings"] = last["warnings"]
        if last["no_layers"]:
            row["notes"].append("snappy found no layers to generate (layer specification matched no patch?)")
        row["snappy_coverage"] = snappy_field_coverage(foam_dir, surface)
        cov = row["snappy_coverage"]
        row["snappy_wall_area"] = cov.get("wall_area") if cov else None
        if cov and "full_stack_percent" in cov:
            row["snappy_full_stack_percent"] = cov["full_stack_percent"]
            row["snappy_some_layers_percent"] = cov["some_layers_percent"]
            row["snappy_coverage_kind"] = "area share from nSurfaceLayers"
        elif cov:
            row["snappy_full_stack_percent"] = cov["full_stack_percent_faces"]
            row["snappy_some_layers_percent"] = cov["some_layers_percent_faces"]
            row["snappy_coverage_kind"] = "face share from nSurfaceLayers"
        elif last["table"]:
            row["snappy_full_stack_percent"] = 100.0 * last["table"]["average_layers"] / LAYERS
            row["snappy_coverage_kind"] = "average layers / %d from the log" % LAYERS
            row["notes"].append("snappy's nSurfaceLayers field unreadable: coverage is average layers / 5")
        # How close each mesh stays to the geometry (untimed): snappy's through its own
        # FLUENT export, ours from the LMSH.
        if ovs.run_quiet(["foamMeshToFluent", "-case", foam_dir]) is not None:
            row["snappy_distance"] = surface_distance(
                bins["meshcheck"], os.path.join(foam_dir, "fluentInterface", os.path.basename(foam_dir) + ".msh"),
                stl, voxel, os.path.join(foam_dir, "distance.json"))
        cells, verdict = foam.checkmesh(foam_dir)
        row["checkmesh_cells"], row["checkmesh"] = cells, verdict
        row["checkmesh_details"] = checkmesh_details(foam_dir)
        if row["snappy_cells"] is None:
            row["snappy_cells"] = cells
        elif cells != row["snappy_cells"]:
            row["notes"].append("log says %s cells, checkMesh %s" % (row["snappy_cells"], cells))
    return row


def tables(rows):
    """The comparison table and the details table (Markdown lines)."""
    f2 = lambda x, f="%.2f": "–" if x is None else f % x
    main = [
        "| geometry | level | cells (ours / snappy) | wall s (layermesh / snappy snap + addLayers) "
        "| ratio snappy/ours | coverage with all 5 layers % (ours at the requested heights / ours with growth "
        "slower in narrow gaps / snappy) | min orthogonal quality (ours) "
        "| gates passed (ours) | checkMesh (snappy) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    details = [
        "| geometry | level | brick | castellated cells (octmesh / snappy) | layermesh exit | layermesh CPU s / own s "
        "| snappy s: refine / snap / layers / own total / whole command | some-layer coverage % (ours / snappy) "
        "| snappy layer table: faces, avg layers, thickness % | snappy coverage is | total thickness (ours / snappy) "
        "| wall area (ours / snappy / STL) | failed gates (ours) | checkMesh max non-ortho / skewness | notes |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ow = r["layermesh"][0] if "layermesh" in r else None
        sw = r.get("snappy_snap_layer_seconds")
        passed = r.get("ours_passed")
        main.append("| %s | %d | %s | %s | %s | %s | %s | %s | %s |" % (
            r["geometry"], r["level"], ovs.fmt_pair(r.get("ours_cells"), r.get("snappy_cells"), "%d"),
            ovs.fmt_pair(ow, sw, "%.2f"), ovs.ratio(sw, ow),
            " / ".join(f2(r.get(k), "%.1f") for k in ("ours_full_stack_percent", "ours_all_layers_percent",
                                                       "snappy_full_stack_percent")),
            f2(r.get("ours_min_orthogonal_quality"), "%.3f"),
            "–" if passed is None else ("yes" if passed else "no"),
            r.get("checkmesh", r.get("snappy_status", "–"))))
        table = r.get("snappy_layer_table")
        cm = r.get("checkmesh_details") or {}
        snappy_thick = None
        if table and table.get("thickness_m") is not None:
            snappy_thick = "%.3g m (%.0f%% of asked)" % (table["thickness_m"], table["thickness_percent"])
        details.append("| %s | %d | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            r["geometry"], r["level"], " ".join(str(n) for n in r.get("brick", [])),
            ovs.fmt_pair(r.get("octmesh_cells"), r.get("snappy_castellated_cells"), "%d"),
            ", ".join(str(x) for x in r.get("layermesh_exit", [])) or "–",
            "%s / %s" % (f2(r["layermesh"][1] if "layermesh" in r else None), f2(r.get("ours_own_seconds"))),
            " / ".join(f2(r.get(k)) for k in ("snappy_refine_seconds", "snappy_snap_seconds",
                                               "snappy_layer_seconds", "snappy_seconds"))
            + " / " + ("–" if "snappy" not in r else "%.2f" % r["snappy"][0]),
            ovs.fmt_pair(r.get("ours_some_layers_percent"), r.get("snappy_some_layers_percent"), "%.1f"),
            "–" if not table else "%d, %.2f, %.1f" % (table["faces"], table["average_layers"],
                                                       table["thickness_percent"]),
            r.get("snappy_coverage_kind", "–"),
            "%s / %s" % (f2(r.get("ours_total_thickness"), "%.3g m"), snappy_thick or "–"),
            " / ".join(f2(r.get(k), "%.4g") for k in ("ours_wall_area", "snappy_wall_area", "stl_area")),
            "; ".join(r.get("ours_failed_gates", [])) or "none",
            "%s / %s" % (f2(cm.get("max_non_orthogonality"), "%.1f"), f2(cm.get("max_skewness"), "%.2f")),
            "; ".join(r["notes"])))
    distance = [
        "| geometry | level | wall to STL, voxels: p99 / max (ours; snappy) | STL to wall: p99 / max (ours; snappy) "
        "| STL's sharp edges to wall: p99 / max (ours; snappy) | boundary face pairs that cross (ours; snappy) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        ours, snappy = r.get("ours_distance"), r.get("snappy_distance")
        cell = lambda d, k: "–" if not d else "%.2f / %.2f" % d[k]
        crossings = lambda d: "–" if not d else "%d" % d["crossings"]
        distance.append("| %s | %d | %s | %s; %s |" % (r["geometry"], r["level"], " | ".join(
            "%s; %s" % (cell(ours, k), cell(snappy, k)) for k in ("wall", "stl", "edges")),
            crossings(ours), crossings(snappy)))
    return main, details, distance


def main():
    ap = ovs.common_arguments("stl2sdf, octmesh and layermesh", "flange,blade", "6")
    ap.add_argument("--timeout", type=int, default=1200,
                    help="stop a snappyHexMesh run after this many seconds (default: 1200)")
    ap.add_argument("--no-handle-snap-problems", dest="handle_snap_problems", action="store_false",
                    help="castellate as octmesh_vs_snappy.py does (handleSnapProblems false); by "
                         "default snappy removes/baffles hard-to-snap cells, its default before snapping")
    ap.add_argument("--surface-cells", type=int, default=2,
                    help="octmesh --surface-cells (level L that many cells out from the surface, the "
                         "layers' room), and snappy the same shell as a distance refinement region "
                         "(default: 2; 1: plain refinement for both)")
    ap.add_argument("--workdir", help="keep the cases here (default: a temporary directory)")
    ap.add_argument("--keep", action="store_true", help="do not remove the temporary workdir")
    ap.add_argument("--markdown", help="write the result tables (Markdown) here too")
    ap.add_argument("--json", help="write the raw results (JSON) here")
    args = ap.parse_args()

    names = [g.strip() for g in args.geometry.split(",") if g.strip()]
    unknown = [g for g in names if g not in ovs.GEOMETRIES]
    if unknown:
        ap.error("unknown geometry %s (known: %s)" % (", ".join(unknown), ", ".join(ovs.GEOMETRIES)))
    levels = [int(x) for x in args.level.split(",")]
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    bins = {t: os.path.join(args.bin, t) for t in ("stl2sdf", "octmesh", "layermesh", "meshcheck")}
    missing = [p for p in bins.values() if not os.access(p, os.X_OK)]
    if missing:
        sys.exit("not built: %s" % ", ".join(missing))
    foam.foam_env()
    for tool in ("blockMesh", "snappyHexMesh", "checkMesh", "foamMeshToFluent", "timeout"):
        if not shutil.which(tool):
            sys.exit("%s not found: apt-get install openfoam" % tool)

    versions = {t: {"path": os.path.abspath(p), "size": os.stat(p).st_size, "mtime": mtime(p)}
                for t, p in bins.items()}  # as the run starts

    work = os.path.abspath(args.workdir) if args.workdir else tempfile.mkdtemp(prefix="lm_layers_")
    os.makedirs(work, exist_ok=True)
    rows, geometry_info = [], []
    for name in names:
        os.makedirs(os.path.join(work, name), exist_ok=True)
        stl = ovs.unpack(name, os.path.join(work, name))
        bbox = ovs.stl_bbox(stl)
        geometry_info.append("%s: %d triangles, bounding box %s .. %s" % (
            name, bbox[2], " ".join("%.6g" % x for x in bbox[0]), " ".join("%.6g" % x for x in bbox[1])))
        for level in levels:
            rows.append(bench_case(name, stl, bbox, level, args, work, bins))
            rows[-1]["binaries"] = versions
            if args.json:  # partial results survive an interrupted run
                with open(args.json, "w") as f:
                    json.dump(rows, f, indent=1, default=float)

    main_table, details, distance = tables(rows)
    title = ("layermesh vs snappyHexMesh snap + addLayers: %d layers, expansion %g, roots %d, "
             "grow %g, nCellsBetweenLevels %d, surface cells %d, handleSnapProblems %s, median of %d alternating run(s)"
             % (LAYERS, EXPANSION, args.roots, args.grow, args.cells_between_levels, args.surface_cells,
                "true" if args.handle_snap_problems else "false", args.repeats))
    text = "\n".join([title, ""] + ["- " + g for g in geometry_info] + [""] + main_table
                     + [""] + details + ["", "How close each mesh stays to the geometry (meshcheck --surface, exact "
                                          "distances; voxel = half the wall cell), and whether it crosses itself "
                                          "(meshcheck --self-intersection):", ""] + distance)
    publish(text, rows, args, work)


if __name__ == "__main__":
    main()
