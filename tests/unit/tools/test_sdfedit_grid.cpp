// sdfedit's engine on grids: analytic volumes, topology change, sealed cavities,
// zones, |grad phi| after many edits, patterns, STL tools, offsets, misses.
// References are exact formulas or computed here independently.
#include <gtest/gtest.h>

#include <openvdb/tools/LevelSetMeasure.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <set>

#include "formats/surface.hpp"
#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "tools/sdfedit/edit_grid.hpp"
#include "tools/sdfedit/operations.hpp"
#include "tests/unit/tools/fields.hpp"

using namespace lm;
using lm::test::edit;
using lm::test::empty_field;
using lm::test::phi;

namespace {

constexpr double kPi = 3.14159265358979323846;

double volume(const SdfFile& f) {
  openvdb::tools::LevelSetMeasure<openvdb::FloatGrid> m(*f.surface);
  return m.volume(true);
}

// Euler characteristic V - E + F of the zero isosurface.
long euler_characteristic(const SdfFile& f) {
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> tris;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(*f.surface, points, tris, quads, 0.0);
  std::set<std::pair<unsigned, unsigned>> edges;
  auto add = [&](unsigned a, unsigned b) { edges.insert({std::min(a, b), std::max(a, b)}); };
  for (const auto& t : tris) add(t[0], t[1]), add(t[1], t[2]), add(t[2], t[0]);
  for (const auto& q : quads) add(q[0], q[1]), add(q[1], q[2]), add(q[2], q[3]), add(q[3], q[0]);
  std::set<unsigned> used;
  for (const auto& e : edges) used.insert(e.first), used.insert(e.second);
  return long(used.size()) - long(edges.size()) + long(tris.size() + quads.size());
}

}  // namespace

TEST(SdfeditGrid, BoxMinusCylinderVolumeWithinOnePercent) {
  SdfFile f = empty_field(2.0 / 128);
  edit(f, "union", "box size=2,2,2 zone=part");
  EXPECT_NEAR(volume(f), 8.0, 0.01 * 8.0);
  edit(f, "subtract", "cylinder r=0.5 h=3 zone=hole");
  const double exact = 8.0 - kPi * 0.25 * 2.0;
  EXPECT_NEAR(volume(f), exact, 0.01 * exact);
}

TEST(SdfeditGrid, SphereUnionSphereVolumeWithinOnePercent) {
  SdfFile f = empty_field(3.0 / 128);
  edit(f, "union", "sphere r=1");
  edit(f, "union", "sphere r=1 at=1,0,0");
  const double lens = kPi * (4 * 1.0 + 1.0) * (2 * 1.0 - 1.0) * (2 * 1.0 - 1.0) / 12;
  const double exact = 2 * 4.0 / 3 * kPi - lens;
  EXPECT_NEAR(volume(f), exact, 0.01 * exact);
}

TEST(SdfeditGrid, BoxIntersectSphereVolumeWithinOnePercent) {
  SdfFile f = empty_field(2.4 / 128);
  edit(f, "union", "box size=2,2,2");
  edit(f, "intersect", "sphere r=1.2");
  const double r = 1.2, h = r - 1.0;
  const double exact = 4.0 / 3 * kPi * r * r * r - 6 * kPi * h * h * (3 * r - h) / 3;
  EXPECT_NEAR(volume(f), exact, 0.01 * exact);
  EXPECT_GT(phi(f, 1.15, 1.15, 0), 0);  // the box's edge is cut away
}

