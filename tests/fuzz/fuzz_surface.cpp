// fuzz_surface.cpp — libFuzzer target for the surface readers (formats/surface.hpp).
//
// Every input must either read or throw an lm::Error; any other exception, a
// crash, a sanitizer report, a leak or a hang is a finding. Each input is read
// under three names, since the extension steers format detection when the
// content alone does not decide.
//
//   clang++ -g -O1 -fsanitize=fuzzer,address -std=c++17 -I. tests/fuzz/fuzz_surface.cpp \
//       formats/stl.cpp formats/obj.cpp formats/surface_io.cpp -lz -o fuzz_surface
//   cp -r tests/fuzz/corpus/surface /tmp/corpus && ./fuzz_surface /tmp/corpus

#include <cstddef>
#include <cstdint>
#include <string>

#include "formats/surface.hpp"
#include "libcommon/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  lm::SurfaceReadOptions options;
  // A small inflate limit keeps gzip inputs fast; the limit path is exercised too.
  options.max_inflated_bytes = std::uint64_t{64} << 20;
  for (const char* name : {"<stdin>", "fuzz.stl", "fuzz.obj.gz"}) {
    try {
      const lm::Surface surface = lm::read_surface_from_bytes(bytes, name, options);
      // The reader's contract, checked so that a violation crashes.
      if (surface.triangles.empty() || surface.triangle_zone.size() != surface.triangles.size()) {
        __builtin_trap();
      }
      for (const auto& triangle : surface.triangles) {
        for (const std::uint32_t index : triangle) {
          if (index >= surface.vertices.size()) __builtin_trap();
        }
      }
      for (const std::uint32_t zone : surface.triangle_zone) {
        if (zone >= surface.zone_names.size()) __builtin_trap();
      }
    } catch (const lm::Error&) {
      // Expected for bad input.
    }
  }
  return 0;
}
