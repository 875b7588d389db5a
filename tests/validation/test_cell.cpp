// The generated split-bottom shear cell (PHYSICS.md §1, §3; issue 3): particle count from the
// packing efficiency, no initial overlaps, diameters within bounds, glued floor grains inside
// their half of the split bottom, a deposited bed of solid fraction 0.55–0.64, bottom grains
// dragged along by their plates, reproducible deposition stopping on a material-independent
// criterion.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <cstring>
#include <numbers>

#include "engine/cell.hpp"
#include "engine/observers/series.hpp"
#include "engine/observers/stress.hpp"
#include "engine/system.hpp"

using namespace wetdem;

namespace {

const char* kCiCell = R"(
[simulation]
duration = 1.0
[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6
friction = 0.1
rolling_friction = 0.005
[cell]
size_dp = [5, 12, 12]
fill_height_dp = 8
material = "beads"
seed = 3
)";

Scene ci_cell(const std::vector<std::string>& sets = {}) { return parse_scene(kCiCell, "ci", sets); }

double sphere_volume(double r) { return 4.0 / 3.0 * std::numbers::pi * r * r * r; }

std::string fmt_cell(double lx, int ly) {
  return "Lx = " + std::to_string(lx) + " d_p, Ly = " + std::to_string(ly) + " d_p";
}

}  // namespace

TEST(Cell, GeneratedBedHasTheRequestedVolumeNoOverlapsAndBoundedDiameters) {
  const Scene s = ci_cell();
  ASSERT_TRUE(s.cell);
  const double d = 0.5 * (0.83e-3 + 1.24e-3);
  const double lx = 5 * d, ly = 12 * d, h = 8 * d;
  double volume = 0, v_max = 0;
  std::size_t mobile = 0;
  for (const auto& p : s.particles) {
    EXPECT_GE(2 * p.radius, 0.83e-3 * (1 - 1e-12));
    EXPECT_LE(2 * p.radius, 1.24e-3 * (1 + 1e-12));
    if (p.fixed) continue;
    ++mobile;
    volume += sphere_volume(p.radius);
    v_max = std::max(v_max, sphere_volume(p.radius));
  }
  // Diameters are drawn until the volume is closest to 0.64 Lx Ly H: within half a particle.
  EXPECT_NEAR(volume, 0.64 * lx * ly * h, 0.5 * v_max);
  // ~ 0.64 V / <pi d^3/6> particles: the count follows from the packing efficiency.
  const double mean_v = std::numbers::pi / 6 * (std::pow(1.24e-3, 4) - std::pow(0.83e-3, 4)) /
                        (4 * (1.24e-3 - 0.83e-3));
  EXPECT_NEAR(static_cast<double>(mobile), 0.64 * lx * ly * h / mean_v, 0.05 * mobile);
  // No overlaps, across the periodic x boundary too (O(N^2) check).
  for (std::size_t i = 0; i < s.particles.size(); ++i)
    for (std::size_t j = i + 1; j < s.particles.size(); ++j) {
      Vec3 dx = s.particles[i].position - s.particles[j].position;
      dx.x -= lx * std::nearbyint(dx.x / lx);
      ASSERT_GE(norm(dx), s.particles[i].radius + s.particles[j].radius) << i << " " << j;
    }
  EXPECT_FALSE(s.glued_a.empty());
  EXPECT_FALSE(s.glued_b.empty());
}

