// fluent_msh_read.cpp — the FLUENT .msh reader (rules: fluent_msh_read.hpp).
//
// One pass over the bytes with a hand-written tokenizer: a cursor, a table of
// character classes and of hex digit values, std::from_chars for coordinates.
// Sections are read as they come; what depends on other sections (ranges
// against declarations that may come later, zone names from 39/45 sections at
// the end of the file) is checked once everything is read.
#include "formats/fluent_msh_read.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <limits>
#include <map>
#include <new>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "formats/zones.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

using u64 = std::uint64_t;

// ---- Character classes ---------------------------------------------------

enum : std::uint8_t { kSpace = 1, kDelim = 2 };  // a token ends at a delimiter

struct CharTables {
  std::array<std::uint8_t, 256> cls{};  // kSpace | kDelim bits
  std::array<std::uint8_t, 256> hex{};  // digit value, 0xFF for non-digits
};

constexpr CharTables make_tables() {
  CharTables t{};
  for (int i = 0; i < 256; ++i) t.hex[std::size_t(i)] = 0xFF;
  for (int c = '0'; c <= '9'; ++c) t.hex[std::size_t(c)] = std::uint8_t(c - '0');
  for (int c = 'a'; c <= 'f'; ++c) t.hex[std::size_t(c)] = std::uint8_t(c - 'a' + 10);
  for (int c = 'A'; c <= 'F'; ++c) t.hex[std::size_t(c)] = std::uint8_t(c - 'A' + 10);
  const char spaces[] = " \t\n\r\f\v";
  for (int i = 0; spaces[i] != 0; ++i) t.cls[std::size_t(static_cast<unsigned char>(spaces[i]))] = kSpace | kDelim;
  t.cls[std::size_t('(')] = kDelim;
  t.cls[std::size_t(')')] = kDelim;
  return t;
}

constexpr CharTables kTables = make_tables();

inline std::size_t uc(char c) { return static_cast<unsigned char>(c); }
inline bool is_space(char c) { return (kTables.cls[uc(c)] & kSpace) != 0; }
inline bool is_delim(char c) { return (kTables.cls[uc(c)] & kDelim) != 0; }

// Little-endian loads, byte by byte so that they hold on any host (compilers
// turn them into single loads).
inline std::uint32_t le32(const char* p) {
  unsigned char b[4];
  std::memcpy(b, p, 4);
  return std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8 | std::uint32_t(b[2]) << 16 | std::uint32_t(b[3]) << 24;
}
inline u64 le64(const char* p) { return u64(le32(p)) | u64(le32(p + 4)) << 32; }
inline double f32(const char* p) {
  const std::uint32_t u = le32(p);
  float f;
  std::memcpy(&f, &u, 4);
  return double(f);
}
inline double f64(const char* p) {
  const u64 u = le64(p);
  double d;
  std::memcpy(&d, &u, 8);
  return d;
}

std::string hx(u64 v) {
  char b[20];
  const auto r = std::to_chars(b, b + sizeof b, v, 16);
  return "0x" + std::string(b, r.ptr);
}
std::string dc(u64 v) { return std::to_string(v); }

std::string lower(std::string s) {
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
  return s;
}

// The fewest bytes one item can take in any valid file: a node has 3
// coordinates of at least one character and a separator (float32 binary
// takes 12); a face has >= 5 values of >= 2 bytes (binary 4 each); a cell has
// >= 4 faces and a face bounds at most 2 cells, so a cell takes >= 2 faces'
// bytes. Declared counts above size / these are corrupt and refused before
// anything is allocated for them.
constexpr u64 kNodeBytes = 6, kFaceBytes = 10, kCellBytes = 20;
constexpr u64 kMaxCellIndex = u64{1} << 62;  // fits int64 owners with room to spare
constexpr char kTrailer[] = "End of Binary Section";

struct NodeRun {
  u64 first, last;
  std::size_t offset;  // of the section
};
struct CellRun {
  u64 first, last;
  std::size_t offset, zone;  // zone: index into Parser::zones_
};
struct FaceRun {
  u64 first, last;
  std::size_t offset, zone;
  std::size_t start;  // its first face in reading order
};
struct GridZone {  // a face or cell zone of a 12/13 header
  std::int32_t id = 0;
  bool cell = false;
  std::size_t offset = 0;       // of its first section
  u64 faces = 0, two_cell = 0;  // face zones: faces, those with two cells
};
struct ZoneSection {  // a 39/45 section
  std::string type, name;
  std::size_t offset;
};

struct Header {
  std::array<u64, 8> v{};
  int n = 0;
};

class Parser {
 public:
  Parser(std::string_view bytes, const std::string& name)
      : b_(bytes.data()), p_(b_), e_(b_ + bytes.size()), name_(name) {}

  Mesh run() {
    if (b_ == e_) fail_file("the file is empty; give a FLUENT mesh file (.msh)");
    while (true) {
      skip_ws();
      if (p_ == e_) break;
      if (*p_ == '(') {
        section();
        continue;
      }
      if (*p_ == ')')
        fail_file("')' at " + position(p_) +
                  " closes no section: the parentheses are unbalanced; the file is corrupt, export it again");
      fail_file("unexpected " + shown(p_) + " at " + position(p_) +
                " outside any section; a FLUENT mesh is a sequence of (index ...) sections: the file is "
                "corrupt or not a FLUENT mesh");
    }
    return assemble();
  }

 private:
  // ---- Messages ----------------------------------------------------------

