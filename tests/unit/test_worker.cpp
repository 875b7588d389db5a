// The worker protocol (study/worker.hpp): status lines parsed as `wetdem run --status-lines`
// writes them, each exit status classified as the schedulers record it, and the pool run on a
// stand-in worker (a shell script that writes status lines and exits as told): the lines reach
// the client in order, at most `jobs` run at once, every outcome is classified, each run's lock
// is released once the client has recorded it, a run the client refuses is killed before it
// runs, and SIGTERM to the pool reaches the workers.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "common/exit_codes.hpp"
#include "study/study_dir.hpp"
#include "study/worker.hpp"

namespace fs = std::filesystem;
using namespace wetdem;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("wetdem_worker_" + std::to_string(getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// The wait status of a child that exits with `code`, or kills itself with `sig`.
int wait_status(int code, int sig = 0) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (sig) {
      signal(sig, SIG_DFL);
      raise(sig);
    }
    _exit(code);
  }
  int ws = 0;
  waitpid(pid, &ws, 0);
  return ws;
}

}  // namespace

TEST(Worker, StatusLinesAreParsedAsTheRunWritesThem) {
  const StatusLine s = parse_status_line("status phase=shear t=0.0125 fraction=0.250000");
  EXPECT_EQ(s.kind, "status");
  EXPECT_EQ(s.text("phase"), "shear");
  EXPECT_DOUBLE_EQ(s.number("t"), 0.0125);
  EXPECT_DOUBLE_EQ(s.number("fraction"), 0.25);
  EXPECT_EQ(s.text("absent"), "");
  EXPECT_EQ(s.number("absent"), 0.0);
  // message= takes the rest of the line, blanks and '=' included.
  const StatusLine r = parse_status_line("recovery resumed_from=-1 message=recovery: a=b c; restarted");
  EXPECT_EQ(r.kind, "recovery");
  EXPECT_DOUBLE_EQ(r.number("resumed_from"), -1.0);
  EXPECT_EQ(r.text("message"), "recovery: a=b c; restarted");
  // A field without '=': the line has no fields (and parse_fields says why).
  EXPECT_TRUE(parse_status_line("status phase").fields.empty());
  EXPECT_THROW(parse_fields("status phase"), std::invalid_argument);
}

TEST(Worker, ExitStatusesAreClassifiedOnce) {
  const fs::path dir = temp_dir("classify");
  const RunDir run{dir / "runs" / "r1"};
  fs::create_directories(run.path);
  EXPECT_EQ(last_log_line(run.log().string()), "no message");
  std::ofstream(run.log()) << "=== attempt 1 ===\nwetdem: the last word\n\n";
  EXPECT_EQ(last_log_line(run.log().string()), "wetdem: the last word");

  WorkerExit x = classify_exit(wait_status(kExitOk), run, "");
  EXPECT_EQ(x.outcome, "done");
  EXPECT_EQ(x.message, "");
  EXPECT_EQ(x.exit, 0);
  x = classify_exit(wait_status(kExitStorage), run, "");
  EXPECT_EQ(x.outcome, "interrupted");
  EXPECT_TRUE(x.storage);
  EXPECT_EQ(x.message, "storage: wetdem: the last word");
  x = classify_exit(wait_status(kExitStorage), run, "run.h5.tmp: No space left on device");
  EXPECT_EQ(x.message, "storage: run.h5.tmp: No space left on device");  // its status line first
  x = classify_exit(wait_status(kExitInterrupted), run, "");
  EXPECT_EQ(x.outcome, "interrupted");
  EXPECT_FALSE(x.storage);
  EXPECT_EQ(x.message, "stopped by a signal");
  x = classify_exit(wait_status(0, SIGTERM), run, "");
  EXPECT_EQ(x.outcome, "interrupted");
  EXPECT_EQ(x.exit, 128 + SIGTERM);
  x = classify_exit(wait_status(kExitBadInput), run, "");
  EXPECT_EQ(x.outcome, "failed");
  EXPECT_EQ(x.message, "exit 2: wetdem: the last word");
  x = classify_exit(wait_status(0, SIGKILL), run, "");
  EXPECT_EQ(x.outcome, "failed");
  EXPECT_EQ(x.exit, 128 + SIGKILL);
  EXPECT_EQ(x.message, "killed by signal 9: wetdem: the last word");

  EXPECT_EQ(with_note("stopped by a signal", ""), "stopped by a signal");
  EXPECT_EQ(with_note("", "recovery: x"), "recovery: x");
  EXPECT_EQ(with_note("exit 1: y", "recovery: x"), "exit 1: y; recovery: x");
}

namespace {

// Records what the pool tells it; the runs' ids name what the stand-in worker does.
class Recorder : public PoolClient {
 public:
  Recorder(std::string dir, std::vector<std::string> ids) : dir_(std::move(dir)), ids_(std::move(ids)) {}
  std::optional<PoolStart> next() override {
    if (next_ == ids_.size()) return std::nullopt;
    const std::string id = ids_[next_++];
    const int fd = try_lock_run(dir_, id);
    EXPECT_GE(fd, 0);
    return PoolStart{id, fd, "=== test ===\n"};
  }
  bool started(PoolRun& r) override {
    if (r.id == refuse_) return false;
    ++running_;
    max_running_ = std::max(max_running_, running_);
    EXPECT_TRUE(run_is_locked(dir_, r.id));
    return true;
  }
  void line(PoolRun& r, const StatusLine& l) override { lines_[r.id].push_back(l.kind + " " + l.text("t")); }
  void finished(PoolRun& r, const WorkerExit& x) override {
    --running_;
    outcome_[r.id] = x.outcome + (x.message.empty() ? "" : ": " + x.message);
    last_[r.id] = {r.phase, r.t, r.fraction};
    recovery_[r.id] = r.recovery;
    EXPECT_TRUE(run_is_locked(dir_, r.id));  // released after this
  }
  void stopping(int signal, const std::vector<PoolRun>&) override { signal_ = signal; }

