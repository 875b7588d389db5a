#include "study/slurm.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "db/catalogue.hpp"
#include "study/results.hpp"
#include "study/scheduler.hpp"
#include "study/study_file.hpp"
#include "wetdem/version.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_worker_signal(int sig) { g_stop = sig; }

fs::path run_dir(const std::string& dir, const std::string& id) {
  return fs::path(dir) / "runs" / id;
}

std::string now_utc() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string compact_utc() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

// A value of worker.status holds no blank: an empty one is written as "-".
std::string word(const std::string& v) {
  if (v.empty()) return "-";
  std::string out = v;
  for (char& c : out)
    if (std::isspace(static_cast<unsigned char>(c))) c = '_';
  return out;
}
std::string unword(const std::string& v) { return v == "-" ? std::string() : v; }

// A message on one line.
std::string one_line(const std::string& v) {
  std::string out = v;
  for (char& c : out)
    if (c == '\n' || c == '\r') c = ' ';
  return out;
}

// "key=value" fields of a line after its kind; "message=" takes the rest of the line.
std::map<std::string, std::string> fields(const std::string& line) {
  std::map<std::string, std::string> out;
  std::size_t pos = line.find(' ');
  while (pos != std::string::npos && pos < line.size()) {
    while (pos < line.size() && line[pos] == ' ') ++pos;
    if (pos >= line.size()) break;
    const std::size_t eq = line.find('=', pos);
    if (eq == std::string::npos) throw std::invalid_argument("a field without '='");
    const std::string key = line.substr(pos, eq - pos);
    if (key == "message") {
      out[key] = line.substr(eq + 1);
      break;
    }
    const std::size_t end = line.find(' ', eq);
    out[key] = line.substr(eq + 1, end == std::string::npos ? std::string::npos : end - eq - 1);
    pos = end;
  }
  return out;
}

double number(const std::map<std::string, std::string>& f, const std::string& key,
              double fallback) {
  const auto it = f.find(key);
  if (it == f.end() || it->second == "-") return fallback;
  std::size_t used = 0;
  const double v = std::stod(it->second, &used);
  if (used != it->second.size()) throw std::invalid_argument(key + " is not a number");
  return v;
}
std::string text(const std::map<std::string, std::string>& f, const std::string& key) {
  const auto it = f.find(key);
  return it == f.end() ? std::string() : unword(it->second);
}

// A field of a `wetdem run --status-lines` line ("" if it has none).
std::string key_value(const std::string& line, const std::string& key) {
  try {
    const auto f = fields(line);
    const auto it = f.find(key);
    return it == f.end() ? std::string() : it->second;
  } catch (const std::invalid_argument&) {
    return {};
  }
}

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

// The attempt's outcome from the exit status of its `wetdem run`.
void set_outcome(WorkerAttempt& a, int wstatus, const fs::path& rd) {
  a.exit = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
  if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0) {
    a.outcome = fs::exists(rd / "run.h5") ? "done" : "failed";
    a.message = a.outcome == "done" ? "" : "exit 0 but no run.h5";
  } else if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 75) {
    // A storage fault (no space left, an I/O error): resumable once fixed, not a failed run.
    a.outcome = "interrupted";
    a.message = "storage: " + last_log_line((rd / "log.txt").string());
  } else if ((WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 130) ||
             (WIFSIGNALED(wstatus) &&
              (WTERMSIG(wstatus) == SIGINT || WTERMSIG(wstatus) == SIGTERM))) {
    a.outcome = "interrupted";
    a.message = "stopped by a signal";
  } else {
    a.outcome = "failed";
    const std::string last = last_log_line((rd / "log.txt").string());
    a.message = WIFSIGNALED(wstatus)
                    ? fmt::format("killed by signal {}: {}", WTERMSIG(wstatus), last)
                    : fmt::format("exit {}: {}", WEXITSTATUS(wstatus), last);
  }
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

const char* const kStaleMessage =
    "the process running it disappeared (killed: scancel, time limit, node failure); "
    "resumes from its checkpoint";

}  // namespace

// --- worker.status ---------------------------------------------------------------------------

