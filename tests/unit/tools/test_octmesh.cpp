// Tests of octmesh: codes, the bottom-up balance against a brute-force
// reference, point location, the conformal mesh's closure and watertightness,
// and the whole tool on a sphere in a box (volume against the exact value,
// regions, leaks, determinism across threads, bad input).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <tuple>

#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "tests/unit/tools/fields.hpp"
#include "tests/unit/tools/mesh_checks.hpp"
#include "tools/octmesh/conformal_mesh.hpp"
#include "tools/octmesh/octmesh.hpp"
#include "tools/octmesh/octree.hpp"

namespace lm {
namespace {

using U64 = std::uint64_t;
using Octant = std::tuple<int, U64, U64, U64>;  // level, global anchor in level units

// Random seeds on BRICK with levels up to MAX_LEVEL.
// Per leaf 1, except about one in DROP_ONE_IN at random.
std::vector<std::uint8_t> random_keep(std::size_t leaves, unsigned drop_one_in, unsigned seed) {
  std::vector<std::uint8_t> keep(leaves, 1);
  std::mt19937 rng(seed);
  for (auto& k : keep) k = rng() % drop_one_in != 0;
  return keep;
}

std::vector<LevelCodes> random_seeds(const Brick& brick, int max_level, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<LevelCodes> seeds(max_level + 1);
  for (int i = 0; i < count; ++i) {
    const int l = int(rng() % (max_level + 1));
    const auto n = cells_per_axis(brick, l);
    seeds[l].push_back(encode_code(brick, l, rng() % n[0], rng() % n[1], rng() % n[2]));
  }
  return seeds;
}

// The reference: the coarsest refinement of the roots in which every seed is a
// node and, for every internal octant, all same-level octants within GRADING
// cells are nodes; found by splitting leaves until nothing changes.
std::set<Octant> reference_balance(const Brick& brick, const std::vector<LevelCodes>& seeds, int grading) {
  std::set<Octant> leaves;
  for (U64 z = 0; z < brick.nz; ++z)
    for (U64 y = 0; y < brick.ny; ++y)
      for (U64 x = 0; x < brick.nx; ++x) leaves.insert({0, x, y, z});
  const auto leaf_containing = [&](int l, U64 x, U64 y, U64 z) -> std::set<Octant>::iterator {
    for (auto it = leaves.begin(); it != leaves.end(); ++it) {
      const auto& [ll, lx, ly, lz] = *it;
      if (ll > l) continue;
      const int s = l - ll;
      if ((x >> s) == lx && (y >> s) == ly && (z >> s) == lz) return it;
    }
    return leaves.end();
  };
  const auto split = [&](std::set<Octant>::iterator it) {
    const auto [l, x, y, z] = *it;
    leaves.erase(it);
    for (int c = 0; c < 8; ++c) leaves.insert({l + 1, 2 * x + (c & 1), 2 * y + ((c >> 1) & 1), 2 * z + (c >> 2)});
  };
  // Requires the octant (l, x, y, z) to be a node.
  const auto require = [&](int l, U64 x, U64 y, U64 z) {
    bool changed = false;
    for (;;) {
      auto it = leaf_containing(l, x, y, z);
      if (it == leaves.end() || std::get<0>(*it) >= l) return changed;
      split(it);
      changed = true;
    }
  };
  for (std::size_t l = 0; l < seeds.size(); ++l)
    for (U64 code : seeds[l]) {
      const auto g = decode_code(brick, int(l), code);
      require(int(l), g[0], g[1], g[2]);
    }
  for (bool changed = true; changed;) {
    changed = false;
    const std::vector<Octant> snapshot(leaves.begin(), leaves.end());
    for (const auto& [l, x, y, z] : snapshot) {
      for (int m = l - 1; m >= 0; --m) {  // every internal ancestor of this leaf
        const int s = l - m;
        const std::int64_t px = std::int64_t(x >> s), py = std::int64_t(y >> s), pz = std::int64_t(z >> s);
        const auto n = cells_per_axis(brick, m);
        for (int dz = -grading; dz <= grading; ++dz)
          for (int dy = -grading; dy <= grading; ++dy)
            for (int dx = -grading; dx <= grading; ++dx) {
              const std::int64_t q[3] = {px + dx, py + dy, pz + dz};
              bool inside = true;
              for (int a = 0; a < 3; ++a) inside = inside && q[a] >= 0 && q[a] < std::int64_t(n[a]);
              if (inside && require(m, U64(q[0]), U64(q[1]), U64(q[2]))) changed = true;
            }
      }
    }
  }
  return leaves;
}

std::set<Octant> octants_of(const LinearOctree& tree) {
  std::set<Octant> out;
  for (std::size_t i = 0; i < tree.size(); ++i) {
    const auto g = tree.anchor(i);
    const int s = tree.finest_level - tree.level[i];
    out.insert({tree.level[i], g[0] >> s, g[1] >> s, g[2] >> s});
  }
  return out;
}

TEST(OctreeCodes, EncodeDecodeAndParent) {
  const Brick brick{3, 2, 5};
  std::mt19937 rng(7);
  for (int l = 0; l <= 12; ++l) {
    const auto n = cells_per_axis(brick, l);
    for (int i = 0; i < 200; ++i) {
      const U64 g[3] = {rng() % n[0], rng() % n[1], rng() % n[2]};
      const U64 code = encode_code(brick, l, g[0], g[1], g[2]);
      const auto back = decode_code(brick, l, code);
      EXPECT_EQ(back[0], g[0]);
      EXPECT_EQ(back[1], g[1]);
      EXPECT_EQ(back[2], g[2]);
      if (l > 0) {
        const auto up = decode_code(brick, l - 1, code >> 3);
        EXPECT_EQ(up[0], g[0] / 2);
        EXPECT_EQ(up[1], g[1] / 2);
        EXPECT_EQ(up[2], g[2] / 2);
      }
    }
  }
  EXPECT_EQ(max_level_for(Brick{1, 1, 1}), kMaxLevel);
  EXPECT_EQ(max_level_for(Brick{200, 1, 1}), 18);  // 8 bits of tree leave 56 = 3 * 18 + 2
}

TEST(OctreeBalance, MatchesBruteForceReference) {
  for (int grading : {1, 2}) {
    for (unsigned seed = 1; seed <= 6; ++seed) {
      const Brick brick{seed % 2 + 1, 1, seed % 3 + 1};
      auto seeds = random_seeds(brick, 5, 6, seed);
      const auto expected = reference_balance(brick, seeds, grading);
      const LinearOctree tree = build_balanced_octree(brick, seeds, grading);
      EXPECT_EQ(octants_of(tree), expected) << "grading " << grading << " seed " << seed;
    }
  }
}

TEST(OctreeBalance, TwoToOneAcrossFacesEdgesCorners) {
  const Brick brick{2, 1, 2};
  const LinearOctree tree = build_balanced_octree(brick, random_seeds(brick, 7, 40, 11), 1);
  ASSERT_GT(tree.size(), 1000u);
  std::vector<std::array<U64, 6>> box(tree.size());
  for (std::size_t i = 0; i < tree.size(); ++i) {
    const auto g = tree.anchor(i);
    const U64 w = tree.edge(i);
    box[i] = {g[0], g[1], g[2], g[0] + w, g[1] + w, g[2] + w};
  }
  std::size_t touching = 0, unbalanced = 0;
  double volume = 0;
  for (std::size_t i = 0; i < tree.size(); ++i) {
    volume += std::pow(double(tree.edge(i)), 3);
    for (std::size_t j = i + 1; j < tree.size(); ++j) {
      bool touch = true;
      for (int a = 0; a < 3; ++a) touch = touch && box[i][a] <= box[j][a + 3] && box[j][a] <= box[i][a + 3];
      if (!touch) continue;
      ++touching;
      if (std::abs(int(tree.level[i]) - int(tree.level[j])) > 1) ++unbalanced;
    }
  }
  EXPECT_EQ(unbalanced, 0u);
  EXPECT_GT(touching, tree.size());
  const auto n = cells_per_axis(brick, tree.finest_level);
  EXPECT_EQ(volume, double(n[0]) * double(n[1]) * double(n[2]));  // the leaves tile the brick
  for (std::size_t i = 1; i < tree.size(); ++i) ASSERT_LT(tree.code[i - 1], tree.code[i]);
}

TEST(OctreeLocate, FindsTheContainingLeafFromAnyHint) {
  const Brick brick{3, 2, 1};
  const LinearOctree tree = build_balanced_octree(brick, random_seeds(brick, 6, 30, 5), 1);
  const auto n = cells_per_axis(brick, tree.finest_level);
  std::mt19937 rng(3);
  for (int t = 0; t < 2000; ++t) {
    const U64 g[3] = {rng() % n[0], rng() % n[1], rng() % n[2]};
    const std::size_t found = tree.locate(g[0], g[1], g[2], rng() % tree.size());
    const auto a = tree.anchor(found);
    const U64 w = tree.edge(found);
    for (int k = 0; k < 3; ++k) {
      EXPECT_LE(a[k], g[k]);
      EXPECT_LT(g[k], a[k] + w);
    }
  }
}

// Corners of all leaves: what the node count must be when every leaf is kept.
std::size_t distinct_corners(const LinearOctree& tree) {
  std::set<std::array<U64, 3>> corners;
  for (std::size_t i = 0; i < tree.size(); ++i) {
    const auto g = tree.anchor(i);
    const U64 w = tree.edge(i);
    for (int c = 0; c < 8; ++c) corners.insert({g[0] + (c & 1) * w, g[1] + ((c >> 1) & 1) * w, g[2] + (c >> 2) * w});
  }
  return corners.size();
}

TEST(ConformalMesh, EveryCellClosedAndTheBoundaryWatertight) {
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const Brick brick{2, seed, 1};
    const LinearOctree tree = build_balanced_octree(brick, random_seeds(brick, 6, 400, seed), 1);
    ASSERT_GT(tree.size(), 2 * 4096u) << "the face pass works in blocks of 4096 leaves: test several";
    for (int pass = 0; pass < 3; ++pass) {
      std::vector<std::uint8_t> keep(tree.size(), 1);
      std::mt19937 rng(seed);
      if (pass == 1)
        for (auto& k : keep) k = rng() % 4 != 0;  // drop a quarter: walls inside the domain
      // Every other leaf: most cells stand alone, with more faces per cell
      // than the face arrays are first reserved for, so they must grow.
      if (pass == 2)
        for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = i % 2;
      ConformalMeshSpec spec;
      spec.origin = {-1.0, 0.5, 2.0};
      spec.root_extent = {0.7, 0.9, 1.1};
      spec.side_zone = {1, 2, 3, 4, 5, 6};
      spec.interior_zone = 7;
      spec.wall_zone = 8;
      Mesh mesh;
      std::vector<std::uint32_t> cell_leaf;
      build_conformal_mesh(tree, keep, spec, mesh, cell_leaf);
      mesh.zones = {{1, ZoneKind::Boundary, "a", "wall"}, {2, ZoneKind::Boundary, "b", "wall"},
                    {3, ZoneKind::Boundary, "c", "wall"}, {4, ZoneKind::Boundary, "d", "wall"},
                    {5, ZoneKind::Boundary, "e", "wall"}, {6, ZoneKind::Boundary, "f", "wall"},
                    {7, ZoneKind::Interior, "interior", "interior"}, {8, ZoneKind::Boundary, "w", "wall"}};
      EXPECT_EQ(mesh_problem(mesh), "");
      const test::MeshCheck check = test::check_mesh(mesh);
      EXPECT_EQ(check.open_cells, 0u) << "worst closure " << check.max_closure;
      EXPECT_EQ(check.non_manifold_cells, 0u);
      EXPECT_EQ(check.non_positive_cells, 0u);
      // Dropping random cells can pinch the boundary (two kept cells meeting
      // only at an edge): then four boundary faces share that edge. Never an
      // odd count: that would be a hole.
      if (pass == 0) {
        EXPECT_EQ(check.open_boundary_edges, 0u);
      }
      if (pass == 2) {
        EXPECT_GT(mesh.face_count(), 4 * mesh.cell_count());
      }
      // A cell is a hexahedron exactly when it has six faces of four nodes;
      // a node on the middle of a side's edge makes it a polyhedron, whether
      // this cell or its neighbour makes that face.
      std::vector<int> faces_of(mesh.cell_count(), 0), quads_of(mesh.cell_count(), 0);
      for (std::size_t f = 0; f < mesh.face_count(); ++f) {
        const bool quad = mesh.face_offsets[f + 1] - mesh.face_offsets[f] == 4;
        for (std::int64_t c : {mesh.face_owner[f], mesh.face_neighbour[f]}) {
          if (c < 0) continue;
          ++faces_of[std::size_t(c)];
          quads_of[std::size_t(c)] += quad;
        }
      }
      for (std::size_t c = 0; c < mesh.cell_count(); ++c) {
        const bool hex = faces_of[c] == 6 && quads_of[c] == 6;
        EXPECT_EQ(mesh.cell_type[c] == CellType::Hex, hex) << "cell " << c << " pass " << pass;
      }
      EXPECT_EQ(check.odd_boundary_edges, 0u);
      double expected = 0;
      std::size_t polyhedra = 0;
      for (std::size_t c = 0; c < mesh.cell_count(); ++c) {
        const int l = tree.level[cell_leaf[c]];
        const double box = 0.7 * 0.9 * 1.1 / std::pow(8.0, l);
        EXPECT_NEAR(check.volume[c], box, 1e-12 * box);
        expected += box;
        polyhedra += mesh.cell_type[c] == CellType::Polyhedron;
        EXPECT_EQ(mesh.cell_key[c].level, l);
      }
      EXPECT_NEAR(check.total_volume, expected, 1e-12 * expected);
      std::vector<std::uint8_t> used(mesh.nodes.size(), 0);
      for (std::uint32_t node : mesh.face_nodes) used[node] = 1;
      EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0) << "unused nodes";
      EXPECT_GT(polyhedra, 0u);
      if (pass == 0) {
        EXPECT_EQ(mesh.cell_count(), tree.size());
        EXPECT_EQ(mesh.nodes.size(), distinct_corners(tree));
        EXPECT_NEAR(expected, 0.7 * 0.9 * 1.1 * brick.nx * brick.ny * brick.nz, 1e-12);
      }
      for (std::size_t f = 0; f < mesh.face_count(); ++f) {
        if (mesh.face_neighbour[f] >= 0) {
          EXPECT_LT(mesh.face_owner[f], mesh.face_neighbour[f]);
        }
        EXPECT_EQ(mesh.face_neighbour[f] >= 0, mesh.face_zone[f] == 7);
      }
    }
  }
}

