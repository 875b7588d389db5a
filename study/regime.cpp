#include "study/regime.hpp"

#include <fmt/format.h>
#include <gsl/gsl_blas.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_vector.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <utility>

#include "run/run_record.hpp"
#include "study/analysis.hpp"

namespace wetdem {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// GSL's default error handler aborts the process; a fit that GSL refuses must be a failed fit,
// never a dead study manager. Scoped: the handler in force before is restored.
class GslHandlerOff {
 public:
  GslHandlerOff() : old_(gsl_set_error_handler_off()) {}
  ~GslHandlerOff() { gsl_set_error_handler(old_); }
  GslHandlerOff(const GslHandlerOff&) = delete;
  GslHandlerOff& operator=(const GslHandlerOff&) = delete;

 private:
  gsl_error_handler_t* old_;
};

// The row in fit units: y in d_p from y_ref, v in units of V/2. Parameters x = (c, s), W = e^s.
struct RowProblem {
  std::vector<double> y, v;
};

int erf_f(const gsl_vector* x, void* params, gsl_vector* f) {
  const auto* p = static_cast<const RowProblem*>(params);
  const double c = gsl_vector_get(x, 0), w = std::exp(gsl_vector_get(x, 1));
  for (std::size_t i = 0; i < p->y.size(); ++i)
    gsl_vector_set(f, i, std::erf((p->y[i] - c) / w) - p->v[i]);
  return GSL_SUCCESS;
}

int erf_df(const gsl_vector* x, void* params, gsl_matrix* J) {
  const auto* p = static_cast<const RowProblem*>(params);
  const double c = gsl_vector_get(x, 0), w = std::exp(gsl_vector_get(x, 1));
  const double k = 2.0 / std::sqrt(std::numbers::pi);
  for (std::size_t i = 0; i < p->y.size(); ++i) {
    const double u = (p->y[i] - c) / w;
    const double g = k * std::exp(-u * u);
    gsl_matrix_set(J, i, 0, -g / w);  // ∂/∂c
    gsl_matrix_set(J, i, 1, -g * u);  // ∂/∂s = W ∂/∂W
  }
  return GSL_SUCCESS;
}

struct Solution {
  bool finite = false;
  int status = GSL_FAILURE;
  double c = kNaN, s = kNaN, chi2 = kNaN, cov00 = kNaN, cov11 = kNaN, rcond = kNaN;
};

Solution solve(RowProblem& prob, double c0, double s0) {
  const std::size_t n = prob.y.size();
  gsl_multifit_nlinear_fdf fdf;
  fdf.f = erf_f;
  fdf.df = erf_df;
  fdf.fvv = nullptr;
  fdf.n = n;
  fdf.p = 2;
  fdf.params = &prob;
  const gsl_multifit_nlinear_parameters params = gsl_multifit_nlinear_default_parameters();
  gsl_multifit_nlinear_workspace* w =
      gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &params, n, 2);
  Solution out;
  if (!w) return out;
  gsl_vector* x0 = gsl_vector_alloc(2);
  gsl_matrix* covar = gsl_matrix_alloc(2, 2);
  gsl_vector_set(x0, 0, c0);
  gsl_vector_set(x0, 1, s0);
  int info = 0;
  if (gsl_multifit_nlinear_init(x0, &fdf, w) == GSL_SUCCESS) {
    out.status = gsl_multifit_nlinear_driver(200, 1e-10, 1e-10, 0.0, nullptr, nullptr, &info, w);
    const gsl_vector* x = gsl_multifit_nlinear_position(w);
    const gsl_vector* f = gsl_multifit_nlinear_residual(w);
    out.c = gsl_vector_get(x, 0);
    out.s = gsl_vector_get(x, 1);
    double chi = 0;
    gsl_blas_ddot(f, f, &chi);
    out.chi2 = chi;
    if (gsl_multifit_nlinear_covar(gsl_multifit_nlinear_jac(w), 0.0, covar) == GSL_SUCCESS) {
      out.cov00 = gsl_matrix_get(covar, 0, 0);
      out.cov11 = gsl_matrix_get(covar, 1, 1);
    }
    if (gsl_multifit_nlinear_rcond(&out.rcond, w) != GSL_SUCCESS) out.rcond = kNaN;
    out.finite = std::isfinite(out.c) && std::isfinite(out.s) && std::isfinite(out.chi2);
  }
  gsl_matrix_free(covar);
  gsl_vector_free(x0);
  gsl_multifit_nlinear_free(w);
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  return v[m];
}

