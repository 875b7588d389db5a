#pragma once
// Study files: a base scene and a sweep over the global Bond number (or the surface tension), the
// bead density, the shear velocity and any scene key, enumerated into fully resolved runs
// (configs/studies/).
//
//   [study]
//   name = "bond_collapse"          # [A-Za-z0-9_.-]+
//   base = "../reduced.toml"        # the scene every run starts from, relative to this file
//   description = "..."             # optional
//   set = ["simulation.duration=2"] # optional: scene --set overrides applied first, to every run
//   material = "beads"              # optional: the swept material (default: the cell's bed
//                                   # material, or the scene's only material)
//   damping = "scale_with_v"        # or "fixed" (default scale_with_v)
//   order = "longest_first"         # or "plan": the order `study run` starts runs in (default
//                                   # longest_first: the campaign does not end on one long run;
//                                   # plan: the enumeration order, e.g. the cheap cells first)
//   [[study.replicas]]              # optional: more replicas (seeds) for some points only
//   gamma = [0, 0.16]               # the match: bond, gamma, rho_p, v_shear and the swept scene
//   v_shear = 0.16                  # keys, each a value or an array of values (any of them);
//   count = 3                       # count: the replicas of every point that matches them all
//   [study.bond_convention]         # optional; these are the defaults
//   diameter = "mean"               # d_p: (diameter_min + diameter_max)/2 of [cell], or the mean
//                                   # diameter of the material's particles; or a number in m
//   gravity = "scene"               # g = |simulation.gravity|; or a number in m/s^2
//
//   [sweep]
//   bond = [0, 2.141, 4.282]        # target Bo; or gamma = [...] (N/m), not both
//   rho_p = [2000, 850]             # kg/m^3 (default: the base material's density)
//   v_shear = [0.016, 0.16]         # m/s (default: the base cell's; needs a [cell])
//   replicas = 1                    # seeds per point
//   [sweep.scene]                   # scene axes: any scene key (a --set PATH), each one axis of
//   "cell.walls" = ["rough", "flat"]  # the product; the values as in the scene file
//   [[sweep.linked]]                # keys that vary together: element k of every array is one
//   "cell.size_dp" = [[10, 24, 12], [10, 41, 25]]  # value of this axis (all of one length);
//   "cell.fill_height_dp" = [8, 20]               # members: scene keys and bond, gamma, rho_p,
//   replicas = [3, 1]                             # v_shear, replicas (then not in [sweep])
//   [[sweep.point]]                 # explicit points: bond or gamma; rho_p, v_shear and
//   gamma = 0.07                    # replicas default to the base's and the sweep's; scene
//   rho_p = 850                     # keys of their own in set = ["PATH=VALUE", ...] (not the
//   set = ["cell.size_dp=[10, 41, 25]"]  # product's scene axes: a point runs the base with set)
//   replicas = 3                    # this point's replicas
//
// Replicas of some points only: a point (of the product or a [[sweep.point]]) runs the replicas
// its sweep, linked table or point gives, raised to the count of each [[study.replicas]] rule it
// matches (the largest; a rule never lowers them, so adding one only adds runs). A rule matches a
// point when each of its keys does: bond, gamma (both resolved by the Bond convention, whichever
// the sweep gives), rho_p and v_shear by value, a scene key by the value its axis or the point's
// set gives it (a point that does not set it has the base scene's value, as `study plan` shows).
// Numbers match within kMatchTolerance (0.1 %: bond = 17.13 matches the Bo of 17.1286 that gamma =
// 0.16 N/m gives at 2000 kg/m^3); an array is a list of values to match any of, except for a scene
// key whose values are arrays (cell.size_dp = [10, 41, 25] is one value; [[10, 41, 25], [10, 80,
// 25]] two). Refused: a key that is not one of these (a scene key no axis or point sets), a rule
// without a match or without count, a count outside [1, 10000], a value that matches no point, and
// a rule that matches no point.
//
// The product: the scene axes and linked tables outermost, in the order the file gives them
// (the first one outermost), then bond or gamma, rho_p, v_shear (those not linked), replicas
// innermost. A scene key is written quoted ("cell.size_dp") or as TOML dotted keys (cell.size_dp,
// the same key). A scene key may be swept once (in [sweep.scene] or one [[sweep.linked]]); keys
// the sweep derives are refused there: the swept material's density, surface_tension (and
// damping_an under scale_with_v), cell.v_shear, cell.seed, simulation.seed, and the inputs of the
// Bond convention taken from the scene (cell.diameter_min/max under diameter = "mean",
// simulation.gravity under gravity = "scene"). Every value reaches the run's scene as a --set
// override after study.set, so the scene reader checks it; its message is located at the value
// in the study file. The swept scene keys (axes, then the points' set keys) are the study's
// scene columns (StudySpec::scene_keys): `study plan`, the catalogue, `study results`, the report.
//
// Derived inputs (PHYSICS.md §2, §5):
//   Bo = 9 gamma / (4 rho_p d_p^2 g)  <=>  gamma = 4 Bo rho_p d_p^2 g / 9
//   A_n(V) = A_n,base (V_base / V)^{1/5} under damping = "scale_with_v" (A_n V^{1/5} and with it
//   the restitution stay as in the base scene); "fixed" keeps the base A_n.
// d_p, g, A_n,base, V_base, rho_base and the seeds are those of the base scene with `set`
// applied. Replica r runs with seed = base seed + r (the cell's seed, which seeds the bed, for a
// cell scene) as cell.seed and simulation.seed.
//
// Bad input throws InputError with one line, "file:line:column: key: what was expected", as the
// scene reader does; a scene error of a run (e.g. from `set`) names the study key it came from.
// Refused besides what each key's comment says: an empty array, a value repeated in an array,
// replicas above 10000, more than 100000 runs in all, a base that is not an existing file, and two
// entries that resolve to the same run (the same id).
#include <toml++/toml.h>

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "engine/scene.hpp"

