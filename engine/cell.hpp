#pragma once
// The linear split-bottom shear cell (PHYSICS.md §1, §3): geometry, glued wall layers and the
// random, overlap-free insertion of the bed that deposition then settles under gravity.
//
// Periodic in x, open top. Wall A = the bottom for y < Ly/2 plus the side wall at y = 0, moving at
// -V/2 along x; wall B = the bottom for y > Ly/2 plus the side wall at y = Ly, moving at +V/2.
// Rough walls carry a layer of particles from the bed's size distribution, fixed to them
// (Fenistein & van Hecke's glued grains, MercuryDPM's CartesianShearCell). Each half of the
// split bottom has its own rows of floor grains, inside that half: no glued grain straddles
// y = Ly/2, so grains of opposite walls never meet while they slide past each other.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "engine/scene.hpp"

namespace wetdem {

struct CellLayout {
  double d_mean = 0, lx = 0, ly = 0, lz = 0, fill_height = 0;
  double insertion_top = 0;          // top of the region the bed was inserted in
  std::vector<ParticleSpec> mobile;  // the bed, at rest
  std::vector<ParticleSpec> glued;   // fixed wall grains, at rest (side: -1 = wall A, +1 = B)
  std::vector<int> glued_side;
  std::vector<WallSpec> walls;       // at rest; wall_side gives their side
  std::vector<int> wall_side;
};

// Mean diameter of the uniform distribution, and the number of bed particles: diameters are drawn
// until the inserted volume reaches packing_efficiency Lx Ly H.
CellLayout build_cell(const CellSpec& spec);

// The depth of each glued layer, m: rough walls lay one layer of glued grains of diameter at most
// diameter_max on the floor and on each side wall, each grain in a slot of that depth, so the
// layer's inner face lies diameter_max from its wall (no glued grain reaches beyond it); flat walls
// have none (0). The bed is inserted inside these faces, and the band's bulk
// (engine/observers/fields.hpp) keeps clear of them.
inline double glued_layer_depth(const CellSpec& spec) {
  return spec.rough_walls ? spec.diameter_max : 0.0;
}

class System;
class StateArchive;

// When deposition ends (PHYSICS.md §3): the bed is at rest when, after the free-fall time from the
// top of the inserted region,
//   - the rms speed of the mobile grains is below spec.until_rms_speed sqrt(g d_p), and
//   - their mean height (mean centre z, in d_p) has drifted by less than spec.until_height_drift
//     d_p per second over the last check window (kDepositionWindow sqrt(d_p/g), a whole number of
//     checks: it is judged only once the window is full),
// both independent of the material; a bed that is still compacting when shear starts makes the
// dry A/A0 fall. Checked every kDepositionCheckSteps steps (multiples of the absolute step count);
// spec.deposition_max_duration caps it (then the run is not "settled", and says so).
struct DepositionCheck {
  double time = 0;               // s
  double rms_speed = 0;          // of the mobile grains, in sqrt(g d_p)
  double mean_height = 0;        // mean z of the mobile grains, in d_p
  double height_drift = 0;       // |d mean_height / dt| over the window, d_p/s; NaN until full
  double kinetic_energy = 0;     // J per mobile grain, for the record
  bool settled = false;
};
inline constexpr long kDepositionCheckSteps = 200;
inline constexpr double kDepositionWindow = 10.0;  // the drift window, in sqrt(d_p/g)

// The deposition's check and its memory: the mean heights at the checks of the last window. That
// history is part of a deposition's state: save_state() it with the System's checkpoint and
// restore_state() it into the monitor of the resumed deposition, or the resumed run would judge
// the drift on a shorter history and stop elsewhere.
class DepositionMonitor {
 public:
  explicit DepositionMonitor(const Scene& scene);
  // Measures the system at a check. Called again at the step of its last check (a deposition
  // resumed there), it gives the same answer and records nothing new.
  const DepositionCheck& check(const System& sys);
  const DepositionCheck& last() const { return last_; }
  long window_steps() const { return window_steps_; }

  void save_state(StateArchive& ar, const std::string& prefix) const;
  void restore_state(const StateArchive& ar, const std::string& prefix);

 private:
  double d_ = 0, g_ = 0, t_fall_ = 0, until_rms_ = 0, until_drift_ = 0;
  long window_steps_ = 0;
  std::vector<double> steps_, heights_;  // the checks within the last window, oldest first
  DepositionCheck last_;
};

// Deposition: the bed falls under gravity onto the resting walls until `monitor` finds it at rest
// or spec.deposition_max_duration has passed. `progress` is called at each check, with the state
// between two steps: a checkpoint saved there (System::save_state and the monitor's save_state)
// and restored into a System of the same scene and thread count and a monitor of the same scene
// lets deposit() continue to the same bed and result, bit for bit (a system past step 0 is taken
// as a deposition in progress).
struct DepositionResult {
  double duration = 0;  // s
  long steps = 0;
  DepositionCheck last;  // the last check
  bool settled = false;  // false: stopped by max_duration
};
using DepositionProgress = std::function<void(const System&, const DepositionCheck&)>;
DepositionResult deposit(System& sys, const Scene& scene, DepositionMonitor& monitor,
                         const DepositionProgress& progress = {});
// A deposition from step 0 with a fresh monitor (throws std::logic_error for a system past it).
DepositionResult deposit(System& sys, const Scene& scene, const DepositionProgress& progress = {});

// Starts shear: walls and glued grains move at -V/2 (A) and +V/2 (B) along x, the time step
// becomes the shear step and the clock restarts at t = 0.
void start_shear(System& sys, const Scene& scene);

}  // namespace wetdem
