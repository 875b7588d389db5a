#include "study/slurm.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "common/atomic_file.hpp"
#include "common/exit_codes.hpp"
#include "common/host.hpp"
#include "common/utc.hpp"
#include "db/catalogue.hpp"
#include "study/study_dir.hpp"
#include "study/study_file.hpp"
#include "study/worker.hpp"
#include "wetdem/version.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

// Single quotes for a shell word.
std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

std::string self_exe() { return fs::read_symlink("/proc/self/exe").string(); }

// A command's standard output and exit status (127: it could not be run).
std::pair<std::string, int> capture(const std::vector<std::string>& argv) {
  int out[2];
  if (pipe2(out, O_CLOEXEC) != 0)
    throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    dup2(out[1], STDOUT_FILENO);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execvp(args[0], args.data());
    _exit(127);
  }
  ::close(out[1]);
  std::string text;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(out[0], buf, sizeof buf);
    if (n > 0) {
      text.append(buf, static_cast<std::size_t>(n));
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      break;
    }
  }
  ::close(out[0]);
  int ws = 0;
  while (waitpid(pid, &ws, 0) < 0 && errno == EINTR) {
  }
  return {text, WIFEXITED(ws) ? WEXITSTATUS(ws) : 128 + WTERMSIG(ws)};
}

// The run's lock. Another process's probe (run_is_locked) holds it for an instant: a few tries
// tell that from a process running the run.
int lock_run(const std::string& dir, const std::string& id) {
  for (int k = 0; k < 5; ++k) {
    const int fd = try_lock_run(dir, id);
    if (fd >= 0) return fd;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return -1;
}

}  // namespace

// --- task list and batch script ------------------------------------------------------------------

void write_task_list(const std::string& path, const TaskList& tasks, const std::string& comment) {
  std::string out =
      "# " + one_line(comment) + "\n# array index, then the run ids of that array task\n";
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    out += std::to_string(i);
    for (const auto& id : tasks[i]) out += " " + id;
    out += "\n";
  }
  write_file_atomic(path, out);
}

std::vector<std::string> read_task(const std::string& path, int index) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot read the task list", path));
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    int i = -1;
    if (!(ss >> i)) throw std::runtime_error(fmt::format("{}: bad line '{}'", path, line));
    if (i != index) continue;
    std::vector<std::string> ids;
    for (std::string id; ss >> id;) ids.push_back(id);
    return ids;
  }
  throw std::runtime_error(fmt::format("{}: no array task {}", path, index));
}

std::string sbatch_script(const SbatchSpec& s) {
  std::string out = "#!/bin/bash\n";
  out += fmt::format(
      "# wetdem study {}, submission {}: {} array task(s), written by wetdem {} (git {}).\n"
      "# Array task I runs the runs on line I of the task list, one after another, with `wetdem "
      "study\n"
      "# worker`, which writes only the runs' own files (never the catalogue); `wetdem study "
      "collect\n"
      "# {}` folds them into the catalogue. SIGTERM ({} s before the time limit, scancel) makes "
      "the\n"
      "# running run write a checkpoint and stop; resubmitting the study resumes it.\n",
      s.study, s.submission, s.tasks, kVersion, kGitCommit, s.dir, s.signal_seconds);
  out += fmt::format("#SBATCH --job-name=wetdem-{}\n", s.study);
  out += fmt::format("#SBATCH --array=0-{}{}\n", s.tasks - 1,
                     s.max_parallel > 0 ? fmt::format("%{}", s.max_parallel) : "");
  out += "#SBATCH --ntasks=1\n";
  out += fmt::format("#SBATCH --cpus-per-task={}\n", s.cpus_per_task);
  if (!s.partition.empty()) out += fmt::format("#SBATCH --partition={}\n", s.partition);
  if (!s.time.empty()) out += fmt::format("#SBATCH --time={}\n", s.time);
  // B: the signal goes to the batch shell only, which is the worker (exec below); the worker
  // passes it on to its run.
  out += fmt::format("#SBATCH --signal=B:TERM@{}\n", s.signal_seconds);
  out += fmt::format("#SBATCH --output={}/slurm/%A_%a.out\n", s.dir);
  out += fmt::format("#SBATCH --chdir={}\n", s.dir);
  for (const auto& e : s.extra) out += fmt::format("#SBATCH {}\n", e);
  out += fmt::format(
      "exec {} study worker {} --tasks {} --index \"$SLURM_ARRAY_TASK_ID\" --threads {} "
      "--checkpoint-every {}\n",
      shell_quote(s.wetdem_exe), shell_quote(s.dir), shell_quote(s.tasks_file), s.cpus_per_task,
      s.checkpoint_every);
  return out;
}

