// cavity_fill.cpp — fill_cavities_with_tetrahedra(): the cavities the cells
// taken out left, their boundary as triangles, TetGen's tetrahedra
// (tetgen_fill.cpp) put into the mesh, judged, kept where everything passes.
#include "tools/layermesh/cavity_fill.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <unordered_map>

#include "tools/meshcheck/metrics.hpp"
#include "tools/meshcheck/self_intersection.hpp"

namespace lm {
namespace {

using Vec = std::array<double, 3>;

// A polygon (its nodes in order) as triangles in the same orientation: a
// fan from the node that makes the smallest triangle largest. Octree faces
// carry nodes along their edges (where a finer face meets them), and a fan
// from a node next to such a run would lay a triangle of no area on it.
std::vector<std::array<std::uint32_t, 3>> split_polygon(const std::vector<std::uint32_t>& loop,
                                                        const std::vector<Vec>& points) {
  const std::size_t n = loop.size();
  const auto area = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const Vec& p = points[a];
    const Vec u{points[b][0] - p[0], points[b][1] - p[1], points[b][2] - p[2]},
        v{points[c][0] - p[0], points[c][1] - p[1], points[c][2] - p[2]};
    const Vec w{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    return std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  };
  std::size_t apex = 0;
  double best = -1;
  for (std::size_t a = 0; a < n; ++a) {
    double smallest = std::numeric_limits<double>::infinity();
    for (std::size_t k = 1; k + 1 < n; ++k) smallest = std::min(smallest, area(loop[a], loop[(a + k) % n], loop[(a + k + 1) % n]));
    if (smallest > best) best = smallest, apex = a;
  }
  std::vector<std::array<std::uint32_t, 3>> triangles;
  for (std::size_t k = 1; k + 1 < n; ++k) triangles.push_back({loop[apex], loop[(apex + k) % n], loop[(apex + k + 1) % n]});
  return triangles;
}

// One cavity, ready to go into the mesh.
struct Plan {
  std::vector<std::size_t> cells;           // its cells in BEFORE
  std::vector<std::uint64_t> kept_faces;    // MESH's boundary faces of the cells beside, split
  std::vector<std::uint32_t> kept_cells;    // and their cells (MESH = result index)
  // Per point of the surface: its node in MESH (>= 0), or -1 - v for node v
  // of BEFORE that MESH lost.
  std::vector<std::int64_t> point_node;
  std::vector<std::array<std::uint32_t, 3>> triangles;  // local point indices, facing out of the cavity
  // Per triangle: the face of MESH it splits (a cell beside: >= 0), or
  // -1 - f for face f of BEFORE on the domain's boundary (the wall).
  std::vector<std::int64_t> triangle_face;
  Tetrahedra tets;
  std::int32_t cell_zone = -1;
  // Where the last assembly put it.
  std::size_t first_tet = 0;
  std::vector<std::uint64_t> wall_faces;  // its boundary triangles in the result
};

struct Assembly {
  Mesh mesh;
  std::vector<std::int64_t> survivor, face_to;
};

// MESH with the cavities of PLANS filled (see the header).
Assembly assemble(const Mesh& before, const Mesh& mesh, const std::vector<std::int64_t>& survivor,
                  const std::vector<std::int64_t>& face_to, std::vector<Plan*>& plans, std::int32_t interior_zone) {
  Assembly a;
  Mesh& out = a.mesh;
  out.nodes = mesh.nodes;
  // Nodes BEFORE had and MESH lost, added once even where two cavities touch.
  std::unordered_map<std::uint32_t, std::uint32_t> added;
  std::vector<std::int64_t> node_source;  // per node added: its BEFORE node, -1 inside a cavity
  std::vector<std::vector<std::uint32_t>> plan_nodes(plans.size());
  for (std::size_t p = 0; p < plans.size(); ++p) {
    const Plan& plan = *plans[p];
    std::vector<std::uint32_t>& node = plan_nodes[p];
    for (const std::int64_t n : plan.point_node) {
      if (n >= 0) {
        node.push_back(std::uint32_t(n));
        continue;
      }
      const std::uint32_t v = std::uint32_t(-1 - n);
      const auto [it, fresh] = added.try_emplace(v, std::uint32_t(out.nodes.size()));
      if (fresh) out.nodes.push_back(before.nodes[v]), node_source.push_back(std::int64_t(v));
      node.push_back(it->second);
    }
    for (std::size_t i = plan.point_node.size(); i < plan.tets.points.size(); ++i) {
      node.push_back(std::uint32_t(out.nodes.size()));
      out.nodes.push_back(plan.tets.points[i]);
      node_source.push_back(-1);
    }
  }
  // Faces: MESH's, less those split, in order; then per cavity its faces.
  std::vector<std::uint8_t> split(mesh.face_count(), 0);
  for (const Plan* plan : plans)
    for (const std::uint64_t g : plan->kept_faces) split[g] = 1;
  std::vector<std::int64_t> face_now(mesh.face_count(), -1);
  for (std::size_t g = 0; g < mesh.face_count(); ++g) {
    if (split[g]) continue;
    face_now[g] = std::int64_t(out.face_owner.size());
    for (std::uint64_t k = mesh.face_offsets[g]; k < mesh.face_offsets[g + 1]; ++k) out.face_nodes.push_back(mesh.face_nodes[k]);
    out.face_offsets.push_back(out.face_nodes.size());
    out.face_owner.push_back(mesh.face_owner[g]);
    out.face_neighbour.push_back(mesh.face_neighbour[g]);
    out.face_zone.push_back(mesh.face_zone[g]);
  }
  out.cell_type = mesh.cell_type;
  out.cell_key = mesh.cell_key;
  out.cell_zone = mesh.cell_zone;
  for (std::size_t p = 0; p < plans.size(); ++p) {
    Plan& plan = *plans[p];
    const std::vector<std::uint32_t>& node = plan_nodes[p];
    const std::vector<Vec>& at = plan.tets.points;
    plan.first_tet = out.cell_type.size();
    plan.wall_faces.clear();
    for (const std::uint32_t c : plan.kept_cells) out.cell_type[c] = CellType::Polyhedron;
    std::map<std::array<std::uint32_t, 3>, std::size_t> triangle_of;
    for (std::size_t i = 0; i < plan.triangles.size(); ++i) triangle_of[triangle_key(plan.triangles[i])] = i;
    std::map<std::array<std::uint32_t, 3>, std::size_t> first_tet_of;  // inner faces: the tet that met it first
    std::vector<std::pair<std::array<std::uint32_t, 3>, std::size_t>> inner;
    const auto emit = [&](std::array<std::uint32_t, 3> local, std::int64_t owner, std::int64_t neighbour, std::int32_t zone) {
      for (const std::uint32_t v : local) out.face_nodes.push_back(node[v]);
      out.face_offsets.push_back(out.face_nodes.size());
      out.face_owner.push_back(owner);
      out.face_neighbour.push_back(neighbour);
      out.face_zone.push_back(zone);
    };
    for (std::size_t t = 0; t < plan.tets.tets.size(); ++t) {
      const std::array<std::uint32_t, 4>& q = plan.tets.tets[t];
      const std::int64_t cell = std::int64_t(plan.first_tet + t);
      for (int skip = 0; skip < 4; ++skip) {
        std::array<std::uint32_t, 3> face = tetrahedron_face(q, skip);
        // Facing out of the tetrahedron: the fourth corner below the face.
        if (tetrahedron_volume(at[face[0]], at[face[1]], at[face[2]], at[q[std::size_t(skip)]]) > 0) std::swap(face[1], face[2]);
        const std::array<std::uint32_t, 3> key = triangle_key(face);
        const auto tri = triangle_of.find(key);
        if (tri != triangle_of.end()) {
          const std::int64_t source = plan.triangle_face[tri->second];
          if (source >= 0) {
            // The cell beside owns it; its normal points into the tetrahedron.
            std::swap(face[1], face[2]);
            emit(face, mesh.face_owner[std::size_t(source)], cell, interior_zone);
          } else {
            plan.wall_faces.push_back(out.face_owner.size());
            emit(face, cell, -1, before.face_zone[std::size_t(-1 - source)]);
          }
          continue;
        }
        const auto [it, fresh] = first_tet_of.try_emplace(key, std::size_t(cell));
        if (fresh) inner.push_back({face, std::size_t(cell)});
        else it->second = std::size_t(cell);  // now the neighbour
      }
      out.cell_type.push_back(CellType::Tet);
      out.cell_key.push_back(OctKey{0, 0, kNoLevel});
      out.cell_zone.push_back(plan.cell_zone);
    }
    for (const auto& [face, owner] : inner) emit(face, std::int64_t(owner), std::int64_t(first_tet_of[triangle_key(face)]), interior_zone);
  }
  const std::size_t new_cells = out.cell_type.size() - mesh.cell_count();
  for (const MeshField& field : mesh.fields) {
    MeshField f = field;
    const std::size_t k = std::size_t(field.components);
    if (field.location == FieldLocation::Cell) {
      f.values.resize(f.values.size() + new_cells * k, 0.0);
    } else {
      const MeshField* was = nullptr;
      for (const MeshField& b : before.fields)
        if (b.name == field.name && b.location == field.location && b.components == field.components) was = &b;
      for (const std::int64_t v : node_source)
        for (std::size_t i = 0; i < k; ++i)
          f.values.push_back(v >= 0 && was ? was->values[std::size_t(v) * k + i] : 0.0);
    }
    out.fields.push_back(std::move(f));
  }
  out.zones = mesh.zones;
  out.provenance = mesh.provenance;
  a.survivor = survivor;
  a.survivor.resize(out.cell_type.size(), -1);
  a.face_to = face_to;
  for (std::int64_t& f : a.face_to)
    if (f >= 0) f = face_now[std::size_t(f)];
  return a;
}

}  // namespace

double tetrahedron_volume(const Vec& a, const Vec& b, const Vec& c, const Vec& d) {
  const Vec u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]},
      w{d[0] - a[0], d[1] - a[1], d[2] - a[2]};
  return (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) + u[2] * (v[0] * w[1] - v[1] * w[0])) / 6;
}