// A rank finds the position of a node some ghost owns from the masks and
// first ids alone; it must be the very double the owner writes.
TEST(ConformalSlices, NodePositionsFromMasksAreTheMeshNodes) {
  const Brick brick{2, 1, 1};
  const LinearOctree tree = build_balanced_octree(brick, random_seeds(brick, 5, 20, 3), 1);
  const std::vector<std::uint8_t> keep = random_keep(tree.size(), 3, 8);
  ConformalMeshSpec spec;
  spec.origin = {-1, 0.5, 2};
  spec.root_extent = {0.7, 1.3, 0.9};
  const std::vector<std::uint32_t> masks = local_node_masks(tree, keep, 0, tree.size());
  std::vector<std::uint32_t> base(tree.size());
  std::uint64_t nodes = 0;
  std::vector<std::int32_t> cell(tree.size(), -1);
  std::int32_t cells = 0;
  for (std::size_t i = 0; i < tree.size(); ++i) {
    base[i] = std::uint32_t(nodes);
    nodes += std::uint64_t(__builtin_popcount(masks[i]));
    if (keep[i]) cell[i] = cells++;
  }
  Mesh mesh;
  std::vector<std::uint32_t> cell_leaf;
  build_slice_mesh(tree, keep, masks, base, cell, spec, 0, tree.size(), mesh, cell_leaf);
  ASSERT_EQ(mesh.nodes.size(), nodes);
  for (std::uint64_t id = 0; id < nodes; ++id) ASSERT_EQ(node_position(tree, masks, base, spec, id), mesh.nodes[id]) << id;
  EXPECT_THROW(node_position(tree, masks, base, spec, nodes), InternalError);
}