WorkerStatus read_worker_status(const std::string& path) {
  WorkerStatus st;
  std::ifstream in(path);
  if (!in) return st;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    try {
      const std::string kind = line.substr(0, line.find(' '));
      const auto f = fields(line);
      if (kind == "checkpoint") {
        st.checkpoint_phase = text(f, "phase");
        st.checkpoint_time = number(f, "t", -1);
      } else if (kind == "progress") {
        st.phase = text(f, "phase");
        st.t = number(f, "t", 0);
        st.fraction = number(f, "fraction", 0);
      } else if (kind == "attempt") {
        WorkerAttempt a;
        a.n = static_cast<std::int64_t>(number(f, "n", 0));
        a.outcome = text(f, "outcome");
        if (a.n < 1) throw std::invalid_argument("n is not an attempt number");
        if (a.outcome != "running" && a.outcome != "done" && a.outcome != "failed" &&
            a.outcome != "interrupted")
          throw std::invalid_argument("outcome '" + a.outcome + "'");
        a.job = text(f, "job");
        a.host = text(f, "host");
        a.started = text(f, "started");
        a.ended = text(f, "ended");
        a.version = text(f, "version");
        a.commit = text(f, "commit");
        a.message = text(f, "message");
        a.pid = static_cast<std::int64_t>(number(f, "pid", 0));
        a.threads = static_cast<std::int64_t>(number(f, "threads", 1));
        a.exit = static_cast<std::int64_t>(number(f, "exit", -1));
        a.wall = number(f, "wall", 0);
        a.resumed_from = number(f, "resumed_from", -1);
        st.attempts.push_back(std::move(a));
      } else {
        throw std::invalid_argument("unknown record '" + kind + "'");
      }
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("{}:{}: {}", path, lineno, e.what()));
    }
  }
  return st;
}

void write_worker_status(const std::string& path, const WorkerStatus& st) {
  std::string out =
      "# wetdem study worker: this run's attempts by batch workers (study/slurm.hpp)\n";
  if (st.checkpoint_time >= 0)
    out += fmt::format("checkpoint phase={} t={}\n", word(st.checkpoint_phase), st.checkpoint_time);
  if (!st.phase.empty())
    out += fmt::format("progress phase={} t={} fraction={}\n", word(st.phase), st.t, st.fraction);
  for (const WorkerAttempt& a : st.attempts)
    out += fmt::format(
        "attempt n={} outcome={} job={} host={} pid={} threads={} started={} ended={} wall={} "
        "resumed_from={} exit={} version={} commit={} message={}\n",
        a.n, word(a.outcome), word(a.job), word(a.host), a.pid, a.threads, word(a.started),
        word(a.ended), a.wall, a.resumed_from, a.exit, word(a.version), word(a.commit),
        one_line(a.message));
  write_file_atomic(path, out);
}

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
  CollectSummary sum;
  const fs::path rd = run_dir(dir, id);
  const std::string file = (rd / "worker.status").string();
  WorkerStatus st = read_worker_status(file);
  if (st.attempts.empty()) return sum;
  ++sum.runs;
  // A running attempt is someone's while its lock is held or Slurm runs its task (on a
  // filesystem whose locks the nodes do not share, squeue is what tells).
  auto live = [&](const WorkerAttempt& a) {
    if (lock_held) return false;
    return run_is_locked(dir, id) || queue.active(a.job) == "RUNNING";
  };
  if (st.attempts.back().outcome == "running" && !live(st.attempts.back())) {
    // The worker may have ended it between the read and the lock test: it records the outcome
    // before it lets go of the lock, so a second read has it.
    st = read_worker_status(file);
    if (st.attempts.back().outcome == "running" && !live(st.attempts.back())) {
      st.attempts.back().outcome = "interrupted";
      st.attempts.back().message = kStaleMessage;
      st.attempts.back().ended = now_utc();
    }
  }
  std::map<std::int64_t, CatalogueAttempt> known;
  for (const CatalogueAttempt& a : cat.attempts(id))
    if (a.worker_attempt > 0) known[a.worker_attempt] = a;
  auto run = cat.run(id);
  if (!run) return sum;
  for (WorkerAttempt a : st.attempts) {
    const auto k = known.find(a.n);
    if (k != known.end()) {
      const bool was_ended = !k->second.ended.empty();
      // An attempt recorded as ended stays ended (a stale "running" line is rewritten by the
      // next worker); one that ended since is updated.
      if (a.outcome == "running" || (was_ended && k->second.outcome == a.outcome)) continue;
    }
    if (a.outcome == "done") {
      try {
        const auto res = read_run_results((rd / "run.h5").string());
        cat.set_results(id, res);
        const auto t = res.find("shear_time");
        cat.update_progress(id, "done", t == res.end() ? st.t : t->second, 1.0);
      } catch (const std::exception& e) {
        a.outcome = "failed";
        a.message = fmt::format("finished, but its results cannot be read: {}", e.what());
      }
    }
    CatalogueAttempt c;
    c.run_id = id;
    c.worker_attempt = a.n;
    c.pid = a.pid;
    c.threads = a.threads;
    c.host = a.host;
    c.started = a.started;
    c.ended = a.ended;
    c.outcome = a.outcome;
    c.message = a.message;
    c.resumed_from = a.resumed_from;
    c.slurm_job = a.job == "-" ? std::string() : a.job;
    cat.record_worker_attempt(id, c, a.wall, a.version, a.commit);
    ++sum.folded;
    if (a.outcome == "done") ++sum.done;
    if (a.outcome == "failed") ++sum.failed;
    if (a.outcome == "interrupted") ++sum.interrupted;
  }
  run = cat.run(id);
  if (st.checkpoint_time >= 0 && run->status != "done" &&
      (st.checkpoint_time != run->checkpoint_time || st.checkpoint_phase != run->checkpoint_phase))
    cat.note_checkpoint(id, st.checkpoint_phase, st.checkpoint_time);
  if (run->status == "running" && st.attempts.back().outcome == "running" && !st.phase.empty() &&
      (st.phase != run->phase || st.t != run->sim_time))
    cat.update_progress(id, st.phase, st.t, st.fraction);
  return sum;
}

