#include "tools/meshslice/meshslice.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "formats/cell_values.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/provenance.hpp"
#include "libcommon/sha256.hpp"
#include "libcommon/version.hpp"

namespace lm {

namespace {

using Point = std::array<double, 2>;
using Rgb = std::array<unsigned char, 3>;

constexpr Rgb kCutCell{245, 165, 80};     // orange-ish
constexpr Rgb kOtherCell{201, 213, 230};  // light grey-blue
constexpr Rgb kNoValue{165, 165, 165};    // a field value that is NaN or infinite
constexpr Rgb kLine{64, 64, 64};          // mesh lines
constexpr int kMaxPixels = 16384;         // per side of the picture

const char* axis_name(int axis) { return axis == 0 ? "x" : axis == 1 ? "y" : "z"; }

// Blue (t = 0), white (t = 0.5), red (t = 1): a diverging map, so both ends of a
// range stand out and the middle stays light behind the mesh lines.
Rgb blue_white_red(double t) {
  static constexpr double blue[3] = {45, 85, 200}, red[3] = {195, 35, 40};
  const double s = std::clamp(2 * t - 1, -1.0, 1.0);
  const double* end = s < 0 ? blue : red;
  const double a = std::abs(s);
  Rgb c;
  for (int k = 0; k < 3; ++k) c[k] = static_cast<unsigned char>(std::lround(255 + a * (end[k] - 255)));
  return c;
}

// Where the plane meets the edge between nodes A and B (on opposite sides of it).
// The ends are taken in node-id order so that every face sharing the edge gets
// the same bits; an end on the plane is returned exactly.
Point edge_point(const Mesh& mesh, std::uint32_t a, std::uint32_t b, int axis, int u, int v, double at) {
  if (a > b) std::swap(a, b);
  const auto& p = mesh.nodes[a];
  const auto& q = mesh.nodes[b];
  if (p[axis] == at) return {p[u], p[v]};
  if (q[axis] == at) return {q[u], q[v]};
  const double t = (at - p[axis]) / (q[axis] - p[axis]);
  return {p[u] + t * (q[u] - p[u]), p[v] + t * (q[v] - p[v])};
}

// Liang–Barsky: clips segment AB to [0, w] x [0, h]; false when nothing is left.
bool clip_segment(Point& a, Point& b, double w, double h) {
  double t0 = 0, t1 = 1;
  const double dx = b[0] - a[0], dy = b[1] - a[1];
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {a[0], w - a[0], a[1], h - a[1]};
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0) {
      if (q[k] < 0) return false;  // parallel to this side and outside it
      continue;
    }
    const double r = q[k] / p[k];
    if (p[k] < 0) t0 = std::max(t0, r);
    else t1 = std::min(t1, r);
    if (t0 > t1) return false;
  }
  const Point a0 = a;
  a = {a0[0] + t0 * dx, a0[1] + t0 * dy};
  b = {a0[0] + t1 * dx, a0[1] + t1 * dy};
  return true;
}

// The pixel holding continuous image coordinate X (clamped to the image).
int pixel_index(double x, int size) {
  return static_cast<int>(std::clamp(std::floor(x), 0.0, static_cast<double>(size - 1)));
}

// A 1-pixel line (Bresenham) between two pixels.
void draw_line(RgbImage& image, int x0, int y0, int x1, int y1, const Rgb& c) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  for (;;) {
    image.set(x0, y0, c[0], c[1], c[2]);
    if (x0 == x1 && y0 == y1) return;
    const int e2 = 2 * err;
    if (e2 >= dy) err += dy, x0 += sx;
    if (e2 <= dx) err += dx, y0 += sy;
  }
}

const MeshField* find_cell_field(const Mesh& mesh, const std::string& name) {
  for (const MeshField& f : mesh.fields)
    if (f.name == name && f.location == FieldLocation::Cell) return &f;
  return nullptr;
}

// Value of a cell field at CELL: the scalar, or the magnitude of a tuple.
double cell_value(const MeshField& f, std::int64_t cell) {
  const double* x = &f.values[static_cast<std::size_t>(cell) * f.components];
  if (f.components == 1) return x[0];
  double s = 0;
  for (int k = 0; k < f.components; ++k) s += x[k] * x[k];
  return std::sqrt(s);
}

}  // namespace

