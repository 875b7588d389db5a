#pragma once
// A run that has gone wrong is stopped with its reason instead of writing nonsense. The guards,
// each O(N) or O(pairs), checked every few hundred steps:
//  - a non-finite position, velocity or angular velocity (the integration diverged);
//  - an overlap beyond kMaxOverlap of the smaller radius, between two free particles or a free
//    particle and a wall (the contact is too stiff for the time step, or particles were inserted
//    overlapping); contacts with glued grains are left out (System::largest_overlap);
//  - a particle faster than kSpeedFactor times the fastest speed the scene's sources can give it
//    (free fall over the scene, the walls, the initial velocities, a bridge pulling two particles
//    together over its rupture distance): energy from nowhere, the signature of an unstable step;
//  - in a scene without work input (walls at rest, no bridges: the laws only dissipate), a rise
//    of the total energy by more than kEnergyRise of the scene's energy scale;
//  - in a shear cell, a bed particle outside the cell (through a side wall or the floor: lost).
// Each message is one line naming the time, the particle(s) and the likely cause.
#include <optional>
#include <string>

#include "engine/scene.hpp"
#include "engine/system.hpp"

namespace wetdem {

// Of the smaller radius. Free contacts stay below 0.05 at the bound even under 1 N/m bridges
// (tests/stress); a rough wall's kinematic grains squeeze a trapped grain against the wall plane to
// 0.23 (seen at t_c/100 in a 16 d_p wide cell): that is the model driving, not an instability,
// which runs past 0.5 within a few steps on its way to NaN.
inline constexpr double kMaxOverlap = 0.5;
inline constexpr double kSpeedFactor = 10.0;  // times the scene's characteristic speed
inline constexpr double kEnergyRise = 0.01;   // of the energy scale, without work input

class HealthGuard {
 public:
  // The guard of one phase of `scene` run at time step `dt` (a cell's deposition and its shear
  // have different steps and speeds: make one guard per phase, at the phase's start).
  HealthGuard(const Scene& scene, const System& sys, double dt,
              std::optional<double> phase_speed = std::nullopt);

  // The first failure found, as one line; nullopt when healthy.
  std::optional<std::string> check(const System& sys);

  double speed_limit() const { return speed_limit_; }
  double bound() const { return bound_; }
  bool checks_energy() const { return energy_check_; }

 private:
  std::string cause() const;

  const Scene& scene_;
  double dt_, bound_, limit_, t_c_;
  double speed_limit_ = 0;
  bool energy_check_ = false;
  double energy_scale_ = 0;
  std::optional<double> energy_start_;
  double time_start_ = 0;
};

// The guards of a phase at the system's current time step, checked once (tests, one-off checks).
std::optional<std::string> find_failure(const System& sys, const Scene& scene);

}  // namespace wetdem
