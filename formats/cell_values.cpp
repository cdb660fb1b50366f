#include "formats/cell_values.hpp"

#include <cctype>

#include "libcommon/errors.hpp"
#include "libcommon/numbers.hpp"

namespace lm {

std::vector<double> parse_cell_values(const std::string& text, const std::string& name) {
  std::vector<double> values;
  std::size_t line = 1, i = 0;
  const auto blank = [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; };
  while (i < text.size()) {
    const char c = text[i];
    if (c == '\n') {
      ++line, ++i;
    } else if (blank(c)) {
      ++i;
    } else if (c == '#') {
      while (i < text.size() && text[i] != '\n') ++i;
    } else {
      std::size_t end = i;
      while (end < text.size() && !blank(text[end]) && text[end] != '#') ++end;
      const std::string word = text.substr(i, end - i);
      double x = 0;
      if (!whole_number(word, x))
        throw BadInputError(name + " line " + std::to_string(line) + ": '" + shown(word) +
                            "' is not a number; the file holds one number per cell, in the mesh's cell order "
                            "(nan for none)");
      values.push_back(x);
      i = end;
    }
  }
  return values;
}

}  // namespace lm
