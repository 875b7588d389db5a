#include "study/scheduler.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "db/catalogue.hpp"
#include "db/checkpoint.hpp"
#include "study/check.hpp"
#include "study/progress.hpp"
#include "study/results.hpp"
#include "study/slurm.hpp"
#include "wetdem/version.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop_signal(int sig) { g_stop = sig; }

fs::path run_dir(const std::string& dir, const std::string& id) { return fs::path(dir) / "runs" / id; }

std::string key_value(const std::string& line, const std::string& key) {
  const std::string k = key + "=";
  const auto a = line.find(k);
  if (a == std::string::npos) return {};
  const auto b = line.find(' ', a);
  return line.substr(a + k.size(), b == std::string::npos ? std::string::npos : b - a - k.size());
}

struct Worker {
  std::string id;
  std::int64_t attempt = 0;
  pid_t pid = -1;
  int out_fd = -1;   // the worker's stdout (status lines)
  int lock_fd = -1;  // the run's lock, held while the worker runs
  std::string buffer;
  std::string recovery;  // "recovery: ..." when its checkpoints were damaged
  std::string storage;   // the storage fault it stopped on (also when its log is unwritable)
  std::string phase = "starting";
  double t = 0, fraction = 0;
  std::chrono::steady_clock::time_point started, last_update;
  double wall_before = 0;  // wall seconds of its earlier attempts
  // Its throughput (particle-steps per second) within the current phase of this attempt, from
  // the status lines: measured from the first line of the phase (rate_t0 at rate_wall0).
  const RunPlan* plan = nullptr;
  std::string rate_phase;
  double rate_t0 = 0, rate = 0;
  std::chrono::steady_clock::time_point rate_wall0;
};

class Display {
 public:
  explicit Display(bool enabled) : enabled_(enabled), tty_(isatty(fileno(stderr)) != 0) {}
  void show(const std::string& line, bool force = false) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < (tty_ ? std::chrono::seconds(1) : std::chrono::seconds(10))) return;
    last_ = now;
    if (tty_) {
      std::fprintf(stderr, "\r%-*s", static_cast<int>(width_), line.c_str());
      width_ = std::max(width_, line.size());
      drawn_ = true;
    } else {
      std::fprintf(stderr, "%s\n", line.c_str());
    }
    std::fflush(stderr);
  }
  void message(const std::string& line) {
    if (!enabled_) return;
    clear();
    std::fprintf(stderr, "%s\n", line.c_str());
    std::fflush(stderr);
  }
  void clear() {
    if (drawn_) std::fprintf(stderr, "\r%-*s\r", static_cast<int>(width_), "");
    drawn_ = false;
  }

 private:
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point last_{};
  std::size_t width_ = 0;
  bool drawn_ = false;
};

}  // namespace

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

void write_file_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.close();
    if (!out) throw std::runtime_error(fmt::format("{}: cannot write", tmp));
  }
  fs::rename(tmp, path);
}

