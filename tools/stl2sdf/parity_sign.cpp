#include "tools/stl2sdf/parity_sign.hpp"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <numeric>

#include "libcommon/union_find.hpp"

namespace lm {
namespace {

struct Hit {
  float t;             // position along the line's axis (index space)
  std::uint32_t comp;  // component of the crossed triangle
  std::int32_t dir;    // +1/-1: entering/leaving by the patch's orientation; 0: a parity toggle
  bool operator<(const Hit& o) const {
    return t < o.t || (t == o.t && (comp < o.comp || (comp == o.comp && dir < o.dir)));
  }
};

// Inside state of one component along a line: the winding number of its
// orientable patches and the parity of its non-orientable ones.
struct ComponentState {
  std::uint32_t comp;
  std::int32_t winding = 0;
  bool parity = false;
  bool inside() const { return (winding != 0) != parity; }
  bool closed() const { return winding == 0 && !parity; }
  void cross(std::int32_t dir) {
    if (dir == 0) parity = !parity;
    else winding += dir;
  }
};

ComponentState& state_of(std::vector<ComponentState>& states, std::uint32_t comp) {
  for (auto& s : states)
    if (s.comp == comp) return s;
  states.push_back(ComponentState{comp});
  return states.back();
}


// Edge function of sample (su, sv) against the edge AB, with A and B taken in
// lexicographic order so that every triangle sharing the edge computes the same
// number. Its sign, compared with the side of the triangle's third vertex, says
// whether the sample is on the triangle's side of the edge.
inline double edge_function(double au, double av, double bu, double bv, double su, double sv) {
  if (au > bu || (au == bu && av > bv)) {
    std::swap(au, bu);
    std::swap(av, bv);
  }
  return (bu - au) * (sv - av) - (bv - av) * (su - au);
}

inline int sign_of(double x) { return (x > 0) - (x < 0); }

// Rasterises one triangle onto the lines along `axis`, calling emit(line, t) for
// every line that crosses it. A sample exactly on an edge belongs to the triangle
// whose interior lies on the edge's positive side; this is a fixed symbolic
// perturbation of the sample (up, and infinitesimally left, in the (u,v) plane),
// so across a shared edge exactly one of two triangles takes it when they lie on
// opposite sides, and both or neither when the surface folds over the edge — the
// parity of the crossing count stays right either way.
template <class Emit>
void rasterise(const std::array<double, 3>& p0, const std::array<double, 3>& p1,
               const std::array<double, 3>& p2, int axis, int u, int v, std::int32_t lo_u,
               std::int32_t lo_v, std::int32_t hi_u, std::int32_t hi_v, std::int32_t nu,
               Emit&& emit) {
  const std::array<const std::array<double, 3>*, 3> P{&p0, &p1, &p2};
  // Orientation of the projected triangle, and for each edge the side its third
  // vertex lies on relative to the edge's canonical (lexicographic) direction.
  const int orient = sign_of((p1[u] - p0[u]) * (p2[v] - p0[v]) - (p1[v] - p0[v]) * (p2[u] - p0[u]));
  if (orient == 0) return;  // the triangle contains the line direction: perturbed lines miss it
  int side[3];
  for (int k = 0; k < 3; ++k) {
    const auto& a = *P[(k + 1) % 3];
    const auto& b = *P[(k + 2) % 3];
    const auto& c = *P[k];
    side[k] = sign_of(edge_function(a[u], a[v], b[u], b[v], c[u], c[v]));
    const bool swapped = a[u] > b[u] || (a[u] == b[u] && a[v] > b[v]);
    // So thin that rounding disagrees about its orientation: it covers no sample
    // that its neighbours do not already decide.
    if (side[k] != (swapped ? -orient : orient)) return;
  }

  const double min_u = std::min({p0[u], p1[u], p2[u]}), max_u = std::max({p0[u], p1[u], p2[u]});
  const double min_v = std::min({p0[v], p1[v], p2[v]}), max_v = std::max({p0[v], p1[v], p2[v]});
  const auto su0 = static_cast<std::int32_t>(std::max<double>(std::ceil(min_u), lo_u));
  const auto su1 = static_cast<std::int32_t>(std::min<double>(std::floor(max_u), hi_u));
  const auto sv0 = static_cast<std::int32_t>(std::max<double>(std::ceil(min_v), lo_v));
  const auto sv1 = static_cast<std::int32_t>(std::min<double>(std::floor(max_v), hi_v));
  if (su0 > su1 || sv0 > sv1) return;

  // Plane of the triangle, for the crossing position along the axis.
  const double e1[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
  const double e2[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
  const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                       e1[0] * e2[1] - e1[1] * e2[0]};
  if (n[axis] == 0) return;
  const double min_t = std::min({p0[axis], p1[axis], p2[axis]});
  const double max_t = std::max({p0[axis], p1[axis], p2[axis]});

  for (std::int32_t sv = sv0; sv <= sv1; ++sv) {
    for (std::int32_t su = su0; su <= su1; ++su) {
      bool inside = true;
      for (int k = 0; k < 3 && inside; ++k) {
        const auto& a = *P[(k + 1) % 3];
        const auto& b = *P[(k + 2) % 3];
        const double e = edge_function(a[u], a[v], b[u], b[v], su, sv);
        // On the edge: the edge function of the perturbation direction is positive for
        // every lexicographically ordered edge, so the perturbed sample is on the
        // positive side.
        inside = (e == 0) ? side[k] > 0 : sign_of(e) == side[k];
      }
      if (!inside) continue;
      double t = p0[axis] - (n[u] * (su - p0[u]) + n[v] * (sv - p0[v])) / n[axis];
      t = std::clamp(t, min_t, max_t);
      emit(static_cast<std::uint64_t>(su - lo_u) + static_cast<std::uint64_t>(nu) * (sv - lo_v),
           static_cast<float>(t), orient);
    }
  }
}

}  // namespace

ParitySign::ParitySign(const std::vector<std::array<double, 3>>& points,
                       const std::vector<std::array<std::uint32_t, 3>>& triangles,
                       const std::array<std::int32_t, 3>& lo, const std::array<std::int32_t, 3>& hi)
    : lo_(lo), hi_(hi) {
  // 1. Pieces: triangles joined through manifold edges (edges with exactly two
  // triangles, corners at the same position being one corner). Within a piece,
  // turn every triangle to agree with the first one reached. A crossing then counts +1 or -1 and the winding number of
  // a component tells inside (nonzero) from outside — whatever the file's facet
  // orientation, and with self-overlapping parts counted once (the union). A patch
  // that cannot be oriented (Moebius-like, or conflicting folds) falls back to
  // parity: flip 0.
  std::vector<std::int32_t> flip(triangles.size(), 0);
  triangle_component_.assign(triangles.size(), 0);
  {
    std::vector<std::uint32_t> weld(points.size());
    {
      std::vector<std::uint32_t> order(points.size());
      std::iota(order.begin(), order.end(), 0u);
      std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
        return points[a] < points[b] || (points[a] == points[b] && a < b);
      });
      for (std::size_t i = 0; i < order.size(); ++i)
        weld[order[i]] = (i > 0 && points[order[i]] == points[order[i - 1]]) ? weld[order[i - 1]] : order[i];
    }
    struct EdgeUse {
      std::uint32_t lo, hi, tri;
      bool forward;  // the triangle runs lo -> hi
      bool operator<(const EdgeUse& o) const {
        return lo < o.lo || (lo == o.lo && (hi < o.hi || (hi == o.hi && tri < o.tri)));
      }
    };
    std::vector<EdgeUse> uses;
    uses.reserve(3 * triangles.size());
    for (std::uint32_t t = 0; t < triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t a = weld[triangles[t][k]], b = weld[triangles[t][(k + 1) % 3]];
        if (a == b) continue;
        uses.push_back({std::min(a, b), std::max(a, b), t, a < b});
      }
    std::sort(uses.begin(), uses.end());
    // Neighbours through manifold edges: the other triangle and whether it runs
    // the shared edge in the same direction. A triangle has three edges, so at
    // most three such neighbours: a fixed record each keeps this small.
    struct Neighbours {
      std::uint32_t tri[3];
      std::uint8_t count = 0;
      std::uint8_t same = 0;  // bit k: neighbour k runs the edge the same way
    };
    std::vector<Neighbours> next(triangles.size());
    auto link = [&](std::uint32_t from, std::uint32_t to, bool same) {
      Neighbours& n = next[from];
      if (n.count == 3) return;  // cannot happen for three edges; stay in bounds anyway
      n.tri[n.count] = to;
      if (same) n.same = static_cast<std::uint8_t>(n.same | (1u << n.count));
      ++n.count;
    };
    for (std::size_t i = 0; i < uses.size();) {
      std::size_t j = i;
      while (j < uses.size() && uses[j].lo == uses[i].lo && uses[j].hi == uses[i].hi) ++j;
      if (j - i == 2 && uses[i].tri != uses[i + 1].tri) {
        const bool same = uses[i].forward == uses[i + 1].forward;
        link(uses[i].tri, uses[i + 1].tri, same);
        link(uses[i + 1].tri, uses[i].tri, same);
      }
      i = j;
    }
    std::vector<EdgeUse>().swap(uses);  // freed before the walk
    std::vector<std::uint32_t> patch;
    std::vector<std::uint32_t> stack;
    for (std::uint32_t seed = 0; seed < triangles.size(); ++seed) {
      if (flip[seed] != 0) continue;
      patch.clear();
      stack.assign(1, seed);
      flip[seed] = 1;
      bool orientable = true;
      while (!stack.empty()) {
        const std::uint32_t t = stack.back();
        stack.pop_back();
        patch.push_back(t);
        for (int k = 0; k < next[t].count; ++k) {
          const std::uint32_t n = next[t].tri[k];
          const bool same = (next[t].same >> k) & 1u;
          const std::int32_t want = same ? -flip[t] : flip[t];
          if (flip[n] == 0) {
            flip[n] = want;
            stack.push_back(n);
          } else if (flip[n] != want) {
            orientable = false;
          }
        }
      }
      if (!orientable) {
        for (std::uint32_t t : patch) flip[t] = 2;  // marked; becomes 0 below
        ++stats_.non_orientable_pieces;
      }
      for (std::uint32_t t : patch) triangle_component_[t] = stats_.components;
      ++stats_.components;
    }
    for (auto& f : flip)
      if (f == 2) f = 0;
  }

