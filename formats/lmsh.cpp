#include "formats/lmsh.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <optional>
#include <ostream>
#include <sstream>
#include <type_traits>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>

#include "formats/crc32.hpp"
#include "formats/zones.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/sha256.hpp"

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

// The bytes of an LMSH file, consumed once from the start to the end: from
// memory (the whole file in a view: stdin, the fuzzer, the tests), or from a
// regular file in pieces, with every big array read by read() straight into
// its vector. Why not the whole file in memory first: a 1.3 GB mesh then took
// 2.6 GB, and on this class of virtual machine every fresh gigabyte costs
// 0.5-2 s of the kernel's page clearing; streamed, it takes the mesh's 1.3 GB.
// Keeps the CRC-32 of the bytes consumed since crc_restart(); in file mode
// hands every byte read to a BackgroundSha256, in file order, for provenance.
class Source {
 public:
  explicit Source(std::string_view all) : data_(all.data()), end_(all.size()), size_(all.size()) {}
  // HASHER may be null (no digest wanted).
  Source(int fd, std::uint64_t size, const std::string& name, BackgroundSha256* hasher)
      : size_(size), fd_(fd), name_(&name), hasher_(hasher),
        buffer_(static_cast<std::size_t>(std::min<std::uint64_t>(kBuffer, size))) {  // no more room than the file needs
    data_ = buffer_.data();
  }

  std::uint64_t size() const { return size_; }
  std::uint64_t pos() const { return pos_; }

  // The next N bytes without consuming them. N <= kBuffer and N <= size() -
  // pos() (the caller checks); valid until the next call.
  const char* peek(std::size_t n) {
    if (pos_ + n > base_ + end_) refill();
    return data_ + (pos_ - base_);
  }
  // The same, consumed.
  const char* take(std::size_t n) {
    const char* p = peek(n);
    pos_ += n;
    return p;
  }
  // Copies the next N bytes (N <= size() - pos()) to OUT; in file mode all
  // but those already buffered come straight from the file. The hasher reads
  // OUT later, on its own thread: OUT must stay as it is until quiesce()
  // (the parse fills the mesh's arrays in place, and the mesh outlives it).
  void take_into(char* out, std::size_t n) {
    const std::size_t buffered = static_cast<std::size_t>(std::min<std::uint64_t>(n, base_ + end_ - pos_));
    if (buffered > 0) std::memcpy(out, take(buffered), buffered);
    if (buffered == n) return;
    out += buffered;
    n -= buffered;
    if (n < kBuffer) {
      std::memcpy(out, take(n), n);
      return;
    }
    flush_crc();
    for (std::size_t done = 0; done < n;) {
      const std::size_t piece = std::min(kPiece, n - done);
      read_fully(out + done, piece);
      crc_ = crc32_update(crc_, out + done, piece);
      if (hasher_) hasher_->add_borrowed(out + done, piece);
      done += piece;
    }
    pos_ += n;
    base_ = pos_;
    end_ = 0;
    crc_from_ = pos_;
  }
  // Consumes N bytes (N <= size() - pos()).
  void skip(std::uint64_t n) {
    while (n > 0) {
      const std::size_t step = static_cast<std::size_t>(std::min<std::uint64_t>(n, kBuffer));
      take(step);
      n -= step;
    }
  }
  void crc_restart() {
    crc_ = 0xFFFFFFFFU;
    crc_from_ = pos_;
  }
  // The CRC-32 of the bytes consumed since crc_restart().
  std::uint32_t crc() {
    flush_crc();
    return ~crc_;
  }
  // Waits until the hasher holds no bytes of the caller's: before anything
  // take_into() filled may be freed (parse_lmsh, on every exit).
  void quiesce() {
    if (hasher_) hasher_->drain();
  }
  // In file mode, throws unless the file ends where it did when it was opened.
  void expect_end() {
    if (fd_ < 0) return;
    char extra = 0;
    if (read_up_to(fd_, &extra, 1) > 0)
      throw BadInputError(*name_ + ": the file grew while it was read (it had " + std::to_string(size_) +
                          " bytes when opened); read it again when it is no longer being written");
  }

 private:
  static constexpr std::size_t kBuffer = std::size_t{1} << 20;  // >= every take() and peek()
  static constexpr std::size_t kPiece = std::size_t{4} << 20;   // of a direct read: hashing starts early

