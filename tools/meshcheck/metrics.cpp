// metrics.cpp — the formulas of ../shared/docs/METRICS.md; see metrics.hpp.
//
// The OpenFOAM parts are written operation by operation as v1912 evaluates
// them (its vector operators: a&b = ax*bx + ay*by + az*bz left to right,
// s*v and v/s component-wise, mag = sqrt(a&a)), because checkMesh's maxima
// and sums are what the results are compared with, and reordering a sum or
// turning (1/3)*x/y into x/(3y) moves the last bits.
#include "tools/meshcheck/metrics.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "libcommon/errors.hpp"

namespace lm {
namespace {

using V3 = std::array<double, 3>;

constexpr double kPi = 3.14159265358979323846;  // OpenFOAM constant::mathematical::pi
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kVGreat = 1e300;

inline V3 add(const V3& a, const V3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
inline V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline V3 mul(double s, const V3& a) { return {s * a[0], s * a[1], s * a[2]}; }
inline V3 div(const V3& a, double s) { return {a[0] / s, a[1] / s, a[2] / s}; }
inline void add_to(V3& a, const V3& b) { a[0] += b[0]; a[1] += b[1]; a[2] += b[2]; }
inline double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double mag(const V3& a) { return std::sqrt(dot(a, a)); }
// OpenFOAM's radToDeg: rad*180/pi in that order.
inline double rad_to_deg(double rad) { return rad * 180.0 / kPi; }

// Fixed blocks; every element is computed by exactly one task, so the split
// (and the thread count) cannot change a result.
template <class Body>
void for_blocks(std::size_t n, std::size_t grain, const Body& body) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain),
                    [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); },
                    tbb::simple_partitioner());
}
constexpr std::size_t kFaceGrain = 4096, kCellGrain = 2048;

}  // namespace

CellFaces cell_faces(const Mesh& mesh) {
  const std::size_t nc = mesh.cell_count(), nf = mesh.face_count();
  if (nf >= (std::uint64_t{1} << 32))
    throw ResourceError("the mesh has " + std::to_string(nf) + " faces; its cells' face lists hold fewer than 2^32");
  CellFaces cf;
  cf.offsets.assign(nc + 1, 0);
  for (std::size_t f = 0; f < nf; ++f) {
    ++cf.offsets[std::size_t(mesh.face_owner[f]) + 1];
    if (mesh.face_neighbour[f] >= 0) ++cf.offsets[std::size_t(mesh.face_neighbour[f]) + 1];
  }
  for (std::size_t c = 0; c < nc; ++c) cf.offsets[c + 1] += cf.offsets[c];
  cf.faces.resize(cf.offsets[nc]);
  // The fill below is serial; its pages are touched for the first time here, on every core.
  for_blocks(cf.faces.size(), std::size_t(1) << 16, [&](std::size_t begin, std::size_t end) {
    std::fill(cf.faces.begin() + std::ptrdiff_t(begin), cf.faces.begin() + std::ptrdiff_t(end), 0);
  });
  std::vector<std::size_t> next(cf.offsets.begin(), cf.offsets.end() - 1);
  for (std::size_t f = 0; f < nf; ++f) cf.faces[next[std::size_t(mesh.face_owner[f])]++] = std::uint32_t(f);
  for (std::size_t f = 0; f < nf; ++f)
    if (mesh.face_neighbour[f] >= 0) cf.faces[next[std::size_t(mesh.face_neighbour[f])]++] = std::uint32_t(f);
  return cf;
}

