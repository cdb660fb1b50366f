// parity_sign.hpp — inside/outside of a triangle soup that is leaky, self-
// intersecting, badly oriented or made of nested shells, for the voxels of a grid.
//
// Method (docs/sign.md explains the choice against winding numbers and ray
// voting with Embree, with measurements):
//  1. Every grid line along x, y and z through voxel centres is intersected with
//     the triangles by rasterising each triangle's projection onto the three axis
//     planes. A sample on a shared edge or vertex is given to exactly one side by a
//     fixed symbolic perturbation, so a closed surface is crossed an even number of
//     times on every line, whatever the facet orientation.
//  2. Each piece of the surface (triangles joined through manifold edges, corners at
//     one position welded) is a component. Its triangles are turned to agree with
//     one another, so a crossing counts +1 or -1 and a point is inside the piece
//     where the winding number is nonzero: self-overlapping parts count once (the
//     union), and the file's orientation does not matter. A piece that cannot be
//     oriented falls back to crossing parity. A line along which some piece does
//     not return to winding 0 (or even parity) passes through a hole; it abstains.
//  3. Components that overlap (some of one's crossings inside the other and some
//     outside) form one body: the body's inside is the union of its components'
//     insides. A component entirely inside another without overlapping it is a
//     nested shell: its inside is a cavity. So a point is inside the solid when it
//     is inside an odd number of bodies — the even-odd rule over bodies, the union
//     rule within a body.
//  4. Each voxel gets one vote per consistent line through it; the majority wins.
//     A voxel whose lines all abstain or tie is left undecided for the caller to
//     resolve from its neighbours (stl2sdf propagates signs through the band).
//
// Coordinates are in the grid's index space: voxel (i,j,k) has its centre at
// (i,j,k). Thread-safe after construction; construction uses all TBB threads.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace lm {

struct ParitySignStats {
  std::uint64_t lines[3] = {0, 0, 0};             // lines per axis that cross the surface
  std::uint64_t abstaining_lines[3] = {0, 0, 0};  // of those, lines with an odd crossing count
  std::uint64_t crossings = 0;                    // line-triangle crossings in all
  std::uint32_t components = 0;                   // pieces: triangles joined through manifold edges
  std::uint32_t non_orientable_pieces = 0;        // of those, signed by parity instead of winding
  std::uint32_t bodies = 0;                       // groups of overlapping pieces
  std::uint32_t nested_pairs = 0;                 // piece pairs judged shell-in-shell
};

class ParitySign {
 public:
  // points: vertex positions in index space. triangles: vertex indices.
  // lo, hi: inclusive voxel box the queries will come from (lines are cast over
  // it; queries outside it answer "outside").
  ParitySign(const std::vector<std::array<double, 3>>& points,
             const std::vector<std::array<std::uint32_t, 3>>& triangles,
             const std::array<std::int32_t, 3>& lo, const std::array<std::int32_t, 3>& hi);

  // -1 inside, +1 outside, 0 undecided (no consistent line, or a tied vote).
  int classify(std::int32_t i, std::int32_t j, std::int32_t k) const;

  // Votes separately, for diagnostics and tests: inside and outside votes of the
  // three lines through voxel (i,j,k).
  void votes(std::int32_t i, std::int32_t j, std::int32_t k, int& inside, int& outside) const;

  const ParitySignStats& stats() const { return stats_; }
  // Component id per triangle and body id per component (for tests and reports).
  const std::vector<std::uint32_t>& triangle_component() const { return triangle_component_; }
  const std::vector<std::uint32_t>& component_body() const { return component_body_; }

 private:
  // Lines along one axis: CSR of inside/outside toggle positions per line.
  struct AxisLines {
    int axis = 0, u = 1, v = 2;  // line direction and the two in-plane axes
    std::int32_t lo_u = 0, lo_v = 0, nu = 0, nv = 0;
    // Line l = (cu - lo_u) + nu * (cv - lo_v) owns toggles[offsets[l], offsets[l] + count[l]):
    // the sorted positions along the axis where the inside state flips.
    std::vector<std::uint64_t> offsets;  // nu*nv+1
    std::vector<std::uint32_t> count;    // kAbstain when the line passed through a hole
    std::vector<float> toggles;
  };
  static constexpr std::uint32_t kAbstain = 0xffffffffu;
  // -1/+1 vote of one axis for voxel c, or 0 when that line abstains.
  int axis_vote(const AxisLines& lines, const std::array<std::int32_t, 3>& c) const;

  std::array<AxisLines, 3> axes_;
  std::array<std::int32_t, 3> lo_{}, hi_{};
  std::vector<std::uint32_t> triangle_component_;
  std::vector<std::uint32_t> component_body_;
  ParitySignStats stats_;
};

}  // namespace lm
