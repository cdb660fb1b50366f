#include "tools/ffd/lattice.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <queue>
#include <sstream>

#include "libcommon/errors.hpp"
#include "libcommon/numbers.hpp"

namespace lm {
namespace {

constexpr const char* kAxisName[3] = {"x", "y", "z"};

std::string num(double v) {
  std::ostringstream s;
  s.precision(12);
  s << v;
  return s.str();
}

// Row N of Pascal's triangle: C(N, i) for i = 0..N (exact for the small N used here).
std::vector<double> binomial_row(int n) {
  std::vector<double> c(static_cast<std::size_t>(n) + 1, 1.0);
  for (int i = 1; i <= n; ++i) c[i] = c[i - 1] * (n - i + 1) / i;
  return c;
}

// Bernstein basis of degree N at T into B[0..N], power form: C(N,i) t^i (1-t)^(N-i).
inline void bernstein(int n, double t, const double* binom, double* b) {
  const double s = 1.0 - t;
  double p = 1.0;
  for (int i = 0; i <= n; ++i) {
    b[i] = binom[i] * p;
    p *= t;
  }
  p = 1.0;
  for (int i = n; i >= 0; --i) {
    b[i] *= p;
    p *= s;
  }
}

// Bernstein basis of degree N at T into B and its derivative into G, from the degree
// N-1 basis (BINOM1 = C(N-1, i)): B_i = s L_i + t L_(i-1), G_i = N (L_(i-1) - L_i).
inline void bernstein_with_derivative(int n, double t, const double* binom1, double* b, double* g) {
  double lower[FfdLattice::kMaxCount];
  bernstein(n - 1, t, binom1, lower);
  const double s = 1.0 - t;
  for (int i = 0; i <= n; ++i) {
    const double li = i < n ? lower[i] : 0.0;
    const double lp = i > 0 ? lower[i - 1] : 0.0;
    b[i] = s * li + t * lp;
    g[i] = n * (lp - li);
  }
}

inline double norm(const Vec3& a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

// Solves the 3x3 row-major system A s = R by Cramer's rule; false when A is singular.
bool solve3(const std::array<double, 9>& a, const Vec3& r, Vec3& s) {
  const double c0 = a[4] * a[8] - a[5] * a[7];
  const double c1 = a[5] * a[6] - a[3] * a[8];
  const double c2 = a[3] * a[7] - a[4] * a[6];
  const double det = a[0] * c0 + a[1] * c1 + a[2] * c2;
  const double scale = std::fabs(a[0]) + std::fabs(a[1]) + std::fabs(a[2]) + std::fabs(a[3]) +
                       std::fabs(a[4]) + std::fabs(a[5]) + std::fabs(a[6]) + std::fabs(a[7]) +
                       std::fabs(a[8]);
  if (!(std::fabs(det) > 1e-14 * scale * scale * scale)) return false;
  const double inv = 1.0 / det;
  s[0] = (r[0] * c0 + r[1] * (a[2] * a[7] - a[1] * a[8]) + r[2] * (a[1] * a[5] - a[2] * a[4])) * inv;
  s[1] = (r[0] * c1 + r[1] * (a[0] * a[8] - a[2] * a[6]) + r[2] * (a[2] * a[3] - a[0] * a[5])) * inv;
  s[2] = (r[0] * c2 + r[1] * (a[1] * a[6] - a[0] * a[7]) + r[2] * (a[0] * a[4] - a[1] * a[3])) * inv;
  return true;
}

// ---- Bernstein tensors for the folding check ----

// A trivariate tensor of Bernstein coefficients, N[a] = degree + 1 per axis, z fastest.
template <typename T>
struct Tensor {
  std::array<int, 3> n{};
  std::vector<T> v;
  Tensor() = default;
  Tensor(int a, int b, int c, T init) : n{a, b, c}, v(static_cast<std::size_t>(a) * b * c, init) {}
  std::size_t at(int i, int j, int k) const { return (static_cast<std::size_t>(i) * n[1] + j) * n[2] + k; }
};

// Multiplies entry (i,j,k) by C(n0-1,i) C(n1-1,j) C(n2-1,k): the "scaled" Bernstein form,
// in which a product of polynomials is a plain convolution of coefficients.
template <typename T, typename Mul>
void scale_by_binomials(Tensor<T>& t, Mul mul) {
  const auto b0 = binomial_row(t.n[0] - 1), b1 = binomial_row(t.n[1] - 1), b2 = binomial_row(t.n[2] - 1);
  for (int i = 0; i < t.n[0]; ++i)
    for (int j = 0; j < t.n[1]; ++j)
      for (int k = 0; k < t.n[2]; ++k) mul(t.v[t.at(i, j, k)], b0[i] * b1[j] * b2[k]);
}

// In place, the coefficients of the left piece [0,T] of a degree-D Bernstein polynomial
// (stride STRIDE): after step r, c[r] holds the first point of de Casteljau level r.
inline void left_piece(double* c, int d, std::size_t stride, double t) {
  const double s = 1.0 - t;
  for (int r = 1; r <= d; ++r)
    for (int i = d; i >= r; --i) c[i * stride] = s * c[(i - 1) * stride] + t * c[i * stride];
}

// In place, the coefficients of the right piece [T,1]: c[d-r] holds the last point of level r.
inline void right_piece(double* c, int d, std::size_t stride, double t) {
  const double s = 1.0 - t;
  for (int r = 1; r <= d; ++r)
    for (int i = 0; i <= d - r; ++i) c[i * stride] = s * c[i * stride] + t * c[(i + 1) * stride];
}

// Applies F(line pointer, degree, stride) to every line of T along AXIS.
template <typename F>
void for_each_line(Tensor<double>& t, int axis, F f) {
  const std::size_t stride[3] = {static_cast<std::size_t>(t.n[1]) * t.n[2], static_cast<std::size_t>(t.n[2]), 1};
  std::array<int, 3> range = t.n;
  range[axis] = 1;
  for (int i = 0; i < range[0]; ++i)
    for (int j = 0; j < range[1]; ++j)
      for (int k = 0; k < range[2]; ++k) f(&t.v[t.at(i, j, k)], t.n[axis] - 1, stride[axis]);
}

// Restricts T along AXIS to the parameter interval [A,B] of [0,1] (Bernstein form on it).
void restrict_axis(Tensor<double>& t, int axis, double a, double b) {
  if (b < 1.0) for_each_line(t, axis, [b](double* c, int d, std::size_t s) { left_piece(c, d, s, b); });
  if (a > 0.0) {
    const double tt = a / b;
    for_each_line(t, axis, [tt](double* c, int d, std::size_t s) { right_piece(c, d, s, tt); });
  }
}

// A box of parameter space in the branch and bound, with the lower bound of det J on it.
struct Piece {
  Vec3 lo, hi;
  double lower;
  bool operator>(const Piece& o) const { return lower > o.lower; }
};

}  // namespace

// ---- construction and access ----

FfdLattice::FfdLattice(std::array<int, 3> counts, Vec3 box_min, Vec3 box_max)
    : counts_(counts), box_min_(box_min), box_max_(box_max) {
  const char* count_name[3] = {"L", "M", "N"};
  for (int a = 0; a < 3; ++a) {
    if (counts[a] < 2 || counts[a] > kMaxCount)
      throw UsageError(std::string("lattice count ") + count_name[a] + " is " + std::to_string(counts[a]) +
                       "; it must be 2.." + std::to_string(kMaxCount) + " control points");
    if (!std::isfinite(box_min[a]) || !std::isfinite(box_max[a]) || !std::isfinite(box_max[a] - box_min[a]))
      throw UsageError(std::string("box is not finite on ") + kAxisName[a]);
    if (!(box_min[a] < box_max[a]))
      throw UsageError(std::string("box is empty or inverted on ") + kAxisName[a] + ": min " + num(box_min[a]) +
                       " must be less than max " + num(box_max[a]));
    size_[a] = box_max[a] - box_min[a];
    binom_[a] = binomial_row(counts[a] - 1);
    binom1_[a] = binomial_row(counts[a] - 2);
  }
  disp_.assign(static_cast<std::size_t>(counts[0]) * counts[1] * counts[2], Vec3{0, 0, 0});
  row_moved_.assign(static_cast<std::size_t>(counts[1]) * counts[2], 0);
  recompute_bounds();
}

void FfdLattice::check_index(int i, int j, int k) const {
  const int idx[3] = {i, j, k};
  const char* name[3] = {"I", "J", "K"};
  for (int a = 0; a < 3; ++a)
    if (idx[a] < 0 || idx[a] >= counts_[a])
      throw UsageError(std::string("control point index ") + name[a] + " = " + std::to_string(idx[a]) +
                       " is out of range 0.." + std::to_string(counts_[a] - 1));
}

Vec3 FfdLattice::rest_point(int i, int j, int k) const {
  return {box_min_[0] + size_[0] * i / (counts_[0] - 1), box_min_[1] + size_[1] * j / (counts_[1] - 1),
          box_min_[2] + size_[2] * k / (counts_[2] - 1)};
}

void FfdLattice::move(int i, int j, int k, const Vec3& displacement) {
  check_index(i, j, k);
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(displacement[a]))
      throw UsageError(std::string("displacement D") + "XYZ"[a] + " is not finite");
  Vec3& d = disp_[index(i, j, k)];
  const Vec3 old = d;
  const bool was_zero = d[0] == 0 && d[1] == 0 && d[2] == 0;
  for (int a = 0; a < 3; ++a) d[a] += displacement[a];
  const bool is_zero = d[0] == 0 && d[1] == 0 && d[2] == 0;
  moved_ += (was_zero && !is_zero) - (!was_zero && is_zero);
  const Vec3* row = &disp_[index(0, j, k)];
  row_moved_[k * counts_[1] + j] = std::any_of(row, row + counts_[0], [](const Vec3& e) {
    return e[0] != 0 || e[1] != 0 || e[2] != 0;
  });
  // The control points' bounds: growing them suffices unless the point was on one
  // (it may have been the only point there); then they are found again from scratch.
  const Vec3 r = rest_point(i, j, k);
  const Vec3 before{r[0] + old[0], r[1] + old[1], r[2] + old[2]};
  bool on_bound = false;
  for (int a = 0; a < 3; ++a) on_bound = on_bound || before[a] == hull_lo_[a] || before[a] == hull_hi_[a];
  if (!on_bound) {
    for (int a = 0; a < 3; ++a) {
      hull_lo_[a] = std::min(hull_lo_[a], r[a] + d[a]);
      hull_hi_[a] = std::max(hull_hi_[a], r[a] + d[a]);
    }
    return;
  }
  recompute_bounds();
}

void FfdLattice::recompute_bounds() {
  for (int a = 0; a < 3; ++a) {
    hull_lo_[a] = std::numeric_limits<double>::infinity();
    hull_hi_[a] = -hull_lo_[a];
  }
  for (int k = 0; k < counts_[2]; ++k)
    for (int j = 0; j < counts_[1]; ++j)
      for (int i = 0; i < counts_[0]; ++i) {
        const Vec3 p = control_point(i, j, k);
        for (int a = 0; a < 3; ++a) {
          hull_lo_[a] = std::min(hull_lo_[a], p[a]);
          hull_hi_[a] = std::max(hull_hi_[a], p[a]);
        }
      }
}

const Vec3& FfdLattice::displacement(int i, int j, int k) const {
  check_index(i, j, k);
  return disp_[index(i, j, k)];
}

Vec3 FfdLattice::control_point(int i, int j, int k) const {
  check_index(i, j, k);
  const Vec3 r = rest_point(i, j, k);
  const Vec3& d = disp_[index(i, j, k)];
  return {r[0] + d[0], r[1] + d[1], r[2] + d[2]};
}

void FfdLattice::deformed_bounds(Vec3& lo, Vec3& hi) const {
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::min(box_min_[a], hull_lo_[a]);
    hi[a] = std::max(box_max_[a], hull_hi_[a]);
  }
}

