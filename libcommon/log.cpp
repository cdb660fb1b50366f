#include "libcommon/log.hpp"

#include <fstream>
#include <string>

#include <unistd.h>

#include <cstdio>
#include <mutex>

namespace lm::log {
namespace {
std::atomic<int> g_level{static_cast<int>(Level::Normal)};
std::string g_program = "levelmesh";
std::mutex g_mutex;  // one line at a time, even from worker threads
int g_rank = 0, g_ranks = 1;
std::string g_held_error;

void print(const char* kind, const std::string& message) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "%s: %s%s\n", g_program.c_str(), kind, message.c_str());
}
}  // namespace

void set_level(Level level) { g_level = static_cast<int>(level); }
Level level() { return static_cast<Level>(g_level.load()); }
void set_program(const std::string& name) { g_program = name; }
const std::string& program() { return g_program; }

void set_rank(int rank, int ranks) {
  g_rank = rank;
  g_ranks = ranks;
}
int rank() { return g_rank; }
int ranks() { return g_ranks; }
const std::string& held_error() { return g_held_error; }

void error(const std::string& message) {
  if (g_rank == 0) {
    print("error: ", message);
  } else {
    std::lock_guard<std::mutex> lock(g_mutex);
    g_held_error = message;
  }
}
void warning(const std::string& message) {
  if (g_rank == 0 && level() >= Level::Normal) print("warning: ", message);
}
void info(const std::string& message) {
  if (g_rank == 0 && level() >= Level::Normal) print("", message);
}
void debug(const std::string& message) {
  if (g_rank == 0 && level() >= Level::Verbose) print("", message);
}

Progress::Progress(const std::string& label, std::uint64_t total)
    : label_(label), total_(total == 0 ? 1 : total),
      enabled_(g_rank == 0 && level() >= Level::Normal && isatty(STDERR_FILENO)) {}

Progress::~Progress() {
  if (!enabled_) return;
  draw(total_);
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fputc('\n', stderr);
}

void Progress::advance(std::uint64_t n) {
  const std::uint64_t done = done_.fetch_add(n) + n;
  if (!enabled_) return;
  // Redraw at most ten times a second, so a bar never slows the work it reports.
  const std::int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                               std::chrono::steady_clock::now().time_since_epoch())
                               .count();
  std::int64_t last = last_draw_ns_.load();
  if (now - last < 100'000'000) return;
  if (!last_draw_ns_.compare_exchange_strong(last, now)) return;
  draw(done);
}

void Progress::reach(std::uint64_t done) {
  const std::uint64_t before = done_.load();
  if (done > before) advance(done - before);
}

void Progress::draw(std::uint64_t done) {
  if (done > total_) done = total_;
  const int width = 30;
  const int filled = static_cast<int>(width * done / total_);
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "\r%s: %-20s [", g_program.c_str(), label_.c_str());
  for (int i = 0; i < width; ++i) std::fputc(i < filled ? '#' : '.', stderr);
  std::fprintf(stderr, "] %3d%%", static_cast<int>(100 * done / total_));
  std::fflush(stderr);
  drawn_ = true;
}

std::uint64_t peak_rss_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;  // "VmHWM:  1234 kB"
  }
  return 0;
}

}  // namespace lm::log
