// Tests of formats/fluent_msh_read.hpp: the two-hex example of FLUENT-MSH.md §9
// and its ASCII, ANSYS-binary and foamMeshToFluent-style variants; a round
// trip through write_fluent_msh (ASCII and binary) of a mesh with hexes, a
// pyramid and a polyhedron; one test per kind of bad input; truncation at
// every byte and random corruption (only lm::Error may come out).

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "formats/fluent_msh.hpp"
#include "formats/fluent_msh_read.hpp"
#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

Vec sub(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec cross(const Vec& a, const Vec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Signed cell volumes by the divergence theorem: each face, fanned into
// triangles from its first node, adds p0.(pi x pi+1)/6 to its owner (its
// normal points out of the owner) and subtracts it from its neighbour.
std::vector<double> volumes(const Mesh& m) {
  std::vector<double> v(m.cell_count(), 0.0);
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    const auto a = m.face_offsets[f], b = m.face_offsets[f + 1];
    const Vec& p0 = m.nodes[m.face_nodes[a]];
    double s = 0;
    for (auto k = a + 1; k + 1 < b; ++k)
      s += dot(p0, cross(m.nodes[m.face_nodes[k]], m.nodes[m.face_nodes[k + 1]])) / 6;
    v[std::size_t(m.face_owner[f])] += s;
    if (m.face_neighbour[f] >= 0) v[std::size_t(m.face_neighbour[f])] -= s;
  }
  return v;
}

Vec face_normal(const Mesh& m, std::size_t f) {  // Newell
  Vec n{0, 0, 0};
  const auto a = m.face_offsets[f], b = m.face_offsets[f + 1];
  for (auto k = a; k < b; ++k) {
    const Vec& p = m.nodes[m.face_nodes[k]];
    const Vec& q = m.nodes[m.face_nodes[k + 1 < b ? k + 1 : a]];
    n = {n[0] + (p[1] - q[1]) * (p[2] + q[2]), n[1] + (p[2] - q[2]) * (p[0] + q[0]),
         n[2] + (p[0] - q[0]) * (p[1] + q[1])};
  }
  return n;
}

Vec face_center(const Mesh& m, std::size_t f) {
  Vec c{0, 0, 0};
  const auto a = m.face_offsets[f], b = m.face_offsets[f + 1];
  for (auto k = a; k < b; ++k)
    for (int i = 0; i < 3; ++i) c[std::size_t(i)] += m.nodes[m.face_nodes[k]][std::size_t(i)] / double(b - a);
  return c;
}

std::vector<Vec> cell_centers(const Mesh& m) {  // mean of face centres: inside a convex cell
  std::vector<Vec> c(m.cell_count(), Vec{0, 0, 0});
  std::vector<int> n(m.cell_count(), 0);
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    const Vec fc = face_center(m, f);
    for (std::int64_t cell : {m.face_owner[f], m.face_neighbour[f]}) {
      if (cell < 0) continue;
      for (int i = 0; i < 3; ++i) c[std::size_t(cell)][std::size_t(i)] += fc[std::size_t(i)];
      ++n[std::size_t(cell)];
    }
  }
  for (std::size_t i = 0; i < c.size(); ++i)
    for (auto& x : c[i]) x /= n[i];
  return c;
}

// Every boundary normal points out of its owner, every interior one from
// owner to neighbour.
void expect_outward(const Mesh& m) {
  const auto cc = cell_centers(m);
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    const Vec n = face_normal(m, f);
    const Vec own = cc[std::size_t(m.face_owner[f])];
    const Vec dir =
        m.face_neighbour[f] < 0 ? sub(face_center(m, f), own) : sub(cc[std::size_t(m.face_neighbour[f])], own);
    EXPECT_GT(dot(n, dir), 0) << "face " << f;
  }
}

const MeshZone* zone(const Mesh& m, std::int32_t id) {
  for (const auto& z : m.zones)
    if (z.id == id) return &z;
  return nullptr;
}

// ---- The two-hex example (FLUENT-MSH.md §9) --------------------------------

const std::string kTwoHex = R"MSH((0 "two-hex example for mesh2fluent: x 0..2, y 0..1, z 0..1")
(1 "hand written reference file")
(2 3)
(10 (0 1 c 0 3))
(12 (0 1 2 0))
(13 (0 1 b 0))
(10 (1 1 c 1 3)(
0.0 0.0 0.0
1.0 0.0 0.0
2.0 0.0 0.0
0.0 1.0 0.0
1.0 1.0 0.0
2.0 1.0 0.0
0.0 0.0 1.0
1.0 0.0 1.0
2.0 0.0 1.0
0.0 1.0 1.0
1.0 1.0 1.0
2.0 1.0 1.0
))
(12 (2 1 2 1 4))
(13 (3 1 1 2 4)(
2 5 b 8 2 1
))
(13 (a 2 9 3 4)(
1 7 8 2 1 0
4 5 b a 1 0
1 2 5 4 1 0
7 a b 8 1 0
2 8 9 3 2 0
5 6 c b 2 0
2 3 6 5 2 0
8 b c 9 2 0
))
(13 (b a a a 4)(
1 4 a 7 1 0
))
(13 (c b b 5 4)(
3 9 c 6 2 0
))
(45 (2 fluid fluid)())
(45 (3 interior int_fluid)())
(45 (10 wall walls)())
(45 (11 velocity-inlet inlet)())
(45 (12 pressure-outlet outlet)())
)MSH";

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

std::string replaced_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t at = 0; (at = s.find(from, at)) != std::string::npos; at += to.size())
    s.replace(at, from.size(), to);
  return s;
}