// ---- evaluation ----

bool FfdLattice::inside_box(const Vec3& x) const {
  return x[0] >= box_min_[0] && x[0] <= box_max_[0] && x[1] >= box_min_[1] && x[1] <= box_max_[1] &&
         x[2] >= box_min_[2] && x[2] <= box_max_[2];
}

Vec3 FfdLattice::to_param(const Vec3& x) const {
  Vec3 u;
  for (int a = 0; a < 3; ++a) u[a] = std::min(1.0, std::max(0.0, (x[a] - box_min_[a]) / size_[a]));
  return u;
}

void FfdLattice::eval(const Vec3& u, Vec3& d, std::array<Vec3, 3>* du) const {
  const int nx = counts_[0], ny = counts_[1], nz = counts_[2];
  double bu[kMaxCount], bv[kMaxCount], bw[kMaxCount];
  const Vec3* p = disp_.data();
  d = {0, 0, 0};
  if (du == nullptr) {
    bernstein(nx - 1, u[0], binom_[0].data(), bu);
    bernstein(ny - 1, u[1], binom_[1].data(), bv);
    bernstein(nz - 1, u[2], binom_[2].data(), bw);
    for (int k = 0; k < nz; ++k) {
      double sj0 = 0, sj1 = 0, sj2 = 0;
      for (int j = 0; j < ny; ++j, p += nx) {
        if (!row_moved_[k * ny + j]) continue;
        double si0 = 0, si1 = 0, si2 = 0;
        for (int i = 0; i < nx; ++i) {
          si0 += bu[i] * p[i][0];
          si1 += bu[i] * p[i][1];
          si2 += bu[i] * p[i][2];
        }
        sj0 += bv[j] * si0;
        sj1 += bv[j] * si1;
        sj2 += bv[j] * si2;
      }
      d[0] += bw[k] * sj0;
      d[1] += bw[k] * sj1;
      d[2] += bw[k] * sj2;
    }
    return;
  }
  double gu[kMaxCount], gv[kMaxCount], gw[kMaxCount];
  bernstein_with_derivative(nx - 1, u[0], binom1_[0].data(), bu, gu);
  bernstein_with_derivative(ny - 1, u[1], binom1_[1].data(), bv, gv);
  bernstein_with_derivative(nz - 1, u[2], binom1_[2].data(), bw, gw);
  Vec3 du0{0, 0, 0}, du1{0, 0, 0}, du2{0, 0, 0};
  for (int k = 0; k < nz; ++k) {
    // Sums over j of B_j s0, B'_j s0 and B_j s1 (s0, s1: sums over i of B_i d, B'_i d).
    double a0 = 0, a1 = 0, a2 = 0, b0 = 0, b1 = 0, b2 = 0, c0 = 0, c1 = 0, c2 = 0;
    for (int j = 0; j < ny; ++j, p += nx) {
      if (!row_moved_[k * ny + j]) continue;
      double s0 = 0, s1 = 0, s2 = 0, g0 = 0, g1 = 0, g2 = 0;
      for (int i = 0; i < nx; ++i) {
        const double x = p[i][0], y = p[i][1], z = p[i][2];
        s0 += bu[i] * x;
        s1 += bu[i] * y;
        s2 += bu[i] * z;
        g0 += gu[i] * x;
        g1 += gu[i] * y;
        g2 += gu[i] * z;
      }
      a0 += bv[j] * s0;
      a1 += bv[j] * s1;
      a2 += bv[j] * s2;
      b0 += gv[j] * s0;
      b1 += gv[j] * s1;
      b2 += gv[j] * s2;
      c0 += bv[j] * g0;
      c1 += bv[j] * g1;
      c2 += bv[j] * g2;
    }
    d[0] += bw[k] * a0;
    d[1] += bw[k] * a1;
    d[2] += bw[k] * a2;
    du0[0] += bw[k] * c0;
    du0[1] += bw[k] * c1;
    du0[2] += bw[k] * c2;
    du1[0] += bw[k] * b0;
    du1[1] += bw[k] * b1;
    du1[2] += bw[k] * b2;
    du2[0] += gw[k] * a0;
    du2[1] += gw[k] * a1;
    du2[2] += gw[k] * a2;
  }
  (*du)[0] = du0;
  (*du)[1] = du1;
  (*du)[2] = du2;
}

