#include "tools/rsfit/rsfit.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <set>

#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/provenance.hpp"
#include "libcommon/version.hpp"

namespace lm {

namespace {

constexpr std::size_t kMaxParameters = 4;
// Relative pivot size below which the QR counts a column as dependent. The
// scaled columns hold values in [-1, 1], so exact dependence shows as pivots of
// about 1e-16; 1e-10 also refuses designs so close to singular that the
// coefficients would be noise.
constexpr double kRankThreshold = 1e-10;

bool is_blank(char c) { return c == ' ' || c == '\t'; }

std::string trimmed(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && is_blank(s[b])) ++b;
  while (e > b && is_blank(s[e - 1])) --e;
  return s.substr(b, e - b);
}

std::string joined(const std::vector<std::string>& items, const std::string& separator = ", ") {
  std::string out;
  for (const auto& s : items) out += (out.empty() ? "" : separator) + s;
  return out;
}

// "7, 12, 19" (the first 20, then "...").
std::string line_list(const std::vector<std::size_t>& lines) {
  std::string out;
  for (std::size_t i = 0; i < lines.size() && i < 20; ++i) out += (i ? ", " : "") + std::to_string(lines[i]);
  if (lines.size() > 20) out += ", ...";
  return out;
}

// A finite number filling all of TEXT (blanks around it allowed), else false.
bool finite_number(const std::string& text, double& value) {
  return whole_number(trimmed(text), value) && std::isfinite(value);
}

}  // namespace

// ---------------------------------------------------------------- the table

CsvTable parse_csv(const std::string& text, const std::string& name) {
  CsvTable table;
  std::size_t i = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
  const std::size_t n = text.size();
  std::size_t line = 1, header_line = 0;
  bool have_header = false;
  while (i < n) {
    const std::size_t row_line = line;
    std::vector<std::string> fields;
    bool any_quoted = false;
    for (;;) {
      std::string field;
      std::size_t j = i;
      while (j < n && is_blank(text[j])) ++j;
      if (j < n && text[j] == '"') {
        any_quoted = true;
        i = j + 1;
        for (;;) {
          if (i >= n)
            throw BadInputError(name + ": line " + std::to_string(row_line) + ": field " +
                                std::to_string(fields.size() + 1) +
                                " opens a quote that is never closed; close it, or write a quote inside "
                                "a quoted field as \"\"");
          const char c = text[i];
          if (c == '"') {
            if (i + 1 < n && text[i + 1] == '"') {
              field += '"';
              i += 2;
              continue;
            }
            ++i;
            break;
          }
          if (c == '\n') ++line;
          field += c;
          ++i;
        }
        while (i < n && is_blank(text[i])) ++i;
        if (i < n && text[i] != ',' && text[i] != '\n' && text[i] != '\r')
          throw BadInputError(name + ": line " + std::to_string(line) + ": text after the closing quote of field " +
                              std::to_string(fields.size() + 1) +
                              "; quote the whole field, writing a quote inside it as \"\"");
      } else {
        while (i < n && text[i] != ',' && text[i] != '\n' && text[i] != '\r') field += text[i++];
        field = trimmed(field);
      }
      fields.push_back(std::move(field));
      if (i < n && text[i] == ',') {
        ++i;
        continue;
      }
      // The end of the record: LF, CRLF, a lone CR, or the end of the text.
      if (i < n && text[i] == '\r') ++i;
      if (i < n && text[i] == '\n') ++i;
      ++line;
      break;
    }
    if (fields.size() == 1 && !any_quoted && fields[0].empty()) continue;  // a blank line
    if (!have_header) {
      table.header = std::move(fields);
      header_line = row_line;
      have_header = true;
      continue;
    }
    if (fields.size() != table.header.size())
      throw BadInputError(name + ": line " + std::to_string(row_line) + " has " + std::to_string(fields.size()) +
                          " fields but the header (line " + std::to_string(header_line) + ") has " +
                          std::to_string(table.header.size()) +
                          "; fix the row, quoting any field that holds a comma");
    table.rows.push_back({row_line, std::move(fields)});
  }
  if (!have_header)
    throw BadInputError(name + ": the table is empty; rsfit needs a header row naming the columns, then one "
                               "row per case");
  return table;
}

Samples select_samples(const CsvTable& table, const std::vector<std::string>& parameters,
                       const std::string& response, const std::string& name) {
  auto column = [&](const std::string& wanted, const char* option) {
    std::size_t found = table.header.size();
    for (std::size_t c = 0; c < table.header.size(); ++c) {
      if (table.header[c] != wanted) continue;
      if (found != table.header.size())
        throw BadInputError(name + ": column '" + shown(wanted) + "' appears twice in the header (columns " +
                            std::to_string(found + 1) + " and " + std::to_string(c + 1) + "); rename one");
      found = c;
    }
    if (found == table.header.size()) {
      std::vector<std::string> have;
      for (const auto& h : table.header) have.push_back("'" + shown(h) + "'");
      throw UsageError(std::string(option) + ": " + name + " has no column '" + shown(wanted) +
                       "'; its columns are " + joined(have));
    }
    return found;
  };
  std::vector<std::size_t> x_columns;
  for (const auto& p : parameters) x_columns.push_back(column(p, "--x"));
  const std::size_t y_column = column(response, "--y");

  Samples s;
  s.parameters = parameters;
  s.response = response;
  std::vector<double> x(parameters.size());
  for (const CsvRow& row : table.rows) {
    bool usable = true;
    for (std::size_t k = 0; k < x_columns.size() && usable; ++k) usable = finite_number(row.fields[x_columns[k]], x[k]);
    double y = 0;
    usable = usable && finite_number(row.fields[y_column], y);
    if (!usable) {
      s.left_out.push_back(row.line);
      continue;
    }
    s.x.push_back(x);
    s.y.push_back(y);
    s.lines.push_back(row.line);
  }
  return s;
}

