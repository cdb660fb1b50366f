// Tests for tools/ffd/lattice: identity, linear precision, one control point's
// influence against an independent Bernstein evaluation (recursive definition),
// Jacobian against finite differences, inverse round trips, the folding check
// against dense sampling, and the command-line / moves-file parsers.
#include "tools/ffd/lattice.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "libcommon/errors.hpp"

namespace lm {
namespace {

// Bernstein B^n_i(t) by the recursion B^n_i = (1-t) B^(n-1)_i + t B^(n-1)_(i-1).
double bernstein_ref(int n, int i, double t) {
  if (i < 0 || i > n) return 0.0;
  if (n == 0) return 1.0;
  return (1 - t) * bernstein_ref(n - 1, i, t) + t * bernstein_ref(n - 1, i - 1, t);
}

double det3(const std::array<double, 9>& a) {
  return a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6]) +
         a[2] * (a[3] * a[7] - a[4] * a[6]);
}

double dist(const Vec3& a, const Vec3& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

Vec3 random_in(std::mt19937& rng, const Vec3& lo, const Vec3& hi) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  return {lo[0] + u(rng) * (hi[0] - lo[0]), lo[1] + u(rng) * (hi[1] - lo[1]), lo[2] + u(rng) * (hi[2] - lo[2])};
}

// A 4x4x3 lattice over [0,2]x[-1,1]x[0.5,1.5] with several interior and boundary moves,
// small enough not to fold.
FfdLattice moderate_lattice() {
  FfdLattice lat({4, 4, 3}, {0, -1, 0.5}, {2, 1, 1.5});
  lat.move(1, 1, 1, {0.15, -0.1, 0.05});
  lat.move(2, 1, 1, {-0.1, 0.12, 0.08});
  lat.move(1, 2, 1, {0.05, 0.1, -0.1});
  lat.move(2, 2, 2, {0.1, 0.05, -0.08});
  lat.move(0, 3, 0, {-0.05, 0.05, 0.02});
  return lat;
}

TEST(FfdLattice, IdentityMapsAndInvertsEveryPointToItself) {
  FfdLattice lat({4, 3, 5}, {-1, 0, 2}, {1, 3, 4});
  EXPECT_TRUE(lat.identity());
  std::mt19937 rng(1);
  for (int n = 0; n < 500; ++n) {
    const Vec3 x = random_in(rng, {-3, -2, 0}, {3, 5, 6});  // inside and outside
    const Vec3 y = lat.map(x);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(y[a], x[a], 1e-12);
    Vec3 back;
    ASSERT_TRUE(lat.inverse(x, back, 1e-12));
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(back[a], x[a], 1e-12);
    const auto j = lat.jacobian(x);
    for (int e = 0; e < 9; ++e) EXPECT_NEAR(j[e], e % 4 == 0 ? 1.0 : 0.0, 1e-12);
  }
  // A move and its opposite: identity again.
  lat.move(1, 1, 1, {0.25, 0, 0});
  EXPECT_FALSE(lat.identity());
  lat.move(1, 1, 1, {-0.25, 0, 0});
  EXPECT_TRUE(lat.identity());
}

TEST(FfdLattice, UniformTranslationMovesTheInsideRigidly) {
  FfdLattice lat({3, 4, 5}, {0, 0, 0}, {1, 2, 3});
  const Vec3 d{0.3, -0.2, 0.7};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 5; ++k) lat.move(i, j, k, d);
  std::mt19937 rng(2);
  for (int n = 0; n < 500; ++n) {
    const Vec3 x = random_in(rng, {0, 0, 0}, {1, 2, 3});
    const Vec3 y = lat.map(x);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(y[a], x[a] + d[a], 1e-12);
  }
  const Vec3 outside{1.5, 1, 1};
  EXPECT_EQ(lat.map(outside), outside);
}

