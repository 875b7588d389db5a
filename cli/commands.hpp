#pragma once
// The subcommands of the `wetdem` binary: each registers its options on the CLI11 app and runs
// after parsing. Exit codes (common/exit_codes.hpp): kExitOk 0 success, kExitError 1 runtime
// error, kExitBadInput 2 bad input (command line or scene), kExitStorage 75 storage fault,
// kExitInterrupted 130 interrupted.
#include <optional>
#include <string>
#include <vector>

#include "common/exit_codes.hpp"

namespace CLI {
class App;
}

namespace wetdem::cli {

using wetdem::kExitBadInput;
using wetdem::kExitError;
using wetdem::kExitInterrupted;
using wetdem::kExitOk;
using wetdem::kExitStorage;

struct RunOptions {
  std::string scene;
  std::string out;
  int threads = 1;
  std::vector<std::string> sets;
  bool quiet = false;
  std::string command_line;  // argv as typed, for the provenance record
  // Checkpoints: DIR/checkpoint.h5 every `checkpoint_every` s of wall time (0: never) and when a
  // signal stops the run; removed once run.h5 is written. --resume continues from it.
  double checkpoint_every = 300;
  bool resume = false;
  bool status_lines = false;  // machine-readable progress on stdout, for the study manager
  std::string expect_id;      // the study's run id: the resolved scene must hash to it
  // No command-line option: for the fuzz targets (tests/fuzz/fuzz_run.cpp), which run every
  // scene they find for its first steps only. When > 0, a cell's deposition stops after at most
  // this many steps (as if at max_duration) and the run after at most this many more.
  long max_steps = 0;
};

// `wetdem run`: cli/run_command.cpp.
CLI::App* add_run_command(CLI::App& app, RunOptions& options);
int run_command(const RunOptions& options);

struct ExportOptions {
  std::string file;
  std::string dataset;  // empty: list the datasets
};

// `wetdem export`: cli/main.cpp.
CLI::App* add_export_command(CLI::App& app, ExportOptions& options);
int export_command(const ExportOptions& options);

struct AccuracyOptions {
  std::string file, out;
  int jobs = 0;
  double checkpoint_every = 300;
  bool table_only = false;
  bool plan = false;  // --plan: list the runs, run and write nothing
};

// `wetdem bench accuracy`: cli/accuracy_command.cpp, a subcommand of bench.
CLI::App* add_accuracy_command(CLI::App& bench, AccuracyOptions& options);
int accuracy_command(const AccuracyOptions& options);

struct BenchOptions {
  std::string scene;
  long steps = 2000;
  double warmup = 0.02;  // s
  int threads = 1;
  std::vector<std::string> sets;
  std::string cache;
  bool no_cache = false;
  long max_steps = 0;  // as RunOptions::max_steps, for a cell's deposition (the fuzz targets)
  AccuracyOptions accuracy;  // `wetdem bench accuracy FILE`
  CLI::App* accuracy_cmd = nullptr;
};

// `wetdem bench`: cli/bench_command.cpp.
CLI::App* add_bench_command(CLI::App& app, BenchOptions& options);
int bench_command(const BenchOptions& options);

struct SnapshotOptions {
  std::string file;
  std::optional<double> time;
  std::string out;
};

// `wetdem snapshot`: cli/snapshot_command.cpp.
CLI::App* add_snapshot_command(CLI::App& app, SnapshotOptions& options);
int snapshot_command(const SnapshotOptions& options);

struct StudyOptions {
  std::string action;  // plan, run, status, results, report
  std::string file, dir, study;
  std::vector<std::string> sets;
  int jobs = 0;  // 0: cores / threads_per_job
  int threads_per_job = 1;
  // submit (batch backends, study/slurm.hpp), worker, collect.
  std::string backend, partition, time, tasks;
  int cpus_per_task = 1, max_parallel = 0, runs_per_task = 1, signal_seconds = 120;
  int index = -1, threads = 1;
  std::vector<std::string> sbatch_args;
  bool dry_run = false;
  double checkpoint_every = 300;
  bool retry_failed = false;
  bool quiet = false;
  std::string out;  // report: the HTML file (default DIR/report/report.html)
  bool repair = false;  // check: mend what can be mended (study/check.hpp)
  std::string run;  // status: only this run id
  bool by_point = false;  // results: one row per point, means over its replicas
  std::string usage;  // the usage line of the subcommand given, for messages about misuse
};

// `wetdem study`: cli/study_command.cpp.
CLI::App* add_study_command(CLI::App& app, StudyOptions& options);
int study_command(const StudyOptions& options);

// "wetdem run 'a b'": argv joined with POSIX shell quoting where a word needs it.
std::string shell_join(int argc, const char* const* argv);

// "Usage: wetdem study status [OPTIONS] dir" and a line that points to --help, for messages
// about misuse (exit code 2).
std::string usage_lines(const CLI::App& command);

}  // namespace wetdem::cli
