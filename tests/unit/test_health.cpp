// find_failure (engine/health.hpp): a healthy cell passes; a non-finite velocity and a bed
// particle through the floor or a side wall are each reported with the particle's id.
#include <gtest/gtest.h>

#include <limits>

#include "engine/health.hpp"
#include "engine/scene.hpp"
#include "engine/system.hpp"

using namespace wetdem;

namespace {

const char* const kCell = R"(
[simulation]
duration = 0.01
[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6
[cell]
size_dp = [6, 8, 8]
fill_height_dp = 4
material = "beads"
)";

std::size_t first_mobile(const System& sys) {
  for (std::size_t i = 0; i < sys.particles().size(); ++i)
    if (!sys.particles().fixed[i]) return i;
  return 0;
}

}  // namespace

TEST(Health, AFreshCellIsHealthy) {
  const Scene s = parse_scene(kCell, "cell");
  System sys(s);
  EXPECT_FALSE(find_failure(sys, s).has_value());
}

TEST(Health, NonFiniteVelocityIsDivergence) {
  const Scene s = parse_scene(kCell, "cell");
  System sys(s);
  const std::size_t i = first_mobile(sys);
  sys.particles().v[i].y = std::numeric_limits<double>::quiet_NaN();
  const auto f = find_failure(sys, s);
  ASSERT_TRUE(f.has_value());
  EXPECT_NE(f->find("diverged: particle " + std::to_string(sys.particles().id[i])), std::string::npos) << *f;
}

TEST(Health, ParticleThroughTheFloorOrASideWallIsLost) {
  const Scene s = parse_scene(kCell, "cell");
  const double d_max = s.cell->diameter_max;
  {
    System sys(s);
    const std::size_t i = first_mobile(sys);
    sys.particles().x[i].z = s.domain_min.z - 1.01 * d_max;  // just beyond the slack of one d_max
    const auto f = find_failure(sys, s);
    ASSERT_TRUE(f.has_value());
    EXPECT_NE(f->find("left the cell"), std::string::npos) << *f;
  }
  {
    System sys(s);
    const std::size_t i = first_mobile(sys);
    sys.particles().x[i].y = s.domain_max.y + 0.99 * d_max;  // within the slack: not lost,
    const auto f = find_failure(sys, s);  // but its centre is past the wall: the overlap guard
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(f->find("left the cell"), std::string::npos) << *f;
    EXPECT_NE(f->find("overlap by"), std::string::npos) << *f;
    sys.particles().x[i].y = s.domain_max.y + 1.01 * d_max;
    EXPECT_TRUE(find_failure(sys, s).has_value());
  }
}
