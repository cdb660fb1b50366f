// pattern.cpp — parsing of pattern specs, the three curves (polyline, arc, fitted
// polynomial), arc-length parametrisation and the frames of the copies.
#include "tools/sdfedit/pattern.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <utility>

#include "libcommon/errors.hpp"
#include "libcommon/numbers.hpp"

namespace lm {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxCount = 1000000;
constexpr int kMaxDegree = 10;

// ---- Small vector helpers --------------------------------------------------------

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec3 mul(const Vec3& a, double k) { return {a[0] * k, a[1] * k, a[2] * k}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::hypot(a[0], a[1], a[2]); }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
bool finite(const Vec3& a) { return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]); }

std::string vec(const Vec3& v) { return shown_number(v[0]) + "," + shown_number(v[1]) + "," + shown_number(v[2]); }

[[noreturn]] void usage(const std::string& message) { throw UsageError("pattern: " + message); }

// libcommon's number parser, its messages prefixed like the rest of this file's.
double pattern_number(const std::string& text, const std::string& where) {
  try {
    return lm::parse_number(text, where);
  } catch (const UsageError& e) {
    usage(e.what());
  }
}

// A valid example of field KEY, for messages.
std::string example(const std::string& key) {
  static const std::map<std::string, std::string> examples = {
      {"count", "count=5"},          {"polyline", "polyline=0,0,0;10,0,0"},
      {"arc", "arc=0,0,0;0,0,1;1,0,0;90"}, {"fit", "fit=0,0,0;1,1,0;2,1,0;3,0,0"},
      {"degree", "degree=3"},        {"spacing", "spacing=ends"},
      {"align", "align=tangent"},    {"margin", "margin=0.5"}};
  const auto it = examples.find(key);
  return it == examples.end() ? key + "=..." : it->second;
}

// ---- Parsing of field values -----------------------------------------------------

// TEXT split at every SEP, empty pieces kept (so "1,,2" has an empty middle piece).
std::vector<std::string> split(const std::string& text, char sep) {
  std::vector<std::string> out(1);
  for (char ch : text) {
    if (ch == sep)
      out.emplace_back();
    else
      out.back() += ch;
  }
  return out;
}

// A whole number LO..HI filling all of TEXT.
int parse_whole(const std::string& text, const std::string& field, long lo, long hi) {
  const bool digits = !text.empty() && std::all_of(text.begin(), text.end(), [](char ch) {
    return ch >= '0' && ch <= '9';
  });
  errno = 0;
  const long value = digits ? std::strtol(text.c_str(), nullptr, 10) : -1;
  if (!digits || errno == ERANGE || value < lo || value > hi)
    usage(field + "=" + text + " must be a whole number in " + std::to_string(lo) + ".." + std::to_string(hi) +
          "; give e.g. " + example(field));
  return static_cast<int>(value);
}

// "x,y,z"; WHERE names it in the message.
Vec3 parse_vec(const std::string& text, const std::string& where) {
  const auto parts = split(text, ',');
  if (parts.size() != 3)
    usage(where + " '" + text + "' has " + std::to_string(parts.size()) +
          " numbers; write exactly three, x,y,z");
  return {pattern_number(parts[0], where), pattern_number(parts[1], where), pattern_number(parts[2], where)};
}

// "x,y,z;x,y,z;..." of field FIELD.
std::vector<Vec3> parse_points(const std::string& text, const std::string& field) {
  std::vector<Vec3> points;
  const auto parts = split(text, ';');
  for (std::size_t i = 0; i < parts.size(); ++i)
    points.push_back(parse_vec(parts[i], field + "= point " + std::to_string(i + 1)));
  return points;
}

// ---- Gauss-Legendre quadrature ---------------------------------------------------

