// Run time against error (study/accuracy.hpp): the shear-band fit recovers a known erf profile,
// the accuracy file is read into the reference and one-knob variants (bad input refused with its
// location), the replicas get the study's seeds, the table's statistics (mean, sd, pooled noise
// floor, standard error, verdict), errors, scores and Pareto front follow from given metrics, and
// a run file's Bo_c and heave are those its pairs and surface were made with.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>

#include "engine/scene.hpp"
#include "run/run_record.hpp"
#include "study/accuracy.hpp"
#include "study/canonical.hpp"
#include "study/results.hpp"

using namespace wetdem;
namespace fs = std::filesystem;

namespace {

std::string write(const fs::path& dir, const std::string& name, const std::string& text) {
  fs::create_directories(dir);
  std::ofstream(dir / name) << text;
  return (dir / name).string();
}

// The CI cell's scene (the reader loads the reference's scene for its seeds).
std::string ci_scene() {
  std::ifstream in(std::string(WETDEM_SOURCE_DIR) + "/configs/ci.toml");
  return std::string(std::istreambuf_iterator<char>(in), {});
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
  write(dir, "scene.toml", ci_scene());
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
  const std::vector<std::vector<AccuracyMetrics>> m{{metrics(100, 1.00, 0.55)}, {metrics(50, 1.005, 0.55)},
                                                    {metrics(25, 1.03, 0.56)}, {metrics(60, 1.02, 0.55)}};
  const auto rows = accuracy_table(spec, v, m).rows;
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0].score, 0.0);
  EXPECT_NEAR(rows[1].metric.at("A_over_A0").error, 0.005, 1e-12);
  // One run each: no spread to judge the errors by; the reference is the reference.
  EXPECT_EQ(rows[1].metric.at("A_over_A0").verdict, NoiseVerdict::no_replicas);
  EXPECT_TRUE(std::isnan(rows[1].metric.at("A_over_A0").se));
  EXPECT_EQ(rows[0].metric.at("A_over_A0").verdict, NoiseVerdict::reference);
  EXPECT_EQ(verdict_name(NoiseVerdict::no_replicas), "no replicas");
  // Metrics no run has (heave_dp, heap_dp, bo_c here) are absent, not an error.
  EXPECT_EQ(rows[1].metric.at("bo_c").verdict, NoiseVerdict::absent);
  EXPECT_EQ(rows[1].metric.at("bo_c").stat.n, 0);
  EXPECT_NEAR(rows[1].score, 0.5, 1e-9);
  EXPECT_NEAR(rows[2].score, 3.0, 1e-9);
  EXPECT_TRUE(rows[0].pareto);   // the most accurate
  EXPECT_TRUE(rows[1].pareto);
  EXPECT_TRUE(rows[2].pareto);   // the fastest
  EXPECT_FALSE(rows[3].pareto);  // slower and less accurate than dt = 2
}

