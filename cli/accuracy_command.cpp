// `wetdem bench accuracy FILE`: run time against error (study/accuracy.hpp). Every replica of the
// reference and of each variant runs as a `wetdem run` worker through the worker pool
// (study/worker.hpp: checkpointed, resumed after an interruption, each run once: a finished run's
// run.h5 is kept), `jobs` at a time, replica 0 of every variant first; then the table (stdout,
// OUT/accuracy.csv per variant with the replicas' mean, sd, n, the error, its standard error and
// the verdict against the noise; OUT/accuracy_runs.csv per run) and the plots (OUT/accuracy.svg:
// the combined error in units of the tolerances; OUT/accuracy_A.svg: the error of the stationary
// A/A0 with its standard error), both against the cost of the shear, one curve per knob.
// `--plan` lists the runs (and which have finished) and writes nothing.
#include <fmt/format.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <thread>

#include "cli/commands.hpp"
#include "common/atomic_file.hpp"
#include "reports/plot.hpp"
#include "study/accuracy.hpp"
#include "study/canonical.hpp"
#include "study/study_dir.hpp"
#include "study/worker.hpp"

namespace fs = std::filesystem;

namespace wetdem::cli {
namespace {

// "time step = 50", with ", replica k" when the campaign has replicas.
std::string run_name(const AccuracySpec& spec, const AccuracyRun& run) {
  const AccuracyVariant& v = spec.variants[run.variant];
  std::string name = v.knob == "reference" ? v.knob : fmt::format("{} = {}", v.knob, v.label);
  if (spec.replicas > 1) name += fmt::format(", replica {}", run.replica);
  return name;
}

// The runs, `jobs` at a time, through the worker pool (study/worker.hpp).
class VariantRuns : public PoolClient {
 public:
  VariantRuns(const AccuracySpec& spec, const std::vector<AccuracyRun>& runs, const std::vector<std::string>& ids,
              std::vector<std::size_t> pending, std::string out)
      : spec_(spec), runs_(runs), ids_(ids), pending_(std::move(pending)), out_(std::move(out)) {}
  int failed() const { return failed_; }
  bool stopped() const { return stopping_; }

  std::optional<PoolStart> next() override {
    while (next_ < pending_.size()) {
      const std::size_t q = pending_[next_++];
      const int lock = try_lock_run(out_, ids_[q]);
      if (lock < 0) {
        std::fprintf(stderr, "wetdem: %s (%s) is being run by another process; skipped\n", ids_[q].c_str(),
                     run_name(spec_, runs_[q]).c_str());
        continue;
      }
      run_[ids_[q]] = q;
      return PoolStart{ids_[q], lock, fmt::format("--- wetdem bench accuracy: {} ---\n", run_name(spec_, runs_[q]))};
    }
    return std::nullopt;
  }

  bool started(PoolRun& r) override {
    std::fprintf(stderr, "wetdem: started %s (%s)\n", name(r).c_str(), r.id.c_str());
    return true;
  }

  void finished(PoolRun& r, const WorkerExit& x) override {
    const bool ok = x.exit == kExitOk;
    if (!ok && !stopping_) {
      ++failed_;
      std::fprintf(stderr, "wetdem: %s failed: %s\n", name(r).c_str(),
                   last_log_line(StudyDir(out_).run(r.id).log().string()).c_str());
    } else if (ok) {
      std::fprintf(stderr, "wetdem: finished %s\n", name(r).c_str());
    }
  }

  // The runs checkpoint and exit 130; an unfinished one is not a failure.
  void stopping(int, const std::vector<PoolRun>&) override { stopping_ = true; }

 private:
  std::string name(const PoolRun& r) const { return run_name(spec_, runs_[run_.at(r.id)]); }

