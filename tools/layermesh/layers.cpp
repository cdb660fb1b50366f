// layers.cpp — the front and the layered mesh (layers.hpp states the contracts).
#include "tools/layermesh/layers.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "libcommon/errors.hpp"
#include "tools/meshcheck/metrics.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

// One side of a front edge as a face's loop visits it.
struct HalfEdge {
  std::uint32_t lo, hi;  // front nodes, lo < hi
  std::uint32_t face;
  bool forward;  // the loop goes lo -> hi
  bool operator<(const HalfEdge& o) const {
    if (lo != o.lo) return lo < o.lo;
    if (hi != o.hi) return hi < o.hi;
    return face < o.face;
  }
};

Vec face_centre(const Mesh& mesh, std::size_t f) {
  Vec c{0, 0, 0};
  const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
  for (std::uint64_t k = b; k < e; ++k)
    for (int a = 0; a < 3; ++a) c[a] += mesh.nodes[mesh.face_nodes[k]][a];
  for (int a = 0; a < 3; ++a) c[a] /= double(e - b);
  return c;
}

// True when every node of face F lies on one side plane of the box LO..HI.
bool on_box_side(const Mesh& mesh, std::size_t f, const Vec& lo, const Vec& hi) {
  const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
  for (int a = 0; a < 3; ++a)
    for (const double plane : {lo[a], hi[a]}) {
      bool all = true;
      for (std::uint64_t k = b; k < e && all; ++k) all = mesh.nodes[mesh.face_nodes[k]][a] == plane;
      if (all) return true;
    }
  return false;
}

