#pragma once
// Run time against error (issues 7 and 17): a reference run and variants that change one knob at a
// time (time step, Verlet skin, periodic length, cell width, shear time and averaging window,
// coarse-graining cell), each set against the reference by the errors of what a study reports,
// measured against the run-to-run noise: every variant runs as several replicas (seeds), since the
// bed is chaotic and one sample minus one sample cannot tell an error from noise.
// `wetdem bench accuracy FILE` (cli/accuracy_command.cpp) runs them; this file reads FILE, plans
// the runs, measures each run and forms the table.
//
// FILE (TOML):
//   [accuracy]
//   scene = "../reduced.toml"      # the base scene, relative to this file
//   set = ["simulation.duration=0.6", ...]   # optional: applied to every run first
//   threads = 1                    # per run (default 1)
//   jobs = 2                       # runs at once (default: cores / threads)
//   replicas = 4                   # runs of every variant, the reference included (default 1)
//   [accuracy.tolerance]           # optional; the errors a variant may have to be "within"
//   A_over_A0 = 0.002              # stationary A/A0 (absolute)
//   band_phi = 0.005               # mean volume fraction of the shear band (absolute)
//   band_centre_dp = 0.5           # shear-band centre at mid-height from the split, mean diameters
//   band_width_dp = 0.5            # shear-band width W at mid-height, mean diameters
//   heave_dp = 0.2                 # heave of the surface over the band (no default tolerance)
//   heap_dp = 0.2                  # heap of the surface around the band (no default tolerance)
//   bo_c = 0.1                     # the run's own critical Bond number (no default tolerance)
//   [reference]
//   set = ["simulation.steps_per_collision=100"]   # the reference's own settings (small step)
//   [[knob]]                       # one knob: values of one key ...
//   name = "time step"
//   key = "simulation.steps_per_collision"
//   values = [50, 25]
//   [[knob]]                       # ... or variants of several overrides each, with labels
//   name = "shear time"
//   labels = ["0.3 s"]
//   sets = [["simulation.duration=0.3", "output.fields.window=[0.15, 0.3]"]]
// A variant is the reference with its knob's overrides applied last. Replica r of every variant
// runs with the seeds of `wetdem study` (study/study_file.hpp): seed = base seed + r, the base seed
// being the reference scene's (its cell.seed for a cell scene), set as cell.seed and
// simulation.seed after the knob. Replica r of a variant so starts from the same seeds as replica
// r of the reference: a knob that changes nothing gives the same runs, and replica 0 is the run of
// a campaign without replicas. A knob may therefore not set cell.seed or simulation.seed.
// Refused besides what each key's comment says: an unknown key, replicas above kMaxReplicas.
//
// What each run reports (read_accuracy_metrics; absent, NaN, when the run does not have it):
//   A_over_A0, band_phi      study/results.hpp A_over_A0_stationary, band_phi
//   band_centre_dp, band_width_dp   the shear band at mid-height (below), from the split, in d_p
//   heave_dp                 study/regime.hpp: the heave `wetdem study results` gives
//   heap_dp                  study/regime.hpp: the heap `wetdem study results` gives
//   bo_c                     the run's own fit of phi = phi0 (1 - Bo_loc / Bo_c) with phi0 = 0.60
//                            fixed (study/analysis.hpp fit_bond_fixed) to the (Bo_loc, phi) pairs
//                            /fields/<w>/band_pairs of the results' field window; absent for a dry
//                            run (no bridges), with fewer than 3 pairs, or when the fit fails
//
// The table (accuracy_table), per variant and metric, over the replicas that have the metric:
//   mean, sample standard deviation sd, n;
//   error = mean(variant) - mean(reference), its standard error SE = sqrt(sd_v²/n_v + sd_r²/n_r)
//   (a side with n = 1 has no sd of its own and takes the noise floor's);
//   the noise floor of the metric: the pooled within-variant sd over every variant's replicas,
//   the reference's included (below);
//   the verdict: "within noise" when |error| <= 2 SE, else "beyond noise"; "no replicas" when both
//   sides have n = 1 (no spread to judge by), "absent" when either side lacks the metric;
//   the error paired by replica, with its own t-test verdict (MetricError::paired).
// The score is max |error| / tolerance over the metrics with a tolerance (errors of the means).
//
// The shear band (Fenistein & van Hecke 2003, PHYSICS.md §6): v_x(y) = (V/2) erf((y - y_c) / W). In
// the last field window, at the row nearest mid-height of the bed and its two neighbours: y_c where
// v_x changes sign (linear between the two cells) and W from the slope there, V / (sqrt(pi) W),
// averaged over the rows. (A band one or two cells wide, as in the demo cell, leaves too few cells
// between the plateaus to fit the whole profile.)
#include <cstddef>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace wetdem {

