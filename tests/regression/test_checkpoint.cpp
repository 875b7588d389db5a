// Checkpoint and restart: a run saved between two steps, written to an HDF5 checkpoint, read back
// and restored into a fresh System of the same scene continues bit for bit (positions,
// velocities, forces, histories, walls, clock), with 1 and 2 threads, across neighbour-list
// rebuilds and re-sorts after the restart. A deposition interrupted at a progress check and
// resumed gives the uninterrupted bed and DepositionResult. Checkpoints of another scene and
// damaged files are refused with a message naming what is wrong.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "db/checkpoint.hpp"
#include "db/run_file.hpp"
#include "engine/cell.hpp"
#include "engine/system.hpp"
#include "tests/support/beds.hpp"

namespace fs = std::filesystem;
using namespace wetdem;

namespace {

// The ~50-particle polydisperse wet box of test_determinism.cpp (capillary bridges, rolling and
// sliding friction), periodic in x and y, with sorting on, a floor sliding along x and a lid
// moving down along its normal (which keeps every particle a candidate of that wall).
Scene wet_box(int n_side = 4, std::uint64_t seed = 42, bool lid = true) {
  test::RandomBed bed;
  bed.n_side = n_side;
  bed.seed = seed;
  Scene s = test::random_bed(bed, {test::regression_beads()}, "checkpoint");
  s.sort = true;
  if (lid) {
    WallSpec top;
    top.point = {0, 0, 3.2e-3};
    top.normal = {0, 0, -1};
    top.velocity = {0, 0, -0.01};
    s.walls.push_back(top);
  }
  return s;
}

// A small rough-walled shear cell whose deposition settles in a few hundred checks.
const char* kSmallCell = R"(
[simulation]
duration = 0.1
[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6
friction = 0.1
rolling_friction = 0.005
surface_tension = 0.02
contact_angle_deg = 20
bridge_volume = 1e-10
[cell]
size_dp = [6, 8, 8]
fill_height_dp = 4
material = "beads"
seed = 5
[cell.deposition]
max_duration = 0.5
)";

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "wetdem_checkpoint_XXXXXX").string();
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

StateArchive saved(const System& s) {
  StateArchive ar;
  s.save_state(ar);
  return ar;
}

// Through the file, as a restart would see it.
StateArchive round_trip(const StateArchive& ar, const std::string& file) {
  write_checkpoint(file, ar, {{"scene", "test"}});
  return read_checkpoint(file);
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  // memcmp of an empty vector's data() (null) is undefined, even for 0 bytes (UBSan).
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}

template <class T>
double max_abs_diff(const std::vector<T>& a, const std::vector<T>& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if constexpr (std::is_same_v<T, Vec3>)
      for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(a[i][k] - b[i][k]));
    else
      d = std::max(d, std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i])));
  }
  return d;
}

template <class T>
void expect_same_array(const std::vector<T>& a, const std::vector<T>& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_EQ(max_abs_diff(a, b), 0.0) << what;
  if (!a.empty()) {  // memcmp of data() == nullptr is undefined, even for 0 bytes
    EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(T)))
        << what << ": not bitwise equal";
  }
}

void expect_same_history(const std::vector<ContactHistory>& a, const std::vector<ContactHistory>& b,
                         const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  std::vector<Vec3> fa, fb, ra, rb;
  std::vector<int> ba, bb, ta, tb;
  for (const auto& h : a)
    fa.push_back(h.ft), ra.push_back(h.xr), ba.push_back(h.bridge), ta.push_back(h.touching);
  for (const auto& h : b)
    fb.push_back(h.ft), rb.push_back(h.xr), bb.push_back(h.bridge), tb.push_back(h.touching);
  expect_same_array(fa, fb, what + " ft");
  expect_same_array(ra, rb, what + " xr");
  EXPECT_EQ(ba, bb) << what << " bridge";
  EXPECT_EQ(ta, tb) << what << " touching";
}

