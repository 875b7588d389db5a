#include "engine/observers/fields.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "engine/cell.hpp"
#include "engine/observers/sphere_box.hpp"

namespace wetdem {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool finite_positive(double v) { return std::isfinite(v) && v > 0; }

void check_grid(const FieldGrid& g, const char* who) {
  if (!finite_positive(g.dy) || !finite_positive(g.dz) || !finite_positive(g.lx) ||
      !std::isfinite(g.y0) || !std::isfinite(g.z0) || g.ny < 1 || g.nz < 1)
    throw std::invalid_argument(std::string(who) +
                                ": need finite y0, z0, dy, dz, lx > 0 and ny, nz >= 1");
}

std::size_t cells(const FieldGrid& g) {
  return static_cast<std::size_t>(g.ny) * static_cast<std::size_t>(g.nz);
}

// Cell range [lo, hi] (clamped to [0, n-1], widened by one cell against rounding) that the
// interval [c - R, c + R] can touch; empty (lo > hi) if it misses the grid.
void cell_range(double c, double R, double o, double d, int n, int& lo, int& hi) {
  const double a = std::floor((c - R - o) / d) - 1, b = std::floor((c + R - o) / d) + 1;
  if (b < 0 || a > n - 1) {
    lo = 0, hi = -1;
    return;
  }
  lo = static_cast<int>(std::max(a, 0.0));
  hi = static_cast<int>(std::min(b, n - 1.0));
}

}  // namespace

SceneFieldGrid scene_field_grid(const Scene& s) {
  SceneFieldGrid out;
  double& d = out.d_mean;
  if (s.cell) {
    d = 0.5 * (s.cell->diameter_min + s.cell->diameter_max);
  } else {
    for (const auto& p : s.particles) d += 2.0 * p.radius;
    d /= static_cast<double>(std::max<std::size_t>(1, s.particles.size()));
  }
  const Vec3 lo = s.domain_min, hi = s.domain_max;
  const double cell = s.fields ? s.fields->cell_dp * d : d;
  // (1 + 1e-9): a domain of exactly n cells must not lose one to rounding. NaN (no extent or no
  // diameter) counts as one cell, and the reader refuses such a scene.
  const double ny = std::max(1.0, std::floor((hi.y - lo.y) / cell * (1 + 1e-9)));
  const double nz = std::max(1.0, std::floor((hi.z - lo.z) / cell * (1 + 1e-9)));
  out.cells = ny * nz;
  constexpr double kMaxInt = std::numeric_limits<int>::max();
  FieldGrid& g = out.grid;
  g.lx = hi.x - lo.x;
  g.ny = ny <= kMaxInt ? static_cast<int>(ny) : 0;
  g.nz = nz <= kMaxInt ? static_cast<int>(nz) : 0;
  g.y0 = lo.y;
  g.z0 = lo.z;
  g.dy = (hi.y - lo.y) / ny;
  g.dz = (hi.z - lo.z) / nz;
  return out;
}

FieldAccumulator::FieldAccumulator(const FieldGrid& g, double min_phi) : g_(g), min_phi_(min_phi) {
  check_grid(g, "FieldAccumulator");
  if (!(min_phi >= 0)) throw std::invalid_argument("FieldAccumulator: need min_phi >= 0");
  const std::size_t n = cells(g);
  vol_.assign(n, 0);
  mass_.assign(n, 0);
  for (auto& m : mom_) m.assign(n, 0);
  hits_.assign(n, 0);
  scratch_.assign(n, 0);
  sample_vol_.assign(n, 0);
}

