// `wetdem run SCENE --out DIR`: reads and checks the scene, makes its system and hands both to the
// run layer (run/driver.hpp), which runs it and writes DIR/run.h5; this file is the arguments, the
// exit codes and what is printed (the progress line, the summary, the --status-lines protocol).
// Nothing is created before the scene has been accepted, and DIR/run.h5 appears only complete
// (db/run_file.hpp writes DIR/run.h5.tmp and renames it at the end).
#include <fmt/format.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "db/run_file.hpp"
#include "engine/cell.hpp"
#include "engine/scene.hpp"
#include "engine/system.hpp"
#include "run/driver.hpp"
#include "study/canonical.hpp"

namespace fs = std::filesystem;

namespace wetdem::cli {
namespace {

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int sig) { g_signal = sig; }

// SIGINT and SIGTERM (Ctrl-C, a batch system's time limit) stop the run between two steps so
// that the temporary run file is removed instead of left behind.
class SignalGuard {
 public:
  SignalGuard() {
    g_signal = 0;
    old_int_ = std::signal(SIGINT, on_signal);
    old_term_ = std::signal(SIGTERM, on_signal);
  }
  ~SignalGuard() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }
  SignalGuard(const SignalGuard&) = delete;
  SignalGuard& operator=(const SignalGuard&) = delete;

 private:
  void (*old_int_)(int) = SIG_DFL;
  void (*old_term_)(int) = SIG_DFL;
};

// The progress line on stderr: rewritten in place on a terminal (at most once a second), a new
// line every 10 s otherwise (logs of long batch runs).
class Progress {
 public:
  Progress(bool enabled, std::string phase, long n_steps, double duration,
           std::size_t n_particles)
      : enabled_(enabled && n_steps > 0),
        phase_(std::move(phase)),
        tty_(isatty(fileno(stderr)) != 0),
        n_steps_(n_steps),
        duration_(duration),
        n_particles_(n_particles),
        start_(Clock::now()),
        last_(start_) {}
  ~Progress() { finish(); }
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  using Clock = std::chrono::steady_clock;

  void update(long step, double t) {
    if (!enabled_) return;
    const auto now = Clock::now();
    if (now - last_ < (tty_ ? std::chrono::seconds(1) : std::chrono::seconds(10))) return;
    last_ = now;
    const double wall = std::chrono::duration<double>(now - start_).count();
    const double psps = wall > 0 ? static_cast<double>(n_particles_) * step / wall : 0.0;
    const double eta = step > 0 ? wall * static_cast<double>(n_steps_ - step) / step : 0.0;
    const std::string line = fmt::format(
        "wetdem: {}{:5.1f}%  t = {:.4g} of {:.4g} s  {:.3g} particle-steps/s  eta {:.0f} s{}",
        phase_, 100.0 * static_cast<double>(step) / static_cast<double>(n_steps_), t, duration_,
        psps, eta, extra_);
    if (tty_) {
      std::fprintf(stderr, "\r%-*s", static_cast<int>(width_), line.c_str());
      width_ = std::max(width_, line.size());
      drawn_ = true;
    } else {
      std::fprintf(stderr, "%s\n", line.c_str());
    }
    std::fflush(stderr);
  }

  void set_extra(std::string extra) { extra_ = std::move(extra); }

  // Ends an in-place line so that what follows starts on a fresh one.
  void finish() {
    if (drawn_) std::fprintf(stderr, "\r%-*s\r", static_cast<int>(width_), "");
    drawn_ = false;
  }

 private:
  bool enabled_;
  std::string phase_, extra_;
  bool tty_;
  long n_steps_;
  double duration_;
  std::size_t n_particles_;
  Clock::time_point start_, last_;
  std::size_t width_ = 0;
  bool drawn_ = false;
};

// What the driver reports, printed: notes and the progress line on stderr (not with --quiet),
// and with --status-lines the study manager's protocol on stdout ('status', 'checkpoint',
// 'resumed', 'recovery' lines; wetdem study reads them).
class CliEvents : public RunEvents {
 public:
  CliEvents(const RunOptions& o, const Scene& scene, std::string ckpt_id)
      : o_(o), scene_(scene), id_(std::move(ckpt_id)) {}

