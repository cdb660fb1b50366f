// meshslice.hpp — a PNG of a cut plane through a levelmesh mesh (.lmsh), like the
// paper's Figure 12: every cell the plane crosses is filled in a colour (cut cells
// orange, the others grey-blue, or a colour map of a cell field) and the mesh
// lines where the plane meets the faces are drawn over them in dark grey.
//
// The pieces are separate so that tests can call them: slice_mesh() does the
// geometry (general for any face-based mesh whose cells are convex, as octree
// and layer cells are), colour_by_state() / colour_by_field() choose a colour
// per cell, draw_slice() rasterises, run_meshslice() is the tool.
// Light header: no VTK (formats/png_image.hpp hides it).
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "formats/lmsh.hpp"
#include "formats/png_image.hpp"
#include "libcommon/tool.hpp"

namespace lm {

struct MeshSliceOptions {
  std::string input = "-";   // .lmsh, "-" for stdin
  std::string output = "-";  // .png, "-" for stdout
  std::string axis = "z";    // normal of the cut plane: x, y or z
  // Plane position along the axis, world units; NaN (the default) is the middle
  // of the mesh's bounding box on that axis. Must lie within that box.
  double at = std::numeric_limits<double>::quiet_NaN();
  // "U0,V0,U1,V1": the part of the plane to show, world units along the image's
  // horizontal and vertical axes; empty: the mesh's box (plus a small margin).
  std::string window;
  int width = 1200;          // image width in pixels (height follows the window)
  std::string colour;        // cell field to colour by; empty: by cell state (field "cut")
  std::string values;        // text file of one value per cell to colour by (formats/cell_values.hpp)
  std::string range;         // "LO,HI" of the colour map; empty: the values' range in the slice
};

void declare_meshslice_options(Tool& tool, MeshSliceOptions& options);
// The tool: reads the mesh, slices, draws, writes the PNG atomically and fills
// ctx.report. Throws UsageError for bad options (--at outside the mesh's range,
// a plane that cuts no cell, a bad --window, an unknown --colour field) and
// BadInputError for an unreadable mesh.
int run_meshslice(const MeshSliceOptions& options, RunContext& ctx);

// The image axes of a cut normal to AXIS (0 x, 1 y, 2 z): the other two in
// order, U across and V up (z cut: x, y; x cut: y, z; y cut: x, z).
void plane_axes(int axis, int& u, int& v);

// One piece of mesh line: where the plane meets a face, in plane coordinates (u, v).
struct SliceSegment {
  std::int64_t face = 0;               // the face it comes from
  std::array<double, 2> a{0, 0}, b{0, 0};  // end points
};

// The plane {x[axis] = at} through a mesh: the segments where it meets the faces
// and, per crossed cell, the polygons where it meets the cell.
struct MeshSlice {
  int axis = 2;
  double at = 0;
  // Nodes exactly on the plane, and which side they were counted on (see slice_mesh).
  std::uint64_t nodes_on_plane = 0;
  bool on_plane_counts_below = true;
  std::vector<SliceSegment> segments;  // in face order; a planar convex face gives one
  std::uint64_t faces_cut = 0;         // faces giving at least one segment
  // The cell polygons, counter-clockwise in (u, v): polygon i belongs to cell
  // cells[i] (non-decreasing: a cell the plane meets in several pieces, or
  // around a hole, has one polygon per loop, one after the other) and has the
  // points points[offsets[i] .. offsets[i+1]), at least 3, no two equal. The
  // pixels inside a cell are those inside its polygons by the even-odd rule.
  std::vector<std::int64_t> cells;
  std::uint64_t cells_cut = 0;  // distinct cells among cells[]
  std::vector<std::uint64_t> offsets{0};
  std::vector<std::array<double, 2>> points;
};

// Slices MESH by the plane normal to AXIS (0..2) at AT. A face is cut when its
// nodes lie on both sides; each edge with ends on both sides gives a point
// (computed from the edge's ends in node-id order, so the two faces sharing an
// edge get bit-identical points), and a face's points pair up into segments.
// Faces in the plane give none. A cell's polygons are its faces' segments
// chained end to end into loops (right for cells of any shape); where a point
// is shared by more than two of them (the section pinches), its one polygon is
// the segments' end points ordered by angle around their centroid (right for
// convex cells).
// Nodes exactly on the plane count as below it, as if the plane were moved up by
// an infinitesimal amount (down, when moving up would cut no cell: AT is the top
// of the mesh, or of a part of it under a gap), so the cells on one side of a
// plane through a layer of nodes show it as their outline.
// Work: one pass over the nodes and faces; the cell->segment incidence is a
// counting sort, O(cells + faces).
MeshSlice slice_mesh(const Mesh& mesh, int axis, double at);

// A colour per polygon of a slice, and what it shows.
struct SliceColouring {
  std::vector<std::array<unsigned char, 3>> polygon;  // one per MeshSlice polygon
  std::string by;  // "state" or the field's name
  // Field colouring: the range of the field over the cells of the slice (finite
  // values; both NaN when there are none).
  double lo = std::numeric_limits<double>::quiet_NaN();
  double hi = std::numeric_limits<double>::quiet_NaN();
};

// Cut cells (cell field "cut" >= 0.5) orange, other cells light grey-blue (all
// of them when the mesh has no "cut" field).
SliceColouring colour_by_state(const Mesh& mesh, const MeshSlice& slice);

// The cell field FIELD on a blue-white-red map over its range in the slice,
// or over RANGE[0]..RANGE[1] when RANGE is given (values beyond it take its
// ends; vector fields by their magnitude; non-finite values grey). Throws
// UsageError when the mesh has no cell field of that name, listing the ones it has.
SliceColouring colour_by_field(const Mesh& mesh, const MeshSlice& slice, const std::string& field,
                               const double* range = nullptr);
// The same for values given per cell of the mesh (PER_CELL[c] for cell c, at
// least as many as the mesh's cells), shown as NAME.
SliceColouring colour_by_values(const MeshSlice& slice, const std::vector<double>& per_cell, const std::string& name,
                                const double* range = nullptr);

// The part of the plane a picture shows, world units: u in [u0, u1], v in [v0, v1].
struct SliceWindow {
  double u0 = 0, v0 = 0, u1 = 1, v1 = 1;
};

// A WIDTH x HEIGHT picture of SLICE in WINDOW (v up): white background, each
// cell filled in its polygons' colour by scanlines (pixel centres inside its
// polygons by the even-odd rule; cells that share an edge share no pixel),
// then every segment drawn 1 pixel wide in dark grey. SHOWN (optional)
// receives the number of cells that touch the window.
RgbImage draw_slice(const MeshSlice& slice, const SliceColouring& colouring, const SliceWindow& window,
                    int width, int height, std::uint64_t* shown = nullptr);

}  // namespace lm
