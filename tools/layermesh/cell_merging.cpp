// cell_merging.cpp — see cell_merging.hpp.
#include "tools/layermesh/cell_merging.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include "libcommon/log.hpp"
#include "tools/meshcheck/metrics.hpp"
#include "tools/meshcheck/self_intersection.hpp"

namespace lm {
namespace {

FaceList list(const std::vector<std::uint32_t>& faces) { return {faces.data(), faces.size()}; }

// MESH without the cells and faces flagged dead and the nodes no live face
// uses; per-cell and per-node arrays and fields follow. SURVIVOR: new cell -> old.
void compact(Mesh& mesh, const std::vector<std::uint8_t>& cell_alive, const std::vector<std::uint8_t>& face_alive,
             std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to) {
  const std::size_t nc = mesh.cell_count(), nf = mesh.face_count(), nn = mesh.nodes.size();
  std::vector<std::int64_t> cell_to(nc, -1);
  survivor.clear();
  for (std::size_t c = 0; c < nc; ++c)
    if (cell_alive[c]) cell_to[c] = std::int64_t(survivor.size()), survivor.push_back(std::int64_t(c));
  std::vector<std::int64_t> node_to(nn, -1);
  for (std::size_t f = 0; f < nf; ++f)
    if (face_alive[f])
      for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k) node_to[mesh.face_nodes[k]] = 0;
  std::vector<std::size_t> node_from;
  for (std::size_t v = 0; v < nn; ++v)
    if (node_to[v] == 0) node_to[v] = std::int64_t(node_from.size()), node_from.push_back(v);

  // Every array sized first and filled in place: this runs once per round
  // of taking cells out, on the whole mesh.
  Mesh out;
  face_to.assign(nf, -1);
  std::size_t live_faces = 0, live_face_nodes = 0;
  for (std::size_t f = 0; f < nf; ++f)
    if (face_alive[f]) face_to[f] = std::int64_t(live_faces++), live_face_nodes += mesh.face_offsets[f + 1] - mesh.face_offsets[f];
  out.nodes.resize(node_from.size());
  for (std::size_t i = 0; i < node_from.size(); ++i) out.nodes[i] = mesh.nodes[node_from[i]];
  out.face_offsets.resize(live_faces + 1);
  out.face_nodes.resize(live_face_nodes);
  out.face_owner.resize(live_faces);
  out.face_neighbour.resize(live_faces);
  out.face_zone.resize(live_faces);
  std::uint64_t at = 0;
  out.face_offsets[0] = 0;
  for (std::size_t f = 0; f < nf; ++f) {
    if (!face_alive[f]) continue;
    const std::size_t g = std::size_t(face_to[f]);
    for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
      out.face_nodes[at++] = std::uint32_t(node_to[mesh.face_nodes[k]]);
    out.face_offsets[g + 1] = at;
    out.face_owner[g] = cell_to[std::size_t(mesh.face_owner[f])];
    out.face_neighbour[g] = mesh.face_neighbour[f] < 0 ? -1 : cell_to[std::size_t(mesh.face_neighbour[f])];
    out.face_zone[g] = mesh.face_zone[f];
  }
  const std::size_t kept_cells = survivor.size();
  out.cell_type.resize(kept_cells);
  out.cell_key.resize(kept_cells);
  out.cell_zone.resize(kept_cells);
  for (std::size_t c = 0; c < kept_cells; ++c) {
    const std::size_t from = std::size_t(survivor[c]);
    out.cell_type[c] = mesh.cell_type[from];
    out.cell_key[c] = mesh.cell_key[from];
    out.cell_zone[c] = mesh.cell_zone[from];
  }
  for (MeshField& field : mesh.fields) {
    MeshField kept;
    kept.name = field.name;
    kept.location = field.location;
    kept.components = field.components;
    const std::size_t k = std::size_t(field.components);
    const bool on_cells = field.location == FieldLocation::Cell;
    const std::size_t entities = on_cells ? kept_cells : node_from.size();
    kept.values.resize(entities * k);
    for (std::size_t e = 0; e < entities; ++e) {
      const std::size_t from = on_cells ? std::size_t(survivor[e]) : node_from[e];
      std::copy_n(field.values.begin() + std::ptrdiff_t(from * k), k, kept.values.begin() + std::ptrdiff_t(e * k));
    }
    out.fields.push_back(std::move(kept));
  }
  out.zones = std::move(mesh.zones);
  out.provenance = std::move(mesh.provenance);
  mesh = std::move(out);
}

// A mesh's geometry and its cells' verdict against the gates
// (cells_outside_gates()), kept from round to round of taking cells out:
// only the cells beside those that went are judged again, since nothing else
// changed (no node moves, and compact() keeps the order of faces and cells).
struct Judged {
  FaceGeometry fg;
  CellFaces cf;
  CellGeometry cg;
  std::vector<std::uint8_t> bad;
};

Judged judge_all(const Mesh& mesh, const QualityGates& gates) {
  Judged j;
  j.fg = face_geometry(mesh);
  j.cf = cell_faces(mesh);
  j.cg = cell_geometry(mesh, j.fg, j.cf);
  j.bad = cells_outside_gates(mesh, j.fg, j.cg, j.cf, gates);
  return j;
}

// J carried over compact(): SURVIVOR and FACE_TO its maps, NEW_WALLS the faces
// (numbered before) made boundary faces, turned or not, and GAINED the cells
// (numbered before) that gained them. Their faces' and cells' geometry is
// computed again as the whole-mesh functions compute it, and those cells and
// their face neighbours are judged again: the same verdict as judge_all() on
// the compacted mesh.
void carry_over(Judged& j, const Mesh& mesh, const std::vector<std::int64_t>& survivor,
                const std::vector<std::int64_t>& face_to, const std::vector<std::uint64_t>& new_walls,
                const std::vector<std::size_t>& gained, const QualityGates& gates) {
  FaceGeometry fg;
  fg.centre.resize(mesh.face_count()), fg.area.resize(mesh.face_count());
  for (std::size_t f = 0; f < face_to.size(); ++f)
    if (face_to[f] >= 0) {
      fg.centre[std::size_t(face_to[f])] = j.fg.centre[f];
      fg.area[std::size_t(face_to[f])] = j.fg.area[f];
    }
  for (const std::uint64_t f : new_walls) update_face_geometry(mesh, std::size_t(face_to[f]), fg);
  CellGeometry cg;
  cg.centre.resize(mesh.cell_count()), cg.volume.resize(mesh.cell_count());
  std::vector<std::uint8_t> bad(mesh.cell_count());
  std::vector<std::int64_t> cell_to(j.bad.size(), -1);
  for (std::size_t c = 0; c < survivor.size(); ++c) {
    const std::size_t old = std::size_t(survivor[c]);
    cg.centre[c] = j.cg.centre[old], cg.volume[c] = j.cg.volume[old], bad[c] = j.bad[old];
    cell_to[old] = std::int64_t(c);
  }
  j.cf = cell_faces(mesh);
  std::vector<std::size_t> again;
  for (const std::size_t old : gained) {
    const std::size_t c = std::size_t(cell_to[old]);
    update_cell_geometry(mesh, fg, c, j.cf.of(c), cg);
    again.push_back(c);
    for (const std::size_t f : j.cf.of(c))
      if (mesh.face_neighbour[f] >= 0) again.push_back(across(mesh, f, c));
  }
  for (const std::size_t c : again) bad[c] = cell_standing(mesh, fg, cg, c, j.cf.of(c), gates).outside > 0;
  j.fg = std::move(fg), j.cg = std::move(cg), j.bad = std::move(bad);
}

}  // namespace

