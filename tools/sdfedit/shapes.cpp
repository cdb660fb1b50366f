#include "tools/sdfedit/shapes.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <sstream>

#include "formats/zones.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/numbers.hpp"

namespace lm {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string number_text(double v) {
  std::ostringstream os;
  os.precision(12);
  os << v;
  return os.str();
}

// Unit vector along V, computed without underflow; false when V is zero or not finite.
bool unit(const Vec3& v, Vec3& out) {
  const double m = std::max({std::fabs(v[0]), std::fabs(v[1]), std::fabs(v[2])});
  if (!(m > 0) || !std::isfinite(m)) return false;
  const Vec3 w{v[0] / m, v[1] / m, v[2] / m};
  const double n = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  out = {w[0] / n, w[1] / n, w[2] / n};
  return true;
}

// Rotation by ANGLE (radians) about the unit vector K (Rodrigues), row-major.
std::array<double, 9> rodrigues(const Vec3& k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle), t = 1 - c;
  return {c + t * k[0] * k[0],        t * k[0] * k[1] - s * k[2], t * k[0] * k[2] + s * k[1],
          t * k[1] * k[0] + s * k[2], c + t * k[1] * k[1],        t * k[1] * k[2] - s * k[0],
          t * k[2] * k[0] - s * k[1], t * k[2] * k[1] + s * k[0], c + t * k[2] * k[2]};
}

// Squared distance from (PX, PY) to the 2D segment (AX, AY)-(BX, BY).
double segment_distance2(double px, double py, double ax, double ay, double bx, double by) {
  const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((px - ax) * dx + (py - ay) * dy) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  const double ex = px - (ax + t * dx), ey = py - (ay + t * dy);
  return ex * ex + ey * ey;
}

// Signed distance of the capped cone in its meridian half-plane (RHO >= 0, Z): the
// solid is the trapezoid (0,-hh) (r1,-hh) (r2,hh) (0,hh); its boundary in the
// half-plane is the bottom, slant and top segments (the axis side is not boundary).
// For a solid of revolution the nearest surface point lies in the point's meridian.
double cone_distance(double rho, double z, double r1, double r2, double hh) {
  const double d2 = std::min({segment_distance2(rho, z, 0, -hh, r1, -hh),
                              segment_distance2(rho, z, r1, -hh, r2, hh),
                              segment_distance2(rho, z, 0, hh, r2, hh)});
  const double radius_at_z = r1 + (r2 - r1) * (z + hh) / (2 * hh);
  const bool inside = std::fabs(z) <= hh && rho <= radius_at_z;
  return inside ? -std::sqrt(d2) : std::sqrt(d2);
}

// Distance in local coordinates (before the placement's scale).
double local_distance(const ShapeSpec& s, const Vec3& p) {
  const double rho = std::hypot(p[0], p[1]);
  const double hh = s.height / 2;
  switch (s.kind) {
    case ShapeKind::Sphere:
      return std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) - s.radius;
    case ShapeKind::Box: {
      // The rounded box is the box shrunk by ROUND, grown by a ball of radius ROUND.
      double outside2 = 0, inside = -std::numeric_limits<double>::infinity();
      for (int k = 0; k < 3; ++k) {
        const double q = std::fabs(p[k]) - (s.size[k] / 2 - s.round);
        outside2 += q > 0 ? q * q : 0;
        inside = std::max(inside, q);
      }
      return std::sqrt(outside2) + std::min(inside, 0.0) - s.round;
    }
    case ShapeKind::Cylinder: {
      const double qr = rho - s.radius, qz = std::fabs(p[2]) - hh;
      return std::hypot(std::max(qr, 0.0), std::max(qz, 0.0)) + std::min(std::max(qr, qz), 0.0);
    }
    case ShapeKind::Capsule: {
      const double dz = p[2] - std::clamp(p[2], -hh, hh);
      return std::hypot(rho, dz) - s.radius;
    }
    case ShapeKind::Cone:
      return cone_distance(rho, p[2], s.radius, s.radius2, hh);
    case ShapeKind::Torus:
      return std::hypot(rho - s.major_radius, p[2]) - s.radius;
    case ShapeKind::HalfSpace:
      return p[2];
    case ShapeKind::Stl:
    case ShapeKind::Vdb:
      break;
  }
  throw InternalError("sdfedit: " + s.kind_name + " tool '" + shown(s.path) +
                      "' has no analytic distance; it must be converted first (a bug: please report it)");
}

