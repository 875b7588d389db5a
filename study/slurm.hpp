#pragma once
// Running a study on a Slurm cluster: its runs handed to Slurm as one job array per submission.
//
//   wetdem study submit FILE --backend slurm   registers the study (study/study_dir.hpp), writes
//                                              a batch script and a task list, submits them with
//                                              `sbatch --parsable` and records the array task of
//                                              each run in the catalogue (runs.slurm_job)
//   wetdem study worker DIR --tasks F --index I   one array task: its runs, one after another
//   wetdem study collect DIR                   folds what the workers wrote into the catalogue
//                                              (`study status` and `study submit` do it first)
//
// Files, besides those of study/study_dir.hpp:
//   DIR/slurm/<submission>.sbatch  the batch script (static: the array index picks the line of
//                                  the task list), kept for the record and for resubmitting by hand
//   DIR/slurm/<submission>.tasks   the task list: "INDEX ID [ID ...]" per array task
//   DIR/slurm/submissions.txt      one line per submission: job id, submission, runs, tasks, time
//   DIR/slurm/JOBID_INDEX.out      Slurm's output of each array task (the worker's messages)
//   DIR/runs/<id>/worker.status    what the workers did with the run (study/worker_status.hpp)
//
// Workers never open the catalogue, so SQLite on a shared filesystem never sees writers on
// several hosts: a worker writes only its runs' files, each under a temporary name renamed into
// place. It runs its runs one at a time through the worker pool (study/worker.hpp) and claims a
// run by the same flock as the local scheduler (DIR/runs/<id>/lock), so a run is never run by two
// workers, or by a worker and a local manager, at once; a run whose run.h5 exists is finished and
// never run again. SIGTERM (scancel, Slurm's time limit and the script's
// --signal=B:TERM@S warning) makes the worker pass it on to its `wetdem run`, which writes a
// checkpoint and exits 130; the worker records the attempt as interrupted and starts no other run.
// A worker killed outright (SIGKILL, node failure) leaves its attempt "running" with nobody
// holding the lock: collect records it as interrupted, and the next worker resumes the run from
// its last periodic checkpoint.
//
// Status comes from the run files and the catalogue only (accounting, sacct, is often disabled);
// squeue is asked only which of the runs' array tasks are queued or running.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "study/worker_status.hpp"

namespace wetdem {

class Catalogue;

// One array task per element: the ids of its runs.
using TaskList = std::vector<std::vector<std::string>>;
void write_task_list(const std::string& path, const TaskList& tasks, const std::string& comment);
// The run ids of array task `index`; throws std::runtime_error naming the file if it has none.
std::vector<std::string> read_task(const std::string& path, int index);

struct SbatchSpec {
  std::string study, submission;  // for the job name and the script's header
  std::string dir;                // absolute study directory
  std::string tasks_file;         // absolute
  std::string wetdem_exe;         // absolute: the worker binary, reachable from the nodes
  int tasks = 1;
  int max_parallel = 0;            // array throttle %K (0: none)
  std::string partition, time;     // "" : the cluster's defaults
  int cpus_per_task = 1;           // also the runs' thread count
  double checkpoint_every = 300;   // s of wall time
  int signal_seconds = 120;        // SIGTERM this long before the time limit
  std::vector<std::string> extra;  // further sbatch options, one "#SBATCH" line each
};
std::string sbatch_script(const SbatchSpec& spec);

struct SubmitOptions {
  std::string study_file;
  std::vector<std::string> sets;
  std::string dir;  // default: ./<study name>
  std::string partition, time;
  int cpus_per_task = 1;
  int max_parallel = 0;
  int runs_per_task = 1;
  double checkpoint_every = 300;
  int signal_seconds = 120;
  std::vector<std::string> sbatch_args;
  bool retry_failed = false;
  bool dry_run = false;    // write the script and the task list, submit nothing, change no state
  std::string wetdem_exe;  // default: this binary
  std::string sbatch = "sbatch";
};
// Submits the study's runs that are not done (nor failed, unless retry_failed), nor queued or
// running already. Returns kExitOk, or kExitError when sbatch fails (its message is printed).
int submit_slurm(const SubmitOptions& options);

struct WorkerOptions {
  std::string dir, tasks;
  int index = -1;
  int threads = 1;
  double checkpoint_every = 300;
  std::string wetdem_exe;  // default: this binary
};
// Runs the runs of array task `index`. Returns kExitOk when each is done (or finished or held
// elsewhere), kExitError when some failed, kExitInterrupted when stopped by a signal.
int run_worker(const WorkerOptions& options);

// What squeue says of the runs' array tasks: "JOBID_INDEX" -> state (PENDING, RUNNING, ...).
struct QueueView {
  bool asked = false;      // some run had a Slurm job to ask about
  bool available = false;  // squeue answered
  std::map<std::string, std::string> state;
  // The task's state if it is waiting or running (PENDING, RUNNING, ...), else "".
  std::string active(const std::string& job) const;
};
QueueView query_squeue(const std::vector<std::string>& jobs);

// Folds runs/<id>/worker.status of every run of the catalogue (squeue asked about the running
// attempts' tasks when `queue` is null).
CollectSummary collect_study(const std::string& dir, const QueueView* queue = nullptr);
// The same for one run (fold_worker_status, a task running while squeue says RUNNING).
// `lock_held`: the caller holds the run's lock, so no worker runs it now.
CollectSummary collect_run(Catalogue& cat, const std::string& dir, const std::string& id,
                           const QueueView& queue, bool lock_held = false);

}  // namespace wetdem
