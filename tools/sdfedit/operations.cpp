#include "tools/sdfedit/operations.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "formats/zones.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/numbers.hpp"

namespace lm {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

double parse_offset(const std::string& text) {
  return parse_number(trim(text), "offset: the distance (world units, e.g. offset 0.2)");
}

int parse_iterations(const std::string& text) {
  const std::string t = trim(text);
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(t.c_str(), &end, 10);
  if (t.empty() || *end != '\0' || errno == ERANGE || v < 1 || v > 1000)
    throw UsageError("smooth: '" + t + "' is not a step count; give a whole number from 1 to 1000");
  return static_cast<int>(v);
}

// Splits "TOOL [pattern PATTERN]" at the word "pattern".
void split_pattern(const std::string& argument, std::string& tool, std::string& pattern,
                   bool& has_pattern) {
  std::istringstream words(argument);
  std::string word;
  has_pattern = false;
  while (words >> word) {
    if (word == "pattern" && !has_pattern) {
      has_pattern = true;
      continue;
    }
    std::string& into = has_pattern ? pattern : tool;
    into += (into.empty() ? "" : " ") + word;
  }
}

}  // namespace

const std::vector<std::string>& edit_operation_names() {
  static const std::vector<std::string> names = {"union",  "subtract", "intersect",
                                                 "offset", "smooth",   "rebuild"};
  return names;
}

EditOperation parse_operation(const std::string& name, const std::string& argument,
                              const std::string& source) {
  EditOperation op;
  op.source = source;
  op.text = trim(name + " " + argument);
  try {
    if (name == "union" || name == "subtract" || name == "intersect") {
      op.kind = name == "union" ? EditKind::Union : name == "subtract" ? EditKind::Subtract
                                                                       : EditKind::Intersect;
      std::string tool, pattern;
      bool has_pattern = false;
      split_pattern(argument, tool, pattern, has_pattern);
      if (tool.empty())
        throw UsageError(name + " needs a tool, e.g. " + name + " 'sphere r=1 at=0,0,0'");
      op.tool = parse_shape(tool);
      if (has_pattern) op.pattern = parse_pattern(pattern);
    } else if (name == "offset") {
      op.kind = EditKind::Offset;
      op.offset = parse_offset(argument);
    } else if (name == "smooth") {
      op.kind = EditKind::Smooth;
      op.iterations = parse_iterations(argument);
    } else if (name == "rebuild") {
      op.kind = EditKind::Rebuild;
      if (!trim(argument).empty())
        throw UsageError("rebuild takes no argument (got '" + trim(argument) + "')");
    } else {
      throw UsageError("unknown operation '" + name +
                       "'; use union, subtract, intersect, offset, smooth or rebuild");
    }
  } catch (const UsageError& e) {
    throw UsageError(source + ": " + e.what());
  }
  return op;
}

std::vector<EditOperation> parse_script(const std::string& text, const std::string& name) {
  std::vector<EditOperation> ops;
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    // A comment starts with a '#' at the start of a word.
    for (std::size_t i = 0; i < line.size(); ++i)
      if (line[i] == '#' && (i == 0 || line[i - 1] == ' ' || line[i - 1] == '\t')) {
        line.resize(i);
        break;
      }
    line = trim(line);
    if (line.empty()) continue;
    const auto space = line.find_first_of(" \t");
    std::string op_name = line.substr(0, space);
    const std::string argument = space == std::string::npos ? "" : line.substr(space + 1);
    if (op_name.rfind("--", 0) == 0) op_name = op_name.substr(2);
    const std::string where = name + ":" + std::to_string(number);
    if (op_name == "script")
      throw BadInputError(where + ": scripts cannot include scripts; list the operations here");
    try {
      ops.push_back(parse_operation(op_name, argument, where));
    } catch (const UsageError& e) {
      throw BadInputError(e.what());
    }
  }
  return ops;
}

std::string tool_zone_name(const EditOperation& op) {
  if (!op.tool.zone.empty()) return op.tool.zone;
  if (op.tool.kind == ShapeKind::Stl || op.tool.kind == ShapeKind::Vdb)
    return zone_name_from_path(op.tool.path);
  return op.tool.kind_name;
}

}  // namespace lm
