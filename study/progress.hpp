#pragma once
// How far a campaign is and when it ends (`study status`, the running manager's line): each
// run's remaining work in particle-steps (mobile particles x steps) from where it is, the
// throughput measured on the campaign's own runs, and a schedule of what is left on `jobs` slots.
//
// Remaining work of a run, an upper bound (deposition counted to its max_duration and shear to its
// full duration, though a bed that settles sooner or stop_when_stationary ends them earlier):
//   not started                N (D + S)
//   in deposition at time t    N (max(D - t/dt_dep, 0) + S)
//   in shear at time t         N max(S - t/dt, 0)
//   done, failed               0 (a failed run is not run again without --retry-failed)
// N mobile particles, D = ceil(max_duration / dt_dep), S = ceil(duration / dt), as the plan counts
// them. "At time t": a running run's last progress; an interrupted run resumes at its checkpoint.
//
// Throughput per core (particle-steps per core-second), the first of:
//   measured on finished runs: sum of N (deposition_time / dt_dep + steps_run) over the sum of
//     wall_seconds x threads (start-up and checkpoints included: what the campaign really gets);
//   measured on running runs: the sum of their throughputs over the sum of their threads;
//   the plan's assumption (`fallback_per_core`).
// A running run whose own throughput was measured goes on at that speed; every other run at the
// throughput per core x its threads.
//
// Finishing time: the running runs keep their slots; the runs not started take, in the order
// given (the manager's queue order), the first slot of `jobs` to become free. remaining_seconds
// is when the last slot is free: a campaign that ends on one long run says so.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "db/catalogue.hpp"

namespace wetdem {

// The throughput `study plan` assumes per core, and the estimate before anything is measured
// (bench/README.md: the reduced cell runs at 4-5e6 particle-steps/s on one core of this machine).
inline constexpr double kPlanParticleStepsPerCoreSecond = 4e6;

struct RunCost {
  std::string id;
  std::string status;           // pending | running | interrupted | failed | done
  double particles = 0;         // mobile particles N
  double deposition_steps = 0;  // D (0 without a cell)
  double shear_steps = 0;       // S
  double deposition_dt = 0, dt = 0;
  std::string phase;            // where it is: "deposition", "shear"; "" = at the beginning
  double t = 0;                 // simulated time in that phase
  int threads = 1;
  double throughput = 0;        // running: particle-steps per wall second (0: not measured)
  double particle_steps_run = 0, wall_seconds = 0;  // done: what it ran, in what wall time
};

struct CampaignEstimate {
  double per_core = 0;                   // particle-steps per core-second used
  std::string basis;                     // "3 finished runs", "2 running runs", "the plan's ..."
  double remaining_particle_steps = 0;   // upper bound
  double remaining_core_hours = 0;
  double remaining_seconds = 0;          // wall time until the last run ends, at `jobs`
  int runs_left = 0;                     // running, pending or interrupted
  int running = 0;
};

double remaining_particle_steps(const RunCost& r);

// `runs` in the order the manager would start them; `threads_per_job` for runs not started.
// Throws std::invalid_argument for jobs < 1, threads_per_job < 1 or a fallback that is not > 0.
CampaignEstimate estimate_campaign(const std::vector<RunCost>& runs, int jobs, int threads_per_job,
                                   double fallback_per_core);

// A run of the catalogue as the estimate sees it: D, S and the time steps from its canonical scene,
// where it is from its progress (running) or checkpoint, what it ran from its results (done).
// `status` is the state to assume (`study status` corrects a "running" nobody runs).
RunCost run_cost(const CatalogueRun& r, const std::map<std::string, double>& results,
                 const std::string& status);

// The wall time a run has taken so far: its finished attempts' wall_seconds, plus the time since
// the start of its open attempt (one without an end) until `now` (seconds since the epoch).
double elapsed_wall_seconds(const CatalogueRun& r, const std::vector<CatalogueAttempt>& attempts,
                            double now);

// Seconds since the epoch of an ISO UTC time "YYYY-MM-DDTHH:MM:SSZ" (the catalogue's); NaN if not.
double parse_utc(const std::string& iso);
double now_seconds();
// "2026-12-18T14:05Z" for seconds since the epoch.
std::string utc_minutes(double seconds);
// "45 s", "12 min", "3.2 h", "4.5 d".
std::string duration_text(double seconds);
// One line: "about 12.3 core-hours left in 5 runs (4.1e+06 particle-steps/s per core, measured on
// 3 finished runs; ...); at 2 runs at once it ends in 6.2 h, about 2026-12-18T14:05Z".
std::string estimate_line(const CampaignEstimate& e, int jobs, double now);

}  // namespace wetdem