  const std::uint32_t ncomp = stats_.components;

  // 2. Crossings of every line with the surface, per axis, sorted along the line.
  std::array<std::vector<Hit>, 3> hits;
  for (int axis = 0; axis < 3; ++axis) {
    AxisLines& L = axes_[axis];
    L.axis = axis;
    L.u = (axis + 1) % 3;
    L.v = (axis + 2) % 3;
    L.lo_u = lo[L.u];
    L.lo_v = lo[L.v];
    L.nu = std::max(0, hi[L.u] - lo[L.u] + 1);
    L.nv = std::max(0, hi[L.v] - lo[L.v] + 1);
    const std::uint64_t nlines = static_cast<std::uint64_t>(L.nu) * L.nv;
    std::vector<std::atomic<std::uint32_t>> counts(nlines);
    for (auto& c : counts) c.store(0, std::memory_order_relaxed);

    auto for_each_triangle = [&](auto&& body) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, triangles.size(), 1024),
                        [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t i = r.begin(); i != r.end(); ++i) body(i);
                        });
    };
    const std::int32_t hi_u = hi[L.u], hi_v = hi[L.v];
    for_each_triangle([&](std::size_t i) {
      const auto& t = triangles[i];
      rasterise(points[t[0]], points[t[1]], points[t[2]], axis, L.u, L.v, L.lo_u, L.lo_v, hi_u,
                hi_v, L.nu, [&](std::uint64_t line, float, int) {
                  counts[line].fetch_add(1, std::memory_order_relaxed);
                });
    });
    L.offsets.assign(nlines + 1, 0);
    for (std::uint64_t l = 0; l < nlines; ++l) L.offsets[l + 1] = L.offsets[l] + counts[l].load();
    std::vector<Hit>& H = hits[axis];
    H.resize(L.offsets[nlines]);
    for (std::uint64_t l = 0; l < nlines; ++l) counts[l].store(0, std::memory_order_relaxed);
    for_each_triangle([&](std::size_t i) {
      const auto& t = triangles[i];
      const std::uint32_t comp = triangle_component_[i];
      rasterise(points[t[0]], points[t[1]], points[t[2]], axis, L.u, L.v, L.lo_u, L.lo_v, hi_u,
                hi_v, L.nu, [&](std::uint64_t line, float tpos, int orient) {
                  const std::uint32_t slot = counts[line].fetch_add(1, std::memory_order_relaxed);
                  H[L.offsets[line] + slot] = Hit{tpos, comp, orient * flip[i]};
                });
    });
    // Sorting by (t, component) makes the result independent of thread scheduling.
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, nlines, 4096),
                      [&](const tbb::blocked_range<std::uint64_t>& r) {
                        for (std::uint64_t l = r.begin(); l != r.end(); ++l)
                          std::sort(H.begin() + L.offsets[l], H.begin() + L.offsets[l + 1]);
                      });
    stats_.crossings += H.size();
  }

  // 3. Which lines abstain, and how components sit relative to one another.
  // For a crossing of component c on a consistent line, the crossings of d before
  // it tell whether that point of c is inside d.
  using PairCounts = std::map<std::pair<std::uint32_t, std::uint32_t>, std::array<std::uint64_t, 2>>;
  tbb::combinable<PairCounts> pair_counts;
  for (int axis = 0; axis < 3; ++axis) {
    AxisLines& L = axes_[axis];
    const std::uint64_t nlines = L.offsets.size() - 1;
    L.count.assign(nlines, 0);
    const std::vector<Hit>& H = hits[axis];
    std::atomic<std::uint64_t> crossing_lines{0}, abstaining{0};
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, nlines, 1024),
                      [&](const tbb::blocked_range<std::uint64_t>& r) {
      std::vector<ComponentState> comps;
      std::uint64_t local_lines = 0, local_abstain = 0;
      PairCounts& pc = pair_counts.local();
      for (std::uint64_t l = r.begin(); l != r.end(); ++l) {
        const std::uint64_t b = L.offsets[l], e = L.offsets[l + 1];
        if (b == e) continue;
        ++local_lines;
        comps.clear();
        for (std::uint64_t h = b; h < e; ++h) state_of(comps, H[h].comp).cross(H[h].dir);
        // A component not closed along the line: the line went through a hole.
        const bool open = std::any_of(comps.begin(), comps.end(),
                                      [](const ComponentState& c) { return !c.closed(); });
        if (open) {
          L.count[l] = kAbstain;
          ++local_abstain;
          continue;
        }
        if (comps.size() < 2) continue;
        for (std::uint64_t h = b; h < e; ++h) {
          for (const auto& d : comps) {
            if (d.comp == H[h].comp) continue;
            ++pc[{H[h].comp, d.comp}][d.inside()];  // [0]: outside d, [1]: inside d
          }
          state_of(comps, H[h].comp).cross(H[h].dir);
        }
      }
      crossing_lines += local_lines;
      abstaining += local_abstain;
    });
    stats_.lines[axis] = crossing_lines;
    stats_.abstaining_lines[axis] = abstaining;
  }

  // 4. Bodies: components that overlap are one body (union); a component with all
  // its crossings inside another is a nested shell, and stays a body of its own.
  {
    PairCounts all;
    pair_counts.combine_each([&](const PairCounts& pc) {
      for (const auto& [key, c] : pc) {
        auto& a = all[key];
        a[0] += c[0];
        a[1] += c[1];
      }
    });
    UnionFind bodies(ncomp);
    for (const auto& [key, c] : all) {
      const std::uint64_t total = c[0] + c[1];
      // A handful of crossings on the "wrong" side is rounding where shells touch,
      // not overlap: require a real share of both.
      const std::uint64_t noise = std::max<std::uint64_t>(2, total / 50);
      const bool mixed = c[0] >= noise && c[1] >= noise;
      if (mixed) bodies.unite(key.first, key.second);
      else if (c[1] > c[0] && key.first < key.second) ++stats_.nested_pairs;
    }
    component_body_.resize(ncomp);
    std::vector<std::uint32_t> label(ncomp, UINT32_MAX);
    std::uint32_t next = 0;
    for (std::uint32_t c = 0; c < ncomp; ++c) {
      const std::uint32_t root = bodies.find(c);
      if (label[root] == UINT32_MAX) label[root] = next++;
      component_body_[c] = label[root];
    }
    stats_.bodies = next;
  }

  // 5. Toggle positions per consistent line: the solid's inside flips where the
  // number of bodies containing the point changes parity; a body contains it while
  // any of its components does.
  for (int axis = 0; axis < 3; ++axis) {
    AxisLines& L = axes_[axis];
    const std::uint64_t nlines = L.offsets.size() - 1;
    const std::vector<Hit>& H = hits[axis];
    L.toggles.resize(H.size());
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, nlines, 1024),
                      [&](const tbb::blocked_range<std::uint64_t>& r) {
      std::vector<ComponentState> comp_inside;                  // per component on the line
      std::vector<std::pair<std::uint32_t, int>> body_inside;    // components inside, per body
      for (std::uint64_t l = r.begin(); l != r.end(); ++l) {
        if (L.count[l] == kAbstain) continue;
        const std::uint64_t b = L.offsets[l], e = L.offsets[l + 1];
        comp_inside.clear();
        body_inside.clear();
        int bodies_containing = 0;
        bool inside = false;
        std::uint32_t n = 0;
        for (std::uint64_t h = b; h < e; ++h) {
          const std::uint32_t c = H[h].comp, body = component_body_[c];
          ComponentState& ci = state_of(comp_inside, c);
          auto bi = std::find_if(body_inside.begin(), body_inside.end(),
                                 [&](const auto& x) { return x.first == body; });
          if (bi == body_inside.end()) {
            body_inside.push_back({body, 0});
            bi = body_inside.end() - 1;
          }
          const bool body_was_inside = bi->second > 0;
          const bool comp_was_inside = ci.inside();
          ci.cross(H[h].dir);
          if (ci.inside() != comp_was_inside) bi->second += ci.inside() ? 1 : -1;
          const bool body_now_inside = bi->second > 0;
          if (body_was_inside != body_now_inside) bodies_containing += body_now_inside ? 1 : -1;
          const bool now = (bodies_containing % 2) != 0;
          if (now != inside) {
            L.toggles[b + n++] = H[h].t;
            inside = now;
          }
        }
        L.count[l] = n;
      }
    });
    hits[axis] = std::vector<Hit>();  // release before the next axis grows
  }
}

