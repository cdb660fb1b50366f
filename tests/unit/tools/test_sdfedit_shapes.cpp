// sdfedit's analytic tool shapes: exact distances at known points, the eikonal
// property, agreement with a brute-force distance to a dense sampling of each
// surface (sampled here from the shape's definition, not from the code under test),
// placement, bounds, and the refusal of every malformed spec with a one-line message.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "libcommon/errors.hpp"
#include "tools/sdfedit/shapes.hpp"

namespace lm {
namespace {

constexpr double kPi = 3.14159265358979323846;

double norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

double dist(const Vec3& a, const Vec3& b) { return norm({a[0] - b[0], a[1] - b[1], a[2] - b[2]}); }

// Points on the surface of S in local coordinates, N steps per main parameter.
std::vector<Vec3> local_surface(const ShapeSpec& s, int n) {
  std::vector<Vec3> out;
  const double hh = s.height / 2;
  auto ring = [&](double rho, double z, int steps) {
    for (int j = 0; j < steps; ++j) {
      const double phi = 2 * kPi * j / steps;
      out.push_back({rho * std::cos(phi), rho * std::sin(phi), z});
    }
  };
  switch (s.kind) {
    case ShapeKind::Sphere:
      for (int i = 0; i <= n; ++i) ring(s.radius * std::sin(kPi * i / n), s.radius * std::cos(kPi * i / n), 2 * n);
      break;
    case ShapeKind::Box: {
      const double e = s.round;
      const Vec3 b{s.size[0] / 2 - e, s.size[1] / 2 - e, s.size[2] / 2 - e};
      const int m = n / 2, q = n / 8;
      for (int k = 0; k < 3; ++k) {
        const int a = (k + 1) % 3, c = (k + 2) % 3;
        for (int sg : {-1, 1})
          for (int i = 0; i <= m; ++i)
            for (int j = 0; j <= m; ++j) {
              Vec3 p;
              p[k] = sg * (b[k] + e);
              p[a] = -b[a] + 2 * b[a] * i / m;
              p[c] = -b[c] + 2 * b[c] * j / m;
              out.push_back(p);
            }
        if (e == 0) continue;
        for (int sa : {-1, 1})  // quarter cylinders along edges parallel to axis k
          for (int sc : {-1, 1})
            for (int i = 0; i <= m; ++i)
              for (int j = 0; j <= q; ++j) {
                const double t = kPi / 2 * j / q;
                Vec3 p;
                p[k] = -b[k] + 2 * b[k] * i / m;
                p[a] = sa * (b[a] + e * std::cos(t));
                p[c] = sc * (b[c] + e * std::sin(t));
                out.push_back(p);
              }
      }
      if (e > 0)  // eighth spheres at the corners
        for (int sx : {-1, 1})
          for (int sy : {-1, 1})
            for (int sz : {-1, 1})
              for (int i = 0; i <= q; ++i)
                for (int j = 0; j <= q; ++j) {
                  const double th = kPi / 2 * i / q, ph = kPi / 2 * j / q;
                  out.push_back({sx * (b[0] + e * std::sin(th) * std::cos(ph)),
                                 sy * (b[1] + e * std::sin(th) * std::sin(ph)), sz * (b[2] + e * std::cos(th))});
                }
      break;
    }
    case ShapeKind::Cylinder:
      for (int i = 0; i <= n; ++i) ring(s.radius, -hh + s.height * i / n, 2 * n);
      for (int i = 0; i <= n / 2; ++i) {
        ring(s.radius * i / (n / 2), -hh, 2 * n);
        ring(s.radius * i / (n / 2), hh, 2 * n);
      }
      break;
    case ShapeKind::Capsule:
      for (int i = 0; i <= n; ++i) ring(s.radius, -hh + s.height * i / n, 2 * n);
      for (int i = 0; i <= n / 2; ++i) {
        const double t = kPi / 2 * i / (n / 2);
        ring(s.radius * std::sin(t), hh + s.radius * std::cos(t), 2 * n);
        ring(s.radius * std::sin(t), -hh - s.radius * std::cos(t), 2 * n);
      }
      break;
    case ShapeKind::Cone:
      for (int i = 0; i <= n; ++i) {
        const double t = double(i) / n;
        ring(s.radius + t * (s.radius2 - s.radius), -hh + t * s.height, 2 * n);
      }
      for (int i = 0; i <= n / 2; ++i) {
        ring(s.radius * i / (n / 2), -hh, 2 * n);
        ring(s.radius2 * i / (n / 2), hh, 2 * n);
      }
      break;
    case ShapeKind::Torus:
      for (int i = 0; i < 2 * n; ++i)
        for (int j = 0; j < n; ++j) {
          const double u = 2 * kPi * i / (2 * n), v = 2 * kPi * j / n;
          const double rho = s.major_radius + s.radius * std::cos(v);
          out.push_back({rho * std::cos(u), rho * std::sin(u), s.radius * std::sin(v)});
        }
      break;
    case ShapeKind::HalfSpace:
      for (int i = 0; i <= 2 * n; ++i)
        for (int j = 0; j <= 2 * n; ++j) out.push_back({-4 + 8.0 * i / (2 * n), -4 + 8.0 * j / (2 * n), 0});
      break;
    default:
      break;
  }
  return out;
}

std::vector<Vec3> world_surface(const ShapeSpec& s, int n) {
  auto pts = local_surface(s, n);
  for (auto& p : pts) p = s.placement.to_world(p);
  return pts;
}

// Analytic kinds used by the property tests, each under a non-trivial placement.
const char* const kPlacement = " rotate=0.3,-1,0.5,37 at=0.5,-1,2 scale=1.3";
const std::vector<std::string> kKinds = {
    "sphere r=1",        "box size=2,1,1.4",         "box size=2,1,1.4 round=0.3", "cylinder r=0.6 h=2",
    "capsule r=0.4 h=1.5", "cone r1=0.8 r2=0.2 h=1.6", "cone r1=0.1 r2=0.7 h=1.2",  "cone r1=0.7 r2=0 h=1.5",
    "torus R=1 r=0.3",   "halfspace"};

// A random point near S: in its bounds grown by half its size (halfspace: local cube).
Vec3 random_point(const ShapeSpec& s, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  if (!s.bounded()) return s.placement.to_world({-2 + 4 * u(rng), -2 + 4 * u(rng), -2 + 4 * u(rng)});
  Vec3 lo, hi;
  s.bounds(0, lo, hi);
  Vec3 p;
  for (int k = 0; k < 3; ++k) {
    const double pad = (hi[k] - lo[k]) / 2;
    p[k] = lo[k] - pad + (hi[k] - lo[k] + 2 * pad) * u(rng);
  }
  return p;
}

double size_of(const ShapeSpec& s) {
  if (!s.bounded()) return 2 * s.placement.scale;
  Vec3 lo, hi;
  s.bounds(0, lo, hi);
  return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
}

// ---------------------------------------------------------------- exact values

TEST(SdfeditShapes, SphereExactValues) {
  const auto s = parse_shape("sphere r=1");
  EXPECT_NEAR(s.distance({3, 0, 0}), 2, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0}), -1, 1e-12);
  EXPECT_NEAR(s.distance({0.5, 0, 0}), -0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 1, 0}), 0, 1e-12);
  const double c = 1 / std::sqrt(3.0);
  EXPECT_NEAR(s.distance({c, c, -c}), 0, 1e-12);
}

