#pragma once
// runs/<id>/worker.status: what batch workers (study/slurm.hpp) did with a run, written by the
// worker (which never opens the catalogue) and folded into the catalogue by the managers: `study
// collect`, `status` and `submit`, and the local manager before it runs the run.
//
// One line per record, "KIND key=value ... [message=free text]" (the field syntax of the status
// lines, study/worker.hpp):
//   checkpoint phase=P t=T                 the run's last checkpoint a worker saw written
//   progress phase=P t=T fraction=F        the last status line of the running attempt
//   attempt n=N outcome=O job=J host=H pid=P threads=M started=S ended=E wall=W resumed_from=R
//           exit=X version=V commit=C message=...
// outcome: running, done, failed or interrupted; job: "JOBID_INDEX" ("-" outside Slurm);
// exit: the `wetdem run` exit status (-1 while running, 128 + signal when killed by a signal).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace wetdem {

class Catalogue;

struct WorkerAttempt {
  std::int64_t n = 0;
  std::string outcome = "running", job = "-", host, started, ended, version, commit, message;
  std::int64_t pid = 0, threads = 1, exit = -1;
  double wall = 0, resumed_from = -1;
};

struct WorkerStatus {
  std::string checkpoint_phase;
  double checkpoint_time = -1;
  std::string phase;
  double t = 0, fraction = 0;
  std::vector<WorkerAttempt> attempts;
};

// An absent file reads as an empty status; a malformed line throws std::runtime_error naming it.
WorkerStatus read_worker_status(const std::string& path);
// Written under path + ".tmp" and renamed into place.
void write_worker_status(const std::string& path, const WorkerStatus& status);

// A message on one line (newlines as blanks).
std::string one_line(const std::string& text);

// The message of an attempt whose worker died without a word (its lock went with it).
inline constexpr const char* kStaleWorkerMessage =
    "the process running it disappeared (killed: scancel, time limit, node failure); "
    "resumes from its checkpoint";

struct CollectSummary {
  int runs = 0;                               // runs with a worker.status
  int folded = 0;                             // attempts recorded or updated
  int done = 0, failed = 0, interrupted = 0;  // of those attempts, the ended ones
};
// Whether the batch task `job` ("JOBID_INDEX") still runs (for an attempt whose lock is free: on
// a filesystem whose locks the nodes do not share, the batch system is what tells).
using TaskRunning = std::function<bool(const std::string& job)>;
// Folds DIR/runs/<id>/worker.status into the catalogue: new and ended attempts recorded (a done
// one with its results, record_finished_run), a running attempt nobody runs any more recorded as
// interrupted, the last checkpoint and progress noted. `lock_held`: the caller holds the run's
// lock, so no worker runs it now.
CollectSummary fold_worker_status(Catalogue& cat, const std::string& dir, const std::string& id,
                                  const TaskRunning& task_running, bool lock_held = false);

}  // namespace wetdem
