// Tests of meshcheck's judgement (tools/meshcheck/meshcheck.hpp): a clean block
// of hexes passes; each kind of broken mesh is caught by the check meant for
// it; gates fail exactly the cells beyond them; the report and the table agree.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "formats/lmsh.hpp"
#include "tests/unit/tools/block_mesh.hpp"
#include "tools/meshcheck/meshcheck.hpp"

namespace lm {
namespace {

constexpr std::int32_t kWall = 1, kInterior = 2;

// NX unit hexes in a row along x, faces oriented from owner to neighbour
// (outward on the boundary).
Mesh block(int nx) {
  Mesh m;
  const auto id = [&](int i, int j, int k) { return std::uint32_t(i + (nx + 1) * (j + 2 * k)); };
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i <= nx; ++i) m.nodes.push_back({double(i), double(j), double(k)});
  const auto face = [&](std::vector<std::uint32_t> loop, bool reverse, std::int64_t owner, std::int64_t neighbour) {
    if (reverse) std::reverse(loop.begin(), loop.end());
    m.face_nodes.insert(m.face_nodes.end(), loop.begin(), loop.end());
    m.face_offsets.push_back(m.face_nodes.size());
    m.face_owner.push_back(owner);
    m.face_neighbour.push_back(neighbour);
    m.face_zone.push_back(neighbour < 0 ? kWall : kInterior);
  };
  for (int i = 0; i <= nx; ++i)  // x faces, +x loops
    face({id(i, 0, 0), id(i, 1, 0), id(i, 1, 1), id(i, 0, 1)}, i == 0, i == 0 ? 0 : i - 1, i == 0 || i == nx ? -1 : i);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < 2; ++j) face({id(i, j, 0), id(i, j, 1), id(i + 1, j, 1), id(i + 1, j, 0)}, j == 0, i, -1);
  for (int i = 0; i < nx; ++i)
    for (int k = 0; k < 2; ++k) face({id(i, 0, k), id(i + 1, 0, k), id(i + 1, 1, k), id(i, 1, k)}, k == 0, i, -1);
  m.cell_type.assign(std::size_t(nx), CellType::Hex);
  OctKey none;
  none.level = kNoLevel;
  m.cell_key.assign(std::size_t(nx), none);
  m.cell_zone.assign(std::size_t(nx), -1);
  m.zones = {{kWall, ZoneKind::Boundary, "walls", "wall"}, {kInterior, ZoneKind::Interior, "interior", "interior"}};
  return m;
}

// Adds a boundary face of NODES owned by cell OWNER, in the wall zone.
void append_wall_face(Mesh& m, const std::vector<std::uint32_t>& nodes, std::int64_t owner) {
  m.face_nodes.insert(m.face_nodes.end(), nodes.begin(), nodes.end());
  m.face_offsets.push_back(m.face_nodes.size());
  m.face_owner.push_back(owner);
  m.face_neighbour.push_back(-1);
  m.face_zone.push_back(kWall);
}

void reverse_face(Mesh& m, std::size_t f) {
  std::reverse(m.face_nodes.begin() + std::ptrdiff_t(m.face_offsets[f]),
               m.face_nodes.begin() + std::ptrdiff_t(m.face_offsets[f + 1]));
}

TEST(Meshcheck, CleanBlockPasses) {
  const Mesh m = block(3);
  ASSERT_EQ(mesh_problem(m), "");
  const Assessment a = assess(m, QualityGates{}, 2);
  EXPECT_TRUE(a.topology.ok());
  EXPECT_TRUE(a.passed());
  for (const GateResult& g : a.gates) EXPECT_EQ(g.failing, 0u) << g.name;
  const Report r = assessment_report(m, a);
  EXPECT_DOUBLE_EQ(r["total_volume"].get<double>(), 3.0);
  EXPECT_EQ(r["cells_by_type"]["hex"].get<int>(), 3);
  EXPECT_EQ(r["worst_cells"].size(), 2u);
  EXPECT_NE(assessment_table(r).find("Mesh passes every gate."), std::string::npos);
}

