// Tests for tools/rsfit: the quadratic fit recovers known coefficients (a 3x3
// grid, an irregular set, three parameters), R^2 is exact for exact data and
// matches an independent value with known noise, designs that cannot carry
// every term are refused, and the CSV reader handles quoting and failed rows.
#include "tools/rsfit/rsfit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "libcommon/errors.hpp"

namespace {

// A known quadratic in (holes, depth), coefficients of order 1..100, in the
// order of lm::quadratic_terms: 1, holes, depth, holes^2, holes*depth, depth^2.
const std::vector<double> kTrue2 = {12.5, 3.25, -20.0, 0.5, 1.5, 40.0};

double true2(double h, double d) {
  return kTrue2[0] + kTrue2[1] * h + kTrue2[2] * d + kTrue2[3] * h * h + kTrue2[4] * h * d + kTrue2[5] * d * d;
}

struct Study {
  std::vector<std::vector<double>> x;
  std::vector<double> y;
};

// The 3x3 study: holes in {4, 7, 10}, depth in {0.5, 1, 1.5}.
Study grid3x3() {
  Study s;
  for (double h : {4.0, 7.0, 10.0})
    for (double d : {0.5, 1.0, 1.5}) {
      s.x.push_back({h, d});
      s.y.push_back(true2(h, d));
    }
  return s;
}

// The 3x3 study as rsfit's samples of parameters holes and depth and response
// loss, each row from the CSV line given by LINE_OF_ROW.
lm::Samples samples_of(const Study& s, std::size_t (*line_of_row)(std::size_t)) {
  lm::Samples samples;
  samples.parameters = {"holes", "depth"};
  samples.response = "loss";
  samples.x = s.x;
  samples.y = s.y;
  for (std::size_t r = 0; r < s.y.size(); ++r) samples.lines.push_back(line_of_row(r));
  return samples;
}

void expect_coefficients(const lm::QuadraticFit& fit, const std::vector<double>& want) {
  ASSERT_EQ(fit.coefficients.size(), want.size());
  for (std::size_t t = 0; t < want.size(); ++t)
    EXPECT_NEAR(fit.coefficients[t], want[t], 1e-9) << "term " << fit.terms[t];
}

}  // namespace

TEST(Rsfit, TermNamesFollowTheDocumentedOrder) {
  EXPECT_EQ(lm::quadratic_terms({"holes", "depth"}),
            (std::vector<std::string>{"1", "holes", "depth", "holes^2", "holes*depth", "depth^2"}));
  EXPECT_EQ(lm::quadratic_terms({"a", "b", "c"}).size(), 10u);
  EXPECT_EQ(lm::quadratic_terms({"a"}), (std::vector<std::string>{"1", "a", "a^2"}));
}

TEST(Rsfit, RecoversAKnownQuadraticOnA3x3Grid) {
  const Study s = grid3x3();
  const lm::QuadraticFit fit = lm::fit_quadratic(s.x, s.y, {"holes", "depth"});
  expect_coefficients(fit, kTrue2);
  EXPECT_NEAR(fit.r_squared, 1.0, 1e-12);
  EXPECT_LT(fit.rms_residual, 1e-9);
  EXPECT_EQ(fit.lo, (std::vector<double>{4, 0.5}));
  EXPECT_EQ(fit.hi, (std::vector<double>{10, 1.5}));
  EXPECT_EQ(fit.distinct, (std::vector<std::size_t>{3, 3}));
  for (std::size_t r = 0; r < s.y.size(); ++r) EXPECT_NEAR(fit.fitted[r], s.y[r], 1e-9);
  // evaluate() away from the samples agrees with the true surface.
  EXPECT_NEAR(lm::evaluate(fit, {5.5, 0.8}), true2(5.5, 0.8), 1e-9);
}

