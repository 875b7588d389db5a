// `wetdem bench accuracy FILE`: run time against error (study/accuracy.hpp). The reference and
// each variant run as `wetdem run` workers through the worker pool (study/worker.hpp:
// checkpointed, resumed after an interruption, each run once: a finished run's run.h5 is kept),
// `jobs` at a time; then the table (stdout and
// OUT/accuracy.csv) and the plots (OUT/accuracy.svg: the combined error in units of the
// tolerances; OUT/accuracy_A.svg: the error of the stationary A/A0), both against the shear's
// wall time, one curve per knob.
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

// The variants' runs, `jobs` at a time, through the worker pool (study/worker.hpp).
class VariantRuns : public PoolClient {
 public:
  VariantRuns(const AccuracySpec& spec, const std::vector<std::string>& ids, std::vector<std::size_t> pending,
              std::string out)
      : spec_(spec), ids_(ids), pending_(std::move(pending)), out_(std::move(out)) {}
  int failed() const { return failed_; }
  bool stopped() const { return stopping_; }

  std::optional<PoolStart> next() override {
    while (next_ < pending_.size()) {
      const std::size_t v = pending_[next_++];
      const int lock = try_lock_run(out_, ids_[v]);
      if (lock < 0) {
        std::fprintf(stderr, "wetdem: %s (%s %s) is being run by another process; skipped\n", ids_[v].c_str(),
                     spec_.variants[v].knob.c_str(), spec_.variants[v].label.c_str());
        continue;
      }
      variant_[ids_[v]] = v;
      return PoolStart{ids_[v], lock,
                       fmt::format("--- wetdem bench accuracy: {} = {} ---\n", spec_.variants[v].knob,
                                   spec_.variants[v].label)};
    }
    return std::nullopt;
  }

  bool started(PoolRun& r) override {
    const auto& var = spec_.variants[variant_.at(r.id)];
    std::fprintf(stderr, "wetdem: started %s = %s (%s)\n", var.knob.c_str(), var.label.c_str(), r.id.c_str());
    return true;
  }

  void finished(PoolRun& r, const WorkerExit& x) override {
    const auto& var = spec_.variants[variant_.at(r.id)];
    const bool ok = x.exit == kExitOk;
    if (!ok && !stopping_) {
      ++failed_;
      std::fprintf(stderr, "wetdem: %s = %s failed: %s\n", var.knob.c_str(), var.label.c_str(),
                   last_log_line(StudyDir(out_).run(r.id).log().string()).c_str());
    } else if (ok) {
      std::fprintf(stderr, "wetdem: finished %s = %s\n", var.knob.c_str(), var.label.c_str());
    }
  }

  // The runs checkpoint and exit 130; an unfinished one is not a failure.
  void stopping(int, const std::vector<PoolRun>&) override { stopping_ = true; }

 private:
  const AccuracySpec& spec_;
  const std::vector<std::string>& ids_;
  std::vector<std::size_t> pending_;
  std::string out_;
  std::size_t next_ = 0;
  std::map<std::string, std::size_t> variant_;
  int failed_ = 0;
  bool stopping_ = false;
};

std::string csv_quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

void write_outputs(const std::string& out, const AccuracySpec& spec, const std::vector<AccuracyRow>& rows) {
  std::string csv = "knob,value,shear_wall_seconds,deposition_wall_seconds,particle_steps_per_second";
  // (particle_steps, the load-independent cost, is the last column: older readers keep theirs)
  for (const auto& k : accuracy_metric_names()) csv += fmt::format(",{0},{0}_error", k);
  csv += ",score,pareto,particle_steps\n";
  for (const auto& r : rows) {
    csv += fmt::format("{},{},{:.6g},{:.6g},{:.6g}", csv_quote(r.variant.knob), csv_quote(r.variant.label),
                       r.metrics.wall_seconds, r.metrics.deposition_seconds, r.metrics.particle_steps_per_second);
    for (const auto& k : accuracy_metric_names())
      csv += fmt::format(",{:.9g},{:.9g}", r.metrics.value.at(k), r.error.at(k));
    csv += fmt::format(",{:.6g},{},{:.6g}\n", r.score, r.pareto ? 1 : 0, r.metrics.particle_steps);
  }
  write_file_atomic((fs::path(out) / "accuracy.csv").string(), csv);

  auto plot = [&](const std::string& file, const std::string& y_label, auto&& y_of) {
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
      std::sort(pts.begin(), pts.end(),
                [](auto* a, auto* b) { return a->metrics.particle_steps < b->metrics.particle_steps; });
      for (const auto* r : pts) c.x.push_back(1e-9 * r->metrics.particle_steps), c.y.push_back(y_of(*r));
      p.curves.push_back(c);
      c.label.clear();
      c.style = plot::Curve::Style::points;
      c.width_px = 3.5;
      p.curves.push_back(c);
    }
    plot::Curve ref;
    ref.label = "reference";
    ref.style = plot::Curve::Style::points;
    ref.width_px = 5;
    ref.x = {1e-9 * rows.front().metrics.particle_steps};
    ref.y = {0.0};
    p.curves.push_back(ref);
    p.notes.push_back("labels: see accuracy.csv; Pareto front marked there");
    write_file_atomic((fs::path(out) / file).string(), plot::render(p));
  };
  plot(
      "accuracy.svg", "combined error [tolerances]", [](const AccuracyRow& r) { return r.score; });
  plot(
      "accuracy_A.svg", "|error of stationary A/A0|",
      [](const AccuracyRow& r) { return std::abs(r.error.at("A_over_A0")); });
}

