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
#include <numeric>
#include <string_view>

#include "engine/toml_input.hpp"
#include "study/canonical.hpp"

namespace wetdem {
namespace {

using namespace input;

const Keys kTopKeys{"study", "sweep"};
const std::map<std::string_view, Keys> kTableKeys{
    {"study",
     {"name", "base", "description", "set", "material", "damping", "order", "bond_convention",
      "replicas"}},
    {"study.bond_convention", {"diameter", "gravity"}},
    {"sweep", {"bond", "gamma", "rho_p", "v_shear", "replicas", "scene", "linked", "point"}},
    {"sweep.point", {"bond", "gamma", "rho_p", "v_shear", "replicas", "set"}},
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
  if (std::find(keys.begin(), keys.end(), key) == keys.end())
    throw error(fmt::format("unknown key '{}' in [{}]{}", key, schema, did_you_mean(key, keys)));
  // Tables are written in the study file, not on a command line.
  if ((schema == "sweep" && (key == "point" || key == "scene" || key == "linked")) ||
      (schema == "study" && (key == "bond_convention" || key == "replicas")))
    throw error(
        fmt::format("{}.{} is a table of the study file, not a value: give it there{}", schema, key,
                    key == "bond_convention" ? " (or study.bond_convention.KEY=VALUE)" : ""));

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

bool bare_key(std::string_view k) {
  return !k.empty() && std::all_of(k.begin(), k.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
}

// "file:line:column" of a value or a key, for messages.
std::string at_of(const toml::node& n, const std::string& file) { return location(n.source(), file); }
std::string at_of(const toml::key& k, const std::string& file) { return location(k.source(), file); }

template <class Where>
[[noreturn]] void fail_at(const Where& n, const std::string& file, const std::string& label,
                          const std::string& what) {
  throw InputError(fmt::format("{}: {}: {}", at_of(n, file), label, what));
}

// A scene key as written in the study file ("cell.size_dp", or the path of TOML dotted keys):
// parts trimmed and joined by '.'; empty when a part is empty.
std::string normalised_key(std::string_view key) {
  std::string out;
  for (std::size_t b = 0;;) {
    const auto e = key.find('.', b);
    const std::string part = trim(key.substr(b, e == std::string_view::npos ? e : e - b));
    if (part.empty()) return {};
    out += (out.empty() ? "" : ".") + part;
    if (e == std::string_view::npos) break;
    b = e + 1;
  }
  return out;
}

// The leaves of a table of scene keys: "cell.size_dp" = [...] and cell.size_dp = [...] (a table
// cell with a key size_dp) give the same key. In file order.
struct Leaf {
  std::string key;  // as written, joined with '.'
  const toml::node* value;
  const toml::key* name;
};
void leaves(const toml::table& t, const std::string& prefix, std::vector<Leaf>& out) {
  for (auto&& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const toml::table* sub = v.as_table())
      leaves(*sub, key, out);
    else
      out.push_back({key, &v, &k});
  }
}
bool before(const toml::source_region& a, const toml::source_region& b) {
  return a.begin.line != b.begin.line ? a.begin.line < b.begin.line : a.begin.column < b.begin.column;
}
std::vector<Leaf> leaves_in_file_order(const toml::table& t) {
  std::vector<Leaf> out;
  leaves(t, "", out);
  std::stable_sort(out.begin(), out.end(),
                   [](const Leaf& a, const Leaf& b) { return before(a.name->source(), b.name->source()); });
  return out;
}

// The keys the sweep itself sets, and the inputs of a Bond convention taken from the scene: a
// scene axis or a point's set must not set them ("" when `key` may be swept).
std::string reserved_key(const StudySpec& s, const std::string& key) {
  const std::string m = "material." + s.material + ".";
  if (key == m + "density") return "the swept material's density is rho_p: give it as rho_p";
  if (key == m + "surface_tension")
    return "the swept material's surface tension is gamma: give it as gamma (or bond)";
  if (key == m + "damping_an" && s.damping == DampingRule::scale_with_v)
    return "A_n is derived from V under damping = \"scale_with_v\"; sweep it with damping = \"fixed\"";
  if (key == "cell.v_shear") return "the shear speed is v_shear: give it in [sweep] or [[sweep.linked]]";
  if (key == "cell.seed" || key == "simulation.seed")
    return "the seeds are the base seed + the replica: give replicas";
  if (s.base_scene.cell && s.bond_convention.diameter == "mean" &&
      (key == "cell.diameter_min" || key == "cell.diameter_max"))
    return "d_p of the Bond convention is the base scene's mean diameter; give "
           "study.bond_convention.diameter as a number in m to sweep the diameters";
  if (s.bond_convention.gravity == "scene" && key == "simulation.gravity")
    return "g of the Bond convention is the base scene's gravity; give "
           "study.bond_convention.gravity as a number in m/s^2 to sweep it";
  return {};
}

// The resolved value of `key` in a run's canonical scene ("key = value" lines), with a material
// named in the key looked up by its index; nullopt when the canonical form has no such line.
std::optional<std::string> canonical_value(const std::string& canonical, const Scene& scene,
                                           std::string key) {
  if (key.starts_with("material.")) {
    const auto last = key.rfind('.');
    const std::string name = key.substr(9, last - 9);
    const int index = scene.material_index(name);
    if (index < 0) return std::nullopt;
    key = fmt::format("material.{}{}", index, key.substr(last));
  }
  const std::string head = key + " = ";
  for (std::size_t b = 0; b < canonical.size();) {
    auto e = canonical.find('\n', b);
    if (e == std::string::npos) e = canonical.size();
    if (canonical.compare(b, head.size(), head) == 0) {
      std::string v = canonical.substr(b + head.size(), e - b - head.size());
      if (v.size() >= 2 && v.front() == '"' && v.back() == '"') v = v.substr(1, v.size() - 2);
      return v;
    }
    b = e + 1;
  }
  return std::nullopt;
}

// A point's "PATH=VALUE": the value as TOML text (a bare word that is not TOML is a string, as
// for --set).
std::string override_value_text(const std::string& value) {
  try {
    const toml::table t = toml::parse(std::string_view("v = " + value));
    if (t.size() == 1) return toml_value_text(*t.get("v"));
  } catch (const toml::parse_error&) {
  }
  return toml_quoted(value);
}

// ---- points and their replicas --------------------------------------------------------------

// One point of the sweep before its replicas.
struct Point {
  std::string at, origin;
  bool by_bond;
  double value, rho, v;
  int replicas;  // as the sweep, its linked table or the point gives them
  std::vector<const SceneSetting*> settings;  // in the order they are applied
};

// Every point: the product (outermost the scene axes and linked tables, then bond or gamma, then
// rho_p, then v_shear), then the explicit points in file order.
std::vector<Point> points_of(const StudySpec& s) {
  std::vector<Point> points;
  bool product = !s.bond.empty() || !s.gamma.empty();
  for (const SweepAxis& a : s.axes) product = product || !a.bond.empty() || !a.gamma.empty();
  if (product) {
    // The axes as an odometer, the first one outermost; without axes, one pass.
    std::vector<std::size_t> at(s.axes.size(), 0);
    for (;;) {
      std::optional<double> bond, gamma, rho, v;
      std::optional<int> replicas;
      std::vector<const SceneSetting*> settings;
      for (std::size_t d = 0; d < s.axes.size(); ++d) {
        const SweepAxis& a = s.axes[d];
        const std::size_t k = at[d];
        if (!a.bond.empty()) bond = a.bond[k];
        if (!a.gamma.empty()) gamma = a.gamma[k];
        if (!a.rho_p.empty()) rho = a.rho_p[k];
        if (!a.v_shear.empty()) v = a.v_shear[k];
        if (!a.replicas.empty()) replicas = a.replicas[k];
        for (const SceneSetting& x : a.values[k]) settings.push_back(&x);
      }
      const bool by_bond = bond || !s.bond.empty();
      const std::vector<double> xs = bond      ? std::vector<double>{*bond}
                                     : gamma   ? std::vector<double>{*gamma}
                                     : by_bond ? s.bond
                                               : s.gamma;
      const std::vector<double> rhos = rho ? std::vector<double>{*rho} : s.rho_p;
      const std::vector<double> vs = v ? std::vector<double>{*v} : s.v_shear;
      const int n = replicas.value_or(s.replicas);
      for (double x : xs)
        for (double r : rhos)
          for (double w : vs)
            points.push_back({s.sweep_at, "sweep", by_bond, x, r, w, n, settings});
      std::ptrdiff_t d = static_cast<std::ptrdiff_t>(s.axes.size()) - 1;
      while (d >= 0 &&
             ++at[static_cast<std::size_t>(d)] == s.axes[static_cast<std::size_t>(d)].size)
        at[static_cast<std::size_t>(d--)] = 0;
      if (d < 0) break;
    }
  }
  for (std::size_t k = 0; k < s.points.size(); ++k) {
    const SweepPoint& p = s.points[k];
    std::vector<const SceneSetting*> settings;
    for (const SceneSetting& x : p.set) settings.push_back(&x);
    points.push_back({p.at, fmt::format("sweep.point[{}]", k), p.bond.has_value(),
                      p.bond ? *p.bond : *p.gamma, p.rho_p, p.v_shear, p.replicas, settings});
  }
  return points;
}

bool same_number(double a, double b) {
  return a == b || std::abs(a - b) <= kMatchTolerance * std::max(std::abs(a), std::abs(b));
}
// Two TOML values alike: numbers (integer or float) within kMatchTolerance, arrays and tables
// element by element, anything else equal.
bool same_value(const toml::node& a, const toml::node& b) {
  auto number = [](const toml::node& n) {
    return n.is_integer() ? static_cast<double>(n.as_integer()->get())
                          : n.as_floating_point()->get();
  };
  if (a.is_number() && b.is_number()) return same_number(number(a), number(b));
  if (a.is_string() && b.is_string()) return a.as_string()->get() == b.as_string()->get();
  if (a.is_boolean() && b.is_boolean()) return a.as_boolean()->get() == b.as_boolean()->get();
  if (a.is_array() && b.is_array()) {
    const toml::array &x = *a.as_array(), &y = *b.as_array();
    if (x.size() != y.size()) return false;
    for (std::size_t k = 0; k < x.size(); ++k)
      if (!same_value(*x.get(k), *y.get(k))) return false;
    return true;
  }
  if (a.is_table() && b.is_table()) {
    const toml::table &x = *a.as_table(), &y = *b.as_table();
    if (x.size() != y.size()) return false;
    for (auto&& [k, v] : x)
      if (!y.get(k.str()) || !same_value(v, *y.get(k.str()))) return false;
    return true;
  }
  return false;
}
// A value's TOML text as a value ("v"); text that is not TOML is a string.
toml::table parsed_value(const std::string& text) {
  try {
    toml::table t = toml::parse(std::string_view("v = " + text));
    if (t.size() == 1 && t.get("v")) return t;
  } catch (const toml::parse_error&) {
  }
  toml::table t;
  t.insert("v", text);
  return t;
}

// A point's bond, gamma (as enumerate_runs resolves them), rho_p or v_shear.
double quantity_of(const StudySpec& s, const std::string& key, const Point& p) {
  const BondConvention& bc = s.bond_convention;
  return key == "bond"    ? (p.by_bond ? p.value : bc.bond(p.value, p.rho))
         : key == "gamma" ? (p.by_bond ? bc.gamma(p.value, p.rho) : p.value)
         : key == "rho_p" ? p.rho
                          : p.v;
}

// The value of a scene key in a point, as TOML text: its setting's, else the base scene's.
std::optional<std::string> scene_value_of(const ReplicaMatch& m, const Point& p) {
  for (const SceneSetting* x : p.settings)
    if (x->key == m.key) return x->value;
  return m.unset;
}

// Whether value k of a match matches the point.
bool value_matches(const StudySpec& s, const ReplicaMatch& m, std::size_t k, const Point& p) {
  if (m.values.empty()) return same_number(quantity_of(s, m.key, p), m.numbers[k]);
  const std::optional<std::string> v = scene_value_of(m, p);
  return v && same_value(*parsed_value(*v).get("v"), *parsed_value(m.values[k]).get("v"));
}
bool rule_matches(const StudySpec& s, const ReplicaRule& rule, const Point& p) {
  return std::all_of(rule.matches.begin(), rule.matches.end(), [&](const ReplicaMatch& m) {
    const std::size_t n = m.values.empty() ? m.numbers.size() : m.values.size();
    for (std::size_t k = 0; k < n; ++k)
      if (value_matches(s, m, k, p)) return true;
    return false;
  });
}
// A point's replicas: its own, raised to the count of every rule it matches.
int replicas_of(const StudySpec& s, const Point& p) {
  int n = p.replicas;
  for (const ReplicaRule& rule : s.replica_rules)
    if (rule_matches(s, rule, p)) n = std::max(n, rule.count);
  return n;
}

// The runs without the [[study.replicas]] rules, from the sizes of the sweep.
double product_run_count(const StudySpec& s) {
  bool product = !s.bond.empty() || !s.gamma.empty();
  bool linked_replicas = false;
  for (const SweepAxis& a : s.axes) {
    product = product || !a.bond.empty() || !a.gamma.empty();
    linked_replicas = linked_replicas || !a.replicas.empty();
  }
  double runs = 0;
  if (product) {
    runs = linked_replicas ? 1.0 : static_cast<double>(s.replicas);
    for (const auto* v : {s.bond.empty() ? &s.gamma : &s.bond, &s.rho_p, &s.v_shear})
      if (!v->empty()) runs *= static_cast<double>(v->size());
    for (const SweepAxis& a : s.axes)
      runs *= a.replicas.empty() ? static_cast<double>(a.size)
                                 : std::accumulate(a.replicas.begin(), a.replicas.end(), 0.0);
  }
  for (const SweepPoint& p : s.points) runs += p.replicas;
  return runs;
}

// [[study.replicas]]: read after the sweep, whose axes and points its keys must name; each rule
// and each of its values must match a point.
std::vector<ReplicaRule> replica_rules(const StudySpec& s, const Reader& st,
                                       const std::string& path) {
  std::vector<ReplicaRule> rules;
  const std::vector<const toml::table*> tables = tables_of(st, "replicas");
  if (tables.empty()) return rules;
  Keys known{"count", "bond", "gamma", "rho_p", "v_shear"};
  for (const std::string& k : s.scene_keys) known.push_back(k);
  const std::vector<Point> points = points_of(s);
  for (std::size_t q = 0; q < tables.size(); ++q) {
    const toml::table& t = *tables[q];
    ReplicaRule rule;
    rule.label = fmt::format("study.replicas[{}]", q);
    Keys own;
    for (auto&& [k, v] : t) own.push_back(k.str());
    const Reader r(t, rule.label, "[[study.replicas]]", own, path);
    rule.at = r.where();
    for (const Leaf& leaf : leaves_in_file_order(t)) {
      const std::string label = rule.label + "." + leaf.key;
      const std::string key = normalised_key(leaf.key);
      if (key == "count") {
        const auto i = leaf.value->as_integer();
        if (!i || !kReplicas.contains(static_cast<double>(i->get())))
          fail_at(
              *leaf.value, path, label,
              fmt::format("expected an integer{} (the replicas of the points it matches), got {}",
                          kReplicas.text(), i ? show(*leaf.value) : type_name(*leaf.value)));
        rule.count = static_cast<int>(i->get());
        continue;
      }
      for (const ReplicaMatch& other : rule.matches)
        if (other.key == key)
          fail_at(*leaf.name, path, label, fmt::format("{} is matched twice in this rule", key));
      if (std::find(known.begin(), known.end(), key) == known.end())
        fail_at(
            *leaf.name, path, label,
            fmt::format("'{}' is not a sweep axis: expected count and any of bond, gamma, rho_p, "
                        "v_shear{}{}{}",
                        leaf.key, s.scene_keys.empty() ? "" : " and the swept scene keys (",
                        s.scene_keys.empty() ? std::string() : join(s.scene_keys),
                        s.scene_keys.empty() ? "" : ")") +
                did_you_mean(key, known));
      ReplicaMatch m;
      m.key = key;
      const bool quantity = key == "bond" || key == "gamma" || key == "rho_p" || key == "v_shear";
      // As the scene columns have it: the resolved value, else the study.set override's.
      if (!quantity) {
        std::optional<std::string> v =
            canonical_value(canonical_scene(s.base_scene), s.base_scene, key);
        for (auto o = s.set.rbegin(); !v && o != s.set.rend(); ++o) {
          const auto eq = o->find('=');
          if (eq != std::string::npos &&
              normalised_key(trim(std::string_view(*o).substr(0, eq))) == key)
            v = trim(std::string_view(*o).substr(eq + 1));
        }
        if (v) m.unset = override_value_text(*v);
      }
      // The alternatives: an array of them, unless the key's own values are arrays (then an array
      // of arrays is).
      bool array_valued = false;
      if (!quantity)
        for (const Point& p : points)
          if (const auto v = scene_value_of(m, p))
            array_valued = array_valued || parsed_value(*v).get("v")->is_array();
      const toml::array* a = leaf.value->as_array();
      const bool list =
          a && (!array_valued ||
                (!a->empty() && std::all_of(a->begin(), a->end(),
                                            [](const toml::node& e) { return e.is_array(); })));
      if (list && a->empty())
        fail_at(*leaf.value, path, label,
                "expected a value or a non-empty array of values to match");
      const std::size_t n = list ? a->size() : 1;
      for (std::size_t k = 0; k < n; ++k) {
        const toml::node& e = list ? *a->get(k) : *leaf.value;
        const std::string at = at_of(e, path),
                          value_label = list ? fmt::format("{}[{}]", label, k) : label;
        if (quantity) {
          const Range range = key == "bond" || key == "gamma" ? kNonNegative : kPositive;
          m.numbers.push_back(no_negative_zero(
              r.to_number(e, list ? fmt::format("{}[{}]", leaf.key, k) : leaf.key, range)));
        } else {
          m.values.push_back(toml_value_text(e));
        }
        m.at.push_back(at);
        m.labels.push_back(value_label);
      }
      rule.matches.push_back(std::move(m));
    }
    if (!t.get("count")) r.missing("count", " (the replicas of the points it matches)");
    if (rule.matches.empty())
      throw InputError(
          fmt::format("{}: {}: expected the points to match, e.g. gamma = [0, 0.16] (the whole "
                      "sweep's replicas are sweep.replicas)",
                      rule.at, rule.label));
    // Every value names a point, and the rule as a whole matches one.
    for (const ReplicaMatch& m : rule.matches)
      for (std::size_t k = 0; k < m.at.size(); ++k) {
        const bool some = std::any_of(points.begin(), points.end(),
                                      [&](const Point& p) { return value_matches(s, m, k, p); });
        if (!some) {
          std::vector<std::string> seen;  // the axis's values, for the message
          for (const Point& p : points) {
            std::string v;
            if (m.values.empty()) {
              v = fmt::format("{:.6g}", quantity_of(s, m.key, p));
            } else {
              v = scene_value_of(m, p).value_or("");
            }
            if (!v.empty() && std::find(seen.begin(), seen.end(), v) == seen.end())
              seen.push_back(v);
          }
          throw InputError(fmt::format(
              "{}: {}: {} matches no point of the sweep (its {}: {})", m.at[k], m.labels[k],
              m.values.empty() ? fmt::format("{}", m.numbers[k]) : m.values[k], m.key,
              seen.empty() ? std::string("none") : join(seen)));
        }
      }
    if (std::none_of(points.begin(), points.end(),
                     [&](const Point& p) { return rule_matches(s, rule, p); }))
      throw InputError(fmt::format(
          "{}: {}: matches no point of the sweep: no point has all of its values together", rule.at,
          rule.label));
    rules.push_back(std::move(rule));
  }
  return rules;
}

}  // namespace

std::string toml_value_text(const toml::node& n) {
  if (auto i = n.as_integer()) return fmt::format("{}", i->get());
  if (auto f = n.as_floating_point()) {
    const double x = f->get();
    if (std::isnan(x)) return "nan";
    if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
    // Shortest round trip; an integral value stays a float in TOML ("10.0"), as it was written.
    std::string t = fmt::format("{}", x);
    if (t.find_first_of(".eE") == std::string::npos) t += ".0";
    return t;
  }
  if (auto b = n.as_boolean()) return b->get() ? "true" : "false";
  if (auto str = n.as_string()) return toml_quoted(str->get());
  if (auto a = n.as_array()) {
    std::string out = "[";
    for (std::size_t k = 0; k < a->size(); ++k) out += (k ? ", " : "") + toml_value_text(*a->get(k));
    return out + "]";
  }
  if (auto t = n.as_table()) {
    std::string out;
    for (auto&& [k, v] : *t)
      out += fmt::format("{}{} = {}", out.empty() ? "" : ", ",
                         bare_key(k.str()) ? std::string(k.str()) : toml_quoted(k.str()), toml_value_text(v));
    return out.empty() ? "{}" : "{ " + out + " }";
  }
  return show(n);  // a date or time: no scene key takes one, the scene reader says so
}

std::string toml_value_display(const toml::node& n) {
  if (auto str = n.as_string()) return str->get();
  return toml_value_text(n);
}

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
  s.study_at = st.where();
  if (auto o = st.maybe_string("order")) {
    if (*o == "longest_first")
      s.order = RunOrder::longest_first;
    else if (*o == "plan")
      s.order = RunOrder::plan;
    else
      st.fail(*st.node("order"), "order",
              fmt::format("expected \"longest_first\" or \"plan\", got \"{}\"", *o));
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
  s.rho_p = sw.numbers("rho_p", kPositive);
  s.v_shear = sw.numbers("v_shear", kPositive);
  for (auto [key, values] : {std::pair{"bond", &s.bond}, std::pair{"gamma", &s.gamma},
                              std::pair{"rho_p", &s.rho_p}, std::pair{"v_shear", &s.v_shear}})
    reject_repeats(sw, key, *values);
  s.replicas = static_cast<int>(sw.maybe_integer("replicas", kReplicas).value_or(1));

  // Scene axes ([sweep.scene]: one axis per key) and linked tables ([[sweep.linked]]).
  struct Swept {
    std::string by;  // the axis that sweeps it, for messages
    std::string at;
  };
  std::map<std::string, Swept> swept;  // scene key or sweep quantity -> where it is swept
  for (auto key : {"bond", "gamma", "rho_p", "v_shear", "replicas"})
    if (sw.node(key)) swept[key] = {"[sweep]", at_of(*sw.node(key), path)};
  const Keys quantities{"bond", "gamma", "rho_p", "v_shear", "replicas"};
  auto scene_key = [&](const Leaf& leaf, const std::string& label, bool linked) {
    const std::string key = normalised_key(leaf.key);
    if (key.find('.') == std::string::npos)
      fail_at(*leaf.name, path, label,
              fmt::format("expected {}a scene key TABLE.KEY (as for --set, e.g. \"cell.size_dp\"), "
                          "got '{}'{}",
                          linked ? "bond, gamma, rho_p, v_shear, replicas or " : "", leaf.key,
                          linked ? did_you_mean(leaf.key, quantities) : ""));
    if (const std::string why = reserved_key(s, key); !why.empty())
      fail_at(*leaf.name, path, label, fmt::format("{} cannot be swept here: {}", key, why));
    return key;
  };
  auto claim = [&](const std::string& key, const toml::key& name, const std::string& label,
                   const std::string& by) {
    if (auto it = swept.find(key); it != swept.end())
      fail_at(name, path, label,
              fmt::format("{} is swept twice: also by {} at {}", key, it->second.by, it->second.at));
    swept[key] = {by, at_of(name, path)};
  };
  // The values of one member: a non-empty array.
  auto member_values = [&](const Leaf& leaf, const std::string& label) -> const toml::array& {
    const toml::array* a = leaf.value->as_array();
    if (!a || a->empty())
      fail_at(*leaf.value, path, label,
              fmt::format("expected a non-empty array of values, one for each run of the axis, got {}",
                          a ? "an empty array" : type_name(*leaf.value)));
    return *a;
  };
  auto settings_of = [&](const std::string& key, const toml::array& a, const std::string& label) {
    std::vector<SceneSetting> out;
    for (std::size_t k = 0; k < a.size(); ++k)
      out.push_back({key, toml_value_text(*a.get(k)), at_of(*a.get(k), path), fmt::format("{}[{}]", label, k)});
    return out;
  };
  struct Placed {
    toml::source_region where;
    SweepAxis axis;
  };
  std::vector<Placed> axes;
  if (const toml::table* scene_t = table_of(sw, "scene")) {
    for (const Leaf& leaf : leaves_in_file_order(*scene_t)) {
      const std::string label = "sweep.scene." + leaf.key;
      const std::string key = scene_key(leaf, label, false);
      claim(key, *leaf.name, label, "[sweep.scene]");
      const toml::array& a = member_values(leaf, label);
      SweepAxis axis;
      axis.name = label;
      axis.at = at_of(*leaf.name, path);
      axis.size = a.size();
      const std::vector<SceneSetting> values = settings_of(key, a, label);
      for (std::size_t k = 0; k < values.size(); ++k) {
        for (std::size_t j = 0; j < k; ++j)
          if (values[k].value == values[j].value)
            fail_at(*a.get(k), path, values[k].label,
                    fmt::format("expected distinct values, got {} again (first as [{}]): the sweep "
                                "would make the same runs twice",
                                values[k].value, j));
        axis.values.push_back({values[k]});
      }
      axes.push_back({leaf.name->source(), std::move(axis)});
    }
  }
  const std::vector<const toml::table*> linked_t = tables_of(sw, "linked");
  for (std::size_t g = 0; g < linked_t.size(); ++g) {
    const toml::table& t = *linked_t[g];
    const std::string name = fmt::format("sweep.linked[{}]", g);
    Keys own;
    for (auto&& [k, v] : t) own.push_back(k.str());
    const Reader r(t, name, "[[sweep.linked]]", own, path);
    SweepAxis axis;
    axis.name = name;
    axis.at = r.where();
    std::string first;  // the member that set the axis's length
    const std::vector<Leaf> members = leaves_in_file_order(t);
    if (members.empty())
      throw InputError(fmt::format("{}: {}: expected the keys that vary together, e.g. "
                                   "\"cell.size_dp\" = [...] and \"cell.fill_height_dp\" = [...]",
                                   r.where(), name));
    for (const Leaf& leaf : members) {
      const std::string label = name + "." + leaf.key;
      const toml::array& a = member_values(leaf, label);
      if (axis.size == 0) {
        axis.size = a.size();
        first = leaf.key;
      } else if (a.size() != axis.size) {
        fail_at(*leaf.value, path, label,
                fmt::format("expected {} values, as many as {} has (the keys of a [[sweep.linked]] "
                            "table vary together), got {}",
                            axis.size, first, a.size()));
      }
      const std::string& k = leaf.key;
      if (k == "bond" || k == "gamma" || k == "rho_p" || k == "v_shear" || k == "replicas") {
        if (k == "replicas") {
          for (std::size_t j = 0; j < a.size(); ++j) {
            const toml::node& e = *a.get(j);
            const auto i = e.as_integer();
            if (!i || !kReplicas.contains(static_cast<double>(i->get())))
              fail_at(e, path, fmt::format("{}[{}]", label, j),
                      fmt::format("expected an integer{}, got {}", kReplicas.text(),
                                  i ? show(e) : type_name(e)));
            axis.replicas.push_back(static_cast<int>(i->get()));
          }
        } else {
          const Range range = k == "bond" || k == "gamma" ? kNonNegative : kPositive;
          std::vector<double> values;
          for (std::size_t j = 0; j < a.size(); ++j)
            values.push_back(no_negative_zero(r.to_number(*a.get(j), fmt::format("{}[{}]", k, j), range)));
          (k == "bond" ? axis.bond : k == "gamma" ? axis.gamma : k == "rho_p" ? axis.rho_p : axis.v_shear) =
              values;
        }
        if ((k == "bond" && swept.count("gamma")) || (k == "gamma" && swept.count("bond")))
          fail_at(*leaf.name, path, label,
                  fmt::format("give either bond or gamma, not both ({} by {} at {})",
                              k == "bond" ? "gamma" : "bond",
                              swept[k == "bond" ? "gamma" : "bond"].by, swept[k == "bond" ? "gamma" : "bond"].at));
        claim(k, *leaf.name, label, name);
        continue;
      }
      const std::string key = scene_key(leaf, label, true);
      claim(key, *leaf.name, label, name);
      const std::vector<SceneSetting> values = settings_of(key, a, label);
      if (axis.values.empty()) axis.values.resize(a.size());
      for (std::size_t j = 0; j < values.size(); ++j) axis.values[j].push_back(values[j]);
    }
    if (axis.values.empty()) axis.values.resize(axis.size);
    axes.push_back({t.source(), std::move(axis)});
  }
  std::stable_sort(axes.begin(), axes.end(),
                   [](const Placed& a, const Placed& b) { return before(a.where, b.where); });
  for (Placed& a : axes) s.axes.push_back(std::move(a.axis));
  for (const SweepAxis& a : s.axes)
    for (const auto& value : a.values)
      for (const SceneSetting& x : value)
        if (std::find(s.scene_keys.begin(), s.scene_keys.end(), x.key) == s.scene_keys.end())
          s.scene_keys.push_back(x.key);

  const bool product = swept.count("bond") || swept.count("gamma");
  for (auto key : {"rho_p", "v_shear", "replicas"}) {
    if (!swept.count(key) || product || (std::string_view(key) == "replicas" && sw.node(key))) continue;
    throw InputError(fmt::format(
        "{}: {}: needs bond or gamma in [sweep] (the sweep is the product bond or gamma x rho_p x "
        "v_shear); give explicit points as [[sweep.point]] tables",
        swept[key].at, swept[key].by == "[sweep]" ? "sweep." + std::string(key) : swept[key].by + "." + key));
  }
  if (!s.axes.empty() && !product)
    throw InputError(fmt::format("{}: {}: a scene axis needs bond or gamma in [sweep] or in "
                                 "[[sweep.linked]] (the sweep is their product)",
                                 s.axes.front().at, s.axes.front().name));
  auto check_v = [&](const Reader& r, std::string_view key) {
    if (r.node(key) && !b.cell)
      r.fail(*r.node(key), key, "needs a [cell] in the base scene (the shear cell's wall speed)");
  };
  check_v(sw, "v_shear");
  for (std::size_t g = 0; g < linked_t.size(); ++g)
    if (!b.cell && linked_t[g]->get("v_shear"))
      fail_at(*linked_t[g]->get("v_shear"), path, fmt::format("sweep.linked[{}].v_shear", g),
              "needs a [cell] in the base scene (the shear cell's wall speed)");
  const bool linked_rho = swept.count("rho_p") && swept["rho_p"].by != "[sweep]";
  const bool linked_v = swept.count("v_shear") && swept["v_shear"].by != "[sweep]";
  if (s.rho_p.empty() && !linked_rho) s.rho_p = {s.rho_base};
  if (s.v_shear.empty() && !linked_v) s.v_shear = {s.v_base};

  // The damping is rescaled through damping_an, which needs the base to give it (not a
  // restitution target) and no [[pair]] damping of the swept material that would stay fixed.
  auto check_damping = [&](const toml::node& n, const std::string& key, double v) {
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
      fail_at(n, path, key,
              fmt::format("damping = \"scale_with_v\" cannot rescale A_n to this speed: {}; use "
                          "damping = \"fixed\" or change the base scene",
                          why));
  };
  if (const toml::node* n = sw.node("v_shear")) {
    const toml::array* a = n->as_array();
    for (std::size_t k = 0; k < s.v_shear.size(); ++k)
      check_damping(a ? *a->get(k) : *n, a ? fmt::format("sweep.v_shear[{}]", k) : "sweep.v_shear",
                    s.v_shear[k]);
  }
  for (std::size_t g = 0; g < linked_t.size(); ++g)
    if (const toml::node* n = linked_t[g]->get("v_shear"))
      for (std::size_t k = 0; k < n->as_array()->size(); ++k) {
        const toml::node& e = *n->as_array()->get(k);
        check_damping(e, fmt::format("sweep.linked[{}].v_shear[{}]", g, k), e.value<double>().value_or(0));
      }

  const std::vector<const toml::table*> point_t = tables_of(sw, "point");
  for (std::size_t q = 0; q < point_t.size(); ++q) {
    const Reader r = table_reader(*point_t[q], "sweep.point", "[[sweep.point]]", path);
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
    if (r.node("v_shear")) check_damping(*r.node("v_shear"), "sweep.point.v_shear", p.v_shear);
    p.replicas = static_cast<int>(r.maybe_integer("replicas", kReplicas).value_or(s.replicas));
    if (const toml::node* n = r.node("set")) {
      const toml::array* a = n->as_array();
      if (!a)
        r.fail(*n, "set", fmt::format("expected an array of \"PATH=VALUE\" strings, got {}", type_name(*n)));
      for (std::size_t k = 0; k < a->size(); ++k) {
        const toml::node& e = *a->get(k);
        const std::string label = fmt::format("sweep.point[{}].set[{}]", q, k);
        const auto split = e.is_string() ? split_override(e.as_string()->get()) : std::nullopt;
        const std::string key =
            split ? normalised_key(trim(e.as_string()->get().substr(0, e.as_string()->get().find('=')))) : "";
        if (!split || key.find('.') == std::string::npos || split->value.empty())
          fail_at(e, path, label,
                  fmt::format("expected a scene override \"PATH=VALUE\", e.g. \"cell.size_dp=[10, 41, 25]\", "
                              "got {}",
                              e.is_string() ? show(e) : type_name(e)));
        if (const std::string why = reserved_key(s, key); !why.empty())
          fail_at(e, path, label, fmt::format("{} cannot be set here: {}", key, why));
        for (const SceneSetting& other : p.set)
          if (other.key == key)
            fail_at(e, path, label, fmt::format("{} is set twice in this point (also at {})", key, other.at));
        p.set.push_back({key, override_value_text(split->value), at_of(e, path), label});
        if (std::find(s.scene_keys.begin(), s.scene_keys.end(), key) == s.scene_keys.end())
          s.scene_keys.push_back(key);
      }
    }
    s.points.push_back(p);
  }
  if (!product && s.points.empty()) sw.missing("bond", " (or 'gamma', or [[sweep.point]] tables)");
  // Without the rules, the sweep's size bounds the runs from below; the points are only listed
  // (for the rules) once that is within the limit.
  auto check_runs = [&](double runs) {
    if (runs > kMaxRuns)
      throw InputError(fmt::format("{}: sweep: expected at most {:g} runs, got {:g}", s.sweep_at,
                                   kMaxRuns, runs));
  };
  check_runs(product_run_count(s));
  s.replica_rules = replica_rules(s, st, path);
  check_runs(run_count(s));
  return s;
}

double run_count(const StudySpec& s) {
  const double runs = product_run_count(s);
  if (s.replica_rules.empty() || runs > kMaxRuns) return runs;
  double n = 0;
  for (const Point& p : points_of(s)) n += replicas_of(s, p);
  return n;
}

std::vector<RunPlan> enumerate_runs(const StudySpec& s) {
  struct Candidate {
    std::string at, origin;
    bool by_bond;
    double value, rho, v;
    int replica;
    std::vector<const SceneSetting*> settings;  // in the order they are applied
  };
  std::vector<Candidate> candidates;
  for (const Point& p : points_of(s))
    for (int q = 0, n = replicas_of(s, p); q < n; ++q)
      candidates.push_back({p.at, p.origin, p.by_bond, p.value, p.rho, p.v, q, p.settings});

  const BondConvention& bc = s.bond_convention;
  const std::string m = "material." + s.material + ".";
  const bool cell = s.base_scene.cell.has_value();
  const bool set_damping =
      s.damping == DampingRule::scale_with_v &&
      !s.base_scene.damping_sources[static_cast<std::size_t>(s.material_index)].from_restitution;
  std::vector<RunPlan> runs;
  std::map<std::string, std::size_t> seen;  // id -> index in runs
  std::vector<const Candidate*> made_by;    // parallel to runs
  auto describe = [](const RunPlan& p, const std::vector<const SceneSetting*>& settings) {
    std::string d = fmt::format("Bo = {}, gamma = {} N/m, rho_p = {} kg/m^3, v_shear = {} m/s, replica {}",
                                p.bond, p.gamma, p.rho_p, p.v_shear, p.replica);
    for (const SceneSetting* x : settings) d += fmt::format(", {} = {}", x->key, x->value);
    return d;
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
    for (const SceneSetting* x : c.settings) p.overrides.push_back(x->override_expr());
    p.overrides.push_back(fmt::format("{}surface_tension={}", m, p.gamma));
    p.overrides.push_back(fmt::format("{}density={}", m, p.rho_p));
    if (cell) p.overrides.push_back(fmt::format("cell.v_shear={}", p.v_shear));
    if (set_damping) p.overrides.push_back(fmt::format("{}damping_an={}", m, a_n));
    if (cell) p.overrides.push_back(fmt::format("cell.seed={}", p.seed));
    p.overrides.push_back(fmt::format("simulation.seed={}", p.seed));
    try {
      p.scene = load_scene(s.base, p.overrides, s.scene_limits);
    } catch (const InputError& e) {
      const std::string what = e.what();
      // The scene reader locates a value that came from an override by its expression: that is
      // the scene setting's place in the study file. The run is named when its settings meet.
      const std::string run = c.settings.size() > 1 ? fmt::format(" (in the run {})", describe(p, c.settings)) : "";
      for (auto it = c.settings.rbegin(); it != c.settings.rend(); ++it)
        if (what.starts_with(override_where((*it)->override_expr()) + ":"))
          throw InputError(fmt::format("{}: {}: {}{}", (*it)->at, (*it)->label, what, run));
      if (!c.settings.empty())
        throw InputError(fmt::format("{}: {}: the run ({}) does not resolve: {}", c.settings.front()->at,
                                     c.settings.front()->label, describe(p, c.settings), what));
      throw InputError(fmt::format("{}: {}: the run ({}) does not resolve: {}", c.at, c.origin,
                                   describe(p, c.settings), what));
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
      // repeats the product, a scene value written twice as 8 and 8.0): which one was meant is not
      // for us to guess. A run of the product is located at its first scene setting that differs
      // from the earlier run's (the value that repeats another), a point at its table.
      const Candidate& first = *made_by[it->second];
      std::string at = c.at, label = c.origin;
      if (c.origin == "sweep")
        for (const SceneSetting* x : c.settings) {
          const bool same = std::any_of(first.settings.begin(), first.settings.end(), [&](const SceneSetting* y) {
            return y->key == x->key && y->value == x->value;
          });
          if (!same) {
            at = x->at, label = x->label;
            break;
          }
        }
      throw InputError(fmt::format(
          "{}: {}: the run ({}) is the same run {} as {} ({}) at {}: remove one of them", at, label,
          describe(p, c.settings), p.id, q.origin, describe(q, first.settings), first.at));
    }

    // The scene columns: the resolved value where the canonical form has the key, else the
    // override that set it.
    for (const std::string& key : s.scene_keys) {
      std::optional<std::string> v = canonical_value(p.canonical, p.scene, key);
      for (auto o = p.overrides.rbegin(); !v && o != p.overrides.rend(); ++o) {
        const auto eq = o->find('=');
        if (eq != std::string::npos && normalised_key(trim(std::string_view(*o).substr(0, eq))) == key) {
          const std::string text = override_value_text(trim(std::string_view(*o).substr(eq + 1)));
          const toml::table t = toml::parse(std::string_view("v = " + text));
          v = toml_value_display(*t.get("v"));
        }
      }
      p.scene_values.emplace_back(key, v.value_or("-"));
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

std::vector<std::string> check_recorded_outputs(const StudySpec& s, const std::vector<RunPlan>& runs) {
  std::size_t cells = 0, no_series = 0, no_fields = 0;
  const RunPlan* nothing = nullptr;
  std::size_t n_nothing = 0;
  for (const RunPlan& p : runs) {
    if (!p.scene.cell) continue;
    ++cells;
    no_series += p.scene.series ? 0 : 1;
    no_fields += p.scene.fields ? 0 : 1;
    if (!p.scene.series && !p.scene.fields) {
      if (!nothing) nothing = &p;
      ++n_nothing;
    }
  }
  if (nothing)
    throw InputError(fmt::format(
        "{}: study: {} the analysis uses: {}no [output.series] (A/A0, the surface) and no "
        "[output.fields] (band phi, Bo_loc, the Bo_c fit); add them to the base scene {} or to "
        "study.set (configs/README.md)",
        s.study_at,
        n_nothing == cells ? fmt::format("the runs record nothing") : fmt::format("{} of {} runs record nothing", n_nothing, cells),
        n_nothing == cells ? "" : fmt::format("run {} ({}) has ", nothing->id, nothing->origin), s.base));
  std::vector<std::string> warnings;
  auto of = [&](std::size_t n) { return n == cells ? std::string("the runs have") : fmt::format("{} of {} runs have", n, cells); };
  if (no_series)
    warnings.push_back(fmt::format("{}: {} no [output.series]: the report will have no A/A0 curves, "
                                   "surface profiles or stationary A/A0 for them",
                                   s.file, of(no_series)));
  if (no_fields)
    warnings.push_back(fmt::format("{}: {} no [output.fields]: the report will have no band phi, "
                                   "Bo_loc, fields or Bo_c fit for them",
                                   s.file, of(no_fields)));
  return warnings;
}

}  // namespace wetdem
