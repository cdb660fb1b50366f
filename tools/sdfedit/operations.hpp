// operations.hpp — the edits sdfedit applies, parsed from the command line and from
// scripts. Light header (no OpenVDB).
//
// One operation is a name and an argument:
//   union|subtract|intersect TOOL [pattern PATTERN]
//                      CSG with a tool (tools/sdfedit/shapes.hpp gives TOOL's
//                      syntax); PATTERN (tools/sdfedit/pattern.hpp) makes N copies
//                      along a curve, each placed by its frame after the tool's own
//                      placement
//   offset D           grow the solid by D world units (negative shrinks)
//   smooth N           N steps of mean-curvature flow, then rebuild
//   rebuild            restore |grad phi| = 1 through the band
//   script FILE        the operations of FILE, one per line (command-line only)
// A script line is "[--]NAME ARGUMENT"; blank lines and '#' comments (a '#' at the
// start of a word) are skipped; errors name FILE:LINE.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "tools/sdfedit/pattern.hpp"
#include "tools/sdfedit/shapes.hpp"

namespace lm {

enum class EditKind { Union, Subtract, Intersect, Offset, Smooth, Rebuild };

struct EditOperation {
  EditKind kind = EditKind::Rebuild;
  ShapeSpec tool;                      // CSG: the tool
  std::optional<PatternSpec> pattern;  // CSG: copies of the tool along a curve
  double offset = 0;                   // offset: world units, positive grows
  int iterations = 0;                  // smooth: flow steps
  std::string source;                  // "command line" or "FILE:LINE", for messages
  std::string text;                    // the operation as written, for reports

  bool is_csg() const { return kind == EditKind::Union || kind == EditKind::Subtract ||
                               kind == EditKind::Intersect; }
};

// The operation names (without "--").
const std::vector<std::string>& edit_operation_names();

// Parses one operation. NAME is an operation name other than "script". Throws
// UsageError "SOURCE: message" for anything that does not parse.
EditOperation parse_operation(const std::string& name, const std::string& argument,
                              const std::string& source);

// Parses a script's TEXT (NAME: its path, for messages). Throws BadInputError
// "NAME:LINE: message" for a line that does not parse.
std::vector<EditOperation> parse_script(const std::string& text, const std::string& name);

// The zone name a CSG operation's tool surface becomes: its zone= or, when absent,
// the tool's kind ("cylinder", or the file stem for stl/vdb tools).
std::string tool_zone_name(const EditOperation& op);

}  // namespace lm
