#include "reports/report.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <spawn.h>
#include <sys/wait.h>
#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "common/atomic_file.hpp"
#include "common/host.hpp"
#include "common/utc.hpp"
#include "db/catalogue.hpp"
#include "engine/observers/fields.hpp"
#include "reports/plot.hpp"
#include "reports/regime_figures.hpp"
#include "reports/snapshot_figure.hpp"
#include "reports/svg.hpp"
#include "run/run_record.hpp"
#include "study/analysis.hpp"
#include "study/findings.hpp"
#include "study/regime.hpp"
#include "study/results.hpp"
#include "study/study_dir.hpp"
#include "wetdem/version.hpp"

extern char** environ;

namespace fs = std::filesystem;

namespace wetdem {

std::string html_escape(const std::string& s) { return escape_xml(s); }

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The φ maps' colour scale: one fixed range for every map, so that maps compare by colour.
constexpr double kPhiLo = 0.30, kPhiHi = 0.65, kPhiEmpty = 0.01;
// The paper's fit (eq. 9, Fig. 10): φ0 ≈ 0.60, Bo_c = 80.58 at V = 0.016 m/s, 159.11 at 0.16 m/s.
constexpr double kPaperPhi0 = 0.60;
std::optional<double> paper_bo_c(double v) {
  if (std::abs(v - 0.016) < 1e-9) return 80.58;
  if (std::abs(v - 0.16) < 1e-9) return 159.11;
  return std::nullopt;
}
std::string paper_figure(double v, const char* slow, const char* fast) {
  if (std::abs(v - 0.016) < 1e-9) return fmt::format("paper Fig. {}", slow);
  if (std::abs(v - 0.16) < 1e-9) return fmt::format("paper Fig. {}", fast);
  return "no paper counterpart at this V";
}

std::string num(double v, int digits = 4) {
  return std::isfinite(v) ? fmt::format("{:.{}g}", v, digits) : std::string("—");
}

// Everything the report needs of one run, and why what is missing is missing.
struct RunData {
  CatalogueRun run;
  std::map<std::string, double> results;
  std::string file;
  std::string problem;          // the run file is missing or unreadable ("" when it was read)
  std::string results_problem;  // its scalar results could not be read ("" when they could)
  double d_p = 0;               // m, mean bead diameter of the run's cell (0: unknown)
  // /series
  bool has_series = false;
  std::vector<double> t, a;
  // The last field window.
  bool has_fields = false;
  int window = -1;
  double t0 = 0, t1 = 0;
  std::vector<double> phi, band, y, z;
  // The band's bulk by geometry (study/results.hpp read_band_bulk): the mask (empty: none, and
  // why), and the (Bo_loc, φ) pairs of the fit: its band cells (pair_*), and every band cell
  // (all_*, the paper's selection).
  std::vector<double> bulk;
  std::string bulk_why;
  bool bulk_stored = false;
  std::vector<double> pair_bo, pair_phi, all_bo, all_phi;
  std::string point;  // study/analysis.hpp replica_point_key: the replicas of a point share it
  // Snapshots.
  std::vector<int> snapshots;
  // The regime (study/regime.hpp) of the last field window with v_x, and the surface at its end.
  bool has_regime = false;
  RegimeAnalysis regime;
  std::string regime_why;

  bool done() const { return run.status == "done"; }
  // Why the run has no `what` ("" when it has it).
  std::string why_not(const std::string& what, bool have, const std::string& hint) const {
    if (have) return {};
    if (!done())
      return fmt::format("run {} is {}{}", run.id, run.status,
                         run.failure.empty() ? "" : " (" + run.failure + ")");
    if (!problem.empty()) return problem;
    return fmt::format("run {} has no {} ({})", run.id, what, hint);
  }
  std::string why_no_series() const { return why_not("/series", has_series, "no [output.series]"); }
  std::string why_no_fields() const { return why_not("/fields", has_fields, "no [output.fields]"); }
  std::string why_no_snapshots() const {
    return why_not("/snapshots", !snapshots.empty(), "no [output.snapshots]");
  }
  std::string why_no_regime() const {
    if (has_regime) return {};
    return has_fields ? regime_why : why_no_fields();
  }
};

// ------------------------------------------------------------------------------------------------
// Reading the catalogue's runs and their run files: the only place the report reads a run file.

double mean_diameter_of_scene(const std::string& scene_text) {
  try {
    const toml::table t = toml::parse(scene_text);
    const auto lo = t["cell"]["diameter_min"].value<double>();
    const auto hi = t["cell"]["diameter_max"].value<double>();
    if (lo && hi) return 0.5 * (*lo + *hi);
  } catch (const std::exception&) {
  }
  return 0;
}

RunData load_run(const std::string& dir, const CatalogueRun& r, const Catalogue& cat) {
  RunData d;
  d.run = r;
  d.results = cat.results(r.id);
  d.d_p = mean_diameter_of_scene(r.scene_text);
  d.point = replica_point_key(r.canonical);
  d.file = StudyDir(dir).run(r.id).run_file().string();
  if (!fs::exists(d.file)) {
    d.problem = fmt::format("run {}: no run file {}", r.id, d.file);
    return d;
  }
  try {
    const RunRecord rec = RunRecord::open(d.file);
    rec.verify();  // a truncated or damaged run file is reported, not plotted
    if (const auto series = rec.series()) {
      const std::size_t cols = series->cols;
      const std::vector<double>& rows = series->rows;
      if (cols >= 2) {
        for (std::size_t i = 0; i + cols <= rows.size(); i += cols) {
          d.t.push_back(rows[i]);
          d.a.push_back(rows[i + 1]);
        }
        d.has_series = !d.t.empty();
      }
    }
    d.window = rec.field_window();  // run/run_record.hpp: a stopped run's last sampled one
    if (d.window >= 0) {
      const std::string p = RunRecord::field_window_path(d.window);
      d.t0 = rec.field_attribute(d.window, "t0");
      d.t1 = rec.field_attribute(d.window, "t1");
      const BandBulk b = read_band_bulk(d.file, d.window);
      d.phi = b.phi;
      d.band = b.band;
      d.y = b.y;
      d.z = b.z;
      d.bulk.assign(b.bulk.begin(), b.bulk.end());
      d.bulk_why = b.why;
      d.bulk_stored = b.stored;
      // The fit's pairs: the bulk band cells with a finite Bo_loc (study/results.hpp).
      const std::vector<double> pairs = band_fit_pairs(d.file, d.window, b);
      for (std::size_t i = 0; i + 1 < pairs.size(); i += 2) {
        d.pair_bo.push_back(pairs[i]);
        d.pair_phi.push_back(pairs[i + 1]);
      }
      for (std::size_t c : b.cells(BandSelection::all_band))
        if (c < b.bo_local.size() && std::isfinite(b.bo_local[c]))
          d.all_bo.push_back(b.bo_local[c]), d.all_phi.push_back(b.phi[c]);
      d.has_fields = d.phi.size() == d.y.size() * d.z.size() && !d.phi.empty();
      if (!d.has_fields)
        d.problem = fmt::format("run {}: {}/phi does not match its y and z", r.id, p);
    }
    d.snapshots = snapshot_indices(d.file);
    try {
      d.has_regime = read_regime(d.file, d.regime, d.regime_why);
    } catch (const std::exception& e) {
      d.regime_why = e.what();
    }
    if (!d.has_regime) d.regime_why = fmt::format("run {}: {}", r.id, d.regime_why);
  } catch (const std::exception& e) {
    d.problem = fmt::format("run {}: {}", r.id, e.what());
  }
  // The scalar results, read again from the run file: the catalogue keeps them as they were
  // computed when the run ended (band_phi over every band cell before issue 18), and a run file
  // copied in by hand has none there. The catalogue's are the fallback.
  if (d.problem.empty()) {
    try {
      d.results = read_run_results(d.file);
    } catch (const std::exception& e) {
      if (d.results.empty())
        d.results_problem = fmt::format("run {}: no scalar results: {}", r.id, e.what());
    }
  }
  return d;
}

// Each run of the studies once, in study and point order.
std::vector<RunData> load_runs(const std::string& dir, const Catalogue& cat,
                               const std::vector<std::string>& studies) {
  std::vector<RunData> data;
  std::set<std::string> seen;
  for (const std::string& s : studies)
    for (const CatalogueRun& r : cat.runs(s))
      if (seen.insert(r.id).second) data.push_back(load_run(dir, r, cat));
  return data;
}

// The last snapshot of a run whose file has snapshots (read when its figure is drawn).
SnapshotFrame load_last_snapshot(const RunData& r) { return read_snapshot(r.file); }

// ------------------------------------------------------------------------------------------------
// Labels and choices of runs.

// Labels: γ always; ρp and the replica only where they tell the runs of a plot apart.
struct LabelContext {
  bool rho = false, replica = false;
  std::vector<std::string> scene;  // swept scene keys whose values differ among the runs
};
LabelContext label_context(const std::vector<const RunData*>& runs) {
  std::set<double> rhos;
  std::set<std::int64_t> reps;
  std::map<std::string, std::set<std::string>> values;
  for (const RunData* r : runs) {
    rhos.insert(r->run.rho_p), reps.insert(r->run.replica);
    for (const auto& [k, v] : r->run.scene) values[k].insert(v);
  }
  LabelContext c{rhos.size() > 1, reps.size() > 1, {}};
  for (const auto& [k, v] : values)
    if (v.size() > 1) c.scene.push_back(k);
  return c;
}
std::string run_label(const RunData& r, LabelContext c) {
  std::string s = fmt::format("γ = {:.4g} N/m", r.run.gamma);
  if (c.rho) s += fmt::format(", ρp = {:g}", r.run.rho_p);
  for (const std::string& k : c.scene)
    if (const auto it = r.run.scene.find(k); it != r.run.scene.end()) s += fmt::format(", {} = {}", k, it->second);
  if (c.replica) s += fmt::format(", rep. {}", r.run.replica);
  return s;
}
std::string run_title(const RunData& r) {
  std::string s = fmt::format("γ = {:.4g} N/m, ρp = {:g} kg/m³, Bo = {:.4g}, V = {:g} m/s", r.run.gamma,
                              r.run.rho_p, r.run.bond, r.run.v_shear);
  for (const auto& [k, v] : r.run.scene) s += fmt::format(", {} = {}", k, v);  // its scene axes
  return s;
}

// Runs sorted by γ, then ρp, then replica: the order of every legend.
void sort_runs(std::vector<const RunData*>& runs) {
  std::stable_sort(runs.begin(), runs.end(), [](const RunData* a, const RunData* b) {
    return std::tie(a->run.gamma, a->run.rho_p, a->run.replica) <
           std::tie(b->run.gamma, b->run.rho_p, b->run.replica);
  });
}

double most_common_rho(const std::vector<const RunData*>& runs) {
  std::map<double, int> count;
  for (const RunData* r : runs) ++count[r->run.rho_p];
  double best = 0;
  int n = 0;
  for (const auto& [rho, c] : count)
    if (c > n) best = rho, n = c;
  return best;
}

// Of the runs at one γ, the one to show: one with the data, at the most common ρp, replica 0.
const RunData* representative(std::vector<const RunData*> runs, bool want_fields, double rho_mode) {
  if (runs.empty()) return nullptr;
  std::stable_sort(runs.begin(), runs.end(), [&](const RunData* a, const RunData* b) {
    const bool ha = want_fields ? a->has_fields : !a->snapshots.empty();
    const bool hb = want_fields ? b->has_fields : !b->snapshots.empty();
    if (ha != hb) return ha;
    const double da = std::abs(a->run.rho_p - rho_mode), db = std::abs(b->run.rho_p - rho_mode);
    if (da != db) return da < db;
    return a->run.replica < b->run.replica;
  });
  return runs.front();
}

class Report {
 public:
  Report(const std::string& out_dir, const std::string& converter) : out_dir_(out_dir) {
    if (converter.empty()) {
      png_note_ = "PNGs skipped: no converter configured";
      return;
    }
    converter_ = find_program(converter);
    if (converter_.empty())
      png_note_ = fmt::format(
          "PNGs skipped: {} not found on PATH (Debian package librsvg2-bin); the SVG files and "
          "this "
          "page have every figure",
          converter);
  }