// A bounded tool that the part reaches well beyond: everything of the part
// beyond the tool's reach must go, up to the block's edge and past it (the blade
// study's passage, a shrunk blade cut by a box, kept a sliver of solid a block
// below the box's bottom).
TEST(SdfeditGrid, IntersectRemovesThePartBeyondTheToolsReach) {
  const double voxel = 4.0 / 128;
  SdfFile f = empty_field(voxel);
  edit(f, "union", "box size=1,1,4");
  edit(f, "intersect", "box size=2,2,1");
  EXPECT_NEAR(volume(f), 1.0, 0.01);
  std::size_t solid_beyond = 0;
  for (double z = 0.5 + 2 * voxel; z < 2.0; z += voxel / 2)
    for (double x = -0.4; x <= 0.4; x += 0.1)
      for (const double sign : {-1.0, 1.0}) solid_beyond += phi(f, x, x, sign * z) <= 0;
  EXPECT_EQ(solid_beyond, 0u);
}

TEST(SdfeditGrid, CylinderThroughPlateMakesAThroughHole) {
  SdfFile f = empty_field(10.0 / 128);
  edit(f, "union", "box size=10,10,2 zone=plate");
  EXPECT_EQ(euler_characteristic(f), 2);
  edit(f, "subtract", "cylinder r=1.5 h=4 zone=hole");
  EXPECT_EQ(euler_characteristic(f), 0);  // a torus: genus 1
  // Along the axis, outside from one end to the other.
  for (double z = -3; z <= 3; z += 0.05) EXPECT_GT(phi(f, 0, 0, z), 0) << "z=" << z;
  EXPECT_LT(phi(f, 3, 0, 0), 0);  // the plate itself is still there
}

TEST(SdfeditGrid, ToolWhollyInsideStaysASealedCavity) {
  SdfFile f = empty_field(4.0 / 128);
  edit(f, "union", "box size=4,4,4");
  edit(f, "subtract", "sphere r=1 zone=cavity");
  EXPECT_GT(phi(f, 0, 0, 0), 0);      // the cavity is empty
  EXPECT_LT(phi(f, 1.5, 0, 0), 0);    // the wall between it and the outside is solid
  EXPECT_LT(phi(f, 0, 0, -1.5), 0);
  const double exact = 64 - 4.0 / 3 * kPi;
  EXPECT_NEAR(volume(f), exact, 0.01 * exact);
  EXPECT_EQ(euler_characteristic(f), 4);  // two spheres: the outside and the cavity
}

TEST(SdfeditGrid, HoleWallVoxelsTakeTheHoleZoneAndTheRestKeepThePart) {
  SdfFile f = empty_field(10.0 / 128);
  edit(f, "union", "box size=10,10,2 zone=plate");
  edit(f, "subtract", "cylinder r=1.5 h=4 zone=hole:wall");
  const std::int32_t plate = f.zones.find("plate")->id, hole = f.zones.find("hole")->id;
  const double voxel = f.voxel_size();
  auto zacc = f.zone->getConstAccessor();
  std::uint64_t on_hole = 0, on_plate = 0, wrong = 0;
  for (auto it = f.surface->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d w = f.surface->indexToWorld(it.getCoord());
    // Distances to the hole's wall (|z| <= 1, r = 1.5) and to the plate's faces (the
    // top and bottom where r >= 1.5, and the four sides), each a piece of surface.
    const double r = std::hypot(w[0], w[1]), over = std::max(0.0, std::abs(w[2]) - 1.0);
    const double to_wall = std::hypot(r - 1.5, over);
    const double to_cap = r >= 1.5 ? std::abs(std::abs(w[2]) - 1.0) : std::hypot(1.5 - r, std::abs(w[2]) - 1.0);
    const double to_faces = std::min({to_cap, std::abs(std::abs(w[0]) - 5.0), std::abs(std::abs(w[1]) - 5.0)});
    if (std::abs(to_wall - to_faces) < 1.5 * voxel) continue;  // near both: either is right
    const std::int32_t z = zacc.getValue(it.getCoord());
    if (to_wall < to_faces) {
      ++on_hole;
      wrong += z != hole;
    } else if (to_faces < to_wall) {
      ++on_plate;
      wrong += z != plate;
    }
  }
  EXPECT_GT(on_hole, 1000u);
  EXPECT_GT(on_plate, 10000u);
  EXPECT_EQ(wrong, 0u);
}

