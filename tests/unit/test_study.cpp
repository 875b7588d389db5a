// Study files and run ids: the Bond-number derivation (PHYSICS.md §5), the damping rescaling
// (PHYSICS.md §2), enumeration order and deduplication, one-line messages with file:line:column,
// the canonical form's round trip through the scene text a run is stored with, and id stability.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "engine/scene.hpp"
#include "study/canonical.hpp"
#include "study/study_file.hpp"

namespace wetdem {
namespace {

namespace fs = std::filesystem;

// The source tree (a compile definition: __FILE__ is relative under ccache's CCACHE_BASEDIR);
// the study files below live in a temporary directory.
fs::path source_dir() { return fs::path(WETDEM_SOURCE_DIR); }
std::string ci_scene() { return (source_dir() / "configs" / "ci.toml").string(); }

// A study file in a fresh temporary directory; `{base}` in the text is the CI cell's path.
class StudyFile {
 public:
  explicit StudyFile(const std::string& text, const std::string& name = "study.toml") {
    dir_ =
        fs::temp_directory_path() / fmt::format("wetdem_test_study_{}_{}", ::getpid(), counter()++);
    fs::create_directories(dir_);
    path_ = (dir_ / name).string();
    std::string t = text;
    for (auto at = t.find("{base}"); at != std::string::npos; at = t.find("{base}"))
      t.replace(at, 6, ci_scene());
    std::ofstream(path_) << t;
  }
  ~StudyFile() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  static int& counter() {
    static int n = 0;
    return n;
  }
  fs::path dir_;
  std::string path_;
};

std::string error_of(const std::string& path, const std::vector<std::string>& overrides = {}) {
  try {
    load_study(path, overrides);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

// PHYSICS.md §5: Bo = 9 gamma / (4 rho_p d_p^2 g), d_p = 1.035 mm, g = 9.81 m/s^2.
double bond_formula(double gamma, double rho) {
  return 9.0 * gamma / (4.0 * rho * 1.035e-3 * 1.035e-3 * 9.81);
}

TEST(Study, BondConventionOfTheCiCell) {
  StudyFile f(R"([study]
name = "conv"
base = "{base}"
[sweep]
gamma = [0.16]
)");
  const StudySpec s = load_study(f.path());
  EXPECT_EQ(s.bond_convention.diameter, "mean");
  EXPECT_EQ(s.bond_convention.gravity, "scene");
  EXPECT_NEAR(s.bond_convention.d_p, 1.035e-3, 1e-18);
  EXPECT_NEAR(s.bond_convention.g, 9.81, 1e-15);
  // The paper's cohesive case and its Bond-invariance partner (PHYSICS.md §5: 17.13 and 17.63).
  EXPECT_NEAR(s.bond_convention.bond(0.16, 2000), 17.13, 0.005);
  EXPECT_NEAR(s.bond_convention.bond(0.07, 850), 17.63, 0.005);
  EXPECT_NE(s.bond_convention.statement().find("d_p = 0.001035 m"), std::string::npos)
      << s.bond_convention.statement();
  EXPECT_EQ(s.material, "beads");
  EXPECT_EQ(s.rho_base, 2000);
  EXPECT_EQ(s.v_base, 0.016);
  EXPECT_EQ(s.damping_an_base, 5e-6);
}

TEST(Study, GammaFromBondMatchesTheFormula) {
  StudyFile f(R"([study]
name = "bond"
base = "{base}"
[sweep]
bond = [0, 2.141, 4.282, 8.564, 17.13]
rho_p = [2000, 850]
)");
  const auto runs = enumerate_runs(load_study(f.path()));
  ASSERT_EQ(runs.size(), 10u);
  for (const RunPlan& r : runs) {
    const double gamma = 4.0 * r.bond * r.rho_p * 1.035e-3 * 1.035e-3 * 9.81 / 9.0;
    EXPECT_NEAR(r.gamma, gamma, 1e-12 * gamma) << r.bond << " " << r.rho_p;
    EXPECT_NEAR(bond_formula(r.gamma, r.rho_p), r.bond, 1e-12 * r.bond);
    // The scene runs with exactly these values: the overrides are written to round-trip.
    EXPECT_EQ(r.scene.materials[0].surface_tension, r.gamma);
    EXPECT_EQ(r.scene.materials[0].density, r.rho_p);
  }
  EXPECT_NEAR(runs[8].gamma, 0.16, 0.16 * 3e-4);  // Bo 17.13 at 2000 kg/m^3 is gamma = 0.16 N/m
  EXPECT_EQ(runs[0].gamma, 0.0);
}

TEST(Study, BondFromGammaAndTheExplicitPoint) {
  StudyFile f(R"([study]
name = "gamma"
base = "{base}"
[sweep]
gamma = [0.16]
[[sweep.point]]
gamma = 0.07
rho_p = 850
)");
  const auto runs = enumerate_runs(load_study(f.path()));
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_NEAR(runs[0].bond, 17.13, 0.005);
  EXPECT_NEAR(runs[1].bond, 17.63, 0.005);
  EXPECT_NEAR(runs[1].bond, bond_formula(0.07, 850), 1e-12 * runs[1].bond);
  EXPECT_EQ(runs[1].origin, "sweep.point[0]");
  EXPECT_EQ(runs[1].v_shear, 0.016);  // a point's v_shear defaults to the base cell's
}

TEST(Study, EnumerationOrderSeedsAndOverrides) {
  StudyFile f(R"([study]
name = "order"
base = "{base}"
set = ["simulation.duration=0.1"]
[sweep]
bond = [0, 8.564]
rho_p = [2000]
v_shear = [0.016, 0.16]
replicas = 2
)");
  const auto runs = enumerate_runs(load_study(f.path()));
  ASSERT_EQ(runs.size(), 8u);  // 2 Bo x 1 rho x 2 V x 2 replicas
  // bond outermost, then rho_p, then v_shear, replicas innermost.
  const double bond[] = {0, 0, 0, 0, 8.564, 8.564, 8.564, 8.564};
  const double v[] = {0.016, 0.016, 0.16, 0.16, 0.016, 0.016, 0.16, 0.16};
  std::set<std::string> ids;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    EXPECT_EQ(runs[k].index, static_cast<int>(k));
    EXPECT_EQ(runs[k].bond, bond[k]);
    EXPECT_EQ(runs[k].v_shear, v[k]);
    EXPECT_EQ(runs[k].replica, static_cast<int>(k % 2));
    EXPECT_EQ(runs[k].seed, 1u + k % 2);  // base seed 1 + replica
    EXPECT_EQ(runs[k].scene.seed, runs[k].seed);
    EXPECT_EQ(runs[k].scene.cell->seed, runs[k].seed);
    EXPECT_EQ(runs[k].scene.cell->v_shear, v[k]);
    EXPECT_EQ(runs[k].scene.duration, 0.1);
    EXPECT_EQ(runs[k].id, run_id(runs[k].scene));
    EXPECT_EQ(runs[k].id.size(), 16u);
    ids.insert(runs[k].id);
  }
  EXPECT_EQ(ids.size(), runs.size());
  const RunPlan& r = runs[6];  // Bo 8.564, V 0.16, replica 0
  const std::vector<std::string> expected{"simulation.duration=0.1",
                                          fmt::format("material.beads.surface_tension={}", r.gamma),
                                          "material.beads.density=2000",
                                          "cell.v_shear=0.16",
                                          fmt::format("material.beads.damping_an={}", r.damping_an),
                                          "cell.seed=1",
                                          "simulation.seed=1"};
  EXPECT_EQ(r.overrides, expected);
  // The plan's scene is the base with its overrides.
  EXPECT_EQ(canonical_scene(load_scene(ci_scene(), r.overrides)), r.canonical);

  // Cost: mobile particles x (deposition bound + shear steps).
  std::int64_t mobile = 0;
  for (const auto& p : r.scene.particles) mobile += p.fixed ? 0 : 1;
  EXPECT_EQ(r.mobile_particles, mobile);
  EXPECT_GT(mobile, 100);
  EXPECT_EQ(r.deposition_steps, std::ceil(1.0 / r.scene.cell->deposition_dt));
  EXPECT_EQ(r.shear_steps, std::ceil(0.1 / r.scene.dt));
  EXPECT_EQ(r.estimated_particle_steps,
            static_cast<double>(mobile) * (r.deposition_steps + r.shear_steps));
}

// The same run twice is refused, naming both places: a value repeated in an array, and a point
// that resolves to a run of the product (here Bo 0, which is gamma 0).
TEST(Study, CollisionsAreRefused) {
  StudyFile f(R"([study]
name = "dup"
base = "{base}"
[sweep]
gamma = [0, 0.02, 0.0]
)");
  EXPECT_EQ(error_of(f.path()),
            f.path() + ":5:19: sweep.gamma[2]: expected distinct values, got 0 again (first as "
                       "gamma[0]): the sweep would make the same runs twice");
  EXPECT_EQ(error_of(f.path(), {"sweep.gamma=[0.02]", "sweep.rho_p=[2000, 2000.0]"}),
            "--set sweep.rho_p=[2000, 2000.0]: sweep.rho_p[1]: expected distinct values, got 2000 "
            "again (first as rho_p[0]): the sweep would make the same runs twice");

  StudyFile g(R"([study]
name = "dup"
base = "{base}"
[sweep]
gamma = [0, 0.02]
[[sweep.point]]
gamma = 0.04
replicas = 2
[[sweep.point]]
bond = 0
rho_p = 2000
v_shear = 0.016
)");
  const StudySpec s = load_study(g.path());
  try {
    enumerate_runs(s);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string id = enumerate_runs(load_study(g.path(), {"sweep.gamma=[0.02]"}))[3].id;
    EXPECT_EQ(std::string(e.what()),
              g.path() + ":9:1: sweep.point[1]: the run (Bo = 0, gamma = 0 N/m, rho_p = 2000 "
                         "kg/m^3, v_shear = 0.016 m/s, replica 0) is the same run " +
                  id + " as sweep (Bo = 0, gamma = 0 N/m, rho_p = 2000 kg/m^3, v_shear = 0.016 "
                       "m/s, replica 0) at " +
                  g.path() + ":4:1: remove one of them");
  }
  // Without the repeat: four runs, the point's replicas with their own seeds.
  const auto runs = enumerate_runs(load_study(g.path(), {"sweep.gamma=[0.02]"}));
  ASSERT_EQ(runs.size(), 4u);
  EXPECT_EQ(runs[0].gamma, 0.02);
  EXPECT_EQ(runs[1].gamma, 0.04);
  EXPECT_EQ(runs[1].replica, 0);
  EXPECT_EQ(runs[2].replica, 1);
  EXPECT_EQ(runs[2].index, 2);
  EXPECT_EQ(runs[2].origin, "sweep.point[0]");
  EXPECT_EQ(runs[3].gamma, 0.0);
}

// Sizes that are typos, not plans: refused before any run is resolved.
TEST(Study, TooManyRuns) {
  StudyFile f(R"([study]
name = "big"
base = "{base}"
[sweep]
gamma = [0, 0.02]
rho_p = [2000, 850]
v_shear = [0.016, 0.16]
)");
  EXPECT_EQ(error_of(f.path(), {"sweep.replicas=100000"}),
            "--set sweep.replicas=100000: sweep.replicas: expected an integer in [1, 10000], got "
            "100000");
  EXPECT_EQ(error_of(f.path(), {"sweep.replicas=10000", "sweep.gamma=[0, 0.02, 0.04]"}),
            f.path() + ":4:1: sweep: expected at most 100000 runs, got 120000");
}

TEST(Study, DampingScalesWithTheShearSpeed) {
  StudyFile f(R"([study]
name = "damping"
base = "{base}"
[sweep]
gamma = [0]
v_shear = [0.016, 0.16]
)");
  auto runs = enumerate_runs(load_study(f.path()));
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].damping_an, 5e-6);  // at the base speed: the base value, exactly
  // PHYSICS.md §2: A_n = 5e-6 0.1^{1/5} = 3.1548e-6 s at 0.16 m/s.
  EXPECT_NEAR(runs[1].damping_an, 3.1548e-6, 1e-10);
  EXPECT_NEAR(runs[1].damping_an, 5e-6 * std::pow(0.1, 0.2), 1e-12 * 3.1548e-6);
  EXPECT_EQ(runs[1].scene.materials[0].damping_an, runs[1].damping_an);
  // A_n V^{1/5} is kept: the restitution is as at the base speed.
  EXPECT_NEAR(runs[1].damping_an * std::pow(0.16, 0.2), 5e-6 * std::pow(0.016, 0.2), 1e-18);