CollectSummary collect_study(const std::string& dir, const QueueView* queue) {
  CollectSummary sum;
  Catalogue cat = Catalogue::open((fs::path(dir) / "catalogue.sqlite").string());
  const auto runs = cat.runs();
  QueueView asked;
  if (!queue) {
    // Only the tasks of attempts the files say are running: whether they still are.
    std::vector<std::string> jobs;
    for (const CatalogueRun& r : runs) {
      const fs::path f = run_dir(dir, r.id) / "worker.status";
      if (!fs::exists(f)) continue;
      const WorkerStatus st = read_worker_status(f.string());
      if (!st.attempts.empty() && st.attempts.back().outcome == "running")
        jobs.push_back(st.attempts.back().job);
    }
    asked = query_squeue(jobs);
    queue = &asked;
  }
  for (const CatalogueRun& r : runs) {
    if (!fs::exists(run_dir(dir, r.id) / "worker.status")) continue;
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
  const std::string cat_path = (fs::path(dir) / "catalogue.sqlite").string();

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
    const fs::path rd = run_dir(dir, r.id);
    if (r.status == "done" || fs::exists(rd / "run.h5")) {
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
    return 0;
  }

  const int per = std::max(1, o.runs_per_task);
  TaskList tasks;
  for (std::size_t i = 0; i < chosen.size(); i += static_cast<std::size_t>(per))
    tasks.emplace_back(
        chosen.begin() + static_cast<std::ptrdiff_t>(i),
        chosen.begin() + static_cast<std::ptrdiff_t>(std::min(chosen.size(), i + per)));
  const fs::path sdir = fs::path(dir) / "slurm";
  fs::create_directories(sdir);
  std::string submission = spec.name + "-" + compact_utc();
  for (int k = 2; fs::exists(sdir / (submission + ".sbatch")); ++k)
    submission = fmt::format("{}-{}-{}", spec.name, compact_utc(), k);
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
    return 0;
  }
  const auto [out, rc] = capture({o.sbatch, "--parsable", script_file});
  if (rc == 127) {
    std::fprintf(stderr,
                 "wetdem study %s: cannot run %s (Slurm's client commands: Debian package "
                 "slurm-client); the script is %s\n",
                 spec.name.c_str(), o.sbatch.c_str(), script_file.c_str());
    return 1;
  }
  if (rc != 0) {
    std::fprintf(stderr, "wetdem study %s: %s --parsable %s failed (exit %d)%s%s\n",
                 spec.name.c_str(), o.sbatch.c_str(), script_file.c_str(), rc,
                 out.empty() ? "" : ": ", out.c_str());
    return 1;
  }
  // --parsable: "JOBID" or "JOBID;CLUSTER".
  std::string job = out.substr(0, out.find_first_of(";\n"));
  if (job.empty() || job.find_first_not_of("0123456789") != std::string::npos) {
    std::fprintf(stderr, "wetdem study %s: sbatch printed '%s', not a job id\n", spec.name.c_str(),
                 out.c_str());
    return 1;
  }
  for (std::size_t i = 0; i < tasks.size(); ++i)
    for (const auto& id : tasks[i]) cat.set_slurm_job(id, fmt::format("{}_{}", job, i));
  {
    std::ofstream log(sdir / "submissions.txt", std::ios::app);
    log << job << ' ' << submission << ' ' << chosen.size() << " runs " << tasks.size() << " tasks "
        << now_utc() << '\n';
  }
  std::printf("%s\n", job.c_str());
  std::fprintf(stderr,
               "wetdem study %s: submitted Slurm job %s: %s; script %s, output %s/%s_*.out; "
               "follow with: wetdem study status %s\n",
               spec.name.c_str(), job.c_str(), what.c_str(), script_file.c_str(), sdir.c_str(),
               job.c_str(), dir.c_str());
  return 0;
}

