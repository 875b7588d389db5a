// `wetdem run SCENE --out DIR`: reads and checks the scene, runs it and writes DIR/run.h5.
// Nothing is created before the scene has been accepted, and DIR/run.h5 appears only complete
// (db/run_file.hpp writes DIR/run.h5.tmp and renames it at the end).
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "db/checkpoint.hpp"
#include "db/run_file.hpp"
#include "engine/cell.hpp"
#include "engine/health.hpp"
#include "engine/observers/fields.hpp"
#include "engine/observers/series.hpp"
#include "engine/observers/stationarity.hpp"
#include "engine/observers/stress.hpp"
#include "engine/scene.hpp"
#include "engine/state.hpp"
#include "engine/system.hpp"
#include "study/canonical.hpp"
#include "wetdem/version.hpp"

namespace fs = std::filesystem;

namespace wetdem::cli {
namespace {

const std::vector<std::string> kTraceColumns{"t",  "x",  "y",  "z",  "vx", "vy", "vz", "wx",
                                             "wy", "wz", "fx", "fy", "fz", "tx", "ty", "tz"};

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

struct Interrupted : std::runtime_error {
  int signal;
  Interrupted(const std::string& what, int sig) : std::runtime_error(what), signal(sig) {}
};

std::string iso_utc(std::chrono::system_clock::time_point tp) {
  const std::time_t t = std::chrono::system_clock::to_time_t(tp);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

// One trace: the rows of one particle, every `every` steps from step 0.
struct TraceRecorder {
  std::int64_t id = 0;
  std::int64_t every = 1;
  int index = -1;  // cached particle index, re-found if the engine re-orders particles
  std::vector<double> rows;

  void record(const System& sys) {
    const Particles& p = sys.particles();
    if (index < 0 || static_cast<std::size_t>(index) >= p.size() || p.id[index] != id) {
      index = sys.index_of(id);
      if (index < 0)
        throw std::runtime_error(fmt::format("traced particle {} is not in the system", id));
    }
    const auto i = static_cast<std::size_t>(index);
    rows.push_back(sys.time());
    for (const auto* field : {&p.x, &p.v, &p.w, &p.f, &p.t}) {
      const Vec3& q = (*field)[i];
      rows.insert(rows.end(), {q.x, q.y, q.z});
    }
  }
};

// Particle states at requested times ([output.snapshots]).
struct Snapshots {
  std::vector<long> steps;  // ascending
  std::size_t next = 0;
  struct Frame {
    double t;
    std::vector<double> position, radius, velocity, id, fixed;
  };
  std::vector<Frame> frames;

  void maybe_record(long step, const System& sys) {
    while (next < steps.size() && steps[next] == step) {
      const Particles& p = sys.particles();
      Frame f{sys.time(), {}, {}, {}, {}, {}};
      for (std::size_t i = 0; i < p.size(); ++i) {
        f.position.insert(f.position.end(), {p.x[i].x, p.x[i].y, p.x[i].z});
        f.velocity.insert(f.velocity.end(), {p.v[i].x, p.v[i].y, p.v[i].z});
        f.radius.push_back(p.r[i]);
        f.id.push_back(static_cast<double>(p.id[i]));
        f.fixed.push_back(p.fixed[i]);
      }
      frames.push_back(std::move(f));
      ++next;
    }
  }
};

// An XDMF descriptor of the snapshots, so that ParaView opens them as a time series of points.
std::string xdmf(const Snapshots& s, const std::string& h5_name) {
  std::string out =
      "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
      "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (std::size_t k = 0; k < s.frames.size(); ++k) {
    const std::size_t n = s.frames[k].radius.size();
    const std::string g = fmt::format("{}:/snapshots/{}", h5_name, k);
    auto item = [&](const char* name, int cols) {
      return fmt::format("<DataItem Dimensions=\"{} {}\" NumberType=\"Float\" Precision=\"8\" "
                         "Format=\"HDF\">{}/{}</DataItem>",
                         n, cols, g, name);
    };
    out += fmt::format("   <Grid Name=\"t{}\" GridType=\"Uniform\">\n    <Time Value=\"{:.17g}\"/>\n", k,
                       s.frames[k].t);
    out += fmt::format("    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\"/>\n", n);
    out += "    <Geometry GeometryType=\"XYZ\">" + item("position", 3) + "</Geometry>\n";
    for (const auto& [name, cols] : {std::pair{"radius", 1}, {"velocity", 3}, {"id", 1}, {"fixed", 1}})
      out += fmt::format("    <Attribute Name=\"{}\" AttributeType=\"{}\" Center=\"Node\">{}</Attribute>\n",
                         name, cols == 3 ? "Vector" : "Scalar", item(name, cols));
    out += "   </Grid>\n";
  }
  return out + "  </Grid>\n </Domain>\n</Xdmf>\n";
}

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

}  // namespace

CLI::App* add_run_command(CLI::App& app, RunOptions& o) {
  CLI::App* run = app.add_subcommand("run", "Run one scene and write DIR/run.h5");
  run->footer(
      "The scene is checked completely before anything runs: on bad input (an unknown key, a "
      "value out of range, a time step above the stability bound, a bad --set) wetdem prints one "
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
  const std::string ckpt_file = (fs::path(o.out) / "checkpoint.h5").string();
  try {
    fs::create_directories(o.out);
    // Created now, so that an unwritable DIR fails before the run, not after it.
    RunFile rf = RunFile::create(out_file);

    // A checkpoint of this scene at this thread count continues the run bit for bit; any other
    // one is ignored (and replaced by this run's first checkpoint). A checkpoint that does not
    // verify (truncated, damaged) is set aside as <name>.damaged and the one before it
    // (checkpoint.prev.h5) is tried; with none good the run restarts. What happened is said on
    // stderr with the run id and, for the study manager, as a "recovery" status line.
    std::optional<StateArchive> resume;
    std::string recovery;  // "" when the newest checkpoint was used or there was none
    const std::string id = o.expect_id.empty() ? run_id(scene) : o.expect_id;
    if (o.resume) {
      std::vector<std::string> damaged;
      for (const std::string& file : {ckpt_file, previous_checkpoint(ckpt_file)}) {
        const std::string name = fs::path(file).filename().string();
        if (!fs::exists(file)) {
          if (file == ckpt_file && fs::exists(previous_checkpoint(ckpt_file)))
            damaged.push_back(name + " missing (its write was cut short)");
          continue;
        }
        try {
          StateArchive ar = read_checkpoint(file);
          if (ar.string("run/scene_text") != scene.text) {
            std::fprintf(stderr, "wetdem: %s holds another scene: not resumed from\n", file.c_str());
          } else if (scene.cell && !ar.has("deposition/rms_speed")) {
            // Before the per-half floor rows and the rms/drift criterion: another cell.
            std::fprintf(stderr, "wetdem: %s was written by an older wetdem (another cell layout): not resumed from\n",
                         file.c_str());
          } else if (static_cast<int>(ar.scalar("run/threads")) != o.threads) {
            std::fprintf(stderr,
                         "wetdem: %s was written with %d threads, not %d (results would differ): "
                         "not resumed from\n",
                         file.c_str(), static_cast<int>(ar.scalar("run/threads")), o.threads);
          } else {
            resume = std::move(ar);
            if (!damaged.empty())
              recovery = fmt::format("{}; resumed from {} ({} t = {:.6g} s)", fmt::join(damaged, "; "), name,
                                     resume->scalar("run/phase") == 0 ? "deposition" : "shear",
                                     resume->scalar("system/time"));
            break;
          }
        } catch (const std::exception& e) {
          std::string why = e.what();
          if (why.rfind(file + ": ", 0) == 0) why = why.substr(file.size() + 2);
          std::error_code ec;
          fs::rename(file, file + ".damaged", ec);
          damaged.push_back(fmt::format("{} does not verify ({}){}", name, why,
                                        ec ? "" : ", set aside as " + name + ".damaged"));
        }
      }
      if (!resume && !damaged.empty())
        recovery = fmt::format("{}; restarted from the beginning", fmt::join(damaged, "; "));
      if (!recovery.empty()) {
        std::fprintf(stderr, "wetdem: run %s: %s\n", id.c_str(), recovery.c_str());
        if (o.status_lines) {
          std::printf("recovery resumed_from=%.17g message=recovery: %s\n",
                      resume ? resume->scalar("system/time") : -1.0, recovery.c_str());
          std::fflush(stdout);
        }
      }
    }
    const int resume_phase = resume ? static_cast<int>(resume->scalar("run/phase")) : -1;
    std::string first_start = resume ? resume->string("run/start_time") : iso_utc(start_time);
    const int attempt = resume ? static_cast<int>(resume->scalar("run/attempt")) + 1 : 1;

    std::vector<TraceRecorder> traces;
    for (const auto& t : scene.traces) traces.push_back({t.particle, t.every, -1, {}});
    for (auto& t : traces) {
      const long n_rows = std::min<long>(n_steps / t.every + 1, 1L << 20);  // grows beyond
      t.rows.reserve(static_cast<std::size_t>(n_rows) * kTraceColumns.size());
    }

    // Observers. Series: sampled at shear step 0 (A0) and every `every` seconds; nothing in
    // between.
    std::optional<CellSeries> series;
    if (scene.series) series.emplace(scene, scene.dt);
    // Fields: one accumulator per time window, on cells of cell_dp mean diameters filling the
    // domain in (y, z).
    struct Window {
      double t0, t1;
      FieldAccumulator acc;
      StressAccumulator stress;
    };
    std::vector<Window> windows;
    long field_every = 1;
    double field_d = 0;
    if (scene.fields) {
      const SceneFieldGrid sg = scene_field_grid(scene);
      field_d = sg.d_mean;
      const FieldGrid& g = sg.grid;
      for (const auto& w : scene.fields->windows)
        windows.push_back({w[0], w[1], FieldAccumulator(g), StressAccumulator(g)});
      field_every = std::max(1L, std::lround(std::min(scene.fields->every / scene.dt, 9e15)));
    }
    Snapshots snapshots;
    if (scene.snapshots)
      for (double t : scene.snapshots->times) snapshots.steps.push_back(std::lround(t / scene.dt));
    std::optional<StationarityMonitor> monitor;
    if (scene.stop_when_stationary) monitor.emplace(scene, scene.dt);

    // 3. The run: a cell first deposits its bed (shear time t = 0 is the end of deposition).
    // Throughput counts the mobile particles: glued wall grains cost little.
    const std::size_t n_particles = sys->free_particles();
    SignalGuard guard;
    DepositionResult dep;
    std::optional<DepositionMonitor> dep_monitor;
    if (scene.cell) dep_monitor.emplace(scene);
    double dep_wall = 0, shear_wall_before = 0;
    long steps_done = n_steps;

    // The whole state between two steps: phase 0 = deposition, 1 = shear after step `k`.
    auto checkpoint = [&](int phase, long k, double shear_wall) {
      StateArchive ar;
      sys->save_state(ar, "system/");
      ar.put_string("run/scene_text", scene.text);
      ar.put_string("run/start_time", first_start);
      ar.put("run/threads", static_cast<double>(o.threads));
      ar.put("run/attempt", static_cast<double>(attempt));
      ar.put("run/phase", static_cast<double>(phase));
      ar.put("run/step", static_cast<double>(k));
      ar.put("run/deposition_wall", dep_wall);
      ar.put("run/shear_wall", shear_wall);
      ar.put("deposition/duration", dep.duration);
      ar.put("deposition/steps", static_cast<double>(dep.steps));
      ar.put("deposition/rms_speed", dep.last.rms_speed);
      ar.put("deposition/height_drift", dep.last.height_drift);
      ar.put("deposition/kinetic_energy", dep.last.kinetic_energy);
      ar.put("deposition/settled", dep.settled ? 1.0 : 0.0);
      // The drift check's history: a resumed deposition judges the same window.
      if (phase == 0 && dep_monitor) dep_monitor->save_state(ar, "deposition/monitor/");
      for (std::size_t q = 0; q < traces.size(); ++q) ar.put(fmt::format("trace/{}", q), traces[q].rows);
      if (phase == 1) {
        if (series) series->save_state(ar, "series/");
        for (std::size_t q = 0; q < windows.size(); ++q) {
          windows[q].acc.save_state(ar, fmt::format("fields/{}/", q));
          windows[q].stress.save_state(ar, fmt::format("stress/{}/", q));
        }
        ar.put("snapshots/next", static_cast<double>(snapshots.next));
        for (std::size_t q = 0; q < snapshots.frames.size(); ++q) {
          const auto& f = snapshots.frames[q];
          const std::string g = fmt::format("snapshots/{}/", q);
          ar.put(g + "t", f.t);
          ar.put(g + "position", f.position);
          ar.put(g + "radius", f.radius);
          ar.put(g + "velocity", f.velocity);
          ar.put(g + "id", f.id);
          ar.put(g + "fixed", f.fixed);
        }
        if (monitor) monitor->save_state(ar, "stationarity/");
      }
      write_checkpoint(ckpt_file, ar,
                       {{"scene", o.scene}, {"phase", phase == 0 ? "deposition" : "shear"},
                        {"written", iso_utc(std::chrono::system_clock::now())}});
      if (o.status_lines) {
        std::printf("checkpoint phase=%s t=%.17g\n", phase == 0 ? "deposition" : "shear", sys->time());
        std::fflush(stdout);
      }
    };
    using Clock = std::chrono::steady_clock;
    auto last_checkpoint = Clock::now(), last_status = Clock::now();
    auto checkpoint_due = [&]() {
      if (o.checkpoint_every <= 0) return false;
      const auto now = Clock::now();
      if (std::chrono::duration<double>(now - last_checkpoint).count() < o.checkpoint_every) return false;
      last_checkpoint = now;
      return true;
    };
    auto status = [&](const char* phase, double t, double fraction) {
      if (!o.status_lines) return;
      const auto now = Clock::now();
      if (now - last_status < std::chrono::seconds(2)) return;
      last_status = now;
      std::printf("status phase=%s t=%.6g fraction=%.6f\n", phase, t, fraction);
      std::fflush(stdout);
    };
    // SIGINT/SIGTERM: with checkpoints on, the state is saved first, so --resume loses nothing.
    auto interrupted = [&](int phase, long k, double shear_wall) {
      std::string saved = "no run file written";
      if (o.checkpoint_every > 0) {
        checkpoint(phase, k, shear_wall);
        saved = "checkpoint written to " + ckpt_file + "; no run file written";
      }
      const int sig = static_cast<int>(g_signal);
      return Interrupted(fmt::format("interrupted by signal {} during {} (t = {:.6g} s); {}", sig,
                                     phase == 0 ? "deposition" : "shear", sys->time(), saved),
                         sig);
    };

    if (resume) {
      sys->restore_state(*resume, "system/");
      dep_wall = resume->scalar("run/deposition_wall");
      shear_wall_before = resume->scalar("run/shear_wall");
      dep.duration = resume->scalar("deposition/duration");
      dep.steps = static_cast<long>(resume->scalar("deposition/steps"));
      dep.last.rms_speed = resume->scalar("deposition/rms_speed");
      dep.last.height_drift = resume->scalar("deposition/height_drift");
      dep.last.kinetic_energy = resume->scalar("deposition/kinetic_energy");
      dep.settled = resume->scalar("deposition/settled") != 0;
      if (resume_phase == 0 && dep_monitor) dep_monitor->restore_state(*resume, "deposition/monitor/");
      for (std::size_t q = 0; q < traces.size(); ++q) traces[q].rows = resume->get(fmt::format("trace/{}", q));
      if (!o.quiet)
        std::fprintf(stderr, "wetdem: resuming from %s: %s at t = %.6g s (attempt %d)\n", ckpt_file.c_str(),
                     resume_phase == 0 ? "deposition" : "shear", sys->time(), attempt);
      if (o.status_lines) {
        std::printf("resumed phase=%s t=%.17g\n", resume_phase == 0 ? "deposition" : "shear", sys->time());
        std::fflush(stdout);
      }
    } else {
      for (auto& t : traces) t.record(*sys);
    }

    if (scene.cell && resume_phase <= 0) {
      const CellSpec& c = *scene.cell;
      Progress pd(!o.quiet, "deposition ", std::lround(c.deposition_max_duration / c.deposition_dt),
                  c.deposition_max_duration, n_particles);
      const auto td = Clock::now();
      const double dep_wall_before = dep_wall;
      HealthGuard dep_guard(scene, *sys, c.deposition_dt);
      dep = deposit(*sys, scene, *dep_monitor, [&](const System& s, const DepositionCheck& q) {
        dep_wall = dep_wall_before + std::chrono::duration<double>(Clock::now() - td).count();
        if (g_signal) throw interrupted(0, s.step_count(), 0);
        if (const auto f = dep_guard.check(s)) throw std::runtime_error("deposition " + *f);
        if (checkpoint_due()) checkpoint(0, s.step_count(), 0);
        status("deposition", s.time(), s.time() / c.deposition_max_duration);
        pd.set_extra(fmt::format("  v_rms {:.2g} (until {:.2g}) sqrt(g d_p), drift {} (until {:.2g}) d_p/s",
                                 q.rms_speed, c.until_rms_speed,
                                 std::isfinite(q.height_drift) ? fmt::format("{:.2g}", q.height_drift) : "-",
                                 c.until_height_drift));
        pd.update(s.step_count(), s.time());
      });
      pd.finish();
      dep_wall = dep_wall_before + std::chrono::duration<double>(Clock::now() - td).count();
      if (!o.quiet)
        std::fprintf(stderr,
                     "wetdem: deposition %s after %.4g s (%ld steps, %.3g s wall): v_rms %.3g "
                     "sqrt(g d_p), height drift %.3g d_p/s\n",
                     dep.settled ? "settled" : "NOT settled (stopped at max_duration)", dep.duration,
                     dep.steps, dep_wall, dep.last.rms_speed, dep.last.height_drift);
      start_shear(*sys, scene);
      for (auto& t : traces) {
        t.rows.clear();
        t.record(*sys);
      }
    }
    long k_start = 1;
    if (resume_phase == 1) {
      k_start = static_cast<long>(resume->scalar("run/step")) + 1;
      if (series) series->restore_state(*resume, "series/");
      for (std::size_t q = 0; q < windows.size(); ++q) {
        windows[q].acc.restore_state(*resume, fmt::format("fields/{}/", q));
        windows[q].stress.restore_state(*resume, fmt::format("stress/{}/", q));
      }
      snapshots.next = static_cast<std::size_t>(resume->scalar("snapshots/next"));
      for (std::size_t q = 0; resume->has(fmt::format("snapshots/{}/t", q)); ++q) {
        const std::string g = fmt::format("snapshots/{}/", q);
        snapshots.frames.push_back({resume->scalar(g + "t"), resume->get(g + "position"),
                                    resume->get(g + "radius"), resume->get(g + "velocity"),
                                    resume->get(g + "id"), resume->get(g + "fixed")});
      }
      if (monitor) monitor->restore_state(*resume, "stationarity/");
    } else {
      if (series) series->sample(*sys);
      snapshots.maybe_record(0, *sys);
      if (monitor) monitor->add_surface_sample(0.0, 1.0);
    }
    resume.reset();  // its memory: a snapshot-heavy checkpoint can be large

    // Field samples are taken at the end of steps k >= 1 (the stress needs the contact forces of
    // that step, which the engine lists only while recording is on: off between samples).
    auto field_step = [&](long k) {
      if (windows.empty() || k < 1 || k % field_every != 0) return false;
      const double t = static_cast<double>(k) * scene.dt, eps = 0.5 * scene.dt;
      for (const auto& w : windows)
        if (t >= w.t0 - eps && t <= w.t1 + eps) return true;
      return false;
    };
    // On periodic y or z axes (explicit scenes) the grid spans one period: spheres and branch
    // segments that cross its edges are also deposited as their images one period away, so no
    // volume or stress is lost at the boundary (x needs nothing: every cell spans all x).
    const bool image_y = scene.periodic[1], image_z = scene.periodic[2];
    const Vec3 period = scene.domain_max - scene.domain_min;
    auto shifts = [&](double y_lo, double y_hi, double z_lo, double z_hi) {
      std::vector<Vec3> out;
      std::vector<double> sy{0}, sz{0};
      if (image_y && y_lo < scene.domain_min.y) sy.push_back(period.y);
      if (image_y && y_hi > scene.domain_max.y) sy.push_back(-period.y);
      if (image_z && z_lo < scene.domain_min.z) sz.push_back(period.z);
      if (image_z && z_hi > scene.domain_max.z) sz.push_back(-period.z);
      for (double a : sy)
        for (double b : sz)
          if (a != 0 || b != 0) out.push_back({0, a, b});
      return out;
    };
    auto sample_fields = [&]() {
      const double t = sys->time(), eps = 0.5 * scene.dt;
      std::vector<ContactRecord> contacts;
      contacts.reserve(sys->contact_forces().size());
      for (const auto& c : sys->contact_forces()) {
        contacts.push_back({c.to, c.from, c.f});
        if (image_y || image_z)
          for (const Vec3& sh : shifts(std::min(c.to.y, c.from.y), std::max(c.to.y, c.from.y),
                                       std::min(c.to.z, c.from.z), std::max(c.to.z, c.from.z)))
            contacts.push_back({c.to + sh, c.from + sh, c.f});
      }
      const Particles* p = &sys->particles();
      Particles imaged;
      if (image_y || image_z) {
        imaged = *p;
        for (std::size_t i = 0; i < p->size(); ++i) {
          if (p->fixed[i]) continue;
          const Vec3& x = p->x[i];
          const double r = p->r[i];
          for (const Vec3& sh : shifts(x.y - r, x.y + r, x.z - r, x.z + r))
            imaged.add(p->id[i], p->material[i], r, p->m[i] / (4.0 / 3.0 * std::numbers::pi * r * r * r),
                       x + sh, p->v[i], p->w[i], false);
        }
        p = &imaged;
      }
      for (auto& w : windows)
        if (t >= w.t0 - eps && t <= w.t1 + eps) {
          w.acc.add_sample(*p);
          w.stress.add_sample(*p, contacts);
        }
    };
    if (monitor && monitor->stationary()) steps_done = k_start - 1;  // stopped before the checkpoint
    Progress progress(!o.quiet, scene.cell ? "shear " : "", n_steps, scene.duration, n_particles);
    HealthGuard health(scene, *sys, scene.dt,
                      scene.cell ? std::optional<double>(scene.cell->v_shear) : std::nullopt);
    const auto t0 = Clock::now();
    auto shear_wall = [&]() { return shear_wall_before + std::chrono::duration<double>(Clock::now() - t0).count(); };
    for (long k = k_start; k <= n_steps && !(monitor && monitor->stationary()); ++k) {
      const bool fields_now = field_step(k);
      if (fields_now) sys->set_record_contacts(true);
      sys->step();
      if (fields_now) {
        sample_fields();
        sys->set_record_contacts(false);
      }
      for (auto& t : traces)
        if (k % t.every == 0) t.record(*sys);
      if (series && series->due(k)) {
        series->sample(*sys);
        if (monitor) monitor->add_surface_sample(sys->time(), series->rows()[series->rows().size() - CellSeries::columns().size() + 1]);
      }
      snapshots.maybe_record(k, *sys);
      if (monitor) {
        monitor->after_step(k, *sys);
        if (monitor->stationary()) {
          steps_done = k;
          break;
        }
      }
      if (g_signal) {
        progress.finish();
        throw interrupted(1, k, shear_wall());
      }
      if (k % 256 == 0 || k == n_steps) {
        // A diverged or leaking run stops with its reason; it is never checkpointed.
        if (const auto f = health.check(*sys)) throw std::runtime_error(*f);
      }
      if (k % 64 == 0) {
        if (checkpoint_due()) checkpoint(1, k, shear_wall());
        status("shear", sys->time(), static_cast<double>(k) / static_cast<double>(n_steps));
      }
      progress.update(k, sys->time());
    }
    progress.finish();
    if (monitor && monitor->stationary() && !o.quiet)
      std::fprintf(stderr, "wetdem: stopped at t = %.4g s of %.4g: %s\n", monitor->stationary_at(),
                   scene.duration, monitor->reason().c_str());
    const double wall = shear_wall();
    const double psps =
        wall > 0 ? static_cast<double>(n_particles) * static_cast<double>(steps_done) / wall : 0.0;
    const auto end_time = std::chrono::system_clock::now();

    // 4. The record.
    rf.write_text("/scene/text", scene.text);
    std::error_code ec;
    const fs::path scene_abs = fs::absolute(o.scene, ec);
    const std::string prov = "/provenance";
    rf.set_attribute(prov, "wetdem_version", kVersion);
    rf.set_attribute(prov, "git_commit", kGitCommit);
    rf.set_attribute(prov, "seed", static_cast<std::int64_t>(scene.seed));
    rf.set_attribute(prov, "run_id", id);  // study check: the file is this run's
    rf.set_attribute(prov, "threads", sys->threads());
    rf.set_attribute(prov, "host", host_name());
    rf.set_attribute(prov, "start_time", first_start);
    rf.set_attribute(prov, "attempts", static_cast<std::int64_t>(attempt));  // > 1: resumed from checkpoints
    rf.set_attribute(prov, "end_time", iso_utc(end_time));
    rf.set_attribute(prov, "scene_file", ec ? o.scene : scene_abs.string());
    rf.set_attribute(prov, "command_line", o.command_line);

    const std::string derived = "/scene/derived";
    if (scene.cell) {
      const TimestepBound pour = stability_bound(scene);
      bound = stability_bound(scene, scene.cell->v_shear);
      rf.set_attribute("/deposition", "dt", scene.cell->deposition_dt);
      rf.set_attribute("/deposition", "stability_bound", pour.bound);
      rf.set_attribute("/deposition", "duration", dep.duration);
      rf.set_attribute("/deposition", "steps", static_cast<std::int64_t>(dep.steps));
      rf.set_attribute("/deposition", "settled", static_cast<std::int64_t>(dep.settled));
      rf.set_attribute("/deposition", "rms_speed", dep.last.rms_speed);  // in sqrt(g d_p)
      rf.set_attribute("/deposition", "height_drift", dep.last.height_drift);  // d_p/s
      rf.set_attribute("/deposition", "until_rms_speed", scene.cell->until_rms_speed);
      rf.set_attribute("/deposition", "until_height_drift", scene.cell->until_height_drift);
      rf.set_attribute("/deposition", "kinetic_energy_per_particle", dep.last.kinetic_energy);
      rf.set_attribute("/deposition", "wall_seconds", dep_wall);
      rf.set_attribute("/cell", "mobile_particles", static_cast<std::int64_t>(n_particles));
      rf.set_attribute("/cell", "glued_particles",
                       static_cast<std::int64_t>(scene.glued_a.size() + scene.glued_b.size()));
      rf.set_attribute("/cell", "v_shear", scene.cell->v_shear);
      rf.set_attribute("/cell", "length_x", scene.domain_max.x);
      rf.set_attribute("/cell", "length_y", scene.domain_max.y);
    }
    rf.set_attribute(derived, "stability_bound", bound.bound);
    rf.set_attribute(derived, "t_c_min", bound.t_c_min);
    rf.set_attribute(derived, "characteristic_speed", bound.speed);
    rf.set_attribute(derived, "dt", scene.dt);
    rf.set_attribute(derived, "steps", static_cast<std::int64_t>(n_steps));
    rf.set_attribute("/stats", "steps_run", static_cast<std::int64_t>(steps_done));
    rf.set_attribute("/stats", "simulated_shear_time", sys->time());
    if (monitor) {
      rf.set_attribute("/stationarity", "stopped", static_cast<std::int64_t>(monitor->stationary()));
      rf.set_attribute("/stationarity", "time", monitor->stationary() ? monitor->stationary_at() : sys->time());
      rf.set_attribute("/stationarity", "reason",
                       monitor->stationary() ? monitor->reason()
                                             : std::string("ran the full duration: not stationary within the tolerance"));
      std::vector<double> rows;
      for (std::size_t q = 0; q < monitor->band_phi().size(); ++q)
        rows.insert(rows.end(), {monitor->band_phi_times()[q], monitor->band_phi()[q]});
      rf.write_table("/stationarity/band_phi", rows, 2, {"t", "band_phi"});
    }
    for (const auto& m : scene.materials)
      rf.set_attribute(derived, "damping_an." + m.name, m.damping_an);

    rf.set_attribute("/stats", "wall_seconds", wall);
    rf.set_attribute("/stats", "particle_steps_per_second", psps);
    rf.set_attribute("/stats", "particles", static_cast<std::int64_t>(n_particles));

    if (series) {
      rf.write_table("/series", series->rows(), CellSeries::columns().size(), CellSeries::columns());
      rf.set_attribute("/series", "every_steps", series->every_steps());
      const std::size_t strips = series->strip_centres().size();
      rf.write_table("/surface/z_surf", series->profiles(), strips, {});
      rf.write_table("/surface/y", series->strip_centres(), 1, {"y"});
    }
    for (std::size_t k = 0; k < windows.size(); ++k) {
      const auto& w = windows[k];
      const FieldGrid& g = w.acc.grid();
      const std::string p = fmt::format("/fields/{}", k);
      const auto ny = static_cast<std::size_t>(g.ny);
      const std::vector<double> vx = w.acc.velocity(0);
      const std::vector<double> eps = strain_rate(vx, g);
      const std::vector<std::uint8_t> band = shear_band(eps, g);
      rf.write_table(p + "/phi", w.acc.phi(), ny, {});
      rf.write_table(p + "/vx", vx, ny, {});
      rf.write_table(p + "/vy", w.acc.velocity(1), ny, {});
      rf.write_table(p + "/vz", w.acc.velocity(2), ny, {});
      rf.write_table(p + "/strain_rate", eps, ny, {});
      rf.write_table(p + "/band", std::vector<double>(band.begin(), band.end()), ny, {});
      rf.write_table(p + "/samples", w.acc.mass_samples(), ny, {});
      // Pressure and the local Bond number Bo_loc = F_max / (p <d>^2), F_max = pi <d> gamma
      // cos(theta) of the bed material; and the (Bo_loc, phi) pairs of the band cells for the fit.
      // Cells too empty for a velocity (NaN there) get no stress either: marked, never zero.
      std::vector<double> pressure = w.stress.pressure();
      auto mark = [&](std::vector<double> f) {
        for (std::size_t c = 0; c < f.size(); ++c)
          if (!std::isfinite(vx[c])) f[c] = std::nan("");
        return f;
      };
      pressure = mark(pressure);
      const int bed = scene.cell ? scene.cell->material
                                 : (scene.particles.empty() ? 0 : scene.particles.front().material);
      const Material& m = scene.materials[static_cast<std::size_t>(bed)];
      const double f_max = WillettBridge::f_max(0.5 * field_d, m.surface_tension, m.contact_angle);
      const std::vector<double> bo = local_bond_number(pressure, f_max, field_d);
      rf.write_table(p + "/pressure", pressure, ny, {});
      rf.write_table(p + "/bo_local", bo, ny, {});
      for (int a = 0; a < 3; ++a)
        for (int b = a; b < 3; ++b)
          rf.write_table(fmt::format("{}/sigma_{}{}", p, "xyz"[a], "xyz"[b]), mark(w.stress.sigma(a, b)),
                         ny, {});
      std::vector<double> pairs;
      const std::vector<double> phi = w.acc.phi();
      const std::vector<std::uint8_t> bulk = bulk_cells(phi, g);  // not the surface, not the floor
      for (std::size_t c = 0; c < band.size(); ++c)
        if (band[c] && bulk[c] && std::isfinite(bo[c])) pairs.insert(pairs.end(), {bo[c], phi[c]});
      rf.write_table(p + "/band_pairs", pairs, 2, {"bo_local", "phi"});
      rf.set_attribute(p, "band_pairs_cells", "band and bulk");  // see bulk_cells()
      std::vector<double> y(ny), z(static_cast<std::size_t>(g.nz));
      for (std::size_t j = 0; j < y.size(); ++j) y[j] = g.y0 + (j + 0.5) * g.dy;
      for (std::size_t j = 0; j < z.size(); ++j) z[j] = g.z0 + (j + 0.5) * g.dz;
      rf.write_table(p + "/y", y, 1, {"y"});
      rf.write_table(p + "/z", z, 1, {"z"});
      rf.set_attribute(p, "t0", w.t0);
      rf.set_attribute(p, "t1", w.t1);
      rf.set_attribute(p, "samples", static_cast<std::int64_t>(w.acc.samples()));
    }
    for (std::size_t k = 0; k < snapshots.frames.size(); ++k) {
      const auto& f = snapshots.frames[k];
      const std::string g = fmt::format("/snapshots/{}", k);
      rf.write_table(g + "/position", f.position, 3, {"x", "y", "z"});
      rf.write_table(g + "/velocity", f.velocity, 3, {"vx", "vy", "vz"});
      rf.write_table(g + "/radius", f.radius, 1, {"r"});
      rf.write_table(g + "/id", f.id, 1, {"id"});
      rf.write_table(g + "/fixed", f.fixed, 1, {"fixed"});
      rf.set_attribute(g, "time", f.t);
    }
    for (const auto& t : traces) {
      const std::string path = fmt::format("/trace/{}", t.id);
      rf.write_table(path, t.rows, kTraceColumns.size(), kTraceColumns);
      rf.set_attribute(path, "particle", t.id);
      rf.set_attribute(path, "every", t.every);
    }
    rf.commit();
    // The run is complete: its checkpoints are of no further use.
    std::error_code rm_ec;
    fs::remove(ckpt_file, rm_ec);
    fs::remove(previous_checkpoint(ckpt_file), rm_ec);
    if (!snapshots.frames.empty()) {
      // Written after the run file it describes, under a temporary name and renamed.
      const fs::path x = fs::path(o.out) / "run.xdmf";
      const fs::path tmp = fs::path(o.out) / "run.xdmf.tmp";
      {
        std::FILE* fp = std::fopen(tmp.c_str(), "w");
        if (!fp) throw std::runtime_error(fmt::format("{}: cannot write", tmp.string()));
        const std::string text = xdmf(snapshots, "run.h5");
        const bool ok = std::fwrite(text.data(), 1, text.size(), fp) == text.size();
        if (std::fclose(fp) != 0 || !ok)
          throw std::runtime_error(fmt::format("{}: cannot write", tmp.string()));
      }
      fs::rename(tmp, x);
    }

    if (!o.quiet)
      std::fprintf(stderr,
                   "wetdem: %ld steps of %zu particles in %.3g s wall time, %.3g particle-steps/s; "
                   "wrote %s\n",
                   steps_done, n_particles, wall, psps, out_file.c_str());
    return kExitOk;
  } catch (const Interrupted& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitInterrupted;
  } catch (const StorageError& e) {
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
    std::fprintf(stderr, "wetdem: error: %s\n", e.what());
    return kExitError;
  }
}

}  // namespace wetdem::cli