  std::size_t offset(const char* at) const { return std::size_t(at - b_); }
  std::string position(const char* at) const {
    return "byte " + dc(offset(at)) + " (line " + dc(1 + u64(std::count(b_, at, '\n'))) + ")";
  }
  std::string position(std::size_t off) const { return position(b_ + off); }

  [[noreturn]] void fail_file(const std::string& what) const { throw BadInputError(name_ + ": " + what); }
  // A problem inside the current section.
  [[noreturn]] void fail(const std::string& what) const {
    if (index_ < 0) fail_file("the section at " + position(sec_) + ": " + what);
    fail_file("section " + dc(u64(index_)) + " at " + position(sec_) + ": " + what);
  }
  [[noreturn]] void truncated() const {
    fail(
        "the file ends inside this section: it is truncated (or a parenthesis is missing); copy or export "
        "it again");
  }

  // The token at AT, quoted and made printable, for messages.
  std::string shown(const char* at) const {
    if (at >= e_) return "the end of the file";
    std::string s;
    const auto add = [&s](char c) {
      const unsigned char u = static_cast<unsigned char>(c);
      if (u >= 0x20 && u < 0x7f && u != '\'') {
        s += c;
      } else {
        const char* digits = "0123456789abcdef";
        s += "\\x";
        s += digits[u >> 4];
        s += digits[u & 15];
      }
    };
    for (const char* q = at; q < e_ && s.size() < 24 && !is_delim(*q); ++q) add(*q);
    if (s.empty()) add(*at);
    return "'" + s + "'";
  }

  // ---- Tokens ------------------------------------------------------------

  void skip_ws() {
    while (p_ < e_ && is_space(*p_)) ++p_;
  }
  // The next non-space character (not consumed); truncation if none.
  char next() {
    skip_ws();
    if (p_ == e_) truncated();
    return *p_;
  }
  void expect(char c, const char* what) {
    if (next() != c)
      fail(std::string("expected '") + c + "' " + what + " at " + position(p_) + " but found " + shown(p_) +
           "; the section is malformed: export the file again");
    ++p_;
  }
  [[noreturn]] void ends_early(const char* what) const {
    fail("the body ends at " + position(p_) + " where " + what +
         " was expected: it holds fewer values than its header's range announces; the file is corrupt or "
         "truncated, export it again");
  }
  [[noreturn]] void bad_number(const char* s, const char* what, const char* kind) const {
    fail(shown(s) + " at " + position(s) + " (" + what + ") is not " + kind + "; the file is corrupt: export it again");
  }

  // A hexadecimal token (grid sections write every index and count in hex).
  u64 hex(const char* what) {
    if (next() == ')') ends_early(what);
    const char* s = p_;
    u64 v = 0;
    while (p_ < e_) {
      const std::uint8_t d = kTables.hex[uc(*p_)];
      if (d > 15) break;
      if (v >> 60) fail(shown(s) + " at " + position(s) + " (" + what + ") is too large; the file is corrupt");
      v = v << 4 | d;
      ++p_;
    }
    if (p_ == s || (p_ < e_ && !is_delim(*p_)))
      bad_number(s, what, "a hexadecimal number, as FLUENT writes indices (0-9, a-f)");
    return v;
  }

  // A decimal token.
  u64 dec(const char* what) {
    if (next() == ')') ends_early(what);
    const char* s = p_;
    u64 v = 0;
    while (p_ < e_ && *p_ >= '0' && *p_ <= '9') {
      if (v > (std::numeric_limits<u64>::max() - 9) / 10)
        fail(shown(s) + " at " + position(s) + " (" + what + ") is too large; the file is corrupt");
      v = v * 10 + u64(*p_ - '0');
      ++p_;
    }
    if (p_ == s || (p_ < e_ && !is_delim(*p_))) bad_number(s, what, "a decimal number");
    return v;
  }

  // A coordinate of node NODE (1-based): a finite decimal float.
  double real(u64 node) {
    if (next() == ')') ends_early("a coordinate");
    const char* s = p_;
    const char* q = *p_ == '+' ? p_ + 1 : p_;  // from_chars takes no '+'
    double v = 0;
    const auto r = std::from_chars(q, e_, v);
    if (r.ec != std::errc() || (r.ptr < e_ && !is_delim(*r.ptr)) || !std::isfinite(v))
      fail("node " + hx(node) + ": " + shown(s) + " at " + position(s) +
           " is not a finite decimal number; the file is corrupt: export it again");
    p_ = r.ptr;
    return v;
  }

  // With p_ just after an opening '(', moves past its matching ')'. Strings
  // in double quotes may hold parentheses; a backslash escapes in them.
  void skip_group() {
    u64 depth = 1;
    while (p_ < e_) {
      const char c = *p_++;
      if (c == '(') {
        ++depth;
      } else if (c == ')') {
        if (--depth == 0) return;
      } else if (c == '"') {
        const char* s = p_ - 1;
        while (p_ < e_ && *p_ != '"') p_ += (*p_ == '\\' && p_ + 1 < e_) ? 2 : 1;
        if (p_ >= e_) fail("the string opened at " + position(s) + " never closes; the file is truncated or corrupt");
        ++p_;
      }
    }
    fail("the section never closes: its parentheses are unbalanced or the file is truncated; export it again");
  }

  // The header "(v0 v1 ...)" of a grid section: up to 8 hex fields.
  Header header() {
    expect('(', "opening the section's header");
    Header h;
    while (next() != ')') {
      if (h.n == int(h.v.size())) fail("the header has more than " + dc(h.v.size()) + " fields; the file is corrupt");
      h.v[std::size_t(h.n++)] = hex("a header field");
    }
    ++p_;
    return h;
  }

