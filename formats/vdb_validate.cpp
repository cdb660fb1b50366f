#include "formats/vdb_validate.hpp"

#include <openvdb/Metadata.h>
#include <openvdb/io/Compression.h>
#include <openvdb/points/StreamCompression.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <istream>
#include <limits>
#include <vector>

#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"

// The layout walked here is the one OpenVDB 10.0.1 writes and reads (io/Archive, io/Stream,
// io/GridDescriptor, MetaMap, math/Maps, tree/RootNode, InternalNode, LeafNode,
// io/Compression): all integers little-endian, strings as a uint32 length then the bytes.
// Every read goes through Walker, which checks the bytes are there first, so no field is
// ever trusted before the input backs it.

namespace lm {
namespace {

// File format versions this walker knows. Before 222 compression was a header flag and
// leaves carried their origin; after 224 nothing is known yet.
constexpr std::uint32_t kOldestFormat = 222;  // OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION
constexpr std::uint32_t kNewestFormat = 224;  // OPENVDB_FILE_VERSION_MULTIPASS_IO

constexpr std::uint64_t kMaxVoxels = std::uint64_t(1) << 31;
// Origins stay well inside int32 so no coordinate arithmetic on them can overflow.
constexpr std::int64_t kMaxCoord = std::int64_t(1) << 30;

// io/Compression.h: the compression flags and the per-node metadata byte.
constexpr std::uint32_t kZip = 0x1, kActiveMask = 0x2, kBlosc = 0x4;
enum NodeFlag : int {
  kNoMaskOrInactiveVals = 0,
  kNoMaskAndMinusBg = 1,
  kNoMaskAndOneInactiveVal = 2,
  kMaskAndNoInactiveVals = 3,
  kMaskAndOneInactiveVal = 4,
  kMaskAndTwoInactiveVals = 5,
  kNoMaskAndAllVals = 6,
};

// The 5-4-3 tree: log2 of each node's width in its children, and what one child spans.
struct Level {
  const char* name;
  unsigned log2;       // children per axis = 1 << log2
  std::uint64_t tile;  // voxels covered by one tile (child-sized region) of this node
  std::size_t values() const { return std::size_t(1) << (3 * log2); }
  std::size_t mask_bytes() const { return values() / 8; }
};
constexpr Level kUpper{"upper internal node", 5, std::uint64_t(1) << 21};
constexpr Level kLower{"lower internal node", 4, std::uint64_t(1) << 9};
constexpr Level kLeaf{"leaf", 3, 1};
constexpr std::int64_t kRootChildWidth = 4096;  // 1 << (5 + 4 + 3)
constexpr std::uint64_t kRootTileVoxels = std::uint64_t(1) << 36;

// Smallest possible encodings, used to bound counts by the bytes that remain.
constexpr std::size_t kMinMetaItem = 12;  // name length, type length, value size
constexpr std::size_t kMinGrid = 3 * 4 + 24 + 4 + 4 + 4;  // descriptor, compression, meta, map
constexpr std::size_t kMinRootTile = 12 + 4 + 1;
constexpr std::size_t kMinUpperNode = 2 * 4096 + 1;
constexpr std::size_t kMinLeaf = 64 + 64 + 1;  // topology mask, buffer mask, flag

std::string printable(std::string_view s) {
  // Grid names hold OpenVDB's record separator before a duplicate's index: show it as
  // OpenVDB's nameAsString() does, "name[1]". Everything else unprintable becomes '?'.
  std::string out;
  bool bracket = false;
  for (char c : s.substr(0, 60)) {
    if (c == '\x1e' && !bracket) {
      out += '[';
      bracket = true;
    } else {
      out += (c >= 0x20 && c < 0x7f) ? c : '?';
    }
  }
  if (s.size() > 60) out += "...";
  if (bracket) out += ']';
  return out;
}

std::string coord_text(const std::array<std::int32_t, 3>& c) {
  return "(" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " + std::to_string(c[2]) +
         ")";
}

// Node masks are arrays of little-endian uint64 words, bit i of the mask in word i / 64.
std::uint64_t mask_word(std::string_view mask, std::size_t word) {
  std::uint64_t v = 0;
  for (std::size_t i = 8; i-- > 0;) v = (v << 8) | static_cast<unsigned char>(mask[8 * word + i]);
  return v;
}

std::size_t popcount(std::string_view mask) {
  std::size_t n = 0;
  for (std::size_t w = 0; w < mask.size() / 8; ++w)
    n += static_cast<std::size_t>(__builtin_popcountll(mask_word(mask, w)));
  return n;
}

// Calls F(i) for each set bit i, ascending: the order of OpenVDB's ChildOnIter.
template <typename F>
void for_each_on(std::string_view mask, F f) {
  for (std::size_t w = 0; w < mask.size() / 8; ++w)
    for (std::uint64_t v = mask_word(mask, w); v; v &= v - 1)
      f(64 * w + static_cast<std::size_t>(__builtin_ctzll(v)));
}

// A cursor over the input that refuses to read what is not there. Errors name the input,
// the part being read (set_where) and the byte offset.
class Walker {
 public:
  Walker(std::string_view bytes, const std::string& name) : bytes_(bytes), name_(name) {}

  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return bytes_.size() - pos_; }
  void set_where(std::string where) { where_ = std::move(where); }