TEST(SdfeditShapes, BoxExactValues) {
  const auto s = parse_shape("box size=2,4,6");
  EXPECT_NEAR(s.distance({2, 3, 4}), std::sqrt(3.0), 1e-12);  // corner region
  EXPECT_NEAR(s.distance({2, 3, 0}), std::sqrt(2.0), 1e-12);  // edge region
  EXPECT_NEAR(s.distance({1.5, 0, 0}), 0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0}), -1, 1e-12);
  EXPECT_NEAR(s.distance({0.5, 1.5, 0}), -0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, -2.5}), -0.5, 1e-12);
  EXPECT_NEAR(s.distance({1, 0.3, -2}), 0, 1e-12);
  EXPECT_NEAR(s.distance({-0.2, 2, 1}), 0, 1e-12);
  EXPECT_NEAR(s.distance({1, 2, 3}), 0, 1e-12);
}

TEST(SdfeditShapes, RoundedBoxExactValues) {
  const auto s = parse_shape("box size=2,2,2 round=0.5");
  EXPECT_NEAR(s.distance({2, 2, 2}), 1.5 * std::sqrt(3.0) - 0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0}), -1, 1e-12);
  EXPECT_NEAR(s.distance({1.2, 0, 0}), 0.2, 1e-12);
  EXPECT_NEAR(s.distance({0.9, 0.2, 0}), -0.1, 1e-12);
  const double c = 0.5 + 0.5 / std::sqrt(3.0);
  EXPECT_NEAR(s.distance({c, c, c}), 0, 1e-12);     // rounded corner
  EXPECT_NEAR(s.distance({1, 0.5, 0}), 0, 1e-12);   // where the flat face ends
  EXPECT_NEAR(s.distance({0.5 + 0.5 * std::cos(0.3), 0.5 + 0.5 * std::sin(0.3), 0.1}), 0, 1e-12);
  EXPECT_GT(s.distance({1, 1, 0}), 0);  // the sharp box's edge is cut away
  // Rounding by half the edge gives a ball.
  const auto ball = parse_shape("box size=2,2,2 round=1");
  EXPECT_NEAR(ball.distance({3, 0, 0}), 2, 1e-12);
  EXPECT_NEAR(ball.distance({2, 2, 2}), 2 * std::sqrt(3.0) - 1, 1e-12);
  EXPECT_NEAR(ball.distance({0, 0, 0}), -1, 1e-12);
}