// ---------------------------------------------------------------- the fit

namespace {

// The p term values of a full quadratic at U (k values), in quadratic_terms() order.
void term_values(const double* u, std::size_t k, double* out) {
  std::size_t t = 0;
  out[t++] = 1;
  for (std::size_t i = 0; i < k; ++i) out[t++] = u[i];
  for (std::size_t i = 0; i < k; ++i)
    for (std::size_t j = i; j < k; ++j) out[t++] = u[i] * u[j];
}

constexpr std::size_t term_count(std::size_t k) { return (k + 1) * (k + 2) / 2; }

// The first column of A that is a combination of the columns before it (A's
// column count when there is none): the term that cannot be determined, found
// by growing the set of columns one at a time, so that the answer follows the
// terms' order rather than the QR's pivoting.
Eigen::Index first_dependent_column(const Eigen::MatrixXd& a) {
  for (Eigen::Index j = 0; j < a.cols(); ++j) {
    Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a.leftCols(j + 1));
    qr.setThreshold(kRankThreshold);
    if (qr.rank() < j + 1) return j;
  }
  return a.cols();
}

}  // namespace

std::vector<std::string> quadratic_terms(const std::vector<std::string>& p) {
  std::vector<std::string> t{"1"};
  for (const auto& name : p) t.push_back(name);
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i; j < p.size(); ++j) t.push_back(i == j ? p[i] + "^2" : p[i] + "*" + p[j]);
  return t;
}

QuadraticFit fit_quadratic(const std::vector<std::vector<double>>& x, const std::vector<double>& y,
                           const std::vector<std::string>& parameters, const std::string& name) {
  const std::size_t k = parameters.size(), n = y.size(), p = term_count(k);
  if (k < 1 || k > kMaxParameters || x.size() != n)
    throw InternalError("fit_quadratic: " + std::to_string(k) + " parameters, " + std::to_string(x.size()) +
                        " rows of x for " + std::to_string(n) + " values of y");
  for (const auto& row : x)
    if (row.size() != k) throw InternalError("fit_quadratic: a row of x has the wrong length");
  const std::string prefix = name.empty() ? "" : name + ": ";
  if (n == 0)
    throw BadInputError(prefix + "no usable rows to fit (every row's parameters or response are empty or not "
                                 "numbers); run the cases, or check --x and --y");

  QuadraticFit fit;
  fit.parameters = parameters;
  fit.terms = quadratic_terms(parameters);
  for (std::size_t i = 0; i < k; ++i) {
    std::set<double> values;
    for (const auto& row : x) values.insert(row[i]);
    fit.lo.push_back(*values.begin());
    fit.hi.push_back(*values.rbegin());
    fit.distinct.push_back(values.size());
    if (values.size() < 3) {
      std::string listed;
      for (double v : values) listed += (listed.empty() ? "" : " and ") + shown_number(v);
      throw BadInputError(prefix + "parameter '" + shown(parameters[i]) + "' has only " +
                          std::to_string(values.size()) + " distinct value" + (values.size() == 1 ? "" : "s") +
                          " (" + listed + ") among the " + std::to_string(n) + " rows used, so the term " +
                          shown(values.size() == 1 ? parameters[i] : parameters[i] + "^2") +
                          " cannot be determined; each parameter needs at least 3 distinct values");
    }
    // Scaling onto [-1, 1] makes the columns of the design matrix comparable
    // whatever the units (holes ~ 10, depth ~ 1e-3 m), which is what the QR's
    // rank decision and accuracy need.
    fit.centre.push_back(0.5 * (fit.lo[i] + fit.hi[i]));
    fit.half_range.push_back(0.5 * (fit.hi[i] - fit.lo[i]));
  }

  Eigen::MatrixXd a(n, p);
  Eigen::VectorXd b(n);
  std::vector<double> u(k), row(p);
  for (std::size_t r = 0; r < n; ++r) {
    for (std::size_t i = 0; i < k; ++i) u[i] = (x[r][i] - fit.centre[i]) / fit.half_range[i];
    term_values(u.data(), k, row.data());
    for (std::size_t t = 0; t < p; ++t) a(r, t) = row[t];
    b(r) = y[r];
  }
  const auto undetermined = [&] { return shown(fit.terms[static_cast<std::size_t>(first_dependent_column(a))]); };
  if (n < p)
    throw BadInputError(prefix + "only " + std::to_string(n) + " usable rows for the " + std::to_string(p) +
                        " terms of a full quadratic in " + std::to_string(k) + " parameter" + (k == 1 ? "" : "s") +
                        ", so the term " + undetermined() + " cannot be determined; run at least " +
                        std::to_string(p) + " cases (each parameter needs at least 3 distinct values)");
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  qr.setThreshold(kRankThreshold);
  if (qr.rank() < static_cast<Eigen::Index>(p))
    throw BadInputError(prefix + "the samples cannot determine the term " + undetermined() +
                        ": over these rows it is a combination of the terms before it; each parameter needs "
                        "at least 3 distinct values, spread so that the samples do not lie on one curve");
  const Eigen::VectorXd c = qr.solve(b);
  fit.scaled.assign(c.data(), c.data() + p);

  // Back to raw units: u_i = s_i x_i + t_i with s_i = 1/h_i, t_i = -c_i/h_i;
  // expanding every product gives the raw coefficients exactly (in long double,
  // so the sums lose less than the double result can show).
  std::vector<long double> raw(p, 0.0L), s(k), t(k);
  for (std::size_t i = 0; i < k; ++i) {
    s[i] = 1.0L / fit.half_range[i];
    t[i] = -static_cast<long double>(fit.centre[i]) / fit.half_range[i];
  }
  std::size_t term = 0;
  raw[0] += c(term++);
  for (std::size_t i = 0; i < k; ++i, ++term) {
    raw[1 + i] += c(term) * s[i];
    raw[0] += c(term) * t[i];
  }
  for (std::size_t i = 0; i < k; ++i)
    for (std::size_t j = i; j < k; ++j, ++term) {
      const long double q = c(term);
      raw[term] += q * s[i] * s[j];
      raw[1 + i] += q * s[i] * t[j];
      raw[1 + j] += q * t[i] * s[j];
      raw[0] += q * t[i] * t[j];
    }
  for (long double v : raw) fit.coefficients.push_back(static_cast<double>(v));

  const Eigen::VectorXd f = a * c;
  double mean = 0, ss_res = 0, ss_tot = 0, y_max = 0, r_max = 0;
  for (std::size_t r = 0; r < n; ++r) mean += y[r];
  mean /= n;
  for (std::size_t r = 0; r < n; ++r) {
    fit.fitted.push_back(f(r));
    fit.residual.push_back(y[r] - f(r));
    ss_res += fit.residual[r] * fit.residual[r];
    ss_tot += (y[r] - mean) * (y[r] - mean);
    y_max = std::max(y_max, std::abs(y[r]));
    r_max = std::max(r_max, std::abs(fit.residual[r]));
  }
  fit.rms_residual = std::sqrt(ss_res / n);
  if (ss_tot > 0) fit.r_squared = 1 - ss_res / ss_tot;
  else fit.r_squared = r_max <= 1e-12 * y_max ? 1 : 0;  // a constant response: exact or not
  return fit;
}

