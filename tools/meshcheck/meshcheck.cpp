// meshcheck.cpp — topology, gates, the report and the worst cells (meshcheck.hpp).
#include "tools/meshcheck/meshcheck.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <iostream>
#include <limits>
#include <numeric>

#include "formats/fluent_msh_read.hpp"
#include "formats/lmsh.hpp"
#include "formats/vtk_mesh.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/memory.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/provenance.hpp"
#include "tools/meshcheck/self_intersection.hpp"
#include "tools/meshcheck/surface_distance.hpp"

namespace lm {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A metric's running min, max and sum over its finite values, one per block
// of entities, merged in block order.
struct Tally {
  double min = kNaN, max = kNaN, sum = 0;
  std::uint64_t count = 0;
  void take(double x) {
    if (!std::isfinite(x)) return;
    if (count == 0) min = max = x;
    min = std::min(min, x);
    max = std::max(max, x);
    sum += x;
    ++count;
  }
  void merge(const Tally& o) {
    if (o.count == 0) return;
    if (count == 0) min = o.min, max = o.max;
    min = std::min(min, o.min);
    max = std::max(max, o.max);
    sum += o.sum;
    count += o.count;
  }
  MetricSummary summary() const {
    MetricSummary s;
    s.count = count;
    if (count) s.min = min, s.mean = sum / double(count), s.max = max;
    return s;
  }
};

Report summary_json(const MetricSummary& s) {
  const auto number = [](double x) { return std::isfinite(x) ? Report(x) : Report(nullptr); };
  return {{"min", number(s.min)}, {"mean", number(s.mean)}, {"max", number(s.max)}, {"count", s.count}};
}

// Ten bins over [0, 1] (values outside go to the end bins), NaN skipped.
using Histogram = std::array<std::uint64_t, 10>;
void count_in(Histogram& bins, double x) {
  if (std::isfinite(x)) ++bins[std::size_t(std::clamp(int(std::floor(x * 10)), 0, 9))];
}
Report histogram_json(const Histogram& bins) {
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

// One gate over a stream of entities: an entity fails unless its value is
// above (Above), at least (AtLeast) or at most (AtMost) the threshold; the
// worst value is the lowest for the first two and the highest for the last,
// the first entity in index order on a tie (blocks merge in order).
struct GateTally {
  enum Sense { Above, AtLeast, AtMost };
  Sense sense = Above;
  double threshold = 0;
  std::uint64_t failing = 0;
  double worst = kNaN;
  std::int64_t worst_cell = -1;
  GateTally(Sense s, double t) : sense(s), threshold(t) {}
  bool worse(double x, double than) const { return sense == AtMost ? x > than : x < than; }
  void take(double x, std::int64_t cell) {
    const bool good = sense == Above ? x > threshold : sense == AtLeast ? x >= threshold : x <= threshold;
    failing += !good;  // NaN fails every gate
    if (std::isnan(x)) return;
    if (std::isnan(worst) || worse(x, worst)) worst = x, worst_cell = cell;
  }
  void merge(const GateTally& o) {
    failing += o.failing;
    if (!std::isnan(o.worst) && (std::isnan(worst) || worse(o.worst, worst))) worst = o.worst, worst_cell = o.worst_cell;
  }
  GateResult result(std::string name) const { return {std::move(name), worst, failing, worst_cell}; }
};

// Worst-cell order: NaN orthogonal quality before any number, then lower, then the lower index.
bool worse_cell(const std::pair<double, std::size_t>& a, const std::pair<double, std::size_t>& b) {
  const bool na = std::isnan(a.first), nb = std::isnan(b.first);
  if (na != nb) return na;
  if (!na && a.first != b.first) return a.first < b.first;
  return a.second < b.second;
}

// The worst cells and their face neighbours as a mesh of their own, with the
// metrics as cell fields, for ParaView.
void write_worst_cells(const Mesh& mesh, const Assessment& a, const std::vector<std::size_t>& worst,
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
    const CellFigures x = cell_figures(mesh, a, c);
    oq.values.push_back(x.orthogonal_quality);
    eas.values.push_back(x.equiangle_skewness);
    nonorth.values.push_back(x.non_orthogonality_deg);
    skew.values.push_back(x.skewness);
    volume.values.push_back(x.volume);
    aspect.values.push_back(x.fluent_aspect_ratio);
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

namespace {

// splitmix64's finaliser: every input bit moves the top bits, which pick the bucket.
std::uint64_t mixed(std::uint64_t h) {
  h ^= h >> 30;
  h *= 0xbf58476d1ce4e5b9ull;
  h ^= h >> 27;
  h *= 0x94d049bb133111ebull;
  return h ^ (h >> 31);
}

// Items 0 .. n-1 with their 64-bit hashes, grouped where their hashes repeat:
// a counting sort on the hash's top bits into a thousand buckets, then in each
// bucket, in cache and on every core, the items whose hash another item of the
// bucket shares, found with a small open-addressing table and sorted by hash
// and then item. Items of equal hash end up side by side, in index order, at
// the start of one bucket; the bucket's other entries are in no order.
// (Sorting every bucket whole took most of the coincident-node check, for
// runs that in a sound mesh do not occur.)
struct HashedItems {
  std::vector<std::size_t> offsets;  // bucket b holds entries[offsets[b] .. offsets[b + 1])
  std::vector<std::size_t> repeated;  // the first repeated[b] of them: the repeating hashes, sorted
  std::vector<std::pair<std::uint64_t, std::uint32_t>> entries;
  std::size_t buckets() const { return offsets.size() - 1; }
};
HashedItems grouped_by_hash(const FillLaterVector<std::uint64_t>& hash) {
  constexpr int kBits = 10;
  constexpr int kShift = 64 - kBits;
  constexpr std::size_t kBuckets = std::size_t(1) << kBits;
  HashedItems h;
  // The counting sort in fixed chunks of items, counted and scattered on
  // every core: chunk k's items of bucket b go after those of the chunks
  // before it, so the result is the serial one.
  const std::size_t n = hash.size(), chunk = std::size_t(1) << 20, chunks = (n + chunk - 1) / chunk;
  std::vector<std::size_t> start(chunks * kBuckets, 0);  // chunk k, bucket b: start[k * kBuckets + b]
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t k) {
    std::size_t* count = start.data() + k * kBuckets;
    for (std::size_t i = k * chunk, end = std::min(n, i + chunk); i < end; ++i) ++count[hash[i] >> kShift];
  });
  h.offsets.assign(kBuckets + 1, 0);
  std::size_t at = 0;
  for (std::size_t b = 0; b < kBuckets; ++b) {
    h.offsets[b] = at;
    for (std::size_t k = 0; k < chunks; ++k) {
      const std::size_t c = start[k * kBuckets + b];
      start[k * kBuckets + b] = at;
      at += c;
    }
  }
  h.offsets[kBuckets] = at;
  h.entries.resize(n);
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t k) {
    std::size_t* next = start.data() + k * kBuckets;
    for (std::size_t i = k * chunk, end = std::min(n, i + chunk); i < end; ++i)
      h.entries[next[hash[i] >> kShift]++] = {hash[i], std::uint32_t(i)};
  });
  h.repeated.assign(kBuckets, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, h.buckets(), 1), [&](const auto& r) {
    constexpr std::uint32_t kEmpty = ~std::uint32_t(0);
    std::vector<std::uint32_t> slots;  // place in the bucket of the first entry of a hash
    std::vector<std::uint8_t> repeats;
    std::vector<std::pair<std::uint64_t, std::uint32_t>> runs;
    for (std::size_t b = r.begin(); b != r.end(); ++b) {
      const auto first = h.entries.begin() + std::ptrdiff_t(h.offsets[b]);
      const std::size_t n = h.offsets[b + 1] - h.offsets[b];
      std::size_t size = 16;
      while (size < 2 * n) size <<= 1;
      slots.assign(size, kEmpty);
      repeats.assign(n, 0);
      bool any = false;
      for (std::size_t i = 0; i < n; ++i) {
        // The low bits pick the slot: the top ones are the bucket's own.
        for (std::size_t at = first[std::ptrdiff_t(i)].first & (size - 1);; at = (at + 1) & (size - 1)) {
          if (slots[at] == kEmpty) {
            slots[at] = std::uint32_t(i);
            break;
          }
          if (first[slots[at]].first == first[std::ptrdiff_t(i)].first) {
            repeats[slots[at]] = repeats[i] = 1;
            any = true;
            break;
          }
        }
      }
      if (!any) continue;
      runs.clear();
      for (std::size_t i = 0; i < n; ++i)
        if (repeats[i]) runs.push_back(first[std::ptrdiff_t(i)]);
      std::sort(runs.begin(), runs.end());
      // The others are not looked at again: the runs may overwrite them.
      std::copy(runs.begin(), runs.end(), first);
      h.repeated[b] = runs.size();
    }
  });
  return h;
}

