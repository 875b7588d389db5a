#include "engine/cell.hpp"

#include "engine/state.hpp"
#include "engine/system.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <unordered_map>

namespace wetdem {
namespace {

// A hash grid over placed spheres for overlap checks during insertion, periodic in x. A cell's
// key is its (x, y, z) index, 64-bit and clamped: a cell of an extreme size (Lx or Ly of 1e10
// diameters, which the reader allows for a bed thin enough) only makes the grid coarser or the
// buckets shared, never an overlap missed (every candidate's distance is checked).
class PlacementGrid {
 public:
  PlacementGrid(double cell, double lx)
      : cell_(cell), lx_(lx), nx_(static_cast<std::int64_t>(std::clamp(std::floor(lx / cell), 1.0, 1048576.0))) {}

  bool overlaps(const Vec3& p, double r, const std::vector<ParticleSpec>& placed) const {
    const auto [cx, cy, cz] = key(p);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(pack((cx + dx + nx_) % nx_, cy + dy, cz + dz));
          if (it == cells_.end()) continue;
          for (int k : it->second) {
            Vec3 d = p - placed[k].position;
            d.x -= lx_ * std::nearbyint(d.x / lx_);
            const double s = r + placed[k].radius;
            if (norm2(d) < s * s) return true;
          }
        }
    return false;
  }
  void insert(const Vec3& p, int index) {
    const auto [cx, cy, cz] = key(p);
    cells_[pack(cx, cy, cz)].push_back(index);
  }

 private:
  struct Key {
    std::int64_t x, y, z;
  };
  Key key(const Vec3& p) const {
    const std::int64_t cx = ((static_cast<std::int64_t>(std::floor(p.x / lx_ * nx_)) % nx_) + nx_) % nx_;
    return {cx, index(p.y), index(p.z)};
  }
  std::int64_t index(double u) const {
    return static_cast<std::int64_t>(std::clamp(std::floor(u / cell_), -1e15, 1e15));
  }
  // Unsigned: the mix of extreme indices wraps instead of overflowing.
  static std::uint64_t pack(std::int64_t x, std::int64_t y, std::int64_t z) {
    return (static_cast<std::uint64_t>(x) * 1000003u + static_cast<std::uint64_t>(y)) * 1000003u +
           static_cast<std::uint64_t>(z);
  }
  double cell_, lx_;
  std::int64_t nx_;
  std::unordered_map<std::uint64_t, std::vector<int>> cells_;
};

}  // namespace