double evaluate(const QuadraticFit& fit, const std::vector<double>& x) {
  const std::size_t k = fit.parameters.size();
  if (x.size() != k) throw InternalError("evaluate: wrong number of parameter values");
  double u[kMaxParameters], row[term_count(kMaxParameters)];
  for (std::size_t i = 0; i < k; ++i) u[i] = (x[i] - fit.centre[i]) / fit.half_range[i];
  term_values(u, k, row);
  double sum = 0;
  for (std::size_t t = 0; t < fit.scaled.size(); ++t) sum += fit.scaled[t] * row[t];
  return sum;
}

Report fit_json(const QuadraticFit& fit, const Samples& samples, const std::string& provenance) {
  Report j;
  j["response"] = samples.response;
  j["parameters"] = fit.parameters;
  j["model"] = "full quadratic";
  j["terms"] = Report::array();
  for (std::size_t t = 0; t < fit.terms.size(); ++t)
    j["terms"].push_back({{"name", fit.terms[t]}, {"coefficient", fit.coefficients[t]}});
  j["r_squared"] = fit.r_squared;
  j["rms_residual"] = fit.rms_residual;
  j["rows_used"] = samples.y.size();
  j["rows_left_out"] = samples.left_out;
  j["parameter_ranges"] = Report::array();
  for (std::size_t i = 0; i < fit.parameters.size(); ++i)
    j["parameter_ranges"].push_back({{"name", fit.parameters[i]},
                                     {"min", fit.lo[i]},
                                     {"max", fit.hi[i]},
                                     {"distinct_values", fit.distinct[i]}});
  j["samples"] = Report::array();
  for (std::size_t r = 0; r < samples.y.size(); ++r) {
    Report x = Report::object();
    for (std::size_t i = 0; i < fit.parameters.size(); ++i) x[fit.parameters[i]] = samples.x[r][i];
    j["samples"].push_back({{"line", samples.lines[r]},
                            {"x", x},
                            {"y", samples.y[r]},
                            {"fitted", fit.fitted[r]},
                            {"residual", fit.residual[r]}});
  }
  j["provenance"] = Report::parse(provenance);
  return j;
}

// ---------------------------------------------------------------- the picture