struct GaussLegendre {
  static constexpr int n = 10;
  double x[n], w[n];  // nodes and weights on [-1, 1]
  GaussLegendre() {
    for (int i = 0; i < n; ++i) {
      double z = std::cos(kPi * (i + 0.75) / (n + 0.5)), dp = 1;
      for (int iter = 0; iter < 100; ++iter) {
        double p0 = 1, p1 = z;  // Legendre P_0, P_1 at z, then up to P_n
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (z * p1 - p0) / (z * z - 1);
        const double step = p1 / dp;
        z -= step;
        if (std::abs(step) < 1e-16) break;
      }
      x[i] = z;
      w[i] = 2 / ((1 - z * z) * dp * dp);
    }
  }
};

const GaussLegendre& gauss_legendre() {
  static const GaussLegendre rule;
  return rule;
}

// Integral of F over [A, B] by the 10-point rule.
template <class F>
double integrate(const F& f, double a, double b) {
  const auto& g = gauss_legendre();
  const double half = (b - a) / 2, mid = (a + b) / 2;
  double sum = 0;
  for (int i = 0; i < GaussLegendre::n; ++i) sum += g.w[i] * f(mid + half * g.x[i]);
  return sum * half;
}

// ---- Chebyshev series (the fitted curve, in u = 2t - 1) -----------------------

Vec3 cheb_eval(const std::vector<Vec3>& a, double u) {
  Vec3 out{};
  for (int c = 0; c < 3; ++c) {  // Clenshaw recurrence
    double b1 = 0, b2 = 0;
    for (std::size_t k = a.size(); k-- > 1;) {
      const double b0 = a[k][c] + 2 * u * b1 - b2;
      b2 = b1;
      b1 = b0;
    }
    out[c] = a[0][c] + u * b1 - b2;
  }
  return out;
}

// Coefficients of d/dt of the series A (in u = 2t - 1, so d/dt = 2 d/du).
std::vector<Vec3> cheb_derivative_t(const std::vector<Vec3>& a) {
  const std::size_t n = a.size();
  if (n <= 1) return {Vec3{}};
  std::vector<Vec3> d(n + 1, Vec3{});
  for (std::size_t k = n - 1; k >= 1; --k) d[k - 1] = add(d[k + 1], mul(a[k], 2.0 * static_cast<double>(k)));
  d[0] = mul(d[0], 0.5);
  d.resize(n - 1);
  for (auto& v : d) v = mul(v, 2.0);
  return d;
}

// The fitted curve with its first two derivatives in t.
struct Poly {
  std::vector<Vec3> c0, c1, c2;
  explicit Poly(const std::vector<Vec3>& coefficients)
      : c0(coefficients), c1(cheb_derivative_t(c0)), c2(cheb_derivative_t(c1)) {}
  Vec3 at(double t) const { return cheb_eval(c0, 2 * t - 1); }
  Vec3 d1(double t) const { return cheb_eval(c1, 2 * t - 1); }
  Vec3 d2(double t) const { return cheb_eval(c2, 2 * t - 1); }
  double speed(double t) const { return norm(d1(t)); }
};

// Chebyshev basis T_0..T_{M-1} at u.
void cheb_basis(double u, int m, double* out) {
  out[0] = 1;
  if (m > 1) out[1] = u;
  for (int j = 2; j < m; ++j) out[j] = 2 * u * out[j - 1] - out[j - 2];
}

// Least-squares Chebyshev coefficients (degree DEGREE) of POINTS at parameters T.
std::vector<Vec3> least_squares(const std::vector<Vec3>& points, const std::vector<double>& t, int degree) {
  const int k = static_cast<int>(points.size()), m = degree + 1;
  Eigen::MatrixXd a(k, m), p(k, 3);
  std::vector<double> basis(m);
  for (int i = 0; i < k; ++i) {
    cheb_basis(2 * t[i] - 1, m, basis.data());
    for (int j = 0; j < m; ++j) a(i, j) = basis[j];
    for (int c = 0; c < 3; ++c) p(i, c) = points[i][c];
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < m)
    usage("fit= has too few distinct points for degree=" + std::to_string(degree) +
          "; add points along the curve or lower degree");
  const Eigen::MatrixXd x = qr.solve(p);
  std::vector<Vec3> out(m);
  for (int j = 0; j < m; ++j) out[j] = {x(j, 0), x(j, 1), x(j, 2)};
  return out;
}

