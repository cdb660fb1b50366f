#!/usr/bin/env python3
"""foam_solve.py CASE_DIR FLOW_DIR [--report FLOW.json] — a flow solved on a mesh, as
the proof that a solver can use it: OpenFOAM's potentialFoam (v1912) on the mesh that
foam_check.sh converted into CASE_DIR (its constant/polyMesh, which is copied, never
changed), in a fresh case FLOW_DIR.

The flow: potential flow at unit speed. Patches named inlet* bring the stream in
(at unit speed along their inward normal), patches named outlet* fix the potential
and let it out, walls and every other patch slip (no flux through them), and
constraint patches (symmetry, empty, ...) keep their type. potentialFoam is driven by the boundary
alone, so the mesh needs an inlet and an outlet (octmesh --boundary
xmin=inlet:velocity-inlet,xmax=outlet:pressure-outlet).

The verdict, exit 0 only when all hold:
  * potentialFoam ran to its end, and every solve of the potential converged
    (fewer iterations than the solver's limit);
  * the velocity, U = -grad(Phi) by OpenFOAM's own Gauss linear gradient (what
    its solvers use), is finite in every cell and nowhere above MAX_SPEED (100)
    times the stream's. Potential flow past a body stays within a few times the
    stream (1.5 times round a sphere) except at sharp edges, where it is singular:
    it grows like r^(-1/2) towards a knife edge such as a blade's trailing edge,
    so the finest cells there see tens of times the stream (8.8 on the demo blade
    at 384 voxels).
This proves that a solver runs on the mesh to a converged, bounded flow; it is not
a quality check (checkMesh and meshcheck judge the cells: a ball mesh with one
point thrown across the domain, four cells inverted, still solves with speeds
below 8 here, so the pipelines run this step only after checkMesh passed).
The velocity potentialFoam writes itself (fvc::reconstruct of the flux) is not
used, and is deleted so that nobody looks at it: in v1912 it is wrong on cells
that are not orthogonal hexahedra, by an amount that grows as the cells shrink (a
blockMesh box of 2.75 mm cells with jittered points gives speeds of 5e4 there,
the same box scaled to 44 m 0.7; grad(Phi) gives 1.06 on both). The velocity is
FLOW_DIR/0/grad(Phi), negated; its magnitude per cell, as a multiple of the
stream's speed, is FLOW_DIR/speed.txt, one number a line in the mesh's cell order
(OpenFOAM's fluent3DMeshToFoam keeps the FLUENT file's, which is the LMSH mesh's),
for meshslice --values to draw.

Exits 1 on a verdict of no, 2 on a case it cannot set up (no mesh, no inlet or
outlet). Logs in FLOW_DIR (potentialFoam.log, grad.log); --report writes the
figures as JSON ("tool": "foam_solve"), which report_summary.py and the studies
read.
"""
import json
import math
import os
import re
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import openfoam_case  # noqa: E402

MAX_SPEED = 100.0
MAX_ITERATIONS = 2000
SPEED_FILE = "speed.txt"  # in FLOW_DIR: the speed per cell, for meshslice --values
CONSTRAINT_TYPES = ("symmetry", "symmetryPlane", "empty", "wedge", "cyclic", "cyclicAMI", "processor")


class SetupError(Exception):
    pass


def fail_setup(message):
    raise SetupError(message)


def read_patches(boundary_path):
    """[(name, type)] of the patches in a polyMesh boundary file (ascii)."""
    try:
        with open(boundary_path) as f:
            text = f.read()
    except OSError as e:
        fail_setup("%s is missing (%s): convert the mesh first (foam_check.sh)" % (boundary_path, e.strerror))
    text = re.sub(r"FoamFile\s*\{[^}]*\}", "", text, count=1)
    patches = re.findall(r"([A-Za-z_][\w.:-]*)\s*\{[^}]*?\btype\s+(\w+)\s*;", text)
    if not patches:
        fail_setup("%s names no patch" % boundary_path)
    return patches


def field_body(dims, internal, entries):
    """The body of a field file: its dimensions, a uniform internal value and one
    boundary entry per patch."""
    return "dimensions %s;\ninternalField uniform %s;\nboundaryField\n{\n%s}\n" % (
        dims, internal, "".join("    %s { %s }\n" % (name, entry) for name, entry in entries))