void plane_axes(int axis, int& u, int& v) {
  if (axis < 0 || axis > 2) throw InternalError("plane_axes: axis " + std::to_string(axis));
  u = axis == 0 ? 1 : 0;
  v = axis == 2 ? 1 : 2;
}

namespace {

// slice_mesh() with nodes on the plane counted below it (COUNTS_BELOW) or above it.
MeshSlice slice_nudged(const Mesh& mesh, int axis, double at, bool counts_below) {
  int u, v;
  plane_axes(axis, u, v);
  MeshSlice s;
  s.axis = axis;
  s.at = at;
  s.on_plane_counts_below = counts_below;
  std::vector<std::uint8_t> above(mesh.nodes.size());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    const double c = mesh.nodes[n][axis];
    above[n] = counts_below ? c > at : c >= at;
    s.nodes_on_plane += c == at;
  }

  // One pass over the faces: a face is cut when its nodes lie on both sides (this
  // is the min/max test of its plane-axis coordinate, under the rule above); only
  // those faces, and hence only cells whose bounds cross the plane, do any work.
  std::vector<Point> pts;
  const std::size_t faces = mesh.face_count();
  for (std::size_t f = 0; f < faces; ++f) {
    const std::size_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1], k = e - b;
    std::size_t n_above = 0;
    for (std::size_t i = b; i < e; ++i) n_above += above[mesh.face_nodes[i]];
    if (n_above == 0 || n_above == k) continue;
    pts.clear();
    for (std::size_t i = 0; i < k; ++i) {
      const std::uint32_t p = mesh.face_nodes[b + i], q = mesh.face_nodes[b + (i + 1) % k];
      if (above[p] != above[q]) pts.push_back(edge_point(mesh, p, q, axis, u, v, at));
    }
    if (pts.size() > 2) {
      // A non-convex (or non-planar) face meets the plane in several pieces along
      // one line: sort the points along it and pair them up.
      std::size_t far = 0;
      double best = -1;
      for (std::size_t i = 1; i < pts.size(); ++i) {
        const double d = std::hypot(pts[i][0] - pts[0][0], pts[i][1] - pts[0][1]);
        if (d > best) best = d, far = i;
      }
      const Point o = pts[0], dir{pts[far][0] - o[0], pts[far][1] - o[1]};
      std::sort(pts.begin(), pts.end(), [&](const Point& a, const Point& c) {
        return (a[0] - o[0]) * dir[0] + (a[1] - o[1]) * dir[1] <
               (c[0] - o[0]) * dir[0] + (c[1] - o[1]) * dir[1];
      });
    }
    for (std::size_t i = 0; i + 1 < pts.size(); i += 2)
      s.segments.push_back(SliceSegment{static_cast<std::int64_t>(f), pts[i], pts[i + 1]});
    ++s.faces_cut;
  }

  // Cell -> segments by a counting sort over the cut faces' owners and neighbours.
  const std::size_t cells = mesh.cell_count();
  std::vector<std::uint64_t> start(cells + 1, 0);
  for (const SliceSegment& g : s.segments) {
    ++start[static_cast<std::size_t>(mesh.face_owner[g.face]) + 1];
    if (mesh.face_neighbour[g.face] >= 0) ++start[static_cast<std::size_t>(mesh.face_neighbour[g.face]) + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) start[c + 1] += start[c];
  std::vector<std::uint64_t> by_cell(start[cells]);
  for (std::size_t i = 0; i < s.segments.size(); ++i) {
    const std::int64_t f = s.segments[i].face;
    by_cell[start[static_cast<std::size_t>(mesh.face_owner[f])]++] = i;
    if (mesh.face_neighbour[f] >= 0) by_cell[start[static_cast<std::size_t>(mesh.face_neighbour[f])]++] = i;
  }
  for (std::size_t c = cells; c > 0; --c) start[c] = start[c - 1];  // undo the cursor's advance
  start[0] = 0;

  // Each cell's polygons: its segments chained end to end into closed loops
  // (shared end points are bit-identical, see edge_point), which is right for
  // cells of any shape: the merged and the layered polyhedra are often not
  // convex, and a cell the plane meets in two pieces gives two loops. Where the
  // chaining fails (an end point shared by more than two of the cell's
  // segments: the section pinches there), the points are ordered by angle
  // around their centroid, which is right for convex cells.
  std::vector<std::pair<double, Point>> ring;
  std::vector<std::array<std::uint32_t, 2>> ends;  // per segment of the cell: its end points' indices in PTS
  std::vector<std::uint32_t> degree, first_use, second_use;
  std::vector<std::uint8_t> used;
  const auto push_polygon = [&](std::size_t c, std::size_t begin) {
    // Counter-clockwise: the shoelace area positive.
    double area = 0;
    for (std::size_t k = begin; k < s.points.size(); ++k) {
      const Point& a = s.points[k];
      const Point& b = s.points[k + 1 < s.points.size() ? k + 1 : begin];
      area += a[0] * b[1] - a[1] * b[0];
    }
    if (area < 0) std::reverse(s.points.begin() + std::ptrdiff_t(begin), s.points.end());
    s.cells.push_back(static_cast<std::int64_t>(c));
    s.offsets.push_back(s.points.size());
  };
  for (std::size_t c = 0; c < cells; ++c) {
    if (start[c + 1] == start[c]) continue;
    pts.clear();
    for (std::uint64_t i = start[c]; i < start[c + 1]; ++i) {
      pts.push_back(s.segments[by_cell[i]].a);
      pts.push_back(s.segments[by_cell[i]].b);
    }
    std::sort(pts.begin(), pts.end());
    pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
    if (pts.size() < 3) continue;  // the cell only touches the plane
    ++s.cells_cut;
    const auto index = [&](const Point& p) {
      return std::uint32_t(std::lower_bound(pts.begin(), pts.end(), p) - pts.begin());
    };
    ends.clear();
    degree.assign(pts.size(), 0);
    first_use.assign(pts.size(), 0);
    second_use.assign(pts.size(), 0);
    bool chains = true;
    for (std::uint64_t i = start[c]; i < start[c + 1] && chains; ++i) {
      const std::uint32_t a = index(s.segments[by_cell[i]].a), b = index(s.segments[by_cell[i]].b);
      if (a == b) continue;
      const std::uint32_t id = std::uint32_t(ends.size());
      ends.push_back({a, b});
      for (std::uint32_t p : {a, b}) {
        if (degree[p] < 2) (degree[p] == 0 ? first_use[p] : second_use[p]) = id;
        chains = ++degree[p] <= 2 && chains;
      }
    }
    for (std::uint32_t d : degree) chains = chains && d == 2;
    if (chains) {
      used.assign(ends.size(), 0);
      for (std::uint32_t first = 0; first < ends.size(); ++first) {
        if (used[first]) continue;
        const std::size_t begin = s.points.size();
        std::uint32_t segment = first, at = ends[first][0];
        while (!used[segment]) {
          used[segment] = 1;
          s.points.push_back(pts[at]);
          at = ends[segment][0] == at ? ends[segment][1] : ends[segment][0];
          segment = first_use[at] == segment ? second_use[at] : first_use[at];
        }
        if (s.points.size() - begin < 3) {
          s.points.resize(begin);  // a loop of two segments back and forth: no area
          continue;
        }
        push_polygon(c, begin);
      }
      continue;
    }
    Point mid{0, 0};
    for (const Point& p : pts) mid[0] += p[0], mid[1] += p[1];
    mid[0] /= pts.size(), mid[1] /= pts.size();
    ring.clear();
    for (const Point& p : pts) ring.emplace_back(std::atan2(p[1] - mid[1], p[0] - mid[0]), p);
    std::sort(ring.begin(), ring.end());
    const std::size_t begin = s.points.size();
    for (const auto& r : ring) s.points.push_back(r.second);
    push_polygon(c, begin);
  }
  return s;
}

}  // namespace

