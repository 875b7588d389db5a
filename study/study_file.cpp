// Study files (study/study_file.hpp): TOML read with toml++, checked against one schema, the base
// scene resolved once, then the sweep enumerated into runs, each a list of scene --set overrides
// and the scene they resolve to. Messages are one line, "file:line:column: key: what was
// expected", by the helpers the scene reader uses too (engine/toml_input.hpp).
#include "study/study_file.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>
#include <string_view>

#include "engine/toml_input.hpp"
#include "study/canonical.hpp"

namespace wetdem {
namespace {

using namespace input;

const Keys kTopKeys{"study", "sweep"};
const std::map<std::string_view, Keys> kTableKeys{
    {"study", {"name", "base", "description", "set", "material", "damping", "bond_convention"}},
    {"study.bond_convention", {"diameter", "gravity"}},
    {"sweep", {"bond", "gamma", "rho_p", "v_shear", "replicas", "point"}},
    {"sweep.point", {"bond", "gamma", "rho_p", "v_shear", "replicas"}},
};

// A table of the study file, checked against its schema ("" is the top level).
Reader table_reader(const toml::table& t, const std::string& name, std::string header,
                    const std::string& file) {
  return Reader(t, name, std::move(header), name.empty() ? kTopKeys : kTableKeys.at(name), file);
}

constexpr Range kReplicas{1, 10000, true, true};
// A campaign larger than this is a typo (a replicas or array far too long), not a plan: each run
// takes minutes to days.
constexpr double kMaxRuns = 100000;

// -0 is 0: a run's "surface_tension=-0" would give the physics of 0 another id.
double no_negative_zero(double x) { return x == 0 ? 0.0 : x; }
std::vector<double> no_negative_zero(std::vector<double> v) {
  for (double& x : v) x = no_negative_zero(x);
  return v;
}
std::optional<double> no_negative_zero(std::optional<double> x) {
  if (x) *x = no_negative_zero(*x);
  return x;
}

// A value given twice in one array of [sweep] would make the same runs twice.
void reject_repeats(const Reader& sw, std::string_view key, const std::vector<double>& values) {
  for (std::size_t k = 1; k < values.size(); ++k)
    for (std::size_t j = 0; j < k; ++j)
      if (values[k] == values[j])
        sw.fail(*sw.node(key)->as_array()->get(k), fmt::format("{}[{}]", key, k),
                fmt::format("expected distinct values, got {:g} again (first as {}[{}]): the "
                            "sweep would make the same runs twice",
                            values[k], key, j));
}

bool is_study_path(std::string_view expr) {
  const std::string head = trim(expr.substr(0, std::min(expr.find('.'), expr.find('='))));
  return head == "study" || head == "sweep";
}

// "study.KEY=VALUE", "study.bond_convention.KEY=VALUE", "sweep.KEY=VALUE": replaces the key of the
// parsed study file; the value is parsed under the expression's name, so that messages about it
// name the expression.
void apply_study_override(toml::table& root, const std::string& expr) {
  const std::string where = override_where(expr);
  auto error = [&](const std::string& what) {
    return InputError(fmt::format("{}: {}", where, what));
  };
  auto split = split_override(expr);
  if (!split) throw error("expected PATH=VALUE");
  const auto& [parts, value] = *split;
  const bool convention = parts.size() == 3 && parts[0] == "study" && parts[1] == "bond_convention";
  // parts[0] may be "sweep " ("sweep .replicas=2" is a study path by its trimmed head).
  if (value.empty() || !(parts.size() == 2 || convention) ||
      (parts[0] != "study" && parts[0] != "sweep") ||
      std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); }))
    throw error("expected study.KEY=VALUE, study.bond_convention.KEY=VALUE or sweep.KEY=VALUE");
  const std::string schema = convention ? "study.bond_convention" : parts[0];
  const std::string& key = parts.back();
  const Keys& keys = kTableKeys.at(schema);
  if (std::find(keys.begin(), keys.end(), key) == keys.end() ||
      (schema == "sweep" && key == "point") || (schema == "study" && key == "bond_convention"))
    throw error(fmt::format("unknown key '{}' in [{}]{}", key, schema, did_you_mean(key, keys)));

  toml::table* target = &child_table(root, parts[0], where);
  if (convention) target = &child_table(*target, parts[1], where);
  set_override_value(*target, key, value, where);
}

bool valid_name(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
}