double residual2(const std::vector<Vec3>& points, const std::vector<double>& t, const Poly& poly) {
  double sum = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vec3 e = sub(poly.at(t[i]), points[i]);
    sum += dot(e, e);
  }
  return sum;
}

// True when every parameter gap is at least FRACTION of its chord-length gap.
bool gaps_kept(const std::vector<double>& t, const std::vector<double>& chord_t, double fraction) {
  for (std::size_t i = 0; i + 1 < t.size(); ++i)
    if (!(t[i + 1] - t[i] >= fraction * (chord_t[i + 1] - chord_t[i]))) return false;
  return true;
}

// Fits pattern.points: least squares at chord-length parameters (t_1 = 0, t_k = 1).
// When that is not an interpolation and leaves a residual, the interior t_i are
// optimised with the coefficients (damped Gauss-Newton, the parameters eliminated by
// Schur complement, the coefficients re-solved by QR at each step). The optimised fit
// is kept only when it passes through every point (RMS residual <= 1e-9 of the chord
// length) without squeezing a parameter gap below a fifth of its chord-length size:
// points taken from one polynomial curve of the degree give back that curve. For any
// other points, free parameters let the curve loop between points, so the plain
// chord-length fit is kept.
void fit_curve(PatternSpec& pattern, double chord_total) {
  const auto& pts = pattern.points;
  const std::size_t k = pts.size();
  const int m = pattern.degree + 1, n = 3 * m;
  std::vector<double> t(k, 0.0);
  for (std::size_t i = 1; i < k; ++i) t[i] = t[i - 1] + norm(sub(pts[i], pts[i - 1]));
  for (auto& ti : t) ti /= chord_total;
  t.back() = 1;
  const std::vector<double> chord_t = t;
  std::vector<Vec3> coeffs = least_squares(pts, t, pattern.degree);
  const std::vector<Vec3> chord_coeffs = coeffs;
  if (k > static_cast<std::size_t>(m)) {
    double res = residual2(pts, t, Poly(coeffs));
    const double size2 = chord_total * chord_total * static_cast<double>(k);
    const double exact = 1e-30 * size2;  // RMS residual 1e-15 of the size: nothing left to gain
    double lambda = 1e-3;                // Marquardt damping
    std::vector<double> basis(m);
    bool stalled = false;
    for (int iter = 0; iter < 100 && res > exact && !stalled; ++iter) {
      // Normal equations of the linearised problem in (coefficients, interior t).
      const Poly poly(coeffs);
      Eigen::MatrixXd haa = Eigen::MatrixXd::Zero(n, n), hat = Eigen::MatrixXd::Zero(n, k);
      Eigen::VectorXd ga = Eigen::VectorXd::Zero(n), htt = Eigen::VectorXd::Zero(k), gt = Eigen::VectorXd::Zero(k);
      for (std::size_t i = 0; i < k; ++i) {
        cheb_basis(2 * t[i] - 1, m, basis.data());
        const Vec3 r = sub(poly.at(t[i]), pts[i]), v = poly.d1(t[i]);
        const bool interior = i > 0 && i + 1 < k;
        for (int c = 0; c < 3; ++c)
          for (int j = 0; j < m; ++j) {
            ga(c * m + j) += basis[j] * r[c];
            for (int j2 = 0; j2 < m; ++j2) haa(c * m + j, c * m + j2) += basis[j] * basis[j2];
            if (interior) hat(c * m + j, i) = basis[j] * v[c];
          }
        if (interior) {
          htt(i) = dot(v, v);
          gt(i) = dot(v, r);
        }
      }
      const double floor_t = 1e-12 * std::max(htt.maxCoeff(), 1e-300);
      bool accepted = false;
      while (!accepted && lambda < 1e12) {
        Eigen::MatrixXd schur = haa;
        for (int j = 0; j < n; ++j) schur(j, j) *= 1 + lambda;
        Eigen::VectorXd rhs = -ga;
        Eigen::VectorXd h(k);
        for (std::size_t i = 1; i + 1 < k; ++i) {
          h(i) = std::max(htt(i) * (1 + lambda), floor_t);
          schur.noalias() -= hat.col(i) * hat.col(i).transpose() / h(i);
          rhs += hat.col(i) * (gt(i) / h(i));
        }
        const Eigen::VectorXd da = schur.ldlt().solve(rhs);
        std::vector<double> next = t;
        bool ok = da.allFinite();
        for (std::size_t i = 1; ok && i + 1 < k; ++i) {
          next[i] = t[i] - (gt(i) + hat.col(i).dot(da)) / h(i);
          ok = std::isfinite(next[i]);
        }
        std::vector<Vec3> next_coeffs;
        double next_res = res;
        if (ok && gaps_kept(next, chord_t, 0.1)) {
          next_coeffs = least_squares(pts, next, pattern.degree);
          next_res = residual2(pts, next, Poly(next_coeffs));
        }
        if (next_res < res) {
          accepted = true;
          stalled = res - next_res <= 1e-12 * res;  // converged, to a residual above zero
          t.swap(next);
          coeffs.swap(next_coeffs);
          res = next_res;
          lambda = std::max(lambda * 0.1, 1e-12);
        } else {
          lambda *= 10;
        }
      }
      if (!accepted) break;
    }
    const double through = 1e-18 * size2;  // RMS residual 1e-9 of the size: through the points
    if (!(res <= through) || !gaps_kept(t, chord_t, 0.2)) {
      t = chord_t;
      coeffs = chord_coeffs;
    }
  }
  pattern.fit_params = t;
  pattern.fit_coefficients = coeffs;
}

