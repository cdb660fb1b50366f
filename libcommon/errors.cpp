#include "libcommon/errors.hpp"

namespace lm {

const char* exit_code_table() {
  return "Exit status:\n"
         "  0  success\n"
         "  1  ran, output written, but a requested check failed\n"
         "  2  usage error (bad command line)\n"
         "  3  bad or unreadable input (no output written)\n"
         "  4  resource limit reached (memory, cell budget)\n"
         "  5  internal error (a bug: please report it)\n";
}

}  // namespace lm
