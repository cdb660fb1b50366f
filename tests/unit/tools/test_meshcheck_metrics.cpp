// Tests of meshcheck's quality metrics against ../shared/docs/METRICS.md: the
// numbers OpenFOAM v1912 checkMesh printed (§5.1, asserted to its 12 digits),
// the FLUENT reference values (§5.2, 6 digits), hand derivations (the sheared
// hex of §5.1, a non-orthogonality angle from the shear), the failure
// detectors (flipped faces, an open cell, an inverted tet) and independence
// from the thread count.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "formats/lmsh.hpp"
#include "tests/unit/tools/block_mesh.hpp"
#include "tools/meshcheck/metrics.hpp"

namespace lm {
namespace {

using V3 = std::array<double, 3>;
using test::block;
using test::finish;
using test::kInterior;
using test::kWall;

// Half a unit in the last of DIGITS significant digits of VALUE: how far the
// exact number can be from VALUE printed with DIGITS digits. 0 means "printed
// as 0", taken as exact up to rounding.
double printed(double value, int digits) {
  if (value == 0) return 1e-13;
  return 0.5 * std::pow(10.0, std::floor(std::log10(std::abs(value))) - (digits - 1));
}
// checkMesh prints 12 significant digits (§5.1).
double printed12(double value) { return printed(value, 12); }
// §5.2 gives 6 significant digits.
double printed6(double value) { return printed(value, 6); }

V3 shear(const V3& p, double t) { return {p[0] + t * p[2], p[1], p[2]}; }

// One tetrahedron A B C D, D on the side of A B C that sees it counter-clockwise.
Mesh tet(const V3& a, const V3& b, const V3& c, const V3& d) {
  Mesh m;
  m.nodes = {a, b, c, d};
  m.add_face({0, 2, 1}, 0, -1, kWall);
  m.add_face({0, 1, 3}, 0, -1, kWall);
  m.add_face({1, 2, 3}, 0, -1, kWall);
  m.add_face({2, 0, 3}, 0, -1, kWall);
  finish(m, {CellType::Tet});
  return m;
}

// The tet on the unit equilateral triangle in z = 0 with its apex H above the
// triangle's centroid (METRICS.md's "tet apex at h").
const double kS3 = std::sqrt(3.0);
Mesh apex_tet(double h) { return tet({0, 0, 0}, {1, 0, 0}, {0.5, kS3 / 2, 0}, {0.5, kS3 / 6, h}); }
Mesh regular_tet() { return apex_tet(std::sqrt(2.0 / 3.0)); }

Mesh prism(double h) {  // equilateral triangle of side 1, extruded by H
  Mesh m;
  m.nodes = {{0, 0, 0}, {1, 0, 0}, {0.5, kS3 / 2, 0}, {0, 0, h}, {1, 0, h}, {0.5, kS3 / 2, h}};
  m.add_face({0, 2, 1}, 0, -1, kWall);
  m.add_face({3, 4, 5}, 0, -1, kWall);
  m.add_face({0, 1, 4, 3}, 0, -1, kWall);
  m.add_face({1, 2, 5, 4}, 0, -1, kWall);
  m.add_face({2, 0, 3, 5}, 0, -1, kWall);
  finish(m, {CellType::Prism});
  return m;
}

Mesh square_pyramid(double h) {  // unit square base, apex H above its centre
  Mesh m;
  m.nodes = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, h}};
  m.add_face({0, 3, 2, 1}, 0, -1, kWall);
  m.add_face({0, 1, 4}, 0, -1, kWall);
  m.add_face({1, 2, 4}, 0, -1, kWall);
  m.add_face({2, 3, 4}, 0, -1, kWall);
  m.add_face({3, 0, 4}, 0, -1, kWall);
  finish(m, {CellType::Pyramid});
  return m;
}

template <class Values>
double max_of(const Values& v) { return *std::max_element(v.begin(), v.end()); }
template <class Values>
double min_of(const Values& v) { return *std::min_element(v.begin(), v.end()); }

TEST(MeshcheckMetrics, TestMeshesAreValid) {
  for (const Mesh& m : {block(1, 1, 1), block(3, 2, 2, [](const V3& p) { return shear(p, 0.5); }), regular_tet(),
                        prism(1), square_pyramid(0.5)})
    EXPECT_EQ(mesh_problem(m), "");
}

