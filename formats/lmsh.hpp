// lmsh.hpp — levelmesh's own binary mesh format, LMSH (spec: formats/LMSH.md).
//
// An LMSH file holds one unstructured polyhedral mesh in face-based form (the
// form FLUENT and OpenFOAM use): nodes, faces (CSR node lists with owner and
// neighbour cells), cells (type, octree key, cell zone), a zone table, cell and
// node fields, and the provenance JSON of the tool that wrote it.
//
// Every problem with a file is one lm::BadInputError line "NAME: ..." saying
// what is wrong and how to fix it; a writer given an invalid Mesh throws
// lm::InternalError (a bug in levelmesh). Reader and writer check the same
// invariants, those of mesh_problem().
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "libcommon/morton.hpp"
#include "libcommon/provenance.hpp"

namespace lm {

// What a cell is; stored as one byte. Only these values are valid.
enum class CellType : std::uint8_t { Hex = 1, Prism = 2, Pyramid = 3, Tet = 4, Polyhedron = 5 };

// What a zone groups: boundary faces, interior faces, or cells.
enum class ZoneKind : std::uint8_t { Boundary = 1, Interior = 2, Cell = 3 };

// Where a field's values live: one tuple per cell, or one per node.
enum class FieldLocation : std::uint8_t { Cell = 1, Node = 2 };

// One zone of the zone table. Invariants (mesh_problem()): ids unique, names
// unique and is_safe_zone_name(); a Boundary or Interior zone's bc_type is one
// of fluent_bc_types() (a Boundary zone's is not "interior"); a Cell zone's is
// "fluid" or "solid". Name and bc_type are at most 65535 bytes.
struct MeshZone {
  std::int32_t id = 0;                   // what face_zone / cell_zone refer to
  ZoneKind kind = ZoneKind::Boundary;    // which entities may use the zone
  std::string name;                      // [A-Za-z0-9_.:-]+
  std::string bc_type;                   // FLUENT type ("wall", "interior", "fluid", ...)
};

// One field. Invariants: name unique among fields and is_safe_zone_name();
// 1 <= components <= 9; values.size() == entities * components, entities being
// cell_count() or nodes.size(). Values are stored entity-major (tuple after
// tuple) and may be any double, NaN and infinities included.
struct MeshField {
  std::string name;                               // e.g. "level", "phi"
  FieldLocation location = FieldLocation::Cell;   // cells or nodes
  int components = 1;                             // 1 scalar, 3 vector, 9 tensor
  std::vector<double> values;                     // entity-major tuples
};

// Octree level of a cell that has no octree key (tree and morton are then 0).
constexpr std::uint8_t kNoLevel = 255;

// The format version this code writes; it reads every 1.x.
constexpr std::uint16_t kLmshMajor = 1, kLmshMinor = 0;

// "LMSH 1.0 (reads every 1.x)": for the tools' --version.
std::string lmsh_version_text();

// A face-based mesh. Invariants (mesh_problem() states them, reader and writer
// enforce them): node coordinates finite; face_offsets starts at 0, never
// decreases, ends at face_nodes.size(), and gives every face >= 3 nodes; node
// ids < nodes.size(); face_owner, face_neighbour, face_zone have face_count()
// entries; owner in [0, cell_count()), neighbour -1 or in [0, cell_count()) and
// != owner; a face's zone is a Boundary or Interior zone, a boundary face's
// (neighbour -1) a Boundary zone; cell_key and cell_zone have cell_count()
// entries; cell types are CellType values; a key is valid for libcommon/morton.hpp
// or has level kNoLevel with tree = morton = 0; a cell zone is -1 or a Cell zone.
struct Mesh {
  std::vector<std::array<double, 3>> nodes;   // xyz per node
  std::vector<std::uint64_t> face_offsets{0};  // CSR: face f's nodes are face_nodes[face_offsets[f] .. face_offsets[f+1])
  std::vector<std::uint32_t> face_nodes;       // right-hand normal of each face points from owner to neighbour (out of the domain for boundary faces)
  std::vector<std::int64_t> face_owner, face_neighbour;  // neighbour -1: boundary face
  std::vector<std::int32_t> face_zone;         // zone id per face
  std::vector<CellType> cell_type;             // one per cell; defines cell_count()
  std::vector<OctKey> cell_key;                // level 255 (kNoLevel) when the cell has no octree key
  std::vector<std::int32_t> cell_zone;         // cell zone id, -1 none
  std::vector<MeshZone> zones;                 // the zone table
  std::vector<MeshField> fields;               // cell and node fields
  std::string provenance;                      // JSON text (libcommon/provenance.hpp), stored as is