namespace {

// The parts of MESH: connected components over internal faces, numbered in
// the order of their first cell. PART_SIZE gets each part's cell count. With
// MEMBER (not null), only cells with MEMBER[c] != 0 belong to parts and join
// through faces between them; the others get part -1.
std::vector<std::int64_t> mesh_parts(const Mesh& mesh, const CellFaces& cf, std::vector<std::size_t>& part_size,
                                     const std::vector<std::uint8_t>* member = nullptr) {
  const std::size_t nc = mesh.cell_count();
  const auto belongs = [&](std::size_t c) { return member == nullptr || (*member)[c] != 0; };
  std::vector<std::int64_t> part(nc, -1);
  std::vector<std::size_t> stack;
  part_size.clear();
  for (std::size_t start = 0; start < nc; ++start) {
    if (part[start] >= 0 || !belongs(start)) continue;
    const std::int64_t id = std::int64_t(part_size.size());
    part_size.push_back(0);
    part[start] = id;
    stack.assign(1, start);
    while (!stack.empty()) {
      const std::size_t c = stack.back();
      stack.pop_back();
      ++part_size.back();
      for (std::size_t f : cf.of(c)) {
        if (mesh.face_neighbour[f] < 0) continue;
        const std::size_t n = across(mesh, f, c);
        if (part[n] < 0 && belongs(n)) part[n] = id, stack.push_back(n);
      }
    }
  }
  return part;
}

// Drops the cells of the parts with DROP[part] != 0, whole: their faces go
// with them (a part's faces all belong to its own cells).
DroppedParts drop_parts_marked(Mesh& mesh, const std::vector<std::int64_t>& part,
                               const std::vector<std::size_t>& part_size, const std::vector<std::uint8_t>& drop,
                               std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to) {
  DroppedParts dropped;
  for (std::size_t p = 0; p < part_size.size(); ++p)
    if (drop[p]) ++dropped.parts, dropped.cells += part_size[p];
  if (dropped.parts == 0) return dropped;
  std::vector<std::uint8_t> cell_alive(mesh.cell_count(), 1), face_alive(mesh.face_count(), 1);
  for (std::size_t c = 0; c < cell_alive.size(); ++c) cell_alive[c] = !drop[std::size_t(part[c])];
  for (std::size_t f = 0; f < face_alive.size(); ++f) {
    face_alive[f] = cell_alive[std::size_t(mesh.face_owner[f])];
    if (!face_alive[f] && mesh.face_neighbour[f] < 0) ++dropped.boundary_faces_by_zone[mesh.face_zone[f]];
  }
  compact(mesh, cell_alive, face_alive, survivor, face_to);
  return dropped;
}

}  // namespace