Rgb viridis(double t) {
  // Matplotlib's viridis at t = 0, 1/8, ..., 1; between them linear in sRGB,
  // which stays close to the original's perceptually uniform steps.
  static constexpr double anchor[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},
                                          {44, 113, 142}, {33, 145, 140}, {39, 173, 129},
                                          {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  const double x = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * 8;
  const int i = std::min(7, static_cast<int>(x));
  const double f = x - i;
  Rgb c;
  for (int k = 0; k < 3; ++k)
    c[k] = static_cast<unsigned char>(std::lround(anchor[i][k] + f * (anchor[i + 1][k] - anchor[i][k])));
  return c;
}

std::vector<double> contour_levels(double lo, double hi, int count) {
  std::vector<double> levels;
  if (!(hi > lo) || count < 1 || !std::isfinite(hi - lo)) return levels;
  const double raw = (hi - lo) / count;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {2.0, 2.5, 5.0, 10.0})  // the round step nearest to RAW, by ratio
    if (std::abs(std::log(m * mag / raw)) < std::abs(std::log(step / raw))) step = m * mag;
  // Whole multiples of the step (not repeated additions), so levels are as round as doubles allow.
  for (double m = std::floor(lo / step) + 1; m * step < hi; ++m)
    if (m * step > lo) levels.push_back(m * step);
  return levels;
}

namespace {

// The built-in font: 5 columns x 8 rows per glyph (rows 0-6 for capitals and
// digits, row 7 for descenders), one byte per row, bit 4 the leftmost column.
struct Glyph {
  char c;
  std::uint8_t rows[8];
};

constexpr Glyph kFont[] = {
    {' ', {0, 0, 0, 0, 0, 0, 0, 0}},
    {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E, 0}},
    {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E, 0}},
    {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F, 0}},
    {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E, 0}},
    {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02, 0}},
    {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E, 0}},
    {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E, 0}},
    {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08, 0}},
    {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E, 0}},
    {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C, 0}},
    {'A', {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11, 0}},
    {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E, 0}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E, 0}},
    {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C, 0}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F, 0}},
    {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10, 0}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F, 0}},
    {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11, 0}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E, 0}},
    {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C, 0}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11, 0}},
    {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F, 0}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11, 0}},
    {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11, 0}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E, 0}},
    {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10, 0}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D, 0}},
    {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11, 0}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E, 0}},
    {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E, 0}},
    {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04, 0}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A, 0}},
    {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11, 0}},
    {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04, 0}},
    {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F, 0}},
    {'a', {0, 0, 0x0E, 0x01, 0x0F, 0x11, 0x0F, 0}},
    {'b', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E, 0}},
    {'c', {0, 0, 0x0E, 0x10, 0x10, 0x11, 0x0E, 0}},
    {'d', {0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F, 0}},
    {'e', {0, 0, 0x0E, 0x11, 0x1F, 0x10, 0x0E, 0}},
    {'f', {0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08, 0}},
    {'g', {0, 0, 0x0F, 0x11, 0x11, 0x0F, 0x01, 0x0E}},
    {'h', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11, 0}},
    {'i', {0x04, 0, 0x0C, 0x04, 0x04, 0x04, 0x0E, 0}},
    {'j', {0x02, 0, 0x06, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'k', {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12, 0}},
    {'l', {0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E, 0}},
    {'m', {0, 0, 0x1A, 0x15, 0x15, 0x11, 0x11, 0}},
    {'n', {0, 0, 0x16, 0x19, 0x11, 0x11, 0x11, 0}},
    {'o', {0, 0, 0x0E, 0x11, 0x11, 0x11, 0x0E, 0}},
    {'p', {0, 0, 0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10}},
    {'q', {0, 0, 0x0F, 0x11, 0x11, 0x0F, 0x01, 0x01}},
    {'r', {0, 0, 0x16, 0x19, 0x10, 0x10, 0x10, 0}},
    {'s', {0, 0, 0x0F, 0x10, 0x0E, 0x01, 0x1E, 0}},
    {'t', {0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06, 0}},
    {'u', {0, 0, 0x11, 0x11, 0x11, 0x13, 0x0D, 0}},
    {'v', {0, 0, 0x11, 0x11, 0x11, 0x0A, 0x04, 0}},
    {'w', {0, 0, 0x11, 0x11, 0x15, 0x15, 0x0A, 0}},
    {'x', {0, 0, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0}},
    {'y', {0, 0, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E}},
    {'z', {0, 0, 0x1F, 0x02, 0x04, 0x08, 0x1F, 0}},
    {'.', {0, 0, 0, 0, 0, 0x0C, 0x0C, 0}},
    {',', {0, 0, 0, 0, 0, 0x0C, 0x04, 0x08}},
    {':', {0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0, 0}},
    {'-', {0, 0, 0, 0x1F, 0, 0, 0, 0}},
    {'+', {0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0, 0}},
    {'_', {0, 0, 0, 0, 0, 0, 0, 0x1F}},
    {'=', {0, 0, 0x1F, 0, 0x1F, 0, 0, 0}},
    {'^', {0x04, 0x0A, 0x11, 0, 0, 0, 0, 0}},
    {'*', {0, 0x04, 0x15, 0x0E, 0x15, 0x04, 0, 0}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03, 0}},
    {'/', {0, 0x01, 0x02, 0x04, 0x08, 0x10, 0, 0}},
    {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02, 0}},
    {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08, 0}},
    {'?', {0x0E, 0x11, 0x01, 0x02, 0x04, 0, 0x04, 0}},
};