// Arc-length table of the fitted curve: adaptive panels, each accepted when the
// 10-point rule on it agrees with the rule on its halves to 1e-13 of the length.
void tabulate_fit(PatternSpec& pattern) {
  const Poly poly(pattern.fit_coefficients);
  auto speed = [&](double t) { return poly.speed(t); };
  const int start = 16;
  double rough = 0;
  for (int i = 0; i < 4 * start; ++i) rough += integrate(speed, double(i) / (4 * start), double(i + 1) / (4 * start));
  const double tol = 1e-13 * rough;
  std::vector<std::pair<double, double>> panels;  // (end t, integral) in order
  // Depth-first refinement with an explicit stack, left halves first.
  struct Job { double a, b, whole; int depth; };
  for (int i = 0; i < start; ++i) {
    const double a0 = double(i) / start, b0 = double(i + 1) / start;
    std::vector<Job> stack{{a0, b0, integrate(speed, a0, b0), 0}};
    while (!stack.empty()) {
      const Job job = stack.back();
      stack.pop_back();
      const double m = (job.a + job.b) / 2;
      const double left = integrate(speed, job.a, m), right = integrate(speed, m, job.b);
      if (std::abs(left + right - job.whole) <= tol * (job.b - job.a) || job.depth >= 40) {
        panels.push_back({m, left});
        panels.push_back({job.b, right});
      } else {
        stack.push_back({m, job.b, right, job.depth + 1});
        stack.push_back({job.a, m, left, job.depth + 1});
      }
    }
  }
  pattern.table_t.assign(1, 0.0);
  pattern.table_s.assign(1, 0.0);
  for (const auto& [t_end, piece] : panels) {
    pattern.table_t.push_back(t_end);
    pattern.table_s.push_back(pattern.table_s.back() + piece);
  }
  pattern.table_t.back() = 1;
  pattern.length = pattern.table_s.back();
}

