#include "study/accuracy.hpp"

#include <fmt/format.h>
#include <gsl/gsl_cdf.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <sstream>
#include <toml++/toml.h>

#include "engine/scene.hpp"
#include "run/run_record.hpp"
#include "study/analysis.hpp"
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

// The key of a --set override "key=value", trimmed.
std::string override_key(const std::string& expr) {
  std::string k = expr.substr(0, expr.find('='));
  const auto b = k.find_first_not_of(" \t"), e = k.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : k.substr(b, e - b + 1);
}
bool is_seed_key(const std::string& key) { return key == "cell.seed" || key == "simulation.seed"; }
constexpr const char* kSeedKnob = "the seeds are the reference's seed + the replica: give accuracy.replicas";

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
  r.only(*acc, "accuracy.", {"scene", "set", "threads", "jobs", "replicas", "tolerance"});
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
  if (const auto* n = acc->get("replicas")) {
    const auto* i = n->as_integer();
    if (!i || i->get() < 1 || i->get() > kMaxReplicas)
      r.fail(*n, "accuracy.replicas", fmt::format("expected an integer from 1 to {}", kMaxReplicas));
    spec.replicas = static_cast<int>(i->get());
  }
  spec.tolerance = {{"A_over_A0", 0.002}, {"band_phi", 0.005}, {"band_centre_dp", 0.5}, {"band_width_dp", 0.5}};
  if (const auto* t = acc->get("tolerance")) {
    const toml::table* tt = t->as_table();
    if (!tt) r.fail(*t, "accuracy.tolerance", "expected a table");
    r.only(*tt, "accuracy.tolerance.",
           {"A_over_A0", "band_phi", "band_centre_dp", "band_width_dp", "heave_dp", "heap_dp",
            "bo_c"});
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
  // The replicas' seeds start from the reference scene's, as a study's from its base scene's.
  try {
    const Scene s = load_scene(spec.scene, ref);
    spec.cell = s.cell.has_value();
    spec.seed_base = s.cell ? s.cell->seed : s.seed;
  } catch (const InputError& e) {
    throw InputError(fmt::format("{} (the reference)", e.what()));
  }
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
      if (is_seed_key(override_key(**key->as_string()))) r.fail(*key, "knob.key", kSeedKnob);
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
        for (std::size_t m = 0; m < more.size(); ++m)
          if (is_seed_key(override_key(more[m]))) r.fail(*sa->get(q)->as_array()->get(m), "knob.sets", kSeedKnob);
        var.sets.insert(var.sets.end(), more.begin(), more.end());
        spec.variants.push_back(std::move(var));
      }
    } else {
      r.fail(*k, "knob", "expected either key and values, or labels and sets");
    }
  }
  return spec;
}