int try_lock_run(const std::string& dir, const std::string& id) {
  const fs::path p = run_dir(dir, id) / "lock";
  const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(fmt::format("{}: cannot open: {}", p.string(), std::strerror(errno)));
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

std::string last_log_line(const std::string& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last.empty() ? "no message" : last;
}

std::string default_study_dir(const StudySpec& spec) { return (fs::current_path() / spec.name).string(); }

bool run_is_locked(const std::string& dir, const std::string& id) {
  const fs::path p = run_dir(dir, id) / "lock";
  if (!fs::exists(p)) return false;
  const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool locked = flock(fd, LOCK_SH | LOCK_NB) != 0;
  ::close(fd);
  return locked;
}

int register_study(const StudySpec& spec, const std::vector<RunPlan>& plans, const std::string& dir) {
  fs::create_directories(fs::path(dir) / "runs");
  Catalogue cat = Catalogue::open((fs::path(dir) / "catalogue.sqlite").string());
  std::string text;
  {
    std::ifstream in(spec.file);
    std::stringstream ss;
    ss << in.rdbuf();
    text = ss.str();
  }
  cat.upsert_study(spec.name, fs::absolute(spec.file).string(), text, spec.bond_convention.statement(),
                   spec.scene_keys);
  int added = 0;
  for (const RunPlan& p : plans) {
    const fs::path rd = run_dir(dir, p.id);
    fs::create_directories(rd);
    // The scene as resolved, written before the run is listed: a listed run always has one.
    if (!fs::exists(rd / "scene.toml")) write_file_atomic((rd / "scene.toml").string(), p.scene.text);
    CatalogueRun r;
    r.id = p.id;
    r.scene_text = p.scene.text;
    r.canonical = p.canonical;
    r.bond = p.bond;
    r.gamma = p.gamma;
    r.rho_p = p.rho_p;
    r.v_shear = p.v_shear;
    r.damping_an = p.damping_an;
    r.seed = static_cast<std::int64_t>(p.seed);
    r.replica = p.replica;
    r.particles = p.mobile_particles;
    r.estimated_particle_steps = p.estimated_particle_steps;
    for (const auto& [key, value] : p.scene_values) r.scene[key] = value;
    if (cat.add_run(spec.name, p.index, r)) ++added;
  }
  return added;
}

SpawnedRun spawn_run_worker(const std::string& exe, const std::string& dir, const std::string& id,
                            int threads, double checkpoint_every, const std::string& log_header) {
  const fs::path rd = run_dir(dir, id);
  int pipefd[2];
  if (pipe2(pipefd, O_CLOEXEC) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  const std::string log = (rd / "log.txt").string();
  const int log_fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log_fd < 0) {
    ::close(pipefd[0]);
    ::close(pipefd[1]);
    throw std::runtime_error(fmt::format("{}: cannot open: {}", log, std::strerror(errno)));
  }
  if (::write(log_fd, log_header.data(), log_header.size()) < 0) { /* the log is best effort */ }
  std::vector<std::string> args{exe, "run", (rd / "scene.toml").string(), "--out", rd.string(),
                                "--threads", std::to_string(threads), "--checkpoint-every",
                                fmt::format("{}", checkpoint_every), "--resume", "--status-lines",
                                "--expect-id", id};
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    const int err = errno;
    ::close(pipefd[0]);
    ::close(pipefd[1]);
    ::close(log_fd);
    throw std::runtime_error(std::string("fork: ") + std::strerror(err));
  }
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);
    dup2(pipefd[1], STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(exe.c_str(), argv.data());
    std::fprintf(stderr, "wetdem: cannot run %s: %s\n", exe.c_str(), std::strerror(errno));
    _exit(127);
  }
  ::close(pipefd[1]);
  ::close(log_fd);
  return {pid, pipefd[0]};
}

