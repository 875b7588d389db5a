#include "study/scheduler.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <thread>

#include "common/exit_codes.hpp"
#include "common/host.hpp"
#include "db/catalogue.hpp"
#include "db/checkpoint.hpp"
#include "study/check.hpp"
#include "study/progress.hpp"
#include "study/results.hpp"
#include "study/worker.hpp"
#include "study/worker_status.hpp"
#include "wetdem/version.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

class Display {
 public:
  explicit Display(bool enabled) : enabled_(enabled), tty_(isatty(fileno(stderr)) != 0) {}
  void show(const std::string& line, bool force = false) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < (tty_ ? std::chrono::seconds(1) : std::chrono::seconds(10))) return;
    last_ = now;
    if (tty_) {
      std::fprintf(stderr, "\r%-*s", static_cast<int>(width_), line.c_str());
      width_ = std::max(width_, line.size());
      drawn_ = true;
    } else {
      std::fprintf(stderr, "%s\n", line.c_str());
    }
    std::fflush(stderr);
  }
  void message(const std::string& line) {
    if (!enabled_) return;
    clear();
    std::fprintf(stderr, "%s\n", line.c_str());
    std::fflush(stderr);
  }
  void clear() {
    if (drawn_) std::fprintf(stderr, "\r%-*s\r", static_cast<int>(width_), "");
    drawn_ = false;
  }

 private:
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point last_{};
  std::size_t width_ = 0;
  bool drawn_ = false;
};

// The local manager: the pool's client that takes the study's runs from the catalogue and
// records every attempt there.
class Campaign : public PoolClient {
 public:
  Campaign(const CampaignOptions& o, const StudySpec& spec, const std::vector<RunPlan>& plans, std::string dir,
           int jobs, int threads)
      : spec_(spec),
        plans_(plans),
        dir_(std::move(dir)),
        sd_(dir_),
        jobs_(jobs),
        threads_(threads),
        host_(host_name()),
        display_(!o.quiet),
        cat_(Catalogue::open(sd_.catalogue().string())),
        t_start_(std::chrono::steady_clock::now()) {
    for (const RunPlan& p : plans_) in_plan_.insert(p.id), plan_of_[p.id] = &p;
  }

  Display& display() { return display_; }
  Catalogue& catalogue() { return cat_; }
  const std::set<std::string>& in_plan() const { return in_plan_; }
  std::size_t elsewhere() const { return skipped_.size(); }
  const std::string& storage_fault() const { return storage_fault_; }

  // A run another manager held when we looked may become ours later (that manager died): the
  // queue is re-read from the catalogue whenever a slot is free.
  std::optional<PoolStart> next() override {
    for (const CatalogueRun& r : queue()) {
      if (!in_plan_.count(r.id)) continue;  // a point since removed from the study file: kept, not run
      if (r.status == "done" || r.status == "failed") continue;
      if (active_.count(r.id)) continue;
      const int fd = try_lock_run(dir_, r.id);
      if (fd < 0) {
        skipped_[r.id] = true;
        continue;
      }
      const RunDir rd = sd_.run(r.id);
      // Locked: re-read, since another manager may have finished it since we listed it, and a
      // batch worker's outcome folded in (it may have finished it without a manager).
      if (fs::exists(rd.worker_status())) fold_worker_status(cat_, dir_, r.id, TaskRunning{}, true);
      const auto now = cat_.run(r.id);
      if (!now || now->status == "done" || now->status == "failed") {
        ::close(fd);
        continue;
      }
      // Its worker renamed a complete run file into place, but its manager was killed before
      // recording it: recorded now, not run again.
      const fs::path h5 = rd.run_file();
      if (fs::exists(h5)) {
        const std::string problem = run_file_problem(h5.string(), *now);
        if (problem.empty()) {
          const auto res = read_run_results(h5.string());
          if (record(fmt::format("run {} as done", r.id), [&] {
                cat_.adopt_run_file(r.id, res, "its run file was complete when its manager was killed: "
                                               "recorded, not run again");
              }))
            display_.message(fmt::format("wetdem study: run {} was complete (run.h5): recorded as done", r.id));
          ::close(fd);
          if (!storage_fault_.empty()) return std::nullopt;
          continue;
        }
        display_.message(fmt::format("wetdem study: run {}: {}: running it again", r.id, problem));
      }
      if (now->status == "running" &&  // its manager is gone: killed without a chance to record it
          !record(fmt::format("run {} as interrupted", r.id), [&] {
            cat_.mark_stale(r.id, "the process running it disappeared (killed); resumed from its checkpoint");
          })) {
        ::close(fd);
        return std::nullopt;
      }
      skipped_.erase(r.id);
      starting_ = *cat_.run(r.id);
      has_ckpt_ = fs::exists(rd.checkpoint()) || fs::exists(previous_checkpoint(rd.checkpoint().string()));
      return PoolStart{r.id, fd, fmt::format("=== attempt {} on {} ===\n", starting_.attempts + 1, host_)};
    }
    return std::nullopt;
  }

