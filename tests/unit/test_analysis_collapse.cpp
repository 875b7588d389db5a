// The collapse check at equal global Bo with three answers (study/analysis.hpp collapse_check) and
// the stationarity of a run (judge_stationarity): a clear collapse, a clear non-collapse, a pure
// noise group that must come out inconclusive, every reason for an inconclusive verdict, the
// statistics against closed forms (one-way ANOVA of two groups = the pooled t test squared), and
// collapse_inputs from recorded series.
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "study/analysis.hpp"
#include "tests/support/errors.hpp"
#include "tests/support/rng.hpp"

namespace wetdem {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

using test::make_rng;
using test::Rng;

using test::invalid_argument_message;

// The replicas of one point: one run per value of a (A/A0) and phi (band φ).
void add_point(std::vector<CollapseRun>& runs, const std::string& name, double bond, double gamma,
               double rho_p, const std::vector<double>& a, const std::vector<double>& phi,
               double v = 0.016) {
  for (std::size_t k = 0; k < a.size(); ++k) {
    CollapseRun r;
    r.id = name + "/" + std::to_string(k);
    r.point = name;
    r.bond = bond, r.gamma = gamma, r.rho_p = rho_p, r.v_shear = v;
    r.stationary = true;
    r.stationarity = "stationary (test)";
    r.values = {a[k], phi[k]};
    runs.push_back(std::move(r));
  }
}

// Three replicas at mean m with offsets (-s, 0, +s): sample sd exactly s.
std::vector<double> three(double m, double s) { return {m - s, m, m + s}; }

// The study of the paper's collapse test at one V: dry, Bo 8.56 and the equal-Bo pair at Bo 17.13
// (0.16 N/m at 2000 kg/m³ and 0.068 N/m at 850 kg/m³), three replicas each, replica sd 0.002 in
// A/A0 and 0.003 in φ. a_850 and phi_850: the 850 kg/m³ point's means.
std::vector<CollapseRun> paper_like(double a_850, double phi_850) {
  std::vector<CollapseRun> runs;
  add_point(runs, "dry", 0, 0, 2000, three(0.98, 0.002), three(0.60, 0.003));
  add_point(runs, "mid", 8.564, 0.08, 2000, three(1.02, 0.002), three(0.57, 0.003));
  add_point(runs, "wet2000", 17.13, 0.16, 2000, three(1.06, 0.002), three(0.54, 0.003));
  add_point(runs, "wet850", 17.13, 0.068, 850, three(a_850, 0.002), three(phi_850, 0.003));
  return runs;
}

TEST(AnalysisCollapse, ClearCollapse) {
  // The equal-Bo points agree exactly and both differ from Bo 8.56 and Bo 0 by 20 replica sd.
  const std::vector<CollapseVerdict> v = collapse_check(paper_like(1.06, 0.54));
  ASSERT_EQ(v.size(), 1u) << "Bo 8.56 has one material and Bo 0 gets no verdict";
  const CollapseVerdict& c = v[0];
  EXPECT_EQ(c.answer, CollapseAnswer::collapse) << c.explanation;
  EXPECT_NEAR(c.bond, 17.13, 1e-12);
  EXPECT_EQ(c.pairs, 2u);
  EXPECT_EQ(c.points.size(), 2u);
  EXPECT_EQ(c.ids.size(), 6u);
  EXPECT_EQ(c.neighbour_bond, 8.564);
  EXPECT_TRUE(c.has_dry);
  ASSERT_EQ(c.observables.size(), 2u);
  const CollapseObservable& a = c.observables[0];
  EXPECT_EQ(a.name, "A/A0");
  EXPECT_EQ(a.within_f, 0);  // equal point means
  EXPECT_EQ(a.within_p, 1);
  EXPECT_EQ(a.within_dof, 4);
  EXPECT_NEAR(a.within_sd, 0.002, 1e-12);
  EXPECT_NEAR(a.neighbour_diff, 0.04, 1e-12);
  EXPECT_NEAR(a.dry_diff, 0.08, 1e-12);
  EXPECT_LT(a.neighbour_p, 1e-4);
  EXPECT_LT(a.dry_p, 1e-4);
  EXPECT_TRUE(a.differs_neighbour && a.differs_dry && !a.differs_within);
  EXPECT_NE(c.explanation.find(": collapse (the members agree"), std::string::npos)
      << c.explanation;
  EXPECT_NE(c.reason.find("the members agree"), std::string::npos) << c.reason;
}

TEST(AnalysisCollapse, ClearNonCollapse) {
  // The 850 kg/m³ point sits halfway to Bo 8.56: 10 replica sd from its partner.
  const std::vector<CollapseVerdict> v = collapse_check(paper_like(1.04, 0.54));
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].answer, CollapseAnswer::no_collapse) << v[0].explanation;
  EXPECT_TRUE(v[0].observables[0].differs_within);
  EXPECT_NE(v[0].reason.find("the members differ: A/A0"), std::string::npos) << v[0].reason;
  // φ alone differing is enough too.
  const std::vector<CollapseVerdict> w = collapse_check(paper_like(1.06, 0.57));
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].answer, CollapseAnswer::no_collapse) << w[0].explanation;
  EXPECT_NE(w[0].reason.find("band φ"), std::string::npos) << w[0].reason;
}

