// node_optimiser.cpp — see node_optimiser.hpp.
#include "tools/layermesh/node_optimiser.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "libcommon/errors.hpp"
#include "libcommon/log.hpp"
#include "tools/meshcheck/metrics.hpp"
#include "tools/meshcheck/self_intersection.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

// CSR of what uses each node: its faces, its cells and its edge neighbours.
struct NodeUse {
  std::vector<std::uint64_t> face_offsets, cell_offsets, neighbour_offsets;
  std::vector<std::uint64_t> faces;
  std::vector<std::uint32_t> cells, neighbours;
};

// Sorted, duplicate-free lists per node of the (node, value) pairs that
// EMIT gives its argument, ADD(node, value), in CSR. EMIT runs twice (a count,
// then the fill): bucketing by node and sorting each node's few values is
// what a sort of all the pairs gave, several times faster (a sixth of the
// optimiser's time went into sorting the pairs).
template <typename T, typename Emit>
void group(std::size_t nodes, const Emit& emit, std::vector<std::uint64_t>& offsets, std::vector<T>& values) {
  std::vector<std::uint64_t> start(nodes + 1, 0);
  emit([&](std::uint32_t v, T) { ++start[v + 1]; });
  for (std::size_t v = 0; v < nodes; ++v) start[v + 1] += start[v];
  std::vector<T> raw(start[nodes]);
  {
    std::vector<std::uint64_t> next(start.begin(), start.end() - 1);
    emit([&](std::uint32_t v, T x) { raw[next[v]++] = x; });
  }
  offsets.assign(nodes + 1, 0);
  values.clear();
  values.reserve(raw.size());
  for (std::size_t v = 0; v < nodes; ++v) {
    const auto b = raw.begin() + std::ptrdiff_t(start[v]), e = raw.begin() + std::ptrdiff_t(start[v + 1]);
    std::sort(b, e);
    values.insert(values.end(), b, std::unique(b, e));
    offsets[v + 1] = values.size();
  }
}

// LEAD(u): the node whose moves node u follows (u itself when none).
// LISTED, when given, says which nodes need lists (the others get empty
// ones); a listed node's lists are the same as without LISTED.
template <typename Lead>
NodeUse node_use(const Mesh& mesh, const std::vector<NodeFreedom>& freedom, const Lead& lead,
                 const std::vector<std::uint8_t>* listed) {
  // Only movable nodes need lists; the others get empty ones. A leader's
  // faces and cells are its followers' too: they move with it.
  // VISIT(v, f, k, b, e) for each movable node v (or the leader of the node)
  // of each face f, at face_nodes[k] of the face's [b, e).
  const auto each_use = [&](const auto& visit) {
    for (std::size_t f = 0; f < mesh.face_count(); ++f) {
      const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
      for (std::uint64_t k = b; k < e; ++k) {
        const std::uint32_t v = lead(mesh.face_nodes[k]);
        if (freedom[v] != NodeFreedom::Fixed && (listed == nullptr || (*listed)[v])) visit(v, f, k, b, e);
      }
    }
  };
  NodeUse use;
  // The three lists are independent: built side by side (each in node order,
  // so the same for any number of threads).
  tbb::parallel_invoke(
      [&] {
        group<std::uint64_t>(
            mesh.nodes.size(),
            [&](const auto& add) {
              each_use([&](std::uint32_t v, std::size_t f, std::uint64_t, std::uint64_t, std::uint64_t) { add(v, f); });
            },
            use.face_offsets, use.faces);
      },
      [&] {
        group<std::uint32_t>(
            mesh.nodes.size(),
            [&](const auto& add) {
              each_use([&](std::uint32_t v, std::size_t f, std::uint64_t, std::uint64_t, std::uint64_t) {
                add(v, std::uint32_t(mesh.face_owner[f]));
                if (mesh.face_neighbour[f] >= 0) add(v, std::uint32_t(mesh.face_neighbour[f]));
              });
            },
            use.cell_offsets, use.cells);
      },
      [&] {
        group<std::uint32_t>(
            mesh.nodes.size(),
            [&](const auto& add) {
              // A node's own edge neighbours only, not its followers'
              // nor its followers themselves (a column's next node is no
              // neighbour on the wall).
              each_use([&](std::uint32_t v, std::size_t, std::uint64_t k, std::uint64_t b, std::uint64_t e) {
                if (mesh.face_nodes[k] != v) return;
                for (const std::uint32_t u : {mesh.face_nodes[k + 1 < e ? k + 1 : b], mesh.face_nodes[k > b ? k - 1 : e - 1]})
                  if (lead(u) != v) add(v, u);
              });
            },
            use.neighbour_offsets, use.neighbours);
      });
  return use;
}