TEST(Meshcheck, ReversedBoundaryFaceFailsTheTopology) {
  Mesh m = block(3);
  reverse_face(m, 0);  // x = 0, now pointing into the mesh
  const Assessment a = assess(m, QualityGates{});
  EXPECT_GE(a.topology.wrongly_oriented_faces, 1u);
  EXPECT_GT(a.topology.unmatched_boundary_edges, 0u);
  EXPECT_TRUE(a.topology.boundary_open);
  EXPECT_FALSE(a.passed());
  EXPECT_NE(assessment_table(assessment_report(m, a)).find("topology: FAILED"), std::string::npos);
}

TEST(Meshcheck, ReversedInternalFaceFailsOrientationAndNonOrthogonality) {
  Mesh m = block(3);
  reverse_face(m, 1);  // the face between cells 0 and 1
  const Assessment a = assess(m, QualityGates{});
  EXPECT_EQ(a.topology.wrongly_oriented_faces, 1u);
  EXPECT_EQ(a.topology.unmatched_boundary_edges, 0u);  // the boundary is untouched
  EXPECT_EQ(a.gates[2].failing, 1u);                   // non-orthogonality 180 degrees
  EXPECT_NEAR(a.gates[2].worst, 180.0, 1e-9);
  EXPECT_FALSE(a.passed());
}

TEST(Meshcheck, DuplicateAndUnusedNodesAndDuplicateFaces) {
  Mesh m = block(2);
  m.nodes.push_back(m.nodes[0]);  // same place as node 0, and used by no face
  Assessment a = assess(m, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_nodes, 1u);
  EXPECT_EQ(a.topology.collapsed_cells, 0u);  // no cell uses the copy
  EXPECT_EQ(a.topology.unused_nodes, 1u);
  EXPECT_FALSE(a.passed());

  // Two nodes of one cell at one place: the cell is collapsed there.
  Mesh c = block(2);
  c.nodes[1] = c.nodes[0];  // corner (1,0,0) of cell 0 moved onto (0,0,0)
  a = assess(c, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_nodes, 1u);
  EXPECT_EQ(a.topology.collapsed_cells, 1u);
  EXPECT_FALSE(a.passed());

  Mesh d = block(2);
  const std::vector<std::uint32_t> copy(d.face_nodes.begin() + std::ptrdiff_t(d.face_offsets[0]),
                                        d.face_nodes.begin() + std::ptrdiff_t(d.face_offsets[1]));
  append_wall_face(d, std::vector<std::uint32_t>(copy.rbegin(), copy.rend()), 1);  // the x = 0 face again, as cell 1's
  a = assess(d, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_faces, 1u);
  EXPECT_GE(a.topology.open_cells, 1u);
  EXPECT_FALSE(a.passed());
}

TEST(Meshcheck, GatesFailExactlyTheCellsBeyondThem) {
  Mesh m = block(3);
  // Stretch the last cell's far side: cell 2 becomes 1 x 1 x 1 -> its x = 3 corners move to x = 5.
  for (auto& x : m.nodes)
    if (x[0] == 3) x[0] = 5;
  QualityGates g;
  g.min_volume = 1.5;  // only cell 2 (volume 3) is above it
  const Assessment a = assess(m, g);
  EXPECT_EQ(a.gates[0].failing, 2u);
  EXPECT_DOUBLE_EQ(a.gates[0].worst, 1.0);
  EXPECT_TRUE(a.topology.ok());
  g = QualityGates{};
  g.max_skewness = -1;  // every internal face fails
  EXPECT_EQ(assess(m, g).gates[3].failing, 2u);
  g = QualityGates{};
  g.min_orthogonal_quality = 1.01;
  EXPECT_EQ(assess(m, g).gates[1].failing, 3u);
}

// A block of 20 x 20 x 12 hexahedra with every node moved a little (a fixed
// pseudo-random offset from its position): more faces and cells than one of
// assess()'s blocks holds, so the figures are merged from several.
Mesh jittered_block() {
  return test::block(20, 20, 12, [](const std::array<double, 3>& p) {
    std::array<double, 3> q = p;
    for (int k = 0; k < 3; ++k) {
      const double s = std::sin(12.9898 * p[0] + 78.233 * p[1] + 37.719 * p[2] + 1.7 * k) * 43758.5453;
      q[k] += 0.2 * (s - std::floor(s) - 0.5);
    }
    return q;
  });
}