  runs = enumerate_runs(load_study(f.path(), {"study.damping=fixed"}));
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[1].damping_an, 5e-6);
  for (const auto& o : runs[1].overrides) EXPECT_EQ(o.find("damping_an"), std::string::npos);
}

TEST(Study, OverridesOfTheStudyAndTheScene) {
  StudyFile f(R"([study]
name = "ovr"
base = "{base}"
set = ["simulation.duration=0.1"]
[sweep]
gamma = [0, 0.02]
)");
  const StudySpec s =
      load_study(f.path(), {"sweep.replicas=3", "simulation.duration=0.05", "study.name=renamed"});
  EXPECT_EQ(s.name, "renamed");
  EXPECT_EQ(s.replicas, 3);
  EXPECT_EQ(s.set,
            (std::vector<std::string>{"simulation.duration=0.1", "simulation.duration=0.05"}));
  const auto runs = enumerate_runs(s);
  ASSERT_EQ(runs.size(), 6u);
  EXPECT_EQ(runs[0].scene.duration, 0.05);
  EXPECT_EQ(error_of(f.path(), {"sweep.replica=3"}),
            "--set sweep.replica=3: unknown key 'replica' in [sweep] (did you mean 'replicas'?)");
  // Found by tests/fuzz/fuzz_study: a blank before the dot (was std::out_of_range).
  EXPECT_EQ(error_of(f.path(), {"sweep  .replicas=1"}),
            "--set sweep  .replicas=1: expected study.KEY=VALUE, study.bond_convention.KEY=VALUE "
            "or sweep.KEY=VALUE");
  EXPECT_EQ(error_of(f.path(), {"sweep.replicas=0"}),
            "--set sweep.replicas=0: sweep.replicas: expected an integer in [1, 10000], got 0");
}

