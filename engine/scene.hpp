#pragma once
// A scene: everything a run needs, read from a TOML scene file (engine/scene_reader.cpp) and
// checked before anything runs. Materials are resolved: A_n is solved from a restitution target,
// E from E*. The scene file's keys and their meaning are documented in README.md.
#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/material.hpp"
#include "engine/vec3.hpp"

namespace wetdem {

// Bad input: the message is one line, "file:line:column: key: what was expected".
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ParticleSpec {
  std::int64_t id = 0;
  int material = 0;
  double radius = 0;
  Vec3 position, velocity, angular_velocity;
  bool fixed = false;
};

struct WallSpec {
  Vec3 point, normal, velocity;  // normal: unit, pointing into the particles' side
  int material = -1;             // -1: of the particle's own material
  bool rigid = false;            // infinitely stiff; other constants of the particle material
  // The wall acts on particles whose centre lies in [bounds_min, bounds_max] (a half plane of the
  // split bottom); unbounded by default.
  Vec3 bounds_min{-1e300, -1e300, -1e300}, bounds_max{1e300, 1e300, 1e300};
};

// The linear split-bottom shear cell of PHYSICS.md §1 and §3, generated instead of explicit
// particles (engine/cell.hpp). Lengths in mean diameters d_p = (diameter_min + diameter_max)/2.
struct CellSpec {
  std::array<double, 3> size_dp{20, 80, 25};  // Lx, Ly, Lz; periodic in x, open top
  double fill_height_dp = 20;
  double packing_efficiency = 0.64;  // inserted particle volume / (Lx Ly H)
  double diameter_min = 0.83e-3, diameter_max = 1.24e-3;  // uniform in [min, max]
  double v_shear = 0.016;            // m/s; walls at -V/2 (y < Ly/2) and +V/2 (y > Ly/2)
  int material = 0;
  bool rough_walls = true;           // glued grains on both L-shaped walls; false: flat walls
  std::uint64_t seed = 1;
  double deposition_max_duration = 2.0;  // s
  // Shear starts when the bed is at rest (PHYSICS.md §3, engine/cell.hpp): the mobile grains' rms
  // speed below until_rms_speed sqrt(g d_p) and their mean height drifting by less than
  // until_height_drift d_p/s. Defaults measured on the demo cell (configs/README.md).
  double until_rms_speed = 0.01;
  double until_height_drift = 0.01;      // d_p/s
  double deposition_dt = 0;              // s (resolved: the deposition bound unless given)
  // cell.deposition.dry: deposit the bed without liquid bridges (every pair's gamma taken as 0
  // while it settles), as a dry-poured bed that is wetted at rest; the bridges then form at the
  // touching contacts at the first step of shear (PHYSICS.md §3). false (the default): the bed
  // settles with its bridges, as poured wet.
  bool deposition_dry = false;
};

// [output.series]: time series of a cell run (engine/observers/series.hpp).
struct SeriesSpec {
  double every = 0.1;        // s of shear between samples
  double bin_width_dp = 1.0;  // x-bin width of the surface profile, in mean diameters
  int strips = 50;           // strips in y
};

// [output.snapshots]: particle positions, radii and velocities at these times (shear time in a
// cell), stored in the run file with an XDMF descriptor for ParaView.
struct SnapshotSpec {
  std::vector<double> times;
};

// [output.fields]: coarse-grained fields on a (y, z) grid of cells of cell_dp mean diameters,
// averaged over x and over the samples (every `every` s) of each time window.
struct FieldsSpec {
  double cell_dp = 1.0;
  double every = 0.01;
  std::vector<std::array<double, 2>> windows;
};

// [simulation] stop_when_stationary = { window = 5.0, tolerance = 0.002 }: a cell run stops once
// A/A0 and the shear band's mean volume fraction have each varied by at most `tolerance` over the
// last `window` seconds of shear.
struct StationaritySpec {
  double window = 5.0;
  double tolerance = 0.002;
};

struct TraceSpec {
  std::int64_t particle = 0;  // scene particle id
  std::int64_t every = 1;     // steps
};

// How a material's damping was given, for the record.
struct DampingSource {
  bool from_restitution = false;
  double restitution = 0, restitution_velocity = 0, reference_radius = 0;
};

struct Scene {
  std::string file;  // where it was read from (for messages)
  std::string text;  // the scene as run: the file with the --set overrides applied, as TOML

