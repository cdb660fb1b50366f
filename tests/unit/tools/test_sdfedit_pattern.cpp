// Placements of sdfedit patterns: equal arc-length spacing along polylines, arcs and
// fitted polynomial curves, tangent and fixed alignment, spacing modes, margins, and
// the one-line UsageError of every malformed spec. References (closest points,
// Lagrange interpolants, trapezoid arc lengths, closed-form lengths) are computed
// here, never by the code under test.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "libcommon/errors.hpp"
#include "tools/sdfedit/pattern.hpp"

namespace lm {
namespace {

constexpr double kPi = 3.14159265358979323846;

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
double dist(const Vec3& a, const Vec3& b) { return norm(sub(a, b)); }
Vec3 column(const Frame& f, int c) { return {f.rotation[c], f.rotation[3 + c], f.rotation[6 + c]}; }

void expect_near(const Vec3& a, const Vec3& b, double tol, const std::string& what = "") {
  EXPECT_LE(dist(a, b), tol) << what << ": (" << a[0] << "," << a[1] << "," << a[2] << ") vs (" << b[0] << ","
                             << b[1] << "," << b[2] << ")";
}

// R^T R = I and det R = +1.
void expect_rotation(const std::array<double, 9>& r, double tol = 1e-12) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += r[3 * k + i] * r[3 * k + j];
      EXPECT_NEAR(s, i == j ? 1.0 : 0.0, tol) << "columns " << i << "," << j;
    }
  const double det = r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6]) +
                     r[2] * (r[3] * r[7] - r[4] * r[6]);
  EXPECT_NEAR(det, 1.0, tol);
}

// Distance from Q to the pattern's curve: coarse search over samples, then Newton on
// the arc-length fraction with the curve's own point and tangent.
double distance_to_curve(const PatternSpec& p, const Vec3& q) {
  const double length = curve_length(p);
  Vec3 c, t;
  double best_s = 0, best = 1e300;
  for (int i = 0; i <= 2000; ++i) {
    curve_point(p, i / 2000.0, c, t);
    if (dist(c, q) < best) best = dist(c, q), best_s = i / 2000.0;
  }
  double s = best_s;
  for (int iter = 0; iter < 60; ++iter) {
    curve_point(p, s, c, t);
    s = std::min(1.0, std::max(0.0, s + dot(sub(q, c), t) / length));
  }
  curve_point(p, s, c, t);
  return dist(c, q);
}

// Arc length along the polyline PTS to its closest point to Q.
double polyline_station(const std::vector<Vec3>& pts, const Vec3& q) {
  double best = 1e300, station = 0, before = 0;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const Vec3 d = sub(pts[i + 1], pts[i]);
    const double len = norm(d);
    const double u = std::min(len, std::max(0.0, dot(sub(q, pts[i]), d) / len));
    const Vec3 foot = {pts[i][0] + d[0] * u / len, pts[i][1] + d[1] * u / len, pts[i][2] + d[2] * u / len};
    if (dist(foot, q) < best) best = dist(foot, q), station = before + u;
    before += len;
  }
  EXPECT_LT(best, 1e-12) << "point off the polyline";
  return station;
}