TEST(SdfeditShapes, CylinderExactValues) {
  const auto s = parse_shape("cylinder r=1 h=2");
  EXPECT_NEAR(s.distance({2, 0, 2}), std::sqrt(2.0), 1e-12);  // rim region: distance to the rim circle
  EXPECT_NEAR(s.distance({0, -3, 3}), std::sqrt(8.0), 1e-12);
  EXPECT_NEAR(s.distance({3, 0, 0}), 2, 1e-12);
  EXPECT_NEAR(s.distance({0.3, 0, 1.5}), 0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0}), -1, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0.5}), -0.5, 1e-12);
  EXPECT_NEAR(s.distance({0.8, 0, 0}), -0.2, 1e-12);
  EXPECT_NEAR(s.distance({0, 1, 0.3}), 0, 1e-12);
  EXPECT_NEAR(s.distance({0.5, 0, -1}), 0, 1e-12);
}

TEST(SdfeditShapes, CapsuleExactValues) {
  const auto s = parse_shape("capsule r=0.5 h=2");
  EXPECT_NEAR(s.distance({0, 0, 3}), 1.5, 1e-12);
  EXPECT_NEAR(s.distance({2, 0, 0.3}), 1.5, 1e-12);
  EXPECT_NEAR(s.distance({3, 4, 1}), 4.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0}), -0.5, 1e-12);
  EXPECT_NEAR(s.distance({0.2, 0, 0.9}), -0.3, 1e-12);
  EXPECT_NEAR(s.distance({0.5, 0, 1}), 0, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, -1.5}), 0, 1e-12);
  EXPECT_NEAR(s.distance({0, 0.5 * std::cos(0.4), 1 + 0.5 * std::sin(0.4)}), 0, 1e-12);
}

TEST(SdfeditShapes, ConeExactValues) {
  const auto s = parse_shape("cone r1=1 r2=0.5 h=2");
  const double len = std::sqrt(4.25);   // slant from (1,-1) to (0.5,1) in (rho, z)
  const double nr = 2 / len, nz = 0.5 / len;  // its outward normal
  EXPECT_NEAR(s.distance({0.75, 0, 0}), 0, 1e-12);  // slant midpoint
  EXPECT_NEAR(s.distance({1, 0, -1}), 0, 1e-12);
  EXPECT_NEAR(s.distance({0, 0.5, 1}), 0, 1e-12);
  EXPECT_NEAR(s.distance({0.2, 0.1, 1}), 0, 1e-12);
  EXPECT_NEAR(s.distance({0, 0.75 + 0.3 * nr, 0.3 * nz}), 0.3, 1e-12);  // off the slant side
  EXPECT_NEAR(s.distance({0, 0.75 - 0.2 * nr, -0.2 * nz}), -0.2, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0}), -1.5 / len, 1e-12);
  EXPECT_NEAR(s.distance({2, 0, -2}), std::sqrt(2.0), 1e-12);  // beyond the bottom rim
  EXPECT_NEAR(s.distance({0.3, 0, -1.5}), 0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 0.2, 1.7}), 0.7, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0.95}), -0.05, 1e-12);
  // Pointed cone: the apex is on the surface, and above it the distance is to the apex.
  const auto p = parse_shape("cone r1=1 r2=0 h=2");
  EXPECT_NEAR(p.distance({0, 0, 1}), 0, 1e-12);
  EXPECT_NEAR(p.distance({0, 0, 2}), 1, 1e-12);
  // Wider at the top (r2 > r1): mirror image of the first cone.
  const auto w = parse_shape("cone r1=0.5 r2=1 h=2");
  EXPECT_NEAR(w.distance({0, 0.75 + 0.3 * nr, -0.3 * nz}), 0.3, 1e-12);
  EXPECT_NEAR(w.distance({2, 0, 2}), std::sqrt(2.0), 1e-12);
}

