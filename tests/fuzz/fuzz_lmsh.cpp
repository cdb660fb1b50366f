// fuzz_lmsh.cpp — libFuzzer target for the LMSH reader (formats/lmsh.hpp).
//
// Every input must either read or throw an lm::Error; any other exception, a
// crash, a sanitizer report, a leak or a hang is a finding. A mesh that reads
// must keep the reader's contract (mesh_problem() is empty) and must write back
// (no InternalError) and read back to the same bytes.
//
//   clang++ -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -I. tests/fuzz/fuzz_lmsh.cpp \
//       formats/lmsh.cpp formats/zones.cpp formats/crc32.cpp libcommon/errors.cpp libcommon/io.cpp libcommon/memory.cpp \
//       libcommon/provenance.cpp libcommon/sha256.cpp -lz -o fuzz_lmsh
//   cp -r tests/fuzz/corpus/lmsh /tmp/corpus && ./fuzz_lmsh /tmp/corpus

#include <cstddef>
#include <cstdint>
#include <string>

#include "formats/lmsh.hpp"
#include "libcommon/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  lm::Mesh mesh;
  try {
    mesh = lm::read_lmsh_bytes(bytes, "fuzz.lmsh");
  } catch (const lm::Error&) {
    return 0;  // expected for bad input
  }
  // The reader's contract, checked so that a violation crashes.
  if (!lm::mesh_problem(mesh).empty()) __builtin_trap();
  // What was read must serialise (an InternalError here escapes: a finding) and
  // re-read to the same mesh bytes.
  const std::string written = lm::write_lmsh_bytes(mesh);
  if (lm::write_lmsh_bytes(lm::read_lmsh_bytes(written, "rewritten.lmsh")) != written) __builtin_trap();
  return 0;
}
