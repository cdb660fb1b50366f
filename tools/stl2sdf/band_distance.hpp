// band_distance.hpp — the exact unsigned distance band of a triangle surface, by
// scan conversion.
//
// Every voxel centre within BAND voxels of some triangle gets its exact Euclidean
// distance to the closest triangle and that triangle's index. Exact by construction:
// each triangle visits every voxel of its slab (the points within BAND of its plane,
// inside its box grown by BAND), so no voxel can miss its closest triangle — unlike
// a band grown outwards from the surface by passing closest triangles from voxel to
// voxel, which is up to 0.8 voxel off near edges (measured on OpenVDB's).
//
// HEAVY HEADER (OpenVDB): include only from library translation units.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <openvdb/openvdb.h>

namespace lm {

struct BandDistance {
  // Unsigned distance in world units (index distance × voxel), active where it is
  // below band × voxel; inactive values are band × voxel. Linear transform of VOXEL.
  openvdb::FloatGrid::Ptr distance;
  // Index of the closest triangle (ties: the lowest index), same topology as
  // DISTANCE; inactive and background value -1.
  openvdb::Int32Grid::Ptr closest;
  std::uint64_t distance_evaluations = 0;  // point-triangle distances computed
};

// POINTS are in index space (voxel (i,j,k) is centred at (i,j,k)); BAND in voxels
// (> 0), VOXEL in world units. The result is the same for any thread count. Shows
// a progress bar on a terminal.
BandDistance band_distance(const std::vector<std::array<double, 3>>& points,
                           const std::vector<std::array<std::uint32_t, 3>>& triangles,
                           double band, double voxel);

// The point of TRIANGLE (indices into POINTS, index space) nearest P, by the
// same case analysis as the band's distances.
std::array<double, 3> closest_point_on_triangle(const std::vector<std::array<double, 3>>& points,
                                                const std::array<std::uint32_t, 3>& triangle,
                                                const std::array<double, 3>& p);

}  // namespace lm