// Everything observable, then everything saved (which is everything the future depends on).
void expect_identical(const System& a, const System& b) {
  const Particles& p = a.particles();
  const Particles& q = b.particles();
  expect_same_array(p.x, q.x, "x");
  expect_same_array(p.v, q.v, "v");
  expect_same_array(p.w, q.w, "w");
  expect_same_array(p.f, q.f, "f");
  expect_same_array(p.t, q.t, "t");
  expect_same_array(p.r, q.r, "r");
  expect_same_array(p.m, q.m, "m");
  expect_same_array(p.inv_m, q.inv_m, "inv_m");
  expect_same_array(p.inv_i, q.inv_i, "inv_i");
  EXPECT_EQ(p.material, q.material);
  EXPECT_EQ(p.fixed, q.fixed);
  EXPECT_EQ(p.id, q.id) << "particle order";
  EXPECT_EQ(a.time(), b.time());
  EXPECT_EQ(a.step_count(), b.step_count());
  EXPECT_EQ(a.dt(), b.dt());
  expect_same_array(a.wall_forces(), b.wall_forces(), "wall forces");
  for (std::size_t w = 0; w < a.walls().size(); ++w) {
    EXPECT_EQ(a.walls()[w].point, b.walls()[w].point) << "wall " << w;
    EXPECT_EQ(a.walls()[w].velocity, b.walls()[w].velocity) << "wall " << w;
  }
  expect_same_history(a.pair_history(), b.pair_history(), "pair history");
  expect_same_history(a.wall_history(), b.wall_history(), "wall history");
  EXPECT_EQ(a.neighbors().offset, b.neighbors().offset);
  EXPECT_EQ(a.neighbors().partner, b.neighbors().partner);
  EXPECT_EQ(a.neighbors().builds, b.neighbors().builds);
  const StateArchive sa = saved(a), sb = saved(b);
  ASSERT_EQ(sa.entries().size(), sb.entries().size());
  for (const auto& [name, values] : sa.entries())
    EXPECT_TRUE(sb.has(name) && same_bits(values, sb.get(name))) << name;
}

std::vector<std::int64_t> ids(const System& s) { return s.particles().id; }

}  // namespace

TEST_F(CheckpointTest, RestartedRunContinuesBitForBit) {
  // 3000 steps straight against 1100 + checkpoint + 1900: the restart falls between rebuilds
  // (~20 in the run), and the re-sorts after it must reorder particles.
  const Scene scene = wet_box();
  const long n = 3000, k = 1100;
  const Vec3 floor_v{0.02, 0.005, 0};  // not the scene's: only the checkpoint knows it
  for (int threads : {1, 2}) {
    SCOPED_TRACE("threads = " + std::to_string(threads));
    System straight(scene, threads), first(scene, threads);
    straight.set_wall_velocity(0, floor_v);
    first.set_wall_velocity(0, floor_v);
    straight.run(n);
    first.run(k);
    const StateArchive ar = round_trip(saved(first), path("run.h5"));
    EXPECT_EQ(System::saved_threads(ar), threads);

    System resumed(scene, threads);
    resumed.restore_state(ar);
    expect_identical(first, resumed);  // restored as saved, before any step
    const long builds_at_restart = resumed.neighbors().builds;
    const auto order_at_restart = ids(resumed);
    resumed.run(n - k);
    EXPECT_GE(resumed.neighbors().builds, builds_at_restart + 3) << "rebuilds after the restart";
    EXPECT_NE(ids(resumed), order_at_restart) << "a re-sort after the restart must reorder";
    EXPECT_GT(resumed.bridges(), 0u) << "the capillary path must be exercised";
    EXPECT_GT(resumed.contacts(), 0u);
    expect_identical(straight, resumed);
  }
}

TEST_F(CheckpointTest, ResumedOnAnotherThreadCountContinuesBitForBit) {
  // A threaded step sums each particle's forces in the one-thread order (engine/system.hpp,
  // Domain), so a checkpoint of a two-thread run resumed on one thread continues exactly as a
  // one-thread run from the start, and the other way round.
  const Scene scene = wet_box();
  const long n = 3000, k = 1100;
  for (const auto& [before, after] : {std::pair{2, 1}, std::pair{1, 2}}) {
    SCOPED_TRACE("threads " + std::to_string(before) + " then " + std::to_string(after));
    System straight(scene, after), first(scene, before);
    straight.run(n);
    first.run(k);
    const StateArchive ar = round_trip(saved(first), path("threads.h5"));
    EXPECT_EQ(System::saved_threads(ar), before);
    System resumed(scene, after);
    resumed.restore_state(ar);
    resumed.run(n - k);
    EXPECT_GT(resumed.neighbors().builds, 3);
    expect_identical(straight, resumed);
  }
}