  // ---- Binary bodies -----------------------------------------------------

  // Called before reading binary numbers: they must be little-endian.
  void binary_data() {
    if (big_endian_)
      fail(
          "section 4 says this file's binary data are big-endian (its first value is not 60); levelmesh "
          "reads little-endian binary only: write the file as ASCII or on a little-endian machine");
    binary_seen_ = true;
  }
  // The body's data start right after its '('.
  void binary_open() { expect('(', "opening the binary body"); }
  void need(u64 bytes, const std::string& what) {
    if (bytes > u64(e_ - p_))
      fail("the binary body at " + position(p_) + " needs " + dc(bytes) + " bytes for " + what + " but only " +
           dc(u64(e_ - p_)) + " are left: the file is truncated; copy or export it again");
  }
  // ')' closing the body, then the trailer and the section's ')'.
  void binary_end_body() {
    expect(')', "closing the binary body (the body is longer than its header's range says, or corrupt)");
    trailer(true);
  }
  // "End of Binary Section N" (any spacing) and the section's ')'.
  void trailer(bool required) {
    skip_ws();
    const std::size_t n = sizeof kTrailer - 1;
    if (u64(e_ - p_) >= n && std::memcmp(p_, kTrailer, n) == 0) {
      const char* t = p_;
      p_ += n;
      const u64 idx = dec("the section index of the trailer");
      if (idx != u64(index_))
        fail("the trailer at " + position(t) + " ends section " + dc(idx) + ", not " + dc(u64(index_)) +
             "; the file is corrupt: export it again");
    } else if (required) {
      fail("the binary section lacks its \"End of Binary Section " + dc(u64(index_)) + ")\" trailer at " +
           position(p_) + "; the file is truncated or corrupt: export it again");
    }
    close_section();
  }

  // The ')' that closes a section, after any further groups: foamMeshToFluent
  // writes an empty "()" after a mixed cell zone's body.
  void close_section() {
    skip_ws();
    while (p_ < e_ && *p_ == '(') {
      ++p_;
      skip_group();
      skip_ws();
    }
    expect(')', "closing the section");
  }

  // The end of a section without data: an optional empty body, then ')'
  // (binary: an optional trailer first).
  void finish_without_body(bool binary) {
    if (next() == '(') {
      ++p_;
      if (binary) {
        binary_end_body();
        return;
      }
      skip_group();
    }
    if (binary)
      trailer(false);
    else
      close_section();
  }

  // ---- Sections ----------------------------------------------------------

  void section() {
    sec_ = p_++;
    index_ = -1;
    skip_ws();
    const char* s = p_;
    u64 idx = 0;
    while (p_ < e_ && *p_ >= '0' && *p_ <= '9') {
      if (idx < 1000000) idx = idx * 10 + u64(*p_ - '0');  // larger indices are unknown anyway
      ++p_;
    }
    if (p_ == e_) truncated();
    if (p_ == s || (!is_delim(*p_) && *p_ != '"'))
      fail("it does not start with a decimal section index (found " + shown(s) +
           "); the file is corrupt or not a FLUENT mesh");
    index_ = long(idx);
    if (idx >= 2000 && idx < 4000) {  // binary: 20xx single, 30xx double precision
      const int width = idx >= 3000 ? 8 : 4;
      switch (idx % 1000) {
        case 10: nodes(true, width); return;
        case 12: cells(true); return;
        case 13: faces(true); return;
        case 18: periodic(true); return;
        case 58:
        case 59:
        case 61: refuse(int(idx % 1000)); return;
        default: skip_binary(); return;
      }
    }
    switch (idx) {
      case 0:
      case 1: skip_group(); return;  // comment, header
      case 2: dimensions(); return;
      case 4: machine(); return;
      case 10: nodes(false, 0); return;
      case 12: cells(false); return;
      case 13: faces(false); return;
      case 18: periodic(false); return;
      case 39:
      case 45: zone_section(); return;
      case 58:
      case 59:
      case 61: refuse(int(idx)); return;
      default: skip_group(); return;  // sections a mesh does not need
    }
  }

  void dimensions() {
    const u64 d = dec("the dimension");
    if (d == 2) fail("(2 2): this is a 2-D mesh; levelmesh reads 3-D meshes only: export the mesh in 3-D");
    if (d != 3) fail("the dimension is " + dc(d) + "; a 3-D mesh says (2 3)");
    dims_ = true;
    close_section();
  }

  // (4 (60 ...)): the first value 60 means little-endian binary data (VTK's rule).
  void machine() {
    bool inner = false;
    if (next() == '(') {
      ++p_;
      inner = true;
    }
    skip_ws();
    const char* s = p_;
    while (p_ < e_ && !is_delim(*p_)) ++p_;
    if (p_ > s && std::string_view(s, std::size_t(p_ - s)) != "60") {
      big_endian_ = true;
      if (binary_seen_) binary_data();  // refuses
    }
    if (inner) skip_group();
    skip_group();
  }

  void dimension(u64 nd) {
    if (nd == 2) fail("ND = 2: this is a 2-D mesh; levelmesh reads 3-D meshes only: export the mesh in 3-D");
    if (nd != 3) fail("ND = " + hx(nd) + "; the nodes of a 3-D mesh have ND = 3: the file is corrupt");
  }

