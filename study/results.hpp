#pragma once
// The scalar results of one finished run, read from its run file, as the catalogue stores them
// (results table) and `wetdem study results` prints them:
//
//   A_over_A0_final        A/A0 of the last series sample
//   A_over_A0_stationary   mean A/A0 over the samples of the last quarter of the shear time
//                          (the run's stationary value once it has plateaued)
//   A_over_A0_stationary_se  its standard error from 5 block means (NaN with one sample)
//   band_phi               mean φ of the shear-band cells of the results' field window
//                          (last_field_window; cells with a finite φ only; absent without
//                          [output.fields])
//   band_cells             number of those cells
//   band_bo_local          mean local Bond number of the band cells with a finite Bo_loc
//   shear_time, steps_run, wall_seconds, particle_steps_per_second, mobile_particles
//   deposition_time, deposition_settled, stationary_stop (1: stopped by stop_when_stationary),
//   stationary_time
//   band_heights_bed, band_heights_fitted, band_z_top_dp, band_z_mid_dp, band_center_top_dp,
//   band_center_mid_dp, band_width_top_dp, band_width_mid_dp, band_width_top_se_dp,
//   band_width_mid_se_dp, band_width_max_dp, half_a_speed_ratio, half_b_speed_ratio, heave_dp,
//   heave_se_dp, regime   the regime observables of the last field window with v_x and the
//                          surface profile: the erf fit of the band per height, the heave, the
//                          verdict (0 undetermined, 1 band, 2 blocks); study/regime.hpp
//
// A result the run does not have (no series, no fields) is absent, never zero. A run file that
// does not verify (db/run_file.hpp verify_run_file: truncated, damaged) throws, naming it. The
// file is read through run/run_record.hpp, which owns its layout.
#include <map>
#include <string>

namespace wetdem {

std::map<std::string, double> read_run_results(const std::string& run_file);

// The field window the results and the report use (run/run_record.hpp RunRecord::field_window):
// the last one the run completed (its t1 within the simulated shear time), else the last one with
// samples (a run that stop_when_stationary ended inside it), else the last one; -1 without /fields.
int last_field_window(const std::string& run_file);

}  // namespace wetdem