TEST(SdfeditGrid, BandStaysADistanceFieldAfterTenEdits) {
  SdfFile f = empty_field(6.0 / 128);
  edit(f, "union", "box size=4,4,2 round=0.2");
  edit(f, "subtract", "cylinder r=0.4 h=3 at=1,1,0");
  edit(f, "subtract", "cylinder r=0.3 h=6 at=0,0,0 axis=1,0,0");
  edit(f, "union", "sphere r=0.8 at=-2,-2,1");
  edit(f, "union", "capsule r=0.3 h=3 at=0,-2,1 axis=1,1,0");
  edit(f, "subtract", "box size=1,1,1 at=2,-2,1 rotate=0,0,1,30");
  edit(f, "union", "torus R=1 r=0.2 at=0,0,1.1");
  edit(f, "subtract", "cone r1=0.5 r2=0.1 h=1 at=-1,1,1");
  edit(f, "intersect", "halfspace at=0,0,1.2");
  edit(f, "subtract", "sphere r=0.5 at=1.5,-0.5,-1");
  EXPECT_LE(mean_eikonal_error(*f.surface), 0.05);

  // Band voxels exactly where the surface is: every active voxel within the band of
  // a zero crossing, none missing next to one.
  const float background = f.surface->background();
  auto acc = f.surface->getConstAccessor();
  std::uint64_t crossings = 0, missing = 0;
  for (auto it = f.surface->cbeginValueOn(); it; ++it) {
    const openvdb::Coord c = it.getCoord();
    for (int n = 0; n < 3; ++n) {
      openvdb::Coord q = c;
      q[n] += 1;
      float v;
      const bool on = acc.probeValue(q, v);
      if ((v < 0) != (*it < 0)) {
        ++crossings;
        missing += !on;
        EXPECT_LE(std::abs(*it), 1.01 * f.voxel_size());  // two voxels across a crossing
      }
    }
    EXPECT_LT(std::abs(*it), background);
  }
  EXPECT_GT(crossings, 10000u);
  EXPECT_EQ(missing, 0u);
}

TEST(SdfeditGrid, PatternMakesEveryCopy) {
  SdfFile f = empty_field(12.0 / 128);
  edit(f, "union", "box size=12,4,2 zone=plate");
  const EditStats s = edit(f, "subtract", "cylinder r=0.4 h=3 zone=hole pattern count=5 polyline=-4,0,0;4,0,0 align=0,0,1");
  EXPECT_EQ(s.copies, 5u);
  for (int i = 0; i < 5; ++i) EXPECT_GT(phi(f, -4 + 2 * i, 0, 0), 0) << "hole " << i;
  EXPECT_LT(phi(f, -3, 0, 0), 0);  // between holes
  EXPECT_EQ(euler_characteristic(f), 2 - 2 * 5);
}

TEST(SdfeditGrid, StlToolCutsLikeTheSameAnalyticTool) {
  // A 1 x 1 x 4 box as STL, cut through a plate, against the analytic box.
  Surface s;
  for (int i = 0; i < 8; ++i) s.vertices.push_back({i & 1 ? 0.5 : -0.5, i & 2 ? 0.5 : -0.5, i & 4 ? 2.0 : -2.0});
  const std::uint32_t q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    s.triangles.push_back({f[0], f[1], f[2]});
    s.triangles.push_back({f[0], f[2], f[3]});
  }
  s.triangle_zone.assign(s.triangles.size(), 0);
  s.zone_names = {"post"};
  const std::string path = ::testing::TempDir() + "/sdfedit_post.stl";
  {
    std::ofstream out(path, std::ios::binary);
    write_stl_binary(s, out, "post");
  }

  SdfFile a = empty_field(8.0 / 128), b = empty_field(8.0 / 128);
  edit(a, "union", "box size=8,8,2");
  edit(b, "union", "box size=8,8,2");
  edit(a, "subtract", "stl " + path + " at=1,0,0 rotate=0,0,1,45");
  edit(b, "subtract", "box size=1,1,4 at=1,0,0 rotate=0,0,1,45");
  EXPECT_NEAR(volume(a), volume(b), 1e-3 * volume(b));
  EXPECT_NE(a.zones.find("sdfedit_post"), nullptr);
  EXPECT_GT(phi(a, 1, 0, 0), 0);
}