DroppedParts drop_sealed_parts(Mesh& mesh, const std::vector<std::uint8_t>& body_zone,
                               std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to) {
  survivor.clear();
  face_to.clear();
  const CellFaces cf = cell_faces(mesh);
  std::vector<std::size_t> part_size;
  const std::vector<std::int64_t> part = mesh_parts(mesh, cf, part_size);
  if (part_size.size() <= 1) return {};
  std::vector<std::uint8_t> open(part_size.size(), 0);
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    const std::int32_t z = mesh.face_zone[f];
    const bool on_body = z >= 0 && std::size_t(z) < body_zone.size() && body_zone[std::size_t(z)];
    if (mesh.face_neighbour[f] < 0 && !on_body) open[std::size_t(part[std::size_t(mesh.face_owner[f])])] = 1;
  }
  if (std::none_of(open.begin(), open.end(), [](std::uint8_t x) { return x != 0; })) return {};
  std::vector<std::uint8_t> drop(part_size.size());
  for (std::size_t p = 0; p < drop.size(); ++p) drop[p] = !open[p];
  return drop_parts_marked(mesh, part, part_size, drop, survivor, face_to);
}

DroppedParts drop_detached_parts(Mesh& mesh, const std::vector<std::uint8_t>& may_drop,
                                         const QualityGates& gates, std::vector<std::int64_t>& survivor,
                                         std::vector<std::int64_t>& face_to) {
  const std::size_t nc = mesh.cell_count(), nf = mesh.face_count();
  const CellFaces cf = cell_faces(mesh);
  std::vector<std::size_t> part_size;
  const std::vector<std::int64_t> part = mesh_parts(mesh, cf, part_size);
  DroppedParts dropped;
  survivor.clear();
  face_to.clear();
  if (part_size.size() <= 1) return dropped;
  // The largest part stays whatever it holds (the first of equals).
  const std::int64_t main_part = std::int64_t(std::max_element(part_size.begin(), part_size.end()) - part_size.begin());
  std::vector<std::uint8_t> failing_part(part_size.size(), 0), kept_part(part_size.size(), 0);
  // A part with no boundary face at all is a closed bubble (its wall faces
  // collapsed): it goes whatever MAY_DROP says.
  std::vector<std::uint8_t> bounded(part_size.size(), 0);
  for (std::size_t f = 0; f < nf; ++f)
    if (mesh.face_neighbour[f] < 0) bounded[std::size_t(part[std::size_t(mesh.face_owner[f])])] = 1;
  for (std::size_t c = 0; c < nc; ++c)
    if (!may_drop[c] && bounded[std::size_t(part[c])] && part_size[std::size_t(part[c])] > kSpeckCells)
      kept_part[std::size_t(part[c])] = 1;
  // Only the cells of the parts that may go are judged, on their own
  // geometry, not the whole mesh's for parts of a few cells (in the demo,
  // 3.4M faces: the filling's last step, which calls this, 0.92-0.97 ->
  // 0.68-0.77 s).
  std::vector<std::size_t> judged;
  for (std::size_t c = 0; c < nc; ++c)
    if (part[c] != main_part && !kept_part[std::size_t(part[c])]) judged.push_back(c);
  const std::vector<std::uint8_t> outside = cells_outside_gates_among(mesh, cf, judged, gates);
  for (std::size_t i = 0; i < judged.size(); ++i)
    if (outside[i]) failing_part[std::size_t(part[judged[i]])] = 1;
  // A speck goes even when it passes: a few cells sealed off from the rest
  // carry no flow, and make a solver's system singular there.
  for (std::size_t p = 0; p < part_size.size(); ++p)
    if (std::int64_t(p) != main_part && part_size[p] <= kSpeckCells) failing_part[p] = 1;
  return drop_parts_marked(mesh, part, part_size, failing_part, survivor, face_to);
}

