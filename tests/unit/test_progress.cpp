// The campaign estimate (study/progress.hpp) on synthetic runs whose answers are worked out by
// hand: each run's remaining work from where it is, the throughput measured on finished or running
// runs, and the finishing time of a schedule on `jobs` slots (a list schedule, checked against the
// slot-by-slot sums written below).
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "study/progress.hpp"

namespace wetdem {
namespace {

// N = 100 mobile particles, D = 1000 deposition steps (dt 2e-6 s), S = 2000 shear steps (dt 1e-6 s).
RunCost run(const std::string& status) {
  RunCost r;
  r.id = status;
  r.status = status;
  r.particles = 100;
  r.deposition_steps = 1000;
  r.shear_steps = 2000;
  r.deposition_dt = 2e-6;
  r.dt = 1e-6;
  return r;
}

TEST(Progress, RemainingWorkFromWhereTheRunIs) {
  EXPECT_EQ(remaining_particle_steps(run("pending")), 100.0 * 3000);
  RunCost dep = run("running");
  dep.phase = "deposition", dep.t = 1e-3;  // 500 of the 1000 deposition steps
  EXPECT_DOUBLE_EQ(remaining_particle_steps(dep), 100.0 * (500 + 2000));
  RunCost shear = run("interrupted");
  shear.phase = "shear", shear.t = 5e-4;  // its checkpoint: 500 of 2000 shear steps
  EXPECT_DOUBLE_EQ(remaining_particle_steps(shear), 100.0 * 1500);
  shear.t = 1.0;  // past the end (a run that stops at its last step): nothing, never negative
  EXPECT_EQ(remaining_particle_steps(shear), 0.0);
  EXPECT_EQ(remaining_particle_steps(run("done")), 0.0);
  EXPECT_EQ(remaining_particle_steps(run("failed")), 0.0);
}

TEST(Progress, ThroughputMeasuredOnFinishedRuns) {
  std::vector<RunCost> runs{run("done"), run("done"), run("pending")};
  runs[0].particle_steps_run = 1e9, runs[0].wall_seconds = 250, runs[0].threads = 1;
  runs[1].particle_steps_run = 3e9, runs[1].wall_seconds = 500, runs[1].threads = 2;
  runs[2].particles = 3.2e6 / 3000;  // 3.2e6 particle-steps left: 1 s at 3.2e6 per core
  const CampaignEstimate e = estimate_campaign(runs, 2, 1, 1e3);
  // (1e9 + 3e9) / (250 x 1 + 500 x 2) = 3.2e6 particle-steps per core-second.
  EXPECT_DOUBLE_EQ(e.per_core, 3.2e6);
  EXPECT_EQ(e.basis, "measured on 2 finished runs");
  EXPECT_EQ(e.runs_left, 1);
  EXPECT_DOUBLE_EQ(e.remaining_particle_steps, 3.2e6);
  EXPECT_NEAR(e.remaining_seconds, 1.0, 1e-12);
  EXPECT_NEAR(e.remaining_core_hours, 1.0 / 3600, 1e-15);
  // At two threads per job it runs twice as fast and costs the same core-hours.
  const CampaignEstimate two = estimate_campaign(runs, 2, 2, 1e3);
  EXPECT_NEAR(two.remaining_seconds, 0.5, 1e-12);
  EXPECT_NEAR(two.remaining_core_hours, 1.0 / 3600, 1e-15);
}

TEST(Progress, RunningRunsAndTheSchedule) {
  // A running run measured at 1e6 particle-steps/s with 1e9 left (1000 s); three runs waiting,
  // of 1000, 2000 and 1000 s at the measured 1e6 per core; two slots.
  std::vector<RunCost> runs;
  RunCost busy = run("running");
  busy.particles = 1e9 / 2000, busy.phase = "shear", busy.t = 0, busy.throughput = 1e6;
  runs.push_back(busy);
  for (double seconds : {1000.0, 2000.0, 1000.0}) {
    RunCost w = run("pending");
    w.particles = seconds * 1e6 / 3000;
    runs.push_back(w);
  }
  runs.push_back(run("done"));  // nothing measured on it (no wall time): not a basis
  const CampaignEstimate e = estimate_campaign(runs, 2, 1, 5e5);
  EXPECT_DOUBLE_EQ(e.per_core, 1e6);
  EXPECT_EQ(e.basis, "measured on 1 running run");
  EXPECT_EQ(e.runs_left, 4);
  EXPECT_EQ(e.running, 1);
  // Slots: [1000 (the running run), 0]; 1000 s -> slot 2 ends at 1000; 2000 s -> slot 1 (the
  // first of the two ending at 1000) ends at 3000; 1000 s -> slot 2 ends at 2000. Last: 3000 s.
  EXPECT_NEAR(e.remaining_seconds, 3000, 1e-9);
  EXPECT_NEAR(e.remaining_core_hours, 5000.0 / 3600, 1e-12);
  // One slot: everything in a row, 5000 s.
  EXPECT_NEAR(estimate_campaign(runs, 1, 1, 5e5).remaining_seconds, 5000, 1e-9);
  // Many slots: the campaign ends with its longest run (2000 s), not at the total / slots.
  EXPECT_NEAR(estimate_campaign(runs, 8, 1, 5e5).remaining_seconds, 2000, 1e-9);
}

TEST(Progress, NothingMeasuredUsesThePlansAssumption) {
  const std::vector<RunCost> runs{run("pending"), run("running")};
  const CampaignEstimate e = estimate_campaign(runs, 1, 1, 3e5);
  EXPECT_EQ(e.per_core, 3e5);
  EXPECT_EQ(e.basis, "the plan's assumption, nothing measured yet");
  // 3e5 particle-steps each, 1 s at 3e5 per core; one slot, the running one first.
  EXPECT_NEAR(e.remaining_seconds, 2.0, 1e-12);
  EXPECT_EQ(estimate_campaign({run("done")}, 2, 1, 3e5).runs_left, 0);
  EXPECT_EQ(estimate_campaign({run("done")}, 2, 1, 3e5).remaining_seconds, 0.0);
  EXPECT_THROW(estimate_campaign(runs, 0, 1, 3e5), std::invalid_argument);
  EXPECT_THROW(estimate_campaign(runs, 1, 0, 3e5), std::invalid_argument);
  EXPECT_THROW(estimate_campaign(runs, 1, 1, 0), std::invalid_argument);
}

// A catalogue run: D and S from its canonical form, where it is from its progress or its
// checkpoint, what it ran from its results.
TEST(Progress, RunCostFromTheCatalogue) {
  CatalogueRun r;
  r.id = "x";
  r.particles = 100;
  // Binary fractions, so that the step counts are exact: dt = 2^-10 s, 2000 shear steps;
  // dt_dep = 2^-9 s, 1000 deposition steps.
  r.canonical =
      "canonical = 1\nsimulation.dt = 0.0009765625\nsimulation.duration = 1.953125\n"
      "cell.deposition.max_duration = 1.953125\ncell.deposition.dt = 0.001953125\n";
  r.phase = "shear", r.sim_time = 0.9765625, r.throughput = 2e6, r.threads = 2;  // 1000 steps in
  r.checkpoint_phase = "deposition", r.checkpoint_time = 0.48828125;             // 250 steps in
  const RunCost running = run_cost(r, {}, "running");
  EXPECT_EQ(running.shear_steps, 2000);
  EXPECT_EQ(running.deposition_steps, 1000);
  EXPECT_EQ(running.phase, "shear");
  EXPECT_DOUBLE_EQ(remaining_particle_steps(running), 100.0 * 1000);
  EXPECT_EQ(running.throughput, 2e6);
  EXPECT_EQ(running.threads, 2);
  // Interrupted: it resumes at its checkpoint (250 of 1000 deposition steps).
  const RunCost stopped = run_cost(r, {}, "interrupted");
  EXPECT_DOUBLE_EQ(remaining_particle_steps(stopped), 100.0 * (750 + 2000));
  EXPECT_EQ(stopped.throughput, 0.0);
  // Done: N (deposition_time / dt_dep + steps_run), in its wall time.
  r.wall_seconds = 10;
  const RunCost done =
      run_cost(r, {{"steps_run", 2000}, {"deposition_time", 0.9765625}, {"mobile_particles", 100}}, "done");
  EXPECT_DOUBLE_EQ(done.particle_steps_run, 100.0 * (500 + 2000));
  EXPECT_EQ(done.wall_seconds, 10);
  EXPECT_EQ(remaining_particle_steps(done), 0.0);
}

TEST(Progress, ElapsedWallTimeAndTimes) {
  EXPECT_EQ(parse_utc("2026-01-01T00:00:00Z"), 1767225600.0);  // date -u -d 2026-01-01 +%s
  EXPECT_TRUE(std::isnan(parse_utc("yesterday")));
  CatalogueRun r;
  r.wall_seconds = 100;  // its earlier attempts
  std::vector<CatalogueAttempt> attempts(2);
  attempts[0].started = "2026-01-01T00:00:00Z", attempts[0].ended = "2026-01-01T00:01:40Z";
  attempts[1].started = "2026-01-01T01:00:00Z";  // open
  EXPECT_DOUBLE_EQ(elapsed_wall_seconds(r, attempts, 1767225600.0 + 3600 + 42.5), 142.5);
  EXPECT_EQ(utc_minutes(1767225600.0 + 3600 + 5 * 60), "2026-01-01T01:05Z");
  EXPECT_EQ(duration_text(42), "42 s");
  EXPECT_EQ(duration_text(600), "10 min");
  EXPECT_EQ(duration_text(3 * 3600), "3.0 h");
  EXPECT_EQ(duration_text(3 * 86400), "3.0 d");
}

}  // namespace
}  // namespace wetdem