TEST(SdfeditGrid, OffsetGrowsAndShrinksBySphereRadius) {
  SdfFile f = empty_field(3.0 / 128);
  edit(f, "union", "sphere r=1");
  edit(f, "offset", "0.2");
  EXPECT_NEAR(volume(f), 4.0 / 3 * kPi * std::pow(1.2, 3), 0.01 * 4.0 / 3 * kPi * std::pow(1.2, 3));
  edit(f, "offset", "-0.25");  // twice the band's width
  EXPECT_NEAR(volume(f), 4.0 / 3 * kPi * std::pow(0.95, 3), 0.01 * 4.0 / 3 * kPi * std::pow(0.95, 3));
  EXPECT_LE(mean_eikonal_error(*f.surface), 0.05);
}

TEST(SdfeditGrid, RebuildAndSmoothKeepADistanceField) {
  SdfFile f = empty_field(3.0 / 128);
  edit(f, "union", "box size=2,2,2");
  const double before = volume(f);
  edit(f, "rebuild", "");
  EXPECT_NEAR(volume(f), before, 0.005 * before);
  edit(f, "smooth", "3");
  EXPECT_LT(volume(f), before);  // curvature flow rounds the edges off
  EXPECT_GT(volume(f), 0.9 * before);
  EXPECT_LE(mean_eikonal_error(*f.surface), 0.05);
}

TEST(SdfeditGrid, ToolThatMissesChangesNothing) {
  SdfFile f = empty_field(2.0 / 64);
  edit(f, "union", "sphere r=1");
  const auto before = f.surface->activeVoxelCount();
  const double v = volume(f);
  const EditStats s = edit(f, "subtract", "sphere r=1 at=100,0,0");
  EXPECT_TRUE(s.missed);
  EXPECT_EQ(f.surface->activeVoxelCount(), before);
  EXPECT_DOUBLE_EQ(volume(f), v);
}

// Exact distance to a box [-1,1]^3 with a corner bitten off by the sphere of radius
// R about (1,1,1): the nearest of the box's faces outside the ball, the sphere's part
// inside the box, and their boundary curves (sampled finely: 2e-4 steps).
double distance_to_bitten_box(const openvdb::Vec3d& p, double r) {
  const openvdb::Vec3d c(1, 1, 1);
  double best = 1e300;
  auto consider = [&](const openvdb::Vec3d& q) { best = std::min(best, (p - q).length()); };
  for (int a = 0; a < 3; ++a)
    for (int side = -1; side <= 1; side += 2) {
      openvdb::Vec3d q;
      for (int k = 0; k < 3; ++k) q[k] = std::clamp(p[k], -1.0, 1.0);
      q[a] = side;
      if ((q - c).length() >= r) consider(q);
    }
  openvdb::Vec3d radial = p - c;
  if (radial.length() > 0) {
    const openvdb::Vec3d q = c + radial * (r / radial.length());
    if (q[0] <= 1 && q[1] <= 1 && q[2] <= 1) consider(q);
  }
  for (int a = 0; a < 3; ++a) {  // box edges along axis a, where not inside the ball
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    for (int su = -1; su <= 1; su += 2)
      for (int sv = -1; sv <= 1; sv += 2)
        for (double t = -1; t <= 1; t += 2e-4) {
          openvdb::Vec3d q;
          q[a] = t, q[u] = su, q[v] = sv;
          if ((q - c).length() >= r) consider(q);
        }
  }
  for (int a = 0; a < 3; ++a) {  // the circle where the sphere meets face a = 1
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    for (double th = 0; th < 2 * kPi; th += 2e-4) {
      openvdb::Vec3d q;
      q[a] = 1, q[u] = 1 + r * std::cos(th), q[v] = 1 + r * std::sin(th);
      if (q[u] <= 1 && q[v] <= 1) consider(q);
    }
  }
  return best;
}