def boundary_conditions(patches):
    """The entries of U and p for each patch (see the module's docstring)."""
    u, p = [], []
    for name, kind in patches:
        if kind in CONSTRAINT_TYPES:
            u.append((name, "type %s;" % kind))
            p.append((name, "type %s;" % kind))
        elif kind != "wall" and name.startswith("inlet"):
            # In at unit speed along the patch's inward normal (refValue -1: into
            # the domain), whichever side of the domain it is on.
            u.append((name, "type surfaceNormalFixedValue; refValue uniform -1;"))
            p.append((name, "type zeroGradient;"))
        elif kind != "wall" and name.startswith("outlet"):
            u.append((name, "type zeroGradient;"))
            p.append((name, "type fixedValue; value uniform 0;"))
        else:
            u.append((name, "type slip;"))
            p.append((name, "type zeroGradient;"))
    return u, p


def set_up(case_dir, flow_dir):
    mesh = os.path.join(case_dir, "constant", "polyMesh")
    patches = read_patches(os.path.join(mesh, "boundary"))
    names = [n for n, k in patches if k != "wall"]
    if not any(n.startswith("inlet") for n in names) or not any(n.startswith("outlet") for n in names):
        fail_setup("the mesh has no patch named inlet* and outlet* (patches: %s); give it an inlet and an "
                   "outlet (octmesh --boundary xmin=inlet:velocity-inlet,xmax=outlet:pressure-outlet)"
                   % " ".join(n for n, _ in patches))
    shutil.rmtree(flow_dir, ignore_errors=True)
    shutil.copytree(mesh, os.path.join(flow_dir, "constant", "polyMesh"))
    u, p = boundary_conditions(patches)
    openfoam_case.write_dict(flow_dir, "0/U", "volVectorField", "U", field_body("[0 1 -1 0 0 0 0]", "(0 0 0)", u))
    openfoam_case.write_dict(flow_dir, "0/p", "volScalarField", "p", field_body("[0 2 -2 0 0 0 0]", "0", p))
    openfoam_case.write_control_dict(flow_dir, write_format="ascii")
    openfoam_case.write_fv_files(flow_dir)
    openfoam_case.write_dict(flow_dir, "system/fvSolution", "dictionary", "fvSolution", """
solvers { Phi { solver PCG; preconditioner DIC; tolerance 1e-08; relTol 0; maxIter %d; } }
potentialFlow { nNonOrthogonalCorrectors 3; }
""" % MAX_ITERATIONS)


def run(flow_dir, log_name, command):
    """Runs an OpenFOAM COMMAND in FLOW_DIR with its output in LOG_NAME; returns the log's text."""
    log_path = os.path.join(flow_dir, log_name)
    with open(log_path, "w") as log:
        rc = subprocess.call(command, cwd=flow_dir, stdout=log, stderr=subprocess.STDOUT,
                             env=openfoam_case.foam_env())
    with open(log_path) as f:
        text = f.read()
    return rc, text


def fatal_of(text):
    """Why an OpenFOAM run stopped, in a line, from its log."""
    m = re.search(r"FOAM FATAL[^\n]*\n+([^\n]*\n?[^\n]*)", text)
    if m:
        return " ".join(m.group(1).split())[:200]
    if "sigFpe::sigHandler" in text:
        return "a floating-point exception (a division by zero: a cell or a face with no volume or area?)"
    if "sigSegv::sigHandler" in text:
        return "a segmentation fault"
    return "no message"


def speeds(grad_path):
    """The speed |grad(Phi)| of every cell, from postProcess's volVectorField."""
    with open(grad_path) as f:
        text = f.read()
    m = re.search(r"internalField\s+nonuniform\s+List<vector>\s*(\d+)\s*\(", text)
    if not m:
        m2 = re.search(r"internalField\s+uniform\s+\(([^)]*)\)", text)
        if not m2:
            raise ValueError("%s has no internal field" % grad_path)
        v = [float(x) for x in m2.group(1).split()]
        return [math.sqrt(sum(x * x for x in v))]
    count = int(m.group(1))
    out = []
    for t in re.finditer(r"\(([^()\n]*)\)", text[m.end():]):
        v = [float(x) for x in t.group(1).split()]
        out.append(math.sqrt(sum(x * x for x in v)))
        if len(out) == count:
            break
    if len(out) != count:
        raise ValueError("%s holds %d of its %d cells" % (grad_path, len(out), count))
    return out