// A_n for shear speed v: A_n,base (V_base / V)^{1/5} keeps A_n V^{1/5}, and with it the
// restitution, as in the base scene (PHYSICS.md §2).
double scaled_damping(const StudySpec& s, double v) {
  if (s.damping == DampingRule::fixed || v == s.v_base) return s.damping_an_base;
  return s.damping_an_base * std::pow(s.v_base / v, 0.2);
}

}  // namespace

std::string BondConvention::statement() const {
  return fmt::format(
      "Bo = 9 gamma / (4 rho_p d_p^2 g), d_p = {} m ({}), g = {} m/s^2 ({})", d_p,
      diameter == "mean" ? "mean diameter of the base scene's bed" : "given by the study", g,
      gravity == "scene" ? "|gravity| of the base scene" : "given by the study");
}

StudySpec load_study(const std::string& path, const std::vector<std::string>& overrides,
                     const SceneLimits& limits) {
  return parse_study(read_text_file(path, "study file"), path, overrides, limits);
}

StudySpec parse_study(const std::string& text, const std::string& path,
                      const std::vector<std::string>& overrides, const SceneLimits& limits) {
  toml::table root = parse_toml(text, path);
  std::vector<std::string> scene_overrides;
  for (const auto& o : overrides) {
    if (is_study_path(o))
      apply_study_override(root, o);
    else
      scene_overrides.push_back(o);
  }

  StudySpec s;
  s.file = path;
  s.scene_limits = limits;
  const Reader top = table_reader(root, "", "the study", path);

  // [study]
  const toml::table* study_t = table_of(top, "study");
  if (!study_t)
    throw InputError(
        fmt::format("{}: study: missing required table [study]", location(root.source(), path)));
  const Reader st = table_reader(*study_t, "study", "[study]", path);
  if (!st.node("name")) st.missing("name");
  s.name = *st.maybe_string("name");
  if (!valid_name(s.name))
    st.fail(
        *st.node("name"), "name",
        fmt::format("expected a name of letters, digits, '_', '-' and '.', got \"{}\"", s.name));
  if (!st.node("base")) st.missing("base", " (the scene file every run starts from)");
  const std::string base = *st.maybe_string("base");
  if (base.empty() || base.find('\0') != std::string::npos)
    st.fail(*st.node("base"), "base", fmt::format("expected a scene file's path, got {}", show(*st.node("base"))));
  s.base = std::filesystem::path(base).is_absolute()
               ? base
               : (std::filesystem::path(path).parent_path() / base).lexically_normal().string();
  // Every run reads the base again: it must be a file, not a pipe or a device.
  {
    std::error_code ec;
    const auto st_base = std::filesystem::status(s.base, ec);
    if (!std::filesystem::is_regular_file(st_base))
      st.fail(*st.node("base"), "base",
              fmt::format("expected an existing scene file, got {} ({} {})", show(*st.node("base")),
                          s.base,
                          !std::filesystem::exists(st_base)        ? "does not exist"
                          : std::filesystem::is_directory(st_base) ? "is a directory"
                                                                   : "is not a regular file"));
  }
  s.description = st.maybe_string("description").value_or("");
  const toml::array* set_a = nullptr;
  if (const toml::node* n = st.node("set")) {
    set_a = n->as_array();
    if (!set_a)
      st.fail(*n, "set",
              fmt::format("expected an array of \"PATH=VALUE\" strings, got {}", type_name(*n)));
    for (std::size_t k = 0; k < set_a->size(); ++k) {
      const toml::node& e = *set_a->get(k);
      if (!e.is_string() || e.as_string()->get().find('=') == std::string::npos)
        st.fail(e, fmt::format("set[{}]", k),
                fmt::format("expected a scene override \"PATH=VALUE\", e.g. "
                            "\"simulation.duration=2\", got {}",
                            e.is_string() ? show(e) : type_name(e)));
      s.set.push_back(e.as_string()->get());
    }
  }
  s.set.insert(s.set.end(), scene_overrides.begin(), scene_overrides.end());
  if (auto d = st.maybe_string("damping")) {
    if (*d == "scale_with_v")
      s.damping = DampingRule::scale_with_v;
    else if (*d == "fixed")
      s.damping = DampingRule::fixed;
    else
      st.fail(*st.node("damping"), "damping",
              fmt::format("expected \"scale_with_v\" or \"fixed\", got \"{}\"", *d));
  }

  // The base scene, with `set`. Its messages locate themselves (a file position or the --set
  // expression); they are prefixed with the study key that led to them.
  try {
    s.base_scene = load_scene(s.base, s.set, s.scene_limits);
  } catch (const InputError& e) {
    const std::string what = e.what();
    if (set_a)
      for (std::size_t k = 0; k < set_a->size(); ++k)
        if (what.starts_with("--set " + s.set[k] + ":"))
          st.fail(*set_a->get(k), fmt::format("set[{}]", k), what);
    if (what.starts_with("--set ")) throw;  // from a command-line override
    st.fail(*st.node("base"), "base", what);
  }
  const Scene& b = s.base_scene;

  // The swept material.
  if (auto m = st.maybe_string("material")) {
    s.material_index = b.material_index(*m);
    if (s.material_index < 0) {
      std::vector<std::string> names;
      for (const auto& mat : b.materials) names.push_back(mat.name);
      st.fail(*st.node("material"), "material",
              fmt::format("unknown material '{}' in the base scene (known: {})", *m, join(names)));
    }
  } else if (b.cell) {
    s.material_index = b.cell->material;
  } else if (b.materials.size() == 1) {
    s.material_index = 0;
  } else {
    st.missing("material", " (the base scene has no [cell] and several materials)");
  }
  const auto mi = static_cast<std::size_t>(s.material_index);
  const Material& mat = b.materials[mi];
  s.material = mat.name;
  s.rho_base = mat.density;
  s.gamma_base = mat.surface_tension;
  s.damping_an_base = mat.damping_an;
  s.v_base = b.cell ? b.cell->v_shear : 0.0;
  s.seed_base = b.cell ? b.cell->seed : b.seed;

  // [study.bond_convention]
  const toml::table* conv_t = table_of(st, "bond_convention");
  std::optional<Reader> conv;
  if (conv_t) conv.emplace(table_reader(*conv_t, "study.bond_convention", "[study.bond_convention]", path));
  BondConvention& bc = s.bond_convention;
  const toml::node* dn = conv ? conv->node("diameter") : nullptr;
  if (dn && !(dn->is_string() && dn->as_string()->get() == "mean")) {
    if (dn->is_string())
      conv->fail(*dn, "diameter",
                 fmt::format("expected \"mean\" or a diameter in m, got {}", show(*dn)));
    bc.diameter = "given";
    bc.d_p = conv->to_number(*dn, "diameter", kPositive);
  } else if (b.cell) {
    bc.d_p = 0.5 * (b.cell->diameter_min + b.cell->diameter_max);
  } else {
    double sum = 0;
    int count = 0;
    for (const auto& p : b.particles)
      if (p.material == s.material_index) sum += 2.0 * p.radius, ++count;
    if (count == 0)
      throw InputError(fmt::format(
          "{}: study.bond_convention.diameter: the base scene has no particles of material '{}' "
          "to take the mean diameter from; give diameter = a number in m",
          dn ? location(dn->source(), path) : st.where(), s.material));
    bc.d_p = sum / count;
  }
  const toml::node* gn = conv ? conv->node("gravity") : nullptr;
  if (gn && !(gn->is_string() && gn->as_string()->get() == "scene")) {
    if (gn->is_string())
      conv->fail(*gn, "gravity",
                 fmt::format("expected \"scene\" or an acceleration in m/s^2, got {}", show(*gn)));
    bc.gravity = "given";
    bc.g = conv->to_number(*gn, "gravity", kPositive);
  } else {
    bc.g = norm(b.gravity);
    if (!(bc.g > 0))
      throw InputError(fmt::format(
          "{}: study.bond_convention.gravity: the base scene has no gravity, so Bo is undefined; "
          "give gravity = a number in m/s^2",
          gn ? location(gn->source(), path) : st.where()));
  }

  // [sweep]
  const toml::table* sweep_t = table_of(top, "sweep");
  if (!sweep_t)
    throw InputError(
        fmt::format("{}: sweep: missing required table [sweep]", location(root.source(), path)));
  const Reader sw = table_reader(*sweep_t, "sweep", "[sweep]", path);
  s.sweep_at = sw.where();
  if (sw.node("bond") && sw.node("gamma"))
    sw.fail(*sw.node("gamma"), "gamma", "give either bond or gamma, not both");
  s.bond = no_negative_zero(sw.numbers("bond", kNonNegative));
  s.gamma = no_negative_zero(sw.numbers("gamma", kNonNegative));
  const bool product = !s.bond.empty() || !s.gamma.empty();
  for (auto key : {"rho_p", "v_shear"})
    if (sw.node(key) && !product)
      sw.fail(*sw.node(key), key,
              "needs bond or gamma in [sweep] (the sweep is the product bond or gamma x rho_p x "
              "v_shear); give explicit points as [[sweep.point]] tables");
  auto check_v = [&](const Reader& r, std::string_view key) {
    if (r.node(key) && !b.cell)
      r.fail(*r.node(key), key, "needs a [cell] in the base scene (the shear cell's wall speed)");
  };
  check_v(sw, "v_shear");
  s.rho_p = sw.numbers("rho_p", kPositive);
  s.v_shear = sw.numbers("v_shear", kPositive);
  for (auto [key, values] : {std::pair{"bond", &s.bond}, std::pair{"gamma", &s.gamma},
                              std::pair{"rho_p", &s.rho_p}, std::pair{"v_shear", &s.v_shear}})
    reject_repeats(sw, key, *values);
  if (s.rho_p.empty()) s.rho_p = {s.rho_base};
  if (s.v_shear.empty()) s.v_shear = {s.v_base};
  s.replicas = static_cast<int>(sw.maybe_integer("replicas", kReplicas).value_or(1));

  // The damping is rescaled through damping_an, which needs the base to give it (not a
  // restitution target) and no [[pair]] damping of the swept material that would stay fixed.
  auto check_damping = [&](const Reader& r, const toml::node& n, std::string_view key, double v) {
    if (s.damping == DampingRule::fixed || v == s.v_base) return;
    std::string why;
    if (b.damping_sources[mi].from_restitution)
      why = fmt::format("material '{}' gives restitution, not damping_an", s.material);
    else if (!(s.v_base > 0))
      why = "the base cell's v_shear is 0";
    for (const auto& p : b.pairs)
      if (p.damping_an && (p.a == s.material_index || p.b == s.material_index))
        why = fmt::format("a [[pair]] of material '{}' sets damping_an", s.material);
    if (!why.empty())
      r.fail(n, key,
             fmt::format("damping = \"scale_with_v\" cannot rescale A_n to this speed: {}; use "
                         "damping = \"fixed\" or change the base scene",
                         why));
  };
  if (const toml::node* n = sw.node("v_shear")) {
    const toml::array* a = n->as_array();
    for (std::size_t k = 0; k < s.v_shear.size(); ++k)
      check_damping(sw, a ? *a->get(k) : *n, a ? fmt::format("v_shear[{}]", k) : "v_shear",
                    s.v_shear[k]);
  }

  for (const toml::table* t : tables_of(sw, "point")) {
    const Reader r = table_reader(*t, "sweep.point", "[[sweep.point]]", path);
    SweepPoint p;
    p.at = r.where();
    if (r.node("bond") && r.node("gamma"))
      r.fail(*r.node("gamma"), "gamma", "give either bond or gamma, not both");
    p.bond = no_negative_zero(r.maybe_number("bond", kNonNegative));
    p.gamma = no_negative_zero(r.maybe_number("gamma", kNonNegative));
    if (!p.bond && !p.gamma) r.missing("bond", " (or 'gamma')");
    check_v(r, "v_shear");
    p.rho_p = r.maybe_number("rho_p", kPositive).value_or(s.rho_base);
    p.v_shear = r.maybe_number("v_shear", kPositive).value_or(s.v_base);
    if (r.node("v_shear")) check_damping(r, *r.node("v_shear"), "v_shear", p.v_shear);
    p.replicas = static_cast<int>(r.maybe_integer("replicas", kReplicas).value_or(s.replicas));
    s.points.push_back(p);
  }
  if (!product && s.points.empty()) sw.missing("bond", " (or 'gamma', or [[sweep.point]] tables)");
  double runs = product ? static_cast<double>((s.bond.empty() ? s.gamma : s.bond).size()) *
                              static_cast<double>(s.rho_p.size()) *
                              static_cast<double>(s.v_shear.size()) * s.replicas
                        : 0.0;
  for (const SweepPoint& p : s.points) runs += p.replicas;
  if (runs > kMaxRuns)
    throw InputError(fmt::format("{}: sweep: expected at most {:g} runs, got {:g}", s.sweep_at,
                                 kMaxRuns, runs));
  return s;
}

