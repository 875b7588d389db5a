#include "study/results.hpp"

#include <fmt/format.h>
#include <gsl/gsl_statistics_double.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <vector>

#include "engine/cell.hpp"
#include "engine/observers/fields.hpp"
#include "run/run_record.hpp"
#include "study/analysis.hpp"
#include "study/regime.hpp"

namespace wetdem {

int last_field_window(const std::string& file) { return RunRecord::open(file).field_window(); }

std::vector<std::size_t> BandBulk::cells(BandSelection selection) const {
  std::vector<std::size_t> out;
  std::vector<std::uint8_t> mask;
  if (selection == BandSelection::phi_bulk && !y.empty() && phi.size() == y.size() * z.size()) {
    FieldGrid g;
    g.ny = static_cast<int>(y.size());
    g.nz = static_cast<int>(z.size());
    g.dy = y.size() > 1 ? y[1] - y[0] : 1.0;
    g.dz = z.size() > 1 ? z[1] - z[0] : 1.0;
    g.y0 = y.front() - 0.5 * g.dy;
    g.z0 = z.front() - 0.5 * g.dz;
    g.lx = 1.0;  // not used by the mask
    mask = bulk_cells(phi, g);
  }
  for (std::size_t c = 0; c < phi.size() && c < band.size(); ++c) {
    if (band[c] == 0 || !std::isfinite(phi[c])) continue;
    if (selection == BandSelection::geometric_bulk && !(c < bulk.size() && bulk[c])) continue;
    if (selection == BandSelection::phi_bulk && !(c < mask.size() && mask[c])) continue;
    out.push_back(c);
  }
  return out;
}

std::vector<double> band_fit_pairs(const std::string& file, int k, const BandBulk& b) {
  const RunRecord rec = RunRecord::open(file);
  if (b.stored && rec.has_field(k, "band_pairs")) return rec.field(k, "band_pairs");
  std::vector<double> pairs;
  for (std::size_t c : b.cells(BandSelection::geometric_bulk))
    if (c < b.bo_local.size() && std::isfinite(b.bo_local[c]))
      pairs.insert(pairs.end(), {b.bo_local[c], b.phi[c]});
  return pairs;
}

BandBulk read_band_bulk(const std::string& file, int k) {
  const RunRecord rec = RunRecord::open(file);
  BandBulk b;
  b.phi = rec.field(k, "phi");
  b.band = rec.field(k, "band");
  if (rec.has_field(k, "bo_local")) b.bo_local = rec.field(k, "bo_local");
  const std::string p = RunRecord::field_window_path(k);
  if (!rec.has_field(k, "y") || !rec.has_field(k, "z")) {
    b.why = fmt::format("{} has no cell centres y, z", p);
    return b;
  }
  b.y = rec.field(k, "y");
  b.z = rec.field(k, "z");
  if (b.y.empty() || b.z.empty() || b.phi.size() != b.y.size() * b.z.size()) {
    b.why = fmt::format("{}/phi does not match its y and z", p);
    return b;
  }
  const auto attrs = rec.field_string_attributes(k);
  const auto kind = attrs.find("band_pairs_cells");
  if (kind != attrs.end() && kind->second == kBandPairsGeometric && rec.has_field(k, "bulk") &&
      rec.has_field(k, "z_surf")) {
    const std::vector<double> mask = rec.field(k, "bulk");
    b.bulk.assign(mask.begin(), mask.end());
    b.z_surf = rec.field(k, "z_surf");
    BulkGeometry& geo = b.geometry;
    geo.d_mean = rec.field_attribute(k, "bulk_d_mean");
    geo.floor_top = rec.field_attribute(k, "bulk_floor_top");
    geo.wall_lo = rec.field_attribute(k, "bulk_wall_lo");
    geo.wall_hi = rec.field_attribute(k, "bulk_wall_hi");
    geo.above_floor_dp = rec.field_attribute(k, "bulk_above_floor_dp");
    geo.below_surface_dp = rec.field_attribute(k, "bulk_below_surface_dp");
    geo.from_wall_dp = rec.field_attribute(k, "bulk_from_wall_dp");
    b.stored = true;
    if (b.bulk.size() != b.phi.size()) {
      b.bulk.clear();
      b.why = fmt::format("{}/bulk does not match its grid", p);
    }
    return b;
  }
  // Written before the mask: recompute it as wetdem run now writes it (run/observers.cpp).
  double d_min = 0, d_max = 0;
  if (rec.has("/scene/text")) {
    try {
      const toml::table t = toml::parse(rec.scene_text());
      d_min = t["cell"]["diameter_min"].value_or(0.0);
      d_max = t["cell"]["diameter_max"].value_or(0.0);
    } catch (const toml::parse_error&) {
    }
  }
  const auto surface = rec.surface();
  if (!(d_min > 0 && d_max > 0)) {
    b.why = "no [cell] diameters in /scene/text: not a shear-cell run";
    return b;
  }
  if (!surface) {
    b.why = "no surface profile (no [output.series])";
    return b;
  }
  FieldGrid g;
  g.ny = static_cast<int>(b.y.size());
  g.nz = static_cast<int>(b.z.size());
  g.dy = b.y.size() > 1 ? b.y[1] - b.y[0] : 0.5 * (d_min + d_max);
  g.dz = b.z.size() > 1 ? b.z[1] - b.z[0] : 0.5 * (d_min + d_max);
  g.y0 = b.y.front() - 0.5 * g.dy;
  g.z0 = b.z.front() - 0.5 * g.dz;
  g.lx = 1.0;  // not used by the mask
  // /cell glued_particles: rough walls glue grains on the floor and the side walls
  // (engine/cell.hpp glued_layer_depth); the cell's domain is [0, Ly] x [0, Lz] in (y, z), which
  // the field grid fills (engine/scene_reader.cpp, fields.hpp scene_field_grid). Without the
  // record: rough, the default, whose margins are the larger.
  CellSpec spec;
  spec.diameter_max = d_max;
  spec.rough_walls = rec.scalars().glued_particles.value_or(1) > 0;
  const double depth = glued_layer_depth(spec);
  BulkGeometry& geo = b.geometry;
  geo.d_mean = 0.5 * (d_min + d_max);
  geo.floor_top = g.z0 + depth;
  geo.wall_lo = g.y0 + depth;
  geo.wall_hi = g.y0 + g.ny * g.dy - depth;
  const RunRecord::Table series = *rec.series();
  std::vector<double> t;
  for (std::size_t i = 0; series.cols > 0 && i + series.cols <= series.rows.size();
       i += series.cols)
    t.push_back(series.rows[i]);
  try {
    b.z_surf = window_surface(surface->strip_y, surface->z_surf, t, rec.field_attribute(k, "t0"),
                              rec.field_attribute(k, "t1"), g);
    b.bulk = geometric_bulk_cells(g, geo, b.z_surf);
  } catch (const std::invalid_argument& e) {
    b.bulk.clear();
    b.why = fmt::format("{}: {}", p, e.what());
  }
  return b;
}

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

