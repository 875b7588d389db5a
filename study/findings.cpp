#include "study/findings.hpp"

#include <fmt/format.h>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_fit.h>
#include <gsl/gsl_statistics_double.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <utility>

namespace wetdem {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();
constexpr double inf = std::numeric_limits<double>::infinity();

std::string num(double v, int digits = 4) {
  if (std::isinf(v)) return v > 0 ? "∞" : "−∞";
  return std::isfinite(v) ? fmt::format("{:.{}g}", v, digits) : std::string("—");
}
// "x [lo, hi]", or "x (1 run: no interval)" / "—".
std::string with_interval(double x, double lo, double hi, std::size_t n, int digits = 4) {
  if (!std::isfinite(x)) return "—";
  if (std::isnan(lo) || std::isnan(hi))
    return fmt::format("{} ({})", num(x, digits),
                       n == 1 ? std::string("1 run: no interval") : std::string("no interval"));
  return fmt::format("{} [{}, {}]", num(x, digits), num(lo, digits), num(hi, digits));
}

std::string runs_text(std::size_t n) { return fmt::format("{} run{}", n, n == 1 ? "" : "s"); }
std::string dp_text(const ReplicaMean& h) {
  return h.n ? with_interval(h.mean, h.lo, h.hi, h.n, 3) + " d_p" : std::string("not measured");
}

// The speed's tag in ids (the paper's speed when it stands for one: ids do not move with the
// cluster mean) and in figure stems (the cluster mean, as the report names its figures).
std::string id_of(const char* name, double v, double paper_v) {
  return fmt::format("{}_V{:g}", name, std::isfinite(paper_v) ? paper_v : v);
}
std::string stem(const char* name, double v) {
  return std::isfinite(v) ? fmt::format("{}_V{:g}", name, v) : std::string();
}
std::string speed_text(double v, double paper_v) {
  return fmt::format("V = {:g} m/s", std::isfinite(paper_v) ? paper_v : v);
}

std::vector<const FindingRun*> done_runs(const std::vector<FindingRun>& runs) {
  std::vector<const FindingRun*> out;
  for (const FindingRun& r : runs)
    if (r.done) out.push_back(&r);
  return out;
}

// The done runs at the largest Bo > 0 (exactly, as the report's snapshots choose the most
// cohesive run); empty without a cohesive run.
std::vector<const FindingRun*> most_cohesive(const std::vector<FindingRun>& runs) {
  double bo = 0;
  for (const FindingRun* r : done_runs(runs)) bo = std::max(bo, r->bond);
  std::vector<const FindingRun*> out;
  if (bo > 0)
    for (const FindingRun* r : done_runs(runs))
      if (r->bond == bo) out.push_back(r);
  return out;
}

template <class F>
std::vector<double> values(const std::vector<const FindingRun*>& runs, F f) {
  std::vector<double> out;
  for (const FindingRun* r : runs)
    if (std::isfinite(f(*r))) out.push_back(f(*r));
  return out;
}

double t_quantile(double level, double dof) {
  return gsl_cdf_tdist_Pinv(1 - 0.5 * (1 - level), dof);
}

// A finding with nothing to measure.
Finding not_measured(Finding f, const std::string& why) {
  f.verdict = Verdict::not_measured;
  f.reason = why;
  f.wetdem = "not measured";
  return f;
}

// Where an interval lies against the band [lo_band, hi_band].
enum class Against { inside, outside, overlaps, none };
Against against(double lo, double hi, double lo_band, double hi_band) {
  if (std::isnan(lo) || std::isnan(hi)) return Against::none;
  if (lo >= lo_band && hi <= hi_band) return Against::inside;
  if (hi < lo_band || lo > hi_band) return Against::outside;
  return Against::overlaps;
}

// A verdict on the sign of an interval: above 0 is `positive`.
Verdict sign_verdict(double lo, double hi, Verdict positive, Verdict negative) {
  if (lo > 0) return positive;
  if (hi < 0) return negative;
  return Verdict::inconclusive;
}

// Where an interval lies against 0, as sign_verdict reads it: "the <what>'s interval lies above
// 0", "... below 0" or "... includes 0".
std::string sign_reason(const char* what, double lo, double hi) {
  const char* where = lo > 0 ? "lies above 0" : hi < 0 ? "lies below 0" : "includes 0";
  return fmt::format("the {}'s interval {}", what, where);
}

}  // namespace

std::string verdict_name(Verdict v) {
  switch (v) {
    case Verdict::reproduced:
      return "reproduced";
    case Verdict::not_reproduced:
      return "not reproduced";
    case Verdict::inconclusive:
      return "inconclusive";
    case Verdict::not_measured:
      return "not measured";
  }
  return "not measured";
}

// ---- Statistics
// ----------------------------------------------------------------------------------

