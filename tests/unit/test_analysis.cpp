// The analysis of a study: the Bo_c fit of paper eq. 9 (PHYSICS.md §5) on synthetic data with
// known parameters and noise, the coverage of its 95 % intervals (a check of the standard errors,
// not only of the point), degenerate input, block-averaged stationary values against white and
// AR(1) noise of known variance, and the grouping of runs by V and Bo (the collapse check itself,
// the bootstrap intervals and the replica means: test_analysis_collapse.cpp,
// test_analysis_bootstrap.cpp).
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gsl/gsl_statistics_double.h>
#include <gtest/gtest.h>

#include <cmath>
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

// 200 equally spaced Bo_loc in [0, 40] (the range of a shear band's Bo_loc well below Bo_c).
std::vector<double> bo_grid(std::size_t n = 200, double hi = 40) {
  std::vector<double> bo(n);
  for (std::size_t i = 0; i < n; ++i)
    bo[i] = hi * static_cast<double>(i) / static_cast<double>(n - 1);
  return bo;
}

// φ = φ0 (1 - Bo / Bo_c) + N(0, σ²) (paper eq. 9).
std::vector<double> eq9(const std::vector<double>& bo, double phi0, double bo_c, double sigma,
                        gsl_rng* rng) {
  std::vector<double> phi(bo.size());
  for (std::size_t i = 0; i < bo.size(); ++i)
    phi[i] = phi0 * (1 - bo[i] / bo_c) + (sigma > 0 ? gsl_ran_gaussian(rng, sigma) : 0.0);
  return phi;
}

using test::invalid_argument_message;

// Coverage of the 95 % Bo_c interval over `trials` seeds, the ratio of the empirical sd of
// Bo_c to the mean reported se, and the mean Bo_c with its standard error.
struct Coverage {
  double bo_c = 0, phi0 = 0, se_ratio = 0, mean = 0, mean_se = 0;
};
Coverage coverage(bool fixed, double bo_c, int trials) {
  const std::vector<double> bo = bo_grid();
  int in_bo = 0, in_phi = 0;
  std::vector<double> est, se;
  for (int s = 0; s < trials; ++s) {
    auto rng = make_rng(1000 + static_cast<unsigned long>(s));
    const std::vector<double> phi = eq9(bo, 0.6, bo_c, 0.005, rng.get());
    const BondFit f = fixed ? fit_bond_fixed(bo, phi, 0.6) : fit_bond_free(bo, phi);
    in_bo += f.bo_c_lo <= bo_c && bo_c <= f.bo_c_hi;
    in_phi += f.phi0_lo <= 0.6 && 0.6 <= f.phi0_hi;
    est.push_back(f.bo_c);
    se.push_back(f.bo_c_se);
  }
  const double sd = gsl_stats_sd(est.data(), 1, est.size());
  return {in_bo / double(trials), in_phi / double(trials),
          sd / gsl_stats_mean(se.data(), 1, se.size()), gsl_stats_mean(est.data(), 1, est.size()),
          sd / std::sqrt(double(trials))};
}

// Binomial 3σ of an observed coverage p = 0.95 over `trials` independent trials.
double binomial_3sigma(int trials) { return 3 * std::sqrt(0.95 * 0.05 / trials); }
// 3σ of the relative error of a sample sd from `trials` normal draws: 3 / sqrt(2 (trials - 1)).
double sd_3sigma(int trials) { return 3 / std::sqrt(2.0 * (trials - 1)); }

// 2000 seeds (0.1 s): 300 seeds gave an sd ratio of 0.86, a 3.6σ low draw with that seed set,
// while 5000 seeds give 0.99; the larger set keeps the check sharp (3σ: coverage ± 0.015, sd
// ratio ± 4.7 %) without depending on a lucky seed range.
constexpr int coverage_trials = 2000;

// ----- fit_bond_free -----