TEST(AnalysisCollapse, AnovaOfTwoPointsIsThePooledTTestSquared) {
  // Points {1.000, 1.010, 1.020} and {1.025, 1.035, 1.045}: pooled sd 0.01, Δ = 0.025,
  // t = Δ / (0.01 sqrt(2/3)) = 3.06 with 4 dof; F = t² and p = 2 Q_t(t; 4) = 0.038.
  const double d = 0.025;
  std::vector<CollapseRun> runs;
  add_point(runs, "a", 10, 0.16, 2000, three(1.01, 0.01), three(0.5, 0.01));
  add_point(runs, "b", 10, 0.07, 875, three(1.01 + d, 0.01), three(0.5, 0.01));
  add_point(runs, "dry", 0, 0, 2000, three(1.04, 0.01), three(0.5, 0.01));
  const std::vector<CollapseVerdict> v = collapse_check(runs);
  ASSERT_EQ(v.size(), 1u);
  const CollapseObservable& a = v[0].observables[0];
  const double t = d / (0.01 * std::sqrt(2.0 / 3.0));
  EXPECT_NEAR(a.within_f, t * t, 1e-9);
  EXPECT_NEAR(a.within_p, 2 * gsl_cdf_tdist_Q(t, 4), 1e-9);
  // Welch against Bo 0 with 6 and 3 runs: the group's 6 runs have mean 1.01 + d/2 and variance
  // s_g² = (within SS 4 x 0.01² + between SS 6 (d/2)²) / 5; the dry runs mean 1.04, sd 0.01;
  // se² = s_g²/6 + 0.01²/3 with the Welch–Satterthwaite dof.
  const double s_g2 = (4 * 1e-4 + 6 * (d / 2) * (d / 2)) / 5;
  const double ua = s_g2 / 6, ub = 1e-4 / 3;
  const double dof = (ua + ub) * (ua + ub) / (ua * ua / 5 + ub * ub / 2);
  const double diff = 1.01 + d / 2 - 1.04;
  EXPECT_NEAR(a.dry_diff, diff, 1e-12);
  EXPECT_NEAR(a.dry_p, 2 * gsl_cdf_tdist_Q(std::abs(diff) / std::sqrt(ua + ub), dof), 1e-9);
  // The points differ at p = 0.038, above 0.05 / 2 observables: not significant; and without a
  // neighbouring Bo > 0 the check cannot show that the observables tell Bo apart.
  EXPECT_GT(a.within_p, 0.025);
  EXPECT_EQ(v[0].answer, CollapseAnswer::inconclusive) << v[0].explanation;
  EXPECT_NE(v[0].reason.find("no neighbouring Bo > 0 at this V"), std::string::npos) << v[0].reason;
}