  // Number of faces: face_offsets.size() - 1 (0 when face_offsets is empty).
  std::size_t face_count() const;
  // Number of cells: cell_type.size().
  std::size_t cell_count() const;
  // Appends one face (convenience; checks nothing, mesh_problem() does).
  void add_face(std::initializer_list<std::uint32_t> nodes, std::int64_t owner,
                std::int64_t neighbour, std::int32_t zone);
};

// Reads an LMSH file from its BYTES; NAME names it in messages. Throws
// BadInputError "NAME: ..." (one line, says what to fix) for anything wrong:
// bad magic, newer major, nonzero flags, truncation (with the chunk name and
// offset), checksum mismatch (naming the chunk), sizes that do not fit the file
// (checked before allocating: never allocates more than the bytes present
// justify), a missing required or duplicated chunk, bytes after the last chunk,
// and every violation of mesh_problem(). Chunks it does not know are skipped;
// a newer minor version is read.
Mesh read_lmsh_bytes(std::string_view bytes, const std::string& name);

// Reads the LMSH file PATH ("-": stdin); the same checks and messages as
// read_lmsh_bytes. A regular file is streamed: its arrays are read straight
// into the mesh, so reading takes the mesh's memory and not twice that
// (the 1.3 GB mesh of 6M cells: 1.3 GB, not 2.6), and its SHA-256 is taken
// on a second thread meanwhile. A file that changes size while it is read is
// refused (BadInputError). Other inputs are read whole first.
Mesh read_lmsh(const std::string& path);
// The same, recording PATH and its bytes' digest as an input of PROVENANCE
// (what every tool that reads a mesh does before it writes anything).
Mesh read_lmsh(const std::string& path, Provenance& provenance);

// True when PATH is a regular file that starts with the LMSH magic (so that
// a reader of several formats can stream it with read_lmsh). False for stdin
// and pipes, whose first bytes cannot be looked at without consuming them.
bool is_lmsh_file(const std::string& path);

// Serialises MESH as LMSH 1.0. Throws InternalError (a levelmesh bug) when
// mesh_problem(MESH) is not empty. Equal meshes give identical bytes.
std::string write_lmsh_bytes(const Mesh& mesh);

// Writes write_lmsh_bytes(MESH) to OUT; ResourceError when the stream fails.
void write_lmsh(const Mesh& mesh, std::ostream& out);

// Writes MESH to PATH atomically via AtomicOutput ("-": stdout).
void write_lmsh(const Mesh& mesh, const std::string& path);

// ---- Writing one file from slices (MPI ranks) ----------------------------
//
// A mesh split into contiguous slices in global order (nodes, faces with their
// node-list entries, cells) can be written slice by slice, each at its own
// offsets of one file, with the same bytes write_lmsh() gives for the whole.
// Every rank builds the same LmshLayout from the global counts and the shared
// metadata; each writes its slice and returns the CRC-32 of each piece it
// wrote; one rank joins all pieces' CRCs (crc32_combine) and writes the frame:
// the file header, the chunk headers, the counts, ZONE, the field headers,
// PROV and the checksums.

struct LmshCounts {
  std::uint64_t nodes = 0, faces = 0, indices = 0, cells = 0;
};

// One slice: PART holds this slice's nodes, faces (face_offsets from 0 over
// its own face_nodes; node ids, owners and neighbours global), cells, and the
// values of every field for its nodes or cells (fields in the metadata's
// order); FIRST_* say where it starts in the whole.
struct LmshSlice {
  const Mesh* part = nullptr;
  std::uint64_t first_node = 0, first_face = 0, first_index = 0, first_cell = 0;
};

// Where a run of bytes went and its CRC-32.
struct LmshPiece {
  std::uint64_t offset = 0, length = 0;
  std::uint32_t crc = 0;
};

// Receives bytes for the file at OFFSET (pwrite, MPI_File_write_at, a buffer).
using LmshSink = void (*)(void* context, std::uint64_t offset, const char* data, std::size_t size);

class LmshLayout {
 public:
  // METADATA gives the zones, the fields' names, locations and components
  // (not their values) and the provenance.
  LmshLayout(const LmshCounts& counts, const Mesh& metadata);
  std::uint64_t file_size() const { return size_; }
  // Writes SLICE's bytes through SINK; returns its pieces. Throws InternalError
  // when the slice does not fit the counts.
  std::vector<LmshPiece> write_slice(const LmshSlice& slice, LmshSink sink, void* context) const;
  // Writes everything else, given the pieces of all slices (any order).
  // Throws InternalError unless the pieces and the frame tile every chunk.
  void write_frame(const std::vector<LmshPiece>& slice_pieces, LmshSink sink, void* context) const;

 private:
  struct Chunk {
    char id[4];
    std::uint64_t header = 0;  // offset of the FourCC
    std::uint64_t payload = 0, size = 0;
  };
  LmshCounts counts_;
  const Mesh& meta_;
  Chunk node_, face_, cell_, zone_, fild_, prov_;
  std::uint64_t size_ = 0;
  std::vector<std::uint64_t> field_values_;  // offset of each field's values
};

// Shared validation (used by reader and writer): an empty string when MESH
// keeps every invariant above, else the one-line reason for the first broken one.
std::string mesh_problem(const Mesh& mesh);

}  // namespace lm
