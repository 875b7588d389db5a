#pragma once
// The analysis of a study (issues 6 and 18), with GSL: the critical Bond number fit of paper eq. 9
// with intervals from a bootstrap over runs, the stationary values of a run with block-averaging
// errors and whether it is stationary, per-point means over replicas, and the collapse check at
// equal global Bond number with three answers (collapse, no collapse, inconclusive).
//
// The noise model (issue 18). Replicas of a point (runs that differ only in their seed) are the
// independent realisations, so their spread is the noise every interval and test here uses. The
// cells of one run are not independent (neighbouring 1 d_p cells share grains, all cells of a run
// share one realisation) and neither are the samples of one series (block averaging handles the
// time correlation of a single run's value, not the run-to-run spread).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace wetdem {

// φ = φ0 (1 - Bo_loc / Bo_c) fitted to shear-band (Bo_loc, φ) pairs (PHYSICS.md §5, paper eq. 9).
struct BondFit {
  bool phi0_fixed = false;
  std::size_t n = 0;           // pairs used
  double phi0 = 0, phi0_se = 0, phi0_lo = 0, phi0_hi = 0;  // fixed: se = 0, lo = hi = phi0
  double bo_c = 0, bo_c_se = 0, bo_c_lo = 0, bo_c_hi = 0;  // 95 % interval
  double slope = 0, slope_se = 0;  // dφ/dBo_loc = -φ0/Bo_c
  double residual_rms = 0;         // sqrt(mean squared residual)
  double chi2 = 0;                 // sum of squared residuals
};

// φ0 free: linear least squares φ = a + b Bo (gsl_fit_linear), φ0 = a, Bo_c = -a/b with its
// standard error by the delta method from the covariance of (a, b) (GSL scales it by the residual
// variance chi2 / (n - 2)); 95 % intervals a ± t se from the Student t quantile with n - 2 degrees
// of freedom (gsl_cdf_tdist_Pinv). The Bo_c interval is the symmetric delta-method one: fine while
// bo_c_se << bo_c (slope well resolved), too narrow on the high side when it is not. All of these
// treat the pairs as independent, which the cells of a study are not (below): the study's
// intervals come from fit_bond_bootstrap, which uses these fits for the point estimate only.
// Throws std::invalid_argument, naming the reason, for lengths that differ, fewer than 3 pairs,
// non-finite values, all Bo_loc equal (no slope), a slope >= 0 (no critical Bond number) or an
// intercept φ0 <= 0 (Bo_c would not be positive). Never returns a NaN fit.
BondFit fit_bond_free(const std::vector<double>& bo_local, const std::vector<double>& phi);

// φ0 fixed (default 0.60): φ - φ0 = b Bo through the origin (gsl_fit_mul), Bo_c = -φ0/b, with
// n - 1 degrees of freedom. Throws as above for fewer than 2 pairs, all Bo_loc zero, b >= 0, and
// for φ0 not finite and positive.
BondFit fit_bond_fixed(const std::vector<double>& bo_local, const std::vector<double>& phi,
                       double phi0 = 0.60);