MeanDifference welch_difference(const std::vector<double>& a, const std::vector<double>& b,
                                double level) {
  const ReplicaMean ma = replica_mean(a, level), mb = replica_mean(b, level);
  MeanDifference d;
  d.n_a = ma.n, d.n_b = mb.n;
  d.mean_a = ma.mean, d.mean_b = mb.mean;
  d.diff = ma.mean - mb.mean;
  d.se = d.dof = d.lo = d.hi = nan;
  if (ma.n == 0 || mb.n == 0 || (ma.n < 2 && mb.n < 2)) return d;
  double va = ma.sd * ma.sd, vb = mb.sd * mb.sd;
  double fa = double(ma.n) - 1, fb = double(mb.n) - 1;
  if (ma.n < 2) va = vb, fa = fb, d.pooled = true;
  if (mb.n < 2) vb = va, fb = fa, d.pooled = true;
  const double ua = va / double(ma.n), ub = vb / double(mb.n);
  d.se = std::sqrt(ua + ub);
  if (d.se == 0) {
    d.dof = fa + fb;
    d.lo = d.hi = d.diff;
    return d;
  }
  d.dof = (ua + ub) * (ua + ub) / (ua * ua / fa + ub * ub / fb);
  const double t = t_quantile(level, d.dof);
  d.lo = d.diff - t * d.se;
  d.hi = d.diff + t * d.se;
  return d;
}

SlopeInterval weighted_slope(const std::vector<double>& x,
                             const std::vector<std::vector<double>>& replicas, double level) {
  if (x.size() != replicas.size())
    throw std::invalid_argument(
        fmt::format("weighted_slope: {} x values but {} points", x.size(), replicas.size()));
  SlopeInterval s;
  s.slope = s.se = s.lo = s.hi = s.chi2_per_dof = nan;
  std::vector<double> px, py, pvar;
  std::vector<std::size_t> pn;
  double within = 0, within_dof = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const ReplicaMean m = replica_mean(replicas[i], level);
    if (m.n == 0 || !std::isfinite(x[i])) continue;
    px.push_back(x[i]), py.push_back(m.mean), pn.push_back(m.n);
    pvar.push_back(m.n >= 2 ? m.sd * m.sd : nan);
    s.runs += m.n;
    if (m.n >= 2) within += double(m.n - 1) * m.sd * m.sd, within_dof += double(m.n - 1);
  }
  s.points = px.size();
  const std::set<double> distinct(px.begin(), px.end());
  if (s.points < 3 || distinct.size() < 3) {
    s.why = fmt::format(
        "{} points at {} different values, at least 3 are needed for a slope "
        "with an interval",
        s.points, distinct.size());
    return s;
  }
  const double pooled = within_dof > 0 ? within / within_dof : nan;
  const double dof = double(s.points) - 2;
  double c0 = 0, c1 = 0, cov00 = 0, cov01 = 0, cov11 = 0, chi2 = 0;
  if (pooled > 0) {
    std::vector<double> w(s.points);
    for (std::size_t i = 0; i < s.points; ++i) {
      const double var = pvar[i] > 0 ? pvar[i] : pooled;  // one run, or no spread: the pooled
      w[i] = double(pn[i]) / var;
    }
    gsl_fit_wlinear(px.data(), 1, w.data(), 1, py.data(), 1, s.points, &c0, &c1, &cov00, &cov01,
                    &cov11, &chi2);
    s.weighted = true;
    s.chi2_per_dof = chi2 / dof;
    cov11 *= std::max(1.0, s.chi2_per_dof);  // Birge ratio: scatter beyond the replica noise
  } else {
    // No replica noise: the residuals are the only estimate (GSL scales by chi2 / (M - 2)).
    gsl_fit_linear(px.data(), 1, py.data(), 1, s.points, &c0, &c1, &cov00, &cov01, &cov11, &chi2);
  }
  s.slope = c1;
  s.se = std::sqrt(cov11);
  const double t = t_quantile(level, dof);
  s.lo = c1 - t * s.se;
  s.hi = c1 + t * s.se;
  return s;
}

