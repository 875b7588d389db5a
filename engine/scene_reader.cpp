// Scene files: TOML read with toml++, --set overrides applied to the parsed tree, then every
// table checked against one schema and resolved into a Scene by SceneReader, one reader per table. The keys are documented in
// configs/README.md. Messages are one line, "file:line:column: key: what was expected"
// (engine/toml_input.hpp, shared with the study reader); a value that came from --set is located
// by its expression instead, since it has no line in the file.
#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <iterator>
#include <cmath>
#include <map>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "engine/cell.hpp"
#include "engine/observers/fields.hpp"
#include "engine/restitution.hpp"
#include "engine/scene.hpp"
#include "engine/toml_input.hpp"

namespace wetdem {
namespace {

using namespace input;

// The schema: the one list of keys that both the reader and --set check against.
const Keys kTopKeys{"simulation", "domain", "material", "pair", "particle", "wall", "output", "cell"};
const std::map<std::string_view, Keys> kTableKeys{
    {"simulation",
     {"dt", "steps_per_collision", "duration", "shear_displacement", "shear_displacement_dp",
      "gravity", "periodic", "skin", "seed", "sort", "stop_when_stationary"}},
    {"simulation.stop_when_stationary", {"window", "window_m", "window_dp", "tolerance"}},
    {"domain", {"min", "max"}},
    {"material",
     {"name", "density", "youngs_modulus", "effective_modulus", "poisson_ratio", "restitution",
      "restitution_velocity", "restitution_radius", "damping_an", "friction", "rolling_friction",
      "surface_tension", "contact_angle_deg", "bridge_volume", "capillary_form"}},
    {"pair",
     {"materials", "friction", "rolling_friction", "damping_an", "surface_tension",
      "contact_angle_deg", "bridge_volume", "capillary_form"}},
    {"particle", {"id", "material", "radius", "position", "velocity", "angular_velocity", "fixed"}},
    {"wall", {"point", "normal", "velocity", "material", "rigid"}},
    {"output", {"trace", "series", "snapshots", "fields"}},
    {"output.fields",
     {"cell_dp", "every", "every_m", "every_dp", "window", "window_m", "window_dp", "windows",
      "windows_m", "windows_dp"}},
    {"output.series", {"every", "every_m", "every_dp", "bin_width_dp", "strips"}},
    {"output.snapshots", {"times", "times_m", "times_dp"}},
    {"cell",
     {"size_dp", "fill_height_dp", "packing_efficiency", "diameter_min", "diameter_max", "v_shear",
      "material", "walls", "seed", "deposition"}},
    // until_kinetic_energy: removed (refused with a message naming its replacements).
    {"cell.deposition",
     {"max_duration", "until_rms_speed", "until_height_drift", "dt", "steps_per_collision",
      "dry", "until_kinetic_energy"}},
    {"output.trace", {"particle", "every"}},
};

// ---- shear times given as a wall displacement ---------------------------------------------
// A cell's walls move at -V/2 and +V/2, so after a shear time t they have moved V t against each
// other: a shear time may be given as that relative displacement, D m (t = D / V) or D mean
// diameters d_p = (diameter_min + diameter_max)/2 of the cell (t = D d_p / V), so that a sweep over
// V can shear every run by the same amount. Each shear-time key in s has its displacement forms
// KEY_m and KEY_dp (the duration: shear_displacement and shear_displacement_dp); a table gives one
// form of each, and the reader resolves every form to seconds, so the Scene, the engine and the
// run id (study/canonical.hpp) see seconds only.
enum class ShearUnit { s, m, dp };
struct ShearForm {
  std::string_view key;
  ShearUnit unit;
};
using ShearGroup = std::vector<ShearForm>;
// The forms of each shear time, by table; a group's forms exclude each other (the field windows:
// one window or a list of them, in any of the three units).
const std::map<std::string_view, std::vector<ShearGroup>> kShearForms{
    {"simulation",
     {{{"duration", ShearUnit::s},
       {"shear_displacement", ShearUnit::m},
       {"shear_displacement_dp", ShearUnit::dp}}}},
    {"simulation.stop_when_stationary",
     {{{"window", ShearUnit::s}, {"window_m", ShearUnit::m}, {"window_dp", ShearUnit::dp}}}},
    {"output.series",
     {{{"every", ShearUnit::s}, {"every_m", ShearUnit::m}, {"every_dp", ShearUnit::dp}}}},
    {"output.fields",
     {{{"every", ShearUnit::s}, {"every_m", ShearUnit::m}, {"every_dp", ShearUnit::dp}},
      {{"window", ShearUnit::s},
       {"window_m", ShearUnit::m},
       {"window_dp", ShearUnit::dp},
       {"windows", ShearUnit::s},
       {"windows_m", ShearUnit::m},
       {"windows_dp", ShearUnit::dp}}}},
    {"output.snapshots",
     {{{"times", ShearUnit::s}, {"times_m", ShearUnit::m}, {"times_dp", ShearUnit::dp}}}},
};

// The group of table `schema` that `key` is a form of; null when it is not a shear time.
const ShearGroup* shear_group(std::string_view schema, std::string_view key) {
  const auto it = kShearForms.find(schema);
  if (it == kShearForms.end()) return nullptr;
  for (const ShearGroup& g : it->second)
    for (const ShearForm& f : g)
      if (f.key == key) return &g;
  return nullptr;
}

CapillaryForm capillary_form(const Reader& r, std::string_view key) {
  auto s = r.maybe_string(key);
  if (!s || *s == "willett2000") return CapillaryForm::willett2000;
  if (*s == "paper_printed") return CapillaryForm::paper_printed;
  r.fail(*r.node(key), key,
         fmt::format("expected \"willett2000\" or \"paper_printed\", got \"{}\"", *s));
}

constexpr Range kContactAngleDeg{0, 90, true, false};
constexpr Range kStepsPerCollisionRange{kMinStepsPerCollision, kInf, true, true};
double radians(double deg) { return deg * std::numbers::pi / 180.0; }

// Rounded down to 3 significant digits, so that the suggested dt passes the check.
double floor_3(double x) {
  const double p = std::pow(10.0, std::floor(std::log10(x)) - 2.0);
  return std::floor(x / p) * p;
}

// llround of the step count must not overflow.
constexpr double kMaxSteps = 9e15;

// The cell must have room for its bed between the walls, and stay within limits.max_particles
// (build_cell would otherwise run out of memory, or its int grid indices overflow).
void check_cell_size(const Reader& r, const CellSpec& c, const SceneLimits& limits) {
  auto at = [&](std::size_t k) -> const toml::node& {
    const toml::node* n = r.node("size_dp");
    return n ? *n->as_array()->get(k) : r.table();
  };
  const double d_mean = 0.5 * (c.diameter_min + c.diameter_max);
  const double a = c.diameter_min / d_mean, b = c.diameter_max / d_mean;  // in d_p
  for (std::size_t k = 0; k < 3; ++k)
    if (!std::isfinite(c.size_dp[k] * d_mean) || !(c.size_dp[k] * d_mean > 0))
      r.fail(at(k), fmt::format("size_dp[{}]", k),
             fmt::format("expected a box of finite, nonzero size, got {:g} d_p of {:g} m",
                         c.size_dp[k], d_mean));
  const double layer = c.rough_walls ? b : 0.0;  // the glued layer on each side wall
  const double min_width = 2 * layer + 2 * b;
  if (c.size_dp[1] < min_width)
    r.fail(at(1), "size_dp[1]",
           fmt::format("expected a width of at least {:.3g} d_p (room for a grain of "
                       "diameter_max{}), got {:g}",
                       min_width, c.rough_walls ? " between the glued wall layers" : "",
                       c.size_dp[1]));
  // As build_cell counts: a jittered square layer of pitch diameter_max on each half of the
  // bottom and on both side walls, and the bed's volume over the mean volume of a uniform diameter.
  const double nx = std::max(1.0, std::floor(c.size_dp[0] / b));
  const double glued = c.rough_walls ? 2 * nx * std::max(1.0, std::floor(0.5 * c.size_dp[1] / b)) +
                                           2 * nx * std::max(1.0, std::floor(c.size_dp[2] / b - 1))
                                     : 0.0;
  const double mean_d3 = b - a > 1e-9 ? (b * b * b * b - a * a * a * a) / (4 * (b - a)) : a * a * a;
  const double bed = c.packing_efficiency * c.size_dp[0] * c.size_dp[1] * c.fill_height_dp /
                     (std::numbers::pi / 6 * mean_d3);
  if (!(glued + bed <= limits.max_particles))
    r.fail(r.node("size_dp") ? *r.node("size_dp") : r.table(), "size_dp",
           fmt::format("expected a cell of at most {:g} particles, got about {:.3g} ({:.3g} glued, "
                       "{:.3g} in the bed)",
                       limits.max_particles, glued + bed, glued, bed));
}

// ---- overrides ----------------------------------------------------------------------------

// "table.key=value", "material.NAME.key=value", "particle.ID.key=value",
// "wall|pair.INDEX.key=value", "output.trace.INDEX.key=value".
void apply_override(toml::table& root, const std::string& expr) {
  const std::string where = override_where(expr);
  auto error = [&](const std::string& what) {
    return InputError(fmt::format("{}: {}", where, what));
  };

  auto split = split_override(expr);
  if (!split) throw error("expected PATH=VALUE");
  auto& [parts, value] = *split;
  if (std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); }) ||
      value.empty() || value.find('\n') != std::string::npos)
    throw error("expected PATH=VALUE, e.g. simulation.dt=1e-7 or material.NAME.density=2000");

  const std::string head = parts[0];
  if (std::find(kTopKeys.begin(), kTopKeys.end(), head) == kTopKeys.end())
    throw error(fmt::format("unknown table '{}'{}", head, did_you_mean(head, kTopKeys)));
  // cell.deposition.KEY and output.series.KEY address a sub-table of [cell] or [output].
  const bool subtable = parts.size() == 3 && ((head == "cell" && parts[1] == "deposition") ||
                                              (head == "simulation" && parts[1] == "stop_when_stationary") ||
                                              (head == "output" && (parts[1] == "series" ||
                                                                    parts[1] == "snapshots" ||
                                                                    parts[1] == "fields")));
  const std::string child = subtable ? parts[1] : std::string();
  if (subtable) {
    parts[0] = head + "." + child;
    parts.erase(parts.begin() + 1);
  }
  const bool trace = head == "output" && !subtable;
  const std::string schema = trace ? "output.trace" : parts[0];
  const bool single = head == "simulation" || head == "domain" || head == "cell" || subtable;
  const std::size_t want = single ? 2 : (trace ? 4 : 3);
  const char* form = single               ? "{}.KEY"
                     : head == "material" ? "material.NAME.KEY"
                     : head == "particle" ? "particle.ID.KEY"
                     : trace              ? "output.trace.INDEX.KEY"
                                          : "{}.INDEX.KEY";
  // Material names may contain dots: everything between "material." and the last dot is the name.
  if (head == "material" && parts.size() > 3) {
    for (std::size_t i = 2; i + 1 < parts.size(); ++i) parts[1] += "." + parts[i];
    parts.erase(parts.begin() + 2, parts.end() - 1);
  }
  if (parts.size() != want || (trace && parts[1] != "trace"))
    throw error(
        fmt::format("expected a path of the form {}", fmt::format(fmt::runtime(form), head)));

  const std::string& key = parts.back();
  const Keys& keys = kTableKeys.at(schema);
  const std::string header = single ? fmt::format("[{}]", schema) : fmt::format("[[{}]]", schema);
  if (std::find(keys.begin(), keys.end(), key) == keys.end())
    throw error(fmt::format("unknown key '{}' in {}{}", key, header, did_you_mean(key, keys)));
  const ShearGroup* shear = shear_group(schema, key);

  toml::table* target = nullptr;
  if (single) {
    target = &child_table(root, head, where);
    if (subtable) target = &child_table(*target, child, where);
  } else {
    toml::array* list = trace ? root["output"]["trace"].as_array() : root[head].as_array();
    std::vector<toml::table*> tables;
    if (list)
      for (auto& e : *list)
        if (auto t = e.as_table()) tables.push_back(t);
    const std::string& sel = parts[parts.size() - 2];
    if (head == "material") {
      std::vector<std::string> names;
      for (auto t : tables) {
        auto name = (*t)["name"].value<std::string>();
        if (name && *name == sel) {
          target = t;
          break;
        }
        if (name) names.push_back(*name);
      }
      if (!target)
        throw error(fmt::format("no [[material]] named '{}' (known: {})", sel, join(names)));
    } else if (head == "particle") {
      std::int64_t id = 0;
      const auto [p, ec] = std::from_chars(sel.data(), sel.data() + sel.size(), id);
      if (ec != std::errc{} || p != sel.data() + sel.size())
        throw error(fmt::format("'{}' is not a particle id (an integer)", sel));
      std::vector<std::string> ids;
      for (auto t : tables) {
        auto pid = (*t)["id"].value<std::int64_t>();
        if (pid && *pid == id) {
          target = t;
          break;
        }
        if (pid) ids.push_back(fmt::format("{}", *pid));
      }
      if (!target) throw error(fmt::format("no [[particle]] with id {} (ids: {})", id, join(ids)));
    } else {
      std::size_t index = 0;
      const auto [p, ec] = std::from_chars(sel.data(), sel.data() + sel.size(), index);
      if (ec != std::errc{} || p != sel.data() + sel.size())
        throw error(fmt::format("'{}' is not an index (0, 1, ...) of a {} table", sel, header));
      if (index >= tables.size())
        throw error(tables.empty()
                        ? fmt::format("no {} {}: the scene has no {} tables", header, index, header)
                        : fmt::format("no {} {}: the scene has {} (indices 0 to {})", header, index,
                                      tables.size(), tables.size() - 1));
      target = tables[index];
    }
  }

  // A shear time replaces whichever form of it the table has, so that a study or --set can give
  // a base scene's duration as a displacement (and the other way round).
  if (shear)
    for (const ShearForm& f : *shear)
      if (f.key != key) target->erase(f.key);
  set_override_value(*target, key, value, where);
}

