// surface_distance.hpp — how far a mesh's wall boundary is from the surface it
// was meshed from, both ways, measured as exact point-to-triangle distances
// (an AABB tree over the triangles; no signed-distance grid, no sampling of the
// target). It judges whether the boundary stays within a tolerance of the
// input (e.g. half a voxel) and whether sharp edges and corners survived: a cut
// corner shows as a surface vertex far from every wall face.
//
// Light header: standard headers, formats/lmsh.hpp and formats/surface.hpp
// only (CGAL lives in surface_distance.cpp).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "formats/lmsh.hpp"
#include "formats/surface.hpp"

namespace lm {

// Two-sided distance between MESH's wall boundary and SURFACE. The wall
// boundary is every boundary face (neighbour -1) whose zone's bc_type is
// "wall"; other boundary zones (far field, inlets, symmetry, the outer box)
// are not measured in either direction.
//
// Each direction reports the number of samples, the largest, mean and 99th
// percentile distance, and the sample with the largest distance (the first
// one in sample order on ties). p99 is the value at index floor(0.99 * (n - 1))
// of the sorted distances. With no samples every figure is 0.
struct DistanceFigures {
  std::uint64_t samples = 0;
  double max = 0, mean = 0, p99 = 0;
  std::array<double, 3> worst_point{};  // the sample of the max
};

struct SurfaceDistance {
  std::uint64_t wall_faces = 0;  // boundary faces in wall zones

  // Mesh -> surface: points on the wall faces, each one's distance to the
  // nearest surface triangle. The points: every node of a wall face, the
  // midpoint and the points at 1/4 and 3/4 of every edge of a wall face, and
  // every wall face's centroid (the mean of its nodes). A node or edge shared
  // by several wall faces is one sample, so the mean weighs every point once.
  DistanceFigures wall_to_surface;

  // Surface -> mesh: every vertex a triangle uses and the midpoint of every
  // triangle edge (edges by vertex index, so each once), each one's distance to
  // the nearest point of the wall boundary. A wall face is taken as the fan of
  // triangles from its centroid to each of its edges (exact for planar convex
  // faces, and a definite surface for warped ones). Only samples closer than
  // REACH to the wall count: surface parts the mesh legitimately does not cover
  // (outside the meshed domain, under a far-field boundary) are left out.
  DistanceFigures surface_to_wall;

  // Sharp edges -> mesh: the surface's feature edges, sampled at 1/10, 3/10,
  // 5/10, 7/10 and 9/10 of their length, each sample's distance to the wall as
  // above (and within REACH): how far the mesh rounds or cuts the edges. A
  // feature edge is shared by exactly two triangles whose normals differ by
  // more than the feature angle; where the two traverse it the same way (an
  // inconsistently oriented pair) one normal is flipped first, so a badly
  // oriented STL has the same feature edges as a good one.
  std::uint64_t feature_edges = 0;
  DistanceFigures sharp_edges_to_wall;

  // Per surface vertex, its distance to the wall (NaN for a vertex no
  // triangle uses), REACH not applied: to colour the surface by it.
  std::vector<double> vertex_distance;
};

// Measures MESH (keeping the invariants of mesh_problem()) against SURFACE (as
// read_surface() returns it). REACH: surface and edge samples at REACH or
// farther from the wall are not counted; +infinity counts all of them, 0 or NaN
// none. FEATURE_ANGLE_DEG: the angle between two triangles' normals above which
// their shared edge is a feature edge. The result does not depend on the
// number of threads.
//
// Throws BadInputError when MESH has no wall boundary face or SURFACE has no
// triangle (nothing to compare), InternalError for an index out of range.
SurfaceDistance surface_distance(const Mesh& mesh, const Surface& surface, double reach,
                                 double feature_angle_deg = 30);

}  // namespace lm
