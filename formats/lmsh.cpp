#include "formats/lmsh.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <ostream>
#include <sstream>
#include <type_traits>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include "formats/crc32.hpp"
#include "formats/zones.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"

namespace lm {

std::size_t Mesh::face_count() const { return face_offsets.empty() ? 0 : face_offsets.size() - 1; }

std::size_t Mesh::cell_count() const { return cell_type.size(); }

void Mesh::add_face(std::initializer_list<std::uint32_t> face, std::int64_t owner,
                    std::int64_t neighbour, std::int32_t zone) {
  if (face_offsets.empty()) face_offsets.push_back(0);
  face_nodes.insert(face_nodes.end(), face.begin(), face.end());
  face_offsets.push_back(face_nodes.size());
  face_owner.push_back(owner);
  face_neighbour.push_back(neighbour);
  face_zone.push_back(zone);
}

namespace {


// A printable form of a FourCC for messages.
std::string fourcc_text(const std::string& id) {
  std::string s;
  for (unsigned char c : id) {
    if (c >= 0x20 && c < 0x7F && c != '\\') {
      s.push_back(static_cast<char>(c));
    } else {
      static const char* hex = "0123456789abcdef";
      s += "\\x";
      s.push_back(hex[c >> 4]);
      s.push_back(hex[c & 15]);
    }
  }
  return s;
}

// Little-endian reader over one range of the file, with bounds checks that
// name the file, the chunk and the offset.
class In {
 public:
  In(std::string_view bytes, std::size_t begin, std::size_t end, const std::string& name,
     const std::string& chunk)
      : bytes_(bytes), pos_(begin), end_(end), name_(name), chunk_(chunk) {}

  std::size_t pos() const { return pos_; }
  std::size_t left() const { return end_ - pos_; }

  // Throws unless N more bytes are present.
  void need(std::uint64_t n, const char* what) const {
    if (n > left()) fail_short(n, what);
  }
  // Throws unless COUNT elements of SIZE bytes are present (no overflow).
  void need_array(std::uint64_t count, std::size_t size, const char* what) const {
    if (count > left() / size) fail_short_array(count, size, what);
  }

  std::uint64_t le(int n, const char* what) {
    need(static_cast<std::uint64_t>(n), what);
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i)
      v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes_[pos_ + i])) << (8 * i);
    pos_ += static_cast<std::size_t>(n);
    return v;
  }
  std::uint8_t u8(const char* w) { return static_cast<std::uint8_t>(le(1, w)); }
  std::uint16_t u16(const char* w) { return static_cast<std::uint16_t>(le(2, w)); }
  std::uint32_t u32(const char* w) { return static_cast<std::uint32_t>(le(4, w)); }
  std::uint64_t u64(const char* w) { return le(8, w); }
  std::int32_t i32(const char* w) { return static_cast<std::int32_t>(u32(w)); }
  std::int64_t i64(const char* w) { return static_cast<std::int64_t>(u64(w)); }
  double f64(const char* w) {
    const std::uint64_t u = u64(w);
    double v = 0;
    std::memcpy(&v, &u, sizeof v);
    return v;
  }
  std::string raw(std::uint64_t n, const char* what) {
    need(n, what);
    std::string s(bytes_.substr(pos_, static_cast<std::size_t>(n)));
    pos_ += static_cast<std::size_t>(n);
    return s;
  }
  std::string str16(const char* what) { return raw(u16(what), what); }
  // Copies N bytes (checked by the caller with need/need_array) to OUT.
  void copy_to(void* out, std::size_t n) {
    need(n, "an array");
    // An empty array's destination may be null (vector::data() of an empty vector),
    // and memcpy's arguments must never be null, even for zero bytes.
    if (n == 0) return;
    std::memcpy(out, bytes_.data() + pos_, n);
    pos_ += n;
  }

  [[noreturn]] void fail(const std::string& message) const {
    throw BadInputError(name_ + ": " + message);
  }

 private:
  [[noreturn]] void fail_short(std::uint64_t n, const char* what) const {
    fail(where() + " ends early reading " + what + " (needs " + std::to_string(n) +
         " bytes, " + std::to_string(left()) + " left); the file is truncated or corrupt, "
         "write it again");
  }
  [[noreturn]] void fail_short_array(std::uint64_t count, std::size_t size,
                                     const char* what) const {
    fail(where() + " says " + std::to_string(count) + " " + what + " of " +
         std::to_string(size) + " bytes but only " + std::to_string(left()) +
         " bytes are left; the file is truncated or corrupt, write it again");
  }
  std::string where() const {
    return (chunk_.empty() ? std::string("header") : "chunk " + fourcc_text(chunk_)) +
           " at offset " + std::to_string(pos_);
  }

  std::string_view bytes_;
  std::size_t pos_;
  std::size_t end_;
  const std::string& name_;
  std::string chunk_;
};