MeshSlice slice_mesh(const Mesh& mesh, int axis, double at) {
  // Nodes exactly on the plane would make faces and cells touch it in a point or
  // an edge, and a face in the plane would be claimed by the cells on both sides.
  // Instead of moving the plane by some small epsilon (which could land on other
  // nodes, and needs a scale), such nodes count as below it: the limit of moving
  // the plane up by an ever smaller amount. The cells just above a plane through a
  // layer of nodes then show their bottom faces as polygons, faces in the plane
  // give no segment, and every cell's polygon still closes. When that leaves no
  // cell cut (the plane is the top of the mesh, or of a part of it below a gap),
  // the plane moves down instead: on-plane nodes count as above it.
  MeshSlice s = slice_nudged(mesh, axis, at, true);
  if (s.cells.empty() && s.nodes_on_plane > 0) s = slice_nudged(mesh, axis, at, false);
  return s;
}

SliceColouring colour_by_state(const Mesh& mesh, const MeshSlice& slice) {
  SliceColouring out;
  out.by = "state";
  const MeshField* cut = find_cell_field(mesh, "cut");
  out.polygon.reserve(slice.cells.size());
  for (std::int64_t c : slice.cells)
    out.polygon.push_back(cut && cell_value(*cut, c) >= 0.5 ? kCutCell : kOtherCell);
  return out;
}