Vec3 FfdLattice::map(const Vec3& x) const {
  if (moved_ == 0 || !inside_box(x)) return x;
  Vec3 d;
  eval(to_param(x), d, nullptr);
  return {x[0] + d[0], x[1] + d[1], x[2] + d[2]};
}

std::array<double, 9> FfdLattice::jacobian(const Vec3& x) const {
  std::array<double, 9> j{1, 0, 0, 0, 1, 0, 0, 0, 1};
  if (moved_ == 0 || !inside_box(x)) return j;
  Vec3 d;
  std::array<Vec3, 3> du;
  eval(to_param(x), d, &du);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) j[r * 3 + c] += du[c][r] / size_[c];
  return j;
}

// ---- inverse ----

bool FfdLattice::newton(const Vec3& y, Vec3& x, double tol, int& iterations, double& residual) const {
  constexpr int kMaxIterations = 40;
  constexpr int kMaxHalvings = 30;
  constexpr int kMaxSlowSteps = 5;  // consecutive steps cutting the residual by < 10%
  Vec3 d;
  std::array<Vec3, 3> du;
  eval(to_param(x), d, &du);
  Vec3 r{x[0] + d[0] - y[0], x[1] + d[1] - y[1], x[2] + d[2] - y[2]};
  double f = norm(r);
  int slow = 0;
  for (int it = 0; it < kMaxIterations && f > tol; ++it) {
    std::array<double, 9> jac;
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) jac[a * 3 + c] = (a == c) + du[c][a] / size_[c];
    Vec3 step;
    if (!solve3(jac, {-r[0], -r[1], -r[2]}, step)) break;
    ++iterations;
    bool accepted = false;
    double t = 1.0;
    for (int h = 0; h < kMaxHalvings; ++h, t *= 0.5) {
      Vec3 xn;
      for (int a = 0; a < 3; ++a)
        xn[a] = std::min(box_max_[a], std::max(box_min_[a], x[a] + t * step[a]));
      Vec3 dn;
      std::array<Vec3, 3> dun;
      eval(to_param(xn), dn, &dun);
      const Vec3 rn{xn[0] + dn[0] - y[0], xn[1] + dn[1] - y[1], xn[2] + dn[2] - y[2]};
      const double fn = norm(rn);
      if (fn < (1.0 - 1e-4 * t) * f) {
        slow = fn > 0.9 * f ? slow + 1 : 0;
        x = xn;
        du = dun;
        r = rn;
        f = fn;
        accepted = true;
        break;
      }
    }
    if (!accepted || slow >= kMaxSlowSteps) break;
  }
  residual = f;
  return f <= tol;
}

