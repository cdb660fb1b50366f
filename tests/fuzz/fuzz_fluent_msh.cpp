// fuzz_fluent_msh.cpp — libFuzzer target for the FLUENT .msh reader (formats/fluent_msh_read.hpp).
//
// Every input must either read or throw an lm::Error; anything else (another
// exception, a crash, a sanitizer report, a leak, a hang) is a finding. A mesh
// that reads must keep the reader's contract (mesh_problem() is empty) and must
// go through our writer and back to the same counts.

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "formats/fluent_msh.hpp"
#include "formats/fluent_msh_read.hpp"
#include "libcommon/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  lm::Mesh mesh;
  try {
    mesh = lm::read_fluent_msh_bytes(bytes, "fuzz.msh");
  } catch (const lm::Error&) {
    return 0;  // expected for bad input
  }
  if (!lm::mesh_problem(mesh).empty()) __builtin_trap();
  std::ostringstream out;
  lm::write_fluent_msh(mesh, out, lm::FluentWriteOptions{}, lm::fluent_zone_names(mesh));
  const lm::Mesh again = lm::read_fluent_msh_bytes(out.str(), "rewritten.msh");
  if (again.nodes.size() != mesh.nodes.size() || again.face_count() != mesh.face_count() ||
      again.cell_count() != mesh.cell_count())
    __builtin_trap();
  return 0;
}
