#include "study/results.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <vector>

#include "db/run_file.hpp"
#include "study/analysis.hpp"
#include "study/regime.hpp"

namespace wetdem {
namespace {

std::optional<double> attribute(const std::string& file, const std::string& object,
                                const std::string& name) {
  try {
    return read_attribute(file, object, name);
  } catch (const std::runtime_error&) {
    return std::nullopt;  // absent: the run has no such record
  }
}

}  // namespace

int last_field_window(const std::string& file) {
  const std::vector<std::string> datasets = list_datasets(file);
  auto has = [&](const std::string& d) { return std::binary_search(datasets.begin(), datasets.end(), d); };
  const double shear_time = attribute(file, "/stats", "simulated_shear_time").value_or(std::nan(""));
  int last = -1, last_sampled = -1, last_complete = -1;
  for (int k = 0; has(fmt::format("/fields/{}/phi", k)); ++k) {
    const std::string p = fmt::format("/fields/{}", k);
    last = k;
    if (attribute(file, p, "samples").value_or(1) <= 0) continue;
    last_sampled = k;
    // Complete: the run reached its end (a run stopped by stop_when_stationary may not).
    const auto t1 = attribute(file, p, "t1");
    if (!t1 || !std::isfinite(shear_time) || *t1 <= shear_time * (1 + 1e-12) + 1e-12) last_complete = k;
  }
  return last_complete >= 0 ? last_complete : last_sampled >= 0 ? last_sampled : last;
}

std::map<std::string, double> read_run_results(const std::string& file) {
  verify_run_file(file);  // a truncated or damaged file is an error, not a source of numbers
  std::map<std::string, double> r;
  const std::vector<std::string> datasets = list_datasets(file);
  auto has = [&](const std::string& d) {
    return std::binary_search(datasets.begin(), datasets.end(), d);
  };
  auto copy = [&](const std::string& object, const std::string& name, const std::string& key) {
    if (const auto v = attribute(file, object, name)) r[key] = *v;
  };
  copy("/stats", "simulated_shear_time", "shear_time");
  copy("/stats", "steps_run", "steps_run");
  copy("/stats", "wall_seconds", "wall_seconds");
  copy("/stats", "particle_steps_per_second", "particle_steps_per_second");
  copy("/stats", "particles", "mobile_particles");
  copy("/deposition", "duration", "deposition_time");
  copy("/deposition", "settled", "deposition_settled");
  copy("/stationarity", "stopped", "stationary_stop");
  copy("/stationarity", "time", "stationary_time");

  if (has("/series")) {
    std::size_t cols = 0;
    const std::vector<double> rows = read_table(file, "/series", cols);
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
      const StationaryValue s = stationary_value(t, a, 0.75 * t_end);
      r["A_over_A0_stationary"] = s.mean;
      r["A_over_A0_stationary_se"] = s.se;  // block averaging over 5 blocks (study/analysis.hpp)
    }
  }

  // The field window of the results (last_field_window).
  const int last = last_field_window(file);
  if (last >= 0) {
    const std::string p = fmt::format("/fields/{}", last);
    std::size_t cols = 0;
    const std::vector<double> phi = read_table(file, p + "/phi", cols);
    const std::vector<double> band = read_table(file, p + "/band", cols);
    const std::vector<double> bo = read_table(file, p + "/bo_local", cols);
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
