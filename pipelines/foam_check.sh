#!/usr/bin/env bash
# foam_check.sh MESH.msh CASE_DIR — OpenFOAM (v1912) as the independent reader of a
# FLUENT file: fluent3DMeshToFoam converts it in a fresh case CASE_DIR and checkMesh
# checks it (volumes printed to 17 digits). Logs: CASE_DIR/convert.log, check.log.
# Prints checkMesh's verdict; exits 0 on "Mesh OK.", 1 when a check failed, 2 when
# the converter failed. (checkMesh itself exits 0 even when checks fail.)
set -euo pipefail
if [ $# -ne 2 ]; then echo "usage: foam_check.sh MESH.msh CASE_DIR" >&2; exit 2; fi
msh=$(realpath "$1") dir=$2
export WM_PROJECT_DIR=${WM_PROJECT_DIR:-/usr/share/openfoam}
rm -rf "$dir" && mkdir -p "$dir/system"
cat > "$dir/system/controlDict" <<'DICT'
FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }
application checkMesh; startFrom startTime; startTime 0; stopAt endTime; endTime 1; deltaT 1;
writeControl timeStep; writeInterval 1; writeFormat ascii; writePrecision 17; writeCompression off;
timeFormat general; timePrecision 6; runTimeModifiable false;
DICT
cat > "$dir/system/fvSchemes" <<'DICT'
FoamFile { version 2.0; format ascii; class dictionary; object fvSchemes; }
ddtSchemes { default steadyState; } gradSchemes { default Gauss linear; } divSchemes { default none; }
laplacianSchemes { default Gauss linear corrected; } interpolationSchemes { default linear; }
snGradSchemes { default corrected; }
DICT
echo 'FoamFile { version 2.0; format ascii; class dictionary; object fvSolution; }' > "$dir/system/fvSolution"
cd "$dir"
if ! fluent3DMeshToFoam "$msh" > convert.log 2>&1; then
  echo "foam_check: fluent3DMeshToFoam could not read $1 (see $dir/convert.log)" >&2
  exit 2
fi
checkMesh > check.log 2>&1 || true
if grep -q "^Mesh OK." check.log; then echo "checkMesh: Mesh OK."; exit 0; fi
echo "checkMesh: $(grep -E "Failed [0-9]+ mesh checks" check.log || echo "no verdict") (see $dir/check.log)"
exit 1
