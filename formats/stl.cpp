// stl.cpp — binary and ASCII STL readers, and the binary STL writer.

#include <cmath>
#include <cstring>
#include <limits>
#include <ostream>
#include <string>
#include <string_view>
#include <unordered_map>

#include "formats/surface.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

constexpr std::size_t kBinaryHeaderBytes = 80;
constexpr std::size_t kBinaryPreambleBytes = kBinaryHeaderBytes + 4;  // header + count
constexpr std::size_t kBinaryRecordBytes = 50;  // normal, 3 corners, attribute

std::uint32_t load_le_u32(const unsigned char* bytes) {
  return std::uint32_t{bytes[0]} | std::uint32_t{bytes[1]} << 8 | std::uint32_t{bytes[2]} << 16 |
         std::uint32_t{bytes[3]} << 24;
}

float load_le_float(const unsigned char* bytes) {
  // Assembling the integer first makes this independent of the host's byte order.
  const std::uint32_t bits = load_le_u32(bytes);
  float value;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

void store_le_u32(std::uint32_t value, char* bytes) {
  for (int i = 0; i < 4; ++i) bytes[i] = static_cast<char>((value >> (8 * i)) & 0xffu);
}

void store_le_float(float value, char* bytes) {
  std::uint32_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  store_le_u32(bits, bytes);
}

// Gives triangle-soup corners shared vertex indices: corners with exactly equal
// coordinates become one vertex. An open-addressing table of vertex indices keyed
// by the coordinates' bit patterns; std::unordered_map is several times slower here
// and the readers spend most of their time welding.
class VertexWelder {
 public:
  VertexWelder(std::vector<std::array<double, 3>>& vertices, const std::string& display_name,
               std::size_t expected_vertices)
      : vertices_(vertices), display_name_(display_name) {
    std::size_t capacity = 64;
    while (capacity < 2 * expected_vertices) capacity *= 2;
    slots_.assign(capacity, kEmpty);
    vertices_.reserve(expected_vertices);
  }

  std::uint32_t index_of(double x, double y, double z) {
    // -0.0 and +0.0 compare equal but differ in bits; adding +0.0 turns -0.0 into
    // +0.0 so both weld. Callers have rejected NaN, so == is bit equality here.
    const std::array<double, 3> point{x + 0.0, y + 0.0, z + 0.0};
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t slot = hash(point) & mask;; slot = (slot + 1) & mask) {
      const std::uint32_t index = slots_[slot];
      if (index == kEmpty) return insert(point, slot);
      if (vertices_[index] == point) return index;
    }
  }

 private:
  static constexpr std::uint32_t kEmpty = std::numeric_limits<std::uint32_t>::max();

  static std::uint64_t mix(std::uint64_t bits) {
    // The splitmix64 finaliser: coordinates often differ only in low mantissa bits.
    bits ^= bits >> 30;
    bits *= 0xbf58476d1ce4e5b9ull;
    bits ^= bits >> 27;
    bits *= 0x94d049bb133111ebull;
    return bits ^ (bits >> 31);
  }

  static std::size_t hash(const std::array<double, 3>& point) {
    std::uint64_t bits[3];
    std::memcpy(bits, point.data(), sizeof bits);
    return static_cast<std::size_t>(mix(bits[0] ^ mix(bits[1] ^ mix(bits[2]))));
  }

  std::uint32_t insert(const std::array<double, 3>& point, std::size_t slot) {
    if (vertices_.size() >= kEmpty - 1) {
      throw ResourceError(display_name_ + ": more than 4294967294 distinct vertices; levelmesh " +
                          "indexes vertices with 32 bits — split the surface");
    }
    const auto index = static_cast<std::uint32_t>(vertices_.size());
    vertices_.push_back(point);
    slots_[slot] = index;
    // Keep the load at most 1/2 so probe runs stay short.
    if (2 * vertices_.size() > slots_.size()) rehash(2 * slots_.size());
    return index;
  }

  void rehash(std::size_t capacity) {
    slots_.assign(capacity, kEmpty);
    const std::size_t mask = capacity - 1;
    for (std::uint32_t index = 0; index < vertices_.size(); ++index) {
      std::size_t slot = hash(vertices_[index]) & mask;
      while (slots_[slot] != kEmpty) slot = (slot + 1) & mask;
      slots_[slot] = index;
    }
  }

  std::vector<std::array<double, 3>>& vertices_;
  const std::string& display_name_;
  std::vector<std::uint32_t> slots_;
};