TEST(Cell, GluedFloorGrainsStayInTheirHalfAndNeverOverlap) {
  // Every Ly from 10 to 80 d_p (odd and even row counts alike), at a few Lx: each glued grain
  // belongs to the wall of its half and lies inside it (y + r <= Ly/2 for wall A, y - r >= Ly/2
  // for B: none straddles the split, PHYSICS.md §3), and no two glued grains overlap at any
  // moment of shear. Grains of one wall move together, so a same-wall pair keeps its periodic
  // distance; grains of opposite walls slide past each other along x, so over all x offsets their
  // closest approach is sqrt(dy^2 + dz^2), which must reach r_i + r_j. Also each half's floor
  // has as many grains as the other (rows of the same count).
  int cells = 0;
  for (double lx : {5.0, 10.0, 20.0})
    for (int ly = 10; ly <= 80; ++ly) {
      CellSpec c;
      c.size_dp = {lx, static_cast<double>(ly), 6};
      c.fill_height_dp = 1;  // the bed is not under test
      c.seed = static_cast<std::uint64_t>(ly);
      const CellLayout cell = build_cell(c);
      SCOPED_TRACE(fmt_cell(lx, ly));
      const double half = 0.5 * cell.ly;
      const auto& g = cell.glued;
      ASSERT_EQ(g.size(), cell.glued_side.size());
      std::size_t floor_a = 0, floor_b = 0;
      for (std::size_t i = 0; i < g.size(); ++i) {
        const double y = g[i].position.y, r = g[i].radius;
        const int side = cell.glued_side[i];
        ASSERT_TRUE(side == -1 || side == 1);
        if (side < 0)
          ASSERT_LE(y + r, half) << "a grain of wall A reaches across the split, grain " << i;
        else
          ASSERT_GE(y - r, half) << "a grain of wall B reaches across the split, grain " << i;
        if (g[i].position.z - r < 0.5 * c.diameter_max) (side < 0 ? floor_a : floor_b) += 1;
      }
      EXPECT_EQ(floor_a, floor_b);
      EXPECT_GT(floor_a, 0u);
      for (std::size_t i = 0; i < g.size(); ++i)
        for (std::size_t j = i + 1; j < g.size(); ++j) {
          Vec3 d = g[i].position - g[j].position;
          const double s = g[i].radius + g[j].radius;
          if (cell.glued_side[i] == cell.glued_side[j]) {
            d.x -= cell.lx * std::nearbyint(d.x / cell.lx);
            ASSERT_GE(norm(d), s) << "same wall, grains " << i << " " << j;
          } else {
            ASSERT_GE(std::hypot(d.y, d.z), s) << "opposite walls, grains " << i << " " << j;
          }
        }
      ++cells;
    }
  EXPECT_EQ(cells, 3 * 71);
}

TEST(Cell, DepositionStopsOnTheRmsSpeedAndTheHeightDrift) {
  // The criterion of PHYSICS.md §3, against the test's own measurement of the bed at each check:
  // rms speed of the mobile grains in sqrt(g d_p), their mean height in d_p, and its drift over
  // the window (the heights `window_steps` apart); the deposition stops at the first check where
  // the free-fall time has passed, both are below their thresholds and the window is full.
  const Scene s = ci_cell();
  const double d = 0.5 * (0.83e-3 + 1.24e-3), g = 9.81;
  System sys(s, 1);
  DepositionMonitor monitor(s);
  const long w = monitor.window_steps();
  EXPECT_EQ(w % kDepositionCheckSteps, 0);
  // The window is kDepositionWindow sqrt(d_p/g), rounded up to whole checks.
  EXPECT_GE(static_cast<double>(w) * s.cell->deposition_dt, kDepositionWindow * std::sqrt(d / g));
  EXPECT_LT(static_cast<double>(w - kDepositionCheckSteps) * s.cell->deposition_dt,
            kDepositionWindow * std::sqrt(d / g));
  // Not before the free-fall time from the top of the inserted region.
  double z_top = 0;
  for (const auto& p : s.particles) z_top = std::max(z_top, p.position.z);
  const double t_fall = std::sqrt(2 * z_top / g);
  std::map<long, double> height;  // by step
  int checks = 0, settled_checks = 0;
  const DepositionResult r = deposit(sys, s, monitor, [&](const System& q, const DepositionCheck& c) {
    ++checks;
    const auto& p = q.particles();
    double v2 = 0, z = 0, n = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (!p.fixed[i]) v2 += norm2(p.v[i]), z += p.x[i].z, n += 1;
    const double rms = std::sqrt(v2 / n) / std::sqrt(g * d), h = z / n / d;
    height[q.step_count()] = h;
    EXPECT_NEAR(c.rms_speed, rms, 1e-12 * rms);
    EXPECT_NEAR(c.mean_height, h, 1e-12 * h);
    const auto then = height.find(q.step_count() - w);
    if (then == height.end()) {
      EXPECT_TRUE(std::isnan(c.height_drift)) << "no drift before the window is full";
      EXPECT_FALSE(c.settled);
      return;
    }
    const double drift = std::abs(h - then->second) / (static_cast<double>(w) * q.dt());
    EXPECT_NEAR(c.height_drift, drift, 1e-9 * drift + 1e-15);
    const bool calm = rms < s.cell->until_rms_speed && drift < s.cell->until_height_drift;
    EXPECT_EQ(c.settled, calm && q.time() >= t_fall);
    settled_checks += c.settled;
  });
  ASSERT_TRUE(r.settled) << "rms " << r.last.rms_speed << " drift " << r.last.height_drift;
  EXPECT_EQ(settled_checks, 1) << "it stops at the first calm check";
  EXPECT_LT(r.last.rms_speed, s.cell->until_rms_speed);
  EXPECT_LT(r.last.height_drift, s.cell->until_height_drift);
  std::cout << "deposition settled after " << r.duration << " s, " << checks << " checks: rms "
            << r.last.rms_speed << " sqrt(g d_p), drift " << r.last.height_drift << " d_p/s\n";

  // Stopped by max_duration first: not settled, and the result says so.
  const Scene short_pour = ci_cell({"cell.deposition.max_duration=0.05"});
  System b(short_pour, 1);
  const DepositionResult rb = deposit(b, short_pour);
  EXPECT_FALSE(rb.settled);
  EXPECT_NEAR(rb.duration, 0.05, short_pour.cell->deposition_dt);
}

