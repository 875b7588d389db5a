// Campaign progress and the time it has left (study/progress.hpp).
#include "study/progress.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <stdexcept>

#include "common/utc.hpp"

namespace wetdem {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The value of a "key = value" line of a canonical scene (study/canonical.hpp), NaN if absent.
double canonical_number(const std::string& canonical, const std::string& key) {
  const std::string head = key + " = ";
  for (std::size_t b = 0; b < canonical.size();) {
    auto e = canonical.find('\n', b);
    if (e == std::string::npos) e = canonical.size();
    if (canonical.compare(b, head.size(), head) == 0) {
      try {
        return std::stod(canonical.substr(b + head.size(), e - b - head.size()));
      } catch (const std::exception&) {
        return kNaN;
      }
    }
    b = e + 1;
  }
  return kNaN;
}

double result(const std::map<std::string, double>& r, const char* key) {
  const auto it = r.find(key);
  return it == r.end() ? kNaN : it->second;
}

bool started(const RunCost& r) { return r.phase == "deposition" || r.phase == "shear"; }

}  // namespace

double remaining_particle_steps(const RunCost& r) {
  if (r.status == "done" || r.status == "failed") return 0;
  double steps = r.deposition_steps + r.shear_steps;
  if (r.phase == "deposition" && r.deposition_dt > 0)
    steps = std::max(r.deposition_steps - r.t / r.deposition_dt, 0.0) + r.shear_steps;
  else if (r.phase == "shear" && r.dt > 0)
    steps = std::max(r.shear_steps - r.t / r.dt, 0.0);
  return r.particles * steps;
}

CampaignEstimate estimate_campaign(const std::vector<RunCost>& runs, int jobs, int threads_per_job,
                                   double fallback_per_core) {
  if (jobs < 1 || threads_per_job < 1 || !(fallback_per_core > 0))
    throw std::invalid_argument("estimate_campaign: jobs, threads and the fallback must be positive");
  CampaignEstimate e;
  double done_steps = 0, done_core_seconds = 0, running_rate = 0;
  int done_runs = 0, measured_running = 0, running_threads = 0;
  for (const RunCost& r : runs) {
    if (r.status == "done" && r.particle_steps_run > 0 && r.wall_seconds > 0) {
      done_steps += r.particle_steps_run;
      done_core_seconds += r.wall_seconds * std::max(r.threads, 1);
      ++done_runs;
    } else if (r.status == "running" && r.throughput > 0) {
      running_rate += r.throughput;
      running_threads += std::max(r.threads, 1);
      ++measured_running;
    }
  }
  if (done_runs > 0) {
    e.per_core = done_steps / done_core_seconds;
    e.basis = fmt::format("measured on {} finished run{}", done_runs, done_runs == 1 ? "" : "s");
  } else if (measured_running > 0) {
    e.per_core = running_rate / running_threads;
    e.basis = fmt::format("measured on {} running run{}", measured_running, measured_running == 1 ? "" : "s");
  } else {
    e.per_core = fallback_per_core;
    e.basis = "the plan's assumption, nothing measured yet";
  }

  // Slots: the running runs' (when each ends), then free ones up to `jobs`.
  std::vector<double> slots;
  std::vector<double> waiting;  // wall seconds of each run not running, in the given order
  for (const RunCost& r : runs) {
    const double work = remaining_particle_steps(r);
    if (r.status == "done" || r.status == "failed") continue;
    ++e.runs_left;
    e.remaining_particle_steps += work;
    const int threads = r.status == "running" ? std::max(r.threads, 1) : threads_per_job;
    const double rate = r.status == "running" && r.throughput > 0 ? r.throughput : e.per_core * threads;
    const double seconds = work / rate;
    e.remaining_core_hours += seconds * threads / 3600.0;
    if (r.status == "running") {
      ++e.running;
      slots.push_back(seconds);
    } else {
      waiting.push_back(seconds);
    }
  }
  while (static_cast<int>(slots.size()) < jobs) slots.push_back(0);
  for (const double s : waiting) *std::min_element(slots.begin(), slots.end()) += s;
  e.remaining_seconds = *std::max_element(slots.begin(), slots.end());
  return e;
}