// One pass: the front of the current removal, or the cells to remove more.
// Returns true when FRONT is final (nothing to repair).
bool try_front(const Mesh& mesh, std::vector<std::uint8_t>& removed, LayerFront& front, std::uint64_t& repaired,
               FrontRefusal& refusal) {
  front = LayerFront();
  const std::size_t faces = mesh.face_count();
  std::vector<std::int64_t> front_of_node(mesh.nodes.size(), -1);
  // Front faces in mesh order, loops toward the removed side.
  std::vector<std::uint32_t> loops;  // mesh node ids
  for (std::size_t f = 0; f < faces; ++f) {
    const std::int64_t o = mesh.face_owner[f], n = mesh.face_neighbour[f];
    if (n < 0 || bool(removed[o]) == bool(removed[n])) continue;
    const bool owner_kept = !removed[o];
    front.mesh_face.push_back(f);
    front.kept_cell.push_back(owner_kept ? o : n);
    const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
    // The stored normal points owner -> neighbour: toward the removed side when the owner is kept.
    if (owner_kept)
      for (std::uint64_t k = b; k < e; ++k) loops.push_back(mesh.face_nodes[k]);
    else
      for (std::uint64_t k = e; k > b; --k) loops.push_back(mesh.face_nodes[k - 1]);
    front.face_offsets.push_back(loops.size());
  }
  for (std::uint32_t v : loops) front_of_node[v] = 0;
  for (std::size_t v = 0; v < mesh.nodes.size(); ++v)
    if (front_of_node[v] == 0) {
      front_of_node[v] = std::int64_t(front.nodes.size());
      front.nodes.push_back(std::uint32_t(v));
    }
  front.face_nodes.resize(loops.size());
  for (std::size_t k = 0; k < loops.size(); ++k) front.face_nodes[k] = std::uint32_t(front_of_node[loops[k]]);

  // Edges: every loop's consecutive pairs, sorted so the sides of one edge meet.
  std::vector<HalfEdge> halves;
  halves.reserve(front.face_nodes.size());
  for (std::size_t f = 0; f < front.face_count(); ++f) {
    const std::uint64_t b = front.face_offsets[f], e = front.face_offsets[f + 1];
    for (std::uint64_t k = b; k < e; ++k) {
      const std::uint32_t p = front.face_nodes[k], q = front.face_nodes[k + 1 < e ? k + 1 : b];
      halves.push_back(HalfEdge{std::min(p, q), std::max(p, q), std::uint32_t(f), p < q});
    }
  }
  std::sort(halves.begin(), halves.end());
  std::vector<std::uint8_t> remove_more(mesh.cell_count(), 0);
  bool repair = false;
  for (std::size_t i = 0; i < halves.size();) {
    std::size_t j = i;
    while (j < halves.size() && halves[j].lo == halves[i].lo && halves[j].hi == halves[i].hi) ++j;
    const std::size_t count = j - i;
    if (count == 2 && halves[i].forward != halves[i + 1].forward) {
      LayerFront::Edge edge;
      const HalfEdge& first = halves[i];
      edge.a = first.forward ? first.lo : first.hi;
      edge.b = first.forward ? first.hi : first.lo;
      edge.face[0] = first.face;
      edge.face[1] = halves[i + 1].face;
      front.edges.push_back(edge);
    } else if (count == 1) {
      refusal.reason = "the layer region reaches the domain's boundary (a front edge with one face)";
      refusal.at = mesh.nodes[front.nodes[halves[i].lo]];
      front = LayerFront();
      return true;
    } else {
      // Four or more faces (or two of one orientation): a non-manifold edge.
      for (std::size_t k = i; k < j; ++k) remove_more[front.kept_cell[halves[k].face]] = 1;
      repair = true;
    }
    i = j;
  }
  if (!repair) {
    // Non-manifold nodes: the faces around a node must form one fan, joined
    // through the edges at that node.
    const std::size_t nodes = front.nodes.size();
    std::vector<std::uint32_t> face_start(nodes + 1, 0), edge_start(nodes + 1, 0);
    for (std::uint32_t v : front.face_nodes) ++face_start[v + 1];
    for (const auto& e : front.edges) ++edge_start[e.a + 1], ++edge_start[e.b + 1];
    std::partial_sum(face_start.begin(), face_start.end(), face_start.begin());
    std::partial_sum(edge_start.begin(), edge_start.end(), edge_start.begin());
    std::vector<std::uint32_t> node_faces(face_start.back()), node_edges(edge_start.back());
    {
      std::vector<std::uint32_t> fill(face_start.begin(), face_start.end() - 1);
      for (std::size_t f = 0; f < front.face_count(); ++f)
        for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k)
          node_faces[fill[front.face_nodes[k]]++] = std::uint32_t(f);
      std::vector<std::uint32_t> efill(edge_start.begin(), edge_start.end() - 1);
      for (std::size_t e = 0; e < front.edges.size(); ++e) {
        node_edges[efill[front.edges[e].a]++] = std::uint32_t(e);
        node_edges[efill[front.edges[e].b]++] = std::uint32_t(e);
      }
    }
    std::vector<std::uint32_t> parent;
    for (std::size_t v = 0; v < nodes; ++v) {
      const std::uint32_t fb = face_start[v], fe = face_start[v + 1];
      parent.resize(fe - fb);
      std::iota(parent.begin(), parent.end(), 0u);
      const auto find = [&](std::uint32_t x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
      };
      const auto local = [&](std::uint32_t face) {
        return std::uint32_t(std::find(node_faces.begin() + fb, node_faces.begin() + fe, face) - node_faces.begin() - fb);
      };
      for (std::uint32_t k = edge_start[v]; k < edge_start[v + 1]; ++k) {
        const auto& e = front.edges[node_edges[k]];
        const std::uint32_t x = find(local(e.face[0])), y = find(local(e.face[1]));
        if (x != y) parent[std::max(x, y)] = std::min(x, y);
      }
      std::size_t fans = 0;
      for (std::uint32_t k = 0; k < parent.size(); ++k) fans += find(k) == k;
      if (fans > 1) {
        for (std::uint32_t k = fb; k < fe; ++k) remove_more[front.kept_cell[node_faces[k]]] = 1;
        repair = true;
      }
    }
  }
  if (!repair) return true;
  for (std::size_t c = 0; c < remove_more.size(); ++c)
    if (remove_more[c] && !removed[c]) removed[c] = 1, ++repaired;
  return false;
}

}  // namespace