// --- squeue ----------------------------------------------------------------------------------

std::string QueueView::active(const std::string& job) const {
  const auto it = state.find(job);
  if (it == state.end()) return {};
  static const std::set<std::string> kActive{
      "PENDING",   "RUNNING",      "CONFIGURING", "COMPLETING", "REQUEUED", "RESIZING",
      "SUSPENDED", "REQUEUE_HOLD", "REQUEUE_FED", "SIGNALING",  "STAGE_OUT"};
  return kActive.count(it->second) ? it->second : std::string();
}

QueueView query_squeue(const std::vector<std::string>& jobs) {
  QueueView q;
  std::set<std::string> arrays;  // array job ids
  for (const auto& j : jobs) {
    if (j.empty() || j == "-") continue;
    arrays.insert(j.substr(0, j.find('_')));
  }
  if (arrays.empty()) return q;
  q.asked = true;
  std::string list;
  for (const auto& a : arrays) list += (list.empty() ? "" : ",") + a;
  // -r: one line per array task, pending ones included. A single job id squeue no longer knows
  // is an error (exit 1): none of it is queued.
  const auto [out, rc] = capture({"squeue", "-h", "-r", "-o", "%i|%T", "-j", list});
  if (rc == 127) return q;
  q.available = true;
  if (rc != 0) return q;
  std::istringstream ss(out);
  for (std::string line; std::getline(ss, line);) {
    const auto bar = line.find('|');
    if (bar == std::string::npos) continue;
    q.state[line.substr(0, bar)] = line.substr(bar + 1);
  }
  return q;
}

// --- collect ---------------------------------------------------------------------------------

CollectSummary collect_run(Catalogue& cat, const std::string& dir, const std::string& id,
                           const QueueView& queue, bool lock_held) {
  return fold_worker_status(
      cat, dir, id, [&](const std::string& job) { return queue.active(job) == "RUNNING"; }, lock_held);
}

CollectSummary collect_study(const std::string& dir, const QueueView* queue) {
  CollectSummary sum;
  Catalogue cat = Catalogue::open(StudyDir(dir).catalogue().string());
  const auto runs = cat.runs();
  QueueView asked;
  if (!queue) {
    // Only the tasks of attempts the files say are running: whether they still are.
    std::vector<std::string> jobs;
    for (const CatalogueRun& r : runs) {
      const fs::path f = StudyDir(dir).run(r.id).worker_status();
      if (!fs::exists(f)) continue;
      const WorkerStatus st = read_worker_status(f.string());
      if (!st.attempts.empty() && st.attempts.back().outcome == "running")
        jobs.push_back(st.attempts.back().job);
    }
    asked = query_squeue(jobs);
    queue = &asked;
  }
  for (const CatalogueRun& r : runs) {
    if (!fs::exists(StudyDir(dir).run(r.id).worker_status())) continue;
    const CollectSummary s = collect_run(cat, dir, r.id, *queue);
    sum.runs += s.runs;
    sum.folded += s.folded;
    sum.done += s.done;
    sum.failed += s.failed;
    sum.interrupted += s.interrupted;
  }
  return sum;
}

// --- submit ----------------------------------------------------------------------------------

