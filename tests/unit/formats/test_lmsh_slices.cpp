// Tests of the slice-by-slice LMSH writer (the parallel output path): CRC-32
// combination, and a mesh cut into 1 to 5 uneven slices written at their
// offsets gives exactly the bytes of write_lmsh_bytes().
#include <gtest/gtest.h>

#include <random>
#include <string>

#include "formats/crc32.hpp"
#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

TEST(Crc32, KnownValueAndCombination) {
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926U);
  std::mt19937 rng(5);
  std::string data(10000, '\0');
  for (auto& ch : data) ch = char(rng());
  for (std::size_t cut : {0, 1, 7, 8, 9, 4095, 9999, 10000}) {
    const std::string a = data.substr(0, cut), b = data.substr(cut);
    EXPECT_EQ(crc32_combine(crc32(a.data(), a.size()), crc32(b.data(), b.size()), b.size()),
              crc32(data.data(), data.size()))
        << "cut " << cut;
    // The running state carried over a cut is the state of the whole.
    const std::uint32_t state = crc32_update(crc32_update(0xFFFFFFFFU, a.data(), a.size()), b.data(), b.size());
    EXPECT_EQ(state ^ 0xFFFFFFFFU, crc32(data.data(), data.size())) << "cut " << cut;
  }
}

// The register after DATA, one bit at a time: the definition, to check the
// folded computation against at every length, alignment and start register.
std::uint32_t bitwise_update(std::uint32_t state, const std::string& data, std::size_t from, std::size_t n) {
  for (std::size_t i = from; i < from + n; ++i) {
    state ^= std::uint8_t(data[i]);
    for (int bit = 0; bit < 8; ++bit) state = (state & 1U) ? (state >> 1) ^ 0xEDB88320U : state >> 1;
  }
  return state;
}

TEST(Crc32, EveryLengthAlignmentAndStartAgreeWithTheBitwiseDefinition) {
  std::mt19937 rng(11);
  std::string data(3000, '\0');
  for (auto& ch : data) ch = char(rng());
  std::size_t checked = 0;
  for (std::size_t n = 0; n <= 600; ++n)
    for (std::size_t from : {std::size_t(0), std::size_t(1), std::size_t(7), std::size_t(13)}) {
      const std::uint32_t start = n % 3 == 0 ? 0xFFFFFFFFU : std::uint32_t(rng());
      ASSERT_EQ(crc32_update(start, data.data() + from, n), bitwise_update(start, data, from, n))
          << n << " bytes from " << from;
      ++checked;
    }
  // Long runs: the four-block loop many times over, and every tail after it.
  for (std::size_t n : {2048, 2049, 2063, 2064, 2111, 2999}) {
    const std::uint32_t start = std::uint32_t(rng());
    EXPECT_EQ(crc32_update(start, data.data() + 1, n), bitwise_update(start, data, 1, n)) << n;
  }
  EXPECT_EQ(checked, 601u * 4u);
}

// An N x N x N block of unit hexes with a cell and a node field.
Mesh hex_block(int n) {
  Mesh m;
  const auto node = [n](int i, int j, int k) { return std::uint32_t(i + (n + 1) * (j + (n + 1) * k)); };
  const auto cell = [n](int i, int j, int k) { return std::int64_t(i + n * (j + n * k)); };
  for (int k = 0; k <= n; ++k)
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) m.nodes.push_back({double(i), double(j) * 1.5, double(k) * 0.5});
  m.zones = {{1, ZoneKind::Boundary, "walls", "wall"}, {2, ZoneKind::Interior, "interior", "interior"},
             {3, ZoneKind::Cell, "fluid", "fluid"}};
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        m.cell_type.push_back(CellType::Hex);
        m.cell_key.push_back(OctKey{std::uint32_t(k), std::uint64_t(i) << 48, std::uint8_t(3)});
        m.cell_zone.push_back(3);
        const std::int64_t c = cell(i, j, k);
        // The +x, +y, +z faces of each cell, and the -x/-y/-z ones on the boundary.
        const bool last[3] = {i == n - 1, j == n - 1, k == n - 1};
        m.add_face({node(i + 1, j, k), node(i + 1, j + 1, k), node(i + 1, j + 1, k + 1), node(i + 1, j, k + 1)}, c,
                   last[0] ? -1 : cell(i + 1, j, k), last[0] ? 1 : 2);
        m.add_face({node(i, j + 1, k), node(i, j + 1, k + 1), node(i + 1, j + 1, k + 1), node(i + 1, j + 1, k)}, c,
                   last[1] ? -1 : cell(i, j + 1, k), last[1] ? 1 : 2);
        m.add_face({node(i, j, k + 1), node(i + 1, j, k + 1), node(i + 1, j + 1, k + 1), node(i, j + 1, k + 1)}, c,
                   last[2] ? -1 : cell(i, j, k + 1), last[2] ? 1 : 2);
        if (i == 0) m.add_face({node(0, j, k), node(0, j, k + 1), node(0, j + 1, k + 1), node(0, j + 1, k)}, c, -1, 1);
      }
  MeshField phi{"phi", FieldLocation::Cell, 1, {}};
  MeshField speed{"velocity", FieldLocation::Node, 3, {}};
  for (std::size_t c = 0; c < m.cell_count(); ++c) phi.values.push_back(0.25 * double(c) - 3);
  for (std::size_t v = 0; v < m.nodes.size(); ++v)
    for (int a = 0; a < 3; ++a) speed.values.push_back(double(v) * (a + 1));
  m.fields = {phi, speed};
  m.provenance = R"({"tool":"test"})";
  return m;
}