namespace {

inline const V3& node(const Mesh& mesh, std::size_t k) { return mesh.nodes[mesh.face_nodes[k]]; }

// v1912 face::centre() and face::areaNormal(), which pyramid::mag uses for the
// face-pyramid check. They differ from primitiveMeshFaceCentresAndAreas in the
// cross product's arguments, the weights' threshold and the final division.
void foam_face_centre_and_normal(const Mesh& mesh, std::size_t f, V3& centre, V3& normal) {
  const std::size_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1], n = e - b;
  if (n == 3) {
    const V3 &p0 = node(mesh, b), &p1 = node(mesh, b + 1), &p2 = node(mesh, b + 2);
    centre = mul(1.0 / 3.0, add(add(p0, p1), p2));
    normal = mul(0.5, cross(sub(p1, p0), sub(p2, p0)));
    return;
  }
  V3 cp{0, 0, 0};
  for (std::size_t k = b; k < e; ++k) add_to(cp, node(mesh, k));
  cp = div(cp, double(n));
  double sum_a = 0;
  V3 sum_ac{0, 0, 0}, nrm{0, 0, 0};
  for (std::size_t k = b; k < e; ++k) {
    const V3& p = node(mesh, k);
    const V3& q = node(mesh, k + 1 < e ? k + 1 : b);
    const V3 ttc = add(add(p, q), cp);
    const double ta = mag(cross(sub(p, cp), sub(q, cp)));
    sum_a += ta;
    add_to(sum_ac, mul(ta, ttc));
    add_to(nrm, mul(0.5, cross(sub(q, p), sub(cp, p))));
  }
  centre = sum_a > kFoamVSmall ? div(sum_ac, 3.0 * sum_a) : cp;
  normal = nrm;
}

// The smallest and largest interior corner angle of face F, degrees. The
// corners' neighbours are found without a modulo: two integer divisions per
// corner were most of the equiangle skewness's time.
std::pair<double, double> corner_angle_range(const Mesh& mesh, std::size_t f) {
  const std::size_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
  static const double right_angle = rad_to_deg(std::atan2(1.0, 0.0));
  double lo = 0, hi = 0;
  for (std::size_t k = b; k < e; ++k) {
    const V3& p = node(mesh, k);
    const V3 to_prev = sub(node(mesh, k == b ? e - 1 : k - 1), p);
    const V3 to_next = sub(node(mesh, k + 1 == e ? b : k + 1), p);
    // atan2 keeps its accuracy near 0° and 180°, where acos of a cosine loses it.
    // Edges at exactly a right angle (every corner of an octree's hexahedra)
    // take the value atan2 gives for any sine over a zero cosine, without the
    // call and without the sine's square root (the sine is positive exactly
    // when its square is).
    const V3 normal = cross(to_prev, to_next);
    const double sine_squared = dot(normal, normal), cosine = dot(to_prev, to_next);
    const double angle = cosine == 0 && sine_squared > 0 ? right_angle
                                                          : rad_to_deg(std::atan2(std::sqrt(sine_squared), cosine));
    if (k == b) {
      lo = hi = angle;
    } else {
      lo = std::min(lo, angle);
      hi = std::max(hi, angle);
    }
  }
  return {lo, hi};
}

// (8√3/27) R³ for the tetrahedron A B C D; +inf when it has no finite circumsphere.
double equilateral_tet_volume(const V3& a, const V3& b, const V3& c, const V3& d) {
  const V3 u = sub(b, a), v = sub(c, a), w = sub(d, a);
  const double den = 2.0 * dot(u, cross(v, w));
  if (den == 0) return std::numeric_limits<double>::infinity();
  const V3 num = add(add(mul(dot(u, u), cross(v, w)), mul(dot(v, v), cross(w, u))),
                     mul(dot(w, w), cross(u, v)));
  const double r = mag(num) / std::abs(den);
  return 8.0 * std::sqrt(3.0) / 27.0 * r * r * r;
}

CellGeometry cell_geometry_from(const Mesh& mesh, const FaceGeometry& fg, const CellFaces& cf) {
  const std::size_t nc = mesh.cell_count();
  CellGeometry cg;
  cg.centre.resize(nc);
  cg.volume.resize(nc);
  for_blocks(nc, kCellGrain, [&](std::size_t begin, std::size_t end) {
    for (std::size_t c = begin; c < end; ++c) update_cell_geometry(mesh, fg, c, cf.of(c), cg);
  });
  return cg;
}

}  // namespace

