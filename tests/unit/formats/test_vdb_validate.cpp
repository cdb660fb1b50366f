// Tests of formats/vdb_validate.hpp: every layout OpenVDB writes for the grids levelmesh reads
// passes, every truncation and every damaged length is refused with a one-line message, and
// any single-byte change it lets through is one OpenVDB then reads.

#include <gtest/gtest.h>

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "formats/vdb_file.hpp"
#include "formats/vdb_validate.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

openvdb::FloatGrid::Ptr sphere(float radius, float voxel = 1.0f) {
  initialize_openvdb();
  auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
      radius, openvdb::Vec3f(20.5f, 19.0f, 22.0f) * voxel, voxel, 3.0f);
  grid->setName("surface");
  return grid;
}

// A small levelmesh file: a sphere's distance field and its zone grid.
std::string small_sdf_file() {
  SdfFile file;
  file.surface = sphere(3.0f);
  file.zone = openvdb::Int32Grid::create(-1);
  file.zone->setTransform(file.surface->transform().copy());
  file.zone->tree().topologyUnion(file.surface->tree());
  for (auto it = file.zone->tree().beginValueOn(); it; ++it) it.setValue(0);
  file.zones.add("wall", "wall");
  return write_sdf_bytes(file);
}

std::string stream_bytes(const openvdb::GridPtrVec& grids, std::uint32_t compression,
                         const openvdb::MetaMap& meta = openvdb::MetaMap()) {
  std::ostringstream out(std::ios::binary);
  openvdb::io::Stream stream(out);
  stream.setCompression(compression);
  stream.write(grids, meta);
  return out.str();
}

