// Tests for tools/stl2sdf/check_input: exact defect counts on small hand-built
// surfaces, the report's JSON and summary, and the counts of the shipped test
// geometries (LM_GEOMETRY_DIR; their README lists the expected defects).
#include "tools/stl2sdf/check_input.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "formats/surface.hpp"
#include "libcommon/errors.hpp"

namespace {

lm::Surface make_surface(std::vector<std::array<double, 3>> vertices,
                         std::vector<std::array<std::uint32_t, 3>> triangles) {
  lm::Surface surface;
  surface.vertices = std::move(vertices);
  surface.triangles = std::move(triangles);
  surface.triangle_zone.assign(surface.triangles.size(), 0);
  surface.zone_names = {"wall"};
  return surface;
}

// Unit tetrahedron, every face oriented outwards.
lm::Surface tetrahedron() {
  return make_surface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}},
                      {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}});
}

// The defect counts of a report, all in one comparable value.
struct Counts {
  std::uint64_t components, open_edges, nonmanifold_edges, inconsistent_edges, open_loops,
      nonmanifold_vertices, degenerate_triangles, duplicate_triangles, self_intersecting_pairs;
  bool operator==(const Counts& o) const {
    return components == o.components && open_edges == o.open_edges &&
           nonmanifold_edges == o.nonmanifold_edges && inconsistent_edges == o.inconsistent_edges &&
           open_loops == o.open_loops && nonmanifold_vertices == o.nonmanifold_vertices &&
           degenerate_triangles == o.degenerate_triangles &&
           duplicate_triangles == o.duplicate_triangles &&
           self_intersecting_pairs == o.self_intersecting_pairs;
  }
};

void PrintTo(const Counts& c, std::ostream* os) {
  *os << "{components " << c.components << ", open " << c.open_edges << ", non-manifold "
      << c.nonmanifold_edges << ", inconsistent " << c.inconsistent_edges << ", loops "
      << c.open_loops << ", nm-vertices " << c.nonmanifold_vertices << ", degenerate "
      << c.degenerate_triangles << ", duplicate " << c.duplicate_triangles << ", intersecting "
      << c.self_intersecting_pairs << "}";
}

Counts counts_of(const lm::CheckInputReport& r) {
  return {r.components,           r.open_edges,          r.nonmanifold_edges,
          r.inconsistent_edges,   r.open_loops,          r.nonmanifold_vertices,
          r.degenerate_triangles, r.duplicate_triangles, r.self_intersecting_pairs};
}

TEST(CheckInput, ClosedTetrahedronHasNoDefects) {
  const auto report = lm::check_input(tetrahedron(), "tet");
  EXPECT_EQ(report.source, "tet");
  EXPECT_EQ(report.vertices, 4u);
  EXPECT_EQ(report.triangles, 4u);
  EXPECT_EQ(report.edges, 6u);
  EXPECT_EQ(report.coincident_vertices, 0u);
  EXPECT_EQ(counts_of(report), (Counts{1, 0, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_TRUE(report.closed());
}

TEST(CheckInput, FlippedFaceMakesItsThreeEdgesInconsistent) {
  auto surface = tetrahedron();
  surface.triangles[3] = {1, 3, 2};
  const auto report = lm::check_input(surface, "flipped");
  EXPECT_EQ(counts_of(report), (Counts{1, 0, 0, 3, 0, 0, 0, 0, 0}));
  EXPECT_TRUE(report.closed());  // orientation does not matter for closedness
}

TEST(CheckInput, OpenCubeHasOneLoopOfFourEdges) {
  // Unit cube without its top face (z = 1): two triangles each for the bottom, front
  // (y = 0), right (x = 1), back (y = 1) and left (x = 0), oriented outwards.
  const auto surface = make_surface(
      {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}},
      {{0, 2, 1}, {0, 3, 2}, {0, 1, 5}, {0, 5, 4}, {1, 2, 6},
       {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}});
  const auto report = lm::check_input(surface, "open_cube");
  EXPECT_EQ(report.edges, 17u);
  EXPECT_EQ(counts_of(report), (Counts{1, 4, 0, 0, 1, 0, 0, 0, 0}));
  EXPECT_FALSE(report.closed());
}

TEST(CheckInput, CrossingTrianglesIntersectOnce) {
  // A triangle in z = 0, and one in x = 0.5 that passes through it.
  const auto surface =
      make_surface({{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0.5, -1}, {0.5, 0.5, 1}, {0.5, -1, 0}},
                   {{0, 1, 2}, {3, 4, 5}});
  const auto report = lm::check_input(surface, "crossing");
  EXPECT_EQ(counts_of(report), (Counts{2, 6, 0, 0, 2, 0, 0, 0, 1}));
}

TEST(CheckInput, TrianglesWithOverlappingBoxesNeedNotIntersect) {
  // The second triangle lies above the first's hypotenuse, inside its bounding box.
  const auto surface =
      make_surface({{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {1.5, 1.5, -1}, {1.5, 1.5, 1}, {1.9, 1.9, 0}},
                   {{0, 1, 2}, {3, 4, 5}});
  EXPECT_EQ(lm::check_input(surface, "apart").self_intersecting_pairs, 0u);
}

TEST(CheckInput, TouchingTrianglesIntersect) {
  // Exact predicates on closed triangles: a corner on the other's edge is an intersection.
  const auto surface = make_surface(
      {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {1, 1, 0}, {1, 1, 1}, {2, 2, 1}}, {{0, 1, 2}, {3, 4, 5}});
  EXPECT_EQ(lm::check_input(surface, "touching").self_intersecting_pairs, 1u);
}

TEST(CheckInput, CoplanarFoldOverSharedEdgeIntersects) {
  // Both apexes on the same side of the shared edge 0-1, in one plane.
  const auto folded =
      make_surface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.5, 0.5, 0}}, {{0, 1, 2}, {1, 0, 3}});
  const auto report = lm::check_input(folded, "folded");
  EXPECT_EQ(report.self_intersecting_pairs, 1u);
  EXPECT_EQ(report.inconsistent_edges, 0u);  // 0->1 then 1->0: orientation is consistent

  // The same apex mirrored across the edge: a flat, valid pair.
  auto flat = folded;
  flat.vertices[3] = {0.5, -0.5, 0};
  EXPECT_EQ(lm::check_input(flat, "flat").self_intersecting_pairs, 0u);

  // Lifted off the plane: a hinge, which only touches along the edge.
  auto hinge = folded;
  hinge.vertices[3] = {0.5, 0.5, 0.25};
  EXPECT_EQ(lm::check_input(hinge, "hinge").self_intersecting_pairs, 0u);
}