void check_positive(const char* who, const char* what, double v) {
  if (!(std::isfinite(v) && v > 0))
    throw std::invalid_argument(fmt::format("{}: {} = {} is not positive and finite", who, what, v));
}

}  // namespace

std::string regime_name(Regime r) {
  switch (r) {
    case Regime::band: return "band";
    case Regime::blocks: return "blocks";
    case Regime::undetermined: break;
  }
  return "undetermined";
}

std::optional<std::string> result_name(const std::string& key, double value) {
  if (key != "regime") return std::nullopt;
  for (Regime r : {Regime::undetermined, Regime::band, Regime::blocks})
    if (value == static_cast<double>(static_cast<int>(r))) return regime_name(r);
  return std::nullopt;  // not a code: printed as the number it is
}

BandRowFit fit_band_row(const std::vector<double>& y, const std::vector<double>& vx, double v_shear,
                        double dy, double d_p) {
  check_positive("fit_band_row", "v_shear", v_shear);
  check_positive("fit_band_row", "dy", dy);
  check_positive("fit_band_row", "d_p", d_p);
  if (y.size() != vx.size())
    throw std::invalid_argument(
        fmt::format("fit_band_row: {} y values but {} v_x values", y.size(), vx.size()));
  BandRowFit r;
  RowProblem prob;
  double y_ref = 0;
  for (std::size_t i = 0; i < y.size(); ++i)
    if (std::isfinite(y[i]) && std::isfinite(vx[i])) {
      prob.y.push_back(y[i]);
      prob.v.push_back(vx[i] / (0.5 * v_shear));
      y_ref += y[i];
    }
  const std::size_t n = prob.y.size();
  r.cells = static_cast<int>(n);
  if (n < static_cast<std::size_t>(kMinCells)) {
    r.why = fmt::format("{} cells with a velocity, at least {} are needed", n, kMinCells);
    return r;
  }
  y_ref /= static_cast<double>(n);
  for (double& v : prob.y) v = (v - y_ref) / d_p;
  const double y_lo = *std::min_element(prob.y.begin(), prob.y.end());
  const double y_hi = *std::max_element(prob.y.begin(), prob.y.end());

  // Starts: the rising sign change nearest the middle of the row (else the middle), W at 0.5, 2
  // and 8 d_p. The cells are in y order as the grid stores them.
  double c_cross = 0;
  bool crossed = false;
  for (std::size_t i = 0; i + 1 < n; ++i)
    if (prob.v[i] < 0 && prob.v[i + 1] >= 0) {
      const double c = prob.y[i] - prob.v[i] * (prob.y[i + 1] - prob.y[i]) / (prob.v[i + 1] - prob.v[i]);
      if (!crossed || std::abs(c) < std::abs(c_cross)) c_cross = c;
      crossed = true;
    }
  const GslHandlerOff handler_off;
  Solution best;
  for (double c0 : {c_cross, 0.0}) {
    for (double w0 : {0.5, 2.0, 8.0}) {
      const Solution s = solve(prob, c0, std::log(w0));
      if (s.finite && (!best.finite || s.chi2 < best.chi2)) best = s;
    }
    if (!crossed) break;  // both starts are the middle
  }
  if (!best.finite) {
    r.why = "the fit did not give finite parameters";
    return r;
  }
  const double mean_v = [&] {
    double m = 0;
    for (double v : prob.v) m += v;
    return m / static_cast<double>(n);
  }();
  double ss_tot = 0;
  for (double v : prob.v) ss_tot += (v - mean_v) * (v - mean_v);
  const double dof = static_cast<double>(n) - 2;
  const double s2 = best.chi2 / dof;
  const double w = std::exp(best.s);  // d_p
  r.y_c = y_ref + best.c * d_p;
  r.w = w * d_p;
  r.rms = std::sqrt(best.chi2 / static_cast<double>(n));
  r.r2 = ss_tot > 0 ? 1.0 - best.chi2 / ss_tot : -std::numeric_limits<double>::infinity();
  const double w_floor = kResolution * dy / d_p;
  const double se_c = std::sqrt(best.cov00 * s2), se_w = w * std::sqrt(best.cov11 * s2);  // d_p
  if (w < w_floor || !(w - 2 * se_w >= w_floor)) {
    // A step at this resolution (W below the bound, or within two standard errors of it): W is
    // the fit's (at least the bound), its error NaN below the bound, and y_c lies between two
    // cell centres.
    r.resolved = false;
    r.w = std::max(w, w_floor) * d_p;
    r.w_se = w < w_floor ? kNaN : se_w * d_p;
    // Below the bound the gradient in y_c vanishes between the cells and so does the Jacobian's
    // information: its se is meaningless, the cell spacing is the uncertainty.
    r.y_c_se = w >= w_floor && std::isfinite(se_c) ? std::max(se_c * d_p, dy / std::sqrt(12.0))
                                                   : dy / std::sqrt(12.0);
  } else {
    r.y_c_se = se_c * d_p;
    r.w_se = se_w * d_p;
  }
  if (ss_tot <= 0) {
    r.why = "no velocity contrast across the row";
  } else if (r.resolved && best.status != GSL_SUCCESS && best.status != GSL_ENOPROG) {
    r.why = fmt::format("the fit did not converge ({})", gsl_strerror(best.status));
  } else if (!(r.r2 >= kMinR2)) {
    r.why = fmt::format("the erf does not describe the row: R² = {:.3f} < {}", r.r2, kMinR2);
  } else if (best.c < y_lo || best.c > y_hi) {
    r.why = fmt::format("y_c outside the row's cells ({:.3g} d_p from their middle)", best.c);
  } else if (r.resolved && !(std::isfinite(r.w_se) && std::isfinite(r.y_c_se) &&
                             best.rcond > 1e-12 && r.w_se <= kMaxRelSe * r.w)) {
    r.why = fmt::format("W is not determined (W = {:.3g} d_p, se {:.3g} d_p)", w, r.w_se / d_p);
  } else {
    r.ok = true;
  }
  return r;
}