BoCDifference bo_c_difference(const BondBootstrap& slow, const BondBootstrap& fast) {
  BoCDifference d;
  d.lo = d.hi = nan;
  if (!slow.has_interval || !fast.has_interval) {
    d.why = !slow.has_interval ? "no bootstrap interval at the slow speed: " + slow.why
                               : "no bootstrap interval at the fast speed: " + fast.why;
    return d;
  }
  const std::size_t m = std::min(slow.bo_c_samples.size(), fast.bo_c_samples.size());
  d.tail = std::min(slow.tail, fast.tail);
  std::vector<double> diff;
  for (std::size_t b = 0; b < m; ++b) {
    const double s = slow.bo_c_samples[b], f = fast.bo_c_samples[b];
    if (std::isnan(s) || std::isnan(f)) {
      ++d.left_out;
      continue;
    }
    ++d.resamples;
    if (std::isinf(s) && std::isinf(f)) {
      ++d.undetermined;  // neither bounded: no order
      continue;
    }
    if (s < f) ++d.slow_below;
    if (f < s) ++d.fast_below;
    diff.push_back(std::isinf(f) ? inf : std::isinf(s) ? -inf : f - s);
  }
  if (d.resamples == 0 || double(d.left_out) > d.tail * double(m)) {
    d.why = fmt::format("{} of {} paired resamples degenerate", d.left_out, m);
    return d;
  }
  std::sort(diff.begin(), diff.end());
  // Percentiles (type 7) of the differences, with ±∞ at the ends.
  auto quantile = [&](double q) {
    if (diff.empty()) return nan;
    const double h = q * double(diff.size() - 1);
    const auto lo = static_cast<std::size_t>(std::floor(h));
    const std::size_t hi = std::min(lo + 1, diff.size() - 1);
    const double u = h - double(lo);
    if (u == 0 || diff[lo] == diff[hi] || std::isinf(diff[lo])) return diff[lo];
    if (std::isinf(diff[hi])) return diff[hi];
    return diff[lo] + u * (diff[hi] - diff[lo]);
  };
  d.lo = quantile(d.tail);
  d.hi = quantile(1 - d.tail);
  d.has_interval = true;
  return d;
}

// ---- The rows
// ------------------------------------------------------------------------------------

Finding dry_flat_finding(double v, double paper_v, const std::vector<FindingRun>& runs) {
  Finding f;
  f.id = id_of("dry_flat", v, paper_v);
  f.number = 1;
  f.paper = fmt::format("dry (γ = 0), {}: flat surface, A/A0 ≈ 1", speed_text(v, paper_v));
  f.quantity = "stationary A/A0 of the dry runs (mean, 95 % t interval over runs)";
  f.figure = stem("area", v);
  std::vector<const FindingRun*> dry;
  for (const FindingRun* r : done_runs(runs))
    if (r->gamma == 0) dry.push_back(r);
  if (dry.empty())
    return not_measured(f, std::isfinite(v) ? "no dry run done at this V" : "no run at this V");
  const ReplicaMean a = replica_mean(values(dry, [](const FindingRun& r) { return r.a_over_a0; }));
  const ReplicaMean h = replica_mean(values(dry, [](const FindingRun& r) { return r.heave_dp; }));
  if (a.n == 0) return not_measured(f, "no dry run has a stationary A/A0 (no series)");
  f.value = a.mean, f.lo = a.lo, f.hi = a.hi, f.n = a.n;
  f.wetdem =
      fmt::format("A/A0 {}; heave {}", with_interval(a.mean, a.lo, a.hi, a.n, 5), dp_text(h));
  const Against ia = against(a.lo, a.hi, 1 - kDryAreaTolerance, 1 + kDryAreaTolerance);
  const Against ih = against(h.lo, h.hi, -kDryHeaveTolerance, kDryHeaveTolerance);
  const std::string bands = fmt::format("A/A0 band 1 ± {:g}, heave band ± {:g} d_p",
                                        kDryAreaTolerance, kDryHeaveTolerance);
  if (ia == Against::outside || ih == Against::outside) {
    f.verdict = Verdict::not_reproduced;
    f.reason = fmt::format("{} interval lies wholly outside its band ({})",
                           ia == Against::outside ? "the A/A0" : "the heave", bands);
  } else if (ia == Against::inside && ih == Against::inside) {
    f.verdict = Verdict::reproduced;
    f.reason = fmt::format("both intervals lie within their bands ({})", bands);
  } else {
    f.verdict = Verdict::inconclusive;
    f.reason = ia == Against::none ? fmt::format("{} dry run: no interval over runs", a.n)
               : h.n == 0          ? "no dry run has a heave (no regime measurement)"
               : ih == Against::none
                   ? fmt::format("{} dry run with a heave: no interval over runs", h.n)
                   : fmt::format("an interval overlaps the edge of its band ({})", bands);
  }
  return f;
}

