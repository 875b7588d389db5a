#include "study/results.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <vector>

#include "run/run_record.hpp"
#include "study/analysis.hpp"
#include "study/regime.hpp"

namespace wetdem {

int last_field_window(const std::string& file) { return RunRecord::open(file).field_window(); }

std::map<std::string, double> read_run_results(const std::string& file) {
  const RunRecord rec = RunRecord::open(file);
  rec.verify();  // a truncated or damaged file is an error, not a source of numbers
  std::map<std::string, double> r;
  const RunRecord::Scalars s = rec.scalars();
  auto copy = [&](const std::optional<double>& v, const std::string& key) {
    if (v) r[key] = *v;
  };
  copy(s.shear_time, "shear_time");
  copy(s.steps_run, "steps_run");
  copy(s.wall_seconds, "wall_seconds");
  copy(s.particle_steps_per_second, "particle_steps_per_second");
  copy(s.particles, "mobile_particles");
  copy(s.deposition_time, "deposition_time");
  copy(s.deposition_settled, "deposition_settled");
  copy(s.stationary_stop, "stationary_stop");
  copy(s.stationary_time, "stationary_time");
  copy(s.dt, "dt");
  copy(s.steps_per_collision, "steps_per_collision");  // t_c,min / dt of the shear

  if (const auto series = rec.series()) {
    const std::size_t cols = series->cols;
    const std::vector<double>& rows = series->rows;
    if (cols < 2) throw std::runtime_error(fmt::format("{}: /series has {} columns", file, cols));
    const std::size_t n = rows.size() / cols;
    if (n > 0) {
      // Columns t, A_over_A0, ... (CellSeries::columns()).
      const double t_end = rows[(n - 1) * cols];
      r["A_over_A0_final"] = rows[(n - 1) * cols + 1];
      std::vector<double> t(n), a(n);
      for (std::size_t i = 0; i < n; ++i) t[i] = rows[i * cols], a[i] = rows[i * cols + 1];
      // A run stopped by its stationarity monitor is stationary over its last window; the mean
      // over the last quarter is the same choice for runs that ran their full duration.
      const StationaryValue sv = stationary_value(t, a, 0.75 * t_end);
      r["A_over_A0_stationary"] = sv.mean;
      r["A_over_A0_stationary_se"] = sv.se;  // block averaging over 5 blocks (study/analysis.hpp)
    }
  }

  // The field window of the results (RunRecord::field_window).
  const int last = rec.field_window();
  if (last >= 0) {
    const std::vector<double> phi = rec.field(last, "phi");
    const std::vector<double> band = rec.field(last, "band");
    const std::vector<double> bo = rec.field(last, "bo_local");
    double sum_phi = 0, sum_bo = 0;
    int n_phi = 0, n_bo = 0;
    for (std::size_t c = 0; c < phi.size() && c < band.size(); ++c) {
      if (band[c] == 0 || !std::isfinite(phi[c])) continue;
      sum_phi += phi[c], ++n_phi;
      if (c < bo.size() && std::isfinite(bo[c])) sum_bo += bo[c], ++n_bo;
    }
    r["band_cells"] = n_phi;
    if (n_phi > 0) r["band_phi"] = sum_phi / n_phi;
    if (n_bo > 0) r["band_bo_local"] = sum_bo / n_bo;
  }
  // The regime: band fit per height, heave, band or blocks (study/regime.hpp).
  RegimeAnalysis regime;
  std::string no_regime;
  if (read_regime(file, regime, no_regime)) add_regime_results(regime, r);
  return r;
}

}  // namespace wetdem
