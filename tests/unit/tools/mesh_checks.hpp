// mesh_checks.hpp — geometric and topological checks of a face-based mesh, for
// tests: each cell closed (its outward face area vectors sum to zero), each
// cell a closed manifold of faces (every edge of its faces used twice within
// the cell, so no node hangs on an edge), cell volumes by the divergence
// theorem, and the boundary watertight (every boundary edge used by exactly two
// boundary faces).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "formats/lmsh.hpp"

namespace lm::test {

struct MeshCheck {
  std::size_t open_cells = 0;         // face area vectors do not sum to zero
  std::size_t non_manifold_cells = 0;  // an edge not used exactly twice within the cell
  std::size_t non_positive_cells = 0;
  std::size_t open_boundary_edges = 0;  // boundary edges not used by exactly two boundary faces
  std::size_t odd_boundary_edges = 0;   // boundary edges used by an odd number of boundary faces (holes)
  double total_volume = 0;
  double max_closure = 0;  // largest |sum of area vectors| / cell surface
  std::vector<double> volume;  // per cell
};

inline std::array<double, 3> face_area_vector(const Mesh& m, std::size_t f) {
  std::array<double, 3> centre{0, 0, 0}, area{0, 0, 0};
  const auto b = m.face_offsets[f], e = m.face_offsets[f + 1];
  for (auto k = b; k < e; ++k)
    for (int a = 0; a < 3; ++a) centre[a] += m.nodes[m.face_nodes[k]][a] / double(e - b);
  for (auto k = b; k < e; ++k) {
    const auto& p = m.nodes[m.face_nodes[k]];
    const auto& q = m.nodes[m.face_nodes[k + 1 < e ? k + 1 : b]];
    const double u[3] = {p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]};
    const double v[3] = {q[0] - centre[0], q[1] - centre[1], q[2] - centre[2]};
    area[0] += 0.5 * (u[1] * v[2] - u[2] * v[1]);
    area[1] += 0.5 * (u[2] * v[0] - u[0] * v[2]);
    area[2] += 0.5 * (u[0] * v[1] - u[1] * v[0]);
  }
  return area;
}

inline MeshCheck check_mesh(const Mesh& m) {
  MeshCheck r;
  const std::size_t cells = m.cell_count(), faces = m.face_count();
  std::vector<std::array<double, 3>> closure(cells, {0, 0, 0});
  std::vector<double> surface(cells, 0);
  r.volume.assign(cells, 0);
  std::vector<std::vector<std::size_t>> cell_faces(cells);
  for (std::size_t f = 0; f < faces; ++f) {
    const auto area = face_area_vector(m, f);
    std::array<double, 3> centre{0, 0, 0};
    const auto b = m.face_offsets[f], e = m.face_offsets[f + 1];
    for (auto k = b; k < e; ++k)
      for (int a = 0; a < 3; ++a) centre[a] += m.nodes[m.face_nodes[k]][a] / double(e - b);
    const double flux = (centre[0] * area[0] + centre[1] * area[1] + centre[2] * area[2]) / 3.0;
    const double size = std::sqrt(area[0] * area[0] + area[1] * area[1] + area[2] * area[2]);
    const std::int64_t sides[2] = {m.face_owner[f], m.face_neighbour[f]};
    for (int s = 0; s < 2; ++s) {
      const std::int64_t c = sides[s];
      if (c < 0) continue;
      const double sign = s == 0 ? 1.0 : -1.0;  // the loop points out of the owner
      for (int a = 0; a < 3; ++a) closure[c][a] += sign * area[a];
      surface[c] += size;
      r.volume[c] += sign * flux;
      cell_faces[c].push_back(f);
    }
  }
  for (std::size_t c = 0; c < cells; ++c) {
    const double sum = std::sqrt(closure[c][0] * closure[c][0] + closure[c][1] * closure[c][1] +
                                 closure[c][2] * closure[c][2]) /
                       std::max(surface[c], 1e-300);
    r.max_closure = std::max(r.max_closure, sum);
    if (sum > 1e-12) ++r.open_cells;
    if (!(r.volume[c] > 0)) ++r.non_positive_cells;
    r.total_volume += r.volume[c];
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
    for (std::size_t f : cell_faces[c]) {
      const auto b = m.face_offsets[f], e = m.face_offsets[f + 1];
      for (auto k = b; k < e; ++k) {
        std::uint32_t p = m.face_nodes[k], q = m.face_nodes[k + 1 < e ? k + 1 : b];
        ++edges[{std::min(p, q), std::max(p, q)}];
      }
    }
    for (const auto& [edge, uses] : edges)
      if (uses != 2) {
        ++r.non_manifold_cells;
        break;
      }
  }
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> boundary_edges;
  for (std::size_t f = 0; f < faces; ++f) {
    if (m.face_neighbour[f] >= 0) continue;
    const auto b = m.face_offsets[f], e = m.face_offsets[f + 1];
    for (auto k = b; k < e; ++k) {
      std::uint32_t p = m.face_nodes[k], q = m.face_nodes[k + 1 < e ? k + 1 : b];
      ++boundary_edges[{std::min(p, q), std::max(p, q)}];
    }
  }
  for (const auto& [edge, uses] : boundary_edges) {
    r.open_boundary_edges += uses != 2;
    r.odd_boundary_edges += uses % 2 != 0;
  }
  return r;
}

}  // namespace lm::test
