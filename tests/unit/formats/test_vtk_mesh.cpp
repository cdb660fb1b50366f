// Tests of formats/vtk_mesh.hpp: a two-hex mesh written with write_vtu and read
// back with VTK's own reader (what ParaView uses), judged geometrically: each
// cell's volume from the read-back face streams is 1, which holds only when
// every face loop points out of its cell. Then names, empty cells, and failures.

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>
#include <vtkCellData.h>
#include <vtkCellType.h>
#include <vtkDataArray.h>
#include <vtkIdList.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkUnstructuredGrid.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>
#include <vtkXMLUnstructuredGridReader.h>

#include <array>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "formats/lmsh.hpp"
#include "formats/vtk_mesh.hpp"
#include "libcommon/errors.hpp"

namespace lm {
namespace {

namespace fs = std::filesystem;

// A fresh folder per test, removed at the end, so tests never see each other's files.
struct Scratch {
  fs::path dir;
  explicit Scratch(const std::string& name)
      : dir(fs::temp_directory_path() / ("lm_vtk_mesh_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Scratch() { fs::remove_all(dir); }
  std::string file(const std::string& name) const { return (dir / name).string(); }
  std::size_t entries() const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir), fs::directory_iterator()));
  }
};

// Two unit cubes, cell 0 = [0,1]^3 and cell 1 = [1,2]x[0,1]^2, sharing the face
// x = 1: 12 nodes, 11 faces. SHARED_OWNER picks which cell owns the shared face
// (its loop then points into the other cell), so both tests together reverse a
// loop once for each cell. Cell 0 has level 1 and cell zone 4; cell 1 has no
// octree key and no zone. "phi" is a cell field, "height" a node field.
Mesh two_cubes(int shared_owner) {
  Mesh m;
  const auto n = [](std::uint32_t i, std::uint32_t j, std::uint32_t k) { return i + 3 * j + 6 * k; };
  for (std::uint32_t k = 0; k < 2; ++k)
    for (std::uint32_t j = 0; j < 2; ++j)
      for (std::uint32_t i = 0; i < 3; ++i) m.nodes.push_back({double(i), double(j), double(k)});
  // The shared face x = 1, right-handed along +x (from cell 0 into cell 1) or -x.
  if (shared_owner == 0) m.add_face({n(1, 0, 0), n(1, 1, 0), n(1, 1, 1), n(1, 0, 1)}, 0, 1, 3);
  else m.add_face({n(1, 0, 0), n(1, 0, 1), n(1, 1, 1), n(1, 1, 0)}, 1, 0, 3);
  m.add_face({n(0, 0, 0), n(0, 0, 1), n(0, 1, 1), n(0, 1, 0)}, 0, -1, 1);  // x = 0, -x
  m.add_face({n(2, 0, 0), n(2, 1, 0), n(2, 1, 1), n(2, 0, 1)}, 1, -1, 2);  // x = 2, +x
  for (std::uint32_t c = 0; c < 2; ++c) {
    m.add_face({n(c, 0, 0), n(c + 1, 0, 0), n(c + 1, 0, 1), n(c, 0, 1)}, c, -1, 2);  // y = 0, -y
    m.add_face({n(c, 1, 0), n(c, 1, 1), n(c + 1, 1, 1), n(c + 1, 1, 0)}, c, -1, 2);  // y = 1, +y
    m.add_face({n(c, 0, 0), n(c, 1, 0), n(c + 1, 1, 0), n(c + 1, 0, 0)}, c, -1, 2);  // z = 0, -z
    m.add_face({n(c, 0, 1), n(c + 1, 0, 1), n(c + 1, 1, 1), n(c, 1, 1)}, c, -1, 2);  // z = 1, +z
  }
  m.cell_type = {CellType::Hex, CellType::Hex};
  m.cell_key = {OctKey{0, 0, 1}, OctKey{0, 0, kNoLevel}};
  m.cell_zone = {4, -1};
  m.zones = {{1, ZoneKind::Boundary, "inlet", "velocity-inlet"},
             {2, ZoneKind::Boundary, "walls", "wall"},
             {3, ZoneKind::Interior, "interior", "interior"},
             {4, ZoneKind::Cell, "fluid", "fluid"}};
  MeshField phi{"phi", FieldLocation::Cell, 1, {-0.25, 0.75}};
  MeshField height{"height", FieldLocation::Node, 1, {}};
  for (const auto& p : m.nodes) height.values.push_back(10 * p[2] + p[0]);
  m.fields = {phi, height};
  return m;
}

vtkSmartPointer<vtkUnstructuredGrid> read_vtu(const std::string& path) {
  vtkNew<vtkXMLUnstructuredGridReader> reader;
  reader->SetFileName(path.c_str());
  reader->Update();
  EXPECT_EQ(reader->GetErrorCode(), 0UL) << path;
  return reader->GetOutput();
}