bool FfdLattice::inverse(const Vec3& y, Vec3& x, double tol, int* iterations) const {
  if (!(tol > 0) || !std::isfinite(tol)) throw UsageError("inverse tolerance must be a positive number");
  int iters = 0;
  auto finish = [&](bool ok) {
    if (iterations) *iterations = iters;
    return ok;
  };
  if (!std::isfinite(y[0]) || !std::isfinite(y[1]) || !std::isfinite(y[2])) {
    x = y;
    return finish(false);
  }
  const bool y_inside = inside_box(y);
  if (moved_ == 0) {
    x = y;
    return finish(true);
  }
  // The box's image lies in the control points' convex hull: beyond its bounds no point
  // of the box maps to Y, so Y is its own preimage when outside the box, none otherwise.
  for (int a = 0; a < 3; ++a)
    if (!(y[a] >= hull_lo_[a] && y[a] <= hull_hi_[a])) {
      x = y;
      return finish(!y_inside);
    }
  Vec3 best = y;
  double best_residual = std::numeric_limits<double>::infinity();
  // Start 1: x0 = Y - d(Y), Y clamped into the box (one fixed-point step of x = Y - d(x)).
  {
    Vec3 yc, d;
    for (int a = 0; a < 3; ++a) yc[a] = std::min(box_max_[a], std::max(box_min_[a], y[a]));
    eval(to_param(yc), d, nullptr);
    Vec3 x0;
    for (int a = 0; a < 3; ++a) x0[a] = std::min(box_max_[a], std::max(box_min_[a], y[a] - d[a]));
    double res;
    if (newton(y, x0, tol, iters, res)) {
      x = x0;
      return finish(true);
    }
    if (res < best_residual) best_residual = res, best = x0;
  }
  // Start 2: the rest position of the control point whose deformed position is nearest Y.
  {
    int bi = 0, bj = 0, bk = 0;
    double bd = std::numeric_limits<double>::infinity();
    for (int k = 0; k < counts_[2]; ++k)
      for (int j = 0; j < counts_[1]; ++j)
        for (int i = 0; i < counts_[0]; ++i) {
          const Vec3 r = rest_point(i, j, k);
          const Vec3& d = disp_[index(i, j, k)];
          const Vec3 e{r[0] + d[0] - y[0], r[1] + d[1] - y[1], r[2] + d[2] - y[2]};
          const double dist = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
          if (dist < bd) bd = dist, bi = i, bj = j, bk = k;
        }
    Vec3 x0 = rest_point(bi, bj, bk);
    double res;
    if (newton(y, x0, tol, iters, res)) {
      x = x0;
      return finish(true);
    }
    if (res < best_residual) best_residual = res, best = x0;
  }
  if (!y_inside) {
    x = y;
    return finish(true);
  }
  x = best;
  return finish(false);
}

