// lmsh_slices.cpp — one LMSH file written slice by slice (the layout of
// formats/LMSH.md computed from the global counts), for parallel writers.
// write_lmsh() in lmsh.cpp is the reference: the tests compare the bytes.
#include <algorithm>
#include <cstring>
#include <string>

#include "formats/crc32.hpp"
#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

// Sends bytes to SINK from OFFSET on, in blocks, with a running CRC: one piece.
class Emitter {
 public:
  Emitter(LmshSink sink, void* context, std::uint64_t offset) : sink_(sink), context_(context), offset_(offset) {
    buffer_.reserve(kBlock + 16);
  }
  void bytes(const char* data, std::size_t n) {
    flush();
    sink_(context_, offset_ + length_, data, n);
    crc_ = crc32_update(crc_, data, n);
    length_ += n;
  }
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) buffer_.push_back(static_cast<char>((v >> (8 * i)) & 0xFFU));
    if (buffer_.size() >= kBlock) flush();
  }
  // COUNT values of T, little-endian.
  template <typename T>
  void array(const T* data, std::size_t count) {
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    bytes(reinterpret_cast<const char*>(data), count * sizeof(T));
#else
    for (std::size_t i = 0; i < count; ++i) {
      std::uint64_t u = 0;
      std::memcpy(&u, &data[i], sizeof(T));
      le(u, sizeof(T));
    }
#endif
  }
  LmshPiece finish() {
    flush();
    return LmshPiece{offset_, length_, crc_ ^ 0xFFFFFFFFU};
  }

 private:
  static constexpr std::size_t kBlock = std::size_t{1} << 20;
  void flush() {
    if (buffer_.empty()) return;
    sink_(context_, offset_ + length_, buffer_.data(), buffer_.size());
    crc_ = crc32_update(crc_, buffer_.data(), buffer_.size());
    length_ += buffer_.size();
    buffer_.clear();
  }
  LmshSink sink_;
  void* context_;
  std::uint64_t offset_, length_ = 0;
  std::uint32_t crc_ = 0xFFFFFFFFU;
  std::string buffer_;
};

std::uint64_t field_entities(const MeshField& f, const LmshCounts& c) {
  return f.location == FieldLocation::Cell ? c.cells : c.nodes;
}

}  // namespace

LmshLayout::LmshLayout(const LmshCounts& counts, const Mesh& metadata) : counts_(counts), meta_(metadata) {
  std::uint64_t at = 16;  // the file header
  const auto place = [&at](Chunk& chunk, const char* id, std::uint64_t payload_size) {
    std::memcpy(chunk.id, id, 4);
    chunk.header = at;
    chunk.payload = at + 12;
    chunk.size = payload_size;
    at = chunk.payload + payload_size + 4;
  };
  const auto& c = counts_;
  place(node_, "NODE", 8 + 24 * c.nodes);
  place(face_, "FACE", 16 + 8 * (c.faces + 1) + 4 * c.indices + 20 * c.faces);
  place(cell_, "CELL", 8 + 18 * c.cells);
  std::uint64_t zone_size = 4;
  for (const MeshZone& z : meta_.zones) zone_size += 4 + 1 + 2 + z.name.size() + 2 + z.bc_type.size();
  place(zone_, "ZONE", zone_size);
  std::uint64_t field_size = 4;
  for (const MeshField& f : meta_.fields) {
    field_values_.push_back(field_size + 2 + f.name.size() + 1 + 1 + 8);  // relative for now
    field_size += 2 + f.name.size() + 1 + 1 + 8 + 8 * field_entities(f, c) * std::uint64_t(f.components);
  }
  place(fild_, "FILD", field_size);
  for (auto& v : field_values_) v += fild_.payload;
  place(prov_, "PROV", 8 + meta_.provenance.size());
  size_ = at;
}