def write_speeds(path, speed):
    """The speed of every cell as text, one number a line (formats/cell_values.hpp),
    written whole or not at all."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("# speed / the stream's, per cell in the mesh's cell order (meshslice --values)\n")
        f.write("\n".join("%.6g" % x for x in speed))
        f.write("\n")
    os.replace(tmp, path)


def solve(case_dir, flow_dir):
    """The figures of the flow and the verdict (ok, reason)."""
    set_up(case_dir, flow_dir)
    rc, text = run(flow_dir, "potentialFoam.log", ["potentialFoam", "-writePhi"])
    if rc != 0 or not re.search(r"^End\s*$", text, re.M):
        return {"ran": False}, (False, "potentialFoam stopped: %s (see %s)" % (
            fatal_of(text), os.path.join(flow_dir, "potentialFoam.log")))
    iterations = [int(x) for x in re.findall(r"Solving for Phi,.*No Iterations (\d+)", text)]
    residuals = [float(x) for x in re.findall(r"Solving for Phi,.*Final residual = ([-+0-9.eE]+)", text)]
    continuity = re.search(r"Continuity error = ([-+0-9.eE]+)", text)
    rc, gtext = run(flow_dir, "grad.log", ["postProcess", "-func", "grad(Phi)", "-time", "0"])
    grad_path = os.path.join(flow_dir, "0", "grad(Phi)")
    if rc != 0 or not os.path.exists(grad_path):
        return {"ran": True}, (False, "postProcess grad(Phi) failed: %s (see %s)" % (
            fatal_of(gtext), os.path.join(flow_dir, "grad.log")))
    os.remove(os.path.join(flow_dir, "0", "U"))
    speed = speeds(grad_path)
    write_speeds(os.path.join(flow_dir, SPEED_FILE), speed)
    finite = [s for s in speed if math.isfinite(s)]
    ordered = sorted(finite)
    figures = {
        "ran": True,
        "cells": len(speed),
        "solves": len(iterations),
        "iterations_max": max(iterations) if iterations else 0,
        "final_residual_max": max(residuals) if residuals else None,
        "continuity_error": float(continuity.group(1)) if continuity else None,
        "cells_not_finite": len(speed) - len(finite),
        "speed_max": ordered[-1] if ordered else None,
        "speed_mean": sum(ordered) / len(ordered) if ordered else None,
        "speed_p99": ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))] if ordered else None,
        "speed_limit": MAX_SPEED,
    }
    if not iterations:
        return figures, (False, "potentialFoam solved no potential (see its log)")
    if max(iterations) >= MAX_ITERATIONS:
        return figures, (False, "the potential did not converge in %d iterations (residual %.3g)"
                         % (MAX_ITERATIONS, max(residuals)))
    if figures["cells_not_finite"]:
        return figures, (False, "the velocity is not finite in %d cells" % figures["cells_not_finite"])
    if figures["speed_max"] > MAX_SPEED:
        worst = max(range(len(speed)), key=lambda i: speed[i])
        return figures, (False, "the largest speed is %.4g times the stream's (cell %d), above %g: not a "
                         "potential flow (a tangled cell?)" % (figures["speed_max"], worst, MAX_SPEED))
    return figures, (True, "potentialFoam: solved (%d solves, at most %d iterations), largest speed %.3g "
                           "times the stream's, mean %.3g" % (len(iterations), max(iterations),
                                                               figures["speed_max"], figures["speed_mean"]))


def main(argv):
    args = argv[1:]
    report = None
    if "--report" in args:
        i = args.index("--report")
        if i + 1 >= len(args):
            print("foam_solve: --report needs a file name", file=sys.stderr)
            return 2
        report = args[i + 1]
        del args[i:i + 2]
    if len(args) != 2 or args[0].startswith("-"):
        print("usage: foam_solve.py CASE_DIR FLOW_DIR [--report FLOW.json] (CASE_DIR made by foam_check.sh)",
              file=sys.stderr)
        return 2
    case_dir, flow_dir = args
    try:
        figures, (ok, reason) = solve(case_dir, flow_dir)
    except SetupError as e:
        print("foam_solve: %s" % e, file=sys.stderr)
        return 2
    if report:
        figures.update({"tool": "foam_solve", "passed": ok, "verdict": reason})
        tmp = report + ".tmp"
        with open(tmp, "w") as f:
            json.dump(figures, f, indent=1)
        os.replace(tmp, report)
    print(reason if ok else "foam_solve: " + reason, file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