TEST(AnalysisFitFree, RecoversBoCWithinItsInterval) {
  auto rng = make_rng(42);
  const std::vector<double> bo = bo_grid();
  const BondFit f = fit_bond_free(bo, eq9(bo, 0.6, 80, 0.005, rng.get()));
  EXPECT_FALSE(f.phi0_fixed);
  EXPECT_EQ(f.n, 200u);
  // The 95 % interval contains the true Bo_c = 80 and φ0 = 0.6 (one seed; the coverage test below
  // checks the rate).
  EXPECT_LE(f.bo_c_lo, 80);
  EXPECT_GE(f.bo_c_hi, 80);
  EXPECT_LE(f.phi0_lo, 0.6);
  EXPECT_GE(f.phi0_hi, 0.6);
  EXPECT_LT(f.bo_c_lo, f.bo_c);
  EXPECT_GT(f.bo_c_hi, f.bo_c);
  // Standard errors against their closed forms for equally spaced x (linear regression):
  // se(b) = σ / sqrt(Sxx), Sxx = n var_pop(x). Tolerance 15 %: the fitted σ from 198 dof has a
  // relative sd 1/sqrt(2·198) = 5 %, 3σ.
  const double sxx = 200 * gsl_stats_variance(bo.data(), 1, bo.size()) * 199.0 / 200.0;
  EXPECT_NEAR(f.slope_se, 0.005 / std::sqrt(sxx), 0.15 * 0.005 / std::sqrt(sxx));
  EXPECT_NEAR(f.slope, -0.6 / 80, 4 * f.slope_se);  // 4σ of the fit's own error
  // The residual RMS is the noise σ (198 dof: relative sd 5 %, 3σ = 15 %).
  EXPECT_NEAR(f.residual_rms, 0.005, 0.15 * 0.005);
  EXPECT_NEAR(f.chi2, 200 * f.residual_rms * f.residual_rms, 1e-15);  // definition
}

TEST(AnalysisFitFree, IntervalCoverageIs95Percent) {
  constexpr int trials = coverage_trials;
  const Coverage c = coverage(false, 80, trials);
  // 0.95 ± binomial 3σ: the standard errors, not only the point.
  EXPECT_NEAR(c.bo_c, 0.95, binomial_3sigma(trials));
  EXPECT_NEAR(c.phi0, 0.95, binomial_3sigma(trials));
  // The spread of Bo_c over seeds equals the reported (delta-method) se, to the 3σ of an sd.
  EXPECT_NEAR(c.se_ratio, 1.0, sd_3sigma(trials));
  // No bias beyond the delta method's second order (relative (se_b/b)² ~ 2e-5, below 3σ here).
  EXPECT_NEAR(c.mean, 80, 3 * c.mean_se);
}

TEST(AnalysisFitFree, NoiselessDataIsExact) {
  const std::vector<double> bo = bo_grid();
  const BondFit f = fit_bond_free(bo, eq9(bo, 0.6, 80, 0, nullptr));
  // Exact data: only rounding (double precision, 200 terms) separates the fit from eq. 9.
  EXPECT_NEAR(f.bo_c, 80, 80 * 1e-9);
  EXPECT_NEAR(f.phi0, 0.6, 0.6 * 1e-9);
  EXPECT_NEAR(f.residual_rms, 0, 1e-12);
  EXPECT_NEAR(f.chi2, 0, 1e-12);
  EXPECT_NEAR(f.bo_c_se, 0, 80 * 1e-9);
}

TEST(AnalysisFitFree, PaperCriticalBondNumbers) {
  // The paper's two values (PHYSICS.md §5) come back from exact data.
  for (const double bo_c : {80.58, 159.11}) {
    const std::vector<double> bo = bo_grid(50, 60);
    EXPECT_NEAR(fit_bond_free(bo, eq9(bo, 0.6, bo_c, 0, nullptr)).bo_c, bo_c, bo_c * 1e-9);
  }
}

// ----- fit_bond_fixed -----