// The fits' intervals from a bootstrap over runs (issue 18). The least-squares fits above treat
// every (Bo_loc, φ) pair as independent; the pairs of one run are not (one realisation, cells
// sharing grains), so their standard errors and intervals are too narrow. Here the pooled fit
// gives the point estimate and the interval comes from resampling whole runs (or whole points
// with all their replicas): B resamples of the units with replacement, each refitted on the
// pooled pairs of the units drawn, and the percentile interval of the B values of Bo_c (and of
// φ0 when free). A resample whose slope is >= 0 has no critical Bond number: its Bo_c is +∞
// (counted in no_critical), so an interval can be open upwards ("∞"), which is the honest answer
// when the data do not bound Bo_c. The percentile interval of a bootstrap over n clusters is too
// narrow for small n (it estimates the variance with divisor n, not n - p, and a regression's
// end runs carry leverage): measured on the synthetic study of tests/unit/
// test_analysis_bootstrap.cpp, the plain 95 % interval covers 0.90 at 12 runs, 0.92 at 20 to 30
// and 0.94 at 60. By default the interval is therefore the expanded percentile interval
// (Hesterberg 2015, "What teachers should know about the bootstrap", Am. Stat. 69, 371): the
// percentiles at α'/2 = Φ(-sqrt(n/(n - p)) t(1 - α/2, n - p)) and 1 - α'/2, with n the units
// and p the fitted parameters (2 with φ0 free, 1 fixed), still percentiles of the resampled
// Bo_c, only further out (for 12 runs and φ0 free: 0.9 % and 99.1 %). A resample without a slope
// (fewer pairs than the fit needs, or one Bo_loc value) is degenerate: left out and counted; when
// more than α'/2 of the resamples are degenerate there is no interval. Fewer than min_units units
// (default 5: with n units a bootstrap has only C(2n - 1, n) distinct resamples, 35 for n = 4): no
// interval, and `why` says so. The resampling RNG is GSL's MT19937 seeded with `seed`: the interval
// is deterministic. A choice the paper does not make: it gives Bo_c without an interval.
struct FitRun {
  std::string id;
  std::string point;  // replica_point_key: runs of one point are resampled together by unit point
  std::vector<double> bo_local, phi;  // the run's (Bo_loc, φ) pairs
};
enum class ResampleUnit { run, point };
inline constexpr std::size_t kMinBootstrapUnits = 5;
struct BootstrapOptions {
  std::size_t resamples = 2000;
  std::uint64_t seed = 18;
  double level = 0.95;
  ResampleUnit unit = ResampleUnit::run;
  std::size_t min_units = kMinBootstrapUnits;
  bool expanded = true;  // the expanded percentile interval (above); false: the plain one
};
struct BondBootstrap {
  BondFit fit;  // the pooled least-squares fit (its own se and interval assume independent cells)
  std::size_t runs = 0, points = 0, units = 0;  // runs with pairs, their points, units resampled
  bool has_interval = false;
  std::string why;  // why there is no interval ("" when there is one)
  std::size_t resamples = 0, no_critical = 0, degenerate = 0;
  double level = 0.95;
  double tail = 0.025;              // the percentile of each end (expanded: smaller)
  double bo_c_lo = 0, bo_c_hi = 0;  // percentile interval (bo_c_hi may be +∞); NaN without
  double phi0_lo = 0, phi0_hi = 0;  // φ0 free: its percentile interval; fixed: φ0 itself
  // Each resample's Bo_c in the order drawn (+∞: φ did not fall with Bo_loc; NaN: degenerate),
  // so that two independent bootstraps can be combined (study/findings.hpp: Bo_c(fast) -
  // Bo_c(slow)). Empty without resamples.
  std::vector<double> bo_c_samples;
};
// Throws std::invalid_argument as fit_bond_free / fit_bond_fixed do for the pooled pairs, for runs
// whose bo_local and phi differ in length, resamples = 0, or level outside (0, 1).
BondBootstrap fit_bond_bootstrap(const std::vector<FitRun>& runs, bool phi0_fixed,
                                 double phi0 = 0.60, const BootstrapOptions& options = {});

// The slope dφ/dBo_loc of the pooled pairs as a plain line φ = a + b Bo_loc (gsl_fit_linear), of
// either sign (fit_bond_free refuses b >= 0, which is the answer a test of the sign needs), with
// the percentile interval of the same bootstrap over runs (or points) as fit_bond_bootstrap: the
// same units, RNG, seed, expansion (p = 2) and rules for degenerate resamples and too few units.
// Throws std::invalid_argument for runs whose bo_local and phi differ in length, fewer than 3
// pooled pairs, non-finite values, all Bo_loc equal, resamples = 0 or level outside (0, 1).
struct SlopeBootstrap {
  std::size_t n = 0;                            // pooled pairs
  std::size_t runs = 0, points = 0, units = 0;  // as BondBootstrap
  double slope = 0, intercept = 0, residual_rms = 0;  // the pooled least-squares line
  bool has_interval = false;
  std::string why;  // why there is no interval ("" when there is one)
  std::size_t resamples = 0, degenerate = 0;
  double level = 0.95, tail = 0.025;
  double slope_lo = 0, slope_hi = 0;  // percentile interval; NaN without
};
SlopeBootstrap fit_slope_bootstrap(const std::vector<FitRun>& runs,
                                   const BootstrapOptions& options = {});

// The mean of x over samples with t >= t_from, and its standard error from `blocks` consecutive
// block means (Flyvbjerg-Petersen: se = sd(block means) / sqrt(blocks)). The selected samples are
// cut into blocks whose sizes differ by at most one, so every sample is used; the mean is over all
// selected samples. The blocks must be longer than the correlation time for se to be right.
// Fewer samples than blocks: blocks = number of samples. One block (one sample, or blocks = 1):
// se = NaN. Throws std::invalid_argument when no sample has t >= t_from, t and x differ in
// length, blocks = 0, t_from is NaN, t is not finite or decreases, or a selected x is not finite.
struct StationaryValue {
  double mean = 0, se = 0;
  std::size_t samples = 0, blocks = 0;
  double t_from = 0;
};
StationaryValue stationary_value(const std::vector<double>& t, const std::vector<double>& x,
                                 double t_from, std::size_t blocks = 5);

// Runs count as having the same Bo when they agree to 5 %: the paper's own Bond-invariance pair
// (γ = 0.16 N/m at 2000 kg/m³ and 0.07 N/m at 850 kg/m³) is 17.13 against 17.63 by its formula,
// 2.9 % apart (PHYSICS.md §5). The report groups runs by V and by Bo, and runs the collapse check,
// with this tolerance.
inline constexpr double kEqualBoTolerance = 0.05;