  void not_resumed(const std::string& line) override { std::fprintf(stderr, "wetdem: %s\n", line.c_str()); }
  void recovered(const std::string& message, double resumed_from) override {
    std::fprintf(stderr, "wetdem: run %s: %s\n", id_.c_str(), message.c_str());
    if (o_.status_lines) {
      std::printf("recovery resumed_from=%.17g message=recovery: %s\n", resumed_from, message.c_str());
      std::fflush(stdout);
    }
  }
  void resumed(const std::string& checkpoint, RunPhase phase, double t, int attempt) override {
    if (!o_.quiet)
      std::fprintf(stderr, "wetdem: resuming from %s: %s at t = %.6g s (attempt %d)\n", checkpoint.c_str(),
                   phase_name(phase), t, attempt);
    if (o_.status_lines) {
      std::printf("resumed phase=%s t=%.17g\n", phase_name(phase), t);
      std::fflush(stdout);
    }
  }
  void checkpoint_written(RunPhase phase, double t) override {
    if (o_.status_lines) {
      std::printf("checkpoint phase=%s t=%.17g\n", phase_name(phase), t);
      std::fflush(stdout);
    }
  }
  void status(RunPhase phase, double t, double fraction) override {
    if (!o_.status_lines) return;
    const auto now = Clock::now();
    if (now - last_status_ < std::chrono::seconds(2)) return;
    last_status_ = now;
    std::printf("status phase=%s t=%.6g fraction=%.6f\n", phase_name(phase), t, fraction);
    std::fflush(stdout);
  }
  void phase_started(RunPhase phase, long steps, double duration, std::size_t particles) override {
    const char* label = phase == RunPhase::deposition ? "deposition " : scene_.cell ? "shear " : "";
    progress_.emplace(!o_.quiet, label, steps, duration, particles);
  }
  void deposition_check(const System& s, const DepositionCheck& q) override {
    if (!progress_) return;
    const CellSpec& c = *scene_.cell;
    progress_->set_extra(fmt::format("  v_rms {:.2g} (until {:.2g}) sqrt(g d_p), drift {} (until {:.2g}) d_p/s",
                                     q.rms_speed, c.until_rms_speed,
                                     std::isfinite(q.height_drift) ? fmt::format("{:.2g}", q.height_drift) : "-",
                                     c.until_height_drift));
    progress_->update(s.step_count(), s.time());
  }
  void shear_step(long k, double t) override {
    if (progress_) progress_->update(k, t);
  }
  void phase_ended(RunPhase) override { finish(); }
  void deposited(const DepositionResult& dep, double wall) override {
    if (!o_.quiet)
      std::fprintf(stderr,
                   "wetdem: deposition %s after %.4g s (%ld steps, %.3g s wall): v_rms %.3g "
                   "sqrt(g d_p), height drift %.3g d_p/s\n",
                   dep.settled ? "settled" : "NOT settled (stopped at max_duration)", dep.duration,
                   dep.steps, wall, dep.last.rms_speed, dep.last.height_drift);
  }
  void stopped_stationary(double t, const std::string& reason) override {
    if (!o_.quiet)
      std::fprintf(stderr, "wetdem: stopped at t = %.4g s of %.4g: %s\n", t, scene_.duration, reason.c_str());
  }

  // Ends the progress line (before a message that follows it).
  void finish() {
    if (progress_) progress_->finish();
    progress_.reset();
  }

 private:
  using Clock = std::chrono::steady_clock;
  const RunOptions& o_;
  const Scene& scene_;
  std::string id_;
  std::optional<Progress> progress_;
  Clock::time_point last_status_ = Clock::now();
};

}  // namespace

CLI::App* add_run_command(CLI::App& app, RunOptions& o) {
  CLI::App* run = app.add_subcommand("run", "Run one scene and write DIR/run.h5");
  run->footer(
      "The scene is checked completely before anything runs: on bad input (an unknown key, a "
      "value out of range, a time step above the limit t_c,min/10, a bad --set) wetdem prints one "
      "line 'file:line:column: key: what was expected' and exits with 2 without creating DIR.\n"
      "Exit codes: 0 done, 1 runtime error (no run.h5 written), 2 bad input, 130 interrupted (a checkpoint is written first unless --checkpoint-every 0), 75 storage fault (no space left, I/O error: nothing replaced, the last good checkpoint kept; --resume continues).");
  run->add_option("scene", o.scene,
                  "Scene file (TOML): simulation, materials, particles, walls, traces")
      ->required()
      ->type_name("SCENE.toml");
  run->add_option("--out,-o", o.out,
                  "Output directory, created if needed; the run is written to DIR/run.h5 "
                  "(an existing run.h5 there is replaced once the new run has finished)")
      ->required()
      ->type_name("DIR");
  run->add_option("--threads,-t", o.threads,
                  "OpenMP threads of the force loop (results are deterministic for a fixed "
                  "thread count)")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096))
      ->type_name("N");
  run->add_option(
         "--set,-s", o.sets,
         "Override one value of the scene file before it is checked, as PATH=VALUE "
         "with VALUE in TOML syntax (a bare word is a string). PATH is table.key for "
         "[simulation] and [domain] (simulation.duration=0.5), material.NAME.key for "
         "the [[material]] named NAME (material.beads.surface_tension=0.02), "
         "particle.ID.key for the [[particle]] with that id (particle.7.velocity=[0,0,-1]), "
         "wall.INDEX.key and pair.INDEX.key for the INDEX-th (from 0) [[wall]] or "
         "[[pair]] table (wall.0.velocity=[0.01,0,0]), output.trace.INDEX.key for a "
         "trace. Repeatable; applied in order. A table, key, material, id or index that "
         "does not exist is an error (exit 2).")
      ->take_all()
      ->expected(1)
      ->allow_extra_args(false)  // one PATH=VALUE per --set: a following SCENE stays positional
      ->type_name("PATH=VALUE");
  run->add_flag("--quiet,-q", o.quiet, "No progress line and no summary on stderr");
  run->add_option("--checkpoint-every", o.checkpoint_every,
                  "Write the run's whole state to DIR/checkpoint.h5 every this many seconds of "
                  "wall time (0: never), under a temporary name renamed into place; SIGINT or "
                  "SIGTERM also write one before the run stops. Removed once run.h5 is written")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber)
      ->type_name("SECONDS");
  run->add_flag("--resume", o.resume,
                "Continue from DIR/checkpoint.h5 if it holds this scene at this thread count: the "
                "result is bit-identical to an uninterrupted run. Otherwise start from the beginning");
  run->add_option("--expect-id", o.expect_id,
                  "Refuse to run (exit 2) unless the resolved scene's run id (a hash of its canonical "
                  "form, as wetdem study computes it) is ID")
      ->type_name("ID");
  run->add_flag("--status-lines", o.status_lines,
                "Print 'status phase=P t=T fraction=F' every 2 s, 'checkpoint ...' and 'resumed ...' "
                "lines on stdout (read by wetdem study)");
  return run;
}