// METRICS.md §5.1 cube1 and §5.2 unit cube.
TEST(MeshcheckMetrics, UnitCube) {
  const Mesh m = block(1, 1, 1);
  const QualityMetrics q = compute_quality(m);
  ASSERT_EQ(q.volume.size(), 1u);
  ASSERT_EQ(q.skewness.size(), 6u);
  EXPECT_DOUBLE_EQ(q.volume[0], 1.0);
  for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(q.cell_centre[0][a], 0.5);
  for (std::size_t f = 0; f < 6; ++f) {
    EXPECT_DOUBLE_EQ(q.face_area[f], 1.0);
    EXPECT_DOUBLE_EQ(q.owner_pyramid_volume[f], 1.0 / 6.0);  // §5.1: each face pyramid = 1/6
    EXPECT_TRUE(std::isnan(q.neighbour_pyramid_volume[f]));
    EXPECT_EQ(q.skewness[f], 0.0);
    EXPECT_EQ(q.non_orthogonality_deg[f], 0.0);
    EXPECT_EQ(q.flatness[f], 1.0);
    EXPECT_EQ(q.volume_ratio[f], 1.0);
  }
  // No internal faces: checkMesh prints no non-orthogonality line.
  EXPECT_EQ(q.non_orthogonality.faces, 0u);
  EXPECT_TRUE(std::isnan(q.non_orthogonality.max_deg));
  EXPECT_EQ(q.pyramid_error_count, 0u);
  EXPECT_EQ(q.openness[0], 0.0);
  for (int a = 0; a < 3; ++a) EXPECT_EQ(q.boundary_openness[a], 0.0);
  EXPECT_DOUBLE_EQ(q.aspect_ratio[0], 1.0);
  EXPECT_DOUBLE_EQ(q.fluent_orthogonal_quality[0], 1.0);
  EXPECT_EQ(q.fluent_equiangle_skewness[0], 0.0);
  EXPECT_NEAR(q.fluent_aspect_ratio[0], std::sqrt(3.0), 1e-15);  // √3/2 ÷ ½
  EXPECT_TRUE(std::isnan(q.fluent_equivolume_skewness[0]));      // not a tet
}

TEST(MeshcheckMetrics, TwoHexesSideBySide) {
  const QualityMetrics q = compute_quality(block(2, 1, 1));
  ASSERT_EQ(q.volume.size(), 2u);
  EXPECT_DOUBLE_EQ(q.volume[0], 1.0);
  EXPECT_DOUBLE_EQ(q.volume[1], 1.0);
  EXPECT_DOUBLE_EQ(q.cell_centre[1][0], 1.5);
  EXPECT_EQ(q.non_orthogonality.faces, 1u);
  EXPECT_EQ(q.face_orthogonality[0], 1.0);  // face 0 is the internal one
  EXPECT_EQ(q.non_orthogonality.max_deg, 0.0);
  EXPECT_EQ(q.non_orthogonality.average_deg, 0.0);
  EXPECT_EQ(q.skewness[0], 0.0);
  EXPECT_DOUBLE_EQ(q.neighbour_pyramid_volume[0], 1.0 / 6.0);
  EXPECT_DOUBLE_EQ(q.volume_ratio[0], 1.0);
  EXPECT_DOUBLE_EQ(q.fluent_orthogonal_quality[0], 1.0);
  EXPECT_DOUBLE_EQ(q.fluent_orthogonal_quality[1], 1.0);

  // The second cell twice as long: volume ratio 1/2 on the shared face and in both cells.
  const QualityMetrics r =
      compute_quality(block(2, 1, 1, [](const V3& p) { return V3{p[0] < 1.5 ? p[0] : 3.0, p[1], p[2]}; }));
  EXPECT_DOUBLE_EQ(r.volume[1], 2.0);
  EXPECT_DOUBLE_EQ(r.volume_ratio[0], 0.5);
  EXPECT_DOUBLE_EQ(r.cell_volume_ratio[0], 0.5);
  EXPECT_DOUBLE_EQ(r.cell_volume_ratio[1], 0.5);
  EXPECT_DOUBLE_EQ(r.cell_centre[1][0], 2.0);
  EXPECT_EQ(r.non_orthogonality.max_deg, 0.0);
  // checkMesh aspect ratio of the 2x1x1 cell: M = (2, 4, 4).
  EXPECT_DOUBLE_EQ(r.aspect_ratio[1], 2.0);
}

