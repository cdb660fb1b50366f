// conformal_mesh.cpp — node ownership, face loops and the assembly of the mesh.
//
// Coordinates are integers in half-units of the finest cell ("half-units"),
// so the midpoints of the finest edges are integers too. A leaf of edge w
// (finest units) has the 27 lattice points 2*anchor + (a, b, c) * w with
// a, b, c in {0, 1, 2}; slot a + 3b + 9c. A leaf owns the slots with indices 0
// and 1 (its half-open box), plus index 2 on the axes where it touches the
// domain's maximum side; a bit mask per leaf records which owned slots are
// nodes.
#include "tools/octmesh/conformal_mesh.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <string>

#include "libcommon/errors.hpp"
#include "libcommon/memory.hpp"

namespace lm {
namespace {

using U64 = std::uint64_t;
using Point = std::array<U64, 3>;  // half-units

inline int slot(int a, int b, int c) { return a + 3 * b + 9 * c; }

// Bits set in a 27-bit mask, by table (portable builds have no popcnt instruction).
inline int popcount27(std::uint32_t m) {
  static const auto table = [] {
    std::array<std::uint8_t, 512> t{};
    for (int i = 0; i < 512; ++i) t[i] = std::uint8_t((i & 1) + ((i >> 1) & 1) + ((i >> 2) & 1) + ((i >> 3) & 1) +
                                                      ((i >> 4) & 1) + ((i >> 5) & 1) + ((i >> 6) & 1) +
                                                      ((i >> 7) & 1) + ((i >> 8) & 1));
    return t;
  }();
  return table[m & 511] + table[(m >> 9) & 511] + table[(m >> 18) & 511];
}

// The leaves around leaf I on its maximum sides: leaf[d] contains the anchor
// of the same-level octant at offset d in {0,1}^3 (index d0 + 2 d1 + 4 d2),
// leaf[0] = I. On an axis where I touches the domain's maximum side, the
// octant's place is taken by I's last finest cell there (points on that side
// belong to the leaves inside the domain). Every
// lattice point of I is owned by one of these leaves, or, where that octant is
// refined, by one of its children.
struct Neighbourhood {
  std::array<U64, 3> anchor;
  U64 w = 0;
  int level = 0;
  bool at_max[3] = {false, false, false};
  std::size_t leaf[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  std::array<U64, 3> leaf_anchor[8];  // anchors of leaf[d] (decoded once)
};

Neighbourhood neighbourhood(const LinearOctree& tree, const std::array<U64, 3>& extent, std::size_t i) {
  Neighbourhood n;
  n.anchor = tree.anchor(i);
  n.w = tree.edge(i);
  n.level = tree.level[i];
  for (int a = 0; a < 3; ++a) n.at_max[a] = n.anchor[a] + n.w == extent[a];
  n.leaf[0] = i;
  for (int d = 1; d < 8; ++d) {
    U64 g[3];
    bool moved = false;
    for (int a = 0; a < 3; ++a) {
      // At the maximum side the points there belong to the last finest cell.
      const U64 offset = ((d >> a) & 1) ? (n.at_max[a] ? n.w - 1 : n.w) : 0;
      g[a] = n.anchor[a] + offset;
      moved = moved || offset != 0;
    }
    n.leaf[d] = moved ? tree.locate(g[0], g[1], g[2], i) : i;
    n.leaf_anchor[d] = moved ? tree.anchor(n.leaf[d]) : n.anchor;
  }
  n.leaf_anchor[0] = n.anchor;
  return n;
}

struct NodeTable {
  const LinearOctree& tree;
  std::array<U64, 3> extent;                     // domain in finest units
  const std::vector<std::uint32_t>* mask = nullptr;  // per leaf, owned node slots
  const std::vector<std::uint32_t>* base = nullptr;  // per leaf, (global) id of its first node

  // Slot of P in the lattice of leaf J (anchored at ANCHOR), or -1 when P is
  // not on it.
  int slot_in(const Point& p, std::size_t j, const std::array<U64, 3>& anchor) const {
    // Edges are powers of two: shifts, not divisions (this is the hot path).
    const int shift = tree.finest_level - tree.level[j];
    const U64 low = (U64{1} << shift) - 1;
    int idx[3];
    for (int a = 0; a < 3; ++a) {
      const U64 rel = p[a] - 2 * anchor[a];
      if ((rel & low) != 0 || (rel >> shift) > 2) return -1;
      idx[a] = int(rel >> shift);
    }
    return slot(idx[0], idx[1], idx[2]);
  }