TEST(AnalysisFitFixed, RecoversBoCWithinItsInterval) {
  auto rng = make_rng(7);
  const std::vector<double> bo = bo_grid();
  const BondFit f = fit_bond_fixed(bo, eq9(bo, 0.6, 160, 0.005, rng.get()), 0.6);
  EXPECT_TRUE(f.phi0_fixed);
  EXPECT_EQ(f.n, 200u);
  // φ0 is given, not fitted: no error, a point interval (analysis.hpp).
  EXPECT_EQ(f.phi0, 0.6);
  EXPECT_EQ(f.phi0_se, 0);
  EXPECT_EQ(f.phi0_lo, 0.6);
  EXPECT_EQ(f.phi0_hi, 0.6);
  EXPECT_LE(f.bo_c_lo, 160);
  EXPECT_GE(f.bo_c_hi, 160);
  // Through the origin: se(b) = σ / sqrt(Σx²); 199 dof, 3σ = 15 %.
  double sxx0 = 0;
  for (double x : bo) sxx0 += x * x;
  EXPECT_NEAR(f.slope_se, 0.005 / std::sqrt(sxx0), 0.15 * 0.005 / std::sqrt(sxx0));
  EXPECT_NEAR(f.residual_rms, 0.005, 0.15 * 0.005);
}

TEST(AnalysisFitFixed, IntervalCoverageIs95Percent) {
  constexpr int trials = coverage_trials;
  const Coverage c = coverage(true, 160, trials);
  EXPECT_NEAR(c.bo_c, 0.95, binomial_3sigma(trials));  // binomial 3σ, as for the free fit
  EXPECT_NEAR(c.se_ratio, 1.0, sd_3sigma(trials));     // 3σ of an sd
  EXPECT_NEAR(c.mean, 160, 3 * c.mean_se);             // 3σ of the mean
  EXPECT_EQ(c.phi0, 1.0);                              // the point interval is φ0 itself
}

TEST(AnalysisFitFixed, NoiselessDataIsExact) {
  const std::vector<double> bo = bo_grid();
  const BondFit f = fit_bond_fixed(bo, eq9(bo, 0.6, 160, 0, nullptr));  // default φ0 = 0.60
  EXPECT_NEAR(f.bo_c, 160, 160 * 1e-9);                                 // rounding only
  EXPECT_NEAR(f.residual_rms, 0, 1e-12);
  EXPECT_NEAR(f.bo_c_se, 0, 160 * 1e-9);
}

// ----- degenerate fits: std::invalid_argument naming the reason, never a number -----

TEST(AnalysisFitDegenerate, TooFewPoints) {
  const std::string one = invalid_argument_message([] { fit_bond_free({1}, {0.5}); });
  EXPECT_NE(one.find("1 (Bo_loc, φ) pairs, at least 3"), std::string::npos) << one;
  const std::string two = invalid_argument_message([] { fit_bond_free({1, 2}, {0.5, 0.4}); });
  EXPECT_NE(two.find("2 (Bo_loc, φ) pairs, at least 3"), std::string::npos) << two;
  const std::string fixed1 = invalid_argument_message([] { fit_bond_fixed({1}, {0.5}); });
  EXPECT_NE(fixed1.find("1 (Bo_loc, φ) pairs, at least 2"), std::string::npos) << fixed1;
  const std::string none = invalid_argument_message([] { fit_bond_fixed({}, {}); });
  EXPECT_NE(none.find("0 (Bo_loc, φ) pairs"), std::string::npos) << none;
  // Two points are enough with φ0 fixed (1 parameter, 1 dof).
  EXPECT_NO_THROW(fit_bond_fixed({10, 20}, {0.52, 0.45}));
}

TEST(AnalysisFitDegenerate, AllBoLocEqual) {
  const std::string m = invalid_argument_message([] {
    fit_bond_free({5, 5, 5}, {0.5, 0.4, 0.45});
  });
  EXPECT_NE(m.find("all 3 Bo_loc values equal 5"), std::string::npos) << m;
  EXPECT_NE(m.find("no slope"), std::string::npos) << m;
  const std::string z = invalid_argument_message([] { fit_bond_fixed({0, 0}, {0.5, 0.6}); });
  EXPECT_NE(z.find("all 2 Bo_loc values are 0"), std::string::npos) << z;
}