LayerFront extract_front(const Mesh& mesh, std::vector<std::uint8_t>& removed, std::uint64_t& repaired,
                         FrontRefusal& refusal) {
  if (removed.size() != mesh.cell_count()) throw InternalError("extract_front: one removal flag per cell expected");
  refusal = FrontRefusal();
  repaired = 0;
  Vec lo{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
         std::numeric_limits<double>::infinity()};
  Vec hi{-lo[0], -lo[1], -lo[2]};
  for (const Vec& p : mesh.nodes)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  for (std::size_t f = 0; f < mesh.face_count(); ++f)
    if (mesh.face_neighbour[f] < 0 && removed[mesh.face_owner[f]] && on_box_side(mesh, f, lo, hi)) {
      refusal.reason = "the layer region reaches the domain's boundary";
      refusal.at = face_centre(mesh, f);
      return LayerFront();
    }
  LayerFront front;
  for (int pass = 0; pass < 1000; ++pass) {
    if (try_front(mesh, removed, front, repaired, refusal)) {
      if (refusal.reason.empty()) {
        // The repairs may have removed cells on the domain's boundary.
        for (std::size_t f = 0; f < mesh.face_count(); ++f)
          if (mesh.face_neighbour[f] < 0 && removed[mesh.face_owner[f]] && on_box_side(mesh, f, lo, hi)) {
            refusal.reason = "the layer region reaches the domain's boundary";
            refusal.at = face_centre(mesh, f);
            return LayerFront();
          }
      }
      return front;
    }
  }
  throw InternalError("extract_front: the front's repairs did not end");
}

std::vector<double> layer_heights(int layers, double first, double growth) {
  std::vector<double> z(std::size_t(std::max(0, layers)) + 1, 0.0);
  double h = first;
  for (int k = 1; k <= layers; ++k) {
    z[k] = z[k - 1] + h;
    h *= growth;
  }
  return z;
}

std::vector<double> fitted_layer_heights(int layers, double first, double growth, double room) {
  if (!(first > 0) || !(room >= first) || layers <= 0) return {0.0};
  // A hair of slack so that a room of exactly n first heights holds n.
  const int count = int(std::min<double>(layers, std::floor(room / first * (1 + 1e-12))));
  std::vector<double> z = layer_heights(count, first, growth);
  if (z.back() <= room || !(growth > 1)) return z;
  // The stack's height grows with the growth: bisect between 1 (count first
  // heights, which fit) and GROWTH (which does not).
  double low = 1, high = growth;
  for (int step = 0; step < 60; ++step) {
    const double mid = 0.5 * (low + high);
    (layer_heights(count, first, mid).back() <= room ? low : high) = mid;
  }
  return layer_heights(count, first, low);
}

std::vector<int> node_layers(const LayerFront& front, const std::vector<int>& face_layers) {
  std::vector<int> n(front.nodes.size(), 0);
  for (std::size_t f = 0; f < front.face_count(); ++f)
    for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k)
      n[front.face_nodes[k]] = std::max(n[front.face_nodes[k]], face_layers[f]);
  return n;
}

void front_neighbours(const LayerFront& front, std::vector<std::uint32_t>& offsets,
                      std::vector<std::uint32_t>& neighbours) {
  offsets.assign(front.nodes.size() + 1, 0);
  for (const auto& e : front.edges) ++offsets[e.a + 1], ++offsets[e.b + 1];
  std::partial_sum(offsets.begin(), offsets.end(), offsets.begin());
  neighbours.assign(offsets.back(), 0);
  std::vector<std::uint32_t> fill(offsets.begin(), offsets.end() - 1);
  for (const auto& e : front.edges) neighbours[fill[e.a]++] = e.b, neighbours[fill[e.b]++] = e.a;
  for (std::size_t v = 0; v < front.nodes.size(); ++v)
    std::sort(neighbours.begin() + offsets[v], neighbours.begin() + offsets[v + 1]);
}