// Values that agree to rel_tol, as the collapse check groups V and Bo: `members` (indices into
// `values`) stably sorted by value and cut into clusters of the values within rel_tol of the
// cluster's lowest (relative to it; measured from the lowest, not the previous one, so that a slow
// drift cannot chain distinct values into one cluster). Clusters in ascending order; within one,
// equal values keep their order in `members`. `mean` is the mean of the members' values.
struct ValueCluster {
  double mean = 0;
  std::vector<std::size_t> members;
};
std::vector<ValueCluster> cluster_values(const std::vector<double>& values,
                                         std::vector<std::size_t> members, double rel_tol);
// Every index of `values`.
std::vector<ValueCluster> cluster_values(const std::vector<double>& values, double rel_tol);

// The clusters of equal Bo (cluster_values of `bond` to rel_tol) whose runs differ in (γ, ρp):
// the runs that test whether Bo alone governs the flow. Indices are into the three vectors.
std::vector<ValueCluster> equal_bo_groups(const std::vector<double>& bond,
                                          const std::vector<double>& gamma,
                                          const std::vector<double>& rho_p, double rel_tol);

// ---- Replicas
// ------------------------------------------------------------------------------------

// The point a run belongs to: its canonical scene (study/canonical.hpp) without the seed lines
// (simulation.seed, cell.seed). Replicas of a point differ only in their seed (the study file's
// `replicas`, study/study_file.hpp), so they share this key; runs that differ in anything else do
// not.
std::string replica_point_key(const std::string& canonical);
// Indices grouped by equal key, groups in the order of their first member, members in order.
std::vector<std::vector<std::size_t>> group_by_key(const std::vector<std::string>& keys);

// The mean of a point's replicas (the finite values; NaN ones are left out) with the t interval
// over them: mean ± t(1 - (1 - level)/2, n - 1) sd / √n, sd the sample standard deviation. One
// value has no interval (sd, se, lo, hi NaN): a single run says nothing about the run-to-run
// noise. No value: n = 0, everything NaN.
struct ReplicaMean {
  std::size_t n = 0;
  double mean = 0, sd = 0, se = 0, lo = 0, hi = 0;
  bool has_interval() const { return n >= 2; }
};
ReplicaMean replica_mean(const std::vector<double>& values, double level = 0.95);

// ---- Stationarity
// --------------------------------------------------------------------------------

// Whether a run's stationary A/A0 is a plateau value. A run with a stop_when_stationary monitor
// (results stationary_stop, /stationarity) has its answer: stopped = 1 is stationary (A/A0 and the
// band φ varied by at most the tolerance over the monitor's window), 0 is not (it ran its full
// duration without settling). Without a monitor, the last quarter of the series (as
// stationary_value uses it) must hold at least kMinStationarySamples samples, and its drift must
// not be significant: the line fitted to its 5 block means (gsl_fit_linear, 3 degrees of freedom)
// changes by |b| T over the quarter's duration T, not significant when |b| < t(0.975, 3) se(b).
// The drift test has little power on a short noisy series (a slow rise hides in the noise); it
// guards against the obvious (a run still climbing), and the monitor is the better answer.
inline constexpr std::size_t kMinStationarySamples = 10;
struct Stationarity {
  bool stationary = false;
  std::string why;  // one line: the evidence either way
};
Stationarity judge_stationarity(std::optional<double> monitor_stopped, std::span<const double> t,
                                std::span<const double> a_over_a0);

// ---- The collapse check
// --------------------------------------------------------------------------

// A collapse verdict has three answers (issue 18):
//   collapse      the equal-Bo members agree within their replica noise AND the group differs
//                 significantly from the neighbouring Bo and from Bo = 0 (so the agreement is
//                 not just the absence of any signal);
//   no collapse   the members differ significantly;
//   inconclusive  no significant signal, too few replicas, or not stationary.
enum class CollapseAnswer { collapse, no_collapse, inconclusive };
std::string collapse_answer_name(CollapseAnswer a);  // "collapse", "no collapse", "inconclusive"

// One run as the collapse check sees it: its point (replica_point_key; runs of one point are its
// replicas), global Bo, (γ, ρp) and V, whether it is stationary (judge_stationarity), and one
// value per observable of the check (CollapseOptions::observables; NaN: not measured).
struct CollapseRun {
  std::string id, point;
  double bond = 0, gamma = 0, rho_p = 0, v_shear = 0;
  bool stationary = false;
  std::string stationarity;  // judge_stationarity's line
  std::vector<double> values;
};