  bool started(PoolRun& w) override {
    const CatalogueRun& r = starting_;
    Active a;
    a.wall_before = r.wall_seconds;
    a.plan = plan_of_.count(r.id) ? plan_of_[r.id] : nullptr;
    a.last_update = w.started;
    if (!record(fmt::format("the start of run {}", r.id), [&] {
          a.attempt = cat_.begin_attempt(r.id, host_, w.pid, threads_, has_ckpt_ ? r.checkpoint_time : -1.0,
                                         kVersion, kGitCommit);
        }))
      return false;  // unrecorded, it must not run: it has computed nothing yet
    if (has_ckpt_)
      display_.message(fmt::format("wetdem study: {} resumes from its checkpoint ({} t = {:.4g} s)", r.id,
                                   r.checkpoint_phase, r.checkpoint_time));
    active_[r.id] = a;
    return true;
  }

  void line(PoolRun& w, const StatusLine& line) override {
    Active& a = active_.at(w.id);
    if (line.kind == "status") {
      a.progressed = true;
      // The throughput: simulated time per wall time in this phase, in particle-steps.
      const auto now = std::chrono::steady_clock::now();
      if (w.phase != a.rate_phase) {
        a.rate_phase = w.phase;
        a.rate_t0 = w.t;
        a.rate_wall0 = now;
      } else if (a.plan && a.plan->scene.dt > 0) {
        const double wall = std::chrono::duration<double>(now - a.rate_wall0).count();
        const double dt = w.phase == "deposition" && a.plan->scene.cell ? a.plan->scene.cell->deposition_dt
                                                                        : a.plan->scene.dt;
        if (wall > 0 && w.t > a.rate_t0)
          a.rate = static_cast<double>(a.plan->mobile_particles) * (w.t - a.rate_t0) / dt / wall;
      }
    } else if (line.kind == "checkpoint") {
      record("a checkpoint", [&] { cat_.note_checkpoint(w.id, line.text("phase"), line.number("t")); });
    } else if (line.kind == "recovery") {
      // Its newest checkpoint did not verify: which one it fell back to, or a restart.
      record("a recovery", [&] { cat_.note_attempt(w.id, a.attempt, line.number("resumed_from"), w.recovery); });
      display_.message(fmt::format("wetdem study: run {}: {}", w.id, w.recovery));
    } else if (line.kind == "resumed") {
      record("a resumption", [&] { cat_.note_attempt(w.id, a.attempt, line.number("t"), w.recovery); });
    }
  }

  void lines_read(PoolRun& w) override {
    Active& a = active_.at(w.id);
    const auto now = std::chrono::steady_clock::now();
    if (a.progressed && now - a.last_update > std::chrono::seconds(5)) {
      record("progress", [&] { cat_.update_progress(w.id, w.phase, w.t, w.fraction, a.rate > 0 ? a.rate : -1); });
      a.last_update = now;
    }
    a.progressed = false;
  }

