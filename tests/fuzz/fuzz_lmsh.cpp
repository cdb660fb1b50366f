// fuzz_lmsh.cpp — libFuzzer target for the LMSH reader (formats/lmsh.hpp).
//
// Every input must either read or throw an lm::Error; any other exception, a
// crash, a sanitizer report, a leak or a hang is a finding. A mesh that reads
// must keep the reader's contract (mesh_problem() is empty) and must write back
// (no InternalError) and read back to the same bytes. The same bytes streamed
// from a file (read_lmsh of a regular file, its digest on a second thread)
// must give the same outcome: the same mesh and the input's SHA-256, or the
// same message but for the file's name (checked for one input in 64).
//
//   clang++ -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -I. tests/fuzz/fuzz_lmsh.cpp \
//       formats/lmsh.cpp formats/zones.cpp formats/crc32.cpp libcommon/errors.cpp libcommon/io.cpp libcommon/memory.cpp \
//       libcommon/provenance.cpp libcommon/sha256.cpp -lz -o fuzz_lmsh
//   cp -r tests/fuzz/corpus/lmsh /tmp/corpus && ./fuzz_lmsh /tmp/corpus

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>

#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/provenance.hpp"
#include "libcommon/sha256.hpp"

namespace {

// The outcome of one read: the mesh's bytes, or the message after "NAME: ".
struct Outcome {
  bool read = false;
  std::string text;
};

template <typename Read>
Outcome outcome_of(const std::string& name, const Read& read) {
  Outcome o;
  try {
    o.text = lm::write_lmsh_bytes(read());
    o.read = true;
  } catch (const lm::Error& e) {
    const std::string message = e.what();
    o.text = message.rfind(name + ": ", 0) == 0 ? message.substr(name.size() + 2) : "(no name) " + message;
  }
  return o;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  lm::Mesh mesh;
  bool read = true;
  try {
    mesh = lm::read_lmsh_bytes(bytes, "fuzz.lmsh");
  } catch (const lm::Error&) {
    read = false;  // expected for bad input
  }
  if (read) {
    // The reader's contract, checked so that a violation crashes.
    if (!lm::mesh_problem(mesh).empty()) __builtin_trap();
    // What was read must serialise (an InternalError here escapes: a finding) and
    // re-read to the same mesh bytes.
    const std::string written = lm::write_lmsh_bytes(mesh);
    if (lm::write_lmsh_bytes(lm::read_lmsh_bytes(written, "rewritten.lmsh")) != written) __builtin_trap();
  }
  // Streamed from a file: the same outcome as from memory. For one input in
  // 64, picked by a hash of its bytes (the same input, the same choice): a
  // file written and read (and a hashing thread started) costs about a
  // hundred times the parse in memory, and checked for every input the
  // fuzzer ran 11 thousand inputs in its 45 s instead of a million.
  if (size == 0) return 0;  // an empty file is read as stdin is, not streamed
  std::uint64_t hash = 1469598103934665603ULL;  // FNV-1a
  for (std::size_t i = 0; i < size; ++i) hash = (hash ^ data[i]) * 1099511628211ULL;
  if (hash % 64 != 0) return 0;
  // One file per fuzzing process, removed when it ends (libFuzzer exits
  // through exit(), which runs static destructors).
  static const struct TempFile {
    std::string path = "/tmp/fuzz_lmsh_" + std::to_string(::getpid()) + ".lmsh";
    ~TempFile() { std::remove(path.c_str()); }
  } file;
  const std::string& path = file.path;
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), std::streamsize(size));
  const Outcome from_memory = outcome_of("fuzz.lmsh", [&] { return lm::read_lmsh_bytes(bytes, "fuzz.lmsh"); });
  lm::Provenance provenance;
  const Outcome from_file = outcome_of(path, [&] { return lm::read_lmsh(path, provenance); });
  if (from_memory.read != from_file.read || from_memory.text != from_file.text) __builtin_trap();
  if (from_file.read &&
      (provenance.inputs.size() != 1 || provenance.inputs[0].sha256 != lm::sha256_hex(bytes.data(), bytes.size())))
    __builtin_trap();
  return 0;
}
