#include "db/catalogue.hpp"

#include <fmt/format.h>
#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <iterator>
#include <optional>
#include <stdexcept>
#include <utility>

#include "common/utc.hpp"

namespace wetdem {
namespace {

constexpr int kSchemaVersion = 3;
constexpr int kBusyTimeoutMs = 60000;

const char* const kSchema = R"sql(
CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS studies(
  name TEXT PRIMARY KEY, file TEXT, text TEXT, convention TEXT, created TEXT, updated TEXT,
  scene_keys TEXT);
CREATE TABLE IF NOT EXISTS runs(
  id TEXT PRIMARY KEY,
  scene_text TEXT NOT NULL,
  canonical TEXT NOT NULL,
  bond REAL, gamma REAL, rho_p REAL, v_shear REAL, damping_an REAL,
  seed INTEGER, replica INTEGER, particles INTEGER, estimated_particle_steps REAL,
  status TEXT NOT NULL DEFAULT 'pending'
    CHECK(status IN ('pending', 'running', 'done', 'failed', 'interrupted')),
  attempts INTEGER NOT NULL DEFAULT 0,
  failure TEXT, phase TEXT, sim_time REAL, progress REAL, updated TEXT,
  started TEXT, finished TEXT, wall_seconds REAL, host TEXT, threads INTEGER,
  wetdem_version TEXT, git_commit TEXT, checkpoint_phase TEXT, checkpoint_time REAL,
  slurm_job TEXT, throughput REAL);
CREATE TABLE IF NOT EXISTS run_scene(
  run_id TEXT NOT NULL REFERENCES runs(id), key TEXT NOT NULL, value TEXT,
  PRIMARY KEY(run_id, key));
CREATE TABLE IF NOT EXISTS study_runs(
  study TEXT NOT NULL REFERENCES studies(name), run_id TEXT NOT NULL REFERENCES runs(id),
  point INTEGER, PRIMARY KEY(study, run_id));
CREATE TABLE IF NOT EXISTS attempts(
  run_id TEXT NOT NULL REFERENCES runs(id), attempt INTEGER NOT NULL,
  host TEXT, pid INTEGER, threads INTEGER, started TEXT, ended TEXT, outcome TEXT, message TEXT,
  resumed_from REAL, slurm_job TEXT, worker_attempt INTEGER, PRIMARY KEY(run_id, attempt));
CREATE TABLE IF NOT EXISTS results(
  run_id TEXT NOT NULL REFERENCES runs(id), key TEXT NOT NULL, value REAL,
  PRIMARY KEY(run_id, key));
)sql";

// From each older version to the next, in order: kMigrations[v - 1] takes version v to v + 1.
const char* const kMigrations[] = {
    // 1 -> 2: the Slurm backend (study/slurm.hpp).
    "ALTER TABLE runs ADD COLUMN slurm_job TEXT;"
    "ALTER TABLE attempts ADD COLUMN slurm_job TEXT;"
    "ALTER TABLE attempts ADD COLUMN worker_attempt INTEGER;",
    // 2 -> 3: scene axes (their values per run, run_scene, made by the schema above; the study's
    // columns) and the throughput of running runs.
    "ALTER TABLE studies ADD COLUMN scene_keys TEXT;"
    "ALTER TABLE runs ADD COLUMN throughput REAL;",
};
static_assert(std::size(kMigrations) == kSchemaVersion - 1);

// One prepared statement, bound by position from 1, finalized on scope exit.
class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& sql, const std::string& file) : db_(db), file_(file) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s_, nullptr) != SQLITE_OK)
      throw std::runtime_error(fmt::format("{}: {} (in: {})", file, sqlite3_errmsg(db), sql));
  }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  Stmt& bind(int i, const std::string& v) {
    sqlite3_bind_text(s_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& bind(int i, double v) {
    sqlite3_bind_double(s_, i, v);
    return *this;
  }
  Stmt& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(s_, i, v);
    return *this;
  }
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  // True while there is a row.
  bool step() {
    const int rc = sqlite3_step(s_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw std::runtime_error(fmt::format("{}: {}", file_, sqlite3_errmsg(db_)));
  }
  std::string text(int c) const {
    const auto* p = sqlite3_column_text(s_, c);
    return p ? reinterpret_cast<const char*>(p) : "";
  }
  double real(int c) const { return sqlite3_column_double(s_, c); }
  std::int64_t integer(int c) const { return sqlite3_column_int64(s_, c); }

 private:
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
  std::string file_;
};

const char* const kRunColumns =
    "id, scene_text, canonical, bond, gamma, rho_p, v_shear, damping_an, seed, replica, particles, "
    "estimated_particle_steps, status, attempts, coalesce(failure, ''), coalesce(phase, ''), "
    "coalesce(sim_time, 0), coalesce(progress, 0), coalesce(updated, ''), coalesce(started, ''), "
    "coalesce(finished, ''), coalesce(wall_seconds, 0), coalesce(host, ''), coalesce(threads, 0), "
    "coalesce(wetdem_version, ''), coalesce(git_commit, ''), coalesce(checkpoint_phase, ''), "
    "coalesce(checkpoint_time, -1), coalesce(slurm_job, ''), coalesce(throughput, 0)";

CatalogueRun read_run(const Stmt& s) {
  CatalogueRun r;
  r.id = s.text(0);
  r.scene_text = s.text(1);
  r.canonical = s.text(2);
  r.bond = s.real(3);
  r.gamma = s.real(4);
  r.rho_p = s.real(5);
  r.v_shear = s.real(6);
  r.damping_an = s.real(7);
  r.seed = s.integer(8);
  r.replica = s.integer(9);
  r.particles = s.integer(10);
  r.estimated_particle_steps = s.real(11);
  r.status = s.text(12);
  r.attempts = s.integer(13);
  r.failure = s.text(14);
  r.phase = s.text(15);
  r.sim_time = s.real(16);
  r.progress = s.real(17);
  r.updated = s.text(18);
  r.started = s.text(19);
  r.finished = s.text(20);
  r.wall_seconds = s.real(21);
  r.host = s.text(22);
  r.threads = s.integer(23);
  r.wetdem_version = s.text(24);
  r.git_commit = s.text(25);
  r.checkpoint_phase = s.text(26);
  r.checkpoint_time = s.real(27);
  r.slurm_job = s.text(28);
  r.throughput = s.real(29);
  return r;
}

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> out;
  for (std::size_t b = 0; b < text.size();) {
    auto e = text.find('\n', b);
    if (e == std::string::npos) e = text.size();
    if (e > b) out.push_back(text.substr(b, e - b));
    b = e + 1;
  }
  return out;
}

}  // namespace

