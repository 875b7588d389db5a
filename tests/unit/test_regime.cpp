// The regime observables (study/regime.hpp): the erf fit of the band per height on synthetic
// v_x(y, z) fields with known y_c(z), W(z) and Gaussian noise, checked against the standard
// errors that follow from the model alone (σ² (JᵀJ)⁻¹ at the true parameters) and by the coverage
// of the fit's own intervals; the resolution of the coarse graining (an erf and a step deposited
// through FieldAccumulator); the verdicts band, blocks and undetermined; fits that must fail; the
// heave of a surface with a known bump; the heap of flat, heaped-and-notched and too narrow
// surfaces; and the results read from a run file.
#include <fmt/format.h>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "db/run_file.hpp"
#include "engine/observers/fields.hpp"
#include "engine/particles.hpp"
#include "study/regime.hpp"
#include "study/results.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();
constexpr double d = 1e-3;      // m, the bead diameter of these fields
constexpr double V = 0.016;     // m/s, the paper's slow shear

using Rng = std::unique_ptr<gsl_rng, decltype(&gsl_rng_free)>;
Rng make_rng(unsigned long seed) {
  Rng r(gsl_rng_alloc(gsl_rng_mt19937), &gsl_rng_free);
  gsl_rng_set(r.get(), seed);
  return r;
}

// The standard errors of (y_c, W) of a least-squares fit of (V/2) erf((y - y_c)/W) with noise σ
// (in m/s) on the cells y, from the model alone: Cov = σ² (JᵀJ)⁻¹ with J the derivatives at the
// true parameters (the asymptotic covariance of nonlinear least squares).
struct Se {
  double y_c, w;
};
Se model_se(const std::vector<double>& y, double y_c, double w, double sigma) {
  double a = 0, b = 0, c = 0;  // JᵀJ = [[a, b], [b, c]]
  for (double yi : y) {
    const double u = (yi - y_c) / w;
    const double g = 0.5 * V * 2 / std::sqrt(std::numbers::pi) * std::exp(-u * u);
    const double jc = -g / w, jw = -g * u / w;
    a += jc * jc, b += jc * jw, c += jw * jw;
  }
  const double det = a * c - b * b;
  return {sigma * std::sqrt(c / det), sigma * std::sqrt(a / det)};
}

std::vector<double> cells(int n, double dy = d) {
  std::vector<double> y(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) y[static_cast<std::size_t>(j)] = (j + 0.5) * dy;
  return y;
}

// A field of ny x nz cells of size d: the bed (φ = 0.6) in the rows below `bed_rows`, empty
// above (φ = 0, v_x NaN as the accumulator writes it); v_x(y, z) from `vx` plus N(0, σ²).
template <class F>
RegimeField field(int ny, int nz, int bed_rows, F vx, double sigma, gsl_rng* rng) {
  RegimeField f;
  f.y = cells(ny);
  f.z = cells(nz);
  f.v_shear = V;
  f.d_p = d;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      const bool bed = k < bed_rows;
      f.phi.push_back(bed ? 0.6 : 0.0);
      f.vx.push_back(bed ? vx(f.y[static_cast<std::size_t>(j)], f.z[static_cast<std::size_t>(k)]) +
                               (sigma > 0 ? gsl_ran_gaussian(rng, sigma) : 0.0)
                         : nan);
    }
  return f;
}

// The split-bottom band of Fenistein & van Hecke: centred near the split, widening with height.
double yc_of(double z) { return 20 * d + 0.15 * z; }
double w_of(double z) { return 0.8 * d + 0.25 * z; }