// §5.1 shear2 (x' = x + 0.5 z, 2x1x1) and the same block sheared by other
// amounts: the cells are parallelepipeds whose centres stay on the x axis
// direction, d = (1, 0, 0), and the shared face's normal is ∝ (1, 0, -t), so
// the angle is atan(t).
TEST(MeshcheckMetrics, ShearGivesAnalyticNonOrthogonality) {
  const QualityMetrics half = compute_quality(block(2, 1, 1, [](const V3& p) { return shear(p, 0.5); }));
  ASSERT_EQ(half.non_orthogonality.faces, 1u);
  EXPECT_NEAR(half.non_orthogonality.max_deg, 26.5650511771, printed12(26.5650511771));
  EXPECT_NEAR(half.non_orthogonality.average_deg, 26.5650511771, printed12(26.5650511771));
  EXPECT_NEAR(max_of(half.skewness), 0.5, printed12(0.5));
  EXPECT_NEAR(max_of(half.aspect_ratio), 1.5, printed12(1.5));
  EXPECT_NEAR(min_of(half.volume), 1.0, 1e-15);

  for (const double t : {0.1, 0.3, 1.0, 2.0}) {
    const QualityMetrics q = compute_quality(block(2, 1, 1, [t](const V3& p) { return shear(p, t); }));
    const double expected = std::atan(t) * 180.0 / M_PI;
    EXPECT_NEAR(q.non_orthogonality_deg[0], expected, 1e-12) << "t = " << t;
    EXPECT_NEAR(q.non_orthogonality.max_deg, expected, 1e-12);
    EXPECT_NEAR(q.cell_non_orthogonality_deg[1], expected, 1e-12);
    EXPECT_NEAR(q.face_orthogonality[0], 1.0 / std::sqrt(1.0 + t * t), 1e-15);
    // FLUENT's c term is the same cosine; the f terms of the sheared x faces too.
    EXPECT_NEAR(q.fluent_orthogonal_quality[0], 1.0 / std::sqrt(1.0 + t * t), 1e-15);
    EXPECT_EQ(q.non_orthogonality.severe, 0u);
  }
  // Beyond 70° the face is "severely non-orthogonal" but not an error.
  const double t75 = std::tan(75.0 * M_PI / 180.0);
  const QualityMetrics steep = compute_quality(block(2, 1, 1, [t75](const V3& p) { return shear(p, t75); }));
  EXPECT_NEAR(steep.non_orthogonality.max_deg, 75.0, 1e-11);
  EXPECT_EQ(steep.non_orthogonality.severe, 1u);
  EXPECT_EQ(steep.non_orthogonality.errors, 0u);
}

