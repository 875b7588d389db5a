// The Bo_c fit's bootstrap over runs (study/analysis.hpp fit_bond_bootstrap) and the replica means
// (replica_mean, replica_point_key): synthetic studies with a known Bo_c whose runs carry their own
// offset (a realisation shared by all cells of a run, as in a DEM run) on top of cell noise, the
// coverage of the percentile interval over seeded trials, and the cases without an interval.
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "study/analysis.hpp"
#include "tests/support/rng.hpp"

namespace wetdem {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

using test::make_rng;
using test::Rng;

// A synthetic study at one V: `runs` runs whose band cells centre on Bo_loc spread evenly over
// [5, 60] (each run's cells within ±5 of its centre, as the bulk band cells of one γ), φ =
// φ0 (1 - Bo_loc / Bo_c) + u_run + e_cell with u_run ~ N(0, sd_run²) (the run's realisation) and
// e_cell ~ N(0, sd_cell²).
std::vector<FitRun> study(gsl_rng* rng, std::size_t runs, std::size_t cells, double bo_c,
                          double sd_run, double sd_cell, double phi0 = 0.6) {
  std::vector<FitRun> out;
  for (std::size_t r = 0; r < runs; ++r) {
    FitRun f;
    f.id = "run" + std::to_string(r);
    f.point = "point" + std::to_string(r);
    const double centre = 5 + 55 * static_cast<double>(r) / static_cast<double>(runs - 1);
    const double u = gsl_ran_gaussian(rng, sd_run);
    for (std::size_t c = 0; c < cells; ++c) {
      const double bo = centre + 10 * (gsl_rng_uniform(rng) - 0.5);
      f.bo_local.push_back(bo);
      f.phi.push_back(phi0 * (1 - bo / bo_c) + u + gsl_ran_gaussian(rng, sd_cell));
    }
    out.push_back(std::move(f));
  }
  return out;
}

// Coverage of the true Bo_c = 100 by the bootstrap percentile interval and by the pooled fit's own
// (cell-level, delta-method) interval, over `trials` seeded studies of 12 runs x 15 cells with a
// run offset of sd 0.01 and cell noise of sd 0.005.
struct Coverage {
  double bootstrap = 0, cell_level = 0;
};
Coverage coverage(bool fixed, int trials, bool expanded = true) {
  int in_boot = 0, in_cell = 0;
  BootstrapOptions o;
  o.resamples = 1000;
  o.expanded = expanded;
  for (int t = 0; t < trials; ++t) {
    auto rng = make_rng(5000 + static_cast<unsigned long>(t));
    const std::vector<FitRun> runs = study(rng.get(), 12, 15, 100, 0.01, 0.005);
    o.seed = 77 + static_cast<std::uint64_t>(t);
    const BondBootstrap b = fit_bond_bootstrap(runs, fixed, 0.6, o);
    EXPECT_TRUE(b.has_interval) << b.why;
    in_boot += b.bo_c_lo <= 100 && 100 <= b.bo_c_hi;
    in_cell += b.fit.bo_c_lo <= 100 && 100 <= b.fit.bo_c_hi;
  }
  return {in_boot / double(trials), in_cell / double(trials)};
}

// 200 trials; accepted 0.88-0.99, the binomial 3σ of 200 trials at 0.95 being ±0.046 (over 1000
// trials of this study the expanded interval covers 0.959 with φ0 free and 0.938 fixed; the
// plain percentile interval 0.900 and 0.900, which is why the expansion is the default). The
// cell-level interval of the pooled fit must come out far below: it treats the 180 cells as
// independent while the 12 run offsets dominate the error (about 0.35 here), which is the reason
// for the bootstrap.
constexpr int kTrials = 200;

TEST(AnalysisBootstrap, PercentileIntervalCoversTheTrueBoCAbout95Percent) {
  const Coverage free = coverage(false, kTrials);
  const Coverage plain = coverage(false, kTrials, false);
  std::printf(
      "bootstrap coverage, φ0 free: %.3f (plain percentile %.3f, cell-level interval %.3f)\n",
      free.bootstrap, plain.bootstrap, free.cell_level);
  EXPECT_GE(free.bootstrap, plain.bootstrap);  // the expansion only widens
  EXPECT_GE(free.bootstrap, 0.88);
  EXPECT_LE(free.bootstrap, 0.99);
  EXPECT_LT(free.cell_level, 0.75);
  const Coverage fixed = coverage(true, kTrials);
  std::printf("bootstrap coverage, φ0 fixed: %.3f (cell-level interval: %.3f)\n", fixed.bootstrap,
              fixed.cell_level);
  EXPECT_GE(fixed.bootstrap, 0.88);
  EXPECT_LE(fixed.bootstrap, 0.99);
  EXPECT_LT(fixed.cell_level, 0.75);
}

TEST(AnalysisBootstrap, PointEstimateIsThePooledFitAndTheIntervalIsSeeded) {
  auto rng = make_rng(3);
  const std::vector<FitRun> runs = study(rng.get(), 8, 10, 80, 0.005, 0.005);
  std::vector<double> bo, phi;
  for (const FitRun& r : runs)
    bo.insert(bo.end(), r.bo_local.begin(), r.bo_local.end()),
        phi.insert(phi.end(), r.phi.begin(), r.phi.end());
  const BondFit pooled = fit_bond_free(bo, phi);
  const BondBootstrap a = fit_bond_bootstrap(runs, false);
  EXPECT_EQ(a.fit.bo_c, pooled.bo_c);  // the same least squares on the same pairs
  EXPECT_EQ(a.fit.n, 80u);
  EXPECT_EQ(a.runs, 8u);
  EXPECT_EQ(a.points, 8u);
  EXPECT_EQ(a.units, 8u);
  EXPECT_EQ(a.resamples, 2000u);
  ASSERT_TRUE(a.has_interval) << a.why;
  EXPECT_LT(a.bo_c_lo, a.fit.bo_c);
  EXPECT_GT(a.bo_c_hi, a.fit.bo_c);
  EXPECT_LT(a.phi0_lo, a.fit.phi0);
  EXPECT_GT(a.phi0_hi, a.fit.phi0);
  // Deterministic: the same seed gives the same interval to the last bit, another seed another.
  const BondBootstrap b = fit_bond_bootstrap(runs, false);
  EXPECT_EQ(a.bo_c_lo, b.bo_c_lo);
  EXPECT_EQ(a.bo_c_hi, b.bo_c_hi);
  BootstrapOptions o;
  o.seed = 19;
  const BondBootstrap c = fit_bond_bootstrap(runs, false, 0.6, o);
  EXPECT_NE(a.bo_c_lo, c.bo_c_lo);
  // φ0 fixed: its "interval" is φ0 itself.
  const BondBootstrap f = fit_bond_bootstrap(runs, true, 0.6);
  EXPECT_EQ(f.phi0_lo, 0.6);
  EXPECT_EQ(f.phi0_hi, 0.6);
}

TEST(AnalysisBootstrap, ResamplingByPointKeepsReplicasTogether) {
  // 6 runs, pairs of replicas of 3 points: by run 6 units, by point 3 (below the minimum: no
  // interval, and the reason says how many there are).
  auto rng = make_rng(4);
  std::vector<FitRun> runs = study(rng.get(), 6, 10, 80, 0.005, 0.005);
  for (std::size_t r = 0; r < runs.size(); ++r) runs[r].point = "point" + std::to_string(r / 2);
  BootstrapOptions o;
  o.unit = ResampleUnit::point;
  const BondBootstrap p = fit_bond_bootstrap(runs, false, 0.6, o);
  EXPECT_EQ(p.runs, 6u);
  EXPECT_EQ(p.points, 3u);
  EXPECT_EQ(p.units, 3u);
  EXPECT_FALSE(p.has_interval);
  EXPECT_TRUE(std::isnan(p.bo_c_lo));
  EXPECT_NE(p.why.find("3 independent points with band cells, at least 5 are needed"),
            std::string::npos)
      << p.why;
  const BondBootstrap r = fit_bond_bootstrap(runs, false);
  EXPECT_EQ(r.units, 6u);
  EXPECT_TRUE(r.has_interval) << r.why;
}

TEST(AnalysisBootstrap, RunsWithoutCellsDoNotCountAndTooFewRunsHaveNoInterval) {
  auto rng = make_rng(5);
  std::vector<FitRun> runs = study(rng.get(), 4, 10, 80, 0.005, 0.005);
  runs.push_back({"empty", "pe", {}, {}});  // a run without bulk band cells
  const BondBootstrap b = fit_bond_bootstrap(runs, true);
  EXPECT_EQ(b.runs, 4u);
  EXPECT_FALSE(b.has_interval);
  EXPECT_NE(b.why.find("4 independent runs with band cells, at least 5 are needed"),
            std::string::npos)
      << b.why;
  EXPECT_GT(b.fit.bo_c, 0);  // the pooled fit is still given
}

TEST(AnalysisBootstrap, DataThatDoNotBoundBoCGiveAnOpenInterval) {
  // φ barely falls with Bo_loc (true Bo_c = 2000) under run offsets of ±0.02, written out: 6 runs
  // centred at Bo_loc 5, 16, ..., 60 with cells at ±1 around the centre, offsets +, -, 0, +, -, 0
  // (0.02). The pooled slope is negative (-5.1e-4 by hand), but with six runs many resamples have a
  // slope >= 0, i.e. no critical Bond number: the upper end is +∞, never a finite number.
  const double u[6] = {0.02, -0.02, 0, 0.02, -0.02, 0};
  std::vector<FitRun> runs;
  for (int r = 0; r < 6; ++r) {
    FitRun f{"r" + std::to_string(r), "p" + std::to_string(r), {}, {}};
    for (double dx : {-1.0, 0.0, 1.0}) {
      const double bo = 5 + 11 * r + dx;
      f.bo_local.push_back(bo);
      f.phi.push_back(0.6 * (1 - bo / 2000) + u[r]);
    }
    runs.push_back(f);
  }
  const BondBootstrap b = fit_bond_bootstrap(runs, false);
  EXPECT_NEAR(b.fit.slope, -0.6 / 2000 - 0.44 * 3 / (2117.5 * 3 + 6 * 2), 1e-12);
  ASSERT_TRUE(b.has_interval) << b.why;
  std::printf("open interval: %zu of %zu resamples without a critical Bo\n", b.no_critical,
              b.resamples);
  EXPECT_GT(b.no_critical, b.resamples / 40) << "more than 2.5 % without a critical Bo";
  EXPECT_TRUE(std::isinf(b.bo_c_hi));
  EXPECT_TRUE(std::isfinite(b.bo_c_lo));
  EXPECT_GT(b.bo_c_lo, 0);
}

TEST(AnalysisBootstrap, SamplesBehindTheBoCInterval) {
  // bo_c_samples holds every resample in the order drawn; the interval's ends are its
  // percentiles at the tail (type 7 between neighbouring order statistics).
  auto rng = make_rng(6);
  const std::vector<FitRun> runs = study(rng.get(), 8, 10, 80, 0.005, 0.005);
  const BondBootstrap b = fit_bond_bootstrap(runs, false);
  ASSERT_TRUE(b.has_interval) << b.why;
  ASSERT_EQ(b.bo_c_samples.size(), b.resamples);
  std::vector<double> v;
  for (double x : b.bo_c_samples)
    if (!std::isnan(x)) v.push_back(x);
  EXPECT_EQ(v.size(), b.resamples - b.degenerate);
  std::sort(v.begin(), v.end());
  const double h = b.tail * double(v.size() - 1);
  const auto k = static_cast<std::size_t>(std::floor(h));
  EXPECT_GE(b.bo_c_lo, v[k]);
  EXPECT_LE(b.bo_c_lo, v[k + 1]);
  EXPECT_NEAR(b.bo_c_lo, v[k] + (h - double(k)) * (v[k + 1] - v[k]), 1e-12);
}

TEST(AnalysisBootstrap, SlopeOfEitherSignWithItsInterval) {
  // Falling φ (Bo_c = 100, slope -0.006): the pooled slope is fit_bond_free's, and its bootstrap
  // interval lies below 0 and contains the true slope (12 runs, the coverage study's set-up).
  auto rng = make_rng(7);
  const std::vector<FitRun> runs = study(rng.get(), 12, 15, 100, 0.01, 0.005);
  std::vector<double> bo, phi;
  for (const FitRun& r : runs)
    bo.insert(bo.end(), r.bo_local.begin(), r.bo_local.end()),
        phi.insert(phi.end(), r.phi.begin(), r.phi.end());
  const SlopeBootstrap s = fit_slope_bootstrap(runs);
  EXPECT_DOUBLE_EQ(s.slope, fit_bond_free(bo, phi).slope);
  EXPECT_EQ(s.n, 180u);
  EXPECT_EQ(s.runs, 12u);
  ASSERT_TRUE(s.has_interval) << s.why;
  EXPECT_LT(s.slope_hi, 0);
  EXPECT_LT(s.slope_lo, -0.006);
  EXPECT_GT(s.slope_hi, -0.006);
  // The same resamples as the Bo_c bootstrap (same seed, units and expansion): each Bo_c sample
  // is -intercept/slope of the same line, so the share of resamples with a slope >= 0 is the
  // share without a critical Bo.
  EXPECT_EQ(s.tail, fit_bond_bootstrap(runs, false).tail);
  // Rising φ (slope +0.002, where fit_bond_bootstrap refuses): the interval lies above 0.
  std::vector<FitRun> up = runs;
  for (FitRun& r : up)
    for (std::size_t i = 0; i < r.phi.size(); ++i)
      r.phi[i] += 0.006 * r.bo_local[i] + 0.002 * r.bo_local[i];
  EXPECT_THROW(fit_bond_bootstrap(up, false), std::invalid_argument);
  const SlopeBootstrap u = fit_slope_bootstrap(up);
  ASSERT_TRUE(u.has_interval) << u.why;
  EXPECT_GT(u.slope_lo, 0);
  EXPECT_NEAR(u.slope, s.slope + 0.008, 1e-12);  // adding a line to φ adds its slope
  // Too few runs: the slope without an interval; one Bo_loc value: no slope at all.
  const SlopeBootstrap few = fit_slope_bootstrap({runs[0], runs[5], runs[11]});
  EXPECT_FALSE(few.has_interval);
  EXPECT_NE(few.why.find("at least 5"), std::string::npos);
  EXPECT_THROW(fit_slope_bootstrap({{"a", "p", {1, 1, 1}, {0.5, 0.4, 0.3}}}), std::invalid_argument);
}

TEST(AnalysisBootstrap, BadInputThrows) {
  std::vector<FitRun> runs{{"a", "p", {1, 2}, {0.5}}};
  EXPECT_THROW(fit_bond_bootstrap(runs, false), std::invalid_argument);
  runs = {{"a", "p", {0, 0, 0}, {0.6, 0.6, 0.6}}};  // no slope: the pooled fit's own message
  EXPECT_THROW(fit_bond_bootstrap(runs, false), std::invalid_argument);
  BootstrapOptions o;
  o.resamples = 0;
  EXPECT_THROW(fit_bond_bootstrap({{"a", "p", {1, 2, 3}, {0.5, 0.4, 0.3}}}, false, 0.6, o),
               std::invalid_argument);
}

// ----- replicas -----

TEST(AnalysisReplicas, PointKeyIgnoresOnlyTheSeeds) {
  const std::string a =
      "wetdem canonical 2\nsimulation.seed = 1\ncell.seed = 1\nmaterial.beads.surface_tension = "
      "0.16\n";
  const std::string b =
      "wetdem canonical 2\nsimulation.seed = 2\ncell.seed = 2\nmaterial.beads.surface_tension = "
      "0.16\n";
  const std::string c =
      "wetdem canonical 2\nsimulation.seed = 1\ncell.seed = 1\nmaterial.beads.surface_tension = "
      "0.08\n";
  EXPECT_EQ(replica_point_key(a), replica_point_key(b));
  EXPECT_NE(replica_point_key(a), replica_point_key(c));
  EXPECT_EQ(replica_point_key(a), "wetdem canonical 2\nmaterial.beads.surface_tension = 0.16\n");
  const auto g = group_by_key({"x", "y", "x", "z", "y"});
  ASSERT_EQ(g.size(), 3u);
  EXPECT_EQ(g[0], (std::vector<std::size_t>{0, 2}));
  EXPECT_EQ(g[1], (std::vector<std::size_t>{1, 4}));
  EXPECT_EQ(g[2], (std::vector<std::size_t>{3}));
}

TEST(AnalysisReplicas, TIntervalOverReplicas) {
  // {1, 2, 3}: mean 2, sd 1, se 1/√3, t(0.975, 2) = 4.302653 (tables).
  const ReplicaMean m = replica_mean({1, 2, nan, 3});
  EXPECT_EQ(m.n, 3u);
  EXPECT_DOUBLE_EQ(m.mean, 2);
  EXPECT_DOUBLE_EQ(m.sd, 1);
  EXPECT_NEAR(m.lo, 2 - 4.302653 / std::sqrt(3.0), 1e-6);
  EXPECT_NEAR(m.hi, 2 + 4.302653 / std::sqrt(3.0), 1e-6);
  EXPECT_TRUE(m.has_interval());
  // One run: a value, no interval.
  const ReplicaMean one = replica_mean({0.97});
  EXPECT_EQ(one.n, 1u);
  EXPECT_EQ(one.mean, 0.97);
  EXPECT_FALSE(one.has_interval());
  EXPECT_TRUE(std::isnan(one.lo) && std::isnan(one.hi) && std::isnan(one.sd));
  const ReplicaMean none = replica_mean({nan});
  EXPECT_EQ(none.n, 0u);
  EXPECT_TRUE(std::isnan(none.mean));
  // Coverage of the t interval over normal replicas: 3 replicas, 2000 seeded trials, 0.95 ±
  // binomial 3σ (0.015).
  int in = 0;
  auto rng = make_rng(8);
  for (int t = 0; t < 2000; ++t) {
    std::vector<double> x;
    for (int k = 0; k < 3; ++k) x.push_back(1 + gsl_ran_gaussian(rng.get(), 0.01));
    const ReplicaMean r = replica_mean(x);
    in += r.lo <= 1 && 1 <= r.hi;
  }
  EXPECT_NEAR(in / 2000.0, 0.95, 0.015);
}

}  // namespace
}  // namespace wetdem