// Sums COUNT(first, last) over every run entries[first .. last) of a
// repeating hash, on every core (a count: the same whatever order the runs are
// visited in).
template <typename Count>
std::uint64_t sum_over_runs(const HashedItems& h, const Count& count) {
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, h.buckets(), 8), std::uint64_t(0),
      [&](const tbb::blocked_range<std::size_t>& r, std::uint64_t n) {
        for (std::size_t b = r.begin(); b != r.end(); ++b)
          for (std::size_t i = h.offsets[b], end = h.offsets[b] + h.repeated[b]; i < end;) {
            std::size_t j = i + 1;
            while (j < end && h.entries[j].first == h.entries[i].first) ++j;
            n += count(i, j);
            i = j;
          }
        return n;
      },
      std::plus<>());
}

// Among N items (ITEM(k) for k < N: one hash's run, or one node's bucket),
// those of equal KEY, each with the first of them (its representative): calls
// SAME(item, representative) for every item that is not the first of its kind
// and returns how many. Each item is compared with the representatives only,
// so many equal items cost one comparison each.
template <typename Item, typename Equal, typename Same>
std::uint64_t repeats_among(std::size_t n, const Item& item_at, const Equal& equal, const Same& same) {
  if (n < 2) return 0;
  thread_local std::vector<std::uint32_t> representatives;  // one allocation per thread, not per call
  representatives.clear();
  std::uint64_t repeats = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t item = item_at(k);
    bool found = false;
    for (const std::uint32_t rep : representatives)
      if (equal(rep, item)) {
        same(item, rep);
        ++repeats;
        found = true;
        break;
      }
    if (!found) representatives.push_back(item);
  }
  return repeats;
}

// Items 0 .. n-1 grouped by a node id, KEY(i) < NODES: a counting sort, so
// that each node's items stand together, in index order. Linear, and local:
// a mesh numbers the nodes of neighbouring faces close together.
struct NodeBuckets {
  std::vector<std::uint32_t> offsets;  // node v's items: items[offsets[v] .. offsets[v + 1])
  std::vector<std::uint32_t> items;
};
template <typename Key>
NodeBuckets bucket_by_node(std::size_t nodes, std::size_t n, const Key& key) {
  NodeBuckets nb;
  nb.offsets.assign(nodes + 1, 0);
  for (std::size_t i = 0; i < n; ++i) ++nb.offsets[key(i) + 1];
  for (std::size_t v = 0; v < nodes; ++v) nb.offsets[v + 1] += nb.offsets[v];
  nb.items.resize(n);
  // Fill each bucket from its start, then shift the starts back into place.
  for (std::size_t i = 0; i < n; ++i) nb.items[nb.offsets[key(i)]++] = std::uint32_t(i);
  for (std::size_t v = nodes; v > 0; --v) nb.offsets[v] = nb.offsets[v - 1];
  nb.offsets[0] = 0;
  return nb;
}

// Sums COUNT(first, n) over every node's bucket of two or more items (FIRST:
// its first item's place in NB.items), on every core: a count, the same
// whatever order the nodes are visited in.
template <typename Count>
std::uint64_t sum_over_buckets(const NodeBuckets& nb, const Count& count) {
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, nb.offsets.size() - 1, 1 << 14), std::uint64_t(0),
      [&](const tbb::blocked_range<std::size_t>& r, std::uint64_t total) {
        for (std::size_t v = r.begin(); v != r.end(); ++v) {
          const std::size_t n = nb.offsets[v + 1] - nb.offsets[v];
          if (n >= 2) total += count(nb.offsets[v], n);
        }
        return total;
      },
      std::plus<>());
}

}  // namespace

ClosureFigures closure_figures(const QualityMetrics& q) {
  ClosureFigures c;
  for (double o : q.openness) c.open_cells += o > kClosedThreshold;
  c.boundary_openness = q.boundary_openness;
  c.pyramid_error_faces = q.pyramid_error_faces;
  return c;
}

TopologyCheck with_closure(TopologyCheck t, const ClosureFigures& closure) {
  t.open_cells = closure.open_cells;
  t.boundary_open = false;
  for (double b : closure.boundary_openness) t.boundary_open = t.boundary_open || std::fabs(b) > kClosedThreshold;
  t.wrongly_oriented_faces = closure.pyramid_error_faces;
  return t;
}

TopologyCheck check_topology(const Mesh& mesh, const ClosureFigures& closure) {
  return with_closure(check_mesh_topology(mesh), closure);
}