CellLayout build_cell(const CellSpec& s) {
  CellLayout c;
  const double dmin = s.diameter_min, dmax = s.diameter_max;
  c.d_mean = 0.5 * (dmin + dmax);
  c.lx = s.size_dp[0] * c.d_mean;
  c.ly = s.size_dp[1] * c.d_mean;
  c.lz = s.size_dp[2] * c.d_mean;
  c.fill_height = s.fill_height_dp * c.d_mean;
  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  auto diameter = [&] { return dmin + (dmax - dmin) * u01(rng); };
  std::int64_t next_id = 0;

  // Glued grains: one jittered square layer on the bottom (split at Ly/2) and on each side wall,
  // spaced by the largest diameter so they never overlap each other.
  double floor_top = 0, side_depth = 0;
  if (s.rough_walls) {
    PlacementGrid grid(dmax, c.lx);
    auto glue = [&](Vec3 pos, double r, int side) {
      if (grid.overlaps(pos, r, c.glued)) throw std::logic_error("cell: glued grains overlap");
      ParticleSpec p;
      p.id = next_id++;
      p.material = s.material;
      p.radius = r;
      p.position = pos;
      p.fixed = true;
      grid.insert(pos, static_cast<int>(c.glued.size()));
      c.glued.push_back(p);
      c.glued_side.push_back(side);
    };
    // Each grain lies inside its own slot of at least dmax x dmax (jittered by the room its
    // diameter leaves), so no two overlap. The floor's slots are laid per half: wall A's rows fill
    // [0, Ly/2] and wall B's [Ly/2, Ly], so no glued grain straddles the split (PHYSICS.md §3):
    // a grain of A has y + r <= Ly/2 and one of B y - r >= Ly/2, and since |y_A - y_B| >= r_A +
    // r_B no pair of opposite walls can overlap at any x offset while they shear past each other.
    const int nx = std::max(1, int(c.lx / dmax));
    const double sx = c.lx / nx;
    const double half = 0.5 * c.ly;
    const int ny = std::max(1, int(half / dmax));  // rows per half
    const double sy = half / ny;
    for (int side : {-1, 1})
      for (int a = 0; a < ny; ++a)
        for (int b = 0; b < nx; ++b) {
          const double r = 0.5 * diameter();
          const double y0 = side < 0 ? 0.0 : half;  // the half's lower edge
          const double y = y0 + (a + 0.5) * sy + (sy - 2 * r) * (u01(rng) - 0.5);
          const double x = (b + 0.5) * sx + (sx - 2 * r) * (u01(rng) - 0.5);
          glue({x, y, r}, r, side);
        }
    const int nz = std::max(1, int((c.lz - dmax) / dmax));
    for (int side : {-1, 1})
      for (int a = 0; a < nz; ++a)
        for (int b = 0; b < nx; ++b) {
          const double r = 0.5 * diameter();
          const double z = dmax + (a + 0.5) * dmax + (dmax - 2 * r) * (u01(rng) - 0.5);
          const double x = (b + 0.5) * sx + (sx - 2 * r) * (u01(rng) - 0.5);
          glue({x, side < 0 ? r : c.ly - r, z}, r, side);
        }
    floor_top = side_depth = glued_layer_depth(s);
  }

  // Flat walls: behind the glued layers (rough) or as the only walls (flat).
  const double inf = 1e300;
  auto wall = [&](Vec3 point, Vec3 normal, int side, Vec3 lo, Vec3 hi) {
    WallSpec w;
    w.point = point;
    w.normal = normal;
    w.material = -1;
    w.bounds_min = lo;
    w.bounds_max = hi;
    c.walls.push_back(w);
    c.wall_side.push_back(side);
  };
  wall({0, 0, 0}, {0, 0, 1}, -1, {-inf, -inf, -inf}, {inf, 0.5 * c.ly, inf});
  wall({0, 0, 0}, {0, 0, 1}, 1, {-inf, 0.5 * c.ly, -inf}, {inf, inf, inf});
  wall({0, 0, 0}, {0, 1, 0}, -1, {-inf, -inf, -inf}, {inf, inf, inf});
  wall({0, c.ly, 0}, {0, -1, 0}, 1, {-inf, -inf, -inf}, {inf, inf, inf});

  // The bed: diameters drawn until the inserted volume reaches eta Lx Ly H.
  const double target = s.packing_efficiency * c.lx * c.ly * c.fill_height;
  std::vector<double> radii;
  double volume = 0;
  while (volume < target) {
    const double d = diameter();
    const double v = std::numbers::pi / 6.0 * d * d * d;
    if (volume + v > target && (volume + v - target) > (target - volume)) break;
    radii.push_back(0.5 * d);
    volume += v;
  }

  // Random sequential placement without overlap. Such a placement jams near a solid fraction of
  // 0.3, so the region starts that much taller than H and grows whenever a sphere finds no room.
  PlacementGrid grid(dmax, c.lx);
  std::vector<ParticleSpec> all = c.glued;
  for (std::size_t k = 0; k < all.size(); ++k) grid.insert(all[k].position, static_cast<int>(k));
  const double z_lo = floor_top;
  double z_top = z_lo + c.fill_height * s.packing_efficiency / 0.3;
  const double y_lo = side_depth, y_hi = c.ly - side_depth;
  if (y_hi - y_lo < 2 * dmax) throw std::invalid_argument("cell: Ly too small for its walls");
  for (double r : radii) {
    bool placed = false;
    while (!placed) {
      for (int attempt = 0; attempt < 200 && !placed; ++attempt) {
        const Vec3 p{c.lx * u01(rng), y_lo + r + (y_hi - y_lo - 2 * r) * u01(rng),
                     z_lo + r + (z_top - z_lo - 2 * r) * u01(rng)};
        if (grid.overlaps(p, r, all)) continue;
        ParticleSpec q;
        q.id = next_id++;
        q.material = s.material;
        q.radius = r;
        q.position = p;
        grid.insert(p, static_cast<int>(all.size()));
        all.push_back(q);
        c.mobile.push_back(q);
        placed = true;
      }
      if (!placed) z_top += c.d_mean;
    }
  }
  c.insertion_top = z_top;
  return c;
}

DepositionMonitor::DepositionMonitor(const Scene& scene) {
  const CellSpec& c = *scene.cell;
  d_ = 0.5 * (c.diameter_min + c.diameter_max);
  g_ = norm(scene.gravity);
  until_rms_ = c.until_rms_speed;
  until_drift_ = c.until_height_drift;
  // The bed starts at rest, so it is not "calm" before it has fallen: no check before the free
  // fall time from the top of the inserted region. Taken from the scene's insertion positions
  // (glued grains included), which a resumed deposition sees as the first one did.
  double z_top = 0;
  for (const ParticleSpec& p : scene.particles) z_top = std::max(z_top, p.position.z);
  t_fall_ = g_ > 0 ? std::sqrt(2.0 * z_top / g_) : 0.0;
  // Without gravity nothing settles (the rms criterion cannot hold): a one-check window.
  const double window = g_ > 0 ? kDepositionWindow * std::sqrt(d_ / g_) : 0.0;
  const double check = kDepositionCheckSteps * c.deposition_dt;
  window_steps_ = kDepositionCheckSteps * std::max(1L, std::lround(std::ceil(window / check)));
}