// Looking only around the leaves at a range's edge finds the same ghosts.
TEST(ConformalSlices, GhostsFromTheEdgeLeavesAreAllTheGhosts) {
  const Brick brick{1, 2, 1};
  const LinearOctree tree = build_balanced_octree(brick, random_seeds(brick, 6, 25, 5), 1);
  const std::size_t begin = tree.size() / 3, end = 2 * tree.size() / 3;
  const auto all = touching_leaves(tree, begin, end);
  // The leaves of the range that touch one outside it.
  std::vector<std::size_t> edge;
  for (std::size_t i = begin; i < end; ++i) {
    const auto mine = touching_leaves(tree, i, i + 1);
    if (std::any_of(mine.begin(), mine.end(), [&](std::size_t j) { return j < begin || j >= end; })) edge.push_back(i);
  }
  EXPECT_LT(edge.size(), end - begin);
  EXPECT_EQ(touching_leaves(tree, begin, end, edge), all);
  EXPECT_FALSE(all.empty());
}

// The parallel path without MPI: the leaves cut into P contiguous ranges, each
// "rank" sees its range and the ghosts that touch it, computes its masks,
// gets the others' (as an exchange would bring them), builds its slice; the
// slices written at their offsets must be the serial mesh's bytes.
TEST(ConformalSlices, RankSlicesGiveTheBytesOfTheWholeMesh) {
  const Brick brick{2, 1, 2};
  const LinearOctree tree = build_balanced_octree(brick, random_seeds(brick, 6, 30, 9), 1);
  const std::vector<std::uint8_t> keep = random_keep(tree.size(), 4, 4);
  ConformalMeshSpec spec;
  spec.origin = {0.5, -1, 2};
  spec.root_extent = {1, 1.25, 0.75};
  spec.side_zone = {1, 1, 2, 2, 3, 3};
  spec.interior_zone = 4;
  spec.wall_zone = 5;
  Mesh whole;
  std::vector<std::uint32_t> whole_cells;
  build_conformal_mesh(tree, keep, spec, whole, whole_cells);
  whole.zones = {{1, ZoneKind::Boundary, "x", "wall"}, {2, ZoneKind::Boundary, "y", "symmetry"},
                 {3, ZoneKind::Boundary, "z", "wall"}, {4, ZoneKind::Interior, "interior", "interior"},
                 {5, ZoneKind::Boundary, "w", "wall"}};
  const std::string expected = write_lmsh_bytes(whole);
  for (std::size_t ranks : {2, 3, 4}) {
    const auto range = [&](std::size_t r) { return tree.size() * r / ranks; };
    struct Rank {
      LinearOctree view;
      std::vector<std::size_t> leaf;  // whole-tree index of each view leaf
      std::size_t begin = 0, end = 0;  // the local leaves in the view
    };
    std::vector<Rank> rank(ranks);
    std::vector<std::uint32_t> mask(tree.size());
    for (std::size_t r = 0; r < ranks; ++r) {
      Rank& k = rank[r];
      k.leaf = touching_leaves(tree, range(r), range(r + 1));
      for (std::size_t i = range(r); i < range(r + 1); ++i) k.leaf.push_back(i);
      std::sort(k.leaf.begin(), k.leaf.end());
      k.view.brick = tree.brick;
      k.view.finest_level = tree.finest_level;
      for (std::size_t i : k.leaf) {
        k.view.code.push_back(tree.code[i]);
        k.view.level.push_back(tree.level[i]);
      }
      k.begin = std::size_t(std::lower_bound(k.leaf.begin(), k.leaf.end(), range(r)) - k.leaf.begin());
      k.end = k.begin + (range(r + 1) - range(r));
      std::vector<std::uint8_t> view_keep;
      for (std::size_t i : k.leaf) view_keep.push_back(keep[i]);
      const auto local = local_node_masks(k.view, view_keep, k.begin, k.end);
      for (std::size_t i = 0; i < local.size(); ++i) mask[range(r) + i] = local[i];
    }
    // What the exchange would give every rank: global node and cell numbers.
    std::vector<std::uint32_t> base(tree.size());
    std::vector<std::int32_t> cell(tree.size(), -1);
    std::uint64_t nodes = 0;
    std::int32_t cells = 0;
    for (std::size_t i = 0; i < tree.size(); ++i) {
      base[i] = std::uint32_t(nodes);
      nodes += std::uint64_t(__builtin_popcount(mask[i]));
      if (keep[i]) cell[i] = cells++;
    }
    Mesh meta = whole;
    const LmshCounts counts{whole.nodes.size(), whole.face_count(), whole.face_nodes.size(), whole.cell_count()};
    ASSERT_EQ(nodes, counts.nodes) << ranks << " ranks";
    const LmshLayout layout(counts, meta);
    std::string file(layout.file_size(), '\0');
    std::vector<LmshPiece> pieces;
    std::uint64_t faces = 0, indices = 0, first_cell = 0;
    for (std::size_t r = 0; r < ranks; ++r) {
      Rank& k = rank[r];
      std::vector<std::uint8_t> view_keep;
      std::vector<std::uint32_t> view_mask;
      std::vector<std::uint32_t> view_base;
      std::vector<std::int32_t> view_cell;
      for (std::size_t i : k.leaf) {
        view_keep.push_back(keep[i]);
        view_mask.push_back(mask[i]);
        view_base.push_back(base[i]);
        view_cell.push_back(cell[i]);
      }
      Mesh part;
      std::vector<std::uint32_t> part_cells;
      build_slice_mesh(k.view, view_keep, view_mask, view_base, view_cell, spec, k.begin, k.end, part, part_cells);
      const LmshSlice slice{&part, base[range(r)], faces, indices, first_cell};
      const auto mine = layout.write_slice(
          slice,
          [](void* out, std::uint64_t offset, const char* data, std::size_t size) {
            static_cast<std::string*>(out)->replace(offset, size, data, size);
          },
          &file);
      pieces.insert(pieces.end(), mine.begin(), mine.end());
      faces += part.face_count();
      indices += part.face_nodes.size();
      first_cell += part.cell_count();
    }
    layout.write_frame(
        pieces,
        [](void* out, std::uint64_t offset, const char* data, std::size_t size) {
          static_cast<std::string*>(out)->replace(offset, size, data, size);
        },
        &file);
    EXPECT_TRUE(file == expected) << ranks << " ranks: the sliced mesh differs from the whole";
  }
}

