// The SQLite study catalogue (db/catalogue.hpp): runs are added once, attempts and outcomes are
// recorded, two connections (two managers) see each other's changes, version 1 and 2 catalogues
// are migrated, a batch worker's attempts are recorded once however often they are folded in, and
// the scene-axis values of runs and the scene columns of studies are kept.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "db/catalogue.hpp"

namespace fs = std::filesystem;
using namespace wetdem;

namespace {

fs::path temp_db(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("wetdem_cat_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const fs::path p = dir / name;
  for (const char* ext : {"", "-wal", "-shm"}) fs::remove(p.string() + ext);
  return p;
}

CatalogueRun run_of(const std::string& id, double bond) {
  CatalogueRun r;
  r.id = id;
  r.scene_text = "[simulation]\n";
  r.canonical = "canonical " + id;
  r.bond = bond;
  r.gamma = 0.04;
  r.rho_p = 2000;
  r.v_shear = 0.016;
  r.damping_an = 5e-6;
  r.seed = 1;
  r.particles = 100;
  r.estimated_particle_steps = 1e6;
  return r;
}

}  // namespace

TEST(Catalogue, RunsAreAddedOnceAndListedPerStudyInPointOrder) {
  const fs::path db = temp_db("a.sqlite");
  Catalogue cat = Catalogue::open(db.string());
  cat.upsert_study("s", "s.toml", "[study]", "Bo = ...");
  EXPECT_TRUE(cat.add_run("s", 1, run_of("bbbb", 2.0)));
  EXPECT_TRUE(cat.add_run("s", 0, run_of("aaaa", 1.0)));
  EXPECT_FALSE(cat.add_run("s", 0, run_of("aaaa", 1.0)));  // the same physics: not added again
  // A second study sharing a run.
  cat.upsert_study("t", "t.toml", "[study]", "Bo = ...");
  EXPECT_FALSE(cat.add_run("t", 0, run_of("bbbb", 2.0)));
  const auto runs = cat.runs("s");
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].id, "aaaa");
  EXPECT_EQ(runs[1].id, "bbbb");
  EXPECT_EQ(runs[0].status, "pending");
  EXPECT_DOUBLE_EQ(runs[1].bond, 2.0);
  EXPECT_EQ(cat.runs("t").size(), 1u);
  EXPECT_EQ(cat.runs().size(), 2u);
  EXPECT_EQ(cat.studies(), (std::vector<std::string>{"s", "t"}));
}

TEST(Catalogue, AttemptsOutcomesAndResults) {
  const fs::path db = temp_db("b.sqlite");
  Catalogue cat = Catalogue::open(db.string());
  cat.upsert_study("s", "s.toml", "", "");
  cat.add_run("s", 0, run_of("r1", 0));
  const auto a1 = cat.begin_attempt("r1", "host", 123, 1, -1, "0.1.0", "abc");
  EXPECT_EQ(a1, 1);
  EXPECT_EQ(cat.run("r1")->status, "running");
  cat.note_checkpoint("r1", "shear", 0.25);
  cat.update_progress("r1", "shear", 0.3, 0.5);
  cat.mark_stale("r1", "killed");
  EXPECT_EQ(cat.run("r1")->status, "interrupted");
  EXPECT_DOUBLE_EQ(cat.run("r1")->checkpoint_time, 0.25);
  const auto a2 = cat.begin_attempt("r1", "host", 124, 1, 0.25, "0.1.0", "abc");
  EXPECT_EQ(a2, 2);
  cat.set_results("r1", {{"A_over_A0_final", 1.0125}, {"band_phi", 0.58}});
  cat.end_attempt("r1", a2, "done", "", 12.5);
  const auto r = cat.run("r1");
  EXPECT_EQ(r->status, "done");
  EXPECT_EQ(r->attempts, 2);
  EXPECT_DOUBLE_EQ(r->progress, 1.0);
  const auto att = cat.attempts("r1");
  ASSERT_EQ(att.size(), 2u);
  EXPECT_EQ(att[0].outcome, "interrupted");
  EXPECT_EQ(att[1].outcome, "done");
  EXPECT_DOUBLE_EQ(att[1].resumed_from, 0.25);
  // Results are stored as written (doubles, exact).
  EXPECT_EQ(cat.results("r1").at("A_over_A0_final"), 1.0125);
  EXPECT_THROW(cat.end_attempt("r1", a2, "finished", "", 0), std::invalid_argument);
}

