// octmesh_options.cpp — octmesh's command line, its parsers and the domain.
// Light: no OpenVDB, so the tests of these pieces compile fast.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "libcommon/errors.hpp"
#include "libcommon/numbers.hpp"
#include "tools/octmesh/octmesh.hpp"

namespace lm {
namespace {

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> items;
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, separator)) items.push_back(item);
  if (!text.empty() && text.back() == separator) items.push_back("");
  return items;
}

int parse_level(const std::string& text, const std::string& what) {
  const double v = parse_number(text, what);
  if (v != std::floor(v) || v < 0 || v > kMaxLevel)
    throw UsageError(what + ": level '" + text + "' must be a whole number from 0 to " + std::to_string(kMaxLevel));
  return int(v);
}

const char* const kSideNames[6] = {"xmin", "xmax", "ymin", "ymax", "zmin", "zmax"};

}  // namespace

void declare_octmesh_options(Tool& tool, OctmeshOptions& o) {
  tool.positionals("IN", o.inputs, "Input distance field (.vdb from stl2sdf, sdfedit or ffd); none or '-' is stdin");
  tool.option("-o,--output", o.output, "Output mesh (.lmsh; '-' is stdout)", "path");
  tool.option("--level", o.level,
              "Surface level: cells the surface passes through are refined to it; per zone as "
              "L,zone=L,... (e.g. 8,dust_hole=10)");
  tool.option("--domain", o.domain, "Domain box X0,Y0,Z0,X1,Y1,Z1; empty: the surface's box grown by --grow",
              "world units");
  tool.option("--grow", o.grow, "Domain = the surface's bounding box scaled about its centre by this factor (>= 1)");
  tool.option("--roots", o.roots,
              "Root boxes along the domain's longest side, the others following so roots are near cubes "
              "(0: the fewest whose boxes are within 1.25 of cubes)");
  tool.option("--boundary", o.boundary,
              "Zones of the domain's sides: side=name[:bctype],... with sides xmin..zmax or all; "
              "default farfield:pressure-far-field");
  tool.option("--seed-point", o.seed_point,
              "X,Y,Z: keep only the region that contains this point (as snappyHexMesh's locationInMesh); "
              "empty: every cell on the kept side", "world units");
  tool.choice("--keep", o.keep, {"fluid", "solid"}, "Which side of the surface to mesh (fluid: phi > 0)");
  tool.option("--cells-between-levels", o.cells_between_levels,
              "Cells of each level between two level changes (1: plain 2:1 balance), as snappy's nCellsBetweenLevels");
  tool.option("--surface-cells", o.surface_cells,
              "Cells of the surface level from the surface outward, the one it passes through counted "
              "(1: only the octants the surface passes through, as snappy; layermesh needs room for its layers "
              "and says how many)");
  tool.option("--region", o.regions,
              "Refinement region, repeatable: box:X0,Y0,Z0,X1,Y1,Z1:L, sphere:CX,CY,CZ,R:L, "
              "cylinder:X0,Y0,Z0,X1,Y1,Z1,R:L or wake:DX,DY,DZ,LENGTH:L (the surface's box swept LENGTH "
              "downstream along DX,DY,DZ); cells with their centre inside get level L");
  tool.option("--curvature", o.curvature,
              "Feature refinement: one more level where |laplacian(phi)| (the surface's curvature) times the "
              "cell edge exceeds this, repeatedly (e.g. 0.5; 0: off)");
  tool.option("--curvature-level", o.curvature_level, "Finest level the curvature may ask for (-1: the surface level + 2)");
  tool.option("--gap-cells", o.gap_cells,
              "Refine thin gaps and slots of the kept side until they are this many cells across "
              "(gaps up to the field's band width are seen; 0: off)");
  tool.option("--gap-level", o.gap_level, "Finest level the gaps may ask for (-1: the surface level + 2)");
  tool.option("--max-cells", o.max_cells, "Cell budget: over it, stop with exit 4 before building the mesh (0: none)");
  tool.option("--threads", o.threads, "Threads to use (0: all cores); the output is the same for any count");
  tool.option("--vtk", o.vtk, "Also write the mesh for ParaView (.vtu; cell fields level, zone, cut, phi)", "path");
}

