#pragma once
// Run time against error (issue 7): a reference run and variants that change one knob at a time
// (time step, Verlet skin, periodic length, cell width, shear time and averaging window,
// coarse-graining cell), each set against the reference by the errors of what a study reports.
// `wetdem bench accuracy FILE` (cli/bench_command.cpp) runs them; this file reads FILE, names the
// variants, measures the shear band and forms the table.
//
// FILE (TOML):
//   [accuracy]
//   scene = "../reduced.toml"      # the base scene, relative to this file
//   set = ["simulation.duration=0.6", ...]   # optional: applied to every run first
//   threads = 1                    # per run (default 1)
//   jobs = 2                       # runs at once (default: cores / threads)
//   [accuracy.tolerance]           # optional; the errors a variant may have to be "within"
//   A_over_A0 = 0.002              # stationary A/A0 (absolute)
//   band_phi = 0.005               # mean volume fraction of the shear band (absolute)
//   band_centre_dp = 0.5           # shear-band centre at mid-height from the split, mean diameters
//   band_width_dp = 0.5            # shear-band width W at mid-height, mean diameters
//   [reference]
//   set = ["simulation.dt=1e-6"]   # the reference's own settings (small step, long run)
//   [[knob]]                       # one knob: values of one key ...
//   name = "time step"
//   key = "simulation.dt"
//   values = [2e-6, 4e-6]
//   [[knob]]                       # ... or variants of several overrides each, with labels
//   name = "shear time"
//   labels = ["0.3 s"]
//   sets = [["simulation.duration=0.3", "output.fields.window=[0.15, 0.3]"]]
// A variant is the reference with its knob's overrides applied last.
//
// The shear band (Fenistein & van Hecke 2003, PHYSICS.md §6): v_x(y) = (V/2) erf((y - y_c) / W). In
// the last field window, at the row nearest mid-height of the bed and its two neighbours: y_c where
// v_x changes sign (linear between the two cells) and W from the slope there, V / (sqrt(pi) W),
// averaged over the rows. (A band one or two cells wide, as in the demo cell, leaves too few cells
// between the plateaus to fit the whole profile.)
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace wetdem {

struct AccuracyVariant {
  std::string knob;   // "reference" for the reference
  std::string label;  // the knob's value as written
  std::vector<std::string> sets;  // every override, in order (base set, reference, knob)
};

struct AccuracySpec {
  std::string file, scene;  // scene: resolved against the file's directory
  int threads = 1, jobs = 0;
  std::map<std::string, double> tolerance;  // metric -> tolerance
  std::vector<AccuracyVariant> variants;    // the reference first
};

// Throws InputError ("file:line:column: key: what was expected") on bad input.
AccuracySpec load_accuracy(const std::string& path);

struct BandFit {
  double centre = 0, width = 0;  // m; NaN when no row has a crossing
  int cells = 0;  // rows with a crossing
};
// vx row-major [z][y] on cell centres y (ny) and z (nz); v_half = V/2 > 0; rows around z_eval.
BandFit fit_band(const std::vector<double>& vx, const std::vector<double>& y,
                 const std::vector<double>& z, double v_half, double z_eval);

// What one finished run reports, from its run file.
struct AccuracyMetrics {
  double wall_seconds = 0;  // of the shear (what the knobs trade), deposition apart
  double deposition_seconds = 0, particle_steps_per_second = 0;
  // Mobile particles x shear steps: the cost independent of the machine's load (wall time is
  // this over the throughput).
  double particle_steps = 0;
  // A_over_A0, band_phi, band_centre_dp (y_c - Ly/2), band_width_dp (W), lengths in mean diameters
  std::map<std::string, double> value;
};
AccuracyMetrics read_accuracy_metrics(const std::string& run_file);

struct AccuracyRow {
  AccuracyVariant variant;
  AccuracyMetrics metrics;
  std::map<std::string, double> error;  // variant - reference, per metric
  double score = 0;  // max |error| / tolerance over the metrics with a tolerance (0: reference)
  bool pareto = false;  // no other row is both as cheap and as accurate, and better in one
};
// rows[0] is the reference.
std::vector<AccuracyRow> accuracy_table(const AccuracySpec& spec,
                                        const std::vector<AccuracyVariant>& variants,
                                        const std::vector<AccuracyMetrics>& metrics);

inline const std::vector<std::string>& accuracy_metric_names() {
  static const std::vector<std::string> names{"A_over_A0", "band_phi", "band_centre_dp", "band_width_dp"};
  return names;
}

}  // namespace wetdem