// Reads COUNT plain little-endian values of T after checking they fit (never
// over-allocates): one copy on little-endian hosts (the file's byte order),
// element by element elsewhere. The values are checked afterwards (mesh_problem).
template <typename T>
std::vector<T> read_plain(In& in, std::uint64_t count, const char* what) {
  static_assert(std::is_trivially_copyable<T>::value, "plain values only");
  in.need_array(count, sizeof(T), what);
  std::vector<T> v(static_cast<std::size_t>(count));
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  in.copy_to(v.data(), static_cast<std::size_t>(count) * sizeof(T));
#else
  static_assert(sizeof(T) == 0, "LMSH is little-endian; a big-endian host needs a byte-swapping read here");
#endif
  return v;
}

// Reads COUNT elements with READ after checking they fit (never over-allocates).
template <typename T, typename F>
std::vector<T> read_array(In& in, std::uint64_t count, std::size_t size, const char* what, F read) {
  in.need_array(count, size, what);
  std::vector<T> v;
  v.reserve(static_cast<std::size_t>(count));
  for (std::uint64_t i = 0; i < count; ++i) v.push_back(read());
  return v;
}

void read_node(In& in, Mesh& m) {
  const std::uint64_t n = in.u64("the node count");
  static_assert(sizeof(std::array<double, 3>) == 24, "nodes are three packed doubles");
  m.nodes = read_plain<std::array<double, 3>>(in, n, "nodes");
}

void read_face(In& in, Mesh& m) {
  const std::uint64_t nf = in.u64("the face count");
  const std::uint64_t ni = in.u64("the face index count");
  // All per-face arrays together take 28 bytes per face, plus 8 for the last offset.
  in.need_array(nf, 28, "faces");
  m.face_offsets = read_plain<std::uint64_t>(in, nf + 1, "face offsets");
  if (m.face_offsets.back() != ni)
    in.fail("chunk FACE: the last face offset is " + std::to_string(m.face_offsets.back()) +
            " but the chunk says " + std::to_string(ni) +
            " node indices; the file is corrupt, write it again");
  m.face_nodes = read_plain<std::uint32_t>(in, ni, "face node indices");
  m.face_owner = read_plain<std::int64_t>(in, nf, "face owners");
  m.face_neighbour = read_plain<std::int64_t>(in, nf, "face neighbours");
  m.face_zone = read_plain<std::int32_t>(in, nf, "face zones");
}

void read_cell(In& in, Mesh& m) {
  const std::uint64_t n = in.u64("the cell count");
  in.need_array(n, 18, "cells");  // 1 + 4 + 8 + 1 + 4 bytes per cell
  m.cell_type = read_array<CellType>(in, n, 1, "cell types",
                                     [&] { return static_cast<CellType>(in.u8("a cell type")); });
  m.cell_key.assign(static_cast<std::size_t>(n), OctKey{});
  for (OctKey& k : m.cell_key) k.tree = in.u32("a cell tree");
  for (OctKey& k : m.cell_key) k.morton = in.u64("a cell Morton code");
  for (OctKey& k : m.cell_key) k.level = in.u8("a cell level");
  m.cell_zone = read_plain<std::int32_t>(in, n, "cell zones");
}

void read_zone(In& in, Mesh& m) {
  const std::uint32_t n = in.u32("the zone count");
  m.zones = read_array<MeshZone>(in, n, 9, "zones", [&] {  // >= 4 + 1 + 2 + 2 bytes each
    MeshZone z;
    z.id = in.i32("a zone id");
    z.kind = static_cast<ZoneKind>(in.u8("a zone kind"));
    z.name = in.str16("a zone name");
    z.bc_type = in.str16("a zone bc type");
    return z;
  });
}