void front_faces_at_nodes(const LayerFront& front, std::vector<std::uint32_t>& offsets,
                          std::vector<std::uint32_t>& faces) {
  offsets.assign(front.nodes.size() + 1, 0);
  for (std::uint32_t v : front.face_nodes) ++offsets[v + 1];
  std::partial_sum(offsets.begin(), offsets.end(), offsets.begin());
  faces.assign(offsets.back(), 0);
  std::vector<std::uint32_t> fill(offsets.begin(), offsets.end() - 1);
  for (std::size_t f = 0; f < front.face_count(); ++f)
    for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k)
      faces[fill[front.face_nodes[k]]++] = std::uint32_t(f);
}

void drop_repeats(std::vector<std::uint32_t>& loop) {
  // In place: it runs for every face of every layered mesh built.
  std::size_t kept = 0;
  for (std::size_t k = 0; k < loop.size(); ++k)
    if (kept == 0 || loop[kept - 1] != loop[k]) loop[kept++] = loop[k];
  while (kept > 1 && loop[kept - 1] == loop[0]) --kept;
  loop.resize(kept);
}

std::vector<std::uint32_t> faces_badly_joined(const LayerFront& front, const std::vector<std::uint32_t>& same_as) {
  std::vector<std::uint32_t> bad, loop;
  for (std::size_t f = 0; f < front.face_count(); ++f) {
    loop.clear();
    for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k)
      loop.push_back(same_as[front.face_nodes[k]]);
    drop_repeats(loop);
    std::vector<std::uint32_t> sorted = loop;
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) bad.push_back(std::uint32_t(f));
  }
  return bad;
}