  void flush_crc() {
    if (pos_ > crc_from_) crc_ = crc32_update(crc_, data_ + (crc_from_ - base_), static_cast<std::size_t>(pos_ - crc_from_));
    crc_from_ = pos_;
  }
  // Keeps the bytes not yet consumed and fills the rest of the buffer from
  // the file (never past size()). Only in file mode: in memory every byte is
  // there, and callers never ask for more than size().
  void refill() {
    flush_crc();
    const std::size_t keep = static_cast<std::size_t>(base_ + end_ - pos_);
    std::memmove(buffer_.data(), data_ + (pos_ - base_), keep);
    base_ = pos_;
    end_ = keep;
    const std::size_t more = static_cast<std::size_t>(std::min<std::uint64_t>(kBuffer - keep, size_ - (base_ + end_)));
    read_fully(buffer_.data() + keep, more);
    if (hasher_) hasher_->add_copy(buffer_.data() + keep, more);
    end_ += more;
  }
  void read_fully(char* out, std::size_t n) {
    const long long got = read_up_to(fd_, out, n);
    if (got < 0) throw BadInputError(*name_ + ": read failed: " + std::strerror(errno) + "; check the disk and read it again");
    if (static_cast<std::size_t>(got) < n)
      throw BadInputError(*name_ + ": the file ended at offset " + std::to_string(read_offset_ + std::uint64_t(got)) +
                          " but had " + std::to_string(size_) +
                          " bytes when opened: it changed while it was read; read it again when it is no longer being written");
    read_offset_ += n;
  }

  const char* data_ = nullptr;  // bytes [base_, base_ + end_) of the file
  std::uint64_t base_ = 0;
  std::size_t end_ = 0;
  std::uint64_t pos_ = 0;       // bytes consumed
  std::uint64_t size_ = 0;
  std::uint32_t crc_ = 0xFFFFFFFFU;
  std::uint64_t crc_from_ = 0;  // consumed bytes from here on are not in crc_ yet (all buffered)
  int fd_ = -1;                 // file mode only, from here on
  const std::string* name_ = nullptr;
  BackgroundSha256* hasher_ = nullptr;
  std::vector<char> buffer_;
  std::uint64_t read_offset_ = 0;  // bytes read from the file
};

// Little-endian reader of one range of the file (up to END), with bounds
// checks that name the file, the chunk and the offset.
class In {
 public:
  In(Source& source, std::uint64_t end, const std::string& name, const std::string& chunk)
      : source_(source), end_(end), name_(name), chunk_(chunk) {}

  std::uint64_t pos() const { return source_.pos(); }
  std::uint64_t left() const { return end_ - source_.pos(); }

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
    const char* p = source_.take(static_cast<std::size_t>(n));
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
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
    std::string s(static_cast<std::size_t>(n), '\0');
    copy_to(s.data(), s.size());
    return s;
  }
  std::string str16(const char* what) { return raw(u16(what), what); }
  // Copies N bytes (checked by the caller with need/need_array) to OUT.
  void copy_to(void* out, std::size_t n) {
    need(n, "an array");
    // An empty array's destination may be null (vector::data() of an empty vector),
    // and memcpy's arguments must never be null, even for zero bytes.
    if (n == 0) return;
    source_.take_into(static_cast<char*>(out), n);
  }
  // Consumes what is left of the range.
  void skip_rest() { source_.skip(left()); }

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
           " at offset " + std::to_string(pos());
  }

  Source& source_;
  std::uint64_t end_;
  const std::string& name_;
  std::string chunk_;
};

// Reads COUNT plain little-endian values of T into OUT after checking they
// fit (never over-allocates): one copy on little-endian hosts (the file's
// byte order). In place, so that OUT is the mesh's own array, which the
// streaming hasher may still read after this returns (Source::take_into).
// The values are checked afterwards (mesh_problem).
template <typename T>
void read_plain(In& in, std::uint64_t count, const char* what, std::vector<T>& out) {
  static_assert(std::is_trivially_copyable<T>::value, "plain values only");
  in.need_array(count, sizeof(T), what);
  out.resize(static_cast<std::size_t>(count));
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  in.copy_to(out.data(), static_cast<std::size_t>(count) * sizeof(T));
#else
  static_assert(sizeof(T) == 0, "LMSH is little-endian; a big-endian host needs a byte-swapping read here");
#endif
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
  read_plain(in, n, "nodes", m.nodes);
}