// §5.1 shear333 and the hand derivation of the sheared hex.
TEST(MeshcheckMetrics, ShearedBlockMatchesCheckMesh) {
  const Mesh m = block(3, 3, 3, [](const V3& p) { return shear(p, 0.5); });
  const QualityMetrics q = compute_quality(m);
  EXPECT_EQ(q.non_orthogonality.faces, 54u);  // 36 at 26.565°, 18 at 0°
  EXPECT_NEAR(q.non_orthogonality.max_deg, 26.5650511771, printed12(26.5650511771));
  // acos of the mean cosine, not the mean angle (17.71°).
  EXPECT_NEAR(q.non_orthogonality.average_deg, 21.6246339271, printed12(21.6246339271));
  EXPECT_NEAR(max_of(q.skewness), 0.5, printed12(0.5));
  double internal_skew = 0;
  for (std::size_t f = 0; f < m.face_count(); ++f)
    if (m.face_neighbour[f] >= 0) internal_skew = std::max(internal_skew, q.skewness[f]);
  EXPECT_LT(internal_skew, 1e-12);  // "internal skew 0"
  EXPECT_NEAR(max_of(q.aspect_ratio), 1.5, printed12(1.5));
  EXPECT_NEAR(min_of(q.volume), 1.0, printed12(1.0));
  EXPECT_NEAR(max_of(q.volume), 1.0, printed12(1.0));
  EXPECT_NEAR(min_of(q.volume_ratio), 1.0, printed12(1.0));
  // §5.2: the centre cell's OQ is cos 26.565° = 2/√5 (0.894427).
  EXPECT_NEAR(q.fluent_orthogonal_quality[13], 2.0 / std::sqrt(5.0), 1e-15);
  EXPECT_NEAR(q.fluent_orthogonal_quality[13], 0.894427, printed6(0.894427));
  EXPECT_EQ(q.pyramid_error_count, 0u);

  // The single sheared hex: bottom boundary face skew 0.5 (sv = (-0.25,0,0),
  // fd = 0.5), sheared boundary x face 0.4, M = (2,2,3) so AR 1.5.
  const Mesh one = block(1, 1, 1, [](const V3& p) { return shear(p, 0.5); });
  const QualityMetrics s = compute_quality(one);
  // Faces: x-min, x-max, y-min, y-max, z-min, z-max.
  EXPECT_NEAR(s.skewness[4], 0.5, 1e-15);
  EXPECT_NEAR(s.skewness[5], 0.5, 1e-15);
  EXPECT_NEAR(s.skewness[0], 0.4, 1e-15);
  EXPECT_NEAR(s.skewness[1], 0.4, 1e-15);
  EXPECT_NEAR(s.aspect_ratio[0], 1.5, 1e-15);
  EXPECT_NEAR(s.cell_skewness[0], 0.5, 1e-15);
  EXPECT_NEAR(s.fluent_orthogonal_quality[0], 0.894427, printed6(0.894427));
  EXPECT_NEAR(s.fluent_equiangle_skewness[0], 0.295167, printed6(0.295167));  // 63.43°/116.57° corners
  EXPECT_NEAR(s.fluent_aspect_ratio[0], 2.30489, printed6(2.30489));
}

// §2.2 by hand, where each term of fd decides. Internal: two parallelepipeds of
// length L along x whose outer ends are shifted by S in y; centres
// (L/2, ½+S/2, ½) and (3L/2, ½+S/2, ½), the shared face's centre (L, ½, ½), so
// sv = (0, -S/2, 0) and fd = max(0.2 L, ½). Boundary: a hex of height H
// sheared by x += T z; its bottom face has sv = (-T H/2, 0, 0) and
// fd = max(0.4 H/2, ½).
TEST(MeshcheckMetrics, SkewnessMatchesHandDerivation) {
  auto offset_pair = [](double length, double s) {
    return block(2, 1, 1, [=](const V3& p) { return V3{length * p[0], p[1] + s * std::abs(p[0] - 1), p[2]}; });
  };
  const QualityMetrics long_pair = compute_quality(offset_pair(10, 1));
  EXPECT_NEAR(long_pair.skewness[0], 0.5 / 2.0, 1e-14);  // the 0.2|d| floor
  EXPECT_NEAR(long_pair.non_orthogonality_deg[0], 0.0, 1e-12);
  const QualityMetrics short_pair = compute_quality(offset_pair(1, 0.5));
  EXPECT_NEAR(short_pair.skewness[0], 0.25 / 0.5, 1e-14);  // the vertex term

  auto tall = [](double height, double t) {
    return block(1, 1, 1, [=](const V3& p) { return V3{p[0] + t * height * p[2], p[1], height * p[2]}; });
  };
  EXPECT_NEAR(compute_quality(tall(10, 0.1)).skewness[4], 0.5 / 2.0, 1e-14);  // the 0.4|d| floor
  EXPECT_NEAR(compute_quality(tall(1, 0.5)).skewness[4], 0.25 / 0.5, 1e-14);  // the vertex term
}