// Support function of the local solid: max of U . x over the solid (U unit length).
// Every solid here is convex or (torus) a Minkowski sum circle + ball, whose extents
// equal its convex hull's, so the bounds built from this are tight.
double support(const ShapeSpec& s, const Vec3& u) {
  const double uxy = std::hypot(u[0], u[1]), uz = std::fabs(u[2]);
  const double hh = s.height / 2;
  switch (s.kind) {
    case ShapeKind::Sphere:
      return s.radius;
    case ShapeKind::Box:
      return std::fabs(u[0]) * (s.size[0] / 2 - s.round) + std::fabs(u[1]) * (s.size[1] / 2 - s.round) +
             uz * (s.size[2] / 2 - s.round) + s.round;
    case ShapeKind::Cylinder:
      return s.radius * uxy + hh * uz;
    case ShapeKind::Capsule:
      return hh * uz + s.radius;
    case ShapeKind::Cone:
      return std::max(s.radius * uxy - hh * u[2], s.radius2 * uxy + hh * u[2]);
    case ShapeKind::Torus:
      return s.major_radius * uxy + s.radius;
    default:
      throw InternalError("sdfedit: support() of an unbounded or file tool (a bug: please report it)");
  }
}

struct KindInfo {
  const char* name;
  ShapeKind kind;
  std::vector<std::string> keys;  // the kind's own keys (placement keys are added)
};

const std::vector<KindInfo>& kind_table() {
  static const std::vector<KindInfo> table = {
      {"sphere", ShapeKind::Sphere, {"r"}},
      {"box", ShapeKind::Box, {"size", "round"}},
      {"cylinder", ShapeKind::Cylinder, {"r", "h"}},
      {"capsule", ShapeKind::Capsule, {"r", "h"}},
      {"cone", ShapeKind::Cone, {"r1", "r2", "h"}},
      {"torus", ShapeKind::Torus, {"R", "r"}},
      {"halfspace", ShapeKind::HalfSpace, {}},
      {"stl", ShapeKind::Stl, {"path"}},
      {"vdb", ShapeKind::Vdb, {"path"}},
  };
  return table;
}

const std::vector<std::string> kPlacementKeys = {"at", "rotate", "axis", "scale", "zone"};

// The key=value words of one spec, with the checks that need the kind.
class Fields {
 public:
  Fields(std::string kind, std::map<std::string, std::string> values)
      : kind_(std::move(kind)), values_(std::move(values)) {}

  bool has(const std::string& key) const { return values_.count(key) != 0; }

  // The numbers of KEY=..., exactly N of them; EXAMPLE is a valid value for messages.
  std::vector<double> numbers(const std::string& key, std::size_t n, const std::string& example) const {
    const auto& text = require(key, example);
    auto v = parse_number_list(text, kind_ + ": " + key);
    if (v.size() != n)
      throw UsageError(kind_ + ": " + key + "=" + shown(text) + " needs " + std::to_string(n) +
                       (n == 1 ? " number" : " comma-separated numbers") + " (e.g. " + key + "=" + example + ")");
    return v;
  }

  // KEY=... as one number that must be > 0 (or >= 0 when ZERO_OK).
  // NOUN names what the value is in messages ("length", "number").
  double length(const std::string& key, const std::string& example, bool zero_ok = false,
                const std::string& noun = "length") const {
    const double v = numbers(key, 1, example)[0];
    if (v < 0 || (!zero_ok && v == 0))
      throw UsageError(kind_ + ": " + key + "=" + shown(values_.at(key)) + " must be a " +
                       (zero_ok ? noun + " >= 0" : "positive " + noun) + " (e.g. " + key + "=" + example + ")");
    return v;
  }

