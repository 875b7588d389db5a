#include "study/worker_status.hpp"

#include <fmt/format.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>

#include "common/atomic_file.hpp"
#include "common/utc.hpp"
#include "db/catalogue.hpp"
#include "study/study_dir.hpp"
#include "study/worker.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

// A value of worker.status holds no blank: an empty one is written as "-".
std::string word(const std::string& v) {
  if (v.empty()) return "-";
  std::string out = v;
  for (char& c : out)
    if (std::isspace(static_cast<unsigned char>(c))) c = '_';
  return out;
}
std::string unword(const std::string& v) { return v == "-" ? std::string() : v; }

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

}  // namespace

std::string one_line(const std::string& v) {
  std::string out = v;
  for (char& c : out)
    if (c == '\n' || c == '\r') c = ' ';
  return out;
}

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
      const auto f = parse_fields(line);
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

CollectSummary fold_worker_status(Catalogue& cat, const std::string& dir, const std::string& id,
                                  const TaskRunning& task_running, bool lock_held) {
  CollectSummary sum;
  const RunDir rd = StudyDir(dir).run(id);
  const std::string file = rd.worker_status().string();
  WorkerStatus st = read_worker_status(file);
  if (st.attempts.empty()) return sum;
  ++sum.runs;
  // A running attempt is someone's while its lock is held or Slurm runs its task (on a
  // filesystem whose locks the nodes do not share, the batch system is what tells).
  auto live = [&](const WorkerAttempt& a) {
    if (lock_held) return false;
    return run_is_locked(dir, id) || (task_running && task_running(a.job));
  };
  if (st.attempts.back().outcome == "running" && !live(st.attempts.back())) {
    // The worker may have ended it between the read and the lock test: it records the outcome
    // before it lets go of the lock, so a second read has it.
    st = read_worker_status(file);
    if (st.attempts.back().outcome == "running" && !live(st.attempts.back())) {
      st.attempts.back().outcome = "interrupted";
      st.attempts.back().message = kStaleWorkerMessage;
      st.attempts.back().ended = utc_now();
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
      const std::string why = record_finished_run(cat, id, rd.run_file().string(), st.t);
      if (!why.empty()) {
        a.outcome = "failed";
        a.message = why;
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

}  // namespace wetdem