TEST(SdfeditShapes, TorusExactValues) {
  const auto s = parse_shape("torus R=2 r=0.5");
  EXPECT_NEAR(s.distance({2, 0, 0}), -0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 0}), 1.5, 1e-12);
  EXPECT_NEAR(s.distance({2, 0, 1.5}), 1, 1e-12);
  EXPECT_NEAR(s.distance({0, 0, 3}), std::sqrt(13.0) - 0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 3, 0}), 0.5, 1e-12);
  EXPECT_NEAR(s.distance({0, 2.2, 0}), -0.3, 1e-12);
  EXPECT_NEAR(s.distance({2.5, 0, 0}), 0, 1e-12);
  EXPECT_NEAR(s.distance({0, -1.5, 0}), 0, 1e-12);
  EXPECT_NEAR(s.distance({2, 0, 0.5}), 0, 1e-12);
  const double rho = 2 + 0.5 * std::cos(1.0);
  EXPECT_NEAR(s.distance({rho * std::cos(0.7), rho * std::sin(0.7), 0.5 * std::sin(1.0)}), 0, 1e-12);
}

TEST(SdfeditShapes, HalfSpaceExactValues) {
  const auto s = parse_shape("halfspace");
  EXPECT_NEAR(s.distance({0, 0, 2}), 2, 1e-12);
  EXPECT_NEAR(s.distance({5, -3, -1}), -1, 1e-12);
  EXPECT_NEAR(s.distance({7, 8, 0}), 0, 1e-12);
  const auto t = parse_shape("halfspace at=0,0,1 axis=1,0,0");  // solid x <= 0
  EXPECT_NEAR(t.distance({3, 9, 9}), 3, 1e-12);
  EXPECT_NEAR(t.distance({-2, 0, 1}), -2, 1e-12);
  EXPECT_NEAR(t.distance({0, -4, 7}), 0, 1e-12);
}

// ---------------------------------------------------------------- properties

TEST(SdfeditShapes, EikonalAwayFromMedialAxis) {
  std::mt19937 rng(12345);
  for (const auto& text : kKinds) {
    SCOPED_TRACE(text);
    const auto s = parse_shape(text + kPlacement);
    const double h = 1e-6 * size_of(s);
    int used = 0;
    const int total = 400;
    for (int i = 0; i < total; ++i) {
      const Vec3 p = random_point(s, rng);
      Vec3 central, forward, backward;
      const double d0 = s.distance(p);
      for (int k = 0; k < 3; ++k) {
        Vec3 a = p, b = p;
        a[k] += h;
        b[k] -= h;
        const double da = s.distance(a), db = s.distance(b);
        central[k] = (da - db) / (2 * h);
        forward[k] = (da - d0) / h;
        backward[k] = (d0 - db) / h;
      }
      // A kink (medial axis, or an edge on the surface) inside the stencil: skip.
      if (dist(forward, backward) > 1e-4) continue;
      ++used;
      EXPECT_NEAR(norm(central), 1, 1e-4) << "at " << p[0] << "," << p[1] << "," << p[2];
    }
    EXPECT_GE(used, total * 9 / 10);
  }
}

TEST(SdfeditShapes, MatchesBruteForceDistanceToSampledSurface) {
  std::mt19937 rng(777);
  for (const auto& text : kKinds) {
    SCOPED_TRACE(text);
    const auto s = parse_shape(text + kPlacement);
    const auto surface = world_surface(s, 240);
    ASSERT_GT(surface.size(), 1000u);
    const double tol = 0.02 * size_of(s);
    for (int i = 0; i < 30; ++i) {
      const Vec3 p = random_point(s, rng);
      double brute = std::numeric_limits<double>::infinity();
      for (const auto& q : surface) brute = std::min(brute, dist(p, q));
      const double d = s.distance(p);
      // No surface point is nearer than the exact distance; the samples are dense.
      EXPECT_LE(std::fabs(d), brute + 1e-9);
      EXPECT_GE(std::fabs(d), brute - tol) << "d=" << d << " brute=" << brute;
    }
  }
}