inline constexpr int kMaxReplicas = 1000;  // more is a typo, not a campaign
inline constexpr double kBondPhi0 = 0.60;  // phi0 of the per-run Bo_c fit (the study's fixed fit)
inline constexpr std::size_t kMinBondPairs = 3;  // pairs for a per-run Bo_c

struct AccuracyVariant {
  std::string knob;   // "reference" for the reference
  std::string label;  // the knob's value as written
  std::vector<std::string> sets;  // every override, in order (base set, reference, knob)
};

struct AccuracySpec {
  std::string file, scene;  // scene: resolved against the file's directory
  int threads = 1, jobs = 0, replicas = 1;
  std::uint64_t seed_base = 1;  // the reference scene's seed (its cell's for a cell scene)
  bool cell = false;            // the reference scene is a cell: replicas set cell.seed too
  std::map<std::string, double> tolerance;  // metric -> tolerance
  std::vector<AccuracyVariant> variants;    // the reference first
};

// Throws InputError ("file:line:column: key: what was expected") on bad input, including a base
// scene that does not load with the reference's settings.
AccuracySpec load_accuracy(const std::string& path);

// One run of the campaign: replica `replica` of spec.variants[variant].
struct AccuracyRun {
  std::size_t variant = 0;
  int replica = 0;
  std::uint64_t seed = 0;         // seed_base + replica
  std::vector<std::string> sets;  // the variant's, then cell.seed (a cell) and simulation.seed
};
// Every run, replica-major (replica 0 of the reference and of every variant, then replica 1, ...):
// an interrupted campaign has a whole table of its first replicas before it has more of any.
std::vector<AccuracyRun> accuracy_runs(const AccuracySpec& spec);

struct BandFit {
  double centre = 0, width = 0;  // m; NaN when no row has a crossing
  int cells = 0;  // rows with a crossing
};
// vx row-major [z][y] on cell centres y (ny) and z (nz); v_half = V/2 > 0; rows around z_eval.
BandFit fit_band(const std::vector<double>& vx, const std::vector<double>& y,
                 const std::vector<double>& z, double v_half, double z_eval);

// The run's own Bo_c: fit_bond_fixed (phi0 = kBondPhi0) to the (Bo_loc, phi) rows of `pairs`
// (a /fields/<w>/band_pairs table, 2 columns). NaN with fewer than kMinBondPairs pairs or when the
// fit fails (no slope, a slope >= 0: the pairs show no critical Bond number).
double run_bond_c(const std::vector<double>& pairs);

// What one finished run reports, from its run file.
struct AccuracyMetrics {
  int replica = 0;          // the run's replica (AccuracyRun::replica): pairs it across variants
  double wall_seconds = 0;  // of the shear (what the knobs trade), deposition apart
  double deposition_seconds = 0, particle_steps_per_second = 0;
  // Mobile particles x shear steps: the cost independent of the machine's load (wall time is
  // this over the throughput).
  double particle_steps = 0;
  // accuracy_metric_names(), lengths in mean diameters; NaN: the run does not have it
  std::map<std::string, double> value;
};
AccuracyMetrics read_accuracy_metrics(const std::string& run_file);