void FieldAccumulator::add_sample(const Particles& p) {
  const int ny = g_.ny;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.fixed[i]) continue;
    const double R = p.r[i];
    const Vec3& c = p.x[i];
    if (!(R > 0) || !std::isfinite(c.y) || !std::isfinite(c.z)) continue;
    int j0, j1, k0, k1;
    cell_range(c.y, R, g_.y0, g_.dy, g_.ny, j0, j1);
    cell_range(c.z, R, g_.z0, g_.dz, g_.nz, k0, k1);
    if (j0 > j1 || k0 > k1) continue;
    // deposit_sphere_yz only writes cells inside the sphere's bounding square, all within
    // [j0, j1] x [k0, k1]; read them back and clear them, so the scratch stays zero between
    // particles at a cost of the bounding square, not of the grid.
    deposit_sphere_yz(c, R, g_.y0, g_.dy, g_.ny, g_.z0, g_.dz, g_.nz, scratch_);
    const double rho = p.m[i] / (4.0 / 3.0 * std::numbers::pi * R * R * R);
    const Vec3& v = p.v[i];
    for (int k = k0; k <= k1; ++k)
      for (int j = j0; j <= j1; ++j) {
        const std::size_t q = static_cast<std::size_t>(k) * ny + j;
        const double V = scratch_[q];
        if (V == 0) continue;
        scratch_[q] = 0;
        const double mV = rho * V;
        sample_vol_[q] += V;
        mass_[q] += mV;
        mom_[0][q] += mV * v.x;
        mom_[1][q] += mV * v.y;
        mom_[2][q] += mV * v.z;
      }
  }
  for (std::size_t q = 0; q < sample_vol_.size(); ++q) {
    vol_[q] += sample_vol_[q];
    if (sample_vol_[q] > 0) hits_[q] += 1;
    sample_vol_[q] = 0;
  }
  ++samples_;
}

std::vector<double> FieldAccumulator::phi() const {
  std::vector<double> out(vol_.size(), kNaN);
  if (samples_ == 0) return out;
  const double scale = 1 / (g_.lx * g_.dy * g_.dz * static_cast<double>(samples_));
  for (std::size_t q = 0; q < out.size(); ++q) out[q] = vol_[q] * scale;
  return out;
}

std::vector<double> FieldAccumulator::velocity(int axis) const {
  if (axis < 0 || axis > 2) throw std::out_of_range("FieldAccumulator::velocity: axis not 0, 1, 2");
  std::vector<double> out(vol_.size(), kNaN);
  if (samples_ == 0) return out;
  const std::vector<double> f = phi();
  const std::vector<double>& mom = mom_[axis];
  for (std::size_t q = 0; q < out.size(); ++q)
    if (f[q] >= min_phi_ && mass_[q] > 0) out[q] = mom[q] / mass_[q];
  return out;
}

std::vector<double> FieldAccumulator::mass_samples() const { return hits_; }

std::vector<double> strain_rate(const std::vector<double>& vx, const FieldGrid& g) {
  check_grid(g, "strain_rate");
  if (vx.size() != cells(g)) throw std::invalid_argument("strain_rate: vx.size() != ny * nz");
  const int ny = g.ny, nz = g.nz;
  std::vector<double> out(vx.size(), kNaN);
  if (ny < 2 || nz < 2) return out;
  const auto at = [&](int k, int j) { return vx[static_cast<std::size_t>(k) * ny + j]; };
  // Derivative along one index: central inside, one-sided at the two ends.
  const auto diff = [](double lo, double hi, double span) { return (hi - lo) / span; };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      double gy, gz;
      if (j == 0) gy = diff(at(k, 0), at(k, 1), g.dy);
      else if (j == ny - 1) gy = diff(at(k, ny - 2), at(k, ny - 1), g.dy);
      else gy = diff(at(k, j - 1), at(k, j + 1), 2 * g.dy);
      if (k == 0) gz = diff(at(0, j), at(1, j), g.dz);
      else if (k == nz - 1) gz = diff(at(nz - 2, j), at(nz - 1, j), g.dz);
      else gz = diff(at(k - 1, j), at(k + 1, j), 2 * g.dz);
      // A NaN neighbour makes gy or gz NaN, and with it the result (hypot(inf, NaN) would be
      // inf, so no hypot). A NaN (empty) cell stays NaN even where its central stencil skips it.
      const std::size_t q = static_cast<std::size_t>(k) * ny + j;
      out[q] = std::isnan(vx[q]) ? kNaN : 0.5 * std::sqrt(gy * gy + gz * gz);
    }
  return out;
}