TEST(SdfeditShapes, BoundsEncloseTheSurfaceTightly) {
  for (const auto& text : kKinds) {
    SCOPED_TRACE(text);
    const auto s = parse_shape(text + kPlacement);
    Vec3 lo, hi;
    if (!s.bounded()) {
      s.bounds(1, lo, hi);
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(lo[k], -std::numeric_limits<double>::infinity());
        EXPECT_EQ(hi[k], std::numeric_limits<double>::infinity());
      }
      continue;
    }
    s.bounds(0, lo, hi);
    const auto surface = world_surface(s, 240);
    Vec3 smin{1e300, 1e300, 1e300}, smax{-1e300, -1e300, -1e300};
    for (const auto& q : surface)
      for (int k = 0; k < 3; ++k) {
        smin[k] = std::min(smin[k], q[k]);
        smax[k] = std::max(smax[k], q[k]);
      }
    const double tol = 0.01 * size_of(s);
    for (int k = 0; k < 3; ++k) {
      EXPECT_LE(lo[k], smin[k] + 1e-9);
      EXPECT_GE(hi[k], smax[k] - 1e-9);
      EXPECT_GE(lo[k], smin[k] - tol);  // tight
      EXPECT_LE(hi[k], smax[k] + tol);
    }
    // Padding grows every side by the pad, and points beyond the padded box are farther.
    Vec3 plo, phi;
    s.bounds(0.25, plo, phi);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(plo[k], lo[k] - 0.25, 1e-12);
      EXPECT_NEAR(phi[k], hi[k] + 0.25, 1e-12);
      Vec3 c{(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};
      c[k] = phi[k] + 1e-9;
      EXPECT_GT(s.distance(c), 0.25);
      c[k] = plo[k] - 1e-9;
      EXPECT_GT(s.distance(c), 0.25);
    }
  }
  // A sphere's bounds are exact.
  const auto b = parse_shape("sphere r=2 at=1,2,3 scale=0.5");
  Vec3 lo, hi;
  b.bounds(0.5, lo, hi);
  EXPECT_TRUE(b.bounded());
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(lo[k], k + 1 - 1.5, 1e-12);
    EXPECT_NEAR(hi[k], k + 1 + 1.5, 1e-12);
  }
}

// ---------------------------------------------------------------- placement

TEST(SdfeditShapes, PlacementMovesTheSurface) {
  const auto c = parse_shape("cylinder r=0.5 h=2 axis=1,0,0 at=5,0,0");
  EXPECT_NEAR(c.distance({5 + 1 + 1, 0, 0}), 1, 1e-12);
  EXPECT_NEAR(c.distance({5 - 1 - 2, 0, 0}), 2, 1e-12);
  EXPECT_NEAR(c.distance({5, 0, 1.5}), 1, 1e-12);
  EXPECT_NEAR(c.distance({5.5, -1.5, 0}), 1, 1e-12);
  EXPECT_NEAR(c.distance({5, 0, 0}), -0.5, 1e-12);

  const auto r = parse_shape("box size=2,4,6 rotate=0,0,1,90");  // local y now along world -x
  EXPECT_NEAR(r.distance({3, 0, 0}), 1, 1e-12);
  EXPECT_NEAR(r.distance({0, 2, 0}), 1, 1e-12);
  EXPECT_NEAR(r.distance({0, 0, 4}), 1, 1e-12);

  const auto sc = parse_shape("sphere r=1 at=1,1,1 scale=2");
  EXPECT_NEAR(sc.distance({1, 1, 5}), 2, 1e-12);
  EXPECT_NEAR(sc.distance({1, 1, 1}), -2, 1e-12);
  const auto bs = parse_shape("box size=2,2,2 scale=3");
  EXPECT_NEAR(bs.distance({4, 0, 0}), 1, 1e-12);
  EXPECT_NEAR(bs.distance({0, 0, 0}), -3, 1e-12);

  // Right-hand rule of rotate=.
  const auto q = Placement::from_axis_angle({0, 0, 1}, 90).to_world({1, 0, 0});
  EXPECT_NEAR(q[0], 0, 1e-15);
  EXPECT_NEAR(q[1], 1, 1e-15);
  EXPECT_NEAR(q[2], 0, 1e-15);
}

TEST(SdfeditShapes, AntiparallelAxis) {
  const auto c = parse_shape("cone r1=1 r2=0 h=2 axis=0,0,-1");  // apex now at z=-1, base at z=+1
  EXPECT_NEAR(c.distance({1, 0, 1}), 0, 1e-12);
  EXPECT_NEAR(c.distance({0, 0, -2}), 1, 1e-12);
  EXPECT_NEAR(c.distance({0, 0, 2}), 1, 1e-12);
  EXPECT_GT(c.distance({1, 0, -1}), 0.5);
  for (const Vec3& dir : std::vector<Vec3>{{0, 0, -1}, {1e-9, 0, -1}, {0, 1e-300, -1}, {0, 0, -1e-300}}) {
    const auto p = Placement::from_z_axis(dir);
    const auto z = p.to_world({0, 0, 1});
    EXPECT_NEAR(z[2], -1, 1e-12);
    const auto& m = p.rotation;  // still a rotation (det +1)
    const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                       m[2] * (m[3] * m[7] - m[4] * m[6]);
    EXPECT_NEAR(det, 1, 1e-12);
  }
}