  [[noreturn]] void corrupt(const std::string& what, std::size_t at) const {
    throw BadInputError(name_ + ": corrupt VDB: " + prefix() + what + " (byte " +
                        std::to_string(at) +
                        "); the file is damaged or not from OpenVDB: write it again");
  }
  [[noreturn]] void corrupt(const std::string& what) const { corrupt(what, pos_); }
  [[noreturn]] void unsupported(const std::string& what) const {
    throw BadInputError(name_ + ": " + prefix() + what);
  }

  // N bytes or a "truncated" error that says what needed them.
  std::string_view take(std::uint64_t n, const char* what) {
    if (n > remaining())
      throw BadInputError(name_ + ": truncated VDB: " + prefix() + what + " at byte " +
                          std::to_string(pos_) + " needs " + std::to_string(n) +
                          " bytes but only " + std::to_string(remaining()) +
                          " remain; the file is cut short or a length in it is damaged: copy or "
                          "write it again");
    std::string_view out = bytes_.substr(pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return out;
  }
  std::uint8_t u8(const char* what) { return static_cast<std::uint8_t>(take(1, what)[0]); }
  std::uint32_t u32(const char* what) { return static_cast<std::uint32_t>(le(take(4, what))); }
  std::int32_t i32(const char* what) { return static_cast<std::int32_t>(u32(what)); }
  std::int64_t i64(const char* what) { return static_cast<std::int64_t>(le(take(8, what))); }
  double f64(const char* what) {
    const std::uint64_t bits = le(take(8, what));
    double d;
    std::memcpy(&d, &bits, 8);
    return d;
  }
  // util/Name.h readString: a uint32 length, then the characters.
  std::string_view str(const char* what) {
    const std::uint32_t n = u32(what);
    return take(n, what);
  }
  bool flag(const char* what) {
    const std::size_t at = pos_;
    const std::uint8_t v = u8(what);
    // OpenVDB reads these straight into a bool: any other byte is undefined behaviour.
    if (v > 1) corrupt(std::string(what) + " is " + std::to_string(v) + ", not 0 or 1", at);
    return v == 1;
  }

  static std::uint64_t le(std::string_view b) {
    std::uint64_t v = 0;
    for (std::size_t i = b.size(); i-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[i]);
    return v;
  }

 private:
  std::string prefix() const { return where_.empty() ? std::string() : where_ + ": "; }

  std::string_view bytes_;
  const std::string& name_;
  std::size_t pos_ = 0;
  std::string where_;
};

// ---- compressed blocks -------------------------------------------------------------------

// Checks a blosc chunk (starting at byte START) that must decompress to EXPECTED bytes.
// OpenVDB hands such chunks to blosc_decompress_ctx, which trusts the chunk's own 16-byte
// header (version, versionlz, flags, typesize, then uint32 nbytes, blocksize, cbytes), so the
// header must describe exactly this chunk and its block table must point inside it. PADDED:
// the chunk may instead hold 128 bytes when EXPECTED is at most 128 (points/StreamCompression
// pads small arrays to BLOSC_PAD_BYTES, and its decoder allows for that).
void blosc_chunk(const Walker& w, std::string_view chunk, std::size_t start,
                 std::uint64_t expected, const std::string& what, bool padded = false) {
  if (chunk.size() < 16) w.corrupt(what + " is shorter than a blosc header", start);
  const auto version = static_cast<unsigned char>(chunk[0]);
  const auto flags = static_cast<unsigned char>(chunk[2]);
  const auto typesize = static_cast<unsigned char>(chunk[3]);
  const std::uint64_t nbytes = Walker::le(chunk.substr(4, 4));
  const std::uint64_t blocksize = Walker::le(chunk.substr(8, 4));
  const std::uint64_t cbytes = Walker::le(chunk.substr(12, 4));
  if (version < 1 || version > 2 || typesize == 0)
    w.corrupt(what + " has a malformed blosc header", start);
  if (nbytes != expected && !(padded && nbytes == 128 && expected <= 128))
    w.corrupt(what + " decompresses to " + std::to_string(nbytes) + " bytes where " +
                  std::to_string(expected) + " are needed",
              start);
  if (cbytes != chunk.size())
    w.corrupt(what + " is " + std::to_string(chunk.size()) + " bytes but its blosc header says " +
                  std::to_string(cbytes),
              start);
  // Blosc never grows data by more than its 16-byte header (BLOSC_MAX_OVERHEAD).
  if (cbytes > nbytes + 16) w.corrupt(what + " is longer than blosc can make it", start);
  if (nbytes == 0) return;
  if (blocksize == 0 || blocksize > nbytes)
    w.corrupt(what + " has a blosc block size of " + std::to_string(blocksize), start);
  if (flags & 0x2) {  // BLOSC_MEMCPYED: the data follows the header verbatim
    if (cbytes != nbytes + 16) w.corrupt(what + " is a short blosc copy", start);
    return;
  }
  const std::uint64_t blocks = (nbytes + blocksize - 1) / blocksize;
  const std::uint64_t table_end = 16 + 4 * blocks;
  if (table_end > cbytes) w.corrupt(what + " has a truncated blosc block table", start);
  for (std::uint64_t b = 0; b < blocks; ++b) {
    const std::uint64_t s = Walker::le(chunk.substr(static_cast<std::size_t>(16 + 4 * b), 4));
    if (s < table_end || s >= cbytes) w.corrupt(what + " has a blosc block outside it", start);
  }
}

// The size word of a stream block: negative for that many raw bytes. OpenVDB allocates a
// positive size before reading and copies raw bytes before checking their count, so both
// are checked first. Returns the size of a compressed block (0 if raw, already skipped).
std::uint64_t block_size(Walker& w, std::uint64_t expected, const char* what) {
  const std::size_t at = w.pos();
  const std::int64_t n = w.i64(what);
  if (n > 0) return std::uint64_t(n);
  const std::uint64_t raw = std::uint64_t(0) - std::uint64_t(n);  // |n|, even for INT64_MIN
  if (raw != expected)
    w.corrupt(std::string(what) + " holds " + std::to_string(raw) + " raw bytes where " +
                  std::to_string(expected) + " are needed",
              at);
  w.take(raw, what);
  return 0;
}

// A read-only istream over bytes already in memory (no copy).
class ViewStream : private std::streambuf, public std::istream {
 public:
  explicit ViewStream(std::string_view v) : std::istream(this) {
    char* p = const_cast<char*>(v.data());  // get area only: never written through
    setg(p, p, p + v.size());
  }
};

// Decodes a checked blosc chunk of EXPECTED bytes into SCRATCH (reused), as OpenVDB will.
void blosc_decode(const Walker& w, std::string_view chunk, std::size_t start,
                  std::uint64_t expected, const std::string& what, std::vector<char>& scratch) {
  scratch.resize(static_cast<std::size_t>(expected) + 16);  // + BLOSC_MAX_OVERHEAD
  try {
    openvdb::compression::bloscDecompress(scratch.data(), static_cast<std::size_t>(expected),
                                          scratch.size(), chunk.data());
  } catch (const std::exception&) {
    w.corrupt(what + ": blosc data does not decompress", start);
  }
}

// bloscFromStream. With DECODE, the block is also decoded into it by OpenVDB's own
// bloscFromStream (its copy of the block is bounded: cbytes <= nbytes + 16 was checked).
void blosc_block(Walker& w, std::uint64_t expected, const char* what,
                 std::vector<char>* decode) {
  const std::size_t block_start = w.pos();
  const std::uint64_t n = block_size(w, expected, what);
  if (n == 0) return;
  const std::size_t start = w.pos();
  const std::string_view chunk = w.take(n, what);
  blosc_chunk(w, chunk, start, expected, what);
  if (!decode) return;
  decode->resize(static_cast<std::size_t>(expected) + 1);  // non-null even for 0 bytes
  ViewStream in(std::string_view(chunk.data() - (start - block_start), n + 8));
  try {
    openvdb::io::bloscFromStream(in, decode->data(), static_cast<std::size_t>(expected));
  } catch (const std::exception&) {
    w.corrupt(std::string(what) + ": blosc data does not decompress", start);
  }
}

// unzipFromStream: an int64 size, negative for raw bytes, else a zlib stream. Inflating into a
// fixed scratch buffer checks it holds exactly the node's bytes; it stops as soon as it makes
// more, so the cost is bounded by the input.
void zip_block(Walker& w, std::uint64_t expected, const char* what) {
  const std::uint64_t n = block_size(w, expected, what);
  if (n == 0) return;
  const std::size_t start = w.pos();
  const std::string_view data = w.take(n, what);
  z_stream z{};
  if (inflateInit(&z) != Z_OK) throw ResourceError("zlib could not start (out of memory?)");
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  z.avail_in = static_cast<uInt>(std::min<std::size_t>(data.size(), 1u << 30));
  std::array<Bytef, 16384> scratch;
  std::uint64_t total = 0;
  int status = Z_OK;
  while (status == Z_OK && total <= expected) {
    z.next_out = scratch.data();
    z.avail_out = static_cast<uInt>(scratch.size());
    status = inflate(&z, Z_NO_FLUSH);
    total += scratch.size() - z.avail_out;
    if (status == Z_BUF_ERROR && z.avail_in == 0) break;  // input ended mid-stream
  }
  inflateEnd(&z);
  if (status != Z_STREAM_END || total != expected)
    w.corrupt(std::string(what) + " is not a zlib stream of " + std::to_string(expected) +
                  " bytes",
              start);
}

struct Tree {
  std::vector<char> scratch;  // decoded internal-node values, discarded
  bool is_float = true;
  bool half = false;  // values stored as 16-bit halves (float grids only)
  std::uint32_t compression = 0;
  std::uint64_t voxels = 0;  // leaves * 512 + active tile volumes
  std::vector<std::size_t> leaf_masks;  // offset of each leaf's topology mask, in file order
  struct RootChild {
    std::array<std::int32_t, 3> origin;
    std::size_t first_leaf, end_leaf;
  };
  std::vector<RootChild> children;
};

void add_voxels(Walker& w, Tree& t, std::uint64_t n) {
  t.voxels += n;
  if (t.voxels > kMaxVoxels)
    w.unsupported("the tree implies more than 2^31 voxels (" + std::to_string(t.voxels) +
                  " so far), past levelmesh's limit; crop it or use coarser voxels");
}

// io::readCompressedValues for one node of NVALUES values selected by VALUE_MASK. Internal
// nodes' blosc blocks are decoded too: OpenVDB reads them while RootNode::readTopology holds
// the new child in a raw pointer, so a throw there leaks the whole branch. (A leaf's block is
// read into a node the tree already owns; its failure is a clean exception.)
void compressed_values(Walker& w, Tree& t, std::string_view value_mask, std::size_t nvalues,
                       const char* what, bool internal) {
  const std::size_t at = w.pos();
  const auto flag = static_cast<std::int8_t>(w.u8("compression flag"));
  if (flag < 0 || flag > kNoMaskAndAllVals)
    w.corrupt(std::string(what) + " has compression flag " + std::to_string(flag) +
                  " (expected 0-6)",
              at);
  // The inactive values and the selection mask are stored at full size even for halves.
  if (flag == kNoMaskAndOneInactiveVal || flag == kMaskAndOneInactiveVal ||
      flag == kMaskAndTwoInactiveVals)
    w.take(4, "inactive value");
  if (flag == kMaskAndTwoInactiveVals) w.take(4, "second inactive value");
  if (flag == kMaskAndNoInactiveVals || flag == kMaskAndOneInactiveVal ||
      flag == kMaskAndTwoInactiveVals)
    w.take(nvalues / 8, "selection mask");

  std::uint64_t count = nvalues;
  if ((t.compression & kActiveMask) && flag != kNoMaskAndAllVals) count = popcount(value_mask);
  // HalfReader returns before reading anything when no value is stored.
  if (t.half && count == 0) return;
  const std::uint64_t bytes = count * (t.half ? 2 : 4);
  if (t.compression & kBlosc) {
    blosc_block(w, bytes, what, internal ? &t.scratch : nullptr);
  } else if (t.compression & kZip) {
    zip_block(w, bytes, what);
  } else {
    w.take(bytes, what);
  }
}

std::string_view masks(Walker& w, const Level& level, std::string_view* child_mask) {
  const std::size_t at = w.pos();
  *child_mask = w.take(level.mask_bytes(), "child mask");
  const std::string_view value_mask = w.take(level.mask_bytes(), "value mask");
  // OpenVDB keeps a slot either a child or a tile; a slot marked both would make its
  // iterators read a child pointer as a value.
  for (std::size_t i = 0; i < value_mask.size() / 8; ++i)
    if (mask_word(*child_mask, i) & mask_word(value_mask, i))
      w.corrupt(std::string(level.name) + " marks one slot both child and active tile", at);
  return value_mask;
}

// InternalNode::readTopology for a lower node: masks, tile values, then its leaves' masks.
void lower_topology(Walker& w, Tree& t) {
  std::string_view child_mask;
  const std::string_view value_mask = masks(w, kLower, &child_mask);
  compressed_values(w, t, value_mask, kLower.values(), "lower internal node values", true);
  add_voxels(w, t, popcount(value_mask) * kLower.tile);
  for_each_on(child_mask, [&](std::size_t) {
    t.leaf_masks.push_back(w.pos());
    w.take(kLeaf.mask_bytes(), "leaf value mask");
    add_voxels(w, t, kLeaf.values());
  });
}

void upper_topology(Walker& w, Tree& t) {
  std::string_view child_mask;
  const std::string_view value_mask = masks(w, kUpper, &child_mask);
  compressed_values(w, t, value_mask, kUpper.values(), "upper internal node values", true);
  add_voxels(w, t, popcount(value_mask) * kUpper.tile);
  for_each_on(child_mask, [&](std::size_t) { lower_topology(w, t); });
}

std::array<std::int32_t, 3> root_origin(Walker& w, const char* what) {
  const std::size_t at = w.pos();
  std::array<std::int32_t, 3> c{};
  for (auto& v : c) v = w.i32(what);
  for (std::int32_t v : c) {
    // The root keys its table by child-aligned origins; any other key breaks its lookups.
    if (v % kRootChildWidth != 0)
      w.corrupt(std::string(what) + " " + coord_text(c) + " is not a multiple of 4096", at);
    if (v < -kMaxCoord || v > kMaxCoord - kRootChildWidth)
      w.corrupt(std::string(what) + " " + coord_text(c) + " lies beyond +-2^30", at);
  }
  return c;
}

// Grid::readTopology: Tree (buffer count), then RootNode.
void topology(Walker& w, Tree& t) {
  const std::size_t at = w.pos();
  const std::int32_t buffers = w.i32("tree buffer count");
  if (buffers != 1) w.corrupt("tree buffer count is " + std::to_string(buffers) + ", not 1", at);
  const std::size_t bg_at = w.pos();
  const std::string_view background = w.take(4, "background value");
  // readCompressedValues negates the background; -INT32_MIN overflows.
  if (!t.is_float && Walker::le(background) == 0x80000000u)
    w.corrupt("int32 background value is -2^31", bg_at);
  const std::size_t counts_at = w.pos();
  const std::uint64_t tiles = w.u32("root tile count");
  const std::uint64_t children = w.u32("root child count");
  if (tiles * kMinRootTile + children * (12 + kMinUpperNode) > w.remaining())
    w.corrupt("root says " + std::to_string(tiles) + " tiles and " + std::to_string(children) +
                  " children but only " + std::to_string(w.remaining()) + " bytes remain",
              counts_at);

  std::vector<std::array<std::int32_t, 3>> keys;
  keys.reserve(static_cast<std::size_t>(tiles + children));
  for (std::uint64_t i = 0; i < tiles; ++i) {
    keys.push_back(root_origin(w, "root tile origin"));
    w.take(4, "root tile value");
    if (w.flag("root tile active flag")) add_voxels(w, t, kRootTileVoxels);
  }
  for (std::uint64_t i = 0; i < children; ++i) {
    const auto origin = root_origin(w, "root child origin");
    keys.push_back(origin);
    const std::size_t first = t.leaf_masks.size();
    upper_topology(w, t);
    t.children.push_back({origin, first, t.leaf_masks.size()});
  }
  // A repeated origin would overwrite (and leak) a node, desynchronising the buffers.
  std::sort(keys.begin(), keys.end());
  const auto twice = std::adjacent_find(keys.begin(), keys.end());
  if (twice != keys.end()) w.corrupt("root holds two nodes at " + coord_text(*twice), counts_at);
}

// Grid::readBuffers: the root visits its children in key order (a std::map sorted by
// Coord), each subtree depth-first in mask order — the order the topology recorded them.
void buffers(Walker& w, std::string_view bytes, Tree& t) {
  std::sort(t.children.begin(), t.children.end(),
            [](const Tree::RootChild& a, const Tree::RootChild& b) { return a.origin < b.origin; });
  for (const auto& child : t.children) {
    for (std::size_t leaf = child.first_leaf; leaf < child.end_leaf; ++leaf) {
      const std::size_t at = w.pos();
      const std::string_view mask = w.take(kLeaf.mask_bytes(), "leaf buffer value mask");
      // The buffer's mask replaces the topology's; OpenVDB writes the same one twice.
      if (mask != bytes.substr(t.leaf_masks[leaf], kLeaf.mask_bytes()))
        w.corrupt("a leaf's buffer mask differs from its topology mask", at);
      compressed_values(w, t, mask, kLeaf.values(), "leaf values", false);
    }
  }
}

// ---- metadata ----------------------------------------------------------------------------

// Byte size of each fixed-size type OpenVDB 10 registers (TypedMetadata<T>::readValue reads
// sizeof(T) whatever the stored size says, so the two must agree).
std::size_t fixed_size(std::string_view type) {
  static const std::pair<const char*, std::size_t> kTypes[] = {
      {"bool", 1},   {"float", 4},  {"int32", 4},  {"double", 8}, {"int64", 8},
      {"vec2i", 8},  {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12}, {"vec3s", 12},
      {"vec3d", 24}, {"vec4i", 16}, {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64},
      {"mat4d", 128}};
  for (const auto& [name, size] : kTypes)
    if (type == name) return size;
  return 0;
}

// DelayedLoadMetadata::readValue: uint32 count, then a per-leaf flag array and an optional
// int64 size array, each blosc-compressed (uint32 size > 0) or raw. OpenVDB sizes both arrays
// by count (and by the blosc header) before reading, so count is bounded here by the leaves
// the rest of the file could hold; the caller checks it against the tree. The value is walked
// in place and must fill its SIZE exactly.
std::uint64_t delayed_load(Walker& w, std::uint32_t size, const std::string& label) {
  if (size == 0) return 0;
  const std::size_t start = w.pos();
  const std::uint64_t count = w.u32("delayed-load count");
  if (count > w.remaining() / kMinLeaf)
    w.corrupt(label + " lists " + std::to_string(count) + " leaves, more than the file holds",
              start);
  // Each array: a uint32 size, then that many blosc bytes, or RAW_BYTES raw bytes if 0.
  const auto array = [&](std::uint32_t n, std::uint64_t raw_bytes, const char* what) {
    const std::size_t at = w.pos();
    if (n == 0) {
      w.take(raw_bytes, what);
    } else {
      const std::string_view chunk = w.take(n, what);
      blosc_chunk(w, chunk, at, raw_bytes, label + " " + what, /*padded=*/true);
      // OpenVDB decodes these while reading the metadata; a bad one would throw there.
      std::vector<char> out;
      blosc_decode(w, chunk, at, Walker::le(chunk.substr(4, 4)), label + " " + what, out);
    }
  };
  array(w.u32("delayed-load flags size"), count, "delayed-load flags");
  // The size array is optional: a size of 2^32-1 says it was not stored.
  const std::uint32_t sizes = w.u32("delayed-load sizes size");
  if (sizes != std::numeric_limits<std::uint32_t>::max())
    array(sizes, count * 8, "delayed-load sizes");
  // OpenVDB writes the value's exact size; a size that disagrees means damage.
  if (w.pos() - start != size)
    w.corrupt(label + " uses " + std::to_string(w.pos() - start) + " bytes, not its stated " +
                  std::to_string(size),
              start);
  return count;
}

// What the walk of a MetaMap tells the rest of the walk.
struct MetaInfo {
  std::uint64_t delayed_leaves = 0;  // "__delayedload" entry count, 0 if none
  bool half = false;                 // "is_saved_as_half_float" is a true bool
};

// MetaMap::readMeta: uint32 count, then per item name, type name, uint32 size and the value.
MetaInfo meta_map(Walker& w) {
  const std::size_t at = w.pos();
  const std::uint64_t count = w.u32("metadata count");
  if (count > w.remaining() / kMinMetaItem)
    w.corrupt("metadata count " + std::to_string(count) + " does not fit the " +
                  std::to_string(w.remaining()) + " bytes that remain",
              at);
  MetaInfo info;
  std::vector<std::string_view> names;  // bounded by COUNT, itself bounded by the bytes
  names.reserve(static_cast<std::size_t>(count));
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::string_view name = w.str("metadata name");
    names.push_back(name);
    const std::size_t type_at = w.pos();
    const std::string_view type = w.str("metadata type name");
    const std::uint32_t size = w.u32("metadata value size");
    const std::size_t value_at = w.pos();
    const std::string label = "metadata '" + printable(name) + "'";
    if (type == "__delayedload") {
      info.delayed_leaves = delayed_load(w, size, label);
      continue;
    }
    const std::string_view value = w.take(size, "metadata value");
    if (const std::size_t fixed = fixed_size(type)) {
      if (size != fixed)
        w.corrupt(label + " of type " + std::string(type) + " has " + std::to_string(size) +
                      " bytes, not " + std::to_string(fixed),
                  value_at);
      if (type == "bool" && static_cast<unsigned char>(value[0]) > 1)
        w.corrupt(label + " is a bool of value " +
                      std::to_string(static_cast<unsigned char>(value[0])),
                  value_at);
    } else if (type != "string" && openvdb::Metadata::isRegisteredType(std::string(type))) {
      // OpenVDB would parse it by rules this walker does not know. (StringMetadata reads
      // exactly SIZE bytes, as skipped above.)
      w.corrupt(label + " has type '" + printable(type) + "' that levelmesh cannot check",
                type_at);
    }
    // Any other type is unregistered: OpenVDB keeps its SIZE bytes raw, as skipped here.

    // GridBase::saveFloatAsHalf() reads this entry, not the descriptor's type suffix, when
    // it reads the tree: it decides the size of every stored value.
    if (name == "is_saved_as_half_float") {
      if (type != "bool") w.corrupt(label + " is not a bool", type_at);
      info.half = value[0] == 1;
    }
  }
  // OpenVDB writes a std::map; a repeated name would make the last one win silently.
  std::sort(names.begin(), names.end());
  const auto twice = std::adjacent_find(names.begin(), names.end());
  if (twice != names.end()) w.corrupt("metadata '" + printable(*twice) + "' appears twice", at);
  return info;
}

// ---- transform ---------------------------------------------------------------------------

bool close(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b));
}