namespace wetdem {

// How the global Bond number is defined for this study, and the values it resolved to.
struct BondConvention {
  std::string diameter = "mean";  // "mean" or "given" (a number in the file)
  std::string gravity = "scene";  // "scene" or "given"
  double d_p = 0;                 // m
  double g = 0;                   // m/s^2
  // One line for logs and the catalogue: "Bo = 9 gamma / (4 rho_p d_p^2 g), d_p = 0.001035 m
  // (mean diameter of the base scene's bed), g = 9.81 m/s^2 (|gravity| of the base scene)".
  std::string statement() const;
  double bond(double gamma, double rho_p) const {
    return 9.0 * gamma / (4.0 * rho_p * d_p * d_p * g);
  }
  double gamma(double bond, double rho_p) const { return 4.0 * bond * rho_p * d_p * d_p * g / 9.0; }
};

enum class DampingRule { scale_with_v, fixed };

// One scene setting of the sweep: the scene key (its --set PATH), the value as TOML text and
// where the study file gives it.
struct SceneSetting {
  std::string key;    // normalised PATH: parts trimmed, joined by '.' ("cell.size_dp")
  std::string value;  // TOML, one line ("[10, 24, 12]", "\"rough\"")
  std::string at;     // "file:line:column" of the value
  std::string label;  // the study key, for messages: "sweep.scene.cell.size_dp[1]"
  std::string override_expr() const { return key + "=" + value; }
};

// One [[sweep.point]]: exactly one of bond and gamma.
struct SweepPoint {
  std::optional<double> bond, gamma;
  double rho_p = 0, v_shear = 0;  // resolved (base values when not given)
  int replicas = 1;
  std::vector<SceneSetting> set;  // its own scene keys, after study.set
  std::string at;  // "file:line:column" of the table, for messages
};

// One [[study.replicas]] rule: the points that match every key get at least `count` replicas.
struct ReplicaMatch {
  std::string key;                   // "bond", "gamma", "rho_p", "v_shear" or a scene key
  std::vector<double> numbers;       // bond, gamma, rho_p, v_shear: the values to match
  std::vector<std::string> values;   // a scene key: the values as TOML text
  std::optional<std::string> unset;  // a scene key: the base scene's value (TOML), of the points
                                     // that do not set it
  std::vector<std::string> at;       // "file:line:column" of each value
  std::vector<std::string> labels;   // the study key of each value: "study.replicas[0].gamma[1]"
};
struct ReplicaRule {
  int count = 1;
  std::vector<ReplicaMatch> matches;
  std::string at;     // "file:line:column" of the table
  std::string label;  // "study.replicas[0]"
};
// Relative tolerance of a number in a [[study.replicas]] match.
inline constexpr double kMatchTolerance = 1e-3;

// One axis of the product beside bond/gamma, rho_p, v_shear and replicas: a [sweep.scene] key
// (one member) or a [[sweep.linked]] table (its members vary together). Value k of the axis is
// element k of every member.
struct SweepAxis {
  std::string name;  // "sweep.scene.cell.walls" or "sweep.linked[0]"
  std::string at;    // where it is given
  std::size_t size = 0;
  // Sweep quantities linked here: empty, or `size` values.
  std::vector<double> bond, gamma, rho_p, v_shear;
  std::vector<int> replicas;
  std::vector<std::vector<SceneSetting>> values;  // [k]: the scene settings of value k
};

enum class RunOrder { longest_first, plan };

struct StudySpec {
  std::string file;  // the study file, as given
  std::string name;
  std::string description;
  std::string base;  // the base scene's path (the study file's directory joined with it)
  std::vector<std::string> set;  // scene overrides applied to every run before the sweep's
  std::string material;          // the swept material's name
  int material_index = 0;        // in base_scene.materials
  DampingRule damping = DampingRule::scale_with_v;
  BondConvention bond_convention;

