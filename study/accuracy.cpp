#include "study/accuracy.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <sstream>
#include <toml++/toml.h>

#include "engine/scene.hpp"
#include "run/run_record.hpp"
#include "study/results.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Reader {
  std::string file;

  std::string at(const toml::node& n) const {
    const auto& s = n.source();
    return fmt::format("{}:{}:{}", file, s.begin.line, s.begin.column);
  }
  [[noreturn]] void fail(const toml::node& n, const std::string& key, const std::string& what) const {
    throw InputError(fmt::format("{}: {}: {}", at(n), key, what));
  }
  void only(const toml::table& t, const std::string& where, std::initializer_list<const char*> keys) const {
    for (const auto& [k, v] : t) {
      const std::string_view name = k.str();  // clang 14 cannot capture a structured binding
      if (std::find_if(keys.begin(), keys.end(), [&](const char* a) { return name == a; }) == keys.end()) {
        std::string list;
        for (const char* a : keys) list += (list.empty() ? "" : ", ") + std::string(a);
        (void)v;
        throw InputError(fmt::format("{}:{}:{}: {}{}: unknown key (expected one of {})", file,
                                     k.source().begin.line, k.source().begin.column, where, k.str(), list));
      }
    }
  }
  std::vector<std::string> strings(const toml::node& n, const std::string& key) const {
    const toml::array* a = n.as_array();
    if (!a) fail(n, key, "expected an array of strings");
    std::vector<std::string> out;
    for (const auto& e : *a) {
      if (!e.is_string()) fail(e, key, "expected an array of strings");
      out.push_back(**e.as_string());
    }
    return out;
  }
  int positive_int(const toml::node& n, const std::string& key) const {
    const auto* i = n.as_integer();
    if (!i || i->get() < 1) fail(n, key, "expected an integer >= 1");
    return static_cast<int>(i->get());
  }
};

// A TOML value as the right-hand side of a --set override.
std::string value_text(const toml::node& n) {
  if (const auto* s = n.as_string()) return fmt::format("\"{}\"", s->get());
  if (const auto* f = n.as_floating_point()) return fmt::format("{}", f->get());
  if (const auto* i = n.as_integer()) return fmt::format("{}", i->get());
  if (const auto* b = n.as_boolean()) return b->get() ? "true" : "false";
  if (const auto* a = n.as_array()) {
    std::string out = "[";
    for (std::size_t k = 0; k < a->size(); ++k) out += (k ? ", " : "") + value_text(*a->get(k));
    return out + "]";
  }
  return {};  // a table or a date: not a value of a scene key
}

}  // namespace

