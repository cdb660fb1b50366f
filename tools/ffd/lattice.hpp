// lattice.hpp — Sederberg–Parry free-form deformation (FFD): a trivariate Bernstein
// lattice of control points over an axis-aligned box. Moving control points deforms
// the inside of the box; points outside the box do not move. ffd maps STL vertices
// forward (map) and resamples a distance field through the inverse (inverse). Plain
// doubles, no OpenVDB; every const member is reentrant (no caches), so threads may
// share one lattice once it is built.
//
// Definitions:
//  - Counts (L, M, N) are the NUMBERS OF CONTROL POINTS per axis (--lattice 4,4,3),
//    each >= 2; the Bernstein degrees are (L-1, M-1, N-1).
//  - Control point (i, j, k), 0-based, rests at box_min + (i/(L-1), j/(M-1), k/(N-1))
//    * (box_max - box_min) and is that rest position plus its displacement.
//  - Inside the closed box, with u = (x - box_min) / (box_max - box_min) per axis,
//    map(x) = sum_ijk B_i(u) B_j(v) B_k(w) P_ijk = x + sum_ijk B_i B_j B_k d_ijk,
//    B the Bernstein bases. Outside the box map(x) = x. If boundary control points
//    moved, the map is discontinuous across the box boundary (that is the user's choice).
#pragma once

#include <array>
#include <string>
#include <vector>

namespace lm {

using Vec3 = std::array<double, 3>;  // same alias as other levelmesh headers declare

class FfdLattice {
 public:
  static constexpr int kMaxCount = 32;  // control points per axis, at most

  // Rest lattice, no displacement. UsageError when a count is < 2 or > kMaxCount, or the
  // box is non-finite, empty or inverted on some axis (needs box_min < box_max).
  FfdLattice(std::array<int, 3> counts, Vec3 box_min, Vec3 box_max);

  // Adds DISPLACEMENT (world units) to control point (I,J,K). UsageError when an index is
  // out of range or a component is not finite. O(1), or O(control points) when the
  // point was on the bounds of the control points (they are found again).
  void move(int i, int j, int k, const Vec3& displacement);
  // Current displacement of (I,J,K); UsageError when out of range.
  const Vec3& displacement(int i, int j, int k) const;
  // True when every displacement is exactly zero (map is then the identity).
  bool identity() const { return moved_ == 0; }

  // Forward deformation: the formula above inside the closed box, X itself outside.
  Vec3 map(const Vec3& x) const;
  // d map / d x at X, row-major (row = output component); the identity outside the box.
  std::array<double, 9> jacobian(const Vec3& x) const;

  // Folding check: whether det(jacobian) > 0 at every point of the closed box.
  //  - folds == false is a guarantee: det J is a trivariate polynomial of degree
  //    (3L-4, 3M-4, 3N-4); its exact Bernstein coefficients are formed from the control
  //    net differences, and all of them (on every piece after subdivision) exceed a
  //    rounding margin, so by the convex-hull property det J > 0 everywhere.
  //  - folds == true means a point with det J <= 0 was found (min_det <= 0), or
  //    positivity could not be proven within the work budget (conservative).
  //  - Branch and bound (smallest lower bound first) also locates the minimum:
  //    WHERE (world, in the box) is the point with the smallest det J found, MIN_DET
  //    its value (within 1e-3 of the true minimum unless the budget ran out; det J is
  //    a volume ratio, 1 where nothing is deformed), and
  //    CONTROL_POINT the control point whose rest position is nearest to WHERE.
  //  - Cost grows as (L M N)^2: milliseconds for 4x4x4, about 0.05 s for 10x10x10,
  //    0.5 s for 16x16x16 (a bounded number of subdivisions, fewer for large lattices).
  struct FoldReport {
    bool folds = false;                     // see above
    std::array<int, 3> control_point{};     // nearest control point (rest) to WHERE
    Vec3 where{};                           // where det J is smallest (world)
    double min_det = 1.0;                   // det J at WHERE
  };
  FoldReport check_folding() const;