// Pure noise: every run of every point (the equal-Bo pair, its neighbour and the dry bed) drawn
// from one distribution, N(1, 0.01²) in A/A0 and N(0.55, 0.01²) in φ, 3 replicas each.
std::vector<CollapseRun> noise(gsl_rng* rng) {
  std::vector<CollapseRun> runs;
  auto draw = [&](double m) {
    std::vector<double> x;
    for (int k = 0; k < 3; ++k) x.push_back(m + gsl_ran_gaussian(rng, 0.01));
    return x;
  };
  add_point(runs, "dry", 0, 0, 2000, draw(1), draw(0.55));
  add_point(runs, "mid", 8.564, 0.08, 2000, draw(1), draw(0.55));
  add_point(runs, "wet2000", 17.13, 0.16, 2000, draw(1), draw(0.55));
  add_point(runs, "wet850", 17.13, 0.068, 850, draw(1), draw(0.55));
  return runs;
}

TEST(AnalysisCollapse, PureNoiseIsInconclusive) {
  auto rng = make_rng(18);
  const std::vector<CollapseVerdict> v = collapse_check(noise(rng.get()));
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].answer, CollapseAnswer::inconclusive) << v[0].explanation;
  EXPECT_NE(v[0].reason.find("no significant signal"), std::string::npos) << v[0].reason;
  // Over 400 seeds: no collapse only when the equal-Bo points differ by chance (each observable
  // at 0.025: about 1 - 0.975² = 4.9 %), collapse only when one observable differs from both
  // other Bo by chance (both tests must pass: rare). Measured over 20000 seeds of this model:
  // 0.3 % collapse, 4.9 % no collapse, 94.9 % inconclusive (the within test at 0.05: 4.98 % and
  // 4.93 % for the two observables, as an exact F test should). The bounds below allow these
  // 400 seeds (31 no collapse, 2.6σ above the rate) and fail for a check that passes noise; the
  // old check passed such a group whenever its runs agreed within 3 of their own standard errors.
  int answers[3] = {0, 0, 0};
  for (unsigned long s = 0; s < 400; ++s) {
    auto r = make_rng(1000 + s);
    ++answers[static_cast<int>(collapse_check(noise(r.get()))[0].answer)];
  }
  std::printf("pure noise over 400 seeds: %d collapse, %d no collapse, %d inconclusive\n",
              answers[0], answers[1], answers[2]);
  EXPECT_LE(answers[0], 400 * 0.02);  // collapse: rare
  EXPECT_LE(answers[1], 400 * 0.09);  // no collapse: about 5 %, + 3σ of 400 trials (3.3 %)
  EXPECT_GE(answers[2], 400 * 0.89);
}

TEST(AnalysisCollapse, InconclusiveReasons) {
  // Not stationary (a member, or the dry bed the group is compared with).
  std::vector<CollapseRun> runs = paper_like(1.06, 0.54);
  runs[7].stationary = false;
  runs[7].stationarity = "not stationary: still rising";
  std::vector<CollapseVerdict> v = collapse_check(runs);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].answer, CollapseAnswer::inconclusive);
  EXPECT_NE(v[0].reason.find("not stationary: run wet2000/1: not stationary: still rising"),
            std::string::npos)
      << v[0].reason;
  runs = paper_like(1.06, 0.54);
  runs[0].stationary = false;
  EXPECT_EQ(collapse_check(runs)[0].answer, CollapseAnswer::inconclusive);
  // Too few replicas: one run of the 850 kg/m³ point (and even a large difference is not "no
  // collapse" then: there is no replica noise to measure it against).
  runs = paper_like(1.0, 0.54);
  runs.erase(runs.end() - 2, runs.end());
  v = collapse_check(runs);
  EXPECT_EQ(v[0].answer, CollapseAnswer::inconclusive);
  EXPECT_NE(
      v[0].reason.find(
          "too few replicas: point (γ 0.068, ρp 850) has 1 run with a value of A/A0, 2 are needed"),
      std::string::npos)
      << v[0].reason;
  // No dry run at this V.
  runs = paper_like(1.06, 0.54);
  runs.erase(runs.begin(), runs.begin() + 3);
  v = collapse_check(runs);
  EXPECT_EQ(v[0].answer, CollapseAnswer::inconclusive);
  EXPECT_NE(v[0].reason.find("no Bo = 0 run at this V"), std::string::npos) << v[0].reason;
  // An observable not measured (no band φ anywhere) is left out; A/A0 alone decides (K = 1).
  runs = paper_like(1.06, 0.54);
  for (CollapseRun& r : runs) r.values[1] = nan;
  v = collapse_check(runs);
  EXPECT_EQ(v[0].answer, CollapseAnswer::collapse) << v[0].explanation;
  EXPECT_FALSE(v[0].observables[1].measured);
  for (CollapseRun& r : runs) r.values[0] = nan;
  v = collapse_check(runs);
  EXPECT_EQ(v[0].answer, CollapseAnswer::inconclusive);
  EXPECT_NE(v[0].reason.find("no observable is measured"), std::string::npos) << v[0].reason;
}

