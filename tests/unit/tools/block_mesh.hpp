// block_mesh.hpp — structured blocks of hexahedra built in memory for the
// tests (valid LMSH meshes: zones, keys and cell zones filled in), with every
// node optionally moved by a map.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "formats/lmsh.hpp"

namespace lm::test {

constexpr std::int32_t kWall = 1, kInterior = 2;

inline void add(Mesh& m, const std::vector<std::uint32_t>& nodes, std::int64_t owner, std::int64_t neighbour) {
  m.face_nodes.insert(m.face_nodes.end(), nodes.begin(), nodes.end());
  m.face_offsets.push_back(m.face_nodes.size());
  m.face_owner.push_back(owner);
  m.face_neighbour.push_back(neighbour);
  m.face_zone.push_back(neighbour < 0 ? kWall : kInterior);
}

// Cells, keys without octree level, zones: the parts of a Mesh the metrics
// ignore but mesh_problem() checks, so every test mesh is a valid LMSH mesh.
inline void finish(Mesh& m, const std::vector<CellType>& types) {
  m.cell_type = types;
  m.cell_key.resize(types.size());
  for (auto& key : m.cell_key) key.level = kNoLevel;
  m.cell_zone.assign(types.size(), -1);
  m.zones = {{kWall, ZoneKind::Boundary, "walls", "wall"},
             {kInterior, ZoneKind::Interior, "inside", "interior"}};
}

// NX x NY x NZ unit cubes with every node moved by MAP; internal faces first
// (each cell's +x, +y, +z faces in cell order, as blockMesh orders them), then
// the boundary, normals out of the domain.
inline Mesh block(int nx, int ny, int nz, const std::function<std::array<double, 3>(const std::array<double, 3>&)>& map = {}) {
  Mesh m;
  for (int k = 0; k <= nz; ++k)
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i) {
        const std::array<double, 3> p{double(i), double(j), double(k)};
        m.nodes.push_back(map ? map(p) : p);
      }
  auto n = [&](int i, int j, int k) { return std::uint32_t(i + (nx + 1) * (j + (ny + 1) * k)); };
  auto c = [&](int i, int j, int k) { return std::int64_t(i + nx * (j + ny * k)); };
  // The face normal to AXIS at lower corner (i, j, k), normal along +AXIS.
  auto quad = [&](int axis, int i, int j, int k) -> std::vector<std::uint32_t> {
    if (axis == 0) return {n(i, j, k), n(i, j + 1, k), n(i, j + 1, k + 1), n(i, j, k + 1)};
    if (axis == 1) return {n(i, j, k), n(i, j, k + 1), n(i + 1, j, k + 1), n(i + 1, j, k)};
    return {n(i, j, k), n(i + 1, j, k), n(i + 1, j + 1, k), n(i, j + 1, k)};
  };
  auto reversed = [](std::vector<std::uint32_t> f) {
    std::reverse(f.begin() + 1, f.end());
    return f;
  };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        if (i + 1 < nx) add(m, quad(0, i + 1, j, k), c(i, j, k), c(i + 1, j, k));
        if (j + 1 < ny) add(m, quad(1, i, j + 1, k), c(i, j, k), c(i, j + 1, k));
        if (k + 1 < nz) add(m, quad(2, i, j, k + 1), c(i, j, k), c(i, j, k + 1));
      }
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      add(m, reversed(quad(0, 0, j, k)), c(0, j, k), -1);
      add(m, quad(0, nx, j, k), c(nx - 1, j, k), -1);
    }
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nx; ++i) {
      add(m, reversed(quad(1, i, 0, k)), c(i, 0, k), -1);
      add(m, quad(1, i, ny, k), c(i, ny - 1, k), -1);
    }
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      add(m, reversed(quad(2, i, j, 0)), c(i, j, 0), -1);
      add(m, quad(2, i, j, nz), c(i, j, nz - 1), -1);
    }
  finish(m, std::vector<CellType>(std::size_t(nx) * ny * nz, CellType::Hex));
  return m;
}

}  // namespace lm::test