TEST(Rsfit, RecoversAKnownQuadraticOnAnIrregularSet) {
  // 15 scattered points in [4, 10] x [0.5, 1.5] from a fixed linear congruential
  // sequence (deterministic, no two alike).
  Study s;
  std::uint32_t state = 12345;
  auto next = [&] {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / static_cast<double>(1u << 24);
  };
  for (int i = 0; i < 15; ++i) {
    const double h = 4 + 6 * next(), d = 0.5 + next();
    s.x.push_back({h, d});
    s.y.push_back(true2(h, d));
  }
  const lm::QuadraticFit fit = lm::fit_quadratic(s.x, s.y, {"holes", "depth"});
  expect_coefficients(fit, kTrue2);
  EXPECT_NEAR(fit.r_squared, 1.0, 1e-12);
}

TEST(Rsfit, RecoversAKnownQuadraticInThreeParameters) {
  // 1, a, b, c, a^2, a*b, a*c, b^2, b*c, c^2
  const std::vector<double> want = {-7.0, 2.0, 15.0, -30.0, 0.25, -1.5, 4.0, 60.0, 8.0, 100.0};
  Study s;
  for (double a : {4.0, 7.0, 10.0})
    for (double b : {0.5, 1.0, 1.5})
      for (double c : {0.1, 0.2, 0.3}) {
        s.x.push_back({a, b, c});
        s.y.push_back(want[0] + want[1] * a + want[2] * b + want[3] * c + want[4] * a * a + want[5] * a * b +
                      want[6] * a * c + want[7] * b * b + want[8] * b * c + want[9] * c * c);
      }
  const lm::QuadraticFit fit = lm::fit_quadratic(s.x, s.y, {"holes", "depth", "angle"});
  EXPECT_EQ(fit.terms[6], "holes*angle");
  expect_coefficients(fit, want);
  EXPECT_NEAR(fit.r_squared, 1.0, 1e-12);
}

TEST(Rsfit, RSquaredWithKnownNoiseMatchesAnIndependentValue) {
  // Noise along the 3x3 grid's quadratic-by-quadratic contrast q(a) q(b), with
  // q = (1, -2, 1) over the three levels: it is orthogonal to every term of the
  // model, so least squares leaves the coefficients exact and the residuals are
  // the noise itself. R^2 then follows from the data alone, with no fit.
  Study s = grid3x3();
  const double q[3] = {1, -2, 1}, delta = 0.75;
  std::vector<double> noise;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) noise.push_back(delta * q[i] * q[j]);
  for (std::size_t r = 0; r < s.y.size(); ++r) s.y[r] += noise[r];
  double mean = 0, ss_noise = 0, ss_tot = 0;
  for (double y : s.y) mean += y / s.y.size();
  for (std::size_t r = 0; r < s.y.size(); ++r) {
    ss_noise += noise[r] * noise[r];
    ss_tot += (s.y[r] - mean) * (s.y[r] - mean);
  }
  const double want_r2 = 1 - ss_noise / ss_tot;

  const lm::QuadraticFit fit = lm::fit_quadratic(s.x, s.y, {"holes", "depth"});
  expect_coefficients(fit, kTrue2);
  EXPECT_LT(fit.r_squared, 1.0);
  EXPECT_NEAR(fit.r_squared, want_r2, 1e-12);
  EXPECT_NEAR(fit.rms_residual, std::sqrt(ss_noise / 9), 1e-12);
  for (std::size_t r = 0; r < s.y.size(); ++r) EXPECT_NEAR(fit.residual[r], noise[r], 1e-9);
}

TEST(Rsfit, AConstantResponseFitsExactly) {
  Study s = grid3x3();
  for (double& y : s.y) y = 42;
  const lm::QuadraticFit fit = lm::fit_quadratic(s.x, s.y, {"holes", "depth"});
  EXPECT_EQ(fit.r_squared, 1.0);
  EXPECT_NEAR(fit.coefficients[0], 42, 1e-9);
  for (std::size_t t = 1; t < 6; ++t) EXPECT_NEAR(fit.coefficients[t], 0, 1e-9);
}

