// node_optimiser.cpp — see node_optimiser.hpp.
#include "tools/layermesh/node_optimiser.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <cstdlib>

#include "tools/meshcheck/metrics.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

// CSR of what uses each node: its faces, its cells and its edge neighbours.
struct NodeUse {
  std::vector<std::uint64_t> face_offsets, cell_offsets, neighbour_offsets;
  std::vector<std::uint64_t> faces;
  std::vector<std::uint32_t> cells, neighbours;
};

// Sorted, duplicate-free lists per node from (node, value) pairs.
template <typename T>
void group(std::vector<std::pair<std::uint32_t, T>>& pairs, std::size_t nodes, std::vector<std::uint64_t>& offsets,
           std::vector<T>& values) {
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  offsets.assign(nodes + 1, 0);
  for (const auto& p : pairs) ++offsets[p.first + 1];
  for (std::size_t v = 0; v < nodes; ++v) offsets[v + 1] += offsets[v];
  values.resize(pairs.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) values[i] = pairs[i].second;
}

NodeUse node_use(const Mesh& mesh, const std::vector<NodeFreedom>& freedom) {
  // Only movable nodes need lists; the others get empty ones.
  std::vector<std::pair<std::uint32_t, std::uint64_t>> faces;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> cells, neighbours;
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
    for (std::uint64_t k = b; k < e; ++k) {
      const std::uint32_t v = mesh.face_nodes[k];
      if (freedom[v] == NodeFreedom::Fixed) continue;
      faces.emplace_back(v, f);
      cells.emplace_back(v, std::uint32_t(mesh.face_owner[f]));
      if (mesh.face_neighbour[f] >= 0) cells.emplace_back(v, std::uint32_t(mesh.face_neighbour[f]));
      neighbours.emplace_back(v, mesh.face_nodes[k + 1 < e ? k + 1 : b]);
      neighbours.emplace_back(v, mesh.face_nodes[k > b ? k - 1 : e - 1]);
    }
  }
  NodeUse use;
  group(faces, mesh.nodes.size(), use.face_offsets, use.faces);
  group(cells, mesh.nodes.size(), use.cell_offsets, use.cells);
  group(neighbours, mesh.nodes.size(), use.neighbour_offsets, use.neighbours);
  return use;
}

// The cells around one node, judged together: failing tests summed, the
// smallest margin. Fewer failing tests is better; with as many, a larger
// smallest margin (by more than rounding) is.
struct Standing {
  std::uint64_t outside = 0;
  double worst = 1;
  bool better_than(const Standing& o) const {
    if (outside != o.outside) return outside < o.outside;
    return worst > o.worst + 1e-12;
  }
};

}  // namespace