const Glyph& glyph(char c) {
  for (const Glyph& g : kFont)
    if (g.c == c) return g;
  return kFont[sizeof kFont / sizeof kFont[0] - 1];  // '?'
}

constexpr Rgb kText{20, 20, 20};
constexpr Rgb kFrame{60, 60, 60};
constexpr Rgb kContour{20, 20, 30};

// Mixes colour C into pixel (X, Y) with weight A (0..1); outside: ignored.
void blend(RgbImage& image, int x, int y, const Rgb& c, double a) {
  if (x < 0 || y < 0 || x >= image.width || y >= image.height || !(a > 0)) return;
  const unsigned char* p = image.pixel(x, y);
  unsigned char out[3];
  for (int k = 0; k < 3; ++k) out[k] = static_cast<unsigned char>(std::lround(p[k] + std::min(a, 1.0) * (c[k] - p[k])));
  image.set(x, y, out[0], out[1], out[2]);
}

// Distance from (PX, PY) to the segment A-B.
double segment_distance(double px, double py, double ax, double ay, double bx, double by) {
  const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((px - ax) * dx + (py - ay) * dy) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(px - (ax + t * dx), py - (ay + t * dy));
}

// A coverage mask over the plot: lines are stamped into it (keeping the larger
// coverage where pieces overlap, so joints do not darken) and composited once.
struct Mask {
  int size;
  std::vector<float> a;
  explicit Mask(int n) : size(n), a(static_cast<std::size_t>(n) * n, 0.0f) {}
  // A line of half-width HW from A to B (plot pixel coordinates, y down), antialiased.
  void line(double ax, double ay, double bx, double by, double hw) {
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min(ax, bx) - hw - 1)));
    const int x1 = std::min(size - 1, static_cast<int>(std::ceil(std::max(ax, bx) + hw + 1)));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min(ay, by) - hw - 1)));
    const int y1 = std::min(size - 1, static_cast<int>(std::ceil(std::max(ay, by) + hw + 1)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double d = segment_distance(x + 0.5, y + 0.5, ax, ay, bx, by);
        float& m = a[static_cast<std::size_t>(y) * size + x];
        m = std::max(m, static_cast<float>(std::clamp(hw + 0.5 - d, 0.0, 1.0)));
      }
  }
};

// A filled disc of radius R at (CX, CY) in FILL with an OUTLINE-wide black rim, antialiased.
void disc(RgbImage& image, double cx, double cy, double r, double outline, const Rgb& fill) {
  const int x0 = static_cast<int>(std::floor(cx - r - 1)), x1 = static_cast<int>(std::ceil(cx + r + 1));
  const int y0 = static_cast<int>(std::floor(cy - r - 1)), y1 = static_cast<int>(std::ceil(cy + r + 1));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const double d = std::hypot(x + 0.5 - cx, y + 0.5 - cy);
      blend(image, x, y, {0, 0, 0}, std::clamp(r + 0.5 - d, 0.0, 1.0));
      blend(image, x, y, fill, std::clamp(r - outline + 0.5 - d, 0.0, 1.0));
    }
}

void rectangle_outline(RgbImage& image, int x0, int y0, int x1, int y1, const Rgb& c) {
  for (int x = x0; x <= x1; ++x) image.set(x, y0, c[0], c[1], c[2]), image.set(x, y1, c[0], c[1], c[2]);
  for (int y = y0; y <= y1; ++y) image.set(x0, y, c[0], c[1], c[2]), image.set(x1, y, c[0], c[1], c[2]);
}

// The six scaled coefficients of a 2-parameter fit: f = c0 + c1 u + c2 v + c3 u^2 + c4 u v + c5 v^2.
double surface_at(const std::vector<double>& c, double u, double v) {
  return c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v;
}

// The exact range of the surface over the box [-1, 1]^2: a quadratic takes its
// extremes at a corner, at a stationary point along an edge, or at the interior
// stationary point, so those candidates are all there is to look at.
void surface_range(const std::vector<double>& c, double& lo, double& hi) {
  std::vector<std::array<double, 2>> at{{-1, -1}, {1, -1}, {-1, 1}, {1, 1}};
  for (double side : {-1.0, 1.0}) {
    if (c[5] != 0) at.push_back({side, -(c[2] + c[4] * side) / (2 * c[5])});  // along u = side
    if (c[3] != 0) at.push_back({-(c[1] + c[4] * side) / (2 * c[3]), side});  // along v = side
  }
  const double det = 4 * c[3] * c[5] - c[4] * c[4];
  if (det != 0) at.push_back({(-2 * c[5] * c[1] + c[4] * c[2]) / det, (c[4] * c[1] - 2 * c[3] * c[2]) / det});
  lo = INFINITY, hi = -INFINITY;
  for (const auto& p : at) {
    if (!(std::abs(p[0]) <= 1 && std::abs(p[1]) <= 1)) continue;
    const double f = surface_at(c, p[0], p[1]);
    lo = std::min(lo, f), hi = std::max(hi, f);
  }
}