Finding cohesive_band_finding(double v, double paper_v, const std::vector<FindingRun>& runs) {
  Finding f;
  f.id = id_of("cohesive_band", v, paper_v);
  f.number = 2;
  f.paper = fmt::format("cohesive, {}: V-shaped low-φ shear band with the surface heaved above it",
                        speed_text(v, paper_v));
  f.quantity =
      "heap (d_p: surface within L_y/4 of the band minus the rest) of the runs at the largest Bo "
      "(mean, 95 % t interval over runs)";
  f.figure = stem("regime_width", v);
  const std::vector<const FindingRun*> wet = most_cohesive(runs);
  if (wet.empty())
    return not_measured(f,
                        std::isfinite(v) ? "no cohesive run done at this V" : "no run at this V");
  // The heap decides, not the heave over the band strips: a narrow band with a crack at the top
  // sits in a notch of the surface inside a broad heap (study/regime.hpp step 4), which makes the
  // heave negative while the surface is heaped around the band.
  const ReplicaMean p = replica_mean(values(wet, [](const FindingRun& r) { return r.heap_dp; }));
  const ReplicaMean h = replica_mean(values(wet, [](const FindingRun& r) { return r.heave_dp; }));
  f.value = p.mean, f.lo = p.lo, f.hi = p.hi, f.n = wet.size();
  std::size_t band = 0, blocks = 0, widening = 0;
  std::string regimes;
  for (const FindingRun* r : wet) {
    band += r->regime == 1, blocks += r->regime == 2;
    widening += r->width_top_dp > r->width_mid_dp;
    regimes += fmt::format("{}{}", regimes.empty() ? "" : ", ",
                           r->regime == 1   ? "band"
                           : r->regime == 2 ? "blocks"
                           : r->regime == 0 ? "undetermined"
                                            : "no regime");
  }
  f.wetdem = fmt::format(
      "Bo {:.4g}: {} of {} band ({}), {} widening upward (W_top > W_mid); "
      "heap {}; heave over the band {}",
      wet.front()->bond, band, runs_text(wet.size()), regimes, widening, dp_text(p), dp_text(h));
  if (blocks > 0) {
    f.verdict = Verdict::not_reproduced;
    f.reason = fmt::format("{} of {} runs at Bo {:.4g} form rigid blocks", blocks, wet.size(),
                           wet.front()->bond);
  } else if (p.has_interval() && p.hi <= 0) {
    f.verdict = Verdict::not_reproduced;
    f.reason = "the heap interval lies wholly at or below 0";
  } else if (band == wet.size() && widening == wet.size() && p.has_interval() && p.lo > 0) {
    f.verdict = Verdict::reproduced;
    f.reason = "every run shears in a band that widens upward, and the heap interval is above 0";
  } else {
    f.verdict = Verdict::inconclusive;
    f.reason = band < wet.size() ? fmt::format(
                                       "{} of {} runs not in the band regime "
                                       "(undetermined or not measured)",
                                       wet.size() - band, wet.size())
               : widening < wet.size() ? fmt::format("{} of {} runs' band does not widen upward",
                                                     wet.size() - widening, wet.size())
               : p.n == 0 ? "no run has a heap (no regime measurement, or a cell too narrow)"
               : !p.has_interval() ? "1 run with a heap: no interval"
                                   : "the heap interval includes 0";
  }
  return f;
}

Finding area_gamma_finding(double v, double paper_v, const std::vector<FindingRun>& runs) {
  Finding f;
  f.id = id_of("area_gamma", v, paper_v);
  f.number = 3;
  f.paper = fmt::format("{}: A/A0 rises with γ and plateaus{}", speed_text(v, paper_v),
                        std::isfinite(paper_v) && paper_v == kPaperSlowV
                            ? fmt::format(" after ≈ {:g} s", kPaperPlateauTime)
                            : std::string());
  f.quantity = "slope d(A/A0)/dγ (m/N) of the points' mean stationary A/A0 (95 % interval)";
  f.figure = stem("area", v);
  const std::vector<const FindingRun*> done = done_runs(runs);
  if (done.empty()) return not_measured(f, "no run done at this V");
  // The γ series: the most common ρp (the equal-Bo partner at another ρp is not part of it).
  std::map<double, int> count;
  for (const FindingRun* r : done) ++count[r->rho_p];
  const double rho = std::max_element(count.begin(), count.end(), [](auto& a, auto& b) {
                       return a.second < b.second;
                     })->first;
  std::vector<std::string> keys;
  std::vector<const FindingRun*> series;
  for (const FindingRun* r : done)
    if (r->rho_p == rho) series.push_back(r), keys.push_back(r->point.empty() ? r->id : r->point);
  std::vector<double> x;
  std::vector<std::vector<double>> y;
  std::vector<double> plateau;
  for (const std::vector<std::size_t>& g : group_by_key(keys)) {
    x.push_back(series[g.front()]->gamma);
    y.emplace_back();
    for (std::size_t i : g) {
      if (std::isfinite(series[i]->a_over_a0)) y.back().push_back(series[i]->a_over_a0);
      if (series[i]->gamma > 0 && std::isfinite(series[i]->stationary_time))
        plateau.push_back(series[i]->stationary_time);
    }
  }
  const SlopeInterval s = weighted_slope(x, y);
  const ReplicaMean p = replica_mean(plateau);
  const std::string plateau_text =
      p.n == 0 ? "no cohesive run with a stationarity time (stop_when_stationary)"
               : fmt::format("plateau after {} s ({} cohesive runs; paper ≈ {:g} s at slow shear)",
                             with_interval(p.mean, p.lo, p.hi, p.n, 3), p.n, kPaperPlateauTime);
  if (!s.why.empty()) {
    f = not_measured(f, fmt::format("ρp = {:g}: {}", rho, s.why));
    f.wetdem = "not measured; " + plateau_text;
    return f;
  }
  f.value = s.slope, f.lo = s.lo, f.hi = s.hi, f.n = s.runs;
  f.wetdem = fmt::format(
      "slope {} m/N over {} points at ρp = {:g} ({}); {}",
      with_interval(s.slope, s.lo, s.hi, s.runs, 3), s.points, rho,
      s.weighted ? fmt::format("weighted by the replica variance, χ²/dof {:.2g}", s.chi2_per_dof)
                 : "unweighted: no point has replicas",
      plateau_text);
  f.verdict = sign_verdict(s.lo, s.hi, Verdict::reproduced, Verdict::not_reproduced);
  f.reason = sign_reason("slope", s.lo, s.hi);
  return f;
}