NodeOptimisation optimise_nodes(Mesh& mesh, const std::vector<NodeFreedom>& freedom,
                                const std::function<bool(Vec&)>& onto_wall, const QualityGates& gates,
                                int max_sweeps) {
  NodeOptimisation result;
  const CellFaces cf = cell_faces(mesh);
  FaceGeometry fg = face_geometry(mesh);
  CellGeometry cg = cell_geometry(mesh, fg);
  const NodeUse use = node_use(mesh, freedom);
  const std::size_t nc = mesh.cell_count();

  // Re-measures what node V's position changes and judges the cells around it.
  const auto judge = [&](std::uint32_t v) {
    for (std::uint64_t i = use.face_offsets[v]; i < use.face_offsets[v + 1]; ++i)
      update_face_geometry(mesh, use.faces[i], fg);
    for (std::uint64_t i = use.cell_offsets[v]; i < use.cell_offsets[v + 1]; ++i)
      update_cell_geometry(mesh, fg, use.cells[i], cf.of(use.cells[i]), cg);
    Standing s;
    for (std::uint64_t i = use.cell_offsets[v]; i < use.cell_offsets[v + 1]; ++i) {
      const GateStanding g = cell_standing(mesh, fg, cg, use.cells[i], cf.of(use.cells[i]), gates);
      s.outside += g.outside;
      s.worst = std::min(s.worst, g.worst);
    }
    return s;
  };

  std::vector<std::uint8_t> active(mesh.nodes.size());
  for (int sweep = 0; sweep < max_sweeps; ++sweep) {
    std::uint64_t outside = 0;
    std::fill(active.begin(), active.end(), 0);
    for (std::size_t c = 0; c < nc; ++c) {
      if (cell_standing(mesh, fg, cg, c, cf.of(c), gates).outside == 0) continue;
      ++outside;
      for (std::size_t i = cf.offsets[c]; i < cf.offsets[c + 1]; ++i) {
        const std::size_t f = cf.faces[i];
        for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
          if (freedom[mesh.face_nodes[k]] != NodeFreedom::Fixed) active[mesh.face_nodes[k]] = 1;
      }
    }
    if (sweep == 0) result.outside_before = outside;
    if (outside == 0) break;
    ++result.sweeps;

    std::uint64_t moves = 0;
    for (std::uint32_t v = 0; v < mesh.nodes.size(); ++v) {
      if (!active[v]) continue;
      const Vec start = mesh.nodes[v];
      Standing best = judge(v);
      if (best.outside == 0) continue;  // an earlier move fixed this one's cells
      Vec best_at = start;
      double shortest = std::numeric_limits<double>::infinity(), average = 0;
      Vec mean{0, 0, 0};
      const std::uint64_t nb = use.neighbour_offsets[v], ne = use.neighbour_offsets[v + 1];
      for (std::uint64_t i = nb; i < ne; ++i) {
        const Vec& p = mesh.nodes[use.neighbours[i]];
        double d2 = 0;
        for (int a = 0; a < 3; ++a) mean[a] += p[a], d2 += (p[a] - start[a]) * (p[a] - start[a]);
        shortest = std::min(shortest, std::sqrt(d2));
        average += std::sqrt(d2);
      }
      if (ne == nb || !(average > 0)) continue;
      for (double& m : mean) m /= double(ne - nb);
      average /= double(ne - nb);

      // Tries P (moved onto the wall for a wall node); keeps it if better.
      const auto attempt = [&](Vec p) {
        if (freedom[v] == NodeFreedom::OnWall && !onto_wall(p)) return false;
        mesh.nodes[v] = p;
        const Standing s = judge(v);
        if (!s.better_than(best)) return false;
        best = s, best_at = p;
        return true;
      };
      // The neighbours' mean first (Laplace's smoothing, what most meshes
      // want), then steps along the axes from the best point so far, halved
      // when none helps: a compass search down to 1/32 of the shortest edge.
      attempt(mean);
      double step = 0.25 * average;
      for (int round = 0; round < 16 && step > average / 64 && best.outside > 0; ++round) {
        bool improved = false;
        for (int d = 0; d < 6; ++d) {
          Vec p = best_at;
          p[d / 2] += d % 2 ? -step : step;
          improved |= attempt(p);
        }
        if (!improved) step *= 0.5;
      }
      mesh.nodes[v] = best_at;
      judge(v);  // the geometry of the position kept
      if (best_at != start) ++moves;
    }
    result.moves += moves;
    if (moves == 0) break;
  }
  result.outside_after = 0;
  for (std::size_t c = 0; c < nc; ++c) result.outside_after += cell_standing(mesh, fg, cg, c, cf.of(c), gates).outside > 0;
  if (std::getenv("LM_DEBUG_OPT"))
    for (std::size_t c = 0; c < nc; ++c) {
      const GateStanding g = cell_standing(mesh, fg, cg, c, cf.of(c), gates);
      if (!g.outside) continue;
      int fr[3] = {0, 0, 0};
      std::vector<std::uint32_t> ns;
      for (std::size_t i = cf.offsets[c]; i < cf.offsets[c + 1]; ++i)
        for (std::uint64_t k = mesh.face_offsets[cf.faces[i]]; k < mesh.face_offsets[cf.faces[i] + 1]; ++k)
          ns.push_back(mesh.face_nodes[k]);
      std::sort(ns.begin(), ns.end());
      ns.erase(std::unique(ns.begin(), ns.end()), ns.end());
      for (auto v : ns) ++fr[int(freedom[v])];
      std::fprintf(stderr, "cell %zu type %d faces %zu vol %g worst %g outside %u fixed %d free %d wall %d at %g %g %g\n", c,
                   int(mesh.cell_type[c]), cf.offsets[c + 1] - cf.offsets[c], cg.volume[c], g.worst, g.outside, fr[0],
                   fr[1], fr[2], cg.centre[c][0], cg.centre[c][1], cg.centre[c][2]);
    }
  return result;
}

}  // namespace lm
