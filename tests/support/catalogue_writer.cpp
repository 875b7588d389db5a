// A test helper for tests/cli/test_storage_kill.sh: writes a study catalogue (db/catalogue.hpp)
// in a loop, as a study manager does, so that it can be killed with SIGKILL at any moment, and
// checks afterwards that every change is either wholly there or not at all.
//
//   catalogue_writer write DB    loops forever over 8 runs: begin_attempt, note_checkpoint,
//                                update_progress, set_results (20 keys, all = the attempt
//                                number), end_attempt (done, failed or interrupted in turn); after
//                                each call returns (its transaction committed) prints one line
//                                "KIND RUN ATTEMPT [OUTCOME]" on stdout, flushed
//   catalogue_writer verify DB LOG   checks the catalogue against the lines printed by all the
//                                writers killed so far; prints what is wrong, exit 1 if anything
//
// What verify checks: PRAGMA integrity_check; per run, runs.attempts equals the number and the
// highest of its attempt rows (begin_attempt is one transaction); its results are none or all 20
// keys with one value (set_results); its status is its last attempt's outcome once that ended,
// else running (end_attempt, begin_attempt); and every line printed, i.e. every change reported
// committed, is in the catalogue (durability: a killed process loses no committed transaction).
#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "db/catalogue.hpp"

using namespace wetdem;

namespace {

constexpr int kRuns = 8;
constexpr int kKeys = 20;

std::string run_name(int r) { return fmt::format("{:016x}", 0xabc0 + r); }

void say(const std::string& line) {
  const std::string l = line + "\n";
  // One write per line: a line is printed whole or not at all.
  if (::write(STDOUT_FILENO, l.data(), l.size()) < 0) std::_Exit(3);
}

int write_loop(const std::string& db) {
  Catalogue cat = Catalogue::open(db);
  cat.upsert_study("torture", "torture.toml", "[study]", "Bo = 9 gamma / (4 rho_p d_p^2 g)");
  for (int r = 0; r < kRuns; ++r) {
    CatalogueRun run;
    run.id = run_name(r);
    run.scene_text = fmt::format("[simulation]\nseed = {}\n", r);
    run.canonical = "canonical " + run.id;
    cat.add_run("torture", r, run);
  }
  std::mt19937 rng(static_cast<unsigned>(getpid()));
  const char* const outcomes[] = {"done", "failed", "interrupted"};
  for (long i = 0;; ++i) {
    const int r = static_cast<int>(rng() % kRuns);
    const std::string id = run_name(r);
    const std::int64_t a = cat.begin_attempt(id, "torture-host", getpid(), 1, -1, "v", "c");
    say(fmt::format("begin {} {}", id, a));
    cat.note_checkpoint(id, "shear", 0.001 * static_cast<double>(a));
    cat.update_progress(id, "shear", 0.001 * static_cast<double>(a), 0.5);
    std::map<std::string, double> res;
    for (int k = 0; k < kKeys; ++k) res[fmt::format("key_{:02d}", k)] = static_cast<double>(a);
    cat.set_results(id, res);
    say(fmt::format("results {} {}", id, a));
    const char* outcome = outcomes[i % 3];
    cat.end_attempt(id, a, outcome, fmt::format("attempt {}", a), 0.01);
    say(fmt::format("end {} {} {}", id, a, outcome));
  }
}

int verify(const std::string& db, const std::string& log) {
  int problems = 0;
  auto bad = [&](const std::string& m) {
    std::printf("catalogue_writer verify: %s\n", m.c_str());
    ++problems;
  };
  Catalogue cat = Catalogue::open(db);
  const std::string integrity = cat.integrity_check();
  if (integrity != "ok") bad("integrity_check: " + integrity);

  // What the writers reported committed: per run, the highest attempt begun, whose results were
  // set, and each ended attempt's outcome.
  std::map<std::string, std::int64_t> begun, results;
  std::map<std::pair<std::string, std::int64_t>, std::string> ended;
  long lines = 0;
  {
    std::ifstream in(log);
    std::string line;
    while (std::getline(in, line)) {
      if (in.eof()) break;  // a last line without its newline: not reported
      std::istringstream ss(line);
      std::string kind, id, outcome;
      std::int64_t a = 0;
      ss >> kind >> id >> a >> outcome;
      ++lines;
      if (kind == "begin") begun[id] = std::max(begun[id], a);
      if (kind == "results") results[id] = std::max(results[id], a);
      if (kind == "end") ended[{id, a}] = outcome;
    }
  }

  long attempts_total = 0;
  for (const CatalogueRun& r : cat.runs("torture")) {
    const auto att = cat.attempts(r.id);
    attempts_total += static_cast<long>(att.size());
    std::int64_t highest = 0;
    for (const auto& a : att) highest = std::max(highest, a.attempt);
    if (r.attempts != static_cast<std::int64_t>(att.size()) || r.attempts != highest)
      bad(fmt::format("run {}: attempts = {}, but {} attempt rows up to {}", r.id, r.attempts,
                      att.size(), highest));
    const auto res = cat.results(r.id);
    if (!res.empty()) {
      if (res.size() != static_cast<std::size_t>(kKeys))
        bad(fmt::format("run {}: {} of {} result keys: a set_results half there", r.id, res.size(), kKeys));
      for (const auto& [k, v] : res)
        if (v != res.begin()->second) bad(fmt::format("run {}: results from two attempts ({} = {})", r.id, k, v));
    }
    if (!att.empty()) {
      const auto& last = att.back();
      const std::string expected = last.ended.empty() ? "running" : last.outcome;
      if (r.status != expected)
        bad(fmt::format("run {}: status {}, but its last attempt {} says {}", r.id, r.status,
                        last.attempt, expected));
    } else if (r.status != "pending") {
      bad(fmt::format("run {}: status {} without attempts", r.id, r.status));
    }
    // Durability of what was reported.
    if (begun.count(r.id) && highest < begun[r.id])
      bad(fmt::format("run {}: attempt {} was reported begun, the catalogue has {}", r.id, begun[r.id], highest));
    if (results.count(r.id) && (res.empty() || res.begin()->second < static_cast<double>(results[r.id])))
      bad(fmt::format("run {}: results of attempt {} were reported set, the catalogue has {}", r.id,
                      results[r.id], res.empty() ? std::string("none") : fmt::format("{}", res.begin()->second)));
    for (const auto& a : att) {
      const auto e = ended.find({r.id, a.attempt});
      if (e != ended.end() && (a.ended.empty() || a.outcome != e->second))
        bad(fmt::format("run {}: attempt {} was reported ended {}, the catalogue has '{}'", r.id, a.attempt,
                        e->second, a.outcome));
    }
  }
  for (const auto& [key, outcome] : ended)
    if (!begun.count(key.first) || begun[key.first] < key.second)
      bad(fmt::format("run {}: attempt {} ended before it was begun (the log is not in order)", key.first, key.second));
  std::printf("catalogue_writer verify: %ld reported changes, %ld attempts in the catalogue, %d problem(s)\n",
              lines, attempts_total, problems);
  return problems == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  try {
    if (args.size() == 2 && args[0] == "write") return write_loop(args[1]);
    if (args.size() == 3 && args[0] == "verify") return verify(args[1], args[2]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "catalogue_writer: %s\n", e.what());
    return 1;
  }
  std::fprintf(stderr, "usage: catalogue_writer write DB | verify DB LOG\n");
  return 2;
}