TEST(FfdLattice, AffineControlNetGivesThatAffineMap) {
  const Vec3 lo{-1, 0, 1}, hi{1, 1, 3};
  FfdLattice lat({5, 3, 4}, lo, hi);
  const double a[9] = {1.1, 0.2, -0.1, 0.05, 0.9, 0.15, -0.2, 0.1, 1.3};
  const Vec3 b{0.1, -0.3, 0.2};
  const auto affine = [&](const Vec3& x) {
    Vec3 y;
    for (int r = 0; r < 3; ++r) y[r] = a[r * 3] * x[0] + a[r * 3 + 1] * x[1] + a[r * 3 + 2] * x[2] + b[r];
    return y;
  };
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 4; ++k) {
        const Vec3 rest = lat.control_point(i, j, k);
        const Vec3 target = affine(rest);
        lat.move(i, j, k, {target[0] - rest[0], target[1] - rest[1], target[2] - rest[2]});
      }
  std::mt19937 rng(3);
  for (int n = 0; n < 500; ++n) {
    const Vec3 x = random_in(rng, lo, hi);
    const Vec3 y = lat.map(x), e = affine(x);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(y[c], e[c], 1e-12);
    const auto j = lat.jacobian(x);
    for (int c = 0; c < 9; ++c) EXPECT_NEAR(j[c], a[c], 1e-12);
  }
  const auto report = lat.check_folding();
  EXPECT_FALSE(report.folds);
  const double det_a = det3({a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]});
  EXPECT_NEAR(report.min_det, det_a, 1e-9);
}

TEST(FfdLattice, OneControlPointMovesByItsBasisWeight) {
  const Vec3 lo{0, -1, 2}, hi{3, 1, 3};
  FfdLattice lat({4, 3, 5}, lo, hi);
  const Vec3 d{0.4, -0.3, 0.25};
  lat.move(2, 1, 3, d);
  EXPECT_EQ(lat.displacement(2, 1, 3), d);
  EXPECT_EQ(lat.displacement(1, 1, 3), (Vec3{0, 0, 0}));
  const Vec3 cp = lat.control_point(2, 1, 3);
  EXPECT_NEAR(cp[0], 2.0 + d[0], 1e-15);
  EXPECT_NEAR(cp[1], 0.0 + d[1], 1e-15);
  EXPECT_NEAR(cp[2], 2.75 + d[2], 1e-15);
  std::mt19937 rng(4);
  for (int n = 0; n < 500; ++n) {
    const Vec3 x = random_in(rng, lo, hi);
    const double u = (x[0] - lo[0]) / 3, v = (x[1] - lo[1]) / 2, w = (x[2] - lo[2]) / 1;
    const double weight = bernstein_ref(3, 2, u) * bernstein_ref(2, 1, v) * bernstein_ref(4, 3, w);
    const Vec3 y = lat.map(x);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(y[a] - x[a], weight * d[a], 1e-13);
  }
}

TEST(FfdLattice, JacobianMatchesCentralDifferences) {
  const FfdLattice lat = moderate_lattice();
  std::mt19937 rng(5);
  const double h = 1e-5;
  for (int n = 0; n < 200; ++n) {
    const Vec3 x = random_in(rng, {0.01, -0.99, 0.51}, {1.99, 0.99, 1.49});
    const auto j = lat.jacobian(x);
    double jmax = 0;
    for (double e : j) jmax = std::max(jmax, std::fabs(e));
    for (int c = 0; c < 3; ++c) {
      Vec3 xp = x, xm = x;
      xp[c] += h;
      xm[c] -= h;
      const Vec3 yp = lat.map(xp), ym = lat.map(xm);
      for (int r = 0; r < 3; ++r) EXPECT_NEAR((yp[r] - ym[r]) / (2 * h), j[r * 3 + c], 1e-6 * jmax);
    }
  }
  EXPECT_EQ(lat.jacobian({5, 5, 5}), (std::array<double, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1}));
}