// The expectations of §9. NAMES: the 45 sections' names and ids are those of
// the example (variants written in another style have their own).
void check_two_hex(const Mesh& m, bool names = true) {
  ASSERT_EQ(mesh_problem(m), "");
  ASSERT_EQ(m.nodes.size(), 12u);
  for (std::size_t i = 0; i < 12; ++i) {
    const Vec want{double(i % 3), double((i / 3) % 2), double(i / 6)};
    EXPECT_EQ(m.nodes[i], want) << "node " << i;
  }
  ASSERT_EQ(m.face_count(), 11u);
  ASSERT_EQ(m.cell_count(), 2u);
  EXPECT_EQ(m.cell_type, (std::vector<CellType>{CellType::Hex, CellType::Hex}));
  for (const OctKey& k : m.cell_key) EXPECT_EQ(k, (OctKey{0, 0, kNoLevel}));
  EXPECT_TRUE(m.provenance.empty());
  EXPECT_TRUE(m.fields.empty());
  // Face 1 "2 5 b 8 2 1": c0 = 2 is the neighbour, so the loop is kept.
  EXPECT_EQ(std::vector<std::uint32_t>(m.face_nodes.begin(), m.face_nodes.begin() + 4),
            (std::vector<std::uint32_t>{1, 4, 10, 7}));
  EXPECT_EQ(m.face_owner[0], 0);
  EXPECT_EQ(m.face_neighbour[0], 1);
  // Face 2 "1 7 8 2 1 0": a boundary face, reversed.
  EXPECT_EQ(std::vector<std::uint32_t>(m.face_nodes.begin() + 4, m.face_nodes.begin() + 8),
            (std::vector<std::uint32_t>{1, 7, 6, 0}));
  EXPECT_EQ(m.face_owner[1], 0);
  EXPECT_EQ(m.face_neighbour[1], -1);
  for (std::size_t f = 1; f < 11; ++f) EXPECT_EQ(m.face_neighbour[f], -1);
  const auto v = volumes(m);
  EXPECT_DOUBLE_EQ(v[0], 1.0);
  EXPECT_DOUBLE_EQ(v[1], 1.0);
  expect_outward(m);
  ASSERT_EQ(m.zones.size(), 5u);
  const std::int32_t cz = m.cell_zone[0];
  EXPECT_EQ(m.cell_zone[1], cz);
  ASSERT_NE(zone(m, cz), nullptr);
  EXPECT_EQ(zone(m, cz)->kind, ZoneKind::Cell);
  EXPECT_EQ(zone(m, cz)->bc_type, "fluid");
  // Face zones: 1 interior face, 8 walls, 1 inlet, 1 outlet.
  const auto z = [&](std::size_t f) { return zone(m, m.face_zone[f]); };
  ASSERT_NE(z(0), nullptr);
  EXPECT_EQ(z(0)->kind, ZoneKind::Interior);
  EXPECT_EQ(z(0)->bc_type, "interior");
  for (std::size_t f = 1; f < 9; ++f) {
    EXPECT_EQ(m.face_zone[f], m.face_zone[1]);
    EXPECT_EQ(z(f)->kind, ZoneKind::Boundary);
    EXPECT_EQ(z(f)->bc_type, "wall");
  }
  EXPECT_EQ(z(9)->bc_type, "velocity-inlet");
  EXPECT_EQ(z(9)->kind, ZoneKind::Boundary);
  EXPECT_EQ(z(10)->bc_type, "pressure-outlet");
  if (!names) return;
  EXPECT_EQ(cz, 2);
  EXPECT_EQ(zone(m, 2)->name, "fluid");
  EXPECT_EQ(m.face_zone[0], 3);
  EXPECT_EQ(zone(m, 3)->name, "int_fluid");
  EXPECT_EQ(m.face_zone[1], 10);
  EXPECT_EQ(zone(m, 10)->name, "walls");
  EXPECT_EQ(m.face_zone[9], 11);
  EXPECT_EQ(zone(m, 11)->name, "inlet");
  EXPECT_EQ(m.face_zone[10], 12);
  EXPECT_EQ(zone(m, 12)->name, "outlet");
}

TEST(FluentMshRead, TwoHexExample) { check_two_hex(read_fluent_msh_bytes(kTwoHex, "two_hex.msh")); }

TEST(FluentMshRead, TwoHexCrlfUpperCaseCommentsUnknownSections) {
  std::string s = replaced_all(kTwoHex, "\n", "\r\n");
  s = replaced(s, "(13 (a 2 9 3 4)(", "(0 \"a comment (with parentheses)\")\r\n(13 (A 2 9 3 4)(");
  s = replaced(s, "5 6 c b 2 0", "5 6 C B 2 0");
  s = replaced(s, "(2 3)", "(0 \"dims\")(2 3)(64 (1 (\"a)b\" 2) 3))\r\n(4 (60 0 0 1 2 4 4 4 8 4 8 4))");
  // An unknown binary section whose bytes hold unbalanced parentheses, and a
  // periodic-shadow section (skipped).
  s = replaced(s, "(45 (2 fluid",
               std::string("(2040 (1 2)(\x01)))(((\x02)\nEnd of Binary Section   2040)\r\n") +
                   "(18 (1 1 b c)(\r\n1 2\r\n))\r\n(45 (2 fluid");
  s += "(0 \"trailing comment\")\r\n";
  check_two_hex(read_fluent_msh_bytes(s, "crlf.msh"));
}

TEST(FluentMshRead, TwoHexZoneSectionsWithDomainIdAndConditions) {
  std::string s = replaced(kTwoHex, "(45 (2 fluid fluid)())",
                           "(39 (2 fluid fluid 1)(\n(material . air)\n(name \"x ) y\")\n(sources? . #f)\n))");
  s = replaced(s, "(45 (10 wall walls)())", "(39 (10 wall walls 1)((thermal . 0)))");
  s = replaced(s, "(45 (11 velocity-inlet inlet)())", "(45 (11 VELOCITY-INLET inlet 1)())");
  check_two_hex(read_fluent_msh_bytes(s, "zones39.msh"));
}