int ParitySign::axis_vote(const AxisLines& L, const std::array<std::int32_t, 3>& c) const {
  const std::int32_t cu = c[L.u] - L.lo_u, cv = c[L.v] - L.lo_v;
  if (cu < 0 || cv < 0 || cu >= L.nu || cv >= L.nv) return +1;
  const std::uint64_t l = static_cast<std::uint64_t>(cu) + static_cast<std::uint64_t>(L.nu) * cv;
  const std::uint32_t n = L.count[l];
  if (n == kAbstain) return 0;
  const float* first = L.toggles.data() + L.offsets[l];
  const float x = static_cast<float>(c[L.axis]);
  const auto before = std::lower_bound(first, first + n, x) - first;  // toggles strictly below x
  return (before % 2) ? -1 : +1;
}

void ParitySign::votes(std::int32_t i, std::int32_t j, std::int32_t k, int& inside,
                       int& outside) const {
  inside = outside = 0;
  const std::array<std::int32_t, 3> c{i, j, k};
  for (const auto& L : axes_) {
    const int v = axis_vote(L, c);
    inside += v < 0;
    outside += v > 0;
  }
}

int ParitySign::classify(std::int32_t i, std::int32_t j, std::int32_t k) const {
  int in = 0, out = 0;
  votes(i, j, k, in, out);
  return in > out ? -1 : (out > in ? +1 : 0);
}

}  // namespace lm
