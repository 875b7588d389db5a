#pragma once
// The answer, side by side (issue 19): one row per finding of the paper (PHYSICS.md §6, and the
// fit of §5), each with the paper's statement or number, wetdem's number with its 95 % interval,
// and a verdict: reproduced, not reproduced or inconclusive; "not measured", with the reason,
// when the study holds no input for it (no dry run, no fast runs, ...), so that a row is never
// dropped. Pure functions over per-run data (no files): the report (reports/report.cpp) fills
// FindingRun from its run files and writes the rows as a table and as findings.csv.
//
// The rows and their rules (every tolerance is a named constant below, with its source):
//   1 dry_flat_V*       Dry (γ = 0): flat surface, A/A0 ≈ 1. All dry runs at V pooled: the mean
//                       of their stationary A/A0 with its 95 % t interval over the runs
//                       (replica_mean), and likewise their heave. Reproduced when the A/A0
//                       interval lies within 1 ± kDryAreaTolerance and the heave interval within
//                       ± kDryHeaveTolerance d_p; not reproduced when either interval lies wholly
//                       outside its band; else inconclusive (a single run has no interval).
//   2 cohesive_band_V*  Cohesive: a V-shaped band with heave above it. The runs at the largest
//                       Bo > 0 at V: every run's regime is band and its band widens upward
//                       (W_top > W_mid), and the heap interval (study/regime.hpp step 4: the
//                       surface within L_y/4 of y_c minus the rest) lies above 0 → reproduced; a
//                       run in blocks, or a heap interval wholly <= 0 → not reproduced; else
//                       inconclusive. The heave over the band strips is given beside it. The heap
//                       decides because a narrow band with a crack at the top sits in a notch of
//                       the surface inside a broad heap: its heave is negative while the surface
//                       is heaped around it (for the paper's wide band the two coincide).
//   3 area_gamma_V*     A/A0 rises with γ. The points (replica_point_key) at V and at the most
//                       common ρp: the weighted line through their mean stationary A/A0 against
//                       γ (weighted_slope); slope interval above 0 → reproduced, below 0 → not
//                       reproduced, else inconclusive. Beside it, informational: the mean
//                       stationary_time (the stop_when_stationary monitor's) of the cohesive
//                       runs against the paper's ≈ 10 s at slow shear.
//   4 collapse_*        Same A/A0 and φ at equal Bo: collapse_check's answer per group
//                       (collapse → reproduced, no collapse → not reproduced, inconclusive).
//   5 fast_dilation     Fast shear dilates the dry band more: dry A/A0 at the fast V minus at the
//                       slow V (welch_difference) above 0 → reproduced, below 0 → not
//                       reproduced, else inconclusive.
//   5 fast_heave        Fast shear heaves less: the heap (as in row 2) of the runs at the
//                       largest Bo > 0 present at both speeds, fast minus slow, below 0 →
//                       reproduced, above 0 → not reproduced, else inconclusive; the heave's
//                       difference beside it.
//   6 phi_bo_V*         φ linear in Bo_loc in the band's bulk, falling: the slope of the pooled
//                       bulk pairs with its bootstrap interval over runs (fit_slope_bootstrap);
//                       wholly below 0 → reproduced, wholly above 0 → not reproduced, else
//                       inconclusive.
//   7 bo_c_V*           Bo_c = 80.58 (V = 0.016 m/s) and 159.11 (0.16 m/s): the φ0-free fit's
//                       bootstrap interval over runs (fit_bond_bootstrap, as the report's fit
//                       table). It excludes the paper's value → not reproduced (also when open
//                       upwards: its lower end is then above the paper's value); it contains the
//                       value and is finite → reproduced; contains it but is open upwards, or no
//                       interval → inconclusive; no fit → not measured.
//   8 bo_c_order        Bo_c(slow) < Bo_c(fast): the bootstrap distribution of Bo_c(fast) -
//                       Bo_c(slow) from two independent bootstraps (bo_c_difference).
// The speeds are the paper's two (a study speed within kEqualBoTolerance of one is that speed)
// and any other speed of the study; a paper speed the study lacks gets "not measured" rows. Rows
// 7 and 8 exist for the paper's speeds only (no paper value at another V).
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "study/analysis.hpp"

