// Storage faults (issue 9): a run file or checkpoint damaged on disk is told from a good one by
// the checksum in its user block, a write the storage refuses is a StorageError that leaves the
// previous file in place and no temporary behind, a checkpoint keeps the one it replaces, and the
// catalogue records recoveries, adopted run files and reset runs in one transaction each.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <hdf5.h>
#include <stdlib.h>
#include <sys/resource.h>

#include <cerrno>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "db/catalogue.hpp"
#include "db/checkpoint.hpp"
#include "db/run_file.hpp"

namespace fs = std::filesystem;
using namespace wetdem;

namespace {

class StorageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "wetdem_storage_XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // The message of verify_run_file's exception ("" if it verified).
  static std::string refusal(const std::string& file) {
    try {
      verify_run_file(file);
      return {};
    } catch (const std::runtime_error& e) {
      return e.what();
    }
  }
  static std::vector<double> noise(std::size_t n) {  // incompressible by deflate
    std::vector<double> v(n);
    for (std::size_t i = 0; i < n; ++i) v[i] = std::sin(1.2345 * static_cast<double>(i)) * 1e3 + i;
    return v;
  }
  void write_run(const std::string& file, double value) const {
    RunFile rf = RunFile::create(file);
    rf.write_table("/series", {0.0, value, 1.0, 2 * value}, 2, {"t", "a"});
    rf.write_text("/scene/text", "[simulation]\n");
    rf.commit();
  }

  fs::path dir_;
};

std::string read_all(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

TEST_F(StorageTest, RunFileCarriesAChecksumThatVerifies) {
  const std::string file = path("run.h5");
  write_run(file, 0.5);
  EXPECT_TRUE(verify_run_file(file));
  const std::string bytes = read_all(file);
  EXPECT_EQ(bytes.rfind("wetdem-file-checksum 1\nfnv1a64 ", 0), 0u);
  EXPECT_NE(bytes.find("\nbytes " + std::to_string(bytes.size()) + "\n"), std::string::npos);
  // HDF5 finds the superblock after the 512-byte user block: the file reads as usual.
  EXPECT_EQ(bytes.compare(512, 4, "\x89HDF"), 0);
  std::size_t cols = 0;
  EXPECT_EQ(read_table(file, "/series", cols), (std::vector<double>{0.0, 0.5, 1.0, 1.0}));
  EXPECT_EQ(read_text(file, "/scene/text"), "[simulation]\n");
}

TEST_F(StorageTest, TruncatedDamagedAndExtendedFilesAreRefusedWithTheReason) {
  const std::string good = path("good.h5");
  write_run(good, 0.25);
  const auto size = fs::file_size(good);

  fs::copy_file(good, path("cut.h5"));
  fs::resize_file(path("cut.h5"), size - 100);
  EXPECT_EQ(refusal(path("cut.h5")),
            fmt::format("{}: truncated: {} of the {} bytes written", path("cut.h5"), size - 100, size));

  fs::copy_file(good, path("flipped.h5"));
  {
    std::fstream f(path("flipped.h5"), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size - 8));
    f.put('\x5a');
  }
  EXPECT_NE(refusal(path("flipped.h5")).find("flipped.h5: damaged: its bytes do not match the checksum"),
            std::string::npos);

  fs::copy_file(good, path("long.h5"));
  { std::ofstream(path("long.h5"), std::ios::app | std::ios::binary) << "tail"; }
  EXPECT_EQ(refusal(path("long.h5")),
            fmt::format("{}: damaged: {} bytes, {} written", path("long.h5"), size + 4, size));

  { std::ofstream(path("empty.h5")); }
  EXPECT_EQ(refusal(path("empty.h5")), path("empty.h5") + ": empty (0 bytes): truncated");
  { std::ofstream(path("text.h5")) << "not an HDF5 file\n"; }
  EXPECT_NE(refusal(path("text.h5")).find("not an HDF5 file"), std::string::npos);
  EXPECT_EQ(refusal(path("none.h5")), path("none.h5") + ": no such file");

  // The checksum header itself damaged: HDF5 still reads the file, the checksum cannot be had.
  fs::copy_file(good, path("header.h5"));
  {
    std::fstream f(path("header.h5"), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(2);
    f.put('X');
  }
  EXPECT_EQ(refusal(path("header.h5")), path("header.h5") + ": damaged: its checksum header is unreadable");
}

TEST_F(StorageTest, FilesWithoutAChecksumStillVerifyByHdf5Alone) {
  // As written before run files carried a checksum: no user block.
  const std::string file = path("old.h5");
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  H5Fclose(f);
  EXPECT_FALSE(verify_run_file(file));
  fs::resize_file(file, fs::file_size(file) / 2);
  EXPECT_NE(refusal(file).find("cannot open"), std::string::npos) << refusal(file);
}

TEST_F(StorageTest, CommitKeepsThePreviousFileAndCheckpointsRotate) {
  const std::string file = path("f.h5"), prev = path("f.prev.h5");
  write_run(file, 1.0);
  {
    RunFile rf = RunFile::create(file);
    rf.write_table("/series", {0.0, 2.0}, 2, {"t", "a"});
    rf.commit(prev);
  }
  std::size_t cols = 0;
  EXPECT_EQ(read_table(file, "/series", cols)[1], 2.0);
  EXPECT_EQ(read_table(prev, "/series", cols)[1], 1.0);

  const std::string ckpt = path("checkpoint.h5");
  EXPECT_EQ(previous_checkpoint(ckpt), path("checkpoint.prev.h5"));
  for (double t : {1.0, 2.0, 3.0}) {
    StateArchive ar;
    ar.put("system/time", t);
    write_checkpoint(ckpt, ar);
  }
  EXPECT_EQ(read_checkpoint(ckpt).scalar("system/time"), 3.0);
  EXPECT_EQ(read_checkpoint(previous_checkpoint(ckpt)).scalar("system/time"), 2.0);
  EXPECT_FALSE(fs::exists(ckpt + ".tmp"));
}

// A write the storage refuses: here the file size limit (EFBIG, as a quota or a full disk would
// refuse it). The checkpoint is not replaced, nothing is rotated, no temporary file is left.
TEST_F(StorageTest, AWriteTheStorageRefusesIsAStorageErrorAndReplacesNothing) {
  const std::string ckpt = path("checkpoint.h5");
  for (double t : {1.0, 2.0}) {
    StateArchive ar;
    ar.put("system/time", t);
    write_checkpoint(ckpt, ar);
  }
  const std::string before = read_all(ckpt), before_prev = read_all(previous_checkpoint(ckpt));

  StateArchive big;
  big.put("system/time", 3.0);
  big.put("system/x", noise(200000));  // 1.6 MB, over the limit below
  rlimit old{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &old), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit small = old;
  small.rlim_cur = 256 * 1024;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string what;
  int error = 0;
  try {
    write_checkpoint(ckpt, big);
  } catch (const StorageError& e) {
    what = e.what();
    error = e.error;
  } catch (const std::exception& e) {
    what = std::string("not a StorageError: ") + e.what();
  }
  setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, old_handler);

  EXPECT_EQ(error, EFBIG) << what;
  EXPECT_EQ(what.rfind(ckpt + ".tmp: ", 0), 0u) << what;
  EXPECT_NE(what.find("File too large"), std::string::npos) << what;
  EXPECT_FALSE(fs::exists(ckpt + ".tmp"));
  EXPECT_EQ(read_all(ckpt), before);
  EXPECT_EQ(read_all(previous_checkpoint(ckpt)), before_prev);
  EXPECT_EQ(read_checkpoint(ckpt).scalar("system/time"), 2.0);
}