LevelSpec parse_level_spec(const std::string& text) {
  LevelSpec spec;
  if (text.empty()) throw UsageError("--level: give a level, e.g. --level 6 or --level 6,tip=8");
  for (const std::string& item : split(text, ',')) {
    if (item.empty()) throw UsageError("--level '" + text + "': empty item; write L,zone=L,...");
    const auto eq = item.find('=');
    if (eq == std::string::npos) {
      if (spec.default_level >= 0) throw UsageError("--level '" + text + "': two default levels; name the zone of the second");
      spec.default_level = parse_level(item, "--level");
      continue;
    }
    const std::string zone = item.substr(0, eq);
    if (zone.empty() || !is_safe_zone_name(zone))
      throw UsageError("--level '" + text + "': '" + zone + "' is not a zone name ([A-Za-z0-9_.:-]+)");
    if (spec.by_zone.count(zone)) throw UsageError("--level '" + text + "': zone '" + zone + "' is given twice");
    spec.by_zone[zone] = parse_level(item.substr(eq + 1), "--level " + zone);
  }
  return spec;
}

std::array<Zone, 6> parse_boundary_spec(const std::string& text) {
  std::array<Zone, 6> sides;
  std::array<bool, 6> named{};
  Zone all{0, "farfield", "pressure-far-field"};
  bool all_given = false;
  if (!text.empty()) {
    for (const std::string& item : split(text, ',')) {
      const auto eq = item.find('=');
      if (eq == std::string::npos)
        throw UsageError("--boundary '" + item + "': write side=name[:bctype] with side xmin, xmax, ymin, ymax, zmin, zmax or all");
      const std::string side = item.substr(0, eq);
      SurfaceSpec zone_spec;
      try {
        // Same "NAME[:BCTYPE]" rules (and messages) as stl2sdf's surface zones.
        zone_spec = parse_surface_spec("-:" + item.substr(eq + 1));
      } catch (const UsageError& e) {
        throw UsageError("--boundary " + side + ": " + e.what());
      }
      if (zone_spec.zone.empty()) throw UsageError("--boundary " + side + ": give a zone name, e.g. " + side + "=inlet:velocity-inlet");
      Zone zone{0, zone_spec.zone, zone_spec.bc_type.empty() ? "wall" : zone_spec.bc_type};
      if (zone.bc_type == "interior") throw UsageError("--boundary " + side + ": 'interior' is not a boundary type");
      if (side == "all") {
        if (all_given) throw UsageError("--boundary: 'all' is given twice");
        all = zone;
        all_given = true;
        continue;
      }
      const auto* found = std::find_if(std::begin(kSideNames), std::end(kSideNames),
                                       [&](const char* s) { return side == s; });
      if (found == std::end(kSideNames))
        throw UsageError("--boundary: unknown side '" + side + "'; use xmin, xmax, ymin, ymax, zmin, zmax or all");
      const int s = int(found - std::begin(kSideNames));
      if (named[s]) throw UsageError("--boundary: side " + side + " is given twice");
      named[s] = true;
      sides[s] = zone;
    }
  }
  for (int s = 0; s < 6; ++s)
    if (!named[s]) sides[s] = all;
  // One name, one type: two sides may share a zone only with the same type.
  for (int s = 0; s < 6; ++s)
    for (int t = 0; t < s; ++t)
      if (sides[s].name == sides[t].name && sides[s].bc_type != sides[t].bc_type)
        throw UsageError("--boundary: zone '" + sides[s].name + "' is given two types (" + sides[t].bc_type +
                         " and " + sides[s].bc_type + ")");
  return sides;
}