// The interpolating polynomial through PTS at chord-length parameters in [0,1]
// (Lagrange form), its derivative, and helpers on it.
struct Interpolant {
  std::vector<Vec3> pts;
  std::vector<double> t;
  explicit Interpolant(std::vector<Vec3> points) : pts(std::move(points)), t(pts.size(), 0.0) {
    for (std::size_t i = 1; i < pts.size(); ++i) t[i] = t[i - 1] + dist(pts[i], pts[i - 1]);
    for (auto& x : t) x /= t.back();
  }
  Vec3 at(double x) const {
    Vec3 out{};
    for (std::size_t i = 0; i < pts.size(); ++i) {
      double l = 1;
      for (std::size_t j = 0; j < pts.size(); ++j)
        if (j != i) l *= (x - t[j]) / (t[i] - t[j]);
      for (int c = 0; c < 3; ++c) out[c] += l * pts[i][c];
    }
    return out;
  }
  Vec3 d1(double x) const {
    Vec3 out{};
    for (std::size_t i = 0; i < pts.size(); ++i) {
      double dl = 0;
      for (std::size_t m = 0; m < pts.size(); ++m) {
        if (m == i) continue;
        double term = 1 / (t[i] - t[m]);
        for (std::size_t j = 0; j < pts.size(); ++j)
          if (j != i && j != m) term *= (x - t[j]) / (t[i] - t[j]);
        dl += term;
      }
      for (int c = 0; c < 3; ++c) out[c] += dl * pts[i][c];
    }
    return out;
  }
  // Parameter of the point of the curve nearest Q (Q on the curve).
  double param_of(const Vec3& q) const {
    double best_x = 0, best = 1e300;
    for (int i = 0; i <= 4000; ++i)
      if (dist(at(i / 4000.0), q) < best) best = dist(at(i / 4000.0), q), best_x = i / 4000.0;
    double x = best_x;
    for (int iter = 0; iter < 50; ++iter) {
      const Vec3 v = d1(x);
      x += dot(sub(q, at(x)), v) / dot(v, v);
    }
    EXPECT_LT(dist(at(x), q), 1e-9) << "point off the interpolant";
    return x;
  }
  // Arc length from A to B by the trapezoid rule on N steps.
  double length(double a, double b, int n) const {
    const double h = (b - a) / n;
    double sum = 0.5 * (norm(d1(a)) + norm(d1(b)));
    for (int i = 1; i < n; ++i) sum += norm(d1(a + i * h));
    return sum * h;
  }
};

TEST(SdfeditPattern, TwoPointPolylineEndsSpacedEquallyWithTangentAlignment) {
  const auto p = parse_pattern("count=5 polyline=1,2,3;5,2,0");
  EXPECT_NEAR(curve_length(p), 5.0, 1e-14);
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    const double u = i / 4.0;
    expect_near(frames[i].origin, {1 + 4 * u, 2, 3 - 3 * u}, 1e-13, "copy " + std::to_string(i));
    expect_near(column(frames[i], 2), {0.8, 0, -0.6}, 1e-14, "local z");
    expect_rotation(frames[i].rotation);
  }
  expect_near(frames.front().origin, {1, 2, 3}, 0);
  expect_near(frames.back().origin, {5, 2, 0}, 0);
}

TEST(SdfeditPattern, PolylineCornerKeepsEqualArcLengthSpacing) {
  const std::vector<Vec3> pts = {{0, 0, 0}, {2.5, 0, 0}, {2.5, 1.5, 0}};
  const auto p = parse_pattern("count=5 polyline=0,0,0;2.5,0,0;2.5,1.5,0");
  EXPECT_NEAR(curve_length(p), 4.0, 1e-14);
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(polyline_station(pts, frames[i].origin), i * 1.0, 1e-13);
  // Straight-line distance across the corner is shorter than the arc length.
  EXPECT_NEAR(dist(frames[2].origin, frames[3].origin), std::sqrt(0.5 * 0.5 + 0.5 * 0.5), 1e-13);
  expect_near(frames[3].origin, {2.5, 0.5, 0}, 1e-13);
  expect_near(column(frames[1], 2), {1, 0, 0}, 1e-14, "first leg");
  expect_near(column(frames[3], 2), {0, 1, 0}, 1e-14, "second leg");
  // At the corner itself the tangent is the outgoing segment's.
  Vec3 c, t;
  curve_point(p, 2.5 / 4.0, c, t);
  expect_near(c, {2.5, 0, 0}, 1e-13);
  expect_near(t, {0, 1, 0}, 1e-14);
}

TEST(SdfeditPattern, QuarterArcPointsAndTangents) {
  const auto p = parse_pattern("count=3 arc=1,1,1;0,0,1;3,1,1;90");
  EXPECT_NEAR(curve_length(p), kPi, 1e-13);
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    const double a = i * kPi / 4;
    expect_near(frames[i].origin, {1 + 2 * std::cos(a), 1 + 2 * std::sin(a), 1}, 1e-13, "angle");
    const Vec3 z = column(frames[i], 2), radius = sub(frames[i].origin, {1, 1, 1});
    EXPECT_NEAR(dot(z, radius), 0, 1e-13);                       // perpendicular to the radius
    expect_near(z, {-std::sin(a), std::cos(a), 0}, 1e-13, "tangent");  // counter-clockwise about +z
    expect_rotation(frames[i].rotation);
  }
}

