// The band's bulk of a run file (study/results.hpp read_band_bulk) and the band scalars of the
// results (band_phi over the bulk band cells, band_bo_local their median, band_bulk_cells): a run
// file written before the mask existed has it recomputed from its fields, surface profile and cell
// geometry, to the cells a hand calculation gives; a new one has it read back.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "db/run_file.hpp"
#include "run/run_record.hpp"
#include "study/results.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

const double nan = std::nan("");

class BandBulkTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("wetdem_test_band_bulk_{}", ::getpid());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// The grid: 8 columns of 1 mm (y centres 0.5 .. 7.5 mm, Ly = 8 mm), 8 rows of 1 mm (z centres
// 0.5 .. 7.5 mm).
constexpr int ny = 8, nz = 8;
// φ(k, j) = 0.3 + 0.01 k + 0.001 j: every cell distinct, and no selection by φ could give the
// cells below (φ grows with height, the bulk is cut by the surface and the walls).
double phi_at(int k, int j) { return 0.3 + 0.01 * k + 0.001 * j; }
const std::vector<double> kY{0.5e-3, 1.5e-3, 2.5e-3, 3.5e-3, 4.5e-3, 5.5e-3, 6.5e-3, 7.5e-3};

// A run file as wetdem wrote it before issue 18: the cell's diameters 0.8 and 1.2 mm (d_mean 1 mm,
// rough walls: the glued layers 1.2 mm deep on the floor and the side walls at y = 0 and 8 mm), a
// series at t = 0, 0.5, 1, 1.5 s with its surface profile on 8 strips at the column centres, and
// the field window [0.5, 1.5] s with band_pairs_cells = "band and bulk" and no mask. The window's
// surface averages the samples at 0.5, 1 and 1.5 s to 7 mm in every column but columns 3, 4, 5
// (6, 5 and NaN: empty); the sample at t = 0 (outside the window) is far off and must not count.
void write_old_run(const std::string& file, bool with_surface = true) {
  RunFile rf = RunFile::create(file);
  rf.write_text("/scene/text", "[cell]\ndiameter_min = 0.8e-3\ndiameter_max = 1.2e-3\n");
  rf.set_attribute("/cell", "glued_particles", std::int64_t{100});
  rf.set_attribute("/stats", "simulated_shear_time", 1.5);
  rf.write_table("/series", {0, 1, 0.5, 1, 1.0, 1, 1.5, 1}, 2, {"t", "A_over_A0"});
  if (with_surface) {
    std::vector<double> prof(ny, 50e-3);  // t = 0: outside the window
    for (double off : {-0.5e-3, 0.0, 0.5e-3})
      for (int j = 0; j < ny; ++j)
        prof.push_back(j == 3 ? 6e-3 - off : j == 4 ? 5e-3 : j == 5 ? nan : 7e-3 + off);
    rf.write_table("/surface/z_surf", prof, ny, {});
    rf.write_table("/surface/y", kY, 1, {"y"});
  }
  std::vector<double> phi, band, bo;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      phi.push_back(phi_at(k, j));
      band.push_back(j == 1 || j == 3 || j == 4);  // the band: columns 1, 3 and 4 at every height
      bo.push_back(k == 2 && j == 3 ? 10 : k == 3 && j == 3 ? 20 : k == 2 && j == 4 ? 1000 : 1e5);
    }
  rf.write_table("/fields/0/phi", phi, ny, {});
  rf.write_table("/fields/0/band", band, ny, {});
  rf.write_table("/fields/0/bo_local", bo, ny, {});
  rf.write_table("/fields/0/y", kY, 1, {"y"});
  std::vector<double> z;
  for (int k = 0; k < nz; ++k) z.push_back((k + 0.5) * 1e-3);
  rf.write_table("/fields/0/z", z, 1, {"z"});
  rf.write_table("/fields/0/band_pairs", {}, 2, {"bo_local", "phi"});
  rf.set_attribute("/fields/0", "band_pairs_cells", "band and bulk");
  rf.set_attribute("/fields/0", "t0", 0.5);
  rf.set_attribute("/fields/0", "t1", 1.5);
  rf.set_attribute("/fields/0", "samples", std::int64_t{10});
  rf.commit();
}

// The bulk by hand: z_c >= 1.2 + 1.0 = 2.2 mm (rows k >= 2), z_c <= z_surf - 2 mm (5 mm in most
// columns: k <= 4; column 3 4 mm: k <= 3; column 4 3 mm: k <= 2; column 5 none), and y_c within
// [1.2 + 1, 8 - 1.2 - 1] = [2.2, 5.8] mm (columns 2 to 5: column 1, in the band, is next to the
// wall's glued layer and not bulk).
bool expected_bulk(int k, int j) {
  const int top[ny] = {4, 4, 4, 3, 2, -1, 4, 4};
  return j >= 2 && j <= 5 && k >= 2 && k <= top[j];
}