bool RefinementRegion::contains(const std::array<double, 3>& p) const {
  switch (kind) {
    case Box:
      return p[0] >= a[0] && p[0] <= b[0] && p[1] >= a[1] && p[1] <= b[1] && p[2] >= a[2] && p[2] <= b[2];
    case Sphere: {
      const double dx = p[0] - a[0], dy = p[1] - a[1], dz = p[2] - a[2];
      return dx * dx + dy * dy + dz * dz <= radius * radius;
    }
    case Wake: {
      // Some t in [0, length] with p - t * direction inside the box.
      double t0 = 0, t1 = length;
      for (int k = 0; k < 3; ++k) {
        if (direction[k] == 0) {
          if (p[k] < a[k] || p[k] > b[k]) return false;
          continue;
        }
        double lo = (p[k] - b[k]) / direction[k], hi = (p[k] - a[k]) / direction[k];
        if (lo > hi) std::swap(lo, hi);
        t0 = std::max(t0, lo);
        t1 = std::min(t1, hi);
      }
      return t0 <= t1;
    }
    case Cylinder: {
      double axis[3], rel[3], len2 = 0, t = 0;
      for (int k = 0; k < 3; ++k) {
        axis[k] = b[k] - a[k];
        rel[k] = p[k] - a[k];
        len2 += axis[k] * axis[k];
        t += rel[k] * axis[k];
      }
      if (t < 0 || t > len2) return false;
      t /= len2;
      double d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += (rel[k] - t * axis[k]) * (rel[k] - t * axis[k]);
      return d2 <= radius * radius;
    }
  }
  return false;
}

void RefinementRegion::bounds(std::array<double, 3>& lo, std::array<double, 3>& hi) const {
  for (int k = 0; k < 3; ++k) {
    switch (kind) {
      case Box:
        lo[k] = a[k], hi[k] = b[k];
        break;
      case Sphere:
        lo[k] = a[k] - radius, hi[k] = a[k] + radius;
        break;
      case Cylinder:
        lo[k] = std::min(a[k], b[k]) - radius, hi[k] = std::max(a[k], b[k]) + radius;
        break;
      case Wake:
        lo[k] = std::min(a[k], a[k] + length * direction[k]);
        hi[k] = std::max(b[k], b[k] + length * direction[k]);
        break;
    }
  }
}

