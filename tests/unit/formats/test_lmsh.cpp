// Tests of formats/lmsh.hpp: round trip, the committed version-1 fixture,
// forward compatibility (unknown chunks, newer minor), and one test per kind of
// bad input (truncation, corruption, out-of-range indices, huge sizes).

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/provenance.hpp"
#include "libcommon/sha256.hpp"

#ifndef LM_TEST_DATA_DIR
#error "LM_TEST_DATA_DIR must name the tests/data directory"
#endif

namespace lm {
namespace {

// BEGIN two_hexes (the fixture tests/data/lmsh/two_hexes_v1.lmsh was written from this)
// Two unit hexes [0,1]x[0,1]^2 and [1,2]x[0,1]^2 sharing the face x = 1.
Mesh two_hexes() {
  Mesh m;
  const auto n = [](std::uint32_t i, std::uint32_t j, std::uint32_t k) { return i + 3 * (j + 2 * k); };
  for (std::uint32_t k = 0; k < 2; ++k)
    for (std::uint32_t j = 0; j < 2; ++j)
      for (std::uint32_t i = 0; i < 3; ++i) m.nodes.push_back({double(i), double(j), double(k)});
  m.add_face({n(1, 0, 0), n(1, 1, 0), n(1, 1, 1), n(1, 0, 1)}, 0, 1, 3);   // x = 1, +x
  m.add_face({n(0, 0, 0), n(0, 0, 1), n(0, 1, 1), n(0, 1, 0)}, 0, -1, 1);  // x = 0, -x
  m.add_face({n(2, 0, 0), n(2, 1, 0), n(2, 1, 1), n(2, 0, 1)}, 1, -1, 2);  // x = 2, +x
  for (std::uint32_t c = 0; c < 2; ++c) {
    m.add_face({n(c, 0, 0), n(c + 1, 0, 0), n(c + 1, 0, 1), n(c, 0, 1)}, c, -1, 2);  // -y
    m.add_face({n(c, 1, 0), n(c, 1, 1), n(c + 1, 1, 1), n(c + 1, 1, 0)}, c, -1, 2);  // +y
    m.add_face({n(c, 0, 0), n(c, 1, 0), n(c + 1, 1, 0), n(c + 1, 0, 0)}, c, -1, 2);  // -z
    m.add_face({n(c, 0, 1), n(c + 1, 0, 1), n(c + 1, 1, 1), n(c, 1, 1)}, c, -1, 2);  // +z
  }
  m.cell_type = {CellType::Hex, CellType::Hex};
  m.cell_key = {OctKey{0, 0, 1}, OctKey{0, std::uint64_t{1} << 54, 1}};
  m.cell_zone = {-1, -1};
  m.zones = {{1, ZoneKind::Boundary, "inlet", "velocity-inlet"},
             {2, ZoneKind::Boundary, "walls", "wall"},
             {3, ZoneKind::Interior, "interior", "interior"}};
  MeshField level{"level", FieldLocation::Cell, 1, {1.0, 1.0}};
  MeshField phi{"phi", FieldLocation::Node, 1, {}};
  for (const auto& p : m.nodes) phi.values.push_back(p[0] - 1.5);
  m.fields = {level, phi};
  m.provenance = R"({"tool":"lmsh fixture","lmsh":"1.0"})";
  return m;
}
// END two_hexes

std::string fixture_path() { return std::string(LM_TEST_DATA_DIR) + "/lmsh/two_hexes_v1.lmsh"; }

void expect_same(const Mesh& a, const Mesh& b) {
  EXPECT_EQ(a.nodes, b.nodes);
  EXPECT_EQ(a.face_offsets, b.face_offsets);
  EXPECT_EQ(a.face_nodes, b.face_nodes);
  EXPECT_EQ(a.face_owner, b.face_owner);
  EXPECT_EQ(a.face_neighbour, b.face_neighbour);
  EXPECT_EQ(a.face_zone, b.face_zone);
  EXPECT_EQ(a.cell_type, b.cell_type);
  EXPECT_EQ(a.cell_key, b.cell_key);
  EXPECT_EQ(a.cell_zone, b.cell_zone);
  ASSERT_EQ(a.zones.size(), b.zones.size());
  for (std::size_t i = 0; i < a.zones.size(); ++i) {
    EXPECT_EQ(a.zones[i].id, b.zones[i].id);
    EXPECT_EQ(a.zones[i].kind, b.zones[i].kind);
    EXPECT_EQ(a.zones[i].name, b.zones[i].name);
    EXPECT_EQ(a.zones[i].bc_type, b.zones[i].bc_type);
  }
  ASSERT_EQ(a.fields.size(), b.fields.size());
  for (std::size_t i = 0; i < a.fields.size(); ++i) {
    EXPECT_EQ(a.fields[i].name, b.fields[i].name);
    EXPECT_EQ(a.fields[i].location, b.fields[i].location);
    EXPECT_EQ(a.fields[i].components, b.fields[i].components);
    EXPECT_EQ(a.fields[i].values, b.fields[i].values);
  }
  EXPECT_EQ(a.provenance, b.provenance);
}

// Independent bitwise CRC-32 (IEEE), to build test files.
std::uint32_t crc(const std::string& s) {
  std::uint32_t c = 0xFFFFFFFFU;
  for (unsigned char b : s) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320U & (0U - (c & 1U)));
  }
  return ~c;
}

