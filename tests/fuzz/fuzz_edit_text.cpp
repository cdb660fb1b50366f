// fuzz_edit_text.cpp — libFuzzer target for the text readers of sdfedit and ffd
// (scripts: operations, tool specs, patterns; lattice moves files) and for the
// per-cell values files meshslice --values reads (formats/cell_values.hpp).
//
// Every input must either parse or throw an lm::Error; any other exception, a
// crash, a sanitizer report, a leak or a hang is a finding. The first byte picks
// the reader (mod 3), so one corpus serves all three.
//
//   clang++ -g -O1 -fsanitize=fuzzer,address -std=c++17 -I. -I/usr/include/eigen3 \
//       tests/fuzz/fuzz_edit_text.cpp tools/sdfedit/{operations,shapes,pattern}.cpp \
//       tools/ffd/lattice.cpp libcommon/{errors,numbers}.cpp formats/{zones,cell_values}.cpp -o fuzz_edit_text

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "formats/cell_values.hpp"
#include "libcommon/errors.hpp"
#include "tools/ffd/lattice.hpp"
#include "tools/sdfedit/operations.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    if (data[0] % 3 == 2) {
      // Every number parsed is one the text holds: at most one per two bytes.
      if (lm::parse_cell_values(text, "fuzz.txt").size() > (text.size() + 1) / 2) __builtin_trap();
    } else if (data[0] % 3 == 0) {
      for (const lm::EditOperation& op : lm::parse_script(text, "fuzz.sdfedit")) {
        // A parsed operation must be usable: finite numbers, copies placed.
        if (op.is_csg()) {
          if (op.tool.kind != lm::ShapeKind::Stl && op.tool.kind != lm::ShapeKind::Vdb &&
              !std::isfinite(op.tool.distance({0.1, 0.2, 0.3})))
            __builtin_trap();
          if (op.pattern && lm::pattern_frames(*op.pattern).size() != static_cast<std::size_t>(op.pattern->count))
            __builtin_trap();
        }
      }
    } else {
      lm::FfdLattice lattice({3, 3, 3}, {0, 0, 0}, {1, 1, 1});
      lm::apply_moves_file(lattice, text, "fuzz.moves");
      const lm::Vec3 y = lattice.map({0.5, 0.5, 0.5});
      lm::Vec3 x;
      if (!lattice.check_folding().folds) lattice.inverse(y, x, 1e-9);
    }
  } catch (const lm::Error&) {
    // the expected way to refuse input
  }
  return 0;
}