TEST(SdfeditPattern, NegativeSweepGoesClockwiseAndNormalNeedNotBeUnit) {
  const auto p = parse_pattern("count=2 arc=0,0,0;0,0,7;0,3,0;-90");
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 2u);
  expect_near(frames[0].origin, {0, 3, 0}, 1e-13);
  expect_near(frames[1].origin, {3, 0, 0}, 1e-13);
  expect_near(column(frames[0], 2), {1, 0, 0}, 1e-13);
  expect_near(column(frames[1], 2), {0, -1, 0}, 1e-13);
}

TEST(SdfeditPattern, FullCircleCentredSpacing) {
  const auto p = parse_pattern("count=4 spacing=centred arc=0,0,0;1,0,0;0,0,1;360");
  EXPECT_NEAR(curve_length(p), 2 * kPi, 1e-13);
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(frames[i].origin[0], 0, 1e-14);
    EXPECT_NEAR(std::hypot(frames[i].origin[1], frames[i].origin[2]), 1, 1e-14);
    EXPECT_NEAR(dist(frames[i].origin, frames[(i + 1) % 4].origin), std::sqrt(2.0), 1e-13);
  }
}

TEST(SdfeditPattern, CubicFitThroughFourPointsInterpolatesAndSpacesEqually) {
  // Four points of the twisted cubic (u, u^2, u^3).
  std::vector<Vec3> pts;
  for (double u : {0.0, 0.4, 1.1, 2.0}) pts.push_back({u, u * u, u * u * u});
  const auto p = parse_pattern("count=7 fit=0,0,0;0.4,0.16,0.064;1.1,1.21,1.331;2,4,8");
  Vec3 c, t;
  curve_point(p, 0, c, t);
  expect_near(c, pts.front(), 1e-12, "start");
  curve_point(p, 1, c, t);
  expect_near(c, pts.back(), 1e-12, "end");
  for (const auto& q : pts) EXPECT_LT(distance_to_curve(p, q), 1e-9);

  // The fit of degree 3 through 4 points is the interpolant at chord-length parameters.
  const Interpolant ref(pts);
  for (double s : {0.1, 0.37, 0.5, 0.81}) {
    curve_point(p, s, c, t);
    const double x = ref.param_of(c);
    const Vec3 v = ref.d1(x);
    expect_near(t, {v[0] / norm(v), v[1] / norm(v), v[2] / norm(v)}, 1e-9, "tangent");
  }
  const double total = ref.length(0, 1, 400000);
  EXPECT_NEAR(curve_length(p), total, 1e-9 * total);

  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 7u);
  std::vector<double> x;
  for (const auto& f : frames) {
    x.push_back(ref.param_of(f.origin));
    expect_rotation(f.rotation);
  }
  EXPECT_NEAR(x.front(), 0, 1e-12);
  EXPECT_NEAR(x.back(), 1, 1e-12);
  for (int i = 0; i + 1 < 7; ++i)
    EXPECT_NEAR(ref.length(x[i], x[i + 1], 200000), total / 6, 1e-9 * total) << "gap " << i;
}

