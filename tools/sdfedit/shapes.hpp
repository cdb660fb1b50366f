// shapes.hpp — the analytic "virtual tools" of sdfedit: a shape kind with its
// parameters, a placement in the world, the zone its surface becomes, the exact
// signed distance (negative inside) and world bounds, and the parser of the one-line
// tool spec. Plain doubles, no OpenVDB.
//
// Spec syntax: whitespace-separated words, the first is the kind, the rest key=value:
//   sphere   r=R                 ball of radius R at the local origin
//   box      size=X,Y,Z [round=E] full edge lengths, centred; ROUND rounds the edges
//                                (0 <= E <= half the smallest edge; stays inside SIZE)
//   cylinder r=R h=H             capped, axis local +z, from z=-H/2 to z=+H/2
//   capsule  r=R h=H             points within R of the segment (0,0,-H/2)-(0,0,H/2)
//   cone     r1=A r2=B h=H       capped frustum: radius A at z=-H/2, B at z=+H/2
//                                (A, B >= 0, not both 0; either may be the larger)
//   torus    R=RC r=RT           circle of radius RC in the local xy plane, tube RT < RC
//   halfspace                    the solid local z <= 0 (outward normal +z)
//   stl PATH | stl path=PATH     a surface file; parsed only, no analytic distance
//   vdb PATH | vdb path=PATH     a level-set file; parsed only, no analytic distance
// Placement keys, valid for every kind (x_world = at + R * (scale * x_local)):
//   at=x,y,z                     translation (default 0,0,0)
//   rotate=ax,ay,az,degrees      rotation about a non-zero axis (right-hand rule)
//   axis=dx,dy,dz                the minimal rotation taking local +z to this direction
//                                (rotate= and axis= exclude each other)
//   scale=s                      uniform scale, s > 0
//   zone=NAME[:BCTYPE]           the zone the surface becomes; a NAME containing ':'
//                                needs the BCTYPE written (split at the last ':')
// Every number is finite; every key is given at most once. Errors are one-line
// UsageErrors naming the field and the fix; the caller prefixes the source.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "libcommon/numbers.hpp"

namespace lm {

using Vec3 = std::array<double, 3>;

enum class ShapeKind { Sphere, Box, Cylinder, Capsule, Cone, Torus, HalfSpace, Stl, Vdb };

// A similarity transform: x_world = translation + rotation * (scale * x_local).
struct Placement {
  Vec3 translation{0, 0, 0};
  std::array<double, 9> rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major, orthonormal, det +1
  double scale = 1;                                           // > 0

  // The inverse map: rotation^T * (world - translation) / scale.
  Vec3 to_local(const Vec3& world) const;
  // translation + rotation * (scale * local).
  Vec3 to_world(const Vec3& local) const;

  // Pure rotation by DEGREES about AXIS (any length > 0, right-hand rule).
  // Throws UsageError when AXIS is zero or not finite.
  static Placement from_axis_angle(const Vec3& axis, double degrees);
  // Pure rotation taking +z to DIRECTION (any length > 0) by the smallest angle;
  // the antiparallel case (-z) turns half a turn about x. Throws UsageError when
  // DIRECTION is zero or not finite.
  static Placement from_z_axis(const Vec3& direction);
};

// OUTER after INNER: compose(outer, inner).to_world(x) == outer.to_world(inner.to_world(x)).
Placement compose(const Placement& outer, const Placement& inner);

struct ShapeSpec {
  ShapeKind kind = ShapeKind::Sphere;
  std::string kind_name;         // the kind word as written ("sphere", ...)
  double radius = 0;             // sphere, cylinder, capsule: r; cone: r1; torus: tube r
  double radius2 = 0;            // cone: r2
  double height = 0;             // cylinder, capsule, cone: full length h along local z
  double major_radius = 0;       // torus: R
  double round = 0;              // box: edge radius (0: sharp)
  Vec3 size{0, 0, 0};            // box: full edge lengths
  std::string path;              // stl, vdb: the file
  Placement placement;           // local to world
  std::string zone, bc_type;     // empty when not given (the caller names the zone)

  // Exact Euclidean signed distance from WORLD to the surface, negative inside
  // (already multiplied by the placement's scale). Throws InternalError for Stl/Vdb.
  double distance(const Vec3& world) const;
  // The tight world axis-aligned box [LO, HI] of {x : distance(x) <= PAD}, PAD >= 0
  // (the solid grown by PAD). Halfspace: every bound is -/+infinity.
  // Throws InternalError for Stl/Vdb, or when PAD is negative or not finite.
  void bounds(double pad, Vec3& lo, Vec3& hi) const;
  // False for a halfspace, true for every other kind.
  bool bounded() const;
};

// Parses one tool spec (syntax above) into a validated ShapeSpec. Throws UsageError.
ShapeSpec parse_shape(const std::string& spec);

// (parse_number_list, for "x,y,z" fields, is in libcommon/numbers.hpp.)

// A copy of SPEC moved by OUTER after its own placement:
// x_world = outer.to_world(spec.placement.to_world(x_local)). Throws InternalError
// when OUTER's scale is not positive and finite.
ShapeSpec placed(const ShapeSpec& spec, const Placement& outer);

}  // namespace lm
