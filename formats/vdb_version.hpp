// vdb_version.hpp — light access to the OpenVDB and levelmesh-sdf format
// versions, for --version of tools whose mains must not include OpenVDB.
#pragma once

#include <string>

namespace lm {
// "OpenVDB 10.0.1 (file format 224), levelmesh-sdf 1".
std::string vdb_version_text();
}  // namespace lm