// The statistics on metrics made by hand, one metric (A/A0), tolerance 0.05:
//   reference {1.00, 1.02, 0.98, 1.00}: mean 1.00, SS = 8e-4, sd = sqrt(8e-4 / 3) = 0.016330
//   "error"   {1.10, 1.12, 1.08, 1.10}: mean 1.10, the same sd; error 0.10,
//             SE = sqrt(2 (8e-4 / 3) / 4) = 0.011547: |error| = 8.7 SE, beyond the noise
//   "noise"   {1.02, 1.00, 1.04, 0.98}: mean 1.01, SS = 2e-3, sd = sqrt(2e-3 / 3) = 0.025820;
//             error 0.01, SE = sqrt((8e-4 + 2e-3) / 3 / 4) = 0.015275: 0.65 SE, within the noise
//   "single"  {1.05}: no sd of its own, the noise floor's stands in: SE = sqrt(0.02² + 8e-4/12)
//             = 0.021602, |error| = 0.05 = 2.31 SE: beyond
//   noise floor: (8e-4 + 8e-4 + 2e-3) / (3 + 3 + 3) = 4e-4: sd 0.02 with 9 degrees of freedom
//   (the single run adds none).
// And Bo_c, absent in one reference replica and in every run of "error": the mean over the
// replicas that have it, n 3, and the score of a variant that lost it is infinite.
TEST(Accuracy, TableStatisticsAgainstTheNoiseFloor) {
  AccuracySpec spec;
  spec.tolerance = {{"A_over_A0", 0.05}};
  const double nan = std::nan("");
  auto run = [](double a, double bo_c) {
    AccuracyMetrics m;
    m.wall_seconds = 10;
    m.particle_steps = 1e9;
    m.value = {{"A_over_A0", a}, {"bo_c", bo_c}};
    return m;
  };
  const std::vector<AccuracyVariant> v{
      {"reference", "reference", {}}, {"k", "error", {}}, {"k", "noise", {}}, {"k", "single", {}}};
  const std::vector<std::vector<AccuracyMetrics>> m{
      {run(1.00, 0.5), run(1.02, 0.7), run(0.98, nan), run(1.00, 0.6)},
      {run(1.10, nan), run(1.12, nan), run(1.08, nan), run(1.10, nan)},
      {run(1.02, 0.6), run(1.00, 0.6), run(1.04, 0.6), run(0.98, 0.6)},
      {run(1.05, 0.6)}};
  const AccuracyTable t = accuracy_table(spec, v, m);
  ASSERT_EQ(t.rows.size(), 4u);
  const auto& ref = t.rows[0].metric.at("A_over_A0");
  EXPECT_NEAR(ref.stat.mean, 1.00, 1e-12);
  EXPECT_NEAR(ref.stat.sd, std::sqrt(8e-4 / 3), 1e-12);
  EXPECT_EQ(ref.stat.n, 4);
  EXPECT_NEAR(t.noise.at("A_over_A0").sd, 0.02, 1e-12);
  EXPECT_EQ(t.noise.at("A_over_A0").dof, 9);

  const auto& err = t.rows[1].metric.at("A_over_A0");
  EXPECT_NEAR(err.error, 0.10, 1e-12);
  EXPECT_NEAR(err.se, std::sqrt(2 * 8e-4 / 3 / 4), 1e-12);
  EXPECT_EQ(err.verdict, NoiseVerdict::beyond);
  EXPECT_NEAR(t.rows[1].score, 2.0, 1e-9);  // 0.10 / 0.05; Bo_c has no tolerance here
  const auto& noise = t.rows[2].metric.at("A_over_A0");
  EXPECT_NEAR(noise.stat.mean, 1.01, 1e-12);
  EXPECT_NEAR(noise.stat.sd, std::sqrt(2e-3 / 3), 1e-12);
  EXPECT_NEAR(noise.error, 0.01, 1e-12);
  EXPECT_NEAR(noise.se, std::sqrt((8e-4 + 2e-3) / 3 / 4), 1e-12);
  EXPECT_EQ(noise.verdict, NoiseVerdict::within);
  EXPECT_NEAR(t.rows[2].score, 0.2, 1e-9);  // 0.01 / 0.05
  const auto& single = t.rows[3].metric.at("A_over_A0");
  EXPECT_EQ(single.stat.n, 1);
  EXPECT_TRUE(std::isnan(single.stat.sd));
  EXPECT_NEAR(single.se, std::sqrt(0.02 * 0.02 + 8e-4 / 3 / 4), 1e-12);
  EXPECT_EQ(single.verdict, NoiseVerdict::beyond);

  const auto& bo_ref = t.rows[0].metric.at("bo_c");
  EXPECT_EQ(bo_ref.stat.n, 3);
  EXPECT_NEAR(bo_ref.stat.mean, 0.6, 1e-12);
  EXPECT_NEAR(bo_ref.stat.sd, 0.1, 1e-12);
  EXPECT_EQ(t.rows[1].metric.at("bo_c").verdict, NoiseVerdict::absent);
  EXPECT_EQ(t.rows[1].metric.at("bo_c").stat.n, 0);
  EXPECT_NEAR(t.rows[2].metric.at("bo_c").error, 0.0, 1e-12);
  EXPECT_EQ(t.rows[2].metric.at("bo_c").verdict, NoiseVerdict::within);
  // Bo_c's noise floor: the reference's SS 0.02 (2 dof) and the "noise" variant's 0 (3 dof).
  EXPECT_NEAR(t.noise.at("bo_c").sd, std::sqrt(0.02 / 5), 1e-12);
  EXPECT_EQ(t.noise.at("bo_c").dof, 5);
  // The costs are the replicas' means.
  EXPECT_EQ(t.rows[1].particle_steps, 1e9);
  EXPECT_EQ(t.rows[1].replicas.size(), 4u);

  // A tolerance on Bo_c: the variant that lost it scores infinite.
  spec.tolerance["bo_c"] = 0.1;
  EXPECT_TRUE(std::isinf(accuracy_table(spec, v, m).rows[1].score));
  // metric_stat and pooled_sd on their own: NaN values are left out; one value has no sd.
  EXPECT_EQ(metric_stat({nan, 2.0}).n, 1);
  EXPECT_TRUE(std::isnan(metric_stat({2.0}).sd));
  EXPECT_EQ(pooled_sd({{1.0}, {2.0}}).dof, 0);
  EXPECT_TRUE(std::isnan(pooled_sd({{1.0}, {2.0}}).sd));
}

