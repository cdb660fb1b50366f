// parallel.hpp — the MPI helpers (light header: no mpi.h).
//
// A tool that runs under mpirun builds one MpiSession in main(). Started by
// mpirun (Open MPI's OMPI_COMM_WORLD_SIZE or PMIx's PMIX_RANK in the
// environment), the session initialises MPI; started plainly, it does not, and
// Comm is a single rank whose operations are copies — so one code path serves
// both and the plain run needs no MPI start-up.
//
// Every Comm operation is collective: all ranks must call it in the same
// order. Data go as 64-bit words; callers pack what they send.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace lm {

class Comm {
 public:
  int rank() const { return rank_; }
  int size() const { return size_; }

  // Element-wise over all ranks, in place.
  void sum(std::vector<std::uint64_t>& values) const;
  void max(std::vector<std::uint64_t>& values) const;
  void min(std::vector<std::uint64_t>& values) const;
  std::uint64_t sum(std::uint64_t value) const;
  std::uint64_t max(std::uint64_t value) const;
  std::uint64_t min(std::uint64_t value) const;
  // Sum of VALUE over the ranks below this one (0 on rank 0).
  std::uint64_t exclusive_sum(std::uint64_t value) const;
  // VALUE of every rank, in rank order.
  std::vector<std::uint64_t> gather_all(std::uint64_t value) const;
  // Every rank's VALUES concatenated in rank order.
  std::vector<std::uint64_t> gather_all(const std::vector<std::uint64_t>& values) const;
  // OUTGOING[r] goes to rank r (outgoing.size() == size()); returns what each
  // rank sent to this one, concatenated in rank order, and in FROM (if given)
  // where each rank's part starts (size() + 1 offsets).
  std::vector<std::uint64_t> exchange(const std::vector<std::vector<std::uint64_t>>& outgoing,
                                      std::vector<std::size_t>* from = nullptr) const;
  // TEXT of rank ROOT on every rank.
  std::string broadcast(const std::string& text, int root = 0) const;
  // Runs WORK on rank 0 only. An lm::Error it throws is thrown on every rank,
  // with the same exit code and message, so a step only rank 0 takes (reading
  // stdin, creating the output) fails the whole job at once instead of
  // leaving the other ranks waiting.
  void on_root(const std::function<void()>& work) const;

 private:
  friend class MpiSession;
  int rank_ = 0, size_ = 1;
};

// One file all ranks write at their own offsets (MPI-IO). Open and close are
// collective. Throws BadInputError with the reason when the file system refuses.
class ParallelFile {
 public:
  ParallelFile(const Comm& comm, const std::string& path);
  ~ParallelFile();
  ParallelFile(const ParallelFile&) = delete;
  ParallelFile& operator=(const ParallelFile&) = delete;
  void write_at(std::uint64_t offset, const char* data, std::size_t size);
  // Collective: flushes and closes; throws if any rank's writes failed.
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  const Comm& comm_;
};

class MpiSession {
 public:
  MpiSession(int& argc, char**& argv);
  ~MpiSession();  // finalises MPI if it was started
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  const Comm& world() const { return world_; }
  // Ranks of this run on this machine (for the default thread count).
  int local_ranks() const { return local_ranks_; }
  // Ends the run with the tool's exit CODE and returns the process's code.
  // When every rank gets here, each returns its own code, and a rank whose
  // failure rank 0 did not share prints its held error (log.hpp). A rank that
  // failed alone while the others wait in a collective step (they never get
  // here) prints its error and aborts the run with CODE after a grace time,
  // so a failure never hangs the job.
  int finish(int code);

 private:
  Comm world_;
  bool started_ = false;
  int local_ranks_ = 1;
};

}  // namespace lm