void build_layered_mesh(const Mesh& mesh, const std::vector<std::uint8_t>& removed, const LayerFront& front,
                        const ColumnSpec& spec, const std::vector<MeshZone>& zones, Mesh& out,
                        LayeredCells& cells) {
  const std::size_t front_nodes = front.nodes.size(), front_faces = front.face_count();
  const int max_layers = int(spec.heights.size()) - 1;
  if (spec.surface.size() != front_nodes || spec.normal.size() != front_nodes ||
      spec.wall_zone.size() != front_faces || spec.layers.size() != front_faces || max_layers < 0)
    throw InternalError("build_layered_mesh: the column spec does not fit the front");
  for (int n : spec.layers)
    if (n < 0 || n > max_layers) throw InternalError("build_layered_mesh: a layer count outside 0..layers");
  if (!spec.same_as.empty() && spec.same_as.size() != front_nodes)
    throw InternalError("build_layered_mesh: one join per front node expected");
  const std::size_t stride = spec.heights.size();
  if (!spec.node_heights.empty() && spec.node_heights.size() != front_nodes * stride)
    throw InternalError("build_layered_mesh: one stack of heights per front node expected");
  const auto same_as = [&](std::uint32_t v) { return spec.same_as.empty() ? v : spec.same_as[v]; };
  std::int32_t interior_zone = -1;
  for (const MeshZone& z : mesh.zones)
    if (z.kind == ZoneKind::Interior && interior_zone < 0) interior_zone = z.id;
  if (interior_zone < 0) throw InternalError("build_layered_mesh: the mesh has no interior zone");

  out = Mesh();
  // Nodes: those of the kept cells' faces, then the columns'.
  const std::size_t faces = mesh.face_count();
  std::vector<std::int64_t> node_id(mesh.nodes.size(), -1);
  for (std::size_t f = 0; f < faces; ++f) {
    const std::int64_t o = mesh.face_owner[f], n = mesh.face_neighbour[f];
    if (removed[o] && (n < 0 || removed[n])) continue;
    for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k) node_id[mesh.face_nodes[k]] = 0;
  }
  cells = LayeredCells();
  for (std::size_t v = 0; v < mesh.nodes.size(); ++v)
    if (node_id[v] == 0) {
      node_id[v] = std::int64_t(out.nodes.size());
      out.nodes.push_back(mesh.nodes[v]);
      cells.kept_node_source.push_back(std::uint32_t(v));
    }
  const std::vector<int> n_node = node_layers(front, spec.layers);
  std::vector<std::uint32_t>& stack_base = cells.surface_node;  // surface node; layer k at base + k
  stack_base.resize(front_nodes);
  for (std::size_t v = 0; v < front_nodes; ++v) {
    if (same_as(std::uint32_t(v)) != v) {
      // Shares the surface node of a lower front node, and carries no layers.
      if (same_as(std::uint32_t(v)) > v || n_node[v] != 0 || n_node[same_as(std::uint32_t(v))] != 0)
        throw InternalError("build_layered_mesh: a joined node with layers, or joined to a higher one");
      stack_base[v] = stack_base[same_as(std::uint32_t(v))];
      continue;
    }
    stack_base[v] = std::uint32_t(out.nodes.size());
    for (int k = 0; k <= n_node[v]; ++k) {
      const double z = spec.height(v, k);
      if (!std::isfinite(z)) throw InternalError("build_layered_mesh: a node carries more layers than its stack has heights");
      out.nodes.push_back({spec.surface[v][0] + spec.normal[v][0] * z, spec.surface[v][1] + spec.normal[v][1] * z,
                           spec.surface[v][2] + spec.normal[v][2] * z});
    }
  }
  constexpr int kTop = std::numeric_limits<int>::max();
  const auto level_node = [&](std::uint32_t v, int k) -> std::uint32_t {
    if (k == kTop) return std::uint32_t(node_id[front.nodes[v]]);
    return stack_base[v] + std::uint32_t(k);
  };

  // The faces, about: the octree's, each column's wall face and caps, and
  // each front edge's sides (reserved: this runs once per round of the
  // layer loop).
  {
    std::size_t stack_faces = 0;
    for (int n : spec.layers) stack_faces += std::size_t(n) + 1;
    const std::size_t side_faces = front.edges.size() * std::size_t(max_layers + 1);
    const std::size_t estimate = faces + stack_faces + side_faces;
    out.face_offsets.reserve(estimate + 1);
    out.face_owner.reserve(estimate);
    out.face_neighbour.reserve(estimate);
    out.face_zone.reserve(estimate);
    out.face_nodes.reserve(mesh.face_nodes.size() + 4 * (stack_faces + side_faces));
  }

  // Cells: the kept ones in order, then each column's layers and transition cell.
  std::vector<std::int64_t> cell_id(mesh.cell_count(), -1);
  std::int64_t next_cell = 0;
  for (std::size_t c = 0; c < mesh.cell_count(); ++c)
    if (!removed[c]) cell_id[c] = next_cell++;
  cells.first_column_cell = next_cell;
  std::vector<std::int64_t> column_base(front_faces);
  for (std::size_t f = 0; f < front_faces; ++f) {
    column_base[f] = next_cell;
    next_cell += spec.layers[f] + 1;
  }
  // The cell of column F between levels HI - 1 and HI (kTop: the transition cell).
  const auto column_cell = [&](std::size_t f, int hi) {
    return hi <= spec.layers[f] ? column_base[f] + hi - 1 : column_base[f] + spec.layers[f];
  };
  std::vector<std::uint32_t> cell_faces(std::size_t(next_cell), 0);
  std::vector<std::uint8_t> cell_non_quad(std::size_t(next_cell), 0);
  std::vector<std::uint32_t> loop;
  // Emits LOOP (joined surface nodes may repeat: they are dropped; a loop
  // left with fewer than three nodes has no area and is no face). Returns
  // whether a face was made.
  const auto emit = [&](std::int64_t owner, std::int64_t neighbour, std::int32_t zone) {
    if (!spec.same_as.empty()) {
      drop_repeats(loop);
      if (loop.size() < 3) return false;
    }
    if (neighbour >= 0 && neighbour < owner) {
      std::reverse(loop.begin(), loop.end());
      std::swap(owner, neighbour);
    }
    out.face_nodes.insert(out.face_nodes.end(), loop.begin(), loop.end());
    out.face_offsets.push_back(out.face_nodes.size());
    out.face_owner.push_back(owner);
    out.face_neighbour.push_back(neighbour);
    out.face_zone.push_back(zone);
    for (std::int64_t c : {owner, neighbour})
      if (c >= 0) {
        ++cell_faces[c];
        if (loop.size() != 4) cell_non_quad[c] = 1;
      }
    return true;
  };

  // The octree's faces that stay, the front faces now inside.
  std::vector<std::int64_t> front_of_face(faces, -1);
  for (std::size_t f = 0; f < front_faces; ++f) front_of_face[front.mesh_face[f]] = std::int64_t(f);
  for (std::size_t f = 0; f < faces; ++f) {
    const std::int64_t o = mesh.face_owner[f], n = mesh.face_neighbour[f];
    if (front_of_face[f] >= 0) {
      const std::size_t ff = std::size_t(front_of_face[f]);
      loop.clear();
      for (std::uint64_t k = front.face_offsets[ff]; k < front.face_offsets[ff + 1]; ++k)
        loop.push_back(level_node(front.face_nodes[k], kTop));
      // The loop's normal points from the kept cell toward the column.
      emit(cell_id[front.kept_cell[ff]], column_cell(ff, kTop), mesh.face_zone[f]);
      continue;
    }
    if (removed[o] || (n >= 0 && removed[n])) continue;
    loop.clear();
    for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
      loop.push_back(std::uint32_t(node_id[mesh.face_nodes[k]]));
    emit(cell_id[o], n < 0 ? -1 : cell_id[n], mesh.face_zone[f]);
  }

  // Each column's surface face and layer caps.
  cells.wall_face.assign(front_faces, 0);
  for (std::size_t f = 0; f < front_faces; ++f) {
    const std::uint64_t b = front.face_offsets[f], e = front.face_offsets[f + 1];
    loop.clear();
    for (std::uint64_t k = b; k < e; ++k) loop.push_back(level_node(front.face_nodes[k], 0));
    cells.wall_face[f] = out.face_count();
    if (!emit(column_cell(f, 1), -1, spec.wall_zone[f])) cells.wall_face[f] = kNoWallFace;  // normal toward the body: out of the domain
    for (int level = 1; level <= spec.layers[f]; ++level) {
      loop.clear();
      for (std::uint64_t k = e; k > b; --k) loop.push_back(level_node(front.face_nodes[k - 1], level));
      emit(column_cell(f, level), column_cell(f, level + 1), interior_zone);  // normal up, from the lower cell
    }
  }
  // The sides between columns, split at every level either column has. The
  // loop a@lo, b@lo, (b's nodes up), b@hi, a@hi, (a's nodes down) has its
  // normal toward face[0]'s column (whose loop runs a -> b, normal toward the
  // body).
  for (const auto& edge : front.edges) {
    const std::size_t f0 = edge.face[0], f1 = edge.face[1];
    const int top_layer = std::max(spec.layers[f0], spec.layers[f1]);
    for (int level = 1; level <= top_layer; ++level) {
      loop = {level_node(edge.a, level - 1), level_node(edge.b, level - 1), level_node(edge.b, level),
              level_node(edge.a, level)};
      emit(column_cell(f1, level), column_cell(f0, level), interior_zone);
    }
    loop.clear();
    loop.push_back(level_node(edge.a, top_layer));
    for (int k = top_layer; k <= n_node[edge.b]; ++k) loop.push_back(level_node(edge.b, k));
    loop.push_back(level_node(edge.b, kTop));
    loop.push_back(level_node(edge.a, kTop));
    for (int k = n_node[edge.a]; k > top_layer; --k) loop.push_back(level_node(edge.a, k));
    emit(column_cell(f1, kTop), column_cell(f0, kTop), interior_zone);
  }

  // Cells' types, keys, zones; the fields.
  out.cell_type.resize(std::size_t(next_cell));
  out.cell_key.assign(std::size_t(next_cell), OctKey{0, 0, kNoLevel});
  out.cell_zone.assign(std::size_t(next_cell), -1);
  cells.column.assign(std::size_t(next_cell), -1);
  cells.layer.assign(std::size_t(next_cell), 0);
  for (std::size_t c = 0; c < mesh.cell_count(); ++c) {
    if (removed[c]) continue;
    out.cell_type[cell_id[c]] = mesh.cell_type[c];
    out.cell_key[cell_id[c]] = mesh.cell_key[c];
    out.cell_zone[cell_id[c]] = mesh.cell_zone[c];
  }
  for (std::size_t f = 0; f < front_faces; ++f)
    for (int k = 0; k <= spec.layers[f]; ++k) {
      const std::int64_t c = column_base[f] + k;
      out.cell_type[c] = cell_faces[c] == 6 && !cell_non_quad[c] ? CellType::Hex : CellType::Polyhedron;
      out.cell_zone[c] = mesh.cell_zone[front.kept_cell[f]];
      cells.column[c] = std::int64_t(f);
      cells.layer[c] = k < spec.layers[f] ? k + 1 : 0;
    }
  MeshField layer{"layer", FieldLocation::Cell, 1, {}}, level{"level", FieldLocation::Cell, 1, {}};
  layer.values.assign(cells.layer.begin(), cells.layer.end());
  level.values.resize(std::size_t(next_cell));
  for (std::size_t c = 0; c < std::size_t(next_cell); ++c)
    level.values[c] = out.cell_key[c].level == kNoLevel ? -1.0 : double(out.cell_key[c].level);
  out.fields = {std::move(layer), std::move(level)};

  // The zones in use, in the table's order: ids ascending, each once, found
  // by marking each id seen (a sort of every face's and cell's id was a
  // quarter of this function's time, and it runs once per round).
  std::vector<std::int32_t> used;
  {
    std::int32_t lowest = 0, highest = -1;
    for (const auto* ids : {&out.face_zone, &out.cell_zone})
      for (const std::int32_t id : *ids) lowest = std::min(lowest, id), highest = std::max(highest, id);
    const std::int64_t span = std::int64_t(highest) - lowest + 1;
    if (span <= (std::int64_t{1} << 20)) {
      std::vector<std::uint8_t> seen(std::size_t(span), 0);
      for (const auto* ids : {&out.face_zone, &out.cell_zone})
        for (const std::int32_t id : *ids) seen[std::size_t(std::int64_t(id) - lowest)] = 1;
      for (std::size_t i = 0; i < seen.size(); ++i)
        if (seen[i]) used.push_back(std::int32_t(std::int64_t(i) + lowest));
    } else {  // ids too far apart for a table (zone tables number from 0): sorted
      used.assign(out.face_zone.begin(), out.face_zone.end());
      used.insert(used.end(), out.cell_zone.begin(), out.cell_zone.end());
      std::sort(used.begin(), used.end());
      used.erase(std::unique(used.begin(), used.end()), used.end());
    }
  }
  for (const MeshZone& z : zones)
    if (std::binary_search(used.begin(), used.end(), z.id)) out.zones.push_back(z);
  for (std::int32_t id : used)
    if (id >= 0 && std::none_of(out.zones.begin(), out.zones.end(), [&](const MeshZone& z) { return z.id == id; }))
      throw InternalError("build_layered_mesh: zone " + std::to_string(id) + " is used but not in the table");
}