TEST(Accuracy, ReplicasGetTheStudySeedsTheSameInEveryVariant) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("wetdem-accuracy-replicas-{}", ::getpid());
  const std::string ci = std::string(WETDEM_SOURCE_DIR) + "/configs/ci.toml";
  const std::string f = write(dir, "acc.toml", fmt::format(R"(
[accuracy]
scene = "{}"
set = ["simulation.duration=0.1", "cell.seed=7", "simulation.seed=7"]
replicas = 3
[reference]
set = ["simulation.steps_per_collision=100"]
[[knob]]
name = "time step"
key = "simulation.steps_per_collision"
values = [50, 25]
)", ci));
  const AccuracySpec s = load_accuracy(f);
  EXPECT_EQ(s.replicas, 3);
  EXPECT_TRUE(s.cell);
  EXPECT_EQ(s.seed_base, 7u);
  const std::vector<AccuracyRun> runs = accuracy_runs(s);
  ASSERT_EQ(runs.size(), 9u);  // 3 variants x 3 replicas, replica-major
  std::set<std::string> ids;
  for (const AccuracyRun& r : runs) {
    EXPECT_EQ(r.replica, static_cast<int>(&r - runs.data()) / 3);
    EXPECT_EQ(r.variant, static_cast<std::size_t>(&r - runs.data()) % 3);
    EXPECT_EQ(r.seed, 7u + static_cast<std::uint64_t>(r.replica));  // the study's base seed + replica
    const Scene scene = load_scene(s.scene, r.sets);
    EXPECT_EQ(scene.seed, r.seed);
    EXPECT_EQ(scene.cell->seed, r.seed);
    ids.insert(run_id(scene));
  }
  EXPECT_EQ(ids.size(), 9u);  // every run its own directory
  // Replica k of a variant has exactly the seeds of replica k of the reference.
  for (int k = 0; k < 3; ++k)
    for (std::size_t v = 1; v < 3; ++v) {
      const AccuracyRun& ref = runs[static_cast<std::size_t>(k) * 3];
      const AccuracyRun& var = runs[static_cast<std::size_t>(k) * 3 + v];
      EXPECT_EQ(var.seed, ref.seed);
      const std::vector<std::string> ref_tail(ref.sets.end() - 2, ref.sets.end());
      EXPECT_EQ(std::vector<std::string>(var.sets.end() - 2, var.sets.end()), ref_tail);
    }
  // Replica 0 is the run a campaign without replicas makes (its seeds are the scene's own).
  EXPECT_EQ(run_id(load_scene(s.scene, runs[1].sets)), run_id(load_scene(s.scene, s.variants[1].sets)));
  fs::remove_all(dir);
}