TEST(Regime, ErfFieldGivesCentreAndWidthPerHeightWithinTheModelErrors) {
  const Rng rng = make_rng(1);
  const double sigma = 0.05 * 0.5 * V;  // 5 % of V/2 per cell
  const RegimeField f = field(
      40, 20, 15, [](double y, double z) { return 0.5 * V * std::erf((y - yc_of(z)) / w_of(z)); },
      sigma, rng.get());
  const RegimeAnalysis a = classify_regime(f);
  ASSERT_EQ(a.bed_rows, 15);
  ASSERT_EQ(a.fitted_rows, 15) << a.reason;
  for (const BandRowFit& r : a.rows) {
    ASSERT_TRUE(r.ok) << r.why;
    ASSERT_TRUE(r.resolved);
    const Se se = model_se(f.y, yc_of(r.z), w_of(r.z), sigma);
    // 4 standard errors: a deviation this large has probability 6e-5 per value (Gaussian).
    EXPECT_NEAR(r.y_c, yc_of(r.z), 4 * se.y_c) << "z = " << r.z;
    EXPECT_NEAR(r.w, w_of(r.z), 4 * se.w) << "z = " << r.z;
    // The fit's own errors estimate σ from 38 degrees of freedom: relative sd 1/√76 = 11.5 %,
    // so 40 % is 3.5 sd.
    EXPECT_NEAR(r.y_c_se / se.y_c, 1.0, 0.4) << "z = " << r.z;
    EXPECT_NEAR(r.w_se / se.w, 1.0, 0.4) << "z = " << r.z;
    EXPECT_GT(r.r2, 0.99);
  }
  // W grows from 0.93 to 4.4 d_p: a band.
  EXPECT_EQ(a.regime, Regime::band) << a.reason;
  EXPECT_NEAR(a.w_max, w_of(f.z[14]), 4 * model_se(f.y, yc_of(f.z[14]), w_of(f.z[14]), sigma).w);
  // The results: top = row 14, mid = the row at the middle of rows 0..14 (row 7, z = 7.5 d).
  std::map<std::string, double> res;
  add_regime_results(a, res);
  EXPECT_EQ(res.at("regime"), 1.0);
  EXPECT_EQ(res.at("band_heights_fitted"), 15.0);
  EXPECT_DOUBLE_EQ(res.at("band_z_top_dp"), 14.5);
  EXPECT_DOUBLE_EQ(res.at("band_z_mid_dp"), 7.5);
  EXPECT_NEAR(res.at("band_center_top_dp"), 0.15 * 14.5, 0.1) << "from the split at 20 d_p";
  EXPECT_NEAR(res.at("band_width_mid_dp"), 0.8 + 0.25 * 7.5,
              4 * model_se(f.y, yc_of(7.5 * d), w_of(7.5 * d), sigma).w / d);
  EXPECT_TRUE(res.count("band_width_top_se_dp"));
  EXPECT_FALSE(res.count("heave_dp")) << "no surface given";
  EXPECT_FALSE(res.count("heap_dp")) << "no surface given";
  EXPECT_EQ(result_name("regime", res.at("regime")).value_or(""), "band");
  EXPECT_FALSE(result_name("heave_dp", 1.0).has_value());
}

TEST(Regime, IntervalsCoverTheTrueValues) {
  // 400 noisy rows of 40 cells, y_c = 19.7 d_p, W = 2 d_p, σ = 10 % of V/2: the 95 % Student-t
  // intervals from the fit's standard errors must hold the truth 95 % of the time (binomial sd
  // 1.1 %; the band [92 %, 98 %] is ±2.7 sd).
  const Rng rng = make_rng(7);
  const std::vector<double> y = cells(40);
  const double y_c = 19.7 * d, w = 2 * d, sigma = 0.1 * 0.5 * V;
  const double t = gsl_cdf_tdist_Pinv(0.975, 38);
  int in_c = 0, in_w = 0;
  const int trials = 400;
  for (int k = 0; k < trials; ++k) {
    std::vector<double> v;
    for (double yi : y) v.push_back(0.5 * V * std::erf((yi - y_c) / w) + gsl_ran_gaussian(rng.get(), sigma));
    const BandRowFit r = fit_band_row(y, v, V, d, d);
    ASSERT_TRUE(r.ok) << r.why;
    in_c += std::abs(r.y_c - y_c) <= t * r.y_c_se;
    in_w += std::abs(r.w - w) <= t * r.w_se;
  }
  EXPECT_GE(in_c, 0.92 * trials);
  EXPECT_LE(in_c, 0.98 * trials);
  EXPECT_GE(in_w, 0.92 * trials);
  EXPECT_LE(in_w, 0.98 * trials);
}

TEST(Regime, RigidHalvesWithACrackAreBlocks) {
  // Each half at its wall's speed, a crack at 20.3 d_p at every height (tilted a little), 2 %
  // noise: a step at this resolution.
  const Rng rng = make_rng(3);
  const RegimeField f = field(
      40, 16, 12,
      [](double y, double z) { return (y < 20.3 * d + 0.05 * z ? -0.5 : 0.5) * V; }, 0.02 * 0.5 * V,
      rng.get());
  const RegimeAnalysis a = classify_regime(f);
  EXPECT_EQ(a.fitted_rows, 12) << a.reason;
  for (const BandRowFit& r : a.rows) {
    EXPECT_TRUE(r.ok) << "z = " << r.z / d << ": " << r.why;
    EXPECT_LT(r.w, kBlocksWidth * d);
    // The crack lies between the two cells around it: y_c within half a cell (plus its error).
    EXPECT_NEAR(r.y_c, 20.3 * d + 0.05 * r.z, 0.5 * d + 3 * r.y_c_se);
  }
  EXPECT_EQ(a.regime, Regime::blocks) << a.reason;
  EXPECT_NEAR(a.half_a, 1.0, 0.01);
  EXPECT_NEAR(a.half_b, 1.0, 0.01);
}