std::vector<Finding> collapse_findings(const std::vector<CollapseVerdict>& verdicts,
                                       const std::string& error) {
  Finding base;
  base.number = 4;
  base.paper = "equal Bo at different (γ, ρp): the same A/A0 curve and φ field";
  base.quantity = "collapse_check at equal Bo (A/A0 and band φ over replicas)";
  base.figure = "#collapse";
  if (verdicts.empty()) {
    base.id = "collapse";
    return {not_measured(base, !error.empty() ? "collapse check: " + error
                                              : "no Bo > 0 at one V has runs of two or more "
                                                "different (γ, ρp)")};
  }
  std::vector<Finding> out;
  for (const CollapseVerdict& c : verdicts) {
    Finding f = base;
    f.id = fmt::format("collapse_V{:g}_Bo{:.4g}", c.v_shear, c.bond);
    f.paper = fmt::format("{} (Bo ≈ {:.4g}, V = {:g} m/s)", base.paper, c.bond, c.v_shear);
    f.n = c.ids.size();
    f.wetdem = collapse_answer_name(c.answer) + ": " + c.explanation;
    f.verdict = c.answer == CollapseAnswer::collapse      ? Verdict::reproduced
                : c.answer == CollapseAnswer::no_collapse ? Verdict::not_reproduced
                                                          : Verdict::inconclusive;
    f.reason = c.reason;
    out.push_back(std::move(f));
  }
  return out;
}

Finding fast_dilation_finding(double slow_v, double fast_v, const std::vector<FindingRun>& slow,
                              const std::vector<FindingRun>& fast) {
  Finding f;
  f.id = "fast_dilation";
  f.number = 5;
  f.paper = fmt::format("fast shear ({:g} m/s) dilates the dry band more than slow ({:g} m/s)",
                        kPaperFastV, kPaperSlowV);
  f.quantity = "dry stationary A/A0, fast minus slow (Welch 95 % interval)";
  f.figure = stem("area", fast_v);
  if (!std::isfinite(slow_v) || !std::isfinite(fast_v))
    return not_measured(
        f, fmt::format("no runs at the {} speed", std::isfinite(slow_v) ? "fast" : "slow"));
  auto dry = [](const std::vector<FindingRun>& runs) {
    std::vector<double> a;
    for (const FindingRun* r : done_runs(runs))
      if (r->gamma == 0 && std::isfinite(r->a_over_a0)) a.push_back(r->a_over_a0);
    return a;
  };
  const std::vector<double> a = dry(fast), b = dry(slow);
  if (a.empty() || b.empty())
    return not_measured(f, fmt::format("no dry run with a stationary A/A0 at the {} speed",
                                       a.empty() ? "fast" : "slow"));
  const MeanDifference d = welch_difference(a, b);
  f.value = d.diff, f.lo = d.lo, f.hi = d.hi, f.n = d.n_a + d.n_b;
  f.wetdem = fmt::format("{} (fast {:.5g}, {}; slow {:.5g}, {}{})",
                         with_interval(d.diff, d.lo, d.hi, 0, 3), d.mean_a, runs_text(d.n_a),
                         d.mean_b, runs_text(d.n_b),
                         d.pooled ? "; a single run takes the other side's variance" : "");
  if (!d.has_interval()) {
    f.verdict = Verdict::inconclusive;
    f.reason = "one dry run at each speed: no interval";
    return f;
  }
  f.verdict = sign_verdict(d.lo, d.hi, Verdict::reproduced, Verdict::not_reproduced);
  f.reason = sign_reason("difference", d.lo, d.hi);
  return f;
}