// §5.1 "warped hex": the unit cube with node (1,1,1) lifted to z = 1.3.
TEST(MeshcheckMetrics, HexWithDisplacedNodeMatchesCheckMesh) {
  const Mesh m = block(1, 1, 1, [](const V3& p) {
    return p == V3{1, 1, 1} ? V3{1, 1, 1.3} : p;
  });
  const QualityMetrics q = compute_quality(m);
  EXPECT_NEAR(q.aspect_ratio[0], 1.15, printed12(1.15));
  EXPECT_NEAR(max_of(q.skewness), 0.135657825099, printed12(0.135657825099));
  EXPECT_NEAR(q.volume[0], 1.075, printed12(1.075));
  // Flatness over faces with n > 3 and |A| > VSMALL: all six here.
  EXPECT_NEAR(min_of(q.flatness), 0.989624607434, printed12(0.989624607434));
  const double mean = std::accumulate(q.flatness.begin(), q.flatness.end(), 0.0) / double(q.flatness.size());
  EXPECT_NEAR(mean, 0.998270767906, printed12(0.998270767906));
  // Only the top face is warped: the x-max and y-max faces through the moved
  // node stay in their planes.
  EXPECT_EQ(std::count_if(q.flatness.begin(), q.flatness.end(), [](double x) { return x < 1; }), 1);
  EXPECT_NEAR(q.flatness[5], 0.989624607434, printed12(0.989624607434));
  EXPECT_EQ(q.pyramid_error_count, 0u);
  EXPECT_LT(q.openness[0], 1e-15);
}

// §2.4's table and §5.1's single cells.
TEST(MeshcheckMetrics, SingleCellsMatchCheckMesh) {
  const QualityMetrics reg = compute_quality(regular_tet());
  EXPECT_NEAR(reg.aspect_ratio[0], 1.65687604635, printed12(1.65687604635));
  EXPECT_NEAR(reg.volume[0], 0.117851130198, printed12(0.117851130198));
  EXPECT_LT(max_of(reg.skewness), 1e-14);  // "≈1e-16"

  const QualityMetrics flat = compute_quality(apex_tet(0.1));
  EXPECT_NEAR(flat.aspect_ratio[0], 10.0, printed12(10.0));
  EXPECT_NEAR(max_of(flat.skewness), 0.879464285714, printed12(0.879464285714));

  EXPECT_NEAR(compute_quality(prism(1)).aspect_ratio[0], 2.30940107676, printed12(2.30940107676));

  const QualityMetrics pyr = compute_quality(square_pyramid(0.5));
  EXPECT_NEAR(pyr.aspect_ratio[0], 4.0, printed12(4.0));
  EXPECT_NEAR(max_of(pyr.skewness), 0.4375, printed12(0.4375));

  const QualityMetrics box =
      compute_quality(block(1, 1, 1, [](const V3& p) { return V3{10 * p[0], p[1], p[2]}; }));
  EXPECT_NEAR(box.aspect_ratio[0], 10.0, printed12(10.0));
  EXPECT_NEAR(box.volume[0], 10.0, printed12(10.0));
}

TEST(MeshcheckMetrics, RegularTetIsPerfectForFluent) {
  const QualityMetrics q = compute_quality(regular_tet());
  EXPECT_NEAR(q.fluent_equiangle_skewness[0], 0.0, 1e-13);
  EXPECT_NEAR(q.fluent_equivolume_skewness[0], 0.0, 1e-13);
  EXPECT_NEAR(q.fluent_orthogonal_quality[0], 1.0, 1e-13);
  EXPECT_NEAR(q.fluent_aspect_ratio[0], 3.0, 1e-13);  // R/r
  EXPECT_EQ(q.pyramid_error_count, 0u);
}