std::array<std::uint32_t, 3> tetrahedron_face(const std::array<std::uint32_t, 4>& q, int skip) {
  std::array<std::uint32_t, 3> face{};
  for (int k = 0, j = 0; k < 4; ++k)
    if (k != skip) face[std::size_t(j++)] = q[std::size_t(k)];
  return face;
}

std::array<std::uint32_t, 3> triangle_key(std::array<std::uint32_t, 3> t) {
  std::sort(t.begin(), t.end());
  return t;
}

CavityFill fill_cavities_with_tetrahedra(const Mesh& before, Mesh& mesh, std::vector<std::int64_t>& survivor,
                                         std::vector<std::int64_t>& face_to,
                                         const std::vector<std::uint8_t>& may_refill, const QualityGates& gates,
                                         std::size_t max_cells, std::size_t& tets_begin) {
  CavityFill result;
  tets_begin = mesh.cell_count();
  const std::size_t nb = before.cell_count();
  std::vector<std::int64_t> now(nb, -1);  // BEFORE's cell -> MESH's
  for (std::size_t c = 0; c < survivor.size(); ++c)
    if (survivor[c] >= 0) now[std::size_t(survivor[c])] = std::int64_t(c);
  if (std::find(now.begin(), now.end(), -1) == now.end()) return result;

  // BEFORE's nodes in MESH, through the faces both have (a face turned to
  // face out of the cell kept has its nodes the other way round).
  std::vector<std::int64_t> node_now(before.nodes.size(), -1);
  for (std::size_t f = 0; f < before.face_count(); ++f) {
    const std::int64_t g = face_to[f];
    if (g < 0) continue;
    const std::uint64_t b = before.face_offsets[f], n = before.face_offsets[f + 1] - b, m = mesh.face_offsets[std::size_t(g)];
    const bool turned = mesh.face_owner[std::size_t(g)] != now[std::size_t(before.face_owner[f])];
    for (std::uint64_t i = 0; i < n; ++i)
      node_now[before.face_nodes[b + i]] = mesh.face_nodes[m + (turned ? n - 1 - i : i)];
  }
  std::int32_t interior_zone = -1;
  for (std::size_t g = 0; g < mesh.face_count() && interior_zone < 0; ++g)
    if (mesh.face_neighbour[g] >= 0) interior_zone = mesh.face_zone[g];
  if (interior_zone < 0)
    for (const MeshZone& z : mesh.zones)
      if (z.kind == ZoneKind::Interior && interior_zone < 0) interior_zone = z.id;
  if (interior_zone < 0) return result;

  // The cavities: cells taken out, joined through faces, in cell order.
  const CellFaces cf = cell_faces(before);
  std::vector<std::uint8_t> seen(nb, 0);
  std::vector<Plan> plans;
  std::vector<ClosedSurface> surfaces;  // per plan, its surface for TetGen
  for (std::size_t start = 0; start < nb; ++start) {
    if (now[start] >= 0 || seen[start]) continue;
    Plan plan;
    seen[start] = 1;
    plan.cells.push_back(start);
    for (std::size_t i = 0; i < plan.cells.size(); ++i)
      for (const std::uint32_t f : cf.of(plan.cells[i])) {
        const std::int64_t o = before.face_neighbour[f] < 0 ? -1 : std::int64_t(across(before, f, plan.cells[i]));
        if (o >= 0 && now[std::size_t(o)] < 0 && !seen[std::size_t(o)]) seen[std::size_t(o)] = 1, plan.cells.push_back(std::size_t(o));
      }
    ++result.cavities;
    bool refillable = true;
    for (const std::size_t c : plan.cells) refillable = refillable && (may_refill.empty() || may_refill[c]);
    if (!refillable) {
      ++result.not_refillable;
      continue;
    }
    if (plan.cells.size() > max_cells) {
      ++result.too_large;
      continue;
    }
    plan.cell_zone = before.cell_zone[plan.cells[0]];
    // Its surface: every face of its cells with a kept cell or nothing beyond.
    std::map<std::int64_t, std::uint32_t> local;  // MESH node, or -1 - BEFORE node -> point
    std::vector<Vec> points;
    const auto point = [&](std::int64_t id, const Vec& x) {
      const auto [it, fresh] = local.try_emplace(id, std::uint32_t(points.size()));
      if (fresh) points.push_back(x), plan.point_node.push_back(id);
      return it->second;
    };
    bool sound = true;
    for (const std::size_t c : plan.cells)
      for (const std::uint32_t f : cf.of(c)) {
        std::vector<std::uint32_t> loop;
        std::int64_t source;
        bool inward = false;
        if (before.face_neighbour[f] < 0) {
          // The wall it stood on (or a side of the domain): facing out already.
          for (std::uint64_t k = before.face_offsets[f]; k < before.face_offsets[f + 1]; ++k) {
            const std::uint32_t v = before.face_nodes[k];
            loop.push_back(point(node_now[v] >= 0 ? node_now[v] : -1 - std::int64_t(v), before.nodes[v]));
          }
          source = -1 - std::int64_t(f);
        } else {
          const std::size_t o = across(before, f, c);
          if (now[o] < 0) continue;  // inside the cavity
          const std::int64_t g = face_to[f];
          if (g < 0 || mesh.face_neighbour[std::size_t(g)] >= 0 || mesh.face_owner[std::size_t(g)] != now[o]) {
            sound = false;
            continue;
          }
          // Facing out of the cell beside, into the cavity.
          for (std::uint64_t k = mesh.face_offsets[std::size_t(g)]; k < mesh.face_offsets[std::size_t(g) + 1]; ++k) {
            const std::uint32_t v = mesh.face_nodes[k];
            loop.push_back(point(v, mesh.nodes[v]));
          }
          source = g, inward = true;
          plan.kept_faces.push_back(std::uint64_t(g));
          plan.kept_cells.push_back(std::uint32_t(now[o]));
        }
        for (std::array<std::uint32_t, 3> t : split_polygon(loop, points)) {
          if (inward) std::swap(t[1], t[2]);
          plan.triangles.push_back(t), plan.triangle_face.push_back(source);
        }
      }
    // Not joined to the mesh (a part dropped whole: filled, it would be cut
    // off again), or a face beside that MESH does not have as a boundary
    // face of that cell (not what fill_outside_cells() leaves): left alone.
    if (!sound || plan.kept_faces.empty()) {
      ++result.not_joined;
      continue;
    }
    // A surface that crosses itself (triangles that share no node meet:
    // mostly the walls of cells taken out for crossing walls) TetGen cannot
    // fill, and on some it aborts, which costs a new child process each time.
    {
      std::vector<std::uint64_t> offsets{0}, all;
      std::vector<std::uint32_t> corners;
      for (const auto& t : plan.triangles) {
        corners.insert(corners.end(), t.begin(), t.end());
        offsets.push_back(corners.size());
        all.push_back(all.size());
      }
      if (!crossing_polygons(PolygonSet{offsets.data(), corners.data(), points.data()}, all).empty()) {
        ++result.surface_crossing;
        continue;
      }
    }
    surfaces.push_back(ClosedSurface{std::move(points), plan.triangles});
    plans.push_back(std::move(plan));
  }
  // TetGen on all of them at once; those it fails keep their room empty.
  {
    std::vector<std::optional<Tetrahedra>> tets = tetrahedralise_closed_surfaces(surfaces);
    std::size_t kept = 0;
    for (std::size_t i = 0; i < plans.size(); ++i) {
      if (!tets[i]) {
        ++result.tetgen_failed;
        continue;
      }
      plans[i].tets = std::move(*tets[i]);
      if (kept != i) plans[kept] = std::move(plans[i]);
      ++kept;
    }
    plans.resize(kept);
  }
  std::vector<Plan*> accepted;
  for (Plan& p : plans) accepted.push_back(&p);
  // Judged together; those with a cell outside the gates or a wall that
  // crosses another go, and the rest is judged again (a cell beside two
  // cavities sees both).
  while (!accepted.empty()) {
    Assembly a = assemble(before, mesh, survivor, face_to, accepted, interior_zone);
    // The cells whose verdict may have changed: the tetrahedra, the cells
    // beside them (their split faces move their centres), and the cells
    // beside those (judged through those centres).
    const CellFaces now_faces = cell_faces(a.mesh);
    std::vector<std::size_t> changed;
    for (const Plan* p : accepted) {
      for (std::size_t t = 0; t < p->tets.tets.size(); ++t) changed.push_back(p->first_tet + t);
      for (const std::uint32_t c : p->kept_cells) {
        changed.push_back(c);
        for (const std::uint32_t f : now_faces.of(c))
          if (a.mesh.face_neighbour[f] >= 0) changed.push_back(across(a.mesh, f, c));
      }
    }
    std::sort(changed.begin(), changed.end());
    changed.erase(std::unique(changed.begin(), changed.end()), changed.end());
    const std::vector<std::uint8_t> verdict = cells_outside_gates_among(a.mesh, now_faces, changed, gates);
    std::vector<std::uint8_t> outside(a.mesh.cell_count(), 0);
    for (std::size_t i = 0; i < changed.size(); ++i) outside[changed[i]] = verdict[i];
    std::vector<std::uint64_t> boundary, new_walls;
    for (const Plan* p : accepted) new_walls.insert(new_walls.end(), p->wall_faces.begin(), p->wall_faces.end());
    std::sort(new_walls.begin(), new_walls.end());
    // The boundary faces that may cross them: those whose box meets a new
    // wall's (a box per cavity would do as well; the new walls are few).
    {
      Vec lo{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
             std::numeric_limits<double>::infinity()};
      Vec hi{-lo[0], -lo[1], -lo[2]};
      for (const std::uint64_t g : new_walls)
        for (std::uint64_t k = a.mesh.face_offsets[g]; k < a.mesh.face_offsets[g + 1]; ++k)
          for (int d = 0; d < 3; ++d)
            lo[std::size_t(d)] = std::min(lo[std::size_t(d)], a.mesh.nodes[a.mesh.face_nodes[k]][std::size_t(d)]),
            hi[std::size_t(d)] = std::max(hi[std::size_t(d)], a.mesh.nodes[a.mesh.face_nodes[k]][std::size_t(d)]);
      for (std::size_t g = 0; g < a.mesh.face_count(); ++g) {
        if (a.mesh.face_neighbour[g] >= 0) continue;
        bool meets = true;
        for (int d = 0; d < 3 && meets; ++d) {
          double flo = std::numeric_limits<double>::infinity(), fhi = -flo;
          for (std::uint64_t k = a.mesh.face_offsets[g]; k < a.mesh.face_offsets[g + 1]; ++k)
            flo = std::min(flo, a.mesh.nodes[a.mesh.face_nodes[k]][std::size_t(d)]),
            fhi = std::max(fhi, a.mesh.nodes[a.mesh.face_nodes[k]][std::size_t(d)]);
          meets = fhi >= lo[std::size_t(d)] && flo <= hi[std::size_t(d)];
        }
        if (meets) boundary.push_back(g);
      }
    }
    std::vector<std::uint8_t> crossing(a.mesh.face_count(), 0);
    if (!new_walls.empty()) {
      const PolygonSet set{a.mesh.face_offsets.data(), a.mesh.face_nodes.data(), a.mesh.nodes.data()};
      for (const auto& [p, q] : crossing_polygons(set, boundary, &new_walls)) crossing[p] = crossing[q] = 1;
    }
    std::vector<Plan*> passing;
    for (Plan* p : accepted) {
      bool bad = false;
      for (std::size_t t = 0; t < p->tets.tets.size(); ++t) bad = bad || outside[p->first_tet + t];
      // The cells beside too, and theirs: a cell that was outside already
      // counts against it as well (the cavity stays empty, as it was).
      for (const std::uint32_t c : p->kept_cells) {
        bad = bad || outside[c];
        for (const std::uint32_t f : now_faces.of(c))
          if (a.mesh.face_neighbour[f] >= 0) bad = bad || outside[across(a.mesh, f, c)];
      }
      const bool crosses = std::any_of(p->wall_faces.begin(), p->wall_faces.end(), [&](std::uint64_t g) { return crossing[g] != 0; });
      if (bad) ++result.outside_gates;
      else if (crosses) ++result.walls_crossing;
      else passing.push_back(p);
    }
    if (passing.size() == accepted.size()) {
      mesh = std::move(a.mesh), survivor = std::move(a.survivor), face_to = std::move(a.face_to);
      break;
    }
    accepted = std::move(passing);
  }
  for (const Plan* p : accepted) ++result.filled, result.cells += p->cells.size(), result.tets += p->tets.tets.size();
  return result;
}

}  // namespace lm