TEST(CheckInput, SharedVertexPiercingAndBowtie) {
  // Two triangles meeting only at vertex 0; in the first pair the second triangle's far
  // side passes through the first triangle's interior.
  const auto pierced = make_surface(
      {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0.5, -1}, {0.5, 0.5, 1}}, {{0, 1, 2}, {0, 3, 4}});
  const auto report = lm::check_input(pierced, "pierced");
  EXPECT_EQ(report.self_intersecting_pairs, 1u);
  // Either way the two triangles around vertex 0 share no edge there: two fans, and
  // the open edges form two loops through that vertex.
  EXPECT_EQ(counts_of(report), (Counts{2, 6, 0, 0, 2, 1, 0, 0, 1}));

  auto bowtie = pierced;
  bowtie.vertices[3] = {-1, 0, 1};
  bowtie.vertices[4] = {-1, -1, 1};
  EXPECT_EQ(counts_of(lm::check_input(bowtie, "bowtie")), (Counts{2, 6, 0, 0, 2, 1, 0, 0, 0}));
}

TEST(CheckInput, DuplicateFaceIsCountedOnceAndOverlapsItsOriginal) {
  auto surface = tetrahedron();
  surface.triangles.push_back({3, 2, 1});  // face 3 again, reversed
  const auto report = lm::check_input(surface, "dup");
  EXPECT_EQ(report.duplicate_triangles, 1u);
  EXPECT_EQ(report.nonmanifold_edges, 3u);  // the copied face's edges are used three times
  EXPECT_EQ(report.open_edges, 0u);
  EXPECT_EQ(report.self_intersecting_pairs, 1u);  // only the copy and its original
  EXPECT_EQ(report.components, 1u);
  EXPECT_FALSE(report.closed());
}

TEST(CheckInput, DegenerateTrianglesAreCountedAndSkipped) {
  const auto surface = make_surface({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}},
                                    {{0, 1, 2},    // collinear corners
                                     {3, 3, 0},    // repeated index
                                     {0, 2, 1}});  // collinear, and overlapping the first
  const auto report = lm::check_input(surface, "degenerate");
  EXPECT_EQ(report.degenerate_triangles, 3u);
  EXPECT_EQ(report.duplicate_triangles, 1u);      // {0,1,2} twice
  EXPECT_EQ(report.self_intersecting_pairs, 0u);  // degenerate triangles take no part
  // The collinear pair joins through its edges; the repeated-index one stands alone.
  EXPECT_EQ(report.components, 2u);
  EXPECT_EQ(report.edges, 3u);
  EXPECT_EQ(report.inconsistent_edges, 0u);
}

