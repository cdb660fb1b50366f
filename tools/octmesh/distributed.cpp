// distributed.cpp — ranges, repartition, ghosts and halo exchange of the octree.
//
// Why the ghosts are found this way: leaf B of another rank touches local
// leaf A exactly when B meets one of A's 26 same-size neighbour octants and,
// from B's side, A meets one of B's (a 2:1-balanced pair: the coarser one
// contains the finer one's neighbour octant; the finer one's neighbour
// octant lies in the coarser one). So every rank sends each leaf to the
// ranks whose code ranges meet the leaf's neighbour octants (an aligned
// octant is one contiguous run of finest codes), and each receiver keeps the
// leaves among those that touch its own.
#include "tools/octmesh/distributed.hpp"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <limits>
#include <string>

#include "libcommon/errors.hpp"
#include "libcommon/log.hpp"
#include "tools/octmesh/conformal_mesh.hpp"

namespace lm {
namespace {

using U64 = std::uint64_t;

// The rank whose range holds finest code CODE: ranges [start[r], start[r+1]).
int rank_of(const std::vector<U64>& start, U64 code) {
  // Empty ranks have the same start as the next; upper_bound picks the last.
  return int(std::upper_bound(start.begin() + 1, start.end() - 1, code) - (start.begin() + 1));
}

// Leaves as (code, level) word pairs, for the exchanges.
void append_leaf(std::vector<U64>& out, const LinearOctree& tree, std::size_t i) {
  out.push_back(tree.code[i]);
  out.push_back(tree.level[i]);
}

}  // namespace

std::vector<U64> choose_seed_bounds(const Comm& comm, const std::vector<LevelCodes>& seeds, int finest) {
  const int ranks = comm.size();
  std::vector<U64> bounds(std::size_t(ranks) + 1, 0);
  bounds[ranks] = std::numeric_limits<U64>::max();
  if (ranks == 1) return bounds;
  // Evenly spaced seeds of this rank (seeds come VDB leaf by VDB leaf, so
  // spacing in the list samples space evenly), 256 of them at most.
  std::size_t total = 0;
  for (const auto& level : seeds) total += level.size();
  const std::size_t stride = std::max<std::size_t>(1, total / 256);
  std::vector<U64> sample;
  std::size_t k = 0;
  for (int l = 0; l < int(seeds.size()) && l <= finest; ++l)
    for (U64 code : seeds[l])
      if (k++ % stride == 0) sample.push_back(code << (3 * (finest - l)));
  std::vector<U64> all = comm.gather_all(sample);
  std::sort(all.begin(), all.end());
  for (int r = 1; r < ranks; ++r) bounds[r] = all.empty() ? 0 : all[all.size() * std::size_t(r) / std::size_t(ranks)];
  return bounds;
}

int RangeOwners::finest(int local_finest) { return int(comm_.max(U64(local_finest))); }

int RangeOwners::owner_of(U64 finest_code) const { return rank_of(bounds_, finest_code); }

bool RangeOwners::owns(int level, int finest, U64 code) const {
  return owner_of(code << (3 * (finest - level))) == comm_.rank();
}

LevelCodes RangeOwners::route(int level, int finest, LevelCodes codes) {
  if (comm_.size() == 1) return codes;
  // Most codes stay: only the others travel.
  std::vector<std::vector<U64>> out(static_cast<std::size_t>(comm_.size()));
  const int shift = 3 * (finest - level), me = comm_.rank();
  std::size_t kept = 0;
  for (U64 c : codes) {
    const int r = owner_of(c << shift);
    if (r == me)
      codes[kept++] = c;
    else
      out[std::size_t(r)].push_back(c);
  }
  codes.resize(kept);
  const std::vector<U64> in = comm_.exchange(out);
  codes.insert(codes.end(), in.begin(), in.end());
  return codes;
}

void repartition(const Comm& comm, LinearOctree& local) {
  const int ranks = comm.size();
  if (ranks == 1) return;
  const U64 first = comm.exclusive_sum(local.size());
  const U64 total = comm.sum(U64(local.size()));
  const auto start_of = [&](int r) { return U64((unsigned __int128)total * unsigned(r) / unsigned(ranks)); };
  // Only the leaves that change rank travel; the rest stay in place.
  const int me = comm.rank();
  const U64 keep_from = std::max(first, start_of(me)), keep_to = std::min(first + local.size(), start_of(me + 1));
  std::vector<std::vector<U64>> out(static_cast<std::size_t>(ranks));
  int target = 0;
  for (std::size_t i = 0; i < local.size(); ++i) {
    const U64 g = first + i;
    if (g >= keep_from && g < keep_to) continue;
    while (target + 1 < ranks && start_of(target + 1) <= g) ++target;
    append_leaf(out[std::size_t(target)], local, i);
  }
  std::vector<std::size_t> from;
  const std::vector<U64> in = comm.exchange(out, &from);
  out.clear();
  // Senders are in rank order and each sends a sorted run: lower ranks' runs,
  // then what stays, then higher ranks' runs is sorted.
  LinearOctree moved;
  moved.brick = local.brick;
  moved.finest_level = local.finest_level;
  const std::size_t stays = keep_to > keep_from ? std::size_t(keep_to - keep_from) : 0;
  moved.code.reserve(in.size() / 2 + stays);
  moved.level.reserve(in.size() / 2 + stays);
  const auto add = [&](std::size_t from_word, std::size_t to_word) {
    for (std::size_t k = from_word; k + 1 < to_word; k += 2) {
      moved.code.push_back(in[k]);
      moved.level.push_back(std::uint8_t(in[k + 1]));
    }
  };
  add(0, from[me]);
  if (stays) {
    const std::size_t b = std::size_t(keep_from - first), e = std::size_t(keep_to - first);
    moved.code.insert(moved.code.end(), local.code.begin() + std::ptrdiff_t(b), local.code.begin() + std::ptrdiff_t(e));
    moved.level.insert(moved.level.end(), local.level.begin() + std::ptrdiff_t(b), local.level.begin() + std::ptrdiff_t(e));
  }
  add(from[me + 1], in.size());
  local = std::move(moved);
}

int RankView::owner(std::size_t i) const { return rank_of(range_start, leaves.code[i]); }

RankView make_rank_view(const Comm& comm, LinearOctree local) {
  RankView v;
  const int ranks = comm.size(), me = comm.rank();
  const int finest = local.finest_level;
  const U64 trees = U64{local.brick.nx} * local.brick.ny * local.brick.nz;
  const unsigned __int128 space = (unsigned __int128)trees << (3 * finest);
  const U64 end_of_space = space > std::numeric_limits<U64>::max() ? std::numeric_limits<U64>::max() : U64(space);
  v.first_global = comm.exclusive_sum(local.size());
  v.global_count = comm.sum(U64(local.size()));
  v.range_start = comm.gather_all(local.size() ? local.code.front() : std::numeric_limits<U64>::max());
  v.range_start.push_back(end_of_space);
  v.range_start[0] = 0;
  for (int r = ranks - 1; r >= 1; --r)
    if (v.range_start[r] == std::numeric_limits<U64>::max()) v.range_start[r] = v.range_start[r + 1];
  if (ranks == 1) {
    v.leaves = std::move(local);
    v.begin = 0;
    v.end = v.leaves.size();
    return v;
  }
  const U64 my_start = v.range_start[me], my_end = v.range_start[me + 1];
  log::Stopwatch tick;

  // Each leaf to the ranks its neighbour octants reach, in fixed blocks of
  // leaves (threads) joined in block order.
  const auto extent = cells_per_axis(local.brick, finest);
  const std::size_t block = 1 << 14;
  const std::size_t blocks = (local.size() + block - 1) / block;
  struct Sent {
    std::vector<std::vector<U64>> to;  // per rank
    std::vector<std::size_t> leaves;   // local leaves sent anywhere: the only ones that can touch a ghost
  };
  std::vector<Sent> sent(blocks);
  tbb::parallel_for(std::size_t(0), blocks, [&](std::size_t b) {
    Sent& mine = sent[b];
    mine.to.resize(static_cast<std::size_t>(ranks));
    for (std::size_t i = b * block, stop = std::min(local.size(), (b + 1) * block); i < stop; ++i) {
      const auto g = local.anchor(i);
      const U64 w = local.edge(i);
      // Quick test: the smallest aligned octant holding the leaf and all its
      // neighbours (from its two extreme corners' codes) lies in this range.
      {
        U64 lo[3], hi[3];
        bool same_tree = true;
        for (int a = 0; a < 3; ++a) {
          lo[a] = g[a] >= w ? g[a] - w : 0;
          hi[a] = std::min(g[a] + 2 * w, extent[a]) - 1;
          same_tree = same_tree && (lo[a] >> finest) == (hi[a] >> finest);
        }
        if (same_tree) {
          const U64 a = encode_code(local.brick, finest, lo[0], lo[1], lo[2]);
          const U64 b = encode_code(local.brick, finest, hi[0], hi[1], hi[2]);
          const int bits = 64 - __builtin_clzll((a ^ b) | 1);
          const int span = 3 * ((bits + 2) / 3);  // whole octant levels
          const U64 first = span >= 64 ? 0 : (a >> span) << span;
          const U64 last = span >= 64 ? ~U64{0} : first + ((U64{1} << span) - 1);
          if (first >= my_start && last < my_end) continue;
        }
      }
      bool any = false;
      local.for_each_neighbour_octant(i, [&](U64 first, U64 end) {
        if (first >= my_start && end <= my_end) return;
        for (int r = rank_of(v.range_start, first), stop_rank = rank_of(v.range_start, end - 1); r <= stop_rank; ++r) {
          if (r == me) continue;
          auto& o = mine.to[std::size_t(r)];
          if (o.size() >= 2 && o[o.size() - 2] == local.code[i]) continue;  // already going there
          append_leaf(o, local, i);
          any = true;
        }
      });
      if (any) mine.leaves.push_back(i);
    }
  });
  std::vector<std::vector<U64>> out(static_cast<std::size_t>(ranks));
  std::vector<std::size_t> at_border;
  for (Sent& part : sent) {
    for (int r = 0; r < ranks; ++r) out[std::size_t(r)].insert(out[std::size_t(r)].end(), part.to[r].begin(), part.to[r].end());
    at_border.insert(at_border.end(), part.leaves.begin(), part.leaves.end());
    part = Sent();
  }
  log::debug("ghosts: " + std::to_string(at_border.size()) + " of " + std::to_string(local.size()) + " leaves at the range's edge, " + std::to_string(tick.seconds()) + " s");
  const std::vector<U64> in = comm.exchange(out);
  out.clear();
  log::debug("ghost exchange: " + std::to_string(in.size() / 2) + " candidates, " + std::to_string(tick.seconds()) + " s");

  // The candidates and the local leaves in one sorted tree; keep the
  // candidates that touch a local leaf.
  LinearOctree candidates;
  candidates.brick = local.brick;
  candidates.finest_level = finest;
  {
    // The candidates (few) sorted, then merged around the local run.
    std::vector<std::pair<U64, std::uint8_t>> received;
    for (std::size_t k = 0; k + 1 < in.size(); k += 2) received.emplace_back(in[k], std::uint8_t(in[k + 1]));
    std::sort(received.begin(), received.end());
    received.erase(std::unique(received.begin(), received.end()), received.end());
    const std::size_t below = std::size_t(
        std::lower_bound(received.begin(), received.end(), std::make_pair(my_start, std::uint8_t(0))) - received.begin());
    candidates.code.reserve(received.size() + local.size());
    candidates.level.reserve(received.size() + local.size());
    const auto add = [&](std::size_t from, std::size_t to) {
      for (std::size_t k = from; k < to; ++k) {
        candidates.code.push_back(received[k].first);
        candidates.level.push_back(received[k].second);
      }
    };
    add(0, below);
    candidates.code.insert(candidates.code.end(), local.code.begin(), local.code.end());
    candidates.level.insert(candidates.level.end(), local.level.begin(), local.level.end());
    add(below, received.size());
  }
  const std::size_t cb = std::size_t(std::lower_bound(candidates.code.begin(), candidates.code.end(), my_start) -
                                     candidates.code.begin());
  const std::size_t ce = cb + local.size();
  std::vector<std::size_t> near_edge(at_border.size());
  for (std::size_t k = 0; k < at_border.size(); ++k) near_edge[k] = cb + at_border[k];
  const std::vector<std::size_t> ghosts = touching_leaves(candidates, cb, ce, near_edge);

  v.leaves.brick = local.brick;
  v.leaves.finest_level = finest;
  const std::size_t size = ghosts.size() + local.size();
  v.leaves.code.reserve(size);
  v.leaves.level.reserve(size);
  std::size_t k = 0;
  for (; k < ghosts.size() && ghosts[k] < cb; ++k) {
    v.leaves.code.push_back(candidates.code[ghosts[k]]);
    v.leaves.level.push_back(candidates.level[ghosts[k]]);
  }
  v.begin = v.leaves.size();
  v.leaves.code.insert(v.leaves.code.end(), local.code.begin(), local.code.end());
  v.leaves.level.insert(v.leaves.level.end(), local.level.begin(), local.level.end());
  v.end = v.leaves.size();
  for (; k < ghosts.size(); ++k) {
    v.leaves.code.push_back(candidates.code[ghosts[k]]);
    v.leaves.level.push_back(candidates.level[ghosts[k]]);
  }
  log::debug("ghosts kept: " + std::to_string(ghosts.size()) + ", " + std::to_string(tick.seconds()) + " s");
  std::vector<std::size_t> around;
  for (std::size_t i : at_border) {
    around.clear();
    v.leaves.face_neighbours(v.begin + i, around);
    for (std::size_t j : around)
      if (!v.local(j)) v.border.emplace_back(v.begin + i, j);
  }
  return v;
}

Halo::Halo(const Comm& comm, const RankView& view) : comm_(comm), view_(view) {
  if (comm.size() == 1) return;
  std::vector<std::vector<U64>> wanted(static_cast<std::size_t>(comm.size()));
  for (std::size_t i = 0; i < view.leaves.size(); ++i) {
    if (view.local(i)) continue;
    ghosts_.push_back(i);
    wanted[std::size_t(view.owner(i))].push_back(view.leaves.code[i]);
  }
  // Ghosts are in code order and the ranges are too, so they are grouped by
  // owner in rank order: the order the answers arrive in.
  std::vector<std::size_t> from;
  const std::vector<U64> asked = comm.exchange(wanted, &from);
  send_.resize(std::size_t(comm.size()));
  const auto first = view.leaves.code.begin() + std::ptrdiff_t(view.begin);
  const auto last = view.leaves.code.begin() + std::ptrdiff_t(view.end);
  for (int r = 0; r < comm.size(); ++r)
    for (std::size_t k = from[r]; k < from[r + 1]; ++k) {
      const auto it = std::lower_bound(first, last, asked[k]);
      if (it == last || *it != asked[k]) throw InternalError("octmesh: a rank asked for a leaf this rank does not hold");
      send_[std::size_t(r)].push_back(std::size_t(it - view.leaves.code.begin()));
    }
}

void Halo::share_words(std::vector<U64>& words) const {
  std::vector<std::vector<U64>> out(send_.size());
  for (std::size_t r = 0; r < send_.size(); ++r) {
    out[r].reserve(send_[r].size());
    for (std::size_t i : send_[r]) out[r].push_back(words[i]);
  }
  const std::vector<U64> in = comm_.exchange(out);
  if (in.size() != ghosts_.size()) throw InternalError("octmesh: the halo exchange returned the wrong count");
  for (std::size_t k = 0; k < ghosts_.size(); ++k) words[ghosts_[k]] = in[k];
}

void grow_over_faces(const Comm& comm, const RankView& view, const Halo& halo, const std::vector<std::uint8_t>& admit,
                     std::vector<std::uint8_t>& member) {
  std::vector<std::size_t> stack, around;
  for (std::size_t i = view.begin; i < view.end; ++i)
    if (member[i]) stack.push_back(i);
  for (;;) {
    while (!stack.empty()) {
      const std::size_t i = stack.back();
      stack.pop_back();
      around.clear();
      view.leaves.face_neighbours(i, around);
      for (std::size_t j : around)
        if (view.local(j) && !member[j] && admit[j]) {
          member[j] = 1;
          stack.push_back(j);
        }
    }
    halo.share(member);
    U64 grown = 0;
    for (const auto& [mine, ghost] : view.border)
      if (member[ghost] && !member[mine] && admit[mine]) {
        member[mine] = 1;
        stack.push_back(mine);
        ++grown;
      }
    if (comm.sum(grown) == 0) break;
  }
}

}  // namespace lm
