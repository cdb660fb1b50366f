// ffd on fields and surfaces: identity, uniform translation, the squealer-trench
// depth study on a simple part, surface-vs-field agreement, refused folds.
#include <gtest/gtest.h>

#include <cmath>

#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "tests/unit/tools/shapes.hpp"
#include "tools/ffd/deform_field.hpp"
#include "tools/ffd/ffd.hpp"
#include "tools/sdfedit/edit_grid.hpp"
#include "tools/sdfedit/operations.hpp"
#include "tests/unit/tools/fields.hpp"
#include "tools/stl2sdf/mesh_to_sdf.hpp"

using namespace lm;
using lm::test::edit;
using lm::test::empty_field;
using lm::test::phi;

namespace {

// Where φ crosses zero along the z line through (x, y), searched downwards from z0
// (linear interpolation between voxel centres).
double zero_crossing_down(const SdfFile& f, double x, double y, double z0, double z1) {
  const double dx = f.voxel_size();
  double prev_z = z0;
  float prev = phi(f, x, y, z0);
  for (double z = z0 - dx; z >= z1; z -= dx) {
    const float v = phi(f, x, y, z);
    if ((v < 0) != (prev < 0)) return prev_z + (z - prev_z) * prev / (prev - v);
    prev = v, prev_z = z;
  }
  return std::nan("");
}

}  // namespace

TEST(FfdField, IdentityLatticeChangesNothing) {
  SdfFile f = empty_field(4.0 / 64);
  edit(f, "union", "sphere r=1");
  const auto before = f.surface->deepCopy();
  FfdLattice lattice({3, 3, 3}, {-2, -2, -2}, {2, 2, 2});
  deform_field(f, lattice);
  EXPECT_EQ(f.surface->activeVoxelCount(), before->activeVoxelCount());
  auto acc = f.surface->getConstAccessor();
  for (auto it = before->cbeginValueOn(); it; ++it) ASSERT_EQ(acc.getValue(it.getCoord()), *it);
}

TEST(FfdField, UniformTranslationMovesTheZeroSetByExactlyThat) {
  const double voxel = 4.0 / 128;
  SdfFile f = empty_field(voxel), reference = empty_field(voxel);
  edit(f, "union", "sphere r=1 zone=ball");
  edit(reference, "union", "sphere r=1 at=0.3,-0.2,0.1 zone=ball");
  FfdLattice lattice({4, 3, 3}, {-2, -2, -2}, {2, 2, 2});
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) lattice.move(i, j, k, {0.3, -0.2, 0.1});
  deform_field(f, lattice);
  // Along x through the new centre the surface is at 0.3 ± 1.
  auto acc = f.surface->getConstAccessor();
  double worst = 0, sum = 0;
  std::uint64_t n = 0;
  const float edge = reference.surface->background() - static_cast<float>(0.1 * voxel);
  for (auto it = reference.surface->cbeginValueOn(); it; ++it) {
    float v;
    const bool on = acc.probeValue(it.getCoord(), v);
    if (std::abs(*it) >= edge) continue;  // at the band's edge either answer is right
    ASSERT_TRUE(on) << "band voxel missing after the move, reference " << *it / voxel;
    worst = std::max(worst, double(std::abs(v - *it)) / voxel);
    sum += std::abs(v - *it) / voxel, ++n;
  }
  EXPECT_LE(worst, 0.1) << "voxels";
  EXPECT_LE(sum / n, 0.02) << "voxels";
  const double count_ratio = double(f.surface->activeVoxelCount()) / reference.surface->activeVoxelCount();
  EXPECT_NEAR(count_ratio, 1.0, 0.002);
}

