// rsfit — a quadratic response surface fitted to a design-of-experiments table.
//
// Usage:  rsfit [RESULTS.csv|-] --x NAME1,NAME2[,...] --y COLUMN [--png SURFACE.png]
//               [--width PX] [-o FIT.json|-]
// Fits the full quadratic in 1 to 4 parameter columns to the response column by
// least squares and writes the coefficients, R^2 and residuals as JSON; with two
// parameters, --png draws the surface as a contour plot with the samples marked.
// Exit status: 0 success, 2 usage, 3 bad input, 4 resource limit, 5 internal error.
#include "tools/rsfit/rsfit.hpp"

int main(int argc, char** argv) {
  lm::RsfitOptions options;
  lm::Tool tool("rsfit", "A quadratic response surface fitted to a design-of-experiments table (CSV)",
                "rsfit [RESULTS.csv|-] --x NAME1,NAME2[,...] --y COLUMN [--png SURFACE.png] [--width PX] "
                "[-o FIT.json|-]",
                "Reads a CSV table with a header row, fits by least squares the full quadratic (1, x_i, "
                "x_i*x_j for i <= j) in the --x columns to the --y column and writes the terms with their "
                "coefficients, R^2, the RMS residual and each sample's fitted value as JSON. Rows whose "
                "parameter or response field is empty or not a number (failed cases) are left out with a "
                "warning. With two parameters, --png draws the fitted surface over the samples' box as a "
                "filled contour plot with the samples marked in their measured colour.");
  lm::declare_rsfit_options(tool, options);
  tool.add_version_text(lm::rsfit_version_text());
  tool.add_epilogue(
      "Examples:\n"
      "  rsfit study.csv --x holes,depth --y pressure_loss -o fit.json --png surface.png\n"
      "  rsfit --x holes,depth,angle --y efficiency < results.csv > fit.json");
  return tool.run(argc, argv, [&](lm::RunContext& ctx) { return lm::run_rsfit(options, ctx); });
}