TopologyCheck check_mesh_topology(const Mesh& mesh) {
  TopologyCheck t;
  const std::size_t nf = mesh.face_count(), nn = mesh.nodes.size();
  log::Stopwatch clock;
  const auto lap = [&](const char* what) {
    log::debug(std::string("topology: ") + what + " " + std::to_string(clock.seconds()) + " s");
    clock = log::Stopwatch();
  };

  // Boundary edges: each must be used as often one way as the other (two
  // faces, or 2k where kept cells meet only along the edge: checkMesh's
  // "multiply connected" patches), so the boundary is watertight and
  // consistently oriented. Grouped by their lower node, then by the other.
  {
    // The boundary faces in face order, found in fixed chunks on every core.
    const std::size_t chunk = std::size_t(1) << 18, chunks = (nf + chunk - 1) / chunk;
    std::vector<std::size_t> chunk_faces(chunks + 1, 0), chunk_edges(chunks + 1, 0);
    tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
      for (std::size_t f = c * chunk, end = std::min(nf, f + chunk); f < end; ++f)
        if (mesh.face_neighbour[f] < 0)
          ++chunk_faces[c + 1], chunk_edges[c + 1] += mesh.face_offsets[f + 1] - mesh.face_offsets[f];
    });
    for (std::size_t c = 0; c < chunks; ++c)
      chunk_faces[c + 1] += chunk_faces[c], chunk_edges[c + 1] += chunk_edges[c];
    std::vector<std::uint64_t> first_edge(chunk_faces[chunks] + 1);  // per boundary face, where its edges start
    std::vector<std::uint32_t> boundary(chunk_faces[chunks]);
    first_edge[chunk_faces[chunks]] = chunk_edges[chunks];
    tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
      std::size_t i = chunk_faces[c];
      std::uint64_t edge = chunk_edges[c];
      for (std::size_t f = c * chunk, end = std::min(nf, f + chunk); f < end; ++f)
        if (mesh.face_neighbour[f] < 0) {
          boundary[i] = std::uint32_t(f);
          first_edge[i++] = edge;
          edge += mesh.face_offsets[f + 1] - mesh.face_offsets[f];
        }
    });
    FillLaterVector<std::array<std::uint32_t, 2>> edges(first_edge.back());  // low, high
    FillLaterVector<std::uint8_t> forward(edges.size());                      // 1: low -> high
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, boundary.size(), 1 << 12), [&](const auto& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const std::size_t f = boundary[i];
        const std::uint64_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
        for (std::uint64_t k = b; k < e; ++k) {
          const std::uint32_t u = mesh.face_nodes[k], v = mesh.face_nodes[k + 1 < e ? k + 1 : b];
          const std::size_t at = first_edge[i] + (k - b);
          edges[at] = {std::min(u, v), std::max(u, v)};
          forward[at] = u < v;
        }
      }
    });
    lap("boundary edges listed");
    const NodeBuckets by_low = bucket_by_node(nn, edges.size(), [&](std::size_t i) { return edges[i][0]; });
    // An edge alone at its lower node is used once: unmatched. The edges of
    // one lower node are few: sorted by their other node, each run is one
    // edge's uses.
    std::uint64_t alone = 0;
    for (std::size_t v = 0; v < nn; ++v) alone += by_low.offsets[v + 1] - by_low.offsets[v] == 1;
    t.unmatched_boundary_edges = alone + sum_over_buckets(by_low, [&](std::size_t first, std::size_t n) {
      thread_local std::vector<std::array<std::uint32_t, 2>> uses;  // other node, 1 if low -> high
      uses.clear();
      for (std::size_t k = 0; k < n; ++k) {
        const std::uint32_t e = by_low.items[first + k];
        uses.push_back({edges[e][1], forward[e]});
      }
      std::sort(uses.begin(), uses.end());
      std::uint64_t unmatched = 0;
      for (std::size_t i = 0; i < n;) {
        std::size_t j = i, ahead = 0;
        for (; j < n && uses[j][0] == uses[i][0]; ++j) ahead += uses[j][1];
        unmatched += 2 * ahead != j - i;
        i = j;
      }
      return unmatched;
    });
  }
  lap("boundary edges");

  // Duplicate faces: the same node set as an earlier face. Two such faces
  // share their lowest node, so only the faces of one lowest node are compared.
  {
    FillLaterVector<std::uint32_t> low(nf);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nf, 1 << 14), [&](const auto& r) {
      for (std::size_t f = r.begin(); f != r.end(); ++f)
        low[f] = *std::min_element(mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f]),
                                   mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f + 1]));
    });
    const NodeBuckets by_low = bucket_by_node(nn, nf, [&](std::size_t f) { return low[f]; });
    lap("faces by lowest node");
    const auto sorted_nodes = [&](std::size_t f, std::vector<std::uint32_t>& out) {
      out.assign(mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f]),
                 mesh.face_nodes.begin() + std::ptrdiff_t(mesh.face_offsets[f + 1]));
      std::sort(out.begin(), out.end());
    };
    // Node count, and the sum and exclusive-or of the ids: what must agree
    // before two faces are worth sorting.
    const auto signature = [&](std::size_t f) {
      std::array<std::uint64_t, 3> sig{mesh.face_offsets[f + 1] - mesh.face_offsets[f], 0, 0};
      for (std::uint64_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k)
        sig[1] += mesh.face_nodes[k], sig[2] ^= mesh.face_nodes[k];
      return sig;
    };
    t.duplicate_faces = sum_over_buckets(by_low, [&](std::size_t first, std::size_t n) {
      thread_local std::vector<std::uint32_t> x, y;
      return repeats_among(
          n, [&](std::size_t k) { return by_low.items[first + k]; },
          [&](std::uint32_t f, std::uint32_t g) {
            if (signature(f) != signature(g)) return false;
            sorted_nodes(f, x);
            sorted_nodes(g, y);
            return x == y;
          },
          [](std::uint32_t, std::uint32_t) {});
    });
  }
  lap("duplicate faces");

  // Coincident nodes: each gets its group, the first node at that position.
  std::vector<std::int64_t> group(nn, -1);
  {
    FillLaterVector<std::uint64_t> hash(nn);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nn, 1 << 14), [&](const auto& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        std::uint64_t h = 0;
        for (int k = 0; k < 3; ++k) {
          const double x = mesh.nodes[i][k] + 0.0;  // -0 and +0 are one position
          std::uint64_t bits;
          std::memcpy(&bits, &x, sizeof bits);
          h = mixed(h ^ bits);
        }
        hash[i] = h;
      }
    });
    const HashedItems h = grouped_by_hash(hash);
    t.duplicate_nodes = sum_over_runs(h, [&](std::size_t first, std::size_t last) -> std::uint64_t {
      return repeats_among(
          last - first, [&](std::size_t k) { return h.entries[first + k].second; },
          [&](std::uint32_t u, std::uint32_t v) { return mesh.nodes[u] == mesh.nodes[v]; },
          [&](std::uint32_t item, std::uint32_t rep) { group[item] = group[rep] = rep; });
    });
  }
  lap("coincident nodes");
  if (t.duplicate_nodes) {
    // (group, cell, node) for every use of a coincident node: a cell that uses
    // two different nodes of one group is collapsed.
    std::vector<std::array<std::int64_t, 3>> uses;
    for (std::size_t f = 0; f < nf; ++f)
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
  {
    // Marked on every core: a byte per node, stored relaxed (only ever 1).
    std::vector<std::atomic<std::uint8_t>> used(nn);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nn, 1 << 16), [&](const auto& r) {
      for (std::size_t v = r.begin(); v != r.end(); ++v) used[v].store(0, std::memory_order_relaxed);
    });
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.face_nodes.size(), 1 << 16), [&](const auto& r) {
      for (std::size_t k = r.begin(); k != r.end(); ++k) used[mesh.face_nodes[k]].store(1, std::memory_order_relaxed);
    });
    t.unused_nodes = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, nn, 1 << 16), std::uint64_t(0),
        [&](const auto& r, std::uint64_t n) {
          for (std::size_t v = r.begin(); v != r.end(); ++v) n += used[v].load(std::memory_order_relaxed) == 0;
          return n;
        },
        std::plus<>());
  }
  lap("unused nodes");
  return t;
}