  const std::string& require(const std::string& key, const std::string& example) const {
    auto it = values_.find(key);
    if (it == values_.end())
      throw UsageError(kind_ + ": missing " + key + "= (e.g. " + key + "=" + example + ")");
    return it->second;
  }

  const std::string& kind() const { return kind_; }

 private:
  std::string kind_;
  std::map<std::string, std::string> values_;
};

void parse_placement(const Fields& f, Placement& p) {
  const std::string& k = f.kind();
  if (f.has("rotate") && f.has("axis"))
    throw UsageError(k + ": rotate= and axis= cannot be combined; give one of them (axis= aligns local +z)");
  if (f.has("rotate")) {
    const auto v = f.numbers("rotate", 4, "0,0,1,90");
    Vec3 axis;
    if (!unit({v[0], v[1], v[2]}, axis))
      throw UsageError(k + ": rotate=" + shown(f.require("rotate", "")) +
                       " has a zero-length axis; give ax,ay,az,degrees with a non-zero axis (e.g. rotate=0,0,1,90)");
    p = Placement::from_axis_angle(axis, v[3]);
  }
  if (f.has("axis")) {
    const auto v = f.numbers("axis", 3, "1,0,0");
    Vec3 dir;
    if (!unit({v[0], v[1], v[2]}, dir))
      throw UsageError(k + ": axis=" + shown(f.require("axis", "")) +
                       " is a zero vector; give the direction of local +z (e.g. axis=1,0,0)");
    p = Placement::from_z_axis(dir);
  }
  if (f.has("at")) {
    const auto v = f.numbers("at", 3, "1,2,3");
    p.translation = {v[0], v[1], v[2]};
  }
  if (f.has("scale")) p.scale = f.length("scale", "2", false, "factor");
}

void parse_zone(const std::string& kind, const std::string& text, ShapeSpec& s) {
  const auto colon = text.rfind(':');
  s.zone = colon == std::string::npos ? text : text.substr(0, colon);
  if (colon != std::string::npos) {
    s.bc_type = text.substr(colon + 1);
    const auto& types = fluent_bc_types();
    if (std::find(types.begin(), types.end(), s.bc_type) == types.end())
      throw UsageError(kind + ": zone=" + shown(text) + ": '" + shown(s.bc_type) +
                       "' is not a FLUENT boundary type; write zone=NAME[:BCTYPE] with BCTYPE e.g. wall, "
                       "velocity-inlet, pressure-outlet, symmetry");
  }
  if (!is_safe_zone_name(s.zone))
    throw UsageError(kind + ": zone=" + shown(text) + ": zone name '" + shown(s.zone) +
                     "' must be non-empty and use only letters, digits and _ . : - (e.g. zone=dust_hole:wall)");
}

}  // namespace

Vec3 Placement::to_local(const Vec3& world) const {
  const Vec3 d{world[0] - translation[0], world[1] - translation[1], world[2] - translation[2]};
  const auto& r = rotation;
  return {(r[0] * d[0] + r[3] * d[1] + r[6] * d[2]) / scale, (r[1] * d[0] + r[4] * d[1] + r[7] * d[2]) / scale,
          (r[2] * d[0] + r[5] * d[1] + r[8] * d[2]) / scale};
}

Vec3 Placement::to_world(const Vec3& local) const {
  const auto& r = rotation;
  const Vec3 x{scale * local[0], scale * local[1], scale * local[2]};
  return {translation[0] + r[0] * x[0] + r[1] * x[1] + r[2] * x[2],
          translation[1] + r[3] * x[0] + r[4] * x[1] + r[5] * x[2],
          translation[2] + r[6] * x[0] + r[7] * x[1] + r[8] * x[2]};
}

