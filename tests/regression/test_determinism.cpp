// Determinism and thread invariance on a ~50-particle polydisperse wet box with walls
// (STYLE.md regression tests): the same scene and thread count give bit-identical states; so do
// different thread counts; the contact history survives neighbour-list rebuilds.
#include <gtest/gtest.h>

#include <cstring>

#include "engine/system.hpp"
#include "tests/support/beds.hpp"

using namespace wetdem;

namespace {

// The ~50-particle polydisperse wet box (tests/support/beds.hpp): 4 x 4 columns of 3 beads.
Scene wet_box(int n_side = 4) {
  test::RandomBed bed;
  bed.n_side = n_side;
  return test::random_bed(bed, {test::regression_beads()}, "regression");
}

std::vector<double> state(const System& sys) {
  std::vector<double> out;
  const auto& p = sys.particles();
  for (std::size_t i = 0; i < p.size(); ++i)
    for (const Vec3* a : {&p.x[i], &p.v[i], &p.w[i], &p.f[i], &p.t[i]})
      out.insert(out.end(), {a->x, a->y, a->z});
  return out;
}

}  // namespace

TEST(Determinism, SameThreadCountIsBitIdentical) {
  for (int threads : {1, 2}) {
    System a(wet_box(), threads), b(wet_box(), threads);
    a.run(3000);
    b.run(3000);
    const auto sa = state(a), sb = state(b);
    ASSERT_EQ(sa.size(), sb.size());
    EXPECT_EQ(0, std::memcmp(sa.data(), sb.data(), sa.size() * sizeof(double)))
        << "threads = " << threads;
    EXPECT_GT(a.neighbors().builds, 1) << "the run must cross neighbour-list rebuilds";
    EXPECT_GT(a.bridges(), 0u) << "the scene must exercise the capillary path";
  }
}

// Threaded steps run on per-thread domains that sum each particle's forces in the one-thread
// order (engine/system.hpp, Domain), so the trajectories and contact histories do not depend on
// the thread count, bit for bit. Only the sum of the wall forces over the domains is formed in
// another order: it agrees to round-off (1e-12 of its scale). A re-sorted bed of 192 particles,
// so the domains have ghosts on both sides and the run crosses rebuilds.
TEST(Determinism, ThreadCountDoesNotChangeTrajectories) {
  Scene scene = wet_box(8);
  scene.sort = true;
  System one(scene, 1);
  one.run(3000);
  ASSERT_GT(one.neighbors().builds, 2) << "the run must cross neighbour-list rebuilds";
  ASSERT_GT(one.bridges(), 0u);
  for (int threads : {2, 3}) {
    SCOPED_TRACE("threads = " + std::to_string(threads));
    System many(scene, threads);
    many.run(3000);
    const auto s1 = state(one), sn = state(many);
    ASSERT_EQ(s1.size(), sn.size());
    EXPECT_EQ(0, std::memcmp(s1.data(), sn.data(), s1.size() * sizeof(double)));
    EXPECT_EQ(one.particles().id, many.particles().id);
    const auto& h1 = one.pair_history();
    const auto& hn = many.pair_history();
    ASSERT_EQ(h1.size(), hn.size());
    std::size_t differ = 0;
    for (std::size_t k = 0; k < h1.size(); ++k)
      differ += !(h1[k].ft == hn[k].ft && h1[k].xr == hn[k].xr && h1[k].bridge == hn[k].bridge &&
                  h1[k].touching == hn[k].touching);
    EXPECT_EQ(differ, 0u) << "pair histories";
    EXPECT_EQ(one.contacts(), many.contacts());
    EXPECT_EQ(one.bridges(), many.bridges());
    const Vec3 w1 = one.wall_forces()[0], wn = many.wall_forces()[0];
    EXPECT_LT(norm(w1 - wn), 1e-12 * norm(w1));
  }
}