TEST(Catalogue, FailedRunsCanBeRetriedAndTwoConnectionsShareState) {
  const fs::path db = temp_db("c.sqlite");
  Catalogue a = Catalogue::open(db.string());
  Catalogue b = Catalogue::open(db.string());  // a second manager on the same study
  a.upsert_study("s", "s.toml", "", "");
  a.add_run("s", 0, run_of("r1", 0));
  const auto n = b.begin_attempt("r1", "h", 1, 1, -1, "v", "c");
  b.end_attempt("r1", n, "failed", "exit 1: wetdem: error: NaN", 1.0);
  EXPECT_EQ(a.run("r1")->status, "failed");
  EXPECT_EQ(a.run("r1")->failure, "exit 1: wetdem: error: NaN");
  EXPECT_EQ(a.reset_failed("s"), 1);
  EXPECT_EQ(b.run("r1")->status, "pending");
}

TEST(Catalogue, UnopenableFileNamesIt) {
  try {
    Catalogue::open("/nonexistent-dir/x/catalogue.sqlite");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x/catalogue.sqlite"), std::string::npos);
  }
}

namespace {

// A catalogue as wetdem wrote it before the Slurm backend (schema version 1), with one run.
void write_v1_catalogue(const fs::path& path) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  const char* sql = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT);
INSERT INTO meta VALUES('schema_version', '1');
CREATE TABLE studies(name TEXT PRIMARY KEY, file TEXT, text TEXT, convention TEXT, created TEXT, updated TEXT);
CREATE TABLE runs(
  id TEXT PRIMARY KEY, scene_text TEXT NOT NULL, canonical TEXT NOT NULL,
  bond REAL, gamma REAL, rho_p REAL, v_shear REAL, damping_an REAL,
  seed INTEGER, replica INTEGER, particles INTEGER, estimated_particle_steps REAL,
  status TEXT NOT NULL DEFAULT 'pending'
    CHECK(status IN ('pending', 'running', 'done', 'failed', 'interrupted')),
  attempts INTEGER NOT NULL DEFAULT 0,
  failure TEXT, phase TEXT, sim_time REAL, progress REAL, updated TEXT,
  started TEXT, finished TEXT, wall_seconds REAL, host TEXT, threads INTEGER,
  wetdem_version TEXT, git_commit TEXT, checkpoint_phase TEXT, checkpoint_time REAL);
CREATE TABLE study_runs(study TEXT NOT NULL REFERENCES studies(name), run_id TEXT NOT NULL REFERENCES runs(id),
  point INTEGER, PRIMARY KEY(study, run_id));
CREATE TABLE attempts(run_id TEXT NOT NULL REFERENCES runs(id), attempt INTEGER NOT NULL,
  host TEXT, pid INTEGER, threads INTEGER, started TEXT, ended TEXT, outcome TEXT, message TEXT,
  resumed_from REAL, PRIMARY KEY(run_id, attempt));
CREATE TABLE results(run_id TEXT NOT NULL REFERENCES runs(id), key TEXT NOT NULL, value REAL,
  PRIMARY KEY(run_id, key));
INSERT INTO studies VALUES('s', 's.toml', '', '', '', '');
INSERT INTO runs(id, scene_text, canonical, bond, status, attempts) VALUES('old', '', '', 4.5, 'done', 1);
INSERT INTO study_runs VALUES('s', 'old', 0);
INSERT INTO attempts(run_id, attempt, host, outcome) VALUES('old', 1, 'h', 'done');
)sql";
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql, nullptr, nullptr, &err);
  EXPECT_EQ(rc, SQLITE_OK) << (err ? err : "");
  sqlite3_free(err);
  sqlite3_close(db);
}

}  // namespace