TEST(Cell, DepositionCriterionDoesNotDependOnTheMaterial) {
  // The same grain speeds give the same rms speed (in sqrt(g d_p)) at 850 and 2000 kg/m³ (a
  // kinetic energy per grain would differ by 2000/850), and so the same verdict.
  for (double v : {0.001, 0.02}) {
    std::vector<double> rms;
    for (const char* rho : {"material.beads.density=850", "material.beads.density=2000"}) {
      const Scene s = ci_cell({rho});
      System sys(s, 1);
      auto& p = sys.particles();
      for (std::size_t i = 0; i < p.size(); ++i)
        if (!p.fixed[i]) p.v[i] = {0.6 * v, 0, 0.8 * v};  // |v| = v
      DepositionMonitor m(s);
      rms.push_back(m.check(sys).rms_speed);
    }
    const double expected = v / std::sqrt(9.81 * 0.5 * (0.83e-3 + 1.24e-3));
    EXPECT_NEAR(rms[0], expected, 1e-12 * expected);
    EXPECT_EQ(rms[0], rms[1]);
  }
}

TEST(Cell, RemovedKineticEnergyCriterionIsRefusedNamingItsReplacements) {
  try {
    ci_cell({"cell.deposition.until_kinetic_energy=1e-9"});
    FAIL() << "accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("until_rms_speed"), std::string::npos) << m;
    EXPECT_NE(m.find("until_height_drift"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "one line";
  }
}

TEST(Cell, DepositionIsReproducibleAndSettlesToARandomPacking) {
  const Scene s = ci_cell();
  System a(s, 1), b(s, 1);
  const DepositionResult ra = deposit(a, s);
  deposit(b, s);
  EXPECT_TRUE(ra.settled) << "rms " << ra.last.rms_speed << " drift " << ra.last.height_drift;
  const auto& pa = a.particles();
  const auto& pb = b.particles();
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_EQ(0, std::memcmp(pa.x.data(), pb.x.data(), pa.size() * sizeof(Vec3)))
      << "same seed and thread count: the same packing, bit for bit";

  // Solid fraction of the bulk: spheres' volume in a slab away from the glued layers and the
  // surface, counted by exact slicing of each sphere in z (the slab spans the whole x-y section
  // between the side layers).
  const double d = 0.5 * (0.83e-3 + 1.24e-3);
  const double ly = 12 * d, lx = 5 * d;
  const double y0 = 1.24e-3 + 0.5 * d, y1 = ly - 1.24e-3 - 0.5 * d;
  const double z0 = 2.5 * d, z1 = 6.0 * d;
  double vol = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    if (pa.fixed[i]) continue;
    const Vec3& x = pa.x[i];
    const double r = pa.r[i];
    if (x.y < y0 || x.y > y1) continue;
    // Volume of the sphere between z0 and z1: integral of pi (r^2 - u^2) du.
    const double lo = std::clamp(z0 - x.z, -r, r), hi = std::clamp(z1 - x.z, -r, r);
    vol += std::numbers::pi * (r * r * (hi - lo) - (hi * hi * hi - lo * lo * lo) / 3.0);
  }
  const double phi = vol / (lx * (y1 - y0) * (z1 - z0));
  std::cout << "bulk solid fraction " << phi << ", deposition " << ra.duration << " s\n";
  // Random packings of polydisperse frictional spheres lie between loose (0.55) and close (0.64).
  EXPECT_GT(phi, 0.55);
  EXPECT_LT(phi, 0.64);
}

// A dry-poured cohesive bed (cell.deposition.dry, PHYSICS.md §3): while it settles no bridge
// forms, so it settles as the dry bed does, denser than the same bed poured wet (bridges hold the
// grains where they first touch: cohesive powders pack loosely; Valverde & Castellanos, Phys. Rev.
// E 2006). Once the bridges are back on, every touching pair and grain-wall contact holds one
// after the next step, as PHYSICS.md §2 forms them (at contact), and none elsewhere.
TEST(Cell, DryPouredCohesiveBedSettlesAsTheDryBedThenBridgesFormAtItsContacts) {
  const std::vector<std::string> wet = {"material.beads.surface_tension=0.16",
                                        "material.beads.contact_angle_deg=20",
                                        "material.beads.bridge_volume=1e-10"};
  std::vector<std::string> dry_poured = wet;
  dry_poured.push_back("cell.deposition.dry=true");
  const Scene s_dry = ci_cell(), s_wet = ci_cell(wet), s_poured = ci_cell(dry_poured);
  ASSERT_TRUE(s_poured.cell->deposition_dry);
  ASSERT_FALSE(s_wet.cell->deposition_dry);
  auto mean_height = [](const System& sys) {
    const auto& p = sys.particles();
    double z = 0, n = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (!p.fixed[i]) z += p.x[i].z, n += 1;
    return z / n;
  };
  System dry(s_dry, 1), wetted(s_wet, 1), poured(s_poured, 1);
  deposit(dry, s_dry);
  deposit(wetted, s_wet);
  poured.set_bridges(false);
  EXPECT_FALSE(poured.bridges_on());
  deposit(poured, s_poured);
  EXPECT_EQ(poured.bridges(), 0u) << "no bridge while the bed settles dry";
  EXPECT_GT(wetted.bridges(), 0u);
  const double h_dry = mean_height(dry), h_wet = mean_height(wetted), h_poured = mean_height(poured);
  const double d = 0.5 * (0.83e-3 + 1.24e-3);
  std::cout << "mean grain height: dry " << h_dry / d << " d_p, dry-poured cohesive " << h_poured / d
            << ", poured wet " << h_wet / d << "\n";
  // The same packing statistics as the dry bed (another sample of it: the pour is chaotic, and the
  // neighbour lists differ, so the beds are not the same bit for bit): within 2 % of its height;
  // the wet-poured bed stands at least 5 % higher.
  EXPECT_NEAR(h_poured, h_dry, 0.02 * h_dry);
  EXPECT_GT(h_wet, 1.05 * h_dry);

  poured.set_bridges(true);
  EXPECT_TRUE(poured.bridges_on());
  start_shear(poured, s_poured);
  poured.step();
  ASSERT_GT(poured.contacts(), poured.particles().size());
  EXPECT_EQ(poured.bridges(), poured.contacts()) << "a bridge at every contact, none elsewhere";
}

TEST(Cell, BottomGrainsFollowTheirPlates) {
  const Scene s = ci_cell();
  System sys(s, 1);
  deposit(sys, s);
  start_shear(sys, s);
  sys.run(std::lround(0.2 / s.dt));
  // Mobile particles within 3 d_p of the bottom, away from the split: mean v_x has the sign of
  // their plate (-V/2 for y < Ly/2, +V/2 above) and at least a tenth of its magnitude.
  const double d = 0.5 * (0.83e-3 + 1.24e-3), ly = 12 * d, v = 0.016;
  double va = 0, vb = 0;
  int na = 0, nb = 0;
  const auto& p = sys.particles();
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.fixed[i] || p.x[i].z > 3 * d) continue;
    if (p.x[i].y < 0.5 * ly - d) va += p.v[i].x, ++na;
    if (p.x[i].y > 0.5 * ly + d) vb += p.v[i].x, ++nb;
  }
  ASSERT_GT(na, 5);
  ASSERT_GT(nb, 5);
  va /= na;
  vb /= nb;
  std::cout << "bottom mean vx: A " << va << " B " << vb << " m/s\n";
  EXPECT_LT(va, -0.1 * v / 2);
  EXPECT_GT(vb, 0.1 * v / 2);
}

