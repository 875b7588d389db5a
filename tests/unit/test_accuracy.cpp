// Run time against error (study/accuracy.hpp): the shear-band fit recovers a known erf profile,
// the accuracy file is read into the reference and one-knob variants (bad input refused with its
// location), and the table's errors, scores and Pareto front follow from given metrics.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "engine/scene.hpp"
#include "study/accuracy.hpp"

using namespace wetdem;
namespace fs = std::filesystem;

namespace {

std::string write(const fs::path& dir, const std::string& name, const std::string& text) {
  fs::create_directories(dir);
  std::ofstream(dir / name) << text;
  return (dir / name).string();
}

}  // namespace

// v_x = (V/2) erf((y - y_c)/W) sampled on 1 mm cells with W = 3.1 mm: the crossing between two
// cells gives y_c to 1 % of a cell (the profile is odd about y_c, so the linear interpolation
// nearly cancels) and the secant slope W to 2 % (erf bends little within half a width). A flat
// row (no band, no crossing) gives no value.
TEST(Accuracy, BandFitRecoversAnErfProfile) {
  const double v_half = 0.08, yc = 0.0123, w = 0.0031;
  std::vector<double> y, z{0.001, 0.004, 0.007};
  for (int j = 0; j < 24; ++j) y.push_back((j + 0.5) * 1e-3);
  std::vector<double> vx;
  for (std::size_t k = 0; k < z.size(); ++k)
    for (double yy : y) vx.push_back(v_half * std::erf((yy - yc) / w));
  const BandFit b = fit_band(vx, y, z, v_half, 0.0045);
  EXPECT_NEAR(b.centre, yc, 1e-5);
  EXPECT_NEAR(b.width, w, 0.02 * w);
  EXPECT_EQ(b.cells, 3);
  const BandFit none = fit_band(std::vector<double>(vx.size(), v_half), y, z, v_half, 0.004);
  EXPECT_TRUE(std::isnan(none.centre));
}

TEST(Accuracy, FileGivesTheReferenceAndOneKnobVariants) {
  const fs::path dir = fs::temp_directory_path() / "wetdem-accuracy-test";
  write(dir, "scene.toml", "[simulation]\ndt = 1e-6\n");
  const std::string f = write(dir, "acc.toml", R"(
[accuracy]
scene = "scene.toml"
set = ["simulation.duration=0.1"]
[reference]
set = ["simulation.dt=5e-7"]
[[knob]]
name = "time step"
key = "simulation.dt"
values = [1e-6, 2e-6]
[[knob]]
name = "size"
key = "cell.size_dp"
values = [[5, 24, 12]]
[[knob]]
name = "shear time"
labels = ["short"]
sets = [["simulation.duration=0.05", "output.fields.window=[0.025, 0.05]"]]
)");
  const AccuracySpec s = load_accuracy(f);
  ASSERT_EQ(s.variants.size(), 5u);
  EXPECT_EQ(s.variants[0].knob, "reference");
  EXPECT_EQ(s.variants[0].sets, (std::vector<std::string>{"simulation.duration=0.1", "simulation.dt=5e-7"}));
  EXPECT_EQ(s.variants[2].sets.back(), "simulation.dt=2e-06");
  EXPECT_EQ(s.variants[3].sets.back(), "cell.size_dp=[5, 24, 12]");
  EXPECT_EQ(s.variants[4].sets.back(), "output.fields.window=[0.025, 0.05]");
  EXPECT_EQ(s.tolerance.at("A_over_A0"), 0.002);

  const std::string bad = write(dir, "bad.toml", "[accuracy]\nscene = \"scene.toml\"\n[[knob]]\nname = \"x\"\nkey = \"a\"\nvalue = [1]\n");
  try {
    load_accuracy(bad);
    FAIL() << "an unknown key was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.toml:6:1: knob.value: unknown key"), std::string::npos) << e.what();
  }
  const std::string missing = write(dir, "missing.toml", "[accuracy]\nscene = \"nope.toml\"\n[[knob]]\nname = \"x\"\nkey = \"a\"\nvalues = [1]\n");
  EXPECT_THROW(load_accuracy(missing), InputError);
}

TEST(Accuracy, TableErrorsScoresAndParetoFront) {
  AccuracySpec spec;
  spec.tolerance = {{"A_over_A0", 0.01}, {"band_phi", 0.01}};
  auto metrics = [](double wall, double a, double phi) {
    AccuracyMetrics m;
    m.wall_seconds = wall;
    m.value = {{"A_over_A0", a}, {"band_phi", phi}, {"band_centre_dp", 12.0}, {"band_width_dp", 2.0}};
    return m;
  };
  const std::vector<AccuracyVariant> v{{"reference", "reference", {}}, {"dt", "2", {}}, {"dt", "4", {}},
                                       {"skin", "0.2", {}}};
  const std::vector<AccuracyMetrics> m{metrics(100, 1.00, 0.55), metrics(50, 1.005, 0.55),
                                       metrics(25, 1.03, 0.56), metrics(60, 1.02, 0.55)};
  const auto rows = accuracy_table(spec, v, m);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0].score, 0.0);
  EXPECT_NEAR(rows[1].error.at("A_over_A0"), 0.005, 1e-12);
  EXPECT_NEAR(rows[1].score, 0.5, 1e-9);
  EXPECT_NEAR(rows[2].score, 3.0, 1e-9);
  EXPECT_TRUE(rows[0].pareto);   // the most accurate
  EXPECT_TRUE(rows[1].pareto);
  EXPECT_TRUE(rows[2].pareto);   // the fastest
  EXPECT_FALSE(rows[3].pareto);  // slower and less accurate than dt = 2
}
