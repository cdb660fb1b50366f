// io.hpp — reading inputs and writing outputs the way every tool must.
//
// Inputs: a path, or "-" for stdin, read whole into memory (tools that need
// random access get it for free, and the bytes are hashed for provenance).
// Outputs: atomic. Data goes to a temporary file beside the target, which is
// renamed over the target only by commit(); a failed, thrown-out-of or killed
// tool leaves nothing behind (SIGINT/SIGTERM remove pending temporaries), so
// Make never takes a half-written file as up to date.
#pragma once

#include <cstdio>
#include <memory>
#include <ostream>
#include <string>
#include <string_view>

namespace lm {

// True for the names that mean stdin/stdout.
inline bool is_std_stream(const std::string& path) { return path.empty() || path == "-"; }

// Whole content of PATH ("-" or "": stdin). Throws BadInputError naming the path
// when it cannot be opened or read, and when it is a directory.
std::string read_input_bytes(const std::string& path);

// The whole content of an input, for the readers of big files (meshes of
// gigabytes). A regular file is read into memory on 2 MiB pages. Why: on
// this kind of virtual machine every 4 KiB page a process touches for the
// first time costs microseconds in the hypervisor (shadow page tables), so a
// mapping of the file's own (4 KiB) page-cache pages cost about a second per
// 1.3 GB on its first pass in every process, while reading the same bytes
// into huge pages takes 0.22 s (measured: zlib's CRC-32 over the mapping, 1.03 s
// on the first pass and 0.22 s on the next; read() into advised memory 0.22 s,
// then 0.22 s per pass). Stdin, pipes and empty files are read as
// read_input_bytes reads them, and so is a file whose size changes while it
// is read. Same errors as read_input_bytes. The bytes stay valid while the
// object lives.
class InputBytes {
 public:
  explicit InputBytes(const std::string& path);
  ~InputBytes();
  InputBytes(const InputBytes&) = delete;
  InputBytes& operator=(const InputBytes&) = delete;
  std::string_view view() const { return {data_, size_}; }

 private:
  std::string read_;  // what was read when the file could not be read whole into MAP_
  const char* data_ = nullptr;
  std::size_t size_ = 0;
  void* map_ = nullptr;  // the file's bytes on huge pages, MAP_LENGTH_ bytes
  std::size_t map_length_ = 0;
};

// Reads from FD into OUT until N bytes are in or the file ends, retrying
// reads that a signal interrupted. The bytes read, or -1 on an error (errno
// says which). For the readers that stream a regular file.
long long read_up_to(int fd, void* out, std::size_t n);

// Name to show in messages: the path, or "<stdin>".
std::string display_name(const std::string& path);

// Installs SIGINT/SIGTERM/SIGHUP handlers that delete every pending temporary
// output, then end the process with the signal's default action. Idempotent.
void install_output_cleanup_handlers();

// One output file written atomically. "-" or "" writes to stdout (streamed, since
// a pipe cannot be renamed); binary data is refused when stdout is a terminal.
class AtomicOutput {
 public:
  // binary: the content is not text (refused on a terminal).
  explicit AtomicOutput(const std::string& path, bool binary = true);
  ~AtomicOutput();  // without commit(): the temporary is removed
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  std::ostream& stream();
  // Flushes, syncs and renames into place (or flushes stdout). Throws
  // BadInputError/ResourceError with the reason when the disk refuses.
  void commit();
  const std::string& path() const { return path_; }
  const std::string& temporary_path() const { return temp_path_; }

 private:
  std::string path_;
  std::string temp_path_;
  int slot_ = -1;  // index in the signal-cleanup registry
  std::unique_ptr<std::ostream> file_;
  bool to_stdout_ = false;
  bool committed_ = false;
};

// Convenience: writes bytes to PATH atomically.
void write_output_atomically(const std::string& path, const std::string& bytes, bool binary);

}  // namespace lm