void read_fild(In& in, Mesh& m) {
  const std::uint32_t n = in.u32("the field count");
  m.fields = read_array<MeshField>(in, n, 12, "fields", [&] {  // >= 2 + 1 + 1 + 8 bytes each
    MeshField f;
    f.name = in.str16("a field name");
    const std::uint8_t location = in.u8("a field location");
    if (location != 1 && location != 2)
      in.fail("field '" + f.name + "' has location " + std::to_string(location) +
              " (1 cell, 2 node); the file is corrupt, write it again");
    f.location = static_cast<FieldLocation>(location);
    f.components = in.u8("a field component count");
    const std::uint64_t count = in.u64("a field value count");
    f.values = read_plain<double>(in, count, "field values");
    return f;
  });
}

void read_prov(In& in, Mesh& m) {
  const std::uint64_t n = in.u64("the provenance length");
  m.provenance = in.raw(n, "the provenance text");
}

bool is_one_of(const std::string& s, const std::vector<std::string>& list) {
  return std::find(list.begin(), list.end(), s) != list.end();
}

std::string str(std::uint64_t v) { return std::to_string(v); }
std::string sstr(std::int64_t v) { return std::to_string(v); }

// Problem with KEY, or "".
std::string key_problem(const OctKey& k) {
  if (k.level == kNoLevel) {
    if (k.tree != 0 || k.morton != 0) return "has no octree key (level 255) but a nonzero tree or Morton code";
    return "";
  }
  if (k.level > kMaxLevel) return "has octree level " + str(k.level) + " (0.." + str(kMaxLevel) + " or 255)";
  if (k.morton >> (3 * kMaxLevel)) return "has a Morton code above 2^57";
  const int low = 3 * (kMaxLevel - k.level);
  if (low > 0 && (k.morton & ((std::uint64_t{1} << low) - 1)) != 0)
    return "has a Morton code not aligned to its level " + str(k.level);
  return "";
}

}  // namespace