namespace {

// VALUE (one per polygon) on the blue-white-red map over RANGE, or over its
// finite values' range when RANGE is null; values beyond RANGE take its ends.
SliceColouring colour_by_value(const std::vector<double>& value, const std::string& name,
                               const double* range = nullptr) {
  SliceColouring out;
  out.by = name;
  if (range) {
    out.lo = range[0], out.hi = range[1];
  } else {
    for (double x : value) {
      if (!std::isfinite(x)) continue;
      if (!(x >= out.lo)) out.lo = x;  // also replaces the initial NaN
      if (!(x <= out.hi)) out.hi = x;
    }
  }
  out.polygon.reserve(value.size());
  for (double x : value) {
    if (!std::isfinite(x)) out.polygon.push_back(kNoValue);
    else out.polygon.push_back(blue_white_red(out.hi > out.lo ? std::clamp((x - out.lo) / (out.hi - out.lo), 0.0, 1.0) : 0.5));
  }
  return out;
}

}  // namespace

SliceColouring colour_by_field(const Mesh& mesh, const MeshSlice& slice, const std::string& name, const double* range) {
  const MeshField* f = find_cell_field(mesh, name);
  if (!f) {
    std::string have, node_field;
    for (const MeshField& g : mesh.fields) {
      if (g.location == FieldLocation::Cell) have += (have.empty() ? "" : ", ") + g.name;
      else if (g.name == name) node_field = " (it is a node field)";
    }
    throw UsageError("--colour: the mesh has no cell field '" + shown(name) + "'" + node_field + "; " +
                     (have.empty() ? std::string("it has no cell fields, so leave --colour out")
                                   : "its cell fields are: " + have));
  }
  std::vector<double> value(slice.cells.size());
  for (std::size_t i = 0; i < value.size(); ++i) value[i] = cell_value(*f, slice.cells[i]);
  return colour_by_value(value, name, range);
}

SliceColouring colour_by_values(const MeshSlice& slice, const std::vector<double>& per_cell, const std::string& name,
                                const double* range) {
  std::vector<double> value(slice.cells.size());
  for (std::size_t i = 0; i < value.size(); ++i) value[i] = per_cell.at(std::size_t(slice.cells[i]));
  return colour_by_value(value, name, range);
}