// Parameter t of the fitted curve at arc length SIGMA (0..length).
double fit_param_at(const PatternSpec& pattern, const Poly& poly, double sigma) {
  const auto& ts = pattern.table_t;
  const auto& ss = pattern.table_s;
  if (sigma <= 0) return 0;
  if (sigma >= pattern.length) return 1;
  std::size_t j = std::upper_bound(ss.begin(), ss.end(), sigma) - ss.begin();
  j = std::clamp<std::size_t>(j, 1, ss.size() - 1) - 1;
  double lo = ts[j], hi = ts[j + 1];
  const double base = ss[j], span = ss[j + 1] - ss[j];
  double t = span > 0 ? lo + (sigma - base) / span * (hi - lo) : lo;
  auto speed = [&](double x) { return poly.speed(x); };
  for (int iter = 0; iter < 200; ++iter) {
    const double f = base + integrate(speed, ts[j], t) - sigma;
    if (std::abs(f) <= 1e-15 * pattern.length) break;
    if (f > 0)
      hi = t;
    else
      lo = t;
    const double v = poly.speed(t);
    double next = v > 0 ? t - f / v : lo - 1;
    if (!(next > lo && next < hi)) next = (lo + hi) / 2;  // Newton left the bracket: bisect
    if (next == t || hi - lo <= 1e-17) break;
    t = next;
  }
  return t;
}

// Unit tangent of the fitted curve at T; where the speed vanishes (a cusp), the
// direction the curve leaves in, from the next non-zero derivative.
Vec3 fit_tangent(const Poly& poly, double t, double length) {
  Vec3 v = poly.d1(t);
  double n = norm(v);
  if (n <= 1e-12 * length) {
    v = poly.d2(t);
    n = norm(v);
    if (n <= 1e-12 * length) {
      v = cheb_eval(cheb_derivative_t(poly.c2), 2 * t - 1);
      n = norm(v);
    }
  }
  if (!(n > 0)) throw InternalError("pattern: fitted curve has no tangent at t=" + shown_number(t));
  return mul(v, 1 / n);
}

// ---- Checks shared by parse_pattern and prepare_pattern ------------------------

// Length of each segment; refuses coincident consecutive points (FIELD names them).
std::vector<double> segment_lengths(const std::vector<Vec3>& pts, const std::string& field) {
  Vec3 lo = pts[0], hi = pts[0];
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!finite(pts[i])) usage(field + "= point " + std::to_string(i + 1) + " is not finite; give finite x,y,z");
    for (int c = 0; c < 3; ++c) {
      lo[c] = std::min(lo[c], pts[i][c]);
      hi[c] = std::max(hi[c], pts[i][c]);
    }
  }
  const double extent = norm(sub(hi, lo));
  std::vector<double> lengths;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const double len = norm(sub(pts[i + 1], pts[i]));
    if (!(len > 1e-12 * extent) || len == 0)
      usage(field + "= points " + std::to_string(i + 1) + " and " + std::to_string(i + 2) +
            " coincide (" + vec(pts[i]) + "), so the curve has no length there; remove the repeated point");
    lengths.push_back(len);
  }
  return lengths;
}

void prepare_polyline(PatternSpec& p) {
  if (p.points.size() < 2)
    usage("polyline= needs at least 2 points (x,y,z;x,y,z), it has " + std::to_string(p.points.size()));
  const auto lengths = segment_lengths(p.points, "polyline");
  p.cumulative.assign(1, 0.0);
  for (double len : lengths) p.cumulative.push_back(p.cumulative.back() + len);
  p.length = p.cumulative.back();
}