std::string mesh_problem(const Mesh& m) {
  if (m.zones.size() > 0xFFFFFFFFU || m.fields.size() > 0xFFFFFFFFU)
    return "more than 2^32-1 zones or fields";
  // Zones.
  std::unordered_map<std::int32_t, ZoneKind> kinds;
  std::unordered_set<std::string> zone_names;
  for (const MeshZone& z : m.zones) {
    const std::string zn = "zone " + sstr(z.id);
    if (z.kind != ZoneKind::Boundary && z.kind != ZoneKind::Interior && z.kind != ZoneKind::Cell)
      return zn + " has kind " + str(static_cast<std::uint8_t>(z.kind)) + " (1 boundary, 2 interior, 3 cell)";
    if (!kinds.emplace(z.id, z.kind).second) return "zone id " + sstr(z.id) + " appears twice";
    if (z.name.size() > 0xFFFF || !is_safe_zone_name(z.name))
      return zn + " has name '" + z.name.substr(0, 64) + "', which is not [A-Za-z0-9_.:-]+ (at most 65535 bytes)";
    if (!zone_names.insert(z.name).second) return "zone name '" + z.name + "' appears twice";
    bool bc_ok = false;
    if (z.kind == ZoneKind::Cell) bc_ok = z.bc_type == "fluid" || z.bc_type == "solid";
    else if (z.kind == ZoneKind::Boundary) bc_ok = z.bc_type != "interior" && is_one_of(z.bc_type, fluent_bc_types());
    else bc_ok = is_one_of(z.bc_type, fluent_bc_types());
    if (!bc_ok)
      return zn + " ('" + z.name + "') has bc type '" + z.bc_type.substr(0, 64) +
             "', not valid for its kind (cell zones: fluid or solid; others: a FLUENT type)";
  }
  // Nodes.
  for (std::size_t i = 0; i < m.nodes.size(); ++i)
    for (double c : m.nodes[i])
      if (!std::isfinite(c)) return "node " + str(i) + " has a coordinate that is not finite";
  // Faces.
  if (m.face_offsets.empty()) return "face offsets are empty (they start with 0)";
  if (m.face_offsets[0] != 0) return "the first face offset is " + str(m.face_offsets[0]) + ", not 0";
  const std::size_t nf = m.face_count();
  const std::size_t nc = m.cell_count();
  if (m.face_offsets.back() != m.face_nodes.size())
    return "the last face offset is " + str(m.face_offsets.back()) + " but there are " +
           str(m.face_nodes.size()) + " face node indices";
  if (m.face_owner.size() != nf || m.face_neighbour.size() != nf || m.face_zone.size() != nf)
    return "there are " + str(nf) + " faces but " + str(m.face_owner.size()) + " owners, " +
           str(m.face_neighbour.size()) + " neighbours and " + str(m.face_zone.size()) + " face zones";
  const auto fn = [](std::size_t f) { return "face " + str(f); };
  for (std::size_t f = 0; f < nf; ++f) {
    if (m.face_offsets[f + 1] < m.face_offsets[f]) return "face offsets decrease at " + fn(f);
    if (m.face_offsets[f + 1] - m.face_offsets[f] < 3)
      return fn(f) + " has " + str(m.face_offsets[f + 1] - m.face_offsets[f]) + " nodes (at least 3)";
  }
  for (std::size_t i = 0; i < m.face_nodes.size(); ++i)
    if (m.face_nodes[i] >= m.nodes.size())
      return "face node index " + str(i) + " is node " + str(m.face_nodes[i]) + " but there are " +
             str(m.nodes.size()) + " nodes";
  const auto ncs = static_cast<std::int64_t>(nc);
  for (std::size_t f = 0; f < nf; ++f) {
    const std::int64_t o = m.face_owner[f], n = m.face_neighbour[f];
    if (o < 0 || o >= ncs) return fn(f) + " has owner " + sstr(o) + " but there are " + str(nc) + " cells";
    if (n < -1 || n >= ncs) return fn(f) + " has neighbour " + sstr(n) + " but there are " + str(nc) + " cells (-1: boundary)";
    if (n == o) return fn(f) + " has the same cell " + sstr(o) + " as owner and neighbour";
    const auto z = kinds.find(m.face_zone[f]);
    if (z == kinds.end()) return fn(f) + " is in zone " + sstr(m.face_zone[f]) + ", which the zone table lacks";
    if (z->second == ZoneKind::Cell) return fn(f) + " is in zone " + sstr(m.face_zone[f]) + ", a cell zone";
    if (n == -1 && z->second != ZoneKind::Boundary)
      return fn(f) + " is a boundary face in zone " + sstr(m.face_zone[f]) + ", which is not a boundary zone";
  }
  // Cells.
  if (m.cell_key.size() != nc || m.cell_zone.size() != nc)
    return "there are " + str(nc) + " cell types but " + str(m.cell_key.size()) + " keys and " +
           str(m.cell_zone.size()) + " cell zones";
  const auto cn = [](std::size_t c) { return "cell " + str(c); };
  for (std::size_t c = 0; c < nc; ++c) {
    const auto t = static_cast<std::uint8_t>(m.cell_type[c]);
    if (t < 1 || t > 5) return cn(c) + " has type " + str(t) + " (1 hex, 2 prism, 3 pyramid, 4 tet, 5 polyhedron)";
    const std::string kp = key_problem(m.cell_key[c]);
    if (!kp.empty()) return cn(c) + " " + kp;
    const std::int32_t zid = m.cell_zone[c];
    if (zid != -1) {
      const auto z = kinds.find(zid);
      if (z == kinds.end()) return cn(c) + " is in zone " + sstr(zid) + ", which the zone table lacks";
      if (z->second != ZoneKind::Cell) return cn(c) + " is in zone " + sstr(zid) + ", which is not a cell zone";
    }
  }
  // Fields.
  std::unordered_set<std::string> field_names;
  for (const MeshField& fd : m.fields) {
    if (fd.name.size() > 0xFFFF || !is_safe_zone_name(fd.name))
      return "field '" + fd.name.substr(0, 64) + "' has a name that is not [A-Za-z0-9_.:-]+ (at most 65535 bytes)";
    if (!field_names.insert(fd.name).second) return "field '" + fd.name + "' appears twice";
    if (fd.location != FieldLocation::Cell && fd.location != FieldLocation::Node)
      return "field '" + fd.name + "' has location " + str(static_cast<std::uint8_t>(fd.location)) + " (1 cell, 2 node)";
    if (fd.components < 1 || fd.components > 9)
      return "field '" + fd.name + "' has " + sstr(fd.components) + " components (1..9)";
    const std::size_t entities = fd.location == FieldLocation::Cell ? nc : m.nodes.size();
    const bool cell = fd.location == FieldLocation::Cell;
    if (fd.values.size() / static_cast<std::size_t>(fd.components) != entities ||
        fd.values.size() % static_cast<std::size_t>(fd.components) != 0)
      return "field '" + fd.name + "' has " + str(fd.values.size()) + " values but " + str(entities) +
             (cell ? " cells" : " nodes") + " x " + sstr(fd.components) + " components need " +
             str(static_cast<std::uint64_t>(entities) * static_cast<std::uint64_t>(fd.components));
  }
  return "";
}