TEST(Cell, OneAndTwoThreadsAgreeOnASmallCell) {
  // The deposited bed (1 thread) is copied; the copy shears with 2 threads. Summation order
  // differs between thread counts, so over 2000 steps of shear the two may differ by round-off
  // only: positions within 1e-12 m, forces within 1e-8 of the largest force. (Over a whole pour
  // round-off grows chaotically to the grain scale, so a pour is not a round-off comparison.)
  const Scene s = ci_cell();
  System a(s, 1);
  deposit(a, s);
  start_shear(a, s);
  System b = a;
  b.set_threads(2);
  a.run(2000);
  b.run(2000);
  ASSERT_GT(a.contacts(), a.particles().size());
  double worst_x = 0, worst_f = 0, f_max = 0;
  for (std::size_t i = 0; i < a.particles().size(); ++i) {
    worst_x = std::max(worst_x, norm(a.particles().x[i] - b.particles().x[i]));
    worst_f = std::max(worst_f, norm(a.particles().f[i] - b.particles().f[i]));
    f_max = std::max(f_max, norm(a.particles().f[i]));
  }
  std::cout << "1 vs 2 threads after 2000 steps: |dx| " << worst_x << " m, |df|/f_max "
            << worst_f / f_max << "\n";
  EXPECT_LT(worst_x, 1e-12);
  EXPECT_LT(worst_f, 1e-8 * f_max);
}

