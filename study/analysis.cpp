#include "study/analysis.hpp"

#include <fmt/format.h>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_fit.h>
#include <gsl/gsl_rng.h>
#include <gsl/gsl_statistics_double.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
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

constexpr double inf = std::numeric_limits<double>::infinity();

// A sample of run values: its size, mean and variance (NaN below 2 values) and the degrees of
// freedom of that variance.
struct Sample {
  std::size_t n = 0;
  double mean = nan, var = nan, dof = 0;
};
Sample sample_of(const std::vector<double>& x) {
  Sample s;
  s.n = x.size();
  if (s.n == 0) return s;
  s.mean = gsl_stats_mean(x.data(), 1, x.size());
  if (s.n >= 2)
    s.var = gsl_stats_variance_m(x.data(), 1, x.size(), s.mean), s.dof = double(s.n - 1);
  return s;
}

// Welch's two-sided t test of a.mean - b.mean. A side with one value takes `fallback_var` (with
// `fallback_dof`) as its variance. Returns the p value; NaN when a side is empty or no variance is
// known.
double welch_p(Sample a, Sample b, double fallback_var, double fallback_dof) {
  if (a.n == 0 || b.n == 0) return nan;
  for (Sample* s : {&a, &b})
    if (s->n < 2) s->var = fallback_var, s->dof = fallback_dof;
  if (!std::isfinite(a.var) || !std::isfinite(b.var) || !(a.dof > 0) || !(b.dof > 0)) return nan;
  const double ua = a.var / double(a.n), ub = b.var / double(b.n);
  const double se = std::sqrt(ua + ub), d = a.mean - b.mean;
  if (se == 0) return d == 0 ? 1.0 : 0.0;
  const double dof = (ua + ub) * (ua + ub) / (ua * ua / a.dof + ub * ub / b.dof);
  return 2 * gsl_cdf_tdist_Q(std::abs(d) / se, dof);
}