  // A zone-0 declaration: the count of ITEMS; refused when a file of this
  // size cannot hold that many (PER_ITEM bytes each at least).
  u64 declare(const Header& h, bool& declared, const char* items, u64 per_item, const char* form) {
    if (declared) fail(std::string("a second declaration of the ") + items + "; a file declares them once, as " + form);
    if (h.v[1] != 1) fail("the declaration's first index is " + hx(h.v[1]) + ", not 1; a declaration reads " + form);
    const u64 count = h.v[2], size = u64(e_ - b_);
    if (count > size / per_item)
      fail("the declaration gives " + dc(count) + " " + items + ", more than a file of " + dc(size) +
           " bytes can hold (each takes at least " + dc(per_item) +
           " bytes); the count is corrupt: export the "
           "file again");
    declared = true;
    return count;
  }

  // The count of a regular section's range [v1, v2], checked against the
  // declared count (an empty range has v2 = v1 - 1).
  u64 range(const Header& h, u64 declared, const char* item) {
    const u64 first = h.v[1], last = h.v[2];
    if (first == 0) fail(std::string("the first ") + item + " index is 0; FLUENT indices start at 1");
    if (last < first - 1) fail("the range " + hx(first) + ".." + hx(last) + " runs backwards; the file is corrupt");
    if (last > declared)
      fail("the range runs to " + std::string(item) + " " + hx(last) + " but the declaration gives " + hx(declared) +
           " " + item + "s; the file is corrupt or the declaration is wrong: export it again");
    return last - first + 1;
  }

  std::size_t zone_slot(u64 id, bool cell) {
    if (id > u64(std::numeric_limits<std::int32_t>::max()))
      fail("zone id " + hx(id) + " is larger than 0x7fffffff; renumber the zones");
    const auto [it, fresh] = zone_index_.emplace(std::int32_t(id), zones_.size());
    if (fresh) {
      GridZone z;
      z.id = std::int32_t(id);
      z.cell = cell;
      z.offset = offset(sec_);
      zones_.push_back(z);
    } else if (zones_[it->second].cell != cell) {
      fail("zone id " + dc(id) + " is used by a cell zone and by a face zone (the other at " +
           position(zones_[it->second].offset) + "); give each zone its own id");
    }
    return it->second;
  }

  void nodes(bool binary, int width) {
    const Header h = header();
    if (h.n < 4) fail("the header has " + dc(u64(h.n)) + " fields; a node header reads (zone-id first last type [ND])");
    if (h.n >= 5) dimension(h.v[4]);
    if (h.v[0] == 0) {
      node_count_ = declare(h, node_decl_, "nodes", kNodeBytes, "(10 (0 1 N 0 3))");
      nodes_.resize(std::size_t(node_count_));
      finish_without_body(binary);
      return;
    }
    if (!node_decl_) fail("node data come before the node declaration (10 (0 1 N 0 3)); put the declaration first");
    const u64 count = range(h, node_count_, "node");
    const u64 first = h.v[1];
    node_runs_.push_back({first, h.v[2], offset(sec_)});
    if (count == 0) {
      finish_without_body(binary);
      return;
    }
    const std::size_t base = std::size_t(first - 1);
    if (binary) {
      binary_data();
      binary_open();
      need(count * 3 * u64(width), dc(count) + " nodes");  // count <= size / 6: no overflow
      for (u64 i = 0; i < count; ++i) {
        auto& x = nodes_[base + std::size_t(i)];
        for (int k = 0; k < 3; ++k, p_ += width) {
          x[std::size_t(k)] = width == 8 ? f64(p_) : f32(p_);
          if (!std::isfinite(x[std::size_t(k)]))
            fail("node " + hx(first + i) + " has a coordinate that is not finite at " + position(p_) +
                 "; the file is corrupt: export it again");
        }
      }
      binary_end_body();
    } else {
      expect('(', "opening the node coordinates");
      for (u64 i = 0; i < count; ++i) {
        auto& x = nodes_[base + std::size_t(i)];
        x[0] = real(first + i);
        x[1] = real(first + i);
        x[2] = real(first + i);
      }
      expect(')', "closing the node coordinates (the body holds more values than its range announces)");
      close_section();
    }
  }

  // An element type: 2 tet, 4 hex, 5 pyramid, 6 wedge, 7 polyhedron.
  std::uint8_t element(u64 code, u64 cell) {
    switch (code) {
      case 2:
      case 4:
      case 5:
      case 6:
      case 7: return std::uint8_t(code);
      case 1:
      case 3:
        fail(std::string("element type ") + (code == 1 ? "1 (triangle)" : "3 (quadrilateral)") +
             " belongs to a 2-D mesh; levelmesh reads 3-D meshes only: export the mesh in 3-D");
      default:
        fail("element type " + hx(code) + (cell ? " of cell " + hx(cell) : std::string()) +
             " is not one of 0 mixed, 2 tet, 4 hex, 5 pyramid, 6 wedge, 7 polyhedron; the file is corrupt");
    }
  }