TEST_F(BandBulkTest, AnOldRunFileHasItsMaskRecomputed) {
  const std::string file = path("old.h5");
  write_old_run(file);
  const BandBulk b = read_band_bulk(file, 0);
  EXPECT_FALSE(b.stored);
  EXPECT_EQ(b.why, "");
  EXPECT_DOUBLE_EQ(b.geometry.floor_top, 1.2e-3);
  EXPECT_DOUBLE_EQ(b.geometry.wall_lo, 1.2e-3);
  EXPECT_DOUBLE_EQ(b.geometry.wall_hi, 6.8e-3);
  EXPECT_DOUBLE_EQ(b.geometry.d_mean, 1.0e-3);
  ASSERT_EQ(b.z_surf.size(), std::size_t(ny));
  EXPECT_NEAR(b.z_surf[0], 7e-3, 1e-15);
  EXPECT_NEAR(b.z_surf[3], 6e-3, 1e-15);
  EXPECT_NEAR(b.z_surf[4], 5e-3, 1e-15);
  EXPECT_TRUE(std::isnan(b.z_surf[5]));
  ASSERT_EQ(b.bulk.size(), std::size_t(ny * nz));
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      EXPECT_EQ(b.bulk[k * ny + j], expected_bulk(k, j)) << "k " << k << " j " << j;
  // The bulk band cells: (2, 3), (2, 4), (3, 3); every band cell: the 24 of columns 1, 3 and 4.
  EXPECT_EQ(b.cells(), (std::vector<std::size_t>{2 * ny + 3, 2 * ny + 4, 3 * ny + 3}));
  EXPECT_EQ(b.cells(BandSelection::all_band).size(), 24u);

  const auto r = read_run_results(file);
  EXPECT_EQ(r.at("band_cells"), 24);
  EXPECT_EQ(r.at("band_bulk_cells"), 3);
  EXPECT_NEAR(r.at("band_phi"), (phi_at(2, 3) + phi_at(3, 3) + phi_at(2, 4)) / 3, 1e-15);
  EXPECT_EQ(r.at("band_bo_local"), 20);  // the median of 10, 20 and 1000 (the mean would be 343)
  double all = 0;
  for (int k = 0; k < nz; ++k) all += phi_at(k, 1) + phi_at(k, 3) + phi_at(k, 4);
  EXPECT_NEAR(r.at("band_phi_all"), all / 24, 1e-15);
}

TEST_F(BandBulkTest, WithoutASurfaceThereIsNoMaskAndNoBulkScalar) {
  const std::string file = path("nosurf.h5");
  write_old_run(file, false);
  const BandBulk b = read_band_bulk(file, 0);
  EXPECT_TRUE(b.bulk.empty());
  EXPECT_NE(b.why.find("no surface profile"), std::string::npos) << b.why;
  EXPECT_TRUE(b.cells().empty());
  const auto r = read_run_results(file);
  EXPECT_EQ(r.count("band_phi"), 0u);  // absent, never zero
  EXPECT_EQ(r.count("band_bulk_cells"), 0u);
  EXPECT_EQ(r.count("band_bo_local"), 0u);
  EXPECT_EQ(r.at("band_cells"), 24);
}

TEST_F(BandBulkTest, ANewRunFileHasItsMaskReadBack) {
  const std::string file = path("new.h5");
  {
    RunRecord rec = RunRecord::create(file);
    rec.write_scene("[cell]\ndiameter_min = 0.8e-3\ndiameter_max = 1.2e-3\n");
    RunRecord::FieldWindow w;
    w.ny = 2;
    w.phi = {0.6, 0.5, 0.4, 0.3};
    w.vx = w.vy = w.vz = w.strain_rate = w.mass_samples = w.pressure = {1, 1, 1, 1};
    for (auto& s : w.sigma) s = {1, 1, 1, 1};
    w.band = {1, 1, 1, 0};
    w.bo_local = {5, 7, 9, 11};
    w.bulk = {0, 1, 1, 1};  // as the observer wrote it: read back, not recomputed
    w.z_surf = {3e-3, 3.5e-3};
    w.geometry = {.d_mean = 1e-3, .floor_top = 1.2e-3, .wall_lo = 0.2e-3, .wall_hi = 1.8e-3,
                  .above_floor_dp = 1, .below_surface_dp = 2, .from_wall_dp = 1};
    w.band_pairs = {7, 0.5, 9, 0.4};
    w.y = {0.5e-3, 1.5e-3};
    w.z = {0.5e-3, 1.5e-3};
    w.t0 = 0, w.t1 = 1, w.samples = 3;
    rec.write_field_window(0, w);
    rec.commit();
  }
  const BandBulk b = read_band_bulk(file, 0);
  EXPECT_TRUE(b.stored);
  EXPECT_EQ(b.bulk, (std::vector<std::uint8_t>{0, 1, 1, 1}));
  EXPECT_EQ(b.cells(), (std::vector<std::size_t>{1, 2}));
  EXPECT_EQ(b.z_surf, (std::vector<double>{3e-3, 3.5e-3}));
  EXPECT_EQ(b.geometry.floor_top, 1.2e-3);
  EXPECT_EQ(b.geometry.wall_hi, 1.8e-3);
  EXPECT_EQ(b.geometry.from_wall_dp, 1);
  const auto r = read_run_results(file);
  EXPECT_EQ(r.at("band_bulk_cells"), 2);
  EXPECT_NEAR(r.at("band_phi"), 0.45, 1e-15);
  EXPECT_EQ(r.at("band_bo_local"), 8);  // the median of 7 and 9
  EXPECT_EQ(RunRecord::open(file).field_string_attributes(0).at("band_pairs_cells"),
            kBandPairsGeometric);
}

}  // namespace
}  // namespace wetdem