  // The field window of the results (RunRecord::field_window): the band, and its bulk.
  const int last = rec.field_window();
  if (last >= 0) {
    const BandBulk b = read_band_bulk(file, last);
    const std::vector<std::size_t> all = b.cells(BandSelection::all_band);
    double sum = 0;
    for (std::size_t c : all) sum += b.phi[c];
    r["band_cells"] = static_cast<double>(all.size());
    if (!all.empty()) r["band_phi_all"] = sum / static_cast<double>(all.size());
    if (!b.bulk.empty()) {
      const std::vector<std::size_t> bulk = b.cells(BandSelection::geometric_bulk);
      r["band_bulk_cells"] = static_cast<double>(bulk.size());
      std::vector<double> bo;
      sum = 0;
      for (std::size_t c : bulk) {
        sum += b.phi[c];
        if (c < b.bo_local.size() && std::isfinite(b.bo_local[c])) bo.push_back(b.bo_local[c]);
      }
      if (!bulk.empty()) r["band_phi"] = sum / static_cast<double>(bulk.size());
      if (!bo.empty()) {
        std::sort(bo.begin(), bo.end());
        r["band_bo_local"] = gsl_stats_median_from_sorted_data(bo.data(), 1, bo.size());
      }
    }
  }
  // The regime: band fit per height, heave and heap, band or blocks (study/regime.hpp).
  RegimeAnalysis regime;
  std::string no_regime;
  if (read_regime(file, regime, no_regime)) add_regime_results(regime, r);
  return r;
}

}  // namespace wetdem
