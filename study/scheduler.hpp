#pragma once
// Running a study on this machine (`wetdem study run`): the local manager, which runs the study's
// runs as `wetdem run` workers, several at once, through the worker pool (study/worker.hpp), and
// records each attempt in the study directory's catalogue (study/study_dir.hpp).
//
// A run is claimed by taking its lock without waiting and re-reading its state: two managers on
// one study never run the same run at once, and a finished run is never run again. A manager
// killed with SIGKILL takes its workers with it (PR_SET_PDEATHSIG) and its locks vanish with it;
// the next manager finds such runs "running" with no lock holder, records them as interrupted and
// resumes them from their checkpoints, bit-identically for the same thread count. A run that a
// batch worker (study/slurm.hpp) finished or left is folded into the catalogue before it is run
// (study/worker_status.hpp).
#include <string>
#include <vector>

#include "study/study_dir.hpp"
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

// Runs every pending, interrupted (and with retry_failed, failed) run of the study. Returns the
// exit code (common/exit_codes.hpp): kExitOk when every run is done, kExitError when some failed,
// kExitInterrupted when stopped by a signal, kExitStorage when stopped by a storage fault (a
// run's files or the catalogue could not be written: the runs are left interrupted with their
// last good checkpoints; running it again resumes).
int run_campaign(const CampaignOptions& options);

}  // namespace wetdem
