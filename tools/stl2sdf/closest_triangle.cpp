#include "tools/stl2sdf/closest_triangle.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "libcommon/errors.hpp"

namespace lm {
namespace {

using V3 = std::array<double, 3>;
inline V3 minus(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline double dot3(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline V3 cross3(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Squared distance from P to segment AB.
double point_segment_distance2(const V3& p, const V3& a, const V3& b) {
  const V3 ab = minus(b, a), ap = minus(p, a);
  const double len2 = dot3(ab, ab);
  double t = len2 > 0 ? dot3(ap, ab) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  const V3 d{ap[0] - t * ab[0], ap[1] - t * ab[1], ap[2] - t * ab[2]};
  return dot3(d, d);
}

double point_triangle_distance2(const V3& p, const V3& a, const V3& b, const V3& c) {
  // Inside the prism over the triangle: the distance to the plane. Otherwise the
  // closest point is on the boundary: the nearest of the three edges.
  const V3 n = cross3(minus(b, a), minus(c, a));
  const double n2 = dot3(n, n);
  if (n2 > 0) {
    const bool inside = dot3(cross3(minus(b, a), minus(p, a)), n) >= 0 &&
                        dot3(cross3(minus(c, b), minus(p, b)), n) >= 0 &&
                        dot3(cross3(minus(a, c), minus(p, c)), n) >= 0;
    if (inside) {
      const double h = dot3(minus(p, a), n);
      return h * h / n2;
    }
  }
  return std::min({point_segment_distance2(p, a, b), point_segment_distance2(p, b, c),
                   point_segment_distance2(p, c, a)});
}

// A sphere around each triangle (its corners' centroid and the farthest corner):
// |p - centre| - radius >= best rules a triangle out for the price of one square
// root, and most triangles a query visits are ruled out so.
struct BoundingSphere {
  float x, y, z, r;
};

// The triangle's plane as unit normal and offset: the distance to the plane is a
// lower bound of the distance to the triangle, and near a smooth surface it rules
// out almost every neighbour of the closest triangle with one dot product.
struct Plane {
  double nx, ny, nz, offset;  // all zero for a degenerate triangle (no bound)
};

struct Query {
  const std::vector<V3>* points;
  const std::vector<std::array<std::uint32_t, 3>>* triangles;
  const BoundingSphere* spheres;
  const Plane* planes;
  V3 p;
  double best2;
  std::int32_t best;
  float margin;  // covers the float rounding of the query point in Embree's culling
};

bool visit(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<Query*>(args->userPtr);
  const BoundingSphere& b = q->spheres[args->primID];
  const double cx = q->p[0] - b.x, cy = q->p[1] - b.y, cz = q->p[2] - b.z;
  const double reach = std::sqrt(cx * cx + cy * cy + cz * cz) - b.r;
  if (reach > 0 && reach * reach > q->best2 * (1 + 1e-6)) return false;
  const Plane& pl = q->planes[args->primID];
  const double h = pl.nx * q->p[0] + pl.ny * q->p[1] + pl.nz * q->p[2] - pl.offset;
  if (h * h > q->best2 * (1 + 1e-9)) return false;
  const auto& t = (*q->triangles)[args->primID];
  const auto& P = *q->points;
  const double d2 = point_triangle_distance2(q->p, P[t[0]], P[t[1]], P[t[2]]);
  const auto id = static_cast<std::int32_t>(args->primID);
  if (d2 < q->best2 || (d2 == q->best2 && id < q->best)) {
    q->best2 = d2;
    q->best = id;
    // Shrink the search, rounding up so that float culling never drops an equal.
    const float r = static_cast<float>(std::sqrt(d2)) + q->margin;
    if (r < args->query->radius) {
      args->query->radius = r;
      return true;
    }
  }
  return false;
}

}  // namespace

double point_triangle_distance(const V3& p, const V3& a, const V3& b, const V3& c) {
  return std::sqrt(point_triangle_distance2(p, a, b, c));
}

struct ClosestTriangle::Impl {
  std::vector<BoundingSphere> spheres;
  std::vector<Plane> planes;
  const std::vector<V3>* points;
  const std::vector<std::array<std::uint32_t, 3>>* triangles;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
};

ClosestTriangle::ClosestTriangle(const std::vector<V3>& points,
                                 const std::vector<std::array<std::uint32_t, 3>>& triangles)
    : impl_(std::make_unique<Impl>()) {
  impl_->points = &points;
  impl_->triangles = &triangles;
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw InternalError("Embree could not create a device");
  impl_->scene = rtcNewScene(impl_->device);
  // Default (medium) quality: HIGH, with spatial splits, cost more to build than
  // all the queries together (measured with callgrind on the blade).
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                         RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                         points.size()));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0,
                                                            RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                            triangles.size()));
  if (!vb || !ib) throw ResourceError("Embree could not allocate the triangle buffers");
  for (std::size_t i = 0; i < points.size(); ++i)
    for (int a = 0; a < 3; ++a) vb[3 * i + a] = static_cast<float>(points[i][a]);
  impl_->spheres.resize(triangles.size());
  impl_->planes.resize(triangles.size());
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    for (int a = 0; a < 3; ++a) ib[3 * i + a] = triangles[i][a];
    V3 c{0, 0, 0};
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) c[a] += points[triangles[i][k]][a] / 3;
    double r2 = 0;
    for (int k = 0; k < 3; ++k) {
      const V3 d = minus(points[triangles[i][k]], c);
      r2 = std::max(r2, dot3(d, d));
    }
    const auto& A = points[triangles[i][0]];
    const V3 n = cross3(minus(points[triangles[i][1]], A), minus(points[triangles[i][2]], A));
    const double len = std::sqrt(dot3(n, n));
    impl_->planes[i] = len > 0 ? Plane{n[0] / len, n[1] / len, n[2] / len, dot3(n, A) / len}
                               : Plane{0, 0, 0, 0};
    // Rounded outward: the sphere must contain the triangle despite float storage.
    impl_->spheres[i] = {static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2]),
                         static_cast<float>(std::sqrt(r2) * (1 + 1e-5) + 1e-5 * (std::abs(c[0]) + std::abs(c[1]) + std::abs(c[2])) + 1e-6)};
  }
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(impl_->scene);
}

ClosestTriangle::~ClosestTriangle() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

double ClosestTriangle::distance(const V3& p, double radius, std::int32_t& triangle) const {
  // A float keeps 24 bits: the query point moves by up to 2^-24 of its magnitude.
  const float margin = static_cast<float>(
      1e-6 * (std::abs(p[0]) + std::abs(p[1]) + std::abs(p[2]) + radius) + 1e-6);
  // Only triangles within RADIUS count: Embree also visits triangles whose boxes
  // merely touch the sphere.
  const double limit = radius + margin;
  Query q{impl_->points, impl_->triangles, impl_->spheres.data(), impl_->planes.data(), p, limit * limit, -1, margin};
  RTCPointQuery query;
  query.x = static_cast<float>(p[0]);
  query.y = static_cast<float>(p[1]);
  query.z = static_cast<float>(p[2]);
  query.time = 0;
  query.radius = static_cast<float>(radius) + margin;
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(impl_->scene, &query, &context, visit, &q);
  triangle = q.best;
  return q.best < 0 ? std::numeric_limits<double>::infinity() : std::sqrt(q.best2);
}

}  // namespace lm