Placement Placement::from_axis_angle(const Vec3& axis, double degrees) {
  Vec3 k;
  if (!unit(axis, k) || !std::isfinite(degrees))
    throw UsageError("rotation axis must be a finite non-zero vector and the angle finite (e.g. 0,0,1,90)");
  Placement p;
  p.rotation = rodrigues(k, degrees * kPi / 180);
  return p;
}

Placement Placement::from_z_axis(const Vec3& direction) {
  Vec3 d;
  if (!unit(direction, d)) throw UsageError("axis direction must be a finite non-zero vector (e.g. 1,0,0)");
  Placement p;
  // Rotation axis z x d = (-dy, dx, 0), angle atan2(|z x d|, z . d): stable near +-z.
  const double s = std::hypot(d[0], d[1]);
  if (s == 0) {
    if (d[2] < 0) p.rotation = {1, 0, 0, 0, -1, 0, 0, 0, -1};  // half a turn about x
    return p;
  }
  p.rotation = rodrigues({-d[1] / s, d[0] / s, 0}, std::atan2(s, d[2]));
  return p;
}

Placement compose(const Placement& outer, const Placement& inner) {
  Placement p;
  const auto& a = outer.rotation;
  const auto& b = inner.rotation;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) p.rotation[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
  p.scale = outer.scale * inner.scale;
  // outer(inner(0)) is the new translation.
  p.translation = outer.to_world(inner.translation);
  return p;
}

double ShapeSpec::distance(const Vec3& world) const {
  return placement.scale * local_distance(*this, placement.to_local(world));
}

bool ShapeSpec::bounded() const { return kind != ShapeKind::HalfSpace; }

void ShapeSpec::bounds(double pad, Vec3& lo, Vec3& hi) const {
  if (!(pad >= 0) || !std::isfinite(pad))
    throw InternalError("sdfedit: bounds() given pad " + number_text(pad) + " (a bug: please report it)");
  if (kind == ShapeKind::Stl || kind == ShapeKind::Vdb)
    throw InternalError("sdfedit: " + kind_name + " tool '" + shown(path) +
                        "' has no analytic bounds; it must be converted first (a bug: please report it)");
  const double inf = std::numeric_limits<double>::infinity();
  if (kind == ShapeKind::HalfSpace) {
    lo = {-inf, -inf, -inf};
    hi = {inf, inf, inf};
    return;
  }
  // World extent along e_i: translation_i + scale * support(R^T e_i) + pad, R^T e_i = row i.
  const auto& r = placement.rotation;
  for (int i = 0; i < 3; ++i) {
    const Vec3 u{r[3 * i], r[3 * i + 1], r[3 * i + 2]};
    const Vec3 v{-u[0], -u[1], -u[2]};
    hi[i] = placement.translation[i] + placement.scale * support(*this, u) + pad;
    lo[i] = placement.translation[i] - placement.scale * support(*this, v) - pad;
  }
}