AccuracySpec load_accuracy(const std::string& path) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    const auto& s = e.source();
    throw InputError(fmt::format("{}:{}:{}: {}", path, s.begin.line, s.begin.column, e.description()));
  } catch (const std::exception& e) {
    throw InputError(fmt::format("{}: cannot read: {}", path, e.what()));
  }
  const Reader r{path};
  r.only(root, "", {"accuracy", "reference", "knob"});
  AccuracySpec spec;
  spec.file = path;
  const toml::table* acc = root["accuracy"].as_table();
  if (!acc) throw InputError(fmt::format("{}:1:1: accuracy: missing required table [accuracy]", path));
  r.only(*acc, "accuracy.", {"scene", "set", "threads", "jobs", "tolerance"});
  const toml::node* scene = acc->get("scene");
  if (!scene || !scene->is_string())
    r.fail(scene ? *scene : static_cast<const toml::node&>(*acc), "accuracy.scene",
           "expected the base scene's path (a string)");
  spec.scene = (fs::path(path).parent_path() / **scene->as_string()).lexically_normal().string();
  if (!fs::exists(spec.scene)) r.fail(*scene, "accuracy.scene", fmt::format("no such file: {}", spec.scene));
  std::vector<std::string> base;
  if (const auto* s = acc->get("set")) base = r.strings(*s, "accuracy.set");
  if (const auto* t = acc->get("threads")) spec.threads = r.positive_int(*t, "accuracy.threads");
  if (const auto* j = acc->get("jobs")) spec.jobs = r.positive_int(*j, "accuracy.jobs");
  spec.tolerance = {{"A_over_A0", 0.002}, {"band_phi", 0.005}, {"band_centre_dp", 0.5}, {"band_width_dp", 0.5}};
  if (const auto* t = acc->get("tolerance")) {
    const toml::table* tt = t->as_table();
    if (!tt) r.fail(*t, "accuracy.tolerance", "expected a table");
    r.only(*tt, "accuracy.tolerance.", {"A_over_A0", "band_phi", "band_centre_dp", "band_width_dp"});
    for (const auto& [k, v] : *tt) {
      const auto x = v.value<double>();
      if (!x || !(*x > 0)) r.fail(v, "accuracy.tolerance." + std::string(k.str()), "expected a number > 0");
      spec.tolerance[std::string(k.str())] = *x;
    }
  }
  std::vector<std::string> ref = base;
  if (const auto* t = root.get("reference")) {
    const toml::table* rt = t->as_table();
    if (!rt) r.fail(*t, "reference", "expected a table");
    r.only(*rt, "reference.", {"set"});
    if (const auto* s = rt->get("set")) {
      const auto more = r.strings(*s, "reference.set");
      ref.insert(ref.end(), more.begin(), more.end());
    }
  }
  spec.variants.push_back({"reference", "reference", ref});
  const toml::array* knobs = root["knob"].as_array();
  if (!knobs || knobs->empty())
    throw InputError(fmt::format("{}:1:1: knob: expected at least one [[knob]] table", path));
  for (const auto& kn : *knobs) {
    const toml::table* k = kn.as_table();
    if (!k) r.fail(kn, "knob", "expected [[knob]] tables");
    r.only(*k, "knob.", {"name", "key", "values", "labels", "sets"});
    const auto name = (*k)["name"].value<std::string>();
    if (!name || name->empty()) r.fail(*k, "knob.name", "expected a non-empty string");
    const toml::node* key = k->get("key");
    const toml::node* values = k->get("values");
    const toml::node* labels = k->get("labels");
    const toml::node* sets = k->get("sets");
    if (key && values && !labels && !sets) {
      if (!key->is_string()) r.fail(*key, "knob.key", "expected a string (a --set path)");
      const toml::array* va = values->as_array();
      if (!va || va->empty()) r.fail(*values, "knob.values", "expected a non-empty array");
      for (const auto& v : *va) {
        AccuracyVariant var{*name, value_text(v), ref};
        if (var.label.empty()) r.fail(v, "knob.values", "expected numbers, strings, booleans or arrays");
        var.sets.push_back(**key->as_string() + "=" + var.label);
        spec.variants.push_back(std::move(var));
      }
    } else if (labels && sets && !key && !values) {
      const auto ls = r.strings(*labels, "knob.labels");
      const toml::array* sa = sets->as_array();
      if (!sa || sa->size() != ls.size())
        r.fail(*sets, "knob.sets", fmt::format("expected an array of {} arrays of overrides, one per label", ls.size()));
      for (std::size_t q = 0; q < ls.size(); ++q) {
        AccuracyVariant var{*name, ls[q], ref};
        const auto more = r.strings(*sa->get(q), "knob.sets");
        var.sets.insert(var.sets.end(), more.begin(), more.end());
        spec.variants.push_back(std::move(var));
      }
    } else {
      r.fail(*k, "knob", "expected either key and values, or labels and sets");
    }
  }
  return spec;
}

BandFit fit_band(const std::vector<double>& vx, const std::vector<double>& y, const std::vector<double>& z,
                 double v_half, double z_eval) {
  BandFit b{kNaN, kNaN, 0};
  if (y.size() < 2 || z.empty() || vx.size() != y.size() * z.size() || !(v_half > 0)) return b;
  std::size_t row = 0;
  for (std::size_t k = 1; k < z.size(); ++k)
    if (std::abs(z[k] - z_eval) < std::abs(z[row] - z_eval)) row = k;
  // Per row: the centre where v_x changes sign (linear between the two cells), the width from the
  // slope there, d/dy (V/2) erf((y - y_c)/W) = V / (sqrt(pi) W) at y_c. A band a cell or two wide
  // leaves too few cells between the plateaus for a fit of the whole profile; this needs two.
  double sum_c = 0, sum_w = 0;
  for (std::size_t k = row > 0 ? row - 1 : 0; k <= std::min(row + 1, z.size() - 1); ++k) {
    const double* v = &vx[k * y.size()];
    for (std::size_t j = 0; j + 1 < y.size(); ++j) {
      if (!std::isfinite(v[j]) || !std::isfinite(v[j + 1]) || !(v[j] < 0 && v[j + 1] >= 0)) continue;
      const double slope = (v[j + 1] - v[j]) / (y[j + 1] - y[j]);
      sum_c += y[j] - v[j] / slope;
      sum_w += 2.0 * v_half / (std::sqrt(std::numbers::pi) * slope);
      ++b.cells;
      break;  // the first crossing from the wall moving at -V/2
    }
  }
  if (b.cells == 0) return b;
  b.centre = sum_c / b.cells;
  b.width = sum_w / b.cells;
  return b;
}

