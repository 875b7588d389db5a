#pragma once
// The SQLite catalogue of a study directory (DIR/catalogue.sqlite): the studies, their runs, each
// run's state and attempts, and the runs' scalar results. Only the study manager writes it (the
// workers write their own run files); several managers may share it: WAL mode, a busy timeout and
// one transaction per change.
//
// Schema (version 3):
//   meta(key PRIMARY KEY, value)                      schema_version
//   studies(name PRIMARY KEY, file, text, convention, created, updated, scene_keys)
//     scene_keys: the study's swept scene keys (its scene columns), one per line ("" or NULL: none)
//   runs(id PRIMARY KEY, scene_text, canonical, bond, gamma, rho_p, v_shear, damping_an, seed,
//        replica, particles, estimated_particle_steps, status, attempts, failure, phase, sim_time,
//        progress, updated, started, finished, wall_seconds, host, threads, wetdem_version,
//        git_commit, checkpoint_phase, checkpoint_time, slurm_job, throughput)
//     status: pending | running | done | failed | interrupted (stopped by a signal, resumable)
//     slurm_job: "JOBID_INDEX", the Slurm array task the run was last submitted to (NULL: never)
//     throughput: particle-steps per second of wall time of its running attempt, as its manager
//       measured it from the worker's status lines (NULL: not measured)
//   run_scene(run_id, key, value, PRIMARY KEY(run_id, key))
//     the run's value of each swept scene key of the studies that list it, as text ("[10, 24, 12]")
//   study_runs(study, run_id, point, PRIMARY KEY(study, run_id))     runs may serve many studies
//   attempts(run_id, attempt, host, pid, threads, started, ended, outcome, message, resumed_from,
//            slurm_job, worker_attempt, PRIMARY KEY(run_id, attempt))
//     resumed_from: simulated time of the checkpoint; slurm_job, worker_attempt: for an attempt
//     made by a batch worker, its array task and its number in runs/<id>/worker.status
//   results(run_id, key, value, PRIMARY KEY(run_id, key))           scalar results of done runs
//
// Older versions are migrated in place on open (ALTER TABLE ... ADD COLUMN, CREATE TABLE): 1 had
// no slurm_job, no worker_attempt; 2 no scene_keys, no throughput, no run_scene. A catalogue of a
// newer version than this wetdem's is refused.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace wetdem {

struct CatalogueRun {
  std::string id, scene_text, canonical;
  double bond = 0, gamma = 0, rho_p = 0, v_shear = 0, damping_an = 0;
  std::int64_t seed = 0, replica = 0, particles = 0;
  double estimated_particle_steps = 0;
  // State, filled when read back.
  std::string status = "pending", failure, phase, updated, started, finished, host, wetdem_version,
              git_commit;
  std::int64_t attempts = 0, threads = 0, point = 0;
  double sim_time = 0, progress = 0, wall_seconds = 0;
  std::string checkpoint_phase;  // of the run's last checkpoint ("" if none)
  double checkpoint_time = -1;   // its simulated time
  std::string slurm_job;         // "JOBID_INDEX" of its last Slurm submission ("" if none)
  double throughput = 0;         // particle-steps/s of its running attempt (0: not measured)
  std::map<std::string, std::string> scene;  // swept scene key -> its value in this run
};

struct CatalogueStudy {
  std::string name, file, text, convention, created, updated;
  std::vector<std::string> scene_keys;  // its swept scene keys, in column order
};

struct CatalogueAttempt {
  std::string run_id;
  std::int64_t attempt = 0, pid = 0, threads = 0;
  std::string host, started, ended, outcome, message;
  double resumed_from = -1;  // -1: started from the beginning
  std::string slurm_job;     // the batch worker's array task ("" for a local manager's attempt)
  std::int64_t worker_attempt = 0;  // its number in runs/<id>/worker.status (0: local)
};

class Catalogue {
 public:
  // Opens (creating if needed) the catalogue at `path` and its schema. Throws std::runtime_error
  // naming the file on failure.
  static Catalogue open(const std::string& path);
  Catalogue(Catalogue&&) noexcept;
  Catalogue& operator=(Catalogue&&) noexcept;
  ~Catalogue();