// Messages: one line, file:line:column at the offending key or value (counted from the texts).
TEST(Study, BadInput) {
  auto error = [](const std::string& text) {
    StudyFile f(text);
    std::string e = error_of(f.path());
    const auto at = e.find(f.path());
    if (at == 0) e.replace(0, f.path().size(), "study.toml");
    return e;
  };
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
[sweep]
gamma = [0]
rho = [850]
)"),
            "study.toml:6:1: sweep: unknown key 'rho' (did you mean 'rho_p'?)");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
basis = 1
[sweep]
gamma = [0]
)"),
            "study.toml:4:1: study: unknown key 'basis' (did you mean 'base'?)");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
[sweep]
bond = [0, 1]
gamma = [0]
)"),
            "study.toml:6:9: sweep.gamma: give either bond or gamma, not both");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
[sweep]
gamma = [0]
rho_p = [2000, -850]
)"),
            "study.toml:6:16: sweep.rho_p[1]: expected a number > 0, got -850");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
[sweep]
bond = [-1]
)"),
            "study.toml:5:9: sweep.bond[0]: expected a number >= 0, got -1");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
[sweep]
gamma = [0]
[[sweep.point]]
gamma = 0.07
bond = 17
)"),
            "study.toml:7:9: sweep.point.gamma: give either bond or gamma, not both");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
[sweep]
[[sweep.point]]
rho_p = 850
)"),
            "study.toml:5:1: [[sweep.point]]: missing required key 'bond' (or 'gamma')");
  EXPECT_EQ(error(R"([study]
name = "a b"
base = "{base}"
[sweep]
gamma = [0]
)"),
            "study.toml:2:8: study.name: expected a name of letters, digits, '_', '-' and '.', "
            "got \"a b\"");
  EXPECT_EQ(error(R"([study]
base = "{base}"
[sweep]
gamma = [0]
)"),
            "study.toml:1:1: [study]: missing required key 'name'");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
[sweep]
replicas = 2
)"),
            "study.toml:4:1: [sweep]: missing required key 'bond' (or 'gamma', or [[sweep.point]] "
            "tables)");
  EXPECT_EQ(
      error(R"([study]
name = "x"
base = "{base}"
damping = "scaled"
[sweep]
gamma = [0]
)"),
      "study.toml:4:11: study.damping: expected \"scale_with_v\" or \"fixed\", got \"scaled\"");
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
material = "glass"
[sweep]
gamma = [0]
)"),
            "study.toml:4:12: study.material: unknown material 'glass' in the base scene (known: "
            "beads)");
  EXPECT_EQ(
      error(R"([study]
name = "x"
base = "{base}"
[study.bond_convention]
diameter = "median"
[sweep]
gamma = [0]
)"),
      "study.toml:5:12: study.bond_convention.diameter: expected \"mean\" or a diameter in m, "
      "got \"median\"");
  // A bad scene override names the study's set entry and then the scene reader's message.
  EXPECT_EQ(error(R"([study]
name = "x"
base = "{base}"
set = ["simulation.duration=2", "simulation.durtion=2"]
[sweep]
gamma = [0]
)"),
            "study.toml:4:33: study.set[1]: --set simulation.durtion=2: unknown key 'durtion' in "
            "[simulation] (did you mean 'duration'?)");
  {
    StudyFile f("[study]\nname = \"x\"\nbase = \"no_such_scene.toml\"\n[sweep]\ngamma = [0]\n");
    const std::string dir = fs::path(f.path()).parent_path().string();
    EXPECT_EQ(error_of(f.path()),
              f.path() + ":3:8: study.base: expected an existing scene file, got "
                         "\"no_such_scene.toml\" (" +
                  dir + "/no_such_scene.toml does not exist)");
    EXPECT_EQ(error_of(f.path(), {"study.base='/dev/null'"}),
              "--set study.base='/dev/null': study.base: expected an existing scene file, got "
              "\"/dev/null\" (/dev/null is not a regular file)");
    EXPECT_EQ(error_of(f.path(), {"study.base='" + dir + "'"}),
              "--set study.base='" + dir + "': study.base: expected an existing scene file, got \"" +
                  dir + "\" (" + dir + " is a directory)");
  }
  EXPECT_EQ(error("[study]\nname = \"x\"\nbase = \"{base}\"\n"),
            "study.toml:1:1: sweep: missing required table [sweep]");
}

// A run that the scene reader refuses (here: a given dt above the limit at the faster shear) is
// reported with the sweep's place, the run's values and the scene reader's message.
TEST(Study, RunThatDoesNotResolve) {
  StudyFile f(R"([study]
name = "dt"
base = "{base}"
set = ["simulation.dt=1.5e-5"]
[sweep]
gamma = [0]
v_shear = [0.016, 0.16]
)");
  const StudySpec s = load_study(f.path());
  try {
    enumerate_runs(s);
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find(f.path() + ":5:1: sweep: the run (Bo = 0, gamma = 0 N/m, rho_p = 2000 "
                                   "kg/m^3, v_shear = 0.16 m/s, replica 0) does not resolve: "
                                   "--set simulation.dt=1.5e-5: simulation.dt: 1.5e-05 s is above the "
                                   "time-step limit"),
              0u)
        << what;
  }
}

TEST(Study, ExplicitBondConvention) {
  StudyFile f(R"([study]
name = "given"
base = "{base}"
[study.bond_convention]
diameter = 1e-3
gravity = 10
[sweep]
bond = [1]
)");
  const StudySpec s = load_study(f.path());
  EXPECT_EQ(s.bond_convention.diameter, "given");
  EXPECT_EQ(s.bond_convention.d_p, 1e-3);
  EXPECT_EQ(s.bond_convention.g, 10);
  const auto runs = enumerate_runs(s);
  EXPECT_NEAR(runs[0].gamma, 4.0 * 2000 * 1e-6 * 10 / 9.0, 1e-15);
}

