// pattern.hpp — where the copies of one sdfedit tool go: N placements (frames)
// equally spaced by arc length along a curve, each aligned to the curve's tangent or
// to one fixed direction. This is the curve math only; it knows nothing of shapes.
//
// Spec syntax (one string of whitespace-separated key=value fields, each at most once):
//   count=N                    copies, 1 <= N <= 1000000 (required)
//   exactly one curve:
//   polyline=x,y,z;x,y,z;...   >= 2 points, consecutive points distinct
//   arc=C;N;S;DEG              centre C, plane normal N, start point S (each x,y,z),
//                              sweep DEG degrees, signed, right-handed about N,
//                              0 < |DEG| <= 360; S != C and S on the plane (1e-9 relative)
//   fit=x,y,z;...;x,y,z        least-squares polynomial curve c(t), t in [0,1], through
//   degree=D                   the k points (1 <= D <= 10, default min(3, k-1), k >= D+1)
//   spacing=ends|centred       ends (default): first and last copy at the ends (N=1: the
//                              middle); centred: copy i at (i+0.5)/N (US "centered" too)
//   align=tangent|dx,dy,dz     each copy's local +z: the tangent (default) or the direction
//   margin=M                   arc length trimmed from both ends first (0 <= M < length/2)
// A 360-degree arc with spacing=ends puts the first and last copies at the same place.
//
// The fit is least squares at chord-length parameters t_i (t_1 = 0, t_k = 1). When the
// points lie on one polynomial curve of degree <= D (to 1e-9 of their size) but not at
// its chord-length parameters (a parabola, say), the interior t_i are corrected so the
// fit gives back that curve exactly; other points keep the plain chord-length fit.
// Every error is a UsageError with a one-line message naming the field and the fix.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace lm {

using Vec3 = std::array<double, 3>;  // identical to the alias in tools/sdfedit/shapes.hpp

// Where one copy goes: x_world = origin + rotation * x_local.
struct Frame {
  Vec3 origin;
  std::array<double, 9> rotation;  // row-major orthonormal, det +1; column 2 = alignment
};

enum class PatternCurve { Polyline, Arc, Fit };
enum class PatternSpacing { Ends, Centred };

// The parsed pattern. parse_pattern fills everything; a spec built by hand must be
// passed through prepare_pattern before use.
struct PatternSpec {
  int count = 0;                                    // copies, >= 1
  PatternCurve curve = PatternCurve::Polyline;      // which curve fields below apply
  std::vector<Vec3> points;                         // polyline vertices, or fit points
  Vec3 arc_centre{}, arc_normal{}, arc_start{};     // arc (prepare: normal unit, start on plane)
  double arc_degrees = 0;                           // arc sweep, signed, right-hand about normal
  int degree = 0;                                   // fit degree; 0 = min(3, k-1)
  PatternSpacing spacing = PatternSpacing::Ends;    // how copies share the length
  bool align_tangent = true;                        // false: every copy along align_direction
  Vec3 align_direction{0, 0, 1};                    // used when !align_tangent (prepare: unit)
  double margin = 0;                                // arc length trimmed from each end

  // Derived by prepare_pattern; do not set by hand.
  double length = 0;                                // total arc length of the curve
  std::vector<double> cumulative;                   // polyline: arc length at each vertex
  std::vector<Vec3> fit_coefficients;               // fit: Chebyshev coefficients in u = 2t-1
  std::vector<double> fit_params;                   // fit: t_i of each fit point
  std::vector<double> table_t, table_s;             // fit: quadrature panel ends, arc length there
};

// Parses SPEC (syntax above) and prepares it. Throws UsageError.
PatternSpec parse_pattern(const std::string& spec);

// Checks a spec's fields (same rules and messages as parse_pattern), normalises the
// directions, sets a default degree and computes the derived fields. Throws UsageError.
void prepare_pattern(PatternSpec& pattern);

// Exactly count frames, in curve order, at the spacing's arc lengths.
std::vector<Frame> pattern_frames(const PatternSpec& pattern);

// The curve itself, for tests and pictures: point and unit tangent at arc-length
// fraction S in [0,1] (InternalError outside). At a polyline corner the tangent is the
// outgoing segment's (the last segment's at the end).
void curve_point(const PatternSpec& pattern, double s, Vec3& point, Vec3& tangent);

// Total arc length of the prepared curve (InternalError if not prepared).
double curve_length(const PatternSpec& pattern);

// The minimal rotation (row-major) taking +z to DIRECTION (non-zero, need not be unit);
// exactly opposite to +z: 180 degrees about x.
std::array<double, 9> rotation_taking_z_to(const Vec3& direction);

}  // namespace lm
