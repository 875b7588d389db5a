// `wetdem study plan|run|status|results`: a study file in, a campaign of runs out (study/).
// `wetdem study submit|worker|collect`: the same campaign on a Slurm cluster (study/slurm.hpp).
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include "cli/commands.hpp"
#include "db/catalogue.hpp"
#include "reports/report.hpp"
#include "study/analysis.hpp"
#include "study/check.hpp"
#include "study/progress.hpp"
#include "study/regime.hpp"
#include "study/results.hpp"
#include "study/scheduler.hpp"
#include "study/slurm.hpp"
#include "study/study_dir.hpp"
#include "study/study_file.hpp"

namespace fs = std::filesystem;

namespace wetdem::cli {
namespace {

std::string catalogue_path(const std::string& dir) { return StudyDir(dir).catalogue().string(); }

// Misuse of the command line: the message, then the subcommand's usage; exit code 2.
int misuse(const StudyOptions& o, const std::string& what) {
  std::fprintf(stderr, "wetdem: %s\n%s\n", what.c_str(), o.usage.c_str());
  return kExitBadInput;
}

// Why DIR is not a study directory (one that holds catalogue.sqlite), if it is not. Nothing is
// created: opening a catalogue that is not there would make an empty one.
std::optional<std::string> not_a_study_dir(const std::string& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return fmt::format("{}: no such study directory", dir);
  if (!fs::is_directory(dir, ec)) return fmt::format("{}: not a directory", dir);
  if (!fs::exists(catalogue_path(dir), ec))
    return fmt::format("{}: not a study directory (no catalogue.sqlite in it)", dir);
  return std::nullopt;
}

// `study run` and `submit` make DIR (and its parents) unless it is there: a file in its place is
// misuse. (An existing directory without a catalogue is allowed: a manager killed right after
// making it leaves one.)
std::optional<std::string> not_a_new_study_dir(const std::string& dir) {
  std::error_code ec;
  if (dir.empty() || fs::is_directory(dir, ec) || !fs::exists(dir, ec)) return std::nullopt;
  return fmt::format("{}: not a directory", dir);
}

// --study NAME and --run ID must name what the catalogue holds.
std::optional<std::string> unknown_selection(const StudyOptions& o, const Catalogue& cat) {
  const std::vector<std::string> studies = cat.studies();
  if (!o.study.empty() && std::find(studies.begin(), studies.end(), o.study) == studies.end())
    return fmt::format("{}: no study '{}' (the directory holds {})", o.dir, o.study,
                       studies.empty() ? std::string("none") : fmt::format("{}", fmt::join(studies, ", ")));
  if (!o.run.empty()) {
    bool found = false;
    for (const CatalogueRun& r : cat.runs(o.study)) found = found || r.id == o.run;
    if (!found)
      return fmt::format("{}: no run '{}'{} (`wetdem study status {}` lists the ids)", o.dir, o.run,
                         o.study.empty() ? "" : " in study '" + o.study + "'", o.dir);
  }
  return std::nullopt;
}

std::string csv_number(double v) { return std::isfinite(v) ? fmt::format("{}", v) : std::string("nan"); }

// A CSV field: quoted (RFC 4180) when it holds a comma, a quote or a line break.
std::string csv_field(const std::string& v) {
  if (v.find_first_of(",\"\n\r") == std::string::npos) return v;
  std::string out = "\"";
  for (const char c : v) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// The widths of the scene columns: each as wide as its key and its widest value.
std::vector<int> column_widths(const std::vector<std::string>& keys,
                               const std::vector<std::map<std::string, std::string>>& rows) {
  std::vector<int> w;
  for (const std::string& k : keys) {
    std::size_t n = k.size();
    for (const auto& row : rows)
      if (const auto it = row.find(k); it != row.end()) n = std::max(n, it->second.size());
    w.push_back(static_cast<int>(n));
  }
  return w;
}
std::string scene_header(const std::vector<std::string>& keys, const std::vector<int>& w) {
  std::string out;
  for (std::size_t k = 0; k < keys.size(); ++k) out += fmt::format(" {:<{}}", keys[k], w[k]);
  return out;
}
std::string scene_cells(const std::vector<std::string>& keys, const std::vector<int>& w,
                        const std::map<std::string, std::string>& row) {
  std::string out;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const auto it = row.find(keys[k]);
    out += fmt::format(" {:<{}}", it == row.end() ? std::string("-") : it->second, w[k]);
  }
  return out;
}

int plan(const StudyOptions& o) {
  const StudySpec spec = load_study(o.file, o.sets);
  const std::vector<RunPlan> plans = enumerate_runs(spec);
  // Refused before anything is printed when the runs would record nothing the analysis uses.
  for (const std::string& w : check_recorded_outputs(spec, plans))
    std::fprintf(stderr, "wetdem: warning: %s\n", w.c_str());
  const std::string dir = o.dir.empty() ? default_study_dir(spec) : o.dir;
  // Read-only use of an existing catalogue: which runs are already there and in what state.
  std::map<std::string, std::string> known;
  if (fs::exists(catalogue_path(dir))) {
    Catalogue cat = Catalogue::open(catalogue_path(dir));
    for (const CatalogueRun& r : cat.runs()) known[r.id] = r.status;
  }
  std::vector<std::map<std::string, std::string>> rows;
  for (const RunPlan& p : plans) rows.emplace_back(p.scene_values.begin(), p.scene_values.end());
  const std::vector<int> widths = column_widths(spec.scene_keys, rows);
  std::printf("study %s: %zu runs from %s\n", spec.name.c_str(), plans.size(), spec.base.c_str());
  std::printf("%s\n", spec.bond_convention.statement().c_str());
  std::printf("%-16s %9s %10s %7s %7s%s %11s %6s %3s %9s %10s %9s  %s\n", "id", "Bo", "gamma",
              "rho_p", "V", scene_header(spec.scene_keys, widths).c_str(), "A_n", "seed", "rep",
              "particles", "p-steps", "core_s", "state");
  double total = 0;
  for (std::size_t k = 0; k < plans.size(); ++k) {
    const RunPlan& p = plans[k];
    const double seconds = p.estimated_particle_steps / kPlanParticleStepsPerCoreSecond;
    const auto kn = known.find(p.id);
    const std::string state = kn == known.end() ? "new" : kn->second;
    if (state != "done") total += seconds / 3600.0;
    std::printf("%-16s %9.4f %10.5g %7.5g %7.4g%s %11.5g %6llu %3d %9lld %10.3g %9.3g  %s\n",
                p.id.c_str(), p.bond, p.gamma, p.rho_p, p.v_shear,
                scene_cells(spec.scene_keys, widths, rows[k]).c_str(), p.damping_an,
                static_cast<unsigned long long>(p.seed), p.replica,
                static_cast<long long>(p.mobile_particles), p.estimated_particle_steps, seconds,
                state.c_str());
  }
  std::printf("estimated cost of the runs not done: %.3g core-hours at %.0e particle-steps/s per core "
              "(deposition counted at its max_duration, an upper bound); directory %s\n",
              total, kPlanParticleStepsPerCoreSecond, dir.c_str());
  return kExitOk;
}

int status(const StudyOptions& o) {
  if (const auto why = not_a_study_dir(o.dir)) return misuse(o, *why);
  // What batch workers wrote is folded in first; squeue only tells which tasks wait or run.
  QueueView queue;
  {
    Catalogue cat = Catalogue::open(catalogue_path(o.dir));
    if (const auto why = unknown_selection(o, cat)) return misuse(o, *why);
    std::vector<std::string> jobs;
    for (const CatalogueRun& r : cat.runs())
      if (r.status != "done" && !r.slurm_job.empty()) jobs.push_back(r.slurm_job);
    queue = query_squeue(jobs);
  }
  collect_study(o.dir, &queue);
  Catalogue cat = Catalogue::open(catalogue_path(o.dir));
  const double now = now_seconds();
  for (const std::string& study : cat.studies()) {
    if (!o.study.empty() && study != o.study) continue;
    const auto runs = cat.runs(study);
    if (!o.run.empty() &&
        std::none_of(runs.begin(), runs.end(), [&](const CatalogueRun& r) { return r.id == o.run; }))
      continue;
    const std::vector<std::string> keys = cat.study(study)->scene_keys;
    std::vector<std::map<std::string, std::string>> rows;
    for (const CatalogueRun& r : runs) rows.push_back(r.scene);
    const std::vector<int> widths = column_widths(keys, rows);
    std::map<std::string, int> count;
    std::vector<RunCost> costs;
    int running = 0;
    std::printf("study %s: %zu runs\n", study.c_str(), runs.size());
    std::printf("%-16s %9s %9s %7s %7s%s %-12s %-11s %6s %10s %8s %8s  %s\n", "id", "Bo", "gamma", "rho_p", "V",
                scene_header(keys, widths).c_str(), "status", "phase", "done%", "t", "attempts", "wall_s", "note");
    for (const CatalogueRun& r : runs) {
      std::string st = r.status, note = r.failure;
      const std::string queued = st == "done" ? std::string() : queue.active(r.slurm_job);
      // "running" with nobody holding the lock (nor Slurm running its task): its manager or
      // worker was killed; the next `study run` or `study submit` resumes it from its checkpoint.
      if (st == "running" && !run_is_locked(o.dir, r.id) && queued != "RUNNING") {
        st = "interrupted";
        note = "no process: killed; resumes from its checkpoint";
      } else if (st != "running" && queued == "RUNNING") {
        st = "running";  // its worker is starting
      } else if (st != "running" && !queued.empty()) {
        st = "queued";
        note.clear();
      }
      const std::map<std::string, double> res = st == "done" ? cat.results(r.id) : std::map<std::string, double>{};
      costs.push_back(run_cost(r, res, st == "queued" ? "pending" : st));
      running += st == "running" ? 1 : 0;
      if (!o.run.empty() && r.id != o.run) continue;
      if (note.empty() && r.checkpoint_time >= 0 && st != "done")
        note = fmt::format("checkpoint: {} t = {:.4g} s", r.checkpoint_phase, r.checkpoint_time);
      if (!r.slurm_job.empty() && st != "done")
        note += fmt::format("{}Slurm {}{}", note.empty() ? "" : "; ", r.slurm_job,
                            queued.empty() ? "" : " " + queued);
      // A fallback to an older checkpoint, a storage fault (study/check.hpp).
      const std::vector<CatalogueAttempt> attempts = cat.attempts(r.id);
      if (const std::string fault = storage_note(attempts, st); !fault.empty())
        note += (note.empty() ? "" : "; ") + fault;
      // A running run's wall time so far: its earlier attempts and the open one until now.
      const double wall = st == "running" ? elapsed_wall_seconds(r, attempts, now) : r.wall_seconds;
      if (st == "running" && r.throughput > 0)
        note += fmt::format("{}{:.3g} particle-steps/s", note.empty() ? "" : "; ", r.throughput);
      ++count[st];
      std::printf("%-16s %9.4f %9.5g %7.5g %7.4g%s %-12s %-11s %6.1f %10.4g %8lld %8.1f  %s\n", r.id.c_str(),
                  r.bond, r.gamma, r.rho_p, r.v_shear, scene_cells(keys, widths, r.scene).c_str(), st.c_str(),
                  r.phase.empty() ? "-" : r.phase.c_str(), 100 * r.progress, r.sim_time,
                  static_cast<long long>(r.attempts), wall, note.c_str());
    }
    std::string summary;
    for (const auto& [s, n] : count) summary += fmt::format("{}{} {}", summary.empty() ? "" : ", ", n, s);
    std::printf("%s\n", summary.c_str());
    // What is left, at --jobs or the number running now (else one per core).
    if (o.run.empty()) {
      const int jobs = o.jobs > 0 ? o.jobs
                       : running > 0 ? running
                                     : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      const CampaignEstimate e = estimate_campaign(costs, jobs, 1, kPlanParticleStepsPerCoreSecond);
      std::printf("%s\n", estimate_line(e, jobs, now).c_str());
    }
  }
  if (queue.asked && !queue.available)
    std::printf("(squeue is not available here: runs queued in Slurm show as pending or interrupted)\n");
  return kExitOk;
}

int collect(const StudyOptions& o) {
  if (const auto why = not_a_study_dir(o.dir)) return misuse(o, *why);
  const CollectSummary s = collect_study(o.dir);
  std::printf("collected %s: %d run(s) with worker records, %d attempt(s) recorded or updated (%d done, "
              "%d failed, %d interrupted)\n",
              o.dir.c_str(), s.runs, s.folded, s.done, s.failed, s.interrupted);
  return kExitOk;
}

int submit(const StudyOptions& o) {
  if (const auto why = not_a_new_study_dir(o.dir)) return misuse(o, *why);
  SubmitOptions s;
  s.study_file = o.file;
  s.sets = o.sets;
  s.dir = o.dir;
  s.partition = o.partition;
  s.time = o.time;
  s.cpus_per_task = o.cpus_per_task;
  s.max_parallel = o.max_parallel;
  s.runs_per_task = o.runs_per_task;
  s.checkpoint_every = o.checkpoint_every;
  s.signal_seconds = o.signal_seconds;
  s.sbatch_args = o.sbatch_args;
  s.retry_failed = o.retry_failed;
  s.dry_run = o.dry_run;
  return submit_slurm(s) == 0 ? kExitOk : kExitError;
}

int worker(const StudyOptions& o) {
  if (const auto why = not_a_study_dir(o.dir)) return misuse(o, *why);
  WorkerOptions w;
  w.dir = o.dir;
  w.tasks = o.tasks;
  w.index = o.index;
  w.threads = o.threads;
  w.checkpoint_every = o.checkpoint_every;
  return run_worker(w);
}

int results(const StudyOptions& o) {
  if (const auto why = not_a_study_dir(o.dir)) return misuse(o, *why);
  Catalogue cat = Catalogue::open(catalogue_path(o.dir));
  if (const auto why = unknown_selection(o, cat)) return misuse(o, *why);
  struct Row {
    std::string study;
    CatalogueRun run;
    std::map<std::string, double> res;
  };
  std::vector<Row> rows;
  std::set<std::string> keys;
  for (const std::string& study : cat.studies()) {
    if (!o.study.empty() && study != o.study) continue;
    for (const CatalogueRun& r : cat.runs(study)) {
      Row row{study, r, cat.results(r.id)};
      // Results recorded before issue 18 (band_cells without band_phi_all or band_bulk_cells)
      // hold band_phi and band_bo_local over every band cell, and those recorded before the heap
      // (heave_dp without heap_dp) lack it: read them again from the run file, as the report does
      // (study/results.hpp read_band_bulk recomputes the bulk), when it can be.
      const bool before_bulk = row.res.count("band_cells") && !row.res.count("band_phi_all") &&
                               !row.res.count("band_bulk_cells");
      const bool before_heap = row.res.count("heave_dp") && !row.res.count("heap_dp");
      if (r.status == "done" && (before_bulk || before_heap)) {
        try {
          row.res = read_run_results(StudyDir(o.dir).run(r.id).run_file().string());
        } catch (const std::exception&) {
        }
      }
      for (const auto& [k, v] : row.res) keys.insert(k);
      rows.push_back(std::move(row));
    }
  }
  // The swept scene keys of the studies listed, in their order: a column each, after status.
  std::vector<std::string> scene_keys;
  for (const std::string& study : cat.studies()) {
    if (!o.study.empty() && study != o.study) continue;
    const std::vector<std::string> own = cat.study(study)->scene_keys;
    for (const std::string& k : own)
      if (std::find(scene_keys.begin(), scene_keys.end(), k) == scene_keys.end()) scene_keys.push_back(k);
  }
  if (o.by_point) {
    // One row per point (its replicas: the runs that differ only in their seed, study/analysis.hpp
    // replica_point_key), per study: each result's mean over the point's done runs, its 95 % t
    // interval (empty for a single run: no interval) and the number of runs with a value.
    std::string header = "study,ids,bond,gamma,rho_p,v_shear,damping_an,runs,runs_done";
    for (const auto& k : scene_keys) header += "," + csv_field(k);
    for (const auto& k : keys) header += fmt::format(",{0},{0}_lo,{0}_hi,{0}_n", k);
    std::cout << header << '\n';
    std::vector<std::string> point_keys;
    for (const Row& row : rows)
      point_keys.push_back(row.study + '\n' + replica_point_key(row.run.canonical));
    for (const std::vector<std::size_t>& g : group_by_key(point_keys)) {
      const Row& first = rows[g.front()];
      const CatalogueRun& r = first.run;
      std::string ids;
      std::size_t done = 0;
      for (std::size_t i : g) {
        ids += (ids.empty() ? "" : " ") + rows[i].run.id;
        done += rows[i].run.status == "done";
      }
      std::cout << first.study << ',' << ids << ',' << csv_number(r.bond) << ','
                << csv_number(r.gamma) << ',' << csv_number(r.rho_p) << ',' << csv_number(r.v_shear)
                << ',' << csv_number(r.damping_an) << ',' << g.size() << ',' << done;
      for (const auto& k : scene_keys) {
        const auto it = r.scene.find(k);
        std::cout << ',' << (it == r.scene.end() ? std::string() : csv_field(it->second));
      }
      for (const auto& k : keys) {
        std::vector<double> x;
        for (std::size_t i : g) {
          if (rows[i].run.status != "done") continue;
          const auto it = rows[i].res.find(k);
          if (it != rows[i].res.end()) x.push_back(it->second);
        }
        if (x.empty()) {
          std::cout << ",,,,0";
          continue;
        }
        if (result_name(k, x.front())) {  // categorical (regime): the name when all agree
          const bool same =
              std::all_of(x.begin(), x.end(), [&](double v) { return v == x.front(); });
          std::cout << ',' << (same ? *result_name(k, x.front()) : std::string("mixed")) << ",,,"
                    << x.size();
          continue;
        }
        const ReplicaMean m = replica_mean(x);
        std::cout << ',' << csv_number(m.mean) << ',' << (m.has_interval() ? csv_number(m.lo) : "")
                  << ',' << (m.has_interval() ? csv_number(m.hi) : "") << ',' << m.n;
      }
      std::cout << '\n';
    }
    std::cout.flush();
    return kExitOk;
  }
  // git_commit and host: the binary and the machine of the run's last attempt (the catalogue's).
  std::string header = "study,id,bond,gamma,rho_p,v_shear,damping_an,seed,replica,status,git_commit,host";
  for (const auto& k : scene_keys) header += "," + csv_field(k);
  for (const auto& k : keys) header += "," + k;
  std::cout << header << '\n';
  for (const Row& row : rows) {
    const CatalogueRun& r = row.run;
    std::cout << row.study << ',' << r.id << ',' << csv_number(r.bond) << ',' << csv_number(r.gamma) << ','
              << csv_number(r.rho_p) << ',' << csv_number(r.v_shear) << ',' << csv_number(r.damping_an) << ','
              << r.seed << ',' << r.replica << ',' << r.status << ',' << csv_field(r.git_commit) << ','
              << csv_field(r.host);
    for (const auto& k : scene_keys) {
      const auto it = r.scene.find(k);
      std::cout << ',' << (it == r.scene.end() ? std::string() : csv_field(it->second));
    }
    for (const auto& k : keys) {
      const auto it = row.res.find(k);
      if (it == row.res.end()) {
        std::cout << ',';
        continue;
      }
      const auto name = result_name(k, it->second);  // regime: band, blocks, undetermined
      std::cout << ',' << (name ? *name : csv_number(it->second));
    }
    std::cout << '\n';
  }
  std::cout.flush();
  return kExitOk;
}

// `study check`: study/check.hpp. Exit 0 clean (info lines only), 1 drift found, 2 misuse.
int check(const StudyOptions& o) {
  if (!fs::exists(catalogue_path(o.dir))) {
    std::fprintf(stderr, "wetdem: %s: no study catalogue (catalogue.sqlite) here\n", o.dir.c_str());
    return kExitBadInput;
  }
  const CheckReport rep = check_study(o.dir, o.repair);
  for (const CheckFinding& f : rep.findings) std::printf("%s: %s\n", f.kind.c_str(), f.text.c_str());
  std::printf("study check %s: %d run(s), %d problem(s)%s\n", o.dir.c_str(), rep.runs, rep.drift,
              o.repair ? fmt::format(", {} repaired", rep.repaired).c_str()
                       : (rep.drift ? " (--repair mends what it can)" : ""));
  std::fflush(stdout);
  return rep.drift > 0 ? kExitError : kExitOk;
}

// `study report`: reports/report.hpp.
int report(const StudyOptions& o) {
  if (const auto why = not_a_study_dir(o.dir)) return misuse(o, *why);
  if (const auto why = unknown_selection(o, Catalogue::open(catalogue_path(o.dir)))) return misuse(o, *why);
  ReportOptions r;
  r.dir = o.dir;
  r.out = o.out;
  r.study = o.study;
  const ReportOutcome out = write_study_report(r);
  std::fprintf(stderr, "wetdem: report %s: %zu figures (SVG), %zu PNG%s\n", out.html.c_str(), out.svgs.size(),
               out.pngs.size(), out.png_note.empty() ? "" : (" (" + out.png_note + ")").c_str());
  if (!out.missing.empty())
    std::fprintf(stderr, "wetdem: %zu pieces of data missing, listed in the report\n", out.missing.size());
  return kExitOk;
}

// submit, worker and collect: study/slurm.hpp.
void add_batch_commands(CLI::App& study, StudyOptions& o) {
  CLI::App* sub = study.add_subcommand(
      "submit", "Submit the study's runs that are not done to a batch system (a Slurm job array)");
  sub->add_option("file", o.file, "Study file (TOML)")->required()->type_name("STUDY.toml");
  sub->add_option("--backend", o.backend, "The batch system")
      ->required()
      ->check(CLI::IsMember({"slurm"}))
      ->type_name("slurm");
  sub->add_option("--dir,-d", o.dir,
                  "Study directory, on a filesystem the compute nodes share (default: ./NAME)")
      ->type_name("DIR");
  sub->add_option("--partition,-p", o.partition, "Slurm partition (default: the cluster's)")
      ->type_name("P");
  sub->add_option("--time", o.time, "Time limit of each array task (default: the partition's)")
      ->check(CLI::Validator(
          [](std::string& v) {
            const bool ok = !v.empty() && v.find_first_not_of("0123456789:-") == std::string::npos;
            return ok ? std::string() : "a Slurm time: MM, HH:MM:SS or D-HH:MM:SS";
          },
          "TIME"))
      ->type_name("HH:MM:SS");
  sub->add_option("--cpus-per-task,-c", o.cpus_per_task,
                  "Cores of each array task, and the threads of its runs (a run resumes "
                  "bit-identically only at its own thread count)")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096))
      ->type_name("M");
  sub->add_option("--max-parallel", o.max_parallel, "Array tasks running at once (--array=...%K; default: no limit)")
      ->check(CLI::Range(1, 1000000))
      ->type_name("K");
  sub->add_option("--runs-per-task", o.runs_per_task,
                  "Runs per array task, run one after another (for many short runs)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000))
      ->type_name("N");
  sub->add_option("--checkpoint-every", o.checkpoint_every, "Seconds of wall time between a run's checkpoints")
      ->capture_default_str()
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  sub->add_option("--signal-before", o.signal_seconds,
                  "SIGTERM each array task this long before its time limit (--signal=B:TERM@S): its "
                  "run writes a checkpoint and stops")
      ->capture_default_str()
      ->check(CLI::Range(1, 65535))
      ->type_name("SECONDS");
  sub->add_option("--sbatch-arg", o.sbatch_args, "A further sbatch option for the script, e.g. --account=A")
      ->take_all()
      ->expected(1)
      ->allow_extra_args(false)
      ->type_name("OPTION");
  sub->add_flag("--retry-failed", o.retry_failed, "Submit the failed runs too");
  sub->add_flag("--dry-run", o.dry_run,
                "Write the script and the task list (under DIR/slurm/) and print the script's path; "
                "submit nothing and change no run's state");
  sub->add_option("--set,-s", o.sets, "Override a study key (sweep.replicas=2) or a scene key of every run")
      ->take_all()
      ->expected(1)
      ->allow_extra_args(false)
      ->type_name("PATH=VALUE");
  sub->footer(
      "Prints the job id. Each array task runs `wetdem study worker` on its runs; the workers "
      "write only the runs' files, and `wetdem study collect DIR` (run by `study status` too) "
      "folds them into the catalogue. Submitting again submits only the runs that are not done, "
      "nor queued or running; interrupted ones resume from their checkpoints.");
  sub->callback([&o] { o.action = "submit"; });

  CLI::App* w = study.add_subcommand(
      "worker", "Run one array task's runs, one after another (the batch script of `study submit` calls it)");
  w->add_option("dir", o.dir, "Study directory")->required()->type_name("DIR");
  w->add_option("--tasks", o.tasks, "Task list written by `study submit` (DIR/slurm/*.tasks)")
      ->required()
      ->type_name("FILE");
  w->add_option("--index", o.index, "Array index: the task list's line to run")
      ->required()
      ->check(CLI::NonNegativeNumber)
      ->type_name("I");
  w->add_option("--threads", o.threads, "Threads of each run")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096))
      ->type_name("M");
  w->add_option("--checkpoint-every", o.checkpoint_every, "Seconds of wall time between a run's checkpoints")
      ->capture_default_str()
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  w->footer("Exit codes: 0 its runs done (or finished or held elsewhere), 1 some failed, 130 stopped by a signal.");
  w->callback([&o] { o.action = "worker"; });

  CLI::App* col = study.add_subcommand("collect", "Fold what batch workers wrote (runs/<id>/worker.status, run.h5) into the catalogue");
  col->add_option("dir", o.dir, "Study directory")->required()->type_name("DIR");
  col->callback([&o] { o.action = "collect"; });
}

}  // namespace