// Scene axes: a [sweep.scene] key is one axis of the product and a [[sweep.linked]] table one
// axis whose members vary together; the axes are outermost, in file order, then bond/gamma, rho_p,
// v_shear, replicas. Each value reaches the scene (and so the id) as an override after study.set.
TEST(Study, SceneAxesProductOrderAndColumns) {
  StudyFile f(R"([study]
name = "axes"
base = "{base}"
set = ["simulation.duration=0.1", "cell.walls=rough"]
[sweep]
gamma = [0, 0.08]
[sweep.scene]
"cell.walls" = ["rough", "flat"]
[[sweep.linked]]
cell.size_dp = [[10, 12, 12], [10, 16, 14]]
"cell.fill_height_dp" = [8, 6.5]
)");
  const StudySpec s = load_study(f.path());
  ASSERT_EQ(s.axes.size(), 2u);
  EXPECT_EQ(s.axes[0].name, "sweep.scene.cell.walls");
  EXPECT_EQ(s.axes[1].name, "sweep.linked[0]");
  EXPECT_EQ(s.scene_keys,
            (std::vector<std::string>{"cell.walls", "cell.size_dp", "cell.fill_height_dp"}));
  const auto runs = enumerate_runs(s);
  ASSERT_EQ(runs.size(), 8u);  // 2 walls x 2 cells x 2 gamma
  std::set<std::string> ids;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const RunPlan& r = runs[k];
    const bool flat = k >= 4, big = (k / 2) % 2 == 1;
    EXPECT_EQ(r.gamma, k % 2 ? 0.08 : 0.0) << k;
    EXPECT_EQ(r.scene.cell->rough_walls, !flat) << k;
    EXPECT_EQ(r.scene.cell->size_dp[1], big ? 16.0 : 12.0) << k;
    EXPECT_EQ(r.scene.cell->size_dp[2], big ? 14.0 : 12.0) << k;
    EXPECT_EQ(r.scene.cell->fill_height_dp, big ? 6.5 : 8.0) << k;
    EXPECT_EQ(r.id, run_id(r.scene));
    ids.insert(r.id);
    // Columns: the resolved values, as the canonical form writes them.
    ASSERT_EQ(r.scene_values.size(), 3u);
    EXPECT_EQ(r.scene_values[0], (std::pair<std::string, std::string>{"cell.walls", flat ? "flat" : "rough"}));
    EXPECT_EQ(r.scene_values[1].second, big ? "[10, 16, 14]" : "[10, 12, 12]");
    EXPECT_EQ(r.scene_values[2].second, big ? "6.5" : "8");
  }
  EXPECT_EQ(ids.size(), runs.size());
  // The overrides: study.set, the scene settings in axis order, then the sweep's.
  const RunPlan& r = runs[7];
  ASSERT_GE(r.overrides.size(), 5u);
  EXPECT_EQ(std::vector<std::string>(r.overrides.begin(), r.overrides.begin() + 5),
            (std::vector<std::string>{"simulation.duration=0.1", "cell.walls=rough", "cell.walls=\"flat\"",
                                      "cell.size_dp=[10, 16, 14]", "cell.fill_height_dp=6.5"}));
  EXPECT_EQ(canonical_scene(load_scene(ci_scene(), r.overrides)), r.canonical);
}

// A study without scene axes enumerates exactly as before they existed (its catalogue resumes),
// and an axis whose only value is the base's makes the same runs: the id is the scene's.
TEST(Study, SceneAxesKeepTheIdsOfStudiesWithoutThem) {
  const std::string body = R"([study]
name = "ids"
base = "{base}"
set = ["simulation.duration=0.1"]
[sweep]
bond = [0, 8.564]
v_shear = [0.016, 0.16]
)";
  StudyFile plain(body), empty(body + "[sweep.scene]\n"),
      same(body + "[sweep.scene]\n\"cell.walls\" = [\"rough\"]\n");
  const auto a = enumerate_runs(load_study(plain.path()));
  const auto b = enumerate_runs(load_study(empty.path()));
  const auto c = enumerate_runs(load_study(same.path()));
  ASSERT_EQ(a.size(), 4u);
  ASSERT_EQ(b.size(), a.size());
  ASSERT_EQ(c.size(), a.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].id, b[k].id);
    EXPECT_EQ(a[k].overrides, b[k].overrides);
    EXPECT_EQ(a[k].id, c[k].id);
    EXPECT_TRUE(a[k].scene_values.empty());
  }
  // The overrides of a study without axes, as the catalogues of earlier versions recorded them.
  EXPECT_EQ(a[3].overrides.front(), "simulation.duration=0.1");
  EXPECT_EQ(a[3].overrides[1], fmt::format("material.beads.surface_tension={}", a[3].gamma));
}

// Sweep quantities linked with scene keys: V with the shear time (the same wall displacement),
// replicas per cell. The damping still follows V.
TEST(Study, LinkedSpeedDurationAndReplicas) {
  StudyFile f(R"([study]
name = "linked"
base = "{base}"
[sweep]
gamma = [0.16]
[[sweep.linked]]
"cell.size_dp" = [[10, 12, 12], [10, 16, 12]]
replicas = [2, 1]
[[sweep.linked]]
v_shear = [0.016, 0.16]
"simulation.duration" = [0.2, 0.02]
)");
  const StudySpec s = load_study(f.path());
  EXPECT_TRUE(s.v_shear.empty());  // linked: not a [sweep] axis
  const auto runs = enumerate_runs(s);
  ASSERT_EQ(runs.size(), 6u);  // (2 + 1) replicas x 2 speeds
  const double v[] = {0.016, 0.016, 0.16, 0.16, 0.016, 0.16};
  const int replica[] = {0, 1, 0, 1, 0, 0};
  const double ly[] = {12, 12, 12, 12, 16, 16};
  for (std::size_t k = 0; k < runs.size(); ++k) {
    EXPECT_EQ(runs[k].v_shear, v[k]) << k;
    EXPECT_EQ(runs[k].scene.cell->v_shear, v[k]) << k;
    EXPECT_EQ(runs[k].scene.duration, v[k] == 0.016 ? 0.2 : 0.02) << k;
    EXPECT_EQ(runs[k].replica, replica[k]) << k;
    EXPECT_EQ(runs[k].seed, 1u + static_cast<unsigned>(replica[k])) << k;
    EXPECT_EQ(runs[k].scene.cell->size_dp[1], ly[k]) << k;
    // PHYSICS.md §2: A_n V^(1/5) as in the base scene (5e-6 s at 0.016 m/s).
    EXPECT_NEAR(runs[k].damping_an * std::pow(v[k], 0.2), 5e-6 * std::pow(0.016, 0.2), 1e-18) << k;
  }
}

// Replicas of some points only ([[study.replicas]]): each rule raises the replicas of the points
// that match all its keys (bond within 0.1 %, a scene key by its axis value or the base's), a
// point's own replicas included; replica r has seed 1 + r; replica 0 of every point is the run the
// study makes without the rules (the same id).
TEST(Study, ReplicasOfSomePoints) {
  const std::string sweep = R"([sweep]
gamma = [0, 0.08, 0.16]
v_shear = [0.016, 0.16]
[[sweep.linked]]
"cell.size_dp" = [[10, 12, 12], [10, 16, 12]]
[[sweep.point]]
gamma = 0.068
rho_p = 850
replicas = 2
)";
  const std::string head = R"([study]