  void upsert_study(const std::string& name, const std::string& file, const std::string& text,
                    const std::string& convention, const std::vector<std::string>& scene_keys = {});
  // Adds the run unless its id is already there (same physics: the old run stands) and lists it
  // under `study` as point `point`; its scene values (run.scene) are added to those it has.
  // Returns true if the run is new.
  bool add_run(const std::string& study, std::int64_t point, const CatalogueRun& run);

  std::vector<std::string> studies() const;
  // A study's record: its file's path and text as registered, its Bond convention statement.
  std::optional<CatalogueStudy> study(const std::string& name) const;
  // The runs of a study in point order (all runs when `study` is empty).
  std::vector<CatalogueRun> runs(const std::string& study = {}) const;
  std::optional<CatalogueRun> run(const std::string& id) const;

  // A new attempt of run `id`: status running, attempts + 1, throughput not yet measured.
  // Returns the attempt number.
  std::int64_t begin_attempt(const std::string& id, const std::string& host, std::int64_t pid,
                             int threads, double resumed_from, const std::string& version,
                             const std::string& commit);
  // `throughput`: particle-steps per second of the running attempt (< 0: leave as it is).
  void update_progress(const std::string& id, const std::string& phase, double sim_time,
                       double fraction, double throughput = -1);
  // The worker wrote a checkpoint (phase deposition or shear, at simulated time `sim_time`).
  void note_checkpoint(const std::string& id, const std::string& phase, double sim_time);
  // Ends an attempt: outcome done, failed or interrupted (also the run's new status).
  void end_attempt(const std::string& id, std::int64_t attempt, const std::string& outcome,
                   const std::string& message, double wall_seconds);
  // A run found "running" whose process is gone (killed): interrupted, its attempt closed.
  void mark_stale(const std::string& id, const std::string& message);
  // What the worker of a running attempt said of where it started: the simulated time of the
  // checkpoint it resumed from (-1: the beginning) and, when its checkpoints were damaged, which
  // one it fell back to ("recovery: ..."; "" leaves the message as it is).
  void note_attempt(const std::string& id, std::int64_t attempt, double resumed_from,
                    const std::string& message);
  // A run whose complete, verified run file was found while the catalogue did not say done (its
  // manager was killed between the worker's rename and the record): done with these results, its
  // open attempt closed as done with `message`. One transaction.
  void adopt_run_file(const std::string& id, const std::map<std::string, double>& results,
                      const std::string& message);
  // A done run whose run file is gone or damaged, back to pending so that it is run again: its
  // results are removed and `message` is recorded as the run's failure note until then.
  void reset_run(const std::string& id, const std::string& message);
  // SQLite's PRAGMA integrity_check: "ok", or its findings one per line.
  std::string integrity_check() const;
  // Failed runs back to pending (--retry-failed).
  int reset_failed(const std::string& study);

  void set_results(const std::string& id, const std::map<std::string, double>& results);
  std::map<std::string, double> results(const std::string& id) const;
  std::vector<CatalogueAttempt> attempts(const std::string& id) const;

  // Batch backends (study/slurm.hpp). The run was submitted as array task `job` ("JOBID_INDEX").
  void set_slurm_job(const std::string& id, const std::string& job);
  // An attempt a batch worker reported in runs/<id>/worker.status (a.worker_attempt its number
  // there): added as the run's next attempt the first time it is seen, updated after. The run
  // takes the attempt's outcome as its status (running, done, failed or interrupted; failed with
  // a.message as the failure), and `wall_seconds` is added to the run's once, when the attempt is
  // first seen ended.
  void record_worker_attempt(const std::string& id, const CatalogueAttempt& a, double wall_seconds,
                             const std::string& version, const std::string& commit);
  // The schema version of the open catalogue (3 after a migration).
  int schema_version() const;

 private:
  struct Impl;
  explicit Catalogue(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace wetdem