TEST(Regime, NarrowProfileWithASlippingHalfIsNotBlocks) {
  // Half B moves at 0.8 of its wall's speed (it slips on its wall): narrow, but not two blocks
  // riding on their walls.
  const Rng rng = make_rng(4);
  const RegimeField f = field(
      40, 16, 12, [](double y, double) { return y < 20.3 * d ? -0.5 * V : 0.4 * V; },
      0.02 * 0.5 * V, rng.get());
  const RegimeAnalysis a = classify_regime(f);
  ASSERT_GE(a.fitted_rows, 6) << a.reason;
  EXPECT_LT(a.w_max, kBlocksWidth * d);
  EXPECT_NEAR(a.half_b, 0.8, 0.01);
  EXPECT_EQ(a.regime, Regime::band) << a.reason;
  EXPECT_NE(a.reason.find("not within 15 %"), std::string::npos) << a.reason;
}

TEST(Regime, BandBelowAPlugIsABandAndACrackInFewHeightsIsUndetermined) {
  // The lower 4 rows shear in a band of W = 2 d_p; the 8 rows above move as one at -0.2 V/2
  // (neither wall's speed; the erf would put y_c outside the cell): 4 of 12 heights fit, a band.
  const Rng rng = make_rng(6);
  const RegimeField plug = field(
      30, 14, 12,
      [](double y, double z) { return z < 4 * d ? 0.5 * V * std::erf((y - 15 * d) / (2 * d)) : -0.1 * V; },
      0.02 * V, rng.get());
  const RegimeAnalysis a = classify_regime(plug);
  EXPECT_EQ(a.fitted_rows, 4) << a.reason;
  EXPECT_EQ(a.regime, Regime::band) << a.reason;
  EXPECT_NE(a.reason.find("4 of 12 bed heights fit"), std::string::npos) << a.reason;
  // A crack in the lower 4 rows only, the same plug above: too few heights to call it blocks.
  const RegimeField crack = field(
      30, 14, 12, [](double y, double z) { return z < 4 * d ? (y < 15.3 * d ? -0.5 : 0.5) * V : -0.1 * V; },
      0.02 * V, rng.get());
  const RegimeAnalysis c = classify_regime(crack);
  EXPECT_EQ(c.fitted_rows, 4) << c.reason;
  EXPECT_EQ(c.regime, Regime::undetermined) << c.reason;
  EXPECT_NE(c.reason.find("to call it blocks"), std::string::npos) << c.reason;
}

// Random spheres of diameter d (their volume fraction about 0.5) in a box Lx x Ly x [0, 8.2 d]
// with v_x = vx(y), deposited through the coarse graining of `wetdem run` on 1 d_p cells.
template <class F>
RegimeField coarse_grained(F vx, gsl_rng* rng) {
  const double lx = 5 * d, ly = 30 * d, top = 8 * d;
  FieldGrid g;
  g.y0 = 0, g.dy = d, g.ny = 30;
  g.z0 = 0, g.dz = d, g.nz = 10;
  g.lx = lx;
  FieldAccumulator acc(g);
  const double r = 0.5 * d;
  const int n = static_cast<int>(0.5 * lx * ly * top / (std::numbers::pi / 6 * d * d * d));
  for (int s = 0; s < 20; ++s) {
    Particles p;
    for (int i = 0; i < n; ++i) {
      // Centres from 0.2 d to 0.3 d short of the ends: the edge cells are well filled (with
      // centres from R on, the edge cell would hold exactly half the bulk φ on average, the
      // threshold of a filled cell); the parts outside the grid are dropped.
      const double x = gsl_rng_uniform(rng) * lx;
      const double y = 0.2 * d + gsl_rng_uniform(rng) * (ly - 0.4 * d);
      const double z = 0.2 * d + gsl_rng_uniform(rng) * (top - 0.5 * d);
      p.add(i, 0, r, 2000, {x, y, z}, {vx(y), 0, 0}, {0, 0, 0}, false);
    }
    acc.add_sample(p);
  }
  RegimeField f;
  f.y = cells(30), f.z = cells(10);
  f.phi = acc.phi();
  f.vx = acc.velocity(0);
  f.v_shear = V;
  f.d_p = d;
  return f;
}