std::vector<AccuracyRun> accuracy_runs(const AccuracySpec& spec) {
  std::vector<AccuracyRun> runs;
  for (int k = 0; k < spec.replicas; ++k)
    for (std::size_t v = 0; v < spec.variants.size(); ++v) {
      AccuracyRun run{v, k, spec.seed_base + static_cast<std::uint64_t>(k), spec.variants[v].sets};
      // After the knob, as a study sets them after its sweep (study/study_file.cpp).
      if (spec.cell) run.sets.push_back(fmt::format("cell.seed={}", run.seed));
      run.sets.push_back(fmt::format("simulation.seed={}", run.seed));
      runs.push_back(std::move(run));
    }
  return runs;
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

double run_bond_c(const std::vector<double>& pairs) {
  std::vector<double> bo, phi;
  for (std::size_t i = 0; i + 1 < pairs.size(); i += 2)
    if (std::isfinite(pairs[i]) && std::isfinite(pairs[i + 1])) bo.push_back(pairs[i]), phi.push_back(pairs[i + 1]);
  if (bo.size() < kMinBondPairs) return kNaN;
  try {
    return fit_bond_fixed(bo, phi, kBondPhi0).bo_c;
  } catch (const std::invalid_argument&) {
    return kNaN;  // no slope, or one that rises: no critical Bond number in these pairs
  }
}

AccuracyMetrics read_accuracy_metrics(const std::string& run_file) {
  AccuracyMetrics m;
  const std::map<std::string, double> r = read_run_results(run_file);
  auto get = [&](const char* k) { const auto it = r.find(k); return it == r.end() ? kNaN : it->second; };
  m.wall_seconds = get("wall_seconds");
  m.particle_steps_per_second = get("particle_steps_per_second");
  m.particle_steps = get("steps_run") * get("mobile_particles");
  for (const std::string& k : accuracy_metric_names()) m.value[k] = kNaN;
  m.value["A_over_A0"] = get("A_over_A0_stationary");
  m.value["band_phi"] = get("band_phi");
  m.value["heave_dp"] = get("heave_dp");  // study/regime.hpp, as `wetdem study results` gives it
  m.value["heap_dp"] = get("heap_dp");    // likewise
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
  // Bo_c from the pairs the report's fit uses (study/results.hpp band_fit_pairs: the band's bulk
  // by geometry). A dry run has Bo_loc = 0 everywhere: no Bo_c to fit.
  const bool wet = std::any_of(scene.materials.begin(), scene.materials.end(),
                               [](const Material& mat) { return mat.surface_tension > 0; });
  if (wet && last >= 0)
    m.value["bo_c"] = run_bond_c(band_fit_pairs(run_file, last, read_band_bulk(run_file, last)));
  m.deposition_seconds = rec.scalars().deposition_wall_seconds.value_or(0);  // 0: not a cell
  return m;
}

MetricStat metric_stat(const std::vector<double>& values) {
  // The replica statistics of the study's analysis (study/analysis.hpp): finite values only, NaN
  // sd below two of them.
  const ReplicaMean r = replica_mean(values);
  MetricStat s;
  s.n = static_cast<int>(r.n);
  s.mean = r.mean;
  s.sd = r.sd;
  return s;
}

NoiseFloor pooled_sd(const std::vector<std::vector<double>>& groups) {
  NoiseFloor f;
  double ss = 0;
  for (const auto& g : groups) {
    const MetricStat s = metric_stat(g);
    if (s.n < 2) continue;  // no degree of freedom
    for (double x : g)
      if (std::isfinite(x)) ss += (x - s.mean) * (x - s.mean);
    f.dof += s.n - 1;
  }
  if (f.dof > 0) f.sd = std::sqrt(ss / f.dof);
  return f;
}

std::string verdict_name(NoiseVerdict v) {
  switch (v) {
    case NoiseVerdict::reference: return "reference";
    case NoiseVerdict::within: return "within noise";
    case NoiseVerdict::beyond: return "beyond noise";
    case NoiseVerdict::no_replicas: return "no replicas";
    case NoiseVerdict::absent: return "absent";
  }
  return "absent";
}

namespace {

// MetricError::paired: the differences of replica k of `row` and of `ref`, both having metric k.
void paired_error(const AccuracyRow& row, const AccuracyRow& ref, const std::string& k, MetricError& me) {
  auto value = [&](const AccuracyMetrics& m) {
    const auto it = m.value.find(k);
    return it == m.value.end() ? kNaN : it->second;
  };
  std::vector<double> d;
  for (const AccuracyMetrics& v : row.replicas)
    for (const AccuracyMetrics& r : ref.replicas)
      if (v.replica == r.replica && std::isfinite(value(v)) && std::isfinite(value(r)))
        d.push_back(value(v) - value(r));
  me.paired_n = static_cast<int>(d.size());
  if (d.empty()) return;
  const MetricStat s = metric_stat(d);
  me.paired = s.mean;
  if (s.n < 2) {
    me.paired_verdict = NoiseVerdict::no_replicas;
    return;
  }
  me.paired_se = s.sd / std::sqrt(static_cast<double>(s.n));
  const double t = gsl_cdf_tdist_Pinv(0.975, s.n - 1);
  me.paired_verdict = std::abs(me.paired) <= t * me.paired_se ? NoiseVerdict::within : NoiseVerdict::beyond;
}

}  // namespace

AccuracyTable accuracy_table(const AccuracySpec& spec, const std::vector<AccuracyVariant>& variants,
                             const std::vector<std::vector<AccuracyMetrics>>& replicas) {
  AccuracyTable t;
  if (variants.empty() || variants.size() != replicas.size() || replicas.front().empty()) return t;
  auto mean_of = [](const std::vector<AccuracyMetrics>& runs, auto&& x) {
    std::vector<double> v;
    for (const auto& m : runs) v.push_back(x(m));
    return metric_stat(v).mean;
  };
  for (std::size_t v = 0; v < variants.size(); ++v) {
    if (replicas[v].empty()) continue;
    AccuracyRow row;
    row.variant = variants[v];
    row.replicas = replicas[v];
    row.wall_seconds = mean_of(replicas[v], [](const AccuracyMetrics& m) { return m.wall_seconds; });
    row.deposition_seconds = mean_of(replicas[v], [](const AccuracyMetrics& m) { return m.deposition_seconds; });
    row.particle_steps_per_second =
        mean_of(replicas[v], [](const AccuracyMetrics& m) { return m.particle_steps_per_second; });
    row.particle_steps = mean_of(replicas[v], [](const AccuracyMetrics& m) { return m.particle_steps; });
    t.rows.push_back(std::move(row));
  }
  auto values = [](const AccuracyRow& row, const std::string& k) {
    std::vector<double> x;
    for (const auto& m : row.replicas) {
      const auto it = m.value.find(k);
      x.push_back(it == m.value.end() ? kNaN : it->second);
    }
    return x;
  };
  for (const std::string& k : accuracy_metric_names()) {
    std::vector<std::vector<double>> groups;
    for (auto& row : t.rows) {
      groups.push_back(values(row, k));
      row.metric[k].stat = metric_stat(groups.back());
    }
    t.noise[k] = pooled_sd(groups);
  }
  const AccuracyRow& ref = t.rows.front();
  for (std::size_t q = 0; q < t.rows.size(); ++q) {
    AccuracyRow& row = t.rows[q];
    for (const std::string& k : accuracy_metric_names()) {
      MetricError& me = row.metric[k];
      const MetricStat& r = ref.metric.at(k).stat;
      const MetricStat& s = me.stat;
      me.error = s.mean - r.mean;  // NaN when either lacks it
      if (s.n == 0 || r.n == 0) {
        me.verdict = NoiseVerdict::absent;
      } else if (q == 0) {
        me.verdict = NoiseVerdict::reference;
      } else if (s.n == 1 && r.n == 1) {
        me.verdict = NoiseVerdict::no_replicas;  // no spread on either side to judge by
      } else {
        // A side with one run has no sd of its own: the noise floor's stands in for it.
        const double sd_floor = t.noise.at(k).sd;
        auto var = [&](const MetricStat& x) {
          const double sd = x.n >= 2 ? x.sd : sd_floor;
          return sd * sd / x.n;
        };
        me.se = std::sqrt(var(s) + var(r));
        me.verdict = std::abs(me.error) <= 2 * me.se ? NoiseVerdict::within : NoiseVerdict::beyond;
      }
      if (q > 0) paired_error(row, ref, k, me);
      const auto tol = spec.tolerance.find(k);
      if (q == 0 || tol == spec.tolerance.end()) continue;
      if (std::isfinite(me.error)) row.score = std::max(row.score, std::abs(me.error) / tol->second);
      else if (r.n > 0) row.score = std::numeric_limits<double>::infinity();  // lost what the reference has
    }
  }
  // The cost: particle-steps (independent of the machine's load), wall time without them.
  auto cost = [](const AccuracyRow& r) { return r.particle_steps > 0 ? r.particle_steps : r.wall_seconds; };
  for (auto& a : t.rows) {
    a.pareto = std::isfinite(cost(a));
    for (const auto& b : t.rows) {
      if (&a == &b || !std::isfinite(cost(b))) continue;
      const bool no_worse = cost(b) <= cost(a) && b.score <= a.score;
      const bool better = cost(b) < cost(a) || b.score < a.score;
      if (no_worse && better) a.pareto = false;
    }
  }
  return t;
}

}  // namespace wetdem
