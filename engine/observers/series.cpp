#include "engine/observers/series.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace wetdem {

const std::vector<std::string>& CellSeries::columns() {
  static const std::vector<std::string> c{"t",           "A_over_A0",    "A",
                                          "kinetic_energy", "coordination", "bridges",
                                          "wall_force_a", "wall_force_b"};
  return c;
}

CellSeries::CellSeries(const Scene& scene, double dt)
    : glued_a_(scene.glued_a), glued_b_(scene.glued_b), wall_side_(scene.wall_side) {
  if (!scene.cell || !scene.series) throw std::invalid_argument("CellSeries needs [cell] and [output.series]");
  const CellSpec& c = *scene.cell;
  const double d_mean = 0.5 * (c.diameter_min + c.diameter_max);
  grid_.lx = scene.domain_max.x - scene.domain_min.x;
  // Rough walls: bed centres cannot come closer than the glued layer (d_max) to a side wall, and
  // the glued grains are not the bed's surface, so the profile spans the region between them.
  const double margin = c.rough_walls ? c.diameter_max : 0.0;
  grid_.y0 = scene.domain_min.y + margin;
  grid_.ly = scene.domain_max.y - scene.domain_min.y - 2.0 * margin;
  grid_.strips = scene.series->strips;
  grid_.bin_width = scene.series->bin_width_dp * d_mean;
  // An interval longer than any run (every = 1e300 s) samples at t = 0 only, not every step (the
  // out-of-range lround).
  every_steps_ = std::max(1L, std::lround(std::min(scene.series->every / dt, 9e15)));
}

double mean_coordination(const System& sys) {
  const Particles& p = sys.particles();
  const auto& nl = sys.neighbors();
  const auto& hist = sys.pair_history();
  double z = 0;
  for (std::size_t i = 0; i + 1 < nl.offset.size(); ++i)
    for (std::uint32_t k = nl.offset[i]; k < nl.offset[i + 1]; ++k) {
      if (!hist[k].touching) continue;
      z += !p.fixed[i];
      z += !p.fixed[nl.partner[k]];
    }
  const auto& wh = sys.wall_history();
  const std::size_t n = p.size();
  for (std::size_t k = 0; k < wh.size(); ++k) z += wh[k].touching && !p.fixed[k % n];
  const double mobile = static_cast<double>(sys.free_particles());
  return mobile > 0 ? z / mobile : 0.0;
}

void CellSeries::sample(const System& sys) {
  const SurfaceProfile prof = surface_profile(sys.particles(), grid_);
  if (samples_ == 0) {
    a0_ = prof.area;
    y_ = prof.y;
  }
  // x-force on each moving wall: its flat planes plus its glued grains (whose contact forces are
  // in particles().f; gravity has no x-component).
  double fa = 0, fb = 0;
  const auto& wf = sys.wall_forces();
  for (std::size_t w = 0; w < wf.size() && w < wall_side_.size(); ++w)
    (wall_side_[w] < 0 ? fa : fb) += wf[w].x;
  const Particles& p = sys.particles();
  for (std::int64_t id : glued_a_) fa += p.f[sys.index_of(id)].x;
  for (std::int64_t id : glued_b_) fb += p.f[sys.index_of(id)].x;
  rows_.insert(rows_.end(), {sys.time(), prof.area / a0_, prof.area, sys.kinetic_energy(),
                             mean_coordination(sys), static_cast<double>(sys.bridges()), fa, fb});
  profiles_.insert(profiles_.end(), prof.z_surf.begin(), prof.z_surf.end());
  ++samples_;
}

}  // namespace wetdem

namespace wetdem {

void CellSeries::save_state(StateArchive& ar, const std::string& prefix) const {
  ar.put(prefix + "a0", a0_);
  ar.put(prefix + "samples", static_cast<double>(samples_));
  ar.put(prefix + "rows", rows_);
  ar.put(prefix + "profiles", profiles_);
  ar.put(prefix + "y", y_);
}

void CellSeries::restore_state(const StateArchive& ar, const std::string& prefix) {
  a0_ = ar.scalar(prefix + "a0");
  samples_ = static_cast<std::size_t>(ar.scalar(prefix + "samples"));
  rows_ = ar.get(prefix + "rows");
  profiles_ = ar.get(prefix + "profiles");
  y_ = ar.get(prefix + "y");  // the strip centres, set by the first sample
  if (rows_.size() != samples_ * columns().size() || profiles_.size() != samples_ * y_.size())
    throw std::runtime_error("checkpoint: the series does not match this scene's [output.series]");
}

}  // namespace wetdem