  void cells(bool binary) {
    const Header h = header();
    if (h.n < 4)
      fail("the header has " + dc(u64(h.n)) + " fields; a cell header reads (zone-id first last type element-type)");
    if (h.v[0] == 0) {
      cell_count_ = declare(h, cell_decl_, "cells", kCellBytes, "(12 (0 1 N 0))");
      elem_.assign(std::size_t(cell_count_), 0);
      finish_without_body(binary);
      return;
    }
    if (!cell_decl_) fail("cell data come before the cell declaration (12 (0 1 N 0)); put the declaration first");
    if (h.n < 5) fail("the header lacks its element type: it reads (zone-id first last type element-type)");
    const u64 count = range(h, cell_count_, "cell");
    const u64 first = h.v[1];
    const std::size_t zone = zone_slot(h.v[0], true);
    cell_runs_.push_back({first, h.v[2], offset(sec_), zone});
    const std::size_t base = std::size_t(first - 1);
    if (h.v[4] != 0) {  // one type for the zone
      const std::uint8_t code = element(h.v[4], 0);
      std::fill_n(elem_.begin() + std::ptrdiff_t(base), std::size_t(count), code);
      if (binary && count > 0 && next() == '(') {  // a listing of the types anyway: skip it
        binary_data();
        ++p_;
        need(count * 4, dc(count) + " element types");
        p_ += count * 4;
        binary_end_body();
      } else {
        finish_without_body(binary);
      }
      return;
    }
    if (count == 0) {  // a mixed zone: one element type per cell
      finish_without_body(binary);
      return;
    }
    if (binary) {
      binary_data();
      binary_open();
      need(count * 4, dc(count) + " element types");
      for (u64 i = 0; i < count; ++i, p_ += 4) elem_[base + std::size_t(i)] = element(le32(p_), first + i);
      binary_end_body();
    } else {
      expect('(', "opening the element types of the mixed zone");
      for (u64 i = 0; i < count; ++i) elem_[base + std::size_t(i)] = element(hex("an element type"), first + i);
      expect(')', "closing the element types (the body holds more values than its range announces)");
      close_section();
    }
  }

  void node_index(u64 v, u64 face) {
    if (v == 0)
      fail("face " + hx(face) + " lists node index 0 at " + position(p_) +
           "; node indices start at 1: the file is corrupt");
    if (v > u64{1} << 32) fail("face " + hx(face) + " lists node " + hx(v) + ", beyond 32-bit node indices");
    fn_.push_back(std::uint32_t(v - 1));
  }

  // Closes the face whose nodes are fn_[start..] with cells C0, C1, in LMSH
  // orientation (see the header).
  void add_face(std::size_t start, u64 c0, u64 c1, u64 face) {
    if (c0 == 0 && c1 == 0)
      fail("face " + hx(face) + " (before " + position(p_) +
           ") has no cell on either side (c0 = c1 = 0); the file is corrupt");
    if (c0 == c1)
      fail("face " + hx(face) + " (before " + position(p_) + ") has cell " + hx(c0) +
           " on both sides; the file is corrupt");
    if (c0 > kMaxCellIndex || c1 > kMaxCellIndex)
      fail("face " + hx(face) + " refers to a cell index beyond 2^62; the file is corrupt");
    std::int64_t owner, neighbour;
    bool reverse;  // the FLUENT loop points into c0
    if (c1 == 0) {
      owner = std::int64_t(c0 - 1), neighbour = -1, reverse = true;
    } else if (c0 == 0) {
      owner = std::int64_t(c1 - 1), neighbour = -1, reverse = false;
    } else if (c0 < c1) {
      owner = std::int64_t(c0 - 1), neighbour = std::int64_t(c1 - 1), reverse = true;
    } else {
      owner = std::int64_t(c1 - 1), neighbour = std::int64_t(c0 - 1), reverse = false;
    }
    if (reverse) std::reverse(fn_.begin() + std::ptrdiff_t(start), fn_.end());
    own_.push_back(owner);
    nb_.push_back(neighbour);
    fo_.push_back(fn_.size());
  }

  void faces(bool binary) {
    const Header h = header();
    if (h.n < 4)
      fail("the header has " + dc(u64(h.n)) + " fields; a face header reads (zone-id first last bc-type face-type)");
    if (h.v[0] == 0) {
      face_count_ = declare(h, face_decl_, "faces", kFaceBytes, "(13 (0 1 F 0))");
      const std::size_t f = std::size_t(face_count_);
      fo_.reserve(f + 1), own_.reserve(f), nb_.reserve(f), fn_.reserve(4 * f);
      finish_without_body(binary);
      return;
    }
    if (!face_decl_) fail("face data come before the face declaration (13 (0 1 F 0)); put the declaration first");
    if (h.n < 5) fail("the header lacks its face type: it reads (zone-id first last bc-type face-type)");
    const u64 type = h.v[4];
    if (type == 2) fail("face type 2 (lines) belongs to a 2-D mesh; levelmesh reads 3-D meshes only");
    if (type != 0 && type != 3 && type != 4 && type != 5)
      fail("face type " + hx(type) +
           " is not one of 0 mixed, 3 triangular, 4 quadrilateral, 5 polygonal; the "
           "file is corrupt");
    const u64 count = range(h, face_count_, "face");
    const u64 first = h.v[1];
    const std::size_t zone = zone_slot(h.v[0], false);
    face_runs_.push_back({first, h.v[2], offset(sec_), zone, own_.size()});
    if (count == 0) {
      finish_without_body(binary);
      return;
    }
    const bool counted = type == 0 || type == 5;  // each face starts with its node count
    const auto too_few = [&](u64 k, u64 face) {
      fail("face " + hx(face) + " has " + dc(k) + " nodes at " + position(p_) +
           "; a face of a 3-D mesh has at least 3: the file is corrupt");
    };
    if (binary) {
      binary_data();
      binary_open();
      if (!counted) need(count * (type + 2) * 4, dc(count) + " faces");  // count <= size / 10
      for (u64 i = 0; i < count; ++i) {
        u64 k = type;
        if (counted) {
          need(4, "the node count of face " + hx(first + i));
          k = le32(p_);
          if (k < 3) too_few(k, first + i);
          p_ += 4;
          need((k + 2) * 4, "face " + hx(first + i));
        }
        const std::size_t start = fn_.size();
        for (u64 j = 0; j < k; ++j, p_ += 4) node_index(le32(p_), first + i);
        const u64 c0 = le32(p_), c1 = le32(p_ + 4);
        p_ += 8;
        add_face(start, c0, c1, first + i);
      }
      binary_end_body();
    } else {
      expect('(', "opening the faces");
      for (u64 i = 0; i < count; ++i) {
        const u64 k = counted ? hex("a face's node count") : type;
        if (k < 3) too_few(k, first + i);
        const std::size_t start = fn_.size();
        for (u64 j = 0; j < k; ++j) node_index(hex("a node index"), first + i);
        const u64 c0 = hex("cell c0");
        const u64 c1 = hex("cell c1");
        add_face(start, c0, c1, first + i);
      }
      expect(')', "closing the faces (the body holds more values than its range announces)");
      close_section();
    }
  }