TEST(FluentMshRead, TwoHexFourFieldDeclarationsAndOtherCellOrders) {
  std::string s = replaced(kTwoHex, "(10 (0 1 c 0 3))", "(10 (0 1 c 0))");
  s = replaced(s, "(12 (0 1 2 0))", "(12 (0 1 2 0 0))");
  s = replaced(s, "(13 (0 1 b 0))", "(13 (0 1 b 0 0))");
  // The interior face with c0 < c1 (loop reversed), a boundary face with c0 = 0.
  s = replaced(s, "2 5 b 8 2 1", "8 b 5 2 1 2");
  s = replaced(s, "1 4 a 7 1 0", "7 a 4 1 0 1");
  // Face zones out of order in the file.
  const std::string outlet = "(13 (c b b 5 4)(\n3 9 c 6 2 0\n))\n";
  s = replaced(s, outlet, "");
  s = replaced(s, "(13 (3 1 1 2 4)(", outlet + "(13 (3 1 1 2 4)(");
  check_two_hex(read_fluent_msh_bytes(s, "variants.msh"));
}

// In the style of OpenFOAM's foamMeshToFluent: mixed face zones with counts,
// c0 the higher cell, a mixed cell zone with a body, 39 sections.
// OpenFOAM v1912's foamMeshToFluent closes a mixed cell zone's body with an
// extra empty group: "(12 (1 1 2 1 0)(\n 4 4)())".
TEST(FluentMshRead, TwoHexMixedCellBodyWithTrailingEmptyGroup) {
  const std::string s = replaced(kTwoHex, "(12 (2 1 2 1 4))", "(12 (2 1 2 1 0)(\n 4 4)())");
  check_two_hex(read_fluent_msh_bytes(s, "two_hex.msh"));
}

TEST(FluentMshRead, TwoHexFoamMeshToFluentStyle) {
  const std::string s = R"MSH((0 "FOAM to Fluent Mesh File")

(0 "Dimension:")
(2 3)

(0 "Grid dimensions:")
(10 (0 1 c 0 3))
(12 (0 1 2 0 0))
(13 (0 1 b 0 0))

(10 (1 1 c 1 3)
(
0 0 0
1 0 0
2 0 0
0 1 0
1 1 0
2 1 0
0 0 1
1 0 1
2 0 1
0 1 1
1 1 1
2 1 1
))

(13 (2 1 1 2 0)
(
  4 2 5 b 8 2 1
))

(13 (a 2 9 3 0)
(
  4 1 7 8 2 1 0
  4 4 5 b a 1 0
  4 1 2 5 4 1 0
  4 7 a b 8 1 0
  4 2 8 9 3 2 0
  4 5 6 c b 2 0
  4 2 3 6 5 2 0
  4 8 b c 9 2 0
))

(13 (b a a 4 0)
(
  4 1 4 a 7 1 0
))

(13 (c b b 4 0)
(
  4 3 9 c 6 2 0
))

(12 (1 1 2 1 0)(
 4 4
))

(39 (1 fluid fluid-1)())
(39 (2 interior interior-1)())
(39 (10 wall movingWall)())
(39 (11 velocity-inlet inlet)())
(39 (12 pressure-outlet outlet)())
)MSH";
  const Mesh m = read_fluent_msh_bytes(s, "foam.msh");
  check_two_hex(m, false);
  EXPECT_EQ(zone(m, 1)->name, "fluid-1");
  EXPECT_EQ(zone(m, 2)->name, "interior-1");
  EXPECT_EQ(zone(m, 10)->name, "movingWall");
}

// ---- ANSYS-style binary -----------------------------------------------------

template <typename T>
void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // the tests run little-endian
  s.append(b, sizeof(T));
}

struct HexFace {
  std::int32_t zone;
  std::array<std::int32_t, 6> v;  // 4 nodes, c0, c1
};
const std::vector<HexFace> kTwoHexFaces = {
    {3, {2, 5, 11, 8, 2, 1}},   {10, {1, 7, 8, 2, 1, 0}},  {10, {4, 5, 11, 10, 1, 0}}, {10, {1, 2, 5, 4, 1, 0}},
    {10, {7, 10, 11, 8, 1, 0}}, {10, {2, 8, 9, 3, 2, 0}},  {10, {5, 6, 12, 11, 2, 0}}, {10, {2, 3, 6, 5, 2, 0}},
    {10, {8, 11, 12, 9, 2, 0}}, {11, {1, 4, 10, 7, 1, 0}}, {12, {3, 9, 12, 6, 2, 0}}};

// The two hexes with binary nodes (PRECISION 2010 float32 or 3010 float64)
// and binary faces (FACE_SECTION 2013 or 3013, int32), in the layout of
// ANSYS Meshing: header, newline, '(' and data, ')', newline, trailer.
std::string ansys_binary(int node_section, int face_section, const std::string& spaces = "   ") {
  std::string s = "(0 \"machine configuration:\")\n(4 (60 0 0 1 2 4 4 4 8 4 8 4))\n(2 3)\n";
  s += "(10 (0 1 c 0))\n(13 (0 1 b 0))\n(12 (0 1 2 0))\n";
  s += "(" + std::to_string(node_section) + " (1 1 c 1 3)\n(";
  for (int i = 0; i < 12; ++i)
    for (double x : {double(i % 3), double((i / 3) % 2), double(i / 6)}) {
      if (node_section == 2010)
        put(s, float(x));
      else
        put(s, x);
    }
  s += ")\nEnd of Binary Section" + spaces + std::to_string(node_section) + ")\n";
  s += "(12 (2 1 2 1 4))\n";
  const std::vector<std::array<int, 4>> zones = {{3, 1, 1, 2}, {10, 2, 9, 3}, {11, 10, 10, 10}, {12, 11, 11, 5}};
  for (const auto& z : zones) {
    char head[64];
    std::snprintf(head, sizeof head, "(%d (%x %x %x %x 4)\n(", face_section, z[0], z[1], z[2], z[3]);
    s += head;
    for (const HexFace& f : kTwoHexFaces)
      if (f.zone == z[0])
        for (std::int32_t v : f.v) put(s, v);
    s += ")\nEnd of Binary Section" + spaces + std::to_string(face_section) + ")\n";
  }
  s += "(45 (2 fluid fluid)())\n(45 (3 interior int_fluid)())\n(45 (10 wall walls)())\n";
  s += "(45 (11 velocity-inlet inlet)())\n(45 (12 pressure-outlet outlet)())\n";
  return s;
}