std::vector<std::uint8_t> bulk_cells(const std::vector<double>& phi, const FieldGrid& g, double fraction) {
  check_grid(g, "bulk_cells");
  if (phi.size() != cells(g)) throw std::invalid_argument("bulk_cells: phi.size() != ny * nz");
  std::vector<double> held;
  for (double v : phi)
    if (v > 0) held.push_back(v);  // NaN fails the test
  std::vector<std::uint8_t> bulk(phi.size(), 0);
  if (held.empty()) return bulk;
  std::nth_element(held.begin(), held.begin() + static_cast<std::ptrdiff_t>(held.size() / 2), held.end());
  const double threshold = fraction * held[held.size() / 2];
  const auto ny = static_cast<std::size_t>(g.ny);
  auto dense = [&](std::size_t c) { return phi[c] >= threshold; };  // NaN: false
  for (int k = 1; k + 1 < g.nz; ++k)
    for (std::size_t j = 0; j < ny; ++j) {
      const std::size_t c = static_cast<std::size_t>(k) * ny + j;
      bulk[c] = dense(c) && dense(c - ny) && dense(c + ny);
    }
  return bulk;
}

std::vector<std::uint8_t> geometric_bulk_cells(const FieldGrid& g, const BulkGeometry& b,
                                               const std::vector<double>& z_surf) {
  check_grid(g, "geometric_bulk_cells");
  if (z_surf.size() != static_cast<std::size_t>(g.ny))
    throw std::invalid_argument("geometric_bulk_cells: z_surf.size() != ny");
  const auto margin = [](double m) { return std::isfinite(m) && m >= 0; };
  if (!finite_positive(b.d_mean) || !margin(b.above_floor_dp) || !margin(b.below_surface_dp) ||
      !margin(b.from_wall_dp))
    throw std::invalid_argument(
        "geometric_bulk_cells: need d_mean > 0 and finite, non-negative margins");
  const auto ny = static_cast<std::size_t>(g.ny);
  std::vector<std::uint8_t> bulk(cells(g), 0);
  // Every bound inclusive to rounding (1e-9 d_mean), so that a centre exactly on one counts.
  const double d = b.d_mean, eps = 1e-9 * d;
  const double z_lo = b.floor_top + b.above_floor_dp * d - eps;  // NaN floor: no cell passes
  const double y_lo = b.wall_lo + b.from_wall_dp * d - eps,
               y_hi = b.wall_hi - b.from_wall_dp * d + eps;
  for (std::size_t j = 0; j < ny; ++j) {
    const double yc = g.y0 + (static_cast<double>(j) + 0.5) * g.dy;
    if (!(yc >= y_lo && yc <= y_hi)) continue;
    const double z_hi = z_surf[j] - b.below_surface_dp * d + eps;  // NaN surface: no cell passes
    for (int k = 0; k < g.nz; ++k) {
      const double zc = g.z0 + (k + 0.5) * g.dz;
      bulk[static_cast<std::size_t>(k) * ny + j] = zc >= z_lo && zc <= z_hi;
    }
  }
  return bulk;
}