int submit_slurm(const SubmitOptions& o) {
  const StudySpec spec = load_study(o.study_file, o.sets);
  const std::vector<RunPlan> plans = enumerate_runs(spec);
  // Refused (InputError) before anything is written when the runs would record nothing.
  for (const std::string& w : check_recorded_outputs(spec, plans))
    std::fprintf(stderr, "wetdem: warning: %s\n", w.c_str());
  const std::string dir =
      fs::absolute(o.dir.empty() ? default_study_dir(spec) : o.dir).lexically_normal().string();
  // #SBATCH lines are split at blanks and Slurm expands % in --output.
  if (dir.find_first_of(" \t\n%'\"\\") != std::string::npos)
    throw InputError(
        fmt::format("{}: a Slurm study directory must not contain blanks, quotes, "
                    "backslashes or '%'",
                    dir));
  const std::string exe = o.wetdem_exe.empty() ? self_exe() : fs::absolute(o.wetdem_exe).string();
  const int added = register_study(spec, plans, dir);
  const StudyDir sd(dir);
  const std::string cat_path = sd.catalogue().string();

  std::set<std::string> in_plan;
  for (const RunPlan& p : plans) in_plan.insert(p.id);
  std::vector<std::string> recorded;
  {
    Catalogue cat = Catalogue::open(cat_path);
    for (const CatalogueRun& r : cat.runs(spec.name)) recorded.push_back(r.slurm_job);
  }
  const QueueView queue = query_squeue(recorded);
  // A dry run changes no run's state: the workers' files are read, not folded in.
  if (!o.dry_run) collect_study(dir, &queue);
  Catalogue cat = Catalogue::open(cat_path);
  if (o.retry_failed && !o.dry_run) {
    const int n = cat.reset_failed(spec.name);
    if (n > 0) std::fprintf(stderr, "wetdem study: retrying %d failed run(s)\n", n);
  }

  std::vector<std::string> chosen;
  int done = 0, failed = 0, busy = 0;
  for (const CatalogueRun& r : cat.runs(spec.name)) {
    if (!in_plan.count(r.id)) continue;
    if (r.status == "done" || fs::exists(sd.run(r.id).run_file())) {
      ++done;
      continue;
    }
    if (r.status == "failed" && !o.retry_failed) {
      ++failed;
      continue;
    }
    // Queued or running already (a worker would find it locked or finished, but the task would
    // be wasted).
    if (run_is_locked(dir, r.id) || !queue.active(r.slurm_job).empty()) {
      ++busy;
      continue;
    }
    chosen.push_back(r.id);
  }
  const std::string state =
      fmt::format("{} done, {} failed{}, {} queued or running", done, failed,
                  failed && !o.retry_failed ? " (--retry-failed submits them)" : "", busy);
  if (chosen.empty()) {
    std::printf("wetdem study %s: nothing to submit (%zu runs: %s)\n", spec.name.c_str(),
                plans.size(), state.c_str());
    return kExitOk;
  }

  const int per = std::max(1, o.runs_per_task);
  TaskList tasks;
  for (std::size_t i = 0; i < chosen.size(); i += static_cast<std::size_t>(per))
    tasks.emplace_back(
        chosen.begin() + static_cast<std::ptrdiff_t>(i),
        chosen.begin() + static_cast<std::ptrdiff_t>(std::min(chosen.size(), i + per)));
  const fs::path sdir = sd.slurm();
  fs::create_directories(sdir);
  std::string submission = spec.name + "-" + utc_now_compact();
  for (int k = 2; fs::exists(sdir / (submission + ".sbatch")); ++k)
    submission = fmt::format("{}-{}-{}", spec.name, utc_now_compact(), k);
  const std::string tasks_file = (sdir / (submission + ".tasks")).string();
  const std::string script_file = (sdir / (submission + ".sbatch")).string();
  write_task_list(tasks_file, tasks,
                  fmt::format("wetdem study {}, submission {}: {} runs in {} array tasks",
                              spec.name, submission, chosen.size(), tasks.size()));
  SbatchSpec sb;
  sb.study = spec.name;
  sb.submission = submission;
  sb.dir = dir;
  sb.tasks_file = tasks_file;
  sb.wetdem_exe = exe;
  sb.tasks = static_cast<int>(tasks.size());
  sb.max_parallel = o.max_parallel;
  sb.partition = o.partition;
  sb.time = o.time;
  sb.cpus_per_task = std::max(1, o.cpus_per_task);
  sb.checkpoint_every = o.checkpoint_every;
  sb.signal_seconds = o.signal_seconds;
  sb.extra = o.sbatch_args;
  write_file_atomic(script_file, sbatch_script(sb));
  fs::permissions(script_file,
                  fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec,
                  fs::perm_options::add);

  const std::string what = fmt::format("{} runs in {} array task(s) ({} new to the catalogue; {})",
                                       chosen.size(), tasks.size(), added, state);
  if (o.dry_run) {
    std::printf("%s\n", script_file.c_str());
    std::fprintf(stderr, "wetdem study %s: dry run: %s; not submitted (sbatch %s submits it)\n",
                 spec.name.c_str(), what.c_str(), script_file.c_str());
    return kExitOk;
  }
  const auto [out, rc] = capture({o.sbatch, "--parsable", script_file});
  if (rc == 127) {
    std::fprintf(stderr,
                 "wetdem study %s: cannot run %s (Slurm's client commands: Debian package "
                 "slurm-client); the script is %s\n",
                 spec.name.c_str(), o.sbatch.c_str(), script_file.c_str());
    return kExitError;
  }
  if (rc != 0) {
    std::fprintf(stderr, "wetdem study %s: %s --parsable %s failed (exit %d)%s%s\n",
                 spec.name.c_str(), o.sbatch.c_str(), script_file.c_str(), rc,
                 out.empty() ? "" : ": ", out.c_str());
    return kExitError;
  }
  // --parsable: "JOBID" or "JOBID;CLUSTER".
  std::string job = out.substr(0, out.find_first_of(";\n"));
  if (job.empty() || job.find_first_not_of("0123456789") != std::string::npos) {
    std::fprintf(stderr, "wetdem study %s: sbatch printed '%s', not a job id\n", spec.name.c_str(),
                 out.c_str());
    return kExitError;
  }
  for (std::size_t i = 0; i < tasks.size(); ++i)
    for (const auto& id : tasks[i]) cat.set_slurm_job(id, fmt::format("{}_{}", job, i));
  {
    std::ofstream log(sdir / "submissions.txt", std::ios::app);
    log << job << ' ' << submission << ' ' << chosen.size() << " runs " << tasks.size() << " tasks "
        << utc_now() << '\n';
  }
  std::printf("%s\n", job.c_str());
  std::fprintf(stderr,
               "wetdem study %s: submitted Slurm job %s: %s; script %s, output %s/%s_*.out; "
               "follow with: wetdem study status %s\n",
               spec.name.c_str(), job.c_str(), what.c_str(), script_file.c_str(), sdir.c_str(),
               job.c_str(), dir.c_str());
  return kExitOk;
}