void read_face(In& in, Mesh& m) {
  const std::uint64_t nf = in.u64("the face count");
  const std::uint64_t ni = in.u64("the face index count");
  // All per-face arrays together take 28 bytes per face, plus 8 for the last offset.
  in.need_array(nf, 28, "faces");
  read_plain(in, nf + 1, "face offsets", m.face_offsets);
  if (m.face_offsets.back() != ni)
    in.fail("chunk FACE: the last face offset is " + std::to_string(m.face_offsets.back()) +
            " but the chunk says " + std::to_string(ni) +
            " node indices; the file is corrupt, write it again");
  read_plain(in, ni, "face node indices", m.face_nodes);
  read_plain(in, nf, "face owners", m.face_owner);
  read_plain(in, nf, "face neighbours", m.face_neighbour);
  read_plain(in, nf, "face zones", m.face_zone);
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
  read_plain(in, n, "cell zones", m.cell_zone);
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
  in.need_array(n, 12, "fields");  // >= 2 + 1 + 1 + 8 bytes each
  m.fields.reserve(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    MeshField& f = m.fields.emplace_back();  // in the mesh at once: see read_plain
    f.name = in.str16("a field name");
    const std::uint8_t location = in.u8("a field location");
    if (location != 1 && location != 2)
      in.fail("field '" + f.name + "' has location " + std::to_string(location) +
              " (1 cell, 2 node); the file is corrupt, write it again");
    f.location = static_cast<FieldLocation>(location);
    f.components = in.u8("a field component count");
    const std::uint64_t count = in.u64("a field value count");
    read_plain(in, count, "field values", f.values);
  }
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

namespace {

// The parse proper, into M (empty).
void parse_lmsh_arrays(Source& source, const std::string& name, Mesh& m) {
  In head(source, source.size(), name, "");
  const std::size_t magic_len = static_cast<std::size_t>(std::min<std::uint64_t>(4, source.size()));
  if (magic_len == 0 || std::string_view(source.peek(magic_len), magic_len) != std::string_view("LMSH", magic_len))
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

  std::set<std::string> seen;
  for (std::uint32_t c = 0; c < chunk_count; ++c) {
    const std::uint64_t pos = source.pos();
    In ch(source, source.size(), name, "");
    if (ch.left() < 12)
      ch.fail("chunk " + str(c + 1) + " of " + str(chunk_count) + " at offset " + str(pos) +
              " is cut off (" + str(ch.left()) + " bytes of its 12-byte chunk header); the file is truncated, write it again");
    const std::string id = ch.raw(4, "a chunk id");
    const std::uint64_t size = ch.u64("a chunk size");
    const std::uint64_t payload = ch.pos();
    if (ch.left() < 4 || size > ch.left() - 4)
      ch.fail("chunk " + fourcc_text(id) + " at offset " + str(pos) + " says " + str(size) +
              " payload bytes but only " + str(ch.left() < 4 ? 0 : ch.left() - 4) +
              " remain before its checksum; the file is truncated or corrupt, write it again");
    source.crc_restart();
    In in(source, payload + size, name, id);
    // The payload's checksum is judged before anything read from it: a
    // corrupt chunk says so, whatever its content made of the parse. So every
    // failure inside the payload first consumes the rest of it and its CRC.
    const auto check_crc = [&] {
      in.skip_rest();
      const std::uint32_t actual = source.crc();
      In crc_in(source, payload + size + 4, name, id);
      if (crc_in.u32("the checksum") != actual)
        ch.fail("chunk " + fourcc_text(id) + " at offset " + str(pos) +
                " fails its checksum; the file is corrupt, write it again");
    };

    using Reader = void (*)(In&, Mesh&);
    static const std::pair<const char*, Reader> known[] = {
        {"NODE", read_node}, {"FACE", read_face}, {"CELL", read_cell},
        {"ZONE", read_zone}, {"FILD", read_fild}, {"PROV", read_prov}};
    for (const auto& k : known) {
      if (id != k.first) continue;
      if (!seen.insert(id).second) {
        check_crc();
        ch.fail("chunk " + id + " appears twice (second at offset " + str(payload - 12) +
                "); the file is corrupt, write it again");
      }
      try {
        k.second(in, m);
      } catch (const BadInputError&) {
        check_crc();
        throw;
      }
      if (in.left() != 0 && minor <= kLmshMinor) {
        const std::string message = "chunk " + id + " has " + str(in.left()) + " bytes after its content at offset " +
                                    str(in.pos()) + "; the file is corrupt, write it again";
        check_crc();
        in.fail(message);
      }
    }
    check_crc();  // also skips what a newer minor version added, and chunks not known here
  }
  if (source.pos() != source.size())
    head.fail(str(source.size() - source.pos()) + " bytes follow the last of the " + str(chunk_count) +
              " chunks at offset " + str(source.pos()) + "; the file is corrupt, write it again");
  source.expect_end();
  for (const char* required : {"NODE", "FACE", "CELL", "ZONE"})
    if (!seen.count(required))
      head.fail("required chunk " + std::string(required) +
                " is missing; the file is incomplete, write it again");
  const std::string problem = mesh_problem(m);
  if (!problem.empty()) head.fail(problem + "; the file is corrupt, write it again");
}

// The parse of both read_lmsh_bytes and a streamed file (read_lmsh): the
// same checks and messages in the same order, whatever the source.
Mesh parse_lmsh(Source& source, const std::string& name) {
  Mesh m;  // outlives every exit below, so the hasher never reads freed arrays
  try {
    parse_lmsh_arrays(source, name, m);
  } catch (...) {
    source.quiesce();
    throw;
  }
  source.quiesce();
  return m;
}

// The open regular file PATH, non-empty, or -1 (stdin, a pipe, a FIFO, an
// empty file or one that cannot be opened: read_input_bytes says what is
// wrong with those). SIZE gets its size.
int open_regular_file(const std::string& path, std::uint64_t& size) {
  struct stat st {};
  if (path.empty() || path == "-" || ::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_size <= 0) return -1;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return -1;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || st.st_size <= 0) {
    ::close(fd);
    return -1;
  }
  size = static_cast<std::uint64_t>(st.st_size);
  return fd;
}

// Streams the regular file FD of SIZE bytes; its SHA-256 to *DIGEST unless
// DIGEST is null.
Mesh stream_lmsh(int fd, std::uint64_t size, const std::string& name, std::string* digest) {
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  (void)::posix_fadvise(fd, 0, 0, POSIX_FADV_SEQUENTIAL);  // advice: failure changes nothing
  std::optional<BackgroundSha256> hasher;
  if (digest) hasher.emplace();
  Source source(fd, size, name, digest ? &*hasher : nullptr);
  Mesh mesh = parse_lmsh(source, name);
  if (digest) *digest = hasher->finish_hex();
  return mesh;
}

}  // namespace

