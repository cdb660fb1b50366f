// provenance.hpp — where an output came from: tool, version, command line and
// the SHA-256 of every input. Every writer stores one; a file made from files
// that carried their own provenance keeps theirs as its history, so the whole
// chain (stl2sdf → sdfedit → octmesh …) can be traced from the last file.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace lm {

struct InputRecord {
  std::string path;    // as given on the command line ("-" for stdin)
  std::string sha256;  // hex digest of the bytes read
};

struct Provenance {
  std::string tool;
  std::string version;       // levelmesh version
  std::string command_line;  // argv joined, shell-quoted where needed
  std::vector<InputRecord> inputs;
  // Provenance records of the inputs, oldest first, as JSON text each (opaque
  // here; formats store and return them unchanged).
  std::vector<std::string> history;

  void add_input(const std::string& path, std::string_view bytes);
  // The same, with the digest taken on a second thread while WORK (parsing
  // BYTES, say) runs on this one: a gigabyte mesh costs about a second of
  // SHA-256, hidden so behind the parse (a BackgroundSha256). WORK's
  // exception, if any, is rethrown once the hasher has let go of BYTES (the
  // input is then not recorded).
  void add_input_while(const std::string& path, std::string_view bytes, const std::function<void()>& work);

  // Records an input whose digest was taken elsewhere (e.g. while it was
  // streamed: formats/lmsh.cpp).
  void add_input_digest(const std::string& path, const std::string& sha256_hex);

  std::string to_json() const;                         // deterministic: no time stamps
  static Provenance from_json(const std::string& json);  // throws BadInputError when malformed
};

// argv joined into one line, quoting arguments that a shell would split.
std::string join_command_line(int argc, const char* const* argv);

}  // namespace lm
