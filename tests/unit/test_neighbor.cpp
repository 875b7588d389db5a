// Neighbour lists against the brute-force O(N^2) oracle (Cabana neighbor_unit_test style): the
// cell-list half list must hold exactly the pairs within R_i + R_j + reach, for random
// polydisperse boxes, periodic on some or all axes, and for cells narrower than three per axis;
// built on several threads it is the one-thread list.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "engine/neighbor.hpp"

using namespace wetdem;

namespace {

struct Case {
  std::array<bool, 3> periodic;
  Vec3 len;
  int n;
  double r_lo, r_hi, reach;
};

void check_against_brute_force(const Case& c, unsigned seed, int threads = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const Box box(c.periodic, {0, 0, 0}, c.len);
  std::vector<Vec3> x(c.n);
  std::vector<double> r(c.n);
  for (int i = 0; i < c.n; ++i) {
    // Non-periodic axes get some particles outside [0, L) too.
    for (int k = 0; k < 3; ++k)
      x[i][k] = c.periodic[k] ? c.len[k] * u01(rng) : c.len[k] * (1.2 * u01(rng) - 0.1);
    r[i] = c.r_lo + (c.r_hi - c.r_lo) * u01(rng);
  }
  NeighborList nl;
  nl.build(x, r, box, c.reach, 0.1 * c.r_lo, threads);
  if (threads > 1) {  // built in blocks of rows: the same list as on one thread
    NeighborList one;
    one.build(x, r, box, c.reach, 0.1 * c.r_lo, 1);
    EXPECT_EQ(nl.offset, one.offset);
    EXPECT_EQ(nl.partner, one.partner);
  }
  std::set<std::pair<std::uint32_t, std::uint32_t>> listed;
  for (std::uint32_t i = 0; i < nl.size(); ++i)
    for (std::uint32_t k = nl.offset[i]; k < nl.offset[i + 1]; ++k) {
      ASSERT_LT(i, nl.partner[k]) << "half list: j > i";
      if (k > nl.offset[i]) {
        ASSERT_LT(nl.partner[k - 1], nl.partner[k]) << "rows sorted, no repeats";
      }
      listed.emplace(i, nl.partner[k]);
    }
  const auto oracle = brute_force_pairs(x, r, box, c.reach);
  const std::set<std::pair<std::uint32_t, std::uint32_t>> expected(oracle.begin(), oracle.end());
  EXPECT_EQ(listed.size(), nl.pairs()) << "no duplicate pairs";
  EXPECT_EQ(listed, expected);
  EXPECT_GT(expected.size(), 0u) << "the case must have pairs to compare";
}

}  // namespace

TEST(NeighborList, MatchesBruteForceFullyPeriodic) {
  for (unsigned seed = 1; seed <= 5; ++seed)
    check_against_brute_force({{true, true, true}, {0.02, 0.015, 0.01}, 600, 4e-4, 6e-4, 3e-4}, seed);
}

TEST(NeighborList, MatchesBruteForcePeriodicInXOnly) {
  for (unsigned seed = 1; seed <= 5; ++seed)
    check_against_brute_force({{true, false, false}, {0.01, 0.02, 0.02}, 800, 4e-4, 6e-4, 5e-4}, seed);
}

TEST(NeighborList, MatchesBruteForceOnSeveralThreads) {
  for (int threads : {2, 3})
    check_against_brute_force({{true, false, false}, {0.01, 0.02, 0.02}, 800, 4e-4, 6e-4, 5e-4}, 11,
                              threads);
}

TEST(NeighborList, MatchesBruteForceOpen) {
  check_against_brute_force({{false, false, false}, {0.01, 0.01, 0.01}, 500, 3e-4, 9e-4, 1e-4}, 7);
}

TEST(NeighborList, MatchesBruteForceWithFewerThanThreeCellsPerAxis) {
  // 2 and 1 cells along x and z: the -1 and +1 neighbour cells coincide and must count once.
  check_against_brute_force({{true, true, true}, {0.0045, 0.02, 0.0046}, 300, 5e-4, 6e-4, 1e-4}, 3);
}

TEST(NeighborList, RebuildCriterionIsHalfTheSkin) {
  const Box box({true, true, true}, {0, 0, 0}, {0.01, 0.01, 0.01});
  std::vector<Vec3> x{{0.001, 0.001, 0.001}, {0.005, 0.005, 0.005}};
  std::vector<double> r{5e-4, 5e-4};
  NeighborList nl;
  const double skin = 2e-4;
  nl.build(x, r, box, skin, skin);
  x[0].x += 0.49 * skin;
  EXPECT_FALSE(nl.needs_rebuild(x, box));
  x[0].x += 0.02 * skin;  // now 0.51 skin
  EXPECT_TRUE(nl.needs_rebuild(x, box));
  // A periodic wrap is not a displacement.
  x[0].x = 0.001 + 0.01 - 0.1 * skin;
  EXPECT_FALSE(nl.needs_rebuild(x, box));
}