// The compass search's unit steps into OUT, and how many: for a wall node
// (NORMAL, its wall faces' area vectors summed, not zero) eight directions
// in the tangent plane, since a step off the wall projects back where it
// started and every attempt projects (most of a search's cost on a column);
// otherwise (NORMAL zero) the six axes and eight diagonals in space.
int compass_directions(Vec normal, std::array<Vec, 14>& out) {
  const double normal_length = std::sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
  if (normal_length > 0) {
    for (double& x : normal) x /= normal_length;
    // A tangent: the normal crossed with the axis it is least along.
    const int least = std::fabs(normal[0]) <= std::fabs(normal[1]) && std::fabs(normal[0]) <= std::fabs(normal[2]) ? 0
                      : std::fabs(normal[1]) <= std::fabs(normal[2])                                         ? 1
                                                                                                              : 2;
    Vec axis{0, 0, 0};
    axis[least] = 1;
    Vec t1{normal[1] * axis[2] - normal[2] * axis[1], normal[2] * axis[0] - normal[0] * axis[2],
           normal[0] * axis[1] - normal[1] * axis[0]};
    const double l1 = std::sqrt(t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2]);
    for (double& x : t1) x /= l1;
    const Vec t2{normal[1] * t1[2] - normal[2] * t1[1], normal[2] * t1[0] - normal[0] * t1[2],
                 normal[0] * t1[1] - normal[1] * t1[0]};
    for (int d = 0; d < 8; ++d) {
      const double angle = d * (M_PI / 4), c = std::cos(angle), si = std::sin(angle);
      for (int a = 0; a < 3; ++a) out[std::size_t(d)][a] = c * t1[a] + si * t2[a];
    }
    return 8;
  }
  const double s = 1 / std::sqrt(3.0);
  for (int d = 0; d < 14; ++d) {
    Vec& u = out[std::size_t(d)];
    u = {0, 0, 0};
    if (d < 6) {
      u[d / 2] = d % 2 ? -1 : 1;
    } else {
      for (int a = 0; a < 3; ++a) u[a] = ((d - 6) >> a) & 1 ? -s : s;
    }
  }
  return 14;
}

}  // namespace