  // The HTML of a figure already added (a φ map or snapshot shown again in another section).
  std::optional<std::string> again(const std::string& stem) const {
    const auto it = html_.find(stem);
    if (it == html_.end()) return std::nullopt;
    return it->second;
  }
  // Adds a figure, writes its .svg and .png, and returns its HTML: the inline SVG and its caption.
  std::string figure(const std::string& stem, const std::string& svg, const std::string& caption,
                     const std::string& css_class = "") {
    if (const auto h = again(stem)) return *h;
    const std::string svg_path = (fs::path(out_dir_) / (stem + ".svg")).string();
    write_file_atomic(svg_path, svg);
    outcome_.svgs.push_back(svg_path);
    convert(svg_path, (fs::path(out_dir_) / (stem + ".png")).string());
    return html_[stem] = fmt::format(
               "<figure id=\"{}\"{}>{}<figcaption>{} <span class=\"files\">(<a "
               "href=\"{}.svg\">{}.svg</a>{})</span>"
               "</figcaption></figure>\n",
               html_escape(stem), css_class.empty() ? "" : " class=\"" + css_class + "\"",
               svg_for_html(svg), caption,
               html_escape(stem), html_escape(stem),
               converter_.empty()
                   ? std::string()
                   : fmt::format(", <a href=\"{0}.png\">{0}.png</a>", html_escape(stem)));
  }
  // A slot of a figure that cannot be drawn, with the reason.
  std::string placeholder(const std::string& what, const std::string& why) {
    note_missing(what + ": " + why);
    return fmt::format("<div class=\"placeholder\"><b>{}</b><br>not available: {}</div>\n",
                       html_escape(what), html_escape(why));
  }
  void note_missing(const std::string& line) {
    if (std::find(outcome_.missing.begin(), outcome_.missing.end(), line) == outcome_.missing.end())
      outcome_.missing.push_back(line);
  }
  ReportOutcome& outcome() { return outcome_; }
  const std::string& png_note() const { return png_note_; }


 private:
  static std::string find_program(const std::string& name) {
    if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : "";
    const char* path = std::getenv("PATH");
    std::string p = path ? path : "";
    std::size_t at = 0;
    while (at <= p.size()) {
      const std::size_t end = std::min(p.find(':', at), p.size());
      const std::string d = p.substr(at, end - at);
      const std::string candidate = (fs::path(d.empty() ? "." : d) / name).string();
      if (::access(candidate.c_str(), X_OK) == 0) return candidate;
      at = end + 1;
    }
    return {};
  }