TEST(Catalogue, Version1IsMigratedInPlace) {
  const fs::path db = temp_db("v1.sqlite");
  write_v1_catalogue(db);
  {
    Catalogue cat = Catalogue::open(db.string());
    EXPECT_EQ(cat.schema_version(), 3);
    const auto r = cat.run("old");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, "done");
    EXPECT_DOUBLE_EQ(r->bond, 4.5);
    EXPECT_EQ(r->slurm_job, "");
    cat.set_slurm_job("old", "77_3");
    EXPECT_EQ(cat.run("old")->slurm_job, "77_3");
    ASSERT_EQ(cat.attempts("old").size(), 1u);
    EXPECT_EQ(cat.attempts("old")[0].worker_attempt, 0);
  }
  // Opened again: already version 3, nothing to migrate, the data kept.
  Catalogue again = Catalogue::open(db.string());
  EXPECT_EQ(again.schema_version(), 3);
  EXPECT_EQ(again.runs("s").at(0).slurm_job, "77_3");
}

// A version 2 catalogue (before scene axes): migrated in place; its runs have no scene values and
// its studies no scene columns, and both can be added afterwards.
TEST(Catalogue, Version2IsMigratedInPlace) {
  const fs::path db = temp_db("v2.sqlite");
  write_v1_catalogue(db);
  {
    sqlite3* h = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
    const char* to_v2 =
        "ALTER TABLE runs ADD COLUMN slurm_job TEXT; ALTER TABLE attempts ADD COLUMN slurm_job TEXT;"
        "ALTER TABLE attempts ADD COLUMN worker_attempt INTEGER;"
        "UPDATE meta SET value = '2' WHERE key = 'schema_version';";
    ASSERT_EQ(sqlite3_exec(h, to_v2, nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(h);
  }
  Catalogue cat = Catalogue::open(db.string());
  EXPECT_EQ(cat.schema_version(), 3);
  const auto old = cat.runs("s");
  ASSERT_EQ(old.size(), 1u);
  EXPECT_TRUE(old[0].scene.empty());
  EXPECT_EQ(old[0].throughput, 0.0);
  EXPECT_EQ(old[0].status, "done");
  EXPECT_TRUE(cat.study("s")->scene_keys.empty());
  cat.upsert_study("s", "s.toml", "", "", {"cell.size_dp"});
  CatalogueRun r = run_of("new", 1.0);
  r.scene["cell.size_dp"] = "[10, 41, 25]";
  EXPECT_TRUE(cat.add_run("s", 1, r));
  EXPECT_EQ(cat.study("s")->scene_keys, (std::vector<std::string>{"cell.size_dp"}));
  EXPECT_EQ(cat.run("new")->scene.at("cell.size_dp"), "[10, 41, 25]");
}

// The values of the swept scene keys per run, the studies' scene columns in order, the throughput
// of a running attempt.
TEST(Catalogue, SceneValuesColumnsAndThroughput) {
  const fs::path db = temp_db("scene.sqlite");
  Catalogue cat = Catalogue::open(db.string());
  cat.upsert_study("s", "s.toml", "", "", {"cell.size_dp", "cell.fill_height_dp"});
  CatalogueRun a = run_of("aaaa", 0), b = run_of("bbbb", 0);
  a.scene = {{"cell.size_dp", "[10, 24, 12]"}, {"cell.fill_height_dp", "8"}};
  b.scene = {{"cell.size_dp", "[10, 41, 25]"}, {"cell.fill_height_dp", "20"}};
  cat.add_run("s", 0, a);
  cat.add_run("s", 1, b);
  // A second study lists run b with a key of its own: the run has both, each study its columns.
  cat.upsert_study("t", "t.toml", "", "", {"cell.walls"});
  CatalogueRun b2 = run_of("bbbb", 0);
  b2.scene = {{"cell.walls", "rough"}};
  EXPECT_FALSE(cat.add_run("t", 0, b2));
  EXPECT_EQ(cat.study("s")->scene_keys, (std::vector<std::string>{"cell.size_dp", "cell.fill_height_dp"}));
  EXPECT_EQ(cat.study("t")->scene_keys, (std::vector<std::string>{"cell.walls"}));
  const auto runs = cat.runs("s");
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].scene, a.scene);
  EXPECT_EQ(runs[1].scene.at("cell.size_dp"), "[10, 41, 25]");
  EXPECT_EQ(runs[1].scene.at("cell.walls"), "rough");
  EXPECT_EQ(cat.runs().at(0).scene, a.scene);  // all runs, ordered by id
  EXPECT_EQ(cat.runs("t").at(0).scene.size(), 3u);
  // Registering the study again changes nothing.
  cat.upsert_study("s", "s.toml", "", "", {"cell.size_dp", "cell.fill_height_dp"});
  EXPECT_FALSE(cat.add_run("s", 0, a));
  EXPECT_EQ(cat.run("aaaa")->scene, a.scene);

  // Throughput: recorded with the progress, kept when not given, cleared by a new attempt.
  const auto n = cat.begin_attempt("aaaa", "h", 1, 1, -1, "v", "c");
  EXPECT_EQ(cat.run("aaaa")->throughput, 0.0);
  cat.update_progress("aaaa", "shear", 0.1, 0.2, 4.5e6);
  EXPECT_EQ(cat.run("aaaa")->throughput, 4.5e6);
  cat.update_progress("aaaa", "shear", 0.2, 0.4);
  EXPECT_EQ(cat.run("aaaa")->throughput, 4.5e6);
  cat.mark_stale("aaaa", "killed");
  cat.begin_attempt("aaaa", "h", 2, 1, 0.1, "v", "c");
  EXPECT_EQ(cat.run("aaaa")->throughput, 0.0);
  (void)n;
}