// The q quantile (type 7: linear between order statistics) of sorted values that may end in +∞.
double quantile_sorted(const std::vector<double>& v, double q) {
  const double h = q * double(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  const double u = h - double(lo);
  if (u == 0 || v[lo] == v[hi]) return v[lo];
  if (std::isinf(v[hi])) return inf;
  return v[lo] + u * (v[hi] - v[lo]);
}

std::string p_text(double p) {
  return std::isfinite(p) ? fmt::format("{:.2g}", p) : std::string("—");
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

// ---- The bootstrap over runs
// ---------------------------------------------------------------------

namespace {

// The sums of a unit's pairs that a least-squares line needs, about a fixed reference (x_ref,
// y_ref) so that large Bo_loc do not cancel: n, Σu, Σv, Σuu, Σuv with u = x - x_ref, v = y - y_ref;
// and the unit's smallest and largest x (a resample with one x value has no slope).
struct LineSums {
  double n = 0, u = 0, v = 0, uu = 0, uv = 0;
  double x_min = inf, x_max = -inf;
  void add(const LineSums& o) {
    n += o.n, u += o.u, v += o.v, uu += o.uu, uv += o.uv;
    x_min = std::min(x_min, o.x_min), x_max = std::max(x_max, o.x_max);
  }
};

// The runs' pairs pooled, the runs that have any, and the units of the resampling.
struct Pooled {
  std::vector<double> bo, phi;
  std::vector<std::size_t> with;  // runs with pairs
  std::size_t points = 0;
  std::vector<std::vector<std::size_t>> units;  // indices into `with`
};
Pooled pool_runs(const char* who, const std::vector<FitRun>& runs, const BootstrapOptions& o) {
  if (o.resamples == 0) throw std::invalid_argument(fmt::format("{}: 0 resamples", who));
  if (!(o.level > 0 && o.level < 1))
    throw std::invalid_argument(fmt::format("{}: level = {} must lie in (0, 1)", who, o.level));
  Pooled p;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const FitRun& r = runs[i];
    if (r.bo_local.size() != r.phi.size())
      throw std::invalid_argument(fmt::format("{}: run {} has {} Bo_loc values but {} φ values",
                                              who, r.id, r.bo_local.size(), r.phi.size()));
    if (r.bo_local.empty()) continue;
    p.with.push_back(i);
    p.bo.insert(p.bo.end(), r.bo_local.begin(), r.bo_local.end());
    p.phi.insert(p.phi.end(), r.phi.begin(), r.phi.end());
  }
  // The units: each run, or each point with all its replicas (a run without a point is its own).
  std::vector<std::string> keys;
  for (std::size_t i : p.with)
    keys.push_back(runs[i].point.empty() ? "run " + runs[i].id : runs[i].point);
  const std::vector<std::vector<std::size_t>> by_point = group_by_key(keys);
  p.points = by_point.size();
  if (o.unit == ResampleUnit::point) {
    p.units = by_point;
  } else {
    for (std::size_t k = 0; k < p.with.size(); ++k) p.units.push_back({k});
  }
  return p;
}

// Why there is no interval with fewer than min_units units ("" when there are enough).
std::string too_few_units(const Pooled& p, const BootstrapOptions& o) {
  if (p.units.size() >= o.min_units) return {};
  return fmt::format(
      "{} independent {} with band cells, at least {} are needed for a bootstrap interval",
      p.units.size(), o.unit == ResampleUnit::point ? "points" : "runs", o.min_units);
}

// The tail probability of each end: (1 - level)/2, or with the expansion (Hesterberg 2015)
// Φ(-sqrt(n/(n - p)) t(1 - (1 - level)/2, n - p)), n units and p fitted parameters.
double bootstrap_tail(const BootstrapOptions& o, std::size_t units, double parameters) {
  const double tail = 0.5 * (1 - o.level);
  if (!o.expanded) return tail;
  const double dof = double(units) - parameters;
  return gsl_cdf_ugaussian_P(-std::sqrt(double(units) / dof) * gsl_cdf_tdist_Qinv(tail, dof));
}

// B resamples of the units with replacement, each a least-squares line through the pooled pairs
// of the units drawn (fixed: through (0, φ0)): its slope and intercept, NaN for a degenerate
// resample (fewer pairs than the fit needs, or one Bo_loc value).
struct Lines {
  std::vector<double> slope, intercept;
  std::size_t degenerate = 0;
};
Lines resample_lines(const std::vector<FitRun>& runs, const Pooled& p, bool fixed, double phi0,
                     const BootstrapOptions& o) {
  // Each unit's sums, about the pooled means (fixed φ0: v = φ - φ0 and no x shift, the line
  // passes through the origin of (x, v)).
  const double x_ref = fixed ? 0.0 : gsl_stats_mean(p.bo.data(), 1, p.bo.size());
  const double y_ref = fixed ? phi0 : gsl_stats_mean(p.phi.data(), 1, p.phi.size());
  std::vector<LineSums> sums(p.units.size());
  for (std::size_t u = 0; u < p.units.size(); ++u)
    for (std::size_t k : p.units[u]) {
      const FitRun& r = runs[p.with[k]];
      for (std::size_t i = 0; i < r.bo_local.size(); ++i) {
        const double x = r.bo_local[i] - x_ref, y = r.phi[i] - y_ref;
        LineSums& s = sums[u];
        s.n += 1, s.u += x, s.v += y, s.uu += x * x, s.uv += x * y;
        s.x_min = std::min(s.x_min, r.bo_local[i]), s.x_max = std::max(s.x_max, r.bo_local[i]);
      }
    }

  using Rng = std::unique_ptr<gsl_rng, decltype(&gsl_rng_free)>;
  Rng rng(gsl_rng_alloc(gsl_rng_mt19937), &gsl_rng_free);
  gsl_rng_set(rng.get(), static_cast<unsigned long>(o.seed));
  Lines out;
  out.slope.reserve(o.resamples);
  out.intercept.reserve(o.resamples);
  const std::size_t min_pairs = fixed ? 2 : 3;
  for (std::size_t b = 0; b < o.resamples; ++b) {
    LineSums s;
    for (std::size_t k = 0; k < p.units.size(); ++k)
      s.add(sums[gsl_rng_uniform_int(rng.get(), static_cast<unsigned long>(p.units.size()))]);
    const bool no_slope = fixed ? (s.x_min == 0 && s.x_max == 0) : s.x_min == s.x_max;
    if (s.n < double(min_pairs) || no_slope) {
      ++out.degenerate;
      out.slope.push_back(nan);
      out.intercept.push_back(nan);
      continue;
    }
    if (fixed) {
      out.slope.push_back(s.uv / s.uu);
      out.intercept.push_back(phi0);
    } else {
      const double slope = (s.n * s.uv - s.u * s.v) / (s.n * s.uu - s.u * s.u);
      out.slope.push_back(slope);
      out.intercept.push_back(y_ref + (s.v - slope * s.u) / s.n - slope * x_ref);
    }
  }
  return out;
}

// The finite-or-infinite values of v (NaN left out), sorted.
std::vector<double> sorted_values(const std::vector<double>& v) {
  std::vector<double> out;
  for (double x : v)
    if (!std::isnan(x)) out.push_back(x);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

BondBootstrap fit_bond_bootstrap(const std::vector<FitRun>& runs, bool fixed, double phi0,
                                 const BootstrapOptions& o) {
  const Pooled p = pool_runs("fit_bond_bootstrap", runs, o);
  BondBootstrap out;
  out.level = o.level;
  out.tail = 0.5 * (1 - o.level);
  out.fit = fixed ? fit_bond_fixed(p.bo, p.phi, phi0) : fit_bond_free(p.bo, p.phi);  // throws
  out.runs = p.with.size();
  out.bo_c_lo = out.bo_c_hi = nan;
  out.phi0_lo = out.phi0_hi = fixed ? phi0 : nan;
  out.points = p.points;
  out.units = p.units.size();
  out.why = too_few_units(p, o);
  if (!out.why.empty()) return out;

  const Lines lines = resample_lines(runs, p, fixed, phi0, o);
  out.resamples = lines.slope.size();
  out.degenerate = lines.degenerate;
  out.bo_c_samples.reserve(out.resamples);
  std::vector<double> phi0s;
  for (std::size_t b = 0; b < lines.slope.size(); ++b) {
    const double slope = lines.slope[b], intercept = lines.intercept[b];
    if (std::isnan(slope)) {
      out.bo_c_samples.push_back(nan);
      continue;
    }
    if (!fixed) phi0s.push_back(intercept);
    if (!(slope < 0)) {
      ++out.no_critical;
      out.bo_c_samples.push_back(inf);  // φ does not fall with Bo_loc here: no critical Bo
    } else {
      out.bo_c_samples.push_back(-intercept / slope);
    }
  }
  const double tail = bootstrap_tail(o, out.units, fixed ? 1.0 : 2.0);
  out.tail = tail;
  if (double(out.degenerate) > tail * double(out.resamples)) {
    out.why = fmt::format("{} of {} resamples had no slope to fit (too few cells or one Bo_loc)",
                          out.degenerate, out.resamples);
    return out;
  }
  const std::vector<double> bo_c = sorted_values(out.bo_c_samples);
  out.bo_c_lo = quantile_sorted(bo_c, tail);
  out.bo_c_hi = quantile_sorted(bo_c, 1 - tail);
  if (!fixed) {
    std::sort(phi0s.begin(), phi0s.end());
    out.phi0_lo = quantile_sorted(phi0s, tail);
    out.phi0_hi = quantile_sorted(phi0s, 1 - tail);
  }
  out.has_interval = true;
  return out;
}

SlopeBootstrap fit_slope_bootstrap(const std::vector<FitRun>& runs, const BootstrapOptions& o) {
  constexpr const char* who = "fit_slope_bootstrap";
  const Pooled p = pool_runs(who, runs, o);
  SlopeBootstrap out;
  out.level = o.level;
  out.runs = p.with.size();
  out.points = p.points;
  out.units = p.units.size();
  out.n = p.bo.size();
  out.slope_lo = out.slope_hi = nan;
  check_pairs(who, p.bo, p.phi, 3, "for a line (2 parameters and 1 degree of freedom)");
  if (std::all_of(p.bo.begin(), p.bo.end(), [&](double b) { return b == p.bo[0]; }))
    throw std::invalid_argument(fmt::format(
        "{}: all {} Bo_loc values equal {}: no spread in Bo_loc, so no slope can be fitted", who,
        p.bo.size(), p.bo[0]));
  double cov00 = 0, cov01 = 0, cov11 = 0, sumsq = 0;
  gsl_fit_linear(p.bo.data(), 1, p.phi.data(), 1, p.bo.size(), &out.intercept, &out.slope, &cov00,
                 &cov01, &cov11, &sumsq);
  out.residual_rms = std::sqrt(sumsq / static_cast<double>(p.bo.size()));
  out.why = too_few_units(p, o);
  out.tail = 0.5 * (1 - o.level);
  if (!out.why.empty()) return out;
  const Lines lines = resample_lines(runs, p, false, 0.0, o);
  out.resamples = lines.slope.size();
  out.degenerate = lines.degenerate;
  out.tail = bootstrap_tail(o, out.units, 2.0);
  if (double(out.degenerate) > out.tail * double(out.resamples)) {
    out.why = fmt::format("{} of {} resamples had no slope to fit (too few cells or one Bo_loc)",
                          out.degenerate, out.resamples);
    return out;
  }
  const std::vector<double> slopes = sorted_values(lines.slope);
  out.slope_lo = quantile_sorted(slopes, out.tail);
  out.slope_hi = quantile_sorted(slopes, 1 - out.tail);
  out.has_interval = true;
  return out;
}

// ---- Replicas
// ------------------------------------------------------------------------------------

std::string replica_point_key(const std::string& canonical) {
  std::string out;
  std::size_t at = 0;
  while (at < canonical.size()) {
    std::size_t end = canonical.find('\n', at);
    if (end == std::string::npos) end = canonical.size();
    const std::string_view line(canonical.data() + at, end - at);
    if (!line.starts_with("simulation.seed =") && !line.starts_with("cell.seed =")) {
      out.append(line);
      out += '\n';
    }
    at = end + 1;
  }
  return out;
}

std::vector<std::vector<std::size_t>> group_by_key(const std::vector<std::string>& keys) {
  std::vector<std::vector<std::size_t>> out;
  std::map<std::string, std::size_t> at;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const auto [it, fresh] = at.emplace(keys[i], out.size());
    if (fresh) out.emplace_back();
    out[it->second].push_back(i);
  }
  return out;
}

ReplicaMean replica_mean(const std::vector<double>& values, double level) {
  if (!(level > 0 && level < 1))
    throw std::invalid_argument(fmt::format("replica_mean: level = {} must lie in (0, 1)", level));
  std::vector<double> x;
  for (double v : values)
    if (std::isfinite(v)) x.push_back(v);
  ReplicaMean m;
  m.n = x.size();
  m.mean = m.sd = m.se = m.lo = m.hi = nan;
  if (m.n == 0) return m;
  m.mean = gsl_stats_mean(x.data(), 1, x.size());
  if (m.n < 2) return m;
  m.sd = gsl_stats_sd_m(x.data(), 1, x.size(), m.mean);
  m.se = m.sd / std::sqrt(double(m.n));
  const double t = gsl_cdf_tdist_Pinv(1 - 0.5 * (1 - level), double(m.n - 1));
  m.lo = m.mean - t * m.se;
  m.hi = m.mean + t * m.se;
  return m;
}

// ---- Stationarity
// --------------------------------------------------------------------------------

Stationarity judge_stationarity(std::optional<double> stopped, std::span<const double> t,
                                std::span<const double> a) {
  Stationarity s;
  if (stopped) {
    s.stationary = *stopped != 0;
    s.why = s.stationary ? "stationary: stop_when_stationary ended it on a plateau"
                         : "not stationary: stop_when_stationary found no plateau (it ran its "
                           "full duration)";
    return s;
  }
  if (t.empty() || t.size() != a.size()) {
    s.why = "not stationary: no series to judge";
    return s;
  }
  const double t_from = 0.75 * t.back();
  std::vector<double> ts, as;
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] >= t_from) ts.push_back(t[i]), as.push_back(a[i]);
  if (ts.size() < kMinStationarySamples) {
    s.why = fmt::format(
        "not stationary: {} samples in the last quarter (t ≥ {:.4g} s), at least {} are needed to "
        "judge the drift, and no stop_when_stationary monitor",
        ts.size(), t_from, kMinStationarySamples);
    return s;
  }
  if (!std::all_of(as.begin(), as.end(), [](double v) { return std::isfinite(v); })) {
    s.why = "not stationary: a non-finite A/A0 in the last quarter";
    return s;
  }
  constexpr std::size_t blocks = 5;
  std::vector<double> bt(blocks), ba(blocks);
  for (std::size_t k = 0; k < blocks; ++k) {
    const std::size_t lo = k * ts.size() / blocks, hi = (k + 1) * ts.size() / blocks;
    bt[k] = gsl_stats_mean(ts.data() + lo, 1, hi - lo);
    ba[k] = gsl_stats_mean(as.data() + lo, 1, hi - lo);
  }
  double c0, c1, cov00, cov01, cov11, sumsq;
  gsl_fit_linear(bt.data(), 1, ba.data(), 1, blocks, &c0, &c1, &cov00, &cov01, &cov11, &sumsq);
  const double se = std::sqrt(cov11), span = ts.back() - ts.front(), t3 = t95(blocks - 2.0);
  const bool drifts = se > 0 ? std::abs(c1) > t3 * se : c1 != 0;
  s.stationary = !drifts;
  s.why = fmt::format(
      "{}: A/A0 drifts by {:+.3g} ± {:.2g} over the last quarter ({} samples; {} t(0.975, 3) = "
      "{:.3g} standard errors; no stop_when_stationary monitor)",
      drifts ? "not stationary" : "stationary", c1 * span, se * span, ts.size(),
      drifts ? "beyond" : "within", t3);
  return s;
}