// A distance field of a sphere of radius R at the origin, written to a file.
std::string sphere_field(const std::filesystem::path& dir, double radius, double voxel, const std::string& name,
                         double hollow = 0) {
  SdfFile f = test::empty_field(voxel);
  test::edit(f, "union", "sphere r=" + std::to_string(radius) + " zone=ball");
  if (hollow > 0) test::edit(f, "subtract", "sphere r=" + std::to_string(hollow) + " zone=cavity");
  const std::string path = (dir / name).string();
  write_sdf(f, path);
  return path;
}

// Total area of the faces of zone NAME.
double zone_area(const Mesh& mesh, const std::string& name) {
  std::int32_t id = -1;
  for (const auto& z : mesh.zones)
    if (z.name == name) id = z.id;
  double area = 0;
  for (std::size_t f = 0; f < mesh.face_count(); ++f)
    if (mesh.face_zone[f] == id) {
      const auto a = test::face_area_vector(mesh, f);
      area += std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    }
  return area;
}

struct MeshRun {
  Report report;
  Mesh mesh;
  std::string bytes;
};

MeshRun mesh_run(OctmeshOptions o, const std::filesystem::path& dir, const std::string& output = "out.lmsh") {
  MeshRun r;
  o.output = (dir / output).string();
  RunContext ctx{"octmesh", "octmesh (test)", r.report};
  run_octmesh(o, ctx);
  r.bytes = read_input_bytes(o.output);
  r.mesh = read_lmsh_bytes(r.bytes, "out.lmsh");
  return r;
}