// --- worker ----------------------------------------------------------------------------------

namespace {

// The runs of one array task, one after another, through the worker pool (study/worker.hpp),
// each attempt written to its worker.status (never the catalogue).
class TaskWorker : public PoolClient {
 public:
  TaskWorker(const WorkerOptions& o, std::vector<std::string> ids, std::string job)
      : o_(o), ids_(std::move(ids)), job_(std::move(job)), host_(host_name()) {}

  void say(const std::string& m) const {
    std::fprintf(stderr, "[%s] wetdem study worker %s: %s\n", utc_now().c_str(), job_.c_str(), m.c_str());
    std::fflush(stderr);
  }
  const std::string& host() const { return host_; }
  int failed() const { return failed_; }

  std::optional<PoolStart> next() override {
    while (next_ < ids_.size()) {
      const std::string& id = ids_[next_++];
      const RunDir rd = StudyDir(o_.dir).run(id);
      if (!fs::exists(rd.scene())) {
        say(fmt::format("run {}: no {}: not a run of this study directory", id, rd.scene().string()));
        ++failed_;
        continue;
      }
      const int lock_fd = lock_run(o_.dir, id);
      if (lock_fd < 0) {
        say(fmt::format("run {}: held by another process (a worker or a manager); left to it", id));
        continue;
      }
      status_file_ = rd.worker_status().string();
      st_ = read_worker_status(status_file_);
      if (fs::exists(rd.run_file())) {
        say(fmt::format("run {}: finished already (run.h5)", id));
        ::close(lock_fd);
        continue;
      }
      if (!st_.attempts.empty() && st_.attempts.back().outcome == "running") {
        // Its worker died without a word (SIGKILL, node failure): its lock went with it.
        st_.attempts.back().outcome = "interrupted";
        st_.attempts.back().message = kStaleWorkerMessage;
        st_.attempts.back().ended = utc_now();
      }
      attempt_ = WorkerAttempt{};
      attempt_.n = st_.attempts.empty() ? 1 : st_.attempts.back().n + 1;
      attempt_.job = job_;
      attempt_.host = host_;
      attempt_.threads = o_.threads;
      attempt_.started = utc_now();
      attempt_.version = kVersion;
      attempt_.commit = kGitCommit;
      has_ckpt_ = fs::exists(rd.checkpoint());
      return PoolStart{id, lock_fd,
                       fmt::format("=== worker attempt {} on {} (Slurm job {}) ===\n", attempt_.n, host_, job_)};
    }
    return std::nullopt;
  }

  bool started(PoolRun& r) override {
    attempt_.pid = r.pid;
    st_.attempts.push_back(attempt_);
    write_worker_status(status_file_, st_);
    say(fmt::format("run {}: attempt {} started (pid {}){}", r.id, attempt_.n, r.pid,
                    has_ckpt_ ? ", resuming from its checkpoint" : ""));
    t0_ = last_write_ = std::chrono::steady_clock::now();
    changed_ = false;
    return true;
  }

