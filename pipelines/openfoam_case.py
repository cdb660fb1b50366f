"""A minimal OpenFOAM v1912 case for blockMesh + castellation-only snappyHexMesh.

Writes the dictionaries of one case directory (controlDict, fvSchemes, fvSolution,
blockMeshDict as a single brick of hex cells over a given box, snappyHexMeshDict with
castellation only: one surface refined to one level, no features, no curvature or gap
refinement, no refinement regions), and reads the cell count back from snappyHexMesh's
log or from checkMesh. Used by the benchmarks (bench/octmesh_vs_snappy.py) and by the
tests that need a mesh OpenFOAM made (tests/tools/meshcheck.test); nothing here times
anything.

Every OpenFOAM tool of the Debian package stops with "Could not find mandatory etc
entry 'controlDict'" unless WM_PROJECT_DIR is set: foam_env() sets it.
"""
import os
import re
import shutil
import subprocess

FOAM_DIR = "/usr/share/openfoam"

# Bounds for snappy's cell budget: large enough never to cut a refinement short
# (32-bit labels in the Debian build).
CELL_LIMIT = 2000000000


def foam_env():
    """Puts WM_PROJECT_DIR into os.environ (unless already set) and returns os.environ,
    so that child processes, including those started through benchlib.timed, see it."""
    os.environ.setdefault("WM_PROJECT_DIR", FOAM_DIR)
    return os.environ


def _num(x):
    """A float as OpenFOAM reads it back exactly (17 significant digits)."""
    return "%.17g" % x


def _vec(v):
    """An OpenFOAM vector literal."""
    return "(%s)" % " ".join(_num(x) for x in v)


