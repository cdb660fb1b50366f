#include "libcommon/io.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>

#include "libcommon/errors.hpp"
#include "libcommon/memory.hpp"

namespace lm {
namespace {

// Registry of pending temporaries that the signal handler may read: fixed-size
// storage and atomic flags only, because a handler may not allocate or lock.
constexpr int kSlots = 64;
constexpr int kPathMax = 4096;
char g_temp_paths[kSlots][kPathMax];
std::atomic<bool> g_temp_used[kSlots];

int register_temp(const std::string& path) {
  if (path.size() >= kPathMax) return -1;
  for (int i = 0; i < kSlots; ++i) {
    bool expected = false;
    if (g_temp_used[i].compare_exchange_strong(expected, true)) {
      // Publish the path before the handler can see the slot as complete: the
      // handler checks the flag, and an empty string makes unlink fail harmlessly.
      g_temp_paths[i][0] = '\0';
      std::memcpy(g_temp_paths[i], path.c_str(), path.size() + 1);
      return i;
    }
  }
  return -1;
}

void unregister_temp(int slot) {
  if (slot >= 0) g_temp_used[slot] = false;
}

extern "C" void cleanup_on_signal(int sig) {
  for (int i = 0; i < kSlots; ++i)
    if (g_temp_used[i].load()) ::unlink(g_temp_paths[i]);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

std::string errno_text() { return std::strerror(errno); }

}  // namespace

std::string display_name(const std::string& path) {
  return is_std_stream(path) ? std::string("<stdin>") : path;
}

std::string read_input_bytes(const std::string& path) {
  if (is_std_stream(path)) {
    std::ostringstream buffer;
    buffer << std::cin.rdbuf();
    return buffer.str();
  }
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    throw BadInputError(path + ": cannot open: " + errno_text() + "; check the path");
  if (S_ISDIR(st.st_mode))
    throw BadInputError(path + ": is a directory, not a file; give the file inside it");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BadInputError(path + ": cannot open: " + errno_text() + "; check permissions");
  std::string bytes;
  // Block reads: a 70 MB field through istreambuf_iterator costs a second. A
  // regular file is read straight into a buffer of its size; the loop below
  // then only confirms the end (or catches a file that grew).
  constexpr std::size_t kChunk = std::size_t{1} << 20;
  std::size_t used = 0;
  if (S_ISREG(st.st_mode) && st.st_size > 0) {
    // One allocation, with room for the final probe read (a second,
    // larger one cost octmesh 84 MB of peak memory later on).
    bytes.reserve(static_cast<std::size_t>(st.st_size) + kChunk);
    bytes.resize(static_cast<std::size_t>(st.st_size));
    in.read(&bytes[0], static_cast<std::streamsize>(bytes.size()));
    used = static_cast<std::size_t>(in.gcount());
  }
  while (in) {
    bytes.resize(used + kChunk);
    in.read(&bytes[used], static_cast<std::streamsize>(kChunk));
    used += static_cast<std::size_t>(in.gcount());
  }
  bytes.resize(used);
  if (in.bad()) throw BadInputError(path + ": read failed: " + errno_text());
  return bytes;
}

long long read_up_to(int fd, void* out, std::size_t n) {
  char* to = static_cast<char*>(out);
  std::size_t got = 0;
  while (got < n) {
    const ssize_t r = ::read(fd, to + got, std::min<std::size_t>(n - got, std::size_t{1} << 30));
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) return -1;
    if (r == 0) break;
    got += static_cast<std::size_t>(r);
  }
  return static_cast<long long>(got);
}

InputBytes::InputBytes(const std::string& path) {
  // Only a non-empty regular file is opened here (a FIFO is never opened
  // twice); anything else, or a file that cannot be opened or read whole,
  // goes to read_input_bytes, which reads it or says what is wrong.
  struct stat st {};
  const bool regular = !is_std_stream(path) && ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0;
  const int fd = regular ? ::open(path.c_str(), O_RDONLY | O_CLOEXEC) : -1;
  if (fd >= 0) {
    if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
      const std::size_t size = static_cast<std::size_t>(st.st_size);
      // Room for the file on whole 2 MiB pages, and one byte more to see
      // that the file ends where fstat said.
      constexpr std::size_t kHuge = std::size_t{1} << 21;
      const std::size_t length = (size + 1 + 2 * kHuge - 1) / kHuge * kHuge;
      void* map = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
      if (map != MAP_FAILED) {
        char* base = static_cast<char*>(map);
        char* aligned = reinterpret_cast<char*>((reinterpret_cast<std::uintptr_t>(base) + kHuge - 1) & ~(kHuge - 1));
        advise_huge_pages(aligned, length - std::size_t(aligned - base));
        if (read_up_to(fd, aligned, size + 1) == static_cast<long long>(size)) {  // a file that shrank or grew while being read is read again below
          map_ = map;
          map_length_ = length;
          data_ = aligned;
          size_ = size;
        } else {
          ::munmap(map, length);
        }
      }
    }
    ::close(fd);
    if (map_) return;
  }
  read_ = read_input_bytes(path);
  data_ = read_.data();
  size_ = read_.size();
}

InputBytes::~InputBytes() {
  if (map_) ::munmap(map_, map_length_);
}

void install_output_cleanup_handlers() {
  static std::atomic<bool> installed{false};
  if (installed.exchange(true)) return;
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) std::signal(sig, cleanup_on_signal);
}

AtomicOutput::AtomicOutput(const std::string& path, bool binary) : path_(path) {
  if (is_std_stream(path)) {
    if (binary && ::isatty(STDOUT_FILENO))
      throw UsageError("refusing to write binary data to a terminal; give -o FILE or redirect stdout");
    to_stdout_ = true;
    return;
  }
  // The temporary sits beside the target, so rename() stays within one file system.
  const auto slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
  const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  static std::atomic<int> counter{0};
  temp_path_ = dir + "." + base + ".tmp." + std::to_string(::getpid()) + "." +
               std::to_string(counter++);
  slot_ = register_temp(temp_path_);
  auto file = std::make_unique<std::ofstream>(temp_path_, std::ios::binary | std::ios::trunc);
  if (!*file) {
    const std::string reason = errno_text();
    unregister_temp(slot_);
    throw BadInputError(path + ": cannot create output: " + reason +
                        "; check that the folder exists and is writable");
  }
  file_ = std::move(file);
}

AtomicOutput::~AtomicOutput() {
  if (to_stdout_ || committed_) return;
  file_.reset();
  ::unlink(temp_path_.c_str());
  unregister_temp(slot_);
}

std::ostream& AtomicOutput::stream() { return to_stdout_ ? std::cout : *file_; }

void AtomicOutput::commit() {
  if (committed_) return;
  if (to_stdout_) {
    std::cout.flush();
    if (!std::cout) throw ResourceError("writing to stdout failed (closed pipe or full disk)");
    committed_ = true;
    return;
  }
  file_->flush();
  const bool ok = static_cast<bool>(*file_);
  static_cast<std::ofstream&>(*file_).close();
  if (!ok) throw ResourceError(path_ + ": writing failed: " + errno_text() + "; is the disk full?");
  // fsync so a crash after rename cannot leave an empty file under the final name.
  const int fd = ::open(temp_path_.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  if (::rename(temp_path_.c_str(), path_.c_str()) != 0)
    throw ResourceError(path_ + ": cannot move the finished output into place: " + errno_text());
  unregister_temp(slot_);
  committed_ = true;
}

void write_output_atomically(const std::string& path, const std::string& bytes, bool binary) {
  AtomicOutput out(path, binary);
  out.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.commit();
}

}  // namespace lm