TEST(Cell, BadCellInputIsRefused) {
  EXPECT_THROW(ci_cell({"cell.packing_efficiency=0.8"}), InputError);
  EXPECT_THROW(ci_cell({"cell.fill_height_dp=13"}), InputError);
  EXPECT_THROW(ci_cell({"cell.diameter_max=0.5e-3"}), InputError);
  EXPECT_THROW(ci_cell({"cell.walls=bumpy"}), InputError);
  EXPECT_THROW(ci_cell({"simulation.dt=1e-4"}), InputError);
  try {
    ci_cell({"cell.fill_height_dp=13"});
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cell.fill_height_dp"), std::string::npos) << e.what();
  }
}

TEST(Cell, WallsCarryTheWeightOfASettledBed) {
  // Momentum balance of a bed at rest: the walls push up with the bed's weight. With flat walls
  // all support is in System::wall_forces() (bottoms, and the side walls through friction).
  // Tolerance 2 %: the bed may still vibrate slightly.
  const Scene s = ci_cell({"cell.walls=flat"});
  System sys(s, 1);
  const DepositionResult d = deposit(sys, s);
  ASSERT_TRUE(d.settled);
  double weight = 0, support = 0;
  const auto& p = sys.particles();
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!p.fixed[i]) weight += p.m[i] * 9.81;
  // Let the settled bed rest another 0.05 s, then average over 2000 steps to smooth any remaining
  // vibration.
  sys.run(std::lround(0.05 / sys.dt()));
  for (int k = 0; k < 2000; ++k) {
    sys.step();
    for (const Vec3& f : sys.wall_forces()) support -= f.z / 2000.0;
  }
  std::cout << "weight " << weight << " N, wall support " << support << " N\n";
  EXPECT_NEAR(support, weight, 0.02 * weight);
}

