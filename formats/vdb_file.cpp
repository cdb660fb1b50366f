#include "formats/vdb_file.hpp"
#include "formats/vdb_validate.hpp"
#include "formats/vdb_version.hpp"

#include <openvdb/io/Stream.h>

#include <mutex>
#include <sstream>

#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"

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

SdfFile read_sdf_bytes(const std::string& bytes, const std::string& name) {
  initialize_openvdb();
  if (bytes.empty()) throw BadInputError(name + ": empty file; expected a .vdb distance field");
  // A VDB stream starts with the magic number 0x56444220 ("VDB "), little-endian.
  if (bytes.size() < 8 || static_cast<unsigned char>(bytes[0]) != 0x20 || bytes[1] != 'B' ||
      bytes[2] != 'D' || bytes[3] != 'V')
    throw BadInputError(name + ": not an OpenVDB file; give a .vdb written by stl2sdf or sdfedit");

  // OpenVDB trusts every length in the stream; walk the layout first so a damaged file
  // fails here, with a message, instead of inside OpenVDB's allocations.
  validate_vdb_stream(bytes, name);

  openvdb::GridPtrVecPtr grids;
  openvdb::MetaMap::Ptr meta;
  try {
    std::istringstream in(bytes, std::ios::binary);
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
    for (auto it = file.zone->tree().cbeginValueOn(); it; ++it) {
      if (!file.zones.find(*it))
        throw BadInputError(name + ": zone grid uses id " + std::to_string(*it) +
                            " that the zone table lacks; rewrite the file with levelmesh");
    }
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