RunCost run_cost(const CatalogueRun& r, const std::map<std::string, double>& results,
                 const std::string& status) {
  RunCost c;
  c.id = r.id;
  c.status = status;
  c.particles = static_cast<double>(r.particles);
  c.dt = canonical_number(r.canonical, "simulation.dt");
  const double duration = canonical_number(r.canonical, "simulation.duration");
  c.deposition_dt = canonical_number(r.canonical, "cell.deposition.dt");
  const double max_deposition = canonical_number(r.canonical, "cell.deposition.max_duration");
  c.shear_steps = c.dt > 0 && std::isfinite(duration) ? std::ceil(duration / c.dt) : 0;
  c.deposition_steps =
      c.deposition_dt > 0 && std::isfinite(max_deposition) ? std::ceil(max_deposition / c.deposition_dt) : 0;
  if (!(c.dt > 0) || (c.shear_steps == 0 && c.deposition_steps == 0)) {
    // A canonical form without the time steps: the plan's total, from the beginning.
    c.shear_steps = c.particles > 0 ? r.estimated_particle_steps / c.particles : 0;
    c.deposition_steps = 0;
    c.dt = 0;
  }
  c.threads = static_cast<int>(std::max<std::int64_t>(r.threads, 1));
  if (status == "running") {
    c.phase = r.phase;
    c.t = r.sim_time;
    c.throughput = r.throughput;
  } else if (status != "done" && r.checkpoint_time >= 0) {
    c.phase = r.checkpoint_phase;
    c.t = r.checkpoint_time;
  }
  if (!started(c)) c.phase.clear(), c.t = 0;
  if (status == "done") {
    const double steps_run = result(results, "steps_run");
    const double deposition = result(results, "deposition_time");
    const double n = std::isfinite(result(results, "mobile_particles")) ? result(results, "mobile_particles")
                                                                        : c.particles;
    if (std::isfinite(steps_run)) {
      double dep_steps = 0;
      if (std::isfinite(deposition) && c.deposition_dt > 0) dep_steps = std::round(deposition / c.deposition_dt);
      c.particle_steps_run = n * (dep_steps + steps_run);
    }
    c.wall_seconds = r.wall_seconds;
  }
  return c;
}

double parse_utc(const std::string& iso) {
  std::tm tm{};
  const char* end = strptime(iso.c_str(), "%Y-%m-%dT%H:%M:%SZ", &tm);
  if (!end || *end != '\0') return kNaN;
  return static_cast<double>(timegm(&tm));
}

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

double elapsed_wall_seconds(const CatalogueRun& r, const std::vector<CatalogueAttempt>& attempts,
                            double now) {
  double wall = r.wall_seconds;
  for (const CatalogueAttempt& a : attempts)
    if (a.ended.empty()) {
      const double t0 = parse_utc(a.started);
      if (std::isfinite(t0)) wall += std::max(now - t0, 0.0);
    }
  return wall;
}

std::string utc_minutes(double seconds) {
  if (!std::isfinite(seconds) || seconds > 1e17) return "never";
  return format_utc(static_cast<std::time_t>(std::llround(seconds)), "%Y-%m-%dT%H:%MZ");
}

std::string duration_text(double s) {
  if (!std::isfinite(s)) return "forever";
  if (s < 90) return fmt::format("{:.0f} s", s);
  if (s < 5400) return fmt::format("{:.0f} min", s / 60);
  if (s < 2 * 86400) return fmt::format("{:.1f} h", s / 3600);
  return fmt::format("{:.1f} d", s / 86400);
}

std::string estimate_line(const CampaignEstimate& e, int jobs, double now) {
  if (e.runs_left == 0) return "nothing left to run";
  return fmt::format(
      "about {:.3g} core-hours left in {} run{} ({:.2g} particle-steps/s per core, {}; the work "
      "counted in full, an upper bound); at {} run{} at once it ends in {}, about {}",
      e.remaining_core_hours, e.runs_left, e.runs_left == 1 ? "" : "s", e.per_core, e.basis, jobs,
      jobs == 1 ? "" : "s", duration_text(e.remaining_seconds), utc_minutes(now + e.remaining_seconds));
}

}  // namespace wetdem