double RefinementRegion::volume() const {
  const double pi = 3.14159265358979323846;
  switch (kind) {
    case Box:
      return (b[0] - a[0]) * (b[1] - a[1]) * (b[2] - a[2]);
    case Sphere:
      return 4.0 / 3.0 * pi * radius * radius * radius;
    case Cylinder: {
      double len2 = 0;
      for (int k = 0; k < 3; ++k) len2 += (b[k] - a[k]) * (b[k] - a[k]);
      return pi * radius * radius * std::sqrt(len2);
    }
    case Wake: {
      // The box plus the prism its shadow sweeps: length times its projected area.
      const double e[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      const double shadow = std::fabs(direction[0]) * e[1] * e[2] + std::fabs(direction[1]) * e[0] * e[2] +
                            std::fabs(direction[2]) * e[0] * e[1];
      return e[0] * e[1] * e[2] + length * shadow;
    }
  }
  return 0;
}

RefinementRegion parse_region(const std::string& text) {
  const std::string what = "--region '" + text + "'";
  const auto first = text.find(':'), last = text.rfind(':');
  if (first == std::string::npos || first == last)
    throw UsageError(what + ": write box:X0,Y0,Z0,X1,Y1,Z1:L, sphere:CX,CY,CZ,R:L or cylinder:X0,Y0,Z0,X1,Y1,Z1,R:L");
  const std::string kind = text.substr(0, first);
  const std::vector<double> v = parse_number_list(text.substr(first + 1, last - first - 1), what);
  RefinementRegion r;
  r.level = parse_level(text.substr(last + 1), what);
  if (kind == "box") {
    if (v.size() != 6) throw UsageError(what + ": a box takes 6 numbers X0,Y0,Z0,X1,Y1,Z1");
    r.kind = RefinementRegion::Box;
    r.a = {v[0], v[1], v[2]};
    r.b = {v[3], v[4], v[5]};
    for (int k = 0; k < 3; ++k)
      if (!(r.a[k] < r.b[k])) throw UsageError(what + ": the box's minimum must be below its maximum on every axis");
  } else if (kind == "sphere") {
    if (v.size() != 4) throw UsageError(what + ": a sphere takes 4 numbers CX,CY,CZ,R");
    r.kind = RefinementRegion::Sphere;
    r.a = {v[0], v[1], v[2]};
    r.radius = v[3];
  } else if (kind == "cylinder") {
    if (v.size() != 7) throw UsageError(what + ": a cylinder takes 7 numbers X0,Y0,Z0,X1,Y1,Z1,R");
    r.kind = RefinementRegion::Cylinder;
    r.a = {v[0], v[1], v[2]};
    r.b = {v[3], v[4], v[5]};
    r.radius = v[6];
    if (r.a == r.b) throw UsageError(what + ": the cylinder's axis has zero length");
  } else if (kind == "wake") {
    if (v.size() != 4) throw UsageError(what + ": a wake takes 4 numbers DX,DY,DZ,LENGTH");
    r.kind = RefinementRegion::Wake;
    const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(norm > 0)) throw UsageError(what + ": the wake's direction has zero length");
    r.direction = {v[0] / norm, v[1] / norm, v[2] / norm};
    r.length = v[3];
    if (!(r.length > 0)) throw UsageError(what + ": the wake's length must be positive");
  } else {
    throw UsageError(what + ": unknown region kind '" + kind + "'; use box, sphere, cylinder or wake");
  }
  if ((r.kind == RefinementRegion::Sphere || r.kind == RefinementRegion::Cylinder) && !(r.radius > 0))
    throw UsageError(what + ": the radius must be positive");
  return r;
}

double OctmeshDomain::cell_edge(int axis, int level) const { return std::ldexp(root_extent[axis], -level); }

namespace {
// Worst ratio of two edges of one root box for ROOTS along the longest side.
double root_aspect(const std::array<double, 3>& lo, const std::array<double, 3>& hi, int roots) {
  const OctmeshDomain d = make_domain(lo, hi, roots);
  const auto& e = d.root_extent;
  return std::max({e[0], e[1], e[2]}) / std::min({e[0], e[1], e[2]});
}
}  // namespace

int automatic_roots(const std::array<double, 3>& lo, const std::array<double, 3>& hi) {
  // The fewest roots whose boxes are within 1.25 of cubes, else the best of 1..16.
  int best = 1;
  double best_aspect = root_aspect(lo, hi, 1);
  for (int n = 1; n <= 16; ++n) {
    const double aspect = root_aspect(lo, hi, n);
    if (aspect <= 1.25) return n;
    if (aspect < best_aspect - 1e-12) best = n, best_aspect = aspect;
  }
  return best;
}

OctmeshDomain make_domain(const std::array<double, 3>& lo, const std::array<double, 3>& hi, int roots) {
  if (roots < 1) throw UsageError("--roots must be at least 1");
  OctmeshDomain d;
  d.lo = lo;
  d.hi = hi;
  double longest = 0;
  for (int a = 0; a < 3; ++a) longest = std::max(longest, hi[a] - lo[a]);
  const double root = longest / roots;
  std::uint32_t n[3];
  for (int a = 0; a < 3; ++a) {
    n[a] = std::uint32_t(std::max(1.0, std::round((hi[a] - lo[a]) / root)));
    d.root_extent[a] = (hi[a] - lo[a]) / n[a];
  }
  d.brick = Brick{n[0], n[1], n[2]};
  return d;
}

}  // namespace lm