TEST(AnalysisFitDegenerate, PositiveOrZeroSlope) {
  const std::string up = invalid_argument_message([] {
    fit_bond_free({1, 2, 3, 4}, {0.50, 0.51, 0.52, 0.53});
  });
  EXPECT_NE(up.find("slope"), std::string::npos) << up;
  EXPECT_NE(up.find("no critical Bond number"), std::string::npos) << up;
  const std::string flat = invalid_argument_message([] {
    fit_bond_free({1, 2, 3}, {0.5, 0.5, 0.5});
  });
  EXPECT_NE(flat.find(">= 0"), std::string::npos) << flat;
  // Fixed φ0 = 0.6 and φ above it: the line through (0, 0.6) rises.
  const std::string fixed_up = invalid_argument_message([] {
    fit_bond_fixed({1, 2}, {0.61, 0.62});
  });
  EXPECT_NE(fixed_up.find("no critical Bond number"), std::string::npos) << fixed_up;
}

TEST(AnalysisFitDegenerate, NonPositiveIntercept) {
  const std::string m = invalid_argument_message([] {
    fit_bond_free({1, 2, 3}, {-0.2, -0.3, -0.4});
  });
  EXPECT_NE(m.find("intercept"), std::string::npos) << m;
  const std::string p = invalid_argument_message([] { fit_bond_fixed({1, 2}, {0.5, 0.4}, 0); });
  EXPECT_NE(p.find("φ0 = 0 must be finite and positive"), std::string::npos) << p;
}

TEST(AnalysisFitDegenerate, NonFiniteOrMismatchedInput) {
  const std::string a = invalid_argument_message([] {
    fit_bond_free({1, nan, 3}, {0.5, 0.4, 0.3});
  });
  EXPECT_NE(a.find("Bo_loc[1] = nan is not finite"), std::string::npos) << a;
  const std::string b = invalid_argument_message([] { fit_bond_free({1, 2, 3}, {0.5, 0.4, nan}); });
  EXPECT_NE(b.find("φ[2] = nan is not finite"), std::string::npos) << b;
  const std::string c = invalid_argument_message([] {
    fit_bond_fixed({1, 2}, {0.5, std::numeric_limits<double>::infinity()});
  });
  EXPECT_NE(c.find("is not finite"), std::string::npos) << c;
  const std::string d = invalid_argument_message([] { fit_bond_free({1, 2, 3}, {0.5, 0.4}); });
  EXPECT_NE(d.find("3 Bo_loc values but 2 φ values"), std::string::npos) << d;
}

// ----- stationary_value -----

std::vector<double> times(std::size_t n) {
  std::vector<double> t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = 0.01 * static_cast<double>(i);
  return t;
}

TEST(AnalysisStationary, ConstantSignalHasZeroError) {
  const std::vector<double> x(1003, 0.8137);  // 1003: blocks of unequal size (200 and 201)
  const StationaryValue s = stationary_value(times(x.size()), x, 0.0);
  EXPECT_EQ(s.mean, 0.8137);  // the mean of equal values is that value (GSL's running mean)
  EXPECT_EQ(s.se, 0);
  EXPECT_EQ(s.samples, 1003u);
  EXPECT_EQ(s.blocks, 5u);
}

TEST(AnalysisStationary, WhiteNoiseErrorIsSigmaOverSqrtN) {
  constexpr std::size_t n = 10000, blocks = 100;
  constexpr double sigma = 0.02, mu = 0.9;
  auto rng = make_rng(3);
  std::vector<double> x(n);
  for (double& v : x) v = mu + gsl_ran_gaussian(rng.get(), sigma);
  const StationaryValue s = stationary_value(times(n), x, 0.0, blocks);
  const double expected = sigma / std::sqrt(double(n));
  // se from 100 block means: relative sd 1/sqrt(2·99) = 7 %; tolerance 3σ = 21 %.
  EXPECT_NEAR(s.se, expected, 3 / std::sqrt(2.0 * (blocks - 1)) * expected);
  EXPECT_NEAR(s.mean, mu, 4 * expected);  // 4σ of the mean
}