// Marching squares: the pieces of the contour F = LEVEL through the grid of
// values F ((n+1) x (n+1) nodes, row-major, node (i, j) at (i*cell, j*cell)),
// stamped into MASK. A node counts as above when F >= LEVEL; the two ambiguous
// cells (opposite corners above) are resolved by the value at the cell's centre.
void contour(const std::vector<double>& f, int n, double cell, double level, double hw, Mask& mask) {
  auto at = [&](int i, int j) { return f[static_cast<std::size_t>(j) * (n + 1) + i]; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      // Corners counter-clockwise from (i, j); edge e runs from corner e to corner e+1.
      const double v[4] = {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)};
      const double cx[4] = {0, 1, 1, 0}, cy[4] = {0, 0, 1, 1};
      bool above[4];
      int count = 0;
      for (int k = 0; k < 4; ++k) {
        above[k] = v[k] >= level;
        count += above[k];
      }
      if (count == 0 || count == 4) continue;
      double px[4], py[4];
      bool crossed[4];
      for (int e = 0; e < 4; ++e) {
        const int a = e, b = (e + 1) % 4;
        crossed[e] = above[a] != above[b];
        if (!crossed[e]) continue;
        const double t = (level - v[a]) / (v[b] - v[a]);
        px[e] = (i + cx[a] + t * (cx[b] - cx[a])) * cell;
        py[e] = (j + cy[a] + t * (cy[b] - cy[a])) * cell;
      }
      auto piece = [&](int e0, int e1) { mask.line(px[e0], py[e0], px[e1], py[e1], hw); };
      if (crossed[0] && crossed[1] && crossed[2] && crossed[3]) {
        const bool centre_above = (v[0] + v[1] + v[2] + v[3]) / 4 >= level;
        if (centre_above == above[0]) piece(0, 1), piece(2, 3);  // corners 1 and 3 cut off
        else piece(3, 0), piece(1, 2);                           // corners 0 and 2 cut off
        continue;
      }
      int e[2], m = 0;
      for (int k = 0; k < 4; ++k)
        if (crossed[k]) e[m++] = k;
      piece(e[0], e[1]);
    }
}

}  // namespace

int text_width(const std::string& text, int scale) {
  return text.empty() ? 0 : static_cast<int>(text.size()) * 6 * scale - scale;
}

void draw_text(RgbImage& image, int x, int y, const std::string& text, int scale, const Rgb& colour) {
  for (char ch : text) {
    const Glyph& g = glyph(ch);
    for (int r = 0; r < 8; ++r)
      for (int col = 0; col < 5; ++col) {
        if (!(g.rows[r] & (0x10 >> col))) continue;
        for (int dy = 0; dy < scale; ++dy)
          for (int dx = 0; dx < scale; ++dx)
            image.set(x + col * scale + dx, y + r * scale + dy, colour[0], colour[1], colour[2]);
      }
    x += 6 * scale;
  }
}