bool binary_size_matches(std::string_view bytes) {
  if (bytes.size() < kBinaryPreambleBytes) return false;
  const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::uint64_t count = load_le_u32(raw + kBinaryHeaderBytes);
  return bytes.size() == kBinaryPreambleBytes + kBinaryRecordBytes * count;
}

// The one message for data that is meant to be binary STL but whose size is wrong.
[[noreturn]] void throw_binary_size_mismatch(std::string_view bytes,
                                             const std::string& display_name) {
  if (bytes.size() < kBinaryPreambleBytes) {
    detail::throw_bad_input(
        display_name, "is " + std::to_string(bytes.size()) +
                          " bytes, too short for a binary STL (80-byte header and a triangle " +
                          "count) and not ASCII STL; the file is truncated or not an STL — " +
                          "re-export it");
  }
  const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::uint64_t count = load_le_u32(raw + kBinaryHeaderBytes);
  const std::uint64_t needed = kBinaryPreambleBytes + kBinaryRecordBytes * count;
  const std::uint64_t held = (bytes.size() - kBinaryPreambleBytes) / kBinaryRecordBytes;
  std::string problem = "binary STL header says " + std::to_string(count) + " triangles (" +
                        std::to_string(needed) + " bytes) but the file has " +
                        std::to_string(bytes.size()) + " bytes";
  if (needed > bytes.size()) {
    problem += " and holds " + std::to_string(held) + "; the file is truncated or not an STL";
  } else {
    problem += ", " + std::to_string(bytes.size() - needed) +
               " too many; the file is damaged or not an STL";
  }
  detail::throw_bad_input(display_name, problem + " — re-export it");
}

Surface read_binary_stl(std::string_view bytes, const std::string& display_name,
                        const SurfaceReadOptions& options) {
  const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
  // The caller checked that the size matches this count, so allocations below are
  // bounded by the input's size.
  const std::uint32_t count = load_le_u32(raw + kBinaryHeaderBytes);
  if (count == 0) {
    detail::throw_bad_input(display_name,
                            "binary STL holds no triangles; export the surface's triangles");
  }
  Surface surface;
  // A closed triangle mesh has about half as many vertices as triangles.
  VertexWelder welder(surface.vertices, display_name, count / 2 + 16);
  surface.triangles.resize(count);
  const unsigned char* record = raw + kBinaryPreambleBytes;
  for (std::uint32_t t = 0; t < count; ++t, record += kBinaryRecordBytes) {
    // The stored normal (first 12 bytes) is ignored: orientation comes from the
    // corner order, and exporters often write zero or stale normals.
    const unsigned char* corner = record + 12;
    for (int c = 0; c < 3; ++c, corner += 12) {
      const float x = load_le_float(corner);
      const float y = load_le_float(corner + 4);
      const float z = load_le_float(corner + 8);
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
        detail::throw_bad_input(display_name,
                                "binary STL triangle " + std::to_string(t + 1) + " of " +
                                    std::to_string(count) + " has a non-finite coordinate (" +
                                    std::to_string(x) + ", " + std::to_string(y) + ", " +
                                    std::to_string(z) + "); repair the mesh or re-export it");
      }
      surface.triangles[t][c] = welder.index_of(x, y, z);
    }
  }
  surface.triangle_zone.assign(count, 0);
  surface.zone_names.push_back(options.default_zone);
  return surface;
}