TEST(AnalysisCollapse, GroupsNeedTwoMaterialsAndBoAboveZero) {
  // Replicas alone (one (γ, ρp)) and the dry bed at two densities get no verdict.
  std::vector<CollapseRun> runs;
  add_point(runs, "wet", 17.13, 0.16, 2000, three(1.06, 0.002), three(0.54, 0.003));
  add_point(runs, "dry2000", 0, 0, 2000, three(0.98, 0.002), three(0.60, 0.003));
  add_point(runs, "dry850", 0, 0, 850, three(0.98, 0.002), three(0.60, 0.003));
  EXPECT_TRUE(collapse_check(runs).empty());
  EXPECT_TRUE(collapse_check({}).empty());
  // Different V are never grouped: the same pair at V = 0.16 is another group, without a
  // neighbour or a dry bed of its own.
  runs = paper_like(1.06, 0.54);
  add_point(runs, "fast2000", 17.13, 0.16, 2000, three(0.9, 0.002), three(0.5, 0.003), 0.16);
  add_point(runs, "fast850", 17.13, 0.068, 850, three(0.9, 0.002), three(0.5, 0.003), 0.16);
  const std::vector<CollapseVerdict> v = collapse_check(runs);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].v_shear, 0.016);
  EXPECT_EQ(v[0].answer, CollapseAnswer::collapse);
  EXPECT_EQ(v[1].v_shear, 0.16);
  EXPECT_EQ(v[1].answer, CollapseAnswer::inconclusive);
  EXPECT_TRUE(std::isnan(v[1].neighbour_bond));
  // Bo grouped to 5 %: 17.13 and 17.63 (the paper's pair, 2.9 % apart) are one group.
  runs = paper_like(1.06, 0.54);
  for (CollapseRun& r : runs)
    if (r.point == "wet850") r.bond = 17.63;
  const std::vector<CollapseVerdict> w = collapse_check(runs);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NEAR(w[0].bond, (17.13 + 17.63) / 2, 1e-12);
}

TEST(AnalysisCollapse, BadInputThrows) {
  std::vector<CollapseRun> runs = paper_like(1.06, 0.54);
  runs[1].bond = nan;
  EXPECT_NE(invalid_argument_message([&] { collapse_check(runs); }).find("run dry/1 has Bo = nan"),
            std::string::npos);
  runs = paper_like(1.06, 0.54);
  runs[2].values.pop_back();
  EXPECT_NE(
      invalid_argument_message([&] { collapse_check(runs); }).find("1 values for 2 observables"),
      std::string::npos);
  CollapseOptions o;
  o.alpha = 0;
  EXPECT_NE(invalid_argument_message([&] { collapse_check({}, o); }).find("alpha = 0"),
            std::string::npos);
  o = CollapseOptions{};
  o.min_replicas = 1;
  EXPECT_NE(invalid_argument_message([&] { collapse_check({}, o); }).find("min_replicas = 1"),
            std::string::npos);
}

// ----- stationarity -----

TEST(AnalysisStationarity, MonitorAnswersFirst) {
  const std::vector<double> t{0, 1}, a{1, 2};
  EXPECT_TRUE(judge_stationarity(1.0, t, a).stationary);
  const Stationarity no = judge_stationarity(0.0, t, a);
  EXPECT_FALSE(no.stationary);
  EXPECT_NE(no.why.find("found no plateau"), std::string::npos) << no.why;
}