// §5.2 (reference script, single cells: OQ from the f terms only).
TEST(MeshcheckMetrics, FluentMetricsOfShapes) {
  struct Row {
    const char* name;
    Mesh mesh;
    double oq, eas, ar, evs;  // evs NaN: not a tet
  };
  const double na = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Row> rows = {
      {"10x1x1 hex", block(1, 1, 1, [](const V3& p) { return V3{10 * p[0], p[1], p[2]}; }), 1, 0, 10.0995, na},
      {"tet apex h=0.4", apex_tet(0.4), 0.898862, 0.256452, 5.85947, 0.520265},
      {"tet apex h=0.1", apex_tet(0.1), 0.367898, 0.476244, 23.1157, 0.994441},
      {"corner tet", tet({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}), 0.904534, 0.25, 5.74456, 0.5},
      {"equilateral prism h=1", prism(1), 1, 0, 2.64575, na},
      {"square pyramid h=0.5", square_pyramid(0.5), 0.789352, 0.0877398, 5.74456, na},
  };
  for (const Row& row : rows) {
    SCOPED_TRACE(row.name);
    const QualityMetrics q = compute_quality(row.mesh);
    EXPECT_NEAR(q.fluent_orthogonal_quality[0], row.oq, printed6(row.oq));
    EXPECT_NEAR(q.fluent_equiangle_skewness[0], row.eas, printed6(row.eas));
    EXPECT_NEAR(q.fluent_aspect_ratio[0], row.ar, printed6(row.ar));
    if (std::isnan(row.evs))
      EXPECT_TRUE(std::isnan(q.fluent_equivolume_skewness[0]));
    else
      EXPECT_NEAR(q.fluent_equivolume_skewness[0], row.evs, printed6(row.evs));
  }
}

// Polyhedra have no θe (§4.2): EAS is NaN, the other metrics are still computed.
TEST(MeshcheckMetrics, PolyhedronHasNoEquiangleSkewness) {
  Mesh m = block(1, 1, 1);
  m.cell_type[0] = CellType::Polyhedron;
  const QualityMetrics q = compute_quality(m);
  EXPECT_TRUE(std::isnan(q.fluent_equiangle_skewness[0]));
  EXPECT_DOUBLE_EQ(q.fluent_orthogonal_quality[0], 1.0);
  EXPECT_DOUBLE_EQ(q.volume[0], 1.0);
}

// §2.5: a face listed the wrong way round gives negative pyramids; checkMesh
// counts pyramids, so a flipped internal face counts twice.
TEST(MeshcheckMetrics, FacePyramidsCatchFlippedFaces) {
  Mesh boundary = block(1, 1, 1);
  std::reverse(boundary.face_nodes.begin() + 1, boundary.face_nodes.begin() + 4);  // face 0
  const QualityMetrics b = compute_quality(boundary);
  EXPECT_EQ(b.pyramid_errors[0], 1);
  EXPECT_EQ(b.pyramid_error_count, 1u);
  EXPECT_EQ(b.pyramid_error_faces, 1u);
  EXPECT_LT(b.owner_pyramid_volume[0], 0.0);
  EXPECT_GT(b.openness[0], kClosedThreshold);  // the cell no longer closes either

  Mesh internal = block(2, 1, 1);
  std::reverse(internal.face_nodes.begin() + 1, internal.face_nodes.begin() + 4);  // face 0, internal
  const QualityMetrics i = compute_quality(internal);
  EXPECT_EQ(i.pyramid_errors[0], 2);
  EXPECT_EQ(i.pyramid_error_count, 2u);
  EXPECT_EQ(i.pyramid_error_faces, 1u);
  for (std::size_t f = 1; f < internal.face_count(); ++f) EXPECT_EQ(i.pyramid_errors[f], 0) << f;
  // Its normal now points against d: a non-orthogonality error (>= 90°), not merely severe.
  EXPECT_EQ(i.non_orthogonality.errors, 1u);
  EXPECT_EQ(i.non_orthogonality.severe, 0u);
  EXPECT_NEAR(i.non_orthogonality.max_deg, 180.0, 1e-12);
}

// §2.3: openness of a cube without its top face; boundary openness over the rest.
TEST(MeshcheckMetrics, OpenCellAndBoundary) {
  Mesh m = block(1, 1, 1);
  m.face_nodes.resize(m.face_offsets[5]);  // drop the last face (z-max)
  m.face_offsets.pop_back();
  m.face_owner.pop_back();
  m.face_neighbour.pop_back();
  m.face_zone.pop_back();
  const QualityMetrics q = compute_quality(m);
  EXPECT_DOUBLE_EQ(q.openness[0], 1.0);  // |Σ A_z| = 1, Σ |A_z| = 1
  EXPECT_DOUBLE_EQ(q.boundary_openness[0], 0.0);
  EXPECT_DOUBLE_EQ(q.boundary_openness[1], 0.0);
  EXPECT_DOUBLE_EQ(q.boundary_openness[2], -0.2);  // -1 / 5 faces' area
}

