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

#include <malloc.h>
#include <tbb/parallel_for.h>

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
  std::array<U64, 3> extent;         // domain in finest units
  std::vector<std::uint32_t> mask;   // per leaf, owned node slots
  std::vector<U64> base;             // per leaf, id of its first node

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
    const std::uint32_t m = mask[j];
    if (!((m >> bit) & 1u)) return -1;
    return std::int64_t(base[j] + popcount27(m & ((1u << bit) - 1u)));
  }
};

// Faces made by one block of leaves, concatenated afterwards in block order.
struct FaceBlock {
  std::vector<std::uint64_t> sizes;
  std::vector<std::uint32_t> nodes;  // provisional node ids
  std::vector<std::int64_t> owner, neighbour;
  std::vector<std::int32_t> zone;
};

}  // namespace

void build_conformal_mesh(const LinearOctree& tree, const std::vector<std::uint8_t>& keep,
                          const ConformalMeshSpec& spec, Mesh& mesh,
                          std::vector<std::uint32_t>& cell_leaf) {
  const std::size_t leaves = tree.size();
  if (keep.size() != leaves) throw InternalError("build_conformal_mesh: keep has the wrong size");
  const int finest = tree.finest_level;
  NodeTable nodes{tree, cells_per_axis(tree.brick, finest), {}, {}};
  // The nodes are the corners of the kept leaves, and where a kept leaf meets
  // finer leaves across a side, that side's edge midpoints and centre (the
  // corners of its four sub-faces). Every node is then used by a kept cell's
  // face, and a face's loop takes a point iff it is a node, the same test for
  // every face around an edge: the mesh stays conformal and watertight. Each
  // kept leaf marks its points in their owners' masks (an OR: the result does
  // not depend on the order).
  {
    std::vector<std::atomic<std::uint32_t>> marks(leaves);
    const auto mark = [&](std::size_t j, const Point& p, const std::array<U64, 3>& anchor) {
      const int bit = nodes.slot_in(p, j, anchor);
      if (bit < 0) throw InternalError("build_conformal_mesh: a node is off its owner's lattice (octree not balanced?)");
      marks[j].fetch_or(1u << bit, std::memory_order_relaxed);
    };
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves, 4096), [&](const auto& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        if (!keep[i]) continue;
        const Neighbourhood n = neighbourhood(tree, nodes.extent, i);
        for (int c = 0; c < 8; ++c) {
          Point p;
          for (int a = 0; a < 3; ++a) p[a] = 2 * n.anchor[a] + (((c >> a) & 1) ? 2 * n.w : 0);
          mark(n.leaf[c], p, n.leaf_anchor[c]);  // the corner is the anchor of octant c (or on the max side)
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
            j = tree.locate(g[0], g[1], g[2], i);
          }
          if (tree.level[j] <= n.level) continue;
          for (int q = 0; q < 9; ++q) {
            const int iu = q % 3, iv = q / 3;
            if (iu != 1 && iv != 1) continue;  // corners are marked above
            Point p;
            p[a] = 2 * n.anchor[a] + (positive ? 2 * n.w : 0);
            p[u] = 2 * n.anchor[u] + U64(iu) * n.w;
            p[v] = 2 * n.anchor[v] + U64(iv) * n.w;
            std::array<U64, 3> owner_anchor;
            const std::size_t owner = nodes.owner(n, p, owner_anchor);
            mark(owner, p, owner_anchor);
          }
        }
      }
    });
    nodes.mask.resize(leaves);
    for (std::size_t i = 0; i < leaves; ++i) nodes.mask[i] = marks[i].load(std::memory_order_relaxed);
  }
  nodes.base.resize(leaves + 1);
  nodes.base[0] = 0;
  for (std::size_t i = 0; i < leaves; ++i) nodes.base[i + 1] = nodes.base[i] + popcount27(nodes.mask[i]);
  const U64 node_count = nodes.base[leaves];
  if (node_count >= (U64{1} << 32)) throw ResourceError("octmesh: more than 2^32 nodes: mesh with fewer cells");

  // Cell ids of the kept leaves.
  std::vector<std::int64_t> cell_of(leaves, -1);
  cell_leaf.clear();
  for (std::size_t i = 0; i < leaves; ++i) {
    if (keep[i]) {
      cell_of[i] = std::int64_t(cell_leaf.size());
      cell_leaf.push_back(std::uint32_t(i));
    }
  }

  const std::size_t block = 4096;
  const std::size_t blocks = (leaves + block - 1) / block;
  std::vector<FaceBlock> parts(blocks);
  tbb::parallel_for(std::size_t(0), blocks, [&](std::size_t b) {
    FaceBlock& out = parts[b];
    {
      // About three faces of four or five nodes per cell: reserve once.
      const std::size_t cells = std::min(leaves, (b + 1) * block) - b * block;
      out.sizes.reserve(cells * 7 / 2);
      out.owner.reserve(cells * 7 / 2);
      out.neighbour.reserve(cells * 7 / 2);
      out.zone.reserve(cells * 7 / 2);
      out.nodes.reserve(cells * 15);
    }
    std::vector<std::uint32_t> loop;
    const auto emit = [&](std::int64_t self, std::int64_t other, std::int32_t zone) {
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
      out.sizes.push_back(loop.size());
      out.nodes.insert(out.nodes.end(), loop.begin(), loop.end());
    };
    const auto need = [&](const Neighbourhood& n, const Point& p) -> std::uint32_t {
      const std::int64_t id = nodes.find(n, p);
      if (id < 0) throw InternalError("build_conformal_mesh: a cell corner is not a node (octree not balanced?)");
      return std::uint32_t(id);
    };
    const std::size_t end = std::min(leaves, (b + 1) * block);
    for (std::size_t i = b * block; i < end; ++i) {
      if (!keep[i]) continue;
      const std::int64_t self = cell_of[i];
      const Neighbourhood n = neighbourhood(tree, nodes.extent, i);
      const auto& anchor = n.anchor;
      const U64 w = n.w;
      const int l = n.level;
      for (int s = 0; s < 6; ++s) {
        const int a = s / 2, u = (a + 1) % 3, v = (a + 2) % 3;
        const bool positive = s % 2 == 1;
        const int ia = positive ? 2 : 0;
        // The full side of this cell: corners and the edge midpoints that are
        // nodes, counter-clockwise in (u, v), so the normal is +a.
        const auto full_side = [&]() {
          static const int ring[8][2] = {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {2, 2}, {1, 2}, {0, 2}, {0, 1}};
          loop.clear();
          for (const auto& q : ring) {
            Point p;
            p[a] = 2 * anchor[a] + U64(ia) * w;
            p[u] = 2 * anchor[u] + U64(q[0]) * w;
            p[v] = 2 * anchor[v] + U64(q[1]) * w;
            if (q[0] != 1 && q[1] != 1) {
              loop.push_back(need(n, p));
            } else {
              const std::int64_t id = nodes.find(n, p);
              if (id >= 0) loop.push_back(std::uint32_t(id));
            }
          }
          if (!positive) std::reverse(loop.begin(), loop.end());
        };
        const bool on_boundary = positive ? n.at_max[a] : anchor[a] == 0;
        if (on_boundary) {
          full_side();
          emit(self, -1, spec.side_zone[s]);
          continue;
        }
        U64 probe[3] = {anchor[0], anchor[1], anchor[2]};
        probe[a] = positive ? anchor[a] + w : anchor[a] - 1;
        const std::size_t j = positive ? n.leaf[1 << a] : tree.locate(probe[0], probe[1], probe[2], i);
        const int lj = tree.level[j];
        if (lj == l) {
          if (keep[j] && !positive) continue;  // the neighbour makes it
          full_side();
          emit(self, keep[j] ? cell_of[j] : -1, keep[j] ? spec.interior_zone : spec.wall_zone);
        } else if (lj < l) {
          if (keep[j]) continue;  // the coarser neighbour makes the four faces
          full_side();
          emit(self, -1, spec.wall_zone);
        } else {
          // Four finer neighbours (balance: exactly one level finer).
          const U64 half = w / 2;
          for (int q = 0; q < 4; ++q) {
            const int qu = q & 1, qv = q >> 1;
            U64 g[3];
            g[a] = probe[a];
            g[u] = anchor[u] + U64(qu) * half;
            g[v] = anchor[v] + U64(qv) * half;
            const std::size_t c = tree.locate(g[0], g[1], g[2], j);
            if (tree.level[c] != l + 1) throw InternalError("build_conformal_mesh: octree is not 2:1 balanced");
            static const int square[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
            loop.clear();
            for (const auto& sq : square) {
              Point p;
              p[a] = 2 * anchor[a] + U64(ia) * w;
              p[u] = 2 * anchor[u] + U64(qu + sq[0]) * w;
              p[v] = 2 * anchor[v] + U64(qv + sq[1]) * w;
              loop.push_back(need(n, p));
            }
            if (!positive) std::reverse(loop.begin(), loop.end());
            emit(self, keep[c] ? cell_of[c] : -1, keep[c] ? spec.interior_zone : spec.wall_zone);
          }
        }
      }
    }
  });

  // Assemble the blocks in order.
  std::size_t face_total = 0, index_total = 0;
  for (const auto& p : parts) {
    face_total += p.sizes.size();
    index_total += p.nodes.size();
  }
  mesh = Mesh();
  mesh.face_offsets.clear();
  reserve_huge(mesh.face_offsets, face_total + 1);
  mesh.face_offsets.push_back(0);
  reserve_huge(mesh.face_nodes, index_total);
  reserve_huge(mesh.face_owner, face_total);
  reserve_huge(mesh.face_neighbour, face_total);
  reserve_huge(mesh.face_zone, face_total);
  for (std::size_t k = 0; k < parts.size(); ++k) {
    FaceBlock& p = parts[k];
    // The blocks live in the heap, the mesh's arrays in their own mappings:
    // hand the freed blocks' pages back as we go, or the process would hold
    // both copies at the end.
    if (k % 64 == 63) malloc_trim(0);
    for (std::uint64_t s : p.sizes) mesh.face_offsets.push_back(mesh.face_offsets.back() + s);
    mesh.face_nodes.insert(mesh.face_nodes.end(), p.nodes.begin(), p.nodes.end());
    mesh.face_owner.insert(mesh.face_owner.end(), p.owner.begin(), p.owner.end());
    mesh.face_neighbour.insert(mesh.face_neighbour.end(), p.neighbour.begin(), p.neighbour.end());
    mesh.face_zone.insert(mesh.face_zone.end(), p.zone.begin(), p.zone.end());
    p = FaceBlock();
  }

  // Node coordinates from the owners' lattice points.
  reserve_huge(mesh.nodes, node_count);
  mesh.nodes.resize(node_count);
  std::array<double, 3> step;
  for (int a = 0; a < 3; ++a) step[a] = spec.root_extent[a] / double(U64{1} << (finest + 1));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves, 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      std::uint32_t m = nodes.mask[i];
      if (!m) continue;
      const auto anchor = tree.anchor(i);
      const U64 w = tree.edge(i);
      U64 id = nodes.base[i];
      for (int bit = 0; bit < 27; ++bit) {
        if (!((m >> bit) & 1u)) continue;
        const U64 target = id++;
        const int idx[3] = {bit % 3, (bit / 3) % 3, bit / 9};
        for (int a = 0; a < 3; ++a)
          mesh.nodes[target][a] = spec.origin[a] + double(2 * anchor[a] + U64(idx[a]) * w) * step[a];
      }
    }
  });

  // Cells: a hexahedron when it has six quadrilateral faces, else a polyhedron.
  const std::size_t cells = cell_leaf.size();
  std::vector<std::uint8_t> face_count(cells, 0), odd(cells, 0);
  for (std::size_t f = 0; f + 1 < mesh.face_offsets.size(); ++f) {
    const bool quad = mesh.face_offsets[f + 1] - mesh.face_offsets[f] == 4;
    for (std::int64_t c : {mesh.face_owner[f], mesh.face_neighbour[f]}) {
      if (c < 0) continue;
      if (face_count[c] < 255) ++face_count[c];
      if (!quad) odd[c] = 1;
    }
  }
  mesh.cell_type.resize(cells);
  mesh.cell_key.resize(cells);
  mesh.cell_zone.assign(cells, -1);
  for (std::size_t c = 0; c < cells; ++c) {
    mesh.cell_type[c] = face_count[c] == 6 && !odd[c] ? CellType::Hex : CellType::Polyhedron;
    mesh.cell_key[c] = tree.key(cell_leaf[c]);
  }
}

}  // namespace lm
