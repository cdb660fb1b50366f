#include "formats/vdb_file.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "formats/vdb_validate.hpp"
#include "formats/vdb_version.hpp"

#include <openvdb/io/Stream.h>

#include <mutex>
#include <sstream>

#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/numbers.hpp"

namespace lm {

void initialize_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

std::string vdb_version_text() {
  return std::string("OpenVDB ") + openvdb::getLibraryVersionString() + " (file format " +
         std::to_string(openvdb::OPENVDB_FILE_VERSION) + "), " + kSdfFormat;
}

SdfFile read_sdf(const std::string& path) {
  return read_sdf_bytes(read_input_bytes(path), display_name(path));
}

namespace {

// A read-only stream over bytes already in memory: OpenVDB reads a 70 MB field
// without the copy an istringstream would make.
class ByteStreamBuf : public std::streambuf {
 public:
  explicit ByteStreamBuf(const std::string& bytes) {
    char* begin = const_cast<char*>(bytes.data());  // never written through: get area only
    setg(begin, begin, begin + bytes.size());
  }

 protected:
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
    if (!(which & std::ios_base::in)) return pos_type(off_type(-1));
    const off_type base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? gptr() - eback()
                                                                                     : egptr() - eback();
    const off_type target = base + off;
    if (target < 0 || target > egptr() - eback()) return pos_type(off_type(-1));
    setg(eback(), eback() + target, egptr());
    return pos_type(target);
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode which) override {
    return seekoff(off_type(pos), std::ios_base::beg, which);
  }
};

}  // namespace

bool looks_like_vdb(const std::string& bytes) {
  return bytes.size() >= 4 && bytes.compare(0, 4, std::string("\x20\x42\x44\x56", 4)) == 0;
}