TEST(Regime, CoarseGrainingBroadensTheProfileAsStated) {
  // study/regime.hpp: the cell (width dy) and each grain's cross-section (radius R) average v_x
  // with a kernel of variance dy²/12 + R²/5 = 0.1333 d² (dy = d, R = d/2), so the fitted
  // W² ≈ W² + 2 · 0.1333 d² = W² + 0.267 d². The kernel is not Gaussian (it has compact support
  // 2 d wide), so a step comes out near, not at, 0.52 d; ±0.2 d allows for that and for the
  // noise of random positions.
  const Rng rng = make_rng(11);
  const double y_c = 15.2 * d;
  const RegimeField step =
      coarse_grained([&](double y) { return (y < y_c ? -0.5 : 0.5) * V; }, rng.get());
  const RegimeAnalysis s = classify_regime(step);
  ASSERT_GE(s.fitted_rows, 6) << s.reason;
  for (const BandRowFit& r : s.rows)
    if (r.ok) {
      EXPECT_NEAR(r.w, std::sqrt(0.267) * d, 0.2 * d) << "z = " << r.z;
      EXPECT_NEAR(r.y_c, y_c, 0.15 * d) << "z = " << r.z;
    }
  EXPECT_EQ(s.regime, Regime::blocks) << s.reason;
  // An erf of W = 2 d: W_fit = √(4 + 0.267) d = 2.07 d; ±0.15 d.
  const RegimeField band =
      coarse_grained([&](double y) { return 0.5 * V * std::erf((y - y_c) / (2 * d)); }, rng.get());
  const RegimeAnalysis b = classify_regime(band);
  ASSERT_GE(b.fitted_rows, 6) << b.reason;
  for (const BandRowFit& r : b.rows)
    if (r.ok) {
      EXPECT_NEAR(r.w, std::sqrt(4.267) * d, 0.15 * d) << "z = " << r.z;
    }
  EXPECT_EQ(b.regime, Regime::band) << b.reason;
  // The rows inside the bed: the grains fill [0, 8.2 d]; row 8 holds only the tops of the
  // highest grains, row 9 nothing.
  EXPECT_EQ(b.bed_rows, 8);
}

TEST(Regime, FitsFailOnNoiseAndOnProfilesTheModelDoesNotDescribe) {
  const Rng rng = make_rng(5);
  const std::vector<double> y = cells(30);
  // Pure noise about zero, and uniform noise over [-V/2, V/2]: no band.
  std::vector<double> small, wide, falling, flat, one_way;
  for (double yi : y) {
    small.push_back(gsl_ran_gaussian(rng.get(), 0.05 * V));
    wide.push_back((gsl_rng_uniform(rng.get()) - 0.5) * V);
    falling.push_back(-0.5 * V * std::erf((yi - 15 * d) / (2 * d)));  // wall A's side moving at +V/2
    flat.push_back(0.1 * V);
    one_way.push_back(-0.5 * V + gsl_ran_gaussian(rng.get(), 0.01 * V));  // all with wall A
  }
  for (const auto* v : {&small, &wide, &falling, &flat, &one_way}) {
    const BandRowFit r = fit_band_row(y, *v, V, d, d);
    EXPECT_FALSE(r.ok) << "W = " << r.w / d << " d_p, R² = " << r.r2;
    EXPECT_FALSE(r.why.empty());
  }
  // Too few cells.
  const BandRowFit few = fit_band_row({1 * d, 2 * d, 3 * d, 4 * d}, {-1, -1, 1, 1}, V, d, d);
  EXPECT_FALSE(few.ok);
  EXPECT_NE(few.why.find("at least 5"), std::string::npos) << few.why;
  // A field of pure noise: undetermined, with the reason.
  const RegimeField f = field(
      30, 12, 10, [](double, double) { return 0.0; }, 0.3 * V, rng.get());
  const RegimeAnalysis a = classify_regime(f);
  EXPECT_EQ(a.regime, Regime::undetermined);
  EXPECT_NE(a.reason.find("0 of 10 bed heights fit, at least 3"), std::string::npos) << a.reason;
  // No material at all.
  RegimeField empty = f;
  for (double& p : empty.phi) p = 0;
  const RegimeAnalysis e = classify_regime(empty);
  EXPECT_EQ(e.regime, Regime::undetermined);
  EXPECT_EQ(e.bed_rows, 0);
  std::map<std::string, double> res;
  add_regime_results(e, res);
  EXPECT_EQ(res.at("regime"), 0.0);
  EXPECT_FALSE(res.count("band_width_top_dp"));
  EXPECT_THROW(fit_band_row(y, small, 0, d, d), std::invalid_argument);
}