RgbImage draw_slice(const MeshSlice& slice, const SliceColouring& colouring, const SliceWindow& w,
                    int width, int height, std::uint64_t* shown_count) {
  if (width < 1 || height < 1 || !(w.u1 > w.u0) || !(w.v1 > w.v0) ||
      colouring.polygon.size() != slice.cells.size())
    throw InternalError("draw_slice: bad picture size, window or colouring");
  RgbImage image(width, height);
  const double sx = width / (w.u1 - w.u0), sy = height / (w.v1 - w.v0);
  auto to_pixels = [&](const Point& p) { return Point{(p[0] - w.u0) * sx, (w.v1 - p[1]) * sy}; };
  // Image coordinates clamped a little beyond the picture, so that the casts to
  // int below stay defined however far a window zooms in.
  auto clamp_x = [&](double x) { return std::clamp(x, -2.0, width + 2.0); };
  auto clamp_y = [&](double y) { return std::clamp(y, -2.0, height + 2.0); };

  // Fill: pixel (i, j) belongs to a cell when its centre (i + 0.5, j + 0.5)
  // lies inside the cell's polygons by the even-odd rule (a row's crossings
  // with their edges, sorted, bound the runs in pairs), with half-open bounds
  // so that neighbours sharing an edge never both claim a pixel. Edges are
  // oriented by y (then x) first, so that the two cells sharing an edge compute
  // its crossings with the same bits.
  std::uint64_t shown = 0;
  std::vector<Point> q;
  std::vector<std::size_t> loop_end;
  std::vector<double> crossings;
  for (std::size_t i = 0; i + 1 < slice.offsets.size();) {
    std::size_t j = i + 1;
    while (j + 1 < slice.offsets.size() && slice.cells[j] == slice.cells[i]) ++j;  // the cell's polygons: [i, j)
    q.clear();
    loop_end.clear();
    double x_lo = INFINITY, x_hi = -INFINITY, y_lo = INFINITY, y_hi = -INFINITY;
    for (std::size_t poly = i; poly < j; ++poly) {
      for (std::uint64_t k = slice.offsets[poly]; k < slice.offsets[poly + 1]; ++k) {
        q.push_back(to_pixels(slice.points[k]));
        x_lo = std::min(x_lo, q.back()[0]), x_hi = std::max(x_hi, q.back()[0]);
        y_lo = std::min(y_lo, q.back()[1]), y_hi = std::max(y_hi, q.back()[1]);
      }
      loop_end.push_back(q.size());
    }
    const Rgb& c = colouring.polygon[i];
    i = j;
    if (x_hi < 0 || y_hi < 0 || x_lo > width || y_lo > height) continue;
    ++shown;
    const int row_first = std::max(0, static_cast<int>(std::ceil(clamp_y(y_lo) - 0.5)));
    const int row_last = std::min(height - 1, static_cast<int>(std::ceil(clamp_y(y_hi) - 0.5)) - 1);
    for (int row = row_first; row <= row_last; ++row) {
      const double yc = row + 0.5;
      crossings.clear();
      std::size_t loop_begin = 0;
      for (std::size_t end : loop_end) {
        for (std::size_t k = loop_begin; k < end; ++k) {
          Point a = q[k], b = q[k + 1 < end ? k + 1 : loop_begin];
          if (a[1] > b[1] || (a[1] == b[1] && a[0] > b[0])) std::swap(a, b);
          if (!(a[1] <= yc && yc < b[1])) continue;
          crossings.push_back(a[0] + (yc - a[1]) * (b[0] - a[0]) / (b[1] - a[1]));
        }
        loop_begin = end;
      }
      std::sort(crossings.begin(), crossings.end());
      for (std::size_t k = 0; k + 1 < crossings.size(); k += 2) {
        const int first = std::max(0, static_cast<int>(std::ceil(clamp_x(crossings[k]) - 0.5)));
        const int last = std::min(width - 1, static_cast<int>(std::ceil(clamp_x(crossings[k + 1]) - 0.5)) - 1);
        for (int col = first; col <= last; ++col) image.set(col, row, c[0], c[1], c[2]);
      }
    }
  }
  if (shown_count) *shown_count = shown;

  // Mesh lines over the fill, clipped to the picture first (a zoomed window may
  // cut long segments).
  for (const SliceSegment& g : slice.segments) {
    Point a = to_pixels(g.a), b = to_pixels(g.b);
    if (!clip_segment(a, b, width, height)) continue;
    draw_line(image, pixel_index(a[0], width), pixel_index(a[1], height), pixel_index(b[0], width),
              pixel_index(b[1], height), kLine);
  }
  return image;
}