  void convert(const std::string& svg, const std::string& png) {
    if (converter_.empty()) return;
    // rsvg-convert -o PNG SVG, its output to /dev/null; the exit status says whether it worked.
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    std::vector<std::string> args{converter_, "-o", png, svg};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    const int err = posix_spawn(&pid, converter_.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    int status = 0;
    if (err == 0) ::waitpid(pid, &status, 0);
    if (err == 0 && WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::exists(png) &&
        fs::file_size(png) > 0) {
      outcome_.pngs.push_back(png);
      return;
    }
    const std::string why = err != 0
                                ? fmt::format("cannot start {}: {}", converter_, std::strerror(err))
                                : fmt::format("{} failed on {} (status {})", converter_, svg,
                                              WIFEXITED(status) ? WEXITSTATUS(status) : -1);
    png_note_ += (png_note_.empty() ? "" : "; ") + why;
  }

  std::string out_dir_, converter_, png_note_;
  std::map<std::string, std::string> html_;  // by stem
  ReportOutcome outcome_;
};

// ------------------------------------------------------------------------------------------------
// The figures.

std::string area_plot(const std::vector<const RunData*>& runs, const std::string& title,
                      std::vector<std::string>* not_drawn) {
  plot::XYPlot p;
  p.title = title;
  p.x_label = "t (s of shear)";
  p.y_label = "A / A0";
  const LabelContext lc = label_context(runs);
  std::size_t k = 0;
  for (const RunData* r : runs) {
    if (!r->has_series) {
      const std::string why = r->why_no_series();
      if (not_drawn) not_drawn->push_back(why);
      p.notes.push_back(fmt::format("not drawn: {}: {}", run_label(*r, lc), why));
      continue;
    }
    plot::Curve c;
    c.label = run_label(*r, lc);
    c.x = r->t;
    c.y = r->a;
    c.color = plot::series_color(k++);
    p.curves.push_back(std::move(c));
  }
  p.height = 420 + 16.0 * static_cast<double>(p.notes.size());
  return plot::render(p);
}

std::string phi_map(const RunData& r) {
  plot::HeatMap m;
  const double d = r.d_p > 0 ? r.d_p : 1e-3;
  const std::string unit = r.d_p > 0 ? "/d_p" : " (mm)";
  m.title = fmt::format(
      "φ: γ = {:.4g} N/m, V = {:g} m/s\nρp = {:g} kg/m³, Bo = {:.4g}, t ∈ [{:g}, {:g}] s",
      r.run.gamma, r.run.v_shear, r.run.rho_p, r.run.bond, r.t0, r.t1);
  m.x_label = "y" + unit;
  m.y_label = "z" + unit;
  m.value_label = "φ";
  for (double v : r.y) m.x.push_back(v / d);
  for (double v : r.z) m.y.push_back(v / d);
  m.values = r.phi;
  if (r.band.size() == r.phi.size()) m.mask = r.band;
  if (r.bulk.size() == r.phi.size()) {
    m.mask2 = r.bulk;
    m.mask2_label = fmt::format(
        "dashed: the bulk (≥ {:g} d_p from the glued layers, ≥ {:g} d_p under the surface)",
        kBulkAboveFloorDp, kBulkBelowSurfaceDp);
  }
  m.lo = kPhiLo;
  m.hi = kPhiHi;
  m.empty_below = kPhiEmpty;
  m.max_width = 520;
  m.max_height = 300;
  return plot::render(m);
}

std::string phi_caption(const RunData& r) {
  return fmt::format(
      "φ(y, z) of run <code>{}</code>, averaged over x and the window t ∈ [{:g}, {:g}] s of shear "
      "(/fields/{}).{}",
      html_escape(r.run.id), r.t0, r.t1, r.window,
      r.bulk.size() == r.phi.size()
          ? fmt::format(" The band's bulk ({}): {} band cells.",
                        r.bulk_stored ? "stored" : "recomputed from the surface profile",
                        r.pair_bo.size())
          : fmt::format(" <span class=\"missing\">No bulk outlined: {}.</span>",
                        html_escape(r.bulk_why)));
}

std::string snapshot_caption(const RunData& r, const SnapshotFrame& f) {
  return fmt::format(
      "Run <code>{}</code>: {}; snapshot {} at t = {:.4g} s of shear ({} particles, y–z view along "
      "−x).",
      html_escape(r.run.id), html_escape(run_title(r)), f.index, f.time, f.radius.size());
}

// ------------------------------------------------------------------------------------------------
// The runs of the report, and the sections, in page order. Each section returns its HTML; the
// missing data it finds go to the Report, in the order the sections run.

struct StudyRuns {
  StudyRuns() = default;
  StudyRuns(const StudyRuns&) = delete;  // `all` and `speeds` point into `data`
  StudyRuns(StudyRuns&&) = default;
  std::vector<std::string> studies;
  std::vector<RunData> data;        // each run once, in study and point order
  std::vector<const RunData*> all;  // sort_runs order
  struct AtSpeed {
    double v = 0;
    std::vector<const RunData*> runs;  // sort_runs order
  };
  // Grouped by V as collapse_check groups them (study/analysis.hpp cluster_values).
  std::vector<AtSpeed> speeds;
};

StudyRuns study_runs(const std::string& dir, const Catalogue& cat, std::vector<std::string> studies) {
  StudyRuns s;
  s.studies = std::move(studies);
  s.data = load_runs(dir, cat, s.studies);
  for (const RunData& d : s.data) s.all.push_back(&d);
  sort_runs(s.all);
  std::vector<double> v;
  for (const RunData* r : s.all) v.push_back(r->run.v_shear);
  for (const ValueCluster& c : cluster_values(v, kEqualBoTolerance)) {
    StudyRuns::AtSpeed at{c.mean, {}};
    for (std::size_t i : c.members) at.runs.push_back(s.all[i]);
    sort_runs(at.runs);
    s.speeds.push_back(std::move(at));
  }
  return s;
}

std::string heading(const std::string& id, const std::string& title) {
  return fmt::format("<h2 id=\"{}\">{}</h2>\n", id, title);
}

// A run's φ map, or why it has none.
std::string phi_slot(Report& rep, const RunData* r) {
  const std::string stem = fmt::format("phi_{}", r->run.id);
  if (const auto h = rep.again(stem)) return *h;
  if (r->has_fields) return rep.figure(stem, phi_map(*r), phi_caption(*r));
  return rep.placeholder(fmt::format("φ map, {}", run_title(*r)), r->why_no_fields());
}

// A run's last snapshot, or why it has none.
std::string snapshot_slot(Report& rep, const RunData* r) {
  if (const auto h = rep.again(fmt::format("snapshot_{}", r->run.id))) return *h;
  if (r->snapshots.empty())
    return rep.placeholder(fmt::format("snapshot, {}", run_title(*r)), r->why_no_snapshots());
  try {
    const SnapshotFrame f = load_last_snapshot(*r);
    const std::string title =
        fmt::format("γ = {:.4g} N/m, Bo = {:.4g}, V = {:g} m/s, t = {:.4g} s; colour v_x",
                    r->run.gamma, r->run.bond, r->run.v_shear, f.time);
    return rep.figure(fmt::format("snapshot_{}", r->run.id), snapshot_svg(f, title),
                      snapshot_caption(*r, f), "snapshot");
  } catch (const std::exception& e) {
    return rep.placeholder(fmt::format("snapshot, {}", run_title(*r)), e.what());
  }
}

// Missing data, per run, listed up front (the figure slots say it again where they are empty).
void note_missing_data(Report& rep, const StudyRuns& s) {
  for (const RunData* r : s.all) {
    for (const std::string& why :
         {r->why_no_series(), r->why_no_fields(), r->why_no_snapshots(), r->results_problem})
      if (!why.empty()) rep.note_missing(why);
    if (r->has_fields && r->bulk.empty())
      rep.note_missing(
          fmt::format("run {}: no band bulk (band φ, Bo_loc and the fit leave it out): {}",
                      r->run.id, r->bulk_why));
  }
}

// The collapse check's inputs (study/analysis.hpp collapse_inputs) from the runs with a series;
// the findings table and the collapse section both take them from here.
CollapseInputs study_collapse_inputs(const StudyRuns& s) {
  std::vector<CollapseSource> sources;
  for (const RunData* r : s.all) {
    CollapseSource c;
    c.id = r->run.id;
    c.point = r->point;
    c.bond = r->run.bond, c.gamma = r->run.gamma, c.rho_p = r->run.rho_p,
    c.v_shear = r->run.v_shear;
    if (r->has_series) c.t = r->t, c.a_over_a0 = r->a;
    if (const auto it = r->results.find("stationary_stop"); it != r->results.end())
      c.stationary_stop = it->second;
    const auto phi = r->results.find("band_phi");
    c.band_phi = phi == r->results.end() ? kNaN : phi->second;
    sources.push_back(c);
  }
  return collapse_inputs(sources);
}

// The findings of the paper, one row each, with wetdem's number and a verdict (study/findings.hpp),
// from the same runs, pairs and collapse check as the sections below.
std::vector<Finding> report_findings(const StudyRuns& s) {
  std::vector<FindingRun> runs;
  for (const RunData* r : s.all) {
    FindingRun f;
    f.id = r->run.id;
    f.point = r->point;
    f.bond = r->run.bond, f.gamma = r->run.gamma, f.rho_p = r->run.rho_p,
    f.v_shear = r->run.v_shear;
    f.done = r->done();
    auto res = [&](const char* key) {
      const auto it = r->results.find(key);
      return it == r->results.end() ? kNaN : it->second;
    };
    f.a_over_a0 = res("A_over_A0_stationary");
    f.heave_dp = res("heave_dp");
    f.heap_dp = res("heap_dp");
    f.width_top_dp = res("band_width_top_dp");
    f.width_mid_dp = res("band_width_mid_dp");
    f.regime = res("regime");
    f.stationary_time = res("stationary_time");
    f.bo_local = r->pair_bo;
    f.phi = r->pair_phi;
    runs.push_back(std::move(f));
  }
  std::vector<CollapseVerdict> verdicts;
  std::string error;
  try {
    verdicts = collapse_check(study_collapse_inputs(s).runs);
  } catch (const std::invalid_argument& e) {
    error = e.what();
  }
  return study_findings(runs, verdicts, error);
}

std::string findings_section(Report& rep, const std::vector<Finding>& findings) {
  std::string body = heading("findings", "The answer, side by side: the paper's findings");
  body += fmt::format(
      "<p>One row per finding of the paper (PHYSICS.md §6 and the fit of §5): its statement or "
      "number, wetdem's number with its 95 % interval, and a verdict. <b>reproduced</b> and "
      "<b>not reproduced</b> need an interval that decides (over replicas, or a bootstrap over "
      "runs); <b>inconclusive</b> when it does not (a single run has no interval); <b>not "
      "measured</b> when the study has no input for the row, with the reason. Rules "
      "(study/findings.hpp): dry A/A0 within 1 ± {:g} (issue 16) and heave within ± {:g} d_p; the "
      "most cohesive runs all in the band regime, widening upward, with a heap above 0 (the "
      "surface within L_y/4 of the band over the rest; the heave over the band strips beside "
      "it); the weighted slope of A/A0 against γ above 0; the collapse verdict; fast minus slow "
      "dry A/A0 above 0 and heap below 0 (Welch); the slope of φ against Bo_loc below 0; the "
      "paper's Bo_c inside a finite bootstrap interval; Bo_c(slow) &lt; Bo_c(fast) in the "
      "paired bootstrap. The same rows are in <a href=\"findings.csv\">findings.csv</a> next to "
      "this page.</p>\n",
      kDryAreaTolerance, kDryHeaveTolerance);
  body +=
      "<table><tr><th>#</th><th>paper</th><th>wetdem</th><th>verdict</th><th>reason</th>"
      "<th>shown in</th></tr>\n";
  for (const Finding& f : findings) {
    const char* css = f.verdict == Verdict::reproduced       ? "pass"
                      : f.verdict == Verdict::not_reproduced ? "fail"
                                                             : "missing";
    const std::string link =
        f.figure.empty() ? std::string("—")
                         : fmt::format("<a href=\"#{0}\">{0}</a>",
                                       html_escape(f.figure.front() == '#' ? f.figure.substr(1)
                                                                           : f.figure));
    body += fmt::format(
        "<tr id=\"finding-{}\"><td>{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td>"
        "<td>{}</td><td>{}</td></tr>\n",
        html_escape(f.id), f.number, html_escape(f.paper), html_escape(f.wetdem), css,
        verdict_name(f.verdict), html_escape(f.reason), link);
    if (f.verdict == Verdict::not_measured)
      rep.note_missing(fmt::format("finding {} not measured: {}", f.id, f.reason));
  }
  body += "</table>\n";
  return body;
}

std::string area_section(Report& rep, const StudyRuns& s) {
  std::string body = heading("area", "Surface area A/A0 against time (paper Figs. 4 and 9)");
  body +=
      "<p>A is the projected cross-section under the surface profile (Simpson's rule over the "
      "strips, PHYSICS.md §5), A0 its value when shear starts; one curve per run.</p>\n";
  for (const auto& [v, runs] : s.speeds) {
    std::vector<std::string> not_drawn;
    const std::string svg = area_plot(runs, fmt::format("A/A0, V = {:g} m/s", v), &not_drawn);
    body += rep.figure(
        fmt::format("area_V{:g}", v), svg,
        fmt::format("A/A0 against time at V = {:g} m/s, one curve per γ ({}).{}", v,
                    paper_figure(v, "4", "9"),
                    not_drawn.empty() ? "" : " Runs without a series are listed under the plot."));
  }
  if (s.speeds.empty()) body += rep.placeholder("A/A0 plots", "the study has no runs");
  return body;
}

// For each V, the smallest, a middle (nearest to the mean of the extremes) and the largest γ.
std::string phi_section(Report& rep, const StudyRuns& s) {
  std::string body = heading("phi", "Packing fraction φ(y, z) (paper Figs. 3 and 8)");
  body += fmt::format(
      "<p>Colour scale: viridis over φ ∈ [{:.2f}, {:.2f}], the same for every map (values outside "
      "are "
      "clamped to its ends); grey cells are empty (φ &lt; {:g}). The paper's figure files are not "
      "part "
      "of its source text, so its colour scale cannot be copied; this one is fixed and stated "
      "instead. "
      "Outlined in red: the shear band, the cells whose strain rate is at least 0.8 of the largest "
      "at "
      "their height (paper eq. 8). Dashed black: the band's bulk, the cells whose centre lies at "
      "least {:g} d_p above the top of the glued floor layer, at least {:g} d_p below the "
      "surface z_surf(y) averaged over the field window and at least {:g} d_p from the side "
      "walls' glued layers (engine/observers/fields.hpp geometric_bulk_cells), chosen by "
      "geometry, never by their φ; the band scalars and the Bo_c fit use the band cells inside "
      "it. Axes in mean bead diameters d_p. For each V, the "
      "smallest, a middle "
      "(nearest to the mean of the extremes) and the largest γ of the study.</p>\n",
      kPhiLo, kPhiHi, kPhiEmpty, kBulkAboveFloorDp, kBulkBelowSurfaceDp, kBulkFromWallDp);
  for (const auto& [v, runs] : s.speeds) {
    const double rho_mode = most_common_rho(runs);
    std::vector<double> gammas;
    for (const RunData* r : runs)
      if (gammas.empty() || gammas.back() != r->run.gamma) gammas.push_back(r->run.gamma);
    std::vector<double> picks;
    if (!gammas.empty()) {
      const double mid = 0.5 * (gammas.front() + gammas.back());
      double middle = gammas.front();
      for (double g : gammas)
        if (std::abs(g - mid) < std::abs(middle - mid)) middle = g;
      for (double g : {gammas.front(), middle, gammas.back()})
        if (std::find(picks.begin(), picks.end(), g) == picks.end()) picks.push_back(g);
    }
    body += fmt::format("<h3>V = {:g} m/s ({})</h3>\n<div class=\"row\">\n", v,
                        paper_figure(v, "3", "8"));
    for (double g : picks) {
      std::vector<const RunData*> same;
      for (const RunData* r : runs)
        if (r->run.gamma == g) same.push_back(r);
      body += phi_slot(rep, representative(same, true, rho_mode));
    }
    body += "</div>\n";
  }
  return body;
}

std::string regime_section(Report& rep, const StudyRuns& s) {
  std::string body = heading(
      "regime", "Regime: shear band or rigid blocks, band width W(z) and surface (PHYSICS.md §6)");
  body += fmt::format(
      "<p>At each height of the last field window, v_x(y) = (V/2) erf((y − y_c)/W) is fitted with "
      "y_c and W free (V the run's shear speed; GSL nonlinear least squares, ±1 standard error "
      "bars from the Jacobian covariance); heights inside the bed only (60 % of the row's cells "
      "at φ ≥ half the median φ). A height fits when the erf explains the row (R² ≥ {:g}), y_c "
      "lies inside it and W is determined. The coarse graining on 1 d_p cells broadens a crack to "
      "W ≈ 0.5 d_p. Verdict: <b>blocks</b> (red) when W &lt; {:g} d_p at every fitted height and "
      "each half moves within {:g} % of its wall's speed (mean v_x of the cells more than 1 d_p "
      "from y_c), <b>band</b> (green) otherwise, <b>undetermined</b> when fewer than max(3, half "
      "the bed heights) fit. The surface z_surf(y) is the mean over the series samples of the "
      "same window (the end of shear); a dot marks y_c of the top fitted height. Heave: mean "
      "z_surf of the strips within max(W, 1 d_p) of y_c (at least two) minus that of the flank "
      "strips, at least 2W + 2 d_p from y_c and 2 d_p from the walls; ± the block-averaged "
      "standard error over the samples. Heap: mean z_surf of the strips within L_y/{:g} of y_c "
      "minus that of the rest, both at least 2 d_p from the walls, with the same error; it "
      "decides the findings' heave rows, since a narrow band with a crack at the top sits in a "
      "notch of a heaped surface (a negative heave under a positive heap). Definitions: "
      "study/regime.hpp.</p>\n",
      kMinR2, kBlocksWidth, 100 * kRigidTolerance, 1 / kHeapCentralFraction);
  std::set<double> widths;  // cell widths in d_p: in the labels when they differ
  for (const RunData* r : s.all)
    if (r->has_regime) widths.insert(std::round(r->regime.ly / r->regime.d_p));
  for (const auto& [v, runs] : s.speeds) {
    const LabelContext lc = label_context(runs);
    std::vector<RegimeRun> rr;
    for (const RunData* r : runs) {
      std::string label = run_label(*r, lc);
      if (widths.size() > 1 && r->has_regime)
        label += fmt::format(", Ly = {:g} d_p", std::round(r->regime.ly / r->regime.d_p));
      rr.push_back({label, r->has_regime ? &r->regime : nullptr, r->why_no_regime()});
      if (!r->has_regime && r->has_fields) rep.note_missing("regime: " + r->why_no_regime());
    }
    body += fmt::format("<h3>V = {:g} m/s</h3>\n<div class=\"row\">\n", v);
    body += rep.figure(fmt::format("regime_width_V{:g}", v),
                       band_width_plot(rr, fmt::format("Band width W(z), V = {:g} m/s", v)),
                       fmt::format("Band width W against height at V = {:g} m/s, one curve per "
                                   "run, fitted heights only (regime in the legend).",
                                   v));
    body += rep.figure(fmt::format("regime_surface_V{:g}", v),
                       surface_plot(rr, fmt::format("Surface z_surf(y) at the end of shear, V = {:g} m/s", v)),
                       fmt::format("Surface profile at the end of shear at V = {:g} m/s (mean over "
                                   "the samples of the last field window), one curve per run.",
                                   v));
    body += "</div>\n";
  }
  std::string rows;
  for (const RunData* r : s.all)
    rows += regime_table_row(
        fmt::format("<code>{}</code>", html_escape(r->run.id)),
        fmt::format("<td>{:.4g}</td><td>{:g}</td><td>{:g}</td><td>{:g}</td>", r->run.bond,
                    r->run.gamma, r->run.rho_p, r->run.v_shear),
        r->has_regime ? &r->regime : nullptr, r->why_no_regime());
  if (s.speeds.empty()) body += rep.placeholder("regime figures", "the study has no runs");
  body += "<table>" + regime_table_header() + rows + "</table>\n";
  return body;
}

// The last snapshot of the driest and of the most cohesive run at each V.
std::string snapshot_section(Report& rep, const StudyRuns& s) {
  std::string body = heading("snapshots", "Snapshots coloured by v_x (paper Figs. 2 and 5)");
  body +=
      "<p>The last stored snapshot of the driest and of the most cohesive run at each V, seen "
      "along "
      "−x (particles at larger x drawn on top). Colour: v_x on a diverging scale, blue −V/2 "
      "through "
      "white 0 to red +V/2 (the glued wall grains' speeds; the paper's figures colour v_x the same "
      "way); glued grains have a dark outline.</p>\n";
  for (const auto& [v, runs] : s.speeds) {
    const double rho_mode = most_common_rho(runs);
    // Driest and most cohesive by Bo (γ alone does not order runs at different ρp).
    double bo_lo = runs.front()->run.bond, bo_hi = bo_lo;
    for (const RunData* r : runs)
      bo_lo = std::min(bo_lo, r->run.bond), bo_hi = std::max(bo_hi, r->run.bond);
    std::vector<const RunData*> dry, wet;
    for (const RunData* r : runs) {
      if (r->run.bond == bo_lo) dry.push_back(r);
      if (r->run.bond == bo_hi) wet.push_back(r);
    }
    body += fmt::format("<h3>V = {:g} m/s</h3>\n<div class=\"row\">\n", v);
    const RunData* a = representative(dry, false, rho_mode);
    const RunData* b = representative(wet, false, rho_mode);
    body += snapshot_slot(rep, a);
    if (b != a) body += snapshot_slot(rep, b);
    body += "</div>\n";
  }
  return body;
}

// Runs at one V with equal Bo and different (γ, ρp) (study/analysis.hpp equal_bo_groups).
std::string equal_bo_section(Report& rep, const StudyRuns& s) {
  std::string body = heading("equal-bo", "Equal Bond number, different (γ, ρp) (paper Figs. 5–7)");
  body += fmt::format(
      "<p>Runs at the same V whose global Bo = 9γ / (4 ρp d_p² g) agrees to {:g} % but whose (γ, "
      "ρp) "
      "differ: if Bo alone governs the flow, their A/A0 curves, φ fields and snapshots agree. (The "
      "paper's pair, 0.16 N/m at 2000 kg/m³ and 0.07 N/m at 850 kg/m³, has Bo = 17.13 and 17.63 by "
      "its own formula; the paper quotes 6.35 for both, which its formula does not give, "
      "PHYSICS.md §5.)</p>\n",
      100 * kEqualBoTolerance);
  int groups = 0;
  for (const auto& [v, runs] : s.speeds) {
    std::vector<double> bond, gamma, rho_p;
    for (const RunData* r : runs)
      bond.push_back(r->run.bond), gamma.push_back(r->run.gamma), rho_p.push_back(r->run.rho_p);
    for (const ValueCluster& c : equal_bo_groups(bond, gamma, rho_p, kEqualBoTolerance)) {
      ++groups;
      const double bo = bond[c.members.front()];  // the lowest of the group
      std::vector<const RunData*> g;
      for (std::size_t i : c.members) g.push_back(runs[i]);
      sort_runs(g);
      body += fmt::format("<h3>Bo ≈ {:.4g}, V = {:g} m/s</h3>\n", bo, v);
      body += "<div class=\"row\">\n";
      body +=
          rep.figure(fmt::format("equal_bo_V{:g}_Bo{:.4g}_area", v, bo),
                     area_plot(g, fmt::format("A/A0 at Bo ≈ {:.4g}, V = {:g} m/s", bo, v), nullptr),
                     fmt::format("A/A0 of the runs at Bo ≈ {:.4g} (paper Fig. 7).", bo));
      body += "</div>\n<div class=\"row\">\n";
      for (const RunData* r : g) body += phi_slot(rep, r);
      body += "</div>\n<div class=\"row\">\n";
      for (const RunData* r : g) body += snapshot_slot(rep, r);
      body += "</div>\n";
    }
  }
  if (groups == 0) {
    body += fmt::format(
        "<p class=\"missing\">Not available: no two runs of this study at the same V have the same "
        "Bo (to {:g} %) with different (γ, ρp), so there is nothing to compare. A study with "
        "[[sweep.point]] entries or rho_p = [2000, 850] in a bond sweep makes such pairs "
        "(configs/studies/bond_collapse.toml).</p>\n",
        100 * kEqualBoTolerance);
    rep.note_missing("equal-Bo comparison: no runs with equal Bo and different (γ, ρp)");
  }
  return body;
}

// A bootstrap interval "[lo, hi]" (hi may be ∞), or why there is none.
std::string interval_text(const BondBootstrap& b, double lo, double hi, int digits = 4) {
  if (!b.has_interval)
    return fmt::format("<span class=\"missing\">(no interval: {})</span>", html_escape(b.why));
  auto end = [&](double x) {
    return std::isinf(x) ? std::string(x > 0 ? "∞" : "−∞") : num(x, digits);
  };
  return fmt::format("[{}, {}]", end(lo), end(hi));
}

// One row of a fit table: V, the fit, the runs and points behind it, cells, φ0, Bo_c with their
// bootstrap intervals, the paper's values and the residual rms; or why there is no fit.
std::string fit_row(double v, const std::string& kind, const std::vector<FitRun>& runs, bool fixed,
                    const std::string& paper_cell, Report& rep, const BondBootstrap** fitted,
                    BondBootstrap& keep, std::string& error) {
  std::size_t cells = 0, with = 0;
  for (const FitRun& r : runs) cells += r.bo_local.size(), with += !r.bo_local.empty();
  try {
    keep = fit_bond_bootstrap(runs, fixed, kPaperPhi0);
    *fitted = &keep;
    const BondBootstrap& b = keep;
    const BondFit& f = b.fit;
    return fmt::format(
        "<tr><td>{:g}</td><td>{}</td><td>{} ({} points)</td><td>{}</td><td>{}</td><td>{} {}</td>"
        "<td>{}</td><td>{:.2f}</td><td>{}</td></tr>\n",
        v, kind, b.runs, b.points, f.n,
        fixed ? fmt::format("{:.4f} (fixed)", f.phi0)
              : fmt::format("{:.4f} {}", f.phi0,
                            b.has_interval
                                ? interval_text(b, b.phi0_lo, b.phi0_hi)
                                : std::string("<span class=\"missing\">(no interval)</span>")),
        num(f.bo_c), interval_text(b, b.bo_c_lo, b.bo_c_hi), paper_cell, kPaperPhi0,
        num(f.residual_rms, 3));
  } catch (const std::invalid_argument& e) {
    *fitted = nullptr;
    error = e.what();
    rep.note_missing(fmt::format("Bo_c fit ({}) at V = {:g} m/s: {}", kind, v, e.what()));
    return fmt::format(
        "<tr><td>{:g}</td><td>{}</td><td>{}</td><td>{}</td><td colspan=\"2\" class=\"missing\">no "
        "fit: {}</td><td>{}</td><td>{:.2f}</td><td>—</td></tr>\n",
        v, kind, with, cells, html_escape(e.what()), paper_cell, kPaperPhi0);
  }
}

// φ against Bo_loc of the bulk band cells at one V, both fits of eq. 9 and the paper's line; the
// fits' rows go to `fit_rows`, those of the paper's selection (every band cell) to `paper_rows`.
std::string fit_figure(Report& rep, double v, const std::vector<const RunData*>& runs,
                       std::string& fit_rows, std::string& paper_rows) {
  std::vector<FitRun> bulk_runs, all_runs;
  std::size_t n_pairs = 0;
  plot::XYPlot p;
  p.title = fmt::format("φ against Bo_loc, the band's bulk cells, V = {:g} m/s", v);
  p.x_label = "Bo_loc";
  p.y_label = "φ";
  const LabelContext lc = label_context(runs);
  std::size_t k = 0;
  double x_hi = 0, y_lo = kPaperPhi0, y_hi = kPaperPhi0;
  for (const RunData* r : runs) {
    if (!r->has_fields) {
      p.notes.push_back(fmt::format("not drawn: {}: {}", run_label(*r, lc), r->why_no_fields()));
      continue;
    }
    plot::Curve c;
    c.label = fmt::format("{} ({} cells)", run_label(*r, lc), r->pair_bo.size());
    c.style = plot::Curve::Style::points;
    c.width_px = 2.8;
    c.color = plot::series_color(k++);
    FitRun fr{r->run.id, r->point, {}, {}};
    for (std::size_t i = 0; i < r->pair_bo.size(); ++i) {
      if (!std::isfinite(r->pair_bo[i]) || !std::isfinite(r->pair_phi[i])) continue;
      c.x.push_back(r->pair_bo[i]);
      c.y.push_back(r->pair_phi[i]);
      fr.bo_local.push_back(r->pair_bo[i]);
      fr.phi.push_back(r->pair_phi[i]);
      x_hi = std::max(x_hi, r->pair_bo[i]);
      y_lo = std::min(y_lo, r->pair_phi[i]);
      y_hi = std::max(y_hi, r->pair_phi[i]);
    }
    n_pairs += fr.bo_local.size();
    bulk_runs.push_back(std::move(fr));
    all_runs.push_back({r->run.id, r->point, r->all_bo, r->all_phi});
    if (r->bulk.empty())
      p.notes.push_back(fmt::format("no bulk: {}: {}", run_label(*r, lc), r->bulk_why));
    p.curves.push_back(std::move(c));
  }
  if (x_hi <= 0) x_hi = 1;
  p.x_range = plot::Range{0, 1.05 * x_hi};
  p.y_range = plot::Range{y_lo - 0.04 * (y_hi - y_lo + 0.05), y_hi + 0.04 * (y_hi - y_lo + 0.05)};
  auto line = [&](const std::string& label, double phi0, double slope, Rgb color, bool dashed) {
    plot::Curve c;
    c.label = label;
    c.x = {0, 1.05 * x_hi};
    c.y = {phi0, phi0 + slope * 1.05 * x_hi};
    c.color = color;
    c.style = dashed ? plot::Curve::Style::dashed : plot::Curve::Style::line;
    p.curves.push_back(std::move(c));
  };
  const std::optional<double> paper = paper_bo_c(v);
  const std::string paper_cell = paper ? fmt::format("{:.2f}", *paper) : "—";
  for (const bool fixed : {false, true}) {
    const std::string kind = fixed ? fmt::format("φ0 fixed at {:.2f}", kPaperPhi0) : "φ0 free";
    const BondBootstrap* b = nullptr;
    BondBootstrap keep;
    std::string error;
    fit_rows += fit_row(v, kind, bulk_runs, fixed, paper_cell, rep, &b, keep, error);
    if (b) {
      line(fmt::format("fit, {}: Bo_c = {:.4g} ({} runs)", kind, b->fit.bo_c, b->runs), b->fit.phi0,
           b->fit.slope, Rgb{0, 0, 0}, fixed);
    } else {
      p.notes.push_back(fmt::format("no fit ({}): {}", kind, error));
    }
    BondBootstrap keep_all;
    paper_rows += fit_row(v, "every band cell, " + kind, all_runs, fixed, paper_cell, rep, &b,
                          keep_all, error);
  }
  if (paper)
    line(fmt::format("paper: Bo_c = {:.2f}", *paper), kPaperPhi0, -kPaperPhi0 / *paper,
         Rgb{150, 150, 150}, false);
  p.height = 440 + 16.0 * static_cast<double>(p.notes.size());
  p.width = 860;
  return rep.figure(fmt::format("phi_bo_V{:g}", v), plot::render(p),
                    fmt::format("φ against Bo_loc of the band's bulk cells at V = {:g} m/s ({}), "
                                "{} points from {} runs.",
                                v, paper_figure(v, "10a", "10b"), n_pairs, bulk_runs.size()));
}

std::string fit_section(Report& rep, const StudyRuns& s) {
  std::string body =
      heading("fit", "φ against the local Bond number, critical Bo_c (paper Fig. 10, eq. 9)");
  const BootstrapOptions bo;
  body += fmt::format(
      "<p>Each point is one cell of a run's last field window that is in the shear band and in "
      "its bulk (dashed on the φ maps: at least {:g} d_p above the glued floor, at least {:g} d_p "
      "below the surface, at least {:g} d_p from the side walls' glued layers), with its local "
      "Bond number Bo_loc = F_max / (p ⟨d⟩²) and its φ. The "
      "cells are chosen by geometry only: the φ &lt; 0.75 × median drop of earlier versions, which "
      "removed the most dilated cells and so flattened the slope, is gone. Fitted to all points at "
      "one V: φ = φ0 (1 − Bo_loc / Bo_c) with φ0 free (solid black, least squares φ = a + b "
      "Bo_loc) and with φ0 fixed at {:.2f} (dashed black, through φ0 at Bo_loc = 0); grey: the "
      "paper's line (φ0 = {:.2f}, Bo_c = 80.58 at V = 0.016 m/s, 159.11 at 0.16 m/s).</p>\n"
      "<p>Intervals: {:g} % expanded percentile intervals of a bootstrap over runs ({} resamples "
      "of whole runs, seed {}; study/analysis.hpp fit_bond_bootstrap): the cells of one run share "
      "its realisation, so the runs, not the cells, are the independent samples, and the table "
      "says how many runs (and points) each fit rests on. The percentiles are taken further out "
      "than 2.5 % and 97.5 % for few runs (Hesterberg 2015), where the plain percentile interval "
      "is too narrow. With fewer than {} runs there is no interval. An upper end ∞: φ did not fall "
      "with Bo_loc in more of the resamples than the interval's upper tail, so the data do not "
      "bound Bo_c from above. The least-squares intervals of the pooled cells (which treat "
      "neighbouring cells and the cells of one run as independent) are not shown: they are far too "
      "narrow.</p>\n",
      kBulkAboveFloorDp, kBulkBelowSurfaceDp, kBulkFromWallDp, kPaperPhi0, kPaperPhi0,
      100 * bo.level, bo.resamples, bo.seed, bo.min_units);
  std::string fit_rows, paper_rows;
  for (const auto& [v, runs] : s.speeds) body += fit_figure(rep, v, runs, fit_rows, paper_rows);
  const std::string header =
      "<tr><th>V (m/s)</th><th>fit</th><th>runs (points)</th><th>cells</th><th>φ0 [95 %]</th>"
      "<th>Bo_c [95 %]</th><th>paper Bo_c</th><th>paper φ0</th><th>residual rms</th></tr>\n";
  body += "<table>" + header + fit_rows + "</table>\n";
  body +=
      "<p>The paper's selection, every shear-band cell (the floor row and the partly filled "
      "surface cells included, where p → 0 makes Bo_loc diverge), for comparison:</p>\n<table>" +
      header + paper_rows + "</table>\n";
  return body;
}

// collapse_check (study/analysis.hpp) over the runs with a series, from collapse_inputs.
std::string collapse_section(Report& rep, const StudyRuns& s) {
  std::string body = heading("collapse", "Collapse at equal Bo: verdicts");
  const CollapseInputs in = study_collapse_inputs(s);
  const CollapseOptions opt;
  body += fmt::format(
      "<p>collapse_check (study/analysis.hpp) over the runs with a series. Runs at one V whose Bo "
      "agrees to {:g} % and that hold at least two different (γ, ρp) form a group (replicas of "
      "one material are not a group; Bo = 0 gets no verdict). Observables per run: the stationary "
      "A/A0 (mean over the last quarter of the shear time) and band φ (the mean over the band's "
      "bulk cells). Replicas of a point (runs that differ only in their seed) are the noise: the "
      "group's points are compared by a one-way analysis of variance over their replicas, the "
      "group against the nearest other Bo and against Bo = 0 by Welch's t test, each at p &lt; "
      "{:g} / (observables measured). Three answers: <b>collapse</b> when the points agree AND "
      "the group differs significantly from both its neighbouring Bo and Bo = 0 (so that the "
      "agreement is not the absence of any signal); <b>no collapse</b> when the points differ "
      "significantly; <b>inconclusive</b> when a run is not stationary (stop_when_stationary, or "
      "at least {} samples in the last quarter without a significant drift), a point has fewer "
      "than {} replicas, or there is no significant signal.</p>\n",
      100 * opt.rel_tol, opt.alpha, kMinStationarySamples, opt.min_replicas);
  try {
    const std::vector<CollapseVerdict> verdicts = collapse_check(in.runs, opt);
    if (verdicts.empty()) {
      body +=
          "<p class=\"missing\">No verdict: no Bo &gt; 0 at one V has runs of two or more "
          "different (γ, ρp), so nothing can collapse or fail to.</p>\n";
      rep.note_missing("collapse check: no Bo > 0 with two or more (γ, ρp) at one V");
    } else {
      body +=
          "<table><tr><th>V (m/s)</th><th>Bo</th><th>points (runs)</th><th>compared with</th>"
          "<th>numbers</th><th>verdict</th><th>reason</th></tr>\n";
      for (const CollapseVerdict& c : verdicts) {
        std::string points;
        for (std::size_t p = 0; p < c.points.size(); ++p) {
          std::size_t n = 0;
          for (const CollapseObservable& o : c.observables) n = std::max(n, o.points[p].n);
          points +=
              fmt::format("{}{} ({})", points.empty() ? "" : "<br>", html_escape(c.points[p]), n);
        }
        const std::string against = fmt::format(
            "{}<br>{}",
            std::isfinite(c.neighbour_bond)
                ? fmt::format("Bo {:.4g} ({} runs)", c.neighbour_bond, c.neighbour_ids.size())
                : std::string("no other Bo &gt; 0"),
            c.has_dry ? fmt::format("Bo 0 ({} runs)", c.dry_ids.size())
                      : std::string("no Bo = 0 run"));
        std::string numbers;
        for (const CollapseObservable& o : c.observables) {
          std::string means;
          for (const ReplicaMean& m : o.points)
            means += fmt::format("{}{}", means.empty() ? "" : ", ",
                                 m.has_interval()
                                     ? fmt::format("{} [{}, {}]", num(m.mean), num(m.lo), num(m.hi))
                                 : m.n == 1 ? num(m.mean) + " (1 run: no interval)"
                                            : std::string("none"));
          numbers += fmt::format(
              "{}<b>{}</b>: {}; within p = {}; Δ to Bo {} = {} (p = {}); Δ to Bo 0 = {} (p = {})",
              numbers.empty() ? "" : "<br>", html_escape(o.name), means, num(o.within_p, 2),
              num(c.neighbour_bond), num(o.neighbour_diff, 3), num(o.neighbour_p, 2),
              num(o.dry_diff, 3), num(o.dry_p, 2));
        }
        const char* css = c.answer == CollapseAnswer::collapse      ? "pass"
                          : c.answer == CollapseAnswer::no_collapse ? "fail"
                                                                    : "missing";
        body += fmt::format(
            "<tr><td>{:g}</td><td>{:.4g}</td><td>{}</td><td>{}</td><td>{}</td><td "
            "class=\"{}\">{}</td>"
            "<td>{}</td></tr>\n",
            c.v_shear, c.bond, points, against, numbers, css, collapse_answer_name(c.answer),
            html_escape(c.reason));
      }
      body += "</table>\n";
    }
  } catch (const std::invalid_argument& e) {
    body += fmt::format("<p class=\"missing\">No verdict: {}</p>\n", html_escape(e.what()));
    rep.note_missing(fmt::format("collapse check: {}", e.what()));
  }
  for (const auto& l : in.left_out) {
    body += fmt::format("<p class=\"missing\">Left out of the check: {}</p>\n", html_escape(l));
    rep.note_missing("collapse check: left out " + l);
  }
  return body;
}

// The points of the study (replicas of one point: runs that differ only in their seed), with
// the mean of each observable over the point's done runs and its 95 % t interval; a single run
// has a value without an interval, and the table says so.
std::string point_table_section(const StudyRuns& s) {
  std::string body = heading("points", "Points: means over replicas");
  body +=
      "<p>One row per point; the replicas of a point are its runs that differ only in their seed "
      "(study/analysis.hpp replica_point_key). Each value is the mean over the point's done runs "
      "with its 95 % t interval from their spread (mean ± t(0.975, n − 1) sd/√n); the "
      "run-to-run spread is the noise of every comparison in this report. A point with one run "
      "has a value and no interval: one run says nothing about that noise.</p>\n";
  static const std::vector<std::pair<const char*, const char*>> keys{
      {"A_over_A0_stationary", "A/A0 stationary"},
      {"band_phi", "band φ (bulk)"},
      {"band_bo_local", "band Bo_loc (median)"},
      {"heave_dp", "heave (d_p)"},
      {"heap_dp", "heap (d_p)"},
      {"band_width_max_dp", "W max (d_p)"}};
  std::vector<std::string> point_keys;
  for (const RunData* r : s.all) point_keys.push_back(r->point);
  std::string head =
      "<tr><th>Bo</th><th>γ (N/m)</th><th>ρp (kg/m³)</th><th>V (m/s)</th><th>runs done</th>";
  for (const auto& [k, label] : keys) head += fmt::format("<th>{} [95 %]</th>", label);
  body += "<table>" + head + "</tr>\n";
  for (const std::vector<std::size_t>& g : group_by_key(point_keys)) {
    const RunData& first = *s.all[g.front()];
    std::size_t done = 0;
    for (std::size_t i : g) done += s.all[i]->done();
    std::string row = fmt::format(
        "<tr><td>{:.4g}</td><td>{:g}</td><td>{:g}</td><td>{:g}</td><td>{} of {}</td>",
        first.run.bond, first.run.gamma, first.run.rho_p, first.run.v_shear, done, g.size());
    for (const auto& [k, label] : keys) {
      std::vector<double> x;
      for (std::size_t i : g) {
        if (!s.all[i]->done()) continue;
        const auto it = s.all[i]->results.find(k);
        if (it != s.all[i]->results.end()) x.push_back(it->second);
      }
      const ReplicaMean m = replica_mean(x);
      row += m.has_interval() ? fmt::format("<td>{} [{}, {}] (n {})</td>", num(m.mean), num(m.lo),
                                            num(m.hi), m.n)
             : m.n == 1
                 ? fmt::format("<td>{} <span class=\"missing\">(1 run: no interval)</span></td>",
                               num(m.mean))
                 : std::string("<td>—</td>");
    }
    body += row + "</tr>\n";
  }
  body += "</table>\n";
  return body;
}

// One row per run, in study and point order, with the swept scene keys of the studies (their
// scene columns) a column each after V.
std::string run_table_section(const StudyRuns& s, const Catalogue& cat) {
  std::string body = heading("runs", "Runs");
  std::vector<std::string> scene_keys;
  for (const std::string& st : s.studies) {
    const std::vector<std::string> own = cat.study(st)->scene_keys;
    for (const std::string& k : own)
      if (std::find(scene_keys.begin(), scene_keys.end(), k) == scene_keys.end()) scene_keys.push_back(k);
  }
  std::string scene_th;
  for (const std::string& k : scene_keys) scene_th += fmt::format("<th><code>{}</code></th>", html_escape(k));
  body += "<table><tr><th>id</th><th>Bo</th><th>γ (N/m)</th><th>ρp (kg/m³)</th><th>V (m/s)</th>" +
          scene_th +
          "<th>status</th><th>simulated shear time (s)</th><th>wall time "
          "(s)</th><th>particle-steps/s</th>"
          "<th>A/A0 stationary</th><th>band φ (bulk)</th><th>data</th></tr>\n";
  for (const RunData& d : s.data) {
    auto res = [&](const char* key) {
      const auto it = d.results.find(key);
      return it == d.results.end() ? kNaN : it->second;
    };
    const double shear_time = d.done() ? res("shear_time") : d.run.sim_time;
    const double wall = d.run.wall_seconds > 0 ? d.run.wall_seconds : res("wall_seconds");
    std::string have;
    auto flag = [&](const char* name, bool b) {
      have += fmt::format("{}{}{}", have.empty() ? "" : " ", b ? "" : "no ", name);
    };
    flag("series", d.has_series);
    flag("fields", d.has_fields);
    flag("snapshots", !d.snapshots.empty());
    std::string status = html_escape(d.run.status);
    if (!d.run.failure.empty()) status += ": " + html_escape(d.run.failure);
    // A bed stopped by max_duration before it was at rest (PHYSICS.md §3): its shear started
    // from a compacting bed, so its A/A0 is suspect.
    const bool unsettled = d.done() && res("deposition_settled") == 0;
    if (unsettled) status += " <span class=\"fail\">deposition not settled</span>";
    std::string scene_td;
    for (const std::string& k : scene_keys) {
      const auto it = d.run.scene.find(k);
      scene_td += fmt::format("<td>{}</td>", it == d.run.scene.end() ? "—" : html_escape(it->second));
    }
    body += fmt::format(
        "<tr><td><code>{}</code></td><td>{:.4g}</td><td>{:g}</td><td>{:g}</td><td>{:g}</td>{}<td "
        "class=\"{}\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></"
        "tr>\n",
        html_escape(d.run.id), d.run.bond, d.run.gamma, d.run.rho_p, d.run.v_shear, scene_td,
        d.done() ? "pass" : "missing", status, num(shear_time), num(wall, 3),
        num(res("particle_steps_per_second"), 3), num(res("A_over_A0_stationary"), 5),
        num(res("band_phi"), 4), d.done() ? have : "—");
  }
  body += "</table>\n";
  return body;
}

std::string provenance_section(const StudyRuns& s, const Catalogue& cat, const std::string& dir) {
  std::string body = heading("provenance", "Provenance");
  std::set<std::string> hosts, builds;
  for (const RunData& d : s.data) {
    if (!d.run.host.empty()) hosts.insert(d.run.host);
    for (const CatalogueAttempt& a : cat.attempts(d.run.id))
      if (!a.host.empty()) hosts.insert(a.host);
    if (!d.run.wetdem_version.empty())
      builds.insert(fmt::format("wetdem {} (git {})", d.run.wetdem_version, d.run.git_commit));
  }
  auto joined = [](const std::set<std::string>& set) {
    std::string out;
    for (const auto& x : set) out += (out.empty() ? "" : ", ") + html_escape(x);
    return out.empty() ? std::string("—") : out;
  };
  body += fmt::format(
      "<table><tr><th>report written by</th><td>wetdem {} (git {}) on {} at {}</td></tr>\n"
      "<tr><th>runs computed by</th><td>{}</td></tr>\n<tr><th>run hosts</th><td>{}</td></tr>\n"
      "<tr><th>study directory</th><td><code>{}</code></td></tr></table>\n",
      html_escape(kVersion), html_escape(kGitCommit), html_escape(host_name()), utc_now(), joined(builds),
      joined(hosts), html_escape(fs::absolute(dir).lexically_normal().string()));
  for (const std::string& name : s.studies) {
    const auto st = cat.study(name);
    if (!st) continue;
    body += fmt::format(
        "<h3>Study {}</h3>\n<p>File <code>{}</code>, registered {}, updated {}. "
        "{}</p>\n<pre>{}</pre>\n",
        html_escape(st->name), html_escape(st->file), html_escape(st->created),
        html_escape(st->updated), html_escape(st->convention), html_escape(st->text));
  }
  return body;
}

// The page's head: style, title, the run counts, the contents and the missing data the sections
// found.
std::string page_head(const StudyRuns& s, const ReportOutcome& out) {
  std::string study_names;
  for (const auto& name : s.studies) study_names += (study_names.empty() ? "" : ", ") + name;
  std::map<std::string, int> by_status;
  for (const RunData& d : s.data) ++by_status[d.run.status];
  std::string counts;
  for (const auto& [st, n] : by_status)
    counts += fmt::format("{}{} {}", counts.empty() ? "" : ", ", n, st);
  std::string head = fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      "<title>wetdem study report: {0}</title>\n<style>\n"
      "body {{ font-family: sans-serif; margin: 1.5em auto; max-width: 1500px; padding: 0 1em; "
      "color: #222; }}\n"
      "h2 {{ border-bottom: 1px solid #ccc; margin-top: 2em; }}\n"
      "figure {{ display: inline-block; vertical-align: top; margin: 0.5em; width: min-content; "
      "}}\n"
      "figure svg {{ height: auto; }}\n"
      "figure.snapshot svg {{ width: 620px; }}\n"
      "figcaption {{ font-size: 0.9em; }}\n"
      ".row {{ display: flex; flex-wrap: wrap; align-items: flex-start; }}\n"
      ".placeholder {{ display: inline-block; margin: 0.5em; padding: 2em; width: 420px; "
      "border: 2px dashed #c33; color: #a00; background: #fff6f6; }}\n"
      ".missing {{ color: #a00; }} .fail {{ color: #a00; font-weight: bold; }} "
      ".pass {{ color: #070; }}\n"
      "table {{ border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }}\n"
      "td, th {{ border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: left; vertical-align: "
      "top; }}\n"
      "pre {{ background: #f6f6f6; padding: 0.8em; overflow-x: auto; }}\n"
      ".files {{ color: #666; }}\n"
      "</style>\n</head>\n<body>\n<h1>Study report: {0}</h1>\n"
      "<p>Reproducing Rahim, Pöschel and Roy, <i>Dilatancy-induced surface deformation in dense "
      "cohesive granular media</i>. {1} runs ({2}). Every figure is inline; each is also a "
      "separate "
      "SVG{3} file next to this page.</p>\n",
      html_escape(study_names), s.data.size(), html_escape(counts),
      out.png_note.empty() ? " and PNG" : "");
  if (!out.png_note.empty())
    head += fmt::format("<p class=\"missing\">{}</p>\n", html_escape(out.png_note));
  head +=
      "<p>Contents: <a href=\"#findings\">findings</a> · <a href=\"#area\">A/A0</a> · <a href=\"#phi\">φ maps</a> · <a "
      "href=\"#regime\">regime</a> · <a "
      "href=\"#snapshots\">snapshots</a> · <a href=\"#equal-bo\">equal Bo</a> · <a "
      "href=\"#fit\">Bo_c "
      "fit</a> · <a href=\"#collapse\">collapse</a> · <a href=\"#points\">points</a> · <a "
      "href=\"#runs\">runs</a> · <a "
      "href=\"#provenance\">provenance</a></p>\n";
  head += "<h2 id=\"missing\">Missing data</h2>\n";
  if (out.missing.empty()) {
    head +=
        "<p>Nothing is missing: every run is done and has its series, fields and snapshots.</p>\n";
  } else {
    head += "<ul class=\"missing\">\n";
    for (const auto& m : out.missing) head += "<li>" + html_escape(m) + "</li>\n";
    head += "</ul>\n";
  }
  return head;
}

// The studies of the report: all of the catalogue's, or the one asked for.
std::vector<std::string> report_studies(const Catalogue& cat, const ReportOptions& o) {
  std::vector<std::string> studies = cat.studies();
  if (o.study.empty()) return studies;
  if (std::find(studies.begin(), studies.end(), o.study) == studies.end()) {
    std::string known;
    for (const auto& s : studies) known += (known.empty() ? "" : ", ") + s;
    throw std::runtime_error(fmt::format("{}: no study '{}' (the catalogue has: {})", o.dir,
                                         o.study, known.empty() ? "none" : known));
  }
  return {o.study};
}

}  // namespace