NodeOptimisation optimise_nodes(Mesh& mesh, const std::vector<NodeFreedom>& freedom,
                                const std::function<bool(Vec&)>& onto_wall, const QualityGates& gates,
                                int max_sweeps, const std::vector<std::uint8_t>* outside_now,
                                const std::vector<std::uint32_t>* leaders) {
  NodeOptimisation result;
  if (leaders != nullptr && leaders->size() != mesh.nodes.size())
    throw InternalError("optimise_nodes: one leader per node expected");
  const auto lead = [&](std::uint32_t u) { return leaders == nullptr ? u : (*leaders)[u]; };
  // Each leader's followers (CSR), which move by its displacement.
  std::vector<std::uint64_t> follower_offsets;
  std::vector<std::uint32_t> followers;
  group<std::uint32_t>(
      mesh.nodes.size(),
      [&](const auto& add) {
        if (leaders == nullptr) return;
        for (std::uint32_t u = 0; u < mesh.nodes.size(); ++u) {
          const std::uint32_t v = lead(u);
          if (v == u) continue;
          if (freedom[u] != NodeFreedom::Fixed || v >= mesh.nodes.size() || lead(v) != v)
            throw InternalError("optimise_nodes: a follower must be fixed and follow a leader");
          add(v, u);
        }
      },
      follower_offsets, followers);
  // Puts node V (and its followers, by the same displacement) at P.
  const auto place = [&](std::uint32_t v, const Vec& p) {
    const Vec d{p[0] - mesh.nodes[v][0], p[1] - mesh.nodes[v][1], p[2] - mesh.nodes[v][2]};
    for (std::uint64_t i = follower_offsets[v]; i < follower_offsets[v + 1]; ++i) {
      Vec& x = mesh.nodes[followers[i]];
      x = {x[0] + d[0], x[1] + d[1], x[2] + d[2]};
    }
    mesh.nodes[v] = p;
  };
  const CellFaces cf = cell_faces(mesh);
  FaceGeometry fg = face_geometry(mesh);
  CellGeometry cg = cell_geometry(mesh, fg);
  const std::size_t nc = mesh.cell_count();
  // The node lists, at first only for the nodes near the cells outside the
  // gates (below): most calls have a few hundred such cells in a mesh of
  // 10^5, and lists for every node were a fifth of the optimiser's time
  // there. Every search and patch asks for_listed() first, which makes
  // the lists for every node when one it needs is missing, so the result is
  // the same as with every node listed from the start.
  NodeUse use;
  std::vector<std::uint8_t> listed;
  bool all_listed = false;
  const auto list_every_node = [&] {
    use = node_use(mesh, freedom, lead, nullptr);
    all_listed = true;
  };
  // Makes sure the movable nodes NODES (leaders) have their lists.
  const auto for_listed = [&](const std::vector<std::uint32_t>& nodes) {
    if (all_listed) return;
    for (const std::uint32_t v : nodes)
      if (freedom[v] != NodeFreedom::Fixed && !listed[v]) {
        log::debug("node optimisation: a node beyond the first lists; listing every node");
        list_every_node();
        return;
      }
  };

  // Re-measures what node V's position changes.
  const auto remeasure = [&](std::uint32_t v) {
    for (std::uint64_t i = use.face_offsets[v]; i < use.face_offsets[v + 1]; ++i)
      update_face_geometry(mesh, use.faces[i], fg);
    for (std::uint64_t i = use.cell_offsets[v]; i < use.cell_offsets[v + 1]; ++i)
      update_cell_geometry(mesh, fg, use.cells[i], cf.of(use.cells[i]), cg);
  };
  // The standing of the cells [FIRST, LAST) as measured. With TO_BEAT, the
  // judging stops as soon as the cells judged show the standing cannot end
  // better than it (most attempts of a search fail, and this way most fail
  // after a cell or two): the standing returned is then partial, but still
  // not better, which is all its caller asks.
  const auto stand = [&](const std::uint32_t* first, const std::uint32_t* last, const GateStanding* to_beat) {
    GateStanding s;
    for (; first != last; ++first) {
      s.add(cell_standing(mesh, fg, cg, *first, cf.of(*first), gates));
      if (to_beat != nullptr && !s.better_than(*to_beat)) break;  // adding cells only makes it worse
    }
    return s;
  };
  // Re-measures what node V's position changes and judges the cells around it.
  const auto judge = [&](std::uint32_t v) {
    remeasure(v);
    const std::uint32_t* cells = use.cells.data();
    return stand(cells + use.cell_offsets[v], cells + use.cell_offsets[v + 1], nullptr);
  };

  // The mean of node V's edge neighbours (V has at least one).
  const auto neighbour_mean = [&](std::uint32_t v) {
    Vec mean{0, 0, 0};
    const std::uint64_t nb = use.neighbour_offsets[v], ne = use.neighbour_offsets[v + 1];
    for (std::uint64_t i = nb; i < ne; ++i)
      for (int a = 0; a < 3; ++a) mean[a] += mesh.nodes[use.neighbours[i]][a];
    for (double& m : mean) m /= double(ne - nb);
    return mean;
  };

  // Which cells are outside, kept up to date as nodes move: a move changes
  // the cells around the node and, through their centres, the tests of the
  // faces they share with their neighbours.
  // A node whose search found nothing is not searched again until a cell of
  // its changes (STUCK), which is what makes later sweeps cheap.
  std::vector<std::uint8_t> out(nc, 0), stuck(mesh.nodes.size(), 0);
  std::uint64_t outside = 0;
  const auto rejudge = [&](std::size_t c) {
    const std::uint8_t now = cell_standing(mesh, fg, cg, c, cf.of(c), gates).outside > 0;
    outside += now, outside -= out[c];
    out[c] = now;
    for (std::size_t f : cf.of(c))
      for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
        stuck[mesh.face_nodes[k]] = stuck[lead(mesh.face_nodes[k])] = 0;
  };
  // Rejudges the cells CELLS[0, COUNT) and the cells beside them, each once
  // (rejudge() of a cell is the same the second time, and a node's cells
  // share most of their neighbours: once per cell of the node beside it,
  // this was a quarter of the flange's first sweep, serial between its
  // parallel batches, and 40% less with each cell once).
  std::vector<std::uint32_t> rejudged(nc, 0);
  std::uint32_t rejudge_stamp = 0;
  const auto rejudge_around = [&](const auto* cells, std::size_t count) {
    ++rejudge_stamp;
    const auto once = [&](std::size_t c) {
      if (rejudged[c] == rejudge_stamp) return;
      rejudged[c] = rejudge_stamp;
      rejudge(c);
    };
    for (std::size_t i = 0; i < count; ++i) {
      const std::size_t c = cells[i];
      once(c);
      for (std::size_t f : cf.of(c))
        if (mesh.face_neighbour[f] >= 0) once(across(mesh, f, c));
    }
  };
  // Every cell judged at the start (cells_outside_gates(): cell_standing()'s
  // verdict, each face's tests once), unless the caller has just done so.
  // After that OUT stays exact without judging all again: a node's move, and
  // a patch's, changes the geometry of its cells only, and rejudge_around()
  // judges those and the cells beside them (judged through their centres).
  if (outside_now != nullptr && outside_now->size() == nc)
    out = *outside_now;
  else
    out = cells_outside_gates(mesh, fg, cg, cf, gates);
  for (std::size_t c = 0; c < nc; ++c) outside += out[c];
  {
    // The first lists: the nodes of the cells within kListedRings rings of
    // face neighbours of the cells outside, which holds what the sweeps
    // and the patches (grown by up to four rings) reach unless the cells
    // outside wander further.
    constexpr int kListedRings = 6;
    listed.assign(mesh.nodes.size(), 0);
    std::vector<std::uint8_t> in_region(nc, 0);
    std::vector<std::size_t> ring, next;
    for (std::size_t c = 0; c < nc; ++c)
      if (out[c]) in_region[c] = 1, ring.push_back(c);
    for (int r = 0; r <= kListedRings && !ring.empty(); ++r) {
      next.clear();
      for (const std::size_t c : ring)
        for (const std::size_t f : cf.of(c)) {
          for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
            listed[lead(mesh.face_nodes[k])] = 1;
          if (r == kListedRings || mesh.face_neighbour[f] < 0) continue;
          const std::size_t n = across(mesh, f, c);
          if (!in_region[n]) in_region[n] = 1, next.push_back(n);
        }
      ring.swap(next);
    }
    use = node_use(mesh, freedom, lead, &listed);
  }

  // The compass search of node V: true when it moved. Touches only V's
  // position, the geometry of V's faces and cells, and reads no further than
  // the cells beside V's cells, which is what lets independent nodes search
  // at the same time.
  const auto search = [&](std::uint32_t v) {
    const Vec start = mesh.nodes[v];
    GateStanding best = judge(v);
    if (best.outside == 0) return false;  // an earlier move fixed this one's cells
    // V's cells, those outside the gates first: an attempt that cannot win
    // shows it sooner (OUT changes only between batches).
    std::vector<std::uint32_t> cells(use.cells.begin() + std::ptrdiff_t(use.cell_offsets[v]),
                                     use.cells.begin() + std::ptrdiff_t(use.cell_offsets[v + 1]));
    std::stable_partition(cells.begin(), cells.end(), [&](std::uint32_t c) { return out[c] != 0; });
    Vec best_at = start;
    double average = 0;
    const std::uint64_t nb = use.neighbour_offsets[v], ne = use.neighbour_offsets[v + 1];
    for (std::uint64_t i = nb; i < ne; ++i) {
      const Vec& p = mesh.nodes[use.neighbours[i]];
      average += std::sqrt((p[0] - start[0]) * (p[0] - start[0]) + (p[1] - start[1]) * (p[1] - start[1]) +
                           (p[2] - start[2]) * (p[2] - start[2]));
    }
    if (ne == nb || !(average > 0)) return false;
    average /= double(ne - nb);
    // Which of them are folded over themselves now (cell_folded()): a move
    // must not fold one that is not. A node pushed through its cell's
    // opposite side can pass every gate and leaves the cell overlapping its
    // neighbours (347 such cells on the demo without this test).
    std::vector<std::uint8_t> folded_at_start(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i) folded_at_start[i] = cell_folded(mesh, cf.of(cells[i]));
    const auto folds_one = [&] {
      for (std::size_t i = 0; i < cells.size(); ++i)
        if (!folded_at_start[i] && cell_folded(mesh, cf.of(cells[i]))) return true;
      return false;
    };

    // A wall node's boundary faces, and the boundary faces near it that they
    // share no node with: those of the cells in its reach (its cells and the
    // cells beside them, whose nodes no search of the same batch moves).
    // Gathered when an attempt first wins: most searches never get there.
    std::vector<std::uint64_t> own_faces, near_faces;
    bool gathered = false;
    const auto gather = [&] {
      gathered = true;
      for (std::uint64_t i = use.face_offsets[v]; i < use.face_offsets[v + 1]; ++i)
        if (mesh.face_neighbour[use.faces[i]] < 0) own_faces.push_back(use.faces[i]);
      for (std::uint32_t c : cells) {
        const auto add_boundary = [&](std::size_t d) {
          for (std::size_t f : cf.of(d))
            if (mesh.face_neighbour[f] < 0) near_faces.push_back(f);
        };
        add_boundary(c);
        for (std::size_t f : cf.of(c))
          if (mesh.face_neighbour[f] >= 0) add_boundary(across(mesh, f, c));
      }
      std::sort(near_faces.begin(), near_faces.end());
      near_faces.erase(std::unique(near_faces.begin(), near_faces.end()), near_faces.end());
    };
    // Tries P (moved onto the wall for a wall node); keeps it if better.
    const auto attempt = [&](Vec p) {
      if (freedom[v] == NodeFreedom::OnWall && !onto_wall(p)) return false;
      place(v, p);
      remeasure(v);
      const GateStanding s = stand(cells.data(), cells.data() + cells.size(), &best);
      if (!s.better_than(best)) return false;
      if (freedom[v] == NodeFreedom::OnWall && !gathered) gather();
      if (!own_faces.empty() &&
          move_crosses_anew({mesh.face_offsets.data(), mesh.face_nodes.data(), mesh.nodes.data()}, v, start, own_faces,
                            near_faces))
        return false;
      if (folds_one()) return false;
      best = s, best_at = p;
      return true;
    };
    // The neighbours' mean first (Laplace's smoothing, what most meshes
    // want), then steps along the axes and the diagonals (a wall node: in its
    // tangent plane, below) from the best point so far, halved when none
    // helps: a compass search down to 1/64 of the mean edge.
    attempt(neighbour_mean(v));
    double step = 0.25 * average;
    // A wall node's steps lie in the wall's tangent plane (compass_directions).
    Vec normal{0, 0, 0};
    if (freedom[v] == NodeFreedom::OnWall)
      for (std::uint64_t i = use.face_offsets[v]; i < use.face_offsets[v + 1]; ++i)
        if (mesh.face_neighbour[use.faces[i]] < 0)
          for (int a = 0; a < 3; ++a) normal[a] += fg.area[use.faces[i]][a];
    std::array<Vec, 14> directions;
    const int direction_count = compass_directions(normal, directions);
    for (int round = 0; round < 16 && step > average / 64 && best.outside > 0; ++round) {
      bool improved = false;
      for (int d = 0; d < direction_count; ++d) {
        Vec p = best_at;
        for (int a = 0; a < 3; ++a) p[a] += step * directions[std::size_t(d)][a];
        improved |= attempt(p);
      }
      if (!improved) step *= 0.5;
    }
    place(v, best_at);
    judge(v);  // the geometry of the position kept
    return best_at != start;
  };

  // Whether wall node V, moved from FROM, lays one of its boundary faces over
  // a boundary face near it (three rings of boundary faces around it, fixed
  // nodes' faces too) that it did not cross from there.
  std::vector<std::uint64_t> boundary_offsets, boundary_faces;
  group<std::uint64_t>(
      mesh.nodes.size(),
      [&](const auto& add) {
        for (std::size_t f = 0; f < mesh.face_count(); ++f)
          if (mesh.face_neighbour[f] < 0)
            for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k) add(mesh.face_nodes[k], f);
      },
      boundary_offsets, boundary_faces);
  std::vector<std::uint32_t> node_seen(mesh.nodes.size(), std::numeric_limits<std::uint32_t>::max());
  std::vector<std::uint32_t> face_seen(mesh.face_count(), std::numeric_limits<std::uint32_t>::max());
  const auto crosses_wider = [&](std::uint32_t v, const Vec& from) {
    std::vector<std::uint64_t> own(boundary_faces.begin() + std::ptrdiff_t(boundary_offsets[v]),
                                   boundary_faces.begin() + std::ptrdiff_t(boundary_offsets[v + 1]));
    std::vector<std::uint64_t> near;
    std::vector<std::uint32_t> wave{v};
    node_seen[v] = v;
    for (int ring = 0; ring < 3; ++ring) {
      std::vector<std::uint32_t> next;
      for (std::uint32_t u : wave)
        for (std::uint64_t i = boundary_offsets[u]; i < boundary_offsets[u + 1]; ++i) {
          const std::uint64_t f = boundary_faces[i];
          if (face_seen[f] == v) continue;
          face_seen[f] = v;
          near.push_back(f);
          for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
            if (node_seen[mesh.face_nodes[k]] != v) node_seen[mesh.face_nodes[k]] = v, next.push_back(mesh.face_nodes[k]);
        }
      wave.swap(next);
    }
    return move_crosses_anew({mesh.face_offsets.data(), mesh.face_nodes.data(), mesh.nodes.data()}, v, from, own, near);
  };

  // One compass sweep over the movable nodes of the cells outside the gates,
  // in batches of nodes whose reach (their cells and the cells beside them)
  // does not overlap, each batch searched in parallel: a batch is chosen
  // greedily in node order from what the earlier batches left, so the
  // result is the same for any number of threads. The number of nodes moved.
  std::vector<std::uint8_t> active(mesh.nodes.size());
  std::vector<std::uint32_t> claimed(nc, 0);
  std::uint32_t stamp = 0;
  const auto compass_sweep = [&] {
    std::fill(active.begin(), active.end(), 0);
    for (std::size_t c = 0; c < nc; ++c) {
      if (!out[c]) continue;
      for (std::size_t f : cf.of(c))
        for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
          if (freedom[lead(mesh.face_nodes[k])] != NodeFreedom::Fixed) active[lead(mesh.face_nodes[k])] = 1;
    }
    std::vector<std::uint32_t> todo, rest, batch;
    for (std::uint32_t v = 0; v < mesh.nodes.size(); ++v)
      if (active[v] && !stuck[v]) todo.push_back(v);
    for_listed(todo);
    // Calls EACH(c) for every cell V's search may touch or read.
    const auto reach = [&](std::uint32_t v, const auto& each) {
      for (std::uint64_t i = use.cell_offsets[v]; i < use.cell_offsets[v + 1]; ++i) {
        const std::size_t c = use.cells[i];
        each(c);
        for (std::size_t f : cf.of(c))
          if (mesh.face_neighbour[f] >= 0)
            each(across(mesh, f, c));
      }
    };
    std::uint64_t moves = 0;
    std::vector<std::uint8_t> moved;
    std::vector<Vec> from;
    while (!todo.empty()) {
      ++stamp;
      batch.clear();
      rest.clear();
      for (std::uint32_t v : todo) {
        bool free_reach = true;
        reach(v, [&](std::size_t c) { free_reach = free_reach && claimed[c] != stamp; });
        if (!free_reach) {
          rest.push_back(v);
          continue;
        }
        reach(v, [&](std::size_t c) { claimed[c] = stamp; });
        batch.push_back(v);
      }
      moved.assign(batch.size(), 0);
      from.resize(batch.size());
      for (std::size_t i = 0; i < batch.size(); ++i) from[i] = mesh.nodes[batch[i]];
      // One search per task: a batch has a few nodes (six on average on the
      // benchmark's flange) of 0.1 ms each, which a grain of 8 ran on one core.
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, batch.size(), 1), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) moved[i] = search(batch[i]);
      });
      // A search sees only the boundary faces of the cells in its reach; a
      // wall node that went further can lay a face over one beyond. Checked
      // here against the boundary faces of three rings of nodes around it,
      // in batch order (the same for any thread count); such a move is undone.
      for (std::size_t i = 0; i < batch.size(); ++i) {
        const std::uint32_t v = batch[i];
        if (!moved[i] || freedom[v] != NodeFreedom::OnWall) continue;
        if (!crosses_wider(v, from[i])) continue;
        place(v, from[i]);
        judge(v);
        moved[i] = 0;
      }
      // The bookkeeping in batch order: nodes with nothing to gain rest
      // until a cell of theirs changes, which the moves then mark.
      for (std::size_t i = 0; i < batch.size(); ++i)
        if (!moved[i]) stuck[batch[i]] = 1;
      for (std::size_t i = 0; i < batch.size(); ++i) {
        if (!moved[i]) continue;
        ++moves;
        const std::uint32_t v = batch[i];
        rejudge_around(use.cells.data() + use.cell_offsets[v], use.cell_offsets[v + 1] - use.cell_offsets[v]);
      }
      todo.swap(rest);
    }
    return moves;
  };

  // Patch smoothing, for tangles no single node can undo: the cells outside
  // the gates grown by RINGS layers of face neighbours, split into connected
  // patches; in each, the free nodes off the patch's skin (the skin and every
  // wall and domain side stay) are Laplace-smoothed together, and the result
  // is kept only if the patch then stands better. On a patch whose skin is
  // sound, smoothing to the neighbours' mean untangles (Tutte's theorem in the
  // plane; usually in space). Returns the patches improved.
  std::vector<std::int32_t> in_patch(nc, -1);
  const auto folded_in = [&](const std::vector<std::size_t>& cells) {
    std::size_t n = 0;
    for (std::size_t c : cells) n += cell_folded(mesh, cf.of(c));
    return n;
  };
  const auto smooth_patches = [&](int rings) {
    std::vector<std::uint8_t> grown = out;
    for (int r = 0; r < rings; ++r) {
      std::vector<std::uint8_t> next = grown;
      for (std::size_t f = 0; f < mesh.face_count(); ++f) {
        const std::int64_t a = mesh.face_owner[f], b = mesh.face_neighbour[f];
        if (b >= 0 && (grown[std::size_t(a)] || grown[std::size_t(b)])) next[std::size_t(a)] = next[std::size_t(b)] = 1;
      }
      grown = std::move(next);
    }
    {
      // The patches move free nodes of these cells, by their neighbour lists.
      std::vector<std::uint32_t> touched;
      for (std::size_t c = 0; c < nc; ++c)
        if (grown[c])
          for (const std::size_t f : cf.of(c))
            for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
              if (freedom[mesh.face_nodes[k]] == NodeFreedom::Free) touched.push_back(mesh.face_nodes[k]);
      for_listed(touched);
    }
    std::fill(in_patch.begin(), in_patch.end(), -1);
    std::uint64_t improved = 0;
    std::vector<std::size_t> cells, stack;
    std::vector<std::uint32_t> nodes;
    std::vector<Vec> saved, next;
    std::vector<std::uint8_t> skin(mesh.nodes.size(), 0);
    for (std::size_t start = 0; start < nc; ++start) {
      if (!grown[start] || in_patch[start] >= 0) continue;
      cells.clear();
      stack.assign(1, start);
      in_patch[start] = std::int32_t(start);
      while (!stack.empty()) {
        const std::size_t c = stack.back();
        stack.pop_back();
        cells.push_back(c);
        for (std::size_t f : cf.of(c)) {
          if (mesh.face_neighbour[f] < 0) continue;
          const std::size_t n = across(mesh, f, c);
          if (grown[n] && in_patch[n] < 0) in_patch[n] = std::int32_t(start), stack.push_back(n);
        }
      }
      std::sort(cells.begin(), cells.end());
      // The skin: faces with a side outside this patch, and the mesh's boundary.
      nodes.clear();
      for (std::size_t c : cells)
        for (std::size_t f : cf.of(c)) {
          const std::int64_t a = mesh.face_owner[f], b = mesh.face_neighbour[f];
          const bool on_skin = b < 0 || in_patch[std::size_t(a)] != in_patch[std::size_t(b)];
          for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k) {
            nodes.push_back(mesh.face_nodes[k]);
            if (on_skin) skin[mesh.face_nodes[k]] = 1;
          }
        }
      std::sort(nodes.begin(), nodes.end());
      nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
      const auto judge_patch = [&] {
        for (std::size_t c : cells)
          for (std::size_t f : cf.of(c)) update_face_geometry(mesh, f, fg);
        for (std::size_t c : cells) update_cell_geometry(mesh, fg, c, cf.of(c), cg);
        GateStanding s;
        for (std::size_t c : cells) s.add(cell_standing(mesh, fg, cg, c, cf.of(c), gates));
        return s;
      };
      std::vector<std::uint32_t> moving;
      for (std::uint32_t v : nodes)
        if (!skin[v] && freedom[v] == NodeFreedom::Free) moving.push_back(v);
      for (std::uint32_t v : nodes) skin[v] = 0;
      if (moving.empty()) continue;
      const GateStanding before = judge_patch();
      const std::size_t folded_before = folded_in(cells);
      saved.clear();
      for (std::uint32_t v : moving) saved.push_back(mesh.nodes[v]);
      next.resize(moving.size());
      for (int iteration = 0; iteration < 30; ++iteration) {
        for (std::size_t i = 0; i < moving.size(); ++i) next[i] = neighbour_mean(moving[i]);
        for (std::size_t i = 0; i < moving.size(); ++i) mesh.nodes[moving[i]] = next[i];
      }
      // Kept only if it folds no more cells than there were (a rule of no
      // cell newly folded kept fewer patches: 320 cells taken out on the
      // demo against 100).
      if (judge_patch().better_than(before) && folded_in(cells) <= folded_before) {
        ++improved;
        rejudge_around(cells.data(), cells.size());
      } else {
        for (std::size_t i = 0; i < moving.size(); ++i) mesh.nodes[moving[i]] = saved[i];
        judge_patch();
      }
    }
    return improved;
  };

  result.outside_before = outside;
  // Compass sweeps until they stall, then patches of growing size, then
  // compass sweeps again on what the patches changed.
  // A phase also ends when three sweeps in a row bring no cell inside: the
  // moves left then only shave margins (on the flange of the benchmark, ten
  // sweeps of one move each, 0.1 s, for nothing).
  for (int phase = 0; phase < 3 && outside > 0; ++phase) {
    std::uint64_t fewest = outside;
    int idle = 0;
    for (int sweep = 0; sweep < max_sweeps && outside > 0 && idle < 3; ++sweep) {
      const std::uint64_t moves = compass_sweep();
      ++result.sweeps;
      result.moves += moves;
      if (moves == 0) break;
      idle = outside < fewest ? 0 : idle + 1;
      fewest = std::min(fewest, outside);
    }
    if (outside == 0 || phase == 2) break;
    result.patches += smooth_patches(2 + 2 * phase);
  }
  result.outside_after = outside;
  result.outside = std::move(out);
  return result;
}

}  // namespace lm