TEST(SdfeditPattern, QuadraticFitThroughSixParabolaPointsIsExact) {
  // Six unevenly spaced points of the parabola (u, 1 + u^2, 2u).
  const std::vector<double> us = {-1.0, -0.3, 0.2, 0.9, 1.5, 2.2};
  std::vector<Vec3> pts;
  std::string spec = "count=9 degree=2 fit=";
  for (double u : us) {
    pts.push_back({u, 1 + u * u, 2 * u});
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s%.17g,%.17g,%.17g", pts.size() > 1 ? ";" : "", u, 1 + u * u, 2 * u);
    spec += buf;
  }
  const auto p = parse_pattern(spec);
  EXPECT_EQ(p.degree, 2);
  for (const auto& q : pts) EXPECT_LT(distance_to_curve(p, q), 1e-9);
  Vec3 c, t;
  for (int i = 0; i <= 100; ++i) {  // the whole curve lies on the parabola
    curve_point(p, i / 100.0, c, t);
    EXPECT_NEAR(c[1], 1 + c[0] * c[0], 1e-9);
    EXPECT_NEAR(c[2], 2 * c[0], 1e-9);
    const Vec3 d = {1, 2 * c[0], 2};  // parabola's tangent at c
    EXPECT_NEAR(dot(t, d) / norm(d), 1, 1e-9);
  }
  curve_point(p, 0, c, t);
  expect_near(c, pts.front(), 1e-9);
  curve_point(p, 1, c, t);
  expect_near(c, pts.back(), 1e-9);
  // Closed-form arc length of the parabola: speed sqrt(5 + 4u^2).
  auto primitive = [](double u) {
    const double v = 2 * u;
    return 0.5 * (0.5 * v * std::sqrt(5 + v * v) + 2.5 * std::asinh(v / std::sqrt(5.0)));
  };
  const double exact = primitive(us.back()) - primitive(us.front());
  EXPECT_NEAR(curve_length(p), exact, 1e-9 * exact);
  // Copies equally spaced along the parabola, measured with its closed-form length.
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 9u);
  for (int i = 0; i < 9; ++i)
    EXPECT_NEAR(primitive(frames[i].origin[0]) - primitive(us.front()), exact * i / 8, 1e-9 * exact);
}

TEST(SdfeditPattern, CubicFitThroughSevenPointsOfATwistedCubicIsExact) {
  std::vector<Vec3> pts;
  std::string spec = "count=5 fit=";
  for (double u : {-0.8, -0.5, 0.1, 0.3, 0.7, 1.0, 1.4}) {
    pts.push_back({u, u * u, u * u * u});
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s%.17g,%.17g,%.17g", pts.size() > 1 ? ";" : "", u, u * u, u * u * u);
    spec += buf;
  }
  const auto p = parse_pattern(spec);
  EXPECT_EQ(p.degree, 3);
  for (const auto& q : pts) EXPECT_LT(distance_to_curve(p, q), 1e-9);
  Vec3 c, t;
  for (int i = 0; i <= 50; ++i) {  // on the twisted cubic: y = x^2, z = x^3
    curve_point(p, i / 50.0, c, t);
    EXPECT_NEAR(c[1], c[0] * c[0], 1e-9);
    EXPECT_NEAR(c[2], c[0] * c[0] * c[0], 1e-9);
  }
}

TEST(SdfeditPattern, FitOfNoisyPointsIsPlainChordLengthLeastSquares) {
  // More points than the cubic can interpolate and not on one cubic: the fit keeps
  // chord-length parameters, stays close to the points and in curve order.
  const std::vector<Vec3> pts = {{0, 0, 0},    {1, 0.52, 0},     {2, 0.79, 0.01},
                                 {3, 1.02, 0}, {4, 1.21, -0.01}, {5, 1.40, 0}};
  const auto p = parse_pattern("count=6 fit=0,0,0;1,0.52,0;2,0.79,0.01;3,1.02,0;4,1.21,-0.01;5,1.40,0");
  EXPECT_EQ(p.degree, 3);
  double chord = 0;
  std::vector<double> t = {0};
  for (std::size_t i = 1; i < pts.size(); ++i) t.push_back(chord += dist(pts[i], pts[i - 1]));
  ASSERT_EQ(p.fit_params.size(), pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) EXPECT_NEAR(p.fit_params[i], t[i] / chord, 1e-15);
  EXPECT_GT(curve_length(p), 0.95 * chord);
  EXPECT_LT(curve_length(p), 1.05 * chord);
  for (const auto& q : pts) EXPECT_LT(distance_to_curve(p, q), 0.05);
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 6u);
  for (std::size_t i = 0; i + 1 < frames.size(); ++i) EXPECT_LT(frames[i].origin[0], frames[i + 1].origin[0]);
  for (const auto& f : frames) {
    expect_rotation(f.rotation);
    EXPECT_GT(column(f, 2)[0], 0.4);  // tangents point along the curve, +x
  }
}

