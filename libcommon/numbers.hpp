// numbers.hpp — numbers from command-line and script text, checked the same way in
// every tool: the whole text must be the number, and it must be finite.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace lm {

// Whether TEXT is exactly one number in strtod syntax, with no blanks around
// it; VALUE gets it (infinite on overflow). The core of parse_number(), for
// callers that report a bad field their own way (rsfit's table cells).
bool whole_number(const std::string& text, double& value);

// One finite number filling all of TEXT (strtod syntax, no locale surprises).
// WHAT names the field in the message, e.g. "cylinder: r". Throws UsageError.
double parse_number(const std::string& text, const std::string& what);

// Comma-separated finite numbers, at least one, no empty items ("1,2,3").
// Throws UsageError naming WHAT and the offending item.
std::vector<double> parse_number_list(const std::string& text, const std::string& what);

// TEXT made safe for a one-line message: control characters become '?', text
// longer than 80 characters is cut.
std::string shown(const std::string& text);

// A number for a message: 6 significant digits ("%.6g").
std::string shown_number(double value);

// A point for a message: "(x, y, z)", each as shown_number().
std::string shown_point(const std::array<double, 3>& p);

}  // namespace lm