TEST(AnalysisStationarity, DriftOfTheLastQuarter) {
  // 400 samples over 10 s: the last quarter holds 101. White noise of sd 0.002 around a plateau:
  // stationary (seeded); the same noise on a rise of 0.02 per s (0.05 over the quarter, 25 sd):
  // not stationary.
  auto rng = make_rng(2);
  std::vector<double> t, flat, rise;
  for (int i = 0; i <= 400; ++i) {
    t.push_back(0.025 * i);
    const double e = gsl_ran_gaussian(rng.get(), 0.002);
    flat.push_back(1.0 + e);
    rise.push_back(1.0 + 0.02 * t.back() + e);
  }
  const Stationarity f = judge_stationarity(std::nullopt, t, flat);
  EXPECT_TRUE(f.stationary) << f.why;
  const Stationarity r = judge_stationarity(std::nullopt, t, rise);
  EXPECT_FALSE(r.stationary) << r.why;
  // 0.02/s over the quarter's 2.5 s: +0.05; the fit to block means of this seed gives 0.0495.
  EXPECT_NE(r.why.find("not stationary: A/A0 drifts by +0.049"), std::string::npos) << r.why;
  // Too few samples in the last quarter to judge (9 < 10): not stationary, and why.
  const std::vector<double> ts{0,  1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11, 12, 13, 14, 15, 16,
                               17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};
  const std::vector<double> as(ts.size(), 1.0);
  const Stationarity few = judge_stationarity(std::nullopt, ts, as);  // t >= 24: 9 samples
  EXPECT_FALSE(few.stationary);
  EXPECT_NE(few.why.find("9 samples in the last quarter"), std::string::npos) << few.why;
  EXPECT_FALSE(judge_stationarity(std::nullopt, {}, {}).stationary);
}

// ----- collapse_inputs -----

TEST(AnalysisCollapse, InputsFromRecordedSeries) {
  // Series t = 0..7 s: the last quarter is t >= 5.25, samples 6 and 7 (too few to judge: not
  // stationary without a monitor; stationary with its stop).
  const std::vector<double> t{0, 1, 2, 3, 4, 5, 6, 7}, a{1, 1, 1, 1, 1, 1, 1.02, 1.04},
      bad_t{0, 2, 1};
  std::vector<CollapseSource> sources(4);
  sources[0] = {"a", "pa", 10, 0.16, 2000, 0.016, t, a, std::nullopt, 0.55};
  sources[1] = {"b", "pb", 10, 0.07, 875, 0.016, t, a, 1.0, nan};
  sources[2] = {"c", "pc", 10, 0.07, 875, 0.016, {}, {}, std::nullopt, 0.5};  // no series: left out
  sources[3] = {"d",          "pd",  10,    0.07,
                875,          0.016, bad_t, std::span<const double>(a).first(3),
                std::nullopt, 0.5};
  const CollapseInputs in = collapse_inputs(sources);
  ASSERT_EQ(in.runs.size(), 2u);
  EXPECT_EQ(in.runs[0].id, "a");
  EXPECT_EQ(in.runs[0].point, "pa");
  ASSERT_EQ(in.runs[0].values.size(), 2u);
  EXPECT_NEAR(in.runs[0].values[0], 1.03, 1e-15);
  EXPECT_EQ(in.runs[0].values[1], 0.55);
  EXPECT_FALSE(in.runs[0].stationary);
  EXPECT_NE(in.runs[0].stationarity.find("2 samples in the last quarter"), std::string::npos);
  EXPECT_TRUE(in.runs[1].stationary);
  EXPECT_TRUE(std::isnan(in.runs[1].values[1]));
  ASSERT_EQ(in.left_out.size(), 1u);
  EXPECT_NE(in.left_out[0].find("run d: stationary_value: t decreases"), std::string::npos)
      << in.left_out[0];
}

}  // namespace
}  // namespace wetdem
