// The findings table (study/findings.hpp): each row's verdict comes out each way on synthetic
// runs built to decide it (a clear positive slope → reproduced, a flat noisy one → inconclusive,
// a negative one → not reproduced; a dry A/A0 of 0.999 ± 0.0003 → reproduced, 0.98 → not
// reproduced; a Bo_c interval around 80.58 against one around 200; ...), the statistics behind
// them against closed forms, rows without inputs say "not measured", and the CSV.
#include <fmt/format.h>
#include <gsl/gsl_randist.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "study/findings.hpp"
#include "tests/support/rng.hpp"

namespace wetdem {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();
constexpr double inf = std::numeric_limits<double>::infinity();
using test::make_rng;

// A done run at V with these results; point "p<γ>" unless given (replicas share it).
FindingRun run(const std::string& id, double v, double gamma, double a_over_a0,
               double heave_dp = nan, double heap_dp = nan) {
  FindingRun r;
  r.id = id;
  r.point = fmt::format("gamma {} v {}", gamma, v);
  r.bond = gamma * 107.05;  // Bo = 9γ / (4 ρp d_p² g) at 2000 kg/m³, d_p = 1.035 mm
  r.gamma = gamma, r.rho_p = 2000, r.v_shear = v;
  r.done = true;
  r.a_over_a0 = a_over_a0;
  r.heave_dp = heave_dp;
  r.heap_dp = heap_dp;
  return r;
}

// ---- Statistics ----

TEST(FindingsStatistics, WelchDifferenceAgainstTheTextbook) {
  // Equal sizes and variances: se = sqrt(2 s² / n) = sqrt(2/3), Welch's dof = 2 (n - 1) = 4,
  // t(0.975, 4) = 2.7764 (any t table).
  const MeanDifference d = welch_difference({4, 5, 6}, {1, 2, 3});
  EXPECT_DOUBLE_EQ(d.diff, 3);
  EXPECT_NEAR(d.se, std::sqrt(2.0 / 3), 1e-12);
  EXPECT_NEAR(d.dof, 4, 1e-12);
  EXPECT_NEAR(d.lo, 3 - 2.7764 * std::sqrt(2.0 / 3), 1e-4);
  EXPECT_NEAR(d.hi, 3 + 2.7764 * std::sqrt(2.0 / 3), 1e-4);
  EXPECT_FALSE(d.pooled);
  // Unequal: s_a² = 1 (n 3), s_b² = 20/3 (n 4): dof = (1/3 + 5/3)² / ((1/3)²/2 + (5/3)²/3)
  // = 4 / (1/18 + 25/27) = 4.0755 (Welch–Satterthwaite by hand).
  const MeanDifference u = welch_difference({1, 2, 3}, {2, 4, 6, 8});
  EXPECT_DOUBLE_EQ(u.diff, -3);
  EXPECT_NEAR(u.se, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(u.dof, 4.0 / (1.0 / 18 + 25.0 / 27), 1e-9);
  // One side with a single value takes the other's variance and dof: se = sqrt(1/3 + 1).
  const MeanDifference p = welch_difference({10}, {1, 2, 3});
  EXPECT_TRUE(p.pooled);
  EXPECT_NEAR(p.se, std::sqrt(1.0 / 3 + 1), 1e-12);
  EXPECT_TRUE(p.has_interval());
  // Two single values: no interval.
  EXPECT_FALSE(welch_difference({1}, {2}).has_interval());
  EXPECT_FALSE(welch_difference({}, {1, 2}).has_interval());
}

TEST(FindingsStatistics, WeightedSlopeAgainstTheClosedForm) {
  // Replicas {y - δ, y, y + δ} on the line y = 1 + 0.5 x: the means lie on it (χ² = 0), each
  // s² = δ², weights w = 3/δ², so se² = 1 / Σ w (x - x̄)² = δ² / (3 · 5) for x = 0..3, and the
  // interval is ± t(0.975, 2) se, t = 4.3027.
  const double delta = 0.03;
  std::vector<double> x{0, 1, 2, 3};
  std::vector<std::vector<double>> y;
  for (double xi : x) y.push_back({1 + 0.5 * xi - delta, 1 + 0.5 * xi, 1 + 0.5 * xi + delta});
  const SlopeInterval s = weighted_slope(x, y);
  ASSERT_TRUE(s.why.empty()) << s.why;
  EXPECT_TRUE(s.weighted);
  EXPECT_NEAR(s.slope, 0.5, 1e-12);
  EXPECT_NEAR(s.se, delta / std::sqrt(15.0), 1e-12);
  EXPECT_NEAR(s.hi - s.slope, 4.3027 * delta / std::sqrt(15.0), 1e-5);
  EXPECT_EQ(s.points, 4u);
  EXPECT_EQ(s.runs, 12u);
  // A point with one value takes the pooled variance δ² (weight 1/δ² against 3/δ²): with the
  // single value on the line the slope is unchanged, and its weight enters se² = 1 / Σ w (x -
  // x̄_w)²; x̄_w = (3·0 + 3·1 + 3·2 + 1·3)/10 = 1.2, Σ w (x - x̄_w)² = (3·1.44 + 3·0.04 + 3·0.64
  // + 3.24) / δ² = 9.6 / δ².
  y[3] = {2.5};
  const SlopeInterval p = weighted_slope(x, y);
  EXPECT_NEAR(p.slope, 0.5, 1e-12);
  EXPECT_NEAR(p.se, delta / std::sqrt(9.6), 1e-12);
  // Scatter about the line beyond the replica noise widens the interval (Birge ratio > 1).
  y[3] = {2.5 + 10 * delta, 2.5 + 9 * delta, 2.5 + 11 * delta};
  const SlopeInterval b = weighted_slope(x, y);
  EXPECT_GT(b.chi2_per_dof, 1);
  EXPECT_GT(b.se, delta / std::sqrt(15.0) * 1.5);
  // Without replicas: the unweighted line through the values, Sxy / Sxx = 0.5 exactly.
  const SlopeInterval n = weighted_slope(x, {{1}, {1.5}, {2}, {2.5}});
  EXPECT_FALSE(n.weighted);
  EXPECT_NEAR(n.slope, 0.5, 1e-12);
  // Fewer than 3 points: no slope, and why.
  EXPECT_NE(weighted_slope({0, 1}, {{1, 1.1}, {2, 2.1}}).why.find("at least 3 are needed"),
            std::string::npos);
}

TEST(FindingsStatistics, BoCDifferenceCountsInfinitiesAndDegenerateResamples) {
  BondBootstrap slow, fast;
  slow.has_interval = fast.has_interval = true;
  slow.tail = 0.06, fast.tail = 0.05;
  // 100 resamples: slow 80, fast 160, except resample 0 (fast ∞: +∞, slow below), resample 1
  // (slow ∞: -∞, fast below), resample 2 (both ∞: undetermined), resample 3 (NaN: left out).
  slow.bo_c_samples.assign(100, 80.0);
  fast.bo_c_samples.assign(100, 160.0);
  fast.bo_c_samples[0] = inf;
  slow.bo_c_samples[1] = inf;
  slow.bo_c_samples[2] = fast.bo_c_samples[2] = inf;
  slow.bo_c_samples[3] = nan;
  const BoCDifference d = bo_c_difference(slow, fast);
  ASSERT_TRUE(d.has_interval) << d.why;
  EXPECT_EQ(d.resamples, 99u);
  EXPECT_EQ(d.left_out, 1u);
  EXPECT_EQ(d.undetermined, 1u);
  EXPECT_EQ(d.slow_below, 97u);  // 96 at 80 < 160 and the fast ∞
  EXPECT_EQ(d.fast_below, 1u);
  EXPECT_EQ(d.tail, 0.05);  // the smaller tail
  // The 5 % and 95 % percentiles of the 98 defined differences (-∞, 96 × 80, +∞): 80 both.
  EXPECT_DOUBLE_EQ(d.lo, 80.0);
  EXPECT_DOUBLE_EQ(d.hi, 80.0);
  // With a tail of 1 % the ends reach the infinities: type 7 between -∞ and 80 is -∞.
  slow.tail = 0.01;
  const BoCDifference wide = bo_c_difference(slow, fast);
  EXPECT_EQ(wide.lo, -inf);
  EXPECT_EQ(wide.hi, inf);
  // No interval on one side: none here either, and why.
  fast.has_interval = false;
  fast.why = "2 independent runs";
  EXPECT_NE(bo_c_difference(slow, fast).why.find("fast speed: 2 independent runs"),
            std::string::npos);
}

// ---- Row 1: the dry surface ----

TEST(Findings, DryAreaNearOneIsReproducedAndTwoPercentLowIsNot) {
  const std::vector<FindingRun> flat{run("a", 0.016, 0, 0.9991, 0.05),
                                     run("b", 0.016, 0, 0.9989, -0.1),
                                     run("c", 0.016, 0, 0.9993, 0.0)};
  const Finding f = dry_flat_finding(0.016, kPaperSlowV, flat);
  EXPECT_EQ(f.verdict, Verdict::reproduced) << f.reason;
  EXPECT_EQ(f.id, "dry_flat_V0.016");
  EXPECT_EQ(f.figure, "area_V0.016");
  EXPECT_NEAR(f.value, 0.9991, 1e-12);
  EXPECT_EQ(f.n, 3u);
  EXPECT_GT(f.lo, 1 - kDryAreaTolerance);
  EXPECT_LT(f.hi, 1 + kDryAreaTolerance);

  const std::vector<FindingRun> low{run("a", 0.016, 0, 0.980, 0), run("b", 0.016, 0, 0.981, 0.1),
                                    run("c", 0.016, 0, 0.979, -0.1)};
  EXPECT_EQ(dry_flat_finding(0.016, kPaperSlowV, low).verdict, Verdict::not_reproduced);
  // A heave of 2 d_p (interval wholly outside ± 0.5 d_p) with A/A0 = 1: not reproduced either.
  const std::vector<FindingRun> heaved{run("a", 0.016, 0, 1.0, 2.0), run("b", 0.016, 0, 1.0, 2.1),
                                       run("c", 0.016, 0, 1.0, 1.9)};
  EXPECT_EQ(dry_flat_finding(0.016, kPaperSlowV, heaved).verdict, Verdict::not_reproduced);
  // An interval across the band's edge (mean 0.995, sd 0.003): inconclusive.
  const std::vector<FindingRun> edge{run("a", 0.016, 0, 0.992, 0), run("b", 0.016, 0, 0.995, 0),
                                     run("c", 0.016, 0, 0.998, 0)};
  EXPECT_EQ(dry_flat_finding(0.016, kPaperSlowV, edge).verdict, Verdict::inconclusive);
  // One run: no interval, inconclusive however close to 1.
  const Finding one = dry_flat_finding(0.016, kPaperSlowV, {run("a", 0.016, 0, 1.0, 0)});
  EXPECT_EQ(one.verdict, Verdict::inconclusive);
  EXPECT_NE(one.reason.find("no interval"), std::string::npos) << one.reason;
  // No dry run: not measured, with the reason; no run at all at the speed likewise.
  const Finding none = dry_flat_finding(0.016, kPaperSlowV, {run("w", 0.016, 0.08, 1.01, 1)});
  EXPECT_EQ(none.verdict, Verdict::not_measured);
  EXPECT_NE(none.reason.find("no dry run"), std::string::npos);
  const Finding absent = dry_flat_finding(nan, kPaperFastV, {});
  EXPECT_EQ(absent.verdict, Verdict::not_measured);
  EXPECT_EQ(absent.id, "dry_flat_V0.16");
  EXPECT_EQ(absent.figure, "");
}

// ---- Row 2: the cohesive band and the surface heaped above it ----

TEST(Findings, CohesiveBandWithHeapIsReproducedAndBlocksAreNot) {
  // The heap decides (study/findings.hpp row 2); each run's heave over the band strips is the
  // opposite of its heap, as for a narrow band in a notch of a heaped surface, so a rule that
  // read the heave would give the other verdict.
  auto wet = [](const std::string& id, double heap, double regime, double w_top, double w_mid) {
    FindingRun r = run(id, 0.016, 0.16, 1.02, -heap, heap);
    r.regime = regime, r.width_top_dp = w_top, r.width_mid_dp = w_mid;
    return r;
  };
  const FindingRun dry = run("d", 0.016, 0, 1.0, 0, 0);
  const std::vector<FindingRun> band{dry, wet("a", 2.0, 1, 4, 2), wet("b", 2.2, 1, 4.5, 2.1),
                                     wet("c", 1.8, 1, 3.9, 2.3)};
  const Finding f = cohesive_band_finding(0.016, kPaperSlowV, band);
  EXPECT_EQ(f.verdict, Verdict::reproduced) << f.reason;
  EXPECT_EQ(f.n, 3u) << "the dry run is not the most cohesive";
  EXPECT_NEAR(f.value, 2.0, 1e-12) << "the mean heap of a, b, c";
  EXPECT_EQ(f.figure, "regime_width_V0.016");
  // Both numbers in the text: heap 2 and heave -2 over the band, each with its t interval
  // 2 ± t(0.975, 2) 0.2/√3 = 2 ± 0.497.
  EXPECT_NE(f.wetdem.find("heap 2 [1.5, 2.5] d_p"), std::string::npos) << f.wetdem;
  EXPECT_NE(f.wetdem.find("heave over the band -2 [-2.5, -1.5] d_p"), std::string::npos)
      << f.wetdem;

  std::vector<FindingRun> blocks = band;
  blocks[2].regime = 2;  // one replica rides on the walls
  EXPECT_EQ(cohesive_band_finding(0.016, kPaperSlowV, blocks).verdict, Verdict::not_reproduced);
  // A sunk surface (heap below 0), although the heave over the band is positive.
  const std::vector<FindingRun> sunk{wet("a", -1.3, 1, 4, 2), wet("b", -1.4, 1, 4, 2),
                                     wet("c", -1.2, 1, 4, 2)};
  const Finding s = cohesive_band_finding(0.016, kPaperSlowV, sunk);
  EXPECT_EQ(s.verdict, Verdict::not_reproduced) << s.reason;
  EXPECT_NE(s.reason.find("heap interval"), std::string::npos) << s.reason;
  // A band that narrows upward: not the paper's V shape, but not its opposite either.
  std::vector<FindingRun> narrowing = band;
  narrowing[1].width_top_dp = 1.5;
  EXPECT_EQ(cohesive_band_finding(0.016, kPaperSlowV, narrowing).verdict, Verdict::inconclusive);
  // A heap interval across 0.
  const std::vector<FindingRun> unclear{wet("a", 1.0, 1, 4, 2), wet("b", -1.0, 1, 4, 2),
                                        wet("c", 0.2, 1, 4, 2)};
  EXPECT_EQ(cohesive_band_finding(0.016, kPaperSlowV, unclear).verdict, Verdict::inconclusive);
  // Heaves without heaps (a cell too narrow for the outer strips): inconclusive, and why.
  std::vector<FindingRun> no_heap = band;
  for (FindingRun& r : no_heap) r.heap_dp = nan;
  const Finding nh = cohesive_band_finding(0.016, kPaperSlowV, no_heap);
  EXPECT_EQ(nh.verdict, Verdict::inconclusive);
  EXPECT_NE(nh.reason.find("no run has a heap"), std::string::npos) << nh.reason;
  EXPECT_EQ(cohesive_band_finding(0.016, kPaperSlowV, {dry}).verdict, Verdict::not_measured);
}

// ---- Row 3: A/A0 against γ ----

std::vector<FindingRun> gamma_series(double slope, double sd, unsigned long seed) {
  auto rng = make_rng(seed);
  std::vector<FindingRun> runs;
  for (double g : {0.0, 0.02, 0.04, 0.06, 0.08, 0.16})
    for (int k = 0; k < 3; ++k) {
      FindingRun r = run(fmt::format("g{}_{}", g, k), 0.016, g,
                         1 + slope * g + gsl_ran_gaussian(rng.get(), sd));
      if (g > 0) r.stationary_time = 9 + k;
      runs.push_back(r);
    }
  return runs;
}

TEST(Findings, AreaAgainstGammaTakesEachVerdict) {
  // Rising by 0.1 per N/m (1.6 % at 0.16 N/m) under replica noise 0.0005: reproduced.
  const Finding up = area_gamma_finding(0.016, kPaperSlowV, gamma_series(0.1, 0.0005, 1));
  EXPECT_EQ(up.verdict, Verdict::reproduced) << up.reason;
  EXPECT_NEAR(up.value, 0.1, 0.01);
  EXPECT_EQ(up.n, 18u);
  EXPECT_NE(up.wetdem.find("plateau after 10 ["), std::string::npos)
      << "the cohesive runs' mean stationary_time (9, 10, 11 s): " << up.wetdem;
  EXPECT_NE(up.paper.find("after ≈ 10 s"), std::string::npos);
  // Flat under noise 0.005: the slope's se = (0.005/√3) / √Σ(γ - γ̄)² = 0.0029 / √0.016 = 0.023,
  // the interval ± t(0.975, 4) se = ± 0.063 m/N around 0: inconclusive.
  const Finding flat = area_gamma_finding(0.016, kPaperSlowV, gamma_series(0, 0.005, 2));
  EXPECT_EQ(flat.verdict, Verdict::inconclusive) << flat.wetdem;
  EXPECT_LT(flat.lo, 0);
  EXPECT_GT(flat.hi, 0);
  // Falling: not reproduced.
  const Finding down = area_gamma_finding(0.016, kPaperSlowV, gamma_series(-0.1, 0.0005, 3));
  EXPECT_EQ(down.verdict, Verdict::not_reproduced) << down.reason;
  // The equal-Bo partner at 850 kg/m³ (A/A0 0.95, far below the line) is not part of the γ
  // series at the most common ρp: the row keeps the 18 runs at 2000 kg/m³.
  std::vector<FindingRun> with_partner = gamma_series(0.1, 0.0005, 1);
  for (int k = 0; k < 3; ++k) {
    FindingRun p = run(fmt::format("light{}", k), 0.016, 0.07, 0.95);
    p.rho_p = 850, p.point = "light";
    with_partner.push_back(p);
  }
  const Finding partner = area_gamma_finding(0.016, kPaperSlowV, with_partner);
  EXPECT_EQ(partner.verdict, Verdict::reproduced) << partner.wetdem;
  EXPECT_EQ(partner.n, 18u);
  // Two γ only: not measured, and why.
  const Finding two = area_gamma_finding(0.016, kPaperSlowV,
                                         {run("a", 0.016, 0, 1.0), run("b", 0.016, 0.08, 1.01)});
  EXPECT_EQ(two.verdict, Verdict::not_measured);
  EXPECT_NE(two.reason.find("at least 3"), std::string::npos) << two.reason;
}

// ---- Row 4: the collapse verdicts ----

TEST(Findings, CollapseAnswersMapToVerdicts) {
  std::vector<CollapseVerdict> v(3);
  v[0].answer = CollapseAnswer::collapse, v[0].bond = 17.13, v[0].v_shear = 0.016;
  v[1].answer = CollapseAnswer::no_collapse, v[1].bond = 17.13, v[1].v_shear = 0.16;
  v[2].answer = CollapseAnswer::inconclusive, v[2].bond = 8.564, v[2].v_shear = 0.16;
  v[2].reason = "not stationary: run x";
  v[0].ids = {"a", "b", "c", "d"};
  const std::vector<Finding> f = collapse_findings(v);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[0].verdict, Verdict::reproduced);
  EXPECT_EQ(f[0].id, "collapse_V0.016_Bo17.13");
  EXPECT_EQ(f[0].n, 4u);
  EXPECT_EQ(f[1].verdict, Verdict::not_reproduced);
  EXPECT_EQ(f[2].verdict, Verdict::inconclusive);
  EXPECT_EQ(f[2].reason, "not stationary: run x");
  const std::vector<Finding> none = collapse_findings({});
  ASSERT_EQ(none.size(), 1u);
  EXPECT_EQ(none[0].verdict, Verdict::not_measured);
  EXPECT_EQ(collapse_findings({}, "bad alpha")[0].reason, "collapse check: bad alpha");
}

// ---- Row 5: fast against slow ----

TEST(Findings, FastShearDilatesTheDryBandMoreAndHeavesLess) {
  // The heap decides the heave row (as row 2); the wet runs' heave over the band is the opposite
  // of their heap, so a rule that read the heave would give the other verdict.
  auto at = [](double v, double a, double heap_wet, const std::string& tag) {
    std::vector<FindingRun> runs;
    for (int k = 0; k < 3; ++k) {
      runs.push_back(run(fmt::format("{}d{}", tag, k), v, 0, a + 0.001 * (k - 1), 0, 0));
      const double heap = heap_wet + 0.1 * (k - 1);
      runs.push_back(run(fmt::format("{}w{}", tag, k), v, 0.16, 1.02, -heap, heap));
    }
    return runs;
  };
  const std::vector<FindingRun> slow = at(0.016, 1.000, 2.0, "s"), fast = at(0.16, 1.010, 0.5, "f");
  const Finding dil = fast_dilation_finding(0.016, 0.16, slow, fast);
  EXPECT_EQ(dil.verdict, Verdict::reproduced) << dil.reason;
  EXPECT_NEAR(dil.value, 0.010, 1e-12);
  EXPECT_EQ(dil.n, 6u);
  EXPECT_EQ(dil.figure, "area_V0.16");
  const Finding heave = fast_heave_finding(0.016, 0.16, slow, fast);
  EXPECT_EQ(heave.verdict, Verdict::reproduced) << heave.reason;
  EXPECT_NEAR(heave.value, -1.5, 1e-12) << "heap fast 0.5 minus slow 2.0";
  EXPECT_NE(heave.wetdem.find("heap -1.5 ["), std::string::npos) << heave.wetdem;
  EXPECT_NE(heave.wetdem.find("heave over the band 1.5 ["), std::string::npos) << heave.wetdem;
  // Swapped: the fast dry band is denser and the fast surface heaves more.
  EXPECT_EQ(fast_dilation_finding(0.016, 0.16, fast, slow).verdict, Verdict::not_reproduced);
  EXPECT_EQ(fast_heave_finding(0.016, 0.16, fast, slow).verdict, Verdict::not_reproduced);
  // Equal within the noise: inconclusive.
  const std::vector<FindingRun> same = at(0.16, 1.000, 2.0, "g");
  EXPECT_EQ(fast_dilation_finding(0.016, 0.16, slow, same).verdict, Verdict::inconclusive);
  EXPECT_EQ(fast_heave_finding(0.016, 0.16, slow, same).verdict, Verdict::inconclusive);
  // No fast runs, or no cohesive Bo at both speeds: not measured.
  EXPECT_EQ(fast_dilation_finding(0.016, nan, slow, {}).verdict, Verdict::not_measured);
  std::vector<FindingRun> fast_dry;
  for (const FindingRun& r : fast)
    if (r.gamma == 0) fast_dry.push_back(r);
  const Finding no_common = fast_heave_finding(0.016, 0.16, slow, fast_dry);
  EXPECT_EQ(no_common.verdict, Verdict::not_measured);
  EXPECT_NE(no_common.reason.find("both speeds"), std::string::npos);
}

// ---- Rows 6 to 8: φ against Bo_loc, Bo_c ----

// Runs whose bulk band cells centre on Bo_loc spread over [5, 60] (±5 around each run's centre),
// φ = φ0 + slope Bo_loc + u_run + e_cell (the synthetic study of test_analysis_bootstrap.cpp).
std::vector<FindingRun> band_study(double v, double phi0, double slope, double sd_run,
                                   unsigned long seed, std::size_t n = 12) {
  auto rng = make_rng(seed);
  std::vector<FindingRun> out;
  for (std::size_t r = 0; r < n; ++r) {
    FindingRun f = run(fmt::format("r{}", r), v, 0.02 * double(r + 1), 1.0);
    const double centre = 5 + 55 * double(r) / double(n - 1);
    const double u = gsl_ran_gaussian(rng.get(), sd_run);
    for (int c = 0; c < 15; ++c) {
      const double bo = centre + 10 * (gsl_rng_uniform(rng.get()) - 0.5);
      f.bo_local.push_back(bo);
      f.phi.push_back(phi0 + slope * bo + u + gsl_ran_gaussian(rng.get(), 0.005));
    }
    out.push_back(f);
  }
  return out;
}

TEST(Findings, PhiAgainstBoLocalFallsRisesOrIsFlat) {
  const Finding down =
      phi_bo_finding(0.016, kPaperSlowV, band_study(0.016, 0.6, -0.6 / 80.58, 0.01, 11));
  EXPECT_EQ(down.verdict, Verdict::reproduced) << down.wetdem;
  EXPECT_NEAR(down.value, -0.6 / 80.58, 0.001);
  EXPECT_EQ(down.n, 12u);
  EXPECT_EQ(down.figure, "phi_bo_V0.016");
  const Finding up = phi_bo_finding(0.016, kPaperSlowV, band_study(0.016, 0.5, 0.002, 0.01, 12));
  EXPECT_EQ(up.verdict, Verdict::not_reproduced) << up.wetdem;
  // Flat under run offsets of 0.03: the slope's bootstrap interval includes 0.
  const Finding flat = phi_bo_finding(0.016, kPaperSlowV, band_study(0.016, 0.55, 0, 0.03, 13));
  EXPECT_EQ(flat.verdict, Verdict::inconclusive) << flat.wetdem;
  // Four runs: a slope, no interval.
  const Finding few =
      phi_bo_finding(0.016, kPaperSlowV, band_study(0.016, 0.6, -0.0075, 0.01, 14, 4));
  EXPECT_EQ(few.verdict, Verdict::inconclusive);
  EXPECT_NE(few.reason.find("at least 5"), std::string::npos) << few.reason;
  // No pairs: not measured.
  EXPECT_EQ(phi_bo_finding(0.016, kPaperSlowV, {run("a", 0.016, 0, 1)}).verdict,
            Verdict::not_measured);
}

TEST(Findings, BoCIntervalContainingThePapersValueOrExcludingIt) {
  const Finding at =
      bo_c_finding(0.016, kPaperSlowV, band_study(0.016, 0.6, -0.6 / 80.58, 0.01, 21));
  EXPECT_EQ(at.verdict, Verdict::reproduced) << at.wetdem;
  EXPECT_LT(at.lo, kPaperBoCSlow);
  EXPECT_GT(at.hi, kPaperBoCSlow);
  EXPECT_TRUE(std::isfinite(at.hi));
  const Finding far =
      bo_c_finding(0.016, kPaperSlowV, band_study(0.016, 0.6, -0.6 / 200, 0.01, 22));
  EXPECT_EQ(far.verdict, Verdict::not_reproduced) << far.wetdem;
  EXPECT_GT(far.lo, kPaperBoCSlow);
  // At the fast speed the paper's value is 159.11.
  const Finding fast =
      bo_c_finding(0.16, kPaperFastV, band_study(0.16, 0.6, -0.6 / 159.11, 0.01, 23));
  EXPECT_EQ(fast.verdict, Verdict::reproduced) << fast.wetdem;
  EXPECT_EQ(fast.id, "bo_c_V0.16");
  // Open upwards with the paper's value inside: φ barely falls (Bo_c = 300) under run offsets
  // of sd 0.15 over 6 runs, so resamples reach both a slope >= 0 and one below -0.6/80.58.
  const Finding open =
      bo_c_finding(0.016, kPaperSlowV, band_study(0.016, 0.6, -0.6 / 300, 0.15, 24, 6));
  EXPECT_TRUE(std::isinf(open.hi)) << open.wetdem;
  EXPECT_LT(open.lo, kPaperBoCSlow) << open.wetdem;
  EXPECT_EQ(open.verdict, Verdict::inconclusive) << open.wetdem;
  // φ rising: no fit, not measured; no run at the speed likewise.
  EXPECT_EQ(bo_c_finding(0.016, kPaperSlowV, band_study(0.016, 0.5, 0.002, 0.01, 25)).verdict,
            Verdict::not_measured);
  EXPECT_EQ(bo_c_finding(nan, kPaperFastV, {}).verdict, Verdict::not_measured);
}

TEST(Findings, BoCOrderFromThePairedBootstrap) {
  const std::vector<FindingRun> slow = band_study(0.016, 0.6, -0.6 / 80, 0.01, 31);
  const std::vector<FindingRun> fast = band_study(0.16, 0.6, -0.6 / 160, 0.01, 32);
  const Finding right = bo_c_order_finding(0.016, 0.16, slow, fast);
  EXPECT_EQ(right.verdict, Verdict::reproduced) << right.wetdem;
  EXPECT_GT(right.lo, 0);
  EXPECT_EQ(bo_c_order_finding(0.016, 0.16, fast, slow).verdict, Verdict::not_reproduced);
  const Finding same =
      bo_c_order_finding(0.016, 0.16, slow, band_study(0.16, 0.6, -0.6 / 80, 0.01, 33));
  EXPECT_EQ(same.verdict, Verdict::inconclusive) << same.wetdem;
  EXPECT_LT(same.lo, 0);
  EXPECT_GT(same.hi, 0);
  EXPECT_EQ(bo_c_order_finding(0.016, nan, slow, {}).verdict, Verdict::not_measured);
}

// ---- The whole table and its CSV ----

TEST(Findings, EveryRowIsThereAndTheCsvReadsBack) {
  // Slow runs only, dry and cohesive, one each: every fast row says "not measured".
  std::vector<FindingRun> runs{run("d", 0.016, 0, 1.0, 0.1), run("w", 0.016, 0.16, 1.02, 1.0)};
  runs.push_back(run("pending", 0.016, 0.08, nan));
  runs.back().done = false;
  const std::vector<Finding> f = study_findings(runs, {});
  std::vector<std::string> ids;
  for (const Finding& x : f) ids.push_back(x.id);
  const std::vector<std::string> expected{"dry_flat_V0.016",
                                          "dry_flat_V0.16",
                                          "cohesive_band_V0.016",
                                          "cohesive_band_V0.16",
                                          "area_gamma_V0.016",
                                          "area_gamma_V0.16",
                                          "collapse",
                                          "fast_dilation",
                                          "fast_heave",
                                          "phi_bo_V0.016",
                                          "phi_bo_V0.16",
                                          "bo_c_V0.016",
                                          "bo_c_V0.16",
                                          "bo_c_order"};
  EXPECT_EQ(ids, expected);
  for (const Finding& x : f)
    if (x.id.ends_with("V0.16") || x.id.starts_with("fast") || x.id == "bo_c_order") {
      EXPECT_EQ(x.verdict, Verdict::not_measured) << x.id;
      EXPECT_FALSE(x.reason.empty()) << x.id;
    }
  EXPECT_EQ(f[0].verdict, Verdict::inconclusive) << "one dry run: no interval";
  // Another speed of the study gets its per-speed rows after the paper's two.
  runs.push_back(run("x", 0.05, 0, 1.0, 0));
  const std::vector<Finding> g = study_findings(runs, {});
  EXPECT_EQ(g.size(), expected.size() + 4);
  EXPECT_EQ(g[2].id, "dry_flat_V0.05");

  // The CSV: a header and one line per row; quoting of commas and quotes; empty NaN; inf.
  Finding q;
  q.id = "x";
  q.number = 7;
  q.paper = "a, \"b\"";
  q.value = 1.5, q.lo = 1, q.hi = inf, q.n = 3;
  q.verdict = Verdict::not_reproduced;
  q.figure = "#fit";
  const std::string csv = findings_csv({q, f[0]});
  std::istringstream in(csv);
  std::string header, first, second;
  std::getline(in, header), std::getline(in, first), std::getline(in, second);
  EXPECT_EQ(header, "id,finding,paper,quantity,wetdem,value,lo,hi,n,verdict,reason,figure");
  EXPECT_EQ(first, "x,7,\"a, \"\"b\"\"\",,,1.5,1,inf,3,not reproduced,,report.html#fit");
  EXPECT_TRUE(second.starts_with("dry_flat_V0.016,1,")) << second;
  EXPECT_TRUE(second.ends_with(",inconclusive,1 dry run: no interval over runs,area_V0.016.svg"))
      << second;
  EXPECT_NE(second.find(",1,,,1,"), std::string::npos) << "value 1, no interval, n 1: " << second;
}

}  // namespace
}  // namespace wetdem
