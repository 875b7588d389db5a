#include "study/analysis.hpp"

#include <fmt/format.h>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_fit.h>
#include <gsl/gsl_statistics_double.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace wetdem {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// The checks both fits share: equal lengths, enough pairs, finite values.
void check_pairs(const char* who, const std::vector<double>& bo_local,
                 const std::vector<double>& phi, std::size_t min_pairs, const char* why) {
  if (bo_local.size() != phi.size())
    throw std::invalid_argument(
        fmt::format("{}: {} Bo_loc values but {} φ values", who, bo_local.size(), phi.size()));
  if (bo_local.size() < min_pairs)
    throw std::invalid_argument(fmt::format("{}: {} (Bo_loc, φ) pairs, at least {} are needed {}",
                                            who, bo_local.size(), min_pairs, why));
  for (std::size_t i = 0; i < bo_local.size(); ++i) {
    if (!std::isfinite(bo_local[i]))
      throw std::invalid_argument(
          fmt::format("{}: Bo_loc[{}] = {} is not finite", who, i, bo_local[i]));
    if (!std::isfinite(phi[i]))
      throw std::invalid_argument(fmt::format("{}: φ[{}] = {} is not finite", who, i, phi[i]));
  }
}

void check_slope(const char* who, double slope) {
  if (!(slope < 0))
    throw std::invalid_argument(fmt::format(
        "{}: slope dφ/dBo_loc = {:.6g} >= 0: φ does not decrease with Bo_loc, so there is no "
        "critical Bond number",
        who, slope));
}

// The two-sided 95 % Student t quantile.
double t95(double dof) { return gsl_cdf_tdist_Pinv(0.975, dof); }

// |ΔA/A0| in combined standard errors; 0 when equal, infinite when unequal with no error,
// NaN when an error is unknown.
double in_sigmas(const StationaryValue& a, const StationaryValue& b) {
  const double d = std::abs(a.mean - b.mean);
  const double s = std::hypot(a.se, b.se);
  if (!std::isfinite(s)) return nan;
  if (s == 0) return d == 0 ? 0 : std::numeric_limits<double>::infinity();
  return d / s;
}

}  // namespace

std::vector<ValueCluster> cluster_values(const std::vector<double>& values,
                                         std::vector<std::size_t> members, double rel_tol) {
  std::stable_sort(members.begin(), members.end(),
                   [&](std::size_t a, std::size_t b) { return values[a] < values[b]; });
  std::vector<ValueCluster> out;
  for (std::size_t i : members) {
    if (!out.empty()) {
      const double first = values[out.back().members.front()];
      if (std::abs(values[i] - first) <= rel_tol * std::abs(first)) {
        out.back().members.push_back(i);
        continue;
      }
    }
    out.push_back({0, {i}});
  }
  for (ValueCluster& c : out) {
    std::vector<double> v;
    for (std::size_t i : c.members) v.push_back(values[i]);
    c.mean = gsl_stats_mean(v.data(), 1, v.size());
  }
  return out;
}