void prepare_arc(PatternSpec& p) {
  if (!finite(p.arc_centre) || !finite(p.arc_normal) || !finite(p.arc_start) || !std::isfinite(p.arc_degrees))
    usage("arc= has a non-finite number; give finite centre;normal;start;degrees");
  const double nlen = norm(p.arc_normal);
  if (!(nlen > 0)) usage("arc= normal is 0,0,0; give the non-zero normal of the arc's plane");
  const Vec3 n = mul(p.arc_normal, 1 / nlen);
  const Vec3 r0 = sub(p.arc_start, p.arc_centre);
  const double r = norm(r0);
  if (!(r > 0)) usage("arc= start point is the centre " + vec(p.arc_centre) + "; give a start point on the circle");
  if (norm(cross(r0, n)) <= 1e-9 * r)
    usage("arc= normal " + vec(p.arc_normal) + " is parallel to start - centre; give the normal of the arc's plane");
  const double off = dot(r0, n);
  if (std::abs(off) > 1e-9 * r)
    usage("arc= start point is " + shown_number(off) + " off the plane through the centre normal to " + vec(p.arc_normal) +
          " (allowed: 1e-9 of the radius); move it onto the plane or fix the normal");
  if (p.arc_degrees == 0 || std::abs(p.arc_degrees) > 360)
    usage("arc= sweep " + shown_number(p.arc_degrees) + " degrees is out of range; give 0 < |degrees| <= 360");
  p.arc_normal = n;
  p.arc_start = add(p.arc_centre, sub(r0, mul(n, off)));  // exactly on the plane
  p.length = norm(sub(p.arc_start, p.arc_centre)) * std::abs(p.arc_degrees) * kPi / 180;
}

void prepare_fit(PatternSpec& p) {
  const std::size_t k = p.points.size();
  if (k < 2) usage("fit= needs at least 2 points (x,y,z;x,y,z), it has " + std::to_string(k));
  if (p.degree == 0) p.degree = static_cast<int>(std::min<std::size_t>(3, k - 1));
  if (p.degree < 1 || p.degree > kMaxDegree)
    usage("degree=" + std::to_string(p.degree) + " is out of range; give 1.." + std::to_string(kMaxDegree));
  if (k < static_cast<std::size_t>(p.degree) + 1)
    usage("fit= has " + std::to_string(k) + " points but degree=" + std::to_string(p.degree) + " needs at least " +
          std::to_string(p.degree + 1) + "; add points or lower degree");
  const auto lengths = segment_lengths(p.points, "fit");
  double chord = 0;
  for (double len : lengths) chord += len;
  fit_curve(p, chord);
  tabulate_fit(p);
  if (!(p.length > 1e-9 * chord))
    usage("fit= curve of degree " + std::to_string(p.degree) +
          " has (almost) zero length through these points; pick points spread along the curve");
}

}  // namespace

// ---- Public ------------------------------------------------------------------------

std::array<double, 9> rotation_taking_z_to(const Vec3& direction) {
  const double n = norm(direction);
  if (!(n > 0) || !std::isfinite(n)) throw InternalError("pattern: no rotation to direction " + vec(direction));
  const double ax = direction[0] / n, ay = direction[1] / n, az = direction[2] / n;
  // R = I + K + K^2 / (1 + az), K the cross-product matrix of z x a; written so that
  // the entries stay accurate when a is nearly opposite to z.
  double xx, xy, yy;  // (ax^2, ax ay, ay^2) / (1 + az)
  if (az >= 0) {
    const double h = 1 / (1 + az);
    xx = h * ax * ax;
    xy = h * ax * ay;
    yy = h * ay * ay;
  } else {
    const double w = std::hypot(ax, ay);
    if (w == 0) return {1, 0, 0, 0, -1, 0, 0, 0, -1};  // exactly opposite: 180 degrees about x
    const double cx = ax / w, cy = ay / w, k = 1 - az;  // (1 + az) = w^2 / (1 - az)
    xx = k * cx * cx;
    xy = k * cx * cy;
    yy = k * cy * cy;
  }
  return {1 - xx, -xy, ax, -xy, 1 - yy, ay, -ax, -ay, az};
}