void update_cell_geometry(const Mesh& mesh, const FaceGeometry& fg, std::size_t c, FaceList faces,
                          CellGeometry& cg) {
  V3 est{0, 0, 0};
  for (const std::size_t f : faces) add_to(est, fg.centre[f]);
  est = div(est, double(faces.count));
  double sum3v = 0;
  V3 sum_vc{0, 0, 0};
  for (const std::size_t f : faces) {
    const V3& fc = fg.centre[f];
    // Owner and neighbour written as v1912 writes them, not as ±one formula.
    const double pyr3 = std::size_t(mesh.face_owner[f]) == c ? dot(fg.area[f], sub(fc, est))
                                                              : dot(fg.area[f], sub(est, fc));
    const V3 pc = add(mul(3.0 / 4.0, fc), mul(1.0 / 4.0, est));
    add_to(sum_vc, mul(pyr3, pc));
    sum3v += pyr3;
  }
  cg.centre[c] = std::abs(sum3v) > kFoamVSmall ? div(sum_vc, sum3v) : est;
  cg.volume[c] = sum3v * (1.0 / 3.0);
}

FaceGeometry face_geometry(const Mesh& mesh) {
  const std::size_t nf = mesh.face_count();
  FaceGeometry fg;
  fg.centre.resize(nf);
  fg.area.resize(nf);
  for_blocks(nf, kFaceGrain, [&](std::size_t begin, std::size_t end) {
    for (std::size_t f = begin; f < end; ++f) update_face_geometry(mesh, f, fg);
  });
  return fg;
}

void update_face_geometry(const Mesh& mesh, std::size_t f, FaceGeometry& fg) {
  const std::size_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1], n = e - b;
  if (n == 3) {
    const V3 &p0 = node(mesh, b), &p1 = node(mesh, b + 1), &p2 = node(mesh, b + 2);
    fg.centre[f] = mul(1.0 / 3.0, add(add(p0, p1), p2));
    fg.area[f] = mul(0.5, cross(sub(p1, p0), sub(p2, p0)));
    return;
  }
  V3 xm = node(mesh, b);
  for (std::size_t k = b + 1; k < e; ++k) add_to(xm, node(mesh, k));
  // A quadrilateral's quarter as a product: division by 4 and multiplication
  // by 0.25 round the same exact value, so the bits are OpenFOAM's, without
  // three divisions for most faces of a mesh.
  xm = n == 4 ? mul(0.25, xm) : div(xm, double(n));
  V3 sum_n{0, 0, 0}, sum_ac{0, 0, 0};
  double sum_a = 0;
  for (std::size_t k = b; k < e; ++k) {
    const V3& p = node(mesh, k);
    const V3& q = node(mesh, k + 1 < e ? k + 1 : b);
    const V3 c = add(add(p, q), xm);
    const V3 t = cross(sub(q, p), sub(xm, p));
    const double a = mag(t);
    add_to(sum_n, t);
    sum_a += a;
    add_to(sum_ac, mul(a, c));
  }
  if (sum_a < kFoamRootVSmall) {
    fg.centre[f] = xm;
    fg.area[f] = {0, 0, 0};
  } else {
    fg.centre[f] = div(mul(1.0 / 3.0, sum_ac), sum_a);
    fg.area[f] = mul(0.5, sum_n);
  }
}

CellGeometry cell_geometry(const Mesh& mesh, const FaceGeometry& faces) {
  return cell_geometry_from(mesh, faces, cell_faces(mesh));
}

CellGeometry cell_geometry(const Mesh& mesh, const FaceGeometry& faces, const CellFaces& cf) {
  return cell_geometry_from(mesh, faces, cf);
}

