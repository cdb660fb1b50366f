// surface_io.cpp — reading a surface file: bytes from a file or stdin, gzip
// inflation, telling the format, and helpers the STL and OBJ readers share.

#include <sys/stat.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <string_view>

#include "formats/surface.hpp"

#include <ostream>
#include "libcommon/errors.hpp"

namespace lm {
namespace {

bool is_text_space(char c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v';
}

std::string lower_case(std::string text) {
  for (char& c : text) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return text;
}

bool ends_with(const std::string& text, std::string_view suffix) {
  return text.size() >= suffix.size() &&
         text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool is_gzip(std::string_view bytes) {
  return bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
         static_cast<unsigned char>(bytes[1]) == 0x8b;
}

std::string read_all(std::FILE* file, const std::string& display_name) {
  // Reading straight into a string sized from the file's length avoids the copies
  // and page faults of growing by appends, which cost more than parsing a binary STL.
  // Pipes have no length, so the buffer also grows by doubling.
  std::size_t capacity = std::size_t{1} << 16;
  struct stat status {};
  if (fstat(fileno(file), &status) == 0 && S_ISREG(status.st_mode) && status.st_size > 0) {
    capacity = static_cast<std::size_t>(status.st_size) + 1;  // + 1 to see the end at once
  }
  std::string bytes(capacity, '\0');
  std::size_t used = 0;
  for (;;) {
    const std::size_t got = std::fread(&bytes[used], 1, bytes.size() - used, file);
    used += got;
    if (used < bytes.size()) break;  // end of file or an error, told apart below
    bytes.resize(bytes.size() * 2);
  }
  if (std::ferror(file)) {
    detail::throw_bad_input(display_name, std::string("cannot be read (") + std::strerror(errno) +
                                              "); check that it is a readable file");
  }
  bytes.resize(used);
  return bytes;
}

// Inflates gzip data, including several concatenated members (what `cat a.gz b.gz`
// makes), refusing to produce more than LIMIT bytes.
std::string inflate_gzip(std::string_view compressed, const std::string& display_name,
                         std::uint64_t limit) {
  z_stream stream{};
  // 16 + MAX_WBITS: gzip framing only (a zlib stream never starts with 1f 8b).
  if (inflateInit2(&stream, 16 + MAX_WBITS) != Z_OK) {
    throw ResourceError(display_name + ": cannot start gzip decompression (out of memory)");
  }
  const std::unique_ptr<z_stream, int (*)(z_stream*)> cleanup(&stream, inflateEnd);

  // zlib counts in uInt, so feed and drain at most 1 GiB at a time.
  constexpr std::size_t kMaxStep = std::size_t{1} << 30;
  const auto* input = reinterpret_cast<const Bytef*>(compressed.data());
  std::size_t handed_over = 0;  // input bytes given to zlib so far
  const auto unused_input = [&] { return compressed.size() - handed_over + stream.avail_in; };

  // The last four bytes are the size of the last member modulo 2^32: a good first
  // guess, but untrusted, so it may not exceed 16 times the input (surfaces compress
  // far less; past that the buffer grows by doubling as real output arrives).
  const std::uint64_t hard_cap =  // one byte over the limit proves a bomb
      limit == std::numeric_limits<std::uint64_t>::max() ? limit : limit + 1;
  std::uint64_t guess = 1 << 16;
  if (compressed.size() >= 18) {
    const auto* tail =
        reinterpret_cast<const unsigned char*>(compressed.data()) + compressed.size() - 4;
    const std::uint64_t stated = std::uint64_t{tail[0]} | std::uint64_t{tail[1]} << 8 |
                                 std::uint64_t{tail[2]} << 16 | std::uint64_t{tail[3]} << 24;
    guess = std::max<std::uint64_t>(
        guess, std::min<std::uint64_t>(stated, 16 * std::uint64_t{compressed.size()}));
  }
  std::string output(static_cast<std::size_t>(std::min(guess, hard_cap)), '\0');
  std::size_t produced = 0;

  const auto fail = [&](const std::string& problem) {
    detail::throw_bad_input(display_name, problem);
  };
  for (;;) {
    if (stream.avail_in == 0 && handed_over < compressed.size()) {
      const std::size_t step = std::min(compressed.size() - handed_over, kMaxStep);
      stream.next_in = const_cast<Bytef*>(input + handed_over);
      stream.avail_in = static_cast<uInt>(step);
      handed_over += step;
    }
    if (produced == output.size()) {
      if (output.size() >= hard_cap) break;  // reported below as a bomb
      output.resize(static_cast<std::size_t>(
          std::min<std::uint64_t>(std::uint64_t{output.size()} * 2, hard_cap)));
    }
    const std::size_t room = std::min(output.size() - produced, kMaxStep);
    stream.next_out = reinterpret_cast<Bytef*>(&output[produced]);
    stream.avail_out = static_cast<uInt>(room);
    const int status = inflate(&stream, Z_NO_FLUSH);
    produced += room - stream.avail_out;

    if (status == Z_STREAM_END) {
      if (unused_input() == 0) break;
      const std::string_view rest = compressed.substr(compressed.size() - unused_input());
      if (is_gzip(rest)) {
        // Another member follows.
        if (inflateReset(&stream) != Z_OK) fail("gzip member cannot be restarted");
        continue;
      }
      // Zero padding after the stream is harmless (tape and block devices add it).
      if (std::all_of(rest.begin(), rest.end(), [](char c) { return c == '\0'; })) break;
      fail("has " + std::to_string(rest.size()) +
           " bytes of trailing data after the gzip stream; the file is damaged — " +
           "re-compress it or use the uncompressed file");
    }
    if (status == Z_OK) continue;
    if (status == Z_BUF_ERROR) {
      // No progress: either output room is needed (the loop adds it) or the input
      // ended before the stream did.
      if (stream.avail_out == 0) continue;
      if (unused_input() == 0) {
        fail("gzip data ends after " + std::to_string(compressed.size()) +
             " bytes, before the end of the stream; the file is truncated — copy or " +
             "compress it again");
      }
      continue;
    }
    if (status == Z_MEM_ERROR) {
      throw ResourceError(display_name + ": out of memory while inflating gzip data");
    }
    // Z_DATA_ERROR, Z_NEED_DICT, Z_STREAM_ERROR: the data is not valid gzip.
    fail(std::string("gzip data is corrupt (") + (stream.msg ? stream.msg : "invalid data") +
         " after " + std::to_string(compressed.size() - unused_input()) +
         " compressed bytes); copy or compress the file again");
  }
  if (produced > limit) {
    throw ResourceError(display_name + ": gzip data inflates to more than " +
                        std::to_string(limit) +
                        " bytes (a decompression bomb, or a surface too large); " +
                        "raise the limit or pass the uncompressed file");
  }
  output.resize(produced);
  return output;
}

enum class Extension { None, Stl, Obj };

Extension extension_of(const std::string& display_name) {
  std::string name = lower_case(display_name);
  if (ends_with(name, ".gz")) name.resize(name.size() - 3);
  if (ends_with(name, ".stl")) return Extension::Stl;
  if (ends_with(name, ".obj")) return Extension::Obj;
  return Extension::None;
}

// The first whitespace-separated word of TEXT, and its line number.
std::string_view first_word(std::string_view text, std::size_t& line) {
  line = 1;
  std::size_t start = 0;
  for (; start < text.size() && is_text_space(text[start]); ++start) {
    if (text[start] == '\n') ++line;
  }
  std::size_t end = start;
  while (end < text.size() && !is_text_space(text[end])) ++end;
  return text.substr(start, end - start);
}

bool is_obj_keyword(std::string_view word) {
  // The statements OBJ exporters start files with; ASCII STL never starts so.
  static constexpr std::string_view kKeywords[] = {"v", "vt", "vn", "vp", "f",      "l",
                                                   "p", "g",  "o",  "s",  "mtllib", "usemtl"};
  if (!word.empty() && word[0] == '#') return true;
  return std::find(std::begin(kKeywords), std::end(kKeywords), word) != std::end(kKeywords);
}

bool is_solid_keyword(std::string_view word) {
  return word.size() == 5 && lower_case(std::string(word)) == "solid";
}

Surface read_content(std::string_view content, const std::string& display_name,
                     const SurfaceReadOptions& options) {
  const Extension extension = extension_of(display_name);
  // Binary STL goes first: its 80-byte header may hold any text, "solid" included.
  // Text cannot pass this test, since its bytes 80..83 would state a count of at
  // least 0x09090909 triangles, far more than the text's size.
  if (content.size() >= 84) {
    const auto* raw = reinterpret_cast<const unsigned char*>(content.data());
    const std::uint64_t count = std::uint64_t{raw[80]} | std::uint64_t{raw[81]} << 8 |
                                std::uint64_t{raw[82]} << 16 | std::uint64_t{raw[83]} << 24;
    if (content.size() == 84 + 50 * count) return detail::read_stl(content, display_name, options);
  }
  // A UTF-8 byte-order mark, which some Windows tools put before text.
  if (content.size() >= 3 && content.compare(0, 3, "\xEF\xBB\xBF") == 0) {
    content.remove_prefix(3);
  }
  std::size_t line = 1;
  const std::string_view word = first_word(content, line);
  if (word.empty()) {
    detail::throw_bad_input(display_name,
                            "holds only whitespace; expected an STL or OBJ surface — check that "
                            "the export finished");
  }
  if (is_solid_keyword(word)) return detail::read_stl(content, display_name, options);
  if (is_obj_keyword(word)) return detail::read_obj(content, display_name, options);
  // A binary STL whose size disagrees with its count, or cut inside its (possibly
  // all-text) header: the STL reader says how.
  if (extension == Extension::Stl && (content.size() < 84 || detail::looks_binary(content))) {
    return detail::read_stl(content, display_name, options);
  }
  if (detail::looks_binary(content)) {
    std::string problem = "is not an STL or OBJ surface: it is binary data";
    if (content.size() >= 84) {
      const auto* raw = reinterpret_cast<const unsigned char*>(content.data());
      const std::uint64_t count = std::uint64_t{raw[80]} | std::uint64_t{raw[81]} << 8 |
                                  std::uint64_t{raw[82]} << 16 | std::uint64_t{raw[83]} << 24;
      problem += ", and as a binary STL its count of " + std::to_string(count) +
                 " triangles would need " + std::to_string(84 + 50 * count) + " bytes, not " +
                 std::to_string(content.size());
    }
    detail::throw_bad_input(display_name,
                            problem + "; pass an STL or OBJ file (re-export it if truncated)");
  }
  // Text with an .obj name may start with a statement we do not list; the OBJ
  // reader skips unknown statements and says so if no faces remain.
  if (extension == Extension::Obj) return detail::read_obj(content, display_name, options);
  detail::throw_bad_input(
      display_name, "is not an STL or OBJ surface: line " + std::to_string(line) + " starts with " +
                        detail::quoted_excerpt(word) +
                        ", not 'solid' (ASCII STL) or an OBJ statement such as 'v' or 'f'; "
                        "pass an STL or OBJ file");
}

}  // namespace

namespace detail {

void throw_bad_input(const std::string& display_name, const std::string& problem) {
  std::string message = display_name + ": " + problem;
  // The contract is one line, whatever the file name or an excerpt holds.
  for (char& c : message) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  throw BadInputError(message);
}

std::string quoted_excerpt(std::string_view text) {
  constexpr std::size_t kMaxShown = 32;
  std::string shown = "'";
  for (std::size_t i = 0; i < text.size() && i < kMaxShown; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    shown += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (text.size() > kMaxShown) shown += "...";
  return shown + "'";
}

bool looks_binary(std::string_view bytes) {
  // Text files hold no control characters apart from whitespace; 4 KiB decides.
  const std::size_t scanned = std::min<std::size_t>(bytes.size(), 4096);
  for (std::size_t i = 0; i < scanned; ++i) {
    const auto c = static_cast<unsigned char>(bytes[i]);
    if ((c < 0x20 && !is_text_space(static_cast<char>(c))) || c == 0x7f) return true;
  }
  return false;
}

RealParse parse_real(std::string_view token, double& value) {
  // from_chars is locale-independent and several times faster than strtod; it
  // rejects the leading '+' some exporters write, so that is skipped here.
  if (!token.empty() && token[0] == '+') {
    token.remove_prefix(1);
    if (!token.empty() && (token[0] == '+' || token[0] == '-')) return RealParse::NotANumber;
  }
  if (token.empty()) return RealParse::NotANumber;
  const char* const end = token.data() + token.size();
  const auto [stop, error] = std::from_chars(token.data(), end, value);
  if (error == std::errc::result_out_of_range && stop == end) {
    // from_chars reports underflow like overflow; strtod tells them apart, and a
    // coordinate like 1e-400 is just a tiny number, not an error.
    const std::string copy(token);
    const double nearest = std::strtod(copy.c_str(), nullptr);
    if (!std::isfinite(nearest)) return RealParse::OutOfRange;
    value = nearest;
    return RealParse::Ok;
  }
  if (error != std::errc() || stop != end) return RealParse::NotANumber;
  return RealParse::Ok;
}

}  // namespace detail

std::array<double, 3> Surface::bbox_min() const {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::array<double, 3> corner{kInf, kInf, kInf};
  for (const auto& triangle : triangles) {
    for (const std::uint32_t index : triangle) {
      if (index >= vertices.size()) {
        throw InternalError("Surface::bbox_min: vertex index " + std::to_string(index) +
                            " out of range (" + std::to_string(vertices.size()) + " vertices)");
      }
      for (int i = 0; i < 3; ++i) corner[i] = std::min(corner[i], vertices[index][i]);
    }
  }
  return corner;
}

std::array<double, 3> Surface::bbox_max() const {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::array<double, 3> corner{-kInf, -kInf, -kInf};
  for (const auto& triangle : triangles) {
    for (const std::uint32_t index : triangle) {
      if (index >= vertices.size()) {
        throw InternalError("Surface::bbox_max: vertex index " + std::to_string(index) +
                            " out of range (" + std::to_string(vertices.size()) + " vertices)");
      }
      for (int i = 0; i < 3; ++i) corner[i] = std::max(corner[i], vertices[index][i]);
    }
  }
  return corner;
}

Surface read_surface(const std::string& path, const SurfaceReadOptions& options) {
  if (path == "-") return read_surface_from_bytes(read_all(stdin, "<stdin>"), "<stdin>", options);
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (!file) {
    detail::throw_bad_input(path, std::string("cannot be opened (") + std::strerror(errno) +
                                      "); check the path and its permissions");
  }
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> closer(file, std::fclose);
  return read_surface_from_bytes(read_all(file, path), path, options);
}

Surface read_surface_from_bytes(const std::string& bytes, const std::string& display_name,
                                const SurfaceReadOptions& options) {
  if (bytes.empty()) {
    detail::throw_bad_input(display_name,
                            "is empty; expected an STL or OBJ surface — check that the export "
                            "finished");
  }
  if (!is_gzip(bytes)) return read_content(bytes, display_name, options);
  const std::string inflated = inflate_gzip(bytes, display_name, options.max_inflated_bytes);
  if (inflated.empty()) {
    detail::throw_bad_input(display_name,
                            "is gzip of an empty file; expected an STL or OBJ surface — check "
                            "that the export finished");
  }
  return read_content(inflated, display_name, options);
}

namespace {

// Triangle indices of each zone, in zone order (zones without triangles skipped).
std::vector<std::vector<std::size_t>> triangles_by_zone(const Surface& surface) {
  std::vector<std::vector<std::size_t>> by_zone(std::max<std::size_t>(surface.zone_names.size(), 1));
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    const std::size_t z = t < surface.triangle_zone.size() ? surface.triangle_zone[t] : 0;
    if (z >= by_zone.size()) by_zone.resize(z + 1);
    by_zone[z].push_back(t);
  }
  return by_zone;
}

std::string zone_label(const Surface& surface, std::size_t zone) {
  return zone < surface.zone_names.size() && !surface.zone_names[zone].empty()
             ? surface.zone_names[zone]
             : "zone" + std::to_string(zone);
}

void check_stream(std::ostream& out, const char* what) {
  if (!out) throw ResourceError(std::string(what) + ": writing failed (disk full?)");
}

}  // namespace

void write_stl_ascii(const Surface& surface, std::ostream& out) {
  const auto by_zone = triangles_by_zone(surface);
  char line[256];
  for (std::size_t z = 0; z < by_zone.size(); ++z) {
    if (by_zone[z].empty()) continue;
    const std::string name = zone_label(surface, z);
    out << "solid " << name << "\n";
    for (const std::size_t t : by_zone[z]) {
      const auto& tri = surface.triangles[t];
      const auto& a = surface.vertices.at(tri[0]);
      const auto& b = surface.vertices.at(tri[1]);
      const auto& c = surface.vertices.at(tri[2]);
      const std::array<double, 3> u = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      const std::array<double, 3> v = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      std::array<double, 3> n = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
      const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      for (double& x : n) x = len > 0 ? x / len : 0.0;
      std::snprintf(line, sizeof line, "facet normal %.9g %.9g %.9g\n outer loop\n", n[0], n[1], n[2]);
      out << line;
      for (const auto* p : {&a, &b, &c}) {
        std::snprintf(line, sizeof line, "  vertex %.9g %.9g %.9g\n", (*p)[0], (*p)[1], (*p)[2]);
        out << line;
      }
      out << " endloop\nendfacet\n";
    }
    out << "endsolid " << name << "\n";
  }
  check_stream(out, "write_stl_ascii");
}

void write_obj(const Surface& surface, std::ostream& out) {
  char line[256];
  for (const auto& p : surface.vertices) {
    std::snprintf(line, sizeof line, "v %.17g %.17g %.17g\n", p[0], p[1], p[2]);
    out << line;
  }
  const auto by_zone = triangles_by_zone(surface);
  for (std::size_t z = 0; z < by_zone.size(); ++z) {
    if (by_zone[z].empty()) continue;
    out << "g " << zone_label(surface, z) << "\n";
    for (const std::size_t t : by_zone[z]) {
      const auto& tri = surface.triangles[t];
      out << "f " << tri[0] + 1 << ' ' << tri[1] + 1 << ' ' << tri[2] + 1 << "\n";
    }
  }
  check_stream(out, "write_obj");
}

}  // namespace lm