std::uint64_t reconnect_kept_cells(const Mesh& mesh, std::vector<std::uint8_t>& removed,
                                   const std::vector<std::uint8_t>& may_return, int max_length) {
  const std::size_t nc = mesh.cell_count();
  const CellFaces cf = cell_faces(mesh);
  constexpr std::uint32_t kFar = std::numeric_limits<std::uint32_t>::max();
  std::uint64_t returned = 0;
  // Steps, from the cells of the parts FROM selects, through cells that may
  // return, to each cell that may (1: beside such a part).
  const auto steps_from = [&](const std::vector<std::int64_t>& part, const auto& from) {
    std::vector<std::uint32_t> steps(nc, kFar);
    std::vector<std::size_t> wave, next;
    for (std::size_t c = 0; c < nc; ++c)
      if (part[c] >= 0 && from(part[c])) steps[c] = 0, wave.push_back(c);
    for (std::uint32_t length = 1; !wave.empty() && length <= std::uint32_t(max_length); ++length) {
      next.clear();
      for (std::size_t c : wave)
        for (std::size_t f : cf.of(c)) {
          if (mesh.face_neighbour[f] < 0) continue;
          const std::size_t n = across(mesh, f, c);
          if (steps[n] == kFar && removed[n] && may_return[n]) steps[n] = length, next.push_back(n);
        }
      wave.swap(next);
    }
    return steps;
  };
  // Each round joins the parts nearest the largest one, by every shortest
  // way at once (a cell lies on one when its steps from both sides add up to
  // the shortest length), until one part is left or no way is short enough.
  for (;;) {
    std::vector<std::uint8_t> kept(nc);
    for (std::size_t c = 0; c < nc; ++c) kept[c] = removed[c] ? 0 : 1;
    std::vector<std::size_t> part_size;
    const std::vector<std::int64_t> part = mesh_parts(mesh, cf, part_size, &kept);
    if (part_size.size() <= 1) break;
    const std::int64_t main_part = std::int64_t(std::max_element(part_size.begin(), part_size.end()) - part_size.begin());
    // A speck cut off goes later whatever it holds: joining it back would
    // only leave a bump on the wall.
    const auto joinable = [&](std::int64_t p) { return p != main_part && part_size[std::size_t(p)] > kSpeckCells; };
    if (std::none_of(part.begin(), part.end(), [&](std::int64_t p) { return p >= 0 && joinable(p); })) break;
    const std::vector<std::uint32_t> to_main = steps_from(part, [&](std::int64_t p) { return p == main_part; });
    const std::vector<std::uint32_t> to_rest = steps_from(part, joinable);
    // Per removed cell, the steps of the shortest way through it (none: the
    // maximum); a way of L cells has steps adding up to L + 1 on each of them.
    constexpr std::uint64_t kNoWay = std::numeric_limits<std::uint64_t>::max();
    const auto way_through = [&](std::size_t c) {
      return removed[c] && to_main[c] != kFar && to_rest[c] != kFar ? std::uint64_t(to_main[c]) + to_rest[c] : kNoWay;
    };
    std::uint64_t shortest = kNoWay;
    for (std::size_t c = 0; c < nc; ++c) shortest = std::min(shortest, way_through(c));
    if (shortest > std::uint64_t(max_length) + 1) break;
    for (std::size_t c = 0; c < nc; ++c)
      if (way_through(c) == shortest) removed[c] = 0, ++returned;
  }
  return returned;
}