class OctmeshSphere : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::filesystem::temp_directory_path() / ("octmesh_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    field_ = sphere_field(dir_, 1.0, 0.05, "sphere.vdb");
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }
  static OctmeshOptions options() {
    OctmeshOptions o;
    o.inputs = {field_};
    o.domain = "-2,-2,-2,2,2,2";
    o.level = "5";
    return o;
  }
  static std::filesystem::path dir_;
  static std::string field_;
};
std::filesystem::path OctmeshSphere::dir_;
std::string OctmeshSphere::field_;

TEST_F(OctmeshSphere, FluidVolumeBracketsTheExactValue) {
  const MeshRun r = mesh_run(options(), dir_);
  const test::MeshCheck check = test::check_mesh(r.mesh);
  EXPECT_EQ(check.open_cells, 0u);
  EXPECT_EQ(check.non_manifold_cells, 0u);
  EXPECT_EQ(check.open_boundary_edges, 0u);
  const double pi = 3.14159265358979323846;
  const double exact = 64.0 - 4.0 / 3.0 * pi;
  const double uncut = r.report["volume"]["uncut"], cut = r.report["volume"]["cut"];
  EXPECT_LE(uncut, exact);
  EXPECT_GE(uncut + cut, exact);
  EXPECT_NEAR(check.total_volume, uncut + cut, 1e-9 * exact);
  // The cut shell is thin: under two cells (edge 4/32) over the sphere's area.
  EXPECT_LT(cut, 2 * 0.125 * 4 * pi);
  // Every cut cell is at the surface level and flagged; walls face the sphere.
  const MeshField* cut_field = nullptr;
  for (const auto& f : r.mesh.fields)
    if (f.name == "cut") cut_field = &f;
  ASSERT_NE(cut_field, nullptr);
  std::size_t flagged = 0;
  for (std::size_t c = 0; c < r.mesh.cell_count(); ++c)
    if (cut_field->values[c] > 0) {
      ++flagged;
      EXPECT_EQ(r.mesh.cell_key[c].level, 5);
    }
  EXPECT_EQ(flagged, std::size_t(r.report["cut_cells"]));
  EXPECT_GT(int(r.report["faces_by_zone"]["ball"]), 0);
  EXPECT_NEAR(zone_area(r.mesh, "farfield"), 6 * 16.0, 1e-9);
  EXPECT_EQ(int(r.report["wall_faces_without_zone"]), 0);
}