bool is_stl_space(char c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v';
}

bool keyword_is(std::string_view token, std::string_view keyword) {
  // STL keywords are lower case by the format, but some exporters shout them.
  if (token.size() != keyword.size()) return false;
  for (std::size_t i = 0; i < token.size(); ++i) {
    char c = token[i];
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    if (c != keyword[i]) return false;
  }
  return true;
}

// Splits ASCII STL into whitespace-separated tokens, counting lines for messages.
class StlTokenizer {
 public:
  explicit StlTokenizer(std::string_view text) : text_(text) {}

  // The next token, empty at the end of the text; line() is then its line.
  std::string_view next() {
    skip_space();
    const std::size_t start = position_;
    while (position_ < text_.size() && !is_stl_space(text_[position_])) ++position_;
    return text_.substr(start, position_ - start);
  }

  // The rest of the current line without surrounding blanks; the newline stays.
  std::string_view rest_of_line() {
    std::size_t start = position_;
    while (position_ < text_.size() && text_[position_] != '\n') ++position_;
    std::size_t end = position_;
    while (start < end && is_stl_space(text_[start])) ++start;
    while (end > start && is_stl_space(text_[end - 1])) --end;
    return text_.substr(start, end - start);
  }

  // True when only whitespace and padding remain: NULs, which some exporters append,
  // or the DOS end-of-file mark Ctrl-Z.
  bool only_padding_left() const {
    for (std::size_t i = position_; i < text_.size(); ++i) {
      if (!is_stl_space(text_[i]) && text_[i] != '\0' && text_[i] != '\x1a') return false;
    }
    return true;
  }

  std::size_t line() const { return line_; }

 private:
  void skip_space() {
    while (position_ < text_.size() && is_stl_space(text_[position_])) {
      if (text_[position_] == '\n') ++line_;
      ++position_;
    }
  }

  std::string_view text_;
  std::size_t position_ = 0;
  std::size_t line_ = 1;
};

// Reads ASCII STL, throwing BadInputError at the first thing that is not.
class AsciiStlReader {
 public:
  AsciiStlReader(std::string_view text, const std::string& display_name,
                 const SurfaceReadOptions& options)
      : tokens_(text),
        display_name_(display_name),
        options_(options),
        // About 250 bytes of text per facet; the estimate only sizes the table.
        welder_(surface_.vertices, display_name, text.size() / 500 + 16) {}

  Surface read() {
    std::string_view token = tokens_.next();
    while (!token.empty()) {
      if (!keyword_is(token, "solid")) fail("expected 'solid' but found " + excerpt(token));
      read_solid();
      if (tokens_.only_padding_left()) break;
      token = tokens_.next();
    }
    if (surface_.triangles.empty()) {
      detail::throw_bad_input(display_name_,
                              "ASCII STL holds no facets; export the surface's triangles");
    }
    return std::move(surface_);
  }

 private:
  void read_solid() {
    const std::size_t solid_line = tokens_.line();
    const std::string name(tokens_.rest_of_line());
    zone_ = zone_index(name.empty() ? options_.default_zone : name);
    for (;;) {
      const std::string_view token = tokens_.next();
      if (keyword_is(token, "facet")) {
        read_facet();
      } else if (keyword_is(token, "endsolid")) {
        tokens_.rest_of_line();  // the repeated name, which nothing needs
        return;
      } else if (token.empty()) {
        fail("the text ends inside the solid of line " + std::to_string(solid_line) +
             " without 'endsolid'; the file is truncated — re-export it");
      } else {
        fail("expected 'facet' or 'endsolid' but found " + excerpt(token));
      }
    }
  }