Finding fast_heave_finding(double slow_v, double fast_v, const std::vector<FindingRun>& slow,
                           const std::vector<FindingRun>& fast) {
  Finding f;
  f.id = "fast_heave";
  f.number = 5;
  f.paper =
      fmt::format("fast shear ({:g} m/s) heaves the cohesive surface less than slow ({:g} m/s)",
                  kPaperFastV, kPaperSlowV);
  f.quantity = "heap (d_p) at the largest Bo run at both speeds, fast minus slow (Welch 95 %)";
  f.figure = stem("regime_surface", fast_v);
  if (!std::isfinite(slow_v) || !std::isfinite(fast_v))
    return not_measured(
        f, fmt::format("no runs at the {} speed", std::isfinite(slow_v) ? "fast" : "slow"));
  // The largest Bo > 0 that both speeds ran (to kEqualBoTolerance).
  std::vector<double> bonds;
  std::vector<const FindingRun*> all;
  std::vector<bool> at_slow;
  for (const bool is_slow : {true, false})
    for (const FindingRun* r : done_runs(is_slow ? slow : fast))
      if (r->bond > 0) bonds.push_back(r->bond), all.push_back(r), at_slow.push_back(is_slow);
  std::optional<ValueCluster> common;
  for (const ValueCluster& c : cluster_values(bonds, kEqualBoTolerance)) {
    const auto n_slow = std::count_if(c.members.begin(), c.members.end(),
                                      [&](std::size_t i) { return at_slow[i]; });
    if (n_slow > 0 && n_slow < std::ptrdiff_t(c.members.size()))
      common = c;  // ascending: the last one is the largest
  }
  if (!common) return not_measured(f, "no cohesive Bo done at both speeds");
  // The heap decides, as in row 2; the heave over the band strips is given beside it.
  std::vector<double> a, b, ah, bh;  // heap fast, slow; heave fast, slow
  for (std::size_t i : common->members) {
    if (std::isfinite(all[i]->heap_dp)) (at_slow[i] ? b : a).push_back(all[i]->heap_dp);
    if (std::isfinite(all[i]->heave_dp)) (at_slow[i] ? bh : ah).push_back(all[i]->heave_dp);
  }
  if (a.empty() || b.empty())
    return not_measured(f, fmt::format("no run at Bo ≈ {:.4g} has a heap at the {} speed",
                                       common->mean, a.empty() ? "fast" : "slow"));
  const MeanDifference d = welch_difference(a, b);
  f.value = d.diff, f.lo = d.lo, f.hi = d.hi, f.n = d.n_a + d.n_b;
  auto text = [](const MeanDifference& m) {
    return fmt::format("{} d_p (fast {:.3g}, {}; slow {:.3g}, {}{})",
                       with_interval(m.diff, m.lo, m.hi, 0, 3), m.mean_a, runs_text(m.n_a),
                       m.mean_b, runs_text(m.n_b),
                       m.pooled ? "; a single run takes the other side's variance" : "");
  };
  f.wetdem = fmt::format("Bo ≈ {:.4g}: heap {}; heave over the band {}", common->mean, text(d),
                         ah.empty() || bh.empty() ? std::string("not measured at both speeds")
                                                  : text(welch_difference(ah, bh)));
  if (!d.has_interval()) {
    f.verdict = Verdict::inconclusive;
    f.reason = "one run at each speed: no interval";
    return f;
  }
  f.verdict = sign_verdict(d.lo, d.hi, Verdict::not_reproduced, Verdict::reproduced);
  f.reason = sign_reason("difference", d.lo, d.hi);
  return f;
}

namespace {
std::vector<FitRun> fit_runs(const std::vector<FindingRun>& runs) {
  std::vector<FitRun> out;
  for (const FindingRun* r : done_runs(runs)) {
    FitRun fr{r->id, r->point, {}, {}};
    for (std::size_t i = 0; i < r->bo_local.size() && i < r->phi.size(); ++i)
      if (std::isfinite(r->bo_local[i]) && std::isfinite(r->phi[i]))
        fr.bo_local.push_back(r->bo_local[i]), fr.phi.push_back(r->phi[i]);
    out.push_back(std::move(fr));
  }
  return out;
}
}  // namespace

Finding phi_bo_finding(double v, double paper_v, const std::vector<FindingRun>& runs,
                       const BootstrapOptions& options) {
  Finding f;
  f.id = id_of("phi_bo", v, paper_v);
  f.number = 6;
  f.paper = fmt::format("{}: φ falls linearly with Bo_loc in the shear band (eq. 9)",
                        speed_text(v, paper_v));
  f.quantity = "slope dφ/dBo_loc of the band's bulk cells (bootstrap 95 % interval over runs)";
  f.figure = stem("phi_bo", v);
  if (done_runs(runs).empty()) return not_measured(f, "no run done at this V");
  SlopeBootstrap s;
  try {
    s = fit_slope_bootstrap(fit_runs(runs), options);
  } catch (const std::invalid_argument& e) {
    return not_measured(f, e.what());
  }
  f.value = s.slope, f.lo = s.slope_lo, f.hi = s.slope_hi, f.n = s.runs;
  f.wetdem = fmt::format("slope {} over {} cells of {} runs, residual rms {:.3g}",
                         with_interval(s.slope, s.slope_lo, s.slope_hi, s.runs, 3), s.n, s.runs,
                         s.residual_rms);
  if (!s.has_interval) {
    f.verdict = Verdict::inconclusive;
    f.reason = "no interval: " + s.why;
    return f;
  }
  f.verdict = sign_verdict(s.slope_lo, s.slope_hi, Verdict::not_reproduced, Verdict::reproduced);
  f.reason = sign_reason("slope", s.slope_lo, s.slope_hi);
  return f;
}

