// `wetdem bench SCENE`: throughput of the engine on a scene, in particle-steps per second
// (mobile particles x steps / wall seconds of the timed steps, set-up and deposition excluded).
// A cell's deposited bed is cached by the scene's text, so repeated benchmarks skip deposition.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <unordered_map>

#include "cli/commands.hpp"
#include "db/run_file.hpp"
#include "engine/cell.hpp"
#include "engine/system.hpp"

namespace fs = std::filesystem;

namespace wetdem::cli {
namespace {

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// FNV-1a: a stable key for the cache file name (not a security hash).
std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ULL;
  return h;
}

std::string default_cache_dir() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x) / "wetdem";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".cache" / "wetdem";
  return fs::temp_directory_path() / "wetdem-cache";
}

const std::vector<std::string> kBedColumns{"id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"};

void save_bed(const System& sys, const std::string& path) {
  const Particles& p = sys.particles();
  std::vector<double> rows;
  rows.reserve(p.size() * kBedColumns.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    rows.push_back(static_cast<double>(p.id[i]));
    for (const auto* f : {&p.x, &p.v, &p.w}) rows.insert(rows.end(), {(*f)[i].x, (*f)[i].y, (*f)[i].z});
  }
  fs::create_directories(fs::path(path).parent_path());
  RunFile rf = RunFile::create(path);
  rf.write_table("/bed", rows, kBedColumns.size(), kBedColumns);
  rf.commit();
}

// Replaces the scene's particle states by the cached bed's; false if the cache does not fit.
bool load_bed(Scene& scene, const std::string& path) {
  std::size_t n_cols = 0;
  const std::vector<double> rows = read_table(path, "/bed", n_cols);
  if (n_cols != kBedColumns.size() || rows.size() / n_cols != scene.particles.size()) return false;
  std::unordered_map<std::int64_t, const double*> by_id;
  for (std::size_t k = 0; k < rows.size(); k += n_cols)
    by_id[static_cast<std::int64_t>(rows[k])] = &rows[k];
  for (auto& p : scene.particles) {
    auto it = by_id.find(p.id);
    if (it == by_id.end()) return false;
    const double* r = it->second;
    p.position = {r[1], r[2], r[3]};
    p.velocity = {r[4], r[5], r[6]};
    p.angular_velocity = {r[7], r[8], r[9]};
  }
  return true;
}

}  // namespace

CLI::App* add_bench_command(CLI::App& app, BenchOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "bench", "Time the engine on a scene; the last line is particle_steps_per_second=<value>");
  cmd->footer(
      "A cell scene deposits its bed first (or loads it from the cache, keyed by the scene as "
      "run), starts shear, shears for --warmup seconds so that contacts and bridges are "
      "established, then times --steps steps. Throughput counts mobile particles only.");
  cmd->add_option("scene", o.scene, "Scene file (TOML)")->type_name("SCENE.toml");
  o.accuracy_cmd = add_accuracy_command(*cmd, o.accuracy);
  cmd->add_option("--steps,-n", o.steps, "Timed steps")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--warmup", o.warmup, "Seconds of shear (or of the scene) before timing")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--threads,-t", o.threads, "OpenMP threads of the force loop")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  cmd->add_option("--set,-s", o.sets, "Override a scene value, PATH=VALUE (as for 'wetdem run')")
      ->take_all()
      ->expected(1)
      ->allow_extra_args(false)
      ->type_name("PATH=VALUE");
  cmd->add_option("--cache", o.cache, "Directory of cached deposited beds")
      ->type_name("DIR")
      ->default_str(default_cache_dir());
  cmd->add_flag("--no-cache", o.no_cache, "Always deposit; neither read nor write the cache");
  return cmd;
}

int bench_command(const BenchOptions& o) {
  if (o.accuracy_cmd && o.accuracy_cmd->parsed()) return accuracy_command(o.accuracy);
  if (o.scene.empty()) {
    std::fprintf(stderr, "wetdem bench: expected a scene file (wetdem bench SCENE.toml) or 'accuracy FILE'\n");
    return kExitBadInput;
  }
  Scene scene;
  try {
    scene = load_scene(o.scene, o.sets);
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  }
  if (o.max_steps > 0 && scene.cell)  // the fuzz targets' cap (BenchOptions::max_steps)
    scene.cell->deposition_max_duration =
        std::min(scene.cell->deposition_max_duration,
                 static_cast<double>(o.max_steps) * scene.cell->deposition_dt);
  try {
    using Clock = std::chrono::steady_clock;
    const std::string cache_dir = o.cache.empty() ? default_cache_dir() : o.cache;
    const std::string bed =
        // Keyed by the scene as run and the cell generator's layout (2: per-half floor rows), so a
        // bed generated by an older layout from the same scene text is never loaded.
        (fs::path(cache_dir) / fmt::format("bed-{:016x}.h5", fnv1a(scene.text + "\ncell layout 2"))).string();
    bool cached = false;
    if (scene.cell && !o.no_cache && fs::exists(bed)) cached = load_bed(scene, bed);
    System sys(scene, o.threads);
    if (scene.cell) {
      if (cached) {
        std::fprintf(stderr, "wetdem: bed loaded from %s\n", bed.c_str());
      } else {
        const auto t0 = Clock::now();
        const DepositionResult d = deposit(sys, scene);
        std::fprintf(stderr, "wetdem: deposition %s after %.4g s (%.3g s wall)\n",
                     d.settled ? "settled" : "stopped at max_duration", d.duration,
                     std::chrono::duration<double>(Clock::now() - t0).count());
        if (!o.no_cache) save_bed(sys, bed);
      }
      start_shear(sys, scene);
    }
    const long warm = std::lround(o.warmup / sys.dt());
    sys.run(warm);
    const long builds0 = sys.neighbors().builds;
    const auto t0 = Clock::now();
    const double cpu0 = process_cpu_seconds();
    sys.run(o.steps);
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    const double cpu = process_cpu_seconds() - cpu0;
    const long rebuilds = sys.neighbors().builds - builds0;
    const double n = static_cast<double>(sys.free_particles());
    const double psps = n * static_cast<double>(o.steps) / wall;
    std::printf("scene=%s mobile_particles=%.0f threads=%d dt=%.4g warmup_steps=%ld steps=%ld "
                "wall_s=%.4g contacts_per_particle=%.3f bridges_per_particle=%.3f "
                "neighbor_pairs_per_particle=%.3f rebuilds=%ld\n",
                o.scene.c_str(), n, o.threads, sys.dt(), warm, o.steps, wall,
                static_cast<double>(sys.contacts()) / n, static_cast<double>(sys.bridges()) / n,
                static_cast<double>(sys.neighbors().pairs()) / static_cast<double>(sys.particles().size()),
                rebuilds);
    // From the CPU time of the process: robust to time slicing on a loaded machine (one thread:
    // the same figure on a quiet one; T threads: about T times the wall-clock figure). Printed
    // before the wall-clock figure, which stays the last line (scripts read it there).
    std::printf("cpu_particle_steps_per_second=%.6g\n", n * static_cast<double>(o.steps) / cpu);
    std::printf("particle_steps_per_second=%.6g\n", psps);
    return kExitOk;
  } catch (const InputError& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: error: %s\n", e.what());
    return kExitError;
  }
}

}  // namespace wetdem::cli
