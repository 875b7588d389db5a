#pragma once
// The report's plots, drawn on SvgCanvas: line and scatter plots with axes, ticks, labels and a
// legend, and heat maps of (y, z) fields with an outlined mask and a colour bar.
//
// Why we write the SVG ourselves instead of calling gnuplot or matplotlib: the report must come
// out the same on every machine (a plotting package's version changes fonts, tick choices and
// anti-aliasing), it must not add a dependency to a Debian-packages-only build, and the colour
// scales must be exactly the stated ones (a cell's colour is a function of its value that the
// tests check), not whatever a package's default palette is this year.
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "reports/svg.hpp"

namespace wetdem::plot {

// Axis ticks: multiples of a "nice" step (1, 2 or 5 times a power of ten) inside [lo, hi], about
// `target` of them. lo > hi is swapped; lo == hi gives that single value.
struct Ticks {
  double step = 0;
  std::vector<double> values;
};
Ticks nice_ticks(double lo, double hi, int target = 5);
// A tick value with as many decimals as its step needs ("0.25" for step 0.05, "100" for 50);
// -0 prints as 0.
std::string tick_label(double value, double step);

// Sequential colour scale: viridis (perceptually uniform, readable in grey and by colour-blind
// readers), linear between its nine anchor colours (viridisLite::viridis(9)); u in [0, 1],
// clamped.
Rgb viridis(double u);
// viridis over [lo, hi], clamped outside.
Rgb sequential_color(double value, double lo, double hi);
// The i-th of ten distinguishable curve colours (the Tableau 10 palette), cycling.
Rgb series_color(std::size_t i);

struct Range {
  double lo = 0, hi = 1;
};

// One data set of an XY plot. Non-finite points break a line and are left out of a scatter.
struct Curve {
  enum class Style { line, dashed, points };
  std::string label;  // empty: not in the legend
  std::vector<double> x, y;
  Rgb color{0, 0, 0};
  Style style = Style::line;
  double width_px = 1.8;  // line width, or marker radius for points
};

struct XYPlot {
  std::string title, x_label, y_label;  // a title may have several lines ("\n")
  std::vector<Curve> curves;
  std::optional<Range> x_range, y_range;  // default: the finite data, padded by 4 %
  std::vector<std::string> notes;         // lines printed under the plot area (e.g. "no data")
  double width = 680, height = 420;
};
// The plot as a complete SVG document.
std::string render(const XYPlot& plot);
// The ranges render() uses for this plot (the data's, padded, unless given).
Range x_range_of(const XYPlot& plot);
Range y_range_of(const XYPlot& plot);

// A field on a regular grid of cell centres x (columns) and y (rows), values row-major
// (values[row * x.size() + column]), drawn with y upwards; up to two regions outlined (mask solid,
// mask2 dashed), each named in the key under the map.
struct HeatMap {
  std::string title, x_label, y_label, value_label;  // title: lines separated by "\n"
  std::vector<double> x, y;
  std::vector<double> values;
  std::vector<double> mask;  // empty, or one per cell: the cells != 0 are outlined as a region
  double lo = 0, hi = 1;     // colour scale range; values outside are clamped
  // Cells whose value is NaN or below `empty_below` are drawn in the empty colour (light grey):
  // no material there, rather than the bottom of the scale.
  double empty_below = -std::numeric_limits<double>::infinity();
  Rgb (*color)(double value, double lo, double hi) = sequential_color;
  Rgb mask_color{228, 26, 28};  // red: visible on both ends of viridis
  std::string mask_label = "outlined: shear band", empty_label = "empty (no material)";
  // A second region, outlined dashed (e.g. the band's bulk): empty, or one per cell like `mask`.
  std::vector<double> mask2;
  Rgb mask2_color{0, 0, 0};
  std::string mask2_label = "dashed: second region";
  double max_width = 560, max_height = 360;  // of the cell area; the aspect ratio is kept
};
inline constexpr Rgb kEmptyColor{225, 225, 225};
// The colour a heat map draws for a cell value (the empty colour included).
Rgb cell_color(const HeatMap& map, double value);
std::string render(const HeatMap& map);

}  // namespace wetdem::plot
