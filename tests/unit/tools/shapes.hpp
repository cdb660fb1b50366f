// shapes.hpp — small surfaces built in memory for the tests, and exact reference
// geometry (point-triangle distance, ray parity) independent of the code under test.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <vector>

#include "formats/surface.hpp"

namespace lm::test {

// Sphere of RADIUS at CENTRE: an octahedron subdivided LEVEL times, pushed onto the
// sphere; facets wound outward (or inward when INWARD).
inline Surface sphere(double radius, std::array<double, 3> centre, int level, bool inward = false) {
  std::vector<std::array<double, 3>> v = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  std::vector<std::array<std::uint32_t, 3>> t = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                                                 {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      std::array<double, 3> m{(v[a][0] + v[b][0]) / 2, (v[a][1] + v[b][1]) / 2, (v[a][2] + v[b][2]) / 2};
      const double n = std::sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]);
      for (auto& c : m) c /= n;
      v.push_back(m);
      return mid[key] = static_cast<std::uint32_t>(v.size() - 1);
    };
    std::vector<std::array<std::uint32_t, 3>> next;
    for (const auto& f : t) {
      const auto a = midpoint(f[0], f[1]), b = midpoint(f[1], f[2]), c = midpoint(f[2], f[0]);
      next.push_back({f[0], a, c});
      next.push_back({f[1], b, a});
      next.push_back({f[2], c, b});
      next.push_back({a, b, c});
    }
    t.swap(next);
  }
  Surface s;
  for (const auto& p : v)
    s.vertices.push_back({centre[0] + radius * p[0], centre[1] + radius * p[1], centre[2] + radius * p[2]});
  for (auto f : t) {
    if (inward) std::swap(f[1], f[2]);
    s.triangles.push_back(f);
  }
  s.triangle_zone.assign(s.triangles.size(), 0);
  s.zone_names = {"wall"};
  return s;
}

// A and B in one surface (B's vertices renumbered), B's triangles in zone B_ZONE.
inline Surface merge(const Surface& a, const Surface& b, std::uint32_t b_zone = 0) {
  Surface s = a;
  const auto base = static_cast<std::uint32_t>(s.vertices.size());
  s.vertices.insert(s.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (const auto& f : b.triangles) {
    s.triangles.push_back({f[0] + base, f[1] + base, f[2] + base});
    s.triangle_zone.push_back(b_zone);
  }
  while (s.zone_names.size() <= b_zone) s.zone_names.push_back("zone" + std::to_string(s.zone_names.size()));
  return s;
}

using P3 = std::array<double, 3>;
inline P3 sub(P3 a, P3 b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline double dot(P3 a, P3 b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline P3 cross(P3 a, P3 b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Exact distance from P to triangle ABC (region classification on the
// barycentric plane, as in Ericson's Real-Time Collision Detection, 5.1.5).
inline double point_triangle_distance(P3 p, P3 a, P3 b, P3 c) {
  const P3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  auto dist = [&](P3 q) { const P3 d = sub(p, q); return std::sqrt(dot(d, d)); };
  auto lerp = [](P3 x, P3 y, double t) { return P3{x[0] + t * (y[0] - x[0]), x[1] + t * (y[1] - x[1]), x[2] + t * (y[2] - x[2])}; };
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return dist(a);
  const P3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return dist(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return dist(lerp(a, b, d1 / (d1 - d3)));
  const P3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return dist(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return dist(lerp(a, c, d2 / (d2 - d6)));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return dist(lerp(b, c, (d4 - d3) / ((d4 - d3) + (d5 - d6))));
  const double denom = 1 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return dist({a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w});
}

inline double distance_to_surface(const Surface& s, P3 p) {
  double best = 1e300;
  for (const auto& f : s.triangles)
    best = std::min(best, point_triangle_distance(p, s.vertices[f[0]], s.vertices[f[1]], s.vertices[f[2]]));
  return best;
}

// Where a ray from P along DIR crosses triangle ABC (Moller-Trumbore): 0 when it
// misses, else the side it crosses from: +1 from the back, -1 from the front.
inline int ray_crossing(P3 p, P3 dir, P3 a, P3 b, P3 c) {
  const P3 e1 = sub(b, a), e2 = sub(c, a);
  const P3 h = cross(dir, e2);
  const double det = dot(e1, h);
  if (std::abs(det) < 1e-300) return 0;
  const double inv = 1 / det;
  const P3 sv = sub(p, a);
  const double u = inv * dot(sv, h);
  if (u < 0 || u > 1) return 0;
  const P3 q = cross(sv, e1);
  const double v = inv * dot(dir, q);
  if (v < 0 || u + v > 1) return 0;
  if (inv * dot(e2, q) <= 0) return 0;
  return det > 0 ? -1 : 1;
}

// Number of triangles of S (those with select[i]) a ray from P along DIR crosses.
// With random directions, edge hits have probability zero.
template <class Select>
inline int ray_crossings(const Surface& s, P3 p, P3 dir, Select select) {
  int n = 0;
  for (std::size_t i = 0; i < s.triangles.size(); ++i) {
    if (!select(i)) continue;
    const auto& f = s.triangles[i];
    n += ray_crossing(p, dir, s.vertices[f[0]], s.vertices[f[1]], s.vertices[f[2]]) != 0;
  }
  return n;
}

inline P3 random_direction(std::mt19937& rng) {
  std::normal_distribution<double> g;
  P3 d{g(rng), g(rng), g(rng)};
  const double n = std::sqrt(dot(d, d));
  return {d[0] / n, d[1] / n, d[2] / n};
}

// Winding number of S around P, counted along a ray from P along DIR.
inline int ray_winding(const Surface& s, P3 p, P3 dir) {
  int w = 0;
  for (const auto& f : s.triangles) w += ray_crossing(p, dir, s.vertices[f[0]], s.vertices[f[1]], s.vertices[f[2]]);
  return w;
}

// Signed volume enclosed by a closed, consistently oriented surface.
inline double enclosed_volume(const Surface& s) {
  double v = 0;
  for (const auto& f : s.triangles)
    v += dot(s.vertices[f[0]], cross(s.vertices[f[1]], s.vertices[f[2]])) / 6;
  return v;
}

}  // namespace lm::test
