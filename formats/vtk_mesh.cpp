#include "formats/vtk_mesh.hpp"

#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkCellType.h>
#include <vtkCommand.h>
#include <vtkDoubleArray.h>
#include <vtkErrorCode.h>
#include <vtkExecutive.h>
#include <vtkIdTypeArray.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkTypeInt64Array.h>
#include <vtkUnsignedCharArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataWriter.h>
#include <vtkXMLUnstructuredGridWriter.h>
#include <vtkXMLWriter.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <numeric>
#include <unordered_set>

#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"

namespace lm {
namespace {

// Face streams of large meshes pass 2^31 entries; a 32-bit VTK build could not hold them.
static_assert(sizeof(vtkIdType) == 8, "levelmesh needs VTK built with 64-bit ids");
// Nodes are handed to VTK as one flat xyz array, which needs std::array without padding.
static_assert(sizeof(std::array<double, 3>) == 3 * sizeof(double), "std::array<double, 3> is padded");

// The first free name among BASE, then PREFIX + BASE, PREFIX + BASE + "~2", ...
std::string free_name(std::unordered_set<std::string>& used, const std::string& base,
                      const std::string& prefix) {
  std::string name = base;
  for (int k = 1; !used.insert(name).second; ++k)
    name = prefix + base + (k == 1 ? std::string() : "~" + std::to_string(k));
  return name;
}

// A Float64 array over VALUES without copying them. The writer only reads its
// input, and save = 1 tells VTK never to free the memory, so the const_cast is
// safe; it saves a copy of every field (9 x 8 bytes per cell for a tensor).
vtkSmartPointer<vtkDoubleArray> view_of(const std::vector<double>& values, int components,
                                        const std::string& name) {
  auto a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name.c_str());
  a->SetNumberOfComponents(components);
  if (!values.empty())
    a->SetArray(const_cast<double*>(values.data()), static_cast<vtkIdType>(values.size()), 1);
  return a;
}

void check_extra(const MeshField& e, std::size_t cells, std::size_t nodes) {
  const std::string what = "write_vtu: extra array '" + e.name + "'";
  if (e.name.empty()) throw InternalError("write_vtu: an extra array has no name");
  if (e.location != FieldLocation::Cell && e.location != FieldLocation::Node)
    throw InternalError(what + " has location " + std::to_string(static_cast<int>(e.location)) +
                        " (1 cell, 2 node)");
  if (e.components < 1 || e.components > 9)
    throw InternalError(what + " has " + std::to_string(e.components) + " components (1..9)");
  const std::size_t entities = e.location == FieldLocation::Cell ? cells : nodes;
  if (e.values.size() != entities * static_cast<std::size_t>(e.components))
    throw InternalError(what + " has " + std::to_string(e.values.size()) + " values, not " +
                        std::to_string(entities) + " x " + std::to_string(e.components));
}

// Keeps the first error VTK reports, and with an observer attached VTK does not
// print it: a library must not write to stderr behind the tool's back.
struct VtkErrors {
  std::string first;
  static void on_event(vtkObject*, unsigned long event, void* self, void* text) {
    auto* errors = static_cast<VtkErrors*>(self);
    if (event != vtkCommand::ErrorEvent || !text || !errors->first.empty()) return;
    // VTK's text is "ERROR: In FILE, line N\nCLASS (0x...): message\n..."; keep
    // the first line of the message, since ours must be one line.
    std::string s = static_cast<const char*>(text);
    const auto colon = s.find("): ");
    if (colon != std::string::npos) s.erase(0, colon + 3);
    s = s.substr(0, s.find('\n'));
    errors->first = s.empty() ? std::string("VTK reported an error") : s;
  }
};

// The cell -> face incidence in CSR form, built by counting sort in O(faces).
// An entry is 2 f + r: face f, with r = 1 when the cell is the face's neighbour,
// whose loop must then be reversed to point out of the cell. Entries of a cell
// come in increasing face order, so the output does not depend on anything else.
struct Incidence {
  std::vector<std::uint64_t> offsets, entries;
};

Incidence cell_faces(const Mesh& m) {
  const std::size_t nc = m.cell_count(), nf = m.face_count();
  Incidence inc;
  inc.offsets.assign(nc + 1, 0);
  for (std::size_t f = 0; f < nf; ++f) {
    ++inc.offsets[static_cast<std::size_t>(m.face_owner[f]) + 1];
    if (m.face_neighbour[f] >= 0) ++inc.offsets[static_cast<std::size_t>(m.face_neighbour[f]) + 1];
  }
  std::partial_sum(inc.offsets.begin(), inc.offsets.end(), inc.offsets.begin());
  inc.entries.resize(inc.offsets.back());
  std::vector<std::uint64_t> next(inc.offsets.begin(), inc.offsets.end() - 1);
  for (std::size_t f = 0; f < nf; ++f) {
    inc.entries[next[static_cast<std::size_t>(m.face_owner[f])]++] = 2 * std::uint64_t{f};
    if (m.face_neighbour[f] >= 0)
      inc.entries[next[static_cast<std::size_t>(m.face_neighbour[f])]++] = 2 * std::uint64_t{f} + 1;
  }
  return inc;
}

// Builds the grid's cells: types, point lists (offsets + connectivity) and the
// face streams (nfaces, n0, ids..., n1, ids...) with their per-cell locations.
void set_cells(const Mesh& m, vtkUnstructuredGrid* grid) {
  const std::size_t nc = m.cell_count();
  const Incidence inc = cell_faces(m);
  const auto face_size = [&m](std::uint64_t f) { return m.face_offsets[f + 1] - m.face_offsets[f]; };

  vtkNew<vtkUnsignedCharArray> types;
  types->SetNumberOfValues(static_cast<vtkIdType>(nc));
  vtkNew<vtkIdTypeArray> locations, point_offsets;
  locations->SetNumberOfValues(static_cast<vtkIdType>(nc));
  point_offsets->SetNumberOfValues(static_cast<vtkIdType>(nc) + 1);
  vtkIdType* loc = locations->GetPointer(0);
  vtkIdType* poff = point_offsets->GetPointer(0);

  // A node's distinct-per-cell test: seen[v] == c when cell c already listed v.
  // One array for all cells instead of a set per cell; two passes (count, then
  // fill) so both VTK arrays are allocated once at their exact size.
  std::vector<std::int64_t> seen(m.nodes.size(), -1);
  std::uint64_t stream_size = 0;
  poff[0] = 0;
  for (std::size_t c = 0; c < nc; ++c) {
    const auto cs = static_cast<std::int64_t>(c);
    std::uint64_t distinct = 0;
    if (inc.offsets[c] == inc.offsets[c + 1]) {
      types->SetValue(static_cast<vtkIdType>(c), VTK_EMPTY_CELL);
      loc[c] = -1;
    } else {
      types->SetValue(static_cast<vtkIdType>(c), VTK_POLYHEDRON);
      loc[c] = static_cast<vtkIdType>(stream_size);
      stream_size += 1;
      for (std::uint64_t i = inc.offsets[c]; i < inc.offsets[c + 1]; ++i) {
        const std::uint64_t f = inc.entries[i] >> 1;
        stream_size += 1 + face_size(f);
        for (std::uint64_t k = m.face_offsets[f]; k < m.face_offsets[f + 1]; ++k)
          if (seen[m.face_nodes[k]] != cs) seen[m.face_nodes[k]] = cs, ++distinct;
      }
    }
    poff[c + 1] = poff[c] + static_cast<vtkIdType>(distinct);
  }

  vtkNew<vtkIdTypeArray> connectivity, faces;
  connectivity->SetNumberOfValues(poff[nc]);
  faces->SetNumberOfValues(static_cast<vtkIdType>(stream_size));
  vtkIdType* conn = connectivity->GetPointer(0);
  vtkIdType* stream = faces->GetPointer(0);
  std::fill(seen.begin(), seen.end(), -1);
  for (std::size_t c = 0; c < nc; ++c) {
    if (loc[c] < 0) continue;
    const auto cs = static_cast<std::int64_t>(c);
    vtkIdType* s = stream + loc[c];
    vtkIdType* p = conn + poff[c];
    *s++ = static_cast<vtkIdType>(inc.offsets[c + 1] - inc.offsets[c]);
    for (std::uint64_t i = inc.offsets[c]; i < inc.offsets[c + 1]; ++i) {
      const std::uint64_t f = inc.entries[i] >> 1;
      const bool reversed = inc.entries[i] & 1;
      const std::uint64_t b = m.face_offsets[f], e = m.face_offsets[f + 1];
      *s++ = static_cast<vtkIdType>(e - b);
      for (std::uint64_t k = 0; k < e - b; ++k) {
        // LMSH loops turn right-handed from owner to neighbour: outward for the
        // owner, so the neighbour takes the loop backwards.
        const std::uint32_t v = m.face_nodes[reversed ? e - 1 - k : b + k];
        *s++ = v;
        if (seen[v] != cs) seen[v] = cs, *p++ = v;
      }
    }
  }

  vtkNew<vtkCellArray> cells;
  cells->SetData(point_offsets, connectivity);
  grid->SetCells(types, cells, locations, faces);
}

}  // namespace

