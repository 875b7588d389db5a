#include "reports/plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

namespace wetdem::plot {

Ticks nice_ticks(double lo, double hi, int target) {
  if (lo > hi) std::swap(lo, hi);
  Ticks t;
  if (!std::isfinite(lo) || !std::isfinite(hi)) return t;
  if (hi == lo) {
    t.step = lo != 0 ? std::pow(10.0, std::floor(std::log10(std::abs(lo)))) : 1.0;
    t.values = {lo};
    return t;
  }
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / mag;
  t.step = (norm < 1.5 ? 1.0 : norm < 3.0 ? 2.0 : norm < 7.0 ? 5.0 : 10.0) * mag;
  // A tick within a millionth of a step of an end still counts (0.1 + 0.2 must reach 0.3).
  const double eps = 1e-6;
  const auto k0 = static_cast<long long>(std::ceil(lo / t.step - eps));
  const auto k1 = static_cast<long long>(std::floor(hi / t.step + eps));
  for (long long k = k0; k <= k1; ++k) {
    const double v = static_cast<double>(k) * t.step;
    t.values.push_back(std::abs(v) < 1e-12 * t.step ? 0.0 : v);
  }
  return t;
}

std::string tick_label(double value, double step) {
  int decimals = 0;
  if (step > 0 && std::isfinite(step))
    decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  std::string s = fmt::format("{:.{}f}", value, decimals);
  if (s.find_first_not_of("-0.") == std::string::npos && s.front() == '-') s.erase(0, 1);
  return s;
}

Rgb viridis(double u) {
  // viridisLite::viridis(9): #440154 #472D7B #3B528B #2C728E #21908C #27AD81 #5DC863 #AADC32
  // #FDE725
  static constexpr std::array<Rgb, 9> kAnchors{{{68, 1, 84},
                                                {71, 45, 123},
                                                {59, 82, 139},
                                                {44, 114, 142},
                                                {33, 144, 140},
                                                {39, 173, 129},
                                                {93, 200, 99},
                                                {170, 220, 50},
                                                {253, 231, 37}}};
  if (!(u > 0)) u = 0;  // NaN to the bottom end; callers draw NaN as empty first
  u = std::min(u, 1.0);
  const double p = u * (kAnchors.size() - 1);
  const auto i = std::min(static_cast<std::size_t>(p), kAnchors.size() - 2);
  const double f = p - static_cast<double>(i);
  auto mix = [f](int a, int b) { return static_cast<int>(std::lround(a + (b - a) * f)); };
  const Rgb& a = kAnchors[i];
  const Rgb& b = kAnchors[i + 1];
  return {mix(a.r, b.r), mix(a.g, b.g), mix(a.b, b.b)};
}

Rgb sequential_color(double value, double lo, double hi) {
  return viridis(hi > lo ? (value - lo) / (hi - lo) : 0.5);
}

Rgb series_color(std::size_t i) {
  static constexpr std::array<Rgb, 10> kTableau10{{{78, 121, 167},
                                                   {242, 142, 43},
                                                   {225, 87, 89},
                                                   {118, 183, 178},
                                                   {89, 161, 79},
                                                   {237, 201, 72},
                                                   {176, 122, 161},
                                                   {255, 157, 167},
                                                   {156, 117, 95},
                                                   {186, 176, 172}}};
  return kTableau10[i % kTableau10.size()];
}

namespace {

constexpr Rgb kGrid{232, 232, 232};
constexpr Rgb kBlack{0, 0, 0};

// The lines of a title ("a\nb"); none for an empty one.
std::vector<std::string> lines(const std::string& s) {
  std::vector<std::string> out;
  if (s.empty()) return out;
  std::size_t at = 0;
  for (std::size_t nl = s.find('\n'); nl != std::string::npos; nl = s.find('\n', at)) {
    out.push_back(s.substr(at, nl - at));
    at = nl + 1;
  }
  out.push_back(s.substr(at));
  return out;
}

// Characters, not bytes: UTF-8 continuation bytes do not count (γ, φ, ρ are two bytes each).
std::size_t text_length(const std::string& s) {
  return static_cast<std::size_t>(std::count_if(
      s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}

Range padded(double lo, double hi) {
  if (!(lo <= hi)) return {0, 1};  // no finite data
  if (hi == lo) {
    const double d = lo != 0 ? 0.05 * std::abs(lo) : 0.5;
    return {lo - d, hi + d};
  }
  const double pad = 0.04 * (hi - lo);
  return {lo - pad, hi + pad};
}

Range data_range(const XYPlot& p, bool x_axis) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Curve& c : p.curves)
    for (std::size_t i = 0; i < std::min(c.x.size(), c.y.size()); ++i) {
      if (!std::isfinite(c.x[i]) || !std::isfinite(c.y[i])) continue;
      const double v = x_axis ? c.x[i] : c.y[i];
      lo = std::min(lo, v), hi = std::max(hi, v);
    }
  return padded(lo, hi);
}

}  // namespace

Range x_range_of(const XYPlot& p) { return p.x_range ? *p.x_range : data_range(p, true); }
Range y_range_of(const XYPlot& p) { return p.y_range ? *p.y_range : data_range(p, false); }

std::string render(const XYPlot& p) {
  // The legend is as wide as its longest label (about 0.6 em per character of 12 px text).
  std::size_t longest = 0;
  for (const Curve& c : p.curves) longest = std::max(longest, text_length(c.label));
  const double right = longest > 0 ? std::min(420.0, 50 + 7.0 * static_cast<double>(longest)) : 24;
  const std::vector<std::string> title = lines(p.title);
  const double left = 76, top = 16 + 18.0 * static_cast<double>(title.size());
  const double bottom = 58 + 16.0 * static_cast<double>(p.notes.size());
  const double pw = p.width - left - right, ph = p.height - top - bottom;
  const Range xr = x_range_of(p), yr = y_range_of(p);
  auto sx = [&](double x) { return left + (x - xr.lo) / (xr.hi - xr.lo) * pw; };
  auto sy = [&](double y) { return top + ph - (y - yr.lo) / (yr.hi - yr.lo) * ph; };

  SvgCanvas svg(p.width, p.height);
  for (std::size_t i = 0; i < title.size(); ++i)
    svg.text(left, 22 + 18.0 * static_cast<double>(i), title[i], 14);
  const Ticks xt = nice_ticks(xr.lo, xr.hi, 6), yt = nice_ticks(yr.lo, yr.hi, 5);
  for (double v : xt.values) {
    svg.line(sx(v), top, sx(v), top + ph, Stroke{kGrid, 1.0, ""});
    svg.line(sx(v), top + ph, sx(v), top + ph + 5, 1.0);
    svg.text(sx(v), top + ph + 19, tick_label(v, xt.step), 12, "middle");
  }
  for (double v : yt.values) {
    svg.line(left, sy(v), left + pw, sy(v), Stroke{kGrid, 1.0, ""});
    svg.line(left - 5, sy(v), left, sy(v), 1.0);
    svg.text(left - 8, sy(v) + 4, tick_label(v, yt.step), 12, "end");
  }
  svg.text(left + pw / 2, top + ph + 40, p.x_label, 13, "middle");
  svg.text(18, top + ph / 2, p.y_label, 13, "middle", -90);

  svg.begin_clip(left, top, pw, ph);
  for (const Curve& c : p.curves) {
    const std::size_t n = std::min(c.x.size(), c.y.size());
    if (c.style == Curve::Style::points) {
      for (std::size_t i = 0; i < n; ++i)
        if (std::isfinite(c.x[i]) && std::isfinite(c.y[i]))
          svg.circle(sx(c.x[i]), sy(c.y[i]), c.width_px, c.color);
      continue;
    }
    const Stroke stroke{c.color, c.width_px, c.style == Curve::Style::dashed ? "7 4" : ""};
    std::vector<std::pair<double, double>> run;
    for (std::size_t i = 0; i <= n; ++i) {
      if (i < n && std::isfinite(c.x[i]) && std::isfinite(c.y[i])) {
        run.emplace_back(sx(c.x[i]), sy(c.y[i]));
        continue;
      }
      svg.polyline(run, stroke);
      run.clear();
    }
  }
  svg.end_clip();
  svg.rect_outline(left, top, pw, ph, Stroke{kBlack, 1.0, ""});

  if (longest > 0) {
    const double x0 = left + pw + 14;
    double y = top + 10;
    for (const Curve& c : p.curves) {
      if (c.label.empty()) continue;
      if (c.style == Curve::Style::points)
        svg.circle(x0 + 12, y, std::max(2.5, c.width_px), c.color);
      else
        svg.line(x0, y, x0 + 24, y,
                 Stroke{c.color, c.width_px, c.style == Curve::Style::dashed ? "7 4" : ""});
      svg.text(x0 + 30, y + 4, c.label, 12);
      y += 18;
    }
  }
  for (std::size_t i = 0; i < p.notes.size(); ++i)
    svg.text(left, top + ph + 60 + 16.0 * static_cast<double>(i), p.notes[i], 12);
  return svg.str();
}

Rgb cell_color(const HeatMap& m, double value) {
  if (!std::isfinite(value) || value < m.empty_below) return kEmptyColor;
  return m.color(value, m.lo, m.hi);
}

std::string render(const HeatMap& m) {
  const std::size_t nx = m.x.size(), ny = m.y.size();
  const double dx = nx > 1 ? m.x[1] - m.x[0] : 1.0, dy = ny > 1 ? m.y[1] - m.y[0] : 1.0;
  const double x0 = nx ? m.x.front() - dx / 2 : 0, x1 = nx ? m.x.back() + dx / 2 : 1;
  const double y0 = ny ? m.y.front() - dy / 2 : 0, y1 = ny ? m.y.back() + dy / 2 : 1;
  const double s = std::min(m.max_width / (x1 - x0), m.max_height / (y1 - y0));
  const double cw = s * (x1 - x0), ch = s * (y1 - y0);
  const std::vector<std::string> title = lines(m.title);
  const double left = 64, top = 16 + 18.0 * static_cast<double>(title.size());
  const double bar_x = left + cw + 22, bar_w = 16;
  std::size_t longest = 0;
  for (const auto& t : title) longest = std::max(longest, text_length(t));
  // Wide enough for the key (about 330 px) and the title (about 0.55 em per character of 14 px).
  const bool have_values = m.values.size() == nx * ny && nx > 0 && ny > 0;
  const bool masked2 = have_values && m.mask2.size() == m.values.size();
  // The second key line: about 0.55 em per character of 12 px.
  const double key2 =
      masked2 ? left + 30 + 6.8 * static_cast<double>(text_length(m.mask2_label)) : 0;
  const double width =
      std::max({bar_x + bar_w + 90, left + 340, left + 8.0 * static_cast<double>(longest), key2});
  const double height = top + ch + 80 + (masked2 ? 18 : 0);
  auto px = [&](double x) { return left + s * (x - x0); };
  auto py = [&](double y) { return top + ch - s * (y - y0); };

  SvgCanvas svg(width, height);
  for (std::size_t i = 0; i < title.size(); ++i)
    svg.text(left, 22 + 18.0 * static_cast<double>(i), title[i], 14);
  const bool have = m.values.size() == nx * ny && nx > 0 && ny > 0;
  const bool masked = have && m.mask.size() == m.values.size();
  if (have) {
    // The cells overlap by a quarter pixel so that no background seam shows between them.
    for (std::size_t r = 0; r < ny; ++r)
      for (std::size_t c = 0; c < nx; ++c)
        svg.rect(px(m.x[c] - dx / 2), py(m.y[r] + dy / 2), s * dx + 0.25, s * dy + 0.25,
                 cell_color(m, m.values[r * nx + c]));
  }
  // A region's boundary: each side of a masked cell whose neighbour is unmasked or outside.
  auto outline = [&](const std::vector<double>& mask, const Stroke& edge) {
    auto in = [&](std::size_t r, std::size_t c) { return mask[r * nx + c] != 0; };
    for (std::size_t r = 0; r < ny; ++r)
      for (std::size_t c = 0; c < nx; ++c) {
        if (!in(r, c)) continue;
        const double xl = px(m.x[c] - dx / 2), xr = px(m.x[c] + dx / 2);
        const double yt = py(m.y[r] + dy / 2), yb = py(m.y[r] - dy / 2);
        if (c == 0 || !in(r, c - 1)) svg.line(xl, yt, xl, yb, edge);
        if (c + 1 == nx || !in(r, c + 1)) svg.line(xr, yt, xr, yb, edge);
        if (r + 1 == ny || !in(r + 1, c)) svg.line(xl, yt, xr, yt, edge);
        if (r == 0 || !in(r - 1, c)) svg.line(xl, yb, xr, yb, edge);
      }
  };
  const Stroke edge2{m.mask2_color, 1.6, "4 3"};
  if (masked2) outline(m.mask2, edge2);
  if (masked) outline(m.mask, Stroke{m.mask_color, 2.0, ""});
  svg.rect_outline(left, top, cw, ch, Stroke{kBlack, 1.0, ""});
  const Ticks xt = nice_ticks(x0, x1, 6), yt = nice_ticks(y0, y1, 5);
  for (double v : xt.values) {
    svg.line(px(v), top + ch, px(v), top + ch + 5, 1.0);
    svg.text(px(v), top + ch + 19, tick_label(v, xt.step), 12, "middle");
  }
  for (double v : yt.values) {
    svg.line(left - 5, py(v), left, py(v), 1.0);
    svg.text(left - 8, py(v) + 4, tick_label(v, yt.step), 12, "end");
  }
  svg.text(left + cw / 2, top + ch + 40, m.x_label, 13, "middle");
  svg.text(18, top + ch / 2, m.y_label, 13, "middle", -90);

  // Colour bar: the scale from lo (bottom) to hi (top), ticks on its right.
  const int steps = 64;
  for (int k = 0; k < steps; ++k) {
    const double u0 = static_cast<double>(k) / steps, u1 = static_cast<double>(k + 1) / steps;
    svg.rect(bar_x, top + ch * (1 - u1), bar_w, ch / steps + 0.25,
             m.color(m.lo + (m.hi - m.lo) * 0.5 * (u0 + u1), m.lo, m.hi));
  }
  svg.rect_outline(bar_x, top, bar_w, ch, Stroke{kBlack, 0.8, ""});
  const Ticks bt = nice_ticks(m.lo, m.hi, 5);
  for (double v : bt.values) {
    const double y = top + ch * (1 - (v - m.lo) / (m.hi - m.lo));
    svg.line(bar_x + bar_w, y, bar_x + bar_w + 4, y, 1.0);
    svg.text(bar_x + bar_w + 7, y + 4, tick_label(v, bt.step), 11);
  }
  svg.text(bar_x + bar_w + 62, top + ch / 2, m.value_label, 13, "middle", -90);

  // Key: what the grey cells and the outline mean.
  const double ky = top + ch + 62;
  svg.rect(left, ky - 10, 12, 12, kEmptyColor);
  svg.text(left + 18, ky, m.empty_label, 12);
  if (masked) {
    svg.line(left + 170, ky - 4, left + 194, ky - 4, Stroke{m.mask_color, 2.0, ""});
    svg.text(left + 200, ky, m.mask_label, 12);
  }
  if (masked2) {
    svg.line(left, ky + 14, left + 24, ky + 14, edge2);
    svg.text(left + 30, ky + 18, m.mask2_label, 12);
  }
  if (!have) svg.text(left + cw / 2, top + ch / 2, "no data", 14, "middle");
  return svg.str();
}

}  // namespace wetdem::plot
