#include "run/driver.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/host.hpp"
#include "common/utc.hpp"
#include "db/checkpoint.hpp"
#include "engine/health.hpp"
#include "engine/state.hpp"
#include "run/observers.hpp"
#include "run/run_record.hpp"

namespace fs = std::filesystem;

namespace wetdem {

const char* phase_name(RunPhase p) { return p == RunPhase::deposition ? "deposition" : "shear"; }

namespace {

using Clock = std::chrono::steady_clock;

std::string iso_utc(std::chrono::system_clock::time_point tp) {
  return format_utc(std::chrono::system_clock::to_time_t(tp), "%Y-%m-%dT%H:%M:%SZ");
}

// The checkpoint to continue from (--resume): the newest one that verifies and holds this scene
// at this thread count. One that does not verify (truncated, damaged) is set aside as
// <name>.damaged and the one before it (checkpoint.prev.h5) is tried; with none good the run
// restarts. `recovery` says what happened when the newest was not used ("" otherwise).
std::optional<StateArchive> find_checkpoint(const std::string& ckpt_file, const Scene& scene, int threads,
                                            RunEvents& events, std::string& recovery) {
  std::optional<StateArchive> resume;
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
        events.not_resumed(fmt::format("{} holds another scene: not resumed from", file));
      } else if (scene.cell && !ar.has("deposition/rms_speed")) {
        // Before the per-half floor rows and the rms/drift criterion: another cell.
        events.not_resumed(
            fmt::format("{} was written by an older wetdem (another cell layout): not resumed from", file));
      } else if (static_cast<int>(ar.scalar("run/threads")) != threads) {
        events.not_resumed(fmt::format("{} was written with {} threads, not {} (results would differ): "
                                       "not resumed from",
                                       file, static_cast<int>(ar.scalar("run/threads")), threads));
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
  return resume;
}

class Driver {
 public:
  Driver(const Scene& scene, System& sys, const RunSetup& setup, RunEvents& events)
      : scene_(scene),
        sys_(sys),
        setup_(setup),
        events_(events),
        ckpt_file_((fs::path(setup.out_dir) / "checkpoint.h5").string()),
        observers_(make_observers(scene, setup.n_steps)) {}

  RunSummary run();

 private:
  int signal() const { return setup_.stop_signal ? static_cast<int>(*setup_.stop_signal) : 0; }
  bool checkpoint_due();
  void checkpoint(RunPhase phase, long k, double shear_wall);
  RunInterrupted interrupted(RunPhase phase, long k, double shear_wall);
  void restore(const StateArchive& ar, RunPhase phase);
  void save(StateArchive& ar, RunPhase phase) const;
  void deposition();
  void write(RunRecord& record, long steps_done, double wall, double psps);

  const Scene& scene_;
  System& sys_;
  const RunSetup& setup_;
  RunEvents& events_;
  const std::string ckpt_file_;
  std::vector<std::unique_ptr<Observer>> observers_;