TEST(SdfeditShapes, AxisPointsLocalZAlongTheDirection) {
  std::mt19937 rng(99);
  std::normal_distribution<double> g(0, 1);
  std::vector<Vec3> dirs = {{0, 0, 1}, {0, 0, 3}, {1, 0, 0}, {0, -2, 0}, {1e-12, 0, 1}};
  for (int i = 0; i < 50; ++i) dirs.push_back({g(rng), g(rng), g(rng)});
  for (const auto& d : dirs) {
    const auto p = Placement::from_z_axis(d);
    const auto z = p.to_world({0, 0, 1});
    const double n = norm(d);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(z[k], d[k] / n, 1e-12);
    // Minimal rotation: a vector perpendicular to both z and d is left alone.
    const Vec3 perp{-d[1], d[0], 0};
    if (norm(perp) > 1e-6) {
      const auto w = p.to_world(perp);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(w[k], perp[k], 1e-12);
    }
  }
}

TEST(SdfeditShapes, ToWorldInvertsToLocal) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-3, 3);
  const std::vector<std::string> specs = {
      "sphere r=1 at=1,2,3", "sphere r=1 rotate=1,1,0,33 scale=2.5 at=-1,0,4",
      "sphere r=1 axis=0,0,-1 scale=0.1", "sphere r=1 axis=-1,2,0.5 at=7,7,7 scale=3"};
  for (const auto& text : specs) {
    const auto s = parse_shape(text);
    const auto& m = s.placement.rotation;
    for (int i = 0; i < 3; ++i)  // orthonormal rows
      for (int j = 0; j < 3; ++j) {
        const double dot = m[3 * i] * m[3 * j] + m[3 * i + 1] * m[3 * j + 1] + m[3 * i + 2] * m[3 * j + 2];
        EXPECT_NEAR(dot, i == j ? 1 : 0, 1e-14);
      }
    for (int i = 0; i < 100; ++i) {
      const Vec3 p{u(rng), u(rng), u(rng)};
      const auto back = s.placement.to_world(s.placement.to_local(p));
      const auto fwd = s.placement.to_local(s.placement.to_world(p));
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(back[k], p[k], 1e-12);
        EXPECT_NEAR(fwd[k], p[k], 1e-12);
      }
    }
  }
}

TEST(SdfeditShapes, PlacedComposesOuterAfterOwnPlacement) {
  const auto s = parse_shape("sphere r=1 at=1,0,0 zone=ball:wall");
  Placement outer = Placement::from_axis_angle({0, 0, 1}, 90);
  outer.translation = {0, 5, 0};
  const auto p = placed(s, outer);
  EXPECT_NEAR(p.distance({0, 6, 0}), -1, 1e-12);  // centre (1,0,0) -> (0,1,0) -> (0,6,0)
  EXPECT_NEAR(p.distance({0, 8, 0}), 1, 1e-12);
  EXPECT_EQ(p.zone, "ball");
  EXPECT_EQ(p.kind, ShapeKind::Sphere);
  EXPECT_NEAR(s.distance({1, 0, 0}), -1, 1e-12);  // the original is untouched

  Placement grow;
  grow.scale = 2;
  grow.translation = {0, 0, 10};
  const auto g = placed(s, grow);
  EXPECT_NEAR(g.distance({2, 0, 10}), -2, 1e-12);
  EXPECT_NEAR(g.distance({2, 0, 14}), 2, 1e-12);

  const auto c = parse_shape("cylinder r=0.3 h=2 rotate=1,2,3,40 at=1,-2,0.5 scale=1.5");
  Placement o = Placement::from_z_axis({1, -1, 2});
  o.translation = {3, 0, -1};
  o.scale = 0.7;
  const auto pc = placed(c, o);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int i = 0; i < 50; ++i) {
    const Vec3 x{u(rng), u(rng), u(rng)};
    const auto a = pc.placement.to_world(x);
    const auto b = o.to_world(c.placement.to_world(x));
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(a[k], b[k], 1e-12);
    EXPECT_NEAR(pc.distance(a), 0.7 * c.distance(c.placement.to_world(x)), 1e-12);
  }
  Placement bad;
  bad.scale = 0;
  EXPECT_THROW(placed(s, bad), InternalError);
}