void prepare_pattern(PatternSpec& p) {
  if (p.count < 1 || p.count > kMaxCount)
    usage("count=" + std::to_string(p.count) + " is out of range; give 1.." + std::to_string(kMaxCount));
  if (!std::isfinite(p.margin) || p.margin < 0)
    usage("margin=" + shown_number(p.margin) + " is negative or not finite; give an arc length >= 0");
  if (!p.align_tangent) {
    const double n = norm(p.align_direction);
    if (!finite(p.align_direction) || !(n > 0) || !std::isfinite(n))
      usage("align=" + vec(p.align_direction) + " has no direction; give a non-zero dx,dy,dz or align=tangent");
    p.align_direction = mul(p.align_direction, 1 / n);
  }
  if (p.curve != PatternCurve::Fit && p.degree != 0)
    usage("degree= applies only to fit=; remove it or fit a curve with fit=");
  p.length = 0;
  p.cumulative.clear();
  p.fit_coefficients.clear();
  p.fit_params.clear();
  p.table_t.clear();
  p.table_s.clear();
  switch (p.curve) {
    case PatternCurve::Polyline: prepare_polyline(p); break;
    case PatternCurve::Arc: prepare_arc(p); break;
    case PatternCurve::Fit: prepare_fit(p); break;
    default: usage("unknown curve kind; give polyline=, arc= or fit=");
  }
  if (!(2 * p.margin < p.length))
    usage("margin=" + shown_number(p.margin) + " is not less than half the curve length (" + shown_number(p.length / 2) +
          "); lower it");
}

PatternSpec parse_pattern(const std::string& spec) {
  static const std::vector<std::string> known = {"count", "polyline", "arc",   "fit",
                                                 "degree", "spacing", "align", "margin"};
  std::map<std::string, std::string> fields;
  std::string token;
  std::vector<std::string> tokens;
  for (std::size_t i = 0; i <= spec.size(); ++i) {
    const bool space = i == spec.size() || std::isspace(static_cast<unsigned char>(spec[i]));
    if (!space) {
      token += spec[i];
    } else if (!token.empty()) {
      tokens.push_back(token);
      token.clear();
    }
  }
  for (const auto& tok : tokens) {
    const auto eq = tok.find('=');
    if (eq == std::string::npos || eq == 0)
      usage("'" + tok + "' is not key=value; write fields like count=5 polyline=0,0,0;10,0,0");
    const std::string key = tok.substr(0, eq), value = tok.substr(eq + 1);
    if (std::find(known.begin(), known.end(), key) == known.end())
      usage("unknown field '" + key + "'; the fields are count, polyline, arc, fit, degree, spacing, align, margin");
    if (fields.count(key)) usage(key + "= is given twice; give each field once");
    if (value.empty()) usage(key + "= has no value; give one, e.g. " + example(key));
    fields[key] = value;
  }

  PatternSpec p;
  if (!fields.count("count")) usage("count is missing; add count=N (N >= 1)");
  p.count = parse_whole(fields["count"], "count", 1, kMaxCount);

  std::vector<std::string> curves;
  for (const char* c : {"polyline", "arc", "fit"})
    if (fields.count(c)) curves.push_back(c);
  if (curves.empty()) usage("no curve given; add one of polyline=x,y,z;x,y,z arc=C;N;S;DEG fit=x,y,z;...");
  if (curves.size() > 1)
    usage("give exactly one curve, not both " + curves[0] + "= and " + curves[1] + "=; remove one");
  const std::string& curve = curves[0];
  if (fields.count("degree") && curve != "fit")
    usage("degree= applies only to fit=; remove it or fit a curve with fit=");

  if (curve == "polyline") {
    p.curve = PatternCurve::Polyline;
    p.points = parse_points(fields["polyline"], "polyline");
  } else if (curve == "arc") {
    p.curve = PatternCurve::Arc;
    const auto parts = split(fields["arc"], ';');
    if (parts.size() != 4)
      usage("arc= has " + std::to_string(parts.size()) +
            " ';'-separated parts; write arc=cx,cy,cz;nx,ny,nz;sx,sy,sz;degrees");
    p.arc_centre = parse_vec(parts[0], "arc= centre");
    p.arc_normal = parse_vec(parts[1], "arc= normal");
    p.arc_start = parse_vec(parts[2], "arc= start point");
    p.arc_degrees = pattern_number(parts[3], "arc= degrees");
  } else {
    p.curve = PatternCurve::Fit;
    p.points = parse_points(fields["fit"], "fit");
    if (fields.count("degree")) p.degree = parse_whole(fields["degree"], "degree", 1, kMaxDegree);
  }

  if (fields.count("spacing")) {
    const std::string& s = fields["spacing"];
    if (s == "ends")
      p.spacing = PatternSpacing::Ends;
    else if (s == "centred" || s == "centered")
      p.spacing = PatternSpacing::Centred;
    else
      usage("spacing=" + s + " is not known; give spacing=ends or spacing=centred");
  }
  if (fields.count("align")) {
    const std::string& a = fields["align"];
    if (a == "tangent") {
      p.align_tangent = true;
    } else {
      p.align_tangent = false;
      p.align_direction = parse_vec(a, "align=");
    }
  }
  if (fields.count("margin")) p.margin = pattern_number(fields["margin"], "margin=");
  prepare_pattern(p);
  return p;
}

