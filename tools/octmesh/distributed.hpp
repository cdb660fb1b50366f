// distributed.hpp — octmesh's octree across MPI ranks (light header: no OpenVDB, no mpi.h).
//
// Ranks own contiguous ranges of the Morton curve: rank r owns the
// finest-level codes in [bounds[r], bounds[r+1]). The octree is built with
// ranges chosen from a sample of the seeds (choose_seed_bounds, RangeOwners),
// then the leaves are moved so every rank holds the same number (give or take
// one) of the global order (repartition). Each rank then sees its leaves and
// the ghosts, the other ranks' leaves that touch them (make_rank_view); Halo
// copies per-leaf values from the owners to the ghosts. On one rank all of
// it is the identity, so the plain run and mpirun share one code path.
#pragma once

#include <cstdint>
#include <vector>

#include "libcommon/parallel.hpp"
#include "tools/octmesh/octree.hpp"

namespace lm {

// Range bounds (size() + 1 of them, bounds[0] = 0, the last 2^64 - 1) from a
// sample of every rank's seeds, so each range holds about as many seeds.
// Collective.
std::vector<std::uint64_t> choose_seed_bounds(const Comm& comm, const std::vector<LevelCodes>& seeds, int finest);

class RangeOwners : public OctantOwners {
 public:
  RangeOwners(const Comm& comm, std::vector<std::uint64_t> bounds) : comm_(comm), bounds_(std::move(bounds)) {}
  int finest(int local_finest) override;
  LevelCodes route(int level, int finest, LevelCodes codes) override;
  bool owns(int level, int finest, std::uint64_t code) const override;

 private:
  int owner_of(std::uint64_t finest_code) const;
  const Comm& comm_;
  std::vector<std::uint64_t> bounds_;
};

// Moves the leaves (each rank's own, in rank order the whole octree) so
// that rank r holds the global indices [n r / P, n (r+1) / P). Collective.
void repartition(const Comm& comm, LinearOctree& local);

// A rank's leaves and its ghosts, in Morton order.
struct RankView {
  LinearOctree leaves;             // the local leaves are [begin, end)
  std::size_t begin = 0, end = 0;
  std::uint64_t first_global = 0;  // global index of leaf `begin`
  std::uint64_t global_count = 0;  // leaves on all ranks
  // First finest-level code of each rank's range (size() + 1; the last is
  // the end of the code space): rank r owns [range_start[r], range_start[r+1]).
  std::vector<std::uint64_t> range_start;
  // (local, ghost) view indices of every pair that shares a face.
  std::vector<std::pair<std::size_t, std::size_t>> border;

  bool local(std::size_t i) const { return i >= begin && i < end; }
  int owner(std::size_t i) const;
};

// Collective. LOCAL: this rank's leaves after repartition (consumed).
RankView make_rank_view(const Comm& comm, LinearOctree local);

// Copies per-leaf values from the leaves' owners to the ghosts.
class Halo {
 public:
  Halo(const Comm& comm, const RankView& view);  // collective
  // VALUES holds one entry per view leaf; its ghost entries are overwritten
  // with their owners' values. Collective.
  template <typename T>
  void share(std::vector<T>& values) const {
    if (comm_.size() == 1) return;
    std::vector<std::uint64_t> words(values.size());
    for (std::size_t i = 0; i < values.size(); ++i) words[i] = std::uint64_t(values[i]);
    share_words(words);
    for (std::size_t i = 0; i < values.size(); ++i) values[i] = T(words[i]);
  }

 private:
  void share_words(std::vector<std::uint64_t>& words) const;
  const Comm& comm_;
  const RankView& view_;
  std::vector<std::vector<std::size_t>> send_;  // per rank: local view indices it asked for
  std::vector<std::size_t> ghosts_;             // view indices of the ghosts, in receive order
};

// Grows MEMBER (one flag per view leaf) over faces: a local leaf joins when
// ADMIT[leaf] and it shares a face with a member, on any rank, until no rank
// grows. On return the ghosts' flags are their owners'. Collective.
void grow_over_faces(const Comm& comm, const RankView& view, const Halo& halo, const std::vector<std::uint8_t>& admit,
                     std::vector<std::uint8_t>& member);

}  // namespace lm