// ScaleMap::read: scale, voxel size, 1/scale, 1/scale^2, 1/(2 scale) — all stored, none
// recomputed, so they are checked to agree.
void scale_map(Walker& w, bool uniform) {
  const std::size_t at = w.pos();
  std::array<std::array<double, 3>, 5> v{};
  for (auto& vec : v)
    for (double& d : vec) d = w.f64("scale map");
  for (const auto& vec : v)
    for (double d : vec)
      if (!std::isfinite(d)) w.corrupt("transform has a non-finite scale", at);
  const auto& s = v[0];
  const double det = s[0] * s[1] * s[2];
  if (!(std::abs(det) >= 3e-15) || !std::isfinite(det))
    w.corrupt("transform scale is singular or out of range", at);
  for (std::size_t i = 0; i < 3; ++i) {
    const double inv = 1.0 / s[i];
    if (!close(v[1][i], std::abs(s[i])) || !close(v[2][i], inv) || !close(v[3][i], inv * inv) ||
        !close(v[4][i], inv / 2))
      w.corrupt("transform's stored inverse scale disagrees with its scale", at);
  }
  if (uniform && !(close(s[0], s[1]) && close(s[0], s[2])))
    w.corrupt("uniform-scale transform has unequal scales", at);
}

void affine_map(Walker& w) {
  const std::size_t at = w.pos();
  std::array<double, 16> m{};
  for (double& d : m) d = w.f64("affine matrix");
  for (double d : m)
    if (!std::isfinite(d)) w.corrupt("transform matrix has a non-finite entry", at);
  // Mat4 is row-major with the translation in row 3: column 3 must be (0, 0, 0, 1).
  if (m[3] != 0 || m[7] != 0 || m[11] != 0 || m[15] != 1)
    w.corrupt("transform matrix is not affine", at);
  const double det = m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
                     m[2] * (m[4] * m[9] - m[5] * m[8]);
  // OpenVDB's own threshold (AffineMap::updateAcceleration); an infinite one overflowed.
  if (!(std::abs(det) >= 3e-15) || !std::isfinite(det))
    w.corrupt("transform matrix is singular or out of range", at);
}

