// cell_values.hpp — a column of numbers, one per cell of a mesh, as plain text:
// how a solver's per-cell result comes back to the tools that draw meshes
// (meshslice --values). pipelines/foam_solve.py writes its speed this way; its
// cells are in the mesh's own order, which mesh2fluent writes (one cell zone:
// LMSH order) and OpenFOAM's fluent3DMeshToFoam keeps.
//
// The text: numbers in strtod syntax separated by white space (any number to a
// line); '#' starts a comment that runs to the end of its line; "nan" is a cell
// without a value. Light header: standard headers only.
#pragma once

#include <string>
#include <vector>

namespace lm {

// The numbers of TEXT in order. NAME (the file, for messages) names the line
// of a word that is not a number, in a BadInputError.
std::vector<double> parse_cell_values(const std::string& text, const std::string& name);

}  // namespace lm