  // The base scene with `set` applied, and the values the sweep starts from.
  Scene base_scene;
  double rho_base = 0, v_base = 0, damping_an_base = 0, gamma_base = 0;
  std::uint64_t seed_base = 1;

  // [sweep]: the product bond (or gamma) x rho_p x v_shear x replicas, when bond or gamma is
  // given; then the explicit points.
  std::vector<double> bond, gamma;     // at most one non-empty
  std::vector<double> rho_p, v_shear;  // resolved: [rho_base], [v_base] when not given
  int replicas = 1;
  std::vector<SweepPoint> points;
  std::vector<ReplicaRule> replica_rules;  // [[study.replicas]], in file order
  // Scene axes and linked tables, outermost first. Without them the product is what it was
  // before scene axes existed: the same runs, in the same order, with the same ids.
  std::vector<SweepAxis> axes;
  // The swept scene keys, the study's scene columns: the axes' keys in file order, then the
  // points' set keys in order of first appearance.
  std::vector<std::string> scene_keys;
  RunOrder order = RunOrder::longest_first;
  std::string study_at;  // "file:line:column" of [study], for messages
  std::string sweep_at;  // "file:line:column" of [sweep], for messages
  SceneLimits scene_limits;  // for the base scene and every run's
};

// Reads and checks a study file and resolves its base scene. `overrides` are "PATH=VALUE"
// expressions: a PATH in [study], [study.bond_convention] or [sweep] (e.g. "sweep.replicas=3",
// "study.damping=fixed") replaces that key of the study file; any other PATH is a scene override
// appended to study.set (e.g. "simulation.duration=0.5").
StudySpec load_study(const std::string& path, const std::vector<std::string>& overrides = {},
                     const SceneLimits& limits = {});
// The same from the file's text; `path` names it in messages and is what a relative base is
// resolved against.
StudySpec parse_study(const std::string& text, const std::string& path,
                      const std::vector<std::string>& overrides = {}, const SceneLimits& limits = {});

struct RunPlan {
  int index = 0;          // 0, 1, ... in enumeration order
  std::string origin;     // "sweep" or "sweep.point[k]"
  double bond = 0;        // Bo, by the study's convention
  double gamma = 0;       // N/m
  double rho_p = 0;       // kg/m^3
  double v_shear = 0;     // m/s (0 for a scene without a cell)
  double damping_an = 0;  // s, as resolved in the run's scene
  double d_p = 0, g = 0;  // of the Bond convention, for the record
  std::uint64_t seed = 0;
  int replica = 0;
  // The value of each of the study's scene_keys in this run, as text for columns: the resolved
  // value of the run's scene where the canonical form has the key (defaults included, strings
  // unquoted: "[10, 24, 12]", "rough"), else the value of the override that set it, else "-".
  std::vector<std::pair<std::string, std::string>> scene_values;
  std::vector<std::string> overrides;  // applied to the base scene: study.set, then the sweep's
  Scene scene;                         // load_scene(base, overrides)
  std::string canonical;               // canonical_scene(scene)
  std::string id;                      // run_id(scene)

  // Cost estimate: mobile particles x (deposition step bound + shear steps).
  std::int64_t mobile_particles = 0;
  double deposition_steps = 0;  // upper bound: max_duration / deposition dt (0 without a cell)
  double shear_steps = 0;       // duration / dt
  double estimated_particle_steps = 0;
};

// The number of runs enumerate_runs makes (before the check for runs that are the same); with
// [[study.replicas]] rules and a product of more than 100000 points, the runs without the rules
// (a lower bound).
double run_count(const StudySpec& spec);

// Every run of the study: the product (outermost the scene axes and linked tables, then bond or
// gamma, then rho_p, then v_shear, then the replicas), then the explicit points in file order with
// their replicas (each point's as raised by the [[study.replicas]] rules it matches). A run's
// overrides are study.set, its scene settings (axes or the point's set), then the sweep's material,
// speed, damping and seed keys. A run whose resolved scene (id) equals an earlier one's is an
// InputError naming both; a run whose scene does not resolve is one located at the scene setting
// the scene reader complained about (else at the run's first setting, or at [sweep] or its point).
std::vector<RunPlan> enumerate_runs(const StudySpec& spec);

// What the runs record for the analysis and the report (shear-cell runs; other scenes are not
// checked): A/A0 and the surface need [output.series], band φ, Bo_loc and the Bo_c fit need
// [output.fields]. Throws InputError, located at [study], when a run records neither (the study
// would end with nothing to analyse); returns one warning per output that some runs lack (what
// the report will be without), empty when every run records both.
std::vector<std::string> check_recorded_outputs(const StudySpec& spec,
                                                const std::vector<RunPlan>& runs);

// A TOML value as one line of TOML ("[10, 24, 12]", "\"rough\"", "{ window = 4, tolerance =
// 0.002 }"); and as a column shows it (a string without its quotes).
std::string toml_value_text(const toml::node& value);
std::string toml_value_display(const toml::node& value);

}  // namespace wetdem
