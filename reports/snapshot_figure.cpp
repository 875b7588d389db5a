#include "reports/snapshot_figure.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "reports/svg.hpp"
#include "run/run_record.hpp"

namespace wetdem {

std::vector<int> snapshot_indices(const std::string& file) { return RunRecord::open(file).snapshots(); }

double snapshot_time(const std::string& file, int k) { return RunRecord::open(file).snapshot_time(k); }

SnapshotFrame read_snapshot(const std::string& file, std::optional<double> time) {
  const RunRecord rec = RunRecord::open(file);
  const std::vector<int> ks = rec.snapshots();
  if (ks.empty())
    throw std::runtime_error(
        fmt::format("{}: no snapshots (add [output.snapshots] times = [...])", file));
  SnapshotFrame f;
  f.index = ks.back();
  f.time = rec.snapshot_time(f.index);
  if (time) {
    double gap = std::numeric_limits<double>::max();
    for (int k : ks) {
      const double t = rec.snapshot_time(k);
      if (std::abs(t - *time) < gap) gap = std::abs(t - *time), f.index = k, f.time = t;
    }
  }
  const std::string g = fmt::format("/snapshots/{}", f.index);
  f.position = rec.snapshot_table(f.index, "position");
  f.velocity = rec.snapshot_table(f.index, "velocity");
  f.radius = rec.snapshot_table(f.index, "radius");
  f.fixed = rec.snapshot_table(f.index, "fixed");
  if (f.position.size() != 3 * f.radius.size() || f.velocity.size() != 3 * f.radius.size() ||
      f.fixed.size() != f.radius.size())
    throw std::runtime_error(
        fmt::format("{}: {}: position, velocity, radius and fixed differ in length", file, g));
  return f;
}

std::string snapshot_svg(const SnapshotFrame& f, const std::string& title) {
  const auto& x = f.position;
  const auto& v = f.velocity;
  const auto& r = f.radius;
  const std::size_t n = r.size();
  double y0 = std::numeric_limits<double>::max(), y1 = -y0, z0 = y0, z1 = -y0, vmax = 0, vall = 0;
  for (std::size_t i = 0; i < n; ++i) {
    y0 = std::min(y0, x[3 * i + 1] - r[i]);
    y1 = std::max(y1, x[3 * i + 1] + r[i]);
    z0 = std::min(z0, x[3 * i + 2] - r[i]);
    z1 = std::max(z1, x[3 * i + 2] + r[i]);
    vall = std::max(vall, std::abs(v[3 * i]));
    if (f.fixed[i] != 0) vmax = std::max(vmax, std::abs(v[3 * i]));
  }
  if (n == 0) y0 = 0, y1 = 1e-3, z0 = 0, z1 = 1e-3;
  // The walls' speed sets the scale (their grains move at -/+ V/2); without walls, the fastest.
  if (vmax == 0) vmax = vall > 0 ? vall : 1.0;
  const double width = 900, left = 70, right = 30, top = 40, bottom = 110;
  const double s = (width - left - right) / (y1 - y0);
  const double height = top + bottom + s * (z1 - z0);
  SvgCanvas svg(width, height);
  auto px = [&](double y) { return left + s * (y - y0); };
  auto pz = [&](double z) { return top + s * (z1 - z); };
  // Back to front: the viewer looks along -x, so larger x is drawn last.
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return x[3 * a] < x[3 * b]; });
  for (std::size_t i : order)
    svg.circle(px(x[3 * i + 1]), pz(x[3 * i + 2]), s * r[i], diverging_color(v[3 * i], -vmax, vmax),
               f.fixed[i] != 0 ? 0.8 : 0.2);
  // Axes in mm.
  svg.line(left, pz(z0), px(y1), pz(z0));
  svg.line(left, pz(z0), left, pz(z1));
  const double step = std::pow(10.0, std::floor(std::log10((y1 - y0) * 1e3 / 2)));
  for (double t = std::ceil(y0 * 1e3 / step) * step; t <= y1 * 1e3; t += step) {
    svg.line(px(t * 1e-3), pz(z0), px(t * 1e-3), pz(z0) + 5);
    svg.text(px(t * 1e-3), pz(z0) + 18, fmt::format("{:g}", t + 0.0), 12, "middle");
  }
  for (double t = std::ceil(z0 * 1e3 / step) * step; t <= z1 * 1e3; t += step) {
    svg.line(left - 5, pz(t * 1e-3), left, pz(t * 1e-3));
    svg.text(left - 8, pz(t * 1e-3) + 4, fmt::format("{:g}", t + 0.0), 12, "end");
  }
  svg.text(left + 0.5 * s * (y1 - y0), pz(z0) + 36, "y (mm)", 13, "middle");
  svg.text(22, top + 0.5 * s * (z1 - z0), "z (mm)", 13, "middle", -90);
  svg.text(left, 24, title.empty() ? fmt::format("t = {:.4g} s, colour: v_x", f.time) : title, 14);
  // Colour bar.
  const double bar_w = 300, bar_x = width - right - bar_w, bar_y = height - 40;
  for (int k = 0; k < 100; ++k)
    svg.rect(bar_x + k * bar_w / 100, bar_y, bar_w / 100 + 0.5, 12,
             diverging_color(-vmax + 2 * vmax * (k + 0.5) / 100, -vmax, vmax));
  svg.text(bar_x, bar_y + 28, fmt::format("{:.3g}", -vmax), 12, "middle");
  svg.text(bar_x + bar_w / 2, bar_y + 28, "0", 12, "middle");
  svg.text(bar_x + bar_w, bar_y + 28, fmt::format("{:.3g} m/s", vmax), 12, "middle");
  return svg.str();
}

}  // namespace wetdem