  // The leaf that owns lattice point P of the leaf described by N, and its anchor.
  std::size_t owner(const Neighbourhood& n, const Point& p, std::array<U64, 3>& anchor) const {
    int d = 0;
    for (int a = 0; a < 3; ++a)
      if (p[a] == 2 * n.anchor[a] + 2 * n.w) d |= 1 << a;
    const std::size_t j = n.leaf[d];
    if (tree.level[j] <= n.level) {
      anchor = n.leaf_anchor[d];
      return j;
    }
    U64 cell[3];
    for (int a = 0; a < 3; ++a) cell[a] = std::min(p[a] >> 1, extent[a] - 1);
    const std::size_t k = tree.locate(cell[0], cell[1], cell[2], j);
    anchor = tree.anchor(k);
    return k;
  }

  // Id of the node at lattice point P of N's leaf, or -1 when there is none.
  std::int64_t find(const Neighbourhood& n, const Point& p) const {
    std::array<U64, 3> anchor;
    const std::size_t j = owner(n, p, anchor);
    const int bit = slot_in(p, j, anchor);
    if (bit < 0) return -1;
    const std::uint32_t m = (*mask)[j];
    if (!((m >> bit) & 1u)) return -1;
    return std::int64_t((*base)[j]) + popcount27(m & ((1u << bit) - 1u));
  }
};

// World size of one half-unit per axis.
std::array<double, 3> half_unit_step(const ConformalMeshSpec& spec, int finest) {
  std::array<double, 3> step;
  for (int a = 0; a < 3; ++a) step[a] = spec.root_extent[a] / double(U64{1} << (finest + 1));
  return step;
}

// World position of lattice slot BIT of the leaf at ANCHOR with edge W.
std::array<double, 3> lattice_position(const ConformalMeshSpec& spec, const std::array<double, 3>& step,
                                       const std::array<U64, 3>& anchor, U64 w, int bit) {
  const int idx[3] = {bit % 3, (bit / 3) % 3, bit / 9};
  std::array<double, 3> x;
  for (int a = 0; a < 3; ++a) x[a] = spec.origin[a] + double(2 * anchor[a] + U64(idx[a]) * w) * step[a];
  return x;
}

// Faces made by one block of leaves, appended to the mesh in block order.
// Cleared, not freed, between waves of blocks: the same few megabytes serve
// every wave, so only the mesh's own arrays are ever first touched.
// Cell ids fit 31 bits (check_mesh_numbering) and a face has at most 8
// nodes: 32-bit fields, widened as they are appended to the mesh.
struct FaceBlock {
  std::vector<std::uint32_t> sizes;
  std::vector<std::uint32_t> nodes;
  std::vector<std::int32_t> owner, neighbour;
  std::vector<std::int32_t> zone;
  void clear() {
    sizes.clear();
    nodes.clear();
    owner.clear();
    neighbour.clear();
    zone.clear();
  }
};

// The node ids of one leaf's 27 lattice points, each found on first use: a
// cell's sides share their corners and edge midpoints, so each point is
// looked up once per cell instead of once per side that uses it.
class CellLattice {
 public:
  CellLattice(const NodeTable& nodes, const Neighbourhood& n) : nodes_(nodes), n_(n) { id_.fill(kUnknown); }
  // Id of the node at slot BIT, or -1 when that point is not a node.
  std::int64_t id(int bit) {
    if (id_[bit] == kUnknown) {
      const int idx[3] = {bit % 3, (bit / 3) % 3, bit / 9};
      Point p;
      for (int a = 0; a < 3; ++a) p[a] = 2 * n_.anchor[a] + U64(idx[a]) * n_.w;
      id_[bit] = nodes_.find(n_, p);
    }
    return id_[bit];
  }

