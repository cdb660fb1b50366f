// meshcheck.cpp — topology, gates, the report and the worst cells (meshcheck.hpp).
#include "tools/meshcheck/meshcheck.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <numeric>

#include "formats/fluent_msh_read.hpp"
#include "formats/lmsh.hpp"
#include "formats/vtk_mesh.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/provenance.hpp"

namespace lm {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// min, mean and max of the finite values of V picked by USE (NaN when none).
struct Summary {
  double min = kNaN, mean = kNaN, max = kNaN;
  std::uint64_t count = 0;
};
template <typename Use>
Summary summarise(const std::vector<double>& v, const Use& use) {
  Summary s;
  double sum = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!use(i) || !std::isfinite(v[i])) continue;
    if (s.count == 0) s.min = s.max = v[i];
    s.min = std::min(s.min, v[i]);
    s.max = std::max(s.max, v[i]);
    sum += v[i];
    ++s.count;
  }
  if (s.count) s.mean = sum / double(s.count);
  return s;
}

Report summary_json(const Summary& s) {
  const auto number = [](double x) { return std::isfinite(x) ? Report(x) : Report(nullptr); };
  return {{"min", number(s.min)}, {"mean", number(s.mean)}, {"max", number(s.max)}, {"count", s.count}};
}

// Ten bins over [0, 1] (values outside go to the end bins), NaN skipped.
Report histogram(const std::vector<double>& v) {
  std::vector<std::uint64_t> bins(10, 0);
  for (double x : v) {
    if (!std::isfinite(x)) continue;
    ++bins[std::size_t(std::clamp(int(std::floor(x * 10)), 0, 9))];
  }
  Report out = Report::array();
  for (int b = 0; b < 10; ++b) out.push_back({{"from", b / 10.0}, {"to", (b + 1) / 10.0}, {"cells", bins[b]}});
  return out;
}

const char* type_name(CellType t) {
  switch (t) {
    case CellType::Hex: return "hex";
    case CellType::Prism: return "prism";
    case CellType::Pyramid: return "pyramid";
    case CellType::Tet: return "tet";
    case CellType::Polyhedron: return "polyhedron";
  }
  return "unknown";
}

// A gate over per-entity VALUES: entity i fails when BAD(value); the worst is
// the extreme in the direction of WORSE(a, b) (a worse than b).
template <typename Use, typename Bad, typename Worse, typename CellOf>
GateResult gate(const std::string& name, const std::vector<double>& values, const Use& use, const Bad& bad,
                const Worse& worse, const CellOf& cell_of) {
  GateResult g;
  g.name = name;
  g.worst = kNaN;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!use(i)) continue;
    const double x = values[i];
    if (bad(x)) ++g.failing;
    if (std::isnan(x)) continue;
    if (std::isnan(g.worst) || worse(x, g.worst)) {
      g.worst = x;
      g.worst_cell = cell_of(i);
    }
  }
  return g;
}

