// Numerical stability under stress (issue 7): the guards of engine/health.hpp against scenes that
// push the engine: time steps up to and past the bound, strong cohesion, fast shear, overlapping
// insertion, a particle stuck in a wall, zero gravity, a size ratio of 4. Each test states the
// outcome it expects: stable (no guard fires and the state is physically sane), or stopped by a
// guard whose one-line message names the time, the particle(s) and the cause. Never a silent
// garbage result.
//
// The time-step sweep also measures the stability bound: the smallest multiple of the analytic
// bound (PHYSICS.md §4: t_c,min / 50, the elastic Hertz collision time of the smallest pair at the
// scene's impact speed) at which the guards fire. Velocity Verlet on a linear spring is stable for
// omega dt < 2, i.e. dt < (2/pi) t_c ~ 32 bounds; the Hertz spring stiffens with the overlap and
// the dashpot adds to it, so the measured threshold lies below that.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "engine/cell.hpp"
#include "engine/health.hpp"
#include "engine/scene.hpp"
#include "engine/system.hpp"

using namespace wetdem;

namespace {

const char* const kCell = R"(
[simulation]
duration = 0.02
[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6
friction = 0.1
rolling_friction = 0.005
surface_tension = 0.0
contact_angle_deg = 20
bridge_volume = 1e-10
[cell]
size_dp = [5, 8, 10]
fill_height_dp = 5
material = "beads"
seed = 7
[cell.deposition]
max_duration = 0.5
)";

struct Outcome {
  bool stopped = false;
  std::string message;
  double time = 0;
  double com_z = 0;       // mean height of the mobile particles at the end
  double max_overlap = 0;  // largest relative overlap seen at the checks
  double max_speed = 0;    // fastest mobile particle seen at the checks
};

double mean_height(const System& sys) {
  const Particles& p = sys.particles();
  double z = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!p.fixed[i]) z += p.x[i].z, ++n;
  return n ? z / static_cast<double>(n) : 0.0;
}

double fastest(const System& sys) {
  const Particles& p = sys.particles();
  double v = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!p.fixed[i]) v = std::max(v, norm(p.v[i]));
  return v;
}

// Runs `duration` s at time step dt with the guards of a phase at `phase_speed`, checked every
// `every` steps (the run command checks every 256 shear steps and every deposition check).
Outcome run_guarded(System& sys, const Scene& s, double dt, double duration,
                    std::optional<double> phase_speed = std::nullopt, long every = 64) {
  sys.set_dt(dt);
  HealthGuard guard(s, sys, dt, phase_speed);
  Outcome o;
  const long steps = std::lround(duration / dt);
  for (long k = 0; k < steps; k += every) {
    sys.run(std::min(every, steps - k));
    o.max_overlap = std::max(o.max_overlap, sys.largest_overlap().ratio);
    o.max_speed = std::max(o.max_speed, fastest(sys));
    if (const auto f = guard.check(sys)) {
      o.stopped = true;
      o.message = *f;
      o.time = sys.time();
      return o;
    }
  }
  o.com_z = mean_height(sys);
  return o;
}

// Pouring: the bed falls from its insertion region onto the floor (the fastest impacts of a cell).
Outcome pour(const Scene& s, double dt, double duration) {
  System sys(s);
  return run_guarded(sys, s, dt, duration);
}

// Deposition to rest, then shear for `shear` s at the scene's own steps.
Outcome deposit_and_shear(const Scene& s, double shear) {
  System sys(s);
  Outcome dep = run_guarded(sys, s, s.cell->deposition_dt, 0.12);
  if (dep.stopped) return dep;
  start_shear(sys, s);
  Outcome o = run_guarded(sys, s, s.dt, shear, s.cell->v_shear);
  o.max_overlap = std::max(o.max_overlap, dep.max_overlap);
  return o;
}

}  // namespace

