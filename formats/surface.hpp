// surface.hpp — the triangle surface levelmesh meshes, and reading it from STL/OBJ.
//
// Input formats (told apart by content; the extension only breaks ties):
//   binary STL  — exactly 84 + 50 * count bytes for the count at byte 80, even
//                 when the 80-byte header starts with "solid"; one zone (default);
//   ASCII STL   — one or more `solid NAME ... endsolid`; NAME becomes the zone of
//                 the solid's facets (no name: the default zone);
//   OBJ         — `v` and `f` (i, i/t, i//n, i/t/n; negative = relative; polygons
//                 fan-triangulated); `g NAME`/`o NAME` set the zone of the faces after.
// Any of them may be gzipped (told by the magic bytes 1f 8b, so stdin works too).
// STL corners are welded by exact coordinate equality; OBJ keeps the file's indices.
// Degenerate triangles are kept, and no triangle is ever dropped.
//
// Every problem with the input is one lm::BadInputError line that names the input,
// says what is wrong (with line or triangle number) and how to fix it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

namespace lm {

// A triangle surface split into named zones. As read_surface() returns it:
// at least one triangle, every vertex index < vertices.size(), triangle_zone has one
// entry per triangle, each < zone_names.size(), and every coordinate is finite.
struct Surface {
  std::vector<std::array<double, 3>> vertices;          // positions
  std::vector<std::array<std::uint32_t, 3>> triangles;  // vertex indices, file orientation
  std::vector<std::uint32_t> triangle_zone;             // per triangle: index into zone_names
  std::vector<std::string> zone_names;                  // name per zone, as the file spells it

  std::size_t triangle_count() const { return triangles.size(); }

  // Corners of the axis-aligned box around the vertices that triangles use (unused
  // OBJ vertices do not count). With no triangles: min = +inf and max = -inf.
  // A vertex index out of range throws lm::InternalError.
  std::array<double, 3> bbox_min() const;
  std::array<double, 3> bbox_max() const;
};

struct SurfaceReadOptions {
  // Zone name for triangles the file does not name (binary STL, unnamed solids,
  // OBJ faces before any g/o).
  std::string default_zone = "wall";
  // Gzip input that inflates to more than this throws lm::ResourceError (a guard
  // against decompression bombs).
  std::uint64_t max_inflated_bytes = std::uint64_t{4} << 30;
};

// Reads the surface in the file PATH ("-": stdin, named "<stdin>" in messages).
// Throws lm::BadInputError for unreadable or invalid input, lm::ResourceError when
// a limit is hit. Never returns an empty surface.
Surface read_surface(const std::string& path, const SurfaceReadOptions& options = {});

// Same, from the file's bytes (possibly gzipped). DISPLAY_NAME names the input in
// messages, and its extension (.stl/.obj, optionally + .gz) breaks format ties.
Surface read_surface_from_bytes(const std::string& bytes, const std::string& display_name,
                                const SurfaceReadOptions& options = {});

// Writes SURFACE as binary STL: HEADER_TEXT truncated or space-padded to 80 bytes
// (a header starting with "solid" confuses some other readers), little-endian
// float32 coordinates, each normal the unit normal of the triangle's corners
// (zero when degenerate), attribute 0. Zones are not stored. Throws
// lm::BadInputError when a coordinate does not fit a float or there are more than
// 2^32-1 triangles, lm::InternalError for an index out of range, and
// lm::ResourceError when the stream fails (e.g. disk full).
void write_stl_binary(const Surface& surface, std::ostream& out, const std::string& header_text);

// Writes SURFACE as ASCII STL, one "solid NAME" per zone (so read_surface gives the
// zones back), coordinates with 9 significant digits (float precision, which is all
// STL holds). Throws lm::ResourceError when the stream fails.
void write_stl_ascii(const Surface& surface, std::ostream& out);

// Writes SURFACE as Wavefront OBJ, one "g NAME" group per zone, coordinates that
// round-trip doubles (%.17g). Throws lm::ResourceError when the stream fails.
void write_obj(const Surface& surface, std::ostream& out);

// Internals shared by formats/{stl,obj,surface_io}.cpp; not for use elsewhere.
namespace detail {

// Parse BYTES (already inflated) as STL, binary or ASCII, or as OBJ.
Surface read_stl(std::string_view bytes, const std::string& display_name,
                 const SurfaceReadOptions& options);
Surface read_obj(std::string_view bytes, const std::string& display_name,
                 const SurfaceReadOptions& options);

// Throws lm::BadInputError "DISPLAY_NAME: PROBLEM", forced onto one line.
[[noreturn]] void throw_bad_input(const std::string& display_name, const std::string& problem);

// TEXT quoted for a message: at most a few dozen characters, unprintables as '?'.
std::string quoted_excerpt(std::string_view text);

// True when BYTES start with control characters that no text file holds.
bool looks_binary(std::string_view bytes);

// Parses TOKEN (all of it; a leading '+' allowed) as a decimal real. nan/inf parse
// as Ok, so callers check finiteness to give a better message.
enum class RealParse { Ok, NotANumber, OutOfRange };
RealParse parse_real(std::string_view token, double& value);

}  // namespace detail
}  // namespace lm
