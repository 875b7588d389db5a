#pragma once
// The worker protocol: how a scheduler runs a run of a study directory (study/study_dir.hpp) as a
// `wetdem run` child process, what the child tells it and what its exit means. Every scheduler
// runs its runs through the one pool below: the local manager (study/scheduler.hpp), the Slurm
// worker (study/slurm.hpp, one run at a time) and the accuracy bench (cli/accuracy_command.cpp).
//
// The child: `wetdem run DIR/runs/<id>/scene.toml --out DIR/runs/<id> --threads T
// --checkpoint-every S --resume --status-lines --expect-id <id>`, started so that it dies with its
// scheduler (SIGKILL included: no orphan keeps computing a run whose lock is gone), its stderr
// appended to DIR/runs/<id>/log.txt after a header line, its stdout the status lines:
//   status phase=P t=T fraction=F        progress of the phase (deposition or shear)
//   checkpoint phase=P t=T               a checkpoint was written
//   resumed phase=P t=T                  it resumed from its checkpoint at t
//   recovery resumed_from=T message=M    its newest checkpoint did not verify: M ("recovery: ...")
//                                        says what it fell back to (t = -1: a restart)
//   storage message=M                    it stops on a storage fault (said here too because its
//                                        log may be on the disk that is full)
// One record per line, "KIND key=value ..."; "message=" takes the rest of the line. The child
// writes them in cli/run_command.cpp.
//
// Its exit status (common/exit_codes.hpp) makes the attempt (classify_exit):
//   0                          done (the run file is written; record_finished_run reads it)
//   75 (kExitStorage)          interrupted by a storage fault: nothing replaced, resumable
//   130, or SIGINT / SIGTERM   interrupted by a signal: a checkpoint written first
//   anything else              failed, with the last line of its log
#include <sys/types.h>

#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "study/study_dir.hpp"

namespace wetdem {

class Catalogue;

// "KIND key=value ... [message=free text]": the fields after KIND. Throws std::invalid_argument
// on a field without '='.
std::map<std::string, std::string> parse_fields(const std::string& line);

struct StatusLine {
  std::string kind;
  std::map<std::string, std::string> fields;
  std::string text(const std::string& key) const;  // "" when absent
  double number(const std::string& key) const;     // 0 when absent or not a number
};
// A status line; a malformed one has no fields.
StatusLine parse_status_line(const std::string& line);

// What the exit of a `wetdem run` makes of its attempt.
struct WorkerExit {
  std::string outcome;   // "done", "failed" or "interrupted"
  std::string message;   // why, unless done
  int exit = 0;          // its exit status, 128 + signal when killed by a signal
  bool storage = false;  // interrupted by a storage fault (exit 75)
};
// `storage`: the message of its "storage" line ("" if none: its log's last line is used).
WorkerExit classify_exit(int wstatus, const RunDir& run, const std::string& storage);

// `message`, then "; " and `note` when there is one.
std::string with_note(const std::string& message, const std::string& note);

// Records a finished run: its results read from its run file into the catalogue and its
// progress set to done at its shear time (`t` if it has none). "" when recorded, else why not
// ("finished, but its results cannot be read: ...").
std::string record_finished_run(Catalogue& cat, const std::string& id, const std::string& run_file, double t);

// The last non-empty line of a worker's log (its error message when it failed), or "no message".
std::string last_log_line(const std::string& log);

// --- the pool ------------------------------------------------------------------------------------

// One run being run.
struct PoolRun {
  std::string id;
  pid_t pid = -1;
  int out_fd = -1;   // the child's stdout (status lines)
  int lock_fd = -1;  // the run's lock, held while it runs
  std::chrono::steady_clock::time_point started;
  // From its status lines so far:
  std::string phase = "starting";
  double t = 0, fraction = 0;
  std::string recovery;  // "recovery: ..." when its checkpoints were damaged
  std::string storage;   // the storage fault it stopped on
  std::string buffer;    // a line not yet complete
  bool eof = false;
};

// A run to start: its lock taken by the client (try_lock_run), the pool releases it.
struct PoolStart {
  std::string id;
  int lock_fd = -1;
  std::string log_header;  // the line written to its log before the child's messages
};

// What a scheduler does at each step of the pool.
class PoolClient {
 public:
  virtual ~PoolClient() = default;
  // The next run to start, or none now.
  virtual std::optional<PoolStart> next() = 0;
  // The child has started; false: it must not run (it is killed before it has computed
  // anything and its lock released).
  virtual bool started(PoolRun&) { return true; }
  // Each status line, after the pool has noted its phase, time, recovery and storage fields.
  virtual void line(PoolRun&, const StatusLine&) {}
  // After each batch of lines read from the child.
  virtual void lines_read(PoolRun&) {}
  // The child has exited (its last lines read); its lock is released after this.
  virtual void finished(PoolRun&, const WorkerExit&) = 0;
  // Whether to stop as after a signal (a storage fault): no run is started and the running ones
  // are told to stop.
  virtual bool halt() const { return false; }
  // The running runs are told to stop (SIGTERM: each writes a checkpoint and exits 130);
  // `signal`: the signal that stopped the pool, 0 for halt().
  virtual void stopping(int /*signal*/, const std::vector<PoolRun>& /*running*/) {}
  // After every wait (at most PoolOptions::poll_ms).
  virtual void tick(const std::vector<PoolRun>& /*running*/) {}
};

struct PoolOptions {
  std::string exe;  // the worker binary
  std::string dir;  // the study directory
  int jobs = 1;     // runs at once
  int threads = 1;  // each
  double checkpoint_every = 300;
  int poll_ms = 500;
};

// Runs what the client hands out, `jobs` at a time, until it hands out nothing and none runs.
// While it runs, SIGINT and SIGTERM stop it: no run is started and the running ones are passed
// SIGTERM (Ctrl-C reaches them too, from the same process group); it returns once they have
// exited. Returns the signal that stopped it, or 0.
int run_pool(const PoolOptions& options, PoolClient& client);

}  // namespace wetdem
