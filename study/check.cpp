#include "study/check.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>

#include "db/checkpoint.hpp"
#include "common/atomic_file.hpp"
#include "run/run_record.hpp"
#include "study/results.hpp"
#include "study/study_dir.hpp"
#include "study/worker_status.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The message without the file it starts with ("F: truncated: ..." -> "truncated: ...").
std::string reason(const std::string& what, const std::string& file) {
  return what.rfind(file + ": ", 0) == 0 ? what.substr(file.size() + 2) : what;
}

// `from` renamed to `from.damaged` (replacing an older one); the new name.
std::string set_aside(const fs::path& from) {
  const fs::path to = from.string() + ".damaged";
  fs::rename(from, to);
  return to.string();
}

}  // namespace

std::string run_file_problem(const std::string& file, const CatalogueRun& r) {
  try {
    const RunRecord rec = RunRecord::open(file);
    rec.verify();
    const auto prov = rec.provenance();
    const auto id = prov.find("run_id");
    if (id != prov.end() && id->second != r.id)
      return fmt::format("{}: is the run file of run {}, not {}", file, id->second, r.id);
    if (rec.scene_text() != r.scene_text)
      return fmt::format("{}: holds another scene than the catalogue's for run {}", file, r.id);
    return {};
  } catch (const std::exception& e) {
    return e.what();
  }
}

std::string storage_note(const std::vector<CatalogueAttempt>& attempts, const std::string& status) {
  std::string recovery, storage;
  for (const CatalogueAttempt& a : attempts) {
    const auto k = a.message.find("recovery: ");
    if (k != std::string::npos) recovery = a.message.substr(k);
  }
  if (!attempts.empty() && status != "done") {
    const std::string& m = attempts.back().message;
    if (m.rfind("storage: ", 0) == 0) storage = m.substr(0, m.find("; recovery: "));
  }
  if (storage.empty()) return recovery;
  return recovery.empty() ? storage : storage + "; " + recovery;
}