TEST(Cell, StressOfASettledBedIsTheWeightAbove) {
  // A bed at rest on a floor between frictionless side walls: at every height the vertical
  // stress carries the weight of the grains above, sigma_zz(z) Lx Ly = W(z) (Newton's third law,
  // no wall friction to take a share). Coarse-grained from the recorded contact forces over 40
  // samples; compared in the interior (2.5 d_p above the floor to 3 d_p below the surface)
  // within 3 % (issue 4), W from exact sphere slices.
  Scene s = ci_cell({"cell.walls=flat"});
  Material slick = s.materials[0];
  slick.name = "slick";
  slick.friction = 0;
  slick.rolling_friction = 0;
  s.materials.push_back(slick);
  s.walls[2].material = s.walls[3].material = 1;  // the side walls
  System sys(s, 1);
  ASSERT_TRUE(deposit(sys, s).settled);
  sys.run(std::lround(0.05 / sys.dt()));
  const double d = 0.5 * (0.83e-3 + 1.24e-3), lx = 5 * d, ly = 12 * d;
  FieldGrid g;
  g.lx = lx;
  g.y0 = 0;
  g.ny = 1;
  g.dy = ly;
  g.z0 = 0;
  g.nz = 12;
  g.dz = d;
  StressAccumulator st(g);
  for (int k = 0; k < 40; ++k) {
    sys.set_record_contacts(true);
    sys.step();
    std::vector<ContactRecord> c;
    for (const auto& r : sys.contact_forces()) c.push_back({r.to, r.from, r.f});
    st.add_sample(sys.particles(), c);
    sys.set_record_contacts(false);
    sys.run(10);
  }
  const std::vector<double> szz = st.sigma(2, 2);
  const auto& p = sys.particles();
  double top = 0;
  for (std::size_t i = 0; i < p.size(); ++i) top = std::max(top, p.x[i].z + p.r[i]);
  // Weight above height z: each sphere's mass times the fraction of its volume above z.
  auto weight_above = [&](double z) {
    double w = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double r = p.r[i], h = std::clamp(p.x[i].z + r - z, 0.0, 2 * r);  // cap height
      w += p.m[i] * 9.81 * (h * h * (3 * r - h)) / (4 * r * r * r);
    }
    return w;
  };
  int checked = 0;
  for (int k = 0; k < g.nz; ++k) {
    const double z_mid = (k + 0.5) * d;
    if (z_mid < 2.5 * d || z_mid > top - 3 * d) continue;
    // The row averages sigma_zz over [z_k, z_k + d]; W is linear in z there to high accuracy.
    const double w = weight_above(z_mid);
    std::cout << "z = " << z_mid / d << " d_p: sigma_zz Lx Ly = " << szz[k] * lx * ly
              << " N, weight above " << w << " N\n";
    EXPECT_NEAR(szz[k] * lx * ly, w, 0.03 * w);
    ++checked;
  }
  EXPECT_GE(checked, 2);
}

TEST(Cell, DryCiCellKeepsAFlatSurface) {
  // Dry grains do not heave (PHYSICS.md §6: A/A0 ~ 1): the shipped CI cell keeps |A/A0 - 1| below
  // 0.01 (issue 4) over 0.2 s of shear, sampled every 0.04 s. (The narrow CI cell dilates slowly
  // under shear, Reynolds dilatancy of a band that fills much of it: A/A0 = 1.005 at 0.3 s.)
  const Scene s = load_scene(std::string(WETDEM_SOURCE_DIR) + "/configs/ci.toml",
                             {"simulation.duration=0.2", "output.series.every=0.04"});
  System sys(s, 1);
  ASSERT_TRUE(deposit(sys, s).settled);
  start_shear(sys, s);
  CellSeries series(s, s.dt);
  series.sample(sys);
  const long n = std::lround(s.duration / s.dt);
  for (long k = 1; k <= n; ++k) {
    sys.step();
    if (series.due(k)) series.sample(sys);
  }
  const std::size_t nc = CellSeries::columns().size();
  ASSERT_EQ(series.samples(), 6u);
  for (std::size_t q = 0; q < series.samples(); ++q) {
    const double a = series.rows()[q * nc + 1];
    std::cout << "t = " << series.rows()[q * nc] << " s: A/A0 = " << a << "\n";
    EXPECT_NEAR(a, 1.0, 0.01);
  }
}