RegimeAnalysis classify_regime(const RegimeField& f) {
  check_positive("classify_regime", "v_shear", f.v_shear);
  check_positive("classify_regime", "d_p", f.d_p);
  const std::size_t ny = f.y.size(), nz = f.z.size();
  if (ny < 2 || f.phi.size() != ny * nz || f.vx.size() != ny * nz)
    throw std::invalid_argument(fmt::format(
        "classify_regime: a grid of {} x {} cells with {} φ and {} v_x values", ny, nz,
        f.phi.size(), f.vx.size()));
  RegimeAnalysis a;
  a.d_p = f.d_p;
  const double dy = f.y[1] - f.y[0];
  check_positive("classify_regime", "the cell size dy", dy);
  a.split = 0.5 * (f.y.front() + f.y.back());  // the grid spans the cell in y: its middle
  a.ly = f.y.back() - f.y.front() + dy;
  const double d = f.d_p;

  std::vector<double> material;
  for (double p : f.phi)
    if (std::isfinite(p) && p > 0.01) material.push_back(p);
  const double phi_ref = median(material);
  std::vector<std::vector<std::size_t>> row_cells;  // filled cells of each bed row
  for (std::size_t k = 0; k < nz; ++k) {
    std::vector<std::size_t> cells;
    for (std::size_t j = 0; j < ny; ++j) {
      const std::size_t c = k * ny + j;
      if (std::isfinite(f.phi[c]) && f.phi[c] >= 0.5 * phi_ref && std::isfinite(f.vx[c]))
        cells.push_back(c);
    }
    if (cells.empty() || static_cast<double>(cells.size()) < 0.6 * static_cast<double>(ny)) continue;
    std::vector<double> y, v;
    for (std::size_t c : cells) y.push_back(f.y[c % ny]), v.push_back(f.vx[c]);
    BandRowFit r = fit_band_row(y, v, f.v_shear, dy, d);
    r.z = f.z[k];
    a.rows.push_back(std::move(r));
    row_cells.push_back(std::move(cells));
  }
  a.bed_rows = static_cast<int>(a.rows.size());
  for (std::size_t i = 0; i < a.rows.size(); ++i) {
    if (!a.rows[i].ok) continue;
    ++a.fitted_rows;
    a.top = static_cast<int>(i);
    if (!(a.w_max >= a.rows[i].w)) a.w_max = a.rows[i].w;
  }
  if (a.fitted_rows > 0) {
    const double z_mid = 0.5 * (a.rows.front().z + a.rows.back().z);
    for (std::size_t i = 0; i < a.rows.size(); ++i)
      if (a.rows[i].ok &&
          (a.mid < 0 || std::abs(a.rows[i].z - z_mid) < std::abs(a.rows[a.mid].z - z_mid)))
        a.mid = static_cast<int>(i);
    // Each half: the filled cells of the fitted rows more than 1 d_p from that row's y_c.
    double sum_a = 0, sum_b = 0;
    int n_a = 0, n_b = 0;
    for (std::size_t i = 0; i < a.rows.size(); ++i) {
      if (!a.rows[i].ok) continue;
      for (std::size_t c : row_cells[i]) {
        const double y = f.y[c % ny];
        if (y < a.rows[i].y_c - d) sum_a += f.vx[c], ++n_a;
        if (y > a.rows[i].y_c + d) sum_b += f.vx[c], ++n_b;
      }
    }
    if (n_a > 0) a.half_a = sum_a / n_a / (-0.5 * f.v_shear);
    if (n_b > 0) a.half_b = sum_b / n_b / (0.5 * f.v_shear);
  }

  if (a.bed_rows == 0) {
    a.reason = material.empty() ? "the field window holds no material"
                                : fmt::format("no row of the field is inside the bed (60 % of its "
                                              "cells at φ ≥ {:.3f})",
                                              0.5 * phi_ref);
    return a;
  }
  // The first failure, for the reason line.
  std::string failed;
  for (const BandRowFit& r : a.rows)
    if (!r.ok) {
      failed = fmt::format("; {} did not fit, the first at z = {:.3g} d_p: {}",
                           a.bed_rows - a.fitted_rows, r.z / d, r.why);
      break;
    }
  const std::string heights = fmt::format("{} of {} bed heights fit", a.fitted_rows, a.bed_rows);
  if (a.fitted_rows < kMinHeights) {
    a.reason = fmt::format("{}, at least {} are needed{}", heights, kMinHeights, failed);
    return a;
  }
  const bool narrow = a.w_max < kBlocksWidth * d;
  auto with_wall = [](double ratio) { return std::abs(ratio - 1) <= kRigidTolerance; };
  const bool rigid = with_wall(a.half_a) && with_wall(a.half_b);
  int wide = 0;
  for (const BandRowFit& r : a.rows) wide += r.ok && r.w >= kBlocksWidth * d;
  const std::string halves = fmt::format(
      "halves at {} and {} of their walls' speeds",
      std::isfinite(a.half_a) ? fmt::format("{:.3f}", a.half_a) : std::string("(no cells)"),
      std::isfinite(a.half_b) ? fmt::format("{:.3f}", a.half_b) : std::string("(no cells)"));
  const int need = std::max(kMinHeights, (a.bed_rows + 1) / 2);
  if (!narrow) {
    a.regime = Regime::band;
    a.reason = fmt::format("W ≥ {:g} d_p at {} of the fitted heights (largest {:.3g} d_p), {}; {}{}",
                           kBlocksWidth, wide, a.w_max / d, halves, heights, failed);
  } else if (!rigid) {
    a.regime = Regime::band;
    a.reason = fmt::format("W < {:g} d_p at every fitted height (largest {:.3g} d_p) but {} (not "
                           "within {:g} %); {}{}",
                           kBlocksWidth, a.w_max / d, halves, 100 * kRigidTolerance, heights, failed);
  } else if (a.fitted_rows < need) {
    a.reason = fmt::format("W < {:g} d_p and {}, but only {}: at least {} are needed to call it "
                           "blocks{}",
                           kBlocksWidth, halves, heights, need, failed);
  } else {
    a.regime = Regime::blocks;
    a.reason = fmt::format("W < {:g} d_p at every fitted height (largest {:.3g} d_p), {}; {}{}",
                           kBlocksWidth, a.w_max / d, halves, heights, failed);
  }
  return a;
}