// ---- folding ----

FfdLattice::FoldReport FfdLattice::check_folding() const {
  const int nx = counts_[0], ny = counts_[1], nz = counts_[2];
  const int l = nx - 1, m = ny - 1, n = nz - 1;
  FoldReport report;
  report.where = {box_min_[0] + 0.5 * size_[0], box_min_[1] + 0.5 * size_[1], box_min_[2] + 0.5 * size_[2]};
  report.control_point = {l / 2, m / 2, n / 2};
  report.min_det = 1.0;
  if (moved_ == 0) return report;

  // Columns of J = dmap/dx in Bernstein form: column a is deg_a * (forward difference of
  // the control net along a) / size_a, of one degree less along a.
  const Vec3 zero{0, 0, 0};
  Tensor<Vec3> du(l, ny, nz, zero), dv(nx, m, nz, zero), dw(nx, ny, n, zero);
  double max_u = 0, max_v = 0, max_w = 0;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        const Vec3 p = control_point(i, j, k);
        if (i < l) {
          const Vec3 q = control_point(i + 1, j, k);
          Vec3& e = du.v[du.at(i, j, k)];
          for (int c = 0; c < 3; ++c) e[c] = l * (q[c] - p[c]) / size_[0];
          max_u = std::max(max_u, norm(e));
        }
        if (j < m) {
          const Vec3 q = control_point(i, j + 1, k);
          Vec3& e = dv.v[dv.at(i, j, k)];
          for (int c = 0; c < 3; ++c) e[c] = m * (q[c] - p[c]) / size_[1];
          max_v = std::max(max_v, norm(e));
        }
        if (k < n) {
          const Vec3 q = control_point(i, j, k + 1);
          Vec3& e = dw.v[dw.at(i, j, k)];
          for (int c = 0; c < 3; ++c) e[c] = n * (q[c] - p[c]) / size_[2];
          max_w = std::max(max_w, norm(e));
        }
      }
  // |det J| <= scale everywhere; rounding in the coefficients is far below 1e-12 scale.
  const double scale = max_u * max_v * max_w;
  const auto scale_vec = [](Vec3& e, double f) {
    for (double& c : e) c *= f;
  };
  scale_by_binomials(du, scale_vec);
  scale_by_binomials(dv, scale_vec);
  scale_by_binomials(dw, scale_vec);

  // G = dv x dw (scaled form: plain convolution), degree (2l, 2m-1, 2n-1).
  Tensor<Vec3> g(2 * l + 1, 2 * m, 2 * n, zero);
  for (int i = 0; i < dv.n[0]; ++i)
    for (int j = 0; j < dv.n[1]; ++j)
      for (int k = 0; k < dv.n[2]; ++k) {
        const Vec3& a = dv.v[dv.at(i, j, k)];
        for (int i2 = 0; i2 < dw.n[0]; ++i2)
          for (int j2 = 0; j2 < dw.n[1]; ++j2) {
            Vec3* out = &g.v[g.at(i + i2, j + j2, k)];
            const Vec3* b = &dw.v[dw.at(i2, j2, 0)];
            for (int k2 = 0; k2 < dw.n[2]; ++k2) {
              out[k2][0] += a[1] * b[k2][2] - a[2] * b[k2][1];
              out[k2][1] += a[2] * b[k2][0] - a[0] * b[k2][2];
              out[k2][2] += a[0] * b[k2][1] - a[1] * b[k2][0];
            }
          }
      }
  // H = du . G, degree (3l-1, 3m-1, 3n-1); then back from the scaled form.
  Tensor<double> root(3 * l, 3 * m, 3 * n, 0.0);
  for (int i = 0; i < du.n[0]; ++i)
    for (int j = 0; j < du.n[1]; ++j)
      for (int k = 0; k < du.n[2]; ++k) {
        const Vec3& a = du.v[du.at(i, j, k)];
        for (int i2 = 0; i2 < g.n[0]; ++i2)
          for (int j2 = 0; j2 < g.n[1]; ++j2) {
            double* out = &root.v[root.at(i + i2, j + j2, k)];
            const Vec3* b = &g.v[g.at(i2, j2, 0)];
            for (int k2 = 0; k2 < g.n[2]; ++k2) out[k2] += a[0] * b[k2][0] + a[1] * b[k2][1] + a[2] * b[k2][2];
          }
      }
  scale_by_binomials(root, [](double& e, double f) { e /= f; });

  // Branch and bound over parameter boxes, smallest lower bound (min coefficient) first.
  // Corner coefficients are exact values of det J, so they give the best point found.
  const double margin = 1e-12 * scale;  // a coefficient above it is surely positive
  const double gap = 1e-3;              // wanted accuracy of min_det (det J is a volume ratio)
  const std::size_t work = root.v.size() * static_cast<std::size_t>(std::max({3 * l, 3 * m, 3 * n}));
  const int max_pieces = static_cast<int>(std::min<std::size_t>(4000, std::max<std::size_t>(8, 200000000 / work)));
  double best = std::numeric_limits<double>::infinity();
  Vec3 best_u{0.5, 0.5, 0.5};
  const auto consider = [&](const Tensor<double>& t, const Vec3& lo, const Vec3& hi) {
    double lower = std::numeric_limits<double>::infinity();
    for (double c : t.v) lower = std::min(lower, c);
    for (int corner = 0; corner < 8; ++corner) {
      const int ci = corner & 1 ? t.n[0] - 1 : 0, cj = corner & 2 ? t.n[1] - 1 : 0, ck = corner & 4 ? t.n[2] - 1 : 0;
      const double value = t.v[t.at(ci, cj, ck)];
      if (value < best) {
        best = value;
        best_u = {corner & 1 ? hi[0] : lo[0], corner & 2 ? hi[1] : lo[1], corner & 4 ? hi[2] : lo[2]};
      }
    }
    return lower;
  };
  std::priority_queue<Piece, std::vector<Piece>, std::greater<Piece>> queue;
  queue.push({{0, 0, 0}, {1, 1, 1}, consider(root, {0, 0, 0}, {1, 1, 1})});
  const int degree[3] = {3 * l - 1, 3 * m - 1, 3 * n - 1};
  for (int pieces = 0; pieces < max_pieces; ++pieces) {
    const Piece top = queue.top();
    if ((top.lower > margin || best <= 0) && best - top.lower <= gap) break;
    queue.pop();
    Tensor<double> t = root;
    for (int a = 0; a < 3; ++a) restrict_axis(t, a, top.lo[a], top.hi[a]);
    int axis = 0;
    for (int a = 1; a < 3; ++a)
      if ((top.hi[a] - top.lo[a]) * degree[a] > (top.hi[axis] - top.lo[axis]) * degree[axis]) axis = a;
    Tensor<double> right = t;
    for_each_line(t, axis, [](double* c, int d, std::size_t s) { left_piece(c, d, s, 0.5); });
    for_each_line(right, axis, [](double* c, int d, std::size_t s) { right_piece(c, d, s, 0.5); });
    const double mid = 0.5 * (top.lo[axis] + top.hi[axis]);
    Piece a = top, b = top;
    a.hi[axis] = mid;
    b.lo[axis] = mid;
    a.lower = consider(t, a.lo, a.hi);
    b.lower = consider(right, b.lo, b.hi);
    queue.push(a);
    queue.push(b);
  }
  report.folds = !(queue.top().lower > margin);
  for (int a = 0; a < 3; ++a) {
    report.where[a] = box_min_[a] + best_u[a] * size_[a];
    report.control_point[a] = static_cast<int>(std::lround(best_u[a] * (counts_[a] - 1)));
  }
  report.min_det = best;
  return report;
}