 private:
  static constexpr std::int64_t kUnknown = -2;
  const NodeTable& nodes_;
  const Neighbourhood& n_;
  std::array<std::int64_t, 27> id_;
};

}  // namespace

namespace {

// The code range [first, last) of finest cells the leaves begin .. end-1 cover.
std::pair<U64, U64> code_range(const LinearOctree& view, std::size_t begin, std::size_t end) {
  const int last = int(end) - 1;
  return {view.code[begin], view.code[last] + (U64{1} << (3 * (view.finest_level - view.level[last])))};
}

// The finest cell holding lattice point P (clamped at the domain's max sides).
std::array<U64, 3> cell_of_point(const Point& p, const std::array<U64, 3>& extent) {
  return {std::min(p[0] >> 1, extent[0] - 1), std::min(p[1] >> 1, extent[1] - 1), std::min(p[2] >> 1, extent[2] - 1)};
}

}  // namespace

std::vector<std::uint32_t> local_node_masks(const LinearOctree& view, const std::vector<std::uint8_t>& keep,
                                            std::size_t begin, std::size_t end) {
  if (keep.size() != view.size() || begin >= end || end > view.size())
    throw InternalError("local_node_masks: bad ranges (a levelmesh bug)");
  const auto extent = cells_per_axis(view.brick, view.finest_level);
  NodeTable nodes{view, extent, nullptr, nullptr};
  const auto [first_code, end_code] = code_range(view, begin, end);
  std::vector<std::atomic<std::uint32_t>> marks(end - begin);
  // Marks P as a node of the local leaf J (anchored at ANCHOR) that owns it.
  const auto mark_owned = [&](std::size_t j, const Point& p, const std::array<U64, 3>& anchor) {
    const int bit = nodes.slot_in(p, j, anchor);
    if (bit < 0) throw InternalError("build_conformal_mesh: a node is off its owner's lattice (octree not balanced?)");
    marks[j - begin].fetch_or(1u << bit, std::memory_order_relaxed);
  };
  // Marks P as a node of its owner when the owner is local.
  const auto mark = [&](const Point& p, std::size_t hint) {
    const auto g = cell_of_point(p, extent);
    const U64 code = encode_code(view.brick, view.finest_level, g[0], g[1], g[2]);
    if (code < first_code || code >= end_code) return;  // another rank's leaf owns it
    const std::size_t j = view.locate(g[0], g[1], g[2], hint);
    mark_owned(j, p, view.anchor(j));
  };
  // Every kept leaf of the view (local or ghost) marks its corners, and where
  // a finer leaf lies across one of its sides, that side's edge midpoints and
  // centre, in their owners' masks when the owner is local. For a ghost, whose
  // neighbours may lie beyond the view, each point is taken on its own: only
  // where a local leaf owns it, and the octant across is tested next to it
  // (the leaves there touch that owner, so they are in the view).
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, view.size(), 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      if (!keep[i]) continue;
      const bool local = i >= begin && i < end;
      if (local) {
        // The fast path: the neighbourhood (all in the view) gives the owners.
        const Neighbourhood n = neighbourhood(view, extent, i);
        const auto owned = [&](std::size_t j) { return j >= begin && j < end; };
        for (int c = 0; c < 8; ++c) {
          if (!owned(n.leaf[c])) continue;
          Point p;
          for (int a = 0; a < 3; ++a) p[a] = 2 * n.anchor[a] + (((c >> a) & 1) ? 2 * n.w : 0);
          mark_owned(n.leaf[c], p, n.leaf_anchor[c]);
        }
        for (int s = 0; s < 6; ++s) {
          const int a = s / 2, u = (a + 1) % 3, v = (a + 2) % 3;
          const bool positive = s % 2 == 1;
          if (positive ? n.at_max[a] : n.anchor[a] == 0) continue;
          std::size_t j;
          if (positive) {
            j = n.leaf[1 << a];
          } else {
            U64 g[3] = {n.anchor[0], n.anchor[1], n.anchor[2]};
            g[a] -= 1;
            j = view.locate(g[0], g[1], g[2], i);
          }
          if (view.level[j] <= n.level) continue;
          for (int q = 0; q < 9; ++q) {
            const int iu = q % 3, iv = q / 3;
            if (iu != 1 && iv != 1) continue;  // corners are marked above
            Point p;
            p[a] = 2 * n.anchor[a] + (positive ? 2 * n.w : 0);
            p[u] = 2 * n.anchor[u] + U64(iu) * n.w;
            p[v] = 2 * n.anchor[v] + U64(iv) * n.w;
            std::array<U64, 3> owner_anchor;
            const std::size_t owner = nodes.owner(n, p, owner_anchor);
            if (!owned(owner)) continue;
            mark_owned(owner, p, owner_anchor);
          }
        }
        continue;
      }
      // A ghost: only what lands on local owners, each point checked on its own.
      const auto anchor = view.anchor(i);
      const U64 w = view.edge(i);
      const int l = view.level[i];
      for (int c = 0; c < 8; ++c) {
        Point p;
        for (int a = 0; a < 3; ++a) p[a] = 2 * anchor[a] + (((c >> a) & 1) ? 2 * w : 0);
        mark(p, i);
      }
      if (l == view.finest_level) continue;  // nothing finer than the finest
      for (int s = 0; s < 6; ++s) {
        const int a = s / 2, u = (a + 1) % 3, v = (a + 2) % 3;
        const bool positive = s % 2 == 1;
        if (positive ? anchor[a] + w == extent[a] : anchor[a] == 0) continue;
        // The finest cell across the side next to lattice point (iu, iv) of it.
        const auto across = [&](int iu, int iv) -> std::size_t {
          U64 g[3];
          g[a] = positive ? anchor[a] + w : anchor[a] - 1;
          g[u] = anchor[u] + U64(iu) * (w / 2) - (iu == 2 ? 1 : 0);
          g[v] = anchor[v] + U64(iv) * (w / 2) - (iv == 2 ? 1 : 0);
          return view.locate(g[0], g[1], g[2], i);
        };
        for (int q = 0; q < 9; ++q) {
          const int iu = q % 3, iv = q / 3;
          if (iu != 1 && iv != 1) continue;  // corners are marked above
          Point p;
          p[a] = 2 * anchor[a] + (positive ? 2 * w : 0);
          p[u] = 2 * anchor[u] + U64(iu) * w;
          p[v] = 2 * anchor[v] + U64(iv) * w;
          const auto g = cell_of_point(p, extent);
          const U64 code = encode_code(view.brick, view.finest_level, g[0], g[1], g[2]);
          if (code < first_code || code >= end_code) continue;
          if (view.level[across(iu, iv)] <= l) continue;
          mark(p, i);
        }
      }
    }
  });
  std::vector<std::uint32_t> masks(end - begin);
  for (std::size_t i = 0; i < masks.size(); ++i) masks[i] = marks[i].load(std::memory_order_relaxed);
  return masks;
}