namespace {

// One block's share of assess()'s figures; blocks are fixed (kFaceBlock
// faces, kCellBlock cells) and merged in order, so nothing depends on threads.
constexpr std::size_t kFaceBlock = 4096, kCellBlock = 2048;

struct FaceBlockTally {
  Tally non_orthogonality, skewness, boundary_skewness, flatness, volume_ratio;
  GateTally non_orthogonality_gate, skewness_gate, boundary_skewness_gate;
  std::uint64_t pyramid_error_faces = 0;
  explicit FaceBlockTally(const QualityGates& g)
      : non_orthogonality_gate(GateTally::AtMost, g.max_non_orthogonality),
        skewness_gate(GateTally::AtMost, g.max_skewness),
        boundary_skewness_gate(GateTally::AtMost, g.max_boundary_skewness) {}
  void merge(const FaceBlockTally& o) {
    non_orthogonality.merge(o.non_orthogonality), skewness.merge(o.skewness);
    boundary_skewness.merge(o.boundary_skewness), flatness.merge(o.flatness), volume_ratio.merge(o.volume_ratio);
    non_orthogonality_gate.merge(o.non_orthogonality_gate), skewness_gate.merge(o.skewness_gate);
    boundary_skewness_gate.merge(o.boundary_skewness_gate);
    pyramid_error_faces += o.pyramid_error_faces;
  }
};

struct CellBlockTally {
  Tally volume, orthogonal_quality, equiangle_skewness, equivolume_skewness, fluent_aspect_ratio, aspect_ratio;
  double total_volume = 0;
  Histogram oq_bins{}, eas_bins{};
  GateTally volume_gate, orthogonal_quality_gate;
  std::uint64_t open_cells = 0;
  std::vector<std::pair<double, std::size_t>> worst;  // the block's worst cells, at most as many as kept
  explicit CellBlockTally(const QualityGates& g)
      : volume_gate(GateTally::Above, g.min_volume), orthogonal_quality_gate(GateTally::AtLeast, g.min_orthogonal_quality) {}
  void merge(const CellBlockTally& o) {
    volume.merge(o.volume), orthogonal_quality.merge(o.orthogonal_quality);
    equiangle_skewness.merge(o.equiangle_skewness), equivolume_skewness.merge(o.equivolume_skewness);
    fluent_aspect_ratio.merge(o.fluent_aspect_ratio), aspect_ratio.merge(o.aspect_ratio);
    total_volume += o.total_volume;
    for (std::size_t b = 0; b < 10; ++b) oq_bins[b] += o.oq_bins[b], eas_bins[b] += o.eas_bins[b];
    volume_gate.merge(o.volume_gate), orthogonal_quality_gate.merge(o.orthogonal_quality_gate);
    open_cells += o.open_cells;
    worst.insert(worst.end(), o.worst.begin(), o.worst.end());
  }
};

// Keeps the KEEP worst of CANDIDATES, in worst-cell order.
void keep_worst(std::vector<std::pair<double, std::size_t>>& candidates, std::size_t keep) {
  const std::size_t n = std::min(keep, candidates.size());
  std::partial_sort(candidates.begin(), candidates.begin() + std::ptrdiff_t(n), candidates.end(), worse_cell);
  candidates.resize(n);
}

}  // namespace