double face_orthogonality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f) {
  // §2.1 (primitiveMeshTools::faceOrthogonality).
  if (mesh.face_neighbour[f] < 0) return 1;
  const V3 d = sub(cg.centre[std::size_t(mesh.face_neighbour[f])], cg.centre[std::size_t(mesh.face_owner[f])]);
  return dot(d, fg.area[f]) / (mag(d) * mag(fg.area[f]) + kFoamRootVSmall);
}

double non_orthogonality_deg(double cosine) {
  return rad_to_deg(std::acos(std::min(1.0, std::max(-1.0, cosine))));
}

// §2.2, primitiveMeshTools::faceSkewness (internal faces: d from the owner's
// centre to the neighbour's, fd at least 0.2 |d|) and boundaryFaceSkewness
// (d along the normal, fd at least 0.4 |d|); the face's nodes only raise fd.
FaceSkewness::FaceSkewness(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f)
    : mesh_(mesh), f_(f), fc_(fg.centre[f]) {
  const V3& area = fg.area[f];
  const V3& co = cg.centre[std::size_t(mesh.face_owner[f])];
  const V3 cpf = sub(fc_, co);
  V3 d;
  double fd_factor;
  if (mesh.face_neighbour[f] >= 0) {
    d = sub(cg.centre[std::size_t(mesh.face_neighbour[f])], co);
    fd_factor = 0.2;
  } else {
    // normalised(): zero for a vector shorter than ROOTVSMALL.
    const double mag_area = mag(area);
    const V3 nhat = mag_area < kFoamRootVSmall ? V3{0, 0, 0} : div(area, mag_area);
    const double along = dot(nhat, cpf);
    d = V3{nhat[0] * along, nhat[1] * along, nhat[2] * along};  // n̂*(n̂&Cpf)
    fd_factor = 0.4;
  }
  sv_ = sub(cpf, mul(dot(area, cpf) / (dot(area, d) + kFoamRootVSmall), d));
  sv_length_ = mag(sv_);
  fd_floor_ = fd_factor * mag(d) + kFoamRootVSmall;
}

double FaceSkewness::exact() const {
  const V3 sv_hat = div(sv_, sv_length_ + kFoamRootVSmall);
  double fd = fd_floor_;
  for (std::size_t k = mesh_.face_offsets[f_]; k < mesh_.face_offsets[f_ + 1]; ++k)
    fd = std::max(fd, std::abs(dot(sv_hat, sub(node(mesh_, k), fc_))));
  return sv_length_ / fd;
}

double face_skewness(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f) {
  return FaceSkewness(mesh, fg, cg, f).exact();
}

namespace {

// §4.1, with AREA_MAGNITUDE[i] = |A| of the cell's i-th face when at hand.
// FACE_COSINE is indexed by face, or with COSINE_BY_POSITION by the face's
// place in FACES.
double orthogonal_quality_of(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                             FaceList faces, const double* face_cosine, const double* area_magnitude,
                             bool cosine_by_position = false) {
  const V3& cc = cg.centre[c];
  double oq = 1;
  for (std::size_t i = 0; i < faces.count; ++i) {
    const std::size_t f = faces.first[i];
    const bool owned = std::size_t(mesh.face_owner[f]) == c;
    const V3 a_out = owned ? fg.area[f] : mul(-1.0, fg.area[f]);
    const V3 to_face = sub(fg.centre[f], cc);
    const double m = area_magnitude ? area_magnitude[i] : mag(fg.area[f]);
    oq = std::min(oq, dot(a_out, to_face) / (m * mag(to_face) + kFoamRootVSmall));
    if (mesh.face_neighbour[f] >= 0)
      oq = std::min(oq, face_cosine ? face_cosine[cosine_by_position ? i : f] : face_orthogonality(mesh, fg, cg, f));
  }
  return oq;
}

}  // namespace

double orthogonal_quality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                          FaceList faces, const double* face_cosine) {
  return orthogonal_quality_of(mesh, fg, cg, c, faces, face_cosine, nullptr);
}

