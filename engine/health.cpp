#include "engine/health.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "engine/contact/willett.hpp"

namespace wetdem {

namespace {

bool finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// The speed a bridge gives two of the smallest particles of a material pair pulling them together
// from rupture to contact at F_max: (1/2) m* v^2 = F_max s_c. A bound (the pull falls with the gap).
double bridge_speed(const System& sys) {
  const Particles& p = sys.particles();
  const PairTable& table = sys.pair_table();
  std::vector<double> m_min(static_cast<std::size_t>(table.n), 0), r_min(m_min.size(), 0);
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.fixed[i]) continue;
    const auto k = static_cast<std::size_t>(p.material[i]);
    if (m_min[k] == 0 || p.m[i] < m_min[k]) m_min[k] = p.m[i], r_min[k] = p.r[i];
  }
  double v = 0;
  for (int a = 0; a < table.n; ++a)
    for (int b = 0; b < table.n; ++b) {
      const PairParams& pp = table(a, b);
      if (!pp.bridges() || m_min[a] == 0 || m_min[b] == 0) continue;
      const double r_star = r_min[a] * r_min[b] / (r_min[a] + r_min[b]);
      const double f_max = WillettBridge::f_max(2.0 * r_star, pp.gamma_cos_theta);
      const double m_star = m_min[a] * m_min[b] / (m_min[a] + m_min[b]);
      v = std::max(v, std::sqrt(2.0 * f_max * pp.s_c / m_star));
    }
  for (const Wall& w : sys.walls())
    for (int a = 0; a < table.n; ++a) {
      const PairParams& pp = w.params[static_cast<std::size_t>(a)];
      if (!pp.bridges() || m_min[a] == 0) continue;
      const double f_max = WillettBridge::f_max(2.0 * r_min[a], pp.gamma_cos_theta);
      v = std::max(v, std::sqrt(2.0 * f_max * pp.s_c / m_min[a]));
    }
  return v;
}

}  // namespace

HealthGuard::HealthGuard(const Scene& scene, const System& sys, double dt,
                         std::optional<double> phase_speed)
    : scene_(scene), dt_(dt) {
  const TimestepBound tb = stability_bound(scene, phase_speed);
  bound_ = tb.bound;
  limit_ = tb.limit;
  t_c_ = tb.t_c_min;
  // The scene's sources of speed: what the time-step bound uses (free fall over the scene, the
  // walls, the initial velocities, or the phase's speed) and the bridges.
  const TimestepBound own = phase_speed ? stability_bound(scene) : tb;  // the same without a phase speed
  // Elastic energy stored at the start (grains inserted overlapping) can all become the
  // lightest grain's kinetic energy.
  const Particles& p = sys.particles();
  double m_min = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!p.fixed[i] && (m_min == 0 || p.m[i] < m_min)) m_min = p.m[i];
  const double v_elastic = m_min > 0 ? std::sqrt(2.0 * sys.energy().elastic / m_min) : 0.0;
  const double v_char = std::max({tb.speed, own.speed, bridge_speed(sys), v_elastic});
  speed_limit_ = kSpeedFactor * v_char;
  bool work = sys.has_capillary();
  for (const Wall& w : sys.walls()) work = work || norm2(w.velocity) > 0;
  double mass = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.fixed[i]) work = work || norm2(p.v[i]) > 0 || norm2(p.w[i]) > 0;
    else mass += p.m[i];
  }
  energy_check_ = !work;
  energy_scale_ = 0.5 * mass * v_char * v_char;
}

std::string HealthGuard::cause() const {
  if (dt_ > limit_)
    return fmt::format("the time step {:.3g} s is above the time-step limit {:.3g} s (t_c,min/{:g})",
                       dt_, limit_, kMinStepsPerCollision);
  return fmt::format(
      "likely cause: a time step too large for these contacts ({:.3g} s = t_c,min/{:.3g}; the default "
      "is {:.3g} s = t_c,min/{:g}), or particles inserted overlapping",
      dt_, t_c_ / dt_, bound_, kStepsPerCollision);
}

std::optional<std::string> HealthGuard::check(const System& sys) {
  const Particles& p = sys.particles();
  const double t = sys.time();
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!finite(p.x[i]) || !finite(p.v[i]) || !finite(p.w[i]))
      return fmt::format("diverged: particle {} has a non-finite position, velocity or angular velocity at "
                         "t = {:.6g} s; {}",
                         p.id[i], t, cause());
  // A lost grain first: through a wall it also overlaps it, and "left the cell" says more.
  // Bed centres stay inside the side walls and above the floor; one diameter of slack for the
  // overlap a fast contact may reach. The top is open.
  if (scene_.cell) {
    const double slack = scene_.cell->diameter_max;
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.fixed[i]) continue;
      const Vec3& x = p.x[i];
      if (x.y < scene_.domain_min.y - slack || x.y > scene_.domain_max.y + slack ||
          x.z < scene_.domain_min.z - slack)
        return fmt::format("particle {} left the cell at t = {:.6g} s (y = {:.6g} m, z = {:.6g} m; the cell is "
                           "0 <= y <= {:.6g} m above z = {:.6g} m)",
                           p.id[i], t, x.y, x.z, scene_.domain_max.y, scene_.domain_min.z);
    }
  }
  const Overlap o = sys.largest_overlap();
  if (o.ratio > kMaxOverlap) {
    const std::string what = o.wall >= 0 ? fmt::format("particle {} and wall {}", o.id_i, o.wall)
                                         : fmt::format("particles {} and {}", o.id_i, o.id_j);
    return fmt::format("unstable: {} overlap by {:.3g} of the smaller radius at t = {:.6g} s (the limit is "
                       "{:g}); {}",
                       what, o.ratio, t, kMaxOverlap, cause());
  }
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.fixed[i]) continue;
    const double v = norm(p.v[i]) + norm(p.w[i]) * p.r[i];
    if (v > speed_limit_)
      return fmt::format("unstable: particle {} moves at {:.3g} m/s at t = {:.6g} s, more than {:g} times the "
                         "fastest speed gravity, the walls, the bridges, the initial velocities and overlaps can give "
                         "({:.3g} m/s); {}",
                         p.id[i], v, t, kSpeedFactor, speed_limit_ / kSpeedFactor, cause());
  }
  if (energy_check_) {
    const double e = sys.energy().total();
    if (!energy_start_) {
      energy_start_ = e;
      time_start_ = t;
    } else if (e - *energy_start_ > kEnergyRise * energy_scale_) {
      return fmt::format("unstable: the energy grew by {:.3g} J from t = {:.6g} s to {:.6g} s without work input "
                         "(walls at rest, no bridges), more than {:g} of the scene's energy scale {:.3g} J; {}",
                         e - *energy_start_, time_start_, t, kEnergyRise, energy_scale_, cause());
    }
  }
  return std::nullopt;
}

std::optional<std::string> find_failure(const System& sys, const Scene& scene) {
  // A cell past deposition runs at the shear step, whose bound is that of the wall speed.
  const bool shear = scene.cell && sys.dt() == scene.dt && sys.dt() != scene.cell->deposition_dt;
  HealthGuard guard(scene, sys, sys.dt(),
                    shear ? std::optional<double>(scene.cell->v_shear) : std::nullopt);
  return guard.check(sys);
}

}  // namespace wetdem