// ---------------------------------------------------------------- parsing

TEST(SdfeditShapes, ParsesEveryField) {
  const auto s = parse_shape("sphere r=0.5 at=1,2,3 zone=dust_hole:wall");
  EXPECT_EQ(s.kind, ShapeKind::Sphere);
  EXPECT_EQ(s.kind_name, "sphere");
  EXPECT_EQ(s.radius, 0.5);
  EXPECT_EQ(s.placement.translation, (Vec3{1, 2, 3}));
  EXPECT_EQ(s.placement.scale, 1);
  EXPECT_EQ(s.zone, "dust_hole");
  EXPECT_EQ(s.bc_type, "wall");

  const auto b = parse_shape("  box\tsize=2,1,1   round=0.1 scale=1e-3 ");
  EXPECT_EQ(b.kind, ShapeKind::Box);
  EXPECT_EQ(b.size, (Vec3{2, 1, 1}));
  EXPECT_EQ(b.round, 0.1);
  EXPECT_EQ(b.placement.scale, 1e-3);
  EXPECT_TRUE(b.zone.empty());
  EXPECT_TRUE(b.bc_type.empty());
  EXPECT_EQ(parse_shape("box size=2,2,3 round=1").round, 1);  // exactly half the smallest edge

  const auto c = parse_shape("cone r1=0.1 r2=0.5 h=2 at=-0.5,+2,3. zone=nozzle");
  EXPECT_EQ(c.kind, ShapeKind::Cone);
  EXPECT_EQ(c.radius, 0.1);
  EXPECT_EQ(c.radius2, 0.5);
  EXPECT_EQ(c.height, 2);
  EXPECT_EQ(c.placement.translation, (Vec3{-0.5, 2, 3}));
  EXPECT_EQ(c.zone, "nozzle");
  EXPECT_TRUE(c.bc_type.empty());
  EXPECT_EQ(parse_shape("cone r1=0.5 r2=0 h=1").radius2, 0);
  EXPECT_EQ(parse_shape("cone r1=0 r2=0.5 h=1").radius, 0);

  const auto t = parse_shape("torus R=1 r=0.2 zone=a:b:velocity-inlet");
  EXPECT_EQ(t.major_radius, 1);
  EXPECT_EQ(t.radius, 0.2);
  EXPECT_EQ(t.zone, "a:b");
  EXPECT_EQ(t.bc_type, "velocity-inlet");

  const auto y = parse_shape("capsule r=0.3 h=2");
  EXPECT_EQ(y.kind, ShapeKind::Capsule);
  EXPECT_EQ(y.height, 2);
  EXPECT_EQ(parse_shape("cylinder h=2 r=0.3").radius, 0.3);
  EXPECT_EQ(parse_shape("halfspace at=0,0,1").kind, ShapeKind::HalfSpace);
  EXPECT_FALSE(parse_shape("halfspace").bounded());
}

TEST(SdfeditShapes, FileKindsParseButHaveNoAnalyticDistance) {
  const auto s = parse_shape("stl parts/blade.stl at=1,0,0 axis=0,1,0 zone=blade");
  EXPECT_EQ(s.kind, ShapeKind::Stl);
  EXPECT_EQ(s.path, "parts/blade.stl");
  EXPECT_EQ(s.zone, "blade");
  EXPECT_EQ(s.placement.translation, (Vec3{1, 0, 0}));
  EXPECT_THROW(s.distance({0, 0, 0}), InternalError);
  Vec3 lo, hi;
  EXPECT_THROW(s.bounds(0, lo, hi), InternalError);
  const auto v = parse_shape("vdb path=field.vdb scale=2");
  EXPECT_EQ(v.kind, ShapeKind::Vdb);
  EXPECT_EQ(v.kind_name, "vdb");
  EXPECT_EQ(v.path, "field.vdb");
  EXPECT_EQ(v.placement.scale, 2);
  EXPECT_THROW(v.distance({1, 2, 3}), InternalError);
  EXPECT_EQ(parse_shape("vdb path=a=b.vdb").path, "a=b.vdb");
}

