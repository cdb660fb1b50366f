// check_input.hpp — diagnostics of an input surface before stl2sdf meshes it: how
// many pieces, whether it is closed, consistently oriented and free of degenerate,
// duplicate and self-intersecting triangles. Light header: no CGAL here.
//
// Definitions (every count is exact and deterministic):
//  - Vertices at exactly the same position are first merged into one (OBJ files
//    repeat positions along patch seams); every index below is a merged index.
//  - An edge is an unordered pair of distinct vertices that is a side of a triangle.
//    A triangle with a repeated vertex has no edges: it is degenerate, a component of
//    its own, and takes no part in the edge, loop and vertex-fan counts.
//  - An edge is open when one triangle uses it, non-manifold when more than two do,
//    and inconsistent when exactly two do and both traverse it in the same direction.
//  - Components: triangles joined through shared edges (a vertex is not enough).
//  - Open loops: the cycle rank E - V + C of the graph of open edges, i.e. the
//    number of boundary loops, two loops touching at a vertex counting as two.
//  - A vertex is non-manifold when the triangles around it do not form one fan:
//    joining two of them whenever they share an edge at that vertex leaves more
//    than one group (e.g. two cones meeting at their tips).
//  - Degenerate: a repeated vertex index, or three collinear corners (exact test).
//  - Duplicates: triangles with the same vertex set as an earlier triangle,
//    in any order and orientation; each extra copy counts once.
//  - Self-intersecting pairs: unordered pairs of non-degenerate triangles whose
//    closed point sets meet anywhere but in the vertices and edge they share (exact
//    predicates). Two triangles sharing an edge intersect only when they are coplanar
//    and fold onto each other; two duplicates are such a pair. Box search as in CGAL's
//    Polygon_mesh_processing::self_intersections, which cannot take a soup in 5.5.
#pragma once

#include <cstdint>
#include <string>

#include "formats/surface.hpp"

namespace lm {

struct CheckInputReport {
  std::string source;                      // the input's name, as the caller gave it
  std::uint64_t vertices = 0;              // entries of Surface::vertices (used or not)
  std::uint64_t triangles = 0;             // entries of Surface::triangles
  std::uint64_t coincident_vertices = 0;   // vertices merged into an earlier one at their position
  std::uint64_t edges = 0;                 // distinct edges (unordered vertex pairs)
  std::uint64_t components = 0;            // groups of triangles joined through edges
  std::uint64_t open_edges = 0;            // edges used by exactly one triangle
  std::uint64_t nonmanifold_edges = 0;     // edges used by more than two triangles
  std::uint64_t inconsistent_edges = 0;    // two-triangle edges traversed the same way twice
  std::uint64_t open_loops = 0;            // boundary loops formed by the open edges
  std::uint64_t nonmanifold_vertices = 0;  // vertices whose triangles form several fans
  std::uint64_t degenerate_triangles = 0;  // repeated index or collinear corners
  std::uint64_t duplicate_triangles = 0;   // extra copies of an already seen vertex set
  std::uint64_t self_intersecting_pairs = 0;  // triangle pairs that truly intersect

  // True when every edge is used by exactly two triangles (no open, no non-manifold).
  bool closed() const { return open_edges == 0 && nonmanifold_edges == 0; }

  // One flat JSON object, one key per field above (same names), plus "closed".
  std::string to_json() const;

  // One line for stderr, e.g. "blade.stl: 14240 triangles in 5 components; 0 open
  // edges, 0 non-manifold edges, 4 degenerate, 2 duplicate, 83580 self-intersecting
  // pairs"; loops, inconsistent edges and non-manifold vertices are added when nonzero.
  std::string summary() const;
};

// Counts the defects of SURFACE; SOURCE names it in the report. Uses all TBB threads
// for the self-intersection test; the counts do not depend on the thread count.
// Throws lm::BadInputError when a triangle uses a vertex index out of range.
CheckInputReport check_input(const Surface& surface, const std::string& source);

}  // namespace lm