// The worst cells and their face neighbours as a mesh of their own, with the
// metrics as cell fields, for ParaView.
void write_worst_cells(const Mesh& mesh, const QualityMetrics& q, const std::vector<std::size_t>& worst,
                       const std::string& path) {
  std::vector<std::int64_t> picked(mesh.cell_count(), -1);
  std::vector<std::size_t> cells(worst.begin(), worst.end());
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    const std::int64_t o = mesh.face_owner[f], n = mesh.face_neighbour[f];
    if (n < 0) continue;
    if (std::binary_search(worst.begin(), worst.end(), std::size_t(o))) cells.push_back(std::size_t(n));
    if (std::binary_search(worst.begin(), worst.end(), std::size_t(n))) cells.push_back(std::size_t(o));
  }
  std::sort(cells.begin(), cells.end());
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
  for (std::size_t k = 0; k < cells.size(); ++k) picked[cells[k]] = std::int64_t(k);
  Mesh sub;
  std::vector<std::int64_t> node_of(mesh.nodes.size(), -1);
  const auto node = [&](std::uint32_t v) {
    if (node_of[v] < 0) {
      node_of[v] = std::int64_t(sub.nodes.size());
      sub.nodes.push_back(mesh.nodes[v]);
    }
    return std::uint32_t(node_of[v]);
  };
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    const std::int64_t o = picked[std::size_t(mesh.face_owner[f])];
    const std::int64_t n = mesh.face_neighbour[f] < 0 ? -1 : picked[std::size_t(mesh.face_neighbour[f])];
    if (o < 0 && n < 0) continue;
    const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
    if (o >= 0) {
      for (std::uint64_t k = b; k < e; ++k) sub.face_nodes.push_back(node(mesh.face_nodes[k]));
    } else {
      for (std::uint64_t k = e; k > b; --k) sub.face_nodes.push_back(node(mesh.face_nodes[k - 1]));
    }
    sub.face_offsets.push_back(sub.face_nodes.size());
    sub.face_owner.push_back(o >= 0 ? o : n);
    sub.face_neighbour.push_back(o >= 0 ? n : -1);
    sub.face_zone.push_back(o >= 0 && n >= 0 ? 1 : 0);
  }
  sub.zones = {MeshZone{0, ZoneKind::Boundary, "cut", "wall"}, MeshZone{1, ZoneKind::Interior, "interior", "interior"}};
  MeshField source{"source_cell", FieldLocation::Cell, 1, {}};
  MeshField oq{"orthogonal_quality", FieldLocation::Cell, 1, {}}, eas{"equiangle_skewness", FieldLocation::Cell, 1, {}};
  MeshField nonorth{"non_orthogonality", FieldLocation::Cell, 1, {}}, skew{"skewness", FieldLocation::Cell, 1, {}};
  MeshField volume{"volume", FieldLocation::Cell, 1, {}}, aspect{"fluent_aspect_ratio", FieldLocation::Cell, 1, {}};
  MeshField is_worst{"worst", FieldLocation::Cell, 1, {}};
  for (std::size_t c : cells) {
    sub.cell_type.push_back(mesh.cell_type[c]);
    sub.cell_key.push_back(mesh.cell_key[c]);
    sub.cell_zone.push_back(-1);
    source.values.push_back(double(c));
    oq.values.push_back(q.fluent_orthogonal_quality[c]);
    eas.values.push_back(q.fluent_equiangle_skewness[c]);
    nonorth.values.push_back(q.cell_non_orthogonality_deg[c]);
    skew.values.push_back(q.cell_skewness[c]);
    volume.values.push_back(q.volume[c]);
    aspect.values.push_back(q.fluent_aspect_ratio[c]);
    is_worst.values.push_back(std::binary_search(worst.begin(), worst.end(), c) ? 1 : 0);
  }
  write_vtu(sub, path, {source, is_worst, oq, eas, nonorth, skew, volume, aspect});
}

std::string shown(const Report& x) {
  if (x.is_null()) return "-";
  if (x.is_number_integer() || x.is_number_unsigned()) return std::to_string(x.get<std::int64_t>());
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", x.get<double>());
  return text;
}

}  // namespace

bool Assessment::passed() const {
  if (!topology.ok()) return false;
  for (const GateResult& g : gates)
    if (g.failing) return false;
  return true;
}

