#pragma once
// The random bed of the regression tests (determinism, checkpoints, the batched pair loop): beads
// on a lattice of n_side x n_side columns of `layers`, periodic in x and y over the lattice, on a
// floor sliding along x at 0.01 m/s under gravity. Radii, jitter, velocities and spins come from
// one seeded std::mt19937_64 (u uniform in [-1, 1]), drawn per bead in a fixed order: the radius,
// then (when jittered) x, y and z, then the velocity, then (when spun) the angular velocity. A
// bed is the same for the same spec, so a test can build it twice and compare runs bit for bit.
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "engine/scene.hpp"

namespace wetdem::test {

struct RandomBed {
  int n_side = 4, layers = 3;
  double pitch = 1.1e-3, pitch_z = 1.05e-3;  // lattice spacing in x and y, and along z (m)
  double z_offset = 0.5;                      // layer k at (k + z_offset) pitch_z
  double radius = 0.4e-3, radius_spread = 0.1e-3;  // radius + radius_spread |u| (m)
  // x = (i + 0.5 + jitter u) pitch, likewise y; z + jitter_z u (m). 0: nothing drawn.
  double jitter = 0, jitter_z = 0;
  double speed = 0.05;  // each velocity component speed u (m/s)
  double spin = 0;      // each angular velocity component spin u (rad/s); 0: nothing drawn
  int materials = 1;    // more than one: bead k (from 0) of material (k + 1) % materials
  std::uint64_t seed = 42;
};

// The bed as a scene: dt = 2e-6 s, g = 9.81 m/s² downwards, ids from 0 in lattice order (x, then
// y, then layers innermost), the domain [0, n_side pitch]² x [0, 1 m].
inline Scene random_bed(const RandomBed& b, std::vector<Material> materials, std::string file) {
  Scene s;
  s.file = std::move(file);
  s.dt = 2e-6;
  s.gravity = {0, 0, -9.81};
  s.periodic = {true, true, false};
  s.domain_min = {0, 0, 0};
  s.domain_max = {b.n_side * b.pitch, b.n_side * b.pitch, 1};
  s.materials = std::move(materials);
  std::mt19937_64 rng(b.seed);
  std::uniform_real_distribution<double> u(-1, 1);
  auto jitter = [&](double scale) { return scale != 0 ? scale * u(rng) : 0.0; };
  std::int64_t id = 0;
  for (int i = 0; i < b.n_side; ++i)
    for (int j = 0; j < b.n_side; ++j)
      for (int k = 0; k < b.layers; ++k) {
        ParticleSpec p;
        p.id = id++;
        p.material = b.materials > 1 ? static_cast<int>(id % b.materials) : 0;
        p.radius = b.radius + b.radius_spread * std::abs(u(rng));
        const double jx = jitter(b.jitter), jy = jitter(b.jitter), jz = jitter(b.jitter_z);
        p.position = {(i + 0.5 + jx) * b.pitch, (j + 0.5 + jy) * b.pitch,
                      (k + b.z_offset) * b.pitch_z + jz};
        p.velocity = {b.speed * u(rng), b.speed * u(rng), b.speed * u(rng)};
        if (b.spin != 0) p.angular_velocity = {b.spin * u(rng), b.spin * u(rng), b.spin * u(rng)};
        s.particles.push_back(p);
      }
  WallSpec floor;
  floor.point = {0, 0, 0};
  floor.normal = {0, 0, 1};
  floor.velocity = {0.01, 0, 0};
  s.walls = {floor};
  return s;
}

// The wet beads of the determinism and checkpoint tests: capillary bridges, rolling and sliding
// friction, so that every path of the pair loop and its history is exercised.
inline Material regression_beads() {
  Material m;
  m.name = "beads";
  m.density = 2000;
  m.poisson_ratio = 0.3;
  m.youngs_modulus = 2 * (1 - 0.09) * 5e6;
  m.damping_an = 5e-6;
  m.friction = 0.1;
  m.rolling_friction = 0.005;
  m.surface_tension = 0.08;
  m.contact_angle = 20 * 3.14159265358979 / 180;
  m.bridge_volume = 1e-10;
  return m;
}

}  // namespace wetdem::test