ShapeSpec parse_shape(const std::string& spec) {
  std::vector<std::string> words;
  std::string word;
  for (unsigned char c : spec + " ") {
    if (std::isspace(c)) {
      if (!word.empty()) words.push_back(word);
      word.clear();
    } else {
      word += static_cast<char>(c);
    }
  }
  if (words.empty()) throw UsageError("empty tool spec; start with a shape kind (e.g. 'sphere r=0.5')");

  const auto& table = kind_table();
  auto info = std::find_if(table.begin(), table.end(), [&](const KindInfo& k) { return words[0] == k.name; });
  if (info == table.end())
    throw UsageError("unknown tool shape '" + shown(words[0]) +
                     "'; use one of sphere, box, cylinder, capsule, cone, torus, halfspace, stl, vdb");
  const std::string kind = info->name;
  std::vector<std::string> keys = info->keys;
  keys.insert(keys.end(), kPlacementKeys.begin(), kPlacementKeys.end());
  const bool is_file = info->kind == ShapeKind::Stl || info->kind == ShapeKind::Vdb;

  std::map<std::string, std::string> values;
  for (std::size_t i = 1; i < words.size(); ++i) {
    const std::string& w = words[i];
    const auto eq = w.find('=');
    std::string key, value;
    if (eq == std::string::npos) {
      if (!is_file)
        throw UsageError(kind + ": unexpected word '" + shown(w) + "'; write parameters as key=value (e.g. " +
                         (keys[0] == "at" ? std::string("at=0,0,1") : keys[0] + "=1") + ")");
      key = "path";  // the bare word of stl/vdb
      value = w;
    } else {
      key = w.substr(0, eq);
      value = w.substr(eq + 1);
      if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
        std::string list;
        for (const auto& k : keys) list += (list.empty() ? "" : ", ") + k;
        throw UsageError(kind + ": unknown key '" + shown(key) + "' in '" + shown(w) + "'; valid keys are " + list);
      }
    }
    if (values.count(key))
      throw UsageError(kind + ": " + key + "= is given twice (in '" + shown(w) + "'); give it once");
    values[key] = value;
  }

  const Fields f(kind, values);
  ShapeSpec s;
  s.kind = info->kind;
  s.kind_name = kind;
  switch (s.kind) {
    case ShapeKind::Sphere:
      s.radius = f.length("r", "0.5");
      break;
    case ShapeKind::Box: {
      const auto v = f.numbers("size", 3, "2,1,1");
      if (std::min({v[0], v[1], v[2]}) <= 0)
        throw UsageError(kind + ": size=" + shown(f.require("size", "")) +
                         " must be three positive edge lengths (e.g. size=2,1,1)");
      s.size = {v[0], v[1], v[2]};
      if (f.has("round")) {
        s.round = f.length("round", "0.1", true);
        const double limit = std::min({v[0], v[1], v[2]}) / 2;
        if (s.round > limit)
          throw UsageError(kind + ": round=" + shown(f.require("round", "")) +
                           " is larger than half the smallest edge; use round <= " + number_text(limit));
      }
      break;
    }
    case ShapeKind::Cylinder:
    case ShapeKind::Capsule:
      s.radius = f.length("r", "0.3");
      s.height = f.length("h", "2");
      break;
    case ShapeKind::Cone:
      s.radius = f.length("r1", "0.5", true);
      s.radius2 = f.length("r2", "0.1", true);
      s.height = f.length("h", "2");
      if (s.radius == 0 && s.radius2 == 0)
        throw UsageError(kind + ": r1=0 and r2=0 leave no solid; give at least one positive radius (e.g. r1=0.5 r2=0)");
      break;
    case ShapeKind::Torus:
      s.major_radius = f.length("R", "1");
      s.radius = f.length("r", "0.2");
      if (s.radius >= s.major_radius)
        throw UsageError(kind + ": r=" + shown(f.require("r", "")) + " must be smaller than R=" +
                         shown(f.require("R", "")) + " (a ring torus; e.g. R=1 r=0.2)");
      break;
    case ShapeKind::HalfSpace:
      break;
    case ShapeKind::Stl:
    case ShapeKind::Vdb:
      if (!f.has("path"))
        throw UsageError(kind + ": missing the file path; write '" + kind + " part." + kind + "' or path=part." + kind);
      s.path = f.require("path", "");
      if (s.path.empty())
        throw UsageError(kind + ": path= is empty; give the file (e.g. '" + kind + " part." + kind + "')");
      break;
  }
  parse_placement(f, s.placement);
  if (f.has("zone")) parse_zone(kind, f.require("zone", ""), s);
  return s;
}

ShapeSpec placed(const ShapeSpec& spec, const Placement& outer) {
  if (!(outer.scale > 0) || !std::isfinite(outer.scale))
    throw InternalError("sdfedit: placed() given scale " + number_text(outer.scale) + " (a bug: please report it)");
  ShapeSpec s = spec;
  s.placement = compose(outer, spec.placement);
  return s;
}

}  // namespace lm