TopologyCheck check_topology(const Mesh& mesh, const QualityMetrics& q) {
  TopologyCheck t;
  for (double o : q.openness) t.open_cells += o > kClosedThreshold;
  for (double b : q.boundary_openness) t.boundary_open = t.boundary_open || std::fabs(b) > kClosedThreshold;
  t.wrongly_oriented_faces = q.pyramid_error_faces;

  // Boundary edges: each must be used once in each direction (watertight and
  // consistently oriented).
  std::vector<std::array<std::uint32_t, 3>> edges;  // low, high, direction (1: low -> high)
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    if (mesh.face_neighbour[f] >= 0) continue;
    const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
    for (std::uint64_t k = b; k < e; ++k) {
      const std::uint32_t u = mesh.face_nodes[k], v = mesh.face_nodes[k + 1 < e ? k + 1 : b];
      edges.push_back({std::min(u, v), std::max(u, v), std::uint32_t(u < v)});
    }
  }
  // The sorts run on every core: the answers are counts, the same whatever
  // order equal keys end up in.
  tbb::parallel_sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j][0] == edges[i][0] && edges[j][1] == edges[i][1]) ++j;
    // Used as often one way as the other: two faces, or 2k where kept cells
    // meet only along the edge (checkMesh's "multiply connected" patches).
    std::size_t forward = 0;
    for (std::size_t k = i; k < j; ++k) forward += edges[k][2];
    const bool paired = 2 * forward == j - i;
    t.unmatched_boundary_edges += !paired;
    i = j;
  }

  // Duplicate faces: the same node set twice. Faces are sorted by a hash of
  // their sorted nodes (one word each, not a list each) and only equal hashes
  // are compared node by node.
  const auto sorted_nodes = [&](std::size_t f, std::vector<std::uint32_t>& out) {
    out.assign(mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f]),
               mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f + 1]));
    std::sort(out.begin(), out.end());
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(mesh.face_count());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.face_count(), 1 << 14), [&](const auto& r) {
    std::vector<std::uint32_t> nodes_of;
    for (std::size_t f = r.begin(); f != r.end(); ++f) {
      sorted_nodes(f, nodes_of);
      std::uint64_t h = 1469598103934665603ull;  // FNV-1a over the sorted ids
      for (std::uint32_t v : nodes_of) h = (h ^ v) * 1099511628211ull;
      keyed[f] = {h, std::uint32_t(f)};
    }
  });
  tbb::parallel_sort(keyed.begin(), keyed.end());
  {
    std::vector<std::uint32_t> a, b;
    for (std::size_t k = 1; k < keyed.size(); ++k) {
      if (keyed[k].first != keyed[k - 1].first) continue;
      sorted_nodes(keyed[k].second, a);
      // Any earlier face with the same hash and the same nodes makes this one a duplicate.
      for (std::size_t j = k; j-- > 0 && keyed[j].first == keyed[k].first;) {
        sorted_nodes(keyed[j].second, b);
        if (a == b) {
          ++t.duplicate_faces;
          break;
        }
      }
    }
  }

  // Duplicate and unused nodes.
  std::vector<std::uint32_t> nodes(mesh.nodes.size());
  std::iota(nodes.begin(), nodes.end(), 0u);
  tbb::parallel_sort(nodes.begin(), nodes.end(),
                     [&](std::uint32_t a, std::uint32_t b) { return mesh.nodes[a] < mesh.nodes[b]; });
  // Each coincident node gets its group (the first node at that position).
  std::vector<std::int64_t> group(mesh.nodes.size(), -1);
  for (std::size_t k = 1; k < nodes.size(); ++k)
    if (mesh.nodes[nodes[k]] == mesh.nodes[nodes[k - 1]]) {
      ++t.duplicate_nodes;
      const std::int64_t g = group[nodes[k - 1]] >= 0 ? group[nodes[k - 1]] : std::int64_t(nodes[k - 1]);
      group[nodes[k - 1]] = group[nodes[k]] = g;
    }
  if (t.duplicate_nodes) {
    // (group, cell, node) for every use of a coincident node: a cell that uses
    // two different nodes of one group is collapsed.
    std::vector<std::array<std::int64_t, 3>> uses;
    for (std::size_t f = 0; f < mesh.face_count(); ++f)
      for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k) {
        const std::uint32_t v = mesh.face_nodes[k];
        if (group[v] < 0) continue;
        uses.push_back({group[v], mesh.face_owner[f], std::int64_t(v)});
        if (mesh.face_neighbour[f] >= 0) uses.push_back({group[v], mesh.face_neighbour[f], std::int64_t(v)});
      }
    std::sort(uses.begin(), uses.end());
    uses.erase(std::unique(uses.begin(), uses.end()), uses.end());
    std::vector<std::int64_t> collapsed;
    for (std::size_t k = 1; k < uses.size(); ++k)
      if (uses[k][0] == uses[k - 1][0] && uses[k][1] == uses[k - 1][1]) collapsed.push_back(uses[k][1]);
    std::sort(collapsed.begin(), collapsed.end());
    t.collapsed_cells = std::uint64_t(std::unique(collapsed.begin(), collapsed.end()) - collapsed.begin());
  }
  std::vector<bool> used(mesh.nodes.size(), false);
  for (std::uint32_t v : mesh.face_nodes) used[v] = true;
  t.unused_nodes = std::uint64_t(std::count(used.begin(), used.end(), false));
  return t;
}