double orthogonal_quality_from_cosines(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                                       FaceList faces, const double* cosines) {
  return orthogonal_quality_of(mesh, fg, cg, c, faces, cosines, nullptr, true);
}

FaceQuality face_quality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f,
                         bool pyramid_volumes) {
  FaceQuality out;
  const V3& fc = fg.centre[f];
  const V3& area = fg.area[f];
  const std::size_t own = std::size_t(mesh.face_owner[f]);
  const bool internal = mesh.face_neighbour[f] >= 0;
  const std::size_t nei = internal ? std::size_t(mesh.face_neighbour[f]) : 0;
  const V3& co = cg.centre[own];
  const double mag_area = mag(area);
  out.area = mag_area;

  const double cosine = face_orthogonality(mesh, fg, cg, f);
  out.orthogonality = cosine;
  out.non_orthogonality_deg = internal ? non_orthogonality_deg(cosine) : 0;
  out.skewness = face_skewness(mesh, fg, cg, f);

  // §2.8.
  const std::size_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
  double flat = 1;
  if (e - b > 3 && mag_area > kFoamRootVSmall) {
    double sum_a = 0;
    for (std::size_t k = b; k < e; ++k) {
      const V3& p = node(mesh, k);
      const V3& nx = node(mesh, k + 1 < e ? k + 1 : b);
      sum_a += mag(mul(0.5, cross(sub(nx, p), sub(fc, p))));
    }
    flat = mag_area / (sum_a + kFoamRootVSmall);
  }
  out.flatness = flat;

  // §2.5 (primitiveMeshTools::facePyramidVolume, checkFacePyramids with -SMALL).
  // The pyramids use face::centre() and face::areaNormal(). The normal is
  // this face's area vector to the bit (the same sum of the same cross
  // products); the centre differs from fg.centre only in round-off (other
  // cross products' arguments, the division last), by far less than
  // 1e-12 of the coordinates' and the face's size. So where the volume with
  // fg.centre is clear of -SMALL by more than that shift can change it, the
  // verdict is the same, and OpenFOAM's centre is needed only near the
  // threshold (or for the volumes themselves).
  const auto pyramid_bad = [&](double volume) { return std::uint8_t(volume < -kFoamSmall); };
  if (!pyramid_volumes) {
    double scale = 0;
    for (int k = 0; k < 3; ++k) {
      scale = std::max({scale, std::abs(fc[k]), std::abs(co[k] - fc[k])});
      if (internal) scale = std::max(scale, std::abs(cg.centre[nei][k] - fc[k]));
    }
    for (std::size_t k = b; k < e; ++k)
      for (int a = 0; a < 3; ++a) scale = std::max(scale, std::abs(node(mesh, k)[a] - fc[a]));
    const double margin = 1e-12 * (std::abs(area[0]) + std::abs(area[1]) + std::abs(area[2])) * scale;
    const double vo = -((1.0 / 3.0) * dot(area, sub(co, fc)));
    const double vn = internal ? (1.0 / 3.0) * dot(area, sub(cg.centre[nei], fc)) : 0.0;
    const bool clear = margin > 0 && std::abs(vo + kFoamSmall) > margin && (!internal || std::abs(vn + kFoamSmall) > margin);
    out.owner_pyramid_volume = out.neighbour_pyramid_volume = kNaN;
    if (clear) {
      out.pyramid_errors = std::uint8_t(pyramid_bad(vo) + (internal ? pyramid_bad(vn) : 0));
    } else {
      V3 pc, pn;
      foam_face_centre_and_normal(mesh, f, pc, pn);
      out.pyramid_errors = std::uint8_t(pyramid_bad(-((1.0 / 3.0) * dot(pn, sub(co, pc)))) +
                                        (internal ? pyramid_bad((1.0 / 3.0) * dot(pn, sub(cg.centre[nei], pc))) : 0));
    }
  } else {
    V3 pc, pn;
    foam_face_centre_and_normal(mesh, f, pc, pn);
    const double vo = -((1.0 / 3.0) * dot(pn, sub(co, pc)));
    out.owner_pyramid_volume = vo;
    std::uint8_t bad = pyramid_bad(vo);
    if (internal) {
      const double vn = (1.0 / 3.0) * dot(pn, sub(cg.centre[nei], pc));
      out.neighbour_pyramid_volume = vn;
      bad += pyramid_bad(vn);
    } else {
      out.neighbour_pyramid_volume = kNaN;
    }
    out.pyramid_errors = bad;
  }

  // §2.11 (polyMeshTools::volRatio).
  if (internal) {
    const double vo_cell = cg.volume[own], vn_cell = cg.volume[nei];
    out.volume_ratio = std::min(vo_cell, vn_cell) / (std::max(vo_cell, vn_cell) + kFoamVSmall);
  } else {
    out.volume_ratio = 1;
  }
  return out;
}