// ---- the scene ----------------------------------------------------------------------------

struct MaterialInput {
  const toml::table* table;
  const toml::node* restitution = nullptr;  // where the restitution target was given
  std::optional<double> restitution_radius;
};

// One reader per table, in the order the tables are checked (which decides the message when a
// scene has several mistakes): [simulation], [domain], [[material]], [[pair]], [[particle]],
// [[wall]], [cell], [output] and its tables; then what needs several tables: the damping from a
// restitution (the particles' radii), the periodic images, stop_when_stationary and the time steps.
class SceneReader {
 public:
  SceneReader(const toml::table& root, const std::string& file, const SceneLimits& limits)
      : root_(root), file_(file), limits_(limits), top_(root, "", "the scene", kTopKeys, file) {
    s_.file = file;
  }

  Scene build() && {
    simulation();
    domain();
    materials();
    pairs();
    particles();
    walls();
    cell();
    shear_times();
    // Nothing to simulate is a mistake (a [[particle]] table misspelt as [particle], say).
    if (s_.particles.empty())
      throw InputError(fmt::format("{}: particle: expected at least one [[particle]] (or a [cell], "
                                   "which generates them), got none",
                                   location(root_.source(), file_)));
    output();
    restitution_damping();
    periodic_images();
    stationarity();
    time_steps();
    return std::move(s_);
  }

