// parallel.cpp — MPI behind the light Comm interface (C API only: DEPENDENCIES.md).
#include "libcommon/parallel.hpp"

#include <mpi.h>

#include <chrono>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "libcommon/errors.hpp"
#include "libcommon/log.hpp"

namespace lm {
namespace {

int checked_count(std::size_t n) {
  if (n > std::size_t(INT_MAX))
    throw ResourceError("one MPI message of " + std::to_string(n) + " words is over MPI's int limit; use more ranks");
  return int(n);
}

void reduce(std::vector<std::uint64_t>& values, MPI_Op op, int size) {
  if (size == 1 || values.empty()) return;
  MPI_Allreduce(MPI_IN_PLACE, values.data(), checked_count(values.size()), MPI_UINT64_T, op, MPI_COMM_WORLD);
}

bool launched_by_mpirun() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMIX_RANK") != nullptr ||
         std::getenv("PMI_RANK") != nullptr;
}

}  // namespace

void Comm::sum(std::vector<std::uint64_t>& values) const { reduce(values, MPI_SUM, size_); }
void Comm::max(std::vector<std::uint64_t>& values) const { reduce(values, MPI_MAX, size_); }
void Comm::min(std::vector<std::uint64_t>& values) const { reduce(values, MPI_MIN, size_); }

std::uint64_t Comm::sum(std::uint64_t value) const {
  std::vector<std::uint64_t> v{value};
  sum(v);
  return v[0];
}
std::uint64_t Comm::max(std::uint64_t value) const {
  std::vector<std::uint64_t> v{value};
  max(v);
  return v[0];
}
std::uint64_t Comm::min(std::uint64_t value) const {
  std::vector<std::uint64_t> v{value};
  min(v);
  return v[0];
}

