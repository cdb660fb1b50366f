// log.hpp — messages and progress on stderr, never on stdout (stdout carries data).
//
// Verbosity is process-wide and set once by the tool contract (-q, -v); libraries
// call the functions below and never decide on their own what to print.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace lm::log {

enum class Level : int { Quiet = 0, Normal = 1, Verbose = 2 };

void set_level(Level level);
Level level();
// The tool name that prefixes every message ("stl2sdf: ...").
void set_program(const std::string& name);
const std::string& program();

// Under mpirun (libcommon/parallel.hpp sets it): this process's rank and the
// number of ranks; 0 and 1 otherwise. Only rank 0 prints warnings, info and
// progress. Other ranks hold their errors back (held_error()): a failure all
// ranks share is printed once, by rank 0, and the session prints a held
// error only when rank 0 did not fail too.
void set_rank(int rank, int ranks);
int rank();
int ranks();
const std::string& held_error();

void error(const std::string& message);    // always printed (rank 0), even with -q
void warning(const std::string& message);  // printed unless -q
void info(const std::string& message);     // printed unless -q
void debug(const std::string& message);    // printed only with -v

// A progress bar for a long step. Drawn on stderr only when stderr is a terminal
// and the level is not Quiet; otherwise it costs one atomic add per advance().
// Thread-safe: many threads may advance() the same bar.
class Progress {
 public:
  Progress(const std::string& label, std::uint64_t total);
  ~Progress();  // finishes the bar (a final newline) if one was drawn
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void advance(std::uint64_t n = 1);
  // Moves the bar to DONE (for steps that report absolute progress).
  void reach(std::uint64_t done);

 private:
  void draw(std::uint64_t done);

  std::string label_;
  std::uint64_t total_;
  std::atomic<std::uint64_t> done_{0};
  std::atomic<std::int64_t> last_draw_ns_{0};
  bool enabled_;
  bool drawn_ = false;
};

// The process's peak resident memory so far (VmHWM, Linux), in bytes; 0 where
// the kernel does not say. For the memory figures of --report.
std::uint64_t peak_rss_bytes();

// Seconds of wall time since construction, for the timings of --report.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace lm::log
