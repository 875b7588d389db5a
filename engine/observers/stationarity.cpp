#include "engine/observers/stationarity.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace wetdem {
namespace {

FieldGrid cell_grid(const Scene& s) {
  const double d = 0.5 * (s.cell->diameter_min + s.cell->diameter_max);
  FieldGrid g;
  g.lx = s.domain_max.x - s.domain_min.x;
  g.ny = std::max(1, static_cast<int>((s.domain_max.y - s.domain_min.y) / d));
  g.nz = std::max(1, static_cast<int>((s.domain_max.z - s.domain_min.z) / d));
  g.y0 = s.domain_min.y;
  g.z0 = s.domain_min.z;
  g.dy = (s.domain_max.y - s.domain_min.y) / g.ny;
  g.dz = (s.domain_max.z - s.domain_min.z) / g.nz;
  return g;
}

// max - min of the values whose time lies in [t0, t1]; NaN when fewer than two.
double spread(const std::vector<double>& t, const std::vector<double>& v, double t0, double t1) {
  double lo = std::numeric_limits<double>::max(), hi = -lo;
  int n = 0;
  for (std::size_t k = 0; k < t.size(); ++k)
    if (t[k] >= t0 && t[k] <= t1 && std::isfinite(v[k])) {
      lo = std::min(lo, v[k]);
      hi = std::max(hi, v[k]);
      ++n;
    }
  return n >= 2 ? hi - lo : std::nan("");
}

}  // namespace

StationarityMonitor::StationarityMonitor(const Scene& scene, double dt)
    : spec_(*scene.stop_when_stationary), grid_(cell_grid(scene)), block_(grid_) {
  block_steps_ = std::max(1L, std::lround(std::min(0.25 * spec_.window / dt, 9e15)));  // lround in range
  sample_steps_ = std::max(1L, block_steps_ / 10);
}

void StationarityMonitor::add_surface_sample(double t, double a_over_a0) {
  a_t_.push_back(t);
  a_.push_back(a_over_a0);
}

void StationarityMonitor::after_step(long k, const System& sys) {
  if (k % sample_steps_ == 0) block_.add_sample(sys.particles());
  if (k % block_steps_ != 0) return;
  const std::vector<double> phi = block_.phi();
  const std::vector<std::uint8_t> band = shear_band(strain_rate(block_.velocity(0), grid_), grid_);
  double sum = 0;
  int n = 0;
  for (std::size_t c = 0; c < band.size(); ++c)
    if (band[c] && std::isfinite(phi[c])) sum += phi[c], ++n;
  block_t_.push_back(sys.time());
  block_phi_.push_back(n > 0 ? sum / n : std::nan(""));
  block_ = FieldAccumulator(grid_);
  check(sys.time());
}

void StationarityMonitor::check(double t) {
  if (stationary_ || t < spec_.window) return;
  const double eps = 1e-9 * spec_.window;
  const double t0 = t - spec_.window - eps;
  // The band φ of the blocks that end inside the window (the first of them started before it).
  const double sa = spread(a_t_, a_, t0, t + eps);
  const double sp = spread(block_t_, block_phi_, t0 + 0.25 * spec_.window, t + eps);
  if (sa <= spec_.tolerance && sp <= spec_.tolerance) {
    stationary_ = true;
    at_ = t;
    reason_ = fmt::format(
        "stationary: over the last {} s of shear A/A0 varied by {:.3g} and the band's mean phi by "
        "{:.3g}, both within the tolerance {}",
        spec_.window, sa, sp, spec_.tolerance);
  }
}

}  // namespace wetdem

namespace wetdem {

void StationarityMonitor::save_state(StateArchive& ar, const std::string& prefix) const {
  block_.save_state(ar, prefix + "block/");
  ar.put(prefix + "a_t", a_t_);
  ar.put(prefix + "a", a_);
  ar.put(prefix + "block_t", block_t_);
  ar.put(prefix + "block_phi", block_phi_);
  ar.put(prefix + "stationary", stationary_ ? 1.0 : 0.0);
  ar.put(prefix + "at", at_);
  ar.put_string(prefix + "reason", reason_);
}

void StationarityMonitor::restore_state(const StateArchive& ar, const std::string& prefix) {
  block_.restore_state(ar, prefix + "block/");
  a_t_ = ar.get(prefix + "a_t");
  a_ = ar.get(prefix + "a");
  block_t_ = ar.get(prefix + "block_t");
  block_phi_ = ar.get(prefix + "block_phi");
  stationary_ = ar.scalar(prefix + "stationary") != 0;
  at_ = ar.scalar(prefix + "at");
  reason_ = ar.string(prefix + "reason");
}

}  // namespace wetdem