RgbImage draw_surface(const QuadraticFit& fit, const Samples& samples, int width) {
  if (fit.parameters.size() != 2 || fit.scaled.size() != 6 || samples.x.size() != samples.y.size())
    throw InternalError("draw_surface: the fit needs exactly 2 parameters");
  const std::vector<double>& c = fit.scaled;

  // The colour map's range: the surface over the box and every measured value,
  // so that a sample's colour compares with the surface under it.
  double lo, hi;
  surface_range(c, lo, hi);
  for (double y : samples.y) lo = std::min(lo, y), hi = std::max(hi, y);
  const auto unit = [&](double f) { return hi > lo ? (f - lo) / (hi - lo) : 0.5; };

  // Layout, in pixels of an 800-wide picture times K; text is the 5x7 font at
  // an integer SCALE, so it stays crisp.
  const double k = width / 800.0;
  const int scale = std::max(1, static_cast<int>(std::lround(2 * k)));
  const int text_h = 8 * scale;
  const auto px = [&](double v) { return static_cast<int>(std::lround(v * k)); };
  const std::string x_lo = shown_number(fit.lo[0]), x_hi = shown_number(fit.hi[0]);
  const std::string y_lo = shown_number(fit.lo[1]), y_hi = shown_number(fit.hi[1]);
  const std::string v_lo = shown_number(lo), v_hi = shown_number(hi);
  const int left = px(16) + std::max({text_width(y_lo, scale), text_width(y_hi, scale), px(24)}) + px(10);
  const int bar_gap = px(30), bar_w = px(22);
  const int right = bar_gap + bar_w + px(10) + std::max(text_width(v_lo, scale), text_width(v_hi, scale)) + px(16);
  const int plot = width - left - right;
  if (plot < 120)
    throw UsageError("--width " + std::to_string(width) + " leaves only " + std::to_string(std::max(plot, 0)) +
                     " pixels for the plot beside its labels; give a larger --width");
  const int top = px(18) + text_h + px(22) + text_h + px(10);
  const int bottom = px(12) + text_h + px(10) + text_h + px(18);
  const int height = top + plot + bottom;
  RgbImage image(width, height);
  const int x0 = left, y0 = top;  // the plot's top-left pixel

  // The surface, one value per pixel centre (u across, v up, both [-1, 1]).
  for (int j = 0; j < plot; ++j) {
    const double v = 1 - 2 * (j + 0.5) / plot;
    for (int i = 0; i < plot; ++i) {
      const Rgb col = viridis(unit(surface_at(c, -1 + 2 * (i + 0.5) / plot, v)));
      image.set(x0 + i, y0 + j, col[0], col[1], col[2]);
    }
  }

  // Contours on a grid of about 3-pixel cells: fine enough that the straight
  // pieces of marching squares read as smooth curves.
  const int cells = std::max(8, plot / 3);
  const double cell = static_cast<double>(plot) / cells;
  std::vector<double> grid(static_cast<std::size_t>(cells + 1) * (cells + 1));
  for (int j = 0; j <= cells; ++j)
    for (int i = 0; i <= cells; ++i)
      grid[static_cast<std::size_t>(j) * (cells + 1) + i] = surface_at(c, -1 + 2.0 * i / cells, 1 - 2.0 * j / cells);
  Mask mask(plot);
  const std::vector<double> levels = contour_levels(lo, hi);
  for (double level : levels) contour(grid, cells, cell, level, std::max(0.55, 0.8 * k), mask);
  for (int j = 0; j < plot; ++j)
    for (int i = 0; i < plot; ++i) blend(image, x0 + i, y0 + j, kContour, 0.85 * mask.a[static_cast<std::size_t>(j) * plot + i]);
  rectangle_outline(image, x0 - 1, y0 - 1, x0 + plot, y0 + plot, kFrame);

  // The samples, in their measured colour.
  const double ax = plot / (fit.hi[0] - fit.lo[0]), ay = plot / (fit.hi[1] - fit.lo[1]);
  for (std::size_t r = 0; r < samples.y.size(); ++r)
    disc(image, x0 + (samples.x[r][0] - fit.lo[0]) * ax, y0 + (fit.hi[1] - samples.x[r][1]) * ay,
         std::max(3.0, 6 * k), std::max(1.0, 1.6 * k), viridis(unit(samples.y[r])));

  // The colour bar, max at the top, a dark line at each contour level.
  const int bx = x0 + plot + bar_gap;
  for (int j = 0; j < plot; ++j) {
    const Rgb col = viridis(1 - (j + 0.5) / plot);
    for (int i = 0; i < bar_w; ++i) image.set(bx + i, y0 + j, col[0], col[1], col[2]);
  }
  for (double level : levels) {
    const int j = y0 + static_cast<int>(std::floor((1 - unit(level)) * plot));
    for (int i = 0; i < bar_w; ++i) blend(image, bx + i, j, kContour, 0.85);
  }
  rectangle_outline(image, bx - 1, y0 - 1, bx + bar_w, y0 + plot, kFrame);
  const int label_x = bx + bar_w + px(10);
  draw_text(image, label_x, y0 - text_h / 2, v_hi, scale, kText);
  draw_text(image, label_x, y0 + plot - text_h / 2, v_lo, scale, kText);

  // Axes: the ends of each range, and the names (y's above the plot, x's below).
  const int y_label_right = x0 - px(10);
  draw_text(image, y_label_right - text_width(y_hi, scale), y0 - text_h / 2, y_hi, scale, kText);
  draw_text(image, y_label_right - text_width(y_lo, scale), y0 + plot - text_h / 2, y_lo, scale, kText);
  draw_text(image, x0, y0 - px(10) - text_h, fit.parameters[1], scale, kText);
  const int x_labels_y = y0 + plot + px(12);
  draw_text(image, x0, x_labels_y, x_lo, scale, kText);
  draw_text(image, x0 + plot - text_width(x_hi, scale), x_labels_y, x_hi, scale, kText);
  const std::string& x_name = fit.parameters[0];
  draw_text(image, x0 + (plot - text_width(x_name, scale)) / 2, x_labels_y + text_h + px(10), x_name, scale, kText);

  // The title shrinks, then is cut, rather than run off the picture.
  std::string title = samples.response + "   R^2 = " + shown_number(fit.r_squared);
  int title_scale = scale;
  while (title_scale > 1 && text_width(title, title_scale) > width - px(20)) --title_scale;
  while (title.size() > 4 && text_width(title, title_scale) > width - px(20)) title = title.substr(0, title.size() - 4) + "...";
  draw_text(image, std::max(0, (width - text_width(title, title_scale)) / 2), px(18), title, title_scale, kText);
  return image;
}

// ---------------------------------------------------------------- the tool

std::string rsfit_version_text() {
  return "Eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
         std::to_string(EIGEN_MINOR_VERSION) + " (least squares); formats: CSV in, JSON and PNG out";
}

void declare_rsfit_options(Tool& tool, RsfitOptions& o) {
  tool.option("input", o.input, "Input table, CSV with a header row ('-' is stdin)", "path");
  tool.option("-o,--output", o.output, "Output fit, JSON ('-' is stdout)", "path");
  tool.option("--x", o.x, "The parameter columns, 1 to 4, comma-separated (e.g. holes,depth)", "column names");
  tool.option("--y", o.y, "The response column (e.g. pressure_loss)", "column name");
  tool.option("--png", o.png,
              "Also draw the fitted surface as a contour plot with the samples marked (exactly 2 "
              "parameters); empty: no picture", "path");
  tool.option("--width", o.width, "Width of the --png picture, 300..8000; the height follows the layout",
              "pixels");
}