TEST(Catalogue, NewerVersionIsRefused) {
  const fs::path db = temp_db("v9.sqlite");
  { Catalogue::open(db.string()); }
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(h, "UPDATE meta SET value = '9' WHERE key = 'schema_version'", nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(h);
  try {
    Catalogue::open(db.string());
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("version 9 is newer"), std::string::npos) << e.what();
  }
}

TEST(Catalogue, WorkerAttemptsAreRecordedOnceAndUpdated) {
  const fs::path db = temp_db("w.sqlite");
  Catalogue cat = Catalogue::open(db.string());
  cat.upsert_study("s", "s.toml", "", "");
  cat.add_run("s", 0, run_of("r1", 0));
  // A local attempt first, then a worker's: the worker's is attempt 2.
  const auto a1 = cat.begin_attempt("r1", "h", 1, 1, -1, "v", "c");
  cat.end_attempt("r1", a1, "interrupted", "stopped by a signal", 3.0);
  CatalogueAttempt w;
  w.worker_attempt = 1;
  w.outcome = "running";
  w.host = "node7";
  w.pid = 4242;
  w.threads = 1;
  w.started = "2026-01-01T00:00:00Z";
  w.slurm_job = "12_0";
  w.resumed_from = 0.01;
  cat.record_worker_attempt("r1", w, 0, "v", "c");
  EXPECT_EQ(cat.run("r1")->status, "running");
  EXPECT_EQ(cat.run("r1")->attempts, 2);
  // Folded again while running, then once ended, then again: still one attempt, wall added once.
  cat.record_worker_attempt("r1", w, 0, "v", "c");
  w.outcome = "interrupted";
  w.message = "stopped by a signal";
  w.ended = "2026-01-01T00:01:00Z";
  cat.record_worker_attempt("r1", w, 60, "v", "c");
  cat.record_worker_attempt("r1", w, 60, "v", "c");
  auto r = cat.run("r1");
  EXPECT_EQ(r->status, "interrupted");
  EXPECT_EQ(r->attempts, 2);
  EXPECT_DOUBLE_EQ(r->wall_seconds, 63.0);
  EXPECT_EQ(r->host, "node7");
  auto att = cat.attempts("r1");
  ASSERT_EQ(att.size(), 2u);
  EXPECT_EQ(att[1].worker_attempt, 1);
  EXPECT_EQ(att[1].slurm_job, "12_0");
  EXPECT_EQ(att[1].outcome, "interrupted");
  EXPECT_EQ(att[1].ended, "2026-01-01T00:01:00Z");
  EXPECT_DOUBLE_EQ(att[1].resumed_from, 0.01);
  // The next worker attempt fails: attempt 3, the run failed with the message.
  CatalogueAttempt f = w;
  f.worker_attempt = 2;
  f.outcome = "failed";
  f.message = "exit 1: wetdem: error: non-finite state";
  cat.record_worker_attempt("r1", f, 5, "v", "c");
  r = cat.run("r1");
  EXPECT_EQ(r->status, "failed");
  EXPECT_EQ(r->failure, "exit 1: wetdem: error: non-finite state");
  EXPECT_EQ(r->attempts, 3);
  EXPECT_THROW(cat.record_worker_attempt("r1", CatalogueAttempt{}, 0, "v", "c"), std::invalid_argument);
}