void print_table(const std::vector<AccuracyRow>& rows) {
  std::printf("%-16s %-24s %9s %9s %9s %9s %9s %8s %8s %8s %8s %8s %8s %7s %s\n", "knob", "value", "wall_s",
              "psps", "Gpsteps", "A/A0", "dA/A0", "phi_band", "dphi", "yc/dp", "dyc", "W/dp", "dW", "score", "pareto");
  for (const auto& r : rows) {
    const auto& v = r.metrics.value;
    const auto& e = r.error;
    std::printf("%-16s %-24s %9.4g %9.3g %9.4g %9.5f %9.2e %8.4f %8.1e %8.3f %8.2f %8.3f %8.2f %7.3g %s\n",
                r.variant.knob.c_str(), r.variant.label.c_str(), r.metrics.wall_seconds,
                r.metrics.particle_steps_per_second, 1e-9 * r.metrics.particle_steps, v.at("A_over_A0"), e.at("A_over_A0"), v.at("band_phi"),
                e.at("band_phi"), v.at("band_centre_dp"), e.at("band_centre_dp"), v.at("band_width_dp"),
                e.at("band_width_dp"), r.score, r.pareto ? "*" : "");
  }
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
  return cmd;
}

int accuracy_command(const AccuracyOptions& o) {
  AccuracySpec spec;
  std::vector<std::string> ids;
  try {
    spec = load_accuracy(o.file);
    for (const auto& v : spec.variants) {
      Scene s;
      try {
        s = load_scene(spec.scene, v.sets);
      } catch (const InputError& e) {
        throw InputError(fmt::format("{} (knob '{}', value {})", e.what(), v.knob, v.label));
      }
      ids.push_back(run_id(s));
      for (std::size_t q = 0; q + 1 < ids.size(); ++q)
        if (ids[q] == ids.back())
          throw InputError(fmt::format("{}: knob '{}' value {} is the same run as '{}' {}", o.file, v.knob, v.label,
                                       spec.variants[q].knob, spec.variants[q].label));
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  }
  const std::string out = o.out.empty() ? "accuracy-" + fs::path(o.file).stem().string() : o.out;
  const StudyDir sd(out);  // its runs/ part
  try {
    std::string listing = "knob,value,run_id,overrides\n";
    for (std::size_t v = 0; v < spec.variants.size(); ++v) {
      const RunDir rd = sd.run(ids[v]);
      fs::create_directories(rd.path);
      if (!fs::exists(rd.scene()))
        write_file_atomic(rd.scene().string(), load_scene(spec.scene, spec.variants[v].sets).text);
      std::string sets;
      for (const auto& s : spec.variants[v].sets) sets += (sets.empty() ? "" : " ") + s;
      listing += fmt::format("{},{},{},{}\n", csv_quote(spec.variants[v].knob), csv_quote(spec.variants[v].label),
                             ids[v], csv_quote(sets));
    }
    write_file_atomic((fs::path(out) / "variants.csv").string(), listing);

    auto done = [&](std::size_t v) { return fs::exists(sd.run(ids[v]).run_file()); };
    int failed = 0;
    if (!o.table_only) {
      const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      const int jobs = o.jobs > 0 ? o.jobs : spec.jobs > 0 ? spec.jobs : std::max(1, cores / spec.threads);
      std::vector<std::size_t> pending;
      for (std::size_t v = 0; v < spec.variants.size(); ++v)
        if (!done(v)) pending.push_back(v);
      std::fprintf(stderr, "wetdem: %zu runs, %zu to do, %d at a time, in %s\n", spec.variants.size(),
                   pending.size(), jobs, out.c_str());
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
      VariantRuns runs(spec, ids, pending, out);
      run_pool(pool, runs);
      failed = runs.failed();
      if (runs.stopped()) {
        std::fprintf(stderr, "wetdem: interrupted; the runs are checkpointed: run the same command to go on\n");
        return kExitInterrupted;
      }
    }
    std::vector<AccuracyVariant> have;
    std::vector<AccuracyMetrics> metrics;
    if (!done(0)) {
      std::fprintf(stderr, "wetdem: the reference has not finished: no table\n");
      return kExitError;
    }
    for (std::size_t v = 0; v < spec.variants.size(); ++v)
      if (done(v)) {
        have.push_back(spec.variants[v]);
        metrics.push_back(read_accuracy_metrics(sd.run(ids[v]).run_file().string()));
      }
    const std::vector<AccuracyRow> rows = accuracy_table(spec, have, metrics);
    print_table(rows);
    write_outputs(out, spec, rows);
    std::printf("wrote %s/accuracy.csv, %s/accuracy.svg and %s/accuracy_A.svg (%zu of %zu runs)\n", out.c_str(),
                out.c_str(), out.c_str(), have.size(), spec.variants.size());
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