// Time steps from half the bound to 100 bounds (2 t_c) while the bed is poured. Expected: at and
// below the bound the run is stable and the bed's mean height agrees with the half-bound run
// within 2 % (the pour is chaotic grain by grain, not on average); above it, each run either
// agrees as well or is stopped by a guard naming the time step; at 100 bounds a guard fires.
TEST(Stability, TimeStepSweepThroughTheBound) {
  const Scene s = parse_scene(kCell, "sweep");
  const double bound = s.cell->deposition_dt;
  const double duration = 0.06;  // the bed has landed: the free fall from the top takes ~0.04 s
  const Outcome ref = pour(s, 0.5 * bound, duration);
  ASSERT_FALSE(ref.stopped) << ref.message;
  double first_unstable = 0;
  for (double f : {1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 24.0, 32.0, 48.0, 64.0, 100.0}) {
    const Outcome o = pour(s, f * bound, duration);
    if (o.stopped) std::printf("dt = %5.1f bounds (t_c/%.3g): stopped: %s\n", f, 50.0 / f, o.message.c_str());
    else
      std::printf("dt = %5.1f bounds (t_c/%.3g): stable, mean height %.4g m (half-bound run %.4g m), overlap "
                  "<= %.3g R\n",
                  f, 50.0 / f, o.com_z, ref.com_z, o.max_overlap);
    if (f <= 1.0) {
      EXPECT_FALSE(o.stopped) << o.message;
    }
    if (o.stopped) {
      if (first_unstable == 0) first_unstable = f;
      EXPECT_NE(o.message.find("time step"), std::string::npos) << o.message;
      EXPECT_NE(o.message.find("t = "), std::string::npos) << o.message;
    } else {
      EXPECT_NEAR(o.com_z, ref.com_z, 0.02 * ref.com_z) << "dt = " << f << " bounds ran to a different bed";
      EXPECT_LT(o.max_overlap, kMaxOverlap);
    }
  }
  EXPECT_GT(first_unstable, 1.0) << "no guard fired up to 100 bounds";
  ::testing::Test::RecordProperty("first_unstable_bounds", std::to_string(first_unstable));
  std::printf("measured stability threshold: %g x the analytic bound (t_c,min/%g); analytic Verlet limit "
              "for a linear spring (2/pi) t_c = %.1f bounds\n",
              first_unstable, 50.0, 2.0 / 3.141592653589793 * 50.0);
}

// gamma = 1 N/m, six times the paper's strongest: bridges pull with ~300 times a grain's weight.
// Expected: stable at the default steps (the bound does not depend on gamma: the pull is bounded
// and the contact stiffness unchanged), overlaps well below the limit.
TEST(Stability, SurfaceTensionOneNewtonPerMetre) {
  const Scene s = parse_scene(kCell, "gamma1", {"material.beads.surface_tension=1.0"});
  const Outcome o = deposit_and_shear(s, 0.02);
  EXPECT_FALSE(o.stopped) << o.message;
  EXPECT_LT(o.max_overlap, 0.5 * kMaxOverlap);
}

// V = 1 m/s, six times the paper's fast shear: the shear step is the bound at 1 m/s. Expected:
// stable; no grain faster than the guard's ceiling.
TEST(Stability, ShearAtOneMetrePerSecond) {
  const Scene s = parse_scene(kCell, "v1", {"cell.v_shear=1.0"});
  EXPECT_LT(s.dt, parse_scene(kCell, "v0").dt) << "the shear step follows the wall speed";
  const Outcome o = deposit_and_shear(s, 0.01);
  EXPECT_FALSE(o.stopped) << o.message;
  EXPECT_LT(o.max_overlap, kMaxOverlap);
}

// Explicit particles, no gravity, no walls: two grains inserted overlapping.
const char* const kPair = R"(
[simulation]
dt = 1e-7
duration = 1e-3
gravity = [0, 0, 0]
[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 0
[[particle]]
id = 1
material = "beads"
radius = 5e-4
position = [0, 0, 0]
[[particle]]
id = 2
material = "beads"
radius = 5e-4
position = [{X}, 0, 0]
)";

Scene pair_at(double x) {
  std::string t = kPair;
  t.replace(t.find("{X}"), 3, std::to_string(x));
  return parse_scene(t, "pair");
}

// Inserted 70 % of a radius deep. Expected: the overlap guard fires at the first check, naming
// both particles. Inserted 4 % deep: the grains push apart; elastic energy becomes kinetic
// (no damping: the energy guard sees no rise), they separate below the speed ceiling.
TEST(Stability, ParticlesInsertedOverlapping) {
  {
    const Scene s = pair_at(1e-3 - 0.7 * 5e-4);
    System sys(s);
    const Outcome o = run_guarded(sys, s, s.dt, 1e-5, std::nullopt, 1);
    ASSERT_TRUE(o.stopped);
    EXPECT_NE(o.message.find("particles 1 and 2 overlap by 0.7"), std::string::npos) << o.message;
    EXPECT_NE(o.message.find("inserted overlapping"), std::string::npos) << o.message;
  }
  {
    const Scene s = pair_at(1e-3 - 0.04 * 5e-4);
    System sys(s);
    const Outcome o = run_guarded(sys, s, s.dt, 1e-3);
    EXPECT_FALSE(o.stopped) << o.message;
    EXPECT_EQ(sys.contacts(), 0u) << "the grains did not separate";
    EXPECT_GT(o.max_speed, 0.0);
  }
}

