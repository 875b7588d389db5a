// RunRecord (run/run_record.hpp), the run file's layout: what the writers put in reads back
// exactly through the readers, under the dataset names the header documents, and what a run does
// not have reads as absent.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "run/run_record.hpp"

namespace fs = std::filesystem;
using wetdem::RunRecord;

namespace {

class RunRecordTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "wetdem_run_record_XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

RunRecord::FieldWindow window(double t0, double t1, std::size_t samples, double phi) {
  RunRecord::FieldWindow w;
  w.ny = 2;
  w.phi = {phi, 0.5, 0.4, 0.3};
  w.vx = {-1, 1, -0.5, 0.5};
  w.vy = w.vz = {0, 0, 0, 0};
  w.strain_rate = {2, 2, 1, 1};
  w.band = {1, 1, 0, 0};
  w.mass_samples = {3, 3, 3, 3};
  w.pressure = {10, 20, std::nan(""), 5};
  w.bo_local = {0.1, 0.05, std::nan(""), 0.2};
  for (int c = 0; c < 6; ++c) w.sigma[c] = {1.0 * c, 2, 3, 4};
  w.band_pairs = {0.1, phi};
  w.bulk = {0, 1, 1, 0};
  w.z_surf = {2.5, 2.5};
  w.geometry = {.d_mean = 1.0, .floor_top = 0.25, .wall_lo = 0.25, .wall_hi = 1.75,
                .above_floor_dp = 1, .below_surface_dp = 2, .from_wall_dp = 1};
  w.y = {0.5, 1.5};
  w.z = {0.5, 1.5};
  w.t0 = t0, w.t1 = t1, w.samples = samples;
  return w;
}

TEST_F(RunRecordTest, WhatIsWrittenReadsBackUnderTheDocumentedNames) {
  const std::string file = path("run.h5");
  {
    RunRecord r = RunRecord::create(file);
    r.write_scene("[simulation]\ndt = 1e-6\n");
    RunRecord::Provenance p;
    p.seed = 7, p.run_id = "abcd", p.threads = 2, p.attempts = 3;
    r.write_provenance(p);
    r.write_deposition({1e-5, 2e-5, 0.25, 250, true, 0.01, 0.02, 0.05, 0.1, 1e-9, 3.5});
    r.write_cell({100, 20, 0.16, 0.01, 0.02});
    r.write_derived({2e-6, 1e-5, 4e-5, 0.3, 1e-6, 1000, {{"beads", 0.4}}});
    r.write_stats({1000, 1e-3, 12.0, 8e6, 100});
    r.write_stationarity(false, 1e-3, "ran the full duration", {0.5, 1.0}, {0.58, 0.59});
    r.write_series({0, 1, 1e-3, 1.01}, {"t", "A_over_A0"}, 500, {1, 2, 3, 1, 2, 3.5}, {0.1, 0.2, 0.3});
    r.write_field_window(0, window(0.0, 5e-4, 4, 0.6));
    r.write_field_window(1, window(5e-4, 1e-3, 4, 0.7));
    r.write_snapshot(0, {1e-3, {1, 2, 3}, {0.5}, {0, 0, 1}, {42}, {0}});
    r.write_trace(42, 10, std::vector<double>(16, 1.5));
    r.commit();
  }
  const RunRecord r = RunRecord::open(file);
  EXPECT_TRUE(r.verify());
  for (const char* d : {"/scene/text", "/series", "/surface/y", "/surface/z_surf", "/stationarity/band_phi",
                        "/fields/1/phi", "/fields/1/vx", "/fields/1/vy", "/fields/1/vz", "/fields/1/strain_rate",
                        "/fields/1/band", "/fields/1/samples", "/fields/1/pressure", "/fields/1/bo_local",
                        "/fields/1/sigma_xx", "/fields/1/sigma_xy", "/fields/1/sigma_xz", "/fields/1/sigma_yy",
                        "/fields/1/sigma_yz", "/fields/1/sigma_zz", "/fields/1/bulk", "/fields/1/z_surf",
                        "/fields/1/band_pairs", "/fields/1/y", "/fields/1/z", "/snapshots/0/position",
                        "/snapshots/0/velocity", "/snapshots/0/radius",
                        "/snapshots/0/id", "/snapshots/0/fixed", "/trace/42"})
    EXPECT_TRUE(r.has(d)) << d;
  EXPECT_EQ(r.datasets().size(), 31u + 20u);  // and nothing else: window 0 has the same 20 tables

  EXPECT_EQ(r.scene_text(), "[simulation]\ndt = 1e-6\n");
  const auto prov = r.provenance();
  EXPECT_EQ(prov.at("run_id"), "abcd");
  const RunRecord::Scalars s = r.scalars();
  EXPECT_EQ(s.shear_time, 1e-3);
  EXPECT_EQ(s.steps_run, 1000);
  EXPECT_EQ(s.particles, 100);
  EXPECT_EQ(s.deposition_time, 0.25);
  EXPECT_EQ(s.deposition_settled, 1);
  EXPECT_EQ(s.deposition_wall_seconds, 3.5);
  EXPECT_EQ(s.stationary_stop, 0);
  EXPECT_EQ(s.v_shear, 0.16);
  EXPECT_EQ(s.dt, 1e-6);
  EXPECT_DOUBLE_EQ(*s.steps_per_collision, 40.0);  // t_c_min / dt = 4e-5 / 1e-6

  const auto series = r.series();
  ASSERT_TRUE(series);
  EXPECT_EQ(series->cols, 2u);
  EXPECT_EQ(series->rows, (std::vector<double>{0, 1, 1e-3, 1.01}));
  const auto surface = r.surface();
  ASSERT_TRUE(surface);
  EXPECT_EQ(surface->strip_y, (std::vector<double>{0.1, 0.2, 0.3}));
  EXPECT_EQ(surface->z_surf, (std::vector<double>{1, 2, 3, 1, 2, 3.5}));

  EXPECT_EQ(r.field_window(), 1);  // both complete: the last
  EXPECT_EQ(r.field(1, "phi"), (std::vector<double>{0.7, 0.5, 0.4, 0.3}));
  EXPECT_EQ(r.field(1, "sigma_yz"), (std::vector<double>{4, 2, 3, 4}));
  EXPECT_TRUE(std::isnan(r.field(1, "pressure")[2]));
  EXPECT_EQ(r.field_attribute(1, "t0"), 5e-4);
  EXPECT_EQ(r.field_attribute(1, "samples"), 4);
  EXPECT_EQ(r.field_string_attributes(1).at("band_pairs_cells"), wetdem::kBandPairsGeometric);
  EXPECT_EQ(r.field(1, "bulk"), (std::vector<double>{0, 1, 1, 0}));
  EXPECT_EQ(r.field(1, "z_surf"), (std::vector<double>{2.5, 2.5}));
  EXPECT_EQ(r.field_attribute(1, "bulk_floor_top"), 0.25);
  EXPECT_EQ(r.field_attribute(1, "bulk_d_mean"), 1.0);
  EXPECT_EQ(r.field_attribute(1, "bulk_wall_hi"), 1.75);
  EXPECT_EQ(r.field_attribute(1, "bulk_from_wall_dp"), 1.0);
  EXPECT_EQ(RunRecord::field_window_path(1), "/fields/1");

  EXPECT_EQ(r.snapshots(), (std::vector<int>{0}));
  EXPECT_EQ(r.snapshot_time(0), 1e-3);
  EXPECT_EQ(r.snapshot_table(0, "id"), (std::vector<double>{42}));
  EXPECT_EQ(RunRecord::trace_columns().size(), 16u);
}

TEST_F(RunRecordTest, WhatARunDoesNotHaveIsAbsent) {
  const std::string file = path("run.h5");
  {
    RunRecord r = RunRecord::create(file);
    r.write_scene("x = 1\n");
    r.write_stats({10, 1e-5, 1.0, 1e3, 2});
    r.commit();
  }
  const RunRecord r = RunRecord::open(file);
  const RunRecord::Scalars s = r.scalars();
  EXPECT_EQ(s.steps_run, 10);
  EXPECT_FALSE(s.deposition_time);
  EXPECT_FALSE(s.v_shear);
  EXPECT_FALSE(s.stationary_stop);
  EXPECT_FALSE(r.series());
  EXPECT_FALSE(r.surface());
  EXPECT_EQ(r.field_window(), -1);
  EXPECT_TRUE(r.snapshots().empty());
  EXPECT_THROW(r.field(0, "phi"), std::runtime_error);
}

TEST_F(RunRecordTest, AStoppedRunUsesItsLastCompleteWindow) {
  const std::string file = path("run.h5");
  {
    RunRecord r = RunRecord::create(file);
    r.write_stats({700, 7e-4, 1.0, 1e3, 2});  // stopped inside the second window
    r.write_field_window(0, window(0.0, 5e-4, 4, 0.6));
    r.write_field_window(1, window(5e-4, 1e-3, 2, 0.7));
    r.commit();
  }
  EXPECT_EQ(RunRecord::open(file).field_window(), 0);
}

TEST_F(RunRecordTest, AMissingFileFailsAtTheFirstReadNamingIt) {
  const std::string file = path("nothing.h5");
  const RunRecord r = RunRecord::open(file);
  try {
    r.datasets();
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
  }
  EXPECT_THROW(r.verify(), std::runtime_error);
}

}  // namespace