FilledCells fill_outside_cells(Mesh& mesh, std::vector<std::uint8_t> thin, std::vector<std::uint8_t> fillable,
                               std::vector<std::int32_t> zone_of_cell,
                               const QualityGates& gates, int max_rounds, std::uint64_t max_cells,
                               std::vector<std::int64_t>& survivor, std::vector<std::int64_t>& face_to,
                               std::vector<std::uint64_t>& filled_per_zone,
                               std::vector<std::uint8_t> in_solid, bool crossing_walls) {
  FilledCells filled;
  in_solid.resize(mesh.cell_count(), 0);
  for (std::size_t c = 0; c < in_solid.size(); ++c)
    if (in_solid[c]) fillable[c] = 1;
  // The maps of the whole sequence: input cell of each current cell, current
  // face of each input face.
  std::vector<std::int64_t> origin(mesh.cell_count()), face_now(mesh.face_count());
  for (std::size_t c = 0; c < origin.size(); ++c) origin[c] = std::int64_t(c);
  for (std::size_t f = 0; f < face_now.size(); ++f) face_now[f] = std::int64_t(f);
  const auto compose = [&](const std::vector<std::int64_t>& round_survivor, const std::vector<std::int64_t>& round_face_to) {
    std::vector<std::int64_t> o;
    std::vector<std::int32_t> z;
    std::vector<std::uint8_t> fl, th, so;
    for (std::int64_t c : round_survivor) {
      o.push_back(origin[std::size_t(c)]);
      fl.push_back(fillable[std::size_t(c)]);
      th.push_back(thin[std::size_t(c)]);
      so.push_back(in_solid[std::size_t(c)]);
      z.push_back(zone_of_cell[std::size_t(c)]);
    }
    origin = std::move(o), fillable = std::move(fl), thin = std::move(th), in_solid = std::move(so);
    zone_of_cell = std::move(z);
    for (std::int64_t& f : face_now)
      if (f >= 0) f = round_face_to[std::size_t(f)];
  };
  std::vector<std::int64_t> round_survivor, round_face_to;
  const auto drop_parts = [&] {
    const DroppedParts parts = drop_detached_parts(mesh, thin, gates, round_survivor, round_face_to);
    if (parts.parts > 0) compose(round_survivor, round_face_to);
    filled.parts += parts.parts, filled.part_cells += parts.cells;
  };
  // Parts already cut off (films in slots) go whole first, as they would
  // without this step; the cells taken out below may cut off more.
  drop_parts();
  // What the rounds start from, kept (once a round takes a cell out) to go
  // back to when they go over the budget.
  struct Start {
    Mesh mesh;
    std::vector<std::int64_t> origin, face_now;
    std::vector<std::uint8_t> fillable, thin, in_solid;
    std::vector<std::int32_t> zone_of_cell;
  };
  std::optional<Start> start;
  std::vector<std::uint64_t> watched;  // with CROSSING_WALLS: faces to search around in the next round
  std::optional<Judged> judged;
  for (; filled.rounds < max_rounds; ++filled.rounds) {
    if (!judged) judged = judge_all(mesh, gates);
    const std::vector<std::uint8_t>& bad = judged->bad;
    const std::size_t nc = mesh.cell_count(), nf = mesh.face_count();
    std::vector<std::uint8_t> crossing(nc, 0);
    std::vector<std::uint64_t> crossing_face(nc, 0);  // the wall face that crosses, for the report's place
    std::vector<std::pair<std::uint64_t, std::uint64_t>> crossing_pairs;
    if (crossing_walls) {
      // The whole boundary once; then only the faces a round made boundary
      // and those of the pairs left, as the others have not moved.
      std::vector<std::uint64_t> boundary;
      for (std::size_t f = 0; f < nf; ++f)
        if (mesh.face_neighbour[f] < 0) boundary.push_back(f);
      const PolygonSet set{mesh.face_offsets.data(), mesh.face_nodes.data(), mesh.nodes.data()};
      std::sort(watched.begin(), watched.end());
      watched.erase(std::unique(watched.begin(), watched.end()), watched.end());
      if (filled.rounds == 0)
        crossing_pairs = crossing_polygons(set, boundary);
      else if (!watched.empty())
        crossing_pairs = crossing_polygons(set, boundary, &watched);
      // One cell of each pair goes, the one of the smaller wall face (a
      // sliver's) where both may: the other's going is what the next round
      // sees, if the walls still cross.
      const auto area = [&](std::uint64_t f) {
        const std::array<double, 3>& v = judged->fg.area[f];
        return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      };
      for (const auto& [a, b] : crossing_pairs) {
        const std::size_t ca = std::size_t(mesh.face_owner[a]), cb = std::size_t(mesh.face_owner[b]);
        const bool first = fillable[ca] && fillable[cb] ? area(a) <= area(b) : bool(fillable[ca]);
        const std::size_t c = first ? ca : cb;
        if (!crossing[c]) crossing[c] = 1, crossing_face[c] = first ? a : b;
      }
    }
    watched.clear();
    std::vector<std::uint8_t> cell_alive(nc, 1), face_alive(nf, 1);
    std::uint64_t taken = 0;
    for (std::size_t c = 0; c < nc; ++c)
      if ((bad[c] || in_solid[c] || crossing[c]) && fillable[c]) {
        cell_alive[c] = 0, ++taken;
        filled.in_solid += in_solid[c];
        if (!bad[c] && !in_solid[c]) {
          if (filled.crossing++ == 0) {
            const std::uint64_t f = crossing_face[c], b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
            for (std::uint64_t k = b; k < e; ++k)
              for (int i = 0; i < 3; ++i) filled.first_crossing_at[i] += mesh.nodes[mesh.face_nodes[k]][i] / double(e - b);
          }
        }
        const std::size_t z = std::size_t(std::max(zone_of_cell[c], 0));
        if (z >= filled_per_zone.size()) filled_per_zone.resize(z + 1, 0);
        ++filled_per_zone[z];
      }
    log::debug("filling, round " + std::to_string(filled.rounds + 1) + ": " + std::to_string(taken) +
               " cells taken out" + (crossing_walls ? ", walls crossing at " + std::to_string(crossing_pairs.size()) + " pairs" : ""));
    if (taken == 0) break;
    if (!start) start = Start{mesh, origin, face_now, fillable, thin, in_solid, zone_of_cell};
    filled.cells += taken;
    std::vector<std::uint64_t> new_walls;
    std::vector<std::size_t> gained;
    for (std::size_t f = 0; f < nf; ++f) {
      const std::size_t a = std::size_t(mesh.face_owner[f]);
      const std::int64_t b = mesh.face_neighbour[f];
      const bool owner_kept = cell_alive[a], neighbour_kept = b >= 0 && cell_alive[std::size_t(b)];
      if (!owner_kept && !neighbour_kept) {
        face_alive[f] = 0;
      } else if (b >= 0 && owner_kept != neighbour_kept) {
        // The kept cell owns the new boundary face, whose nodes run so that
        // its normal points out of it (owner to neighbour, as every face).
        if (!owner_kept) {
          mesh.face_owner[f] = b;
          std::reverse(mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f]),
                       mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f + 1]));
        }
        const std::size_t kept = owner_kept ? a : std::size_t(b), gone = owner_kept ? std::size_t(b) : a;
        mesh.face_zone[f] = zone_of_cell[gone];
        mesh.face_neighbour[f] = -1;
        new_walls.push_back(f), gained.push_back(kept);
        if (crossing_walls) watched.push_back(f);
        // The kept cell is now at the wall, so it may go in a later round
        // too (its new boundary face can be the one that fails), with the
        // zone of the wall it gained.
        if (!fillable[kept]) fillable[kept] = 1, zone_of_cell[kept] = zone_of_cell[gone];
      }
    }
    for (const auto& [a, b] : crossing_pairs) watched.push_back(a), watched.push_back(b);
    compact(mesh, cell_alive, face_alive, round_survivor, round_face_to);
    carry_over(*judged, mesh, round_survivor, round_face_to, new_walls, gained, gates);
    compose(round_survivor, round_face_to);
    std::size_t kept = 0;
    for (const std::uint64_t f : watched)
      if (round_face_to[f] >= 0) watched[kept++] = std::uint64_t(round_face_to[f]);
    watched.resize(kept);
  }
  if (filled.cells > max_cells) {
    // Not a few cells where a slot tapers out, but a mesh the gates do not
    // suit (a quality floor no cell keeps): it stays as it was.
    mesh = std::move(start->mesh), origin = std::move(start->origin), face_now = std::move(start->face_now);
    fillable = std::move(start->fillable), thin = std::move(start->thin), in_solid = std::move(start->in_solid);
    zone_of_cell = std::move(start->zone_of_cell);
    filled.gave_up_after = filled.cells, filled.cells = 0, filled.rounds = 0, filled.in_solid = 0, filled.crossing = 0;
    filled.first_crossing_at = {0, 0, 0};
    filled_per_zone.clear();
  }
  // Cells taken out may have cut a part off from the rest.
  const bool rolled_back = filled.gave_up_after > 0;
  const std::uint64_t parts_before = filled.parts;
  drop_parts();
  // The rounds' verdict is the mesh's own unless it went back or lost parts.
  if (judged && !rolled_back && filled.parts == parts_before) {
    for (std::uint8_t b : judged->bad) filled.outside_after += b;
  } else {
    for (std::uint8_t b : cells_outside_gates(mesh, gates)) filled.outside_after += b;
  }
  survivor = std::move(origin);
  face_to = std::move(face_now);
  return filled;
}