struct CollapseOptions {
  std::vector<std::string> observables{"A/A0", "band φ"};  // names of CollapseRun::values
  double alpha = 0.05;  // significance level of the whole check (split over observables)
  double rel_tol = kEqualBoTolerance;  // V and Bo grouping
  std::size_t min_replicas = 2;        // runs per point of a group
};

// One observable of one group. Within: one-way analysis of variance over the group's points
// (their replicas the samples): F = [Σ n_p (x̄_p - x̄)² / (M - 1)] / s_w², s_w² the pooled
// within-point variance with N - M degrees of freedom, p = Q_F(F; M - 1, N - M). Against the
// neighbouring Bo and against Bo = 0: Welch's t between the group's runs (one sample) and the other
// Bo's runs; a side with one run takes the group's s_w² as its variance (the replica noise of one
// run; an assumption of equal noise, stated in the explanation as "pooled"), with its degrees of
// freedom in Welch–Satterthwaite's. Two-sided p values; significant below alpha / K, K the
// observables measured in the group (Bonferroni: any of K observables may decide).
struct CollapseObservable {
  std::string name;
  bool measured = false;            // every point of the group has a value
  std::vector<ReplicaMean> points;  // per point of the group, in CollapseVerdict::points order
  double within_sd = 0, within_dof = 0, within_f = 0, within_p = 0;
  double group_mean = 0;
  std::size_t group_n = 0;
  double neighbour_mean = 0, neighbour_diff = 0, neighbour_p = 0;  // NaN: none
  std::size_t neighbour_n = 0;
  double dry_mean = 0, dry_diff = 0, dry_p = 0;  // NaN: none
  std::size_t dry_n = 0;
  bool differs_within = false, differs_neighbour = false, differs_dry = false;
};

// Runs at the same V (rel_tol) and Bo (rel_tol; cluster_values) whose runs hold at least two
// different (γ, ρp) pairs form a group and get a verdict; replicas alone (one pair) are not a
// group, and Bo = 0 gets no verdict (γ = 0 at any ρp is the same dry material: it collapses
// trivially). The neighbouring Bo is the nearest other Bo > 0 at this V (the lower on a tie); Bo =
// 0 is the runs at exactly 0. The answer, in this order:
//   inconclusive  a run of the group, its neighbour or Bo = 0 is not stationary;
//   inconclusive  no observable is measured for every point of the group;
//   inconclusive  a point of the group has fewer than min_replicas runs with a value;
//   no collapse   an observable's points differ (within p < alpha / K);
//   inconclusive  no neighbouring Bo > 0, or no Bo = 0 run, at this V;
//   collapse      an observable differs from both (p < alpha / K against each);
//   inconclusive  otherwise: no significant signal.
// Verdicts are ordered by V, then Bo. Throws std::invalid_argument for non-finite Bo or V, alpha
// outside (0, 1), a negative rel_tol, min_replicas < 2, or runs whose values are not one per
// observable.
struct CollapseVerdict {
  double bond = 0, v_shear = 0;
  std::vector<std::string> ids;     // the group's runs, by point
  std::vector<std::string> points;  // the group's points, as "(γ, ρp)" text
  std::size_t pairs = 0;            // different (γ, ρp)
  double neighbour_bond = 0;        // NaN: none
  std::vector<std::string> neighbour_ids;
  bool has_dry = false;
  std::vector<std::string> dry_ids;
  std::vector<CollapseObservable> observables;
  CollapseAnswer answer = CollapseAnswer::inconclusive;
  std::string reason;       // what decided it (for inconclusive: why)
  std::string explanation;  // one line: the group, the numbers, the answer and the reason
};
std::vector<CollapseVerdict> collapse_check(const std::vector<CollapseRun>& runs,
                                            const CollapseOptions& options = {});

// What a run recorded, as the collapse check's input is made from it: its point, its A/A0 series
// (t in s of shear; empty: no series), the stop_when_stationary monitor's answer (results
// stationary_stop; nullopt without a monitor) and its band φ (results band_phi, the mean over the
// band's bulk; NaN without).
struct CollapseSource {
  std::string id, point;
  double bond = 0, gamma = 0, rho_p = 0, v_shear = 0;
  std::span<const double> t, a_over_a0;
  std::optional<double> stationary_stop;
  double band_phi = 0;
};
struct CollapseInputs {
  std::vector<CollapseRun> runs;
  std::vector<std::string> left_out;  // "run ID: why", for a series stationary_value refuses
};
// The collapse check's runs, in the order given, with the observables {A/A0, band φ}: runs without
// a series are not part of it; A/A0 is the stationary value over the last quarter of the shear
// time (t >= 0.75 t_end, as study/results.hpp); stationarity from judge_stationarity.
CollapseInputs collapse_inputs(const std::vector<CollapseSource>& sources);

// RMS over cells where both fields are finite; NaN if there is none. Throws on a size mismatch.
double field_rms_difference(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace wetdem