TEST(FluentMshRead, TwoHexAnsysBinary) {
  check_two_hex(read_fluent_msh_bytes(ansys_binary(3010, 3013), "bin_ansys.msh"));
  check_two_hex(read_fluent_msh_bytes(ansys_binary(3010, 2013), "bin_2013.msh"));
  check_two_hex(read_fluent_msh_bytes(ansys_binary(2010, 2013, " "), "bin_f32.msh"));
}

// ---- Round trip through write_fluent_msh -------------------------------------

// Builds a mesh from cells given by their outward face loops: a loop met a
// second time is the face shared with the earlier cell (zone 1, interior).
struct Builder {
  Mesh m;
  std::map<std::vector<std::uint32_t>, std::size_t> seen;
  void cell(const std::vector<std::vector<std::uint32_t>>& faces, const std::vector<std::int32_t>& zones, CellType t,
            std::int32_t cell_zone) {
    const auto c = std::int64_t(m.cell_type.size());
    for (std::size_t i = 0; i < faces.size(); ++i) {
      auto key = faces[i];
      std::sort(key.begin(), key.end());
      const auto it = seen.find(key);
      if (it != seen.end()) {
        m.face_neighbour[it->second] = c;
        m.face_zone[it->second] = 1;
        continue;
      }
      seen[key] = m.face_count();
      m.face_nodes.insert(m.face_nodes.end(), faces[i].begin(), faces[i].end());
      m.face_offsets.push_back(m.face_nodes.size());
      m.face_owner.push_back(c);
      m.face_neighbour.push_back(-1);
      m.face_zone.push_back(zones[i]);
    }
    m.cell_type.push_back(t);
    m.cell_key.push_back(OctKey{0, 0, kNoLevel});
    m.cell_zone.push_back(cell_zone);
  }
};

// 2x2x1 unit hexes; a pyramid under hex (0,0); over x in [1,2] a polyhedron
// of height 1 whose bottom is split in two (hanging nodes): pentagons on its
// x sides. Cell zones interleave (the writer renumbers); the inlet zone mixes
// triangles and a quad, the walls quads and pentagons.
Mesh sample_mesh() {
  Builder b;
  Mesh& m = b.m;
  const auto g = [](std::uint32_t i, std::uint32_t j, std::uint32_t k) { return i + 3 * (j + 3 * k); };
  for (std::uint32_t k = 0; k < 2; ++k)
    for (std::uint32_t j = 0; j < 3; ++j)
      for (std::uint32_t i = 0; i < 3; ++i) m.nodes.push_back({double(i), double(j), double(k)});
  m.nodes.push_back({1, 0, 2});       // 18
  m.nodes.push_back({2, 0, 2});       // 19
  m.nodes.push_back({1, 2, 2});       // 20
  m.nodes.push_back({2, 2, 2});       // 21
  m.nodes.push_back({0.5, 0.5, -1});  // 22, the apex
  const std::int32_t kWalls = 4, kInlet = 2, kOutlet = 3, kFluid = 20, kBlock = 21;
  const auto hex = [&](std::uint32_t a, std::uint32_t c) {
    const auto h = [&](std::uint32_t di, std::uint32_t dj, std::uint32_t dk) { return g(a + di, c + dj, dk); };
    b.cell({{h(0, 0, 0), h(0, 0, 1), h(0, 1, 1), h(0, 1, 0)},
            {h(1, 0, 0), h(1, 1, 0), h(1, 1, 1), h(1, 0, 1)},
            {h(0, 0, 0), h(1, 0, 0), h(1, 0, 1), h(0, 0, 1)},
            {h(0, 1, 0), h(0, 1, 1), h(1, 1, 1), h(1, 1, 0)},
            {h(0, 0, 0), h(0, 1, 0), h(1, 1, 0), h(1, 0, 0)},
            {h(0, 0, 1), h(1, 0, 1), h(1, 1, 1), h(0, 1, 1)}},
           std::vector<std::int32_t>(6, kWalls), CellType::Hex, kFluid);
  };
  hex(0, 0);
  {  // the pyramid: base into hex (0,0), triangles (a, apex, b) outward
    const std::vector<std::uint32_t> base = {g(0, 0, 0), g(1, 0, 0), g(1, 1, 0), g(0, 1, 0)};
    std::vector<std::vector<std::uint32_t>> faces = {base};
    for (std::size_t i = 0; i < 4; ++i) faces.push_back({base[i], 22, base[(i + 1) % 4]});
    b.cell(faces, {kWalls, kInlet, kInlet, kInlet, kInlet}, CellType::Pyramid, kBlock);
  }
  hex(1, 0);
  b.cell({{g(1, 0, 1), g(1, 1, 1), g(2, 1, 1), g(2, 0, 1)},
          {g(1, 1, 1), g(1, 2, 1), g(2, 2, 1), g(2, 1, 1)},
          {18, 19, 21, 20},
          {g(1, 0, 1), 18, 20, g(1, 2, 1), g(1, 1, 1)},
          {g(2, 0, 1), g(2, 1, 1), g(2, 2, 1), 21, 19},
          {g(1, 0, 1), g(2, 0, 1), 19, 18},
          {g(1, 2, 1), 20, 21, g(2, 2, 1)}},
         {kWalls, kWalls, kOutlet, kWalls, kWalls, kInlet, kWalls}, CellType::Polyhedron, kBlock);
  hex(0, 1);
  hex(1, 1);
  m.zones = {{1, ZoneKind::Interior, "interior", "interior"},
             {kInlet, ZoneKind::Boundary, "inlet", "velocity-inlet"},
             {kOutlet, ZoneKind::Boundary, "outlet", "pressure-outlet"},
             {kWalls, ZoneKind::Boundary, "walls", "wall"},
             {kFluid, ZoneKind::Cell, "fluid", "fluid"},
             {kBlock, ZoneKind::Cell, "block", "solid"}};
  return m;
}

std::string write_fluent(const Mesh& m, bool binary) {
  std::ostringstream out;
  FluentWriteOptions options;
  options.binary = binary;
  options.comments = {"round trip test"};
  write_fluent_msh(m, out, options, fluent_zone_names(m));
  return out.str();
}