name = "rep"
base = "{base}"
set = ["simulation.duration=0.1"]
)";
  StudyFile plain(head + sweep), ruled(head + R"(
[[study.replicas]]            # the dry and the most cohesive: 3 seeds
gamma = [0, 0.16]
count = 3
[[study.replicas]]            # Bo = 17.13 (gamma 0.16 at 2000, 0.068 at 850) at the fast shear
bond = 17.13
v_shear = 0.16
count = 4
[[study.replicas]]            # never lowers: the point keeps its 2
rho_p = 850
count = 1
[[study.replicas]]            # the base's cell (the point's: it does not set it)
"cell.size_dp" = [10, 12, 12]
rho_p = 850
count = 5
)" + sweep);
  const StudySpec s = load_study(ruled.path());
  ASSERT_EQ(s.replica_rules.size(), 4u);
  EXPECT_EQ(s.replica_rules[1].matches[0].numbers, std::vector<double>{17.13});
  const auto runs = enumerate_runs(s);
  const auto base = enumerate_runs(load_study(plain.path()));
  ASSERT_EQ(base.size(), 14u);  // 3 x 2 x 2 + 2
  // Per cell: gamma 0 (3 at both speeds), 0.08 (1, 1), 0.16 (3 slow, 4 fast); the point: 5.
  ASSERT_EQ(runs.size(), 2u * (3 + 3 + 1 + 1 + 3 + 4) + 5);
  EXPECT_EQ(run_count(s), static_cast<double>(runs.size()));
  std::map<std::string, int> replicas;  // gamma, V, Ly -> runs
  std::map<std::string, std::string> first;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const RunPlan& r = runs[k];
    const std::string point =
        fmt::format("{} {} {} {}", r.gamma, r.rho_p, r.v_shear, r.scene.cell->size_dp[1]);
    EXPECT_EQ(r.replica, replicas[point]++) << k;  // 0, 1, ... next to each other
    EXPECT_EQ(r.seed, 1u + static_cast<unsigned>(r.replica)) << k;
    if (r.replica == 0) first[point] = r.id;
  }
  EXPECT_EQ(replicas.at(fmt::format("{} {} {} {}", 0.0, 2000.0, 0.016, 12.0)), 3);
  EXPECT_EQ(replicas.at(fmt::format("{} {} {} {}", 0.08, 2000.0, 0.16, 16.0)), 1);
  EXPECT_EQ(replicas.at(fmt::format("{} {} {} {}", 0.16, 2000.0, 0.016, 16.0)), 3);
  EXPECT_EQ(replicas.at(fmt::format("{} {} {} {}", 0.16, 2000.0, 0.16, 12.0)), 4);
  EXPECT_EQ(replicas.at(fmt::format("{} {} {} {}", 0.068, 850.0, 0.016, 12.0)), 5);
  // Replica 0 of each point is the run without the rules, in the same order.
  std::vector<std::string> zeros;
  for (const RunPlan& r : runs)
    if (r.replica == 0) zeros.push_back(r.id);
  ASSERT_EQ(zeros.size(), 13u);
  std::size_t z = 0;
  for (const RunPlan& r : base)
    if (r.replica == 0) {
      EXPECT_EQ(r.id, zeros[z++]);
    }
  EXPECT_EQ(base.back().replica, 1);                    // the point's own second replica ...
  EXPECT_EQ(base.back().id, runs[runs.size() - 4].id);  // ... is the same run with the rules
}

TEST(Study, ReplicaRulesBadInput) {
  auto error = [](const std::string& rule) {
    StudyFile f("[study]\nname = \"x\"\nbase = \"{base}\"\n" + rule +
                "[sweep]\ngamma = [0, 0.16]\n[[sweep.linked]]\n\"cell.size_dp\" = [[10, 12, 12], "
                "[10, 16, 12]]\n");
    std::string e = error_of(f.path());
    if (e.find(f.path()) == 0) e.replace(0, f.path().size(), "study.toml");
    return e;
  };
  EXPECT_EQ(error("[[study.replicas]]\ngamma = 0.16\ncount = 3\n"), "no error");
  EXPECT_EQ(error("[[study.replicas]]\ngamma = [0, 0.17]\ncount = 3\n"),
            "study.toml:5:13: study.replicas[0].gamma[1]: 0.17 matches no point of the sweep (its "
            "gamma: 0, 0.16)");
  EXPECT_EQ(error("[[study.replicas]]\nbond = 17.2\ncount = 3\n"),
            "study.toml:5:8: study.replicas[0].bond: 17.2 matches no point of the sweep (its bond: "
            "0, 17.1286)");
  EXPECT_EQ(error("[[study.replicas]]\ngamma = 0.16\ncount = 0\n"),
            "study.toml:6:9: study.replicas[0].count: expected an integer in [1, 10000] (the "
            "replicas of the "
            "points it matches), got 0");
  EXPECT_EQ(error("[[study.replicas]]\ngamma = 0.16\n"),
            "study.toml:4:1: [[study.replicas]]: missing required key 'count' (the replicas of the "
            "points it "
            "matches)");
  EXPECT_EQ(error("[[study.replicas]]\ncount = 2\n"),
            "study.toml:4:1: study.replicas[0]: expected the points to match, e.g. gamma = [0, "
            "0.16] (the whole "
            "sweep's replicas are sweep.replicas)");
  EXPECT_EQ(error("[[study.replicas]]\n\"cell.walls\" = \"flat\"\ncount = 2\n"),
            "study.toml:5:1: study.replicas[0].cell.walls: 'cell.walls' is not a sweep axis: "
            "expected count and "
            "any of bond, gamma, rho_p, v_shear and the swept scene keys (cell.size_dp)");
  EXPECT_EQ(
      error("[[study.replicas]]\nrho = 2000\ncount = 2\n"),
      "study.toml:5:1: study.replicas[0].rho: 'rho' is not a sweep axis: expected count and any of "
      "bond, "
      "gamma, rho_p, v_shear and the swept scene keys (cell.size_dp) (did you mean 'rho_p'?)");
  EXPECT_EQ(error("[[study.replicas]]\ncell.size_dp = [10, 12, 13]\ncount = 2\n"),
            "study.toml:5:16: study.replicas[0].cell.size_dp: [10, 12, 13] matches no point of the "
            "sweep (its "
            "cell.size_dp: [10, 12, 12], [10, 16, 12])");
  // One key once (quoted and as dotted keys it is the same scene key).
  EXPECT_EQ(
      error("[[study.replicas]]\n\"cell.size_dp\" = [10, 12, 12]\ncell.size_dp = [10, 16, "
            "12]\ncount = 2\n"),
      "study.toml:6:6: study.replicas[0].cell.size_dp: cell.size_dp is matched twice in this rule");
  // An array of arrays: any of them; each must match.
  EXPECT_EQ(
      error("[[study.replicas]]\n\"cell.size_dp\" = [[10, 16, 12], [10, 12, 12]]\ncount = 2\n"),
      "no error");
  EXPECT_EQ(error("[[study.replicas]]\nv_shear = 0.16\ncount = 2\n"),
            "study.toml:5:11: study.replicas[0].v_shear: 0.16 matches no point of the sweep (its "
            "v_shear: 0.016)");
  // Each value matches some point, the two together none.
  StudyFile apart(R"([study]
name = "x"
base = "{base}"
[[study.replicas]]
gamma = 0.16
v_shear = 0.16
count = 2
[sweep]
gamma = [0]
v_shear = [0.016, 0.16]
[[sweep.point]]
gamma = 0.16
)");
  EXPECT_EQ(error_of(apart.path()),
            apart.path() +
                ":4:1: study.replicas[0]: matches no point of the sweep: no "
                "point has all of its values together");
  // A table of the study file, not a --set value.
  StudyFile f("[study]\nname = \"x\"\nbase = \"{base}\"\n[sweep]\ngamma = [0]\n");
  EXPECT_EQ(error_of(f.path(), {"study.replicas=3"}),
            "--set study.replicas=3: study.replicas is a table of the study file, not a value: "
            "give it there");
}