void declare_meshslice_options(Tool& tool, MeshSliceOptions& o) {
  tool.option("input", o.input, "Input .lmsh ('-' is stdin)", "path");
  tool.option("-o,--output", o.output, "Output PNG ('-' is stdout)", "path");
  tool.choice("--axis", o.axis, {"x", "y", "z"}, "Normal of the cut plane");
  tool.option("--at", o.at,
              "Position of the plane along the axis, within the mesh's range (nan: the middle of the "
              "mesh's box)", "world units");
  tool.option("--window", o.window,
              "Part of the plane to show, U0,V0,U1,V1 along the image's axes (z cut: x,y; x cut: y,z; "
              "y cut: x,z); empty: the mesh's box", "world units");
  tool.option("--width", o.width, "Image width; the height follows the window's aspect ratio", "pixels");
  tool.option("--colour", o.colour,
              "Colour cells by this cell field (e.g. level, phi), blue-white-red over its range in the "
              "slice; empty: cut cells orange, the others grey-blue", "field name");
  tool.option("--values", o.values,
              "Colour cells by the numbers in this text file, one per cell in the mesh's cell order "
              "(e.g. foam_solve's speed.txt; white space between them, # comments, nan for none)", "path");
  tool.option("--range", o.range,
              "LO,HI: the values the colour map's blue and red ends stand for (beyond: the ends); empty: "
              "the range of the values in the slice", "value units");
}