// What io::File writes: grid offsets in the descriptors and delayed-load metadata.
std::string file_bytes(const openvdb::GridPtrVec& grids) {
  const std::string path = testing::TempDir() + "/lm_vdb_validate.vdb";
  openvdb::io::File(path).write(grids);
  std::ifstream in(path, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  std::remove(path.c_str());
  return bytes.str();
}

// Reads BYTES as read_sdf_bytes() does: in order, without delayed loading.
bool openvdb_reads(const std::string& bytes) {
  try {
    std::istringstream in(bytes, std::ios::binary);
    openvdb::io::Stream stream(in, /*delayLoad=*/false);
    return stream.getGrids() != nullptr;
  } catch (const std::exception&) {
    return false;
  }
}

// The message of the BadInputError that validating BYTES throws ("" if it passes).
std::string rejection(const std::string& bytes) {
  try {
    validate_vdb_stream(bytes, "in.vdb");
  } catch (const BadInputError& e) {
    return e.what();
  }
  return "";
}

void put_u32(std::string& bytes, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) bytes[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}

// Byte just after the first grid's transform (where its topology starts).
std::size_t topology_start(const std::string& bytes) {
  const auto at = bytes.find("UniformScaleMap");
  EXPECT_NE(at, std::string::npos);
  return at + 15 + 5 * 24;
}

constexpr std::size_t kFileMetaCount = 8 + 4 + 8 + 1 + 36;  // after magic, versions, flag, UUID

TEST(VdbValidate, AcceptsLevelmeshFilesAndReadsThem) {
  const std::string bytes = small_sdf_file();
  EXPECT_EQ(rejection(bytes), "");
  const SdfFile file = read_sdf_bytes(bytes, "in.vdb");
  EXPECT_GT(file.surface->activeVoxelCount(), 0u);
  EXPECT_EQ(file.zone->activeVoxelCount(), file.surface->activeVoxelCount());
}

TEST(VdbValidate, AcceptsEveryCompressionWithAndWithoutHalfFloats) {
  using namespace openvdb::io;
  const std::uint32_t none = COMPRESS_NONE, zip = COMPRESS_ZIP, mask = COMPRESS_ACTIVE_MASK,
                      blosc = COMPRESS_BLOSC;
  for (std::uint32_t c : {none, zip, mask, zip | mask, blosc, blosc | mask}) {
    for (bool half : {false, true}) {
      for (auto cls : {openvdb::GRID_LEVEL_SET, openvdb::GRID_UNKNOWN}) {  // zip skips level sets
        auto grid = sphere(4.0f);
        grid->setGridClass(cls);
        grid->setSaveFloatAsHalf(half);
        auto ids = openvdb::Int32Grid::create(7);
        ids->setName("zone");
        ids->setSaveFloatAsHalf(half);
        ids->tree().topologyUnion(grid->tree());
        const std::string bytes = stream_bytes({grid, ids}, c);
        SCOPED_TRACE("compression " + std::to_string(c) + (half ? " half" : ""));
        EXPECT_EQ(rejection(bytes), "");
        EXPECT_TRUE(openvdb_reads(bytes));
      }
    }
  }
}

TEST(VdbValidate, AcceptsFilesWrittenWithOffsetsAndDelayedLoadMetadata) {
  auto grid = sphere(5.0f, 0.1f);
  const std::string bytes = file_bytes({grid});
  ASSERT_NE(bytes.find("__delayedload"), std::string::npos);
  EXPECT_EQ(rejection(bytes), "");
  // The offsets are checked against the layout.
  std::string moved = bytes;
  moved[bytes.find("Tree_float_5_4_3") + 16 + 4] ^= 1;
  EXPECT_NE(rejection(moved).find("grid offset"), std::string::npos) << rejection(moved);
}

TEST(VdbValidate, AcceptsInstancesActiveTilesEmptyGridsAndLinearTransforms) {
  auto grid = sphere(4.0f);
  grid->tree().fill(openvdb::CoordBBox(openvdb::Coord(256), openvdb::Coord(256 + 127)), 1.0f, true);
  grid->tree().fill(openvdb::CoordBBox(openvdb::Coord(-64), openvdb::Coord(-57)), 2.0f, true);
  grid->tree().fill(openvdb::CoordBBox(openvdb::Coord(8192), openvdb::Coord(8192 + 4095)), 3.0f,
                    false);
  auto instance = grid->copyGrid();  // shares the tree: written as an instance
  instance->setName("copy");
  auto empty = openvdb::FloatGrid::create(1.0f);
  empty->setName("empty");
  auto affine = sphere(3.0f);
  affine->setName("rotated");
  affine->transform().preRotate(0.3, openvdb::math::Y_AXIS);
  auto moved = sphere(3.0f);
  moved->setName("moved");
  moved->setTransform(openvdb::math::Transform::createLinearTransform(1.0));
  moved->transform().postTranslate(openvdb::Vec3d(1, 2, 3));
  auto stretched = sphere(3.0f);
  stretched->setName("stretched");
  stretched->transform().postScale(openvdb::Vec3d(1, 2, 3));
  const std::string bytes = stream_bytes({grid, instance, empty, affine, moved, stretched},
                                         openvdb::io::COMPRESS_BLOSC);
  ASSERT_NE(bytes.find("AffineMap"), std::string::npos);
  ASSERT_NE(bytes.find("ScaleTranslateMap"), std::string::npos);
  EXPECT_EQ(rejection(bytes), "");
  EXPECT_TRUE(openvdb_reads(bytes));
}

TEST(VdbValidate, RejectsEveryTruncation) {
  const std::string bytes = small_sdf_file();
  ASSERT_LT(bytes.size(), 200000u);
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    const std::string why = rejection(bytes.substr(0, n));
    ASSERT_NE(why, "") << "cut at " << n << " of " << bytes.size() << " passed";
    ASSERT_EQ(why.rfind("in.vdb: ", 0), 0u) << why;
    ASSERT_EQ(why.find('\n'), std::string::npos) << why;
  }
}

// Every single-byte change in the header, metadata, descriptor and transform is either refused
// or read by OpenVDB. In the tree (sampled) OpenVDB may still find a damaged compressed block
// the validator does not decode, but read_sdf_bytes then throws BadInputError, nothing else.
TEST(VdbValidate, SingleByteCorruptionsAreRefusedOrReadable) {
  const std::string bytes = small_sdf_file();
  const std::size_t head = topology_start(bytes);
  std::size_t accepted = 0, refused = 0;
  for (std::size_t at = 0; at < bytes.size(); at += (at < head ? 1 : 41)) {
    for (unsigned char x : {0x01, 0x10, 0x80, 0xff}) {
      std::string damaged = bytes;
      damaged[at] = static_cast<char>(static_cast<unsigned char>(damaged[at]) ^ x);
      const std::string why = rejection(damaged);
      if (!why.empty()) {
        ++refused;
        EXPECT_EQ(why.find('\n'), std::string::npos) << why;
        continue;
      }
      ++accepted;
      if (at < head) EXPECT_TRUE(openvdb_reads(damaged)) << "byte " << at << " ^ " << int(x);
      try {
        read_sdf_bytes(damaged, "in.vdb");
      } catch (const BadInputError&) {
      }
    }
  }
  EXPECT_GT(refused, 0u);
  EXPECT_GT(accepted, 0u);
}

