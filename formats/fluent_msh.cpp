// fluent_msh.cpp — the FLUENT .msh writer (rules: fluent_msh.hpp).
#include "formats/fluent_msh.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cstring>
#include <map>
#include <memory>
#include <ostream>
#include <set>

#include "libcommon/errors.hpp"

namespace lm {
namespace {

// Text and bytes gathered in a block and handed to the stream a block at a
// time: formatting is the cost, and a block keeps it out of the stream's way.
// The block is a plain byte array written through a cursor (a std::string's
// append per four-byte number was a tenth of the binary export).
class Emitter {
 public:
  explicit Emitter(std::ostream& out) : out_(out), buffer_(new char[kCapacity]) {}
  void text(const char* s) { append(s, std::strlen(s)); }
  void text(const std::string& s) { append(s.data(), s.size()); }
  void ch(char c) {
    room(1);
    buffer_[size_++] = c;
  }
  void hex(std::uint64_t v) { number(v, 16); }
  void dec(std::uint64_t v) { number(v, 10); }
  void real(double v) {
    room(32);
    size_ = std::size_t(std::to_chars(buffer_.get() + size_, buffer_.get() + size_ + 32, v).ptr - buffer_.get());
  }
  template <typename T>
  void raw(T v) {  // little-endian: the machines this runs on are
    room(sizeof(T));
    std::memcpy(buffer_.get() + size_, &v, sizeof(T));
    size_ += sizeof(T);
  }
  void maybe_flush() {
    if (size_ >= kBlock) flush();
  }
  void flush() {
    out_.write(buffer_.get(), std::streamsize(size_));
    if (!out_) throw ResourceError("writing the FLUENT file failed (disk full?)");
    size_ = 0;
  }

 private:
  // Room for N more bytes (N at most kCapacity - kBlock, the slack).
  void room(std::size_t n) {
    if (size_ + n > kCapacity) flush();
  }
  void append(const char* data, std::size_t n) {
    if (size_ + n > kCapacity) flush();
    if (n > kCapacity) {
      out_.write(data, std::streamsize(n));
      if (!out_) throw ResourceError("writing the FLUENT file failed (disk full?)");
      return;
    }
    std::memcpy(buffer_.get() + size_, data, n);
    size_ += n;
    maybe_flush();
  }
  void number(std::uint64_t v, int base) {
    room(24);
    size_ = std::size_t(std::to_chars(buffer_.get() + size_, buffer_.get() + size_ + 24, v, base).ptr - buffer_.get());
  }
  static constexpr std::size_t kBlock = 1 << 20;
  static constexpr std::size_t kCapacity = kBlock + 4096;
  std::ostream& out_;
  std::unique_ptr<char[]> buffer_;
  std::size_t size_ = 0;
};

// Dense numbers for the mesh's zone ids (the zone table's, and -1 for cells
// without a zone), so that per-face and per-cell counts are array updates,
// not map lookups (two of those per face were a fifth of the export).
class ZoneSlots {
 public:
  explicit ZoneSlots(const Mesh& mesh) {
    lo_ = -1;
    std::int32_t hi = -1;
    for (const MeshZone& z : mesh.zones) lo_ = std::min(lo_, z.id), hi = std::max(hi, z.id);
    if (std::int64_t(hi) - lo_ < (std::int64_t{1} << 20)) {
      dense_.assign(std::size_t(std::int64_t(hi) - lo_ + 1), -1);
      const auto add = [&](std::int32_t id) {
        int& slot = dense_[std::size_t(std::int64_t(id) - lo_)];
        if (slot < 0) slot = int(ids_.size()), ids_.push_back(id);
      };
      add(-1);
      for (const MeshZone& z : mesh.zones) add(z.id);
    } else {
      sparse_[-1] = 0;
      ids_.push_back(-1);
      for (const MeshZone& z : mesh.zones)
        if (sparse_.emplace(z.id, int(ids_.size())).second) ids_.push_back(z.id);
    }
  }
  std::size_t size() const { return ids_.size(); }
  // Slot of ID (a zone of the table, or -1; mesh_problem has checked).
  int operator()(std::int32_t id) const {
    return dense_.empty() ? sparse_.at(id) : dense_[std::size_t(std::int64_t(id) - lo_)];
  }
  std::int32_t id(std::size_t slot) const { return ids_[slot]; }

