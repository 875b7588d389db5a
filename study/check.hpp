#pragma once
// Storage faults of a study directory (study/study_dir.hpp): whether a run's files are what the
// catalogue says, and `wetdem study check DIR`, which compares the two for every run.
//
// Findings, one line each:
//   drift  the catalogue fails SQLite's integrity check (or cannot be opened)
//   drift  a run done without a run.h5, or whose run.h5 does not verify (truncated, damaged:
//          db/run_file.hpp), holds another scene than the catalogue's or says another run id
//   drift  a done run without results in the catalogue
//   drift  a run.h5 while the run is not done (and no process is finishing it)
//   drift  a checkpoint that does not verify or holds another scene (the run falls back to its
//          previous checkpoint or restarts, but the file is not what it should be)
//   drift  runs/<id>/scene.toml missing or not the catalogue's scene; a run directory missing;
//          a directory under runs/ that the catalogue does not know
//   info   a run recorded running that no process holds (its manager was killed; the next
//          `study run` resumes it), lock files nobody holds, temporary files left by killed
//          writes, checkpoints of done runs, files set aside as *.damaged: all harmless
//
// --repair, which deletes nothing and says what it does ("repaired: ..."):
//   a done run whose run.h5 is missing or broken: run.h5 renamed to run.h5.damaged, the run back
//     to pending with its results removed from the catalogue, so that `study run` runs it again;
//   a run.h5 that verifies for a run not done: adopted (done, results read from it); one that
//     does not: renamed to run.h5.damaged (a batch worker would take it for finished);
//   a done run without results: results read from its run.h5;
//   a checkpoint that does not verify: renamed to <name>.damaged;
//   scene.toml missing or edited: written from the catalogue (an edited one kept as
//     scene.toml.edited);
//   a stale "running" run: recorded as interrupted.
#include <string>
#include <vector>

#include "db/catalogue.hpp"

namespace wetdem {

struct CheckFinding {
  std::string kind;  // "drift", "info" or "repaired"
  std::string text;  // one line, starting with the run ("run <id>: ...") or the file
};

struct CheckReport {
  std::vector<CheckFinding> findings;
  int runs = 0;      // runs in the catalogue
  int drift = 0;     // drift findings (repaired or not)
  int repaired = 0;
};

// Throws std::runtime_error when DIR holds no catalogue.
CheckReport check_study(const std::string& dir, bool repair);

// "" when `file` is a complete run file of run `r`: it verifies (db/run_file.hpp), its
// /scene/text is the catalogue's scene and its /provenance run_id (when it has one) is r.id.
// Otherwise why not, in one line starting with the file.
std::string run_file_problem(const std::string& file, const CatalogueRun& r);

// The note `study status` shows for the storage faults a run's attempts recorded: the latest
// fallback to a previous checkpoint or restart ("recovery: ..."), and, unless the run is done, a
// storage fault that stopped its last attempt ("storage: ..."). "" when there is none.
std::string storage_note(const std::vector<CatalogueAttempt>& attempts, const std::string& status);

}  // namespace wetdem