TEST_F(CheckpointTest, RestartRightAfterARebuildAndAtStepZero) {
  // The edge cases of the list's life: a checkpoint taken in the step that rebuilt it, and one of
  // the freshly constructed system.
  const Scene scene = wet_box();
  System probe(scene, 1);
  long rebuilt_at = -1;
  for (long s = 1; s <= 2000 && rebuilt_at < 0; ++s) {
    const long b = probe.neighbors().builds;
    probe.step();
    if (probe.neighbors().builds > b && s > 200) rebuilt_at = s;
  }
  ASSERT_GT(rebuilt_at, 0);
  for (long k : {0L, rebuilt_at}) {
    SCOPED_TRACE("checkpoint at step " + std::to_string(k));
    System straight(scene, 2), first(scene, 2);
    straight.run(rebuilt_at + 700);
    first.run(k);
    System resumed(scene, 2);
    resumed.restore_state(round_trip(saved(first), path("edge.h5")));
    resumed.run(rebuilt_at + 700 - k);
    expect_identical(straight, resumed);
  }
}

TEST_F(CheckpointTest, DryPouredDepositionResumesToTheSameBedAndShear) {
  // cell.deposition.dry, as run/driver.cpp does it: bridges off for the deposition (also after a
  // resume in it), back on when shear starts. Resumed from a checkpoint at the 4th check, the bed,
  // and 300 steps of shear with the bridges formed at its contacts, are the same bit for bit.
  const Scene s = parse_scene(kSmallCell, "small-cell", {"cell.deposition.dry=true"});
  ASSERT_TRUE(s.cell && s.cell->deposition_dry);
  auto shear = [&s](System& sys) {
    sys.set_bridges(true);
    start_shear(sys, s);
    sys.run(300);
  };
  System straight(s, 1);
  straight.set_bridges(false);
  DepositionMonitor monitor(s);
  int checks = 0;
  const std::string mid_file = path("dry-deposition.h5");
  deposit(straight, s, monitor, [&](const System& sys, const DepositionCheck&) {
    if (++checks != 4) return;
    StateArchive ar = saved(sys);
    monitor.save_state(ar, "deposition/");
    write_checkpoint(mid_file, ar, {{"phase", "deposition"}});
  });
  ASSERT_GT(checks, 4);
  EXPECT_EQ(straight.bridges(), 0u);
  shear(straight);
  EXPECT_GT(straight.bridges(), 0u);

  const StateArchive ar = read_checkpoint(mid_file);
  System resumed(s, 1);
  resumed.restore_state(ar);
  resumed.set_bridges(false);
  DepositionMonitor m(s);
  m.restore_state(ar, "deposition/");
  deposit(resumed, s, m);
  shear(resumed);
  expect_identical(straight, resumed);
}