// Volume of polyhedron CELL by the divergence theorem: the sum over its faces,
// fanned into triangles (a, b, c) from their first node, of a . (b x c) / 6.
// Negative or wrong when a face loop points into the cell.
double polyhedron_volume(vtkUnstructuredGrid* grid, vtkIdType cell) {
  vtkIdType nfaces = 0;
  const vtkIdType* s = nullptr;
  grid->GetFaceStream(cell, nfaces, s);
  const auto point = [grid](vtkIdType id) {
    std::array<double, 3> p{};
    grid->GetPoint(id, p.data());
    return p;
  };
  double six_volume = 0;
  for (vtkIdType f = 0; f < nfaces; ++f) {
    const vtkIdType n = *s++;
    const std::array<double, 3> a = point(s[0]);
    for (vtkIdType k = 1; k + 1 < n; ++k) {
      const std::array<double, 3> b = point(s[k]), c = point(s[k + 1]);
      six_volume += a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) +
                    a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    s += n;
  }
  return six_volume / 6;
}

std::set<std::string> array_names(vtkFieldData* data) {
  std::set<std::string> names;
  for (int i = 0; i < data->GetNumberOfArrays(); ++i) names.insert(data->GetArrayName(i));
  return names;
}

void check_round_trip(int shared_owner) {
  Scratch scratch("round_trip_" + std::to_string(shared_owner));
  const Mesh mesh = two_cubes(shared_owner);
  const std::string path = scratch.file("two_cubes.vtu");
  write_vtu(mesh, path);
  EXPECT_EQ(scratch.entries(), 1U) << "only the grid, no temporary left";

  const vtkSmartPointer<vtkUnstructuredGrid> grid = read_vtu(path);
  ASSERT_EQ(grid->GetNumberOfCells(), 2);
  ASSERT_EQ(grid->GetNumberOfPoints(), 12);
  for (vtkIdType i = 0; i < 12; ++i) {
    double p[3];
    grid->GetPoint(i, p);
    EXPECT_EQ(p[0], mesh.nodes[i][0]);
    EXPECT_EQ(p[1], mesh.nodes[i][1]);
    EXPECT_EQ(p[2], mesh.nodes[i][2]);
  }
  for (vtkIdType c = 0; c < 2; ++c) {
    SCOPED_TRACE("cell " + std::to_string(c));
    EXPECT_EQ(grid->GetCellType(c), VTK_POLYHEDRON);
    vtkIdType nfaces = 0;
    const vtkIdType* stream = nullptr;
    grid->GetFaceStream(c, nfaces, stream);
    EXPECT_EQ(nfaces, 6);
    EXPECT_NEAR(polyhedron_volume(grid, c), 1.0, 1e-12);
    vtkNew<vtkIdList> points;
    grid->GetCellPoints(c, points);
    std::set<vtkIdType> distinct;
    for (vtkIdType i = 0; i < points->GetNumberOfIds(); ++i) distinct.insert(points->GetId(i));
    EXPECT_EQ(points->GetNumberOfIds(), 8);
    EXPECT_EQ(distinct.size(), 8U);
  }

  vtkCellData* cd = grid->GetCellData();
  EXPECT_EQ(array_names(cd), (std::set<std::string>{"cell_id", "level", "zone", "phi"}));
  vtkDataArray* id = cd->GetArray("cell_id");
  vtkDataArray* level = cd->GetArray("level");
  vtkDataArray* zone = cd->GetArray("zone");
  vtkDataArray* phi = cd->GetArray("phi");
  ASSERT_TRUE(id && level && zone && phi);
  EXPECT_EQ(id->GetDataTypeSize(), 8);
  EXPECT_NE(id->GetDataType(), VTK_DOUBLE);
  EXPECT_EQ(level->GetDataType(), VTK_INT);
  EXPECT_EQ(zone->GetDataType(), VTK_INT);
  EXPECT_EQ(phi->GetDataType(), VTK_DOUBLE);
  EXPECT_EQ(id->GetTuple1(0), 0);
  EXPECT_EQ(id->GetTuple1(1), 1);
  EXPECT_EQ(level->GetTuple1(0), 1);
  EXPECT_EQ(level->GetTuple1(1), -1);  // kNoLevel
  EXPECT_EQ(zone->GetTuple1(0), 4);
  EXPECT_EQ(zone->GetTuple1(1), -1);
  EXPECT_EQ(phi->GetTuple1(0), -0.25);
  EXPECT_EQ(phi->GetTuple1(1), 0.75);

  vtkDataArray* height = grid->GetPointData()->GetArray("height");
  ASSERT_TRUE(height);
  EXPECT_EQ(grid->GetPointData()->GetNumberOfArrays(), 1);
  for (vtkIdType i = 0; i < 12; ++i) EXPECT_EQ(height->GetTuple1(i), mesh.fields[1].values[i]);
}