// Equal strain over a V sweep: one displacement in study.set gives each speed its own duration
// and windows (the base scene's in s are replaced), in the inverse ratio of the speeds.
TEST(Study, ShearDisplacementOverASpeedSweep) {
  StudyFile f(R"([study]
name = "strain"
base = "{base}"
set = ["simulation.shear_displacement_dp=20", "output.fields.every_dp=0.5",
       "output.fields.window_dp=[10, 20]", "output.series.every_dp=0.25"]
[sweep]
gamma = [0]
v_shear = [0.016, 0.16]
)");
  const auto runs = enumerate_runs(load_study(f.path()));
  ASSERT_EQ(runs.size(), 2u);
  const double d_p = 1.035e-3;  // configs/ci.toml: (0.83 + 1.24)/2 mm
  for (const RunPlan& r : runs) {
    EXPECT_NEAR(r.scene.duration, 20 * d_p / r.v_shear, 1e-15) << r.v_shear;
    EXPECT_NEAR(r.scene.series->every, 0.25 * d_p / r.v_shear, 1e-15) << r.v_shear;
    EXPECT_EQ(r.scene.fields->windows[0][1], r.scene.duration) << r.v_shear;
  }
  EXPECT_NEAR(runs[0].scene.duration / runs[1].scene.duration, 0.16 / 0.016, 1e-13);
  EXPECT_NEAR(runs[0].scene.fields->windows[0][0] / runs[1].scene.fields->windows[0][0], 10.0,
              1e-13);
  EXPECT_NEAR(runs[0].scene.fields->every / runs[1].scene.fields->every, 10.0, 1e-13);
  // Longer in time at the slow speed: the cost estimate follows.
  EXPECT_GT(runs[0].shear_steps, runs[1].shear_steps);
}

// An explicit point with scene settings of its own; its key is a column of every run (the product
// shows the base's value there).
TEST(Study, PointWithSceneSettings) {
  StudyFile f(R"([study]
name = "point"
base = "{base}"
[sweep]
gamma = [0]
[[sweep.point]]
gamma = 0
set = ["cell.size_dp = [10, 16, 12]", "cell.walls=flat"]
)");
  const StudySpec s = load_study(f.path());
  EXPECT_EQ(s.scene_keys, (std::vector<std::string>{"cell.size_dp", "cell.walls"}));
  const auto runs = enumerate_runs(s);
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].scene_values[0].second, "[10, 12, 12]");  // the base's (configs/ci.toml)
  EXPECT_EQ(runs[0].scene_values[1].second, "rough");          // the default
  EXPECT_EQ(runs[1].scene_values[0].second, "[10, 16, 12]");
  EXPECT_EQ(runs[1].scene_values[1].second, "flat");
  EXPECT_EQ(runs[1].scene.cell->size_dp[1], 16.0);
  EXPECT_FALSE(runs[1].scene.cell->rough_walls);
  EXPECT_NE(runs[0].id, runs[1].id);
}

// Scene axes' bad input: one line at the value or key, the scene reader's message after the study
// key; the same run twice at the value that repeats another.
TEST(Study, SceneAxesBadInput) {
  auto error = [](const std::string& sweep) {
    StudyFile f("[study]\nname = \"x\"\nbase = \"{base}\"\n[sweep]\ngamma = [0, 0.08]\n" + sweep);
    std::string e;
    try {
      enumerate_runs(load_study(f.path()));
      e = "no error";
    } catch (const InputError& x) {
      e = x.what();
    }
    for (auto at = e.find(f.path()); at != std::string::npos; at = e.find(f.path()))
      e.replace(at, f.path().size(), "study.toml");
    return e;
  };
  EXPECT_EQ(error("[sweep.scene]\n\"cell.size_db\" = [[10, 12, 12]]\n"),
            "study.toml:7:19: sweep.scene.cell.size_db[0]: --set cell.size_db=[10, 12, 12]: unknown "
            "key 'size_db' in [cell] (did you mean 'size_dp'?)");
  EXPECT_EQ(error("[sweep.scene]\n\"cell.size_dp\" = [[10, 12, 12], [10, 12, -3]]\n"),
            "study.toml:7:33: sweep.scene.cell.size_dp[1]: --set cell.size_dp=[10, 12, -3]: "
            "cell.size_dp[2]: expected a number > 0, got -3");
  EXPECT_EQ(error("[sweep.scene]\n\"cell.fill_height_dp\" = [8, 8.0]\n"),
            "study.toml:7:29: sweep.scene.cell.fill_height_dp[1]: the run (Bo = 0, gamma = 0 N/m, "
            "rho_p = 2000 kg/m^3, v_shear = 0.016 m/s, replica 0, cell.fill_height_dp = 8.0) is the "
            "same run " +
                enumerate_runs(load_study(StudyFile("[study]\nname = \"x\"\nbase = \"{base}\"\n[sweep]\ngamma = [0]\n").path()))[0].id +
                " as sweep (Bo = 0, gamma = 0 N/m, rho_p = 2000 kg/m^3, v_shear = 0.016 m/s, "
                "replica 0, cell.fill_height_dp = 8) at study.toml:4:1: remove one of them");
  EXPECT_EQ(error("[sweep.scene]\n\"cell.walls\" = [\"rough\", \"rough\"]\n"),
            "study.toml:7:26: sweep.scene.cell.walls[1]: expected distinct values, got \"rough\" again "
            "(first as [0]): the sweep would make the same runs twice");
  EXPECT_EQ(error("[sweep.scene]\n\"cell.walls\" = \"rough\"\n"),
            "study.toml:7:16: sweep.scene.cell.walls: expected a non-empty array of values, one for "
            "each run of the axis, got a string");
  EXPECT_EQ(error("[sweep.scene]\nwalls = [\"flat\"]\n"),
            "study.toml:7:1: sweep.scene.walls: expected a scene key TABLE.KEY (as for --set, e.g. "
            "\"cell.size_dp\"), got 'walls'");
  EXPECT_EQ(error("[sweep.scene]\n\"cell.v_shear\" = [0.1]\n"),
            "study.toml:7:1: sweep.scene.cell.v_shear: cell.v_shear cannot be swept here: the shear "
            "speed is v_shear: give it in [sweep] or [[sweep.linked]]");
  EXPECT_EQ(error("[sweep.scene]\n\"material.beads.density\" = [850]\n"),
            "study.toml:7:1: sweep.scene.material.beads.density: material.beads.density cannot be "
            "swept here: the swept material's density is rho_p: give it as rho_p");
  EXPECT_EQ(error("[[sweep.linked]]\n\"cell.size_dp\" = [[10, 12, 12], [10, 16, 12]]\n"
                  "\"cell.fill_height_dp\" = [8]\n"),
            "study.toml:8:25: sweep.linked[0].cell.fill_height_dp: expected 2 values, as many as "
            "cell.size_dp has (the keys of a [[sweep.linked]] table vary together), got 1");
  EXPECT_EQ(error("[sweep.scene]\n\"cell.walls\" = [\"flat\"]\n[[sweep.linked]]\ncell.walls = [\"rough\"]\n"),
            "study.toml:9:6: sweep.linked[0].cell.walls: cell.walls is swept twice: also by "
            "[sweep.scene] at study.toml:7:1");
  EXPECT_EQ(error("[[sweep.linked]]\ngamma = [0.16]\n"),
            "study.toml:7:1: sweep.linked[0].gamma: gamma is swept twice: also by [sweep] at "
            "study.toml:5:9");
  EXPECT_EQ(error("[[sweep.linked]]\nv_sheer = [0.1]\n"),
            "study.toml:7:1: sweep.linked[0].v_sheer: expected bond, gamma, rho_p, v_shear, replicas "
            "or a scene key TABLE.KEY (as for --set, e.g. \"cell.size_dp\"), got 'v_sheer' (did you "
            "mean 'v_shear'?)");
  EXPECT_EQ(error("[[sweep.linked]]\nreplicas = [2, 0]\n\"cell.walls\" = [\"rough\", \"flat\"]\n"),
            "study.toml:7:16: sweep.linked[0].replicas[1]: expected an integer in [1, 10000], got 0");
  // A combination the scene refuses, found in the base file: located at the run's first setting.
  const std::string combined = error("[sweep.scene]\n\"cell.size_dp\" = [[10, 12, 6]]\n");
  EXPECT_EQ(combined.find("study.toml:7:19: sweep.scene.cell.size_dp[0]: the run (Bo = 0, gamma = 0 N/m, "
                          "rho_p = 2000 kg/m^3, v_shear = 0.016 m/s, replica 0, cell.size_dp = [10, 12, "
                          "6]) does not resolve: " +
                          ci_scene() + ":"),
            0u)
      << combined;
  EXPECT_NE(combined.find("cell.fill_height_dp: expected a fill height <= the box height size_dp[2] = 6, got 8"),
            std::string::npos)
      << combined;
  // Points.
  EXPECT_EQ(error("[[sweep.point]]\ngamma = 0.08\nset = [\"cell.walls=rougher\"]\n"),
            "study.toml:8:8: sweep.point[0].set[0]: --set cell.walls=\"rougher\": cell.walls: "
            "expected \"rough\" or \"flat\", got \"rougher\"");
  EXPECT_EQ(error("[[sweep.point]]\ngamma = 0.08\nset = [\"walls\"]\n"),
            "study.toml:8:8: sweep.point[0].set[0]: expected a scene override \"PATH=VALUE\", e.g. "
            "\"cell.size_dp=[10, 41, 25]\", got \"walls\"");
  EXPECT_EQ(error("[[sweep.point]]\ngamma = 0.08\nset = [\"cell.seed=3\"]\n"),
            "study.toml:8:8: sweep.point[0].set[0]: cell.seed cannot be set here: the seeds are the "
            "base seed + the replica: give replicas");
  EXPECT_EQ(error("[[sweep.point]]\ngamma = 0.08\nset = [\"cell.walls=flat\", \"cell .walls=rough\"]\n"),
            "study.toml:8:27: sweep.point[0].set[1]: cell.walls is set twice in this point (also at "
            "study.toml:8:8)");
  // A point that repeats a run of the product: at the point's table.
  const std::string dup = error("[[sweep.point]]\ngamma = 0.08\nset = [\"cell.walls=rough\"]\n");
  EXPECT_EQ(dup.find("study.toml:6:1: sweep.point[0]: the run (Bo = "), 0u) << dup;
  EXPECT_NE(dup.find("cell.walls = \"rough\") is the same run"), std::string::npos) << dup;
}