TEST(AnalysisStationary, WhiteNoiseIntervalCoverage) {
  // Over 300 seeds with the default 5 blocks, mean ± t(0.975, 4) se covers μ 95 % of the time
  // (the block se is an sd from 4 dof: the t quantile makes the interval exact for normal data).
  constexpr int trials = 300;
  const double t = gsl_cdf_tdist_Pinv(0.975, 4);
  int in = 0;
  for (int k = 0; k < trials; ++k) {
    auto rng = make_rng(500 + static_cast<unsigned long>(k));
    std::vector<double> x(1000);
    for (double& v : x) v = 1 + gsl_ran_gaussian(rng.get(), 0.1);
    const StationaryValue s = stationary_value(times(x.size()), x, 0.0);
    in += std::abs(s.mean - 1) <= t * s.se;
  }
  EXPECT_NEAR(in / double(trials), 0.95, binomial_3sigma(trials));  // binomial 3σ
}

TEST(AnalysisStationary, CorrelatedSeriesHasLargerError) {
  // AR(1): x_i = ρ x_{i-1} + e_i, stationary variance σe² / (1 - ρ²); the variance of the mean of
  // n samples is var(x) (1 + ρ) / (1 - ρ) / n for n >> 1/(1 - ρ) (integrated autocorrelation).
  constexpr std::size_t n = 20000, blocks = 20;  // blocks of 1000 >> correlation time 10
  constexpr double rho = 0.9, sigma_e = 0.01;
  auto rng = make_rng(11);
  std::vector<double> x(n);
  double prev = gsl_ran_gaussian(rng.get(), sigma_e / std::sqrt(1 - rho * rho));
  for (double& v : x) v = prev = rho * prev + gsl_ran_gaussian(rng.get(), sigma_e);
  const StationaryValue s = stationary_value(times(n), x, 0.0, blocks);
  const double naive = gsl_stats_sd(x.data(), 1, n) / std::sqrt(double(n));
  const double sigma_x = sigma_e / std::sqrt(1 - rho * rho);
  const double expected = sigma_x * std::sqrt((1 + rho) / (1 - rho) / double(n));  // 4.36 naive
  // Block averaging sees the correlation: well above the naive error (expected ratio 4.4).
  EXPECT_GT(s.se, 2.5 * naive);
  // And matches the closed form: 20 blocks, relative sd 1/sqrt(2·19) = 16 %, 3σ = 49 %.
  EXPECT_NEAR(s.se, expected, 3 / std::sqrt(2.0 * (blocks - 1)) * expected);
}

TEST(AnalysisStationary, TFromSelectsSamples) {
  const std::vector<double> t = times(100);  // 0, 0.01, ..., 0.99
  std::vector<double> x(100, 10.0);
  for (std::size_t i = 50; i < 100; ++i) x[i] = 1.0 + 0.001 * static_cast<double>(i % 2);
  const StationaryValue s = stationary_value(t, x, t[50]);  // t >= t_from: sample 50 is in
  EXPECT_EQ(s.samples, 50u);
  EXPECT_EQ(s.t_from, t[50]);
  EXPECT_NEAR(s.mean, 1.0005, 1e-14);  // 25 of 1.0 and 25 of 1.001; rounding only
  EXPECT_LT(s.se, 1e-3);               // the transient at 10 is out
  // Fewer samples than blocks: as many blocks as samples; one sample: no error.
  const StationaryValue three = stationary_value(t, x, t[97], 5);
  EXPECT_EQ(three.samples, 3u);
  EXPECT_EQ(three.blocks, 3u);
  const StationaryValue one = stationary_value(t, x, t[99], 5);
  EXPECT_EQ(one.samples, 1u);
  EXPECT_EQ(one.mean, x[99]);
  EXPECT_TRUE(std::isnan(one.se));
  EXPECT_TRUE(std::isnan(stationary_value(t, x, 0.5, 1).se));  // one block: no spread
}

