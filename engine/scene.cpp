#include "engine/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "engine/contact/hertz.hpp"

namespace wetdem {

int Scene::material_index(const std::string& name) const {
  for (std::size_t k = 0; k < materials.size(); ++k)
    if (materials[k].name == name) return static_cast<int>(k);
  return -1;
}

namespace {

// Speeds below this are treated as this: t_c grows as v^{-1/5}, so a scene at rest still gets a
// finite, conservative bound.
constexpr double kMinSpeed = 1e-3;

double sphere_mass(double density, double r) {
  return density * (4.0 / 3.0) * std::numbers::pi * r * r * r;
}

}  // namespace

double neighbor_skin(const Scene& s) {
  if (s.skin) return *s.skin;
  double r_sum = 0;
  for (const auto& p : s.particles) r_sum += p.radius;
  return s.particles.empty() ? 0.0 : 0.2 * r_sum / static_cast<double>(s.particles.size());
}

double interaction_range(const Scene& s) {
  double r_max = 0;
  for (const auto& p : s.particles) r_max = std::max(r_max, p.radius);
  return 2.0 * r_max + neighbor_skin(s) + build_pair_table(s.materials, s.pairs).max_rupture_distance();
}

TimestepBound stability_bound(const Scene& s, std::optional<double> speed) {
  // The characteristic impact speed: relative speeds of the particles as given, wall speeds, and
  // the free fall over the scene's extent along gravity.
  double vmax = 0, wall_v = 0;
  for (const auto& p : s.particles)
    vmax = std::max(vmax, norm(p.velocity) + norm(p.angular_velocity) * p.radius);
  for (const auto& w : s.walls) wall_v = std::max(wall_v, norm(w.velocity));
  double fall = 0;
  const double g = norm(s.gravity);
  if (g > 0 && !s.particles.empty()) {
    const Vec3 gh = (1.0 / g) * s.gravity;
    double lo = std::numeric_limits<double>::max(), hi = -lo, r_max = 0;
    for (const auto& p : s.particles) {
      lo = std::min(lo, dot(p.position, gh));
      hi = std::max(hi, dot(p.position, gh));
      r_max = std::max(r_max, p.radius);
    }
    for (const auto& w : s.walls) {
      const double d = dot(w.point, gh);
      if (d > hi) hi = d;  // a floor below the particles: they fall onto it
    }
    fall = std::sqrt(2.0 * g * (hi - lo + 2 * r_max));
  }
  TimestepBound b;
  b.speed = speed ? std::max(*speed, kMinSpeed)
                  : std::max({2.0 * vmax, vmax + wall_v, fall, kMinSpeed});

  // The shortest collision: the smallest particle of each material against the smallest of
  // every other and against each wall.
  const int nm = static_cast<int>(s.materials.size());
  std::vector<double> r_min(nm, std::numeric_limits<double>::max());
  for (const auto& p : s.particles) r_min[p.material] = std::min(r_min[p.material], p.radius);
  const PairTable table = build_pair_table(s.materials, s.pairs);
  double t_c = std::numeric_limits<double>::max();
  for (int a = 0; a < nm; ++a) {
    if (r_min[a] == std::numeric_limits<double>::max()) continue;
    const double ma = sphere_mass(s.materials[a].density, r_min[a]);
    for (int c = 0; c < nm; ++c) {
      if (r_min[c] == std::numeric_limits<double>::max()) continue;
      const double mc = sphere_mass(s.materials[c].density, r_min[c]);
      const double r_star = r_min[a] * r_min[c] / (r_min[a] + r_min[c]);
      t_c = std::min(t_c, HertzNormal::collision_time(ma * mc / (ma + mc), r_star,
                                                     table(a, c).e_star, b.speed));
    }
    for (const auto& w : s.walls) {
      const PairParams pw =
          w.rigid ? mix_rigid_wall(s.materials[a]) : table(a, w.material < 0 ? a : w.material);
      t_c = std::min(t_c, HertzNormal::collision_time(ma, r_min[a], pw.e_star, b.speed));
    }
  }
  b.t_c_min = t_c;
  b.bound = t_c / kStepsPerCollision;
  b.limit = t_c / kMinStepsPerCollision;
  return b;
}

}  // namespace wetdem