// ---- parsers ----

namespace {

std::string trim(const std::string& s) {
  const char* space = " \t\r\n";
  const auto first = s.find_first_not_of(space);
  if (first == std::string::npos) return "";
  return s.substr(first, s.find_last_not_of(space) - first + 1);
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const auto end = s.find(sep, start);
    out.push_back(trim(s.substr(start, end == std::string::npos ? std::string::npos : end - start)));
    if (end == std::string::npos) return out;
    start = end + 1;
  }
}

long parse_integer(const std::string& field, const std::string& what) {
  if (field.empty()) throw UsageError(what + " is empty; expected an integer");
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(field.c_str(), &end, 10);
  if (end != field.c_str() + field.size() || errno == ERANGE)
    throw UsageError(what + " '" + field + "' is not an integer");
  return v;
}

}  // namespace

std::array<int, 3> parse_lattice_counts(const std::string& text) {
  const auto fields = split(text, ',');
  if (fields.size() != 3)
    throw UsageError("lattice wants three control-point counts L,M,N (e.g. 4,4,3), got '" + text + "'");
  const char* name[3] = {"L", "M", "N"};
  std::array<int, 3> counts{};
  for (int a = 0; a < 3; ++a) {
    const long v = parse_integer(fields[a], std::string("lattice count ") + name[a]);
    if (v < 2 || v > FfdLattice::kMaxCount)
      throw UsageError(std::string("lattice count ") + name[a] + " is " + fields[a] + "; it must be 2.." +
                       std::to_string(FfdLattice::kMaxCount) + " control points (degree + 1)");
    counts[a] = static_cast<int>(v);
  }
  return counts;
}