double curve_length(const PatternSpec& pattern) {
  if (!(pattern.length > 0)) throw InternalError("pattern: curve_length of a spec that was not prepared");
  return pattern.length;
}

void curve_point(const PatternSpec& p, double s, Vec3& point, Vec3& tangent) {
  if (!(s >= 0 && s <= 1)) throw InternalError("pattern: curve_point at s=" + shown_number(s) + ", outside [0,1]");
  const double length = curve_length(p);
  switch (p.curve) {
    case PatternCurve::Polyline: {
      const auto& cum = p.cumulative;
      const double sigma = s * length;
      std::size_t j = std::upper_bound(cum.begin(), cum.end(), sigma) - cum.begin();
      j = std::clamp<std::size_t>(j, 1, cum.size() - 1) - 1;  // at a vertex: the outgoing segment
      const Vec3 d = sub(p.points[j + 1], p.points[j]);
      tangent = mul(d, 1 / (cum[j + 1] - cum[j]));
      point = s == 1 ? p.points.back() : add(p.points[j], mul(tangent, sigma - cum[j]));
      return;
    }
    case PatternCurve::Arc: {
      const Vec3 r0 = sub(p.arc_start, p.arc_centre);
      const double r = norm(r0);
      const Vec3 e1 = mul(r0, 1 / r), e2 = cross(p.arc_normal, e1);
      const double theta = s * p.arc_degrees * kPi / 180, c = std::cos(theta), sn = std::sin(theta);
      point = add(p.arc_centre, add(mul(e1, r * c), mul(e2, r * sn)));
      tangent = mul(add(mul(e1, -sn), mul(e2, c)), p.arc_degrees > 0 ? 1.0 : -1.0);
      if (s == 0) point = p.arc_start;
      return;
    }
    case PatternCurve::Fit: {
      const Poly poly(p.fit_coefficients);
      const double t = s == 0 ? 0.0 : s == 1 ? 1.0 : fit_param_at(p, poly, s * length);
      point = poly.at(t);
      tangent = fit_tangent(poly, t, length);
      return;
    }
  }
  throw InternalError("pattern: unknown curve kind");
}

std::vector<Frame> pattern_frames(const PatternSpec& p) {
  const double length = curve_length(p);
  const double usable = length - 2 * p.margin;
  std::vector<Frame> frames;
  frames.reserve(static_cast<std::size_t>(p.count));
  for (int i = 0; i < p.count; ++i) {
    double fraction;  // of the usable length
    if (p.spacing == PatternSpacing::Centred)
      fraction = (i + 0.5) / p.count;
    else
      fraction = p.count == 1 ? 0.5 : double(i) / (p.count - 1);
    const double s = std::clamp((p.margin + fraction * usable) / length, 0.0, 1.0);
    Frame f;
    Vec3 tangent;
    curve_point(p, s, f.origin, tangent);
    f.rotation = rotation_taking_z_to(p.align_tangent ? tangent : p.align_direction);
    frames.push_back(f);
  }
  return frames;
}

}  // namespace lm
