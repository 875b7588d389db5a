#pragma once
// A study directory: where each of its files is, registering a study's runs in it, and the run
// locks.
//
// Study directory (DIR):
//   DIR/catalogue.sqlite      the catalogue (db/catalogue.hpp); only managers write it
//   DIR/runs/<id>/scene.toml  the run's fully resolved scene (what the worker runs)
//   DIR/runs/<id>/run.h5      the run file, once the run has finished (run/run_record.hpp)
//   DIR/runs/<id>/checkpoint.h5  its last checkpoint while it is unfinished, and the one before
//                                it, checkpoint.prev.h5 (db/checkpoint.hpp)
//   DIR/runs/<id>/log.txt     the worker's messages, all attempts
//   DIR/runs/<id>/lock        held (flock) by the process running it
//   DIR/runs/<id>/worker.status  what batch workers did with it (study/worker_status.hpp)
//   DIR/slurm/                the Slurm backend's scripts and task lists (study/slurm.hpp)
// The accuracy bench's directory (study/accuracy.hpp) has the runs/ part only.
#include <filesystem>
#include <string>
#include <vector>

namespace wetdem {

struct StudySpec;
struct RunPlan;

// The files of one run, DIR/runs/<id>/.
struct RunDir {
  std::filesystem::path path;
  std::filesystem::path scene() const { return path / "scene.toml"; }
  std::filesystem::path run_file() const { return path / "run.h5"; }
  std::filesystem::path checkpoint() const { return path / "checkpoint.h5"; }
  std::filesystem::path log() const { return path / "log.txt"; }
  std::filesystem::path lock() const { return path / "lock"; }
  std::filesystem::path worker_status() const { return path / "worker.status"; }
};

struct StudyDir {
  std::filesystem::path path;
  StudyDir() = default;
  explicit StudyDir(std::filesystem::path p) : path(std::move(p)) {}
  std::filesystem::path catalogue() const { return path / "catalogue.sqlite"; }
  std::filesystem::path runs() const { return path / "runs"; }
  RunDir run(const std::string& id) const { return {runs() / id}; }
  std::filesystem::path slurm() const { return path / "slurm"; }
};

// The default study directory of a study: ./<name>.
std::string default_study_dir(const StudySpec& spec);

// Registers the study and its runs in DIR's catalogue and writes each new run's scene.toml.
// Returns the number of runs that were not in the catalogue before.
int register_study(const StudySpec& spec, const std::vector<RunPlan>& plans, const std::string& dir);

// A run is claimed by taking its lock without waiting and re-reading its state: two processes
// never run the same run at once. The lock (DIR/runs/<id>/lock): its descriptor (closing it
// releases the lock), or -1 if another process holds it.
int try_lock_run(const std::string& dir, const std::string& id);
// Whether some process holds the run's lock (it is being run now).
bool run_is_locked(const std::string& dir, const std::string& id);

}  // namespace wetdem
