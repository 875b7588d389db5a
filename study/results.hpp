#pragma once
// The scalar results of one finished run, read from its run file, as the catalogue stores them
// (results table) and `wetdem study results` prints them:
//
//   A_over_A0_final        A/A0 of the last series sample
//   A_over_A0_stationary   mean A/A0 over the samples of the last quarter of the shear time
//                          (the run's stationary value once it has plateaued)
//   A_over_A0_stationary_se  its standard error from 5 block means (NaN with one sample)
//   band_cells             number of the shear-band cells of the results' field window
//                          (last_field_window) with a finite φ (absent without [output.fields])
//   band_phi_all           mean φ over those cells: every band cell, the floor row and the
//                          partly filled surface cells included (the paper's "shear-band cells";
//                          what band_phi was before issue 18)
//   band_bulk_cells        number of the band cells in the band's bulk by geometry (read_band_bulk:
//                          at least 1 d_p above the glued floor, 2 d_p below the window's surface;
//                          absent when no mask can be made, e.g. without a surface profile)
//   band_phi               mean φ over the bulk band cells (absent with none)
//   band_bo_local          MEDIAN local Bond number over the bulk band cells with a finite Bo_loc
//                          (a median: Bo_loc ∝ 1/p has a long tail where p is small)
//   shear_time, steps_run, wall_seconds, particle_steps_per_second, mobile_particles
//   deposition_time, deposition_settled, stationary_stop (1: stopped by stop_when_stationary),
//   stationary_time
//   band_heights_bed, band_heights_fitted, band_z_top_dp, band_z_mid_dp, band_center_top_dp,
//   band_center_mid_dp, band_width_top_dp, band_width_mid_dp, band_width_top_se_dp,
//   band_width_mid_se_dp, band_width_max_dp, half_a_speed_ratio, half_b_speed_ratio, heave_dp,
//   heave_se_dp, heap_dp, heap_se_dp, regime   the regime observables of the last field window
//                          with v_x and the surface profile: the erf fit of the band per height,
//                          the heave (surface over the band strips minus the flanks), the heap
//                          (surface within L_y/4 of y_c minus the rest), the verdict
//                          (0 undetermined, 1 band, 2 blocks); study/regime.hpp
//
// A result the run does not have (no series, no fields) is absent, never zero. A run file that
// does not verify (db/run_file.hpp verify_run_file: truncated, damaged) throws, naming it. The
// file is read through run/run_record.hpp, which owns its layout.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "engine/observers/fields.hpp"

namespace wetdem {

std::map<std::string, double> read_run_results(const std::string& run_file);

// The band cells of a field window, and the band's bulk by geometry (engine/observers/fields.hpp
// geometric_bulk_cells), as the results, the report and the Bo_c fit use them. A window written
// with the mask (band_pairs_cells = kBandPairsGeometric, run/run_record.hpp) has it read back; an
// older run file has it recomputed from what it stored: the window's y, z and t0, t1, the surface
// profile (/surface, /series times) averaged over the window (window_surface), the glued layers
// (/cell glued_particles > 0: rough walls, whose layers are diameter_max of the scene's [cell]
// deep, on the floor z = 0 and on the side walls at the grid's y ends; else flat walls there) and
// d_mean of the scene's [cell] diameters. `why` says why there
// is no mask (no surface profile, not a cell run); then `bulk` is empty. Read errors throw.
enum class BandSelection {
  geometric_bulk,  // the default: band cells in the geometric bulk
  phi_bulk,        // the old φ-based bulk (bulk_cells, φ >= 0.75 x median with both neighbours)
  all_band,        // every band cell (the paper's "shear-band cells")
};
struct BandBulk {
  std::vector<double> phi, band, bo_local, y, z;  // the window's fields (bo_local: empty without)
  std::vector<std::uint8_t> bulk;                 // the geometric mask, per cell; empty: none
  std::vector<double> z_surf;                     // per column, m (NaN: unknown)
  BulkGeometry geometry;                          // of the mask
  bool stored = false;                            // read back (true) or recomputed (false)
  std::string why;                                // why `bulk` is empty ("" when it is not)
  // The band cells with a finite φ in the selection (empty for geometric_bulk without a mask).
  std::vector<std::size_t> cells(BandSelection selection = BandSelection::geometric_bulk) const;
};
BandBulk read_band_bulk(const std::string& run_file, int window);

// The Bo_c fit's (Bo_loc, φ) pairs of a run's field window, interleaved: the bulk band cells with a
// finite Bo_loc, as the run file stores them (/band_pairs, when it holds the geometric mask: `b`
// read back) or recomputed from `b`'s mask (a run file written before the mask). The report's
// fit and the accuracy bench's per-run Bo_c both take them from here.
std::vector<double> band_fit_pairs(const std::string& run_file, int window, const BandBulk& b);

// The field window the results and the report use (run/run_record.hpp RunRecord::field_window):
// the last one the run completed (its t1 within the simulated shear time), else the last one with
// samples (a run that stop_when_stationary ended inside it), else the last one; -1 without /fields.
int last_field_window(const std::string& run_file);

}  // namespace wetdem