struct Catalogue::Impl {
  sqlite3* db = nullptr;
  std::string file;

  ~Impl() {
    if (db) sqlite3_close(db);
  }
  void exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string msg = err ? err : sqlite3_errmsg(db);
      sqlite3_free(err);
      throw std::runtime_error(fmt::format("{}: {}", file, msg));
    }
  }
  // BEGIN IMMEDIATE takes the write lock up front, so two managers serialise instead of failing
  // half-way through a transaction.
  template <class F>
  void transaction(F&& f) {
    exec("BEGIN IMMEDIATE");
    try {
      f();
      exec("COMMIT");
    } catch (...) {
      sqlite3_exec(db, "ROLLBACK", nullptr, nullptr, nullptr);
      throw;
    }
  }
  Stmt stmt(const std::string& sql) { return Stmt(db, sql, file); }
  // A run's results become `results` (inside the caller's transaction).
  void replace_results(const std::string& id, const std::map<std::string, double>& results) {
    stmt("DELETE FROM results WHERE run_id = ?1").bind(1, id).step();
    for (const auto& [key, value] : results)
      stmt("INSERT INTO results(run_id, key, value) VALUES(?1, ?2, ?3)")
          .bind(1, id)
          .bind(2, key)
          .bind(3, value)
          .step();
  }
};