// An inverted tet: negative volume, pyramids wrong, equivolume skewness > 1
// (1 - tet quality with the quality at -1).
TEST(MeshcheckMetrics, InvertedTet) {
  const Mesh m = tet({0, 0, 0}, {0.5, kS3 / 2, 0}, {1, 0, 0}, {0.5, kS3 / 6, std::sqrt(2.0 / 3.0)});
  const QualityMetrics q = compute_quality(m);
  EXPECT_NEAR(q.volume[0], -0.117851130198, printed12(0.117851130198));
  EXPECT_EQ(q.pyramid_error_count, 4u);
  EXPECT_NEAR(q.fluent_equivolume_skewness[0], 2.0, 1e-13);
  EXPECT_NEAR(q.fluent_orthogonal_quality[0], -1.0, 1e-13);
}

// A block of 20^3 cells with interior nodes moved at random (boundary nodes
// fixed, so the total volume is exact).
Mesh perturbed_block(unsigned seed) {
  const int n = 20;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.25, 0.25);
  return block(n, n, n, [&](const V3& p) {
    V3 q = p;
    for (int a = 0; a < 3; ++a)
      if (p[0] > 0 && p[0] < n && p[1] > 0 && p[1] < n && p[2] > 0 && p[2] < n) q[a] += u(rng);
    return q;
  });
}

