#pragma once
// Running a study on this machine: the study directory, the catalogue entries of its runs, and a
// local scheduler that runs them as `wetdem run` worker processes, several at once.
//
// Study directory (DIR):
//   DIR/catalogue.sqlite      the catalogue (db/catalogue.hpp); only managers write it
//   DIR/runs/<id>/scene.toml  the run's fully resolved scene (what the worker runs)
//   DIR/runs/<id>/run.h5      the run file, once the run has finished (db/run_file.hpp)
//   DIR/runs/<id>/checkpoint.h5  its last checkpoint while it is unfinished, and the one before
//                                it, checkpoint.prev.h5 (db/checkpoint.hpp)
//   DIR/runs/<id>/log.txt     the worker's messages, all attempts
//   DIR/runs/<id>/lock        held (flock) by the manager running it
//   DIR/runs/<id>/worker.status  what batch workers did with it (study/slurm.hpp)
//
// A run is claimed by taking its lock without waiting and re-reading its state: two managers on
// one study never run the same run at once, and a finished run is never run again. A manager
// killed with SIGKILL takes its workers with it (PR_SET_PDEATHSIG) and its locks vanish with it;
// the next manager finds such runs "running" with no lock holder, records them as interrupted and
// resumes them from their checkpoints, bit-identically for the same thread count. A run that a
// batch worker (study/slurm.hpp) finished or left is folded into the catalogue before it is run.
#include <cstdint>
#include <string>
#include <vector>

#include "study/study_file.hpp"

namespace wetdem {

struct CampaignOptions {
  std::string study_file;
  std::vector<std::string> sets;  // study / scene overrides (load_study)
  std::string dir;                // default: ./<study name>
  int jobs = 0;                   // runs at once; 0: cores / threads_per_job
  int threads_per_job = 1;
  bool retry_failed = false;
  double checkpoint_every = 300;  // s of wall time
  bool quiet = false;
  std::string wetdem_exe;         // the worker binary (default: this one)
};

// The default study directory of a study: ./<name>.
std::string default_study_dir(const StudySpec& spec);

// Registers the study and its runs in DIR's catalogue and writes each new run's scene.toml.
// Returns the number of runs that were not in the catalogue before.
int register_study(const StudySpec& spec, const std::vector<RunPlan>& plans, const std::string& dir);

// Runs every pending, interrupted (and with retry_failed, failed) run of the study. Returns the
// exit code: 0 when every run is done, 1 when some failed, 130 when stopped by a signal, 75 when
// stopped by a storage fault (a run's files or the catalogue could not be written: the runs are
// left interrupted with their last good checkpoints; running it again resumes).
int run_campaign(const CampaignOptions& options);

// Whether some process holds the run's lock (it is being run now).
bool run_is_locked(const std::string& dir, const std::string& id);

// Shared with the batch backends (study/slurm.hpp).
// The run's lock (DIR/runs/<id>/lock), taken without waiting: its descriptor (closing it releases
// the lock), or -1 if another process holds it.
int try_lock_run(const std::string& dir, const std::string& id);
// `text` written to path + ".tmp" and renamed to `path`.
void write_file_atomic(const std::string& path, const std::string& text);
// The last non-empty line of a worker's log (its error message when it failed), or "no message".
std::string last_log_line(const std::string& log);
std::string host_name();

// Starts `exe run DIR/runs/<id>/scene.toml --out DIR/runs/<id> --threads T --checkpoint-every S
// --resume --status-lines --expect-id <id>` as a child that dies with this process (SIGKILL
// included: no orphan keeps computing a run whose lock is gone). Its stdout (status lines) is
// the returned pipe; its stderr goes to the run's log.txt after `log_header`.
struct SpawnedRun {
  int pid = -1;
  int out_fd = -1;  // read end of the child's stdout, close-on-exec
};
SpawnedRun spawn_run_worker(const std::string& exe, const std::string& dir, const std::string& id,
                            int threads, double checkpoint_every, const std::string& log_header);

}  // namespace wetdem