// OpenVDB leaks a root child whose internal-node values fail to decompress (a fuzzer finding),
// so those blocks are decoded: any change to one is refused or reads cleanly.
TEST(VdbValidate, InternalNodeBlocksThatDoNotDecompressAreRefused) {
  const std::string bytes = stream_bytes({sphere(3.0f)}, openvdb::io::COMPRESS_BLOSC);
  // Buffer count, background, tile and child counts, child origin, two 4096-byte masks, flag.
  const std::size_t size_at = topology_start(bytes) + 4 + 4 + 8 + 12 + 8192 + 1;
  std::int64_t size = 0;
  for (int i = 7; i >= 0; --i) size = (size << 8) | static_cast<unsigned char>(bytes[size_at + i]);
  ASSERT_GT(size, 16);
  std::size_t undecodable = 0;
  for (std::size_t at = size_at + 8; at < size_at + 8 + std::size_t(size); ++at) {
    for (unsigned char x : {0x01, 0x80, 0xff}) {
      std::string damaged = bytes;
      damaged[at] = static_cast<char>(static_cast<unsigned char>(damaged[at]) ^ x);
      const std::string why = rejection(damaged);
      if (why.find("does not decompress") != std::string::npos) ++undecodable;
      if (why.empty()) EXPECT_TRUE(openvdb_reads(damaged)) << "byte " << at << " ^ " << int(x);
    }
  }
  EXPECT_GT(undecodable, 0u);
}

TEST(VdbValidate, RejectsLengthsAndCountsTheBytesDoNotHold) {
  const std::string bytes = stream_bytes({sphere(3.0f)}, openvdb::io::COMPRESS_BLOSC);
  std::string damaged = bytes;
  put_u32(damaged, kFileMetaCount, 0xffffffffu);  // file metadata count
  EXPECT_NE(rejection(damaged).find("file metadata: metadata count 4294967295"), std::string::npos)
      << rejection(damaged);

  damaged = bytes;
  put_u32(damaged, kFileMetaCount + 4, 0x7fffffffu);  // grid count (no file metadata)
  EXPECT_NE(rejection(damaged).find("grid count 2147483647"), std::string::npos)
      << rejection(damaged);

  damaged = bytes;
  put_u32(damaged, kFileMetaCount + 8, 0xfffffff0u);  // grid name length
  EXPECT_NE(rejection(damaged).find("truncated VDB: grid 0: grid name"), std::string::npos)
      << rejection(damaged);

  // The OpenVDB finding: a metadata string length of gigabytes.
  const std::size_t class_name = bytes.find("class");
  ASSERT_NE(class_name, std::string::npos);
  damaged = bytes;
  put_u32(damaged, class_name - 4, 0x7ffffff0u);
  EXPECT_NE(rejection(damaged).find("metadata name"), std::string::npos) << rejection(damaged);

  const std::size_t tree = topology_start(bytes);
  damaged = bytes;
  put_u32(damaged, tree + 8, 0x40000000u);  // root tile count
  EXPECT_NE(rejection(damaged).find("root says 1073741824 tiles"), std::string::npos)
      << rejection(damaged);
  damaged = bytes;
  put_u32(damaged, tree + 16 + 12 + 8192 + 1, 0x7fffffffu);  // first blosc block size
  EXPECT_NE(rejection(damaged).find("upper internal node values"), std::string::npos)
      << rejection(damaged);
}

