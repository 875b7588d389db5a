#pragma once
// The layout of a run file (DIR/run.h5), in one place. `wetdem run` writes it through RunRecord
// (run/driver.cpp, and each observer its own groups, run/observers.cpp); the study's results and
// regime (study/results.cpp, study/regime.cpp), the report (reports/) and the accuracy bench
// (study/accuracy.cpp) read it through RunRecord. The HDF5 store underneath (temporary name,
// checksum, commit, the generic readers behind `wetdem export`) is db/run_file.hpp.
//
//   /scene/text        the scene as run (TOML, --set overrides applied)
//   /scene/derived     attributes: stability_bound (the default step t_c_min/50), dt_limit
//                      (t_c_min/10), t_c_min, characteristic_speed, dt, steps_per_collision
//                      (t_c_min/dt), steps, damping_an.<material>
//   /provenance        attributes: wetdem_version, git_commit, seed, run_id, threads, host,
//                      start_time, attempts (> 1: resumed from checkpoints), end_time,
//                      scene_file, command_line
//   /stats             attributes: steps_run, simulated_shear_time, wall_seconds,
//                      particle_steps_per_second, particles (mobile ones)
//   /deposition        (a cell) attributes: dt, stability_bound (t_c,min/50), duration, steps,
//                      settled, rms_speed (sqrt(g d_p)), height_drift (d_p/s), until_rms_speed,
//                      until_height_drift, kinetic_energy_per_particle, wall_seconds
//   /cell              (a cell) attributes: mobile_particles, glued_particles, v_shear, length_x,
//                      length_y
//   /stationarity      (stop_when_stationary) attributes stopped, time, reason; table band_phi
//                      (t, band_phi)
//   /series            ([output.series]) the table of CellSeries::columns(), attribute
//                      every_steps; /surface/z_surf (samples x strips), /surface/y (strips)
//   /fields/<k>        ([output.fields]) window k: tables phi, vx, vy, vz, strain_rate, band,
//                      samples, pressure, bo_local, sigma_xx .. sigma_zz, bulk (ny columns, row
//                      k*ny+j), z_surf (one per column), band_pairs (bo_local, phi of the band
//                      cells that are bulk, with a finite Bo_loc), y, z; attributes t0, t1,
//                      samples, band_pairs_cells, bulk_d_mean, bulk_floor_top, bulk_wall_lo,
//                      bulk_wall_hi, bulk_above_floor_dp, bulk_below_surface_dp,
//                      bulk_from_wall_dp. bulk is the band's bulk by
//                      geometry (engine/observers/fields.hpp geometric_bulk_cells) on z_surf, the
//                      surface averaged over the window (window_surface). band_pairs_cells says
//                      which cells band_pairs holds: kBandPairsGeometric, or, in run files
//                      written before bulk and z_surf existed, "band and bulk" (the φ-based
//                      bulk_cells): the readers (study/results.hpp read_band_bulk) recompute
//                      the geometric mask for those
//   /snapshots/<k>     ([output.snapshots]) tables position, velocity, radius, id, fixed;
//                      attribute time
//   /trace/<id>        ([[output.trace]]) N x 16 table t,x,y,z,vx,vy,vz,wx,wy,wz,fx,fy,fz,tx,ty,tz;
//                      attributes particle, every
// A table carries its column names as the string attribute `columns` ("t,x,y,...").
//
// Reading: errors (missing or unreadable file, missing dataset) throw std::runtime_error with one
// line naming the file and the dataset (db/run_file.hpp); what a run may lack (no series, no
// cell) is an empty optional instead.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "db/run_file.hpp"
#include "engine/observers/fields.hpp"

namespace wetdem {

// band_pairs_cells of a window whose band_pairs and bulk use the geometric bulk.
inline constexpr const char* kBandPairsGeometric = "band and geometric bulk";

class RunRecord {
 public:
  // ---- Writing ---------------------------------------------------------------------------------
  // A new run file at `final_path`, written under its temporary name until commit()
  // (db/run_file.hpp RunFile::create; the same errors).
  static RunRecord create(const std::string& final_path);

