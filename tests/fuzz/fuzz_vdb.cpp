// Fuzz target for the levelmesh .vdb reader (formats/vdb_file.cpp): any input
// must either read or throw lm::Error — never crash, hang or exhaust memory.
#include <cstddef>
#include <cstdint>
#include <string>

#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    lm::read_sdf_bytes(std::string(reinterpret_cast<const char*>(data), size), "fuzz.vdb");
  } catch (const lm::Error&) {
  }
  return 0;
}