Assessment assess(const Mesh& mesh, const QualityGates& g) {
  Assessment a;
  a.metrics = compute_quality(mesh);
  const QualityMetrics& q = a.metrics;
  a.topology = check_topology(mesh, q);
  const auto all = [](std::size_t) { return true; };
  const auto internal = [&](std::size_t f) { return mesh.face_neighbour[f] >= 0; };
  const auto boundary = [&](std::size_t f) { return mesh.face_neighbour[f] < 0; };
  const auto self = [](std::size_t c) { return std::int64_t(c); };
  const auto owner = [&](std::size_t f) { return mesh.face_owner[f]; };
  const auto lower = [](double x, double y) { return x < y; };
  const auto higher = [](double x, double y) { return x > y; };
  a.gates.push_back(gate("volume > " + shown_number(g.min_volume), q.volume, all,
                         [&](double x) { return !(x > g.min_volume); }, lower, self));
  a.gates.push_back(gate("orthogonal quality >= " + shown_number(g.min_orthogonal_quality), q.fluent_orthogonal_quality,
                         all, [&](double x) { return !(x >= g.min_orthogonal_quality); }, lower, self));
  a.gates.push_back(gate("non-orthogonality <= " + shown_number(g.max_non_orthogonality), q.non_orthogonality_deg,
                         internal, [&](double x) { return !(x <= g.max_non_orthogonality); }, higher, owner));
  a.gates.push_back(gate("internal skewness <= " + shown_number(g.max_skewness), q.skewness, internal,
                         [&](double x) { return !(x <= g.max_skewness); }, higher, owner));
  a.gates.push_back(gate("boundary skewness <= " + shown_number(g.max_boundary_skewness), q.skewness, boundary,
                         [&](double x) { return !(x <= g.max_boundary_skewness); }, higher, owner));
  return a;
}

double orthogonal_quality_margin(double oq, const QualityGates& g) {
  return (oq - g.min_orthogonal_quality) / (1 - g.min_orthogonal_quality);
}
double non_orthogonality_margin(double degrees, const QualityGates& g) {
  return (g.max_non_orthogonality - degrees) / g.max_non_orthogonality;
}
double skewness_margin(double skewness, bool internal_face, const QualityGates& g) {
  const double gate = internal_face ? g.max_skewness : g.max_boundary_skewness;
  return (gate - skewness) / gate;
}

namespace {
// The one test every gate shares (NaN fails): margins are >= 0 exactly when
// the value is on the gate's good side, since x - y >= 0 iff x >= y in IEEE
// arithmetic and the scales are positive.
bool inside(double margin) { return margin >= 0; }
}  // namespace

std::vector<std::uint8_t> cells_outside_gates(const Mesh& mesh, const QualityMetrics& q, const QualityGates& g) {
  std::vector<std::uint8_t> bad(mesh.cell_count(), 0);
  for (std::size_t c = 0; c < mesh.cell_count(); ++c)
    if (!(q.volume[c] > g.min_volume) || !inside(orthogonal_quality_margin(q.fluent_orthogonal_quality[c], g)))
      bad[c] = 1;
  for (std::size_t f = 0; f < mesh.face_count(); ++f) {
    const std::int64_t o = mesh.face_owner[f], n = mesh.face_neighbour[f];
    if (n >= 0) {
      if (!inside(non_orthogonality_margin(q.non_orthogonality_deg[f], g)) ||
          !inside(skewness_margin(q.skewness[f], true, g)))
        bad[o] = bad[n] = 1;
    } else if (!inside(skewness_margin(q.skewness[f], false, g))) {
      bad[o] = 1;
    }
  }
  return bad;
}

std::vector<std::uint8_t> cells_outside_gates(const Mesh& mesh, const QualityGates& g) {
  const FaceGeometry fg = face_geometry(mesh);
  const CellGeometry cg = cell_geometry(mesh, fg);
  const CellFaces cf = cell_faces(mesh);
  std::vector<std::uint8_t> bad(mesh.cell_count(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.cell_count(), 2048), [&](const auto& range) {
    for (std::size_t c = range.begin(); c != range.end(); ++c)
      bad[c] = cell_standing(mesh, fg, cg, c, cf.of(c), g).outside > 0;
  });
  return bad;
}