std::vector<RunPlan> enumerate_runs(const StudySpec& s) {
  struct Candidate {
    std::string at, origin;
    bool by_bond;
    double value, rho, v;
    int replica;
  };
  std::vector<Candidate> candidates;
  const bool by_bond = !s.bond.empty();
  for (double x : by_bond ? s.bond : s.gamma)
    for (double rho : s.rho_p)
      for (double v : s.v_shear)
        for (int r = 0; r < s.replicas; ++r)
          candidates.push_back({s.sweep_at, "sweep", by_bond, x, rho, v, r});
  for (std::size_t k = 0; k < s.points.size(); ++k) {
    const SweepPoint& p = s.points[k];
    for (int r = 0; r < p.replicas; ++r)
      candidates.push_back({p.at, fmt::format("sweep.point[{}]", k), p.bond.has_value(),
                            p.bond ? *p.bond : *p.gamma, p.rho_p, p.v_shear, r});
  }

  const BondConvention& bc = s.bond_convention;
  const std::string m = "material." + s.material + ".";
  const bool cell = s.base_scene.cell.has_value();
  const bool set_damping =
      s.damping == DampingRule::scale_with_v &&
      !s.base_scene.damping_sources[static_cast<std::size_t>(s.material_index)].from_restitution;
  std::vector<RunPlan> runs;
  std::map<std::string, std::size_t> seen;  // id -> index in runs
  std::vector<const Candidate*> made_by;    // parallel to runs
  auto describe = [](const RunPlan& p) {
    return fmt::format("Bo = {}, gamma = {} N/m, rho_p = {} kg/m^3, v_shear = {} m/s, replica {}",
                       p.bond, p.gamma, p.rho_p, p.v_shear, p.replica);
  };
  for (const Candidate& c : candidates) {
    RunPlan p;
    p.origin = c.origin;
    p.rho_p = c.rho;
    p.v_shear = c.v;
    p.bond = c.by_bond ? c.value : bc.bond(c.value, c.rho);
    p.gamma = c.by_bond ? bc.gamma(c.value, c.rho) : c.value;
    p.d_p = bc.d_p;
    p.g = bc.g;
    p.replica = c.replica;
    p.seed = s.seed_base + static_cast<std::uint64_t>(c.replica);
    const double a_n = scaled_damping(s, c.v);

    p.overrides = s.set;
    p.overrides.push_back(fmt::format("{}surface_tension={}", m, p.gamma));
    p.overrides.push_back(fmt::format("{}density={}", m, p.rho_p));
    if (cell) p.overrides.push_back(fmt::format("cell.v_shear={}", p.v_shear));
    if (set_damping) p.overrides.push_back(fmt::format("{}damping_an={}", m, a_n));
    if (cell) p.overrides.push_back(fmt::format("cell.seed={}", p.seed));
    p.overrides.push_back(fmt::format("simulation.seed={}", p.seed));
    try {
      p.scene = load_scene(s.base, p.overrides, s.scene_limits);
    } catch (const InputError& e) {
      throw InputError(fmt::format(
          "{}: {}: the run ({}) does not resolve: {}", c.at, c.origin, describe(p), e.what()));
    }
    p.damping_an = p.scene.materials[static_cast<std::size_t>(s.material_index)].damping_an;
    p.canonical = canonical_scene(p.scene);
    p.id = fmt::format("{:016x}", fnv1a64(p.canonical));
    if (auto it = seen.find(p.id); it != seen.end()) {
      const RunPlan& q = runs[it->second];
      if (q.canonical != p.canonical)
        throw std::logic_error(
            fmt::format("run id collision: {} names two different scenes", p.id));
      // The same physics twice is a mistake in the study file (Bo 0 and gamma 0, a point that
      // repeats the product): which one was meant is not for us to guess.
      throw InputError(fmt::format(
          "{}: {}: the run ({}) is the same run {} as {} ({}) at {}: remove one of them", c.at,
          c.origin, describe(p), p.id, q.origin, describe(q), made_by[it->second]->at));
    }

    for (const auto& q : p.scene.particles) p.mobile_particles += q.fixed ? 0 : 1;
    if (cell)
      p.deposition_steps =
          std::ceil(p.scene.cell->deposition_max_duration / p.scene.cell->deposition_dt);
    p.shear_steps = std::ceil(p.scene.duration / p.scene.dt);
    p.estimated_particle_steps =
        static_cast<double>(p.mobile_particles) * (p.deposition_steps + p.shear_steps);
    p.index = static_cast<int>(runs.size());
    seen.emplace(p.id, runs.size());
    made_by.push_back(&c);
    runs.push_back(std::move(p));
  }
  return runs;
}

}  // namespace wetdem