// ---- The collapse check
// --------------------------------------------------------------------------

std::string collapse_answer_name(CollapseAnswer a) {
  switch (a) {
    case CollapseAnswer::collapse:
      return "collapse";
    case CollapseAnswer::no_collapse:
      return "no collapse";
    case CollapseAnswer::inconclusive:
      return "inconclusive";
  }
  return "inconclusive";
}

std::vector<CollapseVerdict> collapse_check(const std::vector<CollapseRun>& runs,
                                            const CollapseOptions& o) {
  constexpr const char* who = "collapse_check";
  if (!(o.alpha > 0 && o.alpha < 1))
    throw std::invalid_argument(fmt::format("{}: alpha = {} must lie in (0, 1)", who, o.alpha));
  if (!(o.rel_tol >= 0) || !std::isfinite(o.rel_tol))
    throw std::invalid_argument(fmt::format("{}: rel_tol = {} must be >= 0", who, o.rel_tol));
  if (o.min_replicas < 2)
    throw std::invalid_argument(
        fmt::format("{}: min_replicas = {}: at least 2 replicas are needed for a replica noise",
                    who, o.min_replicas));
  const std::size_t n_obs = o.observables.size();
  for (const CollapseRun& r : runs) {
    if (!std::isfinite(r.bond) || !std::isfinite(r.v_shear))
      throw std::invalid_argument(
          fmt::format("{}: run {} has Bo = {} and V = {}", who, r.id, r.bond, r.v_shear));
    if (r.values.size() != n_obs)
      throw std::invalid_argument(fmt::format("{}: run {} has {} values for {} observables", who,
                                              r.id, r.values.size(), n_obs));
  }

  std::vector<double> speeds, bonds;
  for (const CollapseRun& r : runs) speeds.push_back(r.v_shear), bonds.push_back(r.bond);
  std::vector<CollapseVerdict> out;
  for (const ValueCluster& at_v : cluster_values(speeds, o.rel_tol)) {
    const std::vector<ValueCluster> by_bo = cluster_values(bonds, at_v.members, o.rel_tol);
    std::size_t dry = by_bo.size();
    for (std::size_t h = 0; h < by_bo.size(); ++h)
      if (bonds[by_bo[h].members.front()] == 0) dry = h;  // measured from 0: only exact zeros

    for (std::size_t g = 0; g < by_bo.size(); ++g) {
      if (g == dry) continue;  // Bo = 0: the same dry material at any ρp, no verdict
      const std::vector<std::size_t>& members = by_bo[g].members;
      std::set<std::pair<double, double>> pairs;
      for (std::size_t i : members) pairs.insert({runs[i].gamma, runs[i].rho_p});
      if (pairs.size() < 2) continue;  // replicas alone (or one material) test nothing

      CollapseVerdict v;
      v.bond = by_bo[g].mean;
      v.v_shear = at_v.mean;
      v.pairs = pairs.size();
      std::vector<std::string> keys;
      for (std::size_t i : members)
        keys.push_back(runs[i].point.empty() ? runs[i].id : runs[i].point);
      std::vector<std::vector<std::size_t>> points = group_by_key(keys);
      for (auto& p : points)
        for (std::size_t& k : p) k = members[k];  // indices into runs
      for (const auto& p : points) {
        const CollapseRun& r = runs[p.front()];
        v.points.push_back(fmt::format("(γ {:.4g}, ρp {:g})", r.gamma, r.rho_p));
        for (std::size_t i : p) v.ids.push_back(runs[i].id);
      }
      // The nearest other Bo > 0 at this V, the lower on a tie.
      std::size_t nb = by_bo.size();
      for (std::size_t h = 0; h < by_bo.size(); ++h)
        if (h != g && h != dry &&
            (nb == by_bo.size() ||
             std::abs(by_bo[h].mean - v.bond) < std::abs(by_bo[nb].mean - v.bond)))
          nb = h;
      v.neighbour_bond = nb == by_bo.size() ? nan : by_bo[nb].mean;
      if (nb != by_bo.size())
        for (std::size_t i : by_bo[nb].members) v.neighbour_ids.push_back(runs[i].id);
      v.has_dry = dry != by_bo.size();
      if (v.has_dry)
        for (std::size_t i : by_bo[dry].members) v.dry_ids.push_back(runs[i].id);

      // Every run whose value enters the check must be stationary.
      std::vector<std::string> unsteady;
      auto check_steady = [&](const std::vector<std::size_t>& idx) {
        for (std::size_t i : idx)
          if (!runs[i].stationary)
            unsteady.push_back(fmt::format("run {}: {}", runs[i].id, runs[i].stationarity));
      };
      check_steady(members);
      if (nb != by_bo.size()) check_steady(by_bo[nb].members);
      if (v.has_dry) check_steady(by_bo[dry].members);

      // Each observable's numbers.
      std::size_t measured = 0;
      for (std::size_t q = 0; q < n_obs; ++q) {
        CollapseObservable c;
        c.name = o.observables[q];
        auto values_of = [&](const std::vector<std::size_t>& idx) {
          std::vector<double> x;
          for (std::size_t i : idx)
            if (std::isfinite(runs[i].values[q])) x.push_back(runs[i].values[q]);
          return x;
        };
        std::vector<double> all;
        double ss_within = 0;
        std::size_t n_total = 0;
        c.measured = true;
        for (const auto& p : points) {
          const std::vector<double> x = values_of(p);
          c.points.push_back(replica_mean(x));
          if (x.empty()) c.measured = false;
          if (x.size() >= 2)
            ss_within += c.points.back().sd * c.points.back().sd * double(x.size() - 1);
          n_total += x.size();
          all.insert(all.end(), x.begin(), x.end());
        }
        const std::size_t m = points.size();
        c.within_dof = n_total > m ? double(n_total - m) : 0.0;
        c.within_sd = c.within_dof > 0 ? std::sqrt(ss_within / c.within_dof) : nan;
        c.within_f = c.within_p = nan;
        const Sample group = sample_of(all);
        c.group_mean = group.mean;
        c.group_n = group.n;
        if (c.measured && c.within_dof > 0) {
          double ss_between = 0;
          for (const ReplicaMean& pm : c.points)
            ss_between += double(pm.n) * (pm.mean - group.mean) * (pm.mean - group.mean);
          const double between = ss_between / double(m - 1);
          const double within = ss_within / c.within_dof;
          if (within > 0) {
            c.within_f = between / within;
            c.within_p = gsl_cdf_fdist_Q(c.within_f, double(m - 1), c.within_dof);
          } else {
            c.within_f = between > 0 ? inf : 0.0;
            c.within_p = between > 0 ? 0.0 : 1.0;
          }
        }
        const double fallback = c.within_sd * c.within_sd;
        c.neighbour_mean = c.neighbour_diff = c.neighbour_p = nan;
        if (nb != by_bo.size()) {
          const Sample s = sample_of(values_of(by_bo[nb].members));
          c.neighbour_n = s.n;
          c.neighbour_mean = s.mean;
          c.neighbour_diff = group.mean - s.mean;
          c.neighbour_p = welch_p(group, s, fallback, c.within_dof);
        }
        c.dry_mean = c.dry_diff = c.dry_p = nan;
        if (v.has_dry) {
          const Sample s = sample_of(values_of(by_bo[dry].members));
          c.dry_n = s.n;
          c.dry_mean = s.mean;
          c.dry_diff = group.mean - s.mean;
          c.dry_p = welch_p(group, s, fallback, c.within_dof);
        }
        measured += c.measured;
        v.observables.push_back(std::move(c));
      }
      const double alpha_k = o.alpha / double(std::max<std::size_t>(1, measured));
      for (CollapseObservable& c : v.observables) {
        c.differs_within = c.measured && c.within_p < alpha_k;
        c.differs_neighbour = c.measured && c.neighbour_p < alpha_k;
        c.differs_dry = c.measured && c.dry_p < alpha_k;
      }

      // The answer, in the documented order.
      const std::string nb_text = nb == by_bo.size() ? std::string("no other Bo")
                                                     : fmt::format("Bo {:.4g}", v.neighbour_bond);
      std::string few;
      for (const CollapseObservable& c : v.observables) {
        if (!c.measured) continue;
        for (std::size_t p = 0; p < c.points.size() && few.empty(); ++p)
          if (c.points[p].n < o.min_replicas)
            few =
                fmt::format("point {} has {} run{} with a value of {}, {} are needed", v.points[p],
                            c.points[p].n, c.points[p].n == 1 ? "" : "s", c.name, o.min_replicas);
      }
      const CollapseObservable* differs = nullptr;
      const CollapseObservable* signal = nullptr;
      for (const CollapseObservable& c : v.observables) {
        if (c.differs_within && !differs) differs = &c;
        if (c.differs_neighbour && c.differs_dry && !signal) signal = &c;
      }
      if (!unsteady.empty()) {
        v.reason = fmt::format(
            "not stationary: {}{}", unsteady.front(),
            unsteady.size() > 1 ? fmt::format(" (and {} more runs)", unsteady.size() - 1) : "");
      } else if (measured == 0) {
        v.reason = "no observable is measured for every point of the group";
      } else if (!few.empty()) {
        v.reason = "too few replicas: " + few;
      } else if (differs) {
        v.answer = CollapseAnswer::no_collapse;
        v.reason = fmt::format("the members differ: {} F = {:.3g}, p = {} < {:.3g}", differs->name,
                               differs->within_f, p_text(differs->within_p), alpha_k);
      } else if (nb == by_bo.size()) {
        v.reason =
            "no neighbouring Bo > 0 at this V: nothing shows that the observables can tell Bo "
            "apart";
      } else if (!v.has_dry) {
        v.reason = "no Bo = 0 run at this V to show that the group differs from the dry bed";
      } else if (signal) {
        v.answer = CollapseAnswer::collapse;
        std::string agree;
        for (const CollapseObservable& c : v.observables)
          if (c.measured)
            agree +=
                fmt::format("{}{} p = {}", agree.empty() ? "" : ", ", c.name, p_text(c.within_p));
        v.reason = fmt::format(
            "the members agree ({}, each ≥ {:.3g}) and {} differs from {} (p = {}) and from Bo = 0 "
            "(p = {})",
            agree, alpha_k, signal->name, nb_text, p_text(signal->neighbour_p),
            p_text(signal->dry_p));
      } else {
        std::string ps;
        for (const CollapseObservable& c : v.observables)
          if (c.measured)
            ps += fmt::format("{}{}: p = {} against {}, {} against Bo = 0", ps.empty() ? "" : "; ",
                              c.name, p_text(c.neighbour_p), nb_text, p_text(c.dry_p));
        v.reason = fmt::format(
            "no significant signal: no observable differs from both {} and Bo = 0 at p < {:.3g} "
            "({})",
            nb_text, alpha_k, ps);
      }

      std::string numbers;
      for (const CollapseObservable& c : v.observables) {
        std::string pts;
        for (const ReplicaMean& pm : c.points)
          pts += fmt::format("{}{}", pts.empty() ? "" : ", ",
                             pm.has_interval() ? fmt::format("{:.4g} [{:.4g}, {:.4g}] (n {})",
                                                             pm.mean, pm.lo, pm.hi, pm.n)
                             : pm.n == 1       ? fmt::format("{:.4g} (n 1, no interval)", pm.mean)
                                               : std::string("none"));
        numbers += fmt::format(
            "; {}: points {}; within F = {:.3g} (p = {}); vs {}: Δ = {:+.3g} (p = {}); vs Bo 0: "
            "Δ = {:+.3g} (p = {})",
            c.name, pts, c.within_f, p_text(c.within_p), nb_text, c.neighbour_diff,
            p_text(c.neighbour_p), c.dry_diff, p_text(c.dry_p));
      }
      v.explanation = fmt::format("Bo {:.4g}, V {:.4g}, {} points, {} runs{}: {} ({})", v.bond,
                                  v.v_shear, v.points.size(), v.ids.size(), numbers,
                                  collapse_answer_name(v.answer), v.reason);
      out.push_back(std::move(v));
    }
  }
  return out;
}

CollapseInputs collapse_inputs(const std::vector<CollapseSource>& sources) {
  CollapseInputs out;
  for (const CollapseSource& s : sources) {
    if (s.t.empty()) continue;
    try {
      const StationaryValue a = stationary_value(
          std::vector<double>(s.t.begin(), s.t.end()),
          std::vector<double>(s.a_over_a0.begin(), s.a_over_a0.end()), 0.75 * s.t.back());
      const Stationarity st = judge_stationarity(s.stationary_stop, s.t, s.a_over_a0);
      CollapseRun r;
      r.id = s.id;
      r.point = s.point;
      r.bond = s.bond, r.gamma = s.gamma, r.rho_p = s.rho_p, r.v_shear = s.v_shear;
      r.stationary = st.stationary;
      r.stationarity = st.why;
      r.values = {a.mean, s.band_phi};
      out.runs.push_back(std::move(r));
    } catch (const std::invalid_argument& e) {
      out.left_out.push_back(fmt::format("run {}: {}", s.id, e.what()));
    }
  }
  return out;
}

}  // namespace wetdem
