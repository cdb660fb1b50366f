// sdfedit.hpp — sculpt a levelmesh distance field with virtual tools.
//
// The library behind the sdfedit tool; light header (no OpenVDB). The grid-level
// engine is edit_grid.hpp; operations and their syntax are operations.hpp.
#pragma once

#include <string>
#include <vector>

#include "libcommon/tool.hpp"
#include "tools/sdfedit/operations.hpp"

namespace lm {

struct SdfeditOptions {
  std::vector<std::string> inputs;  // zero or one .vdb path; none or "-" is stdin
  std::string output = "-";         // .vdb path, "-" for stdout
  Tool::OrderedEvents events;       // operations in command-line order (--script expanded later)
  bool measure = false;             // volume and area in the report
};

// Declares sdfedit's options on TOOL, bound to OPTIONS.
void declare_sdfedit_options(Tool& tool, SdfeditOptions& options);

// Parses OPTIONS.events into operations, reading scripts. Throws UsageError (or
// BadInputError for a script) naming the source of a bad operation.
std::vector<EditOperation> sdfedit_operations(const SdfeditOptions& options);

// Runs sdfedit: reads, edits, writes atomically, fills ctx.report. Returns 0;
// throws lm::Error subclasses on failure.
int run_sdfedit(const SdfeditOptions& options, RunContext& ctx);

}  // namespace lm
