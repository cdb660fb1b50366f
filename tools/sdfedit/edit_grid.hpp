// edit_grid.hpp — sdfedit's engine: CSG with virtual tools, offset, smoothing and
// rebuilding on a levelmesh distance field, zones included.
//
// HEAVY HEADER (OpenVDB): include only from library translation units.
//
// CSG is voxel-wise (the paper, section II): union min(φ, φ_tool), subtraction
// max(φ, −φ_tool), intersection max(φ, φ_tool), where the tool's term wins the
// voxel takes the tool's zone. Work is confined to the 8³ blocks the tool's band
// reaches, so its cost follows the tool's size, not the grid's. min/max of two
// distance fields is exact on one side of the new surface and too small near its
// creases on the other, so every edit ends by re-distancing the blocks it changed:
// the exact distance to the new zero isosurface (marching cubes, then stl2sdf's
// scan conversion), keeping the CSG's sign. Afterwards the band holds exactly the
// voxels within its width of the new surface, with |∇φ| = 1.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "formats/vdb_file.hpp"
#include "tools/sdfedit/operations.hpp"

namespace lm {

struct EditStats {
  std::uint64_t copies = 0;               // tool copies (pattern), 1 without
  std::uint64_t blocks_changed = 0;       // 8³ blocks whose voxels were recomputed
  std::uint64_t voxels_redistanced = 0;   // band voxels given their exact distance
  std::uint64_t triangles = 0;            // of the local isosurface used for that
  bool missed = false;                    // the tool does not reach the field: nothing done
  double seconds = 0;
};

// Applies OP to FILE in place. TOOL_ZONE is the zone-table id the tool's surface
// takes (CSG only). Stl and vdb tools are read from their paths (recorded in
// PROVENANCE). Throws BadInputError for unreadable tool files or a field whose
// transform is not a plain voxel scale, UsageError for an offset or tool that does
// not fit the band.
EditStats apply_edit(SdfFile& file, const EditOperation& op, std::int32_t tool_zone,
                     Provenance& provenance);

// Block-level primitives for engines that rebuild a field block by block (sdfedit's
// CSG, ffd). A block is one 8³ leaf of the trees, named by its origin (multiples
// of 8); voxel I of a block is at origin + (I >> 6, (I >> 3) & 7, I & 7).
constexpr int kBlockEdge = 8;
constexpr int kBlockVoxels = kBlockEdge * kBlockEdge * kBlockEdge;
// The block holding voxel C, and voxel I of the block at ORIGIN.
inline openvdb::Coord block_of(const openvdb::Coord& c) {
  return openvdb::Coord(c.x() & ~(kBlockEdge - 1), c.y() & ~(kBlockEdge - 1), c.z() & ~(kBlockEdge - 1));
}
inline openvdb::Coord voxel_in_block(const openvdb::Coord& origin, int i) {
  return origin.offsetBy(i >> 6, (i >> 3) & 7, i & 7);  // the leaf's offset order
}
struct BlockValues {
  openvdb::Coord origin;
  float value[kBlockVoxels];         // φ; inactive voxels are set to ±background by sign
  std::int32_t zone[kBlockVoxels];   // zone id of active voxels
  bool active[kBlockVoxels];         // |φ| < background
};
// A set of blocks, stored as one voxel per block in a coarse mask tree, so that
// growing it by rings of neighbours is OpenVDB's topology dilation rather than 27 to
// hundreds of hash-set insertions per block.
class BlockMask {
 public:
  void insert(const openvdb::Coord& block_origin) { tree_.setValueOn(key(block_origin)); }
  bool contains(const openvdb::Coord& block_origin) const { return tree_.isValueOn(key(block_origin)); }
  // Adds every block within RINGS blocks (faces, edges and corners: a cube).
  void dilate(int rings);
  // The blocks' origins, sorted.
  std::vector<openvdb::Coord> blocks() const;
  const openvdb::MaskTree& tree() const { return tree_; }
  static openvdb::Coord key(const openvdb::Coord& block_origin) {
    return openvdb::Coord(block_origin.x() >> 3, block_origin.y() >> 3, block_origin.z() >> 3);
  }

 private:
  openvdb::MaskTree tree_;
};

// Writes BLOCK into FILE's grids: a tile when no voxel is active and all share a
// sign (interiors stay sparse), else a leaf. Not thread-safe.
void write_block(SdfFile& file, const BlockValues& block);
// Makes the block at ORIGIN a tile, inside (−background) or outside.
void write_block_tile(SdfFile& file, const openvdb::Coord& origin, bool inside);
// Re-distances the voxels of BLOCKS (sorted origins): φ = ±(exact distance to the
// zero isosurface of the field around them) − SHIFT, keeping φ's sign, computed out
// to REACH voxels (the band, plus |SHIFT| for an offset). Each active voxel takes the
// zone of its closest isosurface triangle. Returns the voxels left active; adds the
// isosurface triangles used to *TRIANGLES when given.
std::uint64_t redistance_blocks(SdfFile& file, const std::vector<openvdb::Coord>& blocks, double reach,
                                float shift, std::uint64_t* triangles = nullptr);
// Ends an edit: the zone grid trimmed to the band's topology, both trees pruned.
void finish_edit(SdfFile& file);
// Every block with band voxels, grown by RINGS blocks on each side, sorted.
std::vector<openvdb::Coord> band_blocks(const openvdb::FloatGrid& grid, int rings);
// Throws BadInputError unless FILE's voxel (i,j,k) is centred at (i,j,k) * voxel.
void check_plain_transform(const SdfFile& file);

// Mean of | |∇φ| − 1 | over the band's voxels whose six neighbours are in the band
// too (central differences), for tests and reports.
double mean_eikonal_error(const openvdb::FloatGrid& surface);

}  // namespace lm