GateStanding cell_standing(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                           FaceList faces, const QualityGates& g) {
  GateStanding s;
  const auto take = [&](double margin) {
    if (!inside(margin)) ++s.outside;
    // NaN is the worst there is: it must never look like an improvement.
    s.worst = std::isnan(margin) ? -std::numeric_limits<double>::infinity() : std::min(s.worst, margin);
  };
  if (!(cg.volume[c] > g.min_volume)) take(-1);
  take(orthogonal_quality_margin(orthogonal_quality(mesh, fg, cg, c, faces), g));
  for (const std::size_t f : faces) {
    const bool internal = mesh.face_neighbour[f] >= 0;
    if (internal) take(non_orthogonality_margin(non_orthogonality_deg(face_orthogonality(mesh, fg, cg, f)), g));
    take(skewness_margin(face_skewness(mesh, fg, cg, f), internal, g));
  }
  return s;
}

Report assessment_report(const Mesh& mesh, const Assessment& a, int worst) {
  const QualityMetrics& q = a.metrics;
  Report r;
  std::uint64_t internal_faces = 0;
  for (std::int64_t n : mesh.face_neighbour) internal_faces += n >= 0;
  Report by_type = Report::object();
  for (CellType t : {CellType::Hex, CellType::Prism, CellType::Pyramid, CellType::Tet, CellType::Polyhedron}) {
    const auto n = std::uint64_t(std::count(mesh.cell_type.begin(), mesh.cell_type.end(), t));
    if (n) by_type[type_name(t)] = n;
  }
  r["nodes"] = mesh.nodes.size();
  r["faces"] = mesh.face_count();
  r["internal_faces"] = internal_faces;
  r["boundary_faces"] = mesh.face_count() - internal_faces;
  r["cells"] = mesh.cell_count();
  r["cells_by_type"] = by_type;
  double total = 0;
  for (double v : q.volume) total += v;
  r["total_volume"] = total;
  const auto all = [](std::size_t) { return true; };
  const auto internal = [&](std::size_t f) { return mesh.face_neighbour[f] >= 0; };
  const auto boundary = [&](std::size_t f) { return mesh.face_neighbour[f] < 0; };
  const auto tets = [&](std::size_t c) { return mesh.cell_type[c] == CellType::Tet; };
  Report m;
  m["volume"] = summary_json(summarise(q.volume, all));
  m["orthogonal_quality"] = summary_json(summarise(q.fluent_orthogonal_quality, all));
  m["equiangle_skewness"] = summary_json(summarise(q.fluent_equiangle_skewness, all));
  m["equivolume_skewness"] = summary_json(summarise(q.fluent_equivolume_skewness, tets));
  m["fluent_aspect_ratio"] = summary_json(summarise(q.fluent_aspect_ratio, all));
  Report non_orthogonality = summary_json(summarise(q.non_orthogonality_deg, internal));
  // checkMesh's "average" is the angle of the mean cosine, not the mean angle.
  non_orthogonality["checkmesh_average"] =
      q.non_orthogonality.faces ? Report(q.non_orthogonality.average_deg) : Report(nullptr);
  m["non_orthogonality"] = non_orthogonality;
  m["skewness"] = summary_json(summarise(q.skewness, internal));
  m["boundary_skewness"] = summary_json(summarise(q.skewness, boundary));
  m["face_flatness"] = summary_json(summarise(q.flatness, all));
  m["volume_ratio"] = summary_json(summarise(q.volume_ratio, internal));
  m["checkmesh_aspect_ratio"] = summary_json(summarise(q.aspect_ratio, all));
  r["metrics"] = m;
  r["histograms"] = {{"orthogonal_quality", histogram(q.fluent_orthogonal_quality)},
                     {"equiangle_skewness", histogram(q.fluent_equiangle_skewness)}};
  // The worst cells by orthogonal quality, with their centres.
  std::vector<std::size_t> order(mesh.cell_count());
  std::iota(order.begin(), order.end(), std::size_t(0));
  const std::size_t shown_cells = std::min(order.size(), std::size_t(std::max(0, worst)));
  std::partial_sort(order.begin(), order.begin() + std::ptrdiff_t(shown_cells), order.end(), [&](std::size_t x, std::size_t y) {
    const double a_ = q.fluent_orthogonal_quality[x], b_ = q.fluent_orthogonal_quality[y];
    return a_ < b_ || (a_ == b_ && x < y);
  });
  Report worst_cells = Report::array();
  for (std::size_t k = 0; k < shown_cells; ++k) {
    const std::size_t c = order[k];
    const auto number = [](double x) { return std::isfinite(x) ? Report(x) : Report(nullptr); };
    worst_cells.push_back({{"cell", c},
                           {"type", type_name(mesh.cell_type[c])},
                           {"orthogonal_quality", number(q.fluent_orthogonal_quality[c])},
                           {"equiangle_skewness", number(q.fluent_equiangle_skewness[c])},
                           {"non_orthogonality", number(q.cell_non_orthogonality_deg[c])},
                           {"skewness", number(q.cell_skewness[c])},
                           {"volume", number(q.volume[c])},
                           {"centre", {q.cell_centre[c][0], q.cell_centre[c][1], q.cell_centre[c][2]}}});
  }
  r["worst_cells"] = worst_cells;
  const TopologyCheck& t = a.topology;
  r["topology"] = {{"ok", t.ok()},
                   {"open_cells", t.open_cells},
                   {"boundary_open", t.boundary_open},
                   {"wrongly_oriented_faces", t.wrongly_oriented_faces},
                   {"unmatched_boundary_edges", t.unmatched_boundary_edges},
                   {"duplicate_faces", t.duplicate_faces},
                   {"duplicate_nodes", t.duplicate_nodes},
                   {"collapsed_cells", t.collapsed_cells},
                   {"unused_nodes", t.unused_nodes}};
  Report gates = Report::array();
  for (const GateResult& g : a.gates) {
    Report entry = {{"gate", g.name},
                    {"worst", std::isfinite(g.worst) ? Report(g.worst) : Report(nullptr)},
                    {"failing", g.failing},
                    {"worst_cell", g.worst_cell},
                    {"passed", g.failing == 0}};
    // Where it is, so that a failing gate can be found without a viewer.
    if (g.worst_cell >= 0 && std::size_t(g.worst_cell) < q.cell_centre.size()) {
      const auto& x = q.cell_centre[std::size_t(g.worst_cell)];
      entry["worst_centre"] = {x[0], x[1], x[2]};
    }
    gates.push_back(entry);
  }
  r["gates"] = gates;
  r["passed"] = a.passed();
  return r;
}