TEST(SdfeditPattern, FixedAlignmentDownwards) {
  const auto p = parse_pattern("count=6 align=0,0,-1 fit=0,0,0;1,1,0.2;2,0,0.4;3,-1,0.1");
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 6u);
  for (const auto& f : frames) {
    EXPECT_EQ(column(f, 2)[0], 0.0);
    EXPECT_EQ(column(f, 2)[1], 0.0);
    EXPECT_EQ(column(f, 2)[2], -1.0);
    expect_rotation(f.rotation);
  }
  // Exactly opposite to +z: 180 degrees about x.
  const std::array<double, 9> flip = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  EXPECT_EQ(frames[0].rotation, flip);
}

TEST(SdfeditPattern, FixedAlignmentIsNormalised) {
  const auto p = parse_pattern("count=2 polyline=0,0,0;1,0,0 align=3,0,4");
  for (const auto& f : pattern_frames(p)) {
    expect_near(column(f, 2), {0.6, 0, 0.8}, 1e-15);
    expect_rotation(f.rotation);
  }
}

TEST(SdfeditPattern, RotationIsMinimalAndStableNearOpposite) {
  const std::vector<Vec3> dirs = {{0, 0, 1},   {1, 0, 0},       {0, -2, 0},     {1, 2, 3},
                                  {-1, 2, -3}, {1e-9, 0, -1},   {0, 1e-12, -1}, {1e-200, 1e-200, -1},
                                  {-1e-5, 3e-6, -1}, {0.3, -0.4, -1e-14}};
  for (const auto& d : dirs) {
    const auto r = rotation_taking_z_to(d);
    expect_rotation(r);
    const double n = norm(d);
    expect_near({r[2], r[5], r[8]}, {d[0] / n, d[1] / n, d[2] / n}, 1e-15, "z image");
    // Minimal: the axis z x d is left fixed (when defined).
    const Vec3 axis = {-d[1] / n, d[0] / n, 0};
    const double a = norm(axis);
    if (a > 1e-150) {
      const Vec3 u = {axis[0] / a, axis[1] / a, 0};
      const Vec3 ru = {r[0] * u[0] + r[1] * u[1], r[3] * u[0] + r[4] * u[1], r[6] * u[0] + r[7] * u[1]};
      expect_near(ru, u, 1e-12, "axis");
    }
  }
  const std::array<double, 9> identity = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  EXPECT_EQ(rotation_taking_z_to({0, 0, 5}), identity);
}

TEST(SdfeditPattern, TangentFramesAreDeterministic) {
  const std::string spec = "count=11 fit=0,0,0;1,2,0;3,3,1;4,1,2;6,0,2";
  const auto a = pattern_frames(parse_pattern(spec)), b = pattern_frames(parse_pattern(spec));
  ASSERT_EQ(a.size(), 11u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].origin, b[i].origin);
    EXPECT_EQ(a[i].rotation, b[i].rotation);
    expect_rotation(a[i].rotation);
  }
}

TEST(SdfeditPattern, CentredSpacing) {
  const auto frames = pattern_frames(parse_pattern("count=5 spacing=centred polyline=0,0,0;10,0,0"));
  ASSERT_EQ(frames.size(), 5u);
  for (int i = 0; i < 5; ++i) expect_near(frames[i].origin, {1.0 + 2 * i, 0, 0}, 1e-13);
}

TEST(SdfeditPattern, MarginTrimsBothEnds) {
  auto frames = pattern_frames(parse_pattern("count=3 margin=1 polyline=0,0,0;10,0,0"));
  ASSERT_EQ(frames.size(), 3u);
  expect_near(frames[0].origin, {1, 0, 0}, 1e-13);
  expect_near(frames[1].origin, {5, 0, 0}, 1e-13);
  expect_near(frames[2].origin, {9, 0, 0}, 1e-13);
  frames = pattern_frames(parse_pattern("count=4 margin=1 spacing=centred polyline=0,0,0;10,0,0"));
  ASSERT_EQ(frames.size(), 4u);
  for (int i = 0; i < 4; ++i) expect_near(frames[i].origin, {2.0 + 2 * i, 0, 0}, 1e-13);
  // On an arc: margin is arc length, so the copies sit margin/radius radians in.
  frames = pattern_frames(parse_pattern("count=2 margin=0.5 arc=0,0,0;0,0,1;2,0,0;180"));
  ASSERT_EQ(frames.size(), 2u);
  expect_near(frames[0].origin, {2 * std::cos(0.25), 2 * std::sin(0.25), 0}, 1e-13);
  expect_near(frames[1].origin, {2 * std::cos(kPi - 0.25), 2 * std::sin(kPi - 0.25), 0}, 1e-13);
}