// OpenVDB sizes stored values by the grid's "is_saved_as_half_float" metadata, not by the type
// suffix (a fuzzer finding: with the key renamed it read halves as floats and allocated 8 GB).
TEST(VdbValidate, RejectsHalfFloatMetadataThatDisagreesWithTheGridType) {
  auto grid = sphere(3.0f);
  grid->setSaveFloatAsHalf(true);
  const std::string bytes = stream_bytes({grid}, openvdb::io::COMPRESS_BLOSC);
  ASSERT_EQ(rejection(bytes), "");
  const std::size_t key = bytes.find("is_saved_as_half_float");
  ASSERT_NE(key, std::string::npos);
  std::string renamed = bytes;
  renamed[key + 20] = 'g';
  EXPECT_NE(rejection(renamed).find("disagree on half floats"), std::string::npos)
      << rejection(renamed);
  std::string cleared = bytes;
  cleared[key + 22 + 4 + 4 + 4] = 0;  // name, type length, "bool", size: the value byte
  EXPECT_NE(rejection(cleared).find("disagree on half floats"), std::string::npos)
      << rejection(cleared);
}

TEST(VdbValidate, RejectsWhatLevelmeshDoesNotRead) {
  auto doubles = openvdb::DoubleGrid::create(1.0);
  doubles->setName("density");
  EXPECT_NE(rejection(stream_bytes({doubles}, 0))
                .find("in.vdb: grid 'density' has type Tree_double_5_4_3; levelmesh reads float"),
            std::string::npos);

  auto frustum = sphere(3.0f);
  frustum->setTransform(openvdb::math::Transform::createFrustumTransform(
      openvdb::BBoxd(openvdb::Vec3d(0), openvdb::Vec3d(10)), 0.5, 2.0, 1.0));
  EXPECT_NE(rejection(stream_bytes({frustum}, 0)).find("frustum transform"), std::string::npos);

  std::string old = stream_bytes({sphere(3.0f)}, 0);
  put_u32(old, 8, 221);
  EXPECT_NE(rejection(old).find("VDB file format 221 is not one levelmesh reads"),
            std::string::npos);

  EXPECT_NE(rejection(stream_bytes({sphere(3.0f)}, 0) + "x").find("1 bytes follow the last grid"),
            std::string::npos);

  auto huge = openvdb::FloatGrid::create(1.0f);
  huge->tree().fill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(8191)), 0.0f, true);
  EXPECT_NE(rejection(stream_bytes({huge}, 0)).find("more than 2^31 voxels"), std::string::npos);
}

TEST(VdbValidate, ReadSdfBytesRefusesDamageWithTheValidatorsMessage) {
  std::string bytes = small_sdf_file();
  put_u32(bytes, kFileMetaCount + 4, 0x7ffffff0u);  // first file metadata name length
  try {
    read_sdf_bytes(bytes, "part.vdb");
    FAIL() << "read a damaged file";
  } catch (const BadInputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("part.vdb: truncated VDB: file metadata: metadata name",
                                          0),
              0u)
        << e.what();
  }
}

TEST(VdbValidate, ReadSdfBytesRefusesADegenerateTransform) {
  // An origin so far out that a voxel is lost in the doubles (the fuzzer's
  // find: OpenVDB read it, then threw in the first copy of the transform).
  // OpenVDB will not write such a map, so the stored offset is overwritten.
  SdfFile file;
  file.surface = sphere(3.0f);
  file.surface->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  file.surface->transform().postTranslate(openvdb::Vec3d(1234.5678, 2, 3));
  file.zone = openvdb::Int32Grid::create(-1);
  file.zone->setTransform(file.surface->transform().copy());
  file.zone->tree().topologyUnion(file.surface->tree());
  for (auto it = file.zone->tree().beginValueOn(); it; ++it) it.setValue(0);
  file.zones.add("wall", "wall");
  const std::string good = write_sdf_bytes(file);
  EXPECT_NO_THROW(read_sdf_bytes(good, "near.vdb"));
  const double mark = 1234.5678, far = 2.5e173;
  const std::string mark_bytes(reinterpret_cast<const char*>(&mark), sizeof mark);
  std::string bytes = good;
  std::size_t replaced = 0;
  for (std::size_t at = bytes.find(mark_bytes); at != std::string::npos; at = bytes.find(mark_bytes, at + 8), ++replaced)
    bytes.replace(at, 8, reinterpret_cast<const char*>(&far), 8);
  ASSERT_GT(replaced, 0u);
  try {
    read_sdf_bytes(bytes, "far.vdb");
    FAIL() << "read a field whose origin is 1e173 voxels away";
  } catch (const BadInputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("far.vdb: grid 'surface' has a degenerate transform", 0), 0u) << e.what();
  }
}

}  // namespace
}  // namespace lm