Mesh read_lmsh_bytes(std::string_view bytes, const std::string& name) {
  In head(bytes, 0, bytes.size(), name, "");
  const std::size_t magic_len = std::min<std::size_t>(4, bytes.size());
  if (bytes.compare(0, magic_len, std::string_view("LMSH", magic_len)) != 0 || bytes.empty())
    head.fail("not an LMSH mesh (it does not start with \"LMSH\"); give a .lmsh file written by levelmesh");
  head.raw(4, "the magic");
  const std::uint16_t major = head.u16("the major version");
  const std::uint16_t minor = head.u16("the minor version");
  if (major > kLmshMajor)
    head.fail("written by a newer levelmesh (LMSH " + str(major) + ".x); upgrade levelmesh");
  if (major == 0) head.fail("LMSH version 0." + str(minor) + " is not a released version; write the file again");
  const std::uint32_t flags = head.u32("the flags");
  if (flags != 0 && minor <= kLmshMinor)
    head.fail("header flags are " + str(flags) + " (LMSH 1.0 has none); the file is corrupt, write it again");
  const std::uint32_t chunk_count = head.u32("the chunk count");

  Mesh m;
  std::set<std::string> seen;
  std::size_t pos = head.pos();
  for (std::uint32_t c = 0; c < chunk_count; ++c) {
    In ch(bytes, pos, bytes.size(), name, "");
    if (ch.left() < 12)
      ch.fail("chunk " + str(c + 1) + " of " + str(chunk_count) + " at offset " + str(pos) +
              " is cut off (" + str(ch.left()) + " bytes of its 12-byte chunk header); the file is truncated, write it again");
    const std::string id = ch.raw(4, "a chunk id");
    const std::uint64_t size = ch.u64("a chunk size");
    const std::size_t payload = ch.pos();
    if (ch.left() < 4 || size > ch.left() - 4)
      ch.fail("chunk " + fourcc_text(id) + " at offset " + str(pos) + " says " + str(size) +
              " payload bytes but only " + str(ch.left() < 4 ? 0 : ch.left() - 4) +
              " remain before its checksum; the file is truncated or corrupt, write it again");
    const auto psize = static_cast<std::size_t>(size);
    In crc_in(bytes, payload + psize, bytes.size(), name, id);
    const std::uint32_t stored = crc_in.u32("the checksum");
    if (crc32(bytes.data() + payload, psize) != stored)
      ch.fail("chunk " + fourcc_text(id) + " at offset " + str(pos) +
              " fails its checksum; the file is corrupt, write it again");
    pos = payload + psize + 4;

    using Reader = void (*)(In&, Mesh&);
    static const std::pair<const char*, Reader> known[] = {
        {"NODE", read_node}, {"FACE", read_face}, {"CELL", read_cell},
        {"ZONE", read_zone}, {"FILD", read_fild}, {"PROV", read_prov}};
    for (const auto& k : known) {
      if (id != k.first) continue;
      if (!seen.insert(id).second)
        ch.fail("chunk " + id + " appears twice (second at offset " + str(payload - 12) +
                "); the file is corrupt, write it again");
      In in(bytes, payload, payload + psize, name, id);
      k.second(in, m);
      if (in.left() != 0 && minor <= kLmshMinor)
        in.fail("chunk " + id + " has " + str(in.left()) + " bytes after its content at offset " +
                str(in.pos()) + "; the file is corrupt, write it again");
    }
  }
  if (pos != bytes.size())
    head.fail(str(bytes.size() - pos) + " bytes follow the last of the " + str(chunk_count) +
              " chunks at offset " + str(pos) + "; the file is corrupt, write it again");
  for (const char* required : {"NODE", "FACE", "CELL", "ZONE"})
    if (!seen.count(required))
      head.fail("required chunk " + std::string(required) +
                " is missing; the file is incomplete, write it again");
  const std::string problem = mesh_problem(m);
  if (!problem.empty()) head.fail(problem + "; the file is corrupt, write it again");
  return m;
}

Mesh read_lmsh(const std::string& path) {
  const InputBytes bytes(path);
  return read_lmsh_bytes(bytes.view(), display_name(path));
}

