// isosurface.hpp — the isosurface φ = ISOVALUE of a distance field as a triangle
// surface, facets facing out of the solid (φ increasing). Used by sdf2stl and by the
// tools that rebuild fields from their own surface (sdfedit, ffd).
//
// HEAVY HEADER (OpenVDB): include only from library translation units.
#pragma once

#include <openvdb/openvdb.h>

#include "formats/surface.hpp"

namespace lm {

// Marching cubes through OpenVDB's volumeToMesh, quads split in two. ADAPTIVITY 0
// keeps one polygon per voxel; up to 1 merges flat regions. World coordinates, one
// zone named "surface"; empty when φ never crosses ISOVALUE.
Surface isosurface(const openvdb::FloatGrid& grid, double isovalue = 0.0, double adaptivity = 0.0);

}  // namespace lm