TEST(Accuracy, BadReplicasSeedKnobsAndTolerancesAreRefused) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("wetdem-accuracy-bad-{}", ::getpid());
  write(dir, "scene.toml", ci_scene());
  auto refused = [&](const std::string& name, const std::string& text, const std::string& expected) {
    try {
      load_accuracy(write(dir, name, text));
      ADD_FAILURE() << name << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  };
  const std::string knob = "[[knob]]\nname = \"x\"\nkey = \"simulation.dt\"\nvalues = [2e-6]\n";
  for (const char* bad : {"0", "1.5", "\"4\"", "1001", "-2"})
    refused("r.toml", fmt::format("[accuracy]\nscene = \"scene.toml\"\nreplicas = {}\n{}", bad, knob),
            "r.toml:3:12: accuracy.replicas: expected an integer from 1 to 1000");
  refused("seed.toml", "[accuracy]\nscene = \"scene.toml\"\n[[knob]]\nname = \"seed\"\nkey = \"simulation.seed\"\nvalues = [2]\n",
          "seed.toml:5:7: knob.key: the seeds are the reference's seed + the replica: give accuracy.replicas");
  refused("seeds.toml",
          "[accuracy]\nscene = \"scene.toml\"\n[[knob]]\nname = \"bed\"\nlabels = [\"a\"]\n"
          "sets = [[\"simulation.dt=2e-6\", \" cell.seed = 3\"]]\n",
          "seeds.toml:6:32: knob.sets: the seeds are the reference's seed + the replica");
  refused("tol.toml", "[accuracy]\nscene = \"scene.toml\"\n[accuracy.tolerance]\nheave_dp = -1\n" + knob,
          "tol.toml:4:12: accuracy.tolerance.heave_dp: expected a number > 0");
  // The new metrics take a tolerance, with none by default; replicas default to 1.
  const AccuracySpec s = load_accuracy(
      write(dir, "ok.toml", "[accuracy]\nscene = \"scene.toml\"\n[accuracy.tolerance]\nbo_c = 0.1\n" + knob));
  EXPECT_EQ(s.tolerance.at("bo_c"), 0.1);
  EXPECT_FALSE(s.tolerance.count("heave_dp"));
  EXPECT_FALSE(s.tolerance.count("heap_dp"));
  EXPECT_EQ(s.replicas, 1);
  EXPECT_EQ(accuracy_runs(s).size(), 2u);
  fs::remove_all(dir);
}

// Bo_c of phi = phi0 (1 - Bo/Bo_c) with phi0 = 0.60 and Bo_c = 0.8, exact on 5 pairs: the fit
// through (0, phi0) recovers it to round-off. Too few pairs, or pairs whose phi rises with Bo, give
// none.
TEST(Accuracy, RunBondCOfKnownPairs) {
  std::vector<double> pairs;
  for (double bo : {0.1, 0.2, 0.3, 0.4, 0.5}) pairs.insert(pairs.end(), {bo, 0.6 * (1 - bo / 0.8)});
  EXPECT_NEAR(run_bond_c(pairs), 0.8, 1e-12);
  EXPECT_TRUE(std::isnan(run_bond_c({0.1, 0.55, 0.2, 0.5})));  // 2 pairs
  EXPECT_TRUE(std::isnan(run_bond_c({0.1, 0.61, 0.2, 0.62, 0.3, 0.63})));  // rising: no Bo_c
}