// A surface profile of 50 strips over [0, 39 d] (0.78 d wide: no strip centre within 0.01 d of a
// boundary of the rule's regions in these tests): flat at 10 d with a top hat of height h over
// |y - y_c| < half_width, Gaussian noise σ per strip and sample; samples every 0.1 s from 0 to
// 2 s, the window [1, 2] s (11 samples). Before the window the surface is flat (no bump), so a
// heave from outside the window would show.
struct Surface {
  std::vector<double> y, z, t;
};
Surface bump_surface(double y_c, double h, double sigma, gsl_rng* rng, double half_width = 3 * d) {
  Surface s;
  for (int j = 0; j < 50; ++j) s.y.push_back((j + 0.5) * 0.78 * d);
  for (int k = 0; k <= 20; ++k) {
    s.t.push_back(0.1 * k);
    for (double y : s.y)
      s.z.push_back(10 * d + (k >= 10 && std::abs(y - y_c) < half_width ? h : 0.0) +
                    gsl_ran_gaussian(rng, sigma));
  }
  return s;
}

RegimeAnalysis band_at(double y_c, double w) {
  RegimeAnalysis a;
  a.d_p = d;
  BandRowFit r;
  r.ok = true, r.y_c = y_c, r.w = w, r.z = 7.5 * d;
  a.rows = {r};
  a.top = a.mid = 0;
  return a;
}

TEST(Regime, HeaveOfAKnownBump) {
  const Rng rng = make_rng(9);
  const double y_c = 20.2 * d, h = 1.5 * d, sigma = 0.1 * d;
  const Surface s = bump_surface(y_c, h, sigma, rng.get());
  RegimeAnalysis a = band_at(y_c, 1.5 * d);
  measure_heave(a, s.y, s.z, s.t, 1.0, 2.0);
  ASSERT_TRUE(a.heave.ok) << a.heave.why;
  EXPECT_EQ(a.heave.samples, 11);
  // Band strips: |y - y_c| <= 1.5 d (inside the top hat): j = 24..27; flanks: |y - y_c| >= 5 d
  // and 2 d from the ends of [0, 39 d]: j = 3..18 and 32..46, 16 + 15 strips.
  EXPECT_EQ(a.heave.band_strips, 4);
  EXPECT_EQ(a.heave.flank_strips, 31);
  // The heave is h; the noise of the mean over 11 samples of 4 band and 31 flank strips is
  // σ √((1/4 + 1/31) / 11) = 0.016 d; 5 of those.
  const double sd = sigma * std::sqrt((1.0 / 4 + 1.0 / 31) / 11);
  EXPECT_NEAR(a.heave.heave, h, 5 * sd);
  // Its standard error from 5 block means (4 degrees of freedom: the 99 % range of an sd
  // estimate is √(χ²₄/4) ∈ [0.23, 1.93] of the truth).
  EXPECT_GT(a.heave.se, 0.2 * sd);
  EXPECT_LT(a.heave.se, 2.0 * sd);
  // The averaged profile: the bump in the band, flat on the flanks.
  ASSERT_EQ(a.z_surf.size(), 50u);
  EXPECT_NEAR(a.z_surf[25], 10 * d + h, 5 * sigma / std::sqrt(11.0));
  EXPECT_NEAR(a.z_surf[5], 10 * d, 5 * sigma / std::sqrt(11.0));
  std::map<std::string, double> res;
  add_regime_results(a, res);
  EXPECT_NEAR(res.at("heave_dp"), 1.5, 5 * sd / d);

  // A window before the bump: no heave (0 within the noise).
  RegimeAnalysis early = band_at(y_c, 1.5 * d);
  measure_heave(early, s.y, s.z, s.t, 0.0, 0.9);
  ASSERT_TRUE(early.heave.ok);
  EXPECT_NEAR(early.heave.heave, 0, 5 * sigma * std::sqrt((1.0 / 4 + 1.0 / 31) / 10));
}