std::vector<ValueCluster> cluster_values(const std::vector<double>& values, double rel_tol) {
  std::vector<std::size_t> all(values.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  return cluster_values(values, std::move(all), rel_tol);
}

std::vector<ValueCluster> equal_bo_groups(const std::vector<double>& bond,
                                          const std::vector<double>& gamma,
                                          const std::vector<double>& rho_p, double rel_tol) {
  std::vector<ValueCluster> out;
  for (ValueCluster& c : cluster_values(bond, rel_tol)) {
    std::set<std::pair<double, double>> params;
    for (std::size_t i : c.members) params.insert({gamma[i], rho_p[i]});
    if (params.size() >= 2) out.push_back(std::move(c));
  }
  return out;
}

CollapseInputs collapse_inputs(const std::vector<CollapseSource>& sources) {
  std::map<std::size_t, int> sizes;
  for (const CollapseSource& s : sources)
    if (!s.phi.empty()) ++sizes[s.phi.size()];
  std::size_t grid = 0;
  int best = 0;
  for (const auto& [n, c] : sizes)
    if (c > best) grid = n, best = c;
  CollapseInputs out;
  for (const CollapseSource& s : sources) {
    if (s.t.empty()) continue;
    try {
      const StationaryValue a =
          stationary_value(std::vector<double>(s.t.begin(), s.t.end()),
                           std::vector<double>(s.a_over_a0.begin(), s.a_over_a0.end()),
                           0.75 * s.t.back());
      out.runs.push_back({s.id, s.bond, s.gamma, s.rho_p, s.v_shear, a,
                          s.phi.size() == grid ? std::vector<double>(s.phi.begin(), s.phi.end())
                                               : std::vector<double>(grid, nan)});
    } catch (const std::invalid_argument& e) {
      out.left_out.push_back(fmt::format("run {}: {}", s.id, e.what()));
    }
  }
  return out;
}

BondFit fit_bond_free(const std::vector<double>& bo_local, const std::vector<double>& phi) {
  constexpr const char* who = "fit_bond_free";
  check_pairs(who, bo_local, phi, 3,
              "for a fit with φ0 free (2 parameters and 1 degree of freedom)");
  const std::size_t n = bo_local.size();
  if (std::all_of(bo_local.begin(), bo_local.end(), [&](double b) { return b == bo_local[0]; }))
    throw std::invalid_argument(fmt::format(
        "{}: all {} Bo_loc values equal {}: no spread in Bo_loc, so no slope can be fitted", who, n,
        bo_local[0]));

  double a = 0, b = 0, cov00 = 0, cov01 = 0, cov11 = 0, sumsq = 0;
  // GSL scales the covariance by the residual variance sumsq / (n - 2).
  gsl_fit_linear(bo_local.data(), 1, phi.data(), 1, n, &a, &b, &cov00, &cov01, &cov11, &sumsq);
  check_slope(who, b);
  if (!(a > 0))
    throw std::invalid_argument(fmt::format(
        "{}: intercept φ0 = {:.6g} <= 0: the critical Bond number -φ0/slope would not be positive",
        who, a));

  BondFit f;
  f.phi0_fixed = false;
  f.n = n;
  const double t = t95(static_cast<double>(n - 2));
  f.phi0 = a;
  f.phi0_se = std::sqrt(cov00);
  f.phi0_lo = a - t * f.phi0_se;
  f.phi0_hi = a + t * f.phi0_se;
  f.slope = b;
  f.slope_se = std::sqrt(cov11);
  // Bo_c = -a/b; delta method with the gradient (-1/b, a/b²).
  f.bo_c = -a / b;
  const double ga = -1 / b, gb = a / (b * b);
  f.bo_c_se = std::sqrt(std::max(0.0, ga * ga * cov00 + 2 * ga * gb * cov01 + gb * gb * cov11));
  f.bo_c_lo = f.bo_c - t * f.bo_c_se;
  f.bo_c_hi = f.bo_c + t * f.bo_c_se;
  f.chi2 = sumsq;
  f.residual_rms = std::sqrt(sumsq / static_cast<double>(n));
  return f;
}

BondFit fit_bond_fixed(const std::vector<double>& bo_local, const std::vector<double>& phi,
                       double phi0) {
  constexpr const char* who = "fit_bond_fixed";
  if (!std::isfinite(phi0) || !(phi0 > 0))
    throw std::invalid_argument(fmt::format("{}: φ0 = {} must be finite and positive", who, phi0));
  check_pairs(who, bo_local, phi, 2,
              "for a fit with φ0 fixed (1 parameter and 1 degree of freedom)");
  const std::size_t n = bo_local.size();
  if (std::all_of(bo_local.begin(), bo_local.end(), [](double b) { return b == 0; }))
    throw std::invalid_argument(fmt::format(
        "{}: all {} Bo_loc values are 0: a line through (0, φ0) has no slope to fit", who, n));

  std::vector<double> dphi(n);
  std::transform(phi.begin(), phi.end(), dphi.begin(), [&](double p) { return p - phi0; });
  double b = 0, cov11 = 0, sumsq = 0;
  // GSL scales the variance by the residual variance sumsq / (n - 1).
  gsl_fit_mul(bo_local.data(), 1, dphi.data(), 1, n, &b, &cov11, &sumsq);
  check_slope(who, b);

  BondFit f;
  f.phi0_fixed = true;
  f.n = n;
  const double t = t95(static_cast<double>(n - 1));
  f.phi0 = f.phi0_lo = f.phi0_hi = phi0;
  f.phi0_se = 0;
  f.slope = b;
  f.slope_se = std::sqrt(cov11);
  f.bo_c = -phi0 / b;
  f.bo_c_se = phi0 / (b * b) * f.slope_se;  // delta method, d(-φ0/b)/db = φ0/b²
  f.bo_c_lo = f.bo_c - t * f.bo_c_se;
  f.bo_c_hi = f.bo_c + t * f.bo_c_se;
  f.chi2 = sumsq;
  f.residual_rms = std::sqrt(sumsq / static_cast<double>(n));
  return f;
}

StationaryValue stationary_value(const std::vector<double>& t, const std::vector<double>& x,
                                 double t_from, std::size_t blocks) {
  constexpr const char* who = "stationary_value";
  if (t.size() != x.size())
    throw std::invalid_argument(
        fmt::format("{}: {} times but {} samples", who, t.size(), x.size()));
  if (std::isnan(t_from)) throw std::invalid_argument(fmt::format("{}: t_from is NaN", who));
  if (blocks == 0) throw std::invalid_argument(fmt::format("{}: 0 blocks", who));
  std::vector<double> sel;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i]))
      throw std::invalid_argument(fmt::format("{}: t[{}] = {} is not finite", who, i, t[i]));
    if (i > 0 && t[i] < t[i - 1])
      throw std::invalid_argument(
          fmt::format("{}: t decreases at sample {} ({} after {}): blocks need time order", who, i,
                      t[i], t[i - 1]));
    if (t[i] < t_from) continue;
    if (!std::isfinite(x[i]))
      throw std::invalid_argument(
          fmt::format("{}: x[{}] = {} at t = {} is not finite", who, i, x[i], t[i]));
    sel.push_back(x[i]);
  }
  if (sel.empty())
    throw std::invalid_argument(
        fmt::format("{}: no sample has t >= t_from = {} (the series {})", who, t_from,
                    t.empty() ? std::string("is empty") : fmt::format("ends at t = {}", t.back())));

  StationaryValue s;
  s.t_from = t_from;
  s.samples = sel.size();
  s.blocks = std::min(blocks, sel.size());
  s.mean = gsl_stats_mean(sel.data(), 1, sel.size());
  if (s.blocks < 2) {
    s.se = nan;  // one block mean has no spread to estimate an error from
    return s;
  }
  // Block k holds samples [k n / B, (k+1) n / B): sizes differ by at most one, all are used.
  std::vector<double> means(s.blocks);
  for (std::size_t k = 0; k < s.blocks; ++k) {
    const std::size_t lo = k * s.samples / s.blocks, hi = (k + 1) * s.samples / s.blocks;
    means[k] = gsl_stats_mean(sel.data() + lo, 1, hi - lo);
  }
  s.se = gsl_stats_sd(means.data(), 1, means.size()) / std::sqrt(static_cast<double>(s.blocks));
  return s;
}