std::vector<std::uint8_t> rejudge_layered_mesh(const Mesh& layered, const LayeredCells& cells, const LayerFront& front,
                                               const std::vector<std::uint32_t>& face_offsets,
                                               const std::vector<std::uint32_t>& faces_at_nodes,
                                               const std::vector<std::uint8_t>& removed,
                                               const std::vector<int>& layers, const std::vector<int>& layers_before,
                                               const std::vector<std::uint8_t>& before, const QualityGates& gates) {
  const std::size_t front_faces = front.face_count(), nc = layered.cell_count();
  if (layers.size() != front_faces || layers_before.size() != front_faces)
    throw InternalError("rejudge_layered_mesh: one layer count per front face expected");
  // Each column's first cell, now and before (columns follow the octree cells in front order).
  std::vector<std::int64_t> base(front_faces), base_before(front_faces);
  std::int64_t next = cells.first_column_cell, next_before = cells.first_column_cell;
  for (std::size_t f = 0; f < front_faces; ++f) {
    base[f] = next, base_before[f] = next_before;
    next += layers[f] + 1, next_before += layers_before[f] + 1;
  }
  if (std::size_t(next) != nc || std::size_t(next_before) != before.size())
    throw InternalError("rejudge_layered_mesh: the meshes do not have the columns' cells");
  if (face_offsets.size() != front.nodes.size() + 1)
    throw InternalError("rejudge_layered_mesh: the faces at the nodes are not the front's");
  // One ring of nodes around the columns FROM marks the columns INTO.
  const auto ring = [&](const std::vector<std::uint8_t>& from, std::vector<std::uint8_t>& into) {
    for (std::size_t f = 0; f < front_faces; ++f) {
      if (!from[f]) continue;
      for (std::uint64_t k = front.face_offsets[f]; k < front.face_offsets[f + 1]; ++k) {
        const std::uint32_t v = front.face_nodes[k];
        for (std::uint32_t i = face_offsets[v]; i < face_offsets[v + 1]; ++i) into[faces_at_nodes[i]] = 1;
      }
    }
  };
  // Changed columns; those whose cells' shape can change (a ring: a node's
  // stack is as high as its highest column); those whose verdict can (a
  // ring more: their neighbours' centres).
  std::vector<std::uint8_t> changed(front_faces, 0), reshaped(front_faces, 0), rejudged(front_faces, 0);
  for (std::size_t f = 0; f < front_faces; ++f) changed[f] = layers[f] != layers_before[f];
  ring(changed, reshaped);
  ring(reshaped, rejudged);

  std::vector<std::uint8_t> bad(nc, 0);
  const std::size_t octree_cells = std::size_t(cells.first_column_cell);
  std::copy(before.begin(), before.begin() + std::ptrdiff_t(octree_cells), bad.begin());
  std::vector<std::size_t> again;
  for (std::size_t f = 0; f < front_faces; ++f)
    for (int k = 0; k <= layers[f]; ++k) {
      const std::size_t c = std::size_t(base[f] + k);
      if (rejudged[f]) again.push_back(c);
      else bad[c] = before[std::size_t(base_before[f] + k)];
    }
  // The octree cells on reshaped columns' front faces: their numbers in the
  // layered mesh are their places among the kept cells.
  {
    std::vector<std::int64_t> kept_index(removed.size(), -1);
    std::int64_t k = 0;
    for (std::size_t c = 0; c < removed.size(); ++c)
      if (!removed[c]) kept_index[c] = k++;
    for (std::size_t f = 0; f < front_faces; ++f)
      if (reshaped[f]) again.push_back(std::size_t(kept_index[std::size_t(front.kept_cell[f])]));
  }
  std::sort(again.begin(), again.end());
  again.erase(std::unique(again.begin(), again.end()), again.end());

  // The geometry those verdicts read: the cells judged and the cells beside
  // them, and all their faces.
  const CellFaces cf = cell_faces(layered);
  std::vector<std::uint8_t> need_cell(nc, 0), need_face(layered.face_count(), 0);
  for (std::size_t c : again) {
    need_cell[c] = 1;
    for (std::size_t f : cf.of(c))
      if (layered.face_neighbour[f] >= 0) need_cell[across(layered, f, c)] = 1;
  }
  std::vector<std::size_t> centres;
  for (std::size_t c = 0; c < nc; ++c)
    if (need_cell[c]) {
      centres.push_back(c);
      for (std::size_t f : cf.of(c)) need_face[f] = 1;
    }
  std::vector<std::size_t> faces;
  for (std::size_t f = 0; f < need_face.size(); ++f)
    if (need_face[f]) faces.push_back(f);
  FaceGeometry fg;
  fg.centre.resize(layered.face_count()), fg.area.resize(layered.face_count());
  CellGeometry cg;
  cg.centre.resize(nc), cg.volume.resize(nc);
  // Each value is its entity's own: the same for any number of threads.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, faces.size(), 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) update_face_geometry(layered, faces[i], fg);
  });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, centres.size(), 2048), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) update_cell_geometry(layered, fg, centres[i], cf.of(centres[i]), cg);
  });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, again.size(), 1024), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i)
      bad[again[i]] = cell_standing(layered, fg, cg, again[i], cf.of(again[i]), gates).outside > 0;
  });
  return bad;
}

}  // namespace lm