Mesh read_lmsh_bytes(std::string_view bytes, const std::string& name) {
  Source source(bytes);
  return parse_lmsh(source, name);
}

namespace {

// read_lmsh, recording the input in PROVENANCE unless it is null.
Mesh read_lmsh_recorded(const std::string& path, Provenance* provenance) {
  std::uint64_t size = 0;
  const int fd = open_regular_file(path, size);
  if (fd >= 0) {
    std::string digest;
    Mesh mesh = stream_lmsh(fd, size, display_name(path), provenance ? &digest : nullptr);
    if (provenance) provenance->add_input_digest(path, digest);
    return mesh;
  }
  const InputBytes bytes(path);
  if (!provenance) return read_lmsh_bytes(bytes.view(), display_name(path));
  Mesh mesh;
  provenance->add_input_while(path, bytes.view(), [&] { mesh = read_lmsh_bytes(bytes.view(), display_name(path)); });
  return mesh;
}

}  // namespace

Mesh read_lmsh(const std::string& path) { return read_lmsh_recorded(path, nullptr); }

Mesh read_lmsh(const std::string& path, Provenance& provenance) { return read_lmsh_recorded(path, &provenance); }

bool is_lmsh_file(const std::string& path) {
  std::uint64_t size = 0;
  const int fd = open_regular_file(path, size);
  if (fd < 0) return false;
  char magic[4] = {};
  const bool lmsh = size >= 4 && ::pread(fd, magic, 4, 0) == 4 && std::memcmp(magic, "LMSH", 4) == 0;
  ::close(fd);
  return lmsh;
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