const DepositionCheck& DepositionMonitor::check(const System& sys) {
  const double step = static_cast<double>(sys.step_count());
  const Particles& p = sys.particles();
  double v2 = 0, z = 0, n = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.fixed[i]) continue;
    v2 += norm2(p.v[i]);
    z += p.x[i].z;
    n += 1;
  }
  n = std::max(1.0, n);
  DepositionCheck& c = last_;
  c.time = sys.time();
  c.rms_speed = g_ > 0 ? std::sqrt(v2 / n) / std::sqrt(g_ * d_) : std::numeric_limits<double>::infinity();
  c.mean_height = z / n / d_;
  c.kinetic_energy = sys.kinetic_energy() / n;
  // Repeated at the step of the last check (a deposition resumed there): nothing new to record.
  if (steps_.empty() || steps_.back() != step) {
    steps_.push_back(step);
    heights_.push_back(c.mean_height);
  }
  // Keep the checks of the last window: the oldest is the window's start once it is full.
  std::size_t drop = 0;
  while (drop < steps_.size() && steps_[drop] < step - static_cast<double>(window_steps_)) ++drop;
  steps_.erase(steps_.begin(), steps_.begin() + static_cast<std::ptrdiff_t>(drop));
  heights_.erase(heights_.begin(), heights_.begin() + static_cast<std::ptrdiff_t>(drop));
  const bool full = step - steps_.front() == static_cast<double>(window_steps_);
  c.height_drift = full ? std::abs(heights_.back() - heights_.front()) /
                              (static_cast<double>(window_steps_) * sys.dt())
                        : std::numeric_limits<double>::quiet_NaN();
  c.settled = c.time >= t_fall_ && c.rms_speed < until_rms_ && full && c.height_drift < until_drift_;
  return c;
}

void DepositionMonitor::save_state(StateArchive& ar, const std::string& prefix) const {
  ar.put(prefix + "steps", steps_);
  ar.put(prefix + "heights", heights_);
  ar.put(prefix + "window_steps", static_cast<double>(window_steps_));
}

void DepositionMonitor::restore_state(const StateArchive& ar, const std::string& prefix) {
  const std::vector<double>& steps = ar.get(prefix + "steps");
  const std::vector<double>& heights = ar.get(prefix + "heights");
  if (steps.size() != heights.size() ||
      ar.scalar(prefix + "window_steps") != static_cast<double>(window_steps_))
    throw std::runtime_error("checkpoint: the deposition history is not of this scene");
  steps_ = steps;
  heights_ = heights;
}

DepositionResult deposit(System& sys, const Scene& scene, const DepositionProgress& progress) {
  if (sys.step_count() != 0)
    throw std::logic_error("deposit: a deposition in progress needs its DepositionMonitor");
  DepositionMonitor monitor(scene);
  return deposit(sys, scene, monitor, progress);
}

DepositionResult deposit(System& sys, const Scene& scene, DepositionMonitor& monitor,
                         const DepositionProgress& progress) {
  const CellSpec& c = *scene.cell;
  DepositionResult r;
  // A system at step 0 starts the deposition; one restored from a checkpoint taken during it
  // (System::restore_state) continues it, with its clock and time step as saved.
  if (sys.step_count() == 0) {
    sys.set_dt(c.deposition_dt);
    sys.reset_clock();
  } else if (sys.dt() != c.deposition_dt) {
    throw std::logic_error(
        "deposit: the system is past step 0 but not at the deposition time step: not a "
        "deposition in progress");
  }
  const long max_steps = std::lround(c.deposition_max_duration / c.deposition_dt);
  auto finished = [&] {
    r.last = monitor.check(sys);
    r.settled = r.last.settled;
    return r.settled || sys.step_count() >= max_steps;
  };
  // Checks fall on multiples of kDepositionCheckSteps of the absolute step count, so a resumed
  // deposition checks (and stops) where the uninterrupted one does. Resumed at a check, that
  // check is repeated (the monitor records nothing new; progress is not called for it again: its
  // caller has seen it).
  const long s0 = sys.step_count();
  bool done = s0 > 0 && (s0 % kDepositionCheckSteps == 0 || s0 >= max_steps) && finished();
  while (!done) {
    const long s = sys.step_count();
    sys.run(std::min(kDepositionCheckSteps - s % kDepositionCheckSteps, max_steps - s));
    done = finished();
    if (progress) progress(sys, r.last);
  }
  r.duration = sys.time();
  r.steps = sys.step_count();
  return r;
}

void start_shear(System& sys, const Scene& scene) {
  const double half = 0.5 * scene.cell->v_shear;
  for (std::size_t w = 0; w < scene.wall_side.size(); ++w)
    sys.set_wall_velocity(w, {scene.wall_side[w] * half, 0, 0});
  auto& p = sys.particles();
  for (const auto* ids : {&scene.glued_a, &scene.glued_b}) {
    const double vx = ids == &scene.glued_a ? -half : half;
    for (std::int64_t id : *ids) p.v[sys.index_of(id)] = {vx, 0, 0};
  }
  sys.set_dt(scene.dt);
  sys.reset_clock();
}

}  // namespace wetdem