double field_rms_difference(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size())
    throw std::invalid_argument(
        fmt::format("field_rms_difference: fields of {} and {} cells are not on the same grid",
                    a.size(), b.size()));
  std::vector<double> d;
  d.reserve(a.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::isfinite(a[i]) && std::isfinite(b[i])) d.push_back(a[i] - b[i]);
  if (d.empty()) return nan;
  return std::sqrt(gsl_stats_tss_m(d.data(), 1, d.size(), 0.0) / static_cast<double>(d.size()));
}

std::vector<CollapseVerdict> collapse_check(const std::vector<CollapseRun>& runs, double fraction,
                                            double rel_tol, double abs_a, double abs_phi) {
  constexpr const char* who = "collapse_check";
  if (!(fraction > 0) || !std::isfinite(fraction))
    throw std::invalid_argument(fmt::format("{}: fraction = {} must be positive", who, fraction));
  if (!(rel_tol >= 0) || !std::isfinite(rel_tol))
    throw std::invalid_argument(fmt::format("{}: rel_tol = {} must be >= 0", who, rel_tol));
  if (!(abs_a >= 0) || !(abs_phi >= 0) || !std::isfinite(abs_a) || !std::isfinite(abs_phi))
    throw std::invalid_argument(
        fmt::format("{}: abs_a = {} and abs_phi = {} must be >= 0", who, abs_a, abs_phi));
  for (const CollapseRun& r : runs)
    if (!std::isfinite(r.bond) || !std::isfinite(r.v_shear))
      throw std::invalid_argument(
          fmt::format("{}: run {} has Bo = {} and V = {}", who, r.id, r.bond, r.v_shear));

  std::vector<double> speeds, bonds;
  for (const CollapseRun& r : runs) speeds.push_back(r.v_shear), bonds.push_back(r.bond);
  std::vector<CollapseVerdict> out;
  for (const ValueCluster& at_v : cluster_values(speeds, rel_tol)) {
    const std::vector<ValueCluster> by_bo = cluster_values(bonds, at_v.members, rel_tol);
    std::vector<double> bo(by_bo.size());
    for (std::size_t g = 0; g < by_bo.size(); ++g) bo[g] = by_bo[g].mean;

    for (std::size_t g = 0; g < by_bo.size(); ++g) {
      const auto& members = by_bo[g].members;
      if (members.size() < 2) continue;  // nothing to compare: no verdict
      CollapseVerdict v;
      v.bond = bo[g];
      v.v_shear = at_v.mean;
      for (std::size_t i : members) v.ids.push_back(runs[i].id);

      // Within the group: the largest pairwise differences. NaN A/A0 propagates (and fails);
      // pairs of fields with no common finite cell are left out.
      v.phi_rms_diff = nan;
      for (std::size_t p = 0; p < members.size(); ++p)
        for (std::size_t q = p + 1; q < members.size(); ++q) {
          const CollapseRun& r = runs[members[p]];
          const CollapseRun& s = runs[members[q]];
          const double da = std::abs(r.a_over_a0.mean - s.a_over_a0.mean);
          v.max_a_diff =
              (std::isnan(da) || std::isnan(v.max_a_diff)) ? nan : std::max(v.max_a_diff, da);
          const double sig = in_sigmas(r.a_over_a0, s.a_over_a0);
          v.max_a_sigma =
              (std::isnan(sig) || std::isnan(v.max_a_sigma)) ? nan : std::max(v.max_a_sigma, sig);
          const double dphi = field_rms_difference(r.phi, s.phi);
          if (!std::isnan(dphi))
            v.phi_rms_diff = std::isnan(v.phi_rms_diff) ? dphi : std::max(v.phi_rms_diff, dphi);
        }

      // The nearest other Bo at this V (the lower one on a tie) and the smallest difference
      // between a member and one of its runs: the conservative (smallest) spread.
      std::size_t nb = by_bo.size();
      for (std::size_t h = 0; h < by_bo.size(); ++h)
        if (h != g && (nb == by_bo.size() || std::abs(bo[h] - bo[g]) < std::abs(bo[nb] - bo[g])))
          nb = h;
      v.neighbour_bond = v.neighbour_a_diff = v.neighbour_phi_rms = nan;
      if (nb != by_bo.size()) {
        v.neighbour_bond = bo[nb];
        for (std::size_t i : members)
          for (std::size_t j : by_bo[nb].members) {
            const double da = std::abs(runs[i].a_over_a0.mean - runs[j].a_over_a0.mean);
            if (!std::isnan(da))
              v.neighbour_a_diff =
                  std::isnan(v.neighbour_a_diff) ? da : std::min(v.neighbour_a_diff, da);
            const double dphi = field_rms_difference(runs[i].phi, runs[j].phi);
            if (!std::isnan(dphi))
              v.neighbour_phi_rms =
                  std::isnan(v.neighbour_phi_rms) ? dphi : std::min(v.neighbour_phi_rms, dphi);
          }
      }

      const bool rel_a = !std::isnan(v.neighbour_a_diff);
      const bool rel_phi = !std::isnan(v.neighbour_phi_rms);
      v.threshold_a = rel_a ? fraction * v.neighbour_a_diff : abs_a;
      v.threshold_phi = rel_phi ? fraction * v.neighbour_phi_rms : abs_phi;
      v.a_pass = v.max_a_diff < v.threshold_a || v.max_a_sigma <= 3;
      v.phi_compared = !std::isnan(v.phi_rms_diff);
      v.phi_pass = !v.phi_compared || v.phi_rms_diff < v.threshold_phi;
      v.pass = v.a_pass && v.phi_pass;

      std::string ids;
      for (const std::string& id : v.ids) ids += (ids.empty() ? "" : ", ") + id;
      auto source = [&](bool rel, double spread) {
        return rel ? fmt::format("{:.4g} × {:.4g} to Bo {:.4g}", fraction, spread, v.neighbour_bond)
                   : std::string(nb == by_bo.size() ? "absolute, no other Bo at this V"
                                                    : "absolute, the other Bo has no value");
      };
      const std::string a_text =
          fmt::format("A/A0 diff {:.4g} {} {:.4g} ({}), {:.3g} combined se {} 3", v.max_a_diff,
                      v.max_a_diff < v.threshold_a ? "<" : ">=", v.threshold_a,
                      source(rel_a, v.neighbour_a_diff), v.max_a_sigma,
                      v.max_a_sigma <= 3 ? "<=" : "> (or unknown)");
      const std::string phi_text =
          v.phi_compared ? fmt::format("φ RMS diff {:.4g} {} {:.4g} ({})", v.phi_rms_diff,
                                       v.phi_pass ? "<" : ">=", v.threshold_phi,
                                       source(rel_phi, v.neighbour_phi_rms))
                         : std::string("φ not compared (no common finite cells)");
      v.explanation =
          fmt::format("Bo {:.4g}, V {:.4g}, {} runs ({}): {}; {}: {}", v.bond, v.v_shear,
                      v.ids.size(), ids, a_text, phi_text, v.pass ? "pass" : "fail");
      out.push_back(std::move(v));
    }
  }
  return out;
}

}  // namespace wetdem