TEST(FfdLattice, InverseUndoesTheMap) {
  const FfdLattice lat = moderate_lattice();
  ASSERT_FALSE(lat.check_folding().folds);
  std::mt19937 rng(6);
  int worst = 0;
  for (int n = 0; n < 5000; ++n) {
    const Vec3 x = random_in(rng, lat.box_min(), lat.box_max());
    const Vec3 y = lat.map(x);
    Vec3 back;
    int iterations = -1;
    ASSERT_TRUE(lat.inverse(y, back, 1e-12, &iterations)) << "at " << x[0] << "," << x[1] << "," << x[2];
    EXPECT_LE(dist(back, x), 1e-9);
    EXPECT_LE(dist(lat.map(back), y), 1e-12);
    worst = std::max(worst, iterations);
  }
  EXPECT_LT(worst, 20);
  // Outside the box (and outside the deformed box): the point itself.
  Vec3 lo, hi;
  lat.deformed_bounds(lo, hi);
  for (const Vec3& y : {Vec3{-1, 0, 1}, Vec3{3, 3, 3}, Vec3{hi[0] + 0.1, 0, 1}}) {
    Vec3 back;
    ASSERT_TRUE(lat.inverse(y, back, 1e-12));
    EXPECT_EQ(back, y);
  }
}

