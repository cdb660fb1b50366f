#include "libcommon/version.hpp"

#ifndef LM_VERSION
#error "LM_VERSION must be defined by the build"
#endif

namespace lm {

const char* levelmesh_version() { return LM_VERSION; }

std::string dependency_versions() {
  return std::string("built with ") + "g++ " + __VERSION__ + "\n";
}

}  // namespace lm