void parse_box(const std::string& text, Vec3& lo, Vec3& hi) {
  const auto fields = split(text, ',');
  if (fields.size() != 6)
    throw UsageError("box wants six numbers XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX, got " + std::to_string(fields.size()) +
                     " in '" + text + "'");
  const char* name[6] = {"XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"};
  double v[6];
  for (int f = 0; f < 6; ++f) v[f] = parse_number(fields[f], std::string("box ") + name[f]);
  for (int a = 0; a < 3; ++a)
    if (!(v[a] < v[a + 3]))
      throw UsageError(std::string("box ") + name[a + 3] + " (" + fields[a + 3] + ") must be greater than " +
                       name[a] + " (" + fields[a] + ")");
  lo = {v[0], v[1], v[2]};
  hi = {v[3], v[4], v[5]};
}

void apply_move(FfdLattice& lattice, const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || text.find('=', eq + 1) != std::string::npos)
    throw UsageError("move '" + trim(text) + "' must have the form I,J,K=DX,DY,DZ (one '=')");
  const auto index_fields = split(text.substr(0, eq), ',');
  const auto value_fields = split(text.substr(eq + 1), ',');
  if (index_fields.size() != 3)
    throw UsageError("move '" + trim(text) + "' needs three indices I,J,K before '=', got " +
                     std::to_string(index_fields.size()));
  if (value_fields.size() != 3)
    throw UsageError("move '" + trim(text) + "' needs three displacements DX,DY,DZ after '=', got " +
                     std::to_string(value_fields.size()));
  const char* index_name[3] = {"I", "J", "K"};
  const char* value_name[3] = {"DX", "DY", "DZ"};
  const auto counts = lattice.counts();
  int first[3], last[3];
  for (int a = 0; a < 3; ++a) {
    if (index_fields[a] == "*") {
      first[a] = 0;
      last[a] = counts[a] - 1;
      continue;
    }
    const long v = parse_integer(index_fields[a], std::string("move index ") + index_name[a]);
    if (v < 0 || v >= counts[a])
      throw UsageError(std::string("move index ") + index_name[a] + " = " + index_fields[a] +
                       " is out of range 0.." + std::to_string(counts[a] - 1) + " (or '*')");
    first[a] = last[a] = static_cast<int>(v);
  }
  Vec3 d;
  for (int a = 0; a < 3; ++a) d[a] = parse_number(value_fields[a], std::string("move ") + value_name[a]);
  for (int k = first[2]; k <= last[2]; ++k)
    for (int j = first[1]; j <= last[1]; ++j)
      for (int i = first[0]; i <= last[0]; ++i) lattice.move(i, j, k, d);
}

void apply_moves_file(FfdLattice& lattice, const std::string& text, const std::string& name) {
  FfdLattice result = lattice;
  std::size_t start = 0;
  for (int line = 1; start <= text.size(); ++line) {
    auto end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string content = text.substr(start, end - start);
    start = end + 1;
    const auto hash = content.find('#');
    if (hash != std::string::npos) content.resize(hash);
    content = trim(content);
    if (content.empty()) continue;
    try {
      apply_move(result, content);
    } catch (const UsageError& e) {
      throw BadInputError(name + ":" + std::to_string(line) + ": " + e.what());
    }
  }
  lattice = std::move(result);
}

}  // namespace lm
