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
// gigabytes). A regular file is mapped, not read into memory: its pages are
// the page cache's, so nothing is allocated, zeroed or copied for it — on this
// kind of virtual machine the kernel's zeroing of fresh pages was half of
// reading a mesh. Stdin, pipes and empty files are read as read_input_bytes
// reads them. Same errors as read_input_bytes. The bytes stay valid while the
// object lives; a file replaced by rename (as every levelmesh output is)
// keeps its old pages, but one truncated in place by another program while it
// is being read ends the process (SIGBUS).
class InputBytes {
 public:
  explicit InputBytes(const std::string& path);
  ~InputBytes();
  InputBytes(const InputBytes&) = delete;
  InputBytes& operator=(const InputBytes&) = delete;
  std::string_view view() const { return {data_, size_}; }

 private:
  std::string read_;  // what was read when the file could not be mapped
  const char* data_ = nullptr;
  std::size_t size_ = 0;
  void* map_ = nullptr;
};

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