  void read_facet() {
    std::string_view token = tokens_.next();
    if (keyword_is(token, "normal")) {
      // The normal's value is ignored (orientation comes from the corner order), but
      // it must be three numbers for the file to be STL.
      for (int i = 0; i < 3; ++i) {
        double ignored;
        const std::string_view component = tokens_.next();
        if (detail::parse_real(component, ignored) == detail::RealParse::NotANumber) {
          fail("expected three numbers after 'facet normal' but found " + excerpt(component));
        }
      }
      token = tokens_.next();
    }
    if (keyword_is(token, "outer")) token = tokens_.next();
    if (!keyword_is(token, "loop")) fail("expected 'outer loop' but found " + excerpt(token));
    const std::size_t facet_line = tokens_.line();
    std::array<std::uint32_t, 3> corners{};
    int corner_count = 0;
    for (token = tokens_.next(); keyword_is(token, "vertex"); token = tokens_.next()) {
      if (corner_count == 3) {
        fail("the facet of line " + std::to_string(facet_line) +
             " has more than 3 vertices; STL facets are triangles — re-export with triangles");
      }
      corners[corner_count++] = read_vertex();
    }
    if (!keyword_is(token, "endloop")) {
      fail("expected 'vertex' or 'endloop' but found " + excerpt(token));
    }
    if (corner_count < 3) {
      fail("the facet of line " + std::to_string(facet_line) + " has " +
           std::to_string(corner_count) + " vertices; STL facets need 3 — re-export it");
    }
    token = tokens_.next();
    if (!keyword_is(token, "endfacet")) fail("expected 'endfacet' but found " + excerpt(token));
    surface_.triangles.push_back(corners);
    surface_.triangle_zone.push_back(zone_);
  }

  std::uint32_t read_vertex() {
    double xyz[3];
    for (double& coordinate : xyz) {
      const std::string_view token = tokens_.next();
      switch (detail::parse_real(token, coordinate)) {
        case detail::RealParse::Ok:
          break;
        case detail::RealParse::NotANumber:
          fail("expected three vertex coordinates but found " + excerpt(token));
        case detail::RealParse::OutOfRange:
          fail("vertex coordinate " + excerpt(token) +
               " is out of the double range; repair the mesh or re-export it");
      }
      if (!std::isfinite(coordinate)) {
        fail("vertex coordinate " + excerpt(token) +
             " is not finite; repair the mesh or re-export it");
      }
    }
    return welder_.index_of(xyz[0], xyz[1], xyz[2]);
  }

  std::uint32_t zone_index(const std::string& name) {
    // Solids that share a name share a zone, as they would in the mesher's table.
    const auto [entry, added] =
        zone_by_name_.emplace(name, static_cast<std::uint32_t>(surface_.zone_names.size()));
    if (added) surface_.zone_names.push_back(name);
    return entry->second;
  }

  std::string excerpt(std::string_view token) const {
    return token.empty() ? std::string("the end of the text") : detail::quoted_excerpt(token);
  }

  [[noreturn]] void fail(const std::string& problem) const {
    detail::throw_bad_input(display_name_,
                            "line " + std::to_string(tokens_.line()) + ": " + problem);
  }

  StlTokenizer tokens_;
  const std::string& display_name_;
  const SurfaceReadOptions& options_;
  Surface surface_;
  VertexWelder welder_;
  std::unordered_map<std::string, std::uint32_t> zone_by_name_;
  std::uint32_t zone_ = 0;
};

bool starts_with_solid_keyword(std::string_view bytes) {
  std::size_t start = 0;
  while (start < bytes.size() && is_stl_space(bytes[start])) ++start;
  const std::string_view rest = bytes.substr(start);
  return rest.size() >= 5 && keyword_is(rest.substr(0, 5), "solid") &&
         (rest.size() == 5 || is_stl_space(rest[5]));
}

}  // namespace