CheckReport check_study(const std::string& dir, bool repair) {
  const StudyDir sd(dir);
  const fs::path cat_path = sd.catalogue();
  if (!fs::exists(cat_path))
    throw std::runtime_error(fmt::format("{}: no study catalogue (catalogue.sqlite) here", dir));
  CheckReport rep;
  auto add = [&](const std::string& kind, const std::string& text) {
    rep.findings.push_back({kind, text});
    if (kind == "drift") ++rep.drift;
    if (kind == "repaired") ++rep.repaired;
  };
  std::optional<Catalogue> opened;
  try {
    opened.emplace(Catalogue::open(cat_path.string()));
    const std::string integrity = opened->integrity_check();
    if (integrity != "ok") {
      std::istringstream lines(integrity);
      for (std::string line; std::getline(lines, line);)
        add("drift", fmt::format("{}: integrity check: {}", cat_path.string(), line));
    }
  } catch (const std::exception& e) {
    add("drift", fmt::format("catalogue: {}", e.what()));
    return rep;
  }
  Catalogue& cat = *opened;
  const std::vector<CatalogueRun> runs = cat.runs();
  rep.runs = static_cast<int>(runs.size());
  std::set<std::string> known;
  int free_locks = 0;
  for (const CatalogueRun& r : runs) {
    known.insert(r.id);
    const RunDir files = sd.run(r.id);
    const fs::path& rd = files.path;
    const std::string run = "run " + r.id;
    if (!fs::is_directory(rd)) {
      add("drift", fmt::format("{}: {} is missing ({} in the catalogue)", run, rd.string(), r.status));
      continue;
    }
    const bool locked = run_is_locked(dir, r.id);
    if (fs::exists(files.lock()) && !locked) ++free_locks;

    // The scene the worker runs.
    const fs::path scene = files.scene();
    const bool scene_missing = !fs::exists(scene);
    if (scene_missing || read_file(scene) != r.scene_text) {
      add("drift", fmt::format("{}: {} {}", run, scene.string(),
                               scene_missing ? "is missing"
                                             : "is not the catalogue's scene (edited?): the run "
                                               "would fail its run id check"));
      if (repair) {
        std::string kept;
        if (!scene_missing) {
          fs::rename(scene, rd / "scene.toml.edited");
          kept = fmt::format(" (the edited one kept as {})", (rd / "scene.toml.edited").string());
        }
        write_file_atomic(scene.string(), r.scene_text);
        add("repaired", fmt::format("{}: wrote {} from the catalogue{}", run, scene.string(), kept));
      }
    }

    // The run file.
    const fs::path h5 = files.run_file();
    const bool has_h5 = fs::exists(h5);
    if (r.status == "done") {
      const std::string problem = has_h5 ? run_file_problem(h5.string(), r)
                                         : fmt::format("{} is missing", h5.string());
      if (!problem.empty()) {
        add("drift", fmt::format("{}: done, but {}", run, problem));
        if (repair) {
          const std::string aside = has_h5 ? "; " + h5.filename().string() + " renamed to " +
                                                 set_aside(h5)
                                           : std::string();
          cat.reset_run(r.id, "reset by study check: " + problem);
          add("repaired", fmt::format("{}: marked pending, its results removed from the catalogue{}: "
                                      "`study run` runs it again",
                                      run, aside));
        }
      } else if (cat.results(r.id).empty()) {
        add("drift", fmt::format("{}: done, but the catalogue holds no results", run));
        if (repair) {
          cat.set_results(r.id, read_run_results(h5.string()));
          add("repaired", fmt::format("{}: results read from {}", run, h5.string()));
        }
      }
    } else if (has_h5 && !locked) {
      // A batch worker's finished run waits for `study collect`.
      bool collected_later = false;
      try {
        const WorkerStatus ws = read_worker_status(files.worker_status().string());
        collected_later = !ws.attempts.empty() && ws.attempts.back().outcome == "done";
      } catch (const std::exception&) {
      }
      const std::string problem = run_file_problem(h5.string(), r);
      if (collected_later && problem.empty()) {
        add("info", fmt::format("{}: finished by a batch worker, not collected yet (wetdem study "
                                "collect {})", run, dir));
      } else if (problem.empty()) {
        add("drift", fmt::format("{}: {} is complete, but the run is {} in the catalogue", run,
                                 h5.string(), r.status));
        if (repair) {
          cat.adopt_run_file(r.id, read_run_results(h5.string()),
                             "its complete run file was adopted by study check --repair");
          add("repaired", fmt::format("{}: recorded as done with the results of {}", run, h5.string()));
        }
      } else {
        add("drift", fmt::format("{}: {} with a broken run file: {}", run, r.status, problem));
        if (repair)
          add("repaired", fmt::format("{}: {} renamed to {}", run, h5.filename().string(), set_aside(h5)));
      }
    }

    // Checkpoints. A locked run's may be being rotated right now: left alone.
    const std::string ckpt = files.checkpoint().string();
    for (const std::string& f : {ckpt, previous_checkpoint(ckpt)}) {
      if (locked || !fs::exists(f)) continue;
      if (r.status == "done") {
        add("info", fmt::format("{}: {} left by a done run (harmless)", run, f));
        continue;
      }
      std::string problem;
      try {
        const StateArchive ar = read_checkpoint(f);
        if (ar.string("run/scene_text") != r.scene_text) problem = "holds another scene";
      } catch (const std::exception& e) {
        problem = "does not verify: " + reason(e.what(), f);
      }
      if (problem.empty()) continue;
      add("drift", fmt::format("{}: checkpoint {} {}", run, f, problem));
      if (repair)
        add("repaired", fmt::format("{}: {} renamed to {}", run, fs::path(f).filename().string(),
                                    set_aside(f)));
    }

    if (r.status == "running" && !locked) {
      add("info", fmt::format("{}: recorded running, but no process here holds its lock (killed; "
                              "the next `study run` resumes it from its checkpoint){}",
                              run, r.slurm_job.empty() ? "" : ", or a Slurm task on another node runs it"));
      if (repair && r.slurm_job.empty()) {
        cat.mark_stale(r.id, "the process running it disappeared (killed); found by study check");
        add("repaired", fmt::format("{}: recorded as interrupted", run));
      }
    }
    if (!locked)
      for (const auto& e : fs::directory_iterator(rd)) {
        const std::string name = e.path().filename().string();
        if (name.size() > 4 && name.compare(name.size() - 4, 4, ".tmp") == 0)
          add("info", fmt::format("{}: {}: left by a write that was cut short (harmless: replaced by "
                                  "the next one)", run, e.path().string()));
        else if (name.find(".damaged") != std::string::npos)
          add("info", fmt::format("{}: {}: a damaged file set aside (kept for inspection; not used)",
                                  run, e.path().string()));
      }
  }
  const fs::path runs_dir = sd.runs();
  if (fs::is_directory(runs_dir))
    for (const auto& e : fs::directory_iterator(runs_dir))
      if (!known.count(e.path().filename().string()))
        add("drift", fmt::format("{}: not a run of the catalogue", e.path().string()));
  if (free_locks > 0)
    add("info", fmt::format("{} lock file(s) held by no process: left by runs that ended or were killed "
                            "(harmless: a lock is an flock, not the file)",
                            free_locks));
  return rep;
}

}  // namespace wetdem
