#pragma once
// The analysis of a study (issue 6), with GSL: the critical Bond number fit of paper eq. 9, the
// stationary values of a run with block-averaging errors, and the collapse check at equal global
// Bond number.
#include <cstddef>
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
// bo_c_se << bo_c (slope well resolved), too narrow on the high side when it is not.
// Throws std::invalid_argument, naming the reason, for lengths that differ, fewer than 3 pairs,
// non-finite values, all Bo_loc equal (no slope), a slope >= 0 (no critical Bond number) or an
// intercept φ0 <= 0 (Bo_c would not be positive). Never returns a NaN fit.
BondFit fit_bond_free(const std::vector<double>& bo_local, const std::vector<double>& phi);

// φ0 fixed (default 0.60): φ - φ0 = b Bo through the origin (gsl_fit_mul), Bo_c = -φ0/b, with
// n - 1 degrees of freedom. Throws as above for fewer than 2 pairs, all Bo_loc zero, b >= 0, and
// for φ0 not finite and positive.
BondFit fit_bond_fixed(const std::vector<double>& bo_local, const std::vector<double>& phi,
                       double phi0 = 0.60);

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

// One run as the collapse check sees it: its global Bo and (γ, ρp), its stationary A/A0 (with
// error) and its φ field of the last window (row-major ny * nz; NaN cells are ignored).
struct CollapseRun {
  std::string id;
  double bond = 0, gamma = 0, rho_p = 0, v_shear = 0;
  StationaryValue a_over_a0;
  std::vector<double> phi;  // same grid for all runs compared
};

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

// Runs at the same V and Bo (each to rel_tol, relative to the lowest value of the cluster; in
// practice different (γ, ρp) at one Bo) form a group. A Bo with a single run at its V gives no
// verdict: there is nothing to compare. Runs at different V are never grouped or compared.
// Within a group: max_a_diff and phi_rms_diff are the largest pairwise differences of stationary
// A/A0 and of the φ field (field_rms_difference). The spread is taken to the nearest other Bo at
// the same V (absolute difference in Bo, the lower one on a tie): the smallest difference between
// a member and a run at that Bo (the conservative choice). Thresholds are `fraction` times those
// spreads; with no other Bo at this V (or no value there) they are absolute: `abs_a`, `abs_phi`.
// A/A0 passes when max_a_diff < threshold_a, or when every pair agrees within 3 combined standard
// errors (max_a_sigma <= 3: indistinguishable within the noise). φ passes when phi_rms_diff <
// threshold_phi; when no pair has a common finite cell φ is not compared (phi_compared = false)
// and does not fail the group. pass = A/A0 passes and φ passes. A NaN A/A0 fails.
// Verdicts are ordered by V, then Bo. Throws std::invalid_argument for non-finite Bo or V,
// fraction <= 0, negative tolerances, or φ fields of different sizes.
struct CollapseVerdict {
  double bond = 0, v_shear = 0;
  std::vector<std::string> ids;
  double max_a_diff = 0, phi_rms_diff = 0;      // within the group (phi: NaN if not compared)
  double max_a_sigma = 0;  // largest pairwise |ΔA/A0| / sqrt(se1² + se2²); NaN if an se is NaN
  double neighbour_bond = 0;                    // NaN if none
  double neighbour_a_diff = 0, neighbour_phi_rms = 0;
  double threshold_a = 0, threshold_phi = 0;
  bool a_pass = false, phi_pass = false, phi_compared = false;
  bool pass = false;
  std::string explanation;  // one line: the numbers, the thresholds, pass or fail
};
std::vector<CollapseVerdict> collapse_check(const std::vector<CollapseRun>& runs, double fraction = 0.5,
                                            double rel_tol = 0.01, double abs_a = 0.005,
                                            double abs_phi = 0.01);

// What a run recorded, as the collapse check's input is made from it: its A/A0 series (t in s of
// shear; empty: no series) and the φ field of its last window (empty: none).
struct CollapseSource {
  std::string id;
  double bond = 0, gamma = 0, rho_p = 0, v_shear = 0;
  std::span<const double> t, a_over_a0, phi;
};
struct CollapseInputs {
  std::vector<CollapseRun> runs;
  std::vector<std::string> left_out;  // "run ID: why", for a series stationary_value refuses
};
// The collapse check's runs, in the order given: runs without a series are not part of it; A/A0 is
// the stationary value over the last quarter of the shear time (t >= 0.75 t_end, as
// study/results.hpp); φ is the run's field when it has the grid most runs with a field share (the
// smaller on a tie), else all NaN on that grid (not compared).
CollapseInputs collapse_inputs(const std::vector<CollapseSource>& sources);

// RMS over cells where both fields are finite; NaN if there is none. Throws on a size mismatch.
double field_rms_difference(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace wetdem