std::uint64_t Comm::exclusive_sum(std::uint64_t value) const {
  if (size_ == 1) return 0;
  std::uint64_t below = 0;
  MPI_Exscan(&value, &below, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
  return rank_ == 0 ? 0 : below;  // MPI leaves rank 0's result undefined
}

std::vector<std::uint64_t> Comm::gather_all(std::uint64_t value) const {
  std::vector<std::uint64_t> all(std::size_t(size_), value);
  if (size_ > 1) MPI_Allgather(&value, 1, MPI_UINT64_T, all.data(), 1, MPI_UINT64_T, MPI_COMM_WORLD);
  return all;
}

std::vector<std::uint64_t> Comm::gather_all(const std::vector<std::uint64_t>& values) const {
  if (size_ == 1) return values;
  const std::size_t ranks = std::size_t(size_);
  std::vector<int> counts(ranks), offsets(ranks + 1, 0);
  const int mine = checked_count(values.size());
  MPI_Allgather(&mine, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  for (int r = 0; r < size_; ++r) offsets[r + 1] = offsets[r] + counts[r];
  std::vector<std::uint64_t> all(std::size_t(offsets[size_]));
  MPI_Allgatherv(values.data(), mine, MPI_UINT64_T, all.data(), counts.data(), offsets.data(), MPI_UINT64_T,
                 MPI_COMM_WORLD);
  return all;
}

std::vector<std::uint64_t> Comm::exchange(const std::vector<std::vector<std::uint64_t>>& outgoing,
                                          std::vector<std::size_t>* from) const {
  if (outgoing.size() != std::size_t(size_)) throw InternalError("Comm::exchange: one outgoing list per rank");
  if (size_ == 1) {
    if (from) *from = {0, outgoing[0].size()};
    return outgoing[0];
  }
  const std::size_t ranks = std::size_t(size_);
  std::vector<int> send_counts(ranks), send_offsets(ranks), receive_counts(ranks), receive_offsets(ranks);
  std::vector<std::uint64_t> send;
  std::size_t total = 0;
  for (const auto& part : outgoing) total += part.size();
  send.reserve(total);
  for (int r = 0; r < size_; ++r) {
    send_offsets[r] = checked_count(send.size());
    send_counts[r] = checked_count(outgoing[r].size());
    send.insert(send.end(), outgoing[r].begin(), outgoing[r].end());
  }
  MPI_Alltoall(send_counts.data(), 1, MPI_INT, receive_counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  std::size_t received = 0;
  for (int r = 0; r < size_; ++r) {
    receive_offsets[r] = checked_count(received);
    received += std::size_t(receive_counts[r]);
  }
  std::vector<std::uint64_t> in(received);
  MPI_Alltoallv(send.data(), send_counts.data(), send_offsets.data(), MPI_UINT64_T, in.data(), receive_counts.data(),
                receive_offsets.data(), MPI_UINT64_T, MPI_COMM_WORLD);
  if (from) {
    from->assign(std::size_t(size_) + 1, 0);
    for (int r = 0; r < size_; ++r) (*from)[r + 1] = (*from)[r] + std::size_t(receive_counts[r]);
  }
  return in;
}

std::string Comm::broadcast(const std::string& text, int root) const {
  if (size_ == 1) return text;
  std::uint64_t length = text.size();
  MPI_Bcast(&length, 1, MPI_UINT64_T, root, MPI_COMM_WORLD);
  std::string out = rank_ == root ? text : std::string(length, '\0');
  MPI_Bcast(out.data(), checked_count(length), MPI_CHAR, root, MPI_COMM_WORLD);
  return out;
}

void Comm::on_root(const std::function<void()>& work) const {
  if (size_ == 1) {
    work();
    return;
  }
  std::string failure;  // "CODE MESSAGE"
  if (rank_ == 0) {
    try {
      work();
    } catch (const Error& e) {
      failure = std::to_string(int(e.code())) + " " + e.what();
    }
  }
  failure = broadcast(failure);
  if (failure.empty()) return;
  const std::size_t space = failure.find(' ');
  throw Error(ExitCode(std::stoi(failure.substr(0, space))), failure.substr(space + 1));
}

struct ParallelFile::Impl {
  MPI_File file = MPI_FILE_NULL;
  std::string path;
  bool failed = false;
  std::string reason;
};

namespace {
std::string mpi_error_text(int code) {
  char text[MPI_MAX_ERROR_STRING];
  int length = 0;
  MPI_Error_string(code, text, &length);
  return std::string(text, std::size_t(length));
}
}  // namespace

ParallelFile::ParallelFile(const Comm& comm, const std::string& path) : impl_(std::make_unique<Impl>()), comm_(comm) {
  impl_->path = path;
  const int code =
      MPI_File_open(MPI_COMM_WORLD, path.c_str(), MPI_MODE_WRONLY | MPI_MODE_CREATE, MPI_INFO_NULL, &impl_->file);
  // Open is collective and its result is the same on every rank.
  if (code != MPI_SUCCESS) throw BadInputError("cannot open " + path + " on every rank: " + mpi_error_text(code));
  MPI_File_set_errhandler(impl_->file, MPI_ERRORS_RETURN);
}

ParallelFile::~ParallelFile() {
  if (impl_->file != MPI_FILE_NULL) MPI_File_close(&impl_->file);
}

void ParallelFile::write_at(std::uint64_t offset, const char* data, std::size_t size) {
  // MPI counts are ints: large pieces go in runs of 1 GiB.
  while (size > 0 && !impl_->failed) {
    const std::size_t run = std::min<std::size_t>(size, std::size_t(1) << 30);
    MPI_Status status;
    const int code = MPI_File_write_at(impl_->file, MPI_Offset(offset), data, int(run), MPI_CHAR, &status);
    if (code != MPI_SUCCESS) {
      impl_->failed = true;
      impl_->reason = mpi_error_text(code);
    }
    offset += run;
    data += run;
    size -= run;
  }
}

void ParallelFile::close() {
  if (impl_->file == MPI_FILE_NULL) return;
  const int sync = MPI_File_sync(impl_->file);
  if (sync != MPI_SUCCESS && !impl_->failed) impl_->failed = true, impl_->reason = mpi_error_text(sync);
  MPI_File_close(&impl_->file);
  const bool any_failed = comm_.max(std::uint64_t(impl_->failed)) != 0;
  if (any_failed)
    throw BadInputError("writing " + impl_->path + " failed" + (impl_->failed ? ": " + impl_->reason : " on another rank") +
                        "; check the disk space and permissions");
}

MpiSession::MpiSession(int& argc, char**& argv) {
  if (!launched_by_mpirun()) return;
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  started_ = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &world_.rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &world_.size_);
  MPI_Comm local;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, world_.rank_, MPI_INFO_NULL, &local);
  MPI_Comm_size(local, &local_ranks_);
  MPI_Comm_free(&local);
  log::set_rank(world_.rank_, world_.size_);
}

MpiSession::~MpiSession() {
  if (started_) MPI_Finalize();
}

int MpiSession::finish(int code) {
  if (!started_ || world_.size_ == 1) return code;
  MPI_Request request;
  MPI_Ibarrier(MPI_COMM_WORLD, &request);
  int done = 0;
  if (code == 0) {
    MPI_Wait(&request, MPI_STATUS_IGNORE);
    done = 1;
  } else {
    // Ranks that failed together get here together; give the slow ones time.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (!done && std::chrono::steady_clock::now() < deadline) {
      MPI_Test(&request, &done, MPI_STATUS_IGNORE);
      if (!done) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  if (!done) {
    if (world_.rank_ != 0 && !log::held_error().empty())
      std::fprintf(stderr, "%s: error: rank %d: %s\n", log::program().c_str(), world_.rank_, log::held_error().c_str());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, code);
  }
  const std::vector<std::uint64_t> codes = world_.gather_all(std::uint64_t(code));
  if (world_.rank_ != 0 && code != 0 && codes[0] == 0 && !log::held_error().empty())
    std::fprintf(stderr, "%s: error: rank %d: %s\n", log::program().c_str(), world_.rank_, log::held_error().c_str());
  return code;
}

}  // namespace lm