namespace {

// The --x names: comma-separated, each trimmed, none empty or repeated.
std::vector<std::string> parameter_names(const std::string& text) {
  if (trimmed(text).empty())
    throw UsageError("give the parameter columns with --x NAME1,NAME2 (1 to 4 column names of the table)");
  std::vector<std::string> names;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = text.find(',', start);
    names.push_back(trimmed(text.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (names.back().empty())
      throw UsageError("--x " + shown(text) + ": name " + std::to_string(names.size()) +
                       " is empty; write column names separated by single commas");
    if (std::count(names.begin(), names.end(), names.back()) > 1)
      throw UsageError("--x " + shown(text) + " names '" + shown(names.back()) + "' twice; name each parameter once");
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (names.size() > kMaxParameters)
    throw UsageError("--x names " + std::to_string(names.size()) +
                     " columns; rsfit fits a quadratic in 1 to 4 parameters, so choose at most 4");
  return names;
}

}  // namespace

int run_rsfit(const RsfitOptions& o, RunContext& ctx) {
  const std::vector<std::string> parameters = parameter_names(o.x);
  const std::string response = trimmed(o.y);
  if (response.empty()) throw UsageError("give the response column with --y COLUMN");
  if (std::count(parameters.begin(), parameters.end(), response))
    throw UsageError("--y " + shown(response) + " is also one of the --x parameters; the response must be another column");
  const bool picture = !o.png.empty();
  if (picture && parameters.size() != 2)
    throw UsageError("--png draws a surface over exactly 2 parameters but --x names " +
                     std::to_string(parameters.size()) + "; name 2 columns or leave --png out");
  if (o.width < 300 || o.width > 8000) throw UsageError("--width must be within 300..8000 pixels");
  if (picture && is_std_stream(o.png) && is_std_stream(o.output))
    throw UsageError("--png - and the fit would both go to stdout; give -o or --png a file name");
  if (picture && o.png == o.output) throw UsageError("--png and -o name the same file; give them different names");

  AtomicOutput out(o.output, false);
  std::unique_ptr<AtomicOutput> png_out;
  if (picture) png_out = std::make_unique<AtomicOutput>(o.png, true);

  Provenance provenance = run_provenance(ctx);
  const std::string bytes = read_input_bytes(o.input);
  provenance.add_input(o.input, bytes);
  const std::string name = display_name(o.input);
  const CsvTable table = parse_csv(bytes, name);
  const Samples samples = select_samples(table, parameters, response, name);
  if (!samples.left_out.empty())
    log::warning(name + ": left out " + std::to_string(samples.left_out.size()) + " row" +
                 (samples.left_out.size() == 1 ? "" : "s") +
                 " whose parameters or response are empty or not finite numbers (failed cases), line" +
                 (samples.left_out.size() == 1 ? " " : "s ") + line_list(samples.left_out));
  const QuadraticFit fit = fit_quadratic(samples.x, samples.y, parameters, name);
  if (samples.y.size() == fit.terms.size())
    log::warning(name + ": " + std::to_string(samples.y.size()) + " rows for " + std::to_string(fit.terms.size()) +
                 " terms: the surface passes through every sample, so R^2 = 1 says nothing; run more cases");

  // Everything is computed before anything is written: stdout cannot be taken back.
  const std::string provenance_json = provenance.to_json();
  const std::string text = fit_json(fit, samples, provenance_json).dump(2) + "\n";
  std::string png;
  RgbImage image;
  if (picture) {
    image = draw_surface(fit, samples, o.width);
    png = encode_png(image, {{"Software", std::string("levelmesh rsfit ") + levelmesh_version()},
                             {"provenance", provenance_json}});
  }
  out.stream() << text;
  out.commit();
  if (picture) {
    png_out->stream().write(png.data(), static_cast<std::streamsize>(png.size()));
    png_out->commit();
  }
  log::info("fitted " + std::to_string(fit.terms.size()) + " terms to " + std::to_string(samples.y.size()) +
            " rows: R^2 = " + shown_number(fit.r_squared) + ", RMS residual " + shown_number(fit.rms_residual));
  for (std::size_t t = 0; t < fit.terms.size(); ++t)
    log::debug("  " + fit.terms[t] + ": " + shown_number(fit.coefficients[t]));

  auto& r = ctx.report;
  r["input"] = {{"path", o.input}, {"sha256", provenance.inputs.front().sha256}};
  r["response"] = response;
  r["parameters"] = parameters;
  r["rows_used"] = samples.y.size();
  r["rows_left_out"] = samples.left_out;
  r["terms"] = fit.terms.size();
  r["r_squared"] = fit.r_squared;
  r["rms_residual"] = fit.rms_residual;
  if (picture) r["png"] = {{"path", o.png}, {"width", image.width}, {"height", image.height}};
  return 0;
}

}  // namespace lm