std::string assessment_table(const Report& r) {
  std::string s;
  const auto line = [&](const std::string& text) { s += text + "\n"; };
  std::string types;
  for (const auto& [name, n] : r["cells_by_type"].items()) types += " " + name + " " + shown(n);
  line("mesh: " + shown(r["cells"]) + " cells (" + types.substr(types.empty() ? 0 : 1) + "), " + shown(r["faces"]) +
       " faces (" + shown(r["internal_faces"]) + " internal, " + shown(r["boundary_faces"]) + " boundary), " +
       shown(r["nodes"]) + " nodes, total volume " + shown(r["total_volume"]));
  line("");
  line("metric                        min           mean          max");
  for (const auto& [name, m] : r["metrics"].items()) {
    char row[160];
    std::snprintf(row, sizeof row, "%-26s %13s  %13s  %13s", name.c_str(), shown(m["min"]).c_str(),
                  shown(m["mean"]).c_str(), shown(m["max"]).c_str());
    line(row);
  }
  line("");
  for (const char* h : {"orthogonal_quality", "equiangle_skewness"}) {
    std::string row = std::string(h) + " histogram:";
    for (const auto& bin : r["histograms"][h]) row += " " + shown(bin["cells"]);
    line(row + "  (bins of 0.1 from 0 to 1)");
  }
  line("");
  line("worst cells by orthogonal quality (cell, type, OQ, equiangle skewness, centre):");
  for (const auto& c : r["worst_cells"])
    line("  " + shown(c["cell"]) + " " + c["type"].get<std::string>() + " " + shown(c["orthogonal_quality"]) + " " +
         shown(c["equiangle_skewness"]) + " (" + shown(c["centre"][0]) + ", " + shown(c["centre"][1]) + ", " +
         shown(c["centre"][2]) + ")");
  line("");
  const Report& t = r["topology"];
  line(std::string("topology: ") + (t["ok"].get<bool>() ? "OK" : "FAILED") + " (open cells " + shown(t["open_cells"]) +
       ", boundary open " + (t["boundary_open"].get<bool>() ? "yes" : "no") + ", wrongly oriented faces " +
       shown(t["wrongly_oriented_faces"]) + ", unmatched boundary edges " + shown(t["unmatched_boundary_edges"]) +
       ", duplicate faces " + shown(t["duplicate_faces"]) + ", coincident nodes " + shown(t["duplicate_nodes"]) +
       " (cells collapsed by them " + shown(t["collapsed_cells"]) + ")" +
       ", unused nodes " + shown(t["unused_nodes"]) + ")");
  for (const auto& g : r["gates"])
    line(std::string(g["passed"].get<bool>() ? "pass" : "FAIL") + "  " + g["gate"].get<std::string>() + ": worst " +
         shown(g["worst"]) +
         (g["passed"].get<bool>() ? ""
                                  : ", " + shown(g["failing"]) + " failing, e.g. cell " + shown(g["worst_cell"]) +
                                        (g.contains("worst_centre") ? " at (" + shown(g["worst_centre"][0]) + ", " +
                                                                          shown(g["worst_centre"][1]) + ", " +
                                                                          shown(g["worst_centre"][2]) + ")"
                                                                    : std::string())));
  line(r["passed"].get<bool>() ? "Mesh passes every gate." : "Mesh FAILS the gates.");
  return s;
}