def write_dict(case, rel, cls, obj, body):
    """Writes CASE/REL (folders made as needed) with a FoamFile header of class CLS
    naming object OBJ, then BODY: any OpenFOAM dictionary or field file."""
    path = os.path.join(case, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write("FoamFile\n{\n    version 2.0;\n    format ascii;\n"
                "    class %s;\n    object %s;\n}\n\n" % (cls, obj))
        f.write(body.strip() + "\n")


def write_control_dict(case, write_format="binary"):
    """system/controlDict: meshing only, so one step; the mesh is written in
    WRITE_FORMAT, uncompressed (binary is the fair peer of a binary mesh file)."""
    write_dict(case, "system/controlDict", "dictionary", "controlDict", """
application     snappyHexMesh;
startFrom       startTime;
startTime       0;
stopAt          endTime;
endTime         1;
deltaT          1;
writeControl    timeStep;
writeInterval   1;
purgeWrite      0;
writeFormat     %s;
writePrecision  17;
writeCompression off;
timeFormat      general;
timePrecision   6;
runTimeModifiable false;
""" % write_format)


def write_fv_files(case):
    """system/fvSchemes and system/fvSolution: snappyHexMesh builds an fvMesh and
    reads both, though castellation solves nothing."""
    write_dict(case, "system/fvSchemes", "dictionary", "fvSchemes", """
ddtSchemes { default steadyState; }
gradSchemes { default Gauss linear; }
divSchemes { default none; }
laplacianSchemes { default Gauss linear corrected; }
interpolationSchemes { default linear; }
snGradSchemes { default corrected; }
""")
    write_dict(case, "system/fvSolution", "dictionary", "fvSolution", """
solvers {}
""")


def write_block_mesh_dict(case, lo, hi, brick, patch="domain"):
    """system/blockMeshDict: one block of BRICK = (nx, ny, nz) uniform hex cells
    spanning the box LO..HI exactly; its six sides form one patch named PATCH."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    corners = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
               (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    write_dict(case, "system/blockMeshDict", "dictionary", "blockMeshDict", """
convertToMeters 1;

vertices
(
%s
);

blocks
(
    hex (0 1 2 3 4 5 6 7) (%d %d %d) simpleGrading (1 1 1)
);

edges ();

boundary
(
    %s
    {
        type patch;
        faces
        (
            (0 3 2 1)
            (4 5 6 7)
            (0 1 5 4)
            (2 3 7 6)
            (0 4 7 3)
            (1 2 6 5)
        );
    }
);

mergePatchPairs ();
""" % ("\n".join("    " + _vec(c) for c in corners), brick[0], brick[1], brick[2], patch))


def write_snappy_dict(case, surface_file, surface, level, cells_between, location,
                      handle_snap_problems=False, snap=False, layers=None, surface_distance=None):
    """system/snappyHexMeshDict: castellation, and with SNAP the snap, and with LAYERS
    (a dict: "patches", a regex of the patches to grow on; "n" layers; "expansion",
    "final" and "min": expansionRatio, finalLayerThickness and minThickness, sizes
    relative to the local cell) the layers too.

    SURFACE_FILE (in constant/triSurface) is registered as surface SURFACE; every cell
    it cuts is refined to LEVEL (min = max, so curvature refinement cannot add any:
    resolveFeatureAngle 180 makes sure), with CELLS_BETWEEN buffer layers between
    levels; the region containing LOCATION is kept. HANDLE_SNAP_PROBLEMS (snappy's
    default is true) also removes or baffles cells that would be hard to snap; off,
    snappy does only refinement and region selection, like a pure castellation.
    snapControls, addLayersControls and meshQualityControls are read by v1912 even
    with snap and addLayers false, so they are written too, with ordinary values;
    meshQualityControls' minVol and minTetQuality are v1912's meshQualityDict values
    when snapping (they judge the snapped and layered cells), negligible otherwise.
    With LAYERS snappy also writes its layer fields (nSurfaceLayers per wall face).
    With SURFACE_DISTANCE, cells within that distance of the surface get LEVEL too
    (a refinementRegions entry of mode distance: octmesh's --surface-cells)."""
    grow = layers or {"patches": None, "n": 0, "expansion": 1.0, "final": 0.3, "min": 0.1}
    layer_block = ("{}" if not layers else
                   '\n    {\n        "%s"\n        {\n            nSurfaceLayers %d;\n        }\n    }'
                   % (grow["patches"], grow["n"]))
    write_dict(case, "system/snappyHexMeshDict", "dictionary", "snappyHexMeshDict", """
castellatedMesh true;
snap            %(snap)s;
addLayers       %(add_layers)s;

geometry
{
    %(file)s
    {
        type triSurfaceMesh;
        name %(name)s;
    }
}

castellatedMeshControls
{
    maxLocalCells       %(limit)d;
    maxGlobalCells      %(limit)d;
    minRefinementCells  0;
    maxLoadUnbalance    0.10;
    nCellsBetweenLevels %(between)d;

    features ();

    refinementSurfaces
    {
        %(name)s
        {
            level (%(level)d %(level)d);
        }
    }

    resolveFeatureAngle 180;
    planarAngle         30;

    refinementRegions %(regions)s

    locationInMesh %(location)s;
    allowFreeStandingZoneFaces true;
    handleSnapProblems %(handle)s;
}

snapControls
{
    nSmoothPatch 3;
    tolerance    2.0;
    nSolveIter   30;
    nRelaxIter   5;
    nFeatureSnapIter 10;
    implicitFeatureSnap false;
    explicitFeatureSnap false;
    multiRegionFeatureSnap false;
}

addLayersControls
{
    relativeSizes       true;
    layers              %(layers)s
    expansionRatio      %(expansion)r;
    finalLayerThickness %(final)r;
    minThickness        %(min)r;
    nGrow               0;
    featureAngle        60;
    nRelaxIter          3;
    nSmoothSurfaceNormals 1;
    nSmoothNormals      3;
    nSmoothThickness    10;
    maxFaceThicknessRatio 0.5;
    maxThicknessToMedialRatio 0.3;
    minMedialAxisAngle  90;
    nBufferCellsNoExtrude 0;
    nLayerIter          50;
}

meshQualityControls
{
    maxNonOrtho 65;
    maxBoundarySkewness 20;
    maxInternalSkewness 4;
    maxConcave 80;
    minVol %(min_vol)s;
    minTetQuality %(min_tet)s;
    minArea -1;
    minTwist 0.02;
    minDeterminant 0.001;
    minFaceWeight 0.05;
    minVolRatio 0.01;
    minTriangleTwist -1;
    nSmoothScale 4;
    errorReduction 0.75;
    relaxed { maxNonOrtho 75; }
}

mergeTolerance 1e-6;
%(write_flags)s""" % {"file": surface_file, "name": surface, "limit": CELL_LIMIT, "between": cells_between,
       "level": level, "location": _vec(location),
       "regions": ("{}" if not surface_distance else
                   "\n    {\n        %s\n        {\n            mode distance;\n            levels ((%r %d));\n        }\n    }"
                   % (surface, float(surface_distance), level)),
       "handle": "true" if handle_snap_problems else "false",
       "snap": "true" if snap or layers else "false", "add_layers": "true" if layers else "false",
       "layers": layer_block, "expansion": float(grow["expansion"]), "final": float(grow["final"]),
       "min": float(grow["min"]), "min_vol": "1e-13" if snap or layers else "1e-30",
       "min_tet": "1e-15" if snap or layers else "1e-30",
       # with layers, the per-face layer count (0/nSurfaceLayers) that coverage is read from
       "write_flags": "writeFlags (layerFields);\n" if layers else ""})


def surface_name(stl):
    """The name a case gives surface file STL (and snappy its patches: NAME, or
    NAME_REGION for each solid of the STL)."""
    return re.sub(r"[^A-Za-z0-9_]", "_", os.path.splitext(os.path.basename(stl))[0])


def make_case(case, stl, lo, hi, brick, level, cells_between, location,
              handle_snap_problems=False, snap=False, layers=None, surface_distance=None):
    """Creates (or refreshes) case directory CASE meshing surface file STL: copies it to
    constant/triSurface and writes all dictionaries. Returns the surface's name."""
    name = surface_name(stl)
    tri = os.path.join(case, "constant", "triSurface")
    os.makedirs(tri, exist_ok=True)
    surface_file = name + ".stl"
    shutil.copyfile(stl, os.path.join(tri, surface_file))
    write_control_dict(case)
    write_fv_files(case)
    write_block_mesh_dict(case, lo, hi, brick)
    write_snappy_dict(case, surface_file, name, level, cells_between, location,
                      handle_snap_problems, snap, layers, surface_distance)
    return name


def clear_mesh(case):
    """Removes constant/polyMesh, so that the next blockMesh starts from nothing (with
    -overwrite, snappyHexMesh replaces the background mesh in place: a second run would
    refine the first run's result)."""
    shutil.rmtree(os.path.join(case, "constant", "polyMesh"), ignore_errors=True)


def parse_snappy_log(text):
    """From a snappyHexMesh log: {"cells": the cell count of the last mesh summary (in
    v1912 "Refined mesh : cells:N ...", just before "Writing mesh"), "refine_seconds":
    snappy's own "Mesh refined in" time, "seconds": its "Finished meshing in" time};
    missing items are None."""
    cells = re.findall(r"\bcells:\s*(\d+)", text)
    refined = re.findall(r"Mesh refined in\s*=\s*([0-9.eE+-]+)\s*s", text)
    finished = re.findall(r"Finished meshing in\s*=\s*([0-9.eE+-]+)\s*s", text)
    return {
        "cells": int(cells[-1]) if cells else None,
        "refine_seconds": float(refined[-1]) if refined else None,
        "seconds": float(finished[-1]) if finished else None,
    }


def checkmesh(case):
    """Runs checkMesh on CASE's constant mesh; returns (cells, "Mesh OK." or the
    failure line). checkMesh exits 0 even when checks fail, so the verdict is read
    from its output."""
    out = subprocess.run(["checkMesh", "-case", case, "-constant", "-noFunctionObjects"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         env=foam_env())
    with open(os.path.join(case, "log.checkMesh"), "w") as f:
        f.write(out.stdout)
    m = re.search(r"^\s*cells:\s*(\d+)", out.stdout, re.M)
    verdict = re.search(r"^\s*(Mesh OK\.|Failed \d+ mesh checks\.)", out.stdout, re.M)
    return (int(m.group(1)) if m else None,
            verdict.group(1) if verdict else "checkMesh failed (exit %d)" % out.returncode)