  void finished(PoolRun& w, const WorkerExit& x) override {
    const Active a = active_.at(w.id);
    active_.erase(w.id);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w.started).count();
    std::string outcome = x.outcome, message = x.message;
    if (outcome == "done") {
      const std::string why = record_finished_run(cat_, w.id, sd_.run(w.id).run_file().string(), w.t);
      if (!why.empty()) outcome = "failed", message = why;
    } else if (x.storage) {
      fault(fmt::format("run {} stopped: {}", w.id, message));
    }
    message = with_note(message, w.recovery);
    // Recorded before the lock is released: whoever takes the lock next sees the outcome.
    record(fmt::format("the end of run {}", w.id), [&] { cat_.end_attempt(w.id, a.attempt, outcome, message, wall); });
    if (outcome == "failed") {
      display_.message(fmt::format("wetdem study: run {} failed: {}", w.id, message));
    } else if (outcome == "done") {
      display_.message(fmt::format("wetdem study: run {} done in {:.1f} s", w.id, wall));
    }
  }

  // A run that could not write its files for want of space (or an I/O error), or a catalogue
  // that could not be written: no new run is started, the running ones are stopped after their
  // checkpoints, and the campaign exits with kExitStorage. Running it again resumes.
  bool halt() const override { return !storage_fault_.empty(); }

  void stopping(int signal, const std::vector<PoolRun>&) override {
    // Ctrl-C reaches the workers too (same process group); SIGTERM to the manager alone is
    // passed on by the pool. Each worker writes its checkpoint and exits with 130.
    if (signal)
      display_.message(fmt::format("wetdem study: signal {}: stopping the runs after their checkpoints", signal));
  }

  // The campaign line: done / running / waiting, each running run's phase, progress and wall
  // time, and what is left (study/progress.hpp) at this manager's --jobs.
  void tick(const std::vector<PoolRun>& workers) override {
    int done = 0, failed = 0, pending = 0;
    std::vector<RunCost> costs;
    const auto now = std::chrono::steady_clock::now();
    for (const CatalogueRun& r : queue()) {
      if (!in_plan_.count(r.id)) continue;
      if (r.status == "done") ++done;
      else if (r.status == "failed") ++failed;
      else if (r.status != "running") ++pending;
      const auto w = std::find_if(workers.begin(), workers.end(), [&](const PoolRun& x) { return x.id == r.id; });
      if (r.status == "done" && !done_results_.count(r.id)) done_results_[r.id] = cat_.results(r.id);
      // "running" without a worker here: another manager's (it holds the lock), else stale.
      const std::string st = w != workers.end() || (r.status == "running" && run_is_locked(dir_, r.id)) ? "running"
                             : r.status == "running"                                                  ? "interrupted"
                                                                                                      : r.status;
      RunCost c = run_cost(r, r.status == "done" ? done_results_[r.id] : std::map<std::string, double>{}, st);
      if (w != workers.end()) {
        c.threads = threads_;
        c.throughput = active_.at(w->id).rate;
        if (w->phase == "deposition" || w->phase == "shear") c.phase = w->phase, c.t = w->t;
      }
      costs.push_back(c);
    }
    std::string line = fmt::format("wetdem study {}: {}/{} done, {} failed, {} waiting, {} running", spec_.name,
                                   done, plans_.size(), failed, pending, workers.size());
    for (const PoolRun& w : workers)
      line += fmt::format("  [{} {} {:.0f}% {}]", w.id.substr(0, 8), w.phase, 100 * w.fraction,
                          duration_text(active_.at(w.id).wall_before +
                                        std::chrono::duration<double>(now - w.started).count()));
    line += fmt::format("  {}", duration_text(std::chrono::duration<double>(now - t_start_).count()));
    const CampaignEstimate est = estimate_campaign(costs, jobs_, threads_, kPlanParticleStepsPerCoreSecond);
    if (est.runs_left > 0)
      line += fmt::format("; ~{:.3g} core-h left, ends in {} (about {})", est.remaining_core_hours,
                          duration_text(est.remaining_seconds), utc_minutes(now_seconds() + est.remaining_seconds));
    display_.show(line);
  }

 private:
  // What the manager knows of a run it is running, besides the pool's PoolRun.
  struct Active {
    std::int64_t attempt = 0;
    std::chrono::steady_clock::time_point last_update;
    bool progressed = false;  // a status line in this batch
    double wall_before = 0;   // wall seconds of its earlier attempts
    // Its throughput (particle-steps per second) within the current phase of this attempt, from
    // the status lines: measured from the first line of the phase (rate_t0 at rate_wall0).
    const RunPlan* plan = nullptr;
    std::string rate_phase;
    double rate_t0 = 0, rate = 0;
    std::chrono::steady_clock::time_point rate_wall0;
  };

  // Longest first (by the plan's cost estimate, ties in point order): the campaign does not end
  // on one long run with the other cores idle. The order changes no run's result.
  // With study.order = "plan", in the study's enumeration (point) order instead.
  std::vector<CatalogueRun> queue() {
    std::vector<CatalogueRun> runs = cat_.runs(spec_.name);
    if (spec_.order == RunOrder::longest_first)
      std::stable_sort(runs.begin(), runs.end(), [](const CatalogueRun& a, const CatalogueRun& b) {
        return a.estimated_particle_steps > b.estimated_particle_steps;
      });
    return runs;
  }

  void fault(const std::string& what) {
    const bool catalogue = what.rfind("cannot record", 0) == 0;
    if (!storage_fault_.empty() && (!catalogue || catalogue_failed_)) return;
    catalogue_failed_ = catalogue_failed_ || catalogue;
    storage_fault_ += (storage_fault_.empty() ? "" : "; then ") + what;
    display_.message(fmt::format("wetdem study: {}; stopping the campaign (the runs keep their last good "
                                 "checkpoints)",
                                 what));
  }

  // A catalogue write that may fail on a full disk: the transaction is rolled back, the campaign
  // stops, and the state it would have recorded is found again by the next manager.
  template <class Write>
  bool record(const std::string& what, const Write& write) {
    try {
      write();
      return true;
    } catch (const std::exception& e) {
      fault(fmt::format("cannot record {} in the catalogue: {}", what, e.what()));
      return false;
    }
  }

  const StudySpec& spec_;
  const std::vector<RunPlan>& plans_;
  std::string dir_;
  StudyDir sd_;
  int jobs_, threads_;
  std::string host_;
  Display display_;
  Catalogue cat_;
  std::chrono::steady_clock::time_point t_start_;
  std::set<std::string> in_plan_;
  std::map<std::string, const RunPlan*> plan_of_;
  std::map<std::string, std::map<std::string, double>> done_results_;  // for the estimate
  std::map<std::string, Active> active_;
  std::map<std::string, bool> skipped_;  // runs held by another manager (not waited for)
  // The first storage fault, then the catalogue writes that failed after it.
  std::string storage_fault_;
  bool catalogue_failed_ = false;
  CatalogueRun starting_;  // the run next() handed out
  bool has_ckpt_ = false;
};

}  // namespace

