// Sign and accuracy of stl2sdf's distance field on the cases the issue names:
// sealed cavities, leaky input, shuffled orientation, self-intersecting multi-
// component input, exact distance in the band, enclosed volume, determinism.
// References are computed here independently (brute-force distance, random-ray
// parity), never by the code under test.
#include <gtest/gtest.h>
#include <openvdb/tools/LevelSetMeasure.h>
#include <tbb/global_control.h>

#include <map>
#include <numeric>
#include <random>
#include <set>

#include "shapes.hpp"
#include "tests/unit/tools/fields.hpp"
#include "tools/stl2sdf/mesh_to_sdf.hpp"

namespace lm {
namespace {

using test::P3;

SdfFile convert(const Surface& s, double voxel, MeshToSdfStats* stats = nullptr) {
  std::vector<std::int32_t> zones(s.triangle_zone.begin(), s.triangle_zone.end());
  return mesh_to_sdf(s, zones, {voxel, 5.0}, stats);
}

float phi_at(const SdfFile& f, P3 p) {
  const auto c = f.surface->transform().worldToIndexCellCentered(openvdb::Vec3d(p[0], p[1], p[2]));
  return f.surface->getConstAccessor().getValue(c);
}

Surface geometry(const std::string& name) {
  return read_surface(std::string(LM_GEOMETRY_DIR) + "/" + name);
}

double largest_extent(const Surface& s) {
  const auto lo = s.bbox_min(), hi = s.bbox_max();
  return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
}

// Orients every triangle consistently with its first neighbour reached (BFS over
// manifold edges), then outward by the sign of the enclosed volume.
Surface oriented(Surface s) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::size_t>> edges;
  for (std::size_t i = 0; i < s.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      auto a = s.triangles[i][k], b = s.triangles[i][(k + 1) % 3];
      edges[std::minmax(a, b)].push_back(i);
    }
  std::vector<int> done(s.triangles.size(), 0);
  auto has_directed = [&](std::size_t t, std::uint32_t a, std::uint32_t b) {
    for (int k = 0; k < 3; ++k)
      if (s.triangles[t][k] == a && s.triangles[t][(k + 1) % 3] == b) return true;
    return false;
  };
  for (std::size_t seed = 0; seed < s.triangles.size(); ++seed) {
    if (done[seed]) continue;
    std::vector<std::size_t> queue{seed};
    done[seed] = 1;
    while (!queue.empty()) {
      const std::size_t t = queue.back();
      queue.pop_back();
      for (int k = 0; k < 3; ++k) {
        const auto a = s.triangles[t][k], b = s.triangles[t][(k + 1) % 3];
        for (std::size_t n : edges[std::minmax(a, b)]) {
          if (n == t || done[n]) continue;
          if (has_directed(n, a, b)) std::swap(s.triangles[n][1], s.triangles[n][2]);
          done[n] = 1;
          queue.push_back(n);
        }
      }
    }
  }
  if (test::enclosed_volume(s) < 0)
    for (auto& f : s.triangles) std::swap(f[1], f[2]);
  return s;
}

TEST(Stl2SdfSign, HollowSphereKeepsItsCavity) {
  for (bool inner_inward : {true, false}) {  // the inner shell's orientation must not matter
    const Surface s = test::merge(test::sphere(1.0, {0, 0, 0}, 4), test::sphere(0.5, {0, 0, 0}, 4, inner_inward));
    MeshToSdfStats stats;
    const SdfFile f = convert(s, 0.04, &stats);
    EXPECT_EQ(stats.sign.components, 2u);
    EXPECT_EQ(stats.sign.bodies, 2u) << "nested shells must stay separate bodies";
    EXPECT_GT(phi_at(f, {0, 0, 0}), 0) << "the sealed cavity must be outside the solid";
    EXPECT_GT(phi_at(f, {0.3, 0.1, 0}), 0);
    EXPECT_LT(phi_at(f, {0.75, 0, 0}), 0) << "the shell itself is solid";
    EXPECT_LT(phi_at(f, {0, -0.6, 0.3}), 0);
    EXPECT_GT(phi_at(f, {1.15, 0, 0}), 0);
    openvdb::tools::LevelSetMeasure<openvdb::FloatGrid> m(*f.surface);
    const double expected = 4.0 / 3.0 * M_PI * (1.0 - 0.125);
    EXPECT_NEAR(m.volume(true), expected, 0.02 * expected);
  }
}

TEST(Stl2SdfSign, FacetOrientationDoesNotMatter) {
  const Surface shuffled = geometry("blobby_shuffled_orientation.stl");
  const Surface consistent = oriented(shuffled);
  const double voxel = largest_extent(shuffled) / 96;
  const SdfFile a = convert(shuffled, voxel), b = convert(consistent, voxel);
  ASSERT_EQ(a.surface->activeVoxelCount(), b.surface->activeVoxelCount());
  auto bacc = b.surface->getConstAccessor();
  std::uint64_t differ = 0;
  for (auto it = a.surface->cbeginValueOn(); it; ++it)
    if (*it != bacc.getValue(it.getCoord())) ++differ;
  EXPECT_EQ(differ, 0u);
  openvdb::tools::LevelSetMeasure<openvdb::FloatGrid> m(*a.surface);
  const double volume = test::enclosed_volume(consistent);
  EXPECT_GT(volume, 0);
  EXPECT_NEAR(m.volume(true), volume, 0.01 * volume);
}

TEST(Stl2SdfSign, LeakyScanStaysClosedWithNoFlipsAwayFromTheHoles) {
  const Surface closed = oriented(geometry("blobby_shuffled_orientation.stl"));
  const double voxel = largest_extent(closed) / 128;
  // Punch holes about three voxels wide around spread-out vertices.
  const double hole_radius = 1.5 * voxel;
  std::vector<P3> centres;
  for (std::size_t i : {std::size_t(7), closed.vertices.size() / 3, closed.vertices.size() / 2,
                        (closed.vertices.size() * 5) / 6})
    centres.push_back(closed.vertices[i]);
  Surface leaky = closed;
  leaky.triangles.clear();
  leaky.triangle_zone.clear();
  for (std::size_t t = 0; t < closed.triangles.size(); ++t) {
    const auto& f = closed.triangles[t];
    bool near_hole = false;
    for (const auto& c : centres)
      for (int k = 0; k < 3; ++k) {
        const P3 d = test::sub(closed.vertices[f[k]], c);
        near_hole |= std::sqrt(test::dot(d, d)) < hole_radius;
      }
    if (!near_hole) {
      leaky.triangles.push_back(f);
      leaky.triangle_zone.push_back(0);
    }
  }
  ASSERT_LT(leaky.triangles.size(), closed.triangles.size());

  MeshToSdfStats stats;
  const SdfFile a = convert(closed, voxel), b = convert(leaky, voxel, &stats);
  EXPECT_GT(stats.sign.abstaining_lines[0] + stats.sign.abstaining_lines[1] + stats.sign.abstaining_lines[2], 0u)
      << "lines through the holes must be noticed";
  auto bacc = b.surface->getConstAccessor();
  std::uint64_t compared = 0, flipped = 0;
  for (auto it = a.surface->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d w = a.surface->indexToWorld(it.getCoord());
    double nearest = 1e300;
    for (const auto& c : centres) {
      const P3 d{w[0] - c[0], w[1] - c[1], w[2] - c[2]};
      nearest = std::min(nearest, std::sqrt(test::dot(d, d)));
    }
    if (nearest < hole_radius + 6 * voxel) continue;  // the band around a hole may change shape
    ++compared;
    if ((*it < 0) != (bacc.getValue(it.getCoord()) < 0)) {
      ++flipped;
      ADD_FAILURE() << "sign differs at " << it.getCoord() << ", phi " << *it / voxel << " voxels, "
                    << nearest / voxel << " voxels from the nearest hole";
    }
  }
  EXPECT_GT(compared, 100000u);
  EXPECT_EQ(flipped, 0u);
  // Closed: the enclosed volume is that of the intact blob, less the caps the
  // flat patches across the holes cut off (the holes span several triangles).
  openvdb::tools::LevelSetMeasure<openvdb::FloatGrid> ma(*a.surface), mb(*b.surface);
  EXPECT_NEAR(mb.volume(true), ma.volume(true), 0.01 * ma.volume(true));
}

// Connected pieces (6-neighbours) of the band voxels with the given sign.
std::vector<std::uint64_t> sign_regions(const SdfFile& f, bool negative) {
  std::set<openvdb::Coord> seen;
  std::vector<std::uint64_t> sizes;
  auto acc = f.surface->getConstAccessor();
  for (auto it = f.surface->cbeginValueOn(); it; ++it) {
    if ((*it < 0) != negative || seen.count(it.getCoord())) continue;
    std::uint64_t size = 0;
    std::vector<openvdb::Coord> stack{it.getCoord()};
    seen.insert(it.getCoord());
    while (!stack.empty()) {
      const openvdb::Coord c = stack.back();
      stack.pop_back();
      ++size;
      for (int n = 0; n < 6; ++n) {
        openvdb::Coord q = c;
        q[n / 2] += (n % 2) ? 1 : -1;
        if (!acc.isValueOn(q) || (acc.getValue(q) < 0) != negative || seen.count(q)) continue;
        seen.insert(q);
        stack.push_back(q);
      }
    }
    sizes.push_back(size);
  }
  std::sort(sizes.rbegin(), sizes.rend());
  return sizes;
}

TEST(Stl2SdfSign, TeapotOpenPartsBecomeClosedSolids) {
  const Surface s = geometry("utah_teapot.obj");
  const auto lo = s.bbox_min(), hi = s.bbox_max();
  const SdfFile f = convert(s, largest_extent(s) / 128);
  // Inside the pot, below the lid: solid.
  const P3 centre{(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};
  EXPECT_LT(phi_at(f, centre), 0);
  // No stray pockets: one inside region and one outside region in the band,
  // apart from specks of a few voxels where the open parts' rims meet.
  const auto inside = sign_regions(f, true), outside = sign_regions(f, false);
  ASSERT_FALSE(inside.empty());
  ASSERT_FALSE(outside.empty());
  const std::uint64_t inside_total = std::accumulate(inside.begin(), inside.end(), std::uint64_t{0});
  const std::uint64_t outside_total = std::accumulate(outside.begin(), outside.end(), std::uint64_t{0});
  EXPECT_GT(inside[0], 0.995 * inside_total) << inside.size() << " inside regions";
  EXPECT_GT(outside[0], 0.995 * outside_total) << outside.size() << " outside regions";
}

TEST(Stl2SdfSign, SelfIntersectingInputGivesTheUnion) {
  // The pyturbo blade: stacked airfoil sections whose surfaces pass through one
  // another (83,580 intersecting pairs), consistently oriented. The solid is the
  // union of what they enclose: winding number nonzero. Parity alone would carve
  // the overlaps out.
  const Surface s = geometry("nasa_pyturbo_blade_selfintersecting.stl");
  const double voxel = largest_extent(s) / 128;
  const SdfFile f = convert(s, voxel);
  std::mt19937 rng(12345);
  std::vector<openvdb::Coord> samples;
  for (auto it = f.surface->cbeginValueOn(); it; ++it)
    if (std::abs(*it) > 1.0 * voxel) samples.push_back(it.getCoord());
  std::shuffle(samples.begin(), samples.end(), rng);
  samples.resize(std::min<std::size_t>(samples.size(), 800));
  int disagree = 0, overlap_samples = 0;
  auto acc = f.surface->getConstAccessor();
  for (const auto& c : samples) {
    const openvdb::Vec3d w = f.surface->indexToWorld(c);
    int inside_votes = 0;
    bool overlap = false;
    for (int r = 0; r < 3; ++r) {
      const int winding = test::ray_winding(s, {w[0], w[1], w[2]}, test::random_direction(rng));
      inside_votes += winding != 0;
      overlap |= std::abs(winding) > 1;
    }
    overlap_samples += overlap;
    if ((inside_votes >= 2) != (acc.getValue(c) < 0)) ++disagree;
  }
  // Its sections turn out to meet without enclosing common volume at this
  // resolution: the overlap case proper is OneSelfOverlappingPieceGivesTheUnion.
  (void)overlap_samples;
  EXPECT_EQ(disagree, 0) << "of " << samples.size() << " samples";
}

TEST(Stl2SdfSign, OneSelfOverlappingPieceGivesTheUnion) {
  // Two overlapping spheres joined by a bridge (a tube through the air above them)
  // into ONE closed piece that passes through itself: parity would carve the
  // overlap out; the winding number is 2 there.
  Surface a = test::sphere(1.0, {0, 0, 0}, 4), b = test::sphere(1.0, {1.0, 0, 0}, 4);
  auto nearest_triangle = [](const Surface& s, P3 p) {
    std::size_t best = 0;
    double best_d = 1e300;
    for (std::size_t i = 0; i < s.triangles.size(); ++i) {
      const auto& f = s.triangles[i];
      P3 c{0, 0, 0};
      for (int k = 0; k < 3; ++k)
        for (int x = 0; x < 3; ++x) c[x] += s.vertices[f[k]][x] / 3;
      const P3 d = test::sub(c, p);
      if (test::dot(d, d) < best_d) best_d = test::dot(d, d), best = i;
    }
    return best;
  };
  const std::size_t ta = nearest_triangle(a, {0, 1, 0}), tb = nearest_triangle(b, {1, 1, 0});
  // The tube runs along A's hole edges as the removed triangle did, and along B's
  // as B's removed triangle did, so the file is consistently oriented with both
  // spheres outward (then the overlap has winding number 2).
  const auto fa = a.triangles[ta];
  const std::array<std::uint32_t, 3> fb{b.triangles[tb][0], b.triangles[tb][2], b.triangles[tb][1]};
  a.triangles.erase(a.triangles.begin() + ta);
  a.triangle_zone.pop_back();
  b.triangles.erase(b.triangles.begin() + tb);
  b.triangle_zone.pop_back();
  Surface s = test::merge(a, b);
  const auto base = static_cast<std::uint32_t>(a.vertices.size());
  for (int k = 0; k < 3; ++k) {
    const std::uint32_t a0 = fa[k], a1 = fa[(k + 1) % 3], b0 = fb[k] + base, b1 = fb[(k + 1) % 3] + base;
    s.triangles.push_back({a0, a1, b1});
    s.triangles.push_back({a0, b1, b0});
    s.triangle_zone.push_back(0);
    s.triangle_zone.push_back(0);
  }
  const double voxel = 0.03;
  MeshToSdfStats stats;
  const SdfFile f = convert(s, voxel, &stats);
  EXPECT_EQ(stats.sign.components, 1u);
  std::uint64_t checked = 0, wrong = 0, in_overlap = 0, n = 0;
  for (auto it = f.surface->cbeginValueOn(); it; ++it) {
    if (n++ % 16 != 0) continue;  // a spread-out sample keeps the brute force quick
    const openvdb::Vec3d w = f.surface->indexToWorld(it.getCoord());
    const double exact = test::distance_to_surface(s, {w[0], w[1], w[2]});
    if (exact < 1.0 * voxel || w[1] > 0.8) continue;  // (the bridge itself is solid too)
    const double ra = w.length(), rb = (w - openvdb::Vec3d(1, 0, 0)).length();
    const bool inside = ra < 1 || rb < 1;
    in_overlap += ra < 1 && rb < 1;
    ++checked;
    wrong += inside != (*it < 0);
  }

  EXPECT_GT(in_overlap, 100u);
  EXPECT_EQ(wrong, 0u) << "of " << checked;
}

// The unit cube [0,1]^3, facets wound outward, and with FIN a square sheet of
// no thickness standing out of its +x face into the fluid (in the plane
// z = 0.5, x from 1 to 1.4): the outside on both of the sheet's faces.
Surface cube_with_fin(bool fin) {
  Surface s;
  for (int k = 0; k < 8; ++k) s.vertices.push_back({double(k & 1), double((k >> 1) & 1), double((k >> 2) & 1)});
  const std::uint32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    s.triangles.push_back({q[0], q[1], q[2]});
    s.triangles.push_back({q[0], q[2], q[3]});
  }
  if (fin) {
    const auto base = std::uint32_t(s.vertices.size());
    for (const P3& v : {P3{1, 0.2, 0.5}, P3{1.4, 0.2, 0.5}, P3{1.4, 0.8, 0.5}, P3{1, 0.8, 0.5}}) s.vertices.push_back(v);
    s.triangles.push_back({base, base + 1, base + 2});
    s.triangles.push_back({base, base + 2, base + 3});
  }
  s.triangle_zone.assign(s.triangles.size(), 0);
  s.zone_names = {"wall"};
  return s;
}

TEST(Stl2SdfFins, SurfaceWithTheOutsideOnBothFacesGivesNoZeroOfTheField) {
  // The sheet lies on voxel centres (z = 0.5 is voxel 16 at 1/32): without
  // the correction its voxels have phi = 0 exactly, outside on both sides.
  const double voxel = 1.0 / 32;
  MeshToSdfStats clean_stats, fin_stats;
  const SdfFile clean = convert(cube_with_fin(false), voxel, &clean_stats);
  const SdfFile with_fin = convert(cube_with_fin(true), voxel, &fin_stats);
  EXPECT_EQ(clean_stats.fin_voxels, 0u);
  EXPECT_GT(fin_stats.fin_voxels, 0u);
  // On the sheet, from 3 voxels out: the distance to the cube's face, up to
  // the band's edge beyond 5 voxels. Passed from voxel to voxel, it is never
  // less than the exact distance (every point passed on lies on the cube) and
  // at most the propagation's error more.
  for (int i = 3; i <= 12; ++i) {
    const double x = 1 + i * voxel;
    const double exact = i * voxel, edge = 5 * voxel;
    for (const double y : {0.3, 0.5, 0.7}) {
      const double phi = phi_at(with_fin, {x, y, 0.5});
      EXPECT_GE(phi, std::min(exact, edge) - 1e-6 * voxel) << "x = 1 + " << i << " voxels, y = " << y;
      EXPECT_LE(phi, std::min(exact + 0.75 * voxel, edge) + 1e-6 * voxel) << "x = 1 + " << i << " voxels, y = " << y;
    }
  }
  // Everywhere else the field is the cube's alone: wherever the cube is
  // nearer than the sheet, and beside the sheet's root (within two and a half
  // voxels of the face, where the sheet meets the solid and may stay nearest)
  // it is the sheet's exact distance.
  auto acc = with_fin.surface->getConstAccessor();
  std::uint64_t compared = 0, beside_root = 0;
  for (auto it = clean.surface->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d w = clean.surface->indexToWorld(it.getCoord());
    const double dx = std::max({1 - w[0], w[0] - 1.4, 0.0}), dy = std::max({0.2 - w[1], w[1] - 0.8, 0.0});
    const double to_sheet = std::sqrt(dx * dx + dy * dy + (w[2] - 0.5) * (w[2] - 0.5));
    const float phi = acc.getValue(it.getCoord());
    if (to_sheet >= std::abs(*it)) {
      EXPECT_FLOAT_EQ(phi, *it) << w;
      ++compared;
    } else if (w[0] <= 1 + 2.5 * voxel) {
      EXPECT_NEAR(phi, to_sheet, 1e-6) << w;
      ++beside_root;
    }
  }
  EXPECT_GT(compared, 10000u);
  EXPECT_GT(beside_root, 10u);
}

TEST(Stl2SdfAccuracy, BandDistanceIsExactToAThousandthOfAVoxel) {
  const Surface s = geometry("fandisk.stl");
  const double voxel = largest_extent(s) / 128;
  const SdfFile f = convert(s, voxel);
  std::vector<openvdb::Coord> all;
  for (auto it = f.surface->cbeginValueOn(); it; ++it) all.push_back(it.getCoord());
  std::mt19937 rng(7);
  std::shuffle(all.begin(), all.end(), rng);
  all.resize(2000);
  auto acc = f.surface->getConstAccessor();
  double worst = 0;
  int wrong_sign = 0;
  for (const auto& c : all) {
    const openvdb::Vec3d w = f.surface->indexToWorld(c);
    const double exact = test::distance_to_surface(s, {w[0], w[1], w[2]});
    const float phi = acc.getValue(c);
    worst = std::max(worst, std::abs(std::abs(phi) - exact) / voxel);
    if (exact > 0.01 * voxel) {
      const int n = test::ray_crossings(s, {w[0], w[1], w[2]}, test::random_direction(rng),
                                        [](std::size_t) { return true; });
      if ((n % 2 == 1) != (phi < 0)) ++wrong_sign;
    }
  }
  EXPECT_LE(worst, 1e-3) << "largest error in voxels";  // the issue allows 0.05
  EXPECT_EQ(wrong_sign, 0);
}

// The band holds exactly the voxels closer to the surface than the band's width:
// none missing (a mesher would find holes in the band) and none beyond it.
TEST(Stl2SdfAccuracy, BandHoldsEveryVoxelWithinItsWidthAndNoOther) {
  const Surface s = geometry("fandisk.stl");
  const double voxel = largest_extent(s) / 64;
  const double band = 5;
  const SdfFile f = convert(s, voxel);
  const auto lo = s.bbox_min(), hi = s.bbox_max();
  std::mt19937 rng(11);
  auto acc = f.surface->getConstAccessor();
  int checked = 0, near = 0, wrong = 0;
  while (checked < 3000) {
    openvdb::Coord c;
    for (int a = 0; a < 3; ++a) {
      std::uniform_int_distribution<int> pick(int(std::floor(lo[a] / voxel - band - 2)),
                                              int(std::ceil(hi[a] / voxel + band + 2)));
      c[a] = pick(rng);
    }
    const openvdb::Vec3d w = f.surface->indexToWorld(c);
    const double exact = test::distance_to_surface(s, {w[0], w[1], w[2]}) / voxel;
    if (std::abs(exact - band) < 1e-4) continue;  // too close to the edge to call
    ++checked;
    near += exact < band;
    wrong += (exact < band) != acc.isValueOn(c);
  }
  EXPECT_GT(near, 300);  // the sample reaches into the band
  EXPECT_EQ(wrong, 0) << "of " << checked;
}

TEST(Stl2SdfAccuracy, BladeVolumeWithinOnePercentAtResolution256) {
  const Surface s = geometry("turbine_blade_vtk.stl.gz");
  const SdfFile f = convert(s, largest_extent(s) / 256);
  openvdb::tools::LevelSetMeasure<openvdb::FloatGrid> m(*f.surface);
  const double volume = std::abs(test::enclosed_volume(s));
  EXPECT_NEAR(m.volume(true), volume, 0.01 * volume);
}

TEST(Stl2SdfDeterminism, SameFieldAndZonesForOneAndManyThreads) {
  const Surface blob = oriented(geometry("blobby_shuffled_orientation.stl"));
  const Surface s = test::merge(blob, test::sphere(0.2 * largest_extent(blob), blob.bbox_max(), 3), 1);
  const double voxel = largest_extent(s) / 100;
  SdfFile one, many;
  {
    tbb::global_control only_one(tbb::global_control::max_allowed_parallelism, 1);
    one = convert(s, voxel);
  }
  many = convert(s, voxel);
  ASSERT_EQ(one.surface->activeVoxelCount(), many.surface->activeVoxelCount());
  const test::FieldDifferences differ = test::field_differences(one, many);
  EXPECT_EQ(differ.values, 0u);
  EXPECT_EQ(differ.zones, 0u);
  // And where fins take their distances from the bounding surface.
  SdfFile fin_one, fin_many;
  MeshToSdfStats stats;
  {
    tbb::global_control only_one(tbb::global_control::max_allowed_parallelism, 1);
    fin_one = convert(cube_with_fin(true), 1.0 / 32);
  }
  fin_many = convert(cube_with_fin(true), 1.0 / 32, &stats);
  EXPECT_GT(stats.fin_voxels, 0u);
  const test::FieldDifferences fin_differ = test::field_differences(fin_one, fin_many);
  EXPECT_EQ(fin_differ.values, 0u);
  EXPECT_EQ(fin_differ.zones, 0u);
}

TEST(Stl2SdfZones, EachBandVoxelTakesTheZoneOfItsClosestSurface) {
  const Surface s = test::merge(test::sphere(1.0, {0, 0, 0}, 3), test::sphere(1.0, {3, 0, 0}, 3), 1);
  const SdfFile f = convert(s, 0.05);
  auto zacc = f.zone->getConstAccessor();
  std::uint64_t wrong = 0, n = 0;
  for (auto it = f.surface->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d w = f.surface->indexToWorld(it.getCoord());
    const int expected = w[0] < 1.5 ? 0 : 1;
    wrong += zacc.getValue(it.getCoord()) != expected;
    ++n;
  }
  EXPECT_GT(n, 1000u);
  EXPECT_EQ(wrong, 0u);
}

}  // namespace
}  // namespace lm