  // Periodic shadow pairs: not needed for the mesh, skipped.
  void periodic(bool binary) {
    if (!binary) {
      skip_group();
      return;
    }
    const Header h = header();
    if (h.n < 2) fail("the header has " + dc(u64(h.n)) + " fields; it reads (first last periodic-zone shadow-zone)");
    const u64 first = h.v[0], last = h.v[1];  // of the pair list
    if (first == 0 || last < first - 1)
      fail("the pair range " + hx(first) + ".." + hx(last) + " is not valid; the file is corrupt");
    const u64 pairs = last - first + 1;
    if (next() != '(') {
      trailer(false);
      return;
    }
    binary_data();
    ++p_;
    if (pairs > u64(e_ - p_) / 8)
      fail("the binary body at " + position(p_) + " should hold " + dc(pairs) + " face pairs (8 bytes each) but only " +
           dc(u64(e_ - p_)) + " bytes are left: the file is truncated; copy or export it again");
    p_ += pairs * 8;
    binary_end_body();
  }

  // (39 (zone-id zone-type zone-name [domain-id])(conditions)) or 45: the
  // zone id is decimal here; the conditions are skipped.
  void zone_section() {
    expect('(', "opening the zone header (zone-id zone-type zone-name [domain-id])");
    std::vector<std::string> words;
    const char* id_at = p_;
    while (next() != ')') {
      const char* s = p_;
      std::string w;
      if (*p_ == '"') {
        ++p_;
        while (p_ < e_ && *p_ != '"') {
          if (*p_ == '\\' && p_ + 1 < e_) ++p_;
          w += *p_++;
        }
        if (p_ == e_) truncated();
        ++p_;
      } else if (*p_ == '(') {
        fail("unexpected '(' in the zone header at " + position(p_) +
             "; it reads (zone-id zone-type zone-name [domain-id])");
      } else {
        while (p_ < e_ && !is_delim(*p_) && *p_ != '"') w += *p_++;
      }
      if (words.empty()) id_at = s;
      if (words.size() < 8) words.push_back(std::move(w));
    }
    ++p_;
    if (words.size() < 3)
      fail("the zone header has " + dc(words.size()) + " fields; it reads (zone-id zone-type zone-name [domain-id])");
    const std::string& id_text = words[0];
    u64 id = 0;
    bool ok = !id_text.empty() && id_text.size() <= 18;
    for (char c : id_text) {
      if (c < '0' || c > '9') ok = false;
      if (ok) id = id * 10 + u64(c - '0');
    }
    if (!ok)
      fail("zone id " + shown(id_at) + " at " + position(id_at) +
           " is not a decimal number; zone sections 39 and 45 give zone ids in decimal (the grid sections in hex)");
    const auto [it, fresh] = zone_sections_.emplace(id, ZoneSection{lower(words[1]), words[2], offset(sec_)});
    if (!fresh)
      fail("a second zone section for zone " + dc(id) + " (the first at " + position(it->second.offset) +
           "); a file has one 39 or 45 section per zone");
    if (next() == '(') {
      ++p_;
      skip_group();
    }
    close_section();
  }

  [[noreturn]] void refuse(int base) {
    if (base == 61)
      fail(
          "interface face parents (section 61) belong to a non-conformal interface, which levelmesh cannot "
          "read; fuse or merge the interface zones in FLUENT (mesh/modify-zones/fuse-face-zones) or export a "
          "conformal mesh");
    fail(std::string("a ") + (base == 58 ? "cell" : "face") + " tree (section " + dc(u64(base)) +
         ") belongs to a hanging-node (adapted) mesh, which levelmesh cannot read; convert the hanging nodes "
         "to polyhedra in FLUENT (mesh/polyhedra/convert-hanging-nodes) or export the mesh before adaption");
  }

  // An unknown binary section: its bytes may hold any parenthesis, so it
  // ends at its trailer.
  void skip_binary() {
    const std::string_view rest(p_, std::size_t(e_ - p_));
    const std::size_t at = rest.find(kTrailer);
    if (at == std::string_view::npos)
      fail("the binary section has no \"End of Binary Section " + dc(u64(index_)) +
           ")\" trailer; the file is truncated or corrupt: export it again");
    p_ += at;
    trailer(true);
  }

  // ---- Assembly ----------------------------------------------------------