TEST(Regime, HeaveStandardErrorIsRightOnAverage) {
  // Over 200 surfaces, the mean of se² / sd² (sd as in HeaveOfAKnownBump) is 1: each se² is
  // sd² χ²₄/4 (white noise, independent blocks), so the mean has sd √(2/4) / √200 = 0.05 and
  // ±0.15 is 3 sd. The blocks are 3, 2, 2, 2, 2 samples: their unequal sizes shift the mean by
  // about 3 %.
  const Rng rng = make_rng(13);
  const double y_c = 20.2 * d, sigma = 0.1 * d;
  const double sd = sigma * std::sqrt((1.0 / 4 + 1.0 / 31) / 11);
  double sum = 0;
  const int trials = 200;
  for (int k = 0; k < trials; ++k) {
    const Surface s = bump_surface(y_c, 1 * d, sigma, rng.get());
    RegimeAnalysis a = band_at(y_c, 1.5 * d);
    measure_heave(a, s.y, s.z, s.t, 1.0, 2.0);
    ASSERT_TRUE(a.heave.ok);
    sum += a.heave.se * a.heave.se / (sd * sd);
  }
  EXPECT_NEAR(sum / trials, 1.0, 0.15);
}

TEST(Regime, HeaveNeedsFlanks) {
  const Rng rng = make_rng(10);
  const Surface s = bump_surface(20 * d, 1 * d, 0.05 * d, rng.get());
  // W = 8 d: flanks at >= 18 d from y_c = 20 d, i.e. y <= 2 d or >= 38 d, closer than 2 d to
  // the ends of [0, 39 d]: none.
  RegimeAnalysis a = band_at(20 * d, 8 * d);
  measure_heave(a, s.y, s.z, s.t, 1.0, 2.0);
  EXPECT_FALSE(a.heave.ok);
  EXPECT_NE(a.heave.why.find("too narrow"), std::string::npos) << a.heave.why;
  EXPECT_EQ(a.z_surf.size(), 50u) << "the profile is still there to be shown";
  // The heap does not depend on W: central strips |y - 20 d| <= L_y/4 = 9.75 d, j = 13..37 (25),
  // outer strips the rest 2 d inside [0, 39 d], j = 3..12 and 38..46 (19). The bump (1 d over
  // |y - 20 d| < 3 d, j = 22..28: 7 strips) is all central: heap = 7/25 d, the noise of the mean
  // 0.05 d √((1/25 + 1/19) / 11) = 0.0046 d; 5 of those.
  ASSERT_TRUE(a.heap.ok) << a.heap.why;
  EXPECT_EQ(a.heap.central_strips, 25);
  EXPECT_EQ(a.heap.outer_strips, 19);
  EXPECT_NEAR(a.heap.heap, 7.0 / 25 * d, 5 * 0.05 * d * std::sqrt((1.0 / 25 + 1.0 / 19) / 11));
  // No fitted band: no heave, the profile still.
  RegimeAnalysis none;
  none.d_p = d;
  measure_heave(none, s.y, s.z, s.t, 1.0, 2.0);
  EXPECT_FALSE(none.heave.ok);
  EXPECT_FALSE(none.heap.ok) << "the heap is centred on y_c of the top fitted height";
  EXPECT_EQ(none.z_surf.size(), 50u);
  EXPECT_THROW(measure_heave(none, s.y, {1, 2, 3}, s.t, 1.0, 2.0), std::invalid_argument);
}

// A noise-free profile of 40 strips of 1 d over [0, 40 d] (centres (j + 1/2) d), the same in
// 21 samples 0.1 s apart; the window [1, 2] s. With y_c = 20 d: L_y/4 = 10 d, the profiled region
// centres 2.5..37.5 d (j = 2..37), central strips at 0.5..9.5 d from y_c (j = 10..29, 20 strips),
// outer strips at 10.5..17.5 d (j = 2..9 and 30..37, 16 strips); no strip centre at L_y/4.
Surface profile_surface(const std::function<double(double)>& z_of) {
  Surface s;
  for (int j = 0; j < 40; ++j) s.y.push_back((j + 0.5) * d);
  for (int k = 0; k <= 20; ++k) {
    s.t.push_back(0.1 * k);
    for (double y : s.y) s.z.push_back(z_of(y));
  }
  return s;
}