Mesh read_lmsh(const std::string& path, Provenance& provenance) {
  const InputBytes bytes(path);
  Mesh mesh;
  provenance.add_input_while(path, bytes.view(), [&] { mesh = read_lmsh_bytes(bytes.view(), display_name(path)); });
  return mesh;
}

namespace {

// Streams one chunk: its header with the payload size (computed beforehand),
// the payload through a buffer (little-endian, CRC on the way), the CRC.
class ChunkWriter {
 public:
  ChunkWriter(std::ostream& out, const char* id, std::uint64_t size) : out_(out), expected_(size) {
    out_.write(id, 4);
    char header[8];
    for (int i = 0; i < 8; ++i) header[i] = static_cast<char>((size >> (8 * i)) & 0xFFU);
    out_.write(header, 8);
    buffer_.reserve(kBuffer + 64);
  }
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) buffer_.push_back(static_cast<char>((v >> (8 * i)) & 0xFFU));
    if (buffer_.size() >= kBuffer) flush();
  }
  void u8(std::uint8_t v) { le(v, 1); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void i32(std::int32_t v) { le(static_cast<std::uint32_t>(v), 4); }
  void i64(std::int64_t v) { le(static_cast<std::uint64_t>(v), 8); }
  void f64(double v) {
    std::uint64_t u = 0;
    std::memcpy(&u, &v, sizeof u);
    le(u, 8);
  }
  void text(const std::string& s) {
    buffer_ += s;
    if (buffer_.size() >= kBuffer) flush();
  }
  void str16(const std::string& s) {
    u16(static_cast<std::uint16_t>(s.size()));
    text(s);
  }
  // An array of integers or doubles, element by element in little-endian
  // order; on a little-endian machine that is the memory image, copied in
  // blocks.
  template <typename T>
  void array(const T* data, std::size_t count) {
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    const char* bytes = reinterpret_cast<const char*>(data);
    const std::size_t size = count * sizeof(T);
    if (size >= kBuffer) {
      // A big array goes to the stream as it lies in memory, a megabyte at a
      // time (the CRC of a piece is taken while it is still in cache): no
      // copy through the buffer.
      flush();
      for (std::size_t at = 0; at < size; at += kBuffer) {
        const std::size_t n = std::min(kBuffer, size - at);
        crc_ = crc32_update(crc_, bytes + at, n);
        out_.write(bytes + at, static_cast<std::streamsize>(n));
      }
      written_ += size;
      return;
    }
    buffer_.append(bytes, size);
    if (buffer_.size() >= kBuffer) flush();
#else
    for (std::size_t i = 0; i < count; ++i) {
      if constexpr (std::is_floating_point_v<T>) f64(data[i]); else le(static_cast<std::uint64_t>(data[i]), sizeof(T));
    }
#endif
  }
  // COUNT values VALUE(0 .. COUNT-1) of type T (an unsigned integer), staged
  // in blocks: a column of a struct array, without a call per byte.
  template <typename T, typename Value>
  void column(std::size_t count, const Value& value) {
    constexpr std::size_t kBlock = 4096;
    T block[kBlock];
    for (std::size_t first = 0; first < count; first += kBlock) {
      const std::size_t n = std::min(kBlock, count - first);
      for (std::size_t i = 0; i < n; ++i) block[i] = value(first + i);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
      buffer_.append(reinterpret_cast<const char*>(block), n * sizeof(T));
      if (buffer_.size() >= kBuffer) flush();
#else
      for (std::size_t i = 0; i < n; ++i) le(block[i], sizeof(T));
#endif
    }
  }
  void finish() {
    flush();
    if (written_ != expected_)
      throw InternalError("write_lmsh: chunk size " + std::to_string(written_) + " differs from its header " +
                          std::to_string(expected_) + " (a levelmesh bug)");
    const std::uint32_t crc = crc_ ^ 0xFFFFFFFFU;
    char tail[4];
    for (int i = 0; i < 4; ++i) tail[i] = static_cast<char>((crc >> (8 * i)) & 0xFFU);
    out_.write(tail, 4);
  }

 private:
  static constexpr std::size_t kBuffer = std::size_t{1} << 20;
  void flush() {
    crc_ = crc32_update(crc_, buffer_.data(), buffer_.size());
    out_.write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
    written_ += buffer_.size();
    buffer_.clear();
  }
  std::ostream& out_;
  std::uint64_t expected_, written_ = 0;
  std::uint32_t crc_ = 0xFFFFFFFFU;
  std::string buffer_;
};