std::uint64_t get_le(const std::string& s, std::size_t at, int n) {
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= std::uint64_t{static_cast<unsigned char>(s[at + i])} << (8 * i);
  return v;
}

void put_le(std::string& s, std::size_t at, std::uint64_t v, int n) {
  for (int i = 0; i < n; ++i) s[at + i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}

std::string le(std::uint64_t v, int n) {
  std::string s(static_cast<std::size_t>(n), '\0');
  put_le(s, 0, v, n);
  return s;
}

struct Chunk {
  std::string id, payload;
  std::size_t offset = 0;  // of the payload in the file it came from
};

// The chunks of a well-formed file, and the 16-byte header.
std::vector<Chunk> split(const std::string& file, std::string* header = nullptr) {
  if (header) *header = file.substr(0, 16);
  std::vector<Chunk> chunks;
  std::size_t pos = 16;
  const auto count = get_le(file, 12, 4);
  for (std::uint64_t c = 0; c < count; ++c) {
    const auto size = static_cast<std::size_t>(get_le(file, pos + 4, 8));
    chunks.push_back({file.substr(pos, 4), file.substr(pos + 12, size), pos + 12});
    pos += 12 + size + 4;
  }
  return chunks;
}

// A file from HEADER and CHUNKS, with the chunk count, sizes and checksums right.
std::string join(std::string header, const std::vector<Chunk>& chunks) {
  put_le(header, 12, chunks.size(), 4);
  for (const Chunk& c : chunks) header += c.id + le(c.payload.size(), 8) + c.payload + le(crc(c.payload), 4);
  return header;
}

// The fixture bytes with chunk ID's payload changed by EDIT (checksum kept right).
std::string edited(const std::string& id, const std::function<void(std::string&)>& edit) {
  std::string header;
  auto chunks = split(write_lmsh_bytes(two_hexes()), &header);
  for (Chunk& c : chunks)
    if (c.id == id) edit(c.payload);
  return join(header, chunks);
}

// BYTES written to a file of the test's temporary folder; its path. The
// name carries the process id: ctest runs each test in a process of its
// own, two at a time, in the same folder.
std::string written(const std::string& bytes) {
  const std::string path = ::testing::TempDir() + "/lmsh_streamed_" + std::to_string(::getpid()) + ".lmsh";
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

// The message of the BadInputError that reading BYTES throws ("" if none),
// from memory; and the same bytes streamed from a file (read_lmsh of a
// regular file) must fail alike, with the same message but for the name.
std::string read_error(const std::string& bytes) {
  std::string from_memory, from_file;
  try {
    read_lmsh_bytes(bytes, "t.lmsh");
  } catch (const BadInputError& e) {
    from_memory = e.what();
  }
  if (!bytes.empty()) {  // an empty file is read as stdin is, not streamed
    const std::string path = written(bytes);
    try {
      read_lmsh(path);
    } catch (const BadInputError& e) {
      from_file = e.what();
    }
    std::remove(path.c_str());
    const std::string prefix = path + ": ";
    EXPECT_EQ(from_file.rfind(prefix, 0), from_file.empty() ? std::string::npos : 0U) << from_file;
    EXPECT_EQ(from_file.empty() ? "" : "t.lmsh: " + from_file.substr(prefix.size()), from_memory);
  }
  return from_memory;
}

// TWO_HEXES with MORE unused nodes and a node field over them: arrays of
// megabytes, beyond the streaming reader's 1 MiB buffer and its 4 MiB pieces.
Mesh big_mesh(std::size_t more) {
  Mesh m = two_hexes();
  for (std::size_t i = 0; i < more; ++i) m.nodes.push_back({0.5 * double(i), 1e-3 * double(i % 977), -double(i % 13)});
  for (MeshField& f : m.fields)
    if (f.location == FieldLocation::Node) {
      f.values.clear();
      for (const auto& p : m.nodes) f.values.push_back(p[0] - 1.5);
    }
  return m;
}

TEST(Lmsh, RoundTripIsExactAndDeterministic) {
  const Mesh mesh = two_hexes();
  ASSERT_EQ(mesh_problem(mesh), "");
  EXPECT_EQ(mesh.face_count(), 11U);
  EXPECT_EQ(mesh.cell_count(), 2U);
  EXPECT_EQ(mesh.nodes.size(), 12U);
  const std::string bytes = write_lmsh_bytes(mesh);
  EXPECT_EQ(bytes, write_lmsh_bytes(two_hexes()));
  EXPECT_EQ(bytes.substr(0, 4), "LMSH");
  const Mesh back = read_lmsh_bytes(bytes, "t.lmsh");
  expect_same(mesh, back);
  EXPECT_EQ(write_lmsh_bytes(back), bytes);
}

TEST(Lmsh, WritesAndReadsFilesAndStreams) {
  const std::string path = ::testing::TempDir() + "/lmsh_round_trip.lmsh";
  write_lmsh(two_hexes(), path);
  expect_same(read_lmsh(path), two_hexes());
  std::remove(path.c_str());
  std::ostringstream out;
  write_lmsh(two_hexes(), out);
  EXPECT_EQ(out.str(), write_lmsh_bytes(two_hexes()));
}

TEST(Lmsh, ReadsTheCommittedVersion1Fixture) {
  expect_same(read_lmsh(fixture_path()), two_hexes());
}

// A regular file is streamed (arrays straight into the mesh, the digest on a
// second thread): the same mesh and digest as from memory, for arrays of a
// few bytes to several of the reader's pieces, and unknown chunks as big.
TEST(Lmsh, StreamsFilesToTheSameMeshAndDigest) {
  for (std::size_t more : {std::size_t{0}, std::size_t{1000}, std::size_t{50000}, std::size_t{700000}}) {
    const Mesh mesh = big_mesh(more);
    std::string header;
    auto chunks = split(write_lmsh_bytes(mesh), &header);
    chunks.insert(chunks.begin() + 1, Chunk{"XTRA", std::string(more * 7 + 3, 'x'), 0});
    const std::string bytes = join(header, chunks);
    const std::string path = written(bytes);
    Provenance provenance;
    expect_same(read_lmsh(path, provenance), mesh);
    ASSERT_EQ(provenance.inputs.size(), 1U);
    EXPECT_EQ(provenance.inputs[0].sha256, sha256_hex(bytes.data(), bytes.size())) << more;
    std::remove(path.c_str());
  }
}

// Corruption deep inside a big array, a cut inside one, and a file that
// ends inside the buffer: the streamed and the in-memory reader agree.
TEST(Lmsh, StreamedBigFilesFailAsInMemory) {
  const std::string bytes = write_lmsh_bytes(big_mesh(400000));
  const auto chunks = split(bytes);
  for (const Chunk& c : chunks) {
    std::string bad = bytes;
    bad[c.offset + c.payload.size() * 3 / 4] ^= 0x01;
    const std::string e = read_error(bad);
    EXPECT_NE(e.find("chunk " + c.id), std::string::npos) << e;
    EXPECT_NE(e.find("checksum"), std::string::npos) << e;
  }
  for (std::size_t n : {std::size_t{100}, bytes.size() / 3, bytes.size() / 2, bytes.size() - 5})
    EXPECT_NE(read_error(bytes.substr(0, n)), "") << n;
}

TEST(Lmsh, SkipsUnknownChunks) {
  std::string header;
  auto chunks = split(write_lmsh_bytes(two_hexes()), &header);
  chunks.insert(chunks.begin() + 2, Chunk{"XTRA", std::string("future data\0\1\2", 14), 0});
  chunks.push_back(Chunk{"ZZZZ", "", 0});
  expect_same(read_lmsh_bytes(join(header, chunks), "t.lmsh"), two_hexes());
}

TEST(Lmsh, ReadsANewerMinorVersion) {
  std::string bytes = write_lmsh_bytes(two_hexes());
  put_le(bytes, 6, 7, 2);
  expect_same(read_lmsh_bytes(bytes, "t.lmsh"), two_hexes());
}

TEST(Lmsh, RefusesANewerMajorVersion) {
  std::string bytes = write_lmsh_bytes(two_hexes());
  put_le(bytes, 4, 2, 2);
  const std::string e = read_error(bytes);
  EXPECT_NE(e.find("newer"), std::string::npos) << e;
  EXPECT_NE(e.find("LMSH 2.x"), std::string::npos) << e;
  EXPECT_EQ(e.rfind("t.lmsh: ", 0), 0U) << e;
}

TEST(Lmsh, RefusesBadMagic) {
  std::string bytes = write_lmsh_bytes(two_hexes());
  bytes[0] = 'X';
  EXPECT_NE(read_error(bytes).find("not an LMSH mesh"), std::string::npos);
  EXPECT_NE(read_error("").find("not an LMSH mesh"), std::string::npos);
  EXPECT_NE(read_error("solid x\n").find("not an LMSH mesh"), std::string::npos);
}

TEST(Lmsh, EveryTruncationThrowsBadInput) {
  const std::string bytes = read_input_bytes(fixture_path());
  ASSERT_GT(bytes.size(), 16U);
  for (std::size_t n = 0; n < bytes.size(); ++n)
    EXPECT_NE(read_error(bytes.substr(0, n)), "") << "prefix of " << n << " bytes";
  EXPECT_NE(read_error(bytes + "x"), "");
}

TEST(Lmsh, AFlippedPayloadByteFailsThatChunksChecksum) {
  const std::string bytes = write_lmsh_bytes(two_hexes());
  const auto chunks = split(bytes);
  ASSERT_EQ(chunks.size(), 6U);
  for (const Chunk& c : chunks) {
    std::string bad = bytes;
    bad[c.offset + c.payload.size() / 2] ^= 0x10;
    const std::string e = read_error(bad);
    EXPECT_NE(e.find("chunk " + c.id), std::string::npos) << e;
    EXPECT_NE(e.find("checksum"), std::string::npos) << e;
  }
}

TEST(Lmsh, RefusesNodeIndexOutOfRange) {
  // FACE payload: nfaces, nindices, 12 offsets, then the node ids.
  const std::string e = read_error(edited("FACE", [](std::string& p) { put_le(p, 16 + 12 * 8, 12, 4); }));
  EXPECT_NE(e.find("node 12 but there are 12 nodes"), std::string::npos) << e;
}

TEST(Lmsh, RefusesOwnerOutOfRangeAndOwnerEqualNeighbour) {
  const std::size_t owners = 16 + 12 * 8 + 44 * 4;
  std::string e = read_error(edited("FACE", [&](std::string& p) { put_le(p, owners, 2, 8); }));
  EXPECT_NE(e.find("face 0 has owner 2 but there are 2 cells"), std::string::npos) << e;
  e = read_error(edited("FACE", [&](std::string& p) { put_le(p, owners, 1, 8); }));
  EXPECT_NE(e.find("same cell"), std::string::npos) << e;
}

TEST(Lmsh, RefusesMissingAndDuplicateChunks) {
  std::string header;
  const auto chunks = split(write_lmsh_bytes(two_hexes()), &header);
  auto without_node = chunks;
  without_node.erase(without_node.begin());
  std::string e = read_error(join(header, without_node));
  EXPECT_NE(e.find("required chunk NODE is missing"), std::string::npos) << e;
  auto two_cells = chunks;
  two_cells.push_back(chunks[2]);
  ASSERT_EQ(two_cells.back().id, "CELL");
  e = read_error(join(header, two_cells));
  EXPECT_NE(e.find("chunk CELL appears twice"), std::string::npos) << e;
}

TEST(Lmsh, RefusesHugeCountsWithoutAllocating) {
  const auto start = std::chrono::steady_clock::now();
  const std::uint64_t huge = std::uint64_t{1} << 40;
  std::string e = read_error(edited("NODE", [&](std::string& p) { put_le(p, 0, huge, 8); }));
  EXPECT_NE(e.find("1099511627776 nodes"), std::string::npos) << e;
  EXPECT_NE(read_error(edited("FACE", [&](std::string& p) { put_le(p, 0, huge, 8); })), "");
  EXPECT_NE(read_error(edited("FACE", [&](std::string& p) { put_le(p, 8, huge, 8); })), "");
  EXPECT_NE(read_error(edited("CELL", [&](std::string& p) { put_le(p, 0, huge, 8); })), "");
  EXPECT_NE(read_error(edited("ZONE", [&](std::string& p) { put_le(p, 0, 0xFFFFFFFFU, 4); })), "");
  EXPECT_NE(read_error(edited("PROV", [&](std::string& p) { put_le(p, 0, huge, 8); })), "");
  // FILD: count, name length + "level", location, components, then the value count.
  EXPECT_NE(read_error(edited("FILD", [&](std::string& p) { put_le(p, 4 + 2 + 5 + 2, huge, 8); })), "");
  // A chunk size beyond the file.
  std::string bytes = write_lmsh_bytes(two_hexes());
  put_le(bytes, 16 + 4, huge, 8);
  EXPECT_NE(read_error(bytes).find("chunk NODE at offset 16 says 1099511627776 payload bytes"),
            std::string::npos);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
}

TEST(Lmsh, RefusesInvalidContentInFiles) {
  // Cell type 9 (CELL payload: ncells, then the types).
  EXPECT_NE(read_error(edited("CELL", [](std::string& p) { p[8] = 9; })).find("cell 0 has type 9"),
            std::string::npos);
  // A zone name with a space (ZONE payload: count, id, kind, name length, "inlet").
  EXPECT_NE(read_error(edited("ZONE", [](std::string& p) { p[4 + 4 + 1 + 2 + 2] = ' '; })).find("zone 1 has name"),
            std::string::npos);
  // Face zone 7 is not in the table.
  const std::size_t zones = 16 + 12 * 8 + 44 * 4 + 11 * 16;
  EXPECT_NE(read_error(edited("FACE", [&](std::string& p) { put_le(p, zones, 7, 4); })).find("zone 7"),
            std::string::npos);
  // Field "level" says 2 components.
  EXPECT_NE(read_error(edited("FILD", [](std::string& p) { p[4 + 2 + 5 + 1] = 2; })).find("field 'level' has 2 values"),
            std::string::npos);
  // Nonzero header flags.
  std::string bytes = write_lmsh_bytes(two_hexes());
  bytes[8] = 1;
  EXPECT_NE(read_error(bytes).find("flags"), std::string::npos);
}

TEST(Lmsh, WriterRefusesInvalidMeshesAsInternalErrors) {
  const std::vector<std::pair<const char*, std::function<void(Mesh&)>>> breakers = {
      {"node index", [](Mesh& m) { m.face_nodes[0] = 40; }},
      {"owner", [](Mesh& m) { m.face_owner[3] = 5; }},
      {"neighbour", [](Mesh& m) { m.face_neighbour[3] = -2; }},
      {"owner == neighbour", [](Mesh& m) { m.face_neighbour[0] = 0; }},
      {"two-node face", [](Mesh& m) { m.add_face({0, 1}, 0, -1, 2); }},
      {"unknown face zone", [](Mesh& m) { m.face_zone[1] = 9; }},
      {"unknown face zone below the ids", [](Mesh& m) { m.face_zone[1] = -7; }},
      {"unknown cell zone", [](Mesh& m) { m.cell_zone[1] = 0; }},
      {"boundary face in interior zone", [](Mesh& m) { m.face_zone[1] = 3; }},
      {"cell zone", [](Mesh& m) { m.cell_zone[0] = 2; }},
      {"field size", [](Mesh& m) { m.fields[1].values.pop_back(); }},
      {"components", [](Mesh& m) { m.fields[0].components = 0; }},
      {"duplicate field", [](Mesh& m) { m.fields[1].name = "level"; }},
      {"zone name", [](Mesh& m) { m.zones[0].name = "in let"; }},
      {"bc type", [](Mesh& m) { m.zones[0].bc_type = "door"; }},
      {"duplicate zone id", [](Mesh& m) { m.zones[1].id = 1; }},
      {"cell type", [](Mesh& m) { m.cell_type[1] = static_cast<CellType>(6); }},
      {"key alignment", [](Mesh& m) { m.cell_key[1].morton = 1; }},
      {"array lengths", [](Mesh& m) { m.cell_zone.pop_back(); }},
      {"offsets", [](Mesh& m) { m.face_offsets[0] = 1; }},
      {"not finite", [](Mesh& m) { m.nodes[3][1] = std::nan(""); }},
  };
  for (const auto& [what, brk] : breakers) {
    Mesh m = two_hexes();
    brk(m);
    EXPECT_NE(mesh_problem(m), "") << what;
    EXPECT_THROW(write_lmsh_bytes(m), InternalError) << what;
  }
  Mesh keyless = two_hexes();
  keyless.cell_key[0] = OctKey{0, 0, kNoLevel};
  keyless.cell_type[0] = CellType::Polyhedron;
  keyless.zones.push_back({4, ZoneKind::Cell, "fluid", "fluid"});
  keyless.cell_zone = {4, 4};
  keyless.fields[0].components = 2;
  keyless.fields[0].values = {1, 2, 3, 4};
  EXPECT_EQ(mesh_problem(keyless), "");
  expect_same(read_lmsh_bytes(write_lmsh_bytes(keyless), "t.lmsh"), keyless);
}

// Zone ids are any int32: ids too far apart for a table indexed by id are
// looked up all the same, and an id between them that no zone has is found.
TEST(Lmsh, ZoneIdsFarApartAreCheckedAsCloseOnes) {
  Mesh m = two_hexes();
  const auto renumber = [&](std::int32_t from, std::int32_t to) {
    for (MeshZone& z : m.zones)
      if (z.id == from) z.id = to;
    for (std::int32_t& z : m.face_zone)
      if (z == from) z = to;
  };
  renumber(1, -2000000000);
  renumber(3, 2000000000);
  EXPECT_EQ(mesh_problem(m), "");
  expect_same(read_lmsh_bytes(write_lmsh_bytes(m), "t.lmsh"), m);
  m.face_zone[1] = 5;
  EXPECT_NE(mesh_problem(m).find("which the zone table lacks"), std::string::npos) << mesh_problem(m);
  m.face_zone[1] = 2;  // the walls: another boundary zone, fine for this boundary face
  EXPECT_EQ(mesh_problem(m), "");
  m.zones.push_back({7, ZoneKind::Cell, "fluid", "fluid"});
  m.face_zone[0] = 7;
  EXPECT_NE(mesh_problem(m).find("a cell zone"), std::string::npos) << mesh_problem(m);
}

}  // namespace
}  // namespace lm
