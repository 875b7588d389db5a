#include "study/worker.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <stdexcept>

#include "common/exit_codes.hpp"
#include "db/catalogue.hpp"
#include "study/results.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_pool_signal(int sig) { g_stop = sig; }

struct SpawnedRun {
  pid_t pid = -1;
  int out_fd = -1;  // read end of the child's stdout, close-on-exec
};

// The child of the protocol (see the header), dying with this process.
SpawnedRun spawn_run_worker(const std::string& exe, const std::string& dir, const std::string& id, int threads,
                            double checkpoint_every, const std::string& log_header) {
  const RunDir rd = StudyDir(dir).run(id);
  int pipefd[2];
  if (pipe2(pipefd, O_CLOEXEC) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  const std::string log = rd.log().string();
  const int log_fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log_fd < 0) {
    ::close(pipefd[0]);
    ::close(pipefd[1]);
    throw std::runtime_error(fmt::format("{}: cannot open: {}", log, std::strerror(errno)));
  }
  if (::write(log_fd, log_header.data(), log_header.size()) < 0) { /* the log is best effort */ }
  std::vector<std::string> args{exe, "run", rd.scene().string(), "--out", rd.path.string(),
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

}  // namespace

std::map<std::string, std::string> parse_fields(const std::string& line) {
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

std::string StatusLine::text(const std::string& key) const {
  const auto it = fields.find(key);
  return it == fields.end() ? std::string() : it->second;
}

double StatusLine::number(const std::string& key) const { return std::atof(text(key).c_str()); }

StatusLine parse_status_line(const std::string& line) {
  StatusLine s;
  s.kind = line.substr(0, line.find(' '));
  try {
    s.fields = parse_fields(line);
  } catch (const std::invalid_argument&) {
    s.fields.clear();
  }
  return s;
}

std::string last_log_line(const std::string& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last.empty() ? "no message" : last;
}

WorkerExit classify_exit(int wstatus, const RunDir& run, const std::string& storage) {
  WorkerExit x;
  x.exit = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
  if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == kExitOk) {
    x.outcome = "done";
  } else if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == kExitStorage) {
    // A storage fault (no space left, an I/O error): nothing of it was replaced; resumable once
    // fixed, not a failed run.
    x.outcome = "interrupted";
    x.storage = true;
    x.message = "storage: " + (storage.empty() ? last_log_line(run.log().string()) : storage);
  } else if ((WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == kExitInterrupted) ||
             (WIFSIGNALED(wstatus) && (WTERMSIG(wstatus) == SIGINT || WTERMSIG(wstatus) == SIGTERM))) {
    x.outcome = "interrupted";
    x.message = "stopped by a signal";
  } else {
    x.outcome = "failed";
    const std::string last = last_log_line(run.log().string());
    x.message = WIFSIGNALED(wstatus) ? fmt::format("killed by signal {}: {}", WTERMSIG(wstatus), last)
                                     : fmt::format("exit {}: {}", WEXITSTATUS(wstatus), last);
  }
  return x;
}

std::string with_note(const std::string& message, const std::string& note) {
  if (note.empty()) return message;
  return message + (message.empty() ? "" : "; ") + note;
}

std::string record_finished_run(Catalogue& cat, const std::string& id, const std::string& run_file, double t) {
  try {
    const auto res = read_run_results(run_file);
    cat.set_results(id, res);
    const auto shear = res.find("shear_time");
    cat.update_progress(id, "done", shear == res.end() ? t : shear->second, 1.0);
    return {};
  } catch (const std::exception& e) {
    return fmt::format("finished, but its results cannot be read: {}", e.what());
  }
}

// --- the pool ------------------------------------------------------------------------------------

