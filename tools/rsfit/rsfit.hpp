// rsfit.hpp — a response surface for a design-of-experiments study: the full
// quadratic in 1 to 4 design parameters, fitted by least squares to the rows of
// a results table (CSV), written as JSON, and for two parameters drawn as a
// contour plot with the sample points marked, like the paper's Figure 15.
//
// The pieces are separate so that tests can call them: parse_csv() reads the
// table, select_samples() picks the parameter and response columns and leaves
// out failed cases, fit_quadratic() does the numerics, fit_json() writes the
// result, draw_surface() the picture, run_rsfit() is the tool.
// Light header: no Eigen (it stays in rsfit.cpp), no VTK (formats/png_image.hpp
// hides it).
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "formats/png_image.hpp"
#include "libcommon/report.hpp"
#include "libcommon/tool.hpp"

namespace lm {

struct RsfitOptions {
  std::string input = "-";   // the results table (CSV), "-" for stdin
  std::string output = "-";  // the fit (JSON), "-" for stdout
  std::string x;             // "NAME1,NAME2": the parameter columns, 1 to 4
  std::string y;             // the response column
  std::string png;           // contour plot (exactly 2 parameters); empty: none
  int width = 800;           // picture width in pixels (the height follows the layout)
};

void declare_rsfit_options(Tool& tool, RsfitOptions& options);
// The tool: reads the table, fits, writes the JSON (and the PNG) atomically and
// fills ctx.report. Throws UsageError for bad options (no --x or --y, more than
// 4 parameters, a column the table does not have: the message lists the ones it
// has, --png without exactly 2 parameters, both outputs on stdout, --width out of
// range) and BadInputError for a table it cannot read or fit (see below).
int run_rsfit(const RsfitOptions& options, RunContext& ctx);

// "Eigen 3.4.0 (least squares); formats: CSV in, JSON and PNG out", for --version.
std::string rsfit_version_text();

// ---------------------------------------------------------------- the table

// One data row of a CSV file: its fields, and the line of the file it starts on
// (1 is the header), for messages and for the fit's list of rows left out.
struct CsvRow {
  std::size_t line = 0;
  std::vector<std::string> fields;
};

struct CsvTable {
  std::vector<std::string> header;  // column names, surrounding blanks removed
  std::vector<CsvRow> rows;         // each has header.size() fields
};

// Parses TEXT as RFC 4180 CSV with a header row: fields separated by commas;
// a field in double quotes may hold commas, line breaks and "" (one quote);
// CRLF or LF line ends; a UTF-8 byte-order mark is skipped; blank lines are
// ignored; unquoted fields lose surrounding spaces and tabs. Throws
// BadInputError, prefixed by NAME (the file as shown in messages), for an empty
// table, a row whose field count differs from the header's (naming its line), a
// quote left open, and text after a closing quote.
CsvTable parse_csv(const std::string& text, const std::string& name);

// The samples of a study: per used row, the parameter values and the response.
struct Samples {
  std::vector<std::string> parameters;  // the --x names, in order
  std::string response;                 // the --y name
  std::vector<std::vector<double>> x;   // x[row][parameter]
  std::vector<double> y;                // y[row]
  std::vector<std::size_t> lines;       // the file line of each used row
  std::vector<std::size_t> left_out;    // lines of rows left out (failed cases), increasing
};

// Picks PARAMETERS and RESPONSE out of TABLE. A row whose parameter or response
// field is empty or not a finite number (a failed case: "", "nan", "FAILED") is
// left out and its line recorded; the caller decides whether to warn. Throws
// UsageError naming a column the table lacks (and listing the ones it has), and
// BadInputError when a named column appears twice in the header.
Samples select_samples(const CsvTable& table, const std::vector<std::string>& parameters,
                       const std::string& response, const std::string& name);

// ---------------------------------------------------------------- the fit

// The full quadratic in k parameters: p = (k+1)(k+2)/2 terms in this order:
// 1, x_1 .. x_k, then x_i*x_j for i <= j (i outer): for k = 2, 1, a, b, a^2,
// a*b, b^2. Term names are "1", "a", "a^2", "a*b" with the parameters' names.
struct QuadraticFit {
  std::vector<std::string> parameters;
  std::vector<std::string> terms;          // p names, in the order above
  std::vector<double> coefficients;        // p coefficients in the raw parameters
  // The fit as it was solved: parameter i scaled to u_i = (x_i - centre_i) / half_range_i,
  // which maps the samples' range onto [-1, 1]; scaled[t] multiplies term t in u.
  std::vector<double> centre, half_range;  // per parameter
  std::vector<double> scaled;              // p coefficients in u
  std::vector<double> lo, hi;              // per parameter: the samples' range
  std::vector<std::size_t> distinct;       // per parameter: distinct values among the samples
  std::vector<double> fitted, residual;    // per sample: the fit there, and y - fit
  double r_squared = 0;                    // 1 - SS_res / SS_tot (see fit_quadratic)
  double rms_residual = 0;                 // sqrt(SS_res / n)
};

// The names of the p terms of a full quadratic in PARAMETERS (order above).
std::vector<std::string> quadratic_terms(const std::vector<std::string>& parameters);

// Least-squares fit of the full quadratic to Y over X (x[row][parameter], 1 to 4
// parameters). For conditioning, each parameter is first scaled onto [-1, 1]
// over the samples; the design matrix in u is solved by a rank-revealing QR
// (column pivoting), and the coefficients in u are expanded back to the raw
// parameters algebraically (no refit). Fitted values and residuals come from
// the scaled form, which is the more accurate one.
// R^2 = 1 - SS_res / SS_tot with SS_tot about the mean of Y; when Y is constant
// (SS_tot = 0) R^2 is 1 if the fit is exact to rounding (every |residual| at
// most 1e-12 times max |y|, or zero), else 0.
// Throws BadInputError, prefixed by NAME, when the terms cannot all be
// determined: a parameter with fewer than 3 distinct values (1 value: its linear
// term; 2: its square), fewer rows than terms, or samples placed so that some
// term is a combination of the ones before it. The message names the first
// such term and says that each parameter needs at least 3 distinct values.
QuadraticFit fit_quadratic(const std::vector<std::vector<double>>& x, const std::vector<double>& y,
                           const std::vector<std::string>& parameters, const std::string& name = "");

// The fit at raw parameter values X (one per parameter), evaluated in the
// scaled form.
double evaluate(const QuadraticFit& fit, const std::vector<double>& x);

// The fit as JSON (the tool's output; field list in tools/rsfit/README.md):
// response, parameters, terms with raw coefficients, R^2, RMS residual, rows
// used and left out, parameter ranges, per-sample fitted values and residuals,
// and PROVENANCE (a Provenance::to_json() text). Numbers are written as the
// shortest text that reads back to the same double, so coefficients round-trip.
Report fit_json(const QuadraticFit& fit, const Samples& samples, const std::string& provenance);

// ---------------------------------------------------------------- the picture

using Rgb = std::array<unsigned char, 3>;

// A perceptual blue-to-yellow map (viridis, linear between 9 anchor colours):
// dark blue-violet at t = 0, yellow at t = 1; T is clamped to [0, 1].
Rgb viridis(double t);

// About COUNT contour levels strictly inside (LO, HI) at a round step (1, 2,
// 2.5 or 5 times a power of ten), increasing; none when HI <= LO.
std::vector<double> contour_levels(double lo, double hi, int count = 10);

// A contour plot of a 2-parameter FIT over the samples' box, WIDTH pixels wide:
// the surface as a filled viridis map, contour lines at contour_levels() (marching
// squares on a fine grid, drawn dark), the samples as filled circles coloured by
// their measured value with a black outline, a colour bar with its min and max,
// the parameter names and the ends of each axis's range, and a title (the
// response and R^2). The map's range covers both the surface over the box and
// the measured values. Deterministic. Throws UsageError when WIDTH leaves too
// little room for the plot beside its labels, InternalError for a fit that does
// not have 2 parameters.
RgbImage draw_surface(const QuadraticFit& fit, const Samples& samples, int width);

// Text in the built-in 5x7 bitmap font (letters, digits and . - _ = ^ * % + ( )
// , : / and space; anything else shows as '?'), each font pixel SCALE x SCALE
// image pixels, top-left corner at (X, Y). text_width() is the width it takes.
void draw_text(RgbImage& image, int x, int y, const std::string& text, int scale, const Rgb& colour);
int text_width(const std::string& text, int scale);

}  // namespace lm
