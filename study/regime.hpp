#pragma once
// Which regime a shear-cell run is in (PHYSICS.md §6, issue 16 part 2): a split-bottom shear
// band, or two rigid blocks riding on their walls with a crack between them. Measured per run
// from the last (stationary) field window and the surface profile of the run file.
//
// 1. The band at each height (fit_band_row). In the row k of v_x(y, z_k) the model
//        v_x(y) = (V/2) erf((y - y_c) / W)                     (Fenistein & van Hecke 2003)
//    with V the scene's shear speed (known, not fitted), is fitted with y_c and W free by GSL's
//    nonlinear least squares (gsl_multifit_nlinear, trust region / Levenberg–Marquardt), W = e^s
//    so that W > 0. Sign convention (PHYSICS.md §3): wall A (y < Ly/2) moves at -V/2, wall B at
//    +V/2, so v_x rises through the band; a profile that falls is no fit. Each cell of the row
//    weighs the same (the cells inside the bed hold comparable mass). Standard errors from the
//    covariance (J^T J)^-1 at the solution scaled by chi² / (n - 2); se(W) = W se(s) (delta
//    method). Starts: y_c at the sign change of v_x nearest the split (else the split), W at
//    0.5, 2 and 8 d_p; the start with the least chi² wins, so the answer is deterministic.
//    A row fits (ok) when
//      - it has at least kMinCells cells with a velocity (the bed rows, below),
//      - the solver converged,
//      - R² = 1 - chi² / Σ (v - mean v)² >= kMinR2 (0.8): the erf explains the profile. Pure
//        noise, a row that does not move, a row moving one way all across give R² far below,
//      - y_c lies inside the fitted cells' y range (a band outside the bed is not measured),
//      - a resolved W is determined: se(W) / W <= kMaxRelSe (0.5), and finite.
//    W below kResolution (a quarter of the cell size) cannot be told from a step on this grid
//    (erf(2) = 0.995 at the nearest cell centres): a row whose W is below it, or within two
//    standard errors of it, is a step: `resolved` = false, W is the fitted value (the bound when
//    below it, with se(W) NaN), y_c's error at least dy / √12 (y_c somewhere between two
//    cells), and se(W) / W is not checked (a W consistent with a step is the answer).
//    Resolution of the coarse graining: a cell averages particle velocities over its width dy and
//    each grain over its own cross-section (engine/observers/fields.hpp), a kernel of variance
//    dy²/12 + R²/5; in the Gaussian approximation W_fit² ≈ W² + 2 (dy²/12 + R²/5), so on the
//    default grid (dy = d_p, R = d_p/2) a perfect crack shows as W ≈ 0.52 d_p and a band of
//    W = 1 d_p as 1.13 d_p (tests/unit/test_regime.cpp measures both through FieldAccumulator).
//    W is reported as fitted, not deconvolved.
//
// 2. The bed rows. φ_ref = the median φ of the cells with φ > 0.01 (material). A cell is filled
//    when φ >= 0.5 φ_ref and v_x is finite; a row is inside the bed when at least 60 % of its
//    cells are filled (the partly filled surface row and the empty rows above are not). Only bed
//    rows are fitted, with their filled cells.
//
// 3. The verdict (classify_regime).
//      undetermined: fewer than kMinHeights (3) rows fit: the field does not tell.
//      band:   W >= kBlocksWidth (1 d_p) at some fitted height, or a half that does not follow
//              its wall (below). A row whose erf has y_c outside the bed (W far wider than the
//              cell: the row moves nearly as one, at neither wall's speed) does not fit and does
//              not count; the reason line says how many heights fit and why the first one that
//              did not.
//      blocks: W < 1 d_p at every fitted height AND each half moves with its wall: the mean v_x
//              of the filled cells of the fitted rows with y < y_c(z) - 1 d_p is within
//              kRigidTolerance (15 %) of -V/2, and that of those with y > y_c(z) + 1 d_p within
//              15 % of +V/2 (the cells next to the crack are smeared by the coarse graining and
//              left out); and at least half the bed rows fit (else undetermined: a crack "at
//              every height" needs most heights). A narrow band at 1 d_p cells is the crack.
// 4. The heave (measure_heave): z_surf over the band minus z_surf over the flanks, in d_p, from
//    the surface profile averaged over the series samples inside the last field window (the
//    window the band was fitted in; the last sample when none is inside). With y_c and W of the
//    top fitted height:
//      band strips:  |y_j - y_c| <= max(W, 1 d_p); at least the two strips nearest y_c;
//      flank strips: |y_j - y_c| >= 2 W + 2 d_p, and at least 2 d_p inside the profiled region
//                    (away from the side walls and their glued layers);
//    heave = mean over band strips - mean over flank strips (strips with z_surf = NaN are left
//    out); it needs at least 2 flank strips. Its standard error: the heave of each sample in the
//    window, block-averaged (study/analysis.hpp stationary_value, 5 blocks).
//    The heap (measure_heave too): z_surf over the central region of the cell minus z_surf over
//    its outer parts, from the same window-averaged profile. With y_c of the top fitted height,
//    L_y the span of the strips (the cell's width: engine/observers/surface.hpp strips cover
//    [0, L_y)) and the profiled region the strips at least 2 d_p inside the span's ends (as for
//    the flanks):
//      central strips: |y_j - y_c| <= kHeapCentralFraction L_y (L_y / 4), in the profiled region;
//      outer strips:   |y_j - y_c| >  kHeapCentralFraction L_y, in the profiled region;
//    heap = mean over central strips - mean over outer strips (NaN strips left out); it needs at
//    least 2 strips on each side. Its standard error as the heave's (per sample, block-averaged).
//    Why a second observable: the heave compares the band's own strips with flanks beyond
//    2 W + 2 d_p, which for the paper's wide V-shaped band is where the grains pile up. A narrow
//    band (W ~ 1 d_p) with a crack at the top has a notch of a few strips right at y_c inside a
//    broad heap over the middle of the cell: the band strips sit in the notch and the heave is
//    negative while the surface is heaped above the band. The heap measures that broad
//    accumulation without depending on W. L_y / 4 because the split-bottom band of the dry bed at
//    the top of a 20 d_p bed is about 7 d_p wide, the region a heap would cover on a 41-80 d_p
//    cell; a strip exactly at L_y / 4 from y_c is central.
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace wetdem {

inline constexpr int kMinCells = 5;             // cells for a row fit (3 degrees of freedom)
inline constexpr int kMinHeights = 3;           // fitted rows for any verdict
inline constexpr double kMinR2 = 0.8;           // least R² of a row fit
inline constexpr double kMaxRelSe = 0.5;        // largest se(W) / W of a resolved row fit
inline constexpr double kResolution = 0.25;     // unresolved W, in cell sizes dy
inline constexpr double kBlocksWidth = 1.0;     // blocks: W below this at every height, d_p
inline constexpr double kRigidTolerance = 0.15; // blocks: each half within this of its wall speed
inline constexpr double kHeapCentralFraction = 0.25;  // heap: central strips within this x L_y

// The fit of one row (height) of v_x(y). Lengths in metres.
struct BandRowFit {
  double z = 0;
  int cells = 0;          // cells fitted
  bool ok = false;        // the fit passed every check
  std::string why;        // why not ("" when ok)
  bool resolved = true;   // false: consistent with a step at this resolution
  double y_c = std::numeric_limits<double>::quiet_NaN(), y_c_se = y_c;
  double w = y_c, w_se = y_c;  // w_se NaN when W is below the resolution
  double r2 = y_c;             // 1 - chi² / Σ (v - mean v)²
  double rms = y_c;            // residual rms / (V/2)
};

// Fits (V/2) erf((y - y_c)/W) to the cells y[i], vx[i] (equal lengths, non-finite values left
// out) of one row; dy is the cell size (the resolution bound), d_p the length unit of the starts.
// Never throws for data: a failure is ok = false with the reason. Throws std::invalid_argument for
// v_shear, dy or d_p not positive and finite, or lengths that differ.
BandRowFit fit_band_row(const std::vector<double>& y, const std::vector<double>& vx, double v_shear,
                        double dy, double d_p);

enum class Regime { undetermined = 0, band = 1, blocks = 2 };
std::string regime_name(Regime r);  // "undetermined", "band", "blocks"

// A field window on its grid: values row-major, index k * y.size() + j (engine/observers/fields.hpp).
struct RegimeField {
  std::vector<double> y, z;  // cell centres, m
  std::vector<double> phi, vx;
  double v_shear = 0;        // m/s
  double d_p = 0;            // m, mean bead diameter
};

struct Heave {
  bool ok = false;
  std::string why;           // why there is none ("" when ok)
  double heave = std::numeric_limits<double>::quiet_NaN();  // m
  double se = heave;         // m; NaN with one sample
  int band_strips = 0, flank_strips = 0, samples = 0;
};

// Step 4's heap: the central region's surface over the outer parts' (the header's definition).
struct Heap {
  bool ok = false;
  std::string why;                                         // why there is none ("" when ok)
  double heap = std::numeric_limits<double>::quiet_NaN();  // m
  double se = heap;                                        // m; NaN with one sample
  int central_strips = 0, outer_strips = 0, samples = 0;
};

struct RegimeAnalysis {
  std::vector<BandRowFit> rows;  // the bed rows, bottom to top
  int bed_rows = 0, fitted_rows = 0;
  int top = -1, mid = -1;        // indices into rows: highest fitted row, the fitted row nearest
                                 // the middle of the bed rows (-1: none)
  double w_max = std::numeric_limits<double>::quiet_NaN();  // m, over the fitted rows
  double half_a = w_max, half_b = w_max;  // mean v_x of each half / (-V/2) and / (+V/2)
  Regime regime = Regime::undetermined;
  std::string reason;            // one line: the numbers behind the verdict
  double split = w_max;          // m, y of the split (the middle of the field grid)
  double ly = w_max;             // m, the width of the field grid (the cell's Ly)
  double d_p = 0;
  // The surface at the end of shear (profile averaged as for the heave), m.
  std::vector<double> strip_y, z_surf;
  Heave heave;
  Heap heap;
};

// Steps 1–3 on one field window. Throws std::invalid_argument for a grid that does not match
// (phi, vx sizes != y.size() * z.size(), fewer than 2 y cells), v_shear or d_p not positive.
RegimeAnalysis classify_regime(const RegimeField& field);

// Step 4. strip_y: strip centres (equally spaced); z_surf: samples x strips, row-major; t: the
// sample times; [t0, t1]: the averaging window; y_c, w: the band at the top fitted height.
// Fills a.strip_y, a.z_surf, a.heave and a.heap. Throws std::invalid_argument for sizes that do
// not match.
void measure_heave(RegimeAnalysis& a, const std::vector<double>& strip_y,
                   const std::vector<double>& z_surf, const std::vector<double>& t, double t0,
                   double t1);

// Both from a run file (run/run_record.hpp): the field window of the results
// (RunRecord::field_window, which must have v_x: /fields/k/vx, phi, y, z, t0, t1), V from
// /cell v_shear, d_p from the scene's [cell] diameters, the surface from /surface and /series.
// Returns false with `why` set when the file has no such window or no cell; the surface part is
// skipped (heave.why and heap.why say so) without /surface. Read errors throw std::runtime_error.
bool read_regime(const std::string& run_file, RegimeAnalysis& out, std::string& why);

// The scalar results (study/results.hpp), in mean diameters d_p; absent values are left out:
//   band_heights_bed, band_heights_fitted      rows in the bed, rows whose fit passed
//   band_z_top_dp, band_z_mid_dp              height of the top and mid fitted rows
//   band_center_top_dp, band_center_mid_dp    y_c - Ly/2 there (0: over the split; > 0: toward B)
//   band_width_top_dp, band_width_mid_dp      W there (at least the resolution bound)
//   band_width_top_se_dp, band_width_mid_se_dp  their standard errors (absent below the bound)
//   band_width_max_dp                         the largest W of the fitted rows
//   half_a_speed_ratio, half_b_speed_ratio    mean v_x of each half over its wall's speed
//   heave_dp, heave_se_dp                     the heave and its standard error
//   heap_dp, heap_se_dp                       the heap and its standard error
//   regime                                    0 undetermined, 1 band, 2 blocks (regime_name)
void add_regime_results(const RegimeAnalysis& a, std::map<std::string, double>& results);

// The name of a categorical result (`regime`: regime_name of its code); nullopt for the numeric
// ones, which `study results` prints as numbers.
std::optional<std::string> result_name(const std::string& key, double value);

}  // namespace wetdem