CellQuality cell_quality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                         FaceList faces, CellQualityScratch& scratch, const double* face_cosine) {
  CellQuality out;
  const V3& cc = cg.centre[c];

  // §2.3 / §2.4 (primitiveMeshTools::cellClosedness), 3-D.
  V3 sum_closed{0, 0, 0}, sum_mag{0, 0, 0};
  for (const std::size_t f : faces) {
    const V3& a = fg.area[f];
    if (std::size_t(mesh.face_owner[f]) == c)
      add_to(sum_closed, a);
    else
      sum_closed = sub(sum_closed, a);
    add_to(sum_mag, V3{std::abs(a[0]), std::abs(a[1]), std::abs(a[2])});
  }
  double openness = 0;
  for (int k = 0; k < 3; ++k)
    openness = std::max(openness, std::abs(sum_closed[k]) / (sum_mag[k] + kFoamRootVSmall));
  out.openness = openness;
  double min_cmpt = kVGreat, max_cmpt = -kVGreat;
  for (int k = 0; k < 3; ++k) {
    min_cmpt = std::min(min_cmpt, sum_mag[k]);
    max_cmpt = std::max(max_cmpt, sum_mag[k]);
  }
  const double v = std::max(kFoamRootVSmall, cg.volume[c]);
  out.aspect_ratio = std::max(max_cmpt / (min_cmpt + kFoamRootVSmall),
                              1.0 / 6.0 * (sum_mag[0] + sum_mag[1] + sum_mag[2]) / std::pow(v, 2.0 / 3.0));

  if (faces.count == 0) {  // no faces: no centre, nothing FLUENT could measure
    out.orthogonal_quality = out.equiangle_skewness = kNaN;
    out.equivolume_skewness = out.fluent_aspect_ratio = kNaN;
    return out;
  }

  // The faces' area magnitudes, for §4.1 and §4.4.
  std::vector<double>& area_magnitude = scratch.area_magnitude;
  area_magnitude.clear();
  for (const std::size_t f : faces) area_magnitude.push_back(mag(fg.area[f]));
  out.orthogonal_quality = orthogonal_quality_of(mesh, fg, cg, c, faces, face_cosine, area_magnitude.data());

  // §4.2.
  double eas = 0;
  if (mesh.cell_type[c] == CellType::Polyhedron) eas = kNaN;
  for (const std::size_t f : faces) {
    if (std::isnan(eas)) break;
    const std::size_t n = mesh.face_offsets[f + 1] - mesh.face_offsets[f];
    if (n != 3 && n != 4) {
      eas = kNaN;
      break;
    }
    const double theta_e = n == 3 ? 60.0 : 90.0;
    const auto [lo, hi] = corner_angle_range(mesh, f);
    eas = std::max({eas, (hi - theta_e) / (180.0 - theta_e), (theta_e - lo) / theta_e});
  }
  out.equiangle_skewness = eas;

  // The cell's nodes, each once per face that uses it: the aspect ratio's
  // min and max do not see repeats, and only a tet needs them distinct.
  std::vector<std::uint32_t>& cell_nodes = scratch.nodes;
  cell_nodes.clear();
  for (const std::size_t f : faces)
    cell_nodes.insert(cell_nodes.end(), mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f]),
                      mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f + 1]));
  const bool tet = mesh.cell_type[c] == CellType::Tet;
  if (tet) {
    std::sort(cell_nodes.begin(), cell_nodes.end());
    cell_nodes.erase(std::unique(cell_nodes.begin(), cell_nodes.end()), cell_nodes.end());
  }

  // §4.3.
  double evs = kNaN;
  if (tet && cell_nodes.size() == 4) {
    const double v_opt = equilateral_tet_volume(mesh.nodes[cell_nodes[0]], mesh.nodes[cell_nodes[1]],
                                                mesh.nodes[cell_nodes[2]], mesh.nodes[cell_nodes[3]]);
    evs = std::isfinite(v_opt) ? (v_opt - cg.volume[c]) / v_opt : 1.0;
  }
  out.equivolume_skewness = evs;

  // §4.4.
  double d_min = std::numeric_limits<double>::infinity(), d_max = 0;
  for (std::size_t i = 0; i < faces.count; ++i) {
    const std::size_t f = faces.first[i];
    const double m = area_magnitude[i];
    const double dist = m > kFoamRootVSmall ? std::abs(dot(div(fg.area[f], m), sub(fg.centre[f], cc))) : 0.0;
    d_min = std::min(d_min, dist);
    d_max = std::max(d_max, dist);
  }
  // The nearest and farthest node by their squared distances, one square root
  // each: the same numbers, as a square root is correctly rounded and so never
  // reverses an order.
  if (!cell_nodes.empty()) {
    double near2 = std::numeric_limits<double>::infinity(), far2 = 0;
    for (const std::uint32_t k : cell_nodes) {
      const V3 r = sub(mesh.nodes[k], cc);
      const double d2 = dot(r, r);
      near2 = std::min(near2, d2);
      far2 = std::max(far2, d2);
    }
    d_min = std::min(d_min, std::sqrt(near2));
    d_max = std::max(d_max, std::sqrt(far2));
  }
  out.fluent_aspect_ratio = d_min > 0 ? d_max / d_min : std::numeric_limits<double>::infinity();
  return out;
}