// What the runs record: refused when they record neither series nor fields, a warning naming
// what the report will lack when one is missing, nothing when both are there.
TEST(Study, RecordedOutputsAreChecked) {
  auto check = [](const std::string& set) {
    StudyFile f("[study]\nname = \"x\"\nbase = \"{base}\"\nset = [" + set + "]\n[sweep]\ngamma = [0]\n");
    const StudySpec s = load_study(f.path());
    std::vector<std::string> out = check_recorded_outputs(s, enumerate_runs(s));
    for (std::string& w : out)
      if (w.find(f.path()) == 0) w.replace(0, f.path().size(), "study.toml");
    return out;
  };
  // configs/ci.toml has [output.series] and no [output.fields].
  EXPECT_EQ(check(""), (std::vector<std::string>{
                           "study.toml: the runs have no [output.fields]: the report will have no "
                           "band phi, Bo_loc, fields or Bo_c fit for them"}));
  EXPECT_TRUE(check("\"output.fields.every=0.01\", \"output.fields.window=[0.5, 1]\"").empty());
  StudyFile f(R"([study]
name = "x"
base = "{base}"
[sweep]
gamma = [0]
[sweep.scene]
"output.series.every" = [0.01, 0.02]
[[sweep.point]]
gamma = 0.08
set = ["output.series.every=0.5"]
)");
  const StudySpec s = load_study(f.path());
  std::vector<RunPlan> runs = enumerate_runs(s);
  runs[1].scene.series.reset();  // as if it did not record them
  try {
    check_recorded_outputs(s, runs);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              f.path() + ":1:1: study: 1 of 3 runs record nothing the analysis uses: run " + runs[1].id +
                  " (sweep) has no [output.series] (A/A0, the surface) and no [output.fields] (band phi, "
                  "Bo_loc, the Bo_c fit); add them to the base scene " + ci_scene() +
                  " or to study.set (configs/README.md)");
  }
}

// The manager stores scene.text as the run's scene.toml; the worker must resolve the same scene.
TEST(Canonical, RoundTripThroughTheSceneText) {
  StudyFile f(R"([study]
name = "roundtrip"
base = "{base}"
set = ["simulation.duration=0.3", "output.fields.every=0.01", "output.fields.window=[0.1, 0.3]",
       "output.snapshots.times=[0.1, 0.2]"]
[sweep]
bond = [0, 8.564, 17.13]
rho_p = [2000, 850]
v_shear = [0.016, 0.16]
)");
  const auto runs = enumerate_runs(load_study(f.path()));
  ASSERT_EQ(runs.size(), 12u);
  for (const RunPlan& r : runs) {
    const Scene again = parse_scene(r.scene.text, "scene.toml");
    EXPECT_EQ(canonical_scene(again), r.canonical) << r.scene.text;
    EXPECT_EQ(run_id(again), r.id);
  }
}

// A dry-poured bed is other physics (engine/scene.hpp CellSpec::deposition_dry): its own id.
// The default writes no line, so a wet-poured scene keeps the id it had before the key existed.
TEST(Canonical, DryPouringIsPartOfTheIdAndTheDefaultKeepsOldIds) {
  const std::string base = std::string(WETDEM_SOURCE_DIR) + "/configs/ci.toml";
  const Scene wet = load_scene(base, {});
  const Scene wet_explicit = load_scene(base, {"cell.deposition.dry=false"});
  const Scene dry = load_scene(base, {"cell.deposition.dry=true"});
  EXPECT_EQ(canonical_scene(wet).find("cell.deposition.dry"), std::string::npos);
  EXPECT_EQ(run_id(wet), run_id(wet_explicit));
  EXPECT_NE(canonical_scene(dry).find("cell.deposition.dry = true"), std::string::npos);
  EXPECT_NE(run_id(dry), run_id(wet));
  EXPECT_EQ(run_id(parse_scene(dry.text, "scene.toml")), run_id(dry));  // through the stored text
}