CellMerging merge_outside_cells(Mesh& mesh, const std::vector<std::uint8_t>& may_merge, const QualityGates& gates,
                                int max_rounds, std::vector<std::int64_t>& survivor,
                                std::vector<std::int64_t>& face_to, const std::vector<std::uint8_t>* outside_now) {
  CellMerging result;
  const std::size_t nc = mesh.cell_count(), nf = mesh.face_count();
  const CellFaces cf = cell_faces(mesh);
  std::vector<std::vector<std::uint32_t>> faces_of(nc);
  for (std::size_t c = 0; c < nc; ++c) faces_of[c].assign(cf.of(c).begin(), cf.of(c).end());
  FaceGeometry fg = face_geometry(mesh);
  CellGeometry cg = cell_geometry(mesh, fg, cf);
  std::vector<std::uint8_t> cell_alive(nc, 1), face_alive(nf, 1), touched(nc, 0);
  std::vector<std::size_t> changed;  // cells whose verdict a merge may have changed since they were last judged
  const auto standing = [&](std::size_t c) { return cell_standing(mesh, fg, cg, c, list(faces_of[c]), gates); };
  // Merging a GROUP of live cells into its member INTO, tried and undone:
  // the standing of the group and the cells beside it before, and of the
  // merged cell and those cells after; MERGED, the merged cell's faces.
  std::vector<std::uint32_t> mark(nc, 0);
  std::uint32_t stamp = 0;
  std::vector<std::size_t> around, moved;
  std::vector<std::pair<std::int64_t, std::int64_t>> was;
  struct Trial {
    GateStanding before, after;
    std::vector<std::uint32_t> merged;
  };
  const auto trial = [&](const std::vector<std::size_t>& group, std::size_t into) {
    ++stamp;
    for (std::size_t g : group) mark[g] = stamp;
    const auto inside = [&](std::size_t f, std::size_t c) {
      return mesh.face_neighbour[f] >= 0 && mark[across(mesh, f, c)] == stamp;
    };
    around.clear();
    for (std::size_t g : group)
      for (std::size_t f : faces_of[g])
        if (mesh.face_neighbour[f] >= 0 && !inside(f, g)) around.push_back(across(mesh, f, g));
    std::sort(around.begin(), around.end());
    around.erase(std::unique(around.begin(), around.end()), around.end());
    Trial t;
    for (std::size_t g : group) t.before.add(standing(g));
    for (std::size_t y : around) t.before.add(standing(y));
    // INTO's own faces first, then the others' in group order; the faces
    // between members drop out.
    moved.clear();
    for (std::size_t f : faces_of[into])
      if (!inside(f, into)) t.merged.push_back(f);
    for (std::size_t g : group)
      if (g != into)
        for (std::size_t f : faces_of[g])
          if (!inside(f, g)) t.merged.push_back(f), moved.push_back(f);
    // A group whose every face is between members is a closed bubble (cells
    // whose wall faces collapsed, joined to nothing): merging it would leave
    // a cell without faces. It is no merge; the bubble goes as a detached part.
    if (t.merged.empty()) {
      t.after.outside = std::numeric_limits<std::uint64_t>::max();
      return t;
    }
    was.clear();
    for (std::size_t f : moved) {
      was.emplace_back(mesh.face_owner[f], mesh.face_neighbour[f]);
      if (mark[std::size_t(mesh.face_owner[f])] == stamp) mesh.face_owner[f] = std::int64_t(into);
      else mesh.face_neighbour[f] = std::int64_t(into);
    }
    const std::array<double, 3> centre = cg.centre[into];
    const double volume = cg.volume[into];
    update_cell_geometry(mesh, fg, into, list(t.merged), cg);
    t.after.add(cell_standing(mesh, fg, cg, into, list(t.merged), gates));
    for (std::size_t y : around) t.after.add(standing(y));
    for (std::size_t i = 0; i < moved.size(); ++i) mesh.face_owner[moved[i]] = was[i].first, mesh.face_neighbour[moved[i]] = was[i].second;
    cg.centre[into] = centre, cg.volume[into] = volume;
    return t;
  };
  // Makes the merge TRIAL tried of GROUP into INTO.
  const auto apply = [&](const std::vector<std::size_t>& group, std::size_t into, Trial& t) {
    ++stamp;
    for (std::size_t g : group) mark[g] = stamp;
    for (std::size_t g : group)
      for (std::size_t f : faces_of[g]) {
        if (mesh.face_neighbour[f] >= 0 && mark[across(mesh, f, g)] == stamp) {
          face_alive[f] = 0;
        } else if (g != into) {
          if (std::size_t(mesh.face_owner[f]) == g) mesh.face_owner[f] = std::int64_t(into);
          else mesh.face_neighbour[f] = std::int64_t(into);
        }
      }
    for (std::size_t g : group)
      if (g != into) faces_of[g].clear(), cell_alive[g] = 0;
    faces_of[into] = std::move(t.merged);
    mesh.cell_type[into] = CellType::Polyhedron;
    update_cell_geometry(mesh, fg, into, list(faces_of[into]), cg);
    for (std::size_t g : group) touched[g] = 1, changed.push_back(g);
    // INTO's centre moved: the cells beside it are judged on it.
    for (std::size_t f : faces_of[into])
      if (mesh.face_neighbour[f] >= 0) changed.push_back(across(mesh, f, into));
  };

  // The live cells outside the gates, in order. The first time every cell is
  // judged (cells_outside_gates(): standing()'s verdict, each face's tests
  // once; every cell is alive then), unless the caller has; after that only
  // the cells CHANGED lists (merged, or beside a merged cell), since no node
  // moves and the others' faces and neighbours' centres are as they were.
  std::vector<std::uint8_t> is_outside;
  const auto live_cells_outside = [&] {
    if (is_outside.empty()) {
      is_outside = outside_now != nullptr && outside_now->size() == nc ? *outside_now
                                                                        : cells_outside_gates(mesh, fg, cg, cf, gates);
    } else {
      std::sort(changed.begin(), changed.end());
      changed.erase(std::unique(changed.begin(), changed.end()), changed.end());
      for (std::size_t c : changed) is_outside[c] = cell_alive[c] && standing(c).outside > 0;
    }
    changed.clear();
    std::vector<std::size_t> cells;
    for (std::size_t c = 0; c < nc; ++c)
      if (is_outside[c]) cells.push_back(c);
    return cells;
  };
  for (int round = 0; round < max_rounds; ++round) {
    const std::vector<std::size_t> outside = live_cells_outside();
    if (round == 0) result.outside_before = outside.size();
    result.outside_after = outside.size();
    if (outside.empty()) break;
    ++result.rounds;
    std::fill(touched.begin(), touched.end(), 0);
    std::uint64_t merges = 0;
    // Pairs: each cell outside into its best neighbour.
    for (std::size_t c : outside) {
      if (!cell_alive[c] || touched[c] || !may_merge[c]) continue;
      std::vector<std::size_t> partners;
      for (std::size_t f : faces_of[c])
        if (mesh.face_neighbour[f] >= 0) partners.push_back(across(mesh, f, c));
      std::sort(partners.begin(), partners.end());
      partners.erase(std::unique(partners.begin(), partners.end()), partners.end());
      std::size_t best_partner = nc;
      Trial best;
      for (std::size_t n : partners) {
        if (!may_merge[n] || touched[n]) continue;
        Trial t = trial({c, n}, n);
        if (t.after.better_than(t.before) && (best_partner == nc || t.after.better_than(best.after)))
          best_partner = n, best = std::move(t);
      }
      if (best_partner == nc) continue;
      apply({c, best_partner}, best_partner, best);
      ++merges;
    }
    // Tangles: cells outside that touch each other, where no pair helps,
    // merged as one cluster (into its first cell), or with the ring of
    // cells around it, whichever stands better, if that beats leaving them.
    for (std::size_t start : outside) {
      if (!cell_alive[start] || touched[start] || !may_merge[start] || standing(start).outside == 0) continue;
      std::vector<std::size_t> cluster{start}, stack{start};
      ++stamp;
      mark[start] = stamp;
      while (!stack.empty() && cluster.size() <= 12) {
        const std::size_t c = stack.back();
        stack.pop_back();
        for (std::size_t f : faces_of[c]) {
          if (mesh.face_neighbour[f] < 0) continue;
          const std::size_t n = across(mesh, f, c);
          if (mark[n] == stamp || touched[n] || !may_merge[n] || standing(n).outside == 0) continue;
          mark[n] = stamp;
          cluster.push_back(n), stack.push_back(n);
        }
      }
      if (cluster.size() < 2 || cluster.size() > 12) continue;
      std::sort(cluster.begin(), cluster.end());
      std::vector<std::size_t> ringed = cluster;
      for (std::size_t c : cluster)
        for (std::size_t f : faces_of[c])
          if (mesh.face_neighbour[f] >= 0) {
            const std::size_t n = across(mesh, f, c);
            if (may_merge[n] && !touched[n]) ringed.push_back(n);
          }
      std::sort(ringed.begin(), ringed.end());
      ringed.erase(std::unique(ringed.begin(), ringed.end()), ringed.end());
      Trial alone = trial(cluster, cluster[0]);
      Trial with_ring = trial(ringed, ringed[0]);
      // Judged against the same cells: the ring's "before" covers more.
      const bool ring_better = with_ring.after.better_than(with_ring.before) &&
                               (!alone.after.better_than(alone.before) || with_ring.after.better_than(alone.after));
      if (ring_better) {
        apply(ringed, ringed[0], with_ring);
        merges += ringed.size() - 1;
      } else if (alone.after.better_than(alone.before)) {
        apply(cluster, cluster[0], alone);
        merges += cluster.size() - 1;
      }
    }
    result.merges += merges;
    if (merges == 0) break;
  }
  if (result.merges > 0) result.outside_after = live_cells_outside().size();
  compact(mesh, cell_alive, face_alive, survivor, face_to);
  return result;
}