TEST(VtkMesh, TwoHexesRoundTripWithOutwardFacesWhenCellZeroOwnsTheSharedFace) { check_round_trip(0); }

TEST(VtkMesh, TwoHexesRoundTripWithOutwardFacesWhenCellOneOwnsTheSharedFace) { check_round_trip(1); }

TEST(VtkMesh, TakenNamesAreRenamedAndExtraArraysAreWritten) {
  Scratch scratch("names");
  Mesh mesh = two_cubes(0);
  mesh.fields.push_back({"level", FieldLocation::Cell, 1, {5.0, 6.0}});  // collides with the derived array
  const std::vector<MeshField> extra = {{"quality", FieldLocation::Cell, 3, {1, 2, 3, 4, 5, 6}},
                                        {"phi", FieldLocation::Cell, 1, {7, 8}},
                                        {"height", FieldLocation::Node, 1, std::vector<double>(12, 2.0)}};
  const std::string path = scratch.file("names.vtu");
  write_vtu(mesh, path, extra);
  const vtkSmartPointer<vtkUnstructuredGrid> grid = read_vtu(path);
  vtkCellData* cd = grid->GetCellData();
  EXPECT_EQ(array_names(cd), (std::set<std::string>{"cell_id", "level", "zone", "phi", "field:level",
                                                     "quality", "extra:phi"}));
  EXPECT_EQ(cd->GetArray("level")->GetTuple1(1), -1);
  EXPECT_EQ(cd->GetArray("field:level")->GetTuple1(1), 6);
  EXPECT_EQ(cd->GetArray("extra:phi")->GetTuple1(0), 7);
  ASSERT_EQ(cd->GetArray("quality")->GetNumberOfComponents(), 3);
  EXPECT_EQ(cd->GetArray("quality")->GetComponent(1, 2), 6);
  EXPECT_EQ(array_names(grid->GetPointData()), (std::set<std::string>{"height", "extra:height"}));
  EXPECT_EQ(grid->GetPointData()->GetArray("extra:height")->GetTuple1(11), 2);
}

TEST(VtkMesh, CellWithoutFacesKeepsItsIndexAsAnEmptyCell) {
  Scratch scratch("empty_cell");
  Mesh mesh = two_cubes(1);
  // A third cell with no faces: it must still take a VTK cell so that later ids line up.
  mesh.cell_type.push_back(CellType::Polyhedron);
  mesh.cell_key.push_back(OctKey{0, 0, 3});
  mesh.cell_zone.push_back(4);
  mesh.fields[0].values.push_back(9.5);
  const std::string path = scratch.file("empty_cell.vtu");
  write_vtu(mesh, path);
  const vtkSmartPointer<vtkUnstructuredGrid> grid = read_vtu(path);
  ASSERT_EQ(grid->GetNumberOfCells(), 3);
  EXPECT_EQ(grid->GetCellType(0), VTK_POLYHEDRON);
  EXPECT_EQ(grid->GetCellType(1), VTK_POLYHEDRON);
  EXPECT_EQ(grid->GetCellType(2), VTK_EMPTY_CELL);
  EXPECT_NEAR(polyhedron_volume(grid, 1), 1.0, 1e-12);
  EXPECT_EQ(grid->GetCellData()->GetArray("cell_id")->GetTuple1(2), 2);
  EXPECT_EQ(grid->GetCellData()->GetArray("level")->GetTuple1(2), 3);
  EXPECT_EQ(grid->GetCellData()->GetArray("phi")->GetTuple1(2), 9.5);
}

TEST(VtkMesh, ReplacesAnExistingFile) {
  Scratch scratch("replace");
  const std::string path = scratch.file("out.vtu");
  std::ofstream(path) << "old content";
  write_vtu(two_cubes(0), path);
  EXPECT_EQ(read_vtu(path)->GetNumberOfCells(), 2);
  EXPECT_EQ(scratch.entries(), 1U);
}

TEST(VtkMesh, MissingFolderThrowsResourceErrorAndLeavesNothing) {
  Scratch scratch("missing");
  const std::string path = scratch.file("no_such_folder/out.vtu");
  try {
    write_vtu(two_cubes(0), path);
    FAIL() << "no exception";
  } catch (const ResourceError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path + ": cannot ", 0), 0U) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_EQ(scratch.entries(), 0U);
}