// A grain with its centre inside the floor. Fixed (a glued grain): walls do not act on fixed
// grains, and a grain dropped onto it comes to rest on it: stable. Mobile: the guard fires at the
// first check, naming the particle and the wall.
TEST(Stability, ParticleStuckInAWall) {
  const std::string base = R"(
[simulation]
dt = 2e-6
duration = 0.4
[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6
[[wall]]
point = [0, 0, 0]
normal = [0, 0, 1]
[[particle]]
id = 1
material = "beads"
radius = 5e-4
position = [0, 0, -1e-4]
fixed = FIXED
[[particle]]
id = 2
material = "beads"
radius = 5e-4
position = [0, 0, 3e-3]
)";
  auto scene = [&](bool fixed) {
    std::string t = base;
    t.replace(t.find("FIXED"), 5, fixed ? "true" : "false");
    return parse_scene(t, fixed ? "fixed-in-wall" : "mobile-in-wall");
  };
  {
    const Scene s = scene(true);
    System sys(s);
    const Outcome o = run_guarded(sys, s, s.dt, 0.4);
    EXPECT_FALSE(o.stopped) << o.message;
    const Particles& p = sys.particles();
    const std::size_t top = static_cast<std::size_t>(sys.index_of(2));
    EXPECT_NEAR(p.x[top].z, -1e-4 + 1e-3, 2e-5) << "the dropped grain rests on the fixed one";
    EXPECT_EQ(p.x[static_cast<std::size_t>(sys.index_of(1))].z, -1e-4) << "a fixed grain stays put";
  }
  {
    const Scene s = scene(false);
    System sys(s);
    const Outcome o = run_guarded(sys, s, s.dt, 1e-4, std::nullopt, 1);
    ASSERT_TRUE(o.stopped);
    EXPECT_NE(o.message.find("particle 1 and wall 0 overlap"), std::string::npos) << o.message;
  }
}

// No gravity: the inserted grains never fall, so deposition runs to its time limit with the bed
// floating at rest, and shear moves only the grains the walls touch. Expected: stable, the bed
// stays where it was inserted (mean height unchanged to 1 %), no energy appears (the energy guard
// is active while the walls rest).
TEST(Stability, ZeroGravity) {
  const Scene s = parse_scene(kCell, "g0", {"simulation.gravity=[0, 0, 0]"});
  System sys(s);
  const double z0 = mean_height(sys);
  HealthGuard probe(s, sys, s.cell->deposition_dt);
  EXPECT_TRUE(probe.checks_energy());
  Outcome o = run_guarded(sys, s, s.cell->deposition_dt, 0.02);
  EXPECT_FALSE(o.stopped) << o.message;
  EXPECT_NEAR(mean_height(sys), z0, 0.01 * z0);
  start_shear(sys, s);
  o = run_guarded(sys, s, s.dt, 0.02, s.cell->v_shear);
  EXPECT_FALSE(o.stopped) << o.message;
}

// Diameters uniform in [0.5, 2] mm: a size ratio of 4. The bound comes from the smallest pair.
// Expected: stable pouring and shear at the default steps.
TEST(Stability, SizeRatioFour) {
  const Scene s = parse_scene(kCell, "ratio4", {"cell.diameter_min=0.5e-3", "cell.diameter_max=2.0e-3"});
  const Scene mono = parse_scene(kCell, "ratio1");
  EXPECT_LT(s.cell->deposition_dt, mono.cell->deposition_dt);
  const Outcome o = deposit_and_shear(s, 0.02);
  EXPECT_FALSE(o.stopped) << o.message;
  EXPECT_LT(o.max_overlap, kMaxOverlap);
}

// The energy guard on its own: a calm bed given energy from nowhere (every velocity scaled up
// between two checks, the speeds still below the ceiling) is stopped with the energy named.
TEST(Stability, EnergyFromNowhereIsCaught) {
  const Scene s = parse_scene(kCell, "energy");
  System sys(s);
  sys.set_dt(s.cell->deposition_dt);
  HealthGuard guard(s, sys, s.cell->deposition_dt);
  sys.run(2000);
  ASSERT_FALSE(guard.check(sys));
  Particles& p = sys.particles();
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!p.fixed[i]) p.v[i] = p.v[i] + Vec3{0.3 * guard.speed_limit() / kSpeedFactor, 0, 0};
  sys.run(10);
  const auto f = guard.check(sys);
  ASSERT_TRUE(f.has_value());
  EXPECT_NE(f->find("energy grew"), std::string::npos) << *f;
}

// The speed guard on its own: one grain kicked to twice the ceiling is named.
TEST(Stability, GrainFasterThanAnySourceIsCaught) {
  const Scene s = parse_scene(kCell, "speed");
  System sys(s);
  sys.set_dt(s.cell->deposition_dt);
  HealthGuard guard(s, sys, s.cell->deposition_dt);
  sys.run(100);
  ASSERT_FALSE(guard.check(sys));
  Particles& p = sys.particles();
  std::size_t i = 0;
  while (p.fixed[i]) ++i;
  p.v[i] = {0, 2.0 * guard.speed_limit(), 0};
  const auto f = guard.check(sys);
  ASSERT_TRUE(f.has_value());
  EXPECT_NE(f->find("particle " + std::to_string(p.id[i]) + " moves at"), std::string::npos) << *f;
}