static_assert(sizeof(std::array<double, 3>) == 24, "node coordinates must be packed");

}  // namespace

void write_lmsh(const Mesh& m, std::ostream& out) {
  const std::string problem = mesh_problem(m);
  if (!problem.empty())
    throw InternalError("write_lmsh: " + problem + " (a levelmesh bug; please report it)");
  {
    char header[16] = {'L', 'M', 'S', 'H'};
    const std::uint32_t words[3] = {std::uint32_t(kLmshMajor) | std::uint32_t(kLmshMinor) << 16, 0, 6};
    for (int w = 0; w < 3; ++w)
      for (int i = 0; i < 4; ++i) header[4 + 4 * w + i] = static_cast<char>((words[w] >> (8 * i)) & 0xFFU);
    out.write(header, 16);
  }
  const std::uint64_t nodes = m.nodes.size(), faces = m.face_count(), indices = m.face_nodes.size(),
                      cells = m.cell_count();
  {
    ChunkWriter c(out, "NODE", 8 + 24 * nodes);
    c.u64(nodes);
    c.array(m.nodes.empty() ? nullptr : m.nodes.front().data(), 3 * nodes);
    c.finish();
  }
  {
    ChunkWriter c(out, "FACE", 16 + 8 * (faces + 1) + 4 * indices + 20 * faces);
    c.u64(faces);
    c.u64(indices);
    c.array(m.face_offsets.data(), m.face_offsets.size());
    c.array(m.face_nodes.data(), indices);
    c.array(m.face_owner.data(), faces);
    c.array(m.face_neighbour.data(), faces);
    c.array(m.face_zone.data(), faces);
    c.finish();
  }
  {
    ChunkWriter c(out, "CELL", 8 + 18 * cells);
    c.u64(cells);
    c.column<std::uint8_t>(cells, [&](std::size_t i) { return static_cast<std::uint8_t>(m.cell_type[i]); });
    c.column<std::uint32_t>(cells, [&](std::size_t i) { return m.cell_key[i].tree; });
    c.column<std::uint64_t>(cells, [&](std::size_t i) { return m.cell_key[i].morton; });
    c.column<std::uint8_t>(cells, [&](std::size_t i) { return m.cell_key[i].level; });
    c.array(m.cell_zone.data(), cells);
    c.finish();
  }
  {
    std::uint64_t size = 4;
    for (const MeshZone& z : m.zones) size += 4 + 1 + 2 + z.name.size() + 2 + z.bc_type.size();
    ChunkWriter c(out, "ZONE", size);
    c.u32(static_cast<std::uint32_t>(m.zones.size()));
    for (const MeshZone& z : m.zones) {
      c.i32(z.id);
      c.u8(static_cast<std::uint8_t>(z.kind));
      c.str16(z.name);
      c.str16(z.bc_type);
    }
    c.finish();
  }
  {
    std::uint64_t size = 4;
    for (const MeshField& f : m.fields) size += 2 + f.name.size() + 1 + 1 + 8 + 8 * f.values.size();
    ChunkWriter c(out, "FILD", size);
    c.u32(static_cast<std::uint32_t>(m.fields.size()));
    for (const MeshField& f : m.fields) {
      c.str16(f.name);
      c.u8(static_cast<std::uint8_t>(f.location));
      c.u8(static_cast<std::uint8_t>(f.components));
      c.u64(f.values.size());
      c.array(f.values.data(), f.values.size());
    }
    c.finish();
  }
  {
    ChunkWriter c(out, "PROV", 8 + m.provenance.size());
    c.u64(m.provenance.size());
    c.text(m.provenance);
    c.finish();
  }
  if (!out) throw ResourceError("write_lmsh: the output stream refused the mesh (disk full?)");
}

std::string lmsh_version_text() {
  return "LMSH " + std::to_string(kLmshMajor) + "." + std::to_string(kLmshMinor) + " (reads every " +
         std::to_string(kLmshMajor) + ".x)";
}

std::string write_lmsh_bytes(const Mesh& mesh) {
  std::ostringstream out;
  write_lmsh(mesh, out);
  return std::move(out).str();
}

void write_lmsh(const Mesh& mesh, const std::string& path) {
  AtomicOutput output(path, true);
  write_lmsh(mesh, output.stream());
  output.commit();
}

}  // namespace lm