std::vector<double> window_surface(const std::vector<double>& strip_y,
                                   const std::vector<double>& profiles,
                                   const std::vector<double>& t, double t0, double t1,
                                   const FieldGrid& g) {
  check_grid(g, "window_surface");
  const std::size_t ns = strip_y.size();
  if (ns < 1 || profiles.size() != ns * t.size())
    throw std::invalid_argument("window_surface: " + std::to_string(ns) + " strips and " +
                                std::to_string(t.size()) + " samples but " +
                                std::to_string(profiles.size()) + " profile values");
  for (std::size_t i = 1; i < ns; ++i)
    if (!(strip_y[i] > strip_y[i - 1]))
      throw std::invalid_argument("window_surface: strip centres do not increase");
  std::vector<double> out(static_cast<std::size_t>(g.ny), kNaN);
  const double eps = 1e-9 * std::max({1.0, std::abs(t0), std::abs(t1)});
  std::vector<std::size_t> samples;
  for (std::size_t s = 0; s < t.size(); ++s)
    if (t[s] >= t0 - eps && t[s] <= t1 + eps) samples.push_back(s);
  if (samples.empty()) {
    for (std::size_t s = t.size(); s-- > 0;)
      if (t[s] <= t1 + eps) {
        samples.push_back(s);
        break;
      }
  }
  if (samples.empty()) return out;
  std::vector<double> strip(ns, kNaN);
  for (std::size_t i = 0; i < ns; ++i) {
    double sum = 0;
    int n = 0;
    for (std::size_t s : samples)
      if (std::isfinite(profiles[s * ns + i])) sum += profiles[s * ns + i], ++n;
    if (n > 0) strip[i] = sum / n;
  }
  for (std::size_t j = 0; j < out.size(); ++j) {
    const double y = g.y0 + (static_cast<double>(j) + 0.5) * g.dy;
    if (y <= strip_y.front()) {
      out[j] = strip.front();
    } else if (y >= strip_y.back()) {
      out[j] = strip.back();
    } else {
      const std::size_t hi = static_cast<std::size_t>(
          std::upper_bound(strip_y.begin(), strip_y.end(), y) - strip_y.begin());
      const std::size_t lo = hi - 1;
      const double u = (y - strip_y[lo]) / (strip_y[hi] - strip_y[lo]);
      // On a strip centre (to rounding): that strip alone; between two: NaN at either end
      // gives NaN.
      out[j] = u < 1e-9       ? strip[lo]
               : u > 1 - 1e-9 ? strip[hi]
                              : (1 - u) * strip[lo] + u * strip[hi];
    }
  }
  return out;
}

BulkGeometry scene_bulk_geometry(const Scene& s, double d_mean) {
  BulkGeometry b;
  b.d_mean = d_mean;
  b.floor_top = s.domain_min.z;
  if (s.cell) {
    const double depth = glued_layer_depth(*s.cell);
    b.floor_top += depth;
    b.wall_lo = s.domain_min.y + depth;
    b.wall_hi = s.domain_max.y - depth;
  }
  return b;
}

std::vector<std::uint8_t> shear_band(const std::vector<double>& eps, const FieldGrid& g,
                                     double fraction) {
  check_grid(g, "shear_band");
  if (eps.size() != cells(g)) throw std::invalid_argument("shear_band: eps.size() != ny * nz");
  const int ny = g.ny;
  std::vector<std::uint8_t> band(eps.size(), 0);
  for (int k = 0; k < g.nz; ++k) {
    const double* row = eps.data() + static_cast<std::size_t>(k) * ny;
    double mx = kNaN;
    for (int j = 0; j < ny; ++j)
      if (!std::isnan(row[j]) && !(row[j] <= mx)) mx = row[j];  // NaN cells never win
    if (!(mx > 0)) continue;  // all NaN, or no shear at this height
    const double threshold = fraction * mx;
    for (int j = 0; j < ny; ++j)
      if (row[j] >= threshold) band[static_cast<std::size_t>(k) * ny + j] = 1;  // NaN: false
  }
  return band;
}

}  // namespace wetdem

namespace wetdem {

void FieldAccumulator::save_state(StateArchive& ar, const std::string& prefix) const {
  ar.put(prefix + "samples", static_cast<double>(samples_));
  ar.put(prefix + "vol", vol_);
  ar.put(prefix + "mass", mass_);
  for (int a = 0; a < 3; ++a) ar.put(prefix + "mom" + std::to_string(a), mom_[a]);
  ar.put(prefix + "hits", hits_);
}

void FieldAccumulator::restore_state(const StateArchive& ar, const std::string& prefix) {
  auto take = [&](const std::string& name, std::vector<double>& v) {
    const std::vector<double>& d = ar.get(prefix + name);
    if (d.size() != v.size())
      throw std::runtime_error("checkpoint: field " + prefix + name + " is not of this grid");
    v = d;
  };
  samples_ = static_cast<std::size_t>(ar.scalar(prefix + "samples"));
  take("vol", vol_);
  take("mass", mass_);
  for (int a = 0; a < 3; ++a) take("mom" + std::to_string(a), mom_[a]);
  take("hits", hits_);
}

}  // namespace wetdem
