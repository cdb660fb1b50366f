// closest_triangle.hpp — exact distance from points to a triangle soup, with
// Embree's BVH point queries doing the culling (DESIGN.md: Embree for closest-
// point queries). Light header: Embree stays in closest_triangle.cpp.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace lm {

class ClosestTriangle {
 public:
  // The triangles are copied into Embree's BVH (as float, for culling only);
  // distances are computed in double from POINTS, which must outlive this object.
  ClosestTriangle(const std::vector<std::array<double, 3>>& points,
                  const std::vector<std::array<std::uint32_t, 3>>& triangles);
  ~ClosestTriangle();
  ClosestTriangle(const ClosestTriangle&) = delete;
  ClosestTriangle& operator=(const ClosestTriangle&) = delete;

  // Distance from P to the closest triangle no farther than RADIUS, and that
  // triangle's index in TRIANGLE (the smallest index among equally close ones, so
  // the answer never depends on traversal order). None within RADIUS: returns
  // +infinity and TRIANGLE = -1. Thread-safe.
  double distance(const std::array<double, 3>& p, double radius, std::int32_t& triangle) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Exact Euclidean distance from P to triangle ABC (degenerate ones included).
double point_triangle_distance(const std::array<double, 3>& p, const std::array<double, 3>& a,
                               const std::array<double, 3>& b, const std::array<double, 3>& c);

}  // namespace lm