Finding bo_c_finding(double v, double paper_v, const std::vector<FindingRun>& runs,
                     const BootstrapOptions& options) {
  Finding f;
  const bool slow = paper_v == kPaperSlowV;
  const double paper = slow ? kPaperBoCSlow : kPaperBoCFast;
  f.id = id_of("bo_c", v, paper_v);
  f.number = 7;
  f.paper = fmt::format("Bo_c = {:.2f} at V = {:g} m/s (Fig. 10, eq. 9)", paper, paper_v);
  f.quantity = "Bo_c, φ0 free (bootstrap 95 % interval over runs)";
  f.figure = stem("phi_bo", v);
  if (!std::isfinite(v)) return not_measured(f, "no run at this V");
  if (done_runs(runs).empty()) return not_measured(f, "no run done at this V");
  BondBootstrap b;
  try {
    b = fit_bond_bootstrap(fit_runs(runs), false, 0.60, options);
  } catch (const std::invalid_argument& e) {
    return not_measured(f, fmt::format("no Bo_c fit: {}", e.what()));
  }
  f.value = b.fit.bo_c, f.lo = b.bo_c_lo, f.hi = b.bo_c_hi, f.n = b.runs;
  f.wetdem = fmt::format("Bo_c {} ({} runs, {} points; φ0 {:.3f})",
                         with_interval(b.fit.bo_c, b.bo_c_lo, b.bo_c_hi, b.runs), b.runs, b.points,
                         b.fit.phi0);
  if (!b.has_interval) {
    f.verdict = Verdict::inconclusive;
    f.reason = "no interval: " + b.why;
  } else if (b.bo_c_lo > paper || b.bo_c_hi < paper) {
    f.verdict = Verdict::not_reproduced;
    f.reason = fmt::format("the interval excludes {:.2f}", paper);
  } else if (std::isinf(b.bo_c_hi)) {
    f.verdict = Verdict::inconclusive;
    f.reason = fmt::format(
        "the interval contains {:.2f} but is open upwards: the data do not "
        "bound Bo_c",
        paper);
  } else {
    f.verdict = Verdict::reproduced;
    f.reason = fmt::format("the finite interval contains {:.2f}", paper);
  }
  return f;
}

Finding bo_c_order_finding(double slow_v, double fast_v, const std::vector<FindingRun>& slow,
                           const std::vector<FindingRun>& fast, const BootstrapOptions& options) {
  Finding f;
  f.id = "bo_c_order";
  f.number = 8;
  f.paper = fmt::format("Bo_c(slow) < Bo_c(fast): {:.2f} at {:g} m/s against {:.2f} at {:g} m/s",
                        kPaperBoCSlow, kPaperSlowV, kPaperBoCFast, kPaperFastV);
  f.quantity = "Bo_c(fast) − Bo_c(slow), φ0 free (paired bootstrap 95 % interval)";
  f.figure = "#fit";
  if (!std::isfinite(slow_v) || !std::isfinite(fast_v))
    return not_measured(
        f, fmt::format("no runs at the {} speed", std::isfinite(slow_v) ? "fast" : "slow"));
  BootstrapOptions fast_options = options;
  fast_options.seed = options.seed + 1;  // independent of the slow resamples
  BondBootstrap bs, bf;
  try {
    bs = fit_bond_bootstrap(fit_runs(slow), false, 0.60, options);
  } catch (const std::invalid_argument& e) {
    return not_measured(f, fmt::format("no Bo_c fit at the slow speed: {}", e.what()));
  }
  try {
    bf = fit_bond_bootstrap(fit_runs(fast), false, 0.60, fast_options);
  } catch (const std::invalid_argument& e) {
    return not_measured(f, fmt::format("no Bo_c fit at the fast speed: {}", e.what()));
  }
  const BoCDifference d = bo_c_difference(bs, bf);
  f.value = bf.fit.bo_c - bs.fit.bo_c, f.lo = d.lo, f.hi = d.hi, f.n = bs.runs + bf.runs;
  f.wetdem = fmt::format("{} (slow {:.4g}, fast {:.4g}){}", with_interval(f.value, d.lo, d.hi, 0),
                         bs.fit.bo_c, bf.fit.bo_c,
                         d.has_interval ? fmt::format("; slow below fast in {} of {} resamples",
                                                      d.slow_below, d.resamples)
                                        : std::string());
  if (!d.has_interval) {
    f.verdict = Verdict::inconclusive;
    f.reason = "no interval: " + d.why;
    return f;
  }
  const double allowed = d.tail * double(d.resamples);
  if (double(d.resamples - d.slow_below) <= allowed) {
    f.verdict = Verdict::reproduced;
    f.reason = fmt::format("Bo_c(slow) < Bo_c(fast) in all but {} of {} resamples (tail {:.3g})",
                           d.resamples - d.slow_below, d.resamples, d.tail);
  } else if (double(d.resamples - d.fast_below) <= allowed) {
    f.verdict = Verdict::not_reproduced;
    f.reason = fmt::format("Bo_c(fast) < Bo_c(slow) in all but {} of {} resamples (tail {:.3g})",
                           d.resamples - d.fast_below, d.resamples, d.tail);
  } else {
    f.verdict = Verdict::inconclusive;
    f.reason = fmt::format(
        "neither order holds beyond the tail {:.3g} ({} of {} resamples slow "
        "below fast, {} undetermined)",
        d.tail, d.slow_below, d.resamples, d.undetermined);
  }
  return f;
}