Assessment assess(const Mesh& mesh, const QualityGates& g, std::size_t worst_cells) {
  Assessment a;
  // The topology needs only the mesh: it runs as a task of its own beside the
  // geometry and the metrics, whose parallel loops take the cores it leaves
  // idle in its serial steps (the counting sorts by node), and the other way
  // round. Its findings are counts, the same whatever the interleaving.
  TopologyCheck mesh_topology;
  double topology_seconds = 0;
  // If the metrics throw, the group's destructor cancels the task and waits
  // for it (oneTBB does, during unwinding), so it never outlives what it reads.
  tbb::task_group topology;
  topology.run([&] {
    log::Stopwatch own;
    mesh_topology = check_mesh_topology(mesh);
    topology_seconds = own.seconds();
  });
  log::Stopwatch clock;
  const std::size_t nf = mesh.face_count(), nc = mesh.cell_count();
  a.faces = face_geometry(mesh);
  log::debug("geometry: faces " + std::to_string(clock.seconds()) + " s");
  a.cell_faces = cell_faces(mesh);
  log::debug("geometry: cell faces " + std::to_string(clock.seconds()) + " s");
  a.cells = cell_geometry(mesh, a.faces, a.cell_faces);
  const FaceGeometry& fg = a.faces;
  const CellGeometry& cg = a.cells;
  const CellFaces& cf = a.cell_faces;

  a.seconds[0] = clock.seconds();
  clock = log::Stopwatch();
  // Faces: every face metric reduced in its block; the orthogonality kept, for
  // checkMesh's serial statistics.
  // Filled by the loop below, whose threads touch its pages first.
  FillLaterVector<double> orthogonality(nf);
  std::vector<FaceBlockTally> face_blocks((nf + kFaceBlock - 1) / kFaceBlock, FaceBlockTally(g));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, face_blocks.size(), 1), [&](const auto& r) {
    for (std::size_t blk = r.begin(); blk != r.end(); ++blk) {
      FaceBlockTally& t = face_blocks[blk];
      for (std::size_t f = blk * kFaceBlock, end = std::min(nf, f + kFaceBlock); f < end; ++f) {
        const FaceQuality q = face_quality(mesh, fg, cg, f, /*pyramid_volumes=*/false);
        orthogonality[f] = q.orthogonality;
        const std::int64_t owner = mesh.face_owner[f];
        if (mesh.face_neighbour[f] >= 0) {
          t.non_orthogonality.take(q.non_orthogonality_deg);
          t.skewness.take(q.skewness);
          t.volume_ratio.take(q.volume_ratio);
          t.non_orthogonality_gate.take(q.non_orthogonality_deg, owner);
          t.skewness_gate.take(q.skewness, owner);
        } else {
          t.boundary_skewness.take(q.skewness);
          t.boundary_skewness_gate.take(q.skewness, owner);
        }
        t.flatness.take(q.flatness);
        t.pyramid_error_faces += q.pyramid_errors != 0;
      }
    }
  }, tbb::simple_partitioner());

  a.seconds[1] = clock.seconds();
  clock = log::Stopwatch();
  std::vector<CellBlockTally> cell_blocks((nc + kCellBlock - 1) / kCellBlock, CellBlockTally(g));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cell_blocks.size(), 1), [&](const auto& r) {
    CellQualityScratch scratch;
    for (std::size_t blk = r.begin(); blk != r.end(); ++blk) {
      CellBlockTally& t = cell_blocks[blk];
      for (std::size_t c = blk * kCellBlock, end = std::min(nc, c + kCellBlock); c < end; ++c) {
        const CellQuality q = cell_quality(mesh, fg, cg, c, cf.of(c), scratch, orthogonality.data());
        const double v = cg.volume[c];
        t.volume.take(v);
        t.total_volume += v;
        t.volume_gate.take(v, std::int64_t(c));
        t.orthogonal_quality.take(q.orthogonal_quality);
        t.orthogonal_quality_gate.take(q.orthogonal_quality, std::int64_t(c));
        count_in(t.oq_bins, q.orthogonal_quality);
        t.equiangle_skewness.take(q.equiangle_skewness);
        count_in(t.eas_bins, q.equiangle_skewness);
        if (mesh.cell_type[c] == CellType::Tet) t.equivolume_skewness.take(q.equivolume_skewness);
        t.fluent_aspect_ratio.take(q.fluent_aspect_ratio);
        t.aspect_ratio.take(q.aspect_ratio);
        t.open_cells += q.openness > kClosedThreshold;
        t.worst.emplace_back(q.orthogonal_quality, c);
      }
      keep_worst(t.worst, worst_cells);
    }
  }, tbb::simple_partitioner());

  a.seconds[2] = clock.seconds();
  clock = log::Stopwatch();
  FaceBlockTally faces(g);
  for (const FaceBlockTally& t : face_blocks) faces.merge(t);
  CellBlockTally cells(g);
  for (const CellBlockTally& t : cell_blocks) cells.merge(t);
  keep_worst(cells.worst, worst_cells);

  QualitySummary& s = a.summary;
  s.volume = cells.volume.summary();
  s.orthogonal_quality = cells.orthogonal_quality.summary();
  s.equiangle_skewness = cells.equiangle_skewness.summary();
  s.equivolume_skewness = cells.equivolume_skewness.summary();
  s.fluent_aspect_ratio = cells.fluent_aspect_ratio.summary();
  s.checkmesh_aspect_ratio = cells.aspect_ratio.summary();
  s.non_orthogonality = faces.non_orthogonality.summary();
  s.skewness = faces.skewness.summary();
  s.boundary_skewness = faces.boundary_skewness.summary();
  s.face_flatness = faces.flatness.summary();
  s.volume_ratio = faces.volume_ratio.summary();
  s.non_orthogonality_stats = non_orthogonality_stats(mesh, orthogonality.data());
  s.total_volume = cells.total_volume;
  s.orthogonal_quality_histogram = cells.oq_bins;
  s.equiangle_skewness_histogram = cells.eas_bins;
  for (const auto& w : cells.worst) s.worst_cells.push_back(w.second);
  s.closure.open_cells = cells.open_cells;
  s.closure.boundary_openness = boundary_openness(mesh, fg);
  s.closure.pyramid_error_faces = faces.pyramid_error_faces;

  topology.wait();
  a.topology = with_closure(mesh_topology, s.closure);
  a.seconds[3] = topology_seconds;
  a.gates.push_back(cells.volume_gate.result("volume > " + shown_number(g.min_volume)));
  a.gates.push_back(
      cells.orthogonal_quality_gate.result("orthogonal quality >= " + shown_number(g.min_orthogonal_quality)));
  a.gates.push_back(faces.non_orthogonality_gate.result("non-orthogonality <= " + shown_number(g.max_non_orthogonality)));
  a.gates.push_back(faces.skewness_gate.result("internal skewness <= " + shown_number(g.max_skewness)));
  a.gates.push_back(
      faces.boundary_skewness_gate.result("boundary skewness <= " + shown_number(g.max_boundary_skewness)));
  return a;
}

CellFigures cell_figures(const Mesh& mesh, const Assessment& a, std::size_t c) {
  CellFigures x;
  const FaceList faces = a.cell_faces.of(c);
  for (const std::size_t f : faces) {
    const FaceQuality q = face_quality(mesh, a.faces, a.cells, f);
    x.non_orthogonality_deg = std::max(x.non_orthogonality_deg, q.non_orthogonality_deg);
    x.skewness = std::max(x.skewness, q.skewness);
  }
  CellQualityScratch scratch;
  const CellQuality q = cell_quality(mesh, a.faces, a.cells, c, faces, scratch);
  x.orthogonal_quality = q.orthogonal_quality;
  x.equiangle_skewness = q.equiangle_skewness;
  x.fluent_aspect_ratio = q.fluent_aspect_ratio;
  x.volume = a.cells.volume[c];
  return x;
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
  const CellFaces cf = cell_faces(mesh);
  return cells_outside_gates(mesh, fg, cell_geometry(mesh, fg, cf), cf, g);
}