  // Inverse: finds X with |map(X) - Y| <= TOL (world units, TOL > 0, else UsageError).
  //  - A preimage inside the box is preferred; when Y lies outside the box and no
  //    point of the box maps to it, X = Y (the map is the identity there): true.
  //  - Projected damped Newton inside the box from X0 = Y - d(Y) (Y clamped to the
  //    box), then from the rest position of the control point whose deformed
  //    position is nearest to Y.
  //  - Returns false when no preimage was found: Y inside the box but in a gap left by
  //    inward-moved boundary control points (no preimage exists), or no convergence
  //    (near folds), or Y not finite. X is then the best estimate (smallest residual).
  //  - With folds a point may have several preimages; one of them is returned.
  //  - ITERATIONS (optional) receives the number of Newton steps taken in total.
  bool inverse(const Vec3& y, Vec3& x, double tol, int* iterations = nullptr) const;

  // Bounding box of the deformed box (of its control points and the box itself):
  // map() moves no point outside it, and inverse() of a point outside it is the point.
  void deformed_bounds(Vec3& lo, Vec3& hi) const;

  std::array<int, 3> counts() const { return counts_; }
  Vec3 box_min() const { return box_min_; }
  Vec3 box_max() const { return box_max_; }
  // Rest position of (I,J,K) plus its displacement; UsageError when out of range.
  Vec3 control_point(int i, int j, int k) const;

 private:
  int index(int i, int j, int k) const { return (k * counts_[1] + j) * counts_[0] + i; }
  void check_index(int i, int j, int k) const;
  Vec3 rest_point(int i, int j, int k) const;
  // hull_lo_, hull_hi_ from all control points.
  void recompute_bounds();
  // Displacement D at box parameters U (in [0,1]^3); with DU (3 columns of dD/du_a,
  // as DU[a][c]) when DU is not null.
  void eval(const Vec3& u, Vec3& d, std::array<Vec3, 3>* du) const;
  // Box parameters of world point X, clamped into [0,1]^3.
  Vec3 to_param(const Vec3& x) const;
  bool inside_box(const Vec3& x) const;
  // One projected damped Newton run from X (in the box); true on convergence.
  bool newton(const Vec3& y, Vec3& x, double tol, int& iterations, double& residual) const;

  std::array<int, 3> counts_;
  Vec3 box_min_, box_max_, size_;
  std::vector<Vec3> disp_;                  // displacement per control point, index()
  int moved_ = 0;                           // control points with a nonzero displacement
  std::vector<char> row_moved_;             // per (j,k) row along i: any nonzero? (eval skips)
  Vec3 hull_lo_, hull_hi_;                  // bounds of the control points
  std::array<std::vector<double>, 3> binom_;   // C(deg, i) per axis
  std::array<std::vector<double>, 3> binom1_;  // C(deg - 1, i) per axis
};

// Parsers: UsageError with a one-line message naming the bad field; the caller prefixes
// the source (option or file). Numbers: the whole field must parse; NaN/inf refused.

// "L,M,N": control-point counts per axis (each an integer >= 2), e.g. "4,4,3".
std::array<int, 3> parse_lattice_counts(const std::string& text);
// "XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX": six finite numbers, min < max on every axis.
void parse_box(const std::string& text, Vec3& lo, Vec3& hi);
// "I,J,K=DX,DY,DZ": adds (DX,DY,DZ) to control point (I,J,K) of LATTICE; an index may
// be '*' (every index on that axis, e.g. "*,*,3=0,0,-0.2" moves the top layer of a
// 4-high lattice). Spaces around fields are allowed. Nothing moves on error.
void apply_move(FfdLattice& lattice, const std::string& text);
// Applies a moves file's TEXT (already read; NAME for messages): one apply_move() line
// each; '#' starts a comment; blank lines are skipped. BadInputError "NAME:LINE: message"
// on a bad line; LATTICE is then unchanged (all or nothing).
void apply_moves_file(FfdLattice& lattice, const std::string& text, const std::string& name);

}  // namespace lm