TEST_F(CheckpointTest, InterruptedDepositionResumesToTheSameBed) {
  // The uninterrupted deposition saves a checkpoint (the System and the deposition monitor's
  // height history, as `wetdem run` does before it stops on a signal) at its 4th progress check,
  // and keeps those of its last three checks. Resumed from the 4th (the window not yet full) or
  // from two checks before the end (the drift judged on the saved history), deposit() runs the
  // remaining checks to the same bed and result; resumed from the last, it stops at once with
  // that result. Resumed without the history, it would stop later: the state is needed.
  const Scene s = parse_scene(kSmallCell, "small-cell");
  ASSERT_TRUE(s.cell);
  System straight(s, 1);
  DepositionMonitor monitor(s);
  int checks = 0;
  std::vector<StateArchive> recent;  // the last three checks' states, oldest first
  const std::string mid_file = path("deposition.h5");
  const DepositionResult r = deposit(straight, s, monitor, [&](const System& sys, const DepositionCheck&) {
    ++checks;
    StateArchive ar = saved(sys);
    monitor.save_state(ar, "deposition/");
    if (checks == 4) write_checkpoint(mid_file, ar, {{"phase", "deposition"}});
    recent.push_back(std::move(ar));
    if (recent.size() > 3) recent.erase(recent.begin());
  });
  ASSERT_TRUE(r.settled) << "rms " << r.last.rms_speed << " drift " << r.last.height_drift;
  ASSERT_GT(static_cast<long>(checks), monitor.window_steps() / kDepositionCheckSteps + 3)
      << "the window fills before the end";
  EXPECT_EQ(r.steps % kDepositionCheckSteps, 0);
  EXPECT_EQ(read_checkpoint_attributes(mid_file).at("phase"), "deposition");

  auto expect_same_result = [&r](const DepositionResult& q) {
    EXPECT_EQ(q.steps, r.steps);
    EXPECT_EQ(q.duration, r.duration);
    EXPECT_EQ(q.settled, r.settled);
    EXPECT_EQ(q.last.rms_speed, r.last.rms_speed);
    EXPECT_EQ(q.last.mean_height, r.last.mean_height);
    EXPECT_EQ(q.last.height_drift, r.last.height_drift);
    EXPECT_EQ(q.last.kinetic_energy, r.last.kinetic_energy);
  };
  struct Case {
    const char* name;
    StateArchive ar;
    int more;  // progress calls after the resume
  };
  const std::vector<Case> cases{{"resumed at check 4", read_checkpoint(mid_file), checks - 4},
                                {"resumed two checks before the end",
                                 round_trip(recent.front(), path("late.h5")), 2},
                                {"resumed at the last check",
                                 round_trip(recent.back(), path("last.h5")), 0}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    System resumed(s, 1);
    resumed.restore_state(c.ar);
    DepositionMonitor m(s);
    m.restore_state(c.ar, "deposition/");
    int more = 0;
    expect_same_result(deposit(resumed, s, m, [&](const System&, const DepositionCheck&) { ++more; }));
    EXPECT_EQ(more, c.more) << "progress resumes with the next check";
    expect_identical(straight, resumed);
  }
  {
    SCOPED_TRACE("resumed two checks before the end without the height history");
    System resumed(s, 1);
    resumed.restore_state(recent.front());
    DepositionMonitor fresh(s);
    const DepositionResult q = deposit(resumed, s, fresh);
    EXPECT_GT(q.steps, r.steps) << "the drift window must refill: a later stop";
  }
  // The deposition call without a monitor refuses a system past step 0.
  {
    System resumed(s, 1);
    resumed.restore_state(recent.front());
    EXPECT_THROW(deposit(resumed, s), std::logic_error);
  }
  // A shear-phase state is not a deposition in progress.
  start_shear(straight, s);
  straight.run(10);
  DepositionMonitor other(s);
  EXPECT_THROW(deposit(straight, s, other), std::logic_error);
}

TEST_F(CheckpointTest, CheckpointOfAnotherSceneIsRefused) {
  System source(wet_box(), 1);
  source.run(50);
  const StateArchive ar = saved(source);
  auto refused = [&ar](const Scene& scene, const std::string& expect_in_message) {
    System target(scene, 1);
    const StateArchive before = saved(target);
    try {
      target.restore_state(ar);
      ADD_FAILURE() << "restore_state accepted " << expect_in_message;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(expect_in_message), std::string::npos) << e.what();
    }
    // A refused checkpoint leaves the system as it was.
    for (const auto& [name, values] : before.entries())
      EXPECT_TRUE(same_bits(values, saved(target).get(name))) << name;
  };
  refused(wet_box(3), "holds 48 particles and 2 walls, this scene has 27 and 2");
  refused(wet_box(4, 42, false), "holds 48 particles and 2 walls, this scene has 48 and 1");
  refused(wet_box(4, 7), "differs from this scene's in radius");  // same count, other radii
  Scene other_skin = wet_box();
  other_skin.skin = 1e-4;
  refused(other_skin, "skin");

  StateArchive incomplete = ar;
  incomplete.entries().erase("system/pairs/active");
  System target(wet_box(), 1);
  EXPECT_THROW(target.restore_state(incomplete), std::runtime_error);
  StateArchive bad_list = ar;
  bad_list.entries()["system/neighbors/partner"][0] = 1e6;  // out of range
  EXPECT_THROW(target.restore_state(bad_list), std::runtime_error);
}