template <typename Values, typename Use>
void expect_summary(const MetricSummary& s, const Values& v, const Use& use, const char* what) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0;
  std::uint64_t n = 0;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (use(i) && std::isfinite(v[i])) lo = std::min(lo, v[i]), hi = std::max(hi, v[i]), sum += v[i], ++n;
  ASSERT_GT(n, 0u) << what;
  EXPECT_EQ(s.count, n) << what;
  EXPECT_EQ(s.min, lo) << what;
  EXPECT_EQ(s.max, hi) << what;
  EXPECT_NEAR(s.mean, sum / double(n), 1e-12 * std::abs(sum / double(n)) + 1e-300) << what;
}

TEST(Meshcheck, AssessmentIsTheFullMetricsReduced) {
  const Mesh m = jittered_block();
  ASSERT_EQ(mesh_problem(m), "");
  ASSERT_GT(m.face_count(), 3 * 4096u);  // several face blocks, and cell blocks
  ASSERT_GT(m.cell_count(), 2 * 2048u);
  const QualityMetrics q = compute_quality(m);
  // Gates halfway between the best and the worst value, so that failing
  // counts and worst entities mean something.
  const auto halfway = [](const auto& v) {
    const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
    return (*lo + *hi) / 2;
  };
  QualityGates g;
  g.min_orthogonal_quality = halfway(q.fluent_orthogonal_quality);
  g.max_skewness = halfway(q.skewness);
  g.max_non_orthogonality = halfway(q.non_orthogonality_deg);
  const Assessment a = assess(m, g, 7);
  const QualitySummary& s = a.summary;
  const auto all = [](std::size_t) { return true; };
  const auto internal = [&](std::size_t f) { return m.face_neighbour[f] >= 0; };
  const auto boundary = [&](std::size_t f) { return m.face_neighbour[f] < 0; };
  expect_summary(s.volume, q.volume, all, "volume");
  expect_summary(s.orthogonal_quality, q.fluent_orthogonal_quality, all, "orthogonal quality");
  expect_summary(s.equiangle_skewness, q.fluent_equiangle_skewness, all, "equiangle skewness");
  expect_summary(s.fluent_aspect_ratio, q.fluent_aspect_ratio, all, "fluent aspect ratio");
  expect_summary(s.checkmesh_aspect_ratio, q.aspect_ratio, all, "checkMesh aspect ratio");
  expect_summary(s.non_orthogonality, q.non_orthogonality_deg, internal, "non-orthogonality");
  expect_summary(s.skewness, q.skewness, internal, "skewness");
  expect_summary(s.boundary_skewness, q.skewness, boundary, "boundary skewness");
  expect_summary(s.face_flatness, q.flatness, all, "flatness");
  expect_summary(s.volume_ratio, q.volume_ratio, internal, "volume ratio");
  EXPECT_EQ(s.equivolume_skewness.count, 0u);  // no tets
  EXPECT_EQ(s.non_orthogonality_stats.max_deg, q.non_orthogonality.max_deg);
  EXPECT_EQ(s.non_orthogonality_stats.average_deg, q.non_orthogonality.average_deg);  // serial, as checkMesh

  std::array<std::uint64_t, 10> bins{};
  for (double x : q.fluent_orthogonal_quality) ++bins[std::size_t(std::clamp(int(std::floor(x * 10)), 0, 9))];
  EXPECT_EQ(s.orthogonal_quality_histogram, bins);

  std::vector<std::size_t> order(m.cell_count());
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
    return q.fluent_orthogonal_quality[x] < q.fluent_orthogonal_quality[y];
  });
  order.resize(7);
  EXPECT_EQ(s.worst_cells, order);

  // The gates against counts from the full arrays (the first worst entity on a tie).
  std::uint64_t oq_failing = 0, skew_failing = 0, non_orth_failing = 0;
  std::int64_t skew_worst_cell = -1;
  double skew_worst = -1;
  for (std::size_t c = 0; c < m.cell_count(); ++c) oq_failing += !(q.fluent_orthogonal_quality[c] >= g.min_orthogonal_quality);
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    if (m.face_neighbour[f] < 0) continue;
    skew_failing += !(q.skewness[f] <= g.max_skewness);
    non_orth_failing += !(q.non_orthogonality_deg[f] <= g.max_non_orthogonality);
    if (q.skewness[f] > skew_worst) skew_worst = q.skewness[f], skew_worst_cell = m.face_owner[f];
  }
  ASSERT_GT(oq_failing, 0u);
  ASSERT_GT(skew_failing, 0u);
  ASSERT_GT(non_orth_failing, 0u);
  EXPECT_EQ(a.gates[1].failing, oq_failing);
  EXPECT_EQ(a.gates[1].worst, s.orthogonal_quality.min);
  EXPECT_EQ(a.gates[1].worst_cell, std::int64_t(order[0]));
  EXPECT_EQ(a.gates[2].failing, non_orth_failing);
  EXPECT_EQ(a.gates[3].failing, skew_failing);
  EXPECT_EQ(a.gates[3].worst, skew_worst);
  EXPECT_EQ(a.gates[3].worst_cell, skew_worst_cell);

  // One cell's figures are the full metrics' values, to the bit.
  for (std::size_t c = 0; c < m.cell_count(); ++c) {
    const CellFigures x = cell_figures(m, a, c);
    ASSERT_EQ(x.orthogonal_quality, q.fluent_orthogonal_quality[c]) << c;
    ASSERT_EQ(x.equiangle_skewness, q.fluent_equiangle_skewness[c]) << c;
    ASSERT_EQ(x.non_orthogonality_deg, q.cell_non_orthogonality_deg[c]) << c;
    ASSERT_EQ(x.skewness, q.cell_skewness[c]) << c;
    ASSERT_EQ(x.fluent_aspect_ratio, q.fluent_aspect_ratio[c]) << c;
    ASSERT_EQ(x.volume, q.volume[c]) << c;
  }
  const ClosureFigures closure = closure_figures(q);
  EXPECT_EQ(s.closure.open_cells, closure.open_cells);
  EXPECT_EQ(s.closure.boundary_openness, closure.boundary_openness);
  EXPECT_EQ(s.closure.pyramid_error_faces, closure.pyramid_error_faces);
  // The geometry-only verdict on the assessment's geometry is the arrays' verdict.
  EXPECT_EQ(cells_outside_gates(m, a.faces, a.cells, a.cell_faces, g), cells_outside_gates(m, q, g));
}