int run_campaign(const CampaignOptions& o) {
  const StudySpec spec = load_study(o.study_file, o.sets);
  const std::vector<RunPlan> plans = enumerate_runs(spec);
  // Refused (InputError) before anything is written when the runs would record nothing; what
  // they lack is said even with --quiet.
  for (const std::string& w : check_recorded_outputs(spec, plans))
    std::fprintf(stderr, "wetdem: warning: %s\n", w.c_str());
  const std::string dir = o.dir.empty() ? default_study_dir(spec) : o.dir;
  const int added = register_study(spec, plans, dir);
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const int threads = std::max(1, o.threads_per_job);
  const int jobs = o.jobs > 0 ? o.jobs : std::max(1, cores / threads);
  Campaign campaign(o, spec, plans, dir, jobs, threads);
  Display& display = campaign.display();
  Catalogue& cat = campaign.catalogue();
  if (o.retry_failed) {
    const int n = cat.reset_failed(spec.name);
    if (n > 0) display.message(fmt::format("wetdem study: retrying {} failed run(s)", n));
  }
  display.message(fmt::format("wetdem study {}: {} runs ({} new) in {}; {} at once, {} thread(s) each",
                              spec.name, plans.size(), added, dir, jobs, threads));

  PoolOptions pool;
  pool.exe = o.wetdem_exe.empty() ? fs::read_symlink("/proc/self/exe").string() : o.wetdem_exe;
  pool.dir = dir;
  pool.jobs = jobs;
  pool.threads = threads;
  pool.checkpoint_every = o.checkpoint_every;
  const int stopped_by = run_pool(pool, campaign);
  display.clear();

  int done = 0, failed = 0, other = 0;
  for (const CatalogueRun& r : cat.runs(spec.name)) {
    if (!campaign.in_plan().count(r.id)) continue;
    if (r.status == "done") ++done;
    else if (r.status == "failed") ++failed;
    else ++other;
  }
  const std::size_t elsewhere = campaign.elsewhere();
  display.message(fmt::format("wetdem study {}: {} of {} runs done, {} failed, {} not done{}", spec.name, done,
                              plans.size(), failed, other,
                              elsewhere ? fmt::format(" ({} being run by another process)", elsewhere) : ""));
  if (!campaign.storage_fault().empty()) {
    // Said even with --quiet: it is why the campaign stopped.
    std::fprintf(stderr,
                 "wetdem study %s: stopped by a storage fault: %s. Free space (or mend the disk) and run "
                 "the same command again: it resumes from the last good checkpoints\n",
                 spec.name.c_str(), campaign.storage_fault().c_str());
    return kExitStorage;
  }
  if (stopped_by) return kExitInterrupted;
  return failed > 0 ? kExitError : kExitOk;
}

}  // namespace wetdem