TEST(FfdLattice, InverseFindsPreimagesOfPointsPushedOutOfTheBox) {
  // The top layer bulges up by 0.3: points above the box are images of points inside.
  FfdLattice lat({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  lat.move(1, 1, 2, {0, 0, 0.3});
  Vec3 lo, hi;
  lat.deformed_bounds(lo, hi);
  EXPECT_DOUBLE_EQ(hi[2], 1.3);
  EXPECT_DOUBLE_EQ(lo[2], 0.0);
  const Vec3 top = lat.map({0.5, 0.5, 1.0});
  EXPECT_NEAR(top[2], 1.0 + 0.3 * 0.25, 1e-12);  // B_1(1/2)^2 B_2(1) = 1/4
  const Vec3 y{0.5, 0.5, 1.05};  // above the box, below the bulge
  Vec3 x;
  ASSERT_TRUE(lat.inverse(y, x, 1e-12));
  EXPECT_LE(x[2], 1.0);
  EXPECT_LE(dist(lat.map(x), y), 1e-12);
  // Above the box near its corner the bulge does not reach: the point is its own preimage.
  const Vec3 z{0.02, 0.02, 1.05};
  ASSERT_TRUE(lat.inverse(z, x, 1e-12));
  EXPECT_EQ(x, z);
  // Moving the point back shrinks the deformed bounds to the box again.
  lat.move(1, 1, 2, {0, 0, -0.3});
  lat.deformed_bounds(lo, hi);
  EXPECT_EQ(lo, lat.box_min());
  EXPECT_EQ(hi, lat.box_max());
}

TEST(FfdLattice, InverseReportsTheGapLeftByAnInwardBoundary) {
  // The top layer moves down by 0.2: nothing maps into z in (0.8, 1] of the box.
  FfdLattice lat({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  apply_move(lat, "*,*,2=0,0,-0.2");
  Vec3 x;
  EXPECT_FALSE(lat.inverse({0.5, 0.5, 0.9}, x, 1e-12));
  ASSERT_TRUE(lat.inverse({0.5, 0.5, 0.7}, x, 1e-12));
  EXPECT_LE(dist(lat.map(x), {0.5, 0.5, 0.7}), 1e-12);
  ASSERT_TRUE(lat.inverse({0.5, 0.5, 1.1}, x, 1e-12));  // outside: itself
  EXPECT_EQ(x, (Vec3{0.5, 0.5, 1.1}));
}

TEST(FfdLattice, MoveOfOneAndAHalfBoxWidthsDoesNotFoldAQuadraticLattice) {
  // 3x3x3: moving the centre point by D in x gives dmap_x/dx = 1 + D B_1(v) B_1(w) B_1'(u),
  // smallest at u = 1, v = w = 1/2: 1 - D/2. D = 1.5 leaves 0.25 > 0: no fold.
  FfdLattice lat({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  lat.move(1, 1, 1, {1.5, 0, 0});
  const auto report = lat.check_folding();
  EXPECT_FALSE(report.folds);
  EXPECT_NEAR(report.min_det, 0.25, 1e-3);
  EXPECT_NEAR(det3(lat.jacobian({1, 0.5, 0.5})), 0.25, 1e-12);
}

TEST(FfdLattice, InteriorPointPushedPastItsNeighbourFolds) {
  // As above with D = 2.5 box widths: dmap_x/dx = -0.25 at u = 1, v = w = 1/2.
  FfdLattice lat({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  lat.move(1, 1, 1, {2.5, 0, 0});
  const auto report = lat.check_folding();
  EXPECT_TRUE(report.folds);
  EXPECT_LE(report.min_det, 0.0);
  for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(report.control_point[a] - 1), 1) << "axis " << a;
  // WHERE is in the box and the determinant there really is the reported one.
  for (int a = 0; a < 3; ++a) {
    EXPECT_GE(report.where[a], 0.0);
    EXPECT_LE(report.where[a], 1.0);
  }
  EXPECT_NEAR(det3(lat.jacobian(report.where)), report.min_det, 1e-9);
  // The reported minimum is no larger than any sampled value (within the 1e-3 accuracy).
  double sampled = 1e300;
  for (int i = 0; i <= 20; ++i)
    for (int j = 0; j <= 20; ++j)
      for (int k = 0; k <= 20; ++k) sampled = std::min(sampled, det3(lat.jacobian({i / 20.0, j / 20.0, k / 20.0})));
  EXPECT_LE(report.min_det, sampled + 1e-3 * 27);
  EXPECT_NEAR(report.min_det, -0.25, 1e-2);
}

TEST(FfdLattice, TrilinearLatticeFoldsWhenACornerCrossesTheBox) {
  // 2x2x2 (trilinear) over [0,2]^3: corner (1,1,1) pulled to (c,c,c). At that corner
  // det J = det of the edge vectors to its neighbours / 8, positive while the corner
  // stays beyond their plane x+y+z = 4 (c > 4/3); c = 1 gives exactly -1/2.
  FfdLattice lat({2, 2, 2}, {0, 0, 0}, {2, 2, 2});
  lat.move(1, 1, 1, {-0.5, -0.5, -0.5});  // c = 1.5
  auto report = lat.check_folding();
  EXPECT_FALSE(report.folds);
  EXPECT_GT(report.min_det, 0.0);
  lat.move(1, 1, 1, {-0.5, -0.5, -0.5});  // c = 1
  report = lat.check_folding();
  EXPECT_TRUE(report.folds);
  EXPECT_LE(report.min_det, -0.5 + 1e-3);
  EXPECT_NEAR(det3(lat.jacobian({2, 2, 2})), -0.5, 1e-12);
  EXPECT_EQ(report.control_point, (std::array<int, 3>{1, 1, 1}));
  // The inverse of a folded map still terminates; what it returns maps onto Y.
  std::mt19937 rng(9);
  for (int n = 0; n < 200; ++n) {
    const Vec3 y = random_in(rng, {-1, -1, -1}, {3, 3, 3});
    Vec3 x;
    if (lat.inverse(y, x, 1e-10)) {
      EXPECT_LE(dist(lat.map(x), y), 1e-10);
    }
  }
}

TEST(FfdLattice, SmallMovesAndIdentityDoNotFold) {
  FfdLattice lat({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  auto report = lat.check_folding();
  EXPECT_FALSE(report.folds);
  EXPECT_DOUBLE_EQ(report.min_det, 1.0);
  lat.move(1, 1, 1, {0.1, 0, 0});
  report = lat.check_folding();
  EXPECT_FALSE(report.folds);
  EXPECT_GT(report.min_det, 0.0);
  EXPECT_NEAR(det3(lat.jacobian(report.where)), report.min_det, 1e-9);
}

TEST(FfdLattice, FoldingVerdictAgreesWithDenseSampling) {
  // Growing moves of one interior point: whenever a dense sample finds det <= 0 the
  // check must say "folds" (it is conservative); when it says "no fold", every sample
  // is positive; and small moves are proven fold-free.
  int folded = 0, clean = 0;
  for (int step = 0; step <= 30; ++step) {
    const double amount = 0.2 * step;  // folds from about 4.05 on
    FfdLattice lat({4, 4, 3}, {0, 0, 0}, {1, 1, 1});
    lat.move(1, 2, 1, {amount, -0.3 * amount, 0.2 * amount});
    lat.move(2, 1, 1, {-0.2 * amount, 0.1 * amount, 0});
    const auto report = lat.check_folding();
    double sampled = 1e300;
    for (int i = 0; i <= 16; ++i)
      for (int j = 0; j <= 16; ++j)
        for (int k = 0; k <= 16; ++k) sampled = std::min(sampled, det3(lat.jacobian({i / 16.0, j / 16.0, k / 16.0})));
    if (sampled <= 0) {
      EXPECT_TRUE(report.folds) << "amount " << amount;
    }
    if (!report.folds) {
      EXPECT_GT(sampled, 0.0) << "amount " << amount;
    }
    EXPECT_NEAR(det3(lat.jacobian(report.where)), report.min_det, 1e-9) << "amount " << amount;
    EXPECT_LE(report.min_det, sampled + 1e-3) << "amount " << amount;  // min_det is accurate
    if (amount <= 3.8) {
      EXPECT_FALSE(report.folds) << "amount " << amount;  // sampled minimum >= 0.05
    }
    (report.folds ? folded : clean)++;
  }
  EXPECT_GT(folded, 0);
  EXPECT_GT(clean, 0);
}

TEST(FfdLattice, FoldingCheckOfALargeLatticeIsQuick) {
  FfdLattice lat({10, 10, 10}, {0, 0, 0}, {1, 1, 1});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> small(-0.01, 0.01);
  for (int i = 1; i < 9; ++i)
    for (int j = 1; j < 9; ++j)
      for (int k = 1; k < 9; ++k) lat.move(i, j, k, {small(rng), small(rng), small(rng)});
  const auto start = std::chrono::steady_clock::now();
  const auto report = lat.check_folding();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_FALSE(report.folds);
  EXPECT_LT(seconds, 5.0);
}

TEST(FfdLattice, WildcardMovesAWholeLayer) {
  FfdLattice lat({3, 4, 4}, {0, 0, 0}, {1, 1, 1});
  apply_move(lat, "*,*,3=0,0,-0.2");
  apply_move(lat, " 1 , * , 0 = 0.1 , 0 , 0 ");
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) {
        Vec3 expect{0, 0, 0};
        if (k == 3) expect[2] = -0.2;
        if (k == 0 && i == 1) expect[0] = 0.1;
        EXPECT_EQ(lat.displacement(i, j, k), expect) << i << "," << j << "," << k;
      }
  // The top face of the box moves down rigidly.
  const Vec3 y = lat.map({0.3, 0.6, 1.0});
  EXPECT_NEAR(y[2], 0.8, 1e-12);
}

TEST(FfdLattice, ParsersAcceptGoodText) {
  EXPECT_EQ(parse_lattice_counts("4,4,3"), (std::array<int, 3>{4, 4, 3}));
  EXPECT_EQ(parse_lattice_counts(" 2, 10 ,32"), (std::array<int, 3>{2, 10, 32}));
  Vec3 lo, hi;
  parse_box("-1,0,2.5,1,1e1,3", lo, hi);
  EXPECT_EQ(lo, (Vec3{-1, 0, 2.5}));
  EXPECT_EQ(hi, (Vec3{1, 10, 3}));
  FfdLattice lat({3, 3, 3}, lo, hi);
  apply_move(lat, "2,0,1=0.5,-1e-2,0");
  EXPECT_EQ(lat.displacement(2, 0, 1), (Vec3{0.5, -0.01, 0}));
}

TEST(FfdLattice, ParsersRefuseBadText) {
  for (const char* text : {"4,4", "4,4,4,4", "4,1,3", "a,4,4", "4,4,", "4.5,4,4", "4,4,33", ""})
    EXPECT_THROW(parse_lattice_counts(text), UsageError) << text;
  Vec3 lo, hi;
  for (const char* text : {"0,0,0,1,1", "0,0,0,1,1,1,1", "1,0,0,0,1,1", "0,0,0,1,0,1", "0,0,nan,1,1,1",
                           "0,0,0,inf,1,1", "0,0,0,1,1,1x", "0,,0,1,1,1"})
    EXPECT_THROW(parse_box(text, lo, hi), UsageError) << text;
  FfdLattice lat({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  for (const char* text : {"3,0,0=0,0,0", "-1,0,0=0,0,0", "0,0,0 0,0,0", "0,0=0,0,0", "0,0,0=0,0",
                           "0,0,0=nan,0,0", "0,0,0=0,inf,0", "0,0,0=1,2,3=4", "x,0,0=0,0,0", "0,0,0=0,0,1q"})
    EXPECT_THROW(apply_move(lat, text), UsageError) << text;
  EXPECT_TRUE(lat.identity());
  try {
    apply_move(lat, "0,0,5=0,0,0");
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("index K"), std::string::npos) << e.what();
  }
  // Constructor and move() check their arguments too.
  EXPECT_THROW(FfdLattice({1, 3, 3}, {0, 0, 0}, {1, 1, 1}), UsageError);
  EXPECT_THROW(FfdLattice({3, 3, 3}, {0, 0, 0}, {1, 0, 1}), UsageError);
  EXPECT_THROW(FfdLattice({3, 3, 3}, {0, 0, 0}, {1, NAN, 1}), UsageError);
  EXPECT_THROW(FfdLattice({3, 3, 3}, {-1e308, 0, 0}, {1e308, 1, 1}), UsageError);
  EXPECT_THROW(FfdLattice({3, 33, 3}, {0, 0, 0}, {1, 1, 1}), UsageError);
  EXPECT_THROW(lat.move(0, 3, 0, {0, 0, 0}), UsageError);
  EXPECT_THROW(lat.move(0, 0, 0, {0, INFINITY, 0}), UsageError);
  EXPECT_THROW(lat.displacement(0, 0, -1), UsageError);
  Vec3 x;
  EXPECT_THROW(lat.inverse({0, 0, 0}, x, 0.0), UsageError);
}

TEST(FfdLattice, MovesFileSkipsCommentsAndNamesTheBadLine) {
  FfdLattice lat({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  const std::string good =
      "# trench study\n"
      "\n"
      "1,1,1=0,0,-0.1   # deepen the middle\n"
      "   \t\n"
      "*,*,2=0,0,0.05\r\n"
      "1,1,1=0,0,-0.1";
  apply_moves_file(lat, good, "moves.txt");
  EXPECT_NEAR(lat.displacement(1, 1, 1)[2], -0.2, 1e-15);
  EXPECT_NEAR(lat.displacement(0, 2, 2)[2], 0.05, 1e-15);
  EXPECT_NEAR(lat.displacement(0, 0, 0)[2], 0.0, 1e-15);

  FfdLattice other({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
  const std::string bad = "# header\n1,1,1=0,0,0.1\n1,1,7=0,0,0.1\n";
  try {
    apply_moves_file(other, bad, "name");
    FAIL() << "no error";
  } catch (const BadInputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("name:3: ", 0), 0u) << e.what();
  }
  EXPECT_TRUE(other.identity());  // all or nothing
  EXPECT_THROW(apply_moves_file(other, "1,1,1=0,0\n", "f"), BadInputError);
}

TEST(FfdLattice, InverseIsFast) {
  FfdLattice lat({4, 4, 4}, {0, 0, 0}, {1, 1, 1});
  lat.move(1, 1, 1, {0.1, 0.05, -0.05});
  lat.move(2, 2, 1, {-0.08, 0.1, 0.06});
  lat.move(1, 2, 2, {0.05, -0.1, 0.1});
  lat.move(2, 1, 2, {0.07, 0.03, -0.09});
  std::mt19937 rng(8);
  std::vector<Vec3> ys(100000);
  for (Vec3& y : ys) y = lat.map(random_in(rng, {0, 0, 0}, {1, 1, 1}));
  const auto start = std::chrono::steady_clock::now();
  int failures = 0;
  long total_iterations = 0;
  for (const Vec3& y : ys) {
    Vec3 x;
    int it = 0;
    failures += !lat.inverse(y, x, 1e-10, &it);
    total_iterations += it;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(failures, 0);
  EXPECT_LT(total_iterations, 10L * static_cast<long>(ys.size()));
  RecordProperty("inverse_us", std::to_string(seconds / ys.size() * 1e6));
  EXPECT_LT(seconds / ys.size(), 50e-6);  // generous: a few microseconds expected
}

}  // namespace
}  // namespace lm