void measure_heave(RegimeAnalysis& a, const std::vector<double>& strip_y,
                   const std::vector<double>& z_surf, const std::vector<double>& t, double t0,
                   double t1) {
  const std::size_t ns = strip_y.size();
  if (ns < 2 || z_surf.size() != ns * t.size())
    throw std::invalid_argument(fmt::format(
        "measure_heave: {} strips and {} samples but {} profile values", ns, t.size(), z_surf.size()));
  a.heave = Heave{};
  a.heap = Heap{};
  // The samples: those inside [t0, t1] (to rounding), else the last one.
  const double eps = 1e-9 * std::max({1.0, std::abs(t0), std::abs(t1)});
  std::vector<std::size_t> samples;
  for (std::size_t s = 0; s < t.size(); ++s)
    if (t[s] >= t0 - eps && t[s] <= t1 + eps) samples.push_back(s);
  if (samples.empty() && !t.empty()) samples.push_back(t.size() - 1);
  a.strip_y = strip_y;
  a.z_surf.assign(ns, kNaN);
  for (std::size_t j = 0; j < ns; ++j) {
    double sum = 0;
    int n = 0;
    for (std::size_t s : samples)
      if (std::isfinite(z_surf[s * ns + j])) sum += z_surf[s * ns + j], ++n;
    if (n > 0) a.z_surf[j] = sum / n;
  }
  a.heave.samples = a.heap.samples = static_cast<int>(samples.size());
  if (samples.empty()) {
    a.heave.why = a.heap.why = "no surface samples";
    return;
  }
  if (a.top < 0) {
    a.heave.why = a.heap.why = "no fitted band height to measure it over";
    return;
  }
  const double d = a.d_p, y_c = a.rows[static_cast<std::size_t>(a.top)].y_c;
  const double w = a.rows[static_cast<std::size_t>(a.top)].w;
  const double h = strip_y[1] - strip_y[0];
  const double lo = strip_y.front() - 0.5 * h, hi = strip_y.back() + 0.5 * h;
  const double central = kHeapCentralFraction * (hi - lo);  // L_y / 4
  std::vector<std::size_t> band, flank, inner, outer;
  for (std::size_t j = 0; j < ns; ++j) {
    const double dist = std::abs(strip_y[j] - y_c);
    const bool profiled = strip_y[j] >= lo + 2 * d && strip_y[j] <= hi - 2 * d;
    if (dist <= std::max(w, d)) band.push_back(j);
    if (dist >= 2 * w + 2 * d && profiled) flank.push_back(j);
    if (profiled) (dist <= central ? inner : outer).push_back(j);
  }
  if (band.size() < 2) {  // the two strips nearest y_c
    std::vector<std::size_t> order(ns);
    for (std::size_t j = 0; j < ns; ++j) order[j] = j;
    std::stable_sort(order.begin(), order.end(), [&](std::size_t p, std::size_t q) {
      return std::abs(strip_y[p] - y_c) < std::abs(strip_y[q] - y_c);
    });
    band.assign(order.begin(), order.begin() + 2);
  }
  // The difference of the mean z_surf over `in` and over `out` in each sample, block-averaged;
  // nullopt when no sample has both.
  auto difference =
      [&](const std::vector<std::size_t>& in,
          const std::vector<std::size_t>& out) -> std::optional<std::pair<StationaryValue, int>> {
    std::vector<double> ts, hs;
    for (std::size_t s : samples) {
      auto mean_over = [&](const std::vector<std::size_t>& strips) {
        double sum = 0;
        int n = 0;
        for (std::size_t j : strips)
          if (std::isfinite(z_surf[s * ns + j])) sum += z_surf[s * ns + j], ++n;
        return n > 0 ? sum / n : kNaN;
      };
      const double v = mean_over(in) - mean_over(out);
      if (std::isfinite(v)) ts.push_back(t[s]), hs.push_back(v);
    }
    if (hs.empty()) return std::nullopt;
    return std::make_pair(stationary_value(ts, hs, ts.front()), static_cast<int>(hs.size()));
  };

  a.heave.band_strips = static_cast<int>(band.size());
  a.heave.flank_strips = static_cast<int>(flank.size());
  if (flank.size() < 2) {
    a.heave.why = fmt::format(
        "cell too narrow: {} flank strips ≥ 2W + 2 d_p = {:.3g} d_p from y_c and 2 d_p from the "
        "walls (2 needed)",
        flank.size(), (2 * w + 2 * d) / d);
  } else if (const auto sv = difference(band, flank)) {
    a.heave.ok = true;
    a.heave.heave = sv->first.mean;
    a.heave.se = sv->first.se;
    a.heave.samples = sv->second;
  } else {
    a.heave.why = "the band or flank strips are empty in every sample";
  }

  a.heap.central_strips = static_cast<int>(inner.size());
  a.heap.outer_strips = static_cast<int>(outer.size());
  if (inner.size() < 2 || outer.size() < 2) {
    a.heap.why = fmt::format(
        "cell too narrow: {} central and {} outer strips (split at L_y/4 = {:.3g} d_p from y_c, "
        "2 d_p from the walls; 2 of each needed)",
        inner.size(), outer.size(), central / d);
  } else if (const auto sv = difference(inner, outer)) {
    a.heap.ok = true;
    a.heap.heap = sv->first.mean;
    a.heap.se = sv->first.se;
    a.heap.samples = sv->second;
  } else {
    a.heap.why = "the central or outer strips are empty in every sample";
  }
}

