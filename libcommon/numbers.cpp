#include "libcommon/numbers.hpp"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "libcommon/errors.hpp"

namespace lm {

std::string shown(const std::string& text) {
  std::string out;
  for (unsigned char c : text) out += (std::isprint(c) ? static_cast<char>(c) : '?');
  if (out.size() > 80) out = out.substr(0, 77) + "...";
  return out;
}

bool whole_number(const std::string& text, double& value) {
  if (text.empty() || std::isspace(static_cast<unsigned char>(text[0]))) return false;
  errno = 0;
  char* end = nullptr;
  value = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size();
}

double parse_number(const std::string& text, const std::string& what) {
  if (text.empty()) throw UsageError(what + " is missing a number; write e.g. 0.5, -2 or 1e-3");
  double v = 0;
  if (!whole_number(text, v))
    throw UsageError(what + " '" + shown(text) + "' is not a number; write e.g. 0.5, -2 or 1e-3");
  // Underflow (ERANGE with a tiny result) is that tiny value; overflow is infinite.
  if (!std::isfinite(v))
    throw UsageError(what + " '" + shown(text) + "' is not a finite number; write a finite value such as 0.5");
  return v;
}

std::vector<double> parse_number_list(const std::string& text, const std::string& what) {
  if (text.empty()) throw UsageError(what + "= has no value; write numbers such as 0.5 or 1,2,3");
  std::vector<double> out;
  std::size_t start = 0;
  while (true) {
    const auto comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const std::string where = what + "=" + shown(text) + ": item " + std::to_string(out.size() + 1);
    if (item.empty())
      throw UsageError(where + " is empty; write comma-separated numbers without spaces (e.g. 1,2,3)");
    out.push_back(parse_number(item, where));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

std::string shown_number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", value);
  return text;
}

std::string shown_point(const std::array<double, 3>& p) {
  return "(" + shown_number(p[0]) + ", " + shown_number(p[1]) + ", " + shown_number(p[2]) + ")";
}

}  // namespace lm
