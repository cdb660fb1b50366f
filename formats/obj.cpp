// obj.cpp — the Wavefront OBJ reader (vertices, faces and their group/object names).

#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "formats/surface.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// Splits one line (comment already removed) into blank-separated tokens.
class LineTokens {
 public:
  explicit LineTokens(std::string_view line) : line_(line) {}

  // The next token; empty when the line is used up.
  std::string_view next() {
    while (position_ < line_.size() && is_blank(line_[position_])) ++position_;
    const std::size_t start = position_;
    while (position_ < line_.size() && !is_blank(line_[position_])) ++position_;
    return line_.substr(start, position_ - start);
  }

 private:
  std::string_view line_;
  std::size_t position_ = 0;
};

class ObjReader {
 public:
  ObjReader(std::string_view text, const std::string& display_name,
            const SurfaceReadOptions& options)
      : text_(text),
        display_name_(display_name),
        default_zone_(options.default_zone),
        zone_name_(options.default_zone) {}

  Surface read() {
    std::size_t start = 0;
    while (start < text_.size()) {
      ++line_number_;
      const void* newline = std::memchr(text_.data() + start, '\n', text_.size() - start);
      const std::size_t end =
          newline ? static_cast<std::size_t>(static_cast<const char*>(newline) - text_.data())
                  : text_.size();
      read_statement(text_.substr(start, end - start));
      start = end + 1;
    }
    finish();
    return std::move(surface_);
  }

 private:
  void read_statement(std::string_view line) {
    // A '#' starts a comment anywhere on the line (OBJ has no quoting).
    const std::size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    LineTokens tokens(line);
    const std::string_view keyword = tokens.next();
    if (keyword == "v") {
      read_vertex(tokens);
    } else if (keyword == "f") {
      read_face(tokens);
    } else if (keyword == "g" || keyword == "o") {
      // `g a b` puts the faces in several groups at once; a zone is one name, so the
      // first counts. A bare `g` returns to the default zone.
      const std::string_view name = tokens.next();
      zone_name_ = name.empty() ? default_zone_ : std::string(name);
      zone_known_ = false;
    }
    // Anything else (vn, vt, usemtl, s, mtllib, l, p, curves...) does not shape the
    // surface, so it is skipped.
  }

  void read_vertex(LineTokens& tokens) {
    std::array<double, 3> position;
    for (double& coordinate : position) {
      const std::string_view token = tokens.next();
      switch (detail::parse_real(token, coordinate)) {
        case detail::RealParse::Ok:
          break;
        case detail::RealParse::NotANumber:
          fail(token.empty()
                   ? std::string("'v' needs three coordinates x y z")
                   : "'v' coordinate " + detail::quoted_excerpt(token) + " is not a number");
        case detail::RealParse::OutOfRange:
          fail("'v' coordinate " + detail::quoted_excerpt(token) +
               " is out of the double range; repair the mesh or re-export it");
      }
      if (!std::isfinite(coordinate)) {
        fail("'v' coordinate " + detail::quoted_excerpt(token) +
             " is not finite; repair the mesh or re-export it");
      }
    }
    // Extra values (w, or r g b colours) are ignored.
    if (surface_.vertices.size() >= std::numeric_limits<std::uint32_t>::max()) {
      throw ResourceError(display_name_ + ": more than 4294967295 vertices; levelmesh indexes " +
                          "vertices with 32 bits — split the surface");
    }
    surface_.vertices.push_back(position);
  }

  void read_face(LineTokens& tokens) {
    face_.clear();
    for (std::string_view token = tokens.next(); !token.empty(); token = tokens.next()) {
      face_.push_back(resolve_index(token));
    }
    if (face_.size() < 3) {
      fail("'f' has " + std::to_string(face_.size()) +
           " vertices; a face needs at least 3 — fix or remove the face");
    }
    const std::uint32_t zone = current_zone();
    // A fan from the first corner: exact for the convex polygons exporters write.
    for (std::size_t i = 1; i + 1 < face_.size(); ++i) {
      surface_.triangles.push_back({face_[0], face_[i], face_[i + 1]});
      surface_.triangle_zone.push_back(zone);
    }
  }

  // The 0-based vertex index of a face corner "i", "i/t", "i//n" or "i/t/n".
  std::uint32_t resolve_index(std::string_view token) {
    long long index = 0;
    const char* const end = token.data() + token.size();
    const auto [stop, error] = std::from_chars(token.data(), end, index);
    if (error == std::errc::result_out_of_range) {
      fail("face index " + detail::quoted_excerpt(token) + " is out of range");
    }
    if (error != std::errc() || (stop != end && *stop != '/')) {
      fail("face corner " + detail::quoted_excerpt(token) +
           " is not a vertex index (i, i/t, i//n or i/t/n)");
    }
    // Texture and normal indices after '/' are not needed and not checked.
    const auto defined = static_cast<long long>(surface_.vertices.size());
    if (index == 0) fail("face index 0; OBJ indices start at 1 (or count back from -1)");
    if (index < 0) {
      if (-index > defined) {
        fail("relative face index " + std::to_string(index) + " reaches before the first " +
             "vertex (" + std::to_string(defined) + " defined so far)");
      }
      return static_cast<std::uint32_t>(defined + index);
    }
    if (index > static_cast<long long>(std::numeric_limits<std::uint32_t>::max())) {
      fail("face index " + std::to_string(index) + " is out of range");
    }
    // A positive index may name a vertex defined further down; finish() checks it
    // against the final count, remembering the largest and its line for the message.
    if (index > largest_index_) {
      largest_index_ = index;
      largest_index_line_ = line_number_;
    }
    return static_cast<std::uint32_t>(index - 1);
  }

  std::uint32_t current_zone() {
    if (!zone_known_) {
      // Zones are made when their first face arrives, so names without faces
      // (a `g` before another `g`) leave no empty zone behind.
      const auto [entry, added] =
          zone_by_name_.emplace(zone_name_, static_cast<std::uint32_t>(surface_.zone_names.size()));
      if (added) surface_.zone_names.push_back(zone_name_);
      zone_ = entry->second;
      zone_known_ = true;
    }
    return zone_;
  }

  void finish() {
    const auto defined = static_cast<long long>(surface_.vertices.size());
    if (largest_index_ > defined) {
      line_number_ = largest_index_line_;
      fail("face index " + std::to_string(largest_index_) + " is out of range; the file has " +
           std::to_string(defined) + " vertices — re-export it");
    }
    if (surface_.triangles.empty()) {
      detail::throw_bad_input(display_name_,
                              "OBJ holds no faces ('f' lines); export the surface as faces");
    }
  }

  [[noreturn]] void fail(const std::string& problem) const {
    detail::throw_bad_input(display_name_, "line " + std::to_string(line_number_) + ": " + problem);
  }

  std::string_view text_;
  const std::string& display_name_;
  const std::string default_zone_;
  std::string zone_name_;
  Surface surface_;
  std::vector<std::uint32_t> face_;  // reused per face: no allocation per line
  std::unordered_map<std::string, std::uint32_t> zone_by_name_;
  std::uint32_t zone_ = 0;
  bool zone_known_ = false;
  std::size_t line_number_ = 0;
  long long largest_index_ = 0;
  std::size_t largest_index_line_ = 0;
};

}  // namespace

namespace detail {

Surface read_obj(std::string_view bytes, const std::string& display_name,
                 const SurfaceReadOptions& options) {
  return ObjReader(bytes, display_name, options).read();
}

}  // namespace detail
}  // namespace lm