bool read_regime(const std::string& file, RegimeAnalysis& out, std::string& why) {
  const RunRecord rec = RunRecord::open(file);
  const int last = rec.field_window();  // the window of the results (run/run_record.hpp)
  if (last < 0 || !rec.has_field(last, "vx")) {
    why = "no field window with v_x (no [output.fields])";
    return false;
  }
  RegimeField f;
  if (const auto v = rec.scalars().v_shear) {
    f.v_shear = *v;
  } else {
    why = "no /cell v_shear: not a shear-cell run";
    return false;
  }
  if (rec.has("/scene/text")) {
    try {
      const toml::table t = toml::parse(rec.scene_text());
      const auto lo = t["cell"]["diameter_min"].value<double>();
      const auto hi = t["cell"]["diameter_max"].value<double>();
      if (lo && hi) f.d_p = 0.5 * (*lo + *hi);
    } catch (const toml::parse_error&) {
    }
  }
  if (!(f.d_p > 0)) {
    why = "no [cell] diameters in /scene/text";
    return false;
  }
  const std::string p = RunRecord::field_window_path(last);
  f.phi = rec.field(last, "phi");
  f.vx = rec.field(last, "vx");
  f.y = rec.field(last, "y");
  f.z = rec.field(last, "z");
  try {
    out = classify_regime(f);
  } catch (const std::invalid_argument& e) {
    why = fmt::format("{}: {}", p, e.what());
    return false;
  }
  const auto surface = rec.surface();
  if (!surface) {
    out.heave.why = out.heap.why = "no surface profile (no [output.series])";
    return true;
  }
  const RunRecord::Table series = *rec.series();
  std::vector<double> t;
  for (std::size_t i = 0; series.cols > 0 && i + series.cols <= series.rows.size(); i += series.cols)
    t.push_back(series.rows[i]);
  try {
    measure_heave(out, surface->strip_y, surface->z_surf, t, rec.field_attribute(last, "t0"),
                  rec.field_attribute(last, "t1"));
  } catch (const std::invalid_argument& e) {
    out.heave = Heave{};
    out.heap = Heap{};
    out.heave.why = out.heap.why = e.what();
  }
  return true;
}