  double dt = 0;        // s
  double duration = 0;  // s
  Vec3 gravity{0, 0, -9.81};
  std::array<bool, 3> periodic{false, false, false};
  Vec3 domain_min, domain_max;  // required when any axis is periodic
  std::optional<double> skin;   // Verlet skin [m]; default 0.1 mean diameter
  std::uint64_t seed = 1;
  // Re-sort particles along a Morton curve at every neighbour-list rebuild, for memory locality.
  // Default: on for scenes of kSortMinParticles particles or more.
  std::optional<bool> sort;
  std::optional<StationaritySpec> stop_when_stationary;

  std::vector<Material> materials;
  std::vector<DampingSource> damping_sources;  // parallel to materials
  std::vector<PairOverride> pairs;
  std::vector<ParticleSpec> particles;
  std::vector<WallSpec> walls;
  std::vector<TraceSpec> traces;
  std::optional<SeriesSpec> series;
  std::optional<SnapshotSpec> snapshots;
  std::optional<FieldsSpec> fields;

  // A generated shear cell: particles and walls above are its glued grains, bed and walls, at
  // rest; deposition runs first (at cell->deposition_dt), then shear at dt for duration.
  std::optional<CellSpec> cell;
  std::vector<int> wall_side;   // cell walls: -1 wall A (-V/2), +1 wall B (+V/2)
  std::vector<std::int64_t> glued_a, glued_b;  // ids of the grains glued to wall A and B

  int material_index(const std::string& name) const;  // -1 when absent
};

// What a scene may generate, checked while it is read. The default refuses only cells too large
// to build (particle indices are int, memory) and observer grids too large to hold; the fuzz
// targets (tests/fuzz/) pass small limits so that every input they try is quick.
struct SceneLimits {
  double max_particles = 1e8;
  // Cells of an observer's grid: [output.fields] (all windows together; about 230 bytes a cell),
  // [output.series] (strips x bins of the surface profile) and the stop_when_stationary monitor's
  // (y, z) grid of one mean diameter.
  double max_grid_cells = 1e6;
};

// Reads, applies overrides ("table.key=value", "material.NAME.key=value"), validates and resolves
// a scene. Throws InputError with a one-line message on any bad input.
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides = {},
                 const SceneLimits& limits = {});
Scene parse_scene(const std::string& text, const std::string& name,
                  const std::vector<std::string>& overrides = {}, const SceneLimits& limits = {});

// The Verlet skin the engine uses: simulation.skin, or 0.2 of the mean particle radius.
double neighbor_skin(const Scene& scene);
// How far a particle reaches: 2 R_max + s_c + skin (s_c the longest bridge). A periodic length
// must exceed twice this, or a grain would meet its own image.
double interaction_range(const Scene& scene);

// Particle ids need not start at 0 nor be contiguous, but the engine maps them through a table
// of (max - min + 1) slots: ids may spread over at most 4 N + 1024 values for N particles.
inline bool ids_are_dense(std::int64_t lo, std::int64_t hi, std::size_t n) {
  // Unsigned: hi - lo may not fit an int64.
  return static_cast<std::uint64_t>(hi) - static_cast<std::uint64_t>(lo) <= 4 * n + 1024;
}

// The time steps of a scene (PHYSICS.md §4), from t_c,min, the elastic Hertz collision time of the
// smallest (stiffest, lightest) pair at the scene's characteristic speed: the default t_c,min / 50
// (an accuracy choice: bench/README.md, "Run time against error") and the limit t_c,min / 10, well
// inside the velocity-Verlet stability limit of about t_c / 1.56 (tests/stress/test_stability.cpp).
struct TimestepBound {
  double t_c_min = 0;
  double bound = 0;  // the default step, t_c,min / kStepsPerCollision
  double limit = 0;  // the largest step a scene may set, t_c,min / kMinStepsPerCollision
  double speed = 0;  // the characteristic impact speed used
};
inline constexpr double kStepsPerCollision = 50.0;
inline constexpr double kMinStepsPerCollision = 10.0;
inline constexpr std::size_t kSortMinParticles = 1024;
// With `speed`, the bound at that impact speed instead of the scene's own estimate (the shear
// phase of a cell runs at the wall speed once the bed has settled).
TimestepBound stability_bound(const Scene& scene, std::optional<double> speed = std::nullopt);

}  // namespace wetdem