void transform(Walker& w) {
  const std::size_t at = w.pos();
  const std::string_view type = w.str("transform type");
  if (type == "UniformScaleMap" || type == "ScaleMap") {
    scale_map(w, type == "UniformScaleMap");
  } else if (type == "UniformScaleTranslateMap" || type == "ScaleTranslateMap") {
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(w.f64("translation"))) w.corrupt("transform has a non-finite offset", at);
    scale_map(w, type == "UniformScaleTranslateMap");
  } else if (type == "TranslationMap") {
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(w.f64("translation"))) w.corrupt("transform has a non-finite offset", at);
  } else if (type == "AffineMap" || type == "UnitaryMap") {
    affine_map(w);  // UnitaryMap stores an AffineMap
  } else if (type == "NonlinearFrustumMap") {
    w.unsupported("the grid has a frustum transform; levelmesh reads linear transforms only: "
                  "resample it to uniform voxels");
  } else {
    w.corrupt("unknown transform type '" + printable(type) + "'", at);
  }
}

// ---- grids -------------------------------------------------------------------------------

struct GridInfo {
  std::string name;  // unique name, as stored
  std::string type;  // without the half-float suffix
  std::string parent;
  std::size_t at;
};

}  // namespace

void validate_vdb_stream(std::string_view bytes, const std::string& display_name) {
  initialize_openvdb();  // the metadata registry decides how OpenVDB parses a type
  Walker w(bytes, display_name);

  // Archive::readHeader.
  if (w.i64("magic number") != 0x56444220) w.corrupt("not a VDB magic number", 0);
  const std::uint32_t version = w.u32("file format version");
  if (version < kOldestFormat || version > kNewestFormat)
    throw BadInputError(display_name + ": VDB file format " + std::to_string(version) +
                        " is not one levelmesh reads (222-224); rewrite it with OpenVDB 10, e.g. "
                        "vdb_tool -read in.vdb -write out.vdb");
  w.u32("library major version");
  w.u32("library minor version");
  const bool has_offsets = w.flag("grid offsets flag");
  const std::size_t uuid_at = w.pos();
  const std::string_view uuid = w.take(36, "file UUID");
  for (std::size_t i = 0; i < uuid.size(); ++i) {
    const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
    if (dash ? uuid[i] != '-' : !std::isxdigit(static_cast<unsigned char>(uuid[i])))
      w.corrupt("file UUID is not 8-4-4-4-12 hex digits", uuid_at);
  }

  w.set_where("file metadata");
  meta_map(w);

  w.set_where("");
  const std::size_t count_at = w.pos();
  const std::int32_t grid_count = w.i32("grid count");
  // Stream reserves a descriptor per grid before reading any.
  if (grid_count < 0 || std::uint64_t(grid_count) > w.remaining() / kMinGrid)
    w.corrupt("grid count " + std::to_string(grid_count) + " does not fit the " +
                  std::to_string(w.remaining()) + " bytes that remain",
              count_at);

  std::vector<GridInfo> grids;
  for (std::int32_t g = 0; g < grid_count; ++g) {
    w.set_where("grid " + std::to_string(g));
    const std::size_t grid_at = w.pos();
    GridInfo info;
    info.at = grid_at;
    info.name = std::string(w.str("grid name"));
    w.set_where("grid '" + printable(info.name) + "'");
    info.type = std::string(w.str("grid type"));
    Tree tree;
    const std::string half_suffix = "_HalfFloat";
    if (info.type.size() > half_suffix.size() &&
        info.type.compare(info.type.size() - half_suffix.size(), half_suffix.size(),
                          half_suffix) == 0) {
      info.type.resize(info.type.size() - half_suffix.size());
      tree.half = true;
    }
    if (info.type != "Tree_float_5_4_3" && info.type != "Tree_int32_5_4_3")
      throw BadInputError(display_name + ": grid '" + printable(info.name) + "' has type " +
                          printable(info.type) +
                          "; levelmesh reads float and int32 level sets written with the "
                          "standard 5-4-3 tree (convert it to a float level set)");
    tree.is_float = info.type == "Tree_float_5_4_3";
    info.parent = std::string(w.str("instance parent name"));
    for (const auto& other : grids)
      if (other.name == info.name) w.corrupt("a second grid has this name", grid_at);

    const std::size_t offsets_at = w.pos();
    const std::int64_t grid_pos = w.i64("grid offset");
    const std::int64_t block_pos = w.i64("grid block offset");
    const std::int64_t end_pos = w.i64("grid end offset");
    // io::File writes where the grid, its buffers and its end lie; Stream never seeks, but a
    // wrong offset still means a damaged file.
    const auto check_offset = [&](std::int64_t stored, const char* what) {
      if (has_offsets && stored != std::int64_t(w.pos()))
        w.corrupt(std::string(what) + " says byte " + std::to_string(stored) +
                      " but the layout puts it at " + std::to_string(w.pos()),
                  offsets_at);
    };
    check_offset(grid_pos, "grid offset");

    const std::size_t compression_at = w.pos();
    tree.compression = w.u32("grid compression flags");
    if (tree.compression & ~(kZip | kActiveMask | kBlosc))
      w.corrupt("unknown compression flags " + std::to_string(tree.compression), compression_at);

    const std::size_t meta_at = w.pos();
    const MetaInfo meta = meta_map(w);
    // The suffix and the metadata come from the same grid flag when OpenVDB writes them.
    if (meta.half != tree.half)
      w.corrupt("grid type and metadata 'is_saved_as_half_float' disagree on half floats",
                meta_at);
    tree.half = tree.half && tree.is_float;  // RealToHalf leaves integers whole
    transform(w);
    if (info.parent.empty()) {
      topology(w, tree);
      check_offset(block_pos, "grid block offset");
      buffers(w, bytes, tree);
      const std::uint64_t delayed = meta.delayed_leaves;
      if (delayed != 0 && delayed != tree.leaf_masks.size())
        w.corrupt("delayed-load metadata lists " + std::to_string(delayed) + " leaves but the " +
                      "tree has " + std::to_string(tree.leaf_masks.size()),
                  meta_at);
    }
    check_offset(end_pos, "grid end offset");
    grids.push_back(std::move(info));
  }

  // Instances share their parent's tree (Archive::connectInstance, after all grids).
  for (const auto& g : grids) {
    if (g.parent.empty()) continue;
    w.set_where("grid '" + printable(g.name) + "'");
    const auto parent = std::find_if(grids.begin(), grids.end(),
                                     [&](const GridInfo& p) { return p.name == g.parent; });
    if (parent == grids.end() || !parent->parent.empty() || parent->type != g.type)
      w.corrupt("instance of '" + printable(g.parent) +
                    "', which is not a stored grid of the same type",
                g.at);
  }
  w.set_where("");
  if (w.remaining() != 0)
    w.corrupt(std::to_string(w.remaining()) + " bytes follow the last grid");
}

}  // namespace lm