  const AccuracySpec& spec_;
  const std::vector<AccuracyRun>& runs_;
  const std::vector<std::string>& ids_;
  std::vector<std::size_t> pending_;
  std::string out_;
  std::size_t next_ = 0;
  std::map<std::string, std::size_t> run_;
  int failed_ = 0;
  bool stopping_ = false;
};

std::string csv_quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

void write_outputs(const std::string& out, const AccuracySpec& spec, const AccuracyTable& table,
                   const std::vector<std::string>& run_lines) {
  const auto& rows = table.rows;
  // One row per variant: the means over its replicas, and per metric its mean, sd and n, the
  // error of the mean from the reference's, its standard error, the metric's noise floor (the
  // pooled within-variant sd, the same in every row) and the verdict.
  std::string csv = "knob,value,replicas,shear_wall_seconds,deposition_wall_seconds,particle_steps_per_second,"
                    "particle_steps";
  for (const auto& k : accuracy_metric_names())
    csv += fmt::format(",{0},{0}_sd,{0}_n,{0}_error,{0}_error_se,{0}_noise_sd,{0}_verdict,{0}_paired,"
                       "{0}_paired_se,{0}_paired_n,{0}_paired_verdict", k);
  csv += ",score,pareto\n";
  for (const auto& r : rows) {
    csv += fmt::format("{},{},{},{:.6g},{:.6g},{:.6g},{:.6g}", csv_quote(r.variant.knob), csv_quote(r.variant.label),
                       r.replicas.size(), r.wall_seconds, r.deposition_seconds, r.particle_steps_per_second,
                       r.particle_steps);
    for (const auto& k : accuracy_metric_names()) {
      const MetricError& m = r.metric.at(k);
      csv += fmt::format(",{:.9g},{:.6g},{},{:.9g},{:.6g},{:.6g},{},{:.9g},{:.6g},{},{}", m.stat.mean, m.stat.sd,
                         m.stat.n, m.error, m.se, table.noise.at(k).sd, csv_quote(verdict_name(m.verdict)),
                         m.paired, m.paired_se, m.paired_n, csv_quote(verdict_name(m.paired_verdict)));
    }
    csv += fmt::format(",{:.6g},{}\n", r.score, r.pareto ? 1 : 0);
  }
  write_file_atomic((fs::path(out) / "accuracy.csv").string(), csv);
  std::string runs = "knob,value,replica,seed,run_id,shear_wall_seconds,particle_steps";
  for (const auto& k : accuracy_metric_names()) runs += "," + k;
  runs += "\n";
  for (const auto& l : run_lines) runs += l;
  write_file_atomic((fs::path(out) / "accuracy_runs.csv").string(), runs);

  auto plot = [&](const std::string& file, const std::string& y_label, auto&& y_of, auto&& se_of) {
    plot::XYPlot p;
    p.title = fmt::format("Run time against error: {}\none knob at a time from the reference", spec.file);
    p.x_label = "cost of the shear [1e9 particle-steps] (wall time = cost / throughput)";
    p.y_label = y_label;
    std::vector<std::string> knobs;
    for (const auto& r : rows)
      if (r.variant.knob != "reference" && std::find(knobs.begin(), knobs.end(), r.variant.knob) == knobs.end())
        knobs.push_back(r.variant.knob);
    for (std::size_t q = 0; q < knobs.size(); ++q) {
      plot::Curve c;
      c.label = knobs[q];
      c.color = plot::series_color(q);
      std::vector<const AccuracyRow*> pts;
      for (const auto& r : rows)
        if (r.variant.knob == knobs[q]) pts.push_back(&r);
      std::sort(pts.begin(), pts.end(), [](auto* a, auto* b) { return a->particle_steps < b->particle_steps; });
      for (const auto* r : pts) c.x.push_back(1e-9 * r->particle_steps), c.y.push_back(y_of(*r));
      p.curves.push_back(c);
      c.label.clear();
      c.style = plot::Curve::Style::points;
      c.width_px = 3.5;
      p.curves.push_back(c);
      // Error bars: the value +- its standard error, where there is one.
      for (const auto* r : pts) {
        const double y = y_of(*r), se = se_of(*r);
        if (!std::isfinite(y) || !std::isfinite(se)) continue;
        plot::Curve bar;
        bar.color = c.color;
        bar.width_px = 1.2;
        bar.x = {1e-9 * r->particle_steps, 1e-9 * r->particle_steps};
        bar.y = {y - se, y + se};
        p.curves.push_back(bar);
      }
    }
    plot::Curve ref;
    ref.label = "reference";
    ref.style = plot::Curve::Style::points;
    ref.width_px = 5;
    ref.x = {1e-9 * rows.front().particle_steps};
    ref.y = {0.0};
    p.curves.push_back(ref);
    p.notes.push_back("labels: see accuracy.csv; Pareto front marked there");
    write_file_atomic((fs::path(out) / file).string(), plot::render(p));
  };
  const auto no_se = [](const AccuracyRow&) { return std::nan(""); };
  plot("accuracy.svg", "combined error [tolerances]", [](const AccuracyRow& r) { return r.score; }, no_se);
  plot(
      "accuracy_A.svg", "|error of stationary A/A0| (bars: +- its standard error)",
      [](const AccuracyRow& r) { return std::abs(r.metric.at("A_over_A0").error); },
      [](const AccuracyRow& r) { return r.metric.at("A_over_A0").se; });
}

void print_table(const AccuracyTable& table) {
  std::printf("%-16s %-28s %4s %9s %9s %9s %7s %s\n", "knob", "value", "runs", "wall_s", "psps", "Gpsteps", "score",
              "pareto");
  for (const auto& r : table.rows) {
    std::printf("%-16s %-28s %4zu %9.4g %9.3g %9.4g %7.3g %s\n", r.variant.knob.c_str(), r.variant.label.c_str(),
                r.replicas.size(), r.wall_seconds, r.particle_steps_per_second, 1e-9 * r.particle_steps, r.score,
                r.pareto ? "*" : "");
    for (const auto& k : accuracy_metric_names()) {
      const MetricError& m = r.metric.at(k);
      // Only what there is: no sd from one run, no SE without replicas, nothing for an absent metric.
      const std::string value = m.stat.n == 0 ? "-"
                                : m.stat.n == 1 ? fmt::format("{:.5g} (n 1)", m.stat.mean)
                                                : fmt::format("{:.5g} +- {:.2g} (n {})", m.stat.mean, m.stat.sd, m.stat.n);
      std::string error;
      if (m.verdict == NoiseVerdict::no_replicas) error = fmt::format("{:+.3g}", m.error);
      if (m.verdict == NoiseVerdict::within || m.verdict == NoiseVerdict::beyond)
        error = fmt::format("{:+.3g} +- {:.2g}", m.error, m.se);
      std::string paired;
      if (m.paired_verdict == NoiseVerdict::within || m.paired_verdict == NoiseVerdict::beyond)
        paired = fmt::format("paired {:+.3g} +- {:.2g} (n {}) {}", m.paired, m.paired_se, m.paired_n,
                             verdict_name(m.paired_verdict));
      std::printf("    %-15s %-30s %-22s %-12s %s\n", k.c_str(), value.c_str(), error.c_str(),
                  verdict_name(m.verdict).c_str(), paired.c_str());
    }
  }
  std::printf("noise floor (pooled within-variant sd, degrees of freedom):");
  for (const auto& k : accuracy_metric_names())
    std::printf(" %s %.3g (%d)", k.c_str(), table.noise.at(k).sd, table.noise.at(k).dof);
  std::printf("\nerror +- SE: the variant's mean minus the reference's; within noise: |error| <= 2 SE\n"
              "paired +- SE: the mean of replica k minus the reference's replica k; within noise: |mean| <= "
              "t(0.975, n - 1) SE\n");
}

}  // namespace

CLI::App* add_accuracy_command(CLI::App& bench, AccuracyOptions& o) {
  CLI::App* cmd = bench.add_subcommand(
      "accuracy", "Run time against error: a reference and one-knob variants (study/accuracy.hpp)");
  cmd->add_option("file", o.file, "Accuracy file (TOML): [accuracy], [reference], [[knob]]")->required();
  cmd->add_option("-o,--out", o.out, "Directory of the runs and the table (default: accuracy-<file stem>)");
  cmd->add_option("-j,--jobs", o.jobs, "Runs at once (default: the file's, or cores / threads)");
  cmd->add_option("--checkpoint-every", o.checkpoint_every, "Seconds of wall time between checkpoints")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--table-only", o.table_only, "Run nothing: the table of the runs finished so far");
  cmd->add_flag("--plan", o.plan, "Run and write nothing: list the runs (replicas, seeds, ids) and which are done");
  return cmd;
}

int accuracy_command(const AccuracyOptions& o) {
  AccuracySpec spec;
  std::vector<AccuracyRun> runs;
  std::vector<std::string> ids, texts;
  try {
    spec = load_accuracy(o.file);
    runs = accuracy_runs(spec);
    std::map<std::string, std::size_t> seen;  // run id -> index in runs
    for (const AccuracyRun& run : runs) {
      const AccuracyVariant& v = spec.variants[run.variant];
      Scene s;
      try {
        s = load_scene(spec.scene, run.sets);
      } catch (const InputError& e) {
        throw InputError(fmt::format("{} (knob '{}', value {}{})", e.what(), v.knob, v.label,
                                     spec.replicas > 1 ? fmt::format(", replica {}", run.replica) : ""));
      }
      ids.push_back(run_id(s));
      texts.push_back(s.text);
      const auto [it, fresh] = seen.emplace(ids.back(), ids.size() - 1);
      if (!fresh) {
        const AccuracyVariant& w = spec.variants[runs[it->second].variant];
        throw InputError(fmt::format("{}: knob '{}' value {} is the same run as '{}' {}", o.file, v.knob, v.label,
                                     w.knob, w.label));
      }
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  }
  const std::string out = o.out.empty() ? "accuracy-" + fs::path(o.file).stem().string() : o.out;
  const StudyDir sd(out);  // its runs/ part
  auto done = [&](std::size_t q) { return fs::exists(sd.run(ids[q]).run_file()); };
  if (o.plan) {
    std::size_t finished = 0;
    std::printf("%-16s %-28s %7s %6s %-16s %s\n", "knob", "value", "replica", "seed", "run_id", "state");
    for (std::size_t q = 0; q < runs.size(); ++q) {
      const AccuracyVariant& v = spec.variants[runs[q].variant];
      finished += done(q) ? 1 : 0;
      std::printf("%-16s %-28s %7d %6llu %-16s %s\n", v.knob.c_str(), v.label.c_str(), runs[q].replica,
                  static_cast<unsigned long long>(runs[q].seed), ids[q].c_str(), done(q) ? "done" : "to do");
    }
    std::printf("%zu runs (%zu variants x %d replicas), %zu done, in %s\n", runs.size(), spec.variants.size(),
                spec.replicas, finished, out.c_str());
    return kExitOk;
  }
  try {
    std::string listing = "knob,value,replica,seed,run_id,overrides\n";
    for (std::size_t q = 0; q < runs.size(); ++q) {
      const RunDir rd = sd.run(ids[q]);
      fs::create_directories(rd.path);
      if (!fs::exists(rd.scene())) write_file_atomic(rd.scene().string(), texts[q]);
      const AccuracyVariant& v = spec.variants[runs[q].variant];
      std::string sets;
      for (const auto& s : runs[q].sets) sets += (sets.empty() ? "" : " ") + s;
      listing += fmt::format("{},{},{},{},{},{}\n", csv_quote(v.knob), csv_quote(v.label), runs[q].replica,
                             runs[q].seed, ids[q], csv_quote(sets));
    }
    write_file_atomic((fs::path(out) / "variants.csv").string(), listing);

    int failed = 0;
    if (!o.table_only) {
      const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      const int jobs = o.jobs > 0 ? o.jobs : spec.jobs > 0 ? spec.jobs : std::max(1, cores / spec.threads);
      std::vector<std::size_t> pending;
      for (std::size_t q = 0; q < runs.size(); ++q)
        if (!done(q)) pending.push_back(q);
      std::fprintf(stderr, "wetdem: %zu runs, %zu to do, %d at a time, in %s\n", runs.size(), pending.size(), jobs,
                   out.c_str());
      const char* exe = "/proc/self/exe";
      char path[4096];
      const ssize_t len = readlink(exe, path, sizeof path - 1);
      PoolOptions pool;
      pool.exe = len > 0 ? std::string(path, static_cast<std::size_t>(len)) : std::string("wetdem");
      pool.dir = out;
      pool.jobs = jobs;
      pool.threads = spec.threads;
      pool.checkpoint_every = o.checkpoint_every;
      pool.poll_ms = 1000;
      VariantRuns pool_client(spec, runs, ids, pending, out);
      run_pool(pool, pool_client);
      failed = pool_client.failed();
      if (pool_client.stopped()) {
        std::fprintf(stderr, "wetdem: interrupted; the runs are checkpointed: run the same command to go on\n");
        return kExitInterrupted;
      }
    }
    std::vector<std::vector<AccuracyMetrics>> metrics(spec.variants.size());
    std::vector<std::string> run_lines;  // accuracy_runs.csv
    std::size_t finished = 0;
    for (std::size_t q = 0; q < runs.size(); ++q) {
      if (!done(q)) continue;
      AccuracyMetrics m = read_accuracy_metrics(sd.run(ids[q]).run_file().string());
      m.replica = runs[q].replica;
      metrics[runs[q].variant].push_back(m);
      const AccuracyVariant& v = spec.variants[runs[q].variant];
      std::string line = fmt::format("{},{},{},{},{},{:.6g},{:.6g}", csv_quote(v.knob), csv_quote(v.label),
                                     runs[q].replica, runs[q].seed, ids[q], m.wall_seconds, m.particle_steps);
      for (const auto& k : accuracy_metric_names()) line += fmt::format(",{:.9g}", m.value.at(k));
      run_lines.push_back(line + "\n");
      ++finished;
    }
    if (metrics.front().empty()) {
      std::fprintf(stderr, "wetdem: no replica of the reference has finished: no table\n");
      return kExitError;
    }
    const AccuracyTable table = accuracy_table(spec, spec.variants, metrics);
    print_table(table);
    write_outputs(out, spec, table, run_lines);
    std::printf("wrote %s/accuracy.csv, %s/accuracy_runs.csv, %s/accuracy.svg and %s/accuracy_A.svg (%zu of %zu runs)\n",
                out.c_str(), out.c_str(), out.c_str(), out.c_str(), finished, runs.size());
    return failed ? kExitError : kExitOk;
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: error: %s\n", e.what());
    return kExitError;
  }
}

}  // namespace wetdem::cli