namespace {

// VTK points over XYZ without copying them (as view_of()).
vtkSmartPointer<vtkPoints> points_over(const std::vector<std::array<double, 3>>& xyz) {
  vtkNew<vtkDoubleArray> values;
  values->SetNumberOfComponents(3);
  if (!xyz.empty())
    values->SetArray(const_cast<double*>(xyz.front().data()), static_cast<vtkIdType>(3 * xyz.size()), 1);
  auto points = vtkSmartPointer<vtkPoints>::New();
  points->SetData(values);
  return points;
}

// Opens PATH for an atomic write, before any work: a bad folder fails at once.
// AtomicOutput calls that bad input; for these writers it is a resource the
// tool could not get, the same as a full disk.
std::unique_ptr<AtomicOutput> open_output(const std::string& path, const char* extension) {
  if (is_std_stream(path))
    throw UsageError(std::string("a VTK file cannot go to stdout (VTK writes files); give a file name ending in ") +
                     extension);
  try {
    return std::make_unique<AtomicOutput>(path, true);
  } catch (const BadInputError& e) {
    throw ResourceError(e.what());
  }
}

// Runs WRITER (an XML writer with its input set) into OUT's temporary file,
// appended raw zlib-compressed blocks, 64-bit headers and ids, and turns any
// failure into one ResourceError line about PATH (~AtomicOutput then removes
// the temporary). The caller commits.
void write_atomically(vtkXMLWriter* writer, AtomicOutput& out, const std::string& path) {
  writer->SetFileName(out.temporary_path().c_str());
  writer->SetDataModeToAppended();
  writer->EncodeAppendedDataOff();  // raw bytes: base64 would add a third and cost time
  writer->SetCompressorTypeToZLib();
  writer->SetHeaderTypeToUInt64();  // compressed block sizes of arrays above 4 GiB
  writer->SetIdTypeToInt64();
  VtkErrors errors;
  vtkNew<vtkCallbackCommand> observer;
  observer->SetCallback(&VtkErrors::on_event);
  observer->SetClientData(&errors);
  // The executive repeats every failure of the writer as an error of its own.
  vtkObject* const sources[] = {writer, writer->GetExecutive()};
  for (vtkObject* source : sources) {
    source->AddObserver(vtkCommand::ErrorEvent, observer);
    source->AddObserver(vtkCommand::WarningEvent, observer);  // silenced, not failures
  }
  // Write() returns 1 even when the file could not be opened (VTK 9.1), so the
  // error code and the reported errors decide.
  const int ok = writer->Write();
  const unsigned long code = writer->GetErrorCode();
  if (ok != 1 || code != vtkErrorCode::NoError || !errors.first.empty()) {
    std::string reason;
    if (code == vtkErrorCode::OutOfDiskSpaceError) reason = "the disk is full; free some space";
    else if (code > 0 && code < vtkErrorCode::FirstVTKErrorCode)  // an errno value: its strerror text
      reason = vtkErrorCode::GetStringFromErrorCode(code);
    else if (!errors.first.empty()) reason = errors.first;
    else if (code != vtkErrorCode::NoError) reason = vtkErrorCode::GetStringFromErrorCode(code);
    else reason = "VTK's writer failed without saying why";
    throw ResourceError(path + ": cannot write: " + reason);  // ~AtomicOutput removes the temporary
  }
}

}  // namespace