  std::string dir_;
  std::vector<std::string> ids_;
  std::size_t next_ = 0;
  std::string refuse_;  // started() says no: the pool kills it before it runs
  int running_ = 0, max_running_ = 0, signal_ = -1;
  std::map<std::string, std::vector<std::string>> lines_;
  std::map<std::string, std::string> outcome_, recovery_;
  struct Last {
    std::string phase;
    double t, fraction;
  };
  std::map<std::string, Last> last_;
};

// A stand-in for `wetdem run SCENE --out DIR ... --expect-id ID`: status lines, then an exit by
// the run's id ("ok", "storage", "fail"; "wait": until SIGTERM, then 130).
std::string stand_in(const fs::path& dir) {
  const fs::path exe = dir / "fake_wetdem.sh";
  std::ofstream(exe) << R"(#!/bin/sh
id=$(basename "$4")
echo "status phase=deposition t=0.001 fraction=0.5"
echo "checkpoint phase=deposition t=0.002"
echo "recovery resumed_from=-1 message=recovery: checkpoint.h5 does not verify; restarted from the beginning"
echo "status phase=shear t=0.01 fraction=0.25"
case $id in
  ok) exit 0 ;;
  storage) echo "storage message=run.h5.tmp: No space left on device"; exit 75 ;;
  fail) echo "wetdem: bad things" >&2; exit 1 ;;
  wait) trap 'exit 130' TERM; touch "$4/waiting"; while :; do sleep 0.05; done ;;
esac
)";
  fs::permissions(exe, fs::perms::owner_all);
  return exe.string();
}

}  // namespace

TEST(Worker, PoolRunsTheRunsThroughTheProtocol) {
  const fs::path dir = temp_dir("pool");
  const std::vector<std::string> ids{"ok", "storage", "fail", "wait"};
  for (const auto& id : ids) fs::create_directories(StudyDir(dir).run(id).path);
  PoolOptions o;
  o.exe = stand_in(dir);
  o.dir = dir.string();
  o.jobs = 2;
  o.poll_ms = 50;
  Recorder rec(dir.string(), ids);
  rec.refuse_ = "wait";  // it would wait forever
  EXPECT_EQ(run_pool(o, rec), 0);
  EXPECT_FALSE(rec.outcome_.count("wait"));
  EXPECT_FALSE(run_is_locked(dir.string(), "wait"));
  EXPECT_EQ(rec.max_running_, 2);
  EXPECT_EQ(rec.signal_, -1);  // never stopped
  for (const std::string id : {"ok", "storage", "fail"}) {
    std::vector<std::string> lines{"status 0.001", "checkpoint 0.002", "recovery ", "status 0.01"};
    if (id == "storage") lines.push_back("storage ");
    EXPECT_EQ(rec.lines_[id], lines) << id;
    EXPECT_EQ(rec.last_[id].phase, "shear");
    EXPECT_DOUBLE_EQ(rec.last_[id].t, 0.01);
    EXPECT_DOUBLE_EQ(rec.last_[id].fraction, 0.25);
    EXPECT_EQ(rec.recovery_[id], "recovery: checkpoint.h5 does not verify; restarted from the beginning");
    EXPECT_FALSE(run_is_locked(dir.string(), id)) << id;
    std::ifstream log(StudyDir(dir).run(id).log());
    std::string first;
    std::getline(log, first);
    EXPECT_EQ(first, "=== test ===");
  }
  EXPECT_EQ(rec.outcome_["ok"], "done");
  EXPECT_EQ(rec.outcome_["storage"], "interrupted: storage: run.h5.tmp: No space left on device");
  EXPECT_EQ(rec.outcome_["fail"], "failed: exit 1: wetdem: bad things");
}

TEST(Worker, SigtermToThePoolStopsItsWorkers) {
  const fs::path dir = temp_dir("stop");
  fs::create_directories(StudyDir(dir).run("wait").path);
  PoolOptions o;
  o.exe = stand_in(dir);
  o.dir = dir.string();
  o.poll_ms = 50;
  // The signal is sent once the worker is waiting for it (its file is there), by construction.
  class Stopper : public Recorder {
   public:
    using Recorder::Recorder;
    void tick(const std::vector<PoolRun>& running) override {
      if (!sent_ && !running.empty() && fs::exists(StudyDir(dir_).run("wait").path / "waiting")) {
        sent_ = true;
        kill(getpid(), SIGTERM);
      }
    }
    bool sent_ = false;
  } rec(dir.string(), {"wait"});
  EXPECT_EQ(run_pool(o, rec), SIGTERM);
  EXPECT_EQ(rec.signal_, SIGTERM);
  EXPECT_EQ(rec.outcome_["wait"], "interrupted: stopped by a signal");
  EXPECT_FALSE(run_is_locked(dir.string(), "wait"));
}