 private:
  Reader sub(const toml::table& t, std::string_view name, bool array) const {
    return Reader(t, std::string(name),
                  array ? fmt::format("[[{}]]", name) : fmt::format("[{}]", name),
                  kTableKeys.at(name), file_);
  }
  Reader sim() const { return sub(*sim_t_, "simulation", false); }
  Reader dom() const { return sub(*root_["domain"].as_table(), "domain", false); }

  // [simulation]
  void simulation() {
    Scene& s = s_;
    sim_t_ = table_of(top_, "simulation");
    if (!sim_t_)
      throw InputError(fmt::format("{}: simulation: missing required table [simulation]",
                                   location(root_.source(), file_)));
    const Reader sim = this->sim();
    cell_t_ = table_of(top_, "cell");
    // A cell's time steps default to t_c,min / 50 of each phase, known once the cell is generated;
    // a scene without a cell gives its step (as dt or as steps_per_collision).
    shear_step_ = step_input(sim);
    if (!cell_t_ && !shear_step_.per_collision) s.dt = sim.require(shear_step_.dt, "dt");
    // The duration and the stationarity window are resolved to seconds once the cell is known
    // (shear_times()): a displacement needs its V and d_p.
    duration_ = shear_input(sim, "simulation", "duration");
    if (!duration_.node)
      sim.missing(
          "duration",
          cell_t_ ? " (or 'shear_displacement' in m or 'shear_displacement_dp' in d_p)" : "");
    duration_.value = sim.to_number(*duration_.node, duration_.key, kPositive);
    s.gravity = sim.vec3("gravity", s.gravity);
    sim.triple("periodic", "booleans", [&](int k, const toml::node& e, const std::string& name) {
      if (!e.is_boolean())
        sim.fail(e, name, fmt::format("expected true or false, got {}", type_name(e)));
      s.periodic[static_cast<std::size_t>(k)] = e.as_boolean()->get();
    });
    s.skin = sim.maybe_number("skin", kPositive);
    s.sort = sim.maybe_boolean("sort");
    if (const toml::table* st = table_of(sim, "stop_when_stationary")) {
      const Reader r = sub(*st, "simulation.stop_when_stationary", false);
      StationaritySpec sp;
      stationary_window_ = shear_input(r, "simulation.stop_when_stationary", "window");
      if (stationary_window_.node)
        stationary_window_.value =
            r.to_number(*stationary_window_.node, stationary_window_.key, kPositive);
      sp.tolerance = r.number("tolerance", sp.tolerance, kPositive);
      s.stop_when_stationary = sp;
    }
    if (auto seed = sim.maybe_integer("seed", kNonNegative))
      s.seed = static_cast<std::uint64_t>(*seed);
  }

  // [domain]
  void domain() {
    Scene& s = s_;
    const bool any_periodic = s.periodic[0] || s.periodic[1] || s.periodic[2];
    if (const toml::table* dom_t = table_of(top_, "domain")) {
      const Reader dom = sub(*dom_t, "domain", false);
      s.domain_min = dom.vec3("min");
      s.domain_max = dom.vec3("max");
      for (int k = 0; k < 3; ++k)
        if (!s.periodic[static_cast<std::size_t>(k)]) {
          continue;
        } else if (!(s.domain_min[k] < s.domain_max[k])) {
          dom.fail(*dom.node("max"), "max",
                   fmt::format("expected max > min on the periodic axis {}, got max = {} <= min = {}",
                               "xyz"[k], s.domain_max[k], s.domain_min[k]));
        } else if (!std::isfinite(s.domain_max[k] - s.domain_min[k])) {
          dom.fail(*dom.node("max"), "max",
                   fmt::format("expected a finite periodic length max - min along {}, got {} - ({})",
                               "xyz"[k], s.domain_max[k], s.domain_min[k]));
        }
    } else if (any_periodic) {
      const Reader sim = this->sim();
      sim.fail(*sim.node("periodic"), "periodic",
               "a periodic axis needs a [domain] table with min and max");
    }
  }