TEST(Regime, HeapOfAFlatSurfaceIsZero) {
  const Surface s = profile_surface([](double) { return 10 * d; });
  RegimeAnalysis a = band_at(20 * d, 1 * d);
  measure_heave(a, s.y, s.z, s.t, 1.0, 2.0);
  ASSERT_TRUE(a.heap.ok) << a.heap.why;
  EXPECT_EQ(a.heap.central_strips, 20);
  EXPECT_EQ(a.heap.outer_strips, 16);
  EXPECT_EQ(a.heap.samples, 11);
  EXPECT_NEAR(a.heap.heap, 0, 1e-12 * d);
  EXPECT_NEAR(a.heap.se, 0, 1e-12 * d) << "the same profile in every sample";
  // With noise σ = 0.1 d per strip and sample: 0 within 5 sd, sd = σ √((1/20 + 1/16) / 11).
  const Rng rng = make_rng(21);
  Surface noisy = s;
  for (double& z : noisy.z) z += gsl_ran_gaussian(rng.get(), 0.1 * d);
  RegimeAnalysis b = band_at(20 * d, 1 * d);
  measure_heave(b, noisy.y, noisy.z, noisy.t, 1.0, 2.0);
  ASSERT_TRUE(b.heap.ok) << b.heap.why;
  EXPECT_NEAR(b.heap.heap, 0, 5 * 0.1 * d * std::sqrt((1.0 / 20 + 1.0 / 16) / 11));
  EXPECT_GT(b.heap.se, 0);
}

TEST(Regime, HeapOfANotchedTriangleIsPositiveWhereTheHeaveIsNegative) {
  // The surface of a narrow band with a crack at the top (the regime_prep run e5f1a6abca7258f1):
  // a triangular heap z = 22 d + 2.4 d (1 - |y - y_c| / 20 d), 22 d at the walls and 24.4 d over
  // the band, with a notch 2 d deep in the two strips next to y_c = 20 d. W = 1 d.
  const double y_c = 20 * d;
  const Surface s = profile_surface([&](double y) {
    const double dist = std::abs(y - y_c);
    return 22 * d + 2.4 * d * (1 - dist / (20 * d)) - (dist < 1 * d ? 2 * d : 0.0);
  });
  RegimeAnalysis a = band_at(y_c, 1 * d);
  measure_heave(a, s.y, s.z, s.t, 1.0, 2.0);
  // By hand. Heave: band strips |y - y_c| <= 1 d are the notch (0.5 d from y_c): 22 + 2.4 x
  // 0.975 - 2 = 22.34 d; flanks |y - y_c| >= 2 W + 2 d = 4 d in the profiled region: 4.5..17.5 d
  // from y_c, 14 a side, mean distance 11 d: 22 + 2.4 x 0.45 = 23.08 d. Heave = -0.74 d.
  ASSERT_TRUE(a.heave.ok) << a.heave.why;
  EXPECT_EQ(a.heave.band_strips, 2);
  EXPECT_EQ(a.heave.flank_strips, 28);
  EXPECT_NEAR(a.heave.heave, -0.74 * d, 1e-9 * d);
  // Heap: central strips at mean distance 5 d: 22 + 2.4 x 0.75 = 23.8 d, less the notch's 2 d
  // on 2 of the 20 strips: 23.6 d; outer strips at mean distance 14 d: 22 + 2.4 x 0.3 = 22.72 d.
  // Heap = 0.88 d.
  ASSERT_TRUE(a.heap.ok) << a.heap.why;
  EXPECT_EQ(a.heap.central_strips, 20);
  EXPECT_EQ(a.heap.outer_strips, 16);
  EXPECT_NEAR(a.heap.heap, 0.88 * d, 1e-9 * d);
  std::map<std::string, double> res;
  add_regime_results(a, res);
  EXPECT_NEAR(res.at("heap_dp"), 0.88, 1e-9);
  EXPECT_NEAR(res.at("heap_se_dp"), 0, 1e-9);
  EXPECT_NEAR(res.at("heave_dp"), -0.74, 1e-9);
}

TEST(Regime, HeapNeedsTwoOuterStrips) {
  // 10 strips of 1 d over [0, 10 d], y_c = 5.2 d: L_y/4 = 2.5 d; the profiled region is j = 2..7
  // (centres 2.5..7.5 d), of which only j = 2 (2.7 d from y_c) is outer: no heap.
  Surface s;
  for (int j = 0; j < 10; ++j) s.y.push_back((j + 0.5) * d);
  for (int k = 0; k <= 20; ++k) {
    s.t.push_back(0.1 * k);
    for (double y : s.y) s.z.push_back(5 * d + (std::abs(y - 5.2 * d) < 2 * d ? 1 * d : 0.0));
  }
  RegimeAnalysis a = band_at(5.2 * d, 1 * d);
  measure_heave(a, s.y, s.z, s.t, 1.0, 2.0);
  EXPECT_FALSE(a.heap.ok);
  EXPECT_EQ(a.heap.central_strips, 5);
  EXPECT_EQ(a.heap.outer_strips, 1);
  EXPECT_NE(a.heap.why.find("too narrow"), std::string::npos) << a.heap.why;
  EXPECT_TRUE(std::isnan(a.heap.heap));
  EXPECT_EQ(a.z_surf.size(), 10u) << "the profile is still there to be shown";
  std::map<std::string, double> res;
  add_regime_results(a, res);
  EXPECT_FALSE(res.count("heap_dp"));
  EXPECT_FALSE(res.count("heap_se_dp"));
}