namespace {

// SIGINT and SIGTERM noted in g_stop while the pool runs; the handlers before it restored after.
class StopSignals {
 public:
  StopSignals() {
    struct sigaction sa {};
    sa.sa_handler = on_pool_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~StopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

 private:
  struct sigaction old_int_ {}, old_term_ {};
};

// One read of the child's stdout (all of it until EOF when `all`): each complete line noted and
// handed to the client.
void read_lines(PoolRun& r, PoolClient& client, bool all) {
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(r.out_fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      r.eof = true;
      break;
    }
    r.buffer.append(buf, static_cast<std::size_t>(n));
    std::size_t pos;
    while ((pos = r.buffer.find('\n')) != std::string::npos) {
      const std::string text = r.buffer.substr(0, pos);
      r.buffer.erase(0, pos + 1);
      const StatusLine line = parse_status_line(text);
      if (line.kind == "status") {
        r.phase = line.text("phase");
        r.t = line.number("t");
        r.fraction = line.number("fraction");
      } else if (line.kind == "recovery") {
        const auto m = line.fields.find("message");
        r.recovery = m == line.fields.end() ? "recovery: (no message)" : m->second;
      } else if (line.kind == "storage") {
        const auto m = line.fields.find("message");
        if (m != line.fields.end()) r.storage = m->second;
      }
      client.line(r, line);
    }
    if (!all) break;
  }
  client.lines_read(r);
}

}  // namespace

int run_pool(const PoolOptions& o, PoolClient& client) {
  g_stop = 0;
  const StopSignals signals;

  std::vector<PoolRun> running;
  bool forwarded = false;
  for (;;) {
    if ((g_stop || client.halt()) && !forwarded) {
      client.stopping(static_cast<int>(g_stop), running);
      for (const PoolRun& r : running) kill(r.pid, SIGTERM);
      forwarded = true;
    }
    while (!g_stop && !client.halt() && static_cast<int>(running.size()) < o.jobs) {
      std::optional<PoolStart> s = client.next();
      if (!s) break;
      PoolRun r;
      r.id = s->id;
      r.lock_fd = s->lock_fd;
      SpawnedRun child;
      try {
        child = spawn_run_worker(o.exe, o.dir, s->id, o.threads, o.checkpoint_every, s->log_header);
      } catch (...) {
        ::close(r.lock_fd);
        throw;
      }
      r.pid = child.pid;
      r.out_fd = child.out_fd;
      r.started = std::chrono::steady_clock::now();
      if (!client.started(r)) {
        kill(r.pid, SIGKILL);
        waitpid(r.pid, nullptr, 0);
        ::close(r.out_fd);
        ::close(r.lock_fd);
        continue;
      }
      running.push_back(std::move(r));
    }
    if (running.empty()) break;

    std::vector<pollfd> fds;
    std::vector<std::size_t> of;
    bool exiting = false;  // a child has closed its stdout: it is exiting, and is reaped at once
    for (std::size_t q = 0; q < running.size(); ++q)
      if (!running[q].eof) fds.push_back({running[q].out_fd, POLLIN, 0}), of.push_back(q);
      else exiting = true;
    if (poll(fds.data(), fds.size(), exiting ? 1 : o.poll_ms) > 0)
      for (std::size_t k = 0; k < fds.size(); ++k)
        if (fds[k].revents & (POLLIN | POLLHUP | POLLERR)) read_lines(running[of[k]], client, false);
    for (std::size_t q = 0; q < running.size();) {
      PoolRun& r = running[q];
      int wstatus = 0;
      const pid_t w = waitpid(r.pid, &wstatus, WNOHANG);
      if (w < 0 && errno != EINTR) throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
      if (w != r.pid) {
        ++q;
        continue;
      }
      if (!r.eof) read_lines(r, client, true);
      client.finished(r, classify_exit(wstatus, StudyDir(o.dir).run(r.id), r.storage));
      // Released after the client has recorded the outcome: whoever takes the lock next sees it.
      ::close(r.out_fd);
      ::close(r.lock_fd);
      running.erase(running.begin() + static_cast<std::ptrdiff_t>(q));
    }
    client.tick(running);
  }
  return static_cast<int>(g_stop);
}

}  // namespace wetdem