std::uint64_t judge_cells_in_body(const Mesh& mesh, const CellFaces& cf, const std::vector<std::array<double, 3>>& centre,
                                  double voxel, std::size_t first, std::size_t end,
                                  const std::function<bool(const std::array<double, 3>&, double&)>& distance,
                                  std::vector<std::uint8_t>& in_body) {
  std::uint64_t spanning = 0;
  std::vector<std::uint32_t> nodes;
  for (std::size_t c = first; c < end; ++c) {
    const FaceList faces = cf.of(c);
    if (faces.count == 0) continue;
    double phi = 0;
    const bool known = distance(centre[c], phi);
    if (known && phi < -voxel) {
      in_body[c] = 1;
      continue;
    }
    // The distance changes by at most the distance moved: a way shorter than
    // the centre's distance plus a voxel cannot reach into the body.
    const double clearance = known ? phi + voxel : -std::numeric_limits<double>::infinity();
    nodes.clear();
    for (const std::size_t f : faces)
      nodes.insert(nodes.end(), mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f]),
                   mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f + 1]));
    std::sort(nodes.begin(), nodes.end());
    nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
    for (std::size_t k = 0; k < nodes.size() && !in_body[c]; ++k) {
      const std::array<double, 3>& to = mesh.nodes[nodes[k]];
      const std::array<double, 3> way{to[0] - centre[c][0], to[1] - centre[c][1], to[2] - centre[c][2]};
      const double length = std::sqrt(way[0] * way[0] + way[1] * way[1] + way[2] * way[2]);
      if (length <= clearance) continue;
      const int steps = int(std::min(64.0, std::ceil(length / (0.5 * voxel))));
      bool entered = false;
      for (int i = 1; i < steps && !in_body[c]; ++i) {
        const double t = double(i) / steps;
        const std::array<double, 3> x{centre[c][0] + t * way[0], centre[c][1] + t * way[1], centre[c][2] + t * way[2]};
        if (!distance(x, phi)) continue;
        entered = entered || phi < -voxel;
        if (entered && phi > voxel) in_body[c] = 1, ++spanning;
      }
    }
  }
  return spanning;
}

}  // namespace lm