SdfFile read_sdf_bytes(const std::string& bytes, const std::string& name) {
  initialize_openvdb();
  if (bytes.empty()) throw BadInputError(name + ": empty file; expected a .vdb distance field");
  if (bytes.size() < 8 || !looks_like_vdb(bytes))
    throw BadInputError(name + ": not an OpenVDB file; give a .vdb written by stl2sdf or sdfedit");

  // OpenVDB trusts every length in the stream; walk the layout first so a damaged file
  // fails here, with a message, instead of inside OpenVDB's allocations.
  validate_vdb_stream(bytes, name);

  openvdb::GridPtrVecPtr grids;
  openvdb::MetaMap::Ptr meta;
  try {
    ByteStreamBuf buffer(bytes);
    std::istream in(&buffer);
    // delayLoad=false: read the stream in order, as validated. The delayed path copies the
    // bytes to a temporary file, seeks by the stored offsets and loads leaves lazily, each
    // a place where a damaged file would fail later, or not at all.
    openvdb::io::Stream stream(in, /*delayLoad=*/false);
    grids = stream.getGrids();
    meta = stream.getMetadata();
  } catch (const std::exception& e) {
    throw BadInputError(name + ": unreadable VDB (" + std::string(e.what()) +
                        "); the file is truncated or corrupt");
  }

  SdfFile file;
  for (const auto& g : *grids) {
    if (g->getName() == "surface") file.surface = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
    if (g->getName() == "zone") {
      file.zone = openvdb::gridPtrCast<openvdb::Int32Grid>(g);
      if (!file.zone)
        throw BadInputError(name + ": grid 'zone' is not an Int32 grid; rewrite the file with stl2sdf");
    }
  }
  if (!file.surface)
    throw BadInputError(name + ": no float grid named 'surface'; a levelmesh .vdb holds the distance "
                        "field as 'surface' (make one with stl2sdf)");
  if (file.surface->getGridClass() != openvdb::GRID_LEVEL_SET)
    throw BadInputError(name + ": grid 'surface' is not a level set; make the field with stl2sdf");
  // The index-to-world map must be one a grid can work with: linear, with a
  // finite positive voxel, and an offset small enough that world coordinates
  // still resolve a voxel in doubles (|offset| < 1e15 voxels). A damaged map
  // passes OpenVDB's reader and throws later, deep inside the first copy of it.
  {
    const openvdb::math::MapBase& map = *file.surface->transform().baseMap();
    const openvdb::Vec3d voxel = map.voxelSize();
    const openvdb::Vec3d offset = map.applyMap(openvdb::Vec3d(0, 0, 0));
    bool usable = map.isLinear() && std::isfinite(map.determinant()) && map.determinant() != 0;
    for (int i = 0; i < 3; ++i)
      usable = usable && std::isfinite(voxel[i]) && voxel[i] > 0 && std::isfinite(offset[i]) &&
               std::fabs(offset[i]) < 1e15 * voxel[i];
    if (!usable)
      throw BadInputError(name + ": grid 'surface' has a degenerate transform (voxel size " +
                          shown_point({voxel[0], voxel[1], voxel[2]}) + ", origin " +
                          shown_point({offset[0], offset[1], offset[2]}) +
                          "); the file is corrupt: make the field again with stl2sdf");
  }
  if (!file.surface->hasUniformVoxels())
    throw BadInputError(name + ": grid 'surface' has non-uniform voxels; resample it to cubic voxels");

  if (const auto z = (*meta)["levelmesh:zones"]) {
    file.zones = ZoneTable::from_json(z->str(), name);
  }
  if (const auto p = (*meta)["levelmesh:provenance"]) {
    file.provenance = Provenance::from_json(p->str());
  }
  if (!file.zone) {
    // A level set from elsewhere: one zone owns the whole surface.
    file.zone = openvdb::Int32Grid::create(-1);
    file.zone->setName("zone");
    file.zone->setTransform(file.surface->transform().copy());
    file.zone->tree().topologyUnion(file.surface->tree());
    for (auto it = file.zone->tree().beginValueOn(); it; ++it) it.setValue(0);
    if (file.zones.empty()) file.zones.add("wall", "wall");
  } else {
    // Every id in the zone grid must be in the table (leaves in parallel: a 1024³
    // field holds millions of band voxels).
    std::int32_t max_id = -1;
    for (const auto& z : file.zones.zones()) max_id = std::max(max_id, z.id);
    std::vector<char> known(static_cast<std::size_t>(max_id + 1), 0);
    for (const auto& z : file.zones.zones())
      if (z.id >= 0) known[static_cast<std::size_t>(z.id)] = 1;
    std::vector<const openvdb::Int32Tree::LeafNodeType*> leaves;
    for (auto leaf = file.zone->tree().cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
    std::atomic<std::int64_t> unknown{std::numeric_limits<std::int64_t>::max()};
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 64), [&](const auto& r) {
      for (std::size_t l = r.begin(); l != r.end(); ++l)
        for (auto it = leaves[l]->cbeginValueOn(); it; ++it)
          if (*it < 0 || *it > max_id || !known[static_cast<std::size_t>(*it)]) {
            std::int64_t seen = unknown.load();
            while (*it < seen && !unknown.compare_exchange_weak(seen, *it)) {}
          }
    });
    // Tiles carry ids too (a field from elsewhere may hold active tiles).
    auto tiles = file.zone->tree().cbeginValueOn();
    tiles.setMaxDepth(file.zone->tree().treeDepth() - 2);  // above the leaves, checked already
    for (; tiles; ++tiles)
      if (!file.zones.find(*tiles)) unknown = std::min<std::int64_t>(unknown.load(), *tiles);
    if (unknown.load() != std::numeric_limits<std::int64_t>::max())
      throw BadInputError(name + ": zone grid uses id " + std::to_string(unknown.load()) +
                          " that the zone table lacks; rewrite the file with levelmesh");
  }
  return file;
}

void write_sdf(const SdfFile& file, std::ostream& out) {
  initialize_openvdb();
  if (!file.surface || !file.zone) throw InternalError("write_sdf: the surface or zone grid is missing");
  file.surface->setName("surface");
  file.zone->setName("zone");
  file.surface->setGridClass(openvdb::GRID_LEVEL_SET);
  openvdb::GridPtrVec grids{file.surface, file.zone};
  openvdb::MetaMap meta;
  meta.insertMeta("levelmesh:format", openvdb::StringMetadata(kSdfFormat));
  meta.insertMeta("levelmesh:zones", openvdb::StringMetadata(file.zones.to_json()));
  meta.insertMeta("levelmesh:provenance", openvdb::StringMetadata(file.provenance.to_json()));
  openvdb::io::Stream stream(out);
  stream.setCompression(openvdb::io::COMPRESS_ACTIVE_MASK | openvdb::io::COMPRESS_BLOSC);
  stream.write(grids, meta);
}

std::string write_sdf_bytes(const SdfFile& file) {
  std::ostringstream out(std::ios::binary);
  write_sdf(file, out);
  return out.str();
}

void write_sdf(const SdfFile& file, const std::string& path) {
  AtomicOutput out(path, true);
  write_sdf(file, out.stream());
  out.commit();
}

}  // namespace lm