TEST(CheckInput, CoincidentVerticesAreWelded) {
  // Two triangles of a square whose diagonal corners are stored twice.
  const auto surface = make_surface(
      {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {3, 4, 5}});
  const auto report = lm::check_input(surface, "seam");
  EXPECT_EQ(report.coincident_vertices, 2u);
  EXPECT_EQ(report.edges, 5u);
  EXPECT_EQ(counts_of(report), (Counts{1, 4, 0, 0, 1, 0, 0, 0, 0}));
}

TEST(CheckInput, VertexIndexOutOfRangeThrows) {
  const auto surface = make_surface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 3}});
  EXPECT_THROW(lm::check_input(surface, "bad"), lm::BadInputError);
}

TEST(CheckInput, JsonHasOneKeyPerField) {
  auto surface = tetrahedron();
  surface.triangles[3] = {1, 3, 2};
  const auto json = nlohmann::json::parse(lm::check_input(surface, "tet.stl").to_json());
  EXPECT_EQ(json.at("source"), "tet.stl");
  EXPECT_EQ(json.at("triangles"), 4);
  EXPECT_EQ(json.at("inconsistent_edges"), 3);
  EXPECT_EQ(json.at("closed"), true);
  for (const char* key :
       {"vertices", "coincident_vertices", "edges", "components", "open_edges", "nonmanifold_edges",
        "open_loops", "nonmanifold_vertices", "degenerate_triangles", "duplicate_triangles",
        "self_intersecting_pairs"}) {
    EXPECT_TRUE(json.contains(key)) << key;
  }
  for (const auto& item : json.items()) EXPECT_FALSE(item.value().is_structured()) << item.key();
}

TEST(CheckInput, SummaryIsOneLine) {
  auto surface = tetrahedron();
  surface.triangles[3] = {1, 3, 2};
  const std::string line = lm::check_input(surface, "tet.stl").summary();
  EXPECT_EQ(line,
            "tet.stl: 4 triangles in 1 components; 0 open edges, 0 non-manifold edges, "
            "3 inconsistently oriented edges, 0 degenerate, 0 duplicate, "
            "0 self-intersecting pairs");
}

// The shipped geometries, against the counts in their README. The build defines
// LM_GEOMETRY_DIR; without it these tests skip.
#ifdef LM_GEOMETRY_DIR
constexpr const char* kGeometryDir = LM_GEOMETRY_DIR;
#else
constexpr const char* kGeometryDir = nullptr;
#endif

class ShippedGeometry : public ::testing::Test {
 protected:
  void SetUp() override {
    if (kGeometryDir == nullptr) GTEST_SKIP() << "LM_GEOMETRY_DIR is not defined";
  }
  static lm::CheckInputReport check(const std::string& name) {
    return lm::check_input(lm::read_surface(std::string(kGeometryDir) + "/" + name), name);
  }
};

TEST_F(ShippedGeometry, NasaBladeSelfIntersects) {
  const auto r = check("nasa_pyturbo_blade_selfintersecting.stl");
  EXPECT_EQ(r.triangles, 14240u);
  EXPECT_TRUE(r.closed());
  // 1 body + the 4 repeated-index triangles, which join nothing through edges.
  EXPECT_EQ(counts_of(r), (Counts{5, 0, 0, 0, 0, 0, 4, 2, 83580}));
}

TEST_F(ShippedGeometry, UtahTeapotIsOpen) {
  const auto r = check("utah_teapot.obj");
  EXPECT_EQ(r.triangles, 6320u);
  EXPECT_EQ(r.coincident_vertices, 403u);  // patch seams repeat positions; welded
  EXPECT_FALSE(r.closed());
  EXPECT_EQ(counts_of(r), (Counts{4, 160, 0, 0, 6, 1, 0, 0, 161}));
}

TEST_F(ShippedGeometry, BlobbyIsClosedButShuffled) {
  const auto r = check("blobby_shuffled_orientation.stl");
  EXPECT_EQ(r.triangles, 4050u);
  EXPECT_EQ(r.edges, 6075u);
  EXPECT_TRUE(r.closed());
  EXPECT_EQ(counts_of(r), (Counts{1, 0, 0, 3069, 0, 0, 0, 0, 0}));
}

TEST_F(ShippedGeometry, CleanSurfacesHaveNoDefects) {
  const struct {
    const char* name;
    std::uint64_t triangles;
  } clean[] = {
      {"turbine_blade_vtk.stl.gz", 199034}, {"flange.stl.gz", 6468}, {"fandisk.stl", 12946}};
  for (const auto& geometry : clean) {
    const auto r = check(geometry.name);
    EXPECT_EQ(r.triangles, geometry.triangles) << geometry.name;
    EXPECT_TRUE(r.closed()) << geometry.name;
    EXPECT_EQ(counts_of(r), (Counts{1, 0, 0, 0, 0, 0, 0, 0, 0})) << geometry.name;
  }
}

}  // namespace