TEST(Regime, ResultsFromARunFile) {
  // A run file as `wetdem run` writes it: /cell v_shear, the scene's [cell] diameters, a field
  // window with a band and a surface with a bump over it; read_run_results has the regime keys.
  const fs::path dir = fs::temp_directory_path() / fmt::format("wetdem_test_regime_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string file = (dir / "run.h5").string();
  const Rng rng = make_rng(12);
  // d_p = (0.83 + 1.24)/2 mm = 1.035 mm; the field on 1 mm cells.
  const double dp = 1.035e-3;
  const RegimeField f = field(
      40, 14, 10, [](double y, double z) { return 0.5 * V * std::erf((y - 20 * d) / (1.5 * d + 0.2 * z)); },
      0.02 * V, rng.get());
  const Surface s = bump_surface(20 * d, 0.9 * d, 0.05 * d, rng.get(), 5 * d);
  {
    RunFile rf = RunFile::create(file);
    rf.write_text("/scene/text", "[cell]\ndiameter_min = 0.83e-3\ndiameter_max = 1.24e-3\n");
    rf.set_attribute("/cell", "v_shear", V);
    rf.write_table("/fields/0/phi", f.phi, 40, {});
    rf.write_table("/fields/0/vx", f.vx, 40, {});
    rf.write_table("/fields/0/band", std::vector<double>(f.vx.size(), 0.0), 40, {});
    rf.write_table("/fields/0/bo_local", std::vector<double>(f.vx.size(), nan), 40, {});
    rf.write_table("/fields/0/y", f.y, 1, {"y"});
    rf.write_table("/fields/0/z", f.z, 1, {"z"});
    rf.set_attribute("/fields/0", "t0", 1.0);
    rf.set_attribute("/fields/0", "t1", 2.0);
    std::vector<double> series;
    for (double t : s.t) series.insert(series.end(), {t, 1, 1, 0, 4, 0, 0, 0});
    rf.write_table("/series", series, 8,
                   {"t", "A_over_A0", "A", "kinetic_energy", "coordination", "bridges",
                    "wall_force_a", "wall_force_b"});
    rf.write_table("/surface/z_surf", s.z, 50, {});
    rf.write_table("/surface/y", s.y, 1, {"y"});
    rf.commit();
  }
  const std::map<std::string, double> r = read_run_results(file);
  fs::remove_all(dir);
  EXPECT_EQ(r.at("regime"), 1.0);
  EXPECT_EQ(r.at("band_heights_bed"), 10.0);
  EXPECT_EQ(r.at("band_heights_fitted"), 10.0);
  // Top row z = 9.5 mm: W = 1.5 + 1.9 = 3.4 mm = 3.29 d_p; centre on the split (20 mm of 40).
  EXPECT_NEAR(r.at("band_width_top_dp"), 3.4 / 1.035, 0.3);
  EXPECT_NEAR(r.at("band_center_top_dp"), 0, 0.3);
  EXPECT_DOUBLE_EQ(r.at("band_z_top_dp"), 9.5e-3 / dp);
  // Band strips: |y - 20 d| <= W = 3.4 d, all on the bump (|y - y_c| < 5 d); flanks beyond
  // 2 W + 2 d_p = 8.9 d are flat: heave = 0.9 mm.
  EXPECT_NEAR(r.at("heave_dp"), 0.9e-3 / dp, 0.05);
  // Heap: L_y/4 = 9.75 d; central strips |y - 20 d| <= 9.75 d, j = 13..37 (25, the nearest
  // centres 0.25 d inside the split), the bump (|y - 20 d| < 5 d) on 13 of them (j = 19..31), the
  // outer strips flat: heap = 0.9 mm x 13/25.
  EXPECT_NEAR(r.at("heap_dp"), 0.9e-3 * 13 / 25 / dp, 0.05);
  EXPECT_GT(r.at("half_a_speed_ratio"), 0.5);
}

}  // namespace
}  // namespace wetdem