  void line(PoolRun&, const StatusLine& line) override {
    if (line.kind == "status") {
      st_.phase = line.text("phase");
      st_.t = line.number("t");
      st_.fraction = line.number("fraction");
    } else if (line.kind == "checkpoint") {
      st_.checkpoint_phase = line.text("phase");
      st_.checkpoint_time = line.number("t");
      changed_ = true;
    } else if (line.kind == "resumed") {
      st_.attempts.back().resumed_from = line.number("t");
      changed_ = true;
    } else if (line.kind == "recovery") {
      // Its newest checkpoint did not verify (study/check.hpp storage_note shows it).
      st_.attempts.back().resumed_from = line.number("resumed_from");
      st_.attempts.back().message = line.text("message");
      changed_ = true;
    }
  }

  void lines_read(PoolRun&) override {
    const auto now = std::chrono::steady_clock::now();
    if (changed_ || now - last_write_ > std::chrono::seconds(10)) {
      st_.attempts.back().wall = std::chrono::duration<double>(now - t0_).count();
      write_worker_status(status_file_, st_);
      last_write_ = now;
    }
    changed_ = false;
  }

  void finished(PoolRun& r, const WorkerExit& x) override {
    const RunDir rd = StudyDir(o_.dir).run(r.id);
    WorkerAttempt& cur = st_.attempts.back();
    cur.exit = x.exit;
    cur.outcome = x.outcome;
    cur.message = x.message;
    if (x.outcome == "done" && !fs::exists(rd.run_file())) {
      cur.outcome = "failed";
      cur.message = "exit 0 but no run.h5";
    }
    cur.message = with_note(cur.message, r.recovery);
    cur.ended = utc_now();
    cur.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    if (cur.outcome == "done") {
      st_.phase.clear();
      st_.checkpoint_time = -1;  // the run's checkpoint is gone with its run file written
      st_.checkpoint_phase.clear();
    }
    // Recorded before the lock is released: whoever takes the lock next sees the outcome.
    write_worker_status(status_file_, st_);
    say(fmt::format("run {}: {} after {:.1f} s{}{}", r.id, cur.outcome, cur.wall, cur.message.empty() ? "" : ": ",
                    cur.message));
    if (cur.outcome == "failed") ++failed_;
    if (cur.message.rfind("storage: ", 0) == 0) {
      say("a storage fault: the task's other runs are left for the next submission");
      halt_ = true;
    }
  }

  bool halt() const override { return halt_; }

  void stopping(int signal, const std::vector<PoolRun>& running) override {
    if (signal && !running.empty())
      say(fmt::format("signal {}: run {} stops after writing its checkpoint", signal, running.front().id));
  }

 private:
  const WorkerOptions& o_;
  std::vector<std::string> ids_;
  std::string job_, host_;
  std::size_t next_ = 0;
  int failed_ = 0;
  bool halt_ = false;
  // The run going now.
  std::string status_file_;
  WorkerStatus st_;
  WorkerAttempt attempt_;
  bool has_ckpt_ = false, changed_ = false;
  std::chrono::steady_clock::time_point t0_, last_write_;
};

}  // namespace

int run_worker(const WorkerOptions& o) {
  const std::vector<std::string> ids = read_task(o.tasks, o.index);
  std::string job = "-";
  if (const char* a = std::getenv("SLURM_ARRAY_JOB_ID"))
    job = fmt::format("{}_{}", a, std::getenv("SLURM_ARRAY_TASK_ID") ? std::getenv("SLURM_ARRAY_TASK_ID") : "0");
  else if (const char* j = std::getenv("SLURM_JOB_ID"))
    job = j;
  TaskWorker worker(o, ids, job);
  worker.say(fmt::format("{} run(s) on {}: {}", ids.size(), worker.host(), fmt::join(ids, " ")));
  PoolOptions p;
  p.exe = o.wetdem_exe.empty() ? self_exe() : o.wetdem_exe;
  p.dir = o.dir;
  p.jobs = 1;
  p.threads = o.threads;
  p.checkpoint_every = o.checkpoint_every;
  if (run_pool(p, worker) != 0) return kExitInterrupted;
  return worker.failed() > 0 ? kExitError : kExitOk;
}

}  // namespace wetdem
