// The batched pair loop (engine/contact/batch.hpp, the default) against the scalar reference loop
// (System::set_reference_kernel, STYLE.md: faster variants are tested against a scalar kernel):
// the same forces, torques, trajectories and contact history to round-off, on dense polydisperse
// beds dry and wet, with one material (the hoisted constants) and two (constants per lane, one
// of them without rolling friction), with 1 and 2 threads, and on a pair whose normal turns too
// fast for the series rotation (the lanes the scalar laws evaluate again).
#include <gtest/gtest.h>

#include <utility>
#include <vector>

#include "engine/system.hpp"
#include "tests/support/beds.hpp"

using namespace wetdem;

namespace {

Material beads(const std::string& name, bool wet, double mu_r) {
  Material m;
  m.name = name;
  m.density = 2000;
  m.poisson_ratio = 0.3;
  m.youngs_modulus = 2 * (1 - 0.09) * 5e6;
  m.damping_an = 5e-6;
  m.friction = 0.3;
  m.rolling_friction = mu_r;
  if (wet) {
    m.surface_tension = 0.1;
    m.contact_angle = 20 * 3.14159265358979 / 180;
    m.bridge_volume = 1e-10;
  }
  return m;
}

// A compressed, jittered lattice of n_side^2 x 4 beads with random velocities and spins on a
// moving floor, periodic in x and y: most listed pairs touch, springs load and slide.
Scene bed(bool wet, bool two_materials, int n_side = 6) {
  std::vector<Material> materials{beads("a", wet, 0.005)};
  if (two_materials) {
    Material b = beads("b", wet, 0.0);
    b.friction = 0.1;
    b.youngs_modulus *= 2;
    materials.push_back(b);
  }
  test::RandomBed bed;
  bed.n_side = n_side;
  bed.layers = 4;
  bed.pitch = bed.pitch_z = 0.88e-3;  // below the smallest diameter
  bed.z_offset = 0.55;
  bed.radius = 0.45e-3;
  bed.radius_spread = 0.07e-3;
  bed.jitter = 0.05;
  bed.jitter_z = 0.02e-3;
  bed.spin = 50;
  bed.materials = two_materials ? 2 : 1;
  bed.seed = 7;
  return test::random_bed(bed, std::move(materials), "batch");
}

void expect_same(const System& a, const System& b, double tol) {
  const auto& pa = a.particles();
  const auto& pb = b.particles();
  ASSERT_EQ(pa.size(), pb.size());
  double fs = 0, ts = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    fs = std::max(fs, norm(pb.f[i]));
    ts = std::max(ts, norm(pb.t[i]));
  }
  ASSERT_GT(fs, 0);
  ASSERT_GT(ts, 0);
  for (std::size_t i = 0; i < pa.size(); ++i) {
    EXPECT_LE(norm(pa.f[i] - pb.f[i]), tol * fs) << i;
    EXPECT_LE(norm(pa.t[i] - pb.t[i]), tol * ts) << i;
    EXPECT_LE(norm(pa.x[i] - pb.x[i]), 1e-12) << i;
    EXPECT_LE(norm(pa.w[i] - pb.w[i]), tol * (1 + norm(pb.w[i]))) << i;
  }
  const auto& ha = a.pair_history();
  const auto& hb = b.pair_history();
  ASSERT_EQ(ha.size(), hb.size());
  double hs = 0;
  for (const auto& h : hb) hs = std::max(hs, norm(h.ft));
  for (std::size_t k = 0; k < ha.size(); ++k) {
    EXPECT_EQ(ha[k].touching, hb[k].touching) << k;
    EXPECT_EQ(ha[k].bridge, hb[k].bridge) << k;
    EXPECT_LE(norm(ha[k].ft - hb[k].ft), tol * hs) << k;
  }
  EXPECT_EQ(a.contacts(), b.contacts());
  EXPECT_EQ(a.bridges(), b.bridges());
}

// Both kernels from the same scene: forces of the initial state, then after `steps` steps.
// 1e-12 of the scale is round-off (the compiler may fuse multiply-adds differently in lanes);
// over a few hundred steps of a dense bed round-off stays far below 1e-9 (as between 1 and 2
// threads, test_determinism.cpp).
void compare(const Scene& scene, int threads, long steps) {
  System batched(scene, threads), reference(scene, threads);
  reference.set_reference_kernel(true);
  ASSERT_FALSE(batched.reference_kernel());
  batched.compute_forces();
  reference.compute_forces();
  ASSERT_GT(batched.contacts(), 2 * scene.particles.size()) << "a dense bed";
  expect_same(batched, reference, 1e-12);
  batched.run(steps);
  reference.run(steps);
  expect_same(batched, reference, 1e-9);
}

}  // namespace

TEST(BatchKernel, DryOneMaterialMatchesReference) { compare(bed(false, false), 1, 300); }
TEST(BatchKernel, WetOneMaterialMatchesReference) {
  const Scene s = bed(true, false);
  compare(s, 1, 300);
  System sys(s, 1);
  sys.run(300);
  EXPECT_GT(sys.bridges(), sys.contacts()) << "bridges across gaps must be exercised";
}
TEST(BatchKernel, TwoMaterialsMatchReference) {
  compare(bed(false, true), 1, 300);
  compare(bed(true, true), 1, 300);
}
TEST(BatchKernel, TwoThreadsMatchReference) {
  compare(bed(false, false), 2, 300);
  compare(bed(true, true), 2, 300);
}

TEST(BatchKernel, FastTurningPairMatchesReference) {
  // Two touching beads spun around each other: the normal turns by ~5e-3 rad per step, beyond
  // the series form of the tangent-plane rotation (1e-3 rad), so these lanes are redone by the
  // scalar laws; the loaded springs must come out as the reference's.
  Scene s;
  s.file = "turn";
  s.dt = 1e-6;
  s.gravity = {0, 0, 0};
  s.materials = {beads("a", false, 0.005)};
  const double r = 0.5e-3;
  for (int k = 0; k < 2; ++k) {
    ParticleSpec p;
    p.id = k;
    p.radius = r;
    p.position = {k ? -0.99 * r : 0.99 * r, 0, 0};
    p.velocity = {0, k ? -2.5 : 2.5, 0};
    p.angular_velocity = {0, 0, k ? 3000.0 : -3000.0};
    s.particles.push_back(p);
  }
  System batched(s, 1), reference(s, 1);
  reference.set_reference_kernel(true);
  for (int step = 0; step < 5; ++step) {
    batched.step();
    reference.step();
    ASSERT_EQ(batched.contacts(), 1u);
    expect_same(batched, reference, 1e-12);
  }
}