 private:
  std::int32_t lo_ = 0;
  std::vector<int> dense_;
  std::map<std::int32_t, int> sparse_;
  std::vector<std::int32_t> ids_;
};

std::string comment_text(const std::string& s) {
  std::string out = s;
  for (char& c : out) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (!(std::isalnum(u) || c == ' ' || c == '_' || c == '.' || c == ':' || c == '=' || c == ',' || c == '/' ||
          c == '+' || c == '-'))
      c = '_';
  }
  return out;
}

int element_code(CellType t) {
  switch (t) {
    case CellType::Hex: return 4;
    case CellType::Prism: return 6;
    case CellType::Pyramid: return 5;
    case CellType::Tet: return 2;
    case CellType::Polyhedron: return 7;
  }
  throw InternalError("mesh2fluent: a cell type LMSH does not have");
}

// One zone of the file: a range of FLUENT ids, its LMSH zone and its kind.
struct FileZone {
  std::int32_t lmsh = -1;    // LMSH zone id (-1: the default cell zone)
  std::uint64_t id = 0;      // FLUENT zone id
  std::uint64_t first = 0, last = 0;
  int type_code = 0;         // element type (cells) or face type (faces)
  std::string type, name;    // zone type and name for the 45 section
};

void section_start(Emitter& e, bool binary, int index) {
  e.ch('(');
  e.dec(std::uint64_t(binary ? 2000 + index : index));
  e.text(" (");
}

void body_start(Emitter& e, bool binary) { e.text(binary ? ")\n(" : ")(\n"); }

void body_end(Emitter& e, bool binary, int index) {
  if (binary) {
    e.text(")\nEnd of Binary Section   ");
    e.dec(std::uint64_t(2000 + index));
    e.text(")\n");
  } else {
    e.text("))\n");
  }
}

}  // namespace

int fluent_bc_code(const std::string& t) {
  static const std::map<std::string, int> codes = {
      {"interior", 2},        {"wall", 3},           {"pressure-inlet", 4}, {"inlet-vent", 4},
      {"intake-fan", 4},      {"pressure-outlet", 5}, {"exhaust-fan", 5},   {"outlet-vent", 5},
      {"symmetry", 7},        {"pressure-far-field", 9}, {"velocity-inlet", 10}, {"periodic", 12},
      {"mass-flow-inlet", 20}, {"interface", 24},    {"outflow", 36},       {"axis", 37}};
  const auto it = codes.find(t);
  if (it == codes.end()) throw InternalError("mesh2fluent: no FLUENT code for zone type '" + t + "'");
  return it->second;
}

FluentZoneNames fluent_zone_names(const Mesh& mesh) {
  FluentZoneNames names;
  std::set<std::string> taken;  // lower case
  const auto lower = [](std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
  };
  for (const MeshZone& z : mesh.zones) {
    std::string name = z.name;
    for (int k = 2; taken.count(lower(name)); ++k) name = z.name + "_" + std::to_string(k);
    if (name != z.name) names.renamed.emplace_back(z.name, name);
    taken.insert(lower(name));
    names.name[z.id] = name;
  }
  return names;
}

