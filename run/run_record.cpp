#include "run/run_record.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <utility>

#include "wetdem/version.hpp"

namespace wetdem {
namespace {

constexpr const char* kProvenance = "/provenance";
constexpr const char* kDerived = "/scene/derived";
constexpr const char* kStats = "/stats";
constexpr const char* kDeposition = "/deposition";
constexpr const char* kCell = "/cell";
constexpr const char* kStationarity = "/stationarity";

std::string snapshot_path(int k) { return fmt::format("/snapshots/{}", k); }

}  // namespace

RunRecord::RunRecord(std::string file) : file_(std::move(file)) {}
RunRecord::RunRecord(RunRecord&&) noexcept = default;
RunRecord& RunRecord::operator=(RunRecord&&) noexcept = default;
RunRecord::~RunRecord() = default;

// ---- Writing -------------------------------------------------------------------------------------

RunRecord RunRecord::create(const std::string& final_path) {
  RunRecord r(final_path);
  r.out_ = std::make_unique<RunFile>(RunFile::create(final_path));
  return r;
}

RunFile& RunRecord::out() {
  if (!out_) throw std::logic_error(file_ + ": opened for reading, not writing");
  return *out_;
}

void RunRecord::write_scene(const std::string& text) { out().write_text("/scene/text", text); }

void RunRecord::write_provenance(const Provenance& p) {
  RunFile& f = out();
  f.set_attribute(kProvenance, "wetdem_version", kVersion);
  f.set_attribute(kProvenance, "git_commit", kGitCommit);
  f.set_attribute(kProvenance, "seed", p.seed);
  f.set_attribute(kProvenance, "run_id", p.run_id);  // study check: the file is this run's
  f.set_attribute(kProvenance, "threads", p.threads);
  f.set_attribute(kProvenance, "host", p.host);
  f.set_attribute(kProvenance, "start_time", p.start_time);
  f.set_attribute(kProvenance, "attempts", static_cast<std::int64_t>(p.attempts));
  f.set_attribute(kProvenance, "end_time", p.end_time);
  f.set_attribute(kProvenance, "scene_file", p.scene_file);
  f.set_attribute(kProvenance, "command_line", p.command_line);
}

void RunRecord::write_deposition(const Deposition& d) {
  RunFile& f = out();
  f.set_attribute(kDeposition, "dt", d.dt);
  f.set_attribute(kDeposition, "stability_bound", d.stability_bound);
  f.set_attribute(kDeposition, "duration", d.duration);
  f.set_attribute(kDeposition, "steps", static_cast<std::int64_t>(d.steps));
  f.set_attribute(kDeposition, "settled", static_cast<std::int64_t>(d.settled));
  f.set_attribute(kDeposition, "rms_speed", d.rms_speed);        // in sqrt(g d_p)
  f.set_attribute(kDeposition, "height_drift", d.height_drift);  // d_p/s
  f.set_attribute(kDeposition, "until_rms_speed", d.until_rms_speed);
  f.set_attribute(kDeposition, "until_height_drift", d.until_height_drift);
  f.set_attribute(kDeposition, "kinetic_energy_per_particle", d.kinetic_energy_per_particle);
  f.set_attribute(kDeposition, "wall_seconds", d.wall_seconds);
}

void RunRecord::write_cell(const Cell& c) {
  RunFile& f = out();
  f.set_attribute(kCell, "mobile_particles", static_cast<std::int64_t>(c.mobile_particles));
  f.set_attribute(kCell, "glued_particles", static_cast<std::int64_t>(c.glued_particles));
  f.set_attribute(kCell, "v_shear", c.v_shear);
  f.set_attribute(kCell, "length_x", c.length_x);
  f.set_attribute(kCell, "length_y", c.length_y);
}

void RunRecord::write_derived(const Derived& d) {
  RunFile& f = out();
  f.set_attribute(kDerived, "stability_bound", d.stability_bound);
  f.set_attribute(kDerived, "t_c_min", d.t_c_min);
  f.set_attribute(kDerived, "characteristic_speed", d.characteristic_speed);
  f.set_attribute(kDerived, "dt", d.dt);
  f.set_attribute(kDerived, "dt_limit", d.dt_limit);
  f.set_attribute(kDerived, "steps_per_collision", d.dt > 0 ? d.t_c_min / d.dt : 0.0);
  f.set_attribute(kDerived, "steps", static_cast<std::int64_t>(d.steps));
  for (const auto& [name, value] : d.damping_an) f.set_attribute(kDerived, "damping_an." + name, value);
}

void RunRecord::write_stats(const Stats& s) {
  RunFile& f = out();
  f.set_attribute(kStats, "steps_run", static_cast<std::int64_t>(s.steps_run));
  f.set_attribute(kStats, "simulated_shear_time", s.simulated_shear_time);
  f.set_attribute(kStats, "wall_seconds", s.wall_seconds);
  f.set_attribute(kStats, "particle_steps_per_second", s.particle_steps_per_second);
  f.set_attribute(kStats, "particles", static_cast<std::int64_t>(s.particles));
}

void RunRecord::write_stationarity(bool stopped, double time, const std::string& reason,
                                   const std::vector<double>& band_phi_t,
                                   const std::vector<double>& band_phi) {
  RunFile& f = out();
  f.set_attribute(kStationarity, "stopped", static_cast<std::int64_t>(stopped));
  f.set_attribute(kStationarity, "time", time);
  f.set_attribute(kStationarity, "reason", reason);
  std::vector<double> rows;
  for (std::size_t q = 0; q < band_phi.size(); ++q) rows.insert(rows.end(), {band_phi_t[q], band_phi[q]});
  f.write_table("/stationarity/band_phi", rows, 2, {"t", "band_phi"});
}

void RunRecord::write_series(const std::vector<double>& rows, const std::vector<std::string>& columns,
                             long every_steps, const std::vector<double>& profiles,
                             const std::vector<double>& strip_centres) {
  RunFile& f = out();
  f.write_table("/series", rows, columns.size(), columns);
  f.set_attribute("/series", "every_steps", every_steps);
  f.write_table("/surface/z_surf", profiles, strip_centres.size(), {});
  f.write_table("/surface/y", strip_centres, 1, {"y"});
}

void RunRecord::write_field_window(std::size_t k, const FieldWindow& w) {
  RunFile& f = out();
  const std::string p = field_window_path(static_cast<int>(k));
  const std::size_t ny = w.ny;
  f.write_table(p + "/phi", w.phi, ny, {});
  f.write_table(p + "/vx", w.vx, ny, {});
  f.write_table(p + "/vy", w.vy, ny, {});
  f.write_table(p + "/vz", w.vz, ny, {});
  f.write_table(p + "/strain_rate", w.strain_rate, ny, {});
  f.write_table(p + "/band", w.band, ny, {});
  f.write_table(p + "/samples", w.mass_samples, ny, {});
  f.write_table(p + "/pressure", w.pressure, ny, {});
  f.write_table(p + "/bo_local", w.bo_local, ny, {});
  static const char* const kSigma[6] = {"xx", "xy", "xz", "yy", "yz", "zz"};
  for (int c = 0; c < 6; ++c) f.write_table(fmt::format("{}/sigma_{}", p, kSigma[c]), w.sigma[c], ny, {});
  f.write_table(p + "/bulk", w.bulk, ny, {});
  f.write_table(p + "/z_surf", w.z_surf, 1, {"z_surf"});
  f.write_table(p + "/band_pairs", w.band_pairs, 2, {"bo_local", "phi"});
  f.set_attribute(p, "band_pairs_cells", kBandPairsGeometric);  // fields.hpp geometric_bulk_cells
  f.set_attribute(p, "bulk_d_mean", w.geometry.d_mean);
  f.set_attribute(p, "bulk_floor_top", w.geometry.floor_top);
  f.set_attribute(p, "bulk_wall_lo", w.geometry.wall_lo);
  f.set_attribute(p, "bulk_wall_hi", w.geometry.wall_hi);
  f.set_attribute(p, "bulk_above_floor_dp", w.geometry.above_floor_dp);
  f.set_attribute(p, "bulk_below_surface_dp", w.geometry.below_surface_dp);
  f.set_attribute(p, "bulk_from_wall_dp", w.geometry.from_wall_dp);
  f.write_table(p + "/y", w.y, 1, {"y"});
  f.write_table(p + "/z", w.z, 1, {"z"});
  f.set_attribute(p, "t0", w.t0);
  f.set_attribute(p, "t1", w.t1);
  f.set_attribute(p, "samples", static_cast<std::int64_t>(w.samples));
}

void RunRecord::write_snapshot(std::size_t k, const Snapshot& s) {
  RunFile& f = out();
  const std::string g = snapshot_path(static_cast<int>(k));
  f.write_table(g + "/position", s.position, 3, {"x", "y", "z"});
  f.write_table(g + "/velocity", s.velocity, 3, {"vx", "vy", "vz"});
  f.write_table(g + "/radius", s.radius, 1, {"r"});
  f.write_table(g + "/id", s.id, 1, {"id"});
  f.write_table(g + "/fixed", s.fixed, 1, {"fixed"});
  f.set_attribute(g, "time", s.t);
}

const std::vector<std::string>& RunRecord::trace_columns() {
  static const std::vector<std::string> c{"t",  "x",  "y",  "z",  "vx", "vy", "vz", "wx",
                                          "wy", "wz", "fx", "fy", "fz", "tx", "ty", "tz"};
  return c;
}

void RunRecord::write_trace(std::int64_t particle, std::int64_t every, const std::vector<double>& rows) {
  RunFile& f = out();
  const std::string path = fmt::format("/trace/{}", particle);
  f.write_table(path, rows, trace_columns().size(), trace_columns());
  f.set_attribute(path, "particle", particle);
  f.set_attribute(path, "every", every);
}

void RunRecord::commit() { out().commit(); }

// ---- Reading -------------------------------------------------------------------------------------

RunRecord RunRecord::open(const std::string& file) { return RunRecord(file); }

bool RunRecord::verify() const { return verify_run_file(file_); }

const std::vector<std::string>& RunRecord::datasets() const {
  if (!datasets_) datasets_ = list_datasets(file_);
  return *datasets_;
}

bool RunRecord::has(const std::string& dataset) const {
  const auto& ds = datasets();
  return std::binary_search(ds.begin(), ds.end(), dataset);
}

std::optional<double> RunRecord::attribute(const std::string& object, const std::string& name) const {
  try {
    return read_attribute(file_, object, name);
  } catch (const std::runtime_error&) {
    return std::nullopt;  // absent: the run has no such record
  }
}

std::vector<double> RunRecord::table(const std::string& dataset) const {
  std::size_t cols = 0;
  return read_table(file_, dataset, cols);
}

RunRecord::Scalars RunRecord::scalars() const {
  Scalars s;
  s.shear_time = attribute(kStats, "simulated_shear_time");
  s.steps_run = attribute(kStats, "steps_run");
  s.wall_seconds = attribute(kStats, "wall_seconds");
  s.particle_steps_per_second = attribute(kStats, "particle_steps_per_second");
  s.particles = attribute(kStats, "particles");
  s.deposition_time = attribute(kDeposition, "duration");
  s.deposition_settled = attribute(kDeposition, "settled");
  s.deposition_wall_seconds = attribute(kDeposition, "wall_seconds");
  s.stationary_stop = attribute(kStationarity, "stopped");
  s.stationary_time = attribute(kStationarity, "time");
  s.v_shear = attribute(kCell, "v_shear");
  s.glued_particles = attribute(kCell, "glued_particles");
  s.dt = attribute(kDerived, "dt");
  s.steps_per_collision = attribute(kDerived, "steps_per_collision");
  if (!s.steps_per_collision && s.dt)  // written before the attribute was
    if (const auto t_c = attribute(kDerived, "t_c_min")) s.steps_per_collision = *t_c / *s.dt;
  return s;
}

std::string RunRecord::scene_text() const { return read_text(file_, "/scene/text"); }

std::map<std::string, std::string> RunRecord::provenance() const {
  return read_string_attributes(file_, kProvenance);
}

std::optional<RunRecord::Table> RunRecord::series() const {
  if (!has("/series")) return std::nullopt;
  Table t;
  t.rows = read_table(file_, "/series", t.cols);
  return t;
}

std::optional<RunRecord::Surface> RunRecord::surface() const {
  if (!(has("/surface/z_surf") && has("/surface/y") && has("/series"))) return std::nullopt;
  Surface s;
  s.strip_y = table("/surface/y");
  s.z_surf = table("/surface/z_surf");
  return s;
}

std::string RunRecord::field_window_path(int k) { return fmt::format("/fields/{}", k); }

bool RunRecord::has_field(int k, const std::string& name) const {
  return has(field_window_path(k) + "/" + name);
}

std::vector<double> RunRecord::field(int k, const std::string& name) const {
  return table(field_window_path(k) + "/" + name);
}

double RunRecord::field_attribute(int k, const std::string& name) const {
  return read_attribute(file_, field_window_path(k), name);
}

std::map<std::string, std::string> RunRecord::field_string_attributes(int k) const {
  return read_string_attributes(file_, field_window_path(k));
}

int RunRecord::field_window() const {
  const double shear_time = attribute(kStats, "simulated_shear_time").value_or(std::nan(""));
  int last = -1, last_sampled = -1, last_complete = -1;
  for (int k = 0; has_field(k, "phi"); ++k) {
    const std::string p = field_window_path(k);
    last = k;
    if (attribute(p, "samples").value_or(1) <= 0) continue;
    last_sampled = k;
    // Complete: the run reached its end (a run stopped by stop_when_stationary may not).
    const auto t1 = attribute(p, "t1");
    if (!t1 || !std::isfinite(shear_time) || *t1 <= shear_time * (1 + 1e-12) + 1e-12) last_complete = k;
  }
  return last_complete >= 0 ? last_complete : last_sampled >= 0 ? last_sampled : last;
}

std::vector<int> RunRecord::snapshots() const {
  std::vector<int> ks;
  for (const auto& d : datasets()) {
    int k = -1;
    char rest[2];
    if (std::sscanf(d.c_str(), "/snapshots/%d/positio%1[n]", &k, rest) == 2) ks.push_back(k);
  }
  std::sort(ks.begin(), ks.end());
  return ks;
}

double RunRecord::snapshot_time(int k) const { return read_attribute(file_, snapshot_path(k), "time"); }

std::vector<double> RunRecord::snapshot_table(int k, const std::string& name) const {
  return table(snapshot_path(k) + "/" + name);
}

}  // namespace wetdem