std::string zone_name(const Mesh& m, std::int32_t id) {
  const MeshZone* z = zone(m, id);
  return z ? z->name : "?";
}

// The cell of B that is cell c of A, matched by the set of their nodes.
std::vector<std::int64_t> cell_map(const Mesh& a, const Mesh& b) {
  const auto signatures = [](const Mesh& m) {
    std::vector<std::set<std::uint32_t>> s(m.cell_count());
    for (std::size_t f = 0; f < m.face_count(); ++f)
      for (auto k = m.face_offsets[f]; k < m.face_offsets[f + 1]; ++k)
        for (std::int64_t c : {m.face_owner[f], m.face_neighbour[f]})
          if (c >= 0) s[std::size_t(c)].insert(m.face_nodes[k]);
    return s;
  };
  const auto sa = signatures(a), sb = signatures(b);
  std::map<std::set<std::uint32_t>, std::int64_t> where;
  for (std::size_t c = 0; c < sb.size(); ++c) where[sb[c]] = std::int64_t(c);
  std::vector<std::int64_t> map;
  for (const auto& s : sa) map.push_back(where.count(s) ? where[s] : -1);
  return map;
}

// The faces of M as (loop, cell it points out of, other cell, zone name),
// cells renumbered by TO (identity when empty), normalised so that the first
// cell is the lower one and the loop starts at its smallest node.
using FaceKey = std::tuple<std::vector<std::uint32_t>, std::int64_t, std::int64_t, std::string>;
std::vector<FaceKey> face_keys(const Mesh& m, const std::vector<std::int64_t>& to) {
  std::vector<FaceKey> keys;
  for (std::size_t f = 0; f < m.face_count(); ++f) {
    std::vector<std::uint32_t> loop(m.face_nodes.begin() + std::ptrdiff_t(m.face_offsets[f]),
                                    m.face_nodes.begin() + std::ptrdiff_t(m.face_offsets[f + 1]));
    std::int64_t a = m.face_owner[f], b = m.face_neighbour[f];
    if (!to.empty()) {
      a = to[std::size_t(a)];
      if (b >= 0) b = to[std::size_t(b)];
    }
    if (b >= 0 && a > b) {
      std::swap(a, b);
      std::reverse(loop.begin(), loop.end());
    }
    std::rotate(loop.begin(), std::min_element(loop.begin(), loop.end()), loop.end());
    keys.emplace_back(loop, a, b, zone_name(m, m.face_zone[f]));
  }
  std::sort(keys.begin(), keys.end());
  return keys;
}

void expect_round_trip(const Mesh& original, const Mesh& back) {
  ASSERT_EQ(mesh_problem(back), "");
  EXPECT_EQ(back.nodes, original.nodes);  // exactly
  ASSERT_EQ(back.face_count(), original.face_count());
  ASSERT_EQ(back.cell_count(), original.cell_count());
  // back's cell map[c] is original's cell c; invert it to renumber back's cells.
  const auto map = cell_map(original, back);
  std::vector<std::int64_t> to_original(back.cell_count(), -1);
  for (std::size_t c = 0; c < map.size(); ++c) {
    ASSERT_GE(map[c], 0) << "cell " << c << " has no counterpart";
    to_original[std::size_t(map[c])] = std::int64_t(c);
  }
  EXPECT_EQ(face_keys(back, to_original), face_keys(original, {}));
  const auto va = volumes(original), vb = volumes(back);
  for (std::size_t c = 0; c < map.size(); ++c) {
    const auto d = std::size_t(map[c]);
    EXPECT_NEAR(vb[d], va[c], 1e-12) << "cell " << c;
    EXPECT_EQ(back.cell_type[d], original.cell_type[c]) << "cell " << c;
    EXPECT_EQ(zone_name(back, back.cell_zone[d]), zone_name(original, original.cell_zone[c]));
  }
  std::set<std::tuple<std::string, std::string, ZoneKind>> za, zb;
  for (const auto& z : original.zones) za.emplace(z.name, z.bc_type, z.kind);
  for (const auto& z : back.zones) zb.emplace(z.name, z.bc_type, z.kind);
  EXPECT_EQ(zb, za);
  expect_outward(back);
}

TEST(FluentMshRead, SampleMeshIsValid) {
  const Mesh m = sample_mesh();
  ASSERT_EQ(mesh_problem(m), "");
  const auto v = volumes(m);
  EXPECT_EQ(v, (std::vector<double>{1, 1.0 / 3, 1, 2, 1, 1}));
  expect_outward(m);
}

TEST(FluentMshRead, RoundTripAscii) {
  const Mesh m = sample_mesh();
  const std::string text = write_fluent(m, false);
  ASSERT_NE(text.find("(12 ("), std::string::npos);
  expect_round_trip(m, read_fluent_msh_bytes(text, "rt.msh"));
}

TEST(FluentMshRead, RoundTripBinary) {
  const Mesh m = sample_mesh();
  const std::string bytes = write_fluent(m, true);
  ASSERT_NE(bytes.find("(3010 "), std::string::npos);
  ASSERT_NE(bytes.find("(2013 "), std::string::npos);
  ASSERT_NE(bytes.find("(2012 "), std::string::npos);  // the mixed cell zone
  expect_round_trip(m, read_fluent_msh_bytes(bytes, "rt_bin.msh"));
}

// Zone ids far apart (the writer then counts per zone through a map, not an
// array) give the same file as the sample's small ones, in the same order.
TEST(FluentMshRead, ZoneIdsFarApartWriteTheSameFile) {
  const Mesh m = sample_mesh();
  Mesh far = m;
  const auto spread = [](std::int32_t id) { return id < 0 ? id : id * 40000000; };
  for (MeshZone& z : far.zones) z.id = spread(z.id);
  for (std::int32_t& z : far.face_zone) z = spread(z);
  for (std::int32_t& z : far.cell_zone) z = spread(z);
  ASSERT_EQ(mesh_problem(far), "");
  for (bool binary : {false, true}) EXPECT_EQ(write_fluent(far, binary), write_fluent(m, binary)) << binary;
}

// ---- Conversions ------------------------------------------------------------