int run_meshslice(const MeshSliceOptions& o, RunContext& ctx) {
  if (o.width < 16 || o.width > kMaxPixels) throw UsageError("--width must be within 16..16384 pixels");
  std::vector<double> given_window;
  if (!o.window.empty()) {
    given_window = parse_number_list(o.window, "--window");
    if (given_window.size() != 4 || !(given_window[0] < given_window[2]) ||
        !(given_window[1] < given_window[3]))
      throw UsageError("--window needs 4 numbers U0,V0,U1,V1 with U0 < U1 and V0 < V1 (world units)");
  }
  if (!o.colour.empty() && !o.values.empty()) throw UsageError("--colour and --values both colour the cells; give one");
  std::vector<double> given_range;
  if (!o.range.empty()) {
    if (o.colour.empty() && o.values.empty())
      throw UsageError("--range sets the colour map of --colour or --values; give one of them too");
    given_range = parse_number_list(o.range, "--range");
    if (given_range.size() != 2 || !(given_range[0] < given_range[1]))
      throw UsageError("--range needs two numbers LO,HI with LO < HI");
  }
  const int axis = o.axis[0] - 'x';
  int u, v;
  plane_axes(axis, u, v);
  AtomicOutput out(o.output, true);
  log::Stopwatch clock;

  Provenance provenance = run_provenance(ctx);
  Mesh mesh = read_lmsh(o.input, provenance);
  // The mesh's own record (which holds its history) is kept as it is, unparsed: a
  // picture must not fail on a provenance record some other writer left incomplete.
  if (!mesh.provenance.empty()) provenance.history.push_back(mesh.provenance);
  const std::string name = display_name(o.input);
  if (mesh.cell_count() == 0 || mesh.nodes.empty())
    throw BadInputError(name + ": the mesh has no cells, so there is nothing to slice");
  std::vector<double> values;
  if (!o.values.empty()) {
    if (is_std_stream(o.values) && is_std_stream(o.input))
      throw UsageError("--values and the mesh cannot both come from stdin; give the values file's path");
    const std::string text = read_input_bytes(o.values);
    provenance.inputs.push_back({o.values, sha256_hex(text.data(), text.size())});
    values = parse_cell_values(text, display_name(o.values));
    if (values.size() != mesh.cell_count())
      throw BadInputError(display_name(o.values) + " holds " + std::to_string(values.size()) + " values but " + name +
                          " has " + std::to_string(mesh.cell_count()) +
                          " cells; give one value per cell, in the mesh's cell order (from this mesh)");
  }
  log::debug("read " + std::to_string(mesh.cell_count()) + " cells, " +
             std::to_string(mesh.face_count()) + " faces in " + shown_number(clock.seconds()) + " s");

  std::array<double, 3> lo, hi;
  lo.fill(INFINITY), hi.fill(-INFINITY);
  for (const auto& p : mesh.nodes)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
  const std::string range = "[" + shown_number(lo[axis]) + ", " + shown_number(hi[axis]) + "]";
  const double at = std::isnan(o.at) ? 0.5 * (lo[axis] + hi[axis]) : o.at;
  if (!(at >= lo[axis] && at <= hi[axis]))
    throw UsageError("--at " + shown_number(at) + " is outside the mesh's range on " + axis_name(axis) + ", " +
                     range + "; give a position within it");

  clock = log::Stopwatch();
  const MeshSlice slice = slice_mesh(mesh, axis, at);
  const std::string plane = std::string(axis_name(axis)) + " = " + shown_number(at);
  if (slice.cells.empty())
    throw UsageError("the plane " + plane + " cuts no cell of " + name + " (its " + axis_name(axis) +
                     " range is " + range + "); choose another --at");
  log::debug("the plane " + plane + " cuts " + std::to_string(slice.cells_cut) + " cells and " +
             std::to_string(slice.faces_cut) + " faces (" + shown_number(clock.seconds()) + " s)");
  if (slice.nodes_on_plane)
    log::debug(std::to_string(slice.nodes_on_plane) + " nodes lie on the plane; they count as " +
               (slice.on_plane_counts_below ? "below" : "above") + " it, so the cells " +
               (slice.on_plane_counts_below ? "above" : "below") + " show them");

  SliceWindow w;
  if (!given_window.empty()) {
    w = {given_window[0], given_window[1], given_window[2], given_window[3]};
  } else {
    // The mesh's box with a margin of 1% of its larger side, so the outline shows.
    const double pad = 0.01 * std::max(hi[u] - lo[u], hi[v] - lo[v]);
    w = {lo[u] - pad, lo[v] - pad, hi[u] + pad, hi[v] + pad};
    if (!(w.u1 > w.u0) || !(w.v1 > w.v0))
      throw BadInputError(name + ": the mesh is flat in the " + axis_name(u) + axis_name(v) +
                          " plane; give a --window");
  }
  const double rows = std::round(o.width * (w.v1 - w.v0) / (w.u1 - w.u0));
  if (!(rows >= 1 && rows <= kMaxPixels))
    throw UsageError("the window " + shown_number(w.u0) + "," + shown_number(w.v0) + "," + shown_number(w.u1) + "," + shown_number(w.v1) +
                     " at --width " + std::to_string(o.width) + " would be " + shown_number(rows) +
                     " pixels high (1..16384); change --width or --window");
  const int height = static_cast<int>(rows);

  clock = log::Stopwatch();
  const bool by_value = !o.values.empty() || !o.colour.empty();
  const double* colour_range = given_range.empty() ? nullptr : given_range.data();
  SliceColouring colouring;
  if (!o.values.empty()) colouring = colour_by_values(slice, values, display_name(o.values), colour_range);
  else if (!o.colour.empty()) colouring = colour_by_field(mesh, slice, o.colour, colour_range);
  else colouring = colour_by_state(mesh, slice);
  std::uint64_t shown = 0;
  const RgbImage image = draw_slice(slice, colouring, w, o.width, height, &shown);
  if (shown == 0)
    log::warning("the window shows none of the " + std::to_string(slice.cells_cut) +
                 " cells cut; widen --window");
  if (by_value)
    log::debug("colour: " + colouring.by + " from " + shown_number(colouring.lo) + " (blue) to " + shown_number(colouring.hi) +
               " (red)");
  const std::string png = encode_png(
      image, {{"Software", std::string("levelmesh meshslice ") + levelmesh_version()},
              {"provenance", provenance.to_json()}});
  out.stream().write(png.data(), static_cast<std::streamsize>(png.size()));
  out.commit();
  log::debug("drew " + std::to_string(o.width) + "x" + std::to_string(height) + " pixels (" +
             shown_number(clock.seconds()) + " s)");

  auto& r = ctx.report;
  r["input"] = {{"path", o.input}, {"sha256", provenance.inputs.front().sha256}};
  r["cells"] = mesh.cell_count();
  r["faces"] = mesh.face_count();
  r["plane"] = {{"axis", o.axis},
                {"at", at},
                {"nodes_on_plane", slice.nodes_on_plane},
                {"nodes_on_plane_count_as", slice.on_plane_counts_below ? "below" : "above"}};
  r["image_axes"] = {axis_name(u), axis_name(v)};
  r["window"] = {w.u0, w.v0, w.u1, w.v1};
  r["width"] = o.width;
  r["height"] = height;
  r["cells_cut"] = slice.cells_cut;
  r["faces_cut"] = slice.faces_cut;
  r["segments"] = slice.segments.size();
  r["cells_shown"] = shown;
  r["colour"] = {{"by", colouring.by}};
  if (by_value) r["colour"]["range"] = {colouring.lo, colouring.hi};
  return 0;
}

}  // namespace lm