void declare_meshcheck_options(Tool& tool, MeshcheckOptions& o) {
  tool.option("input", o.input, "Input mesh: LMSH, or FLUENT .msh (ASCII or binary); none or '-' is stdin", "path");
  tool.option("--vtk", o.vtk, "Write the worst cells and their neighbours, with the metrics as cell fields (.vtu)",
              "path");
  tool.option("--worst", o.worst, "How many worst cells (by orthogonal quality) to list and to write with --vtk");
  tool.option("--min-volume", o.gates.min_volume, "Gate: every cell's volume must be above this", "world units^3");
  tool.option("--min-orthogonal-quality", o.gates.min_orthogonal_quality, "Gate: FLUENT orthogonal quality, per cell");
  tool.option("--max-non-orthogonality", o.gates.max_non_orthogonality,
              "Gate: OpenFOAM non-orthogonality of internal faces", "degrees");
  tool.option("--max-skewness", o.gates.max_skewness, "Gate: OpenFOAM skewness of internal faces");
  tool.option("--max-boundary-skewness", o.gates.max_boundary_skewness, "Gate: OpenFOAM skewness of boundary faces");
}

int run_meshcheck(const MeshcheckOptions& o, RunContext& ctx) {
  if (o.worst < 0) throw UsageError("--worst must be 0 or more");
  if (o.vtk == "-") throw UsageError("--vtk needs a file name (VTK writes files, not stdout)");
  log::Stopwatch clock;
  Provenance provenance = run_provenance(ctx);
  // LMSH by its magic, FLUENT .msh otherwise (meshes of other meshers, e.g.
  // OpenFOAM's foamMeshToFluent, judged on the same scale).
  const std::string name = display_name(o.input);
  Mesh mesh;
  bool lmsh = false;
  {
    const InputBytes input(o.input);
    const std::string_view bytes = input.view();
    lmsh = bytes.substr(0, 4) == "LMSH";
    provenance.add_input_while(o.input, bytes, [&] {
      mesh = lmsh ? read_lmsh_bytes(bytes, name) : read_fluent_msh_bytes(bytes, name);
    });
  }
  if (mesh.cell_count() == 0) throw BadInputError(name + ": the mesh has no cells to check");
  const double read_seconds = clock.seconds();
  clock = log::Stopwatch();
  const Assessment a = assess(mesh, o.gates);
  const double check_seconds = clock.seconds();
  Report report = assessment_report(mesh, a, o.worst);
  std::cout << assessment_table(report);
  std::cout.flush();
  if (!o.vtk.empty()) {
    std::vector<std::size_t> worst;
    for (const auto& c : report["worst_cells"]) worst.push_back(c["cell"].get<std::size_t>());
    std::sort(worst.begin(), worst.end());
    write_worst_cells(mesh, a.metrics, worst, o.vtk);
  }
  auto& r = ctx.report;
  r["input"] = {{"path", o.input}, {"sha256", provenance.inputs.front().sha256}};
  r["format"] = lmsh ? "lmsh" : "fluent";
  for (const auto& [key, value] : report.items()) r[key] = value;
  r["phase_seconds"] = {{"read", read_seconds}, {"check", check_seconds}};
  r["cells_per_second"] = double(mesh.cell_count()) / std::max(check_seconds, 1e-9);
  if (!a.passed()) {
    log::warning("the mesh fails the gates (see the table)");
    return int(ExitCode::CheckFailed);
  }
  return 0;
}

}  // namespace lm