TEST_F(CheckpointTest, FileStoresEntriesExactly) {
  StateArchive ar;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> odd = {-0.0,
                             std::numeric_limits<double>::denorm_min(),
                             std::numeric_limits<double>::max(),
                             -inf,
                             9007199254740992.0,
                             0.1 + 0.2};
  double nan_payload;
  const std::uint64_t bits = 0x7ff8000000000123ULL;
  std::memcpy(&nan_payload, &bits, sizeof bits);
  odd.push_back(nan_payload);
  ar.put("a/b/odd", odd);
  ar.put("a/empty", std::vector<double>{});
  ar.put("scalar", 3.5);
  std::vector<double> big(10000);
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = std::sin(static_cast<double>(i)) * 1e-7;
  ar.put("big", big);  // large enough to be chunked and compressed
  const std::string file = path("exact.h5");
  write_checkpoint(file, ar, {{"scene", "configs/ci.toml"}, {"phase", "shear"}});
  EXPECT_FALSE(fs::exists(file + ".tmp"));
  const StateArchive back = read_checkpoint(file);
  ASSERT_EQ(back.entries().size(), ar.entries().size());
  for (const auto& [name, values] : ar.entries())
    EXPECT_TRUE(back.has(name) && same_bits(values, back.get(name))) << name;
  const auto attrs = read_checkpoint_attributes(file);
  EXPECT_EQ(attrs.size(), 2u);
  EXPECT_EQ(attrs.at("scene"), "configs/ci.toml");
  EXPECT_EQ(attrs.at("phase"), "shear");

  // An empty archive without attributes is a valid checkpoint too.
  write_checkpoint(path("empty.h5"), StateArchive{});
  EXPECT_TRUE(read_checkpoint(path("empty.h5")).entries().empty());
  EXPECT_TRUE(read_checkpoint_attributes(path("empty.h5")).empty());
}

TEST_F(CheckpointTest, BadNamesAndBadFilesAreRefused) {
  StateArchive bad;
  bad.put("a//b", 1.0);
  EXPECT_THROW(write_checkpoint(path("bad.h5"), bad), std::invalid_argument);
  StateArchive clash;
  clash.put("a", 1.0);
  clash.put("a/b", 2.0);
  EXPECT_THROW(write_checkpoint(path("clash.h5"), clash), std::runtime_error);
  EXPECT_FALSE(fs::exists(path("clash.h5")));
  EXPECT_FALSE(fs::exists(path("clash.h5.tmp")));

  auto refused = [](const std::string& file, const std::string& expect_in_message) {
    try {
      read_checkpoint(file);
      ADD_FAILURE() << file << " was accepted";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(file), std::string::npos) << what;
      EXPECT_NE(what.find(expect_in_message), std::string::npos) << what;
    }
  };
  refused(path("missing.h5"), "no such file");
  { std::ofstream(path("garbage.h5")) << "not an HDF5 file at all\n"; }
  refused(path("garbage.h5"), "not an HDF5 file");
  {
    RunFile f = RunFile::create(path("run.h5"));
    f.write_table("/state/x", {1.0}, 1, {});
    f.commit();
  }
  refused(path("run.h5"), "not a wetdem checkpoint");

  StateArchive ar;
  ar.put("system/x", std::vector<double>(5000, 1.25));
  ar.put("system/y", std::vector<double>{1, 2, 3});
  write_checkpoint(path("good.h5"), ar);
  // Truncated, as by a full disk or a copy cut short.
  const auto size = fs::file_size(path("good.h5"));
  fs::copy_file(path("good.h5"), path("truncated.h5"));
  fs::resize_file(path("truncated.h5"), size / 2);
  refused(path("truncated.h5"), "truncated.h5");
  // One value changed on disk behind HDF5's back: only the checksums notice (the file's, in its
  // user block, before the entries').
  fs::copy_file(path("good.h5"), path("damaged.h5"));
  {
    const hid_t f = H5Fopen(path("damaged.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    const hid_t d = H5Dopen2(f, "/state/system/y", H5P_DEFAULT);
    ASSERT_GE(d, 0);
    const double changed[3] = {1, 2, 3.0000000000000004};
    EXPECT_GE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, changed), 0);
    H5Dclose(d);
    H5Fclose(f);
  }
  refused(path("damaged.h5"), "damaged: its bytes do not match the checksum");
}
