// Tests of formats/surface.hpp: the shipped geometries, format detection, zones,
// welding, the binary writer, and one test per kind of bad input.

#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>

#include "formats/surface.hpp"
#include "libcommon/errors.hpp"

#ifndef LM_GEOMETRY_DIR
#error "LM_GEOMETRY_DIR must name the directory of the test geometries"
#endif

namespace lm {
namespace {

std::string geometry(const std::string& file) { return std::string(LM_GEOMETRY_DIR) + "/" + file; }

// Gzip of BYTES, as one member.
std::string gzip(const std::string& bytes) {
  z_stream stream{};
  EXPECT_EQ(
      deflateInit2(&stream, Z_BEST_COMPRESSION, Z_DEFLATED, 16 + MAX_WBITS, 9, Z_DEFAULT_STRATEGY),
      Z_OK);
  std::string out(deflateBound(&stream, bytes.size()), '\0');
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  stream.avail_in = static_cast<uInt>(bytes.size());
  stream.next_out = reinterpret_cast<Bytef*>(&out[0]);
  stream.avail_out = static_cast<uInt>(out.size());
  EXPECT_EQ(deflate(&stream, Z_FINISH), Z_STREAM_END);
  out.resize(stream.total_out);
  deflateEnd(&stream);
  return out;
}

void append_le_float(std::string& bytes, float value) {
  std::uint32_t bits;
  std::memcpy(&bits, &value, 4);
  for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
}

void append_le_u32(std::string& bytes, std::uint32_t value) {
  for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

// A binary STL whose header says DECLARED triangles and that holds the triangles
// of CORNERS (nine floats each).
std::string binary_stl(const std::string& header, std::uint32_t declared,
                       const std::vector<std::array<float, 9>>& corners) {
  std::string bytes = header.substr(0, 80);
  bytes.resize(80, ' ');
  append_le_u32(bytes, declared);
  for (const auto& triangle : corners) {
    for (int i = 0; i < 3; ++i) append_le_float(bytes, 0.0f);  // normal, ignored
    for (const float value : triangle) append_le_float(bytes, value);
    bytes.append(2, '\0');
  }
  return bytes;
}

const std::vector<std::array<float, 9>> kTwoTriangles = {
    {0, 0, 0, 1, 0, 0, 0, 1, 0},
    {1, 0, 0, 1, 1, 0, 0, 1, 0},
};

const char* const kTwoSolids =
    "solid inlet\n"
    "  facet normal 0 0 1\n"
    "    outer loop\n"
    "      vertex 0 0 0\n"
    "      vertex 1 0 0\n"
    "      vertex 0 1 0\n"
    "    endloop\n"
    "  endfacet\n"
    "endsolid inlet\n"
    "solid outlet\n"
    "  facet normal 0 0 1\n"
    "    outer loop\n"
    "      vertex 1 0 0\n"
    "      vertex 1 1 0\n"
    "      vertex 0 1 0\n"
    "    endloop\n"
    "  endfacet\n"
    "endsolid outlet\n";

// Asserts that reading BYTES as NAME throws BadInputError with a one-line message
// naming NAME and containing EXPECTED; returns the message.
std::string expect_bad_input(const std::string& bytes, const std::string& name,
                             const std::string& expected) {
  try {
    read_surface_from_bytes(bytes, name);
  } catch (const BadInputError& error) {
    const std::string message = error.what();
    EXPECT_EQ(message.rfind(name + ": ", 0), 0u) << message;
    EXPECT_NE(message.find(expected), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    return message;
  } catch (const std::exception& other) {
    ADD_FAILURE() << "expected BadInputError, got: " << other.what();
    return {};
  }
  ADD_FAILURE() << "expected BadInputError for " << name;
  return {};
}

void expect_valid(const Surface& surface) {
  ASSERT_EQ(surface.triangle_zone.size(), surface.triangles.size());
  ASSERT_FALSE(surface.zone_names.empty());
  for (const auto& triangle : surface.triangles) {
    for (const auto index : triangle) ASSERT_LT(index, surface.vertices.size());
  }
  for (const auto zone : surface.triangle_zone) ASSERT_LT(zone, surface.zone_names.size());
}

// --- the shipped geometries ----------------------------------------------------------

struct Shipped {
  const char* file;
  std::size_t triangles;
};

class ShippedGeometry : public ::testing::TestWithParam<Shipped> {};

TEST_P(ShippedGeometry, ReadsWithTheDocumentedTriangleCount) {
  const Surface surface = read_surface(geometry(GetParam().file));
  EXPECT_EQ(surface.triangle_count(), GetParam().triangles);
  expect_valid(surface);
  const auto low = surface.bbox_min();
  const auto high = surface.bbox_max();
  for (int i = 0; i < 3; ++i) EXPECT_LT(low[i], high[i]);
}

INSTANTIATE_TEST_SUITE_P(
    Geometries, ShippedGeometry,
    ::testing::Values(Shipped{"turbine_blade_vtk.stl.gz", 199034}, Shipped{"flange.stl.gz", 6468},
                      Shipped{"fandisk.stl", 12946},
                      Shipped{"blobby_shuffled_orientation.stl", 4050},
                      Shipped{"utah_teapot.obj", 6320},
                      Shipped{"nasa_pyturbo_blade_selfintersecting.stl", 14240}));

TEST(SurfaceRead, ClosedBladeIsWeldedToEulerCount) {
  // A closed genus-0 triangle mesh has V = T / 2 + 2; welding must find them all.
  const Surface blade = read_surface(geometry("turbine_blade_vtk.stl.gz"));
  EXPECT_EQ(blade.vertices.size(), blade.triangle_count() / 2 + 2);
  ASSERT_EQ(blade.zone_names.size(), 1u);
  EXPECT_EQ(blade.zone_names[0], "wall");
}

TEST(SurfaceRead, FlangeSolidsBecomeZones) {
  const Surface flange = read_surface(geometry("flange.stl.gz"));
  EXPECT_EQ(flange.zone_names, (std::vector<std::string>{"patch1", "patch2", "patch3", "patch4"}));
}

TEST(SurfaceRead, MissingFileIsBadInput) {
  EXPECT_THROW(read_surface("/nonexistent/part.stl"), BadInputError);
}

// --- STL ----------------------------------------------------------------------------

TEST(Stl, BinaryStartingWithSolidIsBinary) {
  const std::string bytes = binary_stl("solid trap exported by CAD", 2, kTwoTriangles);
  const Surface surface = read_surface_from_bytes(bytes, "trap.stl");
  EXPECT_EQ(surface.triangle_count(), 2u);
  EXPECT_EQ(surface.vertices.size(), 4u);  // the shared edge is welded
  EXPECT_EQ(surface.zone_names, std::vector<std::string>{"wall"});
}

TEST(Stl, BinaryReadsFloatsExactly) {
  const std::vector<std::array<float, 9>> one = {{0.1f, 0.2f, 0.3f, 1, 0, 0, 0, 1, 0}};
  const Surface surface = read_surface_from_bytes(binary_stl("", 1, one), "one.stl");
  EXPECT_EQ(surface.vertices[surface.triangles[0][0]][0], double{0.1f});
  EXPECT_EQ(surface.vertices[surface.triangles[0][0]][2], double{0.3f});
}

TEST(Stl, MultiSolidAsciiGivesOneZonePerName) {
  const Surface surface = read_surface_from_bytes(kTwoSolids, "duct.stl");
  expect_valid(surface);
  EXPECT_EQ(surface.zone_names, (std::vector<std::string>{"inlet", "outlet"}));
  EXPECT_EQ(surface.triangle_zone, (std::vector<std::uint32_t>{0, 1}));
  EXPECT_EQ(surface.vertices.size(), 4u);  // welded across solids
}

TEST(Stl, UnnamedSolidTakesTheDefaultZoneAndSameNamesMerge) {
  const std::string facet =
      "facet normal 0 0 1 outer loop vertex 0 0 0 vertex 1 0 0 vertex 0 1 0 endloop endfacet\n";
  const std::string text = "solid\n" + facet + "endsolid\nsolid a\n" + facet + "endsolid a\n" +
                           "solid a\n" + facet + "endsolid a\n";
  SurfaceReadOptions options;
  options.default_zone = "blade";
  const Surface surface = read_surface_from_bytes(text, "-", options);
  EXPECT_EQ(surface.zone_names, (std::vector<std::string>{"blade", "a"}));
  EXPECT_EQ(surface.triangle_zone, (std::vector<std::uint32_t>{0, 1, 1}));
}

TEST(Stl, AsciiToleratesCrlfUpperCaseSignsAndNoTrailingNewline) {
  const std::string text =
      "\xEF\xBB\xBFSOLID part\r\nFACET NORMAL 0 0 1\r\nOUTER LOOP\r\n"
      "VERTEX +1.5e+00 -0 0\r\nVERTEX 0 1 0\r\nVERTEX 0 0 1e-400\r\nENDLOOP\r\nENDFACET\r\n"
      "ENDSOLID part";
  const Surface surface = read_surface_from_bytes(text, "shout.stl");
  ASSERT_EQ(surface.triangle_count(), 1u);
  EXPECT_EQ(surface.vertices[surface.triangles[0][0]][0], 1.5);
  EXPECT_EQ(surface.zone_names, std::vector<std::string>{"part"});
}

TEST(Stl, SignedZerosWeldAndDegenerateTrianglesAreKept) {
  const std::string text =
      "solid z\n"
      "facet normal 0 0 0 outer loop vertex 0 0 0 vertex -0 0 0 vertex 1 0 0 endloop endfacet\n"
      "endsolid z\n";
  const Surface surface = read_surface_from_bytes(text, "zero.stl");
  ASSERT_EQ(surface.triangle_count(), 1u);
  EXPECT_EQ(surface.triangles[0][0], surface.triangles[0][1]);
  EXPECT_EQ(surface.vertices.size(), 2u);
}

TEST(Stl, ContentWinsOverExtensionAndStdinIsSniffed) {
  EXPECT_EQ(read_surface_from_bytes(kTwoSolids, "misnamed.obj").triangle_count(), 2u);
  EXPECT_EQ(read_surface_from_bytes(kTwoSolids, "<stdin>").triangle_count(), 2u);
  EXPECT_EQ(read_surface_from_bytes(binary_stl("x", 2, kTwoTriangles), "<stdin>").triangle_count(),
            2u);
}

TEST(Stl, WriteThenReadRoundTrips) {
  const Surface original = read_surface(geometry("fandisk.stl"));
  std::ostringstream out;
  write_stl_binary(original, out, "levelmesh round trip");
  const std::string bytes = out.str();
  ASSERT_EQ(bytes.size(), 84 + 50 * original.triangle_count());
  EXPECT_EQ(bytes.substr(0, 20), "levelmesh round trip");
  EXPECT_EQ(bytes[20], ' ');
  const Surface copy = read_surface_from_bytes(bytes, "copy.stl");
  ASSERT_EQ(copy.triangle_count(), original.triangle_count());
  ASSERT_EQ(copy.vertices.size(), original.vertices.size());
  for (std::size_t t = 0; t < copy.triangle_count(); ++t) {
    for (int c = 0; c < 3; ++c) {
      const auto& a = original.vertices[original.triangles[t][c]];
      const auto& b = copy.vertices[copy.triangles[t][c]];
      for (int i = 0; i < 3; ++i) ASSERT_EQ(static_cast<float>(a[i]), b[i]);
    }
  }
}

TEST(Stl, WriterComputesUnitNormalsAndZeroForDegenerate) {
  Surface surface;
  surface.vertices = {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}};
  surface.triangles = {{0, 1, 2}, {0, 0, 1}};
  surface.triangle_zone = {0, 0};
  surface.zone_names = {"wall"};
  std::ostringstream out;
  write_stl_binary(surface, out, "");
  const std::string bytes = out.str();
  float normal[3];
  std::memcpy(normal, bytes.data() + 84, 12);
  EXPECT_EQ(normal[0], 0.0f);
  EXPECT_EQ(normal[2], 1.0f);
  std::memcpy(normal, bytes.data() + 134, 12);
  EXPECT_EQ(normal[2], 0.0f);
}

TEST(Stl, WriterRefusesCoordinatesBeyondFloat) {
  Surface surface;
  surface.vertices = {{1e300, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  surface.triangles = {{0, 1, 2}};
  std::ostringstream out;
  EXPECT_THROW(write_stl_binary(surface, out, ""), BadInputError);
}

// --- OBJ ----------------------------------------------------------------------------

TEST(Obj, GroupsNegativeIndicesAndQuads) {
  const std::string text =
      "# exported\nmtllib part.mtl\n"
      "v 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0 0.5 0.5 0.5\n"
      "vt 0 0\nvn 0 0 1\n"
      "f 1 2 3\n"  // before any group: default zone
      "g hub extra_group\nusemtl steel\ns 1\n"
      "f 1/1 2/1 3/1 4/1\n"  // quad: two triangles
      "o shroud\n"
      "f -4//1 -3//1 -2//1\n"  // relative indices
      "g\n"
      "f 1/1/1 3/1/1 4/1/1 # comment\n"
      "l 1 2\n";
  const Surface surface = read_surface_from_bytes(text, "part.obj");
  expect_valid(surface);
  EXPECT_EQ(surface.triangle_count(), 5u);
  EXPECT_EQ(surface.zone_names, (std::vector<std::string>{"wall", "hub", "shroud"}));
  EXPECT_EQ(surface.triangle_zone, (std::vector<std::uint32_t>{0, 1, 1, 2, 0}));
  EXPECT_EQ(surface.triangles[1], (std::array<std::uint32_t, 3>{0, 1, 2}));
  EXPECT_EQ(surface.triangles[2], (std::array<std::uint32_t, 3>{0, 2, 3}));
  EXPECT_EQ(surface.triangles[3], (std::array<std::uint32_t, 3>{0, 1, 2}));
}

TEST(Obj, FacesMayPrecedeTheirVerticesAndCrlfWorks) {
  const Surface surface =
      read_surface_from_bytes("f 1 2 3\r\nv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\n", "<stdin>");
  EXPECT_EQ(surface.triangle_count(), 1u);
}

TEST(Obj, KeepsTheFilesIndicesAndUnusedVerticesStayOutOfTheBox) {
  const Surface surface =
      read_surface_from_bytes("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 0\nv 99 99 99\nf 1 2 3\n", "a.obj");
  EXPECT_EQ(surface.vertices.size(), 5u);
  EXPECT_EQ(surface.bbox_max()[0], 1.0);
  EXPECT_EQ(surface.bbox_min()[2], 0.0);
}

// --- gzip ---------------------------------------------------------------------------

TEST(Gzip, IsToldByMagicBytesAndMembersConcatenate) {
  const std::string two = gzip(kTwoSolids);
  EXPECT_EQ(read_surface_from_bytes(two, "<stdin>").triangle_count(), 2u);
  const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  EXPECT_EQ(read_surface_from_bytes(gzip(obj), "part.obj.gz").triangle_count(), 1u);
  // `cat a.gz b.gz`: one text, here a file split in the middle of a line.
  const std::string split = gzip(obj.substr(0, 13)) + gzip(obj.substr(13));
  EXPECT_EQ(read_surface_from_bytes(split, "cat.obj.gz").triangle_count(), 1u);
}

TEST(Gzip, BombHitsTheLimitAsResourceError) {
  const std::string zeros = gzip(std::string(8 << 20, ' '));
  SurfaceReadOptions options;
  options.max_inflated_bytes = 1 << 20;
  EXPECT_THROW(read_surface_from_bytes(zeros, "bomb.stl.gz", options), ResourceError);
}

// --- bad input: one test per kind ---------------------------------------------------

TEST(BadInput, EmptyFile) { expect_bad_input("", "empty.stl", "is empty"); }

TEST(BadInput, OnlyWhitespace) { expect_bad_input(" \n\t\n", "blank.obj", "only whitespace"); }

TEST(BadInput, TruncatedBinary) {
  std::string bytes = binary_stl("exported", 2, kTwoTriangles);
  bytes.resize(bytes.size() - 7);
  const std::string message =
      expect_bad_input(bytes, "part.stl", "header says 2 triangles (184 bytes)");
  EXPECT_NE(message.find("holds 1"), std::string::npos) << message;
  EXPECT_NE(message.find("truncated"), std::string::npos) << message;
}

TEST(BadInput, TruncatedBinaryShorterThanItsHeader) {
  expect_bad_input(binary_stl("x", 2, kTwoTriangles).substr(0, 40) + std::string(1, '\0'),
                   "part.stl", "too short for a binary STL");
}

TEST(BadInput, BinaryCountDisagreesWithSizeAndHeaderSaysSolid) {
  // Not parseable as ASCII, so the complaint is about the binary size.
  std::string bytes = binary_stl("solid part", 1, kTwoTriangles);
  expect_bad_input(bytes, "part.stl", "header says 1 triangles (134 bytes) but the file has 184");
  expect_bad_input(bytes, "<stdin>", "header says 1 triangles");
}

TEST(BadInput, BinaryNonFiniteCoordinateNamesTheTriangle) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<std::array<float, 9>> corners = kTwoTriangles;
  corners[1][4] = nan;
  expect_bad_input(binary_stl("", 2, corners), "nan.stl", "triangle 2 of 2");
  corners[1][4] = std::numeric_limits<float>::infinity();
  expect_bad_input(binary_stl("", 2, corners), "inf.stl", "non-finite");
}

TEST(BadInput, AsciiNonFiniteCoordinateNamesTheLine) {
  std::string text = kTwoSolids;
  text.replace(text.find("vertex 1 1 0"), 12, "vertex 1 nan 0");
  expect_bad_input(text, "duct.stl", "line 14: vertex coordinate 'nan' is not finite");
  text.replace(text.find("nan"), 3, "1e999");
  expect_bad_input(text, "duct.stl", "line 14: vertex coordinate '1e999' is out of the double");
}

TEST(BadInput, AsciiMalformedFacetsNameTheLine) {
  std::string text = kTwoSolids;
  text.replace(text.find("vertex 1 1 0"), 12, "vertex 1 one 0");
  expect_bad_input(text, "duct.stl", "line 14: expected three vertex coordinates");
  const std::string four =
      "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\n"
      "vertex 0 1 0\nendloop\nendfacet\nendsolid q\n";
  expect_bad_input(four, "quad.stl", "line 7: the facet of line 3 has more than 3 vertices");
  const std::string two =
      "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n"
      "endfacet\nendsolid q\n";
  expect_bad_input(two, "line.stl", "has 2 vertices; STL facets need 3");
}

TEST(BadInput, AsciiTruncatedWithoutEndsolid) {
  std::string text = kTwoSolids;
  text.resize(text.find("endsolid outlet"));
  expect_bad_input(text, "cut.stl", "without 'endsolid'; the file is truncated");
  text.resize(text.find("vertex 1 1 0"));
  expect_bad_input(text, "cut.stl",
                   "line 14: expected 'vertex' or 'endloop' but found the end of the text");
}

TEST(BadInput, ObjNonFiniteCoordinateNamesTheLine) {
  expect_bad_input("v 0 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\n", "inf.obj",
                   "line 2: 'v' coordinate 'inf' is not finite");
  expect_bad_input("v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "short.obj",
                   "line 1: 'v' needs three coordinates");
}

TEST(BadInput, ObjIndexOutOfRangeNamesTheLine) {
  expect_bad_input("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n", "range.obj",
                   "line 5: face index 4 is out of range; the file has 3 vertices");
  expect_bad_input("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", "range.obj",
                   "line 4: relative face index -4 reaches before the first vertex");
  expect_bad_input("v 0 0 0\nf 1 1 99999999999999999999999\n", "huge.obj",
                   "line 2: face index '99999999999999999999999' is out of range");
  expect_bad_input("v 0 0 0\nf 1 1 x\n", "text.obj", "line 2: face corner 'x' is not a vertex");
}

TEST(BadInput, ObjZeroIndexNamesTheLine) {
  expect_bad_input("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "zero.obj",
                   "line 4: face index 0; OBJ indices start at 1");
}

TEST(BadInput, ObjFaceWithFewerThanThreeVertices) {
  expect_bad_input("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n", "edge.obj",
                   "line 5: 'f' has 2 vertices; a face needs at least 3");
}

TEST(BadInput, NotASurfaceAtAll) {
  const std::string png = std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16) + std::string(200, 'x');
  expect_bad_input(png, "photo.png", "not an STL or OBJ surface");
  expect_bad_input("hello world, this is a note\n", "notes.txt",
                   "not an STL or OBJ surface: line 1 starts with 'hello'");
  expect_bad_input("hello world, this is a note\n", "notes.stl", "too short for a binary STL");
  expect_bad_input(std::string(100, 'z') + "\n", "zzz.stl", "not an STL or OBJ surface");
  expect_bad_input("\n\n<?xml version='1.0'?>\n", "<stdin>", "line 3 starts with '<?xml");
}

TEST(BadInput, ZeroTriangles) {
  expect_bad_input(binary_stl("nothing", 0, {}), "none.stl", "binary STL holds no triangles");
  expect_bad_input("solid nothing\nendsolid nothing\n", "none.stl", "ASCII STL holds no facets");
  expect_bad_input("v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\n", "none.obj", "OBJ holds no faces");
  expect_bad_input("# only a comment\n", "<stdin>", "OBJ holds no faces");
}

TEST(BadInput, GzipCorrupt) {
  std::string bytes = gzip(kTwoSolids);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x55);
  bytes[12] = static_cast<char>(bytes[12] ^ 0xff);
  expect_bad_input(bytes, "duct.stl.gz", "gzip data is corrupt");
}

TEST(BadInput, GzipTruncated) {
  const std::string bytes = gzip(kTwoSolids);
  expect_bad_input(bytes.substr(0, bytes.size() / 2), "duct.stl.gz", "the file is truncated");
  expect_bad_input(bytes.substr(0, 2), "duct.stl.gz", "the file is truncated");
}

TEST(BadInput, GzipTrailingGarbage) {
  expect_bad_input(gzip(kTwoSolids) + "junk", "duct.stl.gz", "trailing data");
  EXPECT_EQ(read_surface_from_bytes(gzip(kTwoSolids) + std::string(8, '\0'), "pad.stl.gz")
                .triangle_count(),
            2u);
}

TEST(BadInput, GzipOfEmptyFile) { expect_bad_input(gzip(""), "e.stl.gz", "gzip of an empty"); }

TEST(BadInput, MessagesStayOnOneLineWhateverTheName) {
  try {
    read_surface_from_bytes("solid a\nfacet \x01\n", "odd\nname.stl");
    ADD_FAILURE() << "expected BadInputError";
  } catch (const BadInputError& error) {
    const std::string message = error.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_NE(message.find("odd name.stl: line 2: expected 'outer loop' but found '?'"),
              std::string::npos)
        << message;
  }
}

}  // namespace
}  // namespace lm