std::vector<Finding> study_findings(const std::vector<FindingRun>& runs,
                                    const std::vector<CollapseVerdict>& collapse,
                                    const std::string& collapse_error,
                                    const BootstrapOptions& options) {
  // The speeds as the report groups them, and which stands for each paper speed.
  std::vector<double> v;
  for (const FindingRun& r : runs) v.push_back(r.v_shear);
  struct Speed {
    double v = nan, paper_v = nan;
    std::vector<FindingRun> runs;
  };
  Speed slow{nan, kPaperSlowV, {}}, fast{nan, kPaperFastV, {}};
  std::vector<Speed> others;
  for (const ValueCluster& c : cluster_values(v, kEqualBoTolerance)) {
    Speed s{c.mean, nan, {}};
    for (std::size_t i : c.members) s.runs.push_back(runs[i]);
    Speed* paper = nullptr;
    for (Speed* p : {&slow, &fast})
      if (std::abs(c.mean - p->paper_v) <= kEqualBoTolerance * p->paper_v && std::isnan(p->v))
        paper = p;
    if (paper) {
      s.paper_v = paper->paper_v;
      *paper = std::move(s);
    } else {
      others.push_back(std::move(s));
    }
  }
  std::vector<const Speed*> speeds{&slow, &fast};
  for (const Speed& s : others) speeds.push_back(&s);

  std::vector<Finding> out;
  for (const Speed* s : speeds) out.push_back(dry_flat_finding(s->v, s->paper_v, s->runs));
  for (const Speed* s : speeds) out.push_back(cohesive_band_finding(s->v, s->paper_v, s->runs));
  for (const Speed* s : speeds) out.push_back(area_gamma_finding(s->v, s->paper_v, s->runs));
  for (Finding& f : collapse_findings(collapse, collapse_error)) out.push_back(std::move(f));
  out.push_back(fast_dilation_finding(slow.v, fast.v, slow.runs, fast.runs));
  out.push_back(fast_heave_finding(slow.v, fast.v, slow.runs, fast.runs));
  for (const Speed* s : speeds) out.push_back(phi_bo_finding(s->v, s->paper_v, s->runs, options));
  for (const Speed* s : {&slow, &fast})
    out.push_back(bo_c_finding(s->v, s->paper_v, s->runs, options));
  out.push_back(bo_c_order_finding(slow.v, fast.v, slow.runs, fast.runs, options));
  return out;
}

std::string findings_csv(const std::vector<Finding>& findings) {
  auto field = [](const std::string& s) {
    if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  };
  auto number = [](double x) {
    if (std::isnan(x)) return std::string();
    if (std::isinf(x)) return std::string(x > 0 ? "inf" : "-inf");
    return fmt::format("{:.6g}", x);
  };
  std::string out = "id,finding,paper,quantity,wetdem,value,lo,hi,n,verdict,reason,figure\n";
  for (const Finding& f : findings) {
    const std::string figure = f.figure.empty()          ? std::string()
                               : f.figure.front() == '#' ? "report.html" + f.figure
                                                         : f.figure + ".svg";
    out +=
        fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", field(f.id), f.number, field(f.paper),
                    field(f.quantity), field(f.wetdem), number(f.value), number(f.lo), number(f.hi),
                    f.n, field(verdict_name(f.verdict)), field(f.reason), field(figure));
  }
  return out;
}

}  // namespace wetdem