TEST(Meshcheck, AssessmentDoesNotDependOnTheThreadCount) {
  const Mesh m = jittered_block();
  const Assessment many = assess(m, QualityGates{}, 5);
  Report one_thread;
  {
    tbb::global_control only(tbb::global_control::max_allowed_parallelism, 1);
    one_thread = assessment_report(m, assess(m, QualityGates{}, 5));
  }
  EXPECT_EQ(assessment_report(m, many).dump(), one_thread.dump());
}

TEST(Meshcheck, ManyCoincidentNodesAndRepeatedFacesAreCountedOnce) {
  Mesh m = block(3);
  ASSERT_EQ(m.nodes[0], (std::array<double, 3>{0, 0, 0}));
  for (int k = 0; k < 5; ++k) m.nodes.push_back(m.nodes[0]);  // five copies of node 0, used by no face
  m.nodes.push_back({-0.0, 0.0, -0.0});  // the same position written with negative zeros
  Assessment a = assess(m, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_nodes, 6u);
  EXPECT_EQ(a.topology.unused_nodes, 6u);
  EXPECT_EQ(a.topology.collapsed_cells, 0u);

  // The x = 0 face twice more, once rotated and once reversed: two duplicates.
  Mesh d = block(2);
  const std::vector<std::uint32_t> face(d.face_nodes.begin() + std::ptrdiff_t(d.face_offsets[0]),
                                        d.face_nodes.begin() + std::ptrdiff_t(d.face_offsets[1]));
  std::vector<std::uint32_t> rotated(face.begin() + 1, face.end());
  rotated.push_back(face[0]);
  append_wall_face(d, rotated, 1);
  append_wall_face(d, std::vector<std::uint32_t>(face.rbegin(), face.rend()), 1);
  a = assess(d, QualityGates{});
  EXPECT_EQ(a.topology.duplicate_faces, 2u);
  // Each of the face's four edges is now used twice each way (the face, its
  // rotated copy; the side face, the reversed copy): paired, as where kept
  // cells meet along an edge. The copies' areas cancel in the cell that owns
  // them, so only the duplicate check finds them.
  EXPECT_EQ(a.topology.unmatched_boundary_edges, 0u);
  EXPECT_EQ(a.topology.open_cells, 0u);
  EXPECT_FALSE(a.passed());
}

}  // namespace
}  // namespace lm