TEST(SdfeditPattern, CountOneSitsInTheMiddle) {
  const std::vector<Vec3> pts = {{0, 0, 0}, {2.5, 0, 0}, {2.5, 1.5, 0}};
  for (const char* spacing : {"ends", "centred"}) {
    const auto frames =
        pattern_frames(parse_pattern(std::string("count=1 spacing=") + spacing + " polyline=0,0,0;2.5,0,0;2.5,1.5,0"));
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_NEAR(polyline_station(pts, frames[0].origin), 2.0, 1e-13) << spacing;
  }
  const auto arc = pattern_frames(parse_pattern("count=1 arc=0,0,0;0,0,1;1,0,0;90"));
  ASSERT_EQ(arc.size(), 1u);
  expect_near(arc[0].origin, {std::sqrt(0.5), std::sqrt(0.5), 0}, 1e-13);
}

TEST(SdfeditPattern, WhitespaceAndFieldOrderAreFree) {
  const auto a = parse_pattern("  polyline=0,0,0;4,0,0\tcount=3\n spacing=ends align=tangent ");
  EXPECT_EQ(a.count, 3);
  EXPECT_EQ(a.spacing, PatternSpacing::Ends);
  EXPECT_TRUE(a.align_tangent);
  const auto frames = pattern_frames(a);
  ASSERT_EQ(frames.size(), 3u);
  expect_near(frames[1].origin, {2, 0, 0}, 1e-14);
  EXPECT_EQ(parse_pattern("count=2 spacing=centered polyline=0,0,0;1,0,0").spacing, PatternSpacing::Centred);
}

TEST(SdfeditPattern, HandBuiltSpecIsPrepared) {
  PatternSpec p;
  p.count = 3;
  p.curve = PatternCurve::Arc;
  p.arc_centre = {0, 0, 0};
  p.arc_normal = {0, 0, 2};
  p.arc_start = {1, 0, 0};
  p.arc_degrees = 180;
  prepare_pattern(p);
  EXPECT_NEAR(curve_length(p), kPi, 1e-14);
  expect_near(p.arc_normal, {0, 0, 1}, 0);
  const auto frames = pattern_frames(p);
  ASSERT_EQ(frames.size(), 3u);
  expect_near(frames[1].origin, {0, 1, 0}, 1e-14);
  p.count = 0;
  EXPECT_THROW(prepare_pattern(p), UsageError);
}

TEST(SdfeditPattern, ArcStartSlightlyOffPlaneIsProjected) {
  const auto p = parse_pattern("count=2 arc=0,0,0;0,0,1;2,0,1e-10;90");
  EXPECT_EQ(p.arc_start[2], 0.0);
  EXPECT_NEAR(curve_length(p), kPi, 1e-13);
}