TEST(SdfeditShapes, ParseNumberList) {
  EXPECT_EQ(parse_number_list("1,2,3", "x"), (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(parse_number_list("-0.5", "x"), (std::vector<double>{-0.5}));
  EXPECT_EQ(parse_number_list("1e-3,2E2", "x"), (std::vector<double>{1e-3, 2e2}));
  for (const char* bad : {"", ",", "1,", ",1", "1,,2", "1 ,2", " 1", "abc", "1.5x", "nan", "inf", "1e999", "1;2"}) {
    SCOPED_TRACE(bad);
    try {
      parse_number_list(bad, "box: size");
      ADD_FAILURE() << "accepted";
    } catch (const UsageError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("box: size"), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  }
}

TEST(SdfeditShapes, RejectsBadSpecsWithOneLineMessages) {
  // Each bad spec, and a word its message must contain (the offending field).
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"", "empty"},
      {"   \t", "empty"},
      {"blob r=1", "blob"},
      {"Sphere r=1", "Sphere"},
      {"sphere", "r="},
      {"sphere r=1 r=2", "twice"},
      {"sphere r=1 R=2", "'R'"},
      {"sphere =1", "unknown key"},
      {"sphere 0.5", "0.5"},
      {"sphere r=abc", "r="},
      {"sphere r=", "r="},
      {"sphere r=1,2", "r="},
      {"sphere r=nan", "r="},
      {"sphere r=inf", "r="},
      {"sphere r=-inf", "r="},
      {"sphere r=1e999", "r="},
      {"sphere r=0", "r=0"},
      {"sphere r=-1", "r=-1"},
      {"sphere r=1\n bogus=2", "bogus"},
      {"sphere r=\x01", "r="},
      {"sphere r=1 at=1,2", "at="},
      {"sphere r=1 at=1,2,3,4", "at="},
      {"sphere r=1 at=1,,3", "at="},
      {"sphere r=1 at=1,2,nan", "at="},
      {"sphere r=1 at=1,2,3 at=0,0,0", "at="},
      {"sphere r=1 scale=0", "scale="},
      {"sphere r=1 scale=-2", "scale="},
      {"sphere r=1 scale=inf", "scale="},
      {"sphere r=1 rotate=0,0,0,30", "rotate="},
      {"sphere r=1 rotate=0,0,1", "rotate="},
      {"sphere r=1 rotate=0,0,1,nan", "rotate="},
      {"sphere r=1 axis=0,0,0", "axis="},
      {"sphere r=1 axis=1,0", "axis="},
      {"sphere r=1 axis=1,0,inf", "axis="},
      {"sphere r=1 rotate=0,0,1,30 axis=1,0,0", "rotate="},
      {"sphere r=1 zone=", "zone="},
      {"sphere r=1 zone=bad/name", "zone="},
      {"sphere r=1 zone=hole:nonsense", "nonsense"},
      {"sphere r=1 zone=:wall", "zone="},
      {"sphere r=1 zone=hole:", "zone="},
      {"box", "size="},
      {"box size=2,1", "size="},
      {"box size=2,0,1", "size="},
      {"box size=2,-1,1", "size="},
      {"box size=2,1,1 round=0.6", "round="},
      {"box size=2,1,1 round=-0.1", "round="},
      {"box size=2,1,1 r=1", "'r'"},
      {"cylinder r=-1 h=2", "r=-1"},
      {"cylinder r=1", "h="},
      {"cylinder h=2 r=0.5 h=3", "h="},
      {"cylinder r=0.5 h=0", "h=0"},
      {"capsule r=0.5", "h="},
      {"capsule r=0 h=1", "r=0"},
      {"cone r1=0 r2=0 h=1", "r1="},
      {"cone r1=-0.1 r2=0.5 h=1", "r1="},
      {"cone r1=0.5 h=1", "r2="},
      {"cone r1=0.5 r2=0.1", "h="},
      {"cone r=0.5 r2=0.1 h=1", "'r'"},
      {"torus R=1", "r="},
      {"torus r=0.2", "R="},
      {"torus R=1 r=1", "r=1"},
      {"torus R=-1 r=0.2", "R="},
      {"halfspace r=1", "'r'"},
      {"halfspace extra", "extra"},
      {"stl", "path="},
      {"stl a.stl b.stl", "twice"},
      {"stl a.stl path=b.stl", "twice"},
      {"vdb path=", "path="},
      {"stl a.stl r=1", "'r'"},
      {"stl a.stl zone=bad?name", "zone="},
  };
  for (const auto& [spec, word] : bad) {
    SCOPED_TRACE(spec);
    try {
      parse_shape(spec);
      ADD_FAILURE() << "accepted";
    } catch (const UsageError& e) {
      const std::string m = e.what();
      EXPECT_FALSE(m.empty());
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
      EXPECT_NE(m.find(word), std::string::npos) << m;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "wrong exception type: " << e.what();
    }
  }
  EXPECT_THROW(parse_shape("cylinder r=-1 h=2"), UsageError);
}

}  // namespace
}  // namespace lm