// A full disk, simulated by a file-size limit: VTK's writes fail once the file
// passes 512 bytes (SIGXFSZ ignored, so they fail with EFBIG instead of killing
// the test). The limit and the signal are restored before any check can return.
TEST(VtkMesh, FullDiskThrowsResourceErrorAndLeavesNothing) {
  Scratch scratch("full");
  const std::string path = scratch.file("out.vtu");
  const Mesh mesh = two_cubes(0);
  rlimit old_limit{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  rlimit small = old_limit;
  small.rlim_cur = 512;
  void (*old_handler)(int) = std::signal(SIGXFSZ, SIG_IGN);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string message;
  bool resource_error = false;
  try {
    write_vtu(mesh, path);
  } catch (const ResourceError& e) {
    resource_error = true;
    message = e.what();
  } catch (...) {
  }
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_TRUE(resource_error);
  EXPECT_EQ(message.rfind(path + ": cannot write: ", 0), 0U) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(path));
  EXPECT_EQ(scratch.entries(), 0U);
}

TEST(VtkMesh, StdoutIsAUsageError) {
  EXPECT_THROW(write_vtu(two_cubes(0), "-"), UsageError);
  EXPECT_THROW(write_vtu(two_cubes(0), ""), UsageError);
}

TEST(VtkMesh, InvalidMeshOrExtraArrayIsAnInternalError) {
  Scratch scratch("invalid");
  const std::string path = scratch.file("bad.vtu");
  Mesh bad = two_cubes(0);
  bad.face_owner[2] = 7;  // no such cell
  EXPECT_THROW(write_vtu(bad, path), InternalError);
  const std::vector<MeshField> short_extra = {{"q", FieldLocation::Cell, 1, {1.0}}};
  EXPECT_THROW(write_vtu(two_cubes(0), path, short_extra), InternalError);
  const std::vector<MeshField> unnamed = {{"", FieldLocation::Node, 1, std::vector<double>(12, 0.0)}};
  EXPECT_THROW(write_vtu(two_cubes(0), path, unnamed), InternalError);
  EXPECT_EQ(scratch.entries(), 0U);
}

// A tetrahedron's surface with a value per vertex (NaN on an unused fifth
// vertex) and two zones: read back with VTK's own reader.
TEST(VtkSurface, TrianglesZonesAndPointValuesRoundTrip) {
  Scratch scratch("surface");
  const std::string path = scratch.file("s.vtp");
  Surface s;
  s.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {5, 5, 5}};
  s.triangles = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  s.triangle_zone = {0, 0, 1, 1};
  s.zone_names = {"a", "b"};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  write_vtp(s, path, {PointValues{"distance_to_wall", {0, 0.5, 1, 1.5, nan}}, PointValues{"zone", {1, 2, 3, 4, 5}}});
  EXPECT_EQ(scratch.entries(), 1U);
  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkPolyData* p = reader->GetOutput();
  ASSERT_EQ(p->GetNumberOfPoints(), 5);
  ASSERT_EQ(p->GetNumberOfCells(), 4);
  double x[3];
  p->GetPoint(3, x);
  EXPECT_EQ(x[2], 1.0);
  vtkNew<vtkIdList> ids;
  p->GetCellPoints(2, ids);
  ASSERT_EQ(ids->GetNumberOfIds(), 3);
  EXPECT_EQ(ids->GetId(0), 1);
  EXPECT_EQ(ids->GetId(1), 2);
  EXPECT_EQ(ids->GetId(2), 3);
  vtkDataArray* zone = p->GetCellData()->GetArray("zone");
  ASSERT_NE(zone, nullptr);
  EXPECT_EQ(zone->GetTuple1(2), 1.0);
  vtkDataArray* d = p->GetPointData()->GetArray("distance_to_wall");
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->GetTuple1(3), 1.5);
  EXPECT_TRUE(std::isnan(d->GetTuple1(4)));
  // A point array named like the cell array keeps its name: the two sets are apart.
  ASSERT_NE(p->GetPointData()->GetArray("zone"), nullptr);
  EXPECT_EQ(p->GetPointData()->GetArray("zone")->GetTuple1(4), 5.0);
}

TEST(VtkSurface, WrongNumberOfValuesIsABugAndStdoutIsRefused) {
  Scratch scratch("surface_bad");
  Surface s;
  s.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  s.triangles = {{0, 1, 2}};
  s.triangle_zone = {0};
  s.zone_names = {"a"};
  EXPECT_THROW(write_vtp(s, scratch.file("s.vtp"), {PointValues{"d", {1, 2}}}), InternalError);
  EXPECT_THROW(write_vtp(s, "-"), UsageError);
  EXPECT_THROW(write_vtp(s, scratch.file("no_such_folder/s.vtp")), ResourceError);
  EXPECT_EQ(scratch.entries(), 0U);
}

}  // namespace
}  // namespace lm