NonOrthogonalityStats non_orthogonality_stats(const Mesh& mesh, const double* face_orthogonality) {
  NonOrthogonalityStats no;
  double min_cos = kFoamGreat, sum_cos = 0;
  const double severe_cos = std::cos(kNonOrthThresholdDeg * kPi / 180.0);  // degToRad: deg*pi/180
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    if (mesh.face_neighbour[f] < 0) continue;
    const double cosine = face_orthogonality[f];
    if (cosine < severe_cos) {
      if (cosine > kFoamSmall)
        ++no.severe;
      else
        ++no.errors;
    }
    min_cos = std::min(min_cos, cosine);
    sum_cos += cosine;
    ++no.faces;
  }
  if (no.faces > 0) {
    no.max_deg = rad_to_deg(std::acos(std::min(1.0, std::max(-1.0, min_cos))));
    no.average_deg = rad_to_deg(std::acos(std::min(1.0, std::max(-1.0, sum_cos / double(no.faces)))));
  } else {
    no.max_deg = no.average_deg = kNaN;
  }
  return no;
}

std::array<double, 3> boundary_openness(const Mesh& mesh, const FaceGeometry& fg) {
  V3 sum_closed{0, 0, 0};
  double sum_mag_closed = 0;
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    if (mesh.face_neighbour[f] >= 0) continue;
    add_to(sum_closed, fg.area[f]);
    sum_mag_closed += mag(fg.area[f]);
  }
  return div(sum_closed, sum_mag_closed + kFoamVSmall);
}