TEST(Rsfit, TwoLevelsCannotCarryTheSquareTerm) {
  Study s;
  for (double h : {4.0, 10.0})
    for (double d : {0.5, 1.0, 1.5}) {
      s.x.push_back({h, d});
      s.y.push_back(true2(h, d));
    }
  try {
    lm::fit_quadratic(s.x, s.y, {"holes", "depth"}, "study.csv");
    FAIL() << "a 2-level parameter was accepted";
  } catch (const lm::BadInputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("study.csv: "), std::string::npos) << m;
    EXPECT_NE(m.find("holes^2"), std::string::npos) << m;
    EXPECT_NE(m.find("at least 3 distinct values"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

TEST(Rsfit, RankDeficientAndTooSmallDesignsNameTheTerm) {
  // Three levels each, but on the diagonal holes = 4 + 6 (depth - 0.5): the
  // depth column is a combination of 1 and holes.
  Study line;
  for (double d : {0.5, 1.0, 1.5, 0.75, 1.25}) {
    line.x.push_back({4 + 6 * (d - 0.5), d});
    line.y.push_back(true2(4 + 6 * (d - 0.5), d));
  }
  line.x.push_back({7, 1});  // a repeat, so there are as many rows as terms
  line.y.push_back(true2(7, 1));
  try {
    lm::fit_quadratic(line.x, line.y, {"holes", "depth"});
    FAIL() << "samples on a line were accepted";
  } catch (const lm::BadInputError& e) {
    EXPECT_NE(std::string(e.what()).find("term depth:"), std::string::npos) << e.what();
  }
  // Five rows, three levels of each parameter, for six terms.
  const Study few{{{4, 0.5}, {7, 1}, {10, 1.5}, {4, 1}, {7, 1.5}},
                  {true2(4, 0.5), true2(7, 1), true2(10, 1.5), true2(4, 1), true2(7, 1.5)}};
  try {
    lm::fit_quadratic(few.x, few.y, {"holes", "depth"});
    FAIL() << "5 rows for 6 terms were accepted";
  } catch (const lm::BadInputError& e) {
    EXPECT_NE(std::string(e.what()).find("only 5 usable rows for the 6 terms"), std::string::npos) << e.what();
  }
  EXPECT_THROW(lm::fit_quadratic({}, {}, {"holes", "depth"}), lm::BadInputError);
}

TEST(Rsfit, CsvQuotedFieldsAndFailedRows) {
  const std::string text =
      "\xEF\xBB\xBF"
      "case,holes,\"depth, mm\",\"loss \"\"dp\"\"\"\r\n"
      "a,4,0.5,35\r\n"
      "\r\n"
      "\"b, second\",7, 1 ,\"58\"\r\n"
      "c,10,1.5,\r\n"            // failed: empty response
      "\"d\nwrapped\",10,1,nan\n"  // failed: not finite; its quoted field spans two lines
      "e,4,1,FAILED\n"           // failed: not a number
      "f,10,0.5,99.5";           // no final line end
  const lm::CsvTable t = lm::parse_csv(text, "t.csv");
  EXPECT_EQ(t.header, (std::vector<std::string>{"case", "holes", "depth, mm", "loss \"dp\""}));
  ASSERT_EQ(t.rows.size(), 6u);
  EXPECT_EQ(t.rows[1].fields[0], "b, second");
  EXPECT_EQ(t.rows[1].line, 4u);  // the blank line 3 is skipped but counted
  EXPECT_EQ(t.rows[3].fields[0], "d\nwrapped");
  EXPECT_EQ(t.rows[4].line, 8u);

  const lm::Samples s = lm::select_samples(t, {"holes", "depth, mm"}, "loss \"dp\"", "t.csv");
  EXPECT_EQ(s.y, (std::vector<double>{35, 58, 99.5}));
  EXPECT_EQ(s.lines, (std::vector<std::size_t>{2, 4, 9}));
  EXPECT_EQ(s.left_out, (std::vector<std::size_t>{5, 6, 8}));
  EXPECT_EQ(s.x[1], (std::vector<double>{7, 1}));
}

TEST(Rsfit, CsvErrorsNameTheLineOrTheColumns) {
  try {
    lm::parse_csv("a,b,c\n1,2,3\n1,2\n", "bad.csv");
    FAIL() << "a short row was accepted";
  } catch (const lm::BadInputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv: line 3 has 2 fields"), std::string::npos) << e.what();
  }
  EXPECT_THROW(lm::parse_csv("a,b\n\"1,2\n", "open.csv"), lm::BadInputError);
  EXPECT_THROW(lm::parse_csv("a,b\n\"1\"x,2\n", "after.csv"), lm::BadInputError);
  EXPECT_THROW(lm::parse_csv("\n\n", "empty.csv"), lm::BadInputError);
  const lm::CsvTable t = lm::parse_csv("holes,depth,loss\n4,0.5,1\n", "t.csv");
  try {
    lm::select_samples(t, {"holes", "dept"}, "loss", "t.csv");
    FAIL() << "an unknown column was accepted";
  } catch (const lm::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("'holes', 'depth', 'loss'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(lm::select_samples(lm::parse_csv("a,a,y\n1,2,3\n", "d.csv"), {"a"}, "y", "d.csv"),
               lm::BadInputError);
}

TEST(Rsfit, JsonRoundTripsTheCoefficients) {
  const Study s = grid3x3();
  // Line 1 is the header, so row r is on line r + 2.
  const lm::Samples samples = samples_of(s, [](std::size_t r) { return r + 2; });
  const lm::QuadraticFit fit = lm::fit_quadratic(s.x, s.y, samples.parameters);
  const std::string text = lm::fit_json(fit, samples, "{\"tool\": \"rsfit\"}").dump(2);
  const lm::Report back = lm::Report::parse(text);
  ASSERT_EQ(back["terms"].size(), 6u);
  for (std::size_t t = 0; t < 6; ++t) {
    EXPECT_EQ(back["terms"][t]["name"], fit.terms[t]);
    EXPECT_EQ(back["terms"][t]["coefficient"].get<double>(), fit.coefficients[t]);  // bit for bit
  }
  EXPECT_EQ(back["rows_used"], 9);
  EXPECT_EQ(back["samples"][0]["x"]["depth"], 0.5);
  EXPECT_EQ(back["provenance"]["tool"], "rsfit");
}

TEST(Rsfit, PictureIsDeterministicAndShowsTheMap) {
  const Study s = grid3x3();
  const lm::Samples samples = samples_of(s, [](std::size_t) -> std::size_t { return 0; });
  const lm::QuadraticFit fit = lm::fit_quadratic(s.x, s.y, samples.parameters);
  const lm::RgbImage a = lm::draw_surface(fit, samples, 640), b = lm::draw_surface(fit, samples, 640);
  EXPECT_EQ(a.width, 640);
  EXPECT_GT(a.height, 400);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_THROW(lm::draw_surface(fit, samples, 150), lm::UsageError);  // no room for the plot
  // The map's ends, and levels at round steps strictly inside the range.
  EXPECT_EQ(lm::viridis(0), (lm::Rgb{68, 1, 84}));
  EXPECT_EQ(lm::viridis(1), (lm::Rgb{253, 231, 37}));
  const std::vector<double> tenths = lm::contour_levels(0, 1);
  ASSERT_EQ(tenths.size(), 9u);
  for (std::size_t i = 0; i < tenths.size(); ++i) EXPECT_NEAR(tenths[i], 0.1 * (i + 1), 1e-15);
  const std::vector<double> levels = lm::contour_levels(35, 174.5);
  EXPECT_GE(levels.size(), 7u);
  EXPECT_LE(levels.size(), 14u);
  EXPECT_TRUE(lm::contour_levels(1, 1).empty());
}