namespace detail {

Surface read_stl(std::string_view bytes, const std::string& display_name,
                 const SurfaceReadOptions& options) {
  // The size test comes first: many binary files start with "solid" too.
  if (binary_size_matches(bytes)) return read_binary_stl(bytes, display_name, options);
  if (!starts_with_solid_keyword(bytes)) throw_binary_size_mismatch(bytes, display_name);
  try {
    return AsciiStlReader(bytes, display_name, options).read();
  } catch (const BadInputError&) {
    // Binary data behind a "solid" header is a broken binary STL; its size is the
    // more useful message than the ASCII parser's complaint about garbage.
    if (bytes.size() >= kBinaryPreambleBytes && looks_binary(bytes)) {
      throw_binary_size_mismatch(bytes, display_name);
    }
    throw;
  }
}

}  // namespace detail

void write_stl_binary(const Surface& surface, std::ostream& out, const std::string& header_text) {
  if (surface.triangles.size() > std::numeric_limits<std::uint32_t>::max()) {
    throw BadInputError("write_stl_binary: " + std::to_string(surface.triangles.size()) +
                        " triangles do not fit binary STL's 32-bit count; split the surface");
  }
  const auto fits_float = [](double value) {
    return std::isfinite(value) && std::fabs(value) <= std::numeric_limits<float>::max();
  };
  for (std::size_t v = 0; v < surface.vertices.size(); ++v) {
    for (const double coordinate : surface.vertices[v]) {
      if (!fits_float(coordinate)) {
        throw BadInputError("write_stl_binary: vertex " + std::to_string(v) + " coordinate " +
                            std::to_string(coordinate) +
                            " does not fit a binary STL float; scale or repair the surface");
      }
    }
  }

  std::string preamble(kBinaryPreambleBytes, ' ');
  preamble.replace(0, std::min(header_text.size(), kBinaryHeaderBytes), header_text, 0,
                   kBinaryHeaderBytes);
  store_le_u32(static_cast<std::uint32_t>(surface.triangles.size()), &preamble[kBinaryHeaderBytes]);
  out.write(preamble.data(), static_cast<std::streamsize>(preamble.size()));

  // Records go out in blocks: one ostream::write per triangle is measurably slow.
  constexpr std::size_t kRecordsPerBlock = 4096;
  std::string block;
  block.reserve(kRecordsPerBlock * kBinaryRecordBytes);
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    const auto& triangle = surface.triangles[t];
    std::array<std::array<double, 3>, 3> corner;
    for (int c = 0; c < 3; ++c) {
      if (triangle[c] >= surface.vertices.size()) {
        throw InternalError("write_stl_binary: triangle " + std::to_string(t) + " uses vertex " +
                            std::to_string(triangle[c]) + " of " +
                            std::to_string(surface.vertices.size()));
      }
      corner[c] = surface.vertices[triangle[c]];
    }
    // Normal in double precision from the corners, so it matches the orientation
    // readers infer; zero when the cross product vanishes.
    std::array<double, 3> u, w, normal;
    for (int i = 0; i < 3; ++i) {
      u[i] = corner[1][i] - corner[0][i];
      w[i] = corner[2][i] - corner[0][i];
    }
    normal = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double length =
        std::sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
    for (double& component : normal) {
      component = (length > 0 && std::isfinite(length)) ? component / length : 0.0;
    }

    char record[kBinaryRecordBytes] = {};  // attribute byte count stays 0
    for (int i = 0; i < 3; ++i) store_le_float(static_cast<float>(normal[i]), record + 4 * i);
    for (int c = 0; c < 3; ++c) {
      for (int i = 0; i < 3; ++i) {
        store_le_float(static_cast<float>(corner[c][i]), record + 12 + 12 * c + 4 * i);
      }
    }
    block.append(record, kBinaryRecordBytes);
    if (block.size() == kRecordsPerBlock * kBinaryRecordBytes) {
      out.write(block.data(), static_cast<std::streamsize>(block.size()));
      block.clear();
    }
  }
  out.write(block.data(), static_cast<std::streamsize>(block.size()));
  out.flush();
  if (!out) {
    throw ResourceError("write_stl_binary: the output stream failed; check free disk space " +
                        std::string("and that the destination is writable"));
  }
}

}  // namespace lm