CLI::App* add_study_command(CLI::App& app, StudyOptions& o) {
  CLI::App* study = app.add_subcommand("study", "Plan, run and inspect a study (a campaign of runs)");
  study->require_subcommand(1);
  study->footer(
      "A study file (configs/studies/) names a base scene and a sweep over the Bond number (or "
      "gamma), rho_p and V. Its directory holds catalogue.sqlite and runs/<id>/ for each run; a run's "
      "id is a hash of its resolved scene, so no physics is run twice.");

  CLI::App* p = study->add_subcommand("plan", "Print the runs a study would make (id, parameters, cost); changes nothing");
  p->add_option("file", o.file, "Study file (TOML)")->required()->type_name("STUDY.toml");
  p->add_option("--dir,-d", o.dir, "Study directory whose catalogue shows which runs exist (default: ./NAME)")
      ->type_name("DIR");
  p->add_option("--set,-s", o.sets, "Override a study key (sweep.replicas=2) or a scene key of every run")
      ->take_all()
      ->expected(1)
      ->allow_extra_args(false)
      ->type_name("PATH=VALUE");
  p->callback([&o] { o.action = "plan"; });

  CLI::App* r = study->add_subcommand("run", "Run the study's runs that are not done, resuming interrupted ones");
  r->add_option("file", o.file, "Study file (TOML)")->required()->type_name("STUDY.toml");
  r->add_option("--dir,-d", o.dir, "Study directory (default: ./NAME, NAME the study's name)")->type_name("DIR");
  r->add_option("--jobs,-j", o.jobs,
                "Runs at once (default: cores / threads-per-job; on 2 cores two single-thread runs "
                "beat one two-thread run, bench/README.md)")
      ->check(CLI::Range(1, 4096))
      ->type_name("N");
  r->add_option("--threads-per-job,-t", o.threads_per_job,
                "Threads of each run (a run resumes bit-identically only at its own thread count)")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096))
      ->type_name("M");
  r->add_option("--checkpoint-every", o.checkpoint_every, "Seconds of wall time between a run's checkpoints")
      ->capture_default_str()
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  r->add_flag("--retry-failed", o.retry_failed, "Run the failed runs again");
  r->add_flag("--quiet,-q", o.quiet, "No progress display");
  r->add_option("--set,-s", o.sets, "Override a study key (sweep.replicas=2) or a scene key of every run")
      ->take_all()
      ->expected(1)
      ->allow_extra_args(false)
      ->type_name("PATH=VALUE");
  r->footer(
      "Exit codes: 0 every run done, 1 some failed, 2 bad input, 75 stopped by a storage fault (no "
      "space left, an I/O error: the runs keep their last good checkpoints; run it again to resume), "
      "130 stopped by a signal.");
  r->callback([&o] { o.action = "run"; });

  CLI::App* s = study->add_subcommand("status", "Each run's state and progress");
  s->add_option("dir", o.dir, "Study directory")->required()->type_name("DIR");
  s->add_option("--study", o.study, "Only this study of the directory")->type_name("NAME");
  s->add_option("--run", o.run, "Only this run (its id, as `study plan` and `study status` print it)")
      ->type_name("ID");
  s->add_option("--jobs,-j", o.jobs,
                "Runs at once for the finishing time (default: as many as are running now, else one "
                "per core)")
      ->check(CLI::Range(1, 4096))
      ->type_name("N");
  s->footer(
      "wall_s of a running run is its wall time so far. The last line of each study is what is "
      "left: core-hours and the finishing time from the throughput measured on its runs "
      "(study/progress.hpp), the work counted in full (an upper bound).");
  s->callback([&o] { o.action = "status"; });

  CLI::App* c = study->add_subcommand("results", "The runs' scalar results as CSV on stdout");
  c->add_option("dir", o.dir, "Study directory")->required()->type_name("DIR");
  c->add_option("--study", o.study, "Only this study of the directory")->type_name("NAME");
  c->add_flag("--by-point", o.by_point,
              "One row per point instead of per run: each result's mean over the point's replicas "
              "(runs that differ only in their seed) with its 95 % t interval (<key>_lo, <key>_hi; "
              "empty for a single run) and the number of runs with a value (<key>_n)");
  c->callback([&o] { o.action = "results"; });

  CLI::App* rep = study->add_subcommand(
      "report", "Write the study's report: one self-contained HTML page, each figure also as SVG and PNG");
  rep->add_option("dir", o.dir, "Study directory")->required()->type_name("DIR");
  rep->add_option("--out,-o", o.out, "HTML file to write (default: DIR/report/report.html; the figures go next to it)")
      ->type_name("FILE.html");
  rep->add_option("--study", o.study, "Only this study of the directory")->type_name("NAME");
  rep->callback([&o] { o.action = "report"; });

  CLI::App* chk = study->add_subcommand(
      "check", "Verify the catalogue against the run files and report any drift, one line each");
  chk->add_option("dir", o.dir, "Study directory")->required()->type_name("DIR");
  chk->add_flag("--repair", o.repair,
                "Mend what can be mended: a done run with a missing or broken run.h5 back to pending "
                "(the file renamed to run.h5.damaged), a complete run.h5 of a run not done recorded, "
                "damaged checkpoints set aside; deletes nothing and prints each repair");
  chk->footer(
      "Lines: 'drift: ...' (catalogue and files disagree), 'info: ...' (harmless: stale locks, "
      "leftover temporary files), 'repaired: ...'. Exit codes: 0 no drift, 1 drift found (also when "
      "repaired: check again), 2 not a study directory.");
  chk->callback([&o] { o.action = "check"; });

  add_batch_commands(*study, o);
  // Each subcommand's usage line, for the messages about misuse.
  for (CLI::App* sub : study->get_subcommands([](CLI::App*) { return true; }))
    sub->preparse_callback([&o, sub](std::size_t) { o.usage = usage_lines(*sub); });
  return study;
}

int study_command(const StudyOptions& o) {
  try {
    if (o.action == "plan") return plan(o);
    if (o.action == "status") return status(o);
    if (o.action == "results") return results(o);
    if (o.action == "report") return report(o);
    if (o.action == "check") return check(o);
    if (o.action == "submit") return submit(o);
    if (o.action == "worker") return worker(o);
    if (o.action == "collect") return collect(o);
    if (const auto why = not_a_new_study_dir(o.dir)) return misuse(o, *why);
    CampaignOptions c;
    c.study_file = o.file;
    c.sets = o.sets;
    c.dir = o.dir;
    c.jobs = o.jobs;
    c.threads_per_job = o.threads_per_job;
    c.retry_failed = o.retry_failed;
    c.checkpoint_every = o.checkpoint_every;
    c.quiet = o.quiet;
    return run_campaign(c);
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: error: %s\n", e.what());
    return kExitError;
  }
}

}  // namespace wetdem::cli