ReportOutcome write_study_report(const ReportOptions& o) {
  const fs::path catalogue_file = StudyDir(o.dir).catalogue();
  if (!fs::exists(catalogue_file))
    throw std::runtime_error(fmt::format("{}: no study catalogue (catalogue.sqlite) here", o.dir));
  const Catalogue cat = Catalogue::open(catalogue_file.string());
  std::vector<std::string> studies = report_studies(cat, o);
  const fs::path html_path =
      o.out.empty() ? fs::path(o.dir) / "report" / "report.html" : fs::path(o.out);
  const fs::path out_dir = html_path.has_parent_path() ? html_path.parent_path() : fs::path(".");
  fs::create_directories(out_dir);

  const StudyRuns runs = study_runs(o.dir, cat, std::move(studies));
  Report rep(out_dir.string(), o.png_converter);
  note_missing_data(rep, runs);
  const std::vector<Finding> findings = report_findings(runs);
  std::string body = findings_section(rep, findings);
  body += area_section(rep, runs);
  body += phi_section(rep, runs);
  body += regime_section(rep, runs);
  body += snapshot_section(rep, runs);
  body += equal_bo_section(rep, runs);
  body += fit_section(rep, runs);
  body += collapse_section(rep, runs);
  body += point_table_section(runs);
  body += run_table_section(runs, cat);
  body += provenance_section(runs, cat, o.dir);

  ReportOutcome& out = rep.outcome();
  out.png_note = rep.png_note();
  out.findings_csv = (out_dir / "findings.csv").string();
  write_file_atomic(out.findings_csv, findings_csv(findings));
  write_file_atomic(html_path.string(), page_head(runs, out) + body + "</body>\n</html>\n");
  out.html = html_path.string();
  return out;
}

}  // namespace wetdem