int run_command(const RunOptions& o) {
  const auto start_time = std::chrono::system_clock::now();

  // 1. The scene, checked completely. Nothing exists on disk yet.
  Scene scene;
  TimestepBound bound;
  long n_steps = 0;
  try {
    std::error_code ec;
    if (!fs::exists(o.scene, ec)) throw InputError(o.scene + ": no such file");
    if (fs::is_directory(o.scene, ec))
      throw InputError(o.scene + ": is a directory, not a scene file");
    scene = load_scene(o.scene, o.sets);
    bound = stability_bound(scene);
    const double steps = std::round(scene.duration / scene.dt);
    if (!(steps < 9e15))  // llround would overflow
      throw InputError(fmt::format("{}: simulation.duration: {} s at dt = {} s is too many steps",
                                   o.scene, scene.duration, scene.dt));
    n_steps = std::llround(scene.duration / scene.dt);
    if (!o.expect_id.empty() && run_id(scene) != o.expect_id)
      throw InputError(fmt::format("{}: the resolved scene has run id {}, not {}: the file is not the "
                                   "scene that run was registered with (edited by hand?)",
                                   o.scene, run_id(scene), o.expect_id));
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: error: %s: %s\n", o.scene.c_str(), e.what());
    return kExitError;
  }

  // The fuzz targets' step cap (RunOptions::max_steps), once the scene and its id are checked.
  if (o.max_steps > 0) {
    n_steps = std::min(n_steps, o.max_steps);
    if (scene.cell)
      scene.cell->deposition_max_duration =
          std::min(scene.cell->deposition_max_duration,
                   static_cast<double>(o.max_steps) * scene.cell->deposition_dt);
  }

  // 2. The system. Its set-up checks (e.g. a periodic length against the interaction range) are
  //    still input errors.
  std::unique_ptr<System> sys;
  try {
    sys = std::make_unique<System>(scene, o.threads);
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: error: setting up %s: %s\n", o.scene.c_str(), e.what());
    return kExitError;
  }

  const std::string out_file = (fs::path(o.out) / "run.h5").string();
  const std::string id = o.expect_id.empty() ? run_id(scene) : o.expect_id;
  CliEvents events(o, scene, id);
  try {
    RunSetup setup;
    setup.scene_file = o.scene;
    setup.out_dir = o.out;
    setup.run_id = id;
    setup.command_line = o.command_line;
    setup.threads = o.threads;
    setup.n_steps = n_steps;
    setup.checkpoint_every = o.checkpoint_every;
    setup.resume = o.resume;
    setup.start_time = start_time;
    setup.stop_signal = &g_signal;
    SignalGuard guard;
    const RunSummary r = run_scene(scene, *sys, setup, events);
    if (!o.quiet)
      std::fprintf(stderr,
                   "wetdem: %ld steps of %zu particles in %.3g s wall time, %.3g particle-steps/s; "
                   "wrote %s\n",
                   r.steps, r.particles, r.wall_seconds, r.particle_steps_per_second, r.run_file.c_str());
    return kExitOk;
  } catch (const RunInterrupted& e) {
    events.finish();
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitInterrupted;
  } catch (const StorageError& e) {
    events.finish();
    // The temporary file is gone (RunFile), nothing was replaced: the last good checkpoint stays.
    std::fprintf(stderr,
                 "wetdem: run %s: storage fault: %s; stopped without writing %s (the last good "
                 "checkpoint is kept; --resume continues once it is fixed)\n",
                 run_id(scene).c_str(), e.what(), out_file.c_str());
    if (o.status_lines) {  // the study manager learns it even when the log cannot be written
      std::printf("storage message=%s\n", e.what());
      std::fflush(stdout);
    }
    return kExitStorage;
  } catch (const std::exception& e) {
    events.finish();
    std::fprintf(stderr, "wetdem: error: %s\n", e.what());
    return kExitError;
  }
}

}  // namespace wetdem::cli