namespace wetdem {

// Tolerances and the paper's numbers.
// Issue 16: a dry bed's A/A0 stays "within a few tenths of a percent of 1".
inline constexpr double kDryAreaTolerance = 0.005;
// Issue 19: a dry surface is flat when its heave is within half a grain, below what the surface
// profile (the highest grain top per x bin, PHYSICS.md §5) resolves.
inline constexpr double kDryHeaveTolerance = 0.5;  // d_p
// Paper Fig. 10 / eq. 9 (PHYSICS.md §5).
inline constexpr double kPaperBoCSlow = 80.58, kPaperBoCFast = 159.11;
inline constexpr double kPaperSlowV = 0.016, kPaperFastV = 0.16;  // m/s (PHYSICS.md §1)
// Paper: A/A0 "stationary after ≈ 10 s" at slow shear (PHYSICS.md §1).
inline constexpr double kPaperPlateauTime = 10.0;  // s
// The level of every interval here.
inline constexpr double kFindingsLevel = 0.95;

enum class Verdict { reproduced, not_reproduced, inconclusive, not_measured };
// "reproduced", "not reproduced", "inconclusive", "not measured".
std::string verdict_name(Verdict v);

struct Finding {
  std::string id;        // stable, e.g. "dry_flat_V0.016", "bo_c_order"
  int number = 0;        // the row of the list above (1 to 8)
  std::string paper;     // the paper's statement or number
  std::string quantity;  // what `value` is, with its unit
  double value = std::numeric_limits<double>::quiet_NaN();  // wetdem's number (NaN: none)
  double lo = std::numeric_limits<double>::quiet_NaN();     // its 95 % interval (NaN: none;
  double hi = std::numeric_limits<double>::quiet_NaN();     // ±∞: open)
  std::size_t n = 0;                                        // runs behind it
  std::string wetdem;  // the numbers as text, with any second number (heave, plateau time)
  Verdict verdict = Verdict::not_measured;
  std::string reason;  // what decided the verdict
  // The report's figure that shows it: a figure stem ("area_V0.016": the file area_V0.016.svg
  // next to report.html, as reports/report.cpp names them) or "#anchor", a section of the page
  // (a table); "" when there is none (a speed the study lacks).
  std::string figure;
};

// One run as the findings see it. The results are those of study/results.hpp (NaN: absent).
struct FindingRun {
  std::string id, point;  // point: replica_point_key
  double bond = 0, gamma = 0, rho_p = 0, v_shear = 0;
  bool done = false;  // runs not done are counted for the grouping by V only
  double a_over_a0 = std::numeric_limits<double>::quiet_NaN();  // A_over_A0_stationary
  double heave_dp = std::numeric_limits<double>::quiet_NaN();
  double heap_dp = std::numeric_limits<double>::quiet_NaN();
  double width_top_dp = std::numeric_limits<double>::quiet_NaN();  // band_width_top_dp
  double width_mid_dp = std::numeric_limits<double>::quiet_NaN();  // band_width_mid_dp
  double regime = std::numeric_limits<double>::quiet_NaN();  // 0 undetermined, 1 band, 2 blocks
  double stationary_time = std::numeric_limits<double>::quiet_NaN();  // s
  std::vector<double> bo_local, phi;  // the band's bulk pairs (study/results.hpp band_fit_pairs)
};

// ---- Statistics of the rows (GSL)

// The difference of two means, a - b, with its Welch interval: se² = s_a²/n_a + s_b²/n_b,
// Welch–Satterthwaite degrees of freedom, mean ± t(1 - (1 - level)/2, dof) se. A side with a
// single value takes the other side's variance and degrees of freedom (equal noise assumed,
// `pooled` says so); two single values, or an empty side, have no interval (lo = hi = NaN).
struct MeanDifference {
  std::size_t n_a = 0, n_b = 0;
  double mean_a = 0, mean_b = 0, diff = 0, se = 0, dof = 0, lo = 0, hi = 0;
  bool pooled = false;
  bool has_interval() const { return std::isfinite(lo) && std::isfinite(hi); }
};
MeanDifference welch_difference(const std::vector<double>& a, const std::vector<double>& b,
                                double level = kFindingsLevel);

// The slope of y against x through points with replicas (row 3): point i has the mean of its
// replicas' values y_i and their variance. Weights 1 / var(ȳ_i) = n_i / s_i², where a point
// with one value (or s_i = 0) takes the pooled within-point variance s_p² = Σ (n_i - 1) s_i² /
// Σ (n_i - 1); gsl_fit_wlinear. The slope's standard error from the weights, scaled by the Birge
// ratio sqrt(χ² / (M - 2)) when that exceeds 1 (the points scatter more than their replicas say:
// the line does not describe them, and the interval widens); interval slope ± t(1 - (1 -
// level)/2, M - 2) se, M the points. Without any point with replicas (no s_p), an unweighted
// least-squares line (gsl_fit_linear, variance from the residuals), same interval. Points without
// a value are left out. Fewer than 3 points or distinct x: no slope (`why` says so).
struct SlopeInterval {
  std::size_t points = 0, runs = 0;
  bool weighted = false;
  double slope = 0, se = 0, lo = 0, hi = 0, chi2_per_dof = 0;
  std::string why;  // "" when there is a slope
};
SlopeInterval weighted_slope(const std::vector<double>& x,
                             const std::vector<std::vector<double>>& replicas,
                             double level = kFindingsLevel);

// Bo_c(fast) - Bo_c(slow) over paired resamples of two independent bootstraps (their
// bo_c_samples, drawn with different seeds): sample b of each, +∞ - finite = +∞, finite - ∞ =
// -∞; ∞ - ∞ is undetermined (neither order), a degenerate sample (NaN) leaves its pair out. The
// tail is the smaller of the two bootstraps' (the more expanded). The order slow < fast holds when
// at most tail of the resamples do not have it (the interval's lower end is above 0), the other
// order likewise; lo, hi are the tail and 1 - tail percentiles of the defined differences.
struct BoCDifference {
  std::size_t resamples = 0, left_out = 0, undetermined = 0;
  std::size_t slow_below = 0, fast_below = 0;  // resamples with Bo_c(slow) < Bo_c(fast), and >
  double tail = 0, lo = 0, hi = 0;
  bool has_interval = false;
  std::string why;  // why there is none
};
BoCDifference bo_c_difference(const BondBootstrap& slow, const BondBootstrap& fast);

// ---- The rows

// Rows 1 to 3, 6 and 7 at one V from its runs (every run at this V; only the done ones count).
// `v` names the speed (the cluster mean, as the report's figures are named); `paper_v` is the
// paper's speed it stands for (kPaperSlowV, kPaperFastV) or NaN for another speed.
Finding dry_flat_finding(double v, double paper_v, const std::vector<FindingRun>& runs);
Finding cohesive_band_finding(double v, double paper_v, const std::vector<FindingRun>& runs);
Finding area_gamma_finding(double v, double paper_v, const std::vector<FindingRun>& runs);
Finding phi_bo_finding(double v, double paper_v, const std::vector<FindingRun>& runs,
                       const BootstrapOptions& options = {});
Finding bo_c_finding(double v, double paper_v, const std::vector<FindingRun>& runs,
                     const BootstrapOptions& options = {});
// Row 4: one row per collapse verdict, or one "not measured" row when there is none (`error`:
// why collapse_check could not run, "" when it ran).
std::vector<Finding> collapse_findings(const std::vector<CollapseVerdict>& verdicts,
                                       const std::string& error = "");
// Row 5 from the runs at the slow and at the fast speed (`slow_v`, `fast_v`: their cluster means,
// NaN when the study lacks the speed).
Finding fast_dilation_finding(double slow_v, double fast_v, const std::vector<FindingRun>& slow,
                              const std::vector<FindingRun>& fast);
Finding fast_heave_finding(double slow_v, double fast_v, const std::vector<FindingRun>& slow,
                           const std::vector<FindingRun>& fast);
// Row 8. The slow bootstrap uses options.seed, the fast one options.seed + 1 (independent
// resamples; row 7 uses options.seed at both speeds, as the report's fit table).
Finding bo_c_order_finding(double slow_v, double fast_v, const std::vector<FindingRun>& slow,
                           const std::vector<FindingRun>& fast,
                           const BootstrapOptions& options = {});

// Every row for a study's runs, in the order of the list above (per-speed rows: the paper's slow
// speed, its fast speed, then any other speed of the study). `collapse`, `collapse_error`: the
// study's collapse_check (the report's).
std::vector<Finding> study_findings(const std::vector<FindingRun>& runs,
                                    const std::vector<CollapseVerdict>& collapse,
                                    const std::string& collapse_error = "",
                                    const BootstrapOptions& options = {});

// The rows as CSV (RFC 4180 quoting), header
//   id,finding,paper,quantity,wetdem,value,lo,hi,n,verdict,reason,figure
// numbers with 6 significant digits, empty when NaN, inf / -inf for an open end; figure as a
// file next to report.html ("area_V0.016.svg") or "report.html#anchor".
std::string findings_csv(const std::vector<Finding>& findings);

}  // namespace wetdem