namespace {

// The gate tests of a cell itself (volume, orthogonal quality) and of one of
// its faces (non-orthogonality where internal, skewness), each margin handed
// to TAKE: the one list that cell_standing() and cells_outside_gates() share.
// COSINES, when given, holds face_orthogonality() of each of FACES, in order.
template <typename Take>
void cell_own_tests(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c, FaceList faces,
                    const QualityGates& g, const Take& take, const double* cosines = nullptr) {
  if (!(cg.volume[c] > g.min_volume)) take(-1);
  take(orthogonal_quality_margin(cosines ? orthogonal_quality_from_cosines(mesh, fg, cg, c, faces, cosines)
                                         : orthogonal_quality(mesh, fg, cg, c, faces),
                                 g));
}

// Whether the non-orthogonality margin of a face of cosine COSINE is surely
// above FLOOR, told without the arc cosine: on [0, 1], acos(c) <= (pi/2)
// sqrt(1 - c) (equal at 0; the ratio falls to sqrt(2) as c nears 1), so the
// angle is at most 90 sqrt(1 - c) degrees, taken here with room for the
// round-off of both sides. False when in doubt (a NaN, an obtuse angle).
bool non_orthogonality_margin_above(double cosine, double floor, const QualityGates& g) {
  if (!(cosine >= 0) || !(g.max_non_orthogonality > 0)) return false;
  const double most_degrees = cosine >= 1 ? 0.0 : 90 * std::sqrt(1 - cosine) * (1 + 1e-12) + 1e-12;
  return non_orthogonality_margin(most_degrees, g) > floor + 1e-12;
}

// Whether the skewness margin of face SKEWNESS is surely above FLOOR, told
// from its at_most() without the face's nodes. No room for round-off is
// needed: at_most() and exact() divide the same length, exact() by a
// denominator at least at_most()'s, and the margin falls as the skewness
// rises. False when in doubt (a NaN, no gate).
bool skewness_margin_above(const FaceSkewness& skewness, bool internal, double floor, const QualityGates& g) {
  const double gate = internal ? g.max_skewness : g.max_boundary_skewness;
  if (!(gate > 0)) return false;
  const double most = skewness.at_most();
  return most >= 0 && skewness_margin(most, internal, g) > floor;
}

// TAKE gets every margin of face F's tests, except a non-orthogonality or
// skewness margin that is surely above FLOOR (>= 0, so it passes), which it
// may not get: for callers that keep only the smallest margin and the
// failures, as long as FLOOR is at least the smallest they have taken. Where
// faces are nearly orthogonal it spares the arc cosine (on the benchmark's
// flange acos went from 3.6 to 1.0% of layermesh's samples), and where they
// are little skewed the walk over their nodes.
// COSINE, when given, is face_orthogonality() of F.
template <typename Take>
void face_tests(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f,
                const QualityGates& g, const Take& take, double floor, const double* cosine_given) {
  const bool internal = mesh.face_neighbour[f] >= 0;
  floor = std::max(0.0, floor);
  if (internal) {
    const double cosine = cosine_given ? *cosine_given : face_orthogonality(mesh, fg, cg, f);
    if (!non_orthogonality_margin_above(cosine, floor, g))
      take(non_orthogonality_margin(non_orthogonality_deg(cosine), g));
  }
  const FaceSkewness skewness(mesh, fg, cg, f);
  if (!skewness_margin_above(skewness, internal, floor, g)) take(skewness_margin(skewness.exact(), internal, g));
}

// face_tests()' verdict alone, the non-orthogonality gate judged on the
// cosine: the angle falls as the cosine rises (acos, the scaling to degrees
// and the margin each keep the order), so the cosines that pass are those from
// the least passing one on, found once by bisection over the doubles, and no
// face needs its arc cosine; nor a skewness surely inside its gate the walk
// over its nodes. The same verdict as inside() of every margin face_tests()
// gives, NaN included (a NaN cosine is clamped to 180 degrees).
class FaceVerdict {
 public:
  explicit FaceVerdict(const QualityGates& g) : g_(g) {
    const auto passes = [&](double c) { return inside(non_orthogonality_margin(non_orthogonality_deg(c), g)); };
    every_angle_passes_ = passes(-1.0);
    none_passes_ = !passes(1.0);
    double lo = -1.0, hi = 1.0;  // lo fails, hi passes
    while (!every_angle_passes_ && !none_passes_) {
      const double mid = lo + (hi - lo) / 2;
      if (mid == lo || mid == hi) break;
      (passes(mid) ? hi : lo) = mid;
    }
    least_passing_ = hi;
  }
  bool fails(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f) const {
    const bool internal = mesh.face_neighbour[f] >= 0;
    if (internal && !every_angle_passes_) {
      const double cosine = face_orthogonality(mesh, fg, cg, f);
      if (none_passes_ || !(cosine >= least_passing_ || cosine > 1)) return true;
    }
    const FaceSkewness skewness(mesh, fg, cg, f);
    return !skewness_margin_above(skewness, internal, 0.0, g_) &&
           !inside(skewness_margin(skewness.exact(), internal, g_));
  }

 private:
  const QualityGates& g_;
  bool every_angle_passes_ = false, none_passes_ = false;
  double least_passing_ = 1.0;
};

}  // namespace