Catalogue::Catalogue(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Catalogue::Catalogue(Catalogue&&) noexcept = default;
Catalogue& Catalogue::operator=(Catalogue&&) noexcept = default;
Catalogue::~Catalogue() = default;

Catalogue Catalogue::open(const std::string& path) {
  auto impl = std::make_unique<Impl>();
  impl->file = path;
  if (sqlite3_open_v2(path.c_str(), &impl->db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                      nullptr) != SQLITE_OK)
    throw std::runtime_error(fmt::format("{}: cannot open the catalogue: {}", path,
                                         impl->db ? sqlite3_errmsg(impl->db) : "out of memory"));
  sqlite3_busy_timeout(impl->db, kBusyTimeoutMs);
  impl->exec("PRAGMA journal_mode=WAL");
  impl->exec("PRAGMA foreign_keys=ON");
  impl->transaction([&] {
    // The version first: the current schema's CREATE TABLE IF NOT EXISTS leaves an old
    // catalogue's tables as they are, and the migrations bring them up to date.
    impl->exec("CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT)");
    std::optional<int> version;
    {
      Stmt q = impl->stmt("SELECT value FROM meta WHERE key = 'schema_version'");
      if (q.step()) version = std::stoi(q.text(0));
    }
    if (version && *version > kSchemaVersion)
      throw std::runtime_error(fmt::format(
          "{}: catalogue schema version {} is newer than the version {} this wetdem reads", path,
          *version, kSchemaVersion));
    if (version && *version < 1)
      throw std::runtime_error(
          fmt::format("{}: catalogue schema version {} is not one wetdem wrote", path, *version));
    impl->exec(kSchema);
    if (version) {
      for (int v = *version; v < kSchemaVersion; ++v) impl->exec(kMigrations[v - 1]);
      if (*version != kSchemaVersion)
        impl->stmt("UPDATE meta SET value = ?1 WHERE key = 'schema_version'")
            .bind(1, std::to_string(kSchemaVersion))
            .step();
    } else {
      impl->stmt("INSERT INTO meta(key, value) VALUES('schema_version', ?)")
          .bind(1, std::to_string(kSchemaVersion))
          .step();
    }
  });
  return Catalogue(std::move(impl));
}

void Catalogue::upsert_study(const std::string& name, const std::string& file,
                             const std::string& text, const std::string& convention,
                             const std::vector<std::string>& scene_keys) {
  const std::string now = utc_now();
  std::string keys;
  for (const auto& k : scene_keys) keys += k + "\n";
  impl_->transaction([&] {
    impl_->stmt(
             "INSERT INTO studies(name, file, text, convention, created, updated, scene_keys) "
             "VALUES(?1, ?2, ?3, ?4, ?5, ?5, ?6) ON CONFLICT(name) DO UPDATE SET file = ?2, text = ?3, "
             "convention = ?4, updated = ?5, scene_keys = ?6")
        .bind(1, name)
        .bind(2, file)
        .bind(3, text)
        .bind(4, convention)
        .bind(5, now)
        .bind(6, keys)
        .step();
  });
}

bool Catalogue::add_run(const std::string& study, std::int64_t point, const CatalogueRun& r) {
  bool added = false;
  impl_->transaction([&] {
    Stmt ins = impl_->stmt(
        "INSERT OR IGNORE INTO runs(id, scene_text, canonical, bond, gamma, rho_p, v_shear, "
        "damping_an, seed, replica, particles, estimated_particle_steps, updated) "
        "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)");
    ins.bind(1, r.id).bind(2, r.scene_text).bind(3, r.canonical).bind(4, r.bond).bind(5, r.gamma);
    ins.bind(6, r.rho_p).bind(7, r.v_shear).bind(8, r.damping_an).bind(9, r.seed).bind(10, r.replica);
    ins.bind(11, r.particles).bind(12, r.estimated_particle_steps).bind(13, utc_now());
    ins.step();
    added = sqlite3_changes(impl_->db) > 0;
    impl_->stmt(
             "INSERT INTO study_runs(study, run_id, point) VALUES(?1, ?2, ?3) "
             "ON CONFLICT(study, run_id) DO UPDATE SET point = ?3")
        .bind(1, study)
        .bind(2, r.id)
        .bind(3, point)
        .step();
    for (const auto& [key, value] : r.scene)
      impl_->stmt("INSERT OR IGNORE INTO run_scene(run_id, key, value) VALUES(?1, ?2, ?3)")
          .bind(1, r.id)
          .bind(2, key)
          .bind(3, value)
          .step();
  });
  return added;
}

std::vector<std::string> Catalogue::studies() const {
  std::vector<std::string> out;
  Stmt s = impl_->stmt("SELECT name FROM studies ORDER BY name");
  while (s.step()) out.push_back(s.text(0));
  return out;
}

std::optional<CatalogueStudy> Catalogue::study(const std::string& name) const {
  Stmt s = impl_->stmt(
      "SELECT name, file, text, convention, created, updated, coalesce(scene_keys, '') FROM studies "
      "WHERE name = ?1");
  s.bind(1, name);
  if (!s.step()) return std::nullopt;
  return CatalogueStudy{s.text(0), s.text(1), s.text(2), s.text(3), s.text(4), s.text(5),
                        split_lines(s.text(6))};
}

std::vector<CatalogueRun> Catalogue::runs(const std::string& study) const {
  std::vector<CatalogueRun> out;
  std::map<std::string, std::size_t> at;  // id -> index in out
  if (study.empty()) {
    Stmt s = impl_->stmt(fmt::format("SELECT {} FROM runs ORDER BY id", kRunColumns));
    while (s.step()) out.push_back(read_run(s));
  } else {
    Stmt s = impl_->stmt(fmt::format(
        "SELECT {}, sr.point FROM runs JOIN study_runs sr ON sr.run_id = runs.id "
        "WHERE sr.study = ?1 ORDER BY sr.point",
        kRunColumns));
    s.bind(1, study);
    while (s.step()) {
      out.push_back(read_run(s));
      out.back().point = s.integer(30);
    }
  }
  for (std::size_t k = 0; k < out.size(); ++k) at[out[k].id] = k;
  Stmt v = impl_->stmt(study.empty() ? "SELECT run_id, key, value FROM run_scene"
                                     : "SELECT run_id, key, value FROM run_scene WHERE run_id IN "
                                       "(SELECT run_id FROM study_runs WHERE study = ?1)");
  if (!study.empty()) v.bind(1, study);
  while (v.step())
    if (auto it = at.find(v.text(0)); it != at.end()) out[it->second].scene[v.text(1)] = v.text(2);
  return out;
}

std::optional<CatalogueRun> Catalogue::run(const std::string& id) const {
  Stmt s = impl_->stmt(fmt::format("SELECT {} FROM runs WHERE id = ?1", kRunColumns));
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  CatalogueRun r = read_run(s);
  Stmt v = impl_->stmt("SELECT key, value FROM run_scene WHERE run_id = ?1");
  v.bind(1, id);
  while (v.step()) r.scene[v.text(0)] = v.text(1);
  return r;
}

std::int64_t Catalogue::begin_attempt(const std::string& id, const std::string& host,
                                      std::int64_t pid, int threads, double resumed_from,
                                      const std::string& version, const std::string& commit) {
  std::int64_t attempt = 0;
  const std::string now = utc_now();
  impl_->transaction([&] {
    Stmt q = impl_->stmt("SELECT attempts FROM runs WHERE id = ?1");
    q.bind(1, id);
    if (!q.step()) throw std::runtime_error(fmt::format("{}: no run {}", impl_->file, id));
    attempt = q.integer(0) + 1;
    impl_->stmt(
             "UPDATE runs SET status = 'running', attempts = ?2, failure = NULL, updated = ?3, "
             "throughput = NULL, "
             "started = coalesce(started, ?3), host = ?4, threads = ?5, wetdem_version = ?6, "
             "git_commit = ?7 WHERE id = ?1")
        .bind(1, id)
        .bind(2, attempt)
        .bind(3, now)
        .bind(4, host)
        .bind(5, threads)
        .bind(6, version)
        .bind(7, commit)
        .step();
    impl_->stmt(
             "INSERT INTO attempts(run_id, attempt, host, pid, threads, started, resumed_from) "
             "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7)")
        .bind(1, id)
        .bind(2, attempt)
        .bind(3, host)
        .bind(4, pid)
        .bind(5, threads)
        .bind(6, now)
        .bind(7, resumed_from)
        .step();
  });
  return attempt;
}

void Catalogue::update_progress(const std::string& id, const std::string& phase, double sim_time,
                                double fraction, double throughput) {
  impl_->transaction([&] {
    impl_->stmt(
             "UPDATE runs SET phase = ?2, sim_time = ?3, progress = ?4, updated = ?5, "
             "throughput = CASE WHEN ?6 < 0 THEN throughput ELSE ?6 END WHERE id = ?1")
        .bind(1, id)
        .bind(2, phase)
        .bind(3, sim_time)
        .bind(4, fraction)
        .bind(5, utc_now())
        .bind(6, throughput)
        .step();
  });
}

void Catalogue::note_checkpoint(const std::string& id, const std::string& phase, double sim_time) {
  impl_->transaction([&] {
    impl_->stmt("UPDATE runs SET checkpoint_phase = ?2, checkpoint_time = ?3, updated = ?4 WHERE id = ?1")
        .bind(1, id)
        .bind(2, phase)
        .bind(3, sim_time)
        .bind(4, utc_now())
        .step();
  });
}

void Catalogue::end_attempt(const std::string& id, std::int64_t attempt, const std::string& outcome,
                            const std::string& message, double wall_seconds) {
  if (outcome != "done" && outcome != "failed" && outcome != "interrupted")
    throw std::invalid_argument("Catalogue::end_attempt: outcome " + outcome);
  const std::string now = utc_now();
  impl_->transaction([&] {
    impl_->stmt("UPDATE attempts SET ended = ?3, outcome = ?4, message = ?5 WHERE run_id = ?1 AND attempt = ?2")
        .bind(1, id)
        .bind(2, attempt)
        .bind(3, now)
        .bind(4, outcome)
        .bind(5, message)
        .step();
    impl_->stmt(
             "UPDATE runs SET status = ?2, failure = CASE WHEN ?2 = 'failed' THEN ?3 ELSE NULL END, "
             "updated = ?4, finished = CASE WHEN ?2 = 'done' THEN ?4 ELSE finished END, "
             "wall_seconds = coalesce(wall_seconds, 0) + ?5, "
             "progress = CASE WHEN ?2 = 'done' THEN 1 ELSE progress END WHERE id = ?1")
        .bind(1, id)
        .bind(2, outcome)
        .bind(3, message)
        .bind(4, now)
        .bind(5, wall_seconds)
        .step();
  });
}

void Catalogue::mark_stale(const std::string& id, const std::string& message) {
  const std::string now = utc_now();
  impl_->transaction([&] {
    impl_->stmt(
             "UPDATE attempts SET ended = ?2, outcome = 'interrupted', message = ?3 "
             "WHERE run_id = ?1 AND ended IS NULL")
        .bind(1, id)
        .bind(2, now)
        .bind(3, message)
        .step();
    impl_->stmt("UPDATE runs SET status = 'interrupted', updated = ?2 WHERE id = ?1 AND status = 'running'")
        .bind(1, id)
        .bind(2, now)
        .step();
  });
}

void Catalogue::note_attempt(const std::string& id, std::int64_t attempt, double resumed_from,
                             const std::string& message) {
  impl_->transaction([&] {
    impl_->stmt(
             "UPDATE attempts SET resumed_from = ?3, message = CASE WHEN ?4 = '' THEN message ELSE ?4 END "
             "WHERE run_id = ?1 AND attempt = ?2")
        .bind(1, id)
        .bind(2, attempt)
        .bind(3, resumed_from)
        .bind(4, message)
        .step();
  });
}

void Catalogue::adopt_run_file(const std::string& id, const std::map<std::string, double>& results,
                               const std::string& message) {
  const std::string now = utc_now();
  impl_->transaction([&] {
    impl_->replace_results(id, results);
    impl_->stmt(
             "UPDATE attempts SET ended = ?2, outcome = 'done', message = ?3 "
             "WHERE run_id = ?1 AND ended IS NULL")
        .bind(1, id)
        .bind(2, now)
        .bind(3, message)
        .step();
    const auto t = results.find("shear_time");
    impl_->stmt(
             "UPDATE runs SET status = 'done', failure = NULL, updated = ?2, finished = ?2, "
             "progress = 1, phase = 'done', sim_time = coalesce(?3, sim_time) WHERE id = ?1")
        .bind(1, id)
        .bind(2, now)
        .bind(3, t == results.end() ? std::nan("") : t->second)
        .step();
  });
}

void Catalogue::reset_run(const std::string& id, const std::string& message) {
  const std::string now = utc_now();
  impl_->transaction([&] {
    impl_->stmt("DELETE FROM results WHERE run_id = ?1").bind(1, id).step();
    impl_->stmt(
             "UPDATE runs SET status = 'pending', failure = ?2, updated = ?3, finished = NULL, "
             "progress = 0, phase = NULL, sim_time = 0, checkpoint_phase = NULL, "
             "checkpoint_time = NULL WHERE id = ?1")
        .bind(1, id)
        .bind(2, message)
        .bind(3, now)
        .step();
  });
}

std::string Catalogue::integrity_check() const {
  std::string out;
  Stmt s = impl_->stmt("PRAGMA integrity_check");
  while (s.step()) {
    if (!out.empty()) out += '\n';
    out += s.text(0);
  }
  return out;
}

int Catalogue::reset_failed(const std::string& study) {
  int n = 0;
  impl_->transaction([&] {
    impl_->stmt(
             "UPDATE runs SET status = 'pending' WHERE status = 'failed' AND id IN "
             "(SELECT run_id FROM study_runs WHERE study = ?1)")
        .bind(1, study)
        .step();
    n = sqlite3_changes(impl_->db);
  });
  return n;
}

void Catalogue::set_results(const std::string& id, const std::map<std::string, double>& results) {
  impl_->transaction([&] {
    impl_->replace_results(id, results);
  });
}

std::map<std::string, double> Catalogue::results(const std::string& id) const {
  std::map<std::string, double> out;
  Stmt s = impl_->stmt("SELECT key, value FROM results WHERE run_id = ?1");
  s.bind(1, id);
  while (s.step()) out[s.text(0)] = s.real(1);
  return out;
}

std::vector<CatalogueAttempt> Catalogue::attempts(const std::string& id) const {
  std::vector<CatalogueAttempt> out;
  Stmt s = impl_->stmt(
      "SELECT run_id, attempt, coalesce(pid, 0), coalesce(threads, 0), coalesce(host, ''), "
      "coalesce(started, ''), coalesce(ended, ''), coalesce(outcome, ''), coalesce(message, ''), "
      "coalesce(resumed_from, -1), coalesce(slurm_job, ''), coalesce(worker_attempt, 0) "
      "FROM attempts WHERE run_id = ?1 ORDER BY attempt");
  s.bind(1, id);
  while (s.step()) {
    CatalogueAttempt a;
    a.run_id = s.text(0);
    a.attempt = s.integer(1);
    a.pid = s.integer(2);
    a.threads = s.integer(3);
    a.host = s.text(4);
    a.started = s.text(5);
    a.ended = s.text(6);
    a.outcome = s.text(7);
    a.message = s.text(8);
    a.resumed_from = s.real(9);
    a.slurm_job = s.text(10);
    a.worker_attempt = s.integer(11);
    out.push_back(std::move(a));
  }
  return out;
}

void Catalogue::set_slurm_job(const std::string& id, const std::string& job) {
  impl_->transaction([&] {
    impl_->stmt("UPDATE runs SET slurm_job = ?2, updated = ?3 WHERE id = ?1")
        .bind(1, id)
        .bind(2, job)
        .bind(3, utc_now())
        .step();
  });
}

void Catalogue::record_worker_attempt(const std::string& id, const CatalogueAttempt& a,
                                      double wall_seconds, const std::string& version,
                                      const std::string& commit) {
  const std::string& outcome = a.outcome;
  if (outcome != "running" && outcome != "done" && outcome != "failed" && outcome != "interrupted")
    throw std::invalid_argument("Catalogue::record_worker_attempt: outcome " + outcome);
  const bool ended = outcome != "running";
  const std::string now = utc_now();
  impl_->transaction([&] {
    std::int64_t attempt = 0;
    bool was_ended = false;
    {
      Stmt q = impl_->stmt(
          "SELECT attempt, coalesce(ended, '') FROM attempts "
          "WHERE run_id = ?1 AND worker_attempt = ?2");
      q.bind(1, id).bind(2, a.worker_attempt);
      if (q.step()) {
        attempt = q.integer(0);
        was_ended = !q.text(1).empty();
      }
    }
    if (attempt == 0) {
      Stmt q = impl_->stmt("SELECT attempts FROM runs WHERE id = ?1");
      q.bind(1, id);
      if (!q.step()) throw std::runtime_error(fmt::format("{}: no run {}", impl_->file, id));
      attempt = q.integer(0) + 1;
      impl_->stmt(
               "INSERT INTO attempts(run_id, attempt, host, pid, threads, started, resumed_from, "
               "slurm_job, worker_attempt) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)")
          .bind(1, id)
          .bind(2, attempt)
          .bind(3, a.host)
          .bind(4, a.pid)
          .bind(5, a.threads)
          .bind(6, a.started.empty() ? now : a.started)
          .bind(7, a.resumed_from)
          .bind(8, a.slurm_job)
          .bind(9, a.worker_attempt)
          .step();
      impl_->stmt("UPDATE runs SET attempts = ?2 WHERE id = ?1")
          .bind(1, id)
          .bind(2, attempt)
          .step();
    }
    impl_->stmt(
             "UPDATE attempts SET ended = NULLIF(?3, ''), outcome = NULLIF(?4, ''), message = ?5, "
             "resumed_from = ?6 "
             "WHERE run_id = ?1 AND attempt = ?2")
        .bind(1, id)
        .bind(2, attempt)
        .bind(3, ended ? (a.ended.empty() ? now : a.ended) : std::string())
        .bind(4, ended ? outcome : std::string())
        .bind(5, a.message)
        .bind(6, a.resumed_from)
        .step();
    impl_->stmt(
             "UPDATE runs SET status = ?2, failure = CASE WHEN ?2 = 'failed' THEN ?3 ELSE NULL END, "
             "updated = ?4, started = coalesce(started, ?5), "
             "finished = CASE WHEN ?2 = 'done' THEN ?6 ELSE finished END, "
             "wall_seconds = coalesce(wall_seconds, 0) + ?7, "
             "progress = CASE WHEN ?2 = 'done' THEN 1 ELSE progress END, host = ?8, threads = ?9, "
             "wetdem_version = ?10, git_commit = ?11 WHERE id = ?1")
        .bind(1, id)
        .bind(2, outcome)
        .bind(3, a.message)
        .bind(4, now)
        .bind(5, a.started.empty() ? now : a.started)
        .bind(6, a.ended.empty() ? now : a.ended)
        .bind(7, ended && !was_ended ? wall_seconds : 0.0)
        .bind(8, a.host)
        .bind(9, a.threads)
        .bind(10, version)
        .bind(11, commit)
        .step();
  });
}

int Catalogue::schema_version() const {
  Stmt q = impl_->stmt("SELECT value FROM meta WHERE key = 'schema_version'");
  return q.step() ? std::stoi(q.text(0)) : 0;
}

}  // namespace wetdem