int run_campaign(const CampaignOptions& o) {
  const StudySpec spec = load_study(o.study_file, o.sets);
  const std::vector<RunPlan> plans = enumerate_runs(spec);
  // Refused (InputError) before anything is written when the runs would record nothing; what
  // they lack is said even with --quiet.
  for (const std::string& w : check_recorded_outputs(spec, plans))
    std::fprintf(stderr, "wetdem: warning: %s\n", w.c_str());
  const std::string dir = o.dir.empty() ? default_study_dir(spec) : o.dir;
  Display display(!o.quiet);
  const int added = register_study(spec, plans, dir);
  Catalogue cat = Catalogue::open((fs::path(dir) / "catalogue.sqlite").string());
  if (o.retry_failed) {
    const int n = cat.reset_failed(spec.name);
    if (n > 0) display.message(fmt::format("wetdem study: retrying {} failed run(s)", n));
  }
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const int threads = std::max(1, o.threads_per_job);
  const int jobs = o.jobs > 0 ? o.jobs : std::max(1, cores / threads);
  const std::string exe = o.wetdem_exe.empty() ? fs::read_symlink("/proc/self/exe").string() : o.wetdem_exe;
  const std::string host = host_name();
  display.message(fmt::format("wetdem study {}: {} runs ({} new) in {}; {} at once, {} thread(s) each",
                              spec.name, plans.size(), added, dir, jobs, threads));

  g_stop = 0;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  struct sigaction old_int {}, old_term {};
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);

  std::set<std::string> in_plan;
  std::map<std::string, const RunPlan*> plan_of;
  for (const RunPlan& p : plans) in_plan.insert(p.id), plan_of[p.id] = &p;
  std::map<std::string, std::map<std::string, double>> done_results;  // for the estimate
  std::vector<Worker> workers;
  std::map<std::string, bool> skipped;  // runs held by another manager (not waited for)
  int failed_now = 0;
  const auto t_start = std::chrono::steady_clock::now();
  // A run that could not write its files for want of space (or an I/O error), or a catalogue
  // that could not be written: no new run is started, the running ones are stopped after their
  // checkpoints, and the campaign exits with 75. Running it again resumes.
  std::string storage_fault;  // the first fault, then the catalogue writes that failed after it
  bool catalogue_failed = false;
  auto fault = [&](const std::string& what) {
    const bool catalogue = what.rfind("cannot record", 0) == 0;
    if (!storage_fault.empty() && (!catalogue || catalogue_failed)) return;
    catalogue_failed = catalogue_failed || catalogue;
    storage_fault += (storage_fault.empty() ? "" : "; then ") + what;
    display.message(fmt::format("wetdem study: {}; stopping the campaign (the runs keep their last good "
                                "checkpoints)", what));
  };
  // A catalogue write that may fail on a full disk: the transaction is rolled back, the campaign
  // stops, and the state it would have recorded is found again by the next manager.
  auto record = [&](const std::string& what, const auto& write) {
    try {
      write();
      return true;
    } catch (const std::exception& e) {
      fault(fmt::format("cannot record {} in the catalogue: {}", what, e.what()));
      return false;
    }
  };

  // A run another manager held when we looked may become ours later (that manager died): the
  // queue is re-read from the catalogue whenever a slot is free.
  // Longest first (by the plan's cost estimate, ties in point order): the campaign does not end
  // on one long run with the other cores idle. The order changes no run's result.
  // With study.order = "plan", in the study's enumeration (point) order instead.
  auto queue = [&]() {
    std::vector<CatalogueRun> runs = cat.runs(spec.name);
    if (spec.order == RunOrder::longest_first)
      std::stable_sort(runs.begin(), runs.end(), [](const CatalogueRun& a, const CatalogueRun& b) {
        return a.estimated_particle_steps > b.estimated_particle_steps;
      });
    return runs;
  };
  auto next_run = [&]() -> std::optional<std::pair<CatalogueRun, int>> {
    for (const CatalogueRun& r : queue()) {
      if (!in_plan.count(r.id)) continue;  // a point since removed from the study file: kept, not run
      if (r.status == "done" || r.status == "failed") continue;
      if (std::any_of(workers.begin(), workers.end(), [&](const Worker& w) { return w.id == r.id; })) continue;
      const int fd = try_lock_run(dir, r.id);
      if (fd < 0) {
        skipped[r.id] = true;
        continue;
      }
      // Locked: re-read, since another manager may have finished it since we listed it, and a
      // batch worker's outcome folded in (it may have finished it without a manager).
      if (fs::exists(run_dir(dir, r.id) / "worker.status")) collect_run(cat, dir, r.id, QueueView{}, true);
      const auto now = cat.run(r.id);
      if (!now || now->status == "done" || now->status == "failed") {
        ::close(fd);
        continue;
      }
      // Its worker renamed a complete run file into place, but its manager was killed before
      // recording it: recorded now, not run again.
      const fs::path h5 = run_dir(dir, r.id) / "run.h5";
      if (fs::exists(h5)) {
        const std::string problem = run_file_problem(h5.string(), *now);
        if (problem.empty()) {
          const auto res = read_run_results(h5.string());
          if (record(fmt::format("run {} as done", r.id), [&] {
                cat.adopt_run_file(r.id, res, "its run file was complete when its manager was killed: "
                                              "recorded, not run again");
              }))
            display.message(fmt::format("wetdem study: run {} was complete (run.h5): recorded as done", r.id));
          ::close(fd);
          if (!storage_fault.empty()) return std::nullopt;
          continue;
        }
        display.message(fmt::format("wetdem study: run {}: {}: running it again", r.id, problem));
      }
      if (now->status == "running" &&  // its manager is gone: killed without a chance to record it
          !record(fmt::format("run {} as interrupted", r.id), [&] {
            cat.mark_stale(r.id, "the process running it disappeared (killed); resumed from its checkpoint");
          })) {
        ::close(fd);
        return std::nullopt;
      }
      skipped.erase(r.id);
      return std::make_pair(*cat.run(r.id), fd);
    }
    return std::nullopt;
  };

  auto launch = [&](const CatalogueRun& r, int lock_fd) {
    const fs::path rd = run_dir(dir, r.id);
    const bool has_ckpt = fs::exists(rd / "checkpoint.h5") ||
                          fs::exists(previous_checkpoint((rd / "checkpoint.h5").string()));
    Worker w;
    w.id = r.id;
    w.lock_fd = lock_fd;
    w.wall_before = r.wall_seconds;
    w.plan = plan_of.count(r.id) ? plan_of[r.id] : nullptr;
    const SpawnedRun child = spawn_run_worker(exe, dir, r.id, threads, o.checkpoint_every,
                                              fmt::format("=== attempt {} on {} ===\n", r.attempts + 1, host));
    const pid_t pid = child.pid;
    w.pid = pid;
    w.out_fd = child.out_fd;
    w.started = w.last_update = std::chrono::steady_clock::now();
    if (!record(fmt::format("the start of run {}", r.id), [&] {
          w.attempt = cat.begin_attempt(r.id, host, pid, threads, has_ckpt ? r.checkpoint_time : -1.0,
                                        kVersion, kGitCommit);
        })) {
      // Unrecorded, it must not run: it has computed nothing yet.
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
      ::close(w.out_fd);
      ::close(lock_fd);
      return;
    }
    if (has_ckpt)
      display.message(fmt::format("wetdem study: {} resumes from its checkpoint ({} t = {:.4g} s)", r.id,
                                  r.checkpoint_phase, r.checkpoint_time));
    workers.push_back(std::move(w));
  };

  auto finish = [&](Worker& w, int wstatus) {
    const fs::path rd = run_dir(dir, w.id);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w.started).count();
    std::string outcome, message;
    if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0) {
      try {
        const auto res = read_run_results((rd / "run.h5").string());
        cat.set_results(w.id, res);
        const auto t = res.find("shear_time");
        cat.update_progress(w.id, "done", t == res.end() ? w.t : t->second, 1.0);
        outcome = "done";
      } catch (const std::exception& e) {
        outcome = "failed";
        message = fmt::format("finished, but its results cannot be read: {}", e.what());
      }
    } else if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 75) {
      // A storage fault (wetdem run: no space left, an I/O error): nothing of it was replaced.
      outcome = "interrupted";
      message = "storage: " + (w.storage.empty() ? last_log_line((rd / "log.txt").string()) : w.storage);
      fault(fmt::format("run {} stopped: {}", w.id, message));
    } else if ((WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 130) ||
               (WIFSIGNALED(wstatus) && (WTERMSIG(wstatus) == SIGINT || WTERMSIG(wstatus) == SIGTERM))) {
      outcome = "interrupted";
      message = "stopped by a signal";
    } else {
      outcome = "failed";
      const std::string last = last_log_line((rd / "log.txt").string());
      message = WIFSIGNALED(wstatus) ? fmt::format("killed by signal {}: {}", WTERMSIG(wstatus), last)
                                     : fmt::format("exit {}: {}", WEXITSTATUS(wstatus), last);
    }
    if (!w.recovery.empty()) message += (message.empty() ? "" : "; ") + w.recovery;
    // Recorded before the lock is released: whoever takes the lock next sees the outcome.
    record(fmt::format("the end of run {}", w.id), [&] { cat.end_attempt(w.id, w.attempt, outcome, message, wall); });
    ::close(w.lock_fd);
    ::close(w.out_fd);
    if (outcome == "failed") {
      ++failed_now;
      display.message(fmt::format("wetdem study: run {} failed: {}", w.id, message));
    } else if (outcome == "done") {
      display.message(fmt::format("wetdem study: run {} done in {:.1f} s", w.id, wall));
    }
  };

  auto read_status = [&](Worker& w) {
    char buf[4096];
    const ssize_t n = ::read(w.out_fd, buf, sizeof buf);
    if (n <= 0) return;
    w.buffer.append(buf, static_cast<std::size_t>(n));
    std::size_t pos;
    bool progressed = false;
    while ((pos = w.buffer.find('\n')) != std::string::npos) {
      const std::string line = w.buffer.substr(0, pos);
      w.buffer.erase(0, pos + 1);
      if (line.rfind("status ", 0) == 0) {
        w.phase = key_value(line, "phase");
        w.t = std::atof(key_value(line, "t").c_str());
        w.fraction = std::atof(key_value(line, "fraction").c_str());
        progressed = true;
        // The throughput: simulated time per wall time in this phase, in particle-steps.
        const auto now = std::chrono::steady_clock::now();
        if (w.phase != w.rate_phase) {
          w.rate_phase = w.phase;
          w.rate_t0 = w.t;
          w.rate_wall0 = now;
        } else if (w.plan && w.plan->scene.dt > 0) {
          const double wall = std::chrono::duration<double>(now - w.rate_wall0).count();
          const double dt = w.phase == "deposition" && w.plan->scene.cell ? w.plan->scene.cell->deposition_dt
                                                                          : w.plan->scene.dt;
          if (wall > 0 && w.t > w.rate_t0)
            w.rate = static_cast<double>(w.plan->mobile_particles) * (w.t - w.rate_t0) / dt / wall;
        }
      } else if (line.rfind("checkpoint ", 0) == 0) {
        record("a checkpoint", [&] {
          cat.note_checkpoint(w.id, key_value(line, "phase"), std::atof(key_value(line, "t").c_str()));
        });
      } else if (line.rfind("recovery ", 0) == 0) {
        // Its newest checkpoint did not verify: which one it fell back to, or a restart.
        const auto m = line.find("message=");
        w.recovery = m == std::string::npos ? "recovery: (no message)" : line.substr(m + 8);
        record("a recovery", [&] {
          cat.note_attempt(w.id, w.attempt, std::atof(key_value(line, "resumed_from").c_str()), w.recovery);
        });
        display.message(fmt::format("wetdem study: run {}: {}", w.id, w.recovery));
      } else if (line.rfind("storage ", 0) == 0) {
        const auto m = line.find("message=");
        if (m != std::string::npos) w.storage = line.substr(m + 8);
      } else if (line.rfind("resumed ", 0) == 0) {
        record("a resumption", [&] {
          cat.note_attempt(w.id, w.attempt, std::atof(key_value(line, "t").c_str()), w.recovery);
        });
      }
    }
    const auto now = std::chrono::steady_clock::now();
    if (progressed && now - w.last_update > std::chrono::seconds(5)) {
      record("progress", [&] { cat.update_progress(w.id, w.phase, w.t, w.fraction, w.rate > 0 ? w.rate : -1); });
      w.last_update = now;
    }
  };

  bool forwarded = false;
  for (;;) {
    if ((g_stop || !storage_fault.empty()) && !forwarded) {
      // Ctrl-C reaches the workers too (same process group); SIGTERM to the manager alone must
      // be passed on. Each worker writes its checkpoint and exits with 130.
      if (g_stop)
        display.message(fmt::format("wetdem study: signal {}: stopping the runs after their checkpoints",
                                    static_cast<int>(g_stop)));
      for (const Worker& w : workers) kill(w.pid, SIGTERM);
      forwarded = true;
    }
    while (!g_stop && storage_fault.empty() && static_cast<int>(workers.size()) < jobs) {
      auto next = next_run();
      if (!next) break;
      launch(next->first, next->second);
    }
    if (workers.empty()) break;

    std::vector<pollfd> fds;
    for (const Worker& w : workers) fds.push_back({w.out_fd, POLLIN, 0});
    const int rc = poll(fds.data(), fds.size(), 500);
    if (rc > 0)
      for (std::size_t q = 0; q < fds.size(); ++q)
        if (fds[q].revents & (POLLIN | POLLHUP)) read_status(workers[q]);
    for (std::size_t q = 0; q < workers.size();) {
      int wstatus = 0;
      const pid_t done = waitpid(workers[q].pid, &wstatus, WNOHANG);
      if (done == workers[q].pid) {
        read_status(workers[q]);
        finish(workers[q], wstatus);
        workers.erase(workers.begin() + static_cast<std::ptrdiff_t>(q));
      } else {
        ++q;
      }
    }
    // The campaign line: done / running / waiting, each running run's phase, progress and wall
    // time, and what is left (study/progress.hpp) at this manager's --jobs.
    int done = 0, failed = 0, pending = 0;
    std::vector<RunCost> costs;
    const auto now = std::chrono::steady_clock::now();
    for (const CatalogueRun& r : queue()) {
      if (!in_plan.count(r.id)) continue;
      if (r.status == "done") ++done;
      else if (r.status == "failed") ++failed;
      else if (r.status != "running") ++pending;
      const auto w = std::find_if(workers.begin(), workers.end(), [&](const Worker& x) { return x.id == r.id; });
      if (r.status == "done" && !done_results.count(r.id)) done_results[r.id] = cat.results(r.id);
      // "running" without a worker here: another manager's (it holds the lock), else stale.
      const std::string st = w != workers.end() || (r.status == "running" && run_is_locked(dir, r.id)) ? "running"
                             : r.status == "running"                                                 ? "interrupted"
                                                                                                     : r.status;
      RunCost c = run_cost(r, r.status == "done" ? done_results[r.id] : std::map<std::string, double>{}, st);
      if (w != workers.end()) {
        c.threads = threads;
        c.throughput = w->rate;
        if (w->phase == "deposition" || w->phase == "shear") c.phase = w->phase, c.t = w->t;
      }
      costs.push_back(c);
    }
    std::string line = fmt::format("wetdem study {}: {}/{} done, {} failed, {} waiting, {} running", spec.name,
                                   done, plans.size(), failed, pending, workers.size());
    for (const Worker& w : workers)
      line += fmt::format("  [{} {} {:.0f}% {}]", w.id.substr(0, 8), w.phase, 100 * w.fraction,
                          duration_text(w.wall_before + std::chrono::duration<double>(now - w.started).count()));
    line += fmt::format("  {}", duration_text(std::chrono::duration<double>(now - t_start).count()));
    const CampaignEstimate est = estimate_campaign(costs, jobs, threads, kPlanParticleStepsPerCoreSecond);
    if (est.runs_left > 0)
      line += fmt::format("; ~{:.3g} core-h left, ends in {} (about {})", est.remaining_core_hours,
                          duration_text(est.remaining_seconds), utc_minutes(now_seconds() + est.remaining_seconds));
    display.show(line);
  }
  display.clear();
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);

  int done = 0, failed = 0, other = 0;
  for (const CatalogueRun& r : cat.runs(spec.name)) {
    if (!in_plan.count(r.id)) continue;
    if (r.status == "done") ++done;
    else if (r.status == "failed") ++failed;
    else ++other;
  }
  const std::size_t elsewhere = skipped.size();
  display.message(fmt::format("wetdem study {}: {} of {} runs done, {} failed, {} not done{}", spec.name, done,
                              plans.size(), failed, other,
                              elsewhere ? fmt::format(" ({} being run by another process)", elsewhere) : ""));
  if (!storage_fault.empty()) {
    // Said even with --quiet: it is why the campaign stopped.
    std::fprintf(stderr,
                 "wetdem study %s: stopped by a storage fault: %s. Free space (or mend the disk) and run "
                 "the same command again: it resumes from the last good checkpoints\n",
                 spec.name.c_str(), storage_fault.c_str());
    return 75;
  }
  if (g_stop) return 130;
  return failed > 0 ? 1 : 0;
}

}  // namespace wetdem