// --- worker ----------------------------------------------------------------------------------

int run_worker(const WorkerOptions& o) {
  const std::vector<std::string> ids = read_task(o.tasks, o.index);
  const std::string exe = o.wetdem_exe.empty() ? self_exe() : o.wetdem_exe;
  const std::string host = host_name();
  std::string job = "-";
  if (const char* a = std::getenv("SLURM_ARRAY_JOB_ID"))
    job = fmt::format(
        "{}_{}", a, std::getenv("SLURM_ARRAY_TASK_ID") ? std::getenv("SLURM_ARRAY_TASK_ID") : "0");
  else if (const char* j = std::getenv("SLURM_JOB_ID"))
    job = j;

  g_stop = 0;
  struct sigaction sa {};
  sa.sa_handler = on_worker_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  auto say = [&](const std::string& m) {
    std::fprintf(stderr, "[%s] wetdem study worker %s: %s\n", now_utc().c_str(), job.c_str(),
                 m.c_str());
    std::fflush(stderr);
  };
  say(fmt::format("{} run(s) on {}: {}", ids.size(), host, fmt::join(ids, " ")));
  int failed = 0;
  for (const std::string& id : ids) {
    if (g_stop) break;
    const fs::path rd = run_dir(o.dir, id);
    if (!fs::exists(rd / "scene.toml")) {
      say(fmt::format("run {}: no {}: not a run of this study directory", id,
                      (rd / "scene.toml").string()));
      ++failed;
      continue;
    }
    const int lock_fd = lock_run(o.dir, id);
    if (lock_fd < 0) {
      say(fmt::format("run {}: held by another process (a worker or a manager); left to it", id));
      continue;
    }
    const std::string status_file = (rd / "worker.status").string();
    WorkerStatus st = read_worker_status(status_file);
    if (fs::exists(rd / "run.h5")) {
      say(fmt::format("run {}: finished already (run.h5)", id));
      ::close(lock_fd);
      continue;
    }
    if (!st.attempts.empty() && st.attempts.back().outcome == "running") {
      // Its worker died without a word (SIGKILL, node failure): its lock went with it.
      st.attempts.back().outcome = "interrupted";
      st.attempts.back().message = kStaleMessage;
      st.attempts.back().ended = now_utc();
    }
    WorkerAttempt a;
    a.n = st.attempts.empty() ? 1 : st.attempts.back().n + 1;
    a.job = job;
    a.host = host;
    a.threads = o.threads;
    a.started = now_utc();
    a.version = kVersion;
    a.commit = kGitCommit;
    const bool has_ckpt = fs::exists(rd / "checkpoint.h5");

    const SpawnedRun child = spawn_run_worker(
        exe, o.dir, id, o.threads, o.checkpoint_every,
        fmt::format("=== worker attempt {} on {} (Slurm job {}) ===\n", a.n, host, job));
    const pid_t pid = child.pid;
    const int out_fd = child.out_fd;
    a.pid = pid;
    st.attempts.push_back(a);
    write_worker_status(status_file, st);
    say(fmt::format("run {}: attempt {} started (pid {}){}", id, a.n, pid,
                    has_ckpt ? ", resuming from its checkpoint" : ""));

    const auto t0 = std::chrono::steady_clock::now();
    auto last_write = t0;
    std::string buffer, recovery, storage;
    bool forwarded = false;
    int wstatus = 0;
    auto drain = [&](bool all) {
      char buf[4096];
      bool changed = false;
      for (;;) {
        const ssize_t n = ::read(out_fd, buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        buffer.append(buf, static_cast<std::size_t>(n));
        std::size_t pos;
        while ((pos = buffer.find('\n')) != std::string::npos) {
          const std::string line = buffer.substr(0, pos);
          buffer.erase(0, pos + 1);
          if (line.rfind("status ", 0) == 0) {
            st.phase = key_value(line, "phase");
            st.t = std::atof(key_value(line, "t").c_str());
            st.fraction = std::atof(key_value(line, "fraction").c_str());
          } else if (line.rfind("checkpoint ", 0) == 0) {
            st.checkpoint_phase = key_value(line, "phase");
            st.checkpoint_time = std::atof(key_value(line, "t").c_str());
            changed = true;
          } else if (line.rfind("resumed ", 0) == 0) {
            st.attempts.back().resumed_from = std::atof(key_value(line, "t").c_str());
            changed = true;
          } else if (line.rfind("recovery ", 0) == 0) {
            // Its newest checkpoint did not verify (study/check.hpp storage_note shows it).
            st.attempts.back().resumed_from = std::atof(key_value(line, "resumed_from").c_str());
            recovery = key_value(line, "message");
            st.attempts.back().message = recovery;
            changed = true;
          } else if (line.rfind("storage ", 0) == 0) {
            storage = key_value(line, "message");  // its log may be on the disk that is full
          }
        }
        if (!all) break;
      }
      const auto now = std::chrono::steady_clock::now();
      if (changed || now - last_write > std::chrono::seconds(10)) {
        st.attempts.back().wall = std::chrono::duration<double>(now - t0).count();
        write_worker_status(status_file, st);
        last_write = now;
      }
    };
    for (;;) {
      if (g_stop && !forwarded) {
        say(fmt::format("signal {}: run {} stops after writing its checkpoint",
                        static_cast<int>(g_stop), id));
        kill(pid, SIGTERM);
        forwarded = true;
      }
      pollfd p{out_fd, POLLIN, 0};
      if (poll(&p, 1, 500) > 0 && (p.revents & (POLLIN | POLLHUP))) drain(false);
      const pid_t w = waitpid(pid, &wstatus, WNOHANG);
      if (w == pid) break;
      if (w < 0 && errno != EINTR)
        throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
    }
    drain(true);
    ::close(out_fd);
    WorkerAttempt& cur = st.attempts.back();
    set_outcome(cur, wstatus, rd);
    if (!storage.empty() && cur.message.rfind("storage: ", 0) == 0) cur.message = "storage: " + storage;
    if (!recovery.empty()) cur.message += (cur.message.empty() ? "" : "; ") + recovery;
    cur.ended = now_utc();
    cur.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (cur.outcome == "done") {
      st.phase.clear();
      st.checkpoint_time = -1;  // the run's checkpoint is gone with its run file written
      st.checkpoint_phase.clear();
    }
    // Recorded before the lock is released: whoever takes the lock next sees the outcome.
    write_worker_status(status_file, st);
    ::close(lock_fd);
    say(fmt::format("run {}: {} after {:.1f} s{}{}", id, cur.outcome, cur.wall,
                    cur.message.empty() ? "" : ": ", cur.message));
    if (cur.outcome == "failed") ++failed;
    if (cur.message.rfind("storage: ", 0) == 0) {
      say("a storage fault: the task's other runs are left for the next submission");
      break;
    }
  }
  if (g_stop) return 130;
  return failed > 0 ? 1 : 0;
}

}  // namespace wetdem
