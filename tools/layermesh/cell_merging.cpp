// cell_merging.cpp — see cell_merging.hpp.
#include "tools/layermesh/cell_merging.hpp"

#include <algorithm>

#include "tools/meshcheck/metrics.hpp"

namespace lm {
namespace {

// The cells around one place judged together (as in the node optimiser):
// failing tests summed, then the smallest margin.
struct Standing {
  std::uint64_t outside = 0;
  double worst = 1;
  void add(const GateStanding& g) {
    outside += g.outside;
    worst = std::min(worst, g.worst);
  }
  bool better_than(const Standing& o) const {
    if (outside != o.outside) return outside < o.outside;
    return worst > o.worst + 1e-12;
  }
};

FaceList list(const std::vector<std::size_t>& faces) { return {faces.data(), faces.size()}; }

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

  Mesh out;
  face_to.assign(nf, -1);
  out.nodes.reserve(node_from.size());
  for (std::size_t v : node_from) out.nodes.push_back(mesh.nodes[v]);
  for (std::size_t f = 0; f < nf; ++f) {
    if (!face_alive[f]) continue;
    face_to[f] = std::int64_t(out.face_owner.size());
    for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
      out.face_nodes.push_back(std::uint32_t(node_to[mesh.face_nodes[k]]));
    out.face_offsets.push_back(out.face_nodes.size());
    out.face_owner.push_back(cell_to[std::size_t(mesh.face_owner[f])]);
    out.face_neighbour.push_back(mesh.face_neighbour[f] < 0 ? -1 : cell_to[std::size_t(mesh.face_neighbour[f])]);
    out.face_zone.push_back(mesh.face_zone[f]);
  }
  for (std::int64_t c : survivor) {
    out.cell_type.push_back(mesh.cell_type[std::size_t(c)]);
    out.cell_key.push_back(mesh.cell_key[std::size_t(c)]);
    out.cell_zone.push_back(mesh.cell_zone[std::size_t(c)]);
  }
  for (MeshField& field : mesh.fields) {
    MeshField kept = field;
    kept.values.clear();
    const std::size_t k = std::size_t(field.components);
    const auto take = [&](std::size_t e) {
      kept.values.insert(kept.values.end(), field.values.begin() + std::ptrdiff_t(e * k),
                         field.values.begin() + std::ptrdiff_t((e + 1) * k));
    };
    if (field.location == FieldLocation::Cell)
      for (std::int64_t c : survivor) take(std::size_t(c));
    else
      for (std::size_t v : node_from) take(v);
    out.fields.push_back(std::move(kept));
  }
  out.zones = std::move(mesh.zones);
  out.provenance = std::move(mesh.provenance);
  mesh = std::move(out);
}

}  // namespace

DroppedParts drop_failing_detached_parts(Mesh& mesh, const std::vector<std::uint8_t>& may_drop,
                                         const QualityGates& gates, std::vector<std::int64_t>& survivor,
                                         std::vector<std::int64_t>& face_to) {
  const std::size_t nc = mesh.cell_count(), nf = mesh.face_count();
  const CellFaces cf = cell_faces(mesh);
  // Parts: connected components over internal faces, found in cell order.
  std::vector<std::int64_t> part(nc, -1);
  std::vector<std::size_t> part_size, stack;
  for (std::size_t start = 0; start < nc; ++start) {
    if (part[start] >= 0) continue;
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
        const std::size_t n = std::size_t(mesh.face_owner[f]) == c ? std::size_t(mesh.face_neighbour[f])
                                                                   : std::size_t(mesh.face_owner[f]);
        if (part[n] < 0) part[n] = id, stack.push_back(n);
      }
    }
  }
  DroppedParts dropped;
  survivor.clear();
  face_to.clear();
  if (part_size.size() <= 1) return dropped;
  // The largest part stays whatever it holds (the first of equals).
  const std::int64_t main_part = std::int64_t(std::max_element(part_size.begin(), part_size.end()) - part_size.begin());
  const FaceGeometry fg = face_geometry(mesh);
  const CellGeometry cg = cell_geometry(mesh, fg);
  std::vector<std::uint8_t> failing_part(part_size.size(), 0), kept_part(part_size.size(), 0);
  for (std::size_t c = 0; c < nc; ++c)
    if (!may_drop[c]) kept_part[std::size_t(part[c])] = 1;
  for (std::size_t c = 0; c < nc; ++c)
    if (part[c] != main_part && !failing_part[std::size_t(part[c])] && !kept_part[std::size_t(part[c])] &&
        cell_standing(mesh, fg, cg, c, cf.of(c), gates).outside > 0)
      failing_part[std::size_t(part[c])] = 1;
  std::vector<std::uint8_t> cell_alive(nc, 1), face_alive(nf, 1);
  for (std::size_t p = 0; p < part_size.size(); ++p)
    if (failing_part[p]) ++dropped.parts, dropped.cells += part_size[p];
  if (dropped.parts == 0) return dropped;
  for (std::size_t c = 0; c < nc; ++c) cell_alive[c] = !failing_part[std::size_t(part[c])];
  for (std::size_t f = 0; f < nf; ++f) face_alive[f] = cell_alive[std::size_t(mesh.face_owner[f])];
  compact(mesh, cell_alive, face_alive, survivor, face_to);
  return dropped;
}