// Near the creases min/max alone is wrong outside the new surface; after the edit's
// re-distancing the band is the exact distance to the true surface (within the
// error of marching cubes at a crease), and it holds exactly the voxels
// within its width: none missing, none stale.
TEST(SdfeditGrid, BandAroundNewCreasesIsTheExactDistance) {
  const double voxel = 2.0 / 64, r = 0.8;
  SdfFile f = empty_field(voxel);
  edit(f, "union", "box size=2,2,2");
  edit(f, "subtract", "sphere r=0.8 at=1,1,1");
  const double band = f.surface->background() / voxel;
  auto acc = f.surface->getConstAccessor();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> pick(0.0, 1.0 + 7 * voxel);  // around the bitten corner
  int checked = 0, near_crease = 0, wrong_band = 0, compared = 0;
  double worst = 0, sum = 0;
  while (checked < 800) {
    const openvdb::Coord ijk = openvdb::Coord::round(openvdb::Vec3d(pick(rng), pick(rng), pick(rng)) / voxel);
    const openvdb::Vec3d w = f.surface->indexToWorld(ijk);
    const double exact = distance_to_bitten_box(w, r) / voxel;
    if (std::abs(exact - band) < 1.0) continue;  // within marching cubes' error of the edge
    ++checked;
    float v;
    const bool on = acc.probeValue(ijk, v);
    wrong_band += on != (exact < band);
    if (on) {
      const double error = std::abs(std::abs(v) / voxel - exact);
      worst = std::max(worst, error);
      sum += error, ++compared;
    }
    double to_crease = 1e300;  // the circles where the sphere meets the three faces
    for (int a = 0; a < 3; ++a)
      to_crease = std::min(to_crease, std::abs(std::hypot(w[(a + 1) % 3] - 1, w[(a + 2) % 3] - 1) - r) +
                                          std::abs(w[a] - 1));
    near_crease += to_crease < 3 * voxel;
  }
  EXPECT_GT(near_crease, 30);
  EXPECT_EQ(wrong_band, 0) << "of " << checked;
  // Marching cubes rounds the thin wedge where the sphere nearly meets a box edge by
  // up to a voxel; everywhere else the error is a small fraction of one.
  EXPECT_LE(worst, 1.5) << "voxels";
  EXPECT_LE(sum / compared, 0.1) << "voxels, mean";
}

// Same edits, same field and zones, whatever the thread count.
TEST(SdfeditGrid, SameResultForOneAndManyThreads) {
  auto sculpt = [] {
    SdfFile f = empty_field(8.0 / 96);
    edit(f, "union", "box size=8,4,2 round=0.2 zone=plate");
    edit(f, "subtract", "cylinder r=0.3 h=3 zone=hole pattern count=6 arc=0,0,0;0,0,1;3,0,0;180 align=0,0,1");
    edit(f, "union", "torus R=1 r=0.3 at=0,0,1 zone=ring");
    edit(f, "offset", "0.05");
    return f;
  };
  SdfFile one;
  {
    tbb::global_control only_one(tbb::global_control::max_allowed_parallelism, 1);
    one = sculpt();
  }
  const SdfFile many = sculpt();
  ASSERT_EQ(one.surface->activeVoxelCount(), many.surface->activeVoxelCount());
  const test::FieldDifferences differ = test::field_differences(one, many);
  EXPECT_EQ(differ.values, 0u);
  EXPECT_EQ(differ.zones, 0u);
}