TEST(FluentMshRead, ZoneNamesDefaultsAndRenames) {
  std::string s = replaced(kTwoHex, "(45 (10 wall walls)())", "(45 (10 wall \"my walls%1\")())");
  s = replaced(s, "(45 (11 velocity-inlet inlet)())", "(45 (11 velocity-inlet outlet)())");
  s = replaced(s, "(45 (3 interior int_fluid)())\n", "");
  s = replaced(s, "(45 (2 fluid fluid)())", "(45 (2 porous fluid)())");
  s = replaced(s, "(45 (12 pressure-outlet outlet)())", "(45 (12 fan outlet)())");
  const Mesh m = read_fluent_msh_bytes(s, "names.msh");
  EXPECT_EQ(zone(m, 10)->name, "my_walls_1");
  EXPECT_EQ(zone(m, 3)->name, "zone_3");
  EXPECT_EQ(zone(m, 3)->bc_type, "interior");
  EXPECT_EQ(zone(m, 2)->bc_type, "fluid");
  EXPECT_EQ(zone(m, 11)->name, "outlet");
  EXPECT_EQ(zone(m, 12)->name, "outlet_2");
  EXPECT_EQ(zone(m, 12)->bc_type, "wall");  // fan on boundary faces: LMSH has no fan
}

TEST(FluentMshRead, ZonesWithoutZoneSections) {
  std::string s = kTwoHex.substr(0, kTwoHex.find("(45"));
  const Mesh m = read_fluent_msh_bytes(s, "nozones.msh");
  EXPECT_EQ(zone(m, 2)->name, "zone_2");
  EXPECT_EQ(zone(m, 2)->bc_type, "fluid");
  EXPECT_EQ(zone(m, 3)->bc_type, "interior");
  EXPECT_EQ(zone(m, 3)->kind, ZoneKind::Interior);
  EXPECT_EQ(zone(m, 11)->bc_type, "wall");
  EXPECT_EQ(zone(m, 11)->kind, ZoneKind::Boundary);
}

TEST(FluentMshRead, ClaimedTypesAreChecked) {
  // Cell 1 claimed a tet, cell 2 a hex: cell 1 becomes a polyhedron.
  const std::string s = replaced(kTwoHex, "(12 (2 1 2 1 4))", "(12 (2 1 2 1 0)(\n2 4\n))");
  const Mesh m = read_fluent_msh_bytes(s, "claims.msh");
  EXPECT_EQ(m.cell_type, (std::vector<CellType>{CellType::Polyhedron, CellType::Hex}));
  const Mesh p = read_fluent_msh_bytes(replaced(kTwoHex, "(12 (2 1 2 1 4))", "(12 (2 1 2 1 7))"), "poly.msh");
  EXPECT_EQ(p.cell_type, (std::vector<CellType>{CellType::Polyhedron, CellType::Polyhedron}));
}

// ---- Bad input ---------------------------------------------------------------

// BYTES must be refused with one BadInputError line "NAME: ..." holding WANT.
void expect_bad(const std::string& bytes, const std::string& want) {
  try {
    (void)read_fluent_msh_bytes(bytes, "bad.msh");
    ADD_FAILURE() << "no error; wanted one with: " << want;
  } catch (const BadInputError& e) {
    const std::string what = e.what();
    if (std::getenv("LM_SHOW_ERRORS")) std::printf("%s\n", what.c_str());
    EXPECT_EQ(what.rfind("bad.msh: ", 0), 0u) << what;
    EXPECT_NE(what.find(want), std::string::npos) << "wanted '" << want << "' in: " << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
}

TEST(FluentMshRead, RefusesTruncation) {
  expect_bad("", "empty");
  const std::size_t last_face = kTwoHex.find("(45");
  for (std::size_t cut : {std::size_t(10), kTwoHex.find("(10 (1") + 5, kTwoHex.find("1.0 1.0 1.0"),
                          kTwoHex.find("(13 (a") + 20, last_face - 3})
    expect_bad(kTwoHex.substr(0, cut), "");
  expect_bad(kTwoHex.substr(0, kTwoHex.find("1.0 1.0 1.0")), "truncated");
  // Every cut before the end of the last face section is refused.
  for (std::size_t cut = 0; cut < last_face - 1; ++cut)
    EXPECT_THROW(read_fluent_msh_bytes(kTwoHex.substr(0, cut), "cut.msh"), BadInputError) << cut;
}

TEST(FluentMshRead, RefusesBadStructure) {
  expect_bad(replaced(kTwoHex, "(2 3)\n", ""), "(2 3)");
  expect_bad(replaced(kTwoHex, "(2 3)", "(2 2)"), "2-D");
  expect_bad(replaced(kTwoHex, "(10 (1 1 c 1 3)", "(10 (1 1 c 1 2)"), "2-D");
  expect_bad(replaced(kTwoHex, "(13 (0 1 b 0))\n", ""), "face declaration");
  expect_bad(replaced(kTwoHex, "(12 (0 1 2 0))\n", ""), "cell declaration");
  expect_bad(kTwoHex + ")", "unbalanced");
  expect_bad(replaced(kTwoHex, "(13 (b a a a 4)(", "(13 (b a a a 4)(("), "");
  expect_bad(replaced(kTwoHex, "(45 (2 fluid fluid)())", "(45 (2 fluid fluid)()"), "");
  expect_bad(kTwoHex + "garbage", "outside any section");
  expect_bad(kTwoHex + "(59 (1 2 3 4)(\n2 1 2\n))", "hanging-node");
  expect_bad(kTwoHex + "(2058 (1 2 3 4)(\n))", "hanging-node");
  expect_bad(replaced(kTwoHex, "(45 (10 wall walls)())", "(45 (a wall walls)())"), "decimal");
  expect_bad(replaced(kTwoHex, "(45 (12 pressure-outlet outlet)())", "(45 (3 wall outlet)())"), "second zone section");
  expect_bad(replaced(kTwoHex, "(45 (3 interior int_fluid)())", "(45 (11 interior int_fluid)())"), "");
  expect_bad(replaced(kTwoHex, "(13 (b a a a 4)", "(13 (2 a a a 4)"), "cell zone and by a face zone");
}

TEST(FluentMshRead, RefusesBadNumbersAndIndices) {
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "2 5 g 8 2 1"), "hexadecimal");
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "2 5 b8x 2 1"), "hexadecimal");
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "2 5 d 8 2 1"), "refers to node 0xd");
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "2 5 b 8 3 1"), "refers to cell 0x3");
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "0 5 b 8 2 1"), "node index 0");
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "2 5 b 8 0 0"), "no cell");
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "2 5 b 8 2 2"), "both sides");
  expect_bad(replaced(kTwoHex, "2 5 b 8 2 1", "2 5 b 8 2 11111111111111111"), "too large");
  expect_bad(replaced(kTwoHex, "2.0 1.0 1.0", "2.0 nan 1.0"), "finite");
  expect_bad(replaced(kTwoHex, "2.0 1.0 1.0", "2.0 1.0q 1.0"), "finite");
  expect_bad(replaced(kTwoHex, "(10 (1 1 c 1 3)", "(10 (1 1 d 1 3)"), "declaration gives 0xc");
  expect_bad(replaced(kTwoHex, "(10 (1 1 c 1 3)", "(10 (1 1 b 1 3)"), "more values");
  expect_bad(replaced(kTwoHex, "2.0 1.0 1.0\n))", "2.0 1.0\n))"), "fewer values");
  expect_bad(replaced(kTwoHex, "(12 (2 1 2 1 4))", "(12 (2 1 2 1 3))"), "2-D");
  expect_bad(replaced(kTwoHex, "(12 (2 1 2 1 4))", "(12 (2 1 2 1 9))"), "element type");
  expect_bad(replaced(kTwoHex, "(13 (c b b 5 4)(\n3 9 c 6 2 0", "(13 (c b b 5 0)(\n2 9 c 2 0"), "at least 3");
  expect_bad(replaced(kTwoHex, "(13 (c b b 5 4)", "(13 (c b b 5 2)"), "2-D");
  // A zone of type interior holding a boundary face.
  expect_bad(replaced(kTwoHex, "(45 (11 velocity-inlet inlet)())", "(45 (11 interior inlet)())"), "only one cell");
}