  std::string first_start_;
  int attempt_ = 1;
  DepositionResult dep_;
  std::optional<DepositionMonitor> dep_monitor_;
  double dep_wall_ = 0, shear_wall_before_ = 0;
  std::size_t n_particles_ = 0;
  Clock::time_point last_checkpoint_ = Clock::now();
};

bool Driver::checkpoint_due() {
  if (setup_.checkpoint_every <= 0) return false;
  const auto now = Clock::now();
  if (std::chrono::duration<double>(now - last_checkpoint_).count() < setup_.checkpoint_every) return false;
  last_checkpoint_ = now;
  return true;
}

void Driver::save(StateArchive& ar, RunPhase phase) const {
  ar.put("deposition/duration", dep_.duration);
  ar.put("deposition/steps", static_cast<double>(dep_.steps));
  ar.put("deposition/rms_speed", dep_.last.rms_speed);
  ar.put("deposition/height_drift", dep_.last.height_drift);
  ar.put("deposition/kinetic_energy", dep_.last.kinetic_energy);
  ar.put("deposition/settled", dep_.settled ? 1.0 : 0.0);
  // The drift check's history: a resumed deposition judges the same window.
  if (phase == RunPhase::deposition && dep_monitor_) dep_monitor_->save_state(ar, "deposition/monitor/");
  for (const auto& o : observers_)
    if (phase == RunPhase::shear || o->spans_deposition()) o->save_state(ar);
}

void Driver::restore(const StateArchive& ar, RunPhase phase) {
  dep_wall_ = ar.scalar("run/deposition_wall");
  shear_wall_before_ = ar.scalar("run/shear_wall");
  dep_.duration = ar.scalar("deposition/duration");
  dep_.steps = static_cast<long>(ar.scalar("deposition/steps"));
  dep_.last.rms_speed = ar.scalar("deposition/rms_speed");
  dep_.last.height_drift = ar.scalar("deposition/height_drift");
  dep_.last.kinetic_energy = ar.scalar("deposition/kinetic_energy");
  dep_.settled = ar.scalar("deposition/settled") != 0;
  if (phase == RunPhase::deposition && dep_monitor_) dep_monitor_->restore_state(ar, "deposition/monitor/");
  for (const auto& o : observers_)
    if (phase == RunPhase::shear || o->spans_deposition()) o->restore_state(ar);
}

// The whole state between two steps: after deposition step `k` or shear step `k`.
void Driver::checkpoint(RunPhase phase, long k, double shear_wall) {
  StateArchive ar;
  sys_.save_state(ar, "system/");
  ar.put_string("run/scene_text", scene_.text);
  ar.put_string("run/start_time", first_start_);
  ar.put("run/threads", static_cast<double>(setup_.threads));
  ar.put("run/attempt", static_cast<double>(attempt_));
  ar.put("run/phase", static_cast<double>(static_cast<int>(phase)));
  ar.put("run/step", static_cast<double>(k));
  ar.put("run/deposition_wall", dep_wall_);
  ar.put("run/shear_wall", shear_wall);
  save(ar, phase);
  write_checkpoint(ckpt_file_, ar,
                   {{"scene", setup_.scene_file}, {"phase", phase_name(phase)},
                    {"written", iso_utc(std::chrono::system_clock::now())}});
  events_.checkpoint_written(phase, sys_.time());
}

// SIGINT/SIGTERM: with checkpoints on, the state is saved first, so --resume loses nothing.
RunInterrupted Driver::interrupted(RunPhase phase, long k, double shear_wall) {
  std::string saved = "no run file written";
  if (setup_.checkpoint_every > 0) {
    checkpoint(phase, k, shear_wall);
    saved = "checkpoint written to " + ckpt_file_ + "; no run file written";
  }
  const int sig = signal();
  return RunInterrupted(fmt::format("interrupted by signal {} during {} (t = {:.6g} s); {}", sig,
                                    phase_name(phase), sys_.time(), saved),
                        sig);
}

void Driver::deposition() {
  const CellSpec& c = *scene_.cell;
  events_.phase_started(RunPhase::deposition, std::lround(c.deposition_max_duration / c.deposition_dt),
                        c.deposition_max_duration, n_particles_);
  const auto td = Clock::now();
  const double dep_wall_before = dep_wall_;
  HealthGuard guard(scene_, sys_, c.deposition_dt);
  dep_ = deposit(sys_, scene_, *dep_monitor_, [&](const System& s, const DepositionCheck& q) {
    dep_wall_ = dep_wall_before + std::chrono::duration<double>(Clock::now() - td).count();
    if (signal()) throw interrupted(RunPhase::deposition, s.step_count(), 0);
    if (const auto f = guard.check(s)) throw std::runtime_error("deposition " + *f);
    if (checkpoint_due()) checkpoint(RunPhase::deposition, s.step_count(), 0);
    events_.status(RunPhase::deposition, s.time(), s.time() / c.deposition_max_duration);
    events_.deposition_check(s, q);
  });
  events_.phase_ended(RunPhase::deposition);
  dep_wall_ = dep_wall_before + std::chrono::duration<double>(Clock::now() - td).count();
  events_.deposited(dep_, dep_wall_);
}

RunSummary Driver::run() {
  fs::create_directories(setup_.out_dir);
  const std::string out_file = (fs::path(setup_.out_dir) / "run.h5").string();
  // Created now, so that an unwritable DIR fails before the run, not after it.
  RunRecord record = RunRecord::create(out_file);

  std::optional<StateArchive> resume;
  if (setup_.resume) {
    std::string recovery;  // "" when the newest checkpoint was used or there was none
    resume = find_checkpoint(ckpt_file_, scene_, setup_.threads, events_, recovery);
    if (!recovery.empty()) events_.recovered(recovery, resume ? resume->scalar("system/time") : -1.0);
  }
  const int resume_phase = resume ? static_cast<int>(resume->scalar("run/phase")) : -1;
  first_start_ = resume ? resume->string("run/start_time") : iso_utc(setup_.start_time);
  attempt_ = resume ? static_cast<int>(resume->scalar("run/attempt")) + 1 : 1;

  // A cell first deposits its bed (shear time t = 0 is the end of deposition). Throughput counts
  // the mobile particles: glued wall grains cost little.
  n_particles_ = sys_.free_particles();
  const std::size_t n_particles = n_particles_;
  if (scene_.cell) dep_monitor_.emplace(scene_);
  long steps_done = setup_.n_steps;
  last_checkpoint_ = Clock::now();

  if (resume) {
    const auto phase = static_cast<RunPhase>(resume_phase);
    sys_.restore_state(*resume, "system/");
    restore(*resume, phase);
    events_.resumed(ckpt_file_, phase, sys_.time(), attempt_);
  } else {
    for (const auto& o : observers_)
      if (o->spans_deposition()) o->begin(sys_);
  }
  if (scene_.cell && resume_phase <= 0) {
    // A dry-poured bed (cell.deposition.dry) settles without bridges; they form at its contacts
    // once shear starts. A resumed deposition is dry again (a checkpoint holds no bridges then).
    if (scene_.cell->deposition_dry) sys_.set_bridges(false);
    deposition();
    sys_.set_bridges(true);
    start_shear(sys_, scene_);
    for (const auto& o : observers_)
      if (o->spans_deposition()) o->begin(sys_);
  }
  long k_start = 1;
  if (resume_phase == 1) {
    k_start = static_cast<long>(resume->scalar("run/step")) + 1;
  } else {
    for (const auto& o : observers_)
      if (!o->spans_deposition()) o->begin(sys_);
  }
  resume.reset();  // its memory: a snapshot-heavy checkpoint can be large

  auto stop = [&] {
    for (const auto& o : observers_)
      if (o->stop()) return true;
    return false;
  };
  if (stop()) steps_done = k_start - 1;  // stopped before the checkpoint
  events_.phase_started(RunPhase::shear, setup_.n_steps, scene_.duration, n_particles);
  HealthGuard health(scene_, sys_, scene_.dt,
                     scene_.cell ? std::optional<double>(scene_.cell->v_shear) : std::nullopt);
  const auto t0 = Clock::now();
  auto shear_wall = [&]() {
    return shear_wall_before_ + std::chrono::duration<double>(Clock::now() - t0).count();
  };
  const long n_steps = setup_.n_steps;
  for (long k = k_start; k <= n_steps && !stop(); ++k) {
    bool contacts = false;
    for (const auto& o : observers_) contacts = contacts || o->needs_contacts(k);
    if (contacts) sys_.set_record_contacts(true);
    sys_.step();
    for (const auto& o : observers_)
      if (o->due(k)) o->sample(sys_, k);
    if (contacts) sys_.set_record_contacts(false);
    if (stop()) {
      steps_done = k;
      break;
    }
    if (signal()) {
      events_.phase_ended(RunPhase::shear);
      throw interrupted(RunPhase::shear, k, shear_wall());
    }
    if (k % 256 == 0 || k == n_steps) {
      // A diverged or leaking run stops with its reason; it is never checkpointed.
      if (const auto f = health.check(sys_)) throw std::runtime_error(*f);
    }
    if (k % 64 == 0) {
      if (checkpoint_due()) checkpoint(RunPhase::shear, k, shear_wall());
      events_.status(RunPhase::shear, sys_.time(), static_cast<double>(k) / static_cast<double>(n_steps));
    }
    events_.shear_step(k, sys_.time());
  }
  events_.phase_ended(RunPhase::shear);
  for (const auto& o : observers_)
    if (o->stop()) events_.stopped_stationary(o->stopped_at(), o->stop_reason());
  const double wall = shear_wall();
  const double psps =
      wall > 0 ? static_cast<double>(n_particles) * static_cast<double>(steps_done) / wall : 0.0;

  write(record, steps_done, wall, psps);
  record.commit();
  // The run is complete: its checkpoints are of no further use.
  std::error_code rm_ec;
  fs::remove(ckpt_file_, rm_ec);
  fs::remove(previous_checkpoint(ckpt_file_), rm_ec);
  for (const auto& o : observers_) o->write_beside(setup_.out_dir);
  return {out_file, steps_done, n_particles, wall, psps};
}

void Driver::write(RunRecord& record, long steps_done, double wall, double psps) {
  const auto end_time = std::chrono::system_clock::now();
  record.write_scene(scene_.text);
  std::error_code ec;
  const fs::path scene_abs = fs::absolute(setup_.scene_file, ec);
  RunRecord::Provenance prov;
  prov.seed = static_cast<std::int64_t>(scene_.seed);
  prov.run_id = setup_.run_id;
  prov.threads = sys_.threads();
  prov.host = host_name();
  prov.start_time = first_start_;
  prov.attempts = attempt_;
  prov.end_time = iso_utc(end_time);
  prov.scene_file = ec ? setup_.scene_file : scene_abs.string();
  prov.command_line = setup_.command_line;
  record.write_provenance(prov);

  TimestepBound bound = stability_bound(scene_);
  if (scene_.cell) {
    const CellSpec& c = *scene_.cell;
    const TimestepBound pour = bound;
    bound = stability_bound(scene_, c.v_shear);
    record.write_deposition({c.deposition_dt, pour.bound, dep_.duration, dep_.steps, dep_.settled,
                             dep_.last.rms_speed, dep_.last.height_drift, c.until_rms_speed,
                             c.until_height_drift, dep_.last.kinetic_energy, dep_wall_});
    record.write_cell({n_particles_, scene_.glued_a.size() + scene_.glued_b.size(), c.v_shear,
                       scene_.domain_max.x, scene_.domain_max.y});
  }
  RunRecord::Derived derived{bound.bound, bound.limit, bound.t_c_min, bound.speed, scene_.dt,
                              setup_.n_steps, {}};
  for (const auto& m : scene_.materials) derived.damping_an.emplace_back(m.name, m.damping_an);
  record.write_derived(derived);
  record.write_stats({steps_done, sys_.time(), wall, psps, n_particles_});
  for (const auto& o : observers_) o->write(record, sys_);
}

}  // namespace

RunSummary run_scene(const Scene& scene, System& sys, const RunSetup& setup, RunEvents& events) {
  return Driver(scene, sys, setup, events).run();
}

}  // namespace wetdem