CellMerging merge_outside_cells(Mesh& mesh, const std::vector<std::uint8_t>& may_merge, const QualityGates& gates,
                                int max_rounds, std::vector<std::int64_t>& survivor,
                                std::vector<std::int64_t>& face_to) {
  CellMerging result;
  const std::size_t nc = mesh.cell_count(), nf = mesh.face_count();
  const CellFaces cf = cell_faces(mesh);
  std::vector<std::vector<std::size_t>> faces_of(nc);
  for (std::size_t c = 0; c < nc; ++c) faces_of[c].assign(cf.of(c).begin(), cf.of(c).end());
  FaceGeometry fg = face_geometry(mesh);
  CellGeometry cg = cell_geometry(mesh, fg);
  std::vector<std::uint8_t> cell_alive(nc, 1), face_alive(nf, 1), touched(nc, 0);
  const auto standing = [&](std::size_t c) { return cell_standing(mesh, fg, cg, c, list(faces_of[c]), gates); };
  const auto other = [&](std::size_t f, std::size_t c) {
    return std::size_t(std::size_t(mesh.face_owner[f]) == c ? mesh.face_neighbour[f] : mesh.face_owner[f]);
  };
  // The live cells beside A or B (face neighbours), A and B excluded, sorted.
  std::vector<std::size_t> around;
  const auto gather = [&](std::size_t a, std::size_t b) {
    around.clear();
    for (std::size_t x : {a, b})
      for (std::size_t f : faces_of[x])
        if (mesh.face_neighbour[f] >= 0) {
          const std::size_t y = other(f, x);
          if (y != a && y != b) around.push_back(y);
        }
    std::sort(around.begin(), around.end());
    around.erase(std::unique(around.begin(), around.end()), around.end());
  };

  std::vector<std::size_t> merged, moved;
  for (int round = 0; round < max_rounds; ++round) {
    std::vector<std::size_t> outside;
    for (std::size_t c = 0; c < nc; ++c)
      if (cell_alive[c] && standing(c).outside > 0) outside.push_back(c);
    if (round == 0) result.outside_before = outside.size();
    result.outside_after = outside.size();
    if (outside.empty()) break;
    ++result.rounds;
    std::fill(touched.begin(), touched.end(), 0);
    std::uint64_t merges = 0;
    for (std::size_t c : outside) {
      if (!cell_alive[c] || touched[c] || !may_merge[c]) continue;
      std::vector<std::size_t> partners;
      for (std::size_t f : faces_of[c])
        if (mesh.face_neighbour[f] >= 0) partners.push_back(other(f, c));
      std::sort(partners.begin(), partners.end());
      partners.erase(std::unique(partners.begin(), partners.end()), partners.end());
      std::size_t best_partner = nc;
      Standing best_after;
      std::vector<std::size_t> best_merged;
      for (std::size_t n : partners) {
        if (!may_merge[n] || touched[n]) continue;
        gather(c, n);
        Standing before;
        before.add(standing(c));
        before.add(standing(n));
        for (std::size_t y : around) before.add(standing(y));
        // Try it: C's other faces go to N, the shared ones out of the list.
        merged.clear();
        moved.clear();
        for (std::size_t f : faces_of[n])
          if (other(f, n) != c || mesh.face_neighbour[f] < 0) merged.push_back(f);
        for (std::size_t f : faces_of[c])
          if (mesh.face_neighbour[f] < 0 || other(f, c) != n) merged.push_back(f), moved.push_back(f);
        const auto reassign = [&](std::size_t from, std::size_t to) {
          for (std::size_t f : moved) {
            if (std::size_t(mesh.face_owner[f]) == from) mesh.face_owner[f] = std::int64_t(to);
            else mesh.face_neighbour[f] = std::int64_t(to);
          }
        };
        reassign(c, n);
        const std::array<double, 3> centre = cg.centre[n];
        const double volume = cg.volume[n];
        update_cell_geometry(mesh, fg, n, list(merged), cg);
        Standing after;
        after.add(cell_standing(mesh, fg, cg, n, list(merged), gates));
        for (std::size_t y : around) after.add(standing(y));
        reassign(n, c);
        cg.centre[n] = centre, cg.volume[n] = volume;
        if (after.better_than(before) && (best_partner == nc || after.better_than(best_after)))
          best_partner = n, best_after = after, best_merged = merged;
      }
      if (best_partner == nc) continue;
      const std::size_t n = best_partner;
      for (std::size_t f : faces_of[c]) {
        if (mesh.face_neighbour[f] >= 0 && other(f, c) == n) {
          face_alive[f] = 0;
        } else if (std::size_t(mesh.face_owner[f]) == c) {
          mesh.face_owner[f] = std::int64_t(n);
        } else {
          mesh.face_neighbour[f] = std::int64_t(n);
        }
      }
      faces_of[n] = std::move(best_merged);
      faces_of[c].clear();
      cell_alive[c] = 0;
      mesh.cell_type[n] = CellType::Polyhedron;
      update_cell_geometry(mesh, fg, n, list(faces_of[n]), cg);
      touched[c] = touched[n] = 1;
      ++merges;
    }
    result.merges += merges;
    if (merges == 0) break;
  }
  if (result.merges > 0) {
    result.outside_after = 0;
    for (std::size_t c = 0; c < nc; ++c) result.outside_after += cell_alive[c] && standing(c).outside > 0;
  }
  compact(mesh, cell_alive, face_alive, survivor, face_to);
  return result;
}

}  // namespace lm