void write_vtu(const Mesh& mesh, const std::string& path, const std::vector<MeshField>& extra) {
  const std::string problem = mesh_problem(mesh);
  if (!problem.empty()) throw InternalError("write_vtu was given an invalid mesh: " + problem);
  const std::size_t nc = mesh.cell_count();
  for (const MeshField& e : extra) check_extra(e, nc, mesh.nodes.size());

  // Open first, so a bad folder fails before the minutes of work on a big mesh.
  const std::unique_ptr<AtomicOutput> out = open_output(path, ".vtu");

  vtkNew<vtkUnstructuredGrid> grid;
  grid->SetPoints(points_over(mesh.nodes));
  set_cells(mesh, grid);

  std::unordered_set<std::string> cell_names, point_names;
  vtkCellData* cd = grid->GetCellData();
  {
    vtkNew<vtkTypeInt64Array> id;
    id->SetName(free_name(cell_names, "cell_id", "").c_str());
    id->SetNumberOfValues(static_cast<vtkIdType>(nc));
    std::iota(id->GetPointer(0), id->GetPointer(0) + nc, vtkTypeInt64{0});
    cd->AddArray(id);
    vtkNew<vtkIntArray> level;
    level->SetName(free_name(cell_names, "level", "").c_str());
    level->SetNumberOfValues(static_cast<vtkIdType>(nc));
    for (std::size_t c = 0; c < nc; ++c) {
      const std::uint8_t l = mesh.cell_key[c].level;
      level->SetValue(static_cast<vtkIdType>(c), l == kNoLevel ? -1 : int{l});
    }
    cd->AddArray(level);
    vtkNew<vtkIntArray> zone;
    zone->SetName(free_name(cell_names, "zone", "").c_str());
    static_assert(sizeof(int) == sizeof(std::int32_t), "vtkIntArray is not 32-bit");
    if (nc > 0)  // no copy, as in view_of()
      zone->SetArray(const_cast<int*>(reinterpret_cast<const int*>(mesh.cell_zone.data())),
                     static_cast<vtkIdType>(nc), 1);
    cd->AddArray(zone);
  }
  for (int from_extra = 0; from_extra < 2; ++from_extra) {
    const std::vector<MeshField>& arrays = from_extra ? extra : mesh.fields;
    const std::string prefix = from_extra ? "extra:" : "field:";
    for (const MeshField& f : arrays) {
      const bool cell = f.location == FieldLocation::Cell;
      const std::string name = free_name(cell ? cell_names : point_names, f.name, prefix);
      const vtkSmartPointer<vtkDoubleArray> a = view_of(f.values, f.components, name);
      if (cell) cd->AddArray(a);
      else grid->GetPointData()->AddArray(a);
    }
  }

  vtkNew<vtkXMLUnstructuredGridWriter> writer;
  writer->SetInputData(grid);
  write_atomically(writer, *out, path);
  out->commit();
}