TEST(AnalysisStationary, BadInputThrows) {
  const std::vector<double> t = times(10), x(10, 1.0);
  const std::string late = invalid_argument_message([&] { stationary_value(t, x, 5.0); });
  EXPECT_NE(late.find("no sample has t >= t_from = 5"), std::string::npos) << late;
  const std::string empty = invalid_argument_message([] { stationary_value({}, {}, 0.0); });
  EXPECT_NE(empty.find("is empty"), std::string::npos) << empty;
  const std::string size =
      invalid_argument_message([&] { stationary_value(t, std::vector<double>(9, 1.0), 0.0); });
  EXPECT_NE(size.find("10 times but 9 samples"), std::string::npos) << size;
  const std::string zero = invalid_argument_message([&] { stationary_value(t, x, 0.0, 0); });
  EXPECT_NE(zero.find("0 blocks"), std::string::npos) << zero;
  std::vector<double> xn = x;
  xn[7] = nan;
  const std::string bad = invalid_argument_message([&] { stationary_value(t, xn, 0.0); });
  EXPECT_NE(bad.find("x[7] = nan"), std::string::npos) << bad;
  EXPECT_NO_THROW(stationary_value(t, xn, t[8]));  // a NaN before t_from is not used
  std::vector<double> tb = t;
  tb[4] = 0.0;
  const std::string order = invalid_argument_message([&] { stationary_value(tb, x, 0.0); });
  EXPECT_NE(order.find("t decreases"), std::string::npos) << order;
}

// ----- field_rms_difference -----

TEST(AnalysisCollapseField, RmsIgnoresNanCells) {
  // Cells 0 and 3 are finite in both: differences 0.3 and 0.4, RMS sqrt((0.09 + 0.16) / 2).
  const std::vector<double> a{0.5, nan, 0.2, 0.6};
  const std::vector<double> b{0.2, 0.3, nan, 0.2};
  EXPECT_NEAR(field_rms_difference(a, b), std::sqrt(0.125), 1e-15);  // rounding only
  EXPECT_EQ(field_rms_difference(a, a), 0);
  EXPECT_TRUE(std::isnan(field_rms_difference({nan, 1}, {1, nan})));  // no common cell
  EXPECT_TRUE(std::isnan(field_rms_difference({}, {})));
  const std::string m = invalid_argument_message([] { field_rms_difference({1, 2}, {1, 2, 3}); });
  EXPECT_NE(m.find("2 and 3 cells"), std::string::npos) << m;
}

// ----- grouping: cluster_values, equal_bo_groups -----

TEST(AnalysisGrouping, ClustersAreMeasuredFromTheLowestValue) {
  // 1.00, 1.04 and 1.08 at 5 %: 1.08 is 8 % above the lowest, so it starts a new cluster even
  // though it is within 5 % of 1.04 (no chaining). Equal values keep their order.
  const std::vector<double> v{1.08, 1.00, 2.0, 1.04, 1.00};
  const std::vector<ValueCluster> c = cluster_values(v, 0.05);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0].members, (std::vector<std::size_t>{1, 4, 3}));
  EXPECT_NEAR(c[0].mean, (1.00 + 1.00 + 1.04) / 3, 1e-15);
  EXPECT_EQ(c[1].members, (std::vector<std::size_t>{0}));
  EXPECT_EQ(c[2].members, (std::vector<std::size_t>{2}));
  EXPECT_EQ(c[2].mean, 2.0);
  // A subset, in the order given for ties; exact values at tolerance 0.
  const std::vector<ValueCluster> s = cluster_values(v, {4, 2, 1}, 0);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].members, (std::vector<std::size_t>{4, 1}));
  EXPECT_EQ(s[1].members, (std::vector<std::size_t>{2}));
  EXPECT_TRUE(cluster_values({}, 0.05).empty());
}

TEST(AnalysisGrouping, EqualBoGroupsNeedDifferentGammaAndRho) {
  // The paper's pair, 17.13 and 17.63 (2.9 % apart), a replica of one of them, and a dry run.
  const std::vector<double> bond{17.63, 0, 17.13, 17.13};
  const std::vector<double> gamma{0.07, 0, 0.16, 0.16};
  const std::vector<double> rho{850, 2000, 2000, 2000};
  const std::vector<ValueCluster> g = equal_bo_groups(bond, gamma, rho, kEqualBoTolerance);
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].members, (std::vector<std::size_t>{2, 3, 0}));
  // Replicas alone (one (γ, ρp)) test nothing.
  EXPECT_TRUE(equal_bo_groups({17.13, 17.13}, {0.16, 0.16}, {2000, 2000}, 0.05).empty());
}

}  // namespace
}  // namespace wetdem
