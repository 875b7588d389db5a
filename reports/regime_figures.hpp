#pragma once
// The report's regime figures and table (study/regime.hpp): the band width W(z) against height
// from the erf fit at each height, and the surface profile z_surf(y) at the end of shear (the mean
// over the series samples of the last field window), one curve per run; and one table row per run
// with the fitted band, the heave, the heap and the verdict band / blocks / undetermined with its
// reason.
// Lengths in mean bead diameters d_p.
#include <string>
#include <vector>

#include "study/regime.hpp"

namespace wetdem {

struct RegimeRun {
  std::string label;             // legend label
  const RegimeAnalysis* regime;  // nullptr: not drawn, `why` says why
  std::string why;
};

// W/d_p (x) against z/d_p (y), fitted heights only, with ±1 se bars, and the blocks threshold
// W = 1 d_p dashed. Runs that cannot be drawn are listed under the plot.
std::string band_width_plot(const std::vector<RegimeRun>& runs, const std::string& title);

// z_surf/d_p against y/d_p, and y_c of the top fitted height marked on each curve; the legend
// gives each run's heave and heap.
std::string surface_plot(const std::vector<RegimeRun>& runs, const std::string& title);

// Header and one row of the regime table: id, the run's parameters (already formatted cells),
// bed heights fitted, y_c - Ly/2 and W at the top and mid heights, the halves' speed ratios, the
// heave, the heap, the verdict and its reason. Numbers that are absent print as "—".
std::string regime_table_header();
std::string regime_table_row(const std::string& id_html, const std::string& params_cells,
                             const RegimeAnalysis* a, const std::string& why);

}  // namespace wetdem