TEST_F(StorageTest, CatalogueRecordsRecoveriesAdoptionsAndResets) {
  Catalogue cat = Catalogue::open(path("catalogue.sqlite"));
  cat.upsert_study("s", "s.toml", "[study]", "Bo");
  CatalogueRun r;
  r.id = "aaaa";
  r.scene_text = "[simulation]\n";
  r.canonical = "c";
  cat.add_run("s", 0, r);
  EXPECT_EQ(cat.integrity_check(), "ok");

  // A worker fell back to its previous checkpoint.
  const auto a1 = cat.begin_attempt("aaaa", "h", 1, 1, 0.5, "v", "c");
  cat.note_attempt("aaaa", a1, 0.25, "recovery: checkpoint.h5 does not verify; resumed from checkpoint.prev.h5");
  auto att = cat.attempts("aaaa");
  ASSERT_EQ(att.size(), 1u);
  EXPECT_EQ(att[0].resumed_from, 0.25);
  EXPECT_EQ(att[0].message.rfind("recovery: ", 0), 0u);
  cat.note_attempt("aaaa", a1, 0.25, "");  // an empty message keeps the one there
  EXPECT_EQ(cat.attempts("aaaa")[0].message.rfind("recovery: ", 0), 0u);

  // Its manager was killed after the worker wrote run.h5: adopted, the attempt closed as done.
  cat.adopt_run_file("aaaa", {{"shear_time", 0.05}, {"band_phi", 0.6}}, "adopted");
  auto run = cat.run("aaaa");
  EXPECT_EQ(run->status, "done");
  EXPECT_EQ(run->progress, 1.0);
  EXPECT_EQ(run->sim_time, 0.05);
  EXPECT_EQ(cat.results("aaaa").size(), 2u);
  att = cat.attempts("aaaa");
  EXPECT_EQ(att[0].outcome, "done");
  EXPECT_EQ(att[0].message, "adopted");
  EXPECT_FALSE(att[0].ended.empty());

  // Its run file was found damaged: pending again, results gone, the reason kept.
  cat.reset_run("aaaa", "reset by study check: run.h5: damaged");
  run = cat.run("aaaa");
  EXPECT_EQ(run->status, "pending");
  EXPECT_EQ(run->failure, "reset by study check: run.h5: damaged");
  EXPECT_EQ(run->checkpoint_time, -1.0);
  EXPECT_TRUE(cat.results("aaaa").empty());
  EXPECT_EQ(cat.attempts("aaaa").size(), 1u);  // the history stays
  // The next attempt clears the note.
  cat.begin_attempt("aaaa", "h", 2, 1, -1, "v", "c");
  EXPECT_EQ(cat.run("aaaa")->failure, "");
}