// A run file as `wetdem run` writes it (RunRecord): the CI cell's scene, V = 0.016 m/s, a field
// window [1, 2] s on 40 x 10 cells of 1 mm with an erf band W = 3 mm at y = 20 mm, band pairs on
// phi = 0.6 (1 - Bo/0.8), and a surface 0.9 mm higher within 5 mm of the band. Bo_c is 0.8; the
// heave is `wetdem study results`' (0.9 mm, as tests/unit/test_regime.cpp measures it), and so is
// the heap: 50 strips of 0.8 mm, L_y/4 = 10 mm, the bump's 12 strips (|y - 20 mm| < 5 mm) among
// 24 to 26 central ones (the two strips exactly 10 mm from y_c are central or not by the rounding
// of the fitted y_c), the outer strips flat: 0.9 mm x 12/26 to 12/24; the same file with a dry
// scene has no Bo_c.
TEST(Accuracy, MetricsOfARunFile) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("wetdem-accuracy-run-{}", ::getpid());
  fs::create_directories(dir);
  const std::string ci = std::string(WETDEM_SOURCE_DIR) + "/configs/ci.toml";
  const double v = 0.016, d = 1e-3, dp = 1.035e-3;
  auto make = [&](const std::string& name, double gamma) {
    const std::string file = (dir / name).string();
    RunRecord r = RunRecord::create(file);
    r.write_scene(load_scene(ci, {fmt::format("material.beads.surface_tension={}", gamma)}).text);
    r.write_cell({2000, 200, v, 0.01, 0.04});
    r.write_stats({1000, 2.0, 10.0, 2e5, 2000});
    RunRecord::FieldWindow w;
    w.ny = 40;
    for (int j = 0; j < 40; ++j) w.y.push_back((j + 0.5) * d);
    for (int k = 0; k < 10; ++k) w.z.push_back((k + 0.5) * d);
    for (int k = 0; k < 10; ++k)
      for (int j = 0; j < 40; ++j) {
        w.vx.push_back(0.5 * v * std::erf((w.y[j] - 20 * d) / (3 * d)));
        w.phi.push_back(0.6);
        w.band.push_back(std::abs(w.y[j] - 20 * d) < 3 * d ? 1 : 0);
      }
    const std::size_t n = w.vx.size();
    w.vy = w.vz = w.strain_rate = w.mass_samples = w.pressure = w.bo_local = std::vector<double>(n, 0.0);
    for (auto& s : w.sigma) s.assign(n, 0.0);
    for (double bo : {0.1, 0.2, 0.3, 0.4, 0.5}) w.band_pairs.insert(w.band_pairs.end(), {bo, 0.6 * (1 - bo / 0.8)});
    w.t0 = 1.0, w.t1 = 2.0, w.samples = 11;
    r.write_field_window(0, w);
    std::vector<double> series, z_surf, strips;
    for (int j = 0; j < 50; ++j) strips.push_back((j + 0.5) * 0.8e-3);
    for (int i = 0; i <= 10; ++i) {
      series.insert(series.end(), {1.0 + 0.1 * i, 1.0});
      for (double y : strips) z_surf.push_back(std::abs(y - 20 * d) < 5 * d ? 10.9e-3 : 10e-3);
    }
    r.write_series(series, {"t", "A_over_A0"}, 100, z_surf, strips);
    r.commit();
    return file;
  };
  const std::string wet = make("wet.h5", 0.08), dry = make("dry.h5", 0.0);
  const AccuracyMetrics m = read_accuracy_metrics(wet);
  EXPECT_NEAR(m.value.at("bo_c"), 0.8, 1e-12);
  EXPECT_NEAR(m.value.at("heave_dp"), 0.9e-3 / dp, 0.05);
  EXPECT_EQ(m.value.at("heave_dp"), read_run_results(wet).at("heave_dp"));
  EXPECT_GE(m.value.at("heap_dp"), 0.9e-3 * 12 / 26 / dp - 1e-9);
  EXPECT_LE(m.value.at("heap_dp"), 0.9e-3 * 12 / 24 / dp + 1e-9);
  EXPECT_EQ(m.value.at("heap_dp"), read_run_results(wet).at("heap_dp"));
  EXPECT_NEAR(m.value.at("A_over_A0"), 1.0, 1e-12);
  EXPECT_EQ(m.value.size(), accuracy_metric_names().size());
  const AccuracyMetrics md = read_accuracy_metrics(dry);
  EXPECT_TRUE(std::isnan(md.value.at("bo_c")));  // no bridges: no critical Bond number
  EXPECT_NEAR(md.value.at("heave_dp"), m.value.at("heave_dp"), 1e-12);
  EXPECT_NEAR(md.value.at("heap_dp"), m.value.at("heap_dp"), 1e-12);
  fs::remove_all(dir);
}