// Slice S of K of MESH (uneven: the slices grow with S).
Mesh slice_of(const Mesh& m, std::uint64_t node0, std::uint64_t node1, std::uint64_t face0, std::uint64_t face1,
              std::uint64_t cell0, std::uint64_t cell1) {
  Mesh s;
  s.nodes.assign(m.nodes.begin() + node0, m.nodes.begin() + node1);
  s.face_offsets = {0};
  for (std::uint64_t f = face0; f < face1; ++f) {
    for (auto k = m.face_offsets[f]; k < m.face_offsets[f + 1]; ++k) s.face_nodes.push_back(m.face_nodes[k]);
    s.face_offsets.push_back(s.face_nodes.size());
    s.face_owner.push_back(m.face_owner[f]);
    s.face_neighbour.push_back(m.face_neighbour[f]);
    s.face_zone.push_back(m.face_zone[f]);
  }
  s.cell_type.assign(m.cell_type.begin() + cell0, m.cell_type.begin() + cell1);
  s.cell_key.assign(m.cell_key.begin() + cell0, m.cell_key.begin() + cell1);
  s.cell_zone.assign(m.cell_zone.begin() + cell0, m.cell_zone.begin() + cell1);
  for (const MeshField& f : m.fields) {
    MeshField g = f;
    const std::uint64_t a = f.location == FieldLocation::Cell ? cell0 : node0;
    const std::uint64_t b = f.location == FieldLocation::Cell ? cell1 : node1;
    g.values.assign(f.values.begin() + a * f.components, f.values.begin() + b * f.components);
    s.fields.push_back(g);
  }
  return s;
}

void into_string(void* context, std::uint64_t offset, const char* data, std::size_t size) {
  auto& out = *static_cast<std::string*>(context);
  ASSERT_LE(offset + size, out.size());
  out.replace(offset, size, data, size);
}

TEST(LmshSlices, AnySplitGivesTheBytesOfTheWholeWriter) {
  const Mesh mesh = hex_block(5);
  const std::string expected = write_lmsh_bytes(mesh);
  const LmshCounts counts{mesh.nodes.size(), mesh.face_count(), mesh.face_nodes.size(), mesh.cell_count()};
  for (std::uint64_t k = 1; k <= 5; ++k) {
    Mesh meta = mesh;
    for (auto& f : meta.fields) f.values.clear();  // the layout needs no values
    const LmshLayout layout(counts, meta);
    ASSERT_EQ(layout.file_size(), expected.size());
    std::string file(layout.file_size(), '\x55');
    std::vector<LmshPiece> pieces;
    // Slice boundaries at s^2 / k^2 of each array: uneven, some slices small.
    const auto cut = [k](std::uint64_t total, std::uint64_t s) { return total * s * s / (k * k); };
    for (std::uint64_t s = 0; s < k; ++s) {
      const std::uint64_t f0 = cut(counts.faces, s), f1 = cut(counts.faces, s + 1);
      const Mesh part = slice_of(mesh, cut(counts.nodes, s), cut(counts.nodes, s + 1), f0, f1, cut(counts.cells, s),
                                 cut(counts.cells, s + 1));
      const LmshSlice slice{&part, cut(counts.nodes, s), f0, mesh.face_offsets[f0], cut(counts.cells, s)};
      const auto mine = layout.write_slice(slice, into_string, &file);
      pieces.insert(pieces.end(), mine.begin(), mine.end());
    }
    layout.write_frame(pieces, into_string, &file);
    EXPECT_EQ(file, expected) << k << " slices";
    EXPECT_NO_THROW(read_lmsh_bytes(file, "sliced.lmsh"));
  }
}

TEST(LmshSlices, AMissingSliceIsCaught) {
  const Mesh mesh = hex_block(3);
  const LmshCounts counts{mesh.nodes.size(), mesh.face_count(), mesh.face_nodes.size(), mesh.cell_count()};
  const LmshLayout layout(counts, mesh);
  std::string file(layout.file_size(), '\0');
  const Mesh half = slice_of(mesh, 0, counts.nodes / 2, 0, counts.faces, 0, counts.cells);
  const auto pieces = layout.write_slice(LmshSlice{&half, 0, 0, 0, 0}, into_string, &file);
  EXPECT_THROW(layout.write_frame(pieces, into_string, &file), InternalError);
}

}  // namespace
}  // namespace lm
