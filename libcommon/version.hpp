// version.hpp — the versions that --version reports and provenance records.
#pragma once

#include <string>

namespace lm {

// levelmesh release, e.g. "0.1.0" (from the top-level CMake project()).
const char* levelmesh_version();
// Versions of the libraries a tool was built against, one "name version" per line.
std::string dependency_versions();

}  // namespace lm