// Mean, sample standard deviation (n - 1; NaN for n < 2) and n of the finite values.
struct MetricStat {
  double mean = std::numeric_limits<double>::quiet_NaN(), sd = mean;
  int n = 0;
};
MetricStat metric_stat(const std::vector<double>& values);

// The noise floor of a metric: the pooled within-variant standard deviation,
//   s_p² = Σ_v Σ_i (x_vi - mean_v)² / Σ_v (n_v - 1),
// over the replicas of every variant, the reference's included. Pooled rather than the
// reference's own sd: it has the degrees of freedom of the whole campaign (4 replicas of 5 variants
// give 15, the reference alone 3, and an sd from 3 is uncertain by about 40 %), and the spread of
// a chaotic bed is much the same from one variant to the next (a knob such as the skin changes
// only the order of round-off, i.e. only which sample of the noise a run draws). NaN with no
// degree of freedom (no variant has 2 replicas of the metric).
struct NoiseFloor {
  double sd = std::numeric_limits<double>::quiet_NaN();
  int dof = 0;
};
NoiseFloor pooled_sd(const std::vector<std::vector<double>>& groups);

enum class NoiseVerdict { reference, within, beyond, no_replicas, absent };
// "reference", "within noise", "beyond noise", "no replicas", "absent"
std::string verdict_name(NoiseVerdict v);

struct MetricError {
  MetricStat stat;  // over the variant's replicas that have the metric
  double error = std::numeric_limits<double>::quiet_NaN();  // mean - the reference's mean
  double se = error;  // sqrt(sd_v²/n_v + sd_r²/n_r); NaN: no replicas or absent
  NoiseVerdict verdict = NoiseVerdict::absent;
  // Paired by replica: d_k = x(variant, replica k) - x(reference, replica k) over the replicas
  // both have. Replica k of every variant starts from the same seeds, so when the knob leaves the
  // deposition alone the pair shears the same bed and the bed-to-bed spread cancels: a sharper
  // test than the unpaired error above. Mean of d, its standard error sd(d)/sqrt(n), n, and the
  // verdict by the two-sided 95 % t test (|mean| <= t(0.975, n - 1) se: within noise); "no
  // replicas" with fewer than 2 pairs. NaN/absent for the reference row.
  double paired = std::numeric_limits<double>::quiet_NaN(), paired_se = paired;
  int paired_n = 0;
  NoiseVerdict paired_verdict = NoiseVerdict::absent;
};

struct AccuracyRow {
  AccuracyVariant variant;
  std::vector<AccuracyMetrics> replicas;  // the finished runs
  // Means over the replicas.
  double wall_seconds = 0, deposition_seconds = 0, particle_steps_per_second = 0, particle_steps = 0;
  std::map<std::string, MetricError> metric;  // per accuracy_metric_names()
  double score = 0;  // max |error| / tolerance over the metrics with a tolerance (0: reference)
  bool pareto = false;  // no other row is both as cheap and as accurate, and better in one
};
struct AccuracyTable {
  std::vector<AccuracyRow> rows;          // rows[0] is the reference
  std::map<std::string, NoiseFloor> noise;  // per metric
};
// variants[0] is the reference; replicas[v]: the finished runs of variants[v] (a variant without
// any is left out). Empty when the sizes differ or the reference has no run.
AccuracyTable accuracy_table(const AccuracySpec& spec, const std::vector<AccuracyVariant>& variants,
                             const std::vector<std::vector<AccuracyMetrics>>& replicas);

inline const std::vector<std::string>& accuracy_metric_names() {
  static const std::vector<std::string> names{
      "A_over_A0", "band_phi", "band_centre_dp", "band_width_dp", "heave_dp", "heap_dp", "bo_c"};
  return names;
}

}  // namespace wetdem