TEST_F(OctmeshSphere, SameBytesForAnyThreadCount) {
  OctmeshOptions o = options();
  o.threads = 1;
  const MeshRun one = mesh_run(o, dir_);
  o.threads = 2;
  const MeshRun two = mesh_run(o, dir_);
  o.threads = 0;
  const MeshRun all = mesh_run(o, dir_);
  EXPECT_EQ(one.bytes, two.bytes);
  EXPECT_EQ(one.bytes, all.bytes);
}

TEST_F(OctmeshSphere, SolidSideAndSeedPoint) {
  OctmeshOptions o = options();
  o.keep = "solid";
  o.seed_point = "0,0,0";
  const MeshRun r = mesh_run(o, dir_);
  const double pi = 3.14159265358979323846;
  const double uncut = r.report["volume"]["uncut"], cut = r.report["volume"]["cut"];
  EXPECT_LE(uncut, 4.0 / 3.0 * pi);
  EXPECT_GE(uncut + cut, 4.0 / 3.0 * pi);
  EXPECT_EQ(r.report["faces_by_zone"].count("farfield"), 0u);

  o.keep = "fluid";
  EXPECT_THROW(mesh_run(o, dir_), UsageError);  // the seed is in the solid
  o.seed_point = "0,0,3";
  EXPECT_THROW(mesh_run(o, dir_), UsageError);  // outside the domain
  o.seed_point = "1.5,1.5,1.5";
  const MeshRun outside = mesh_run(o, dir_);
  EXPECT_EQ(outside.report["cells"], mesh_run(options(), dir_).report["cells"]);
}

TEST_F(OctmeshSphere, RegionsAndGradingRefineMore) {
  const MeshRun plain = mesh_run(options(), dir_);
  OctmeshOptions o = options();
  o.regions = {"box:1.2,-0.5,-0.5,1.9,0.5,0.5:6"};
  const MeshRun region = mesh_run(o, dir_);
  EXPECT_GT(int(region.report["cells_by_level"]["6"]), 0);
  o.regions = {"wake:1,0,0,0.8:6"};  // behind the sphere along +x, to x = 1.8
  const MeshRun wake = mesh_run(o, dir_);
  std::size_t behind = 0, ahead = 0;
  for (std::size_t c = 0; c < wake.mesh.cell_count(); ++c) {
    if (wake.mesh.cell_key[c].level != 6) continue;
    const double x = -2.0 + (double(anchor(wake.mesh.cell_key[c])[0]) + 0.5 * cell_size(6)) * 4.0 / double(kRootLength);
    (x > 1.0 ? behind : ahead) += x > 1.0 || x < -1.1;
  }
  EXPECT_GT(behind, 100u);
  EXPECT_EQ(ahead, 0u);
  EXPECT_EQ(plain.report["cells_by_level"].count("6"), 0u);
  o = options();
  o.cells_between_levels = 3;
  const MeshRun graded = mesh_run(o, dir_);
  EXPECT_GT(int(graded.report["cells"]), int(plain.report["cells"]));
  EXPECT_EQ(test::check_mesh(graded.mesh).open_cells, 0u);
}