template <class T, class Allocator>
bool same_bits(const std::vector<T, Allocator>& a, const std::vector<T, Allocator>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

bool same_bits(const QualityMetrics& a, const QualityMetrics& b) {
  return same_bits(a.face_centre, b.face_centre) && same_bits(a.face_area_vector, b.face_area_vector) &&
         same_bits(a.face_area, b.face_area) && same_bits(a.cell_centre, b.cell_centre) &&
         same_bits(a.volume, b.volume) && same_bits(a.face_orthogonality, b.face_orthogonality) &&
         same_bits(a.non_orthogonality_deg, b.non_orthogonality_deg) && same_bits(a.skewness, b.skewness) &&
         same_bits(a.flatness, b.flatness) && same_bits(a.owner_pyramid_volume, b.owner_pyramid_volume) &&
         same_bits(a.neighbour_pyramid_volume, b.neighbour_pyramid_volume) &&
         same_bits(a.pyramid_errors, b.pyramid_errors) && same_bits(a.volume_ratio, b.volume_ratio) &&
         same_bits(a.openness, b.openness) && same_bits(a.aspect_ratio, b.aspect_ratio) &&
         same_bits(a.cell_non_orthogonality_deg, b.cell_non_orthogonality_deg) &&
         same_bits(a.cell_skewness, b.cell_skewness) && same_bits(a.cell_volume_ratio, b.cell_volume_ratio) &&
         same_bits(a.fluent_orthogonal_quality, b.fluent_orthogonal_quality) &&
         same_bits(a.fluent_equiangle_skewness, b.fluent_equiangle_skewness) &&
         same_bits(a.fluent_equivolume_skewness, b.fluent_equivolume_skewness) &&
         same_bits(a.fluent_aspect_ratio, b.fluent_aspect_ratio) &&
         std::memcmp(&a.boundary_openness, &b.boundary_openness, sizeof a.boundary_openness) == 0 &&
         std::memcmp(&a.non_orthogonality.max_deg, &b.non_orthogonality.max_deg, sizeof(double)) == 0 &&
         std::memcmp(&a.non_orthogonality.average_deg, &b.non_orthogonality.average_deg, sizeof(double)) == 0 &&
         a.pyramid_error_count == b.pyramid_error_count;
}

// face_quality without the pyramid volumes (what meshcheck's assessment
// runs) gives the pyramid verdicts of the exact computation on every face:
// tangled cells (interior nodes moved up to 0.7 of a cell), flipped faces,
// cells at a millionth of the unit, and faces of no area (where only the
// exact computation can tell).
TEST(MeshcheckMetrics, PyramidVerdictWithoutTheVolumesIsTheExactOne) {
  std::vector<Mesh> meshes;
  for (const double reach : {0.25, 0.7}) {
    std::mt19937 rng(99);
    std::uniform_real_distribution<double> u(-reach, reach);
    meshes.push_back(block(8, 8, 8, [&](const V3& p) {
      V3 q = p;
      for (int a = 0; a < 3; ++a)
        if (p[0] > 0 && p[0] < 8 && p[1] > 0 && p[1] < 8 && p[2] > 0 && p[2] < 8) q[a] += u(rng);
      return q;
    }));
  }
  meshes.push_back(block(2, 1, 1));
  std::reverse(meshes.back().face_nodes.begin() + 1, meshes.back().face_nodes.begin() + 4);
  meshes.push_back(block(3, 3, 3, [](const V3& p) { return V3{p[0] * 1e-6, p[1] * 1e-6, p[2] * 1e-6 + 1e3}; }));
  meshes.push_back(block(2, 2, 2, [](const V3& p) { return V3{p[0], p[1], p[2] == 2 ? 1.0 : p[2]}; }));  // a layer of no height
  std::uint64_t bad = 0, faces = 0;
  for (const Mesh& m : meshes) {
    const FaceGeometry fg = face_geometry(m);
    const CellGeometry cg = cell_geometry(m, fg);
    for (std::size_t f = 0; f < m.face_count(); ++f) {
      const FaceQuality exact = face_quality(m, fg, cg, f), verdict = face_quality(m, fg, cg, f, false);
      EXPECT_EQ(verdict.pyramid_errors, exact.pyramid_errors) << "face " << f;
      EXPECT_TRUE(std::isnan(verdict.owner_pyramid_volume));
      bad += exact.pyramid_errors != 0;
      ++faces;
    }
  }
  EXPECT_GT(bad, 10u);  // the tangled block and the flipped face have some
  EXPECT_GT(faces, 2000u);
}

TEST(MeshcheckMetrics, PerturbedBlockInvariants) {
  const Mesh m = perturbed_block(12345);
  ASSERT_EQ(mesh_problem(m), "");
  const QualityMetrics q = compute_quality(m);
  EXPECT_NEAR(std::accumulate(q.volume.begin(), q.volume.end(), 0.0), 8000.0, 1e-9);
  EXPECT_GT(q.non_orthogonality.max_deg, 10.0);  // the perturbation did something
  EXPECT_GT(min_of(q.volume), 0.0);
  EXPECT_EQ(q.pyramid_error_count, 0u);
  for (int a = 0; a < 3; ++a) EXPECT_LT(std::abs(q.boundary_openness[a]), 1e-15);
  EXPECT_LT(max_of(q.openness), 1e-12);
  // OQ is at most the cosine of every internal face of the cell (§4.1).
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    if (m.face_neighbour[f] < 0) continue;
    EXPECT_LE(q.fluent_orthogonal_quality[std::size_t(m.face_owner[f])], q.face_orthogonality[f]);
    EXPECT_LE(q.fluent_orthogonal_quality[std::size_t(m.face_neighbour[f])], q.face_orthogonality[f]);
  }
  // The per-cell checkMesh fields are maxima over the cell's faces.
  EXPECT_EQ(max_of(q.cell_non_orthogonality_deg), max_of(q.non_orthogonality_deg));
  EXPECT_EQ(max_of(q.cell_skewness), max_of(q.skewness));
  // The free functions give the same geometry.
  const FaceGeometry fg = face_geometry(m);
  const CellGeometry cg = cell_geometry(m, fg);
  EXPECT_TRUE(same_bits(fg.centre, q.face_centre));
  EXPECT_TRUE(same_bits(fg.area, q.face_area_vector));
  EXPECT_TRUE(same_bits(cg.centre, q.cell_centre));
  EXPECT_TRUE(same_bits(cg.volume, q.volume));
}

TEST(MeshcheckMetrics, ResultsDoNotDependOnThreadCount) {
  const Mesh m = perturbed_block(7);
  ASSERT_GT(m.face_count(), 4u * 4096);  // several blocks per pass
  QualityMetrics one, two, four;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = compute_quality(m);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = compute_quality(m);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 4);
    four = compute_quality(m);
  }
  EXPECT_GT(one.non_orthogonality.max_deg, 10.0);
  EXPECT_TRUE(same_bits(one, two));
  EXPECT_TRUE(same_bits(one, four));
}

}  // namespace
}  // namespace lm