void write_fluent_msh(const Mesh& mesh, std::ostream& out, const FluentWriteOptions& options,
                      const FluentZoneNames& names) {
  const std::string problem = mesh_problem(mesh);
  if (!problem.empty()) throw InternalError("mesh2fluent: invalid mesh: " + problem);
  const bool binary = options.binary;
  const std::uint64_t nodes = mesh.nodes.size(), faces = mesh.face_count(), cells = mesh.cell_count();
  const std::uint64_t limit = binary ? 0x7fffffffu : ~std::uint64_t{0} >> 1;
  if (nodes > limit || faces > limit || cells > limit)
    throw ResourceError("the mesh has more nodes, faces or cells than FLUENT's 32-bit binary indices hold; "
                        "write ASCII (without --binary)");

  // Cell zones: the mesh's cell zones in id order, then "fluid" for cells without one.
  std::map<std::int32_t, const MeshZone*> zone_of;
  for (const MeshZone& z : mesh.zones) zone_of[z.id] = &z;
  const ZoneSlots slots(mesh);
  std::map<std::int32_t, std::uint64_t> cells_in;
  {
    std::vector<std::uint64_t> count(slots.size(), 0);
    for (std::int32_t z : mesh.cell_zone) ++count[std::size_t(slots(z))];
    for (std::size_t k = 0; k < count.size(); ++k)
      if (count[k]) cells_in[slots.id(k)] = count[k];
  }
  // FLUENT ids: 1 the nodes, then cell zones, then face zones.
  std::uint64_t next_id = 2;
  std::vector<FileZone> cell_zones;
  std::set<std::string> used_names;
  for (const auto& [name_id, name] : names.name) used_names.insert(name);
  for (const auto& [z, count] : cells_in) {
    FileZone f;
    f.lmsh = z;
    f.id = next_id++;
    if (z >= 0) {
      f.type = zone_of.at(z)->bc_type;
      f.name = names.name.at(z);
    } else {
      f.type = "fluid";
      f.name = "fluid";
      for (int k = 2; used_names.count(f.name); ++k) f.name = "fluid_" + std::to_string(k);
    }
    cell_zones.push_back(f);
  }
  // FLUENT cell numbers: grouped by zone, in mesh order within a zone.
  std::vector<std::uint32_t> cell_number;  // empty: the mesh order is already grouped
  {
    bool grouped = true;
    for (std::size_t c = 1; c < cells && grouped; ++c) grouped = mesh.cell_zone[c] >= mesh.cell_zone[c - 1];
    std::uint64_t first = 1;
    for (FileZone& z : cell_zones) {
      z.first = first;
      z.last = first + cells_in[z.lmsh] - 1;
      first = z.last + 1;
    }
    if (!grouped) {
      cell_number.resize(cells);
      std::map<std::int32_t, std::uint64_t> next;
      for (const FileZone& z : cell_zones) next[z.lmsh] = z.first;
      for (std::size_t c = 0; c < cells; ++c) cell_number[c] = std::uint32_t(next[mesh.cell_zone[c]]++);
    }
  }
  const auto fluent_cell = [&](std::int64_t c) -> std::uint64_t {
    return cell_number.empty() ? std::uint64_t(c) + 1 : cell_number[std::size_t(c)];
  };
  for (FileZone& z : cell_zones) {
    int code = -1;
    for (std::size_t c = 0; c < cells; ++c) {
      if (mesh.cell_zone[c] != z.lmsh) continue;
      const int e = element_code(mesh.cell_type[c]);
      code = code < 0 || code == e ? e : 0;
      if (code == 0) break;
    }
    z.type_code = code;
  }

  // Face zones: interior ones first, each a range of FLUENT face numbers.
  std::map<std::int32_t, std::uint64_t> faces_in;
  std::map<std::int32_t, std::pair<std::uint64_t, std::uint64_t>> sizes;  // min, max nodes per face
  {
    std::vector<std::uint64_t> count(slots.size(), 0), fewest(slots.size(), ~std::uint64_t{0}),
        most(slots.size(), 0);
    for (std::size_t f = 0; f < faces; ++f) {
      const std::size_t z = std::size_t(slots(mesh.face_zone[f]));
      const std::uint64_t k = mesh.face_offsets[f + 1] - mesh.face_offsets[f];
      fewest[z] = std::min(fewest[z], k);
      most[z] = std::max(most[z], k);
      ++count[z];
    }
    for (std::size_t z = 0; z < count.size(); ++z)
      if (count[z]) faces_in[slots.id(z)] = count[z], sizes[slots.id(z)] = {fewest[z], most[z]};
  }
  std::vector<FileZone> face_zones;
  for (int pass = 0; pass < 2; ++pass)
    for (const auto& [z, count] : faces_in) {
      const MeshZone& mz = *zone_of.at(z);
      if ((mz.kind == ZoneKind::Interior) != (pass == 0)) continue;
      FileZone f;
      f.lmsh = z;
      f.id = next_id++;
      f.type = mz.bc_type;
      f.name = names.name.at(z);
      const auto [lo, hi] = sizes[z];
      f.type_code = lo == hi && (lo == 3 || lo == 4) ? int(lo) : hi > 4 ? 5 : 0;
      face_zones.push_back(f);
    }
  std::uint64_t first_face = 1;
  for (FileZone& z : face_zones) {
    z.first = first_face;
    z.last = first_face + faces_in[z.lmsh] - 1;
    first_face = z.last + 1;
  }

  Emitter e(out);
  for (const std::string& line : options.comments) {
    e.text("(0 \"");
    e.text(comment_text(line));
    e.text("\")\n");
  }
  if (binary) e.text("(0 \"machine configuration:\")\n(4 (60 0 0 1 2 4 4 4 8 4 8 4))\n");
  e.text("(0 \"grid dimensions:\")\n(2 3)\n");
  const auto declaration = [&](int index, std::uint64_t count, const char* tail) {
    e.ch('(');
    e.dec(std::uint64_t(index));
    e.text(" (0 1 ");
    e.hex(count);
    e.text(tail);
  };
  declaration(10, nodes, " 0 3))\n");
  declaration(12, cells, " 0))\n");
  declaration(13, faces, " 0))\n");

  // Nodes: one zone.
  e.text("(0 \"nodes:\")\n");
  section_start(e, binary, binary ? 1010 : 10);  // 3010: double precision
  e.text("1 1 ");
  e.hex(nodes);
  e.text(" 1 3");
  body_start(e, binary);
  for (const auto& x : mesh.nodes) {
    if (binary) {
      e.raw(x[0]), e.raw(x[1]), e.raw(x[2]);
    } else {
      e.real(x[0]), e.ch(' '), e.real(x[1]), e.ch(' '), e.real(x[2]), e.ch('\n');
    }
    e.maybe_flush();
  }
  body_end(e, binary, binary ? 1010 : 10);

  // Cells: a header per zone; a mixed zone lists each cell's element type.
  e.text("(0 \"cells:\")\n");
  for (const FileZone& z : cell_zones) {
    const bool mixed = z.type_code == 0;
    const bool section_binary = binary && mixed;
    section_start(e, section_binary, 12);
    e.hex(z.id), e.ch(' '), e.hex(z.first), e.ch(' '), e.hex(z.last), e.text(" 1 ");
    e.hex(std::uint64_t(z.type_code));
    if (!mixed) {
      e.text("))\n");
      continue;
    }
    body_start(e, section_binary);
    std::size_t on_line = 0;
    // In FLUENT order: the zone's cells in mesh order.
    for (std::size_t c = 0; c < cells; ++c) {
      if (mesh.cell_zone[c] != z.lmsh) continue;
      const int code = element_code(mesh.cell_type[c]);
      if (section_binary) {
        e.raw(std::int32_t(code));
      } else {
        e.hex(std::uint64_t(code));
        e.ch(++on_line % 32 == 0 ? '\n' : ' ');
      }
      e.maybe_flush();
    }
    if (!section_binary && on_line % 32 != 0) e.ch('\n');
    body_end(e, section_binary, 12);
  }

  // Faces, zone by zone: reversed loops (normal into c0 = owner), c1 the
  // neighbour or 0.
  e.text("(0 \"faces:\")\n");
  for (const FileZone& z : face_zones) {
    section_start(e, binary, 13);
    e.hex(z.id), e.ch(' '), e.hex(z.first), e.ch(' '), e.hex(z.last), e.ch(' ');
    e.hex(std::uint64_t(fluent_bc_code(z.type))), e.ch(' '), e.hex(std::uint64_t(z.type_code));
    body_start(e, binary);
    const bool counted = z.type_code == 0 || z.type_code == 5;
    for (std::size_t f = 0; f < faces; ++f) {
      if (mesh.face_zone[f] != z.lmsh) continue;
      const std::uint64_t b = mesh.face_offsets[f], end = mesh.face_offsets[f + 1];
      const std::uint64_t c0 = fluent_cell(mesh.face_owner[f]);
      const std::uint64_t c1 = mesh.face_neighbour[f] < 0 ? 0 : fluent_cell(mesh.face_neighbour[f]);
      if (binary) {
        if (counted) e.raw(std::int32_t(end - b));
        for (std::uint64_t k = end; k > b; --k) e.raw(std::int32_t(mesh.face_nodes[k - 1] + 1));
        e.raw(std::int32_t(c0)), e.raw(std::int32_t(c1));
      } else {
        if (counted) e.hex(end - b), e.ch(' ');
        for (std::uint64_t k = end; k > b; --k) e.hex(std::uint64_t(mesh.face_nodes[k - 1]) + 1), e.ch(' ');
        e.hex(c0), e.ch(' '), e.hex(c1), e.ch('\n');
      }
      e.maybe_flush();
    }
    body_end(e, binary, 13);
  }

  // Zone sections: decimal ids, lower-case types, no domain id.
  e.text("(0 \"zones:\")\n");
  for (const auto* list : {&cell_zones, &face_zones})
    for (const FileZone& z : *list) {
      e.text("(45 (");
      e.dec(z.id), e.ch(' '), e.text(z.type), e.ch(' '), e.text(z.name), e.text(")())\n");
    }
  e.flush();
}

}  // namespace lm