// A threaded run keeps its state in the domains and fills particles(), the histories and the
// energies from them when they are read: reading must not change the run, and a change made
// through particles() (as start_shear sets the glued grains' velocities), or a new time step,
// must reach it as it reaches a one-thread run.
TEST(Determinism, ReadingAndChangingAThreadedRun) {
  Scene scene = wet_box(8);
  scene.sort = true;
  System quiet(scene, 2), read(scene, 2), one(scene, 1);
  quiet.run(1500);
  for (int s = 0; s < 1500; ++s) {
    read.step();
    EXPECT_GT(read.energy().kinetic + read.particles().x[0].z + read.largest_overlap().ratio, 0);
  }
  const auto sq = state(quiet), sr = state(read);
  EXPECT_EQ(0, std::memcmp(sq.data(), sr.data(), sq.size() * sizeof(double))) << "reading";

  one.run(1500);
  for (System* sys : {&one, &quiet}) {
    Particles& p = sys->particles();
    p.v[static_cast<std::size_t>(sys->index_of(7))] = {0.2, -0.1, 0.05};
    sys->set_dt(0.5 * sys->dt());
    sys->run(700);
  }
  const auto s1 = state(one), s2 = state(quiet);
  EXPECT_EQ(0, std::memcmp(s1.data(), s2.data(), s1.size() * sizeof(double))) << "changing";
  EXPECT_NE(0, std::memcmp(s1.data(), sq.data(), std::min(s1.size(), sq.size()) * sizeof(double)));
}

TEST(Determinism, ForcesAtStepZeroMatchStoredValues) {
  // Forces of the initial state, recomputed: compute_forces() is a pure function of the state.
  System a(wet_box(), 1);
  const auto s0 = state(a);
  a.compute_forces();
  const auto s1 = state(a);
  EXPECT_EQ(0, std::memcmp(s0.data(), s1.data(), s0.size() * sizeof(double)));
}

TEST(Determinism, ResortingKeepsTrajectoriesAndHistory) {
  // Re-sorting at every rebuild moves particles between rows and flips which particle owns a
  // pair; the contact and bridge history must follow the pair. The sorted and unsorted runs
  // differ only in summation order: positions agree to 1e-12 m after 3000 steps (~20 rebuilds).
  Scene sorted = wet_box(), plain = wet_box();
  sorted.sort = true;
  plain.sort = false;
  System a(sorted, 1), b(plain, 1);
  a.run(3000);
  b.run(3000);
  ASSERT_GT(a.neighbors().builds, 5);
  EXPECT_EQ(a.bridges(), b.bridges());
  EXPECT_EQ(a.contacts(), b.contacts());
  int moved = 0;
  for (std::size_t i = 0; i < b.particles().size(); ++i) {
    const int k = a.index_of(b.particles().id[i]);
    ASSERT_GE(k, 0);
    moved += (k != static_cast<int>(i));
    EXPECT_LT(norm(a.particles().x[k] - b.particles().x[i]), 1e-12) << "id " << b.particles().id[i];
    EXPECT_LT(norm(a.particles().v[k] - b.particles().v[i]), 1e-9) << "id " << b.particles().id[i];
  }
  EXPECT_GT(moved, 0) << "the sort must actually reorder particles";
}

// More threads than particles: the domains of the threads past the last particle own none (they
// used to write their force sums to row 0 of an empty array, a SIGSEGV of `wetdem run
// configs/example_drop.toml --threads 28`). The run is the one-thread run, bit for bit.
TEST(Determinism, MoreThreadsThanParticles) {
  Scene scene = wet_box();
  scene.particles.resize(2);  // one above the other, a bridge between them
  ASSERT_EQ(scene.particles.size(), 2u);
  System one(scene, 1);
  one.run(500);
  for (int threads : {3, 8}) {
    SCOPED_TRACE("threads = " + std::to_string(threads));
    System many(scene, threads);
    many.run(500);
    EXPECT_EQ(one.bridges(), many.bridges());
    const auto s1 = state(one), sn = state(many);
    ASSERT_EQ(s1.size(), sn.size());
    EXPECT_EQ(0, std::memcmp(s1.data(), sn.data(), s1.size() * sizeof(double)));
  }
}

// A system without particles (the scene reader refuses such a scene; one made in code) steps,
// sorted or not, on one thread or several: only the clock and the walls move.
TEST(Determinism, NoParticles) {
  Scene scene = wet_box(1);
  scene.particles.clear();
  for (const bool sort : {false, true})
    for (int threads : {1, 2}) {
      SCOPED_TRACE("sort = " + std::to_string(sort) + ", threads = " + std::to_string(threads));
      scene.sort = sort;
      System sys(scene, threads);
      sys.run(10);
      EXPECT_EQ(sys.step_count(), 10);
      EXPECT_EQ(sys.particles().size(), 0u);
      EXPECT_DOUBLE_EQ(sys.walls()[0].point.x, 10 * scene.dt * 0.01);
      EXPECT_EQ(sys.kinetic_energy(), 0.0);
    }
}