  // RUNS must tile 1..TOTAL: no gap, no overlap.
  template <typename Run>
  void cover(std::vector<Run> runs, u64 total, const char* items, const char* group) const {
    runs.erase(std::remove_if(runs.begin(), runs.end(), [](const Run& r) { return r.last < r.first; }), runs.end());
    std::stable_sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.first < b.first; });
    u64 next = 1;
    const Run* prev = nullptr;
    const auto gap = [&](u64 a, u64 b) {
      fail_file(std::string(items) + " " + hx(a) + ".." + hx(b) + " are in no " + group + " (the declaration gives " +
                hx(total) + " " + items + "); the file is incomplete or its declaration is wrong: export it again");
    };
    for (const Run& r : runs) {
      if (r.first > next) gap(next, r.first - 1);
      if (r.first < next)
        fail_file("the " + std::string(group) + " sections at " + position(prev->offset) + " (" + items + " " +
                  hx(prev->first) + ".." + hx(prev->last) + ") and at " + position(r.offset) + " (" + hx(r.first) +
                  ".." + hx(r.last) + ") overlap; each of the " + items + " belongs to one " + group +
                  ": the file is corrupt");
      next = r.last + 1;
      prev = &r;
    }
    if (next <= total) gap(next, total);
  }

  // A claimed tet (2), hex (4), pyramid (5) or wedge (6) keeps its type when
  // its faces fit it (a hex: 6 faces, all quads; a pyramid: 4 triangles and
  // a quad; ...); anything else is a polyhedron. Counts, not the nodes, are
  // checked: they come from one pass over the faces, while gathering each
  // cell's nodes would cost a random access per face and cell.
  static CellType classify(std::uint8_t code, std::uint32_t faces, std::uint8_t tris, std::uint8_t quads) {
    switch (code) {
      case 2: return faces == 4 && tris == 4 ? CellType::Tet : CellType::Polyhedron;
      case 4: return faces == 6 && quads == 6 ? CellType::Hex : CellType::Polyhedron;
      case 5: return faces == 5 && tris == 4 && quads == 1 ? CellType::Pyramid : CellType::Polyhedron;
      case 6: return faces == 5 && tris == 2 && quads == 3 ? CellType::Prism : CellType::Polyhedron;
      default: return CellType::Polyhedron;
    }
  }

  Mesh assemble() {
    if (!dims_)
      fail_file(
          "the file has no (2 3) dimension section; a 3-D FLUENT mesh says (2 3) before its nodes: add it "
          "if the mesh is 3-D, or export the mesh again");
    if (!node_decl_) fail_file("the file has no node declaration (10 (0 1 N 0 3)); export the mesh again");
    if (!cell_decl_) fail_file("the file has no cell declaration (12 (0 1 N 0)); export the mesh again");
    if (!face_decl_) fail_file("the file has no face declaration (13 (0 1 F 0)); export the mesh again");
    cover(node_runs_, node_count_, "nodes", "node section");
    cover(cell_runs_, cell_count_, "cells", "cell zone");
    cover(face_runs_, face_count_, "faces", "face zone");

    Mesh m;
    // Faces in FLUENT order: the face zones sorted by their first face, each
    // in reading order; no copy when the file has them in order.
    std::vector<FaceRun> runs;
    for (const FaceRun& r : face_runs_)
      if (r.last >= r.first) runs.push_back(r);
    std::sort(runs.begin(), runs.end(), [](const FaceRun& a, const FaceRun& b) { return a.first < b.first; });
    const bool in_order =
        std::all_of(runs.begin(), runs.end(), [](const FaceRun& r) { return r.start == r.first - 1; });
    if (in_order) {
      m.face_offsets = std::move(fo_);
      m.face_nodes = std::move(fn_);
      m.face_owner = std::move(own_);
      m.face_neighbour = std::move(nb_);
    } else {
      m.face_offsets.reserve(fo_.size());
      m.face_nodes.reserve(fn_.size());
      m.face_owner.reserve(own_.size());
      m.face_neighbour.reserve(nb_.size());
      for (const FaceRun& r : runs)
        for (std::size_t f = r.start; f < r.start + std::size_t(r.last - r.first + 1); ++f) {
          m.face_nodes.insert(m.face_nodes.end(), fn_.begin() + std::ptrdiff_t(fo_[f]),
                              fn_.begin() + std::ptrdiff_t(fo_[f + 1]));
          m.face_offsets.push_back(m.face_nodes.size());
          m.face_owner.push_back(own_[f]);
          m.face_neighbour.push_back(nb_[f]);
        }
      std::vector<u64>().swap(fo_);
      std::vector<std::uint32_t>().swap(fn_);
    }
    const auto ncells = std::int64_t(cell_count_);
    m.face_zone.resize(std::size_t(face_count_));
    for (const FaceRun& r : runs) {
      GridZone& z = zones_[r.zone];
      for (std::size_t f = std::size_t(r.first - 1); f < std::size_t(r.last); ++f) {
        m.face_zone[f] = z.id;
        for (u64 j = m.face_offsets[f]; j < m.face_offsets[f + 1]; ++j)
          if (m.face_nodes[j] >= node_count_)
            fail_file("face " + hx(f + 1) + " (face zone section at " + position(r.offset) + ") refers to node " +
                      hx(u64(m.face_nodes[j]) + 1) + " but the node declaration gives " + hx(node_count_) +
                      " nodes; the file is corrupt: export it again");
        const std::int64_t o = m.face_owner[f], n = m.face_neighbour[f];
        if (o >= ncells || n >= ncells)
          fail_file("face " + hx(f + 1) + " (face zone section at " + position(r.offset) + ") refers to cell " +
                    hx(u64(std::max(o, n)) + 1) + " but the cell declaration gives " + hx(cell_count_) +
                    " cells; the file is corrupt: export it again");
        ++z.faces;
        if (n >= 0) ++z.two_cell;
      }
    }

    // Cells: zones, and types checked against their faces.
    const std::size_t nc = std::size_t(cell_count_);
    m.cell_zone.assign(nc, -1);
    for (const CellRun& r : cell_runs_)
      for (std::size_t c = std::size_t(r.first - 1); c < std::size_t(r.last); ++c) m.cell_zone[c] = zones_[r.zone].id;
    {
      // Faces, triangles and quads per cell (the last two saturate: only
      // counts up to 6 matter).
      std::vector<std::uint32_t> faces(nc, 0);
      std::vector<std::uint8_t> tris(nc, 0), quads(nc, 0);
      const std::size_t nf = m.face_count();
      for (std::size_t f = 0; f < nf; ++f) {
        const u64 k = m.face_offsets[f + 1] - m.face_offsets[f];
        for (const std::int64_t c : {m.face_owner[f], m.face_neighbour[f]}) {
          if (c < 0) continue;
          const auto i = std::size_t(c);
          if (faces[i] < std::numeric_limits<std::uint32_t>::max()) ++faces[i];
          if (k == 3 && tris[i] < 255) ++tris[i];
          if (k == 4 && quads[i] < 255) ++quads[i];
        }
      }
      m.cell_type.resize(nc);
      for (std::size_t c = 0; c < nc; ++c) {
        if (faces[c] < 4)
          fail_file("cell " + hx(c + 1) + " has " + dc(faces[c]) +
                    " faces; a cell needs at least 4: the face zones "
                    "do not close it, the file is corrupt or incomplete: export it again");
        m.cell_type[c] = classify(elem_[c], faces[c], tris[c], quads[c]);
      }
    }
    m.cell_key.assign(nc, OctKey{0, 0, kNoLevel});

    // Zones: cell zones, then face zones, each in the order they first came.
    std::unordered_set<std::string> used;
    const auto& types = fluent_bc_types();
    for (int pass = 0; pass < 2; ++pass)
      for (const GridZone& z : zones_) {
        if (z.cell != (pass == 0)) continue;
        const auto zs = zone_sections_.find(u64(z.id));
        const ZoneSection* s = zs == zone_sections_.end() ? nullptr : &zs->second;
        std::string name = s ? s->name.substr(0, 200) : std::string();
        if (!name.empty() && !is_safe_zone_name(name)) name = sanitized_zone_name(name);
        if (name.empty()) name = "zone_" + dc(u64(z.id));
        const std::string base = name;
        for (u64 k = 2; used.count(name); ++k) name = base + "_" + dc(k);
        used.insert(name);
        MeshZone mz;
        mz.id = z.id;
        mz.name = name;
        std::string type = s ? s->type : std::string();
        if (z.cell) {
          mz.kind = ZoneKind::Cell;
          mz.bc_type = type == "solid" ? "solid" : "fluid";
        } else {
          const bool interior = z.faces > 0 ? z.two_cell == z.faces : type == "interior";
          mz.kind = interior ? ZoneKind::Interior : ZoneKind::Boundary;
          if (type == "periodic-shadow") type = "periodic";
          if (type == "interior" && !interior)
            fail_file("face zone " + dc(u64(z.id)) + " ('" + name + "') has type interior but holds " +
                      dc(z.faces - z.two_cell) +
                      " faces with only one cell; give the zone a boundary type "
                      "(e.g. wall) in its zone section at " +
                      position(s->offset) + ", or fix the faces' cells");
          if (std::find(types.begin(), types.end(), type) == types.end()) type = interior ? "interior" : "wall";
          mz.bc_type = type;
        }
        m.zones.push_back(std::move(mz));
      }
    m.nodes = std::move(nodes_);

    const std::string problem = mesh_problem(m);
    if (!problem.empty())
      fail_file("the mesh read is not valid: " + problem + "; the file is corrupt: export it again");
    return m;
  }

  // ---- State -------------------------------------------------------------

  const char* const b_;
  const char* p_;
  const char* const e_;
  const std::string& name_;
  const char* sec_ = nullptr;  // the current section's '('
  long index_ = -1;            // and its index (-1 before it is known)

  bool dims_ = false, big_endian_ = false, binary_seen_ = false;
  bool node_decl_ = false, cell_decl_ = false, face_decl_ = false;
  u64 node_count_ = 0, cell_count_ = 0, face_count_ = 0;

  std::vector<std::array<double, 3>> nodes_;
  std::vector<NodeRun> node_runs_;
  std::vector<std::uint8_t> elem_;  // claimed element type per cell
  std::vector<CellRun> cell_runs_;
  // Faces in reading order, already in LMSH orientation.
  std::vector<u64> fo_{0};
  std::vector<std::uint32_t> fn_;
  std::vector<std::int64_t> own_, nb_;
  std::vector<FaceRun> face_runs_;

  std::vector<GridZone> zones_;
  std::unordered_map<std::int32_t, std::size_t> zone_index_;
  std::map<u64, ZoneSection> zone_sections_;
};

}  // namespace

Mesh read_fluent_msh_bytes(std::string_view bytes, const std::string& name) {
  try {
    Parser parser(bytes, name);
    return parser.run();
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw ResourceError(name + ": not enough memory to read the FLUENT mesh; free memory or use a larger machine");
  } catch (const std::exception& e) {
    throw InternalError(name + ": reading the FLUENT mesh failed: " + e.what() +
                        " (a levelmesh bug: please report it)");
  }
}

}  // namespace lm