// The paper varies a squealer trench's depth with ffd: a lattice over the tip whose
// middle layer moves down carries the trench floor down and leaves the rim alone.
TEST(FfdField, MovingTheMiddleLayerDeepensASquealerTrench) {
  const double voxel = 4.0 / 128;
  SdfFile f = empty_field(voxel);
  edit(f, "union", "box size=4,4,1 zone=blade");             // the tip: z from -0.5 to 0.5
  edit(f, "subtract", "box size=2,2,0.5 at=0,0,0.5 zone=trench");  // floor at z = 0.25
  ASSERT_NEAR(zero_crossing_down(f, 0, 0, 0.45, -0.45), 0.25, 0.5 * voxel);

  FfdLattice lattice({3, 3, 3}, {-2, -2, -0.5}, {2, 2, 0.5});
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) lattice.move(i, j, 1, {0, 0, -0.4});
  ASSERT_FALSE(lattice.check_folding().folds);
  deform_field(f, lattice);
  // Bernstein weight of the middle layer at w = 0.75 is 2 w (1 - w) = 0.375.
  const double floor = 0.25 - 0.375 * 0.4;
  EXPECT_NEAR(zero_crossing_down(f, 0, 0, 0.45, -0.45), floor, voxel);
  EXPECT_NEAR(zero_crossing_down(f, 0.5, -0.5, 0.45, -0.45), floor, voxel);
  EXPECT_NEAR(zero_crossing_down(f, 1.5, 0, 0.7, 0), 0.5, 0.5 * voxel);  // the rim stays
  EXPECT_NEAR(zero_crossing_down(f, 1.5, 0, 0, -0.7), -0.5, 0.5 * voxel);  // the bottom too
  EXPECT_LE(mean_eikonal_error(*f.surface), 0.05);
  // The floor keeps the trench's zone.
  const auto c = f.surface->transform().worldToIndexCellCentered(openvdb::Vec3d(0, 0, floor));
  EXPECT_EQ(f.zone->getConstAccessor().getValue(c), f.zones.find("trench")->id);
}

TEST(FfdField, SurfaceThenStl2sdfAgreesWithFieldWithinOneVoxel) {
  const Surface ball = test::sphere(1.0, {0, 0, 0}, 5);
  const double voxel = 3.0 / 96;
  FfdLattice lattice({3, 3, 3}, {-1.2, -1.2, -1.2}, {1.2, 1.2, 1.2});
  lattice.move(2, 1, 1, {0.3, 0.1, 0});
  lattice.move(1, 1, 2, {0, 0, 0.25});
  lattice.move(0, 0, 0, {-0.1, -0.1, 0});
  ASSERT_FALSE(lattice.check_folding().folds);

  const std::vector<std::int32_t> zones(ball.triangles.size(), 0);
  SdfFile field = mesh_to_sdf(ball, zones, {voxel, 5.0});
  deform_field(field, lattice);
  Surface moved = ball;
  deform_surface(moved, lattice);
  const SdfFile from_surface = mesh_to_sdf(moved, zones, {voxel, 5.0});

  auto acc = field.surface->getConstAccessor();
  double worst = 0;
  std::uint64_t compared = 0;
  for (auto it = from_surface.surface->cbeginValueOn(); it; ++it) {
    if (std::abs(*it) > 2 * voxel) continue;  // near the surface, where both are defined
    float v;
    if (!acc.probeValue(it.getCoord(), v)) {
      worst = 1e9;
      break;
    }
    worst = std::max(worst, double(std::abs(v - *it)) / voxel);
    ++compared;
  }
  EXPECT_GT(compared, 10000u);
  EXPECT_LE(worst, 1.0) << "voxels";
}

TEST(FfdField, FoldingMoveIsRefusedNamingTheControlPoint) {
  FfdOptions o;
  o.lattice = "3,3,3";
  o.moves = {"1,1,1=2.5,0,0"};
  try {
    ffd_lattice(o, "", {0, 0, 0}, {1, 1, 1});
    FAIL() << "a folding move was accepted";
  } catch (const BadInputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("control point"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos);
  }
  o.moves = {"1,1,1=0.2,0,0"};
  EXPECT_NO_THROW(ffd_lattice(o, "", {0, 0, 0}, {1, 1, 1}));
}
