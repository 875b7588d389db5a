#include "reports/regime_figures.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>

#include "reports/plot.hpp"
#include "reports/report.hpp"

namespace wetdem {
namespace {

std::string num(double v, int digits = 3) {
  return std::isfinite(v) ? fmt::format("{:.{}g}", v, digits) : std::string("—");
}
std::string with_se(double v, double se, int digits = 3) {
  if (!std::isfinite(v)) return "—";
  return std::isfinite(se) ? fmt::format("{} ± {}", num(v, digits), num(se, 2)) : num(v, digits);
}

// The set-up both figures share: title and axes, one colour per drawn run in legend order, the
// runs that cannot be drawn listed under the plot ("not drawn: label: why"), and the plot made
// taller for each line of notes. `why_not(run)` is the reason a run is not drawn (nullopt: drawn);
// `draw(run, analysis, colour, plot)` adds its curves (and notes of its own).
template <class WhyNot, class Draw>
plot::XYPlot regime_plot(const std::vector<RegimeRun>& runs, const std::string& title,
                         const std::string& x_label, const std::string& y_label, WhyNot why_not,
                         Draw draw) {
  plot::XYPlot p;
  p.title = title;
  p.x_label = x_label;
  p.y_label = y_label;
  std::size_t k = 0;
  for (const RegimeRun& r : runs) {
    if (const std::optional<std::string> why = why_not(r)) {
      p.notes.push_back(fmt::format("not drawn: {}: {}", r.label, *why));
      continue;
    }
    draw(r, *r.regime, plot::series_color(k++), p);
  }
  return p;
}

std::string rendered(plot::XYPlot& p) {
  p.height = 420 + 16.0 * static_cast<double>(p.notes.size());
  return plot::render(p);
}

}  // namespace

std::string band_width_plot(const std::vector<RegimeRun>& runs, const std::string& title) {
  double z_hi = 0, w_hi = kBlocksWidth;
  plot::XYPlot p = regime_plot(
      runs, title, "W / d_p (erf fit of v_x(y) at each height)", "z / d_p",
      [](const RegimeRun& r) -> std::optional<std::string> {
        if (!r.regime) return r.why;
        return std::nullopt;
      },
      [&](const RegimeRun& r, const RegimeAnalysis& a, Rgb color, plot::XYPlot& p) {
        plot::Curve c;
        c.label = fmt::format("{}: {}", r.label, regime_name(a.regime));
        c.color = color;
        for (const BandRowFit& f : a.rows) {
          z_hi = std::max(z_hi, f.z / a.d_p);
          if (!f.ok) continue;
          c.x.push_back(f.w / a.d_p);
          c.y.push_back(f.z / a.d_p);
          w_hi = std::max(w_hi, f.w / a.d_p);
          if (std::isfinite(f.w_se)) {  // ±1 se, unlabelled
            plot::Curve bar;
            bar.color = color;
            bar.width_px = 1.0;
            bar.x = {(f.w - f.w_se) / a.d_p, (f.w + f.w_se) / a.d_p};
            bar.y = {f.z / a.d_p, f.z / a.d_p};
            w_hi = std::max(w_hi, bar.x[1]);
            p.curves.push_back(std::move(bar));
          }
        }
        if (c.x.empty()) p.notes.push_back(fmt::format("no height fits: {}: {}", r.label, a.reason));
        p.curves.push_back(std::move(c));
      });
  plot::Curve t;
  t.label = fmt::format("W = {:g} d_p: blocks below it at every height", kBlocksWidth);
  t.style = plot::Curve::Style::dashed;
  t.color = Rgb{120, 120, 120};
  t.x = {kBlocksWidth, kBlocksWidth};
  t.y = {0, std::max(1.0, z_hi + 0.5)};
  p.curves.push_back(std::move(t));
  p.x_range = plot::Range{0, 1.05 * w_hi};
  p.y_range = plot::Range{0, std::max(1.0, z_hi + 0.5)};
  return rendered(p);
}

std::string surface_plot(const std::vector<RegimeRun>& runs, const std::string& title) {
  plot::XYPlot p = regime_plot(
      runs, title, "y / d_p", "z_surf / d_p",
      [](const RegimeRun& r) -> std::optional<std::string> {
        if (!r.regime) return r.why;
        if (r.regime->strip_y.empty()) return r.regime->heave.why;
        return std::nullopt;
      },
      [](const RegimeRun& r, const RegimeAnalysis& a, Rgb color, plot::XYPlot& p) {
        plot::Curve c;
        // The heave over the band strips and the heap of the central region beside it
        // (study/regime.hpp step 4): a narrow band in a notch of a heaped surface has them of
        // opposite signs.
        std::string surface;
        if (a.heave.ok) surface = fmt::format("heave {} d_p", num(a.heave.heave / a.d_p));
        if (a.heap.ok)
          surface +=
              fmt::format("{}heap {} d_p", surface.empty() ? "" : ", ", num(a.heap.heap / a.d_p));
        c.label = surface.empty() ? r.label : fmt::format("{}: {}", r.label, surface);
        c.color = color;
        for (std::size_t j = 0; j < a.strip_y.size(); ++j) {
          c.x.push_back(a.strip_y[j] / a.d_p);
          c.y.push_back(a.z_surf[j] / a.d_p);  // NaN (an empty strip) breaks the line
        }
        p.curves.push_back(std::move(c));
        if (a.top >= 0) {  // y_c of the top fitted height, on the curve at the nearest strip
          const double y_c = a.rows[static_cast<std::size_t>(a.top)].y_c;
          std::size_t near = 0;
          for (std::size_t j = 1; j < a.strip_y.size(); ++j)
            if (std::abs(a.strip_y[j] - y_c) < std::abs(a.strip_y[near] - y_c)) near = j;
          if (std::isfinite(a.z_surf[near])) {
            plot::Curve m;
            m.style = plot::Curve::Style::points;
            m.width_px = 4;
            m.color = color;
            m.x = {y_c / a.d_p};
            m.y = {a.z_surf[near] / a.d_p};
            p.curves.push_back(std::move(m));
          }
        }
        if (!a.heave.ok) p.notes.push_back(fmt::format("no heave: {}: {}", r.label, a.heave.why));
        if (!a.heap.ok) p.notes.push_back(fmt::format("no heap: {}: {}", r.label, a.heap.why));
      });
  p.width = 860;  // room for the notes' reasons
  return rendered(p);
}

std::string regime_table_header() {
  return "<tr><th>id</th><th>Bo</th><th>γ (N/m)</th><th>ρp (kg/m³)</th><th>V (m/s)</th>"
         "<th>heights fitted / in the bed</th><th>y_c − Ly/2 top (d_p)</th><th>W top (d_p)</th>"
         "<th>W mid (d_p)</th><th>W max (d_p)</th><th>halves / wall speed (A, B)</th>"
         "<th>heave (d_p)</th><th>heap (d_p)</th><th>regime</th><th>why</th></tr>\n";
}

std::string regime_table_row(const std::string& id_html, const std::string& params_cells,
                             const RegimeAnalysis* a, const std::string& why) {
  if (!a)
    return fmt::format(
        "<tr><td>{}</td>{}<td colspan=\"10\" class=\"missing\">not measured: {}</td></tr>\n",
        id_html, params_cells, html_escape(why));
  const double d = a->d_p;
  auto at = [&](int i, bool centre) {
    if (i < 0) return std::string("—");
    const BandRowFit& f = a->rows[static_cast<std::size_t>(i)];
    const std::string v = centre ? with_se((f.y_c - a->split) / d, f.y_c_se / d)
                                 : with_se(f.w / d, f.w_se / d);
    return fmt::format("{} <span class=\"files\">(z = {:.3g})</span>", v, f.z / d);
  };
  const char* cls = a->regime == Regime::blocks ? "fail" : a->regime == Regime::band ? "pass" : "missing";
  return fmt::format(
      "<tr><td>{}</td>{}<td>{} / {}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}, "
      "{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td><td>{}</td></tr>\n",
      id_html, params_cells, a->fitted_rows, a->bed_rows, at(a->top, true), at(a->top, false),
      at(a->mid, false), num(a->w_max / d), num(a->half_a), num(a->half_b),
      a->heave.ok ? with_se(a->heave.heave / d, a->heave.se / d)
                  : fmt::format("— <span class=\"files\">({})</span>", html_escape(a->heave.why)),
      a->heap.ok ? with_se(a->heap.heap / d, a->heap.se / d)
                 : fmt::format("— <span class=\"files\">({})</span>", html_escape(a->heap.why)),
      cls, regime_name(a->regime), html_escape(a->reason));
}

}  // namespace wetdem