void add_regime_results(const RegimeAnalysis& a, std::map<std::string, double>& r) {
  const double d = a.d_p;
  auto put = [&](const char* key, double v) {
    if (std::isfinite(v)) r[key] = v;
  };
  put("band_heights_bed", a.bed_rows);
  put("band_heights_fitted", a.fitted_rows);
  auto row = [&](int i, const char* z, const char* c, const char* w, const char* w_se) {
    if (i < 0) return;
    const BandRowFit& f = a.rows[static_cast<std::size_t>(i)];
    put(z, f.z / d);
    put(c, (f.y_c - a.split) / d);
    put(w, f.w / d);
    put(w_se, f.w_se / d);
  };
  row(a.top, "band_z_top_dp", "band_center_top_dp", "band_width_top_dp", "band_width_top_se_dp");
  row(a.mid, "band_z_mid_dp", "band_center_mid_dp", "band_width_mid_dp", "band_width_mid_se_dp");
  put("band_width_max_dp", a.w_max / d);
  put("half_a_speed_ratio", a.half_a);
  put("half_b_speed_ratio", a.half_b);
  if (a.heave.ok) {
    put("heave_dp", a.heave.heave / d);
    put("heave_se_dp", a.heave.se / d);
  }
  if (a.heap.ok) {
    put("heap_dp", a.heap.heap / d);
    put("heap_se_dp", a.heap.se / d);
  }
  r["regime"] = static_cast<int>(a.regime);
}

}  // namespace wetdem