TEST(FluentMshRead, RefusesZonesThatDoNotCoverTheDeclaration) {
  // Zone 11 made to overlap zone 10 (face 9) and face 10 left out.
  expect_bad(replaced(kTwoHex, "(13 (b a a a 4)", "(13 (b 9 9 a 4)"), "overlap");
  // The outlet zone removed: face 0xb is in no zone.
  expect_bad(replaced(kTwoHex, "(13 (c b b 5 4)(\n3 9 c 6 2 0\n))\n", ""), "0xb..0xb are in no face zone");
  expect_bad(replaced(kTwoHex, "(10 (1 1 c 1 3)", "(10 (1 1 c 1 3))\n(10 (2 1 c 1 3)"), "");
  expect_bad(replaced(kTwoHex, "(12 (2 1 2 1 4))", "(12 (2 1 1 1 4))"), "cells 0x2..0x2 are in no cell zone");
  // A cell with too few faces: the declaration gives 3 cells, cell 3 has none.
  expect_bad(replaced(replaced(kTwoHex, "(12 (0 1 2 0))", "(12 (0 1 3 0))"), "(12 (2 1 2 1 4))", "(12 (2 1 3 1 4))"),
             "at least 4");
}

TEST(FluentMshRead, RefusesHugeCountsInTinyFiles) {
  const std::string head = "(2 3)\n";
  expect_bad(head + "(10 (0 1 ffffffff 0 3))", "more than a file");
  expect_bad(head + "(10 (0 1 fffffffffffffff 0 3))", "more than a file");
  expect_bad(head + "(12 (0 1 fffffff 0))", "more than a file");
  expect_bad(head + "(13 (0 1 ffffffffff 0))", "more than a file");
  expect_bad(replaced(kTwoHex, "(13 (0 1 b 0))", "(13 (0 1 ffffffffff 0))"), "more than a file");
  // A binary body claiming far more than the file holds.
  std::string s = ansys_binary(3010, 3013);
  expect_bad(replaced(s, "(3013 (a 2 9 3 4)", "(3013 (a 2 fffff 3 4)"), "declaration gives");
  expect_bad(replaced(replaced(s, "(13 (0 1 b 0))", "(13 (0 1 60 0))"), "(3013 (a 2 9 3 4)", "(3013 (a 2 5f 3 4)"),
             "truncated");
  expect_bad(s + "(2018 (1 fffffffff 3 4)(\x01)\nEnd of Binary Section 2018)", "truncated");
}

TEST(FluentMshRead, RefusesBadBinary) {
  const std::string s = ansys_binary(3010, 3013);
  // Cut inside a node body and inside a face body.
  expect_bad(s.substr(0, s.find("(3010") + 100), "truncated");
  expect_bad(s.substr(0, s.find("(3013 (a") + 40), "truncated");
  // A body one value short: the trailer is not where it should be.
  const auto at = s.find("(3013 (c b b 5 4)\n(") + 19;
  expect_bad(s.substr(0, at + 20) + s.substr(at + 24), "");
  expect_bad(replaced_all(s, "End of Binary Section", "End of Binery Section"), "trailer");
  expect_bad(replaced(s, "End of Binary Section   3010)", "End of Binary Section   3013)"), "trailer");
  expect_bad(replaced(s, "End of Binary Section   3010)", ")"), "trailer");
  // Big-endian data.
  expect_bad(replaced(s, "(4 (60 ", "(4 (61 "), "big-endian");
  // A binary section with no trailer at all.
  expect_bad(kTwoHex + "(2040 (1 2)(abc)", "trailer");
  // Non-finite binary coordinates.
  std::string nan = s;
  const double q = std::nan("");
  std::memcpy(&nan[s.find("(3010 (1 1 c 1 3)\n(") + 19], &q, 8);
  expect_bad(nan, "not finite");
}