std::vector<std::size_t> touching_leaves(const LinearOctree& tree, std::size_t begin, std::size_t end) {
  std::vector<std::size_t> all(end - begin);
  for (std::size_t i = begin; i < end; ++i) all[i - begin] = i;
  return touching_leaves(tree, begin, end, all);
}

std::vector<std::size_t> touching_leaves(const LinearOctree& tree, std::size_t begin, std::size_t end,
                                         const std::vector<std::size_t>& near_edge) {
  std::vector<std::size_t> out;
  for (std::size_t i : near_edge) {
    // Every leaf inside each same-level neighbour octant (or the one around it).
    tree.for_each_neighbour_octant(i, [&](U64 first, U64 last) {
      const auto n = decode_code(tree.brick, tree.finest_level, first);
      for (std::size_t j = tree.locate(n[0], n[1], n[2], i); j < tree.size() && tree.code[j] < last; ++j)
        if (j < begin || j >= end) out.push_back(j);
    });
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

void build_slice_mesh(const LinearOctree& view, const std::vector<std::uint8_t>& keep,
                      const std::vector<std::uint32_t>& masks, const std::vector<std::uint32_t>& node_base,
                      const std::vector<std::int32_t>& cell_id, const ConformalMeshSpec& spec, std::size_t begin,
                      std::size_t end, Mesh& part, std::vector<std::uint32_t>& cell_leaf) {
  const std::size_t leaves = view.size();
  if (keep.size() != leaves || masks.size() != leaves || node_base.size() != leaves || cell_id.size() != leaves)
    throw InternalError("build_slice_mesh: per-leaf arrays of the wrong size (a levelmesh bug)");
  const int finest = view.finest_level;
  NodeTable nodes{view, cells_per_axis(view.brick, finest), &masks, &node_base};
  cell_leaf.clear();
  for (std::size_t i = begin; i < end; ++i)
    if (keep[i]) cell_leaf.push_back(std::uint32_t(i));
  const std::size_t cells = cell_leaf.size();

  const std::size_t block = 4096;
  const std::size_t blocks = (end - begin + block - 1) / block;
  std::vector<std::size_t> first_cell_of_block(blocks + 1, 0);  // local cell index of each block's first kept leaf
  for (std::size_t b = 0, c = 0; b < blocks; ++b) {
    first_cell_of_block[b] = c;
    for (std::size_t i = begin + b * block; i < std::min(end, begin + (b + 1) * block); ++i) c += keep[i];
  }
  // The mesh's face arrays, reserved for about 3.3 faces of 4.3 nodes per
  // cell (the blade's figures) with room to spare: reserved pages that are
  // never written cost nothing, and where a mesh needs more the arrays grow.
  part = Mesh();
  part.cell_type.resize(cells);  // set by the face pass: hexahedron or polyhedron
  part.face_offsets.clear();
  const std::size_t faces_expected = cells * 4 + 64;
  reserve_huge(part.face_offsets, faces_expected + 1);
  part.face_offsets.push_back(0);
  reserve_huge(part.face_nodes, faces_expected * 9 / 2);
  reserve_huge(part.face_owner, faces_expected);
  reserve_huge(part.face_neighbour, faces_expected);
  reserve_huge(part.face_zone, faces_expected);
  // Blocks are made in parallel a wave at a time and appended in order after
  // each wave, so the output is the same whatever the number of threads.
  const std::size_t wave = std::min<std::size_t>(blocks, 4 * std::size_t(std::max(1, tbb::this_task_arena::max_concurrency())));
  std::vector<FaceBlock> parts(wave);
  const auto make_block = [&](std::size_t b) {
    FaceBlock& out = parts[b % wave];
    out.clear();
    {
      // About three faces of four or five nodes per cell: reserve once.
      const std::size_t n = std::min(end, begin + (b + 1) * block) - (begin + b * block);
      out.sizes.reserve(n * 7 / 2);
      out.owner.reserve(n * 7 / 2);
      out.neighbour.reserve(n * 7 / 2);
      out.zone.reserve(n * 7 / 2);
      out.nodes.reserve(n * 15);
    }
    std::vector<std::uint32_t> loop;
    const auto emit = [&](std::int32_t self, std::int32_t other, std::int32_t zone) {
      // LOOP is oriented out of SELF; the owner is the lower cell index.
      if (other >= 0 && other < self) {
        std::reverse(loop.begin(), loop.end());
        out.owner.push_back(other);
        out.neighbour.push_back(self);
      } else {
        out.owner.push_back(self);
        out.neighbour.push_back(other);
      }
      out.zone.push_back(zone);
      out.sizes.push_back(std::uint32_t(loop.size()));
      out.nodes.insert(out.nodes.end(), loop.begin(), loop.end());
    };
    const auto need = [&](CellLattice& lattice, int bit) -> std::uint32_t {
      const std::int64_t id = lattice.id(bit);
      if (id < 0) throw InternalError("build_conformal_mesh: a cell corner is not a node (octree not balanced?)");
      return std::uint32_t(id);
    };
    std::size_t local_cell = first_cell_of_block[b];
    const std::size_t stop = std::min(end, begin + (b + 1) * block);
    for (std::size_t i = begin + b * block; i < stop; ++i) {
      if (!keep[i]) continue;
      const std::int32_t self = cell_id[i];
      bool poly = false;
      const Neighbourhood n = neighbourhood(view, nodes.extent, i);
      CellLattice lattice(nodes, n);
      const auto& anchor = n.anchor;
      const int l = n.level;
      for (int s = 0; s < 6; ++s) {
        const int a = s / 2, u = (a + 1) % 3, v = (a + 2) % 3;
        const bool positive = s % 2 == 1;
        const int ia = positive ? 2 : 0;
        // Slot of the side's lattice point (iu, iv) in its (u, v) plane.
        const auto side_slot = [&](int iu, int iv) {
          int idx[3];
          idx[a] = ia;
          idx[u] = iu;
          idx[v] = iv;
          return slot(idx[0], idx[1], idx[2]);
        };
        // The full side of this cell: corners and the edge midpoints that are
        // nodes, counter-clockwise in (u, v), so the normal is +a.
        const auto full_side = [&]() {
          static const int ring[8][2] = {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {2, 2}, {1, 2}, {0, 2}, {0, 1}};
          loop.clear();
          for (const auto& q : ring) {
            const int bit = side_slot(q[0], q[1]);
            if (q[0] != 1 && q[1] != 1) {
              loop.push_back(need(lattice, bit));
            } else {
              const std::int64_t id = lattice.id(bit);
              if (id >= 0) loop.push_back(std::uint32_t(id));
            }
          }
          if (!positive) std::reverse(loop.begin(), loop.end());
          poly = poly || loop.size() != 4;
        };
        const bool on_boundary = positive ? n.at_max[a] : anchor[a] == 0;
        if (on_boundary) {
          full_side();
          emit(self, -1, spec.side_zone[s]);
          continue;
        }
        U64 probe[3] = {anchor[0], anchor[1], anchor[2]};
        probe[a] = positive ? anchor[a] + n.w : anchor[a] - 1;
        const std::size_t j = positive ? n.leaf[1 << a] : view.locate(probe[0], probe[1], probe[2], i);
        const int lj = view.level[j];
        if (lj == l) {
          if (keep[j] && !positive) {
            // The neighbour makes the face; it still makes this cell a
            // polyhedron when an edge midpoint of the side is a node.
            static const int middles[4][2] = {{1, 0}, {2, 1}, {1, 2}, {0, 1}};
            for (int k = 0; k < 4 && !poly; ++k) poly = lattice.id(side_slot(middles[k][0], middles[k][1])) >= 0;
            continue;
          }
          full_side();
          emit(self, keep[j] ? cell_id[j] : -1, keep[j] ? spec.interior_zone : spec.wall_zone);
        } else if (lj < l) {
          if (keep[j]) continue;  // the coarser neighbour makes the face, a quadrilateral
          full_side();
          emit(self, -1, spec.wall_zone);
        } else {
          // Four finer neighbours (balance: exactly one level finer).
          poly = true;
          const U64 half = n.w / 2;
          for (int q = 0; q < 4; ++q) {
            const int qu = q & 1, qv = q >> 1;
            U64 g[3];
            g[a] = probe[a];
            g[u] = anchor[u] + U64(qu) * half;
            g[v] = anchor[v] + U64(qv) * half;
            const std::size_t c = view.locate(g[0], g[1], g[2], j);
            if (view.level[c] != l + 1) throw InternalError("build_conformal_mesh: octree is not 2:1 balanced");
            static const int square[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
            loop.clear();
            for (const auto& sq : square) loop.push_back(need(lattice, side_slot(qu + sq[0], qv + sq[1])));
            if (!positive) std::reverse(loop.begin(), loop.end());
            emit(self, keep[c] ? cell_id[c] : -1, keep[c] ? spec.interior_zone : spec.wall_zone);
          }
        }
      }
      part.cell_type[local_cell++] = poly ? CellType::Polyhedron : CellType::Hex;
    }
  };
  // Appends one block to the mesh, growing its arrays (on huge pages) when
  // the reservation was too small.
  const auto grow_for = [](auto& v, std::size_t more) {
    if (v.size() + more > v.capacity()) {
      auto bigger = std::remove_reference_t<decltype(v)>();
      reserve_huge(bigger, std::max(2 * v.capacity(), v.size() + more));
      bigger.insert(bigger.end(), v.begin(), v.end());
      v.swap(bigger);
    }
  };
  const auto append_block = [&](const FaceBlock& p) {
    grow_for(part.face_offsets, p.sizes.size());
    grow_for(part.face_nodes, p.nodes.size());
    grow_for(part.face_owner, p.owner.size());
    grow_for(part.face_neighbour, p.neighbour.size());
    grow_for(part.face_zone, p.zone.size());
    for (std::uint32_t sz : p.sizes) part.face_offsets.push_back(part.face_offsets.back() + sz);
    part.face_nodes.insert(part.face_nodes.end(), p.nodes.begin(), p.nodes.end());
    part.face_owner.insert(part.face_owner.end(), p.owner.begin(), p.owner.end());
    part.face_neighbour.insert(part.face_neighbour.end(), p.neighbour.begin(), p.neighbour.end());
    part.face_zone.insert(part.face_zone.end(), p.zone.begin(), p.zone.end());
  };
  for (std::size_t first = 0; first < blocks; first += wave) {
    const std::size_t last = std::min(blocks, first + wave);
    tbb::parallel_for(first, last, make_block);
    for (std::size_t b = first; b < last; ++b) append_block(parts[b % wave]);
  }
  // The blocks' buffers are heap memory (a few megabytes), resident until
  // given back: they would sit under the nodes and cell arrays that follow.
  parts.clear();
  release_free_heap();

  // The local leaves' nodes, in id order, from their owners' lattice points.
  U64 local_nodes = 0;
  for (std::size_t i = begin; i < end; ++i) local_nodes += popcount27(masks[i]);
  reserve_huge(part.nodes, local_nodes);
  part.nodes.resize(local_nodes);
  const auto step = half_unit_step(spec, finest);
  const U64 first_node = node_base[begin];
  tbb::parallel_for(tbb::blocked_range<std::size_t>(begin, end, 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const std::uint32_t m = masks[i];
      if (!m) continue;
      const auto anchor = view.anchor(i);
      const U64 w = view.edge(i);
      U64 id = node_base[i] - first_node;
      for (int bit = 0; bit < 27; ++bit) {
        if (!((m >> bit) & 1u)) continue;
        part.nodes[id++] = lattice_position(spec, step, anchor, w, bit);
      }
    }
  });

  part.cell_key.resize(cells);
  part.cell_zone.assign(cells, -1);
  for (std::size_t c = 0; c < cells; ++c) part.cell_key[c] = view.key(cell_leaf[c]);
}

std::array<double, 3> node_position(const LinearOctree& view, const std::vector<std::uint32_t>& masks,
                                    const std::vector<std::uint32_t>& node_base, const ConformalMeshSpec& spec,
                                    std::uint64_t node) {
  // Ids grow along the Morton order, so the owner is the last leaf whose first id is <= NODE.
  const auto it = std::upper_bound(node_base.begin(), node_base.end(), node);
  if (it == node_base.begin()) throw InternalError("node_position: no leaf of the view owns node " + std::to_string(node));
  const std::size_t i = std::size_t(it - node_base.begin()) - 1;
  std::uint32_t m = masks[i];
  U64 rank = node - node_base[i];
  if (rank >= U64(popcount27(m))) throw InternalError("node_position: no leaf of the view owns node " + std::to_string(node));
  int bit = 0;
  for (;; ++bit)
    if (((m >> bit) & 1u) && rank-- == 0) break;
  return lattice_position(spec, half_unit_step(spec, view.finest_level), view.anchor(i), view.edge(i), bit);
}

void check_mesh_numbering(std::uint64_t nodes, std::uint64_t cells) {
  if (nodes >= (U64{1} << 32)) throw ResourceError("octmesh: more than 2^32 nodes: mesh with fewer cells");
  if (cells >= (U64{1} << 31)) throw ResourceError("octmesh: 2^31 cells or more: mesh with fewer cells");
}

LeafCounts count_nodes_and_cells(const std::vector<std::uint32_t>& masks, const std::vector<std::uint8_t>& keep,
                                 std::size_t begin, std::size_t end) {
  LeafCounts n;
  for (std::size_t i = begin; i < end; ++i) {
    n.nodes += std::uint64_t(popcount27(masks[i]));
    n.cells += keep[i] != 0;
  }
  return n;
}

void number_leaves(const std::vector<std::uint32_t>& masks, const std::vector<std::uint8_t>& keep, std::size_t begin,
                   std::size_t end, std::uint64_t first_node, std::uint64_t first_cell,
                   std::vector<std::uint32_t>& node_base, std::vector<std::int32_t>& cell_id) {
  for (std::size_t i = begin; i < end; ++i) {
    node_base[i] = std::uint32_t(first_node);
    first_node += std::uint64_t(popcount27(masks[i]));
    if (keep[i]) cell_id[i] = std::int32_t(first_cell++);
  }
}

void build_conformal_mesh(const LinearOctree& tree, const std::vector<std::uint8_t>& keep,
                          const ConformalMeshSpec& spec, Mesh& mesh, std::vector<std::uint32_t>& cell_leaf) {
  const std::size_t leaves = tree.size();
  if (keep.size() != leaves) throw InternalError("build_conformal_mesh: keep has the wrong size");
  const std::vector<std::uint32_t> masks = local_node_masks(tree, keep, 0, leaves);
  const LeafCounts counts = count_nodes_and_cells(masks, keep, 0, leaves);
  check_mesh_numbering(counts.nodes, counts.cells);
  std::vector<std::uint32_t> base(leaves);
  std::vector<std::int32_t> cell_id(leaves, -1);
  number_leaves(masks, keep, 0, leaves, 0, 0, base, cell_id);
  build_slice_mesh(tree, keep, masks, base, cell_id, spec, 0, leaves, mesh, cell_leaf);
}

}  // namespace lm
