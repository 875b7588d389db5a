#pragma once
// Running one scene to its run file: a cell's deposition, then the shear (the whole run, without a
// cell), the observers (run/observers.hpp) after every step, the health checks, checkpoints every
// so many seconds of wall time and on a signal, --resume from the newest checkpoint that verifies
// (else the one before it, else from the beginning), and the run file (run/run_record.hpp),
// written only once the run has ended.
//
// Checkpoints: DIR/checkpoint.h5 (db/checkpoint.hpp; the one it replaces is kept as
// checkpoint.prev.h5), written between two steps. Its entries: the system (system/), the run
// (run/scene_text, start_time, threads, attempt, phase 0 = deposition / 1 = shear, step,
// deposition_wall, shear_wall), the deposition's result so far (deposition/...) and, during the
// deposition, its monitor (deposition/monitor/), then each observer's own (traces always, the
// others from the shear on). A checkpoint of this scene at this thread count continues the run bit
// for bit; one of another scene, thread count or an older cell layout is ignored.
//
// What the driver has to say goes to RunEvents (the command line prints it); it never prints.
#include <chrono>
#include <csignal>
#include <cstddef>
#include <stdexcept>
#include <string>

#include "engine/cell.hpp"
#include "engine/scene.hpp"
#include "engine/system.hpp"

namespace wetdem {

enum class RunPhase { deposition = 0, shear = 1 };
const char* phase_name(RunPhase p);  // "deposition", "shear"

struct RunSetup {
  std::string scene_file;  // as given, for the provenance and the checkpoint's attributes
  std::string out_dir;     // DIR: run.h5, checkpoint.h5, run.xdmf
  std::string run_id;      // the scene's run id (study/canonical.hpp run_id, or --expect-id)
  std::string command_line;
  int threads = 1;
  long n_steps = 0;              // shear steps (the run's, without a cell)
  double checkpoint_every = 0;   // s of wall time; 0: never, also not on a signal
  bool resume = false;
  std::chrono::system_clock::time_point start_time;  // of this attempt
  // Set (by a signal handler) to the signal's number to stop between two steps.
  const volatile std::sig_atomic_t* stop_signal = nullptr;
};

// What happens while the run runs, for the caller to print. Every method has a default that does
// nothing.
class RunEvents {
 public:
  virtual ~RunEvents() = default;
  // A checkpoint that was not used, as one line ("DIR/checkpoint.h5 holds another scene: not
  // resumed from").
  virtual void not_resumed(const std::string& /*line*/) {}
  // The newest checkpoint did not verify or was missing: what was done instead; resumed_from is
  // the time of the state continued from, -1 when the run restarted.
  virtual void recovered(const std::string& /*message*/, double /*resumed_from*/) {}
  virtual void resumed(const std::string& /*checkpoint*/, RunPhase, double /*t*/, int /*attempt*/) {}
  virtual void checkpoint_written(RunPhase, double /*t*/) {}
  // Every 64 shear steps and at every deposition check (the caller thins them out).
  virtual void status(RunPhase, double /*t*/, double /*fraction*/) {}
  // A phase of `steps` steps (a deposition: at most) of `duration` s over `particles` mobile ones.
  virtual void phase_started(RunPhase, long /*steps*/, double /*duration*/, std::size_t /*particles*/) {}
  virtual void deposition_check(const System&, const DepositionCheck&) {}
  virtual void shear_step(long /*k*/, double /*t*/) {}
  virtual void phase_ended(RunPhase) {}
  virtual void deposited(const DepositionResult&, double /*wall_seconds*/) {}
  virtual void stopped_stationary(double /*t*/, const std::string& /*reason*/) {}
};

// A signal stopped the run: the message says when and whether a checkpoint was written.
struct RunInterrupted : std::runtime_error {
  int signal;
  RunInterrupted(const std::string& what, int sig) : std::runtime_error(what), signal(sig) {}
};

struct RunSummary {
  std::string run_file;  // DIR/run.h5
  long steps = 0;        // shear steps run
  std::size_t particles = 0;  // mobile
  double wall_seconds = 0, particle_steps_per_second = 0;
};

// Runs `scene` on `sys` (made from it with setup.threads) and writes DIR/run.h5, then removes the
// checkpoints. Throws RunInterrupted, StorageError (db/run_file.hpp: nothing replaced, the last
// good checkpoint kept) and std::runtime_error (a diverged run, an unwritable DIR); no run file
// is left behind then.
RunSummary run_scene(const Scene& scene, System& sys, const RunSetup& setup, RunEvents& events);

}  // namespace wetdem