// The shipped accuracy files load; configs/accuracy/timestep.toml plans 3 replicas of 5 steps,
// each run's scene resolves, the shear step is t_c,min / N (t_c,min is the same in the 5 runs of a
// replica, so dt N is) and so is the deposition step: the 5 runs of a replica start the shear from
// the same bed.
// The error paired by replica: each replica's bed offsets both variants alike, so the pairs'
// differences are tight even where the beds' spread hides the difference of the means.
// Hand-computed: beds b_k = {0, 0.03, -0.03, 0.01}, the variant = bed + 0.004 + e_k with
// e_k = {+0.001, -0.001, +0.0005, -0.0005}: d = 0.004 + e_k, mean 0.004, sd
// sqrt((1e-6 + 1e-6 + 2.5e-7 + 2.5e-7) / 3), t(0.975, 3) = 3.182446 (GSL; tables: 3.182).
TEST(Accuracy, PairedErrorByReplica) {
  AccuracySpec spec;
  auto run = [](int replica, double a) {
    AccuracyMetrics m;
    m.replica = replica;
    m.value = {{"A_over_A0", a}};
    return m;
  };
  const double bed[] = {0, 0.03, -0.03, 0.01}, e[] = {1e-3, -1e-3, 5e-4, -5e-4};
  std::vector<AccuracyMetrics> ref, var, null_var, partial;
  for (int k = 0; k < 4; ++k) {
    ref.push_back(run(k, 1 + bed[k]));
    var.push_back(run(k, 1 + bed[k] + 0.004 + e[k]));
    null_var.push_back(run(k, 1 + bed[k] + e[k]));
  }
  // Replicas finish in any order, and one may be missing: pairs are matched by replica number.
  partial = {var[1], var[0]};
  const std::vector<AccuracyVariant> v{
      {"reference", "reference", {}}, {"k", "shifted", {}}, {"k", "same", {}}, {"k", "two", {}}};
  const AccuracyTable t = accuracy_table(spec, v, {ref, var, null_var, partial});
  ASSERT_EQ(t.rows.size(), 4u);
  EXPECT_EQ(t.rows[0].metric.at("A_over_A0").paired_verdict, NoiseVerdict::absent);  // the reference
  const MetricError& m = t.rows[1].metric.at("A_over_A0");
  EXPECT_EQ(m.paired_n, 4);
  EXPECT_NEAR(m.paired, 0.004, 1e-12);
  const double sd = std::sqrt(2.5e-6 / 3);
  EXPECT_NEAR(m.paired_se, sd / 2, 1e-12);
  EXPECT_EQ(m.paired_verdict, NoiseVerdict::beyond);  // 0.004 > 3.18 x 3.6e-4
  EXPECT_EQ(m.verdict, NoiseVerdict::within);         // the unpaired test cannot see it
  const MetricError& z = t.rows[2].metric.at("A_over_A0");
  EXPECT_NEAR(z.paired, 0.0, 1e-12);
  EXPECT_EQ(z.paired_verdict, NoiseVerdict::within);
  const MetricError& p = t.rows[3].metric.at("A_over_A0");
  EXPECT_EQ(p.paired_n, 2);
  EXPECT_NEAR(p.paired, 0.004, 1e-12);
  // Two pairs, d = {0.005, 0.003}: sd 0.002 / sqrt(2), se 0.001, 1 degree of freedom:
  // t(0.975, 1) = 12.706, so 0.004 is well within 0.0127.
  EXPECT_NEAR(p.paired_se, 1e-3, 1e-12);
  EXPECT_EQ(p.paired_verdict, NoiseVerdict::within);
}

TEST(Accuracy, ShippedFilesLoadAndTheTimeStepFilePlansItsRuns) {
  const std::string dir = std::string(WETDEM_SOURCE_DIR) + "/configs/accuracy/";
  for (const char* f : {"demo.toml", "reduced.toml"}) EXPECT_EQ(load_accuracy(dir + f).replicas, 1) << f;
  const AccuracySpec s = load_accuracy(dir + "timestep.toml");
  const std::vector<AccuracyRun> runs = accuracy_runs(s);
  ASSERT_EQ(runs.size(), 15u);
  const double n_of[] = {50, 100, 25, 15, 10};  // the reference, then the knob's values
  std::set<std::string> ids;
  double dt_n = 0, deposition_dt = 0;
  for (const AccuracyRun& r : runs) {
    const Scene scene = load_scene(s.scene, r.sets);
    ids.insert(run_id(scene));
    EXPECT_EQ(scene.cell->seed, 1u + static_cast<std::uint64_t>(r.replica));
    // t_c,min is of the smallest grain, which the seed draws: one per replica.
    if (r.variant == 0) dt_n = scene.dt * n_of[0], deposition_dt = scene.cell->deposition_dt;
    EXPECT_NEAR(scene.dt * n_of[r.variant], dt_n, 1e-12 * dt_n) << r.variant;
    EXPECT_EQ(scene.cell->deposition_dt, deposition_dt);
    EXPECT_EQ(scene.duration, 1.0);
  }
  EXPECT_EQ(ids.size(), 15u);
  // The same question on the 41 d_p cell that shears in a band: 3 steps x 3 replicas.
  const AccuracySpec regime = load_accuracy(dir + "timestep_regime.toml");
  EXPECT_EQ(regime.replicas, 3);
  EXPECT_EQ(accuracy_runs(regime).size(), 9u);
}