// Where the last face section of FILE ends (just after its ')').
std::size_t grid_end(const std::string& file) {
  std::size_t at = std::string::npos;
  for (const char* head : {"(13 (", "(2013 (", "(3013 ("}) {
    const auto k = file.rfind(head);
    if (k != std::string::npos && (at == std::string::npos || k > at)) at = k;
  }
  if (at == std::string::npos) return at;
  if (file[at + 1] == '1') return file.find("))", at) + 2;
  return file.find(')', file.find("End of Binary Section", at)) + 1;
}

// Every prefix and many random corruptions: only lm::Error may come out, and
// the sanitizers watch the rest.
TEST(FluentMshRead, SurvivesCutsAndCorruption) {
  const Mesh m = sample_mesh();
  const std::vector<std::string> files = {kTwoHex, write_fluent(m, false), write_fluent(m, true),
                                          ansys_binary(2010, 2013)};
  for (const std::string& file : files) {
    const std::size_t last_face = grid_end(file);
    ASSERT_NE(last_face, std::string::npos);
    for (std::size_t cut = 0; cut < file.size(); ++cut) {
      try {
        (void)read_fluent_msh_bytes(file.substr(0, cut), "cut.msh");
        EXPECT_GE(cut, last_face) << "a cut inside the grid sections was read";
      } catch (const BadInputError&) {
      }
    }
  }
  std::mt19937 random(12345);
  const char alphabet[] = "0123456789abcdefg()\" \n.-+eE\x01\xff";
  int refused = 0, read = 0;
  for (int round = 0; round < 20000; ++round) {
    std::string f = files[std::size_t(round) % files.size()];
    const int edits = 1 + int(random() % 4);
    for (int k = 0; k < edits; ++k) {
      const std::size_t at = random() % f.size();
      switch (random() % 3) {
        case 0: f[at] = alphabet[random() % (sizeof alphabet - 1)]; break;
        case 1: f.erase(at, 1 + random() % 8); break;
        default: f.insert(at, 1, alphabet[random() % (sizeof alphabet - 1)]); break;
      }
      if (f.empty()) f = "(";
    }
    try {
      const Mesh back = read_fluent_msh_bytes(f, "fuzz.msh");
      EXPECT_EQ(mesh_problem(back), "");
      ++read;
    } catch (const BadInputError&) {
      ++refused;
    }
  }
  EXPECT_GT(refused, 0);
  EXPECT_GT(read, 0);
}

// ---- Speed --------------------------------------------------------------------

// N^3 unit hexes, faces oriented from the lower to the higher cell.
Mesh box(std::uint32_t n) {
  Mesh m;
  const std::uint32_t p = n + 1;
  const auto node = [&](std::uint32_t i, std::uint32_t j, std::uint32_t k) { return i + p * (j + p * k); };
  const auto cell = [&](std::uint32_t i, std::uint32_t j, std::uint32_t k) {
    return std::int64_t(i + n * (j + n * k));
  };
  for (std::uint32_t k = 0; k < p; ++k)
    for (std::uint32_t j = 0; j < p; ++j)
      for (std::uint32_t i = 0; i < p; ++i) m.nodes.push_back({i * 0.1, j * 0.1, k * 0.1});
  const auto add = [&](std::array<std::uint32_t, 4> q, std::int64_t lo, std::int64_t hi) {
    if (lo < 0) {  // only the higher cell: the +axis loop points into it
      std::reverse(q.begin(), q.end());
      lo = hi, hi = -1;
    }
    m.face_nodes.insert(m.face_nodes.end(), q.begin(), q.end());
    m.face_offsets.push_back(m.face_nodes.size());
    m.face_owner.push_back(lo);
    m.face_neighbour.push_back(hi);
    m.face_zone.push_back(hi < 0 ? 2 : 1);
  };
  for (std::uint32_t k = 0; k < n; ++k)
    for (std::uint32_t j = 0; j < n; ++j)
      for (std::uint32_t i = 0; i <= n; ++i) {
        add({node(i, j, k), node(i, j + 1, k), node(i, j + 1, k + 1), node(i, j, k + 1)},
            i > 0 ? cell(i - 1, j, k) : -1, i < n ? cell(i, j, k) : -1);
        add({node(j, i, k), node(j, i, k + 1), node(j + 1, i, k + 1), node(j + 1, i, k)},
            i > 0 ? cell(j, i - 1, k) : -1, i < n ? cell(j, i, k) : -1);
        add({node(j, k, i), node(j + 1, k, i), node(j + 1, k + 1, i), node(j, k + 1, i)},
            i > 0 ? cell(j, k, i - 1) : -1, i < n ? cell(j, k, i) : -1);
      }
  m.cell_type.assign(std::size_t(n) * n * n, CellType::Hex);
  m.cell_key.assign(m.cell_type.size(), OctKey{0, 0, kNoLevel});
  m.cell_zone.assign(m.cell_type.size(), 3);
  m.zones = {{1, ZoneKind::Interior, "interior", "interior"},
             {2, ZoneKind::Boundary, "walls", "wall"},
             {3, ZoneKind::Cell, "fluid", "fluid"}};
  return m;
}

TEST(FluentMshRead, SpeedAscii) {
  const char* env = std::getenv("LM_FLUENT_BENCH_N");
  const std::uint32_t n = env ? std::uint32_t(std::atoi(env)) : 30;
  const Mesh m = box(n);
  ASSERT_EQ(mesh_problem(m), "");
  for (bool binary : {false, true}) {
    const std::string bytes = write_fluent(m, binary);
    const auto t0 = std::chrono::steady_clock::now();
    const Mesh back = read_fluent_msh_bytes(bytes, "box.msh");
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[ speed    ] %s %u^3 hexes, %.1f MB: %.3f s, %.0f MB/s\n", binary ? "binary" : "ASCII ", n,
                bytes.size() / 1e6, s, bytes.size() / 1e6 / s);
    EXPECT_EQ(back.cell_count(), m.cell_count());
    EXPECT_EQ(back.face_count(), m.face_count());
    EXPECT_EQ(back.nodes, m.nodes);
    EXPECT_EQ(std::count(back.cell_type.begin(), back.cell_type.end(), CellType::Hex), std::int64_t(m.cell_count()));
  }
}

}  // namespace
}  // namespace lm