void write_vtp(const Surface& surface, const std::string& path, const std::vector<PointValues>& point_data) {
  for (const PointValues& v : point_data)
    if (v.name.empty() || v.values.size() != surface.vertices.size())
      throw InternalError("write_vtp: point array '" + v.name + "' has " + std::to_string(v.values.size()) +
                          " values for " + std::to_string(surface.vertices.size()) + " vertices (a levelmesh bug)");
  for (const auto& t : surface.triangles)
    for (std::uint32_t v : t)
      if (v >= surface.vertices.size()) throw InternalError("write_vtp: a triangle uses a vertex out of range");
  const std::unique_ptr<AtomicOutput> out = open_output(path, ".vtp");
  vtkNew<vtkPolyData> poly;
  poly->SetPoints(points_over(surface.vertices));
  vtkNew<vtkCellArray> triangles;
  for (const auto& t : surface.triangles) {
    const vtkIdType ids[3] = {vtkIdType(t[0]), vtkIdType(t[1]), vtkIdType(t[2])};
    triangles->InsertNextCell(3, ids);
  }
  poly->SetPolys(triangles);
  std::unordered_set<std::string> names;
  vtkNew<vtkIntArray> zone;
  zone->SetName(free_name(names, "zone", "").c_str());
  zone->SetNumberOfValues(static_cast<vtkIdType>(surface.triangles.size()));
  for (std::size_t t = 0; t < surface.triangles.size(); ++t)
    zone->SetValue(static_cast<vtkIdType>(t), t < surface.triangle_zone.size() ? int(surface.triangle_zone[t]) : 0);
  poly->GetCellData()->AddArray(zone);
  std::unordered_set<std::string> point_names;
  for (const PointValues& v : point_data)
    poly->GetPointData()->AddArray(view_of(v.values, 1, free_name(point_names, v.name, "extra:")));
  vtkNew<vtkXMLPolyDataWriter> writer;
  writer->SetInputData(poly);
  write_atomically(writer, *out, path);
  out->commit();
}

}  // namespace lm