std::vector<std::uint8_t> cells_outside_gates(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg,
                                              const CellFaces& cf, const QualityGates& g) {
  // cell_standing()'s tests, each face's once (cell_standing() takes a face's
  // tests for both of its cells): a face's verdict first, then each cell's
  // own tests and its faces'.
  std::vector<std::uint8_t> face_fails(mesh.face_count(), 0);
  const FaceVerdict verdict(g);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.face_count(), 4096), [&](const auto& range) {
    for (std::size_t f = range.begin(); f != range.end(); ++f) face_fails[f] = verdict.fails(mesh, fg, cg, f);
  });
  std::vector<std::uint8_t> bad(mesh.cell_count(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.cell_count(), 2048), [&](const auto& range) {
    for (std::size_t c = range.begin(); c != range.end(); ++c) {
      const FaceList faces = cf.of(c);
      for (const std::size_t f : faces) bad[c] |= face_fails[f];
      if (!bad[c]) cell_own_tests(mesh, fg, cg, c, faces, g, [&](double margin) { bad[c] |= !inside(margin); });
    }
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
  // Each internal face's cosine once, for the orthogonal quality and the
  // face's own test (a cell of more faces than the buffer holds, rare, has
  // them found twice).
  constexpr std::size_t kCosines = 64;
  double cosines[kCosines];
  const bool buffered = faces.count <= kCosines;
  if (buffered)
    for (std::size_t i = 0; i < faces.count; ++i)
      cosines[i] = mesh.face_neighbour[faces.first[i]] >= 0 ? face_orthogonality(mesh, fg, cg, faces.first[i]) : 1.0;
  cell_own_tests(mesh, fg, cg, c, faces, g, take, buffered ? cosines : nullptr);
  // A margin above the smallest so far changes neither the count nor the
  // smallest: such angles need not be measured exactly.
  for (std::size_t i = 0; i < faces.count; ++i)
    face_tests(mesh, fg, cg, faces.first[i], g, take, s.worst, buffered ? cosines + i : nullptr);
  return s;
}

std::vector<std::uint8_t> cells_outside_gates_among(const Mesh& mesh, const CellFaces& cf,
                                                    const std::vector<std::size_t>& cells, const QualityGates& gates) {
  std::vector<std::size_t> around = cells;
  for (const std::size_t c : cells)
    for (const std::uint32_t f : cf.of(c))
      if (mesh.face_neighbour[f] >= 0) around.push_back(across(mesh, f, c));
  std::sort(around.begin(), around.end());
  around.erase(std::unique(around.begin(), around.end()), around.end());
  // Full-size arrays left unwritten but where measured (FillLaterVector).
  FaceGeometry fg;
  fg.centre.resize(mesh.face_count());
  fg.area.resize(mesh.face_count());
  CellGeometry cg;
  cg.centre.resize(mesh.cell_count());
  cg.volume.resize(mesh.cell_count());
  for (const std::size_t c : around)
    for (const std::uint32_t f : cf.of(c)) update_face_geometry(mesh, f, fg);
  for (const std::size_t c : around) update_cell_geometry(mesh, fg, c, cf.of(c), cg);
  std::vector<std::uint8_t> outside;
  outside.reserve(cells.size());
  for (const std::size_t c : cells) outside.push_back(cell_standing(mesh, fg, cg, c, cf.of(c), gates).outside > 0);
  return outside;
}

Report assessment_report(const Mesh& mesh, const Assessment& a) {
  const QualitySummary& q = a.summary;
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
  r["total_volume"] = q.total_volume;
  Report m;
  m["volume"] = summary_json(q.volume);
  m["orthogonal_quality"] = summary_json(q.orthogonal_quality);
  m["equiangle_skewness"] = summary_json(q.equiangle_skewness);
  m["equivolume_skewness"] = summary_json(q.equivolume_skewness);
  m["fluent_aspect_ratio"] = summary_json(q.fluent_aspect_ratio);
  Report non_orthogonality = summary_json(q.non_orthogonality);
  // checkMesh's "average" is the angle of the mean cosine, not the mean angle.
  non_orthogonality["checkmesh_average"] =
      q.non_orthogonality_stats.faces ? Report(q.non_orthogonality_stats.average_deg) : Report(nullptr);
  m["non_orthogonality"] = non_orthogonality;
  m["skewness"] = summary_json(q.skewness);
  m["boundary_skewness"] = summary_json(q.boundary_skewness);
  m["face_flatness"] = summary_json(q.face_flatness);
  m["volume_ratio"] = summary_json(q.volume_ratio);
  m["checkmesh_aspect_ratio"] = summary_json(q.checkmesh_aspect_ratio);
  r["metrics"] = m;
  r["histograms"] = {{"orthogonal_quality", histogram_json(q.orthogonal_quality_histogram)},
                     {"equiangle_skewness", histogram_json(q.equiangle_skewness_histogram)}};
  // The worst cells by orthogonal quality, with their centres.
  Report worst_cells = Report::array();
  for (const std::size_t c : q.worst_cells) {
    const auto number = [](double x) { return std::isfinite(x) ? Report(x) : Report(nullptr); };
    const CellFigures x = cell_figures(mesh, a, c);
    const auto& centre = a.cells.centre[c];
    worst_cells.push_back({{"cell", c},
                           {"type", type_name(mesh.cell_type[c])},
                           {"orthogonal_quality", number(x.orthogonal_quality)},
                           {"equiangle_skewness", number(x.equiangle_skewness)},
                           {"non_orthogonality", number(x.non_orthogonality_deg)},
                           {"skewness", number(x.skewness)},
                           {"volume", number(x.volume)},
                           {"centre", {centre[0], centre[1], centre[2]}}});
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
    if (g.worst_cell >= 0 && std::size_t(g.worst_cell) < a.cells.centre.size()) {
      const auto& x = a.cells.centre[std::size_t(g.worst_cell)];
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
  tool.option("--surface", o.surface,
              "The surface (STL/OBJ) the mesh was made from: report how far the wall boundary (zones of type wall) "
              "is from it and it from the wall, as exact distances (a cut edge or corner shows as surface far from "
              "the wall)",
              "path");
  tool.option("--feature-angle", o.feature_angle,
              "With --surface: an edge of the surface is sharp (and its distance to the wall measured) where its two "
              "triangles' normals differ by more than this",
              "degrees");
  tool.option("--surface-vtk", o.surface_vtk,
              "With --surface: write the surface with each vertex's distance to the wall (point array "
              "distance_to_wall) as .vtp, to see in ParaView where the mesh leaves the geometry",
              "path");
  tool.option("--max-surface-distance", o.max_surface_distance,
              "With --surface: gate, every point of the wall must be within this distance of the surface (exit 1 "
              "when not; 0: no gate)",
              "world units");
  tool.flag("--self-intersection", o.self_intersection,
            "Gate: the boundary must not pass through itself (boundary faces that share no node must not intersect, "
            "exactly; a mesh folded over itself passes every per-cell gate and still fails this; exit 1 when it does); "
            "also counts, without gating, the cells folded over themselves (two faces of a cell that share no node cross)");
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
  if (!(o.feature_angle > 0 && o.feature_angle < 180)) throw UsageError("--feature-angle must be between 0 and 180 degrees");
  if (!o.surface_vtk.empty() && o.surface.empty()) throw UsageError("--surface-vtk needs --surface (the surface to colour)");
  if (o.max_surface_distance != 0 && o.surface.empty())
    throw UsageError("--max-surface-distance needs --surface (the surface to measure against)");
  if (!(o.max_surface_distance >= 0)) throw UsageError("--max-surface-distance must be 0 (none) or a positive distance");
  if (o.surface_vtk == "-") throw UsageError("--surface-vtk needs a file name (VTK writes files, not stdout)");
  log::Stopwatch clock;
  Provenance provenance = run_provenance(ctx);
  // LMSH by its magic, FLUENT .msh otherwise (meshes of other meshers, e.g.
  // OpenFOAM's foamMeshToFluent, judged on the same scale).
  const std::string name = display_name(o.input);
  Mesh mesh;
  bool lmsh = is_lmsh_file(o.input);
  if (lmsh) {
    mesh = read_lmsh(o.input, provenance);  // streamed: the file is never in memory whole
  } else {
    const InputBytes input(o.input);
    const std::string_view bytes = input.view();
    lmsh = bytes.substr(0, 4) == "LMSH";
    provenance.add_input_while(o.input, bytes, [&] {
      mesh = lmsh ? read_lmsh_bytes(bytes, name) : read_fluent_msh_bytes(bytes, name);
    });
  }
  if (mesh.cell_count() == 0) throw BadInputError(name + ": the mesh has no cells to check");
  // The mesh's own fields (octmesh's level, cut and phi; 143 MB at 6M cells)
  // were read and checked with the file; nothing here judges them, and the
  // check's arrays come next.
  std::vector<MeshField>().swap(mesh.fields);
  // So are the octree keys (16 bytes per cell), but for the worst cells' VTK file.
  if (o.vtk.empty()) std::vector<OctKey>().swap(mesh.cell_key);
  // The surface is read before the check so that a bad one fails at once.
  Surface surface;
  if (!o.surface.empty()) surface = read_surface(o.surface);
  const double read_seconds = clock.seconds();
  clock = log::Stopwatch();
  const Assessment a = assess(mesh, o.gates, std::size_t(o.worst));
  const double check_seconds = clock.seconds();
  Report report = assessment_report(mesh, a);
  std::cout << assessment_table(report);
  std::cout.flush();
  if (!o.vtk.empty()) {
    std::vector<std::size_t> worst;
    for (const auto& c : report["worst_cells"]) worst.push_back(c["cell"].get<std::size_t>());
    std::sort(worst.begin(), worst.end());
    write_worst_cells(mesh, a, worst, o.vtk);
  }
  auto& r = ctx.report;
  bool surface_passed = true;
  if (!o.surface.empty()) {
    clock = log::Stopwatch();
    SurfaceDistance d;
    try {
      d = surface_distance(mesh, surface, std::numeric_limits<double>::infinity(), o.feature_angle);
    } catch (const BadInputError& e) {
      throw BadInputError(name + " against " + display_name(o.surface) + ": " + e.what());
    }
    // One line and one JSON object per direction, the same figures.
    const auto line = [](const char* what, const DistanceFigures& f) {
      return std::string("  ") + what + ": max " + shown_number(f.max) + " at " + shown_point(f.worst_point) +
             ", p99 " + shown_number(f.p99) + ", mean " + shown_number(f.mean);
    };
    const auto figures = [](const DistanceFigures& f) {
      return Report{{"samples", f.samples}, {"max", f.max}, {"p99", f.p99}, {"mean", f.mean},
                    {"worst_point", f.worst_point}};
    };
    std::cout << "\nsurface distance, " << d.wall_faces << " wall faces against " << display_name(o.surface) << " ("
              << surface.triangle_count() << " triangles):\n"
              << line("wall to surface", d.wall_to_surface) << " (" << d.wall_to_surface.samples << " points)\n"
              << line("surface to wall", d.surface_to_wall) << " (" << d.surface_to_wall.samples << " points)\n"
              << line("sharp edges to wall", d.sharp_edges_to_wall) << " (" << d.feature_edges
              << " feature edges of the surface, " << d.sharp_edges_to_wall.samples << " points)\n";
    if (o.max_surface_distance > 0) {
      surface_passed = d.wall_to_surface.max <= o.max_surface_distance;
      std::cout << (surface_passed ? "pass" : "FAIL") << "  wall within " << shown_number(o.max_surface_distance)
                << " of the surface: worst " << shown_number(d.wall_to_surface.max) << " at "
                << shown_point(d.wall_to_surface.worst_point) << "\n";
    }
    std::cout.flush();
    Report edges = figures(d.sharp_edges_to_wall);
    edges["feature_edges"] = d.feature_edges;
    r["surface_distance"] = {{"surface", o.surface},
                             {"wall_faces", d.wall_faces},
                             {"wall_to_surface", figures(d.wall_to_surface)},
                             {"surface_to_wall", figures(d.surface_to_wall)},
                             {"sharp_edges_to_wall", edges},
                             {"seconds", clock.seconds()}};
    if (o.max_surface_distance > 0)
      r["surface_distance"]["gate"] = {{"max_allowed", o.max_surface_distance}, {"passed", surface_passed}};
    if (!o.surface_vtk.empty()) write_vtp(surface, o.surface_vtk, {PointValues{"distance_to_wall", d.vertex_distance}});
  }
  bool crossing_passed = true;
  if (o.self_intersection) {
    clock = log::Stopwatch();
    const BoundaryCrossings x = boundary_crossings(mesh, 10);
    crossing_passed = x.face_pairs == 0;
    std::cout << "\n" << (crossing_passed ? "pass" : "FAIL") << "  boundary does not cross itself: " << x.face_pairs
              << " pairs of its " << x.boundary_faces << " faces cross";
    if (!crossing_passed) std::cout << ", the first at face " << x.first.front().a << " " << shown_point(x.first.front().at);
    std::cout << "\n";
    std::cout.flush();
    // Cells folded over themselves, the same kind of fault inside the mesh:
    // counted and placed, not gated (layermesh's node optimiser folds none,
    // but its meshes keep a few from the layer columns' build).
    const FoldedCells folded = folded_cells(mesh, a.cell_faces, 10);
    std::cout << "note  cells folded over themselves (two faces that share no node cross; counted, not gated): "
              << folded.cells;
    if (folded.cells > 0)
      std::cout << ", the first cell " << folded.first.front() << " at " << shown_point(a.cells.centre[folded.first.front()]);
    std::cout << "\n";
    std::cout.flush();
    Report first = Report::array();
    for (const auto& p : x.first) first.push_back({{"faces", {p.a, p.b}}, {"at", p.at}});
    Report first_folded = Report::array();
    for (const std::uint64_t c : folded.first) first_folded.push_back({{"cell", c}, {"centre", a.cells.centre[c]}});
    r["self_intersection"] = {{"boundary_faces", x.boundary_faces}, {"triangles", x.triangles},
                              {"crossing_face_pairs", x.face_pairs}, {"first", first},
                              {"passed", crossing_passed},
                              {"folded_cells", folded.cells}, {"first_folded", first_folded},
                              {"seconds", clock.seconds()}};
  }
  r["input"] = {{"path", o.input}, {"sha256", provenance.inputs.front().sha256}};
  r["format"] = lmsh ? "lmsh" : "fluent";
  for (const auto& [key, value] : report.items()) r[key] = value;
  r["phase_seconds"] = {{"read", read_seconds}, {"check", check_seconds}};
  r["check_step_seconds"] = {{"geometry", a.seconds[0]},
                             {"face_metrics", a.seconds[1]},
                             {"cell_metrics", a.seconds[2]},
                             {"topology", a.seconds[3]}};
  r["cells_per_second"] = double(mesh.cell_count()) / std::max(check_seconds, 1e-9);
  if (!surface_passed) {
    log::warning("the mesh's wall leaves the surface by more than --max-surface-distance (see the table)");
    return int(ExitCode::CheckFailed);
  }
  if (!crossing_passed) {
    log::warning("the mesh's boundary passes through itself: the mesh is folded over itself there (see the table)");
    return int(ExitCode::CheckFailed);
  }
  if (!a.passed()) {
    log::warning("the mesh fails the gates (see the table)");
    return int(ExitCode::CheckFailed);
  }
  return 0;
}

}  // namespace lm