  // [[material]]: all but the damping, which needs the particles' radii.
  void materials() {
    Scene& s = s_;
    for (const toml::table* t : tables_of(top_, "material")) {
      const Reader r = sub(*t, "material", true);
      Material m;
      m.name = r.require(r.maybe_string("name"), "name");
      if (m.name.empty()) r.fail(*r.node("name"), "name", "expected a non-empty name");
      if (auto [it, fresh] =
              material_at_.try_emplace(m.name, static_cast<int>(s.materials.size()), r.node("name"));
          !fresh)
        r.fail(*r.node("name"), "name",
               fmt::format("duplicate material '{}' {}", m.name, first_at(*it->second.second)));
      m.density = r.number("density", kPositive);
      m.poisson_ratio = r.number("poisson_ratio", Range{-1, 0.5, false, false});
      auto e = r.maybe_number("youngs_modulus", kPositive);
      auto e_star = r.maybe_number("effective_modulus", kPositive);
      if (e && e_star)
        r.fail(*r.node("effective_modulus"), "effective_modulus",
               "give either youngs_modulus or effective_modulus, not both");
      if (!e && !e_star) r.missing("youngs_modulus", " (or 'effective_modulus')");
      m.youngs_modulus = e ? *e : 2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio) * *e_star;

      MaterialInput in{t, nullptr, std::nullopt};
      DampingSource src;
      if (auto restitution = r.maybe_number("restitution", Range{0, 1, false, true})) {
        if (r.node("damping_an"))
          r.fail(*r.node("damping_an"), "damping_an",
                 "give either damping_an or restitution (with restitution_velocity), not both");
        src.from_restitution = true;
        src.restitution = *restitution;
        if (!r.node("restitution_velocity"))
          r.missing("restitution_velocity", " (the impact speed of the restitution target)");
        src.restitution_velocity = r.number("restitution_velocity", kPositive);
        in.restitution = r.node("restitution");
        in.restitution_radius = r.maybe_number("restitution_radius", kPositive);
      } else {
        for (auto key : {"restitution_velocity", "restitution_radius"})
          if (r.node(key)) r.fail(*r.node(key), key, "only meaningful with restitution");
        m.damping_an = r.number("damping_an", 0.0, kNonNegative);
      }
      m.friction = r.number("friction", 0.0, kNonNegative);
      m.rolling_friction = r.number("rolling_friction", 0.0, kNonNegative);
      m.surface_tension = r.number("surface_tension", 0.0, kNonNegative);
      m.contact_angle = radians(r.number("contact_angle_deg", 0.0, kContactAngleDeg));
      m.bridge_volume = r.number("bridge_volume", 0.0, kNonNegative);
      if (m.surface_tension > 0 && !(m.bridge_volume > 0)) {
        if (!r.node("bridge_volume"))
          r.missing("bridge_volume", " (needed when surface_tension > 0)");
        r.fail(*r.node("bridge_volume"), "bridge_volume",
               "expected a number > 0 when surface_tension > 0, got 0");
      }
      m.capillary_form = capillary_form(r, "capillary_form");
      material_names_.push_back(m.name);
      s.materials.push_back(std::move(m));
      s.damping_sources.push_back(src);
      inputs_.push_back(in);
    }
  }

  // The index of the material named by n.
  int material(const Reader& r, const toml::node& n, std::string_view key) const {
    if (!n.is_string())
      r.fail(n, key, fmt::format("expected a material name, got {}", type_name(n)));
    auto it = material_at_.find(n.as_string()->get());
    if (it == material_at_.end())
      r.fail(n, key,
             fmt::format("unknown material '{}' (known: {})", n.as_string()->get(),
                         join(material_names_)));
    return it->second.first;
  }

  // [[pair]]
  void pairs() {
    Scene& s = s_;
    std::map<std::pair<int, int>, const toml::node*> pair_at;  // (a, b), a <= b
    for (const toml::table* t : tables_of(top_, "pair")) {
      const Reader r = sub(*t, "pair", true);
      PairOverride p;
      const toml::array* names = r.node("materials") ? r.node("materials")->as_array() : nullptr;
      if (!r.node("materials")) r.missing("materials");
      if (!names || names->size() != 2)
        r.fail(*r.node("materials"), "materials", "expected an array of 2 material names");
      p.a = material(r, *names->get(0), "materials[0]");
      p.b = material(r, *names->get(1), "materials[1]");
      if (auto [it, fresh] = pair_at.try_emplace(std::minmax(p.a, p.b), names); !fresh)
        r.fail(*names, "materials",
               fmt::format("duplicate pair ({}, {}) {}", s.materials[p.a].name, s.materials[p.b].name,
                           first_at(*it->second)));
      p.friction = r.maybe_number("friction", kNonNegative);
      p.rolling_friction = r.maybe_number("rolling_friction", kNonNegative);
      p.damping_an = r.maybe_number("damping_an", kNonNegative);
      p.surface_tension = r.maybe_number("surface_tension", kNonNegative);
      if (auto deg = r.maybe_number("contact_angle_deg", kContactAngleDeg))
        p.contact_angle = radians(*deg);
      p.bridge_volume = r.maybe_number("bridge_volume", kNonNegative);
      if (r.node("capillary_form")) p.capillary_form = capillary_form(r, "capillary_form");
      s.pairs.push_back(p);
    }
  }

  // [[particle]]
  void particles() {
    Scene& s = s_;
    for (const toml::table* t : tables_of(top_, "particle")) {
      const Reader r = sub(*t, "particle", true);
      ParticleSpec p;
      p.id = r.require(r.maybe_integer("id"), "id");
      if (auto [it, fresh] = particle_at_.try_emplace(p.id, r.node("id")); !fresh)
        r.fail(*r.node("id"), "id", fmt::format("duplicate id {} {}", p.id, first_at(*it->second)));
      if (!r.node("material")) r.missing("material");
      p.material = material(r, *r.node("material"), "material");
      p.radius = r.number("radius", kPositive);
      p.position = r.vec3("position");
      p.velocity = r.vec3("velocity", {});
      p.angular_velocity = r.vec3("angular_velocity", {});
      p.fixed = r.maybe_boolean("fixed").value_or(false);
      particle_ids_.push_back(fmt::format("{}", p.id));
      s.particles.push_back(p);
    }
    if (!particle_at_.empty()) {
      const auto [lo, hi] = std::pair(particle_at_.begin(), std::prev(particle_at_.end()));
      if (!ids_are_dense(lo->first, hi->first, particle_at_.size()))
        top_.fail(*hi->second, "particle.id",
                 fmt::format("expected ids spread over at most 4 N + 1024 = {} values for N = {} "
                             "particles, got ids from {} to {}",
                             4 * particle_at_.size() + 1024, particle_at_.size(), lo->first, hi->first));
    }
  }

  // [[wall]]
  void walls() {
    Scene& s = s_;
    for (const toml::table* t : tables_of(top_, "wall")) {
      const Reader r = sub(*t, "wall", true);
      WallSpec w;
      w.point = r.vec3("point");
      const Vec3 n = r.vec3("normal");
      if (!(norm(n) > 0) || !std::isfinite(norm(n)))
        r.fail(*r.node("normal"), "normal",
               fmt::format("expected a nonzero vector, got [{}, {}, {}]", n.x, n.y, n.z));
      w.normal = n * (1.0 / norm(n));
      w.velocity = r.vec3("velocity", {});
      w.rigid = r.maybe_boolean("rigid").value_or(false);
      if (auto m = r.node("material")) {
        if (w.rigid)
          r.fail(*r.node("rigid"), "rigid", "give either material or rigid = true, not both");
        w.material = material(r, *m, "material");
      }
      s.walls.push_back(w);
    }
  }

  // [cell]: generates the bed, the glued grains and the walls.
  void cell() {
    Scene& s = s_;
    if (!cell_t_) return;
    const Reader r = sub(*cell_t_, "cell", false);
    const Reader sim = this->sim();
    for (auto key : {"particle", "wall", "domain"})
      if (top_.node(key))
        top_.fail(*top_.node(key), key, "not allowed with [cell]: the cell generates its particles, walls and domain");
    if (sim.node("periodic"))
      sim.fail(*sim.node("periodic"), "periodic", "not allowed with [cell]: the cell is periodic in x");
    CellSpec c;
    r.triple("size_dp", "numbers", [&](int k, const toml::node& e, const std::string& name) {
      c.size_dp[static_cast<std::size_t>(k)] = r.to_number(e, name, kPositive);
    });
    c.fill_height_dp = r.number("fill_height_dp", c.fill_height_dp, kPositive);
    if (c.fill_height_dp > c.size_dp[2])
      r.fail(r.node("fill_height_dp") ? *r.node("fill_height_dp") : *r.node("size_dp"), "fill_height_dp",
             fmt::format("expected a fill height <= the box height size_dp[2] = {:g}, got {:g}",
                         c.size_dp[2], c.fill_height_dp));
    c.packing_efficiency = r.number("packing_efficiency", c.packing_efficiency, Range{0, 0.74, false, true});
    // Far outside any grain size, but within it a grain's volume d^3 is a normal double: below,
    // it rounds to 0 and the bed (filled to a volume) would never fill; above, it overflows.
    constexpr Range kDiameter{1e-100, 1e100, true, true};
    c.diameter_min = r.number("diameter_min", c.diameter_min, kDiameter);
    c.diameter_max = r.number("diameter_max", c.diameter_max, kDiameter);
    if (c.diameter_max < c.diameter_min)
      r.fail(*r.node(r.node("diameter_max") ? "diameter_max" : "diameter_min"), "diameter_max",
             fmt::format("expected diameter_max >= diameter_min = {:g}, got {:g}", c.diameter_min,
                         c.diameter_max));
    c.v_shear = r.number("v_shear", c.v_shear, kNonNegative);
    if (!r.node("material")) r.missing("material");
    c.material = material(r, *r.node("material"), "material");
    if (auto walls = r.maybe_string("walls")) {
      if (*walls != "rough" && *walls != "flat")
        r.fail(*r.node("walls"), "walls", fmt::format("expected \"rough\" or \"flat\", got \"{}\"", *walls));
      c.rough_walls = *walls == "rough";
    }
    c.seed = static_cast<std::uint64_t>(r.maybe_integer("seed", kNonNegative).value_or(
        static_cast<std::int64_t>(s.seed)));
    if (const toml::table* dep_t = table_of(r, "deposition")) {
      const Reader d = sub(*dep_t, "cell.deposition", false);
      c.deposition_max_duration = d.number("max_duration", c.deposition_max_duration, kPositive);
      if (const toml::node* old = d.node("until_kinetic_energy"))
        d.fail(*old, "until_kinetic_energy",
               "removed: a threshold in joules depends on the material; use "
               "cell.deposition.until_rms_speed (in sqrt(g d_p)) and "
               "cell.deposition.until_height_drift (in d_p/s)");
      c.until_rms_speed = d.number("until_rms_speed", c.until_rms_speed, kPositive);
      c.until_height_drift = d.number("until_height_drift", c.until_height_drift, kPositive);
      c.deposition_dry = d.maybe_boolean("dry").value_or(false);
      deposition_step_ = step_input(d);
    }
    check_cell_size(r, c, limits_);
    const CellLayout layout = build_cell(c);
    if (layout.mobile.empty())
      r.fail(r.node("fill_height_dp") ? *r.node("fill_height_dp") : r.table(), "fill_height_dp",
             fmt::format("expected a bed of at least one particle, got none at fill_height_dp = "
                         "{:g} and packing_efficiency = {:g}",
                         c.fill_height_dp, c.packing_efficiency));
    s.particles = layout.glued;
    s.particles.insert(s.particles.end(), layout.mobile.begin(), layout.mobile.end());
    for (std::size_t k = 0; k < layout.glued.size(); ++k)
      (layout.glued_side[k] < 0 ? s.glued_a : s.glued_b).push_back(layout.glued[k].id);
    s.walls = layout.walls;
    s.wall_side = layout.wall_side;
    s.periodic = {true, false, false};
    s.domain_min = {0, 0, 0};
    s.domain_max = {layout.lx, layout.ly, layout.lz};
    s.cell = c;
    for (const auto& p : s.particles) particle_at_.emplace(p.id, cell_t_);
  }

  // ---- shear times: in s, or as the cell walls' relative displacement --------------------------

  // A shear time as the table gives it: which form, where, and the number (or for arrays, the
  // node alone).
  struct ShearInput {
    const toml::node* node = nullptr;  // null: not given
    std::string_view key;              // the form given
    ShearUnit unit = ShearUnit::s;
    double value = 0;
  };
  // The form of the shear time `key` (its name in s) that table r gives; two forms are refused,
  // and a displacement needs a [cell].
  ShearInput shear_input(const Reader& r, std::string_view schema, std::string_view key) const {
    ShearInput in;
    for (const ShearForm& f : *shear_group(schema, key)) {
      const toml::node* n = r.node(f.key);
      if (!n) continue;
      if (in.node) {
        // Located at the later of the two in the file.
        const auto& a = in.node->source().begin;
        const auto& b = n->source().begin;
        const bool later = b.line != a.line ? b.line > a.line : b.column > a.column;
        r.fail(later ? *n : *in.node, later ? f.key : in.key,
               fmt::format("give either {} or {}, not both", later ? in.key : f.key,
                           later ? f.key : in.key));
      }
      in.node = n;
      in.key = f.key;
      in.unit = f.unit;
    }
    if (in.node && in.unit != ShearUnit::s && !cell_t_)
      r.fail(*in.node, in.key,
             "needs a [cell]: a shear time given as a displacement is the time the cell's walls "
             "(at -V/2 and +V/2) take to move that far against each other");
    return in;
  }
  // x of the form `unit` in s: as given, or the displacement over V (m: x / V; d_p: x d_p / V).
  // n and key: the value, for messages.
  double seconds(const Reader& r, const toml::node& n, std::string_view key, ShearUnit unit,
                 double x) const {
    if (unit == ShearUnit::s) return x;
    const CellSpec& c = *s_.cell;
    if (!(c.v_shear > 0))
      r.fail(n, key,
             fmt::format("a displacement needs cell.v_shear > 0 (the shear time is the walls' "
                         "relative displacement / V), got {:g}",
                         c.v_shear));
    const double d_p = 0.5 * (c.diameter_min + c.diameter_max);
    const double t = (unit == ShearUnit::m ? x : x * d_p) / c.v_shear;
    if (!std::isfinite(t) || (x > 0 && !(t > 0)))
      r.fail(
          n, key,
          fmt::format("expected a displacement of a finite, nonzero shear time, got {} at V = {:g} "
                      "m/s, {:g} s",
                      as_given(x, unit), c.v_shear, t));
    return t;
  }
  // A number of the form `unit` as the messages show it: "2", "0.32 m", "300 d_p".
  static std::string as_given(double x, ShearUnit unit) {
    return fmt::format("{}{}", x, unit == ShearUnit::s ? "" : unit == ShearUnit::m ? " m" : " d_p");
  }
  // ... and with its time in s: "300 d_p (1.94 s)".
  static std::string as_given(double x, ShearUnit unit, double t) {
    return unit == ShearUnit::s ? fmt::format("{}", x)
                                : fmt::format("{} ({:.6g} s)", as_given(x, unit), t);
  }
  static std::string_view unit_text(ShearUnit unit) {
    return unit == ShearUnit::s   ? "simulated (shear) time in s"
           : unit == ShearUnit::m ? "walls' relative displacement in m"
                                  : "walls' relative displacement in d_p";
  }

  // The duration and the stationarity window in s, now that the cell's V and d_p are known.
  void shear_times() {
    Scene& s = s_;
    const Reader sim = this->sim();
    s.duration = seconds(sim, *duration_.node, duration_.key, duration_.unit, duration_.value);
    if (s.stop_when_stationary && stationary_window_.node) {
      const Reader r = sub(*sim.node("stop_when_stationary")->as_table(),
                           "simulation.stop_when_stationary", false);
      s.stop_when_stationary->window = seconds(r, *stationary_window_.node, stationary_window_.key,
                                               stationary_window_.unit, stationary_window_.value);
    }
  }

  // [output]: [output.series], [output.snapshots], [output.fields], [[output.trace]]
  void output() {
    const toml::table* out_t = table_of(top_, "output");
    if (!out_t) return;
    const Reader out = sub(*out_t, "output", false);
    series(out);
    snapshots(out);
    fields(out);
    traces(out);
  }

  void series(const Reader& out) {
    Scene& s = s_;
    if (const toml::table* ser_t = table_of(out, "series")) {
      const Reader r = sub(*ser_t, "output.series", false);
      if (!cell_t_)
        top_.fail(*out.node("series"), "output.series",
                 "needs a [cell]: the series measure the shear cell's surface and walls");
      SeriesSpec ss;
      const ShearInput every = shear_input(r, "output.series", "every");
      if (!every.node) r.missing("every", " (or 'every_m' in m or 'every_dp' in d_p)");
      ss.every = seconds(r, *every.node, every.key, every.unit,
                         r.to_number(*every.node, every.key, kPositive));
      ss.bin_width_dp = r.number("bin_width_dp", ss.bin_width_dp, kPositive);
      ss.strips = static_cast<int>(r.maybe_integer("strips", Range{4, 100000, true, true}).value_or(50));
      // The surface profile's grid: strips x bins of bin_width_dp along x (engine/observers/surface.cpp).
      const double bins = std::max(1.0, std::round(s.cell->size_dp[0] / ss.bin_width_dp));
      if (!(bins * ss.strips <= limits_.max_grid_cells))
        r.fail(r.node("bin_width_dp") ? *r.node("bin_width_dp") : r.table(), "bin_width_dp",
               fmt::format("expected a surface profile of at most {:g} bins (strips x bins along "
                           "x), got {} x {:.3g} = {:.3g}; use a larger bin_width_dp or fewer strips",
                           limits_.max_grid_cells, ss.strips, bins, bins * ss.strips));
      s.series = ss;
    }
  }

  void snapshots(const Reader& out) {
    Scene& s = s_;
    if (const toml::table* snap_t = table_of(out, "snapshots")) {
      const Reader r = sub(*snap_t, "output.snapshots", false);
      const ShearInput in = shear_input(r, "output.snapshots", "times");
      if (!in.node) r.missing("times", cell_t_ ? " (or 'times_m' in m or 'times_dp' in d_p)" : "");
      const toml::array* arr = in.node->as_array();
      if (!arr || arr->empty())
        r.fail(*in.node, in.key,
               fmt::format("expected a non-empty array of times, each a {}, e.g. [0, 1.5]",
                           unit_text(in.unit)));
      SnapshotSpec sp;
      for (std::size_t k = 0; k < arr->size(); ++k) {
        const std::string key = fmt::format("{}[{}]", in.key, k);
        const double x = r.to_number(*arr->get(k), key, kNonNegative);
        const double t = seconds(r, *arr->get(k), key, in.unit, x);
        if (t > s.duration)
          r.fail(*arr->get(k), key,
                 fmt::format("expected a time <= simulation.duration = {} s, got {}", s.duration,
                             as_given(x, in.unit, t)));
        sp.times.push_back(t);
      }
      std::sort(sp.times.begin(), sp.times.end());
      s.snapshots = sp;
    }
  }

  void fields(const Reader& out) {
    Scene& s = s_;
    if (const toml::table* f_t = table_of(out, "fields")) {
      const Reader r = sub(*f_t, "output.fields", false);
      if (!cell_t_ && !(s.periodic[0] && top_.node("domain")))
        top_.fail(*out.node("fields"), "output.fields",
                 "needs a [cell] or a [domain] periodic in x (fields are averaged over x)");
      FieldsSpec fs;
      fs.cell_dp = r.number("cell_dp", fs.cell_dp, kPositive);
      const ShearInput every = shear_input(r, "output.fields", "every");
      if (!every.node)
        r.missing("every", cell_t_ ? " (or 'every_m' in m or 'every_dp' in d_p)" : "");
      fs.every = seconds(r, *every.node, every.key, every.unit,
                         r.to_number(*every.node, every.key, kPositive));
      const ShearInput in = shear_input(r, "output.fields", "window");
      auto window = [&](const toml::node& n, const std::string& key) {
        const toml::array* a = n.as_array();
        if (!a || a->size() != 2)
          r.fail(n, key, fmt::format("expected [t0, t1], a window of {}", unit_text(in.unit)));
        const double x0 = r.to_number(*a->get(0), key + "[0]", kNonNegative);
        const double x1 = r.to_number(*a->get(1), key + "[1]", kNonNegative);
        const double t0 = seconds(r, *a->get(0), key + "[0]", in.unit, x0);
        const double t1 = seconds(r, *a->get(1), key + "[1]", in.unit, x1);
        if (!(t1 > t0) || t1 > s.duration)
          r.fail(n, key,
                 fmt::format(
                     "expected t0 < t1 <= simulation.duration = {} s, got [{}, {}]{}", s.duration,
                     as_given(x0, in.unit), as_given(x1, in.unit),
                     in.unit == ShearUnit::s ? "" : fmt::format(" = [{:.6g}, {:.6g}] s", t0, t1)));
        fs.windows.push_back({t0, t1});
      };
      if (!in.node) {
        r.missing(
            "window",
            cell_t_
                ? " (or 'windows'; in m or d_p: 'window_m', 'window_dp', 'windows_m', 'windows_dp')"
                : " (or 'windows')");
      } else if (!in.key.starts_with("windows")) {
        window(*in.node, std::string(in.key));
      } else {
        const toml::array* a = in.node->as_array();
        if (!a || a->empty())
          r.fail(*in.node, in.key, "expected a non-empty array of [t0, t1] windows");
        for (std::size_t k = 0; k < a->size(); ++k)
          window(*a->get(k), fmt::format("{}[{}]", in.key, k));
      }
      s.fields = fs;
      // The grid (engine/observers/fields.hpp) spans the domain in y and z.
      if (!cell_t_) {
        const Reader dom = this->dom();
        for (int k : {1, 2})
          if (!(s.domain_max[k] > s.domain_min[k]) || !std::isfinite(s.domain_max[k] - s.domain_min[k]))
            dom.fail(*dom.node("max"), "max",
                     fmt::format("expected max > min, a finite extent, along {} for [output.fields] "
                                 "(its grid spans the domain in y and z), got max = {}, min = {}",
                                 "xyz"[k], s.domain_max[k], s.domain_min[k]));
      }
      const SceneFieldGrid grid = scene_field_grid(s);
      const double cells = grid.cells * static_cast<double>(fs.windows.size());
      if (!(cells <= limits_.max_grid_cells))
        r.fail(r.node("cell_dp") ? *r.node("cell_dp") : r.table(), "cell_dp",
               fmt::format("expected at most {:g} grid cells over all windows, got {} window{} of "
                           "{:.3g} cells (of side cell_dp x d_p = {:.3g} m); use a larger cell_dp "
                           "or fewer windows",
                           limits_.max_grid_cells, fs.windows.size(),
                           fs.windows.size() == 1 ? "" : "s", grid.cells, fs.cell_dp * grid.d_mean));
    }
  }

  void traces(const Reader& out) {
    Scene& s = s_;
    for (const toml::table* t : tables_of(out, "trace")) {
      const Reader r = sub(*t, "output.trace", true);
      TraceSpec tr;
      tr.particle = r.require(r.maybe_integer("particle"), "particle");
      if (!particle_at_.contains(tr.particle))
        r.fail(*r.node("particle"), "particle",
               fmt::format("unknown particle id {} (ids: {})", tr.particle, join(particle_ids_)));
      tr.every = r.maybe_integer("every", Range{1, kInf, true, true}).value_or(1);
      s.traces.push_back(tr);
    }
  }

  // Damping from restitution: the reference pair is two equal spheres of radius r_ref.
  void restitution_damping() {
    Scene& s = s_;
    for (std::size_t i = 0; i < s.materials.size(); ++i) {
      DampingSource& src = s.damping_sources[i];
      if (!src.from_restitution) continue;
      Material& m = s.materials[i];
      const MaterialInput& in = inputs_[i];
      const Reader r = sub(*in.table, "material", true);
      double r_ref = 0;
      if (in.restitution_radius) {
        r_ref = *in.restitution_radius;
      } else {
        double sum = 0;
        int count = 0;
        for (const auto& p : s.particles)
          if (p.material == static_cast<int>(i)) sum += p.radius, ++count;
        if (count == 0)
          r.fail(*in.restitution, "restitution_radius",
                 fmt::format("material '{}' has no particles to take the reference radius of the "
                             "restitution from; give restitution_radius",
                             m.name));
        r_ref = sum / count;
      }
      src.reference_radius = r_ref;
      const double mass = 4.0 / 3.0 * std::numbers::pi * m.density * r_ref * r_ref * r_ref;
      try {
        m.damping_an = solve_damping_an(src.restitution, src.restitution_velocity, mass / 2.0,
                                        r_ref / 2.0, m.effective_modulus());
      } catch (const std::exception& e) {
        r.fail(*in.restitution, "restitution",
               fmt::format("cannot solve the damping for restitution {} at {} m/s: {}",
                           src.restitution, src.restitution_velocity, e.what()));
      }
    }
  }

  // A grain must not meet its own periodic image (engine/system.cpp checks the same).
  void periodic_images() {
    const Scene& s = s_;
    if (s.periodic[0] || s.periodic[1] || s.periodic[2]) {
      const double range = interaction_range(s);
      for (int k = 0; k < 3; ++k) {
        const double len = s.domain_max[k] - s.domain_min[k];
        if (!s.periodic[static_cast<std::size_t>(k)] || len > 2.0 * range) continue;
        const std::string what = fmt::format(
            "expected a periodic length along {} of more than twice the interaction range, 2 (2 "
            "R_max + s_c + skin) = {:.6g} m, got {:.6g} m",
            "xyz"[k], 2.0 * range, len);
        if (cell_t_) {
          const Reader r = sub(*cell_t_, "cell", false);
          const toml::node* n = r.node("size_dp");
          r.fail(n ? *n->as_array()->get(static_cast<std::size_t>(k)) : r.table(),
                 fmt::format("size_dp[{}]", k), what);
        }
        const Reader dom = this->dom();
        dom.fail(*dom.node("max"), "max", what);
      }
    }
  }

  void stationarity() {
    const Scene& s = s_;
    const Reader sim = this->sim();
    if (s.stop_when_stationary && (!s.cell || !s.series))
      sim.fail(*sim.node("stop_when_stationary"), "stop_when_stationary",
               "needs a [cell] and [output.series] (it watches A/A0 and the band's volume fraction)");
    if (s.stop_when_stationary) {
      // Its band fraction is measured on a (y, z) grid of one mean diameter
      // (engine/observers/stationarity.cpp).
      const double cells = std::max(1.0, std::floor(s.cell->size_dp[1])) *
                           std::max(1.0, std::floor(s.cell->size_dp[2]));
      if (!(cells <= limits_.max_grid_cells))
        sim.fail(*sim.node("stop_when_stationary"), "stop_when_stationary",
                 fmt::format("watches a (y, z) grid of one mean diameter: expected at most {:g} "
                             "cells, got {:.3g} (cell.size_dp[1] x size_dp[2])",
                             limits_.max_grid_cells, cells));
    }
  }

  // The time steps: each phase's given dt, t_c,min / steps_per_collision, or the default
  // t_c,min / 50 (a cell: of deposition and of shear), checked against the limit t_c,min / 10 and
  // the step count.
  void time_steps() {
    Scene& s = s_;
    const Reader sim = this->sim();
    // prefix: the path of the phase's keys in r ("" or "deposition."); the error names the key
    // given, or the duration's key.
    auto resolve = [&](const Reader& r, const StepInput& in, std::string_view prefix,
                       std::string_view duration_key, double duration,
                       const TimestepBound& b) -> double {
      const toml::node& n = in.node ? *in.node : r.table();
      const std::string key = fmt::format("{}{}", prefix, in.key);
      // Values far outside any physical range (a speed of 1e300 m/s, a modulus of 1e300 Pa) leave
      // no time step that resolves a collision.
      if (!(b.limit > 0) || !std::isfinite(b.limit))
        r.fail(n, key,
               fmt::format("no stable time step: the time-step limit is {:.3g} s (t_c,min/{:g} at "
                           "{:.3g} m/s); a size, density, modulus or speed is out of range",
                           b.limit, kMinStepsPerCollision, b.speed));
      const double dt = in.dt ? *in.dt : b.t_c_min / in.per_collision.value_or(kStepsPerCollision);
      if (!(duration / dt < kMaxSteps))
        r.fail(in.node || !r.node(duration_key) ? n : *r.node(duration_key),
               in.node ? key : std::string(duration_key),
               fmt::format("expected at most {:g} steps, got {} s / {:.6g} s = {:.3g} steps", kMaxSteps,
                           duration, dt, duration / dt));
      if (dt > b.limit)
        r.fail(n, key,
               fmt::format("{} s is above the time-step limit {:.3g} s (t_c,min/{:g} at {:.3g} m/s; "
                           "the default is t_c,min/{:g} = {:.3g} s); use dt <= {:.3g}",
                           dt, b.limit, kMinStepsPerCollision, b.speed, kStepsPerCollision, b.bound,
                           floor_3(b.limit)));
      return dt;
    };
    if (s.cell) {
      // Deposition: impacts at the free-fall speed from the insertion height; shear: the bed has
      // settled and collisions happen at the wall speed.
      const TimestepBound pour = stability_bound(s);
      const TimestepBound shear = stability_bound(s, s.cell->v_shear);
      s.dt = resolve(sim, shear_step_, "", duration_.key, s.duration, shear);
      const toml::table* dep_t = (*cell_t_)["deposition"].as_table();
      if (dep_t)
        s.cell->deposition_dt = resolve(sub(*dep_t, "cell.deposition", false), deposition_step_, "",
                                        "max_duration", s.cell->deposition_max_duration, pour);
      else
        s.cell->deposition_dt = resolve(sub(*cell_t_, "cell", false), deposition_step_,
                                        "deposition.", "deposition.max_duration",
                                        s.cell->deposition_max_duration, pour);
      return;
    }
    s.dt = resolve(sim, shear_step_, "", duration_.key, s.duration, stability_bound(s));
  }

  const toml::table& root_;
  const std::string& file_;
  const SceneLimits& limits_;
  const Reader top_;
  Scene s_;
  const toml::table* sim_t_ = nullptr;
  const toml::table* cell_t_ = nullptr;
  // A phase's time step as the scene gives it: dt in s, or steps_per_collision (dt = t_c,min / N);
  // neither: the default t_c,min / kStepsPerCollision.
  struct StepInput {
    std::optional<double> dt, per_collision;
    const toml::node* node = nullptr;  // where it was given
    std::string_view key;              // which of the two
  };
  static StepInput step_input(const Reader& r) {
    StepInput in;
    in.dt = r.maybe_number("dt", kPositive);
    in.per_collision = r.maybe_number("steps_per_collision", kStepsPerCollisionRange);
    if (in.dt && in.per_collision)
      r.fail(*r.node("steps_per_collision"), "steps_per_collision",
             "give the time step as dt or as steps_per_collision, not both");
    in.key = in.per_collision ? "steps_per_collision" : "dt";
    in.node = r.node(in.key);
    return in;
  }
  StepInput shear_step_;
  ShearInput duration_, stationary_window_;
  std::map<std::string, std::pair<int, const toml::node*>> material_at_;  // name -> (index, name node)
  std::vector<std::string> material_names_;
  std::vector<MaterialInput> inputs_;
  std::map<std::int64_t, const toml::node*> particle_at_;  // id -> id node
  std::vector<std::string> particle_ids_;
  StepInput deposition_step_;
};

Scene build(const toml::table& root, const std::string& file, const SceneLimits& limits) {
  return SceneReader(root, file, limits).build();
}

}  // namespace

Scene parse_scene(const std::string& text, const std::string& name,
                  const std::vector<std::string>& overrides, const SceneLimits& limits) {
  toml::table root = input::parse_toml(text, name);
  for (const auto& o : overrides) apply_override(root, o);
  Scene s = build(root, name, limits);
  std::ostringstream os;
  os << root;
  s.text = os.str();
  return s;
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides,
                 const SceneLimits& limits) {
  return parse_scene(input::read_text_file(path, "scene file"), path, overrides, limits);
}

}  // namespace wetdem