// The cells of the surface level reach N - 1 cells out from the surface's
// own, where plain refinement puts a coarser cell beside a cut one's octant.
TEST_F(OctmeshSphere, SurfaceCellsKeepTheLevelOutFromTheSurface) {
  const double edge = 4.0 / 32;  // one root 4 wide, level 5
  // Cells of level below 5 whose centre is within DISTANCE of the sphere.
  const auto coarse_near = [&](const Mesh& mesh, double distance) {
    std::size_t n = 0;
    for (std::size_t c = 0; c < mesh.cell_count(); ++c) {
      const int level = mesh.cell_key[c].level;
      if (level >= 5) continue;
      double r2 = 0;
      for (int a = 0; a < 3; ++a) {
        const double x = -2.0 + (double(anchor(mesh.cell_key[c])[a]) + 0.5 * cell_size(level)) * 4.0 / double(kRootLength);
        r2 += x * x;
      }
      n += std::fabs(std::sqrt(r2) - 1.0) < distance;
    }
    return n;
  };
  const MeshRun plain = mesh_run(options(), dir_);
  EXPECT_GT(coarse_near(plain.mesh, 2 * edge), 0u);
  OctmeshOptions o = options();
  o.surface_cells = 3;
  const MeshRun ringed = mesh_run(o, dir_);
  // Two rings and half a coarser cell: none nearer than three edges.
  EXPECT_EQ(coarse_near(ringed.mesh, 3 * edge), 0u);
  EXPECT_GT(coarse_near(ringed.mesh, 6 * edge), 0u);  // and the level does not go on for ever
  EXPECT_GT(int(ringed.report["cells_by_level"]["5"]), int(plain.report["cells_by_level"]["5"]));
  EXPECT_EQ(test::check_mesh(ringed.mesh).open_cells, 0u);
  o.surface_cells = 0;
  EXPECT_THROW(mesh_run(o, dir_), UsageError);
}

TEST_F(OctmeshSphere, ZoneLevelsBoundaryZonesAndBudget) {
  OctmeshOptions o = options();
  o.level = "4,ball=5";
  o.boundary = "xmin=inlet:velocity-inlet,xmax=outlet:pressure-outlet,all=side:symmetry";
  const MeshRun r = mesh_run(o, dir_);
  EXPECT_NEAR(zone_area(r.mesh, "inlet"), 16.0, 1e-9);
  EXPECT_NEAR(zone_area(r.mesh, "outlet"), 16.0, 1e-9);
  EXPECT_NEAR(zone_area(r.mesh, "side"), 4 * 16.0, 1e-9);
  bool inlet_type = false;
  for (const auto& z : r.mesh.zones) inlet_type = inlet_type || (z.name == "inlet" && z.bc_type == "velocity-inlet");
  EXPECT_TRUE(inlet_type);
  o.level = "4,nothing=5";
  EXPECT_THROW(mesh_run(o, dir_), UsageError);
  o = options();
  o.max_cells = 1000;
  EXPECT_THROW(mesh_run(o, dir_, "budget.lmsh"), ResourceError);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "budget.lmsh"));
  o = options();
  o.domain = "-0.5,-2,-2,2,2,2";
  EXPECT_THROW(mesh_run(o, dir_), UsageError);  // cuts through the sphere
  o = options();
  o.domain = "";
  o.roots = 200;
  o.level = "19";
  EXPECT_THROW(mesh_run(o, dir_), UsageError);  // beyond the 64-bit key on 200 roots
}

TEST_F(OctmeshSphere, CurvatureRefinesWhereTheSurfaceBends) {
  // |laplacian(phi)| = 2 / r = 2 on the unit sphere; level-5 cells are 0.125
  // across, so 2 * 0.125 = 0.25: a threshold of 0.2 asks for level 6.
  OctmeshOptions o = options();
  o.curvature = 0.2;
  const MeshRun bent = mesh_run(o, dir_);
  EXPECT_GT(int(bent.report["cells_by_level"]["6"]), 1000);
  EXPECT_EQ(bent.report["cells_by_level"].count("7"), 0u);  // 2 * 0.0625 is under 0.2
  // The field is re-distanced from sdfedit's triangulated isosurface, whose
  // facets make the discrete laplacian vary by some 30% about 2: a threshold
  // of 0.4 (1.6 times 0.25) asks for nothing.
  o.curvature = 0.4;
  const MeshRun flat = mesh_run(o, dir_);
  EXPECT_EQ(flat.report["cells_by_level"].count("6"), 0u);
}