  struct Provenance {
    std::int64_t seed = 0;
    std::string run_id;
    int threads = 1;
    std::string host, start_time, end_time, scene_file, command_line;
    int attempts = 1;
  };
  struct Deposition {
    double dt = 0, stability_bound = 0, duration = 0;
    long steps = 0;
    bool settled = false;
    double rms_speed = 0, height_drift = 0, until_rms_speed = 0, until_height_drift = 0;
    double kinetic_energy_per_particle = 0, wall_seconds = 0;
  };
  struct Cell {
    std::size_t mobile_particles = 0, glued_particles = 0;
    double v_shear = 0, length_x = 0, length_y = 0;
  };
  struct Derived {
    // stability_bound: the default step t_c,min/50 (the attribute keeps its old name); dt_limit:
    // t_c,min/10, the largest a scene may set.
    double stability_bound = 0, dt_limit = 0, t_c_min = 0, characteristic_speed = 0, dt = 0;
    long steps = 0;
    std::vector<std::pair<std::string, double>> damping_an;  // material name, value
  };
  struct Stats {
    long steps_run = 0;
    double simulated_shear_time = 0, wall_seconds = 0, particle_steps_per_second = 0;
    std::size_t particles = 0;
  };
  struct FieldWindow {
    std::size_t ny = 0;  // columns of every field table
    std::vector<double> phi, vx, vy, vz, strain_rate, band, mass_samples, pressure, bo_local;
    std::vector<double> sigma[6];  // xx, xy, xz, yy, yz, zz
    std::vector<double> band_pairs;  // (bo_local, phi) rows
    std::vector<double> bulk;        // geometric bulk mask, per cell (0 / 1)
    std::vector<double> z_surf;      // surface over the window, per column (NaN: unknown), m
    BulkGeometry geometry;           // the bulk mask's geometry: m, and its margins in d_p
    std::vector<double> y, z;        // cell centres
    double t0 = 0, t1 = 0;
    std::size_t samples = 0;
  };
  struct Snapshot {
    double t = 0;
    std::vector<double> position, radius, velocity, id, fixed;
  };

  void write_scene(const std::string& text);
  void write_provenance(const Provenance& p);
  void write_deposition(const Deposition& d);
  void write_cell(const Cell& c);
  void write_derived(const Derived& d);
  void write_stats(const Stats& s);
  void write_stationarity(bool stopped, double time, const std::string& reason,
                          const std::vector<double>& band_phi_t, const std::vector<double>& band_phi);
  void write_series(const std::vector<double>& rows, const std::vector<std::string>& columns,
                    long every_steps, const std::vector<double>& profiles,
                    const std::vector<double>& strip_centres);
  void write_field_window(std::size_t k, const FieldWindow& w);
  void write_snapshot(std::size_t k, const Snapshot& s);
  static const std::vector<std::string>& trace_columns();  // t, x, y, z, vx, ..., tz
  void write_trace(std::int64_t particle, std::int64_t every, const std::vector<double>& rows);
  // Checksums and renames the file into place (RunFile::commit).
  void commit();

  // ---- Reading ---------------------------------------------------------------------------------
  // A run file to read. Nothing is read yet: a missing file fails at the first read.
  static RunRecord open(const std::string& file);
  // db/run_file.hpp verify_run_file: throws for a truncated or damaged file.
  bool verify() const;

  const std::string& file() const { return file_; }
  // All datasets (read once), and whether one is there.
  const std::vector<std::string>& datasets() const;
  bool has(const std::string& dataset) const;

  // Scalars a run may or may not have (absent: nullopt, never zero).
  struct Scalars {
    std::optional<double> shear_time, steps_run, wall_seconds, particle_steps_per_second, particles,
        deposition_time, deposition_settled, deposition_wall_seconds, stationary_stop,
        stationary_time, v_shear, glued_particles, dt, steps_per_collision;
  };
  Scalars scalars() const;

  std::string scene_text() const;
  std::map<std::string, std::string> provenance() const;  // its string attributes

  // /series as rows of `cols` columns (CellSeries::columns(): t, A_over_A0, ...); nullopt without.
  struct Table {
    std::vector<double> rows;
    std::size_t cols = 0;
  };
  std::optional<Table> series() const;
  // /surface/y and /surface/z_surf; nullopt unless both and /series are there.
  struct Surface {
    std::vector<double> strip_y, z_surf;
  };
  std::optional<Surface> surface() const;

  // The field window the results, the regime, the report and the accuracy bench use: the last
  // one the run completed (its t1 within the simulated shear time), else the last one with samples
  // (a run that stop_when_stationary ended inside it), else the last one; -1 without /fields.
  int field_window() const;
  // "/fields/<k>", for messages.
  static std::string field_window_path(int k);
  bool has_field(int k, const std::string& table) const;
  std::vector<double> field(int k, const std::string& table) const;  // throws when absent
  double field_attribute(int k, const std::string& name) const;      // throws when absent
  std::map<std::string, std::string> field_string_attributes(int k) const;

  // The snapshot indices k of /snapshots/k, ascending (empty without snapshots); the time of one,
  // and one of its tables (position, velocity, radius, id, fixed).
  std::vector<int> snapshots() const;
  double snapshot_time(int k) const;
  std::vector<double> snapshot_table(int k, const std::string& table) const;

  RunRecord(RunRecord&&) noexcept;
  RunRecord& operator=(RunRecord&&) noexcept;
  ~RunRecord();

 private:
  explicit RunRecord(std::string file);
  std::optional<double> attribute(const std::string& object, const std::string& name) const;
  std::vector<double> table(const std::string& dataset) const;
  RunFile& out();

  std::string file_;
  std::unique_ptr<RunFile> out_;  // writing only
  mutable std::optional<std::vector<std::string>> datasets_;
};

}  // namespace wetdem