AccuracyMetrics read_accuracy_metrics(const std::string& run_file) {
  AccuracyMetrics m;
  const std::map<std::string, double> r = read_run_results(run_file);
  auto get = [&](const char* k) { const auto it = r.find(k); return it == r.end() ? kNaN : it->second; };
  m.wall_seconds = get("wall_seconds");
  m.particle_steps_per_second = get("particle_steps_per_second");
  m.particle_steps = get("steps_run") * get("mobile_particles");
  m.value["A_over_A0"] = get("A_over_A0_stationary");
  m.value["band_phi"] = get("band_phi");
  m.value["band_centre_dp"] = kNaN;
  m.value["band_width_dp"] = kNaN;
  const RunRecord rec = RunRecord::open(run_file);
  const int last = rec.field_window();  // the window of the results (run/run_record.hpp)
  const Scene scene = parse_scene(rec.scene_text(), run_file);
  if (last >= 0 && rec.has_field(last, "vx") && scene.cell) {
    const std::vector<double> vx = rec.field(last, "vx");
    const std::vector<double> y = rec.field(last, "y");
    const std::vector<double> z = rec.field(last, "z");
    const CellSpec& c = *scene.cell;
    const double d_p = 0.5 * (c.diameter_min + c.diameter_max);
    const BandFit b = fit_band(vx, y, z, 0.5 * c.v_shear, scene.domain_min.z + 0.5 * c.fill_height_dp * d_p);
    m.value["band_centre_dp"] = (b.centre - 0.5 * c.size_dp[1] * d_p) / d_p;  // from the split
    m.value["band_width_dp"] = b.width / d_p;
  }
  m.deposition_seconds = rec.scalars().deposition_wall_seconds.value_or(0);  // 0: not a cell
  return m;
}

std::vector<AccuracyRow> accuracy_table(const AccuracySpec& spec, const std::vector<AccuracyVariant>& variants,
                                        const std::vector<AccuracyMetrics>& metrics) {
  std::vector<AccuracyRow> rows;
  if (variants.empty() || variants.size() != metrics.size()) return rows;
  const AccuracyMetrics& ref = metrics.front();
  for (std::size_t v = 0; v < variants.size(); ++v) {
    AccuracyRow row{variants[v], metrics[v], {}, 0, false};
    for (const std::string& k : accuracy_metric_names()) {
      const double e = metrics[v].value.at(k) - ref.value.at(k);
      row.error[k] = e;
      const auto tol = spec.tolerance.find(k);
      if (tol != spec.tolerance.end() && std::isfinite(e)) row.score = std::max(row.score, std::abs(e) / tol->second);
      if (tol != spec.tolerance.end() && !std::isfinite(e) && std::isfinite(ref.value.at(k)))
        row.score = std::numeric_limits<double>::infinity();  // the variant lost what the reference has
    }
    rows.push_back(std::move(row));
  }
  // The cost: particle-steps (independent of the machine's load), wall time without them.
  auto cost = [](const AccuracyRow& r) {
    return r.metrics.particle_steps > 0 ? r.metrics.particle_steps : r.metrics.wall_seconds;
  };
  for (auto& a : rows) {
    a.pareto = std::isfinite(cost(a));
    for (const auto& b : rows) {
      if (&a == &b || !std::isfinite(cost(b))) continue;
      const bool no_worse = cost(b) <= cost(a) && b.score <= a.score;
      const bool better = cost(b) < cost(a) || b.score < a.score;
      if (no_worse && better) a.pareto = false;
    }
  }
  return rows;
}

}  // namespace wetdem