TEST(Canonical, FloatsAreShortestRoundTrip) {
  const Scene s = load_scene(ci_scene(), {"simulation.duration=0.30000000000000004",
                                          "simulation.gravity=[-0.0, 0, -9.81]"});
  const std::string c = canonical_scene(s);
  EXPECT_NE(c.find("\nsimulation.duration = 0.30000000000000004\n"), std::string::npos) << c;
  EXPECT_NE(c.find("\nsimulation.gravity = [0, 0, -9.81]\n"), std::string::npos) << c;  // -0 is 0
  EXPECT_NE(c.find("\nmaterial.0.damping_an = 5e-06\n"), std::string::npos) << c;
  EXPECT_NE(c.find("\ncell.diameter_min = 0.00083\n"), std::string::npos) << c;
  EXPECT_EQ(c.find("\nscene"), std::string::npos);
  EXPECT_EQ(c.find("\nparticle."), std::string::npos);  // a cell's grains are generated, not input
  // -0 and 0 are the same scene; 0.1 + 0.2 and 0.3 are not.
  EXPECT_EQ(run_id(s), run_id(load_scene(ci_scene(), {"simulation.duration=0.30000000000000004"})));
  EXPECT_NE(run_id(s), run_id(load_scene(ci_scene(), {"simulation.duration=0.3"})));
}

TEST(Canonical, ExplicitParticlesAreListed) {
  const Scene s = parse_scene(R"([simulation]
dt = 1e-7
duration = 1e-3
[[material]]
name = "glass"
density = 2500
youngs_modulus = 1e7
poisson_ratio = 0.3
[[particle]]
id = 4
material = "glass"
radius = 1e-3
position = [0, 0, 0.002]
[[wall]]
point = [0, 0, 0]
normal = [0, 0, 2]
)",
                              "explicit.toml");
  const std::string c = canonical_scene(s);
  EXPECT_NE(c.find("\nparticle.0.id = 4\n"), std::string::npos) << c;
  EXPECT_NE(c.find("\nparticle.0.position = [0, 0, 0.002]\n"), std::string::npos) << c;
  EXPECT_NE(c.find("\nwall.0.normal = [0, 0, 1]\n"), std::string::npos) << c;
  EXPECT_NE(c.find("\nwall.0.bounds_max = [1e+300, 1e+300, 1e+300]\n"), std::string::npos) << c;
  EXPECT_EQ(canonical_scene(parse_scene(s.text, "again.toml")), c);
}

TEST(Canonical, AnySingleChangeIsANewId) {
  const std::string base = run_id(load_scene(ci_scene()));
  const std::vector<std::vector<std::string>> changes{
      {"material.beads.surface_tension=0.02"},
      {"material.beads.density=850"},
      {"cell.v_shear=0.16"},
      {"cell.seed=2"},
      {"simulation.seed=2"},
      {"simulation.duration=0.5"},
      {"material.beads.damping_an=4e-6"},
      {"output.series.every=0.02"},
      {"output.series.strips=13"},
      {"output.snapshots.times=[0.5]"},
      {"output.fields.every=0.01", "output.fields.window=[0, 1]"},
      {"cell.deposition.until_rms_speed=0.02"},
      {"cell.deposition.until_height_drift=0.02"},
      {"simulation.sort=true"},
      {"simulation.skin=1e-4"}};
  std::set<std::string> ids{base};
  for (const auto& c : changes) {
    const std::string id = run_id(load_scene(ci_scene(), c));
    EXPECT_NE(id, base) << c[0];
    ids.insert(id);
  }
  EXPECT_EQ(ids.size(), changes.size() + 1);  // and all different from each other
  // Writing the same value differently is the same scene.
  EXPECT_EQ(run_id(load_scene(ci_scene(), {"material.beads.density=2000.0", "cell.seed=1",
                                           "simulation.duration=1.0e0"})),
            base);
}

// The id of the shipped CI cell, as a cross-process and cross-build stability check: the id is a
// function of the scene's input only (the same with -O0 and with -march=native, which changes the
// last bits of the generated bed). It changes, deliberately, when the canonical form changes (then
// increase kCanonicalVersion and update this string) or when configs/ci.toml changes.
// The id depends on the resolved seconds only: a shear time given as a wall displacement is the
// same run as its time in s. 0.016 m at the CI cell's 0.016 m/s is its 1 s; 0.0008 m is 0.05 s
// (both exact in binary: the same double as the decimal time).
TEST(Canonical, DisplacementOrSecondsIsTheSameRun) {
  const std::string seconds = run_id(load_scene(ci_scene(), {"output.snapshots.times=[0.05, 1]"}));
  EXPECT_EQ(run_id(load_scene(ci_scene(), {"simulation.shear_displacement=0.016",
                                           "output.snapshots.times_m=[0.0008, 0.016]"})),
            seconds);
  EXPECT_EQ(run_id(load_scene(ci_scene(), {"simulation.shear_displacement=0.016"})),
            run_id(load_scene(ci_scene())));
  // In d_p: the same physics however the number was written (1 s is 0.016 / 1.035e-3 d_p, whose
  // product with d_p need not round back to 0.016: compare the resolved seconds' ids).
  const Scene dp = load_scene(ci_scene(), {"simulation.shear_displacement_dp=10"});
  EXPECT_EQ(run_id(dp),
            run_id(load_scene(ci_scene(), {fmt::format("simulation.duration={}", dp.duration)})));
}

TEST(Canonical, StableIdOfTheCiCell) {
  EXPECT_EQ(run_id(load_scene(ci_scene())), "97a8d774ac42d850");
}

TEST(Canonical, Fnv1a) {
  EXPECT_EQ(fnv1a64(""), 0xcbf29ce484222325ull);   // the offset basis
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cull);  // published FNV-1a 64 test vector
}

// The shipped studies parse and the CI study has its four runs.
TEST(Study, ShippedStudies) {
  const StudySpec ci = load_study((source_dir() / "configs/studies/ci.toml").string());
  const auto runs = enumerate_runs(ci);
  ASSERT_EQ(runs.size(), 4u);
  EXPECT_EQ(runs[3].v_shear, 0.16);
  EXPECT_EQ(runs[3].bond, 8.564);
  const StudySpec bc = load_study((source_dir() / "configs/studies/bond_collapse.toml").string());
  EXPECT_EQ(bc.bond.size() * bc.rho_p.size() * bc.v_shear.size(), 20u);
  const StudySpec slow = load_study((source_dir() / "configs/studies/paper_slow.toml").string());
  EXPECT_EQ(slow.gamma.size(), 6u);
  ASSERT_EQ(slow.points.size(), 1u);
  EXPECT_NEAR(slow.bond_convention.bond(*slow.points[0].gamma, slow.points[0].rho_p), 17.63, 0.005);
  // Every shipped campaign records what its report needs: A/A0 (series) and the fields, in every
  // run (bond_collapse and paper_slow: their cells take seconds each to build, so their base
  // scenes are checked; the study files add no outputs of their own).
  for (const char* study : {"ci", "demo", "bond_collapse", "paper_slow", "cell_size"}) {
    const StudySpec st = load_study((source_dir() / "configs/studies" / (std::string(study) + ".toml")).string());
    EXPECT_TRUE(st.base_scene.series.has_value()) << study;
    EXPECT_TRUE(st.base_scene.fields.has_value()) << study;
  }
}

}  // namespace
}  // namespace wetdem