TEST(OctmeshGap, ThinSlotGetsTheRequestedCellsAcross) {
  const auto dir = std::filesystem::temp_directory_path() / ("octmesh_gap_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  // Two slabs with a slot 0.2 wide between x = -0.1 and 0.1.
  SdfFile f = test::empty_field(0.025);
  test::edit(f, "union", "box size=1,2,2 at=-0.6,0,0 zone=left");
  test::edit(f, "union", "box size=1,2,2 at=0.6,0,0 zone=right");
  const std::string field = (dir / "slot.vdb").string();
  write_sdf(f, field);
  OctmeshOptions o;
  o.inputs = {field};
  o.domain = "-2,-2,-2,2,2,2";
  o.level = "4";  // cells of 0.25: not even one across the slot
  const MeshRun plain = mesh_run(o, dir);
  EXPECT_EQ(plain.report["cells_by_level"].count("6"), 0u);
  o.gap_cells = 3;  // 0.2 / 3 = 0.067: level 6 (0.0625)
  const MeshRun slot = mesh_run(o, dir);
  EXPECT_GT(int(slot.report["cells_by_level"]["6"]), 0);
  EXPECT_EQ(slot.report["cells_by_level"].count("7"), 0u);
  // Only the slot: the outer faces of the slabs are no gap.
  std::size_t fine_outside = 0;
  for (std::size_t c = 0; c < slot.mesh.cell_count(); ++c) {
    if (slot.mesh.cell_key[c].level != 6) continue;
    double x = 0;
    const auto& key = slot.mesh.cell_key[c];
    const auto a = anchor(key);
    x = -2.0 + (double(a[0]) + 0.5 * cell_size(6)) * 4.0 / double(kRootLength);
    fine_outside += std::fabs(x) > 0.6;
  }
  EXPECT_EQ(fine_outside, 0u);
  std::filesystem::remove_all(dir);
}

TEST(OctmeshLeak, ThinWallBetweenTwoFluidRegionsIsReported) {
  const auto dir = std::filesystem::temp_directory_path() / ("octmesh_leak_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string field = sphere_field(dir, 1.0, 0.025, "shell.vdb", 0.9);
  OctmeshOptions o;
  o.inputs = {field};
  o.domain = "-2,-2,-2,2,2,2";
  o.seed_point = "1.7,1.7,1.7";
  o.level = "4";  // cells of 0.25 across a wall of 0.1
  const MeshRun coarse = mesh_run(o, dir);
  EXPECT_GT(int(coarse.report["leak_cells"]), 0);
  o.level = "7";  // cells of 0.03: the wall separates the regions
  const MeshRun fine = mesh_run(o, dir);
  EXPECT_EQ(int(fine.report["leak_cells"]), 0);
  EXPECT_EQ(fine.report["faces_by_zone"].count("cavity"), 0u);  // the cavity is another region
  o.seed_point.clear();
  const MeshRun both = mesh_run(o, dir);
  EXPECT_EQ(both.report["faces_by_zone"].count("cavity"), 1u);
  std::filesystem::remove_all(dir);
}

TEST(OctmeshOptions, ParsersRefuseBadText) {
  EXPECT_EQ(parse_level_spec("8,tip=10").by_zone.at("tip"), 10);
  EXPECT_EQ(parse_level_spec("8,tip=10").default_level, 8);
  EXPECT_THROW(parse_level_spec("8,9"), UsageError);
  EXPECT_THROW(parse_level_spec("20"), UsageError);
  EXPECT_THROW(parse_level_spec("tip=x"), UsageError);
  EXPECT_THROW(parse_boundary_spec("left=inlet"), UsageError);
  EXPECT_THROW(parse_boundary_spec("xmin=inlet:nonsense"), UsageError);
  EXPECT_THROW(parse_boundary_spec("xmin=a:wall,xmax=a:symmetry"), UsageError);
  EXPECT_EQ(parse_boundary_spec("").at(3).name, "farfield");
  EXPECT_THROW(parse_region("cone:1,2,3:4"), UsageError);
  EXPECT_THROW(parse_region("box:1,1,1,0,2,2:4"), UsageError);
  const RefinementRegion c = parse_region("cylinder:0,0,0,0,0,2,0.5:6");
  EXPECT_TRUE(c.contains({0.4, 0, 1}));
  EXPECT_FALSE(c.contains({0.6, 0, 1}));
  EXPECT_FALSE(c.contains({0, 0, 2.1}));
  RefinementRegion w = parse_region("wake:2,0,0,3:5");
  w.a = {0, 0, 0};
  w.b = {1, 1, 1};
  EXPECT_TRUE(w.contains({0.5, 0.5, 0.5}));   // the body's box
  EXPECT_TRUE(w.contains({3.9, 0.5, 0.5}));   // downstream, within the length
  EXPECT_FALSE(w.contains({4.1, 0.5, 0.5}));  // beyond it
  EXPECT_FALSE(w.contains({-0.1, 0.5, 0.5})); // upstream
  EXPECT_FALSE(w.contains({2, 1.1, 0.5}));    // beside the shadow
  EXPECT_DOUBLE_EQ(w.volume(), 1 + 3 * 1);
  EXPECT_THROW(parse_region("wake:0,0,0,3:5"), UsageError);
  EXPECT_THROW(parse_region("wake:1,0,0,-1:5"), UsageError);
  const OctmeshDomain d = make_domain({0, 0, 0}, {10, 2.2, 3.9}, 5);
  EXPECT_EQ(d.brick.nx, 5u);
  EXPECT_EQ(d.brick.ny, 1u);
  EXPECT_EQ(d.brick.nz, 2u);
  EXPECT_DOUBLE_EQ(d.root_extent[2], 1.95);
  EXPECT_EQ(automatic_roots({0, 0, 0}, {1, 1, 1}), 1);
  EXPECT_EQ(automatic_roots({0, 0, 0}, {2, 1, 1}), 2);
}

// The numbering arrays hold node ids in 32 bits and cell ids in 31: a mesh
// beyond either is refused before they are filled, never wrapped.
TEST(ConformalSlices, NumberingBeyondThirtyTwoBitsIsRefused) {
  EXPECT_NO_THROW(check_mesh_numbering((std::uint64_t{1} << 32) - 1, (std::uint64_t{1} << 31) - 1));
  EXPECT_THROW(check_mesh_numbering(std::uint64_t{1} << 32, 1), ResourceError);
  EXPECT_THROW(check_mesh_numbering(1, std::uint64_t{1} << 31), ResourceError);
}

}  // namespace
}  // namespace lm