std::vector<LmshPiece> LmshLayout::write_slice(const LmshSlice& slice, LmshSink sink, void* context) const {
  const Mesh& m = *slice.part;
  const auto& c = counts_;
  const std::uint64_t nodes = m.nodes.size(), faces = m.face_count(), indices = m.face_nodes.size(),
                      cells = m.cell_count();
  if (slice.first_node + nodes > c.nodes || slice.first_face + faces > c.faces ||
      slice.first_index + indices > c.indices || slice.first_cell + cells > c.cells ||
      m.fields.size() != meta_.fields.size())
    throw InternalError("LmshLayout::write_slice: the slice does not fit the mesh's counts (a levelmesh bug)");
  std::vector<LmshPiece> pieces;
  const auto add = [&](Emitter& e) {
    const LmshPiece p = e.finish();
    if (p.length > 0) pieces.push_back(p);
  };
  {
    Emitter e(sink, context, node_.payload + 8 + 24 * slice.first_node);
    e.array(nodes ? m.nodes.front().data() : nullptr, 3 * nodes);
    add(e);
  }
  const std::uint64_t offsets_at = face_.payload + 16, nodes_at = offsets_at + 8 * (c.faces + 1),
                      owner_at = nodes_at + 4 * c.indices, neighbour_at = owner_at + 8 * c.faces,
                      zone_at = neighbour_at + 8 * c.faces;
  {
    Emitter e(sink, context, offsets_at + 8 * slice.first_face);
    for (std::uint64_t f = 0; f < faces; ++f) e.le(slice.first_index + m.face_offsets[f], 8);
    add(e);
  }
  {
    Emitter e(sink, context, nodes_at + 4 * slice.first_index);
    e.array(m.face_nodes.data(), indices);
    add(e);
  }
  {
    Emitter e(sink, context, owner_at + 8 * slice.first_face);
    e.array(m.face_owner.data(), faces);
    add(e);
  }
  {
    Emitter e(sink, context, neighbour_at + 8 * slice.first_face);
    e.array(m.face_neighbour.data(), faces);
    add(e);
  }
  {
    Emitter e(sink, context, zone_at + 4 * slice.first_face);
    e.array(m.face_zone.data(), faces);
    add(e);
  }
  const std::uint64_t types_at = cell_.payload + 8, tree_at = types_at + c.cells, morton_at = tree_at + 4 * c.cells,
                      level_at = morton_at + 8 * c.cells, cell_zone_at = level_at + c.cells;
  {
    Emitter e(sink, context, types_at + slice.first_cell);
    for (CellType t : m.cell_type) e.le(static_cast<std::uint8_t>(t), 1);
    add(e);
  }
  {
    Emitter e(sink, context, tree_at + 4 * slice.first_cell);
    for (const OctKey& k : m.cell_key) e.le(k.tree, 4);
    add(e);
  }
  {
    Emitter e(sink, context, morton_at + 8 * slice.first_cell);
    for (const OctKey& k : m.cell_key) e.le(k.morton, 8);
    add(e);
  }
  {
    Emitter e(sink, context, level_at + slice.first_cell);
    for (const OctKey& k : m.cell_key) e.le(k.level, 1);
    add(e);
  }
  {
    Emitter e(sink, context, cell_zone_at + 4 * slice.first_cell);
    e.array(m.cell_zone.data(), cells);
    add(e);
  }
  for (std::size_t k = 0; k < meta_.fields.size(); ++k) {
    const MeshField& f = m.fields[k];
    const std::uint64_t first = meta_.fields[k].location == FieldLocation::Cell ? slice.first_cell : slice.first_node;
    Emitter e(sink, context, field_values_[k] + 8 * first * std::uint64_t(meta_.fields[k].components));
    e.array(f.values.data(), f.values.size());
    add(e);
  }
  return pieces;
}

void LmshLayout::write_frame(const std::vector<LmshPiece>& slice_pieces, LmshSink sink, void* context) const {
  std::vector<LmshPiece> pieces = slice_pieces;
  const auto& c = counts_;
  const auto emit = [&](std::uint64_t offset, const std::string& bytes, bool in_chunk) {
    if (bytes.empty()) return;
    sink(context, offset, bytes.data(), bytes.size());
    if (in_chunk) pieces.push_back(LmshPiece{offset, bytes.size(), crc32(bytes.data(), bytes.size())});
  };
  const auto le = [](std::uint64_t v, int n) {
    std::string s;
    for (int i = 0; i < n; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFFU));
    return s;
  };
  emit(0, std::string("LMSH", 4) + le(kLmshMajor, 2) + le(kLmshMinor, 2) + le(0, 4) + le(6, 4), false);
  for (const Chunk* chunk : {&node_, &face_, &cell_, &zone_, &fild_, &prov_})
    emit(chunk->header, std::string(chunk->id, 4) + le(chunk->size, 8), false);
  emit(node_.payload, le(c.nodes, 8), true);
  emit(face_.payload, le(c.faces, 8) + le(c.indices, 8), true);
  emit(face_.payload + 16 + 8 * c.faces, le(c.indices, 8), true);  // the last CSR offset
  emit(cell_.payload, le(c.cells, 8), true);
  {
    std::string z = le(meta_.zones.size(), 4);
    for (const MeshZone& zone : meta_.zones)
      z += le(static_cast<std::uint32_t>(zone.id), 4) + le(static_cast<std::uint8_t>(zone.kind), 1) +
           le(zone.name.size(), 2) + zone.name + le(zone.bc_type.size(), 2) + zone.bc_type;
    emit(zone_.payload, z, true);
  }
  emit(fild_.payload, le(meta_.fields.size(), 4), true);
  for (std::size_t k = 0; k < meta_.fields.size(); ++k) {
    const MeshField& f = meta_.fields[k];
    const std::uint64_t count = field_entities(f, c) * std::uint64_t(f.components);
    const std::string header = le(f.name.size(), 2) + f.name + le(static_cast<std::uint8_t>(f.location), 1) +
                               le(static_cast<std::uint8_t>(f.components), 1) + le(count, 8);
    emit(field_values_[k] - header.size(), header, true);
  }
  emit(prov_.payload, le(meta_.provenance.size(), 8) + meta_.provenance, true);

  // Each chunk's CRC from its pieces, which must tile its payload.
  std::sort(pieces.begin(), pieces.end(), [](const LmshPiece& a, const LmshPiece& b) { return a.offset < b.offset; });
  std::size_t next = 0;
  for (const Chunk* chunk : {&node_, &face_, &cell_, &zone_, &fild_, &prov_}) {
    std::uint64_t at = chunk->payload;
    std::uint32_t crc = crc32(nullptr, 0);
    while (next < pieces.size() && pieces[next].offset < chunk->payload + chunk->size) {
      const LmshPiece& p = pieces[next++];
      if (p.offset != at)
        throw InternalError("LmshLayout::write_frame: chunk " + std::string(chunk->id, 4) + " has a gap or an overlap at byte " +
                            std::to_string(at) + " (a levelmesh bug)");
      crc = crc32_combine(crc, p.crc, p.length);
      at += p.length;
    }
    if (at != chunk->payload + chunk->size)
      throw InternalError("LmshLayout::write_frame: chunk " + std::string(chunk->id, 4) + " is not filled (a levelmesh bug)");
    emit(chunk->payload + chunk->size, le(crc, 4), false);
  }
}

}  // namespace lm