QualityMetrics compute_quality(const Mesh& mesh) {
  const std::size_t nf = mesh.face_count(), nc = mesh.cell_count();
  FaceGeometry fg = face_geometry(mesh);
  const CellFaces cf = cell_faces(mesh);
  CellGeometry cg = cell_geometry_from(mesh, fg, cf);

  QualityMetrics q;
  q.face_area.resize(nf);
  q.face_orthogonality.resize(nf);
  q.non_orthogonality_deg.resize(nf);
  q.skewness.resize(nf);
  q.flatness.resize(nf);
  q.owner_pyramid_volume.resize(nf);
  q.neighbour_pyramid_volume.resize(nf);
  q.pyramid_errors.resize(nf);
  q.volume_ratio.resize(nf);
  for_blocks(nf, kFaceGrain, [&](std::size_t begin, std::size_t end) {
    for (std::size_t f = begin; f < end; ++f) {
      const FaceQuality fq = face_quality(mesh, fg, cg, f);
      q.face_area[f] = fq.area;
      q.face_orthogonality[f] = fq.orthogonality;
      q.non_orthogonality_deg[f] = fq.non_orthogonality_deg;
      q.skewness[f] = fq.skewness;
      q.flatness[f] = fq.flatness;
      q.owner_pyramid_volume[f] = fq.owner_pyramid_volume;
      q.neighbour_pyramid_volume[f] = fq.neighbour_pyramid_volume;
      q.pyramid_errors[f] = fq.pyramid_errors;
      q.volume_ratio[f] = fq.volume_ratio;
    }
  });

  q.openness.resize(nc);
  q.aspect_ratio.resize(nc);
  q.cell_non_orthogonality_deg.resize(nc);
  q.cell_skewness.resize(nc);
  q.cell_volume_ratio.resize(nc);
  q.fluent_orthogonal_quality.resize(nc);
  q.fluent_equiangle_skewness.resize(nc);
  q.fluent_equivolume_skewness.resize(nc);
  q.fluent_aspect_ratio.resize(nc);
  for_blocks(nc, kCellGrain, [&](std::size_t begin, std::size_t end) {
    CellQualityScratch scratch;
    for (std::size_t c = begin; c < end; ++c) {
      double max_non_orth = 0, max_skew = 0, min_ratio = 1;
      for (const std::size_t f : cf.of(c)) {
        max_non_orth = std::max(max_non_orth, q.non_orthogonality_deg[f]);
        max_skew = std::max(max_skew, q.skewness[f]);
        min_ratio = std::min(min_ratio, q.volume_ratio[f]);
      }
      q.cell_non_orthogonality_deg[c] = max_non_orth;
      q.cell_skewness[c] = max_skew;
      q.cell_volume_ratio[c] = min_ratio;
      const CellQuality cq = cell_quality(mesh, fg, cg, c, cf.of(c), scratch, q.face_orthogonality.data());
      q.openness[c] = cq.openness;
      q.aspect_ratio[c] = cq.aspect_ratio;
      q.fluent_orthogonal_quality[c] = cq.orthogonal_quality;
      q.fluent_equiangle_skewness[c] = cq.equiangle_skewness;
      q.fluent_equivolume_skewness[c] = cq.equivolume_skewness;
      q.fluent_aspect_ratio[c] = cq.fluent_aspect_ratio;
    }
  });

  // Whole-mesh sums, serially in face order as checkMesh runs them.
  q.boundary_openness = boundary_openness(mesh, fg);
  q.non_orthogonality = non_orthogonality_stats(mesh, q.face_orthogonality.data());
  for (std::size_t f = 0; f < nf; ++f) {
    q.pyramid_error_count += q.pyramid_errors[f];
    q.pyramid_error_faces += q.pyramid_errors[f] != 0;
  }

  q.face_centre = std::move(fg.centre);
  q.face_area_vector = std::move(fg.area);
  q.cell_centre = std::move(cg.centre);
  q.volume = std::move(cg.volume);
  return q;
}

}  // namespace lm