TEST(SdfeditPattern, MalformedSpecsThrowOneLineUsageErrors) {
  const std::string line = "polyline=0,0,0;10,0,0";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "count"},
      {line, "count"},
      {"count=3", "curve"},
      {"count=3 " + line + " arc=0,0,0;0,0,1;1,0,0;90", "polyline= and arc="},
      {"count=3 fit=0,0,0;1,0,0 " + line, "one curve"},
      {"count=0 " + line, "count"},
      {"count=-2 " + line, "count"},
      {"count=2.5 " + line, "count"},
      {"count=abc " + line, "count"},
      {"count=99999999999999999999 " + line, "count"},
      {"count=3 count=4 " + line, "twice"},
      {"count=3 " + line + " polyline=0,0,0;1,0,0", "twice"},
      {"count=3 colour=red " + line, "colour"},
      {"count=3 polyline", "key=value"},
      {"count=3 =5 " + line, "key=value"},
      {"count=3 polyline=", "polyline"},
      {"count=3 polyline=0,0,0", "at least 2"},
      {"count=3 polyline=0,0,0;0,0,0", "coincide"},
      {"count=3 polyline=0,0,0;1,0,0;1,0,0", "coincide"},
      {"count=3 polyline=0,0,0;1,0", "three"},
      {"count=3 polyline=0,0,0;1,0,0,0", "three"},
      {"count=3 polyline=0,0,0;1,0,nan", "finite"},
      {"count=3 polyline=0,0,0;1,0,inf", "finite"},
      {"count=3 polyline=0,0,0;1e400,0,0", "finite"},
      {"count=3 polyline=0,0,0;1x,0,0", "not a number"},
      {"count=3 polyline=0,0,0;1,,0", "number"},
      {"count=3 polyline=0,0,0;1,0,0;", "three"},
      {"count=3 arc=0,0,0;0,0,1;1,0,0", "arc"},
      {"count=3 arc=0,0,0;0,0,1;1,0,0;90;5", "arc"},
      {"count=3 arc=0,0,0;0,0,0;1,0,0;90", "normal"},
      {"count=3 arc=1,1,1;0,0,1;1,1,1;90", "centre"},
      {"count=3 arc=0,0,0;0,0,1;1,0,0.01;90", "plane"},
      {"count=3 arc=0,0,0;1,0,0;2,0,0;90", "parallel"},
      {"count=3 arc=0,0,0;0,0,1;1,0,0;0", "degrees"},
      {"count=3 arc=0,0,0;0,0,1;1,0,0;400", "degrees"},
      {"count=3 arc=0,0,0;0,0,1;1,0,0;-360.5", "degrees"},
      {"count=3 arc=0,0,0;0,0,1;1,0,0;nan", "degrees"},
      {"count=3 fit=0,0,0;1,0,0 degree=3", "degree=3"},
      {"count=3 fit=0,0,0;1,1,0;2,0,0 degree=3", "at least 4"},
      {"count=3 fit=0,0,0", "at least 2"},
      {"count=3 fit=0,0,0;1,1,0;2,0,0 degree=0", "degree"},
      {"count=3 fit=0,0,0;1,1,0;2,0,0 degree=11", "degree"},
      {"count=3 fit=0,0,0;1,1,0;2,0,0 degree=1.5", "degree"},
      {"count=3 fit=0,0,0;1,1,0;1,1,0;2,0,0", "coincide"},
      {"count=3 fit=0,0,0;1,0,0;0,0,0 degree=1", "zero length"},
      {"count=3 degree=2 " + line, "degree"},
      {"count=3 spacing=middle " + line, "spacing"},
      {"count=3 align=0,0,0 " + line, "align"},
      {"count=3 align=1,2 " + line, "align"},
      {"count=3 align=up " + line, "align"},
      {"count=3 margin=-1 " + line, "margin"},
      {"count=3 margin=5 " + line, "margin"},
      {"count=3 margin=nan " + line, "margin"},
      {"count=3 margin=1mm " + line, "margin"},
  };
  for (const auto& [spec, word] : cases) {
    try {
      parse_pattern(spec);
      ADD_FAILURE() << "no error for '" << spec << "'";
    } catch (const UsageError& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
      EXPECT_EQ(m.rfind("pattern: ", 0), 0u) << m;
      EXPECT_NE(m.find(word), std::string::npos) << "'" << spec << "' gave: " << m;
      EXPECT_EQ(e.code(), ExitCode::Usage);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "'" << spec << "' threw a non-usage error: " << e.what();
    }
  }
}

TEST(SdfeditPattern, CurvePointOutsideRangeIsABug) {
  const auto p = parse_pattern("count=2 polyline=0,0,0;1,0,0");
  Vec3 c, t;
  EXPECT_THROW(curve_point(p, 1.5, c, t), InternalError);
  EXPECT_THROW(curve_point(p, std::nan(""), c, t), InternalError);
  EXPECT_THROW(curve_length(PatternSpec{}), InternalError);
}

}  // namespace
}  // namespace lm
