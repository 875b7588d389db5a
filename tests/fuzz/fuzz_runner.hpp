#pragma once
// What the fuzz targets that go past the reader share (fuzz_run.cpp, fuzz_study.cpp): a scene
// file run for its first steps by `wetdem run` and `wetdem bench` themselves (cli/run_command.cpp,
// cli/bench_command.cpp, called in this process), and the check of how they ended.
//
// A scene the reader accepted must run. `run` may end with 0, or with 1 when the health guard
// stops a diverging or unstable scene (engine/health.hpp: the physics the user asked for, stopped
// with its reason); `bench`, which has no guard, with 0. Any other end (a refusal the reader did
// not give, another runtime error such as std::bad_alloc or an observer's invalid_argument) aborts
// with the command's message, so that libFuzzer keeps the input; a crash or sanitizer report is
// caught by libFuzzer itself.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "cli/commands.hpp"

namespace wetdem::fuzz {

// Deposition steps and then run steps of each scene: enough for the neighbour list, the contact
// laws, the walls' motion and the observers' first samples, few enough to stay quick.
inline constexpr long kRunSteps = 24;
// The largest scene that is run (the CI cell has about 1,300 particles); larger accepted scenes
// are only read.
inline constexpr double kRunMaxParticles = 1500;

// A directory of this process for the scene files and run directories; removed at exit.
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    std::string t = (std::filesystem::temp_directory_path() / "wetdem-fuzz.XXXXXX").string();
    if (!mkdtemp(t.data())) {
      std::perror("fuzz: mkdtemp");
      std::abort();
    }
    return std::filesystem::path(t);
  }();
  static const struct Cleanup {
    ~Cleanup() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  } cleanup;
  return dir;
}

inline void write_file(const std::filesystem::path& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fclose(f) != 0) {
    std::perror("fuzz: writing the scene file");
    std::abort();
  }
}

// Runs `command` with stdout and stderr (the FILE streams the commands print to) going to
// memory; returns its exit code and leaves what it printed on stderr in `err`. Sanitizer
// reports write to the file descriptor, not the stream, and are not captured.
template <class F>
int captured(F&& command, std::string& err) {
  char* out_buf = nullptr;
  char* err_buf = nullptr;
  std::size_t out_len = 0, err_len = 0;
  std::FILE* out = open_memstream(&out_buf, &out_len);
  std::FILE* errs = open_memstream(&err_buf, &err_len);
  if (!out || !errs) std::abort();
  std::FILE* const old_out = stdout;
  std::FILE* const old_err = stderr;
  stdout = out;
  stderr = errs;
  const int rc = command();
  stdout = old_out;
  stderr = old_err;
  std::fclose(out);
  std::fclose(errs);
  err.assign(err_buf, err_len);
  std::free(out_buf);
  std::free(err_buf);
  return rc;
}

// A health guard's verdict (engine/health.cpp), as `run` reports it: "wetdem: error: " and,
// during deposition, "deposition ", then "diverged: ...", "unstable: ..." or "particle N left
// the cell ...".
inline bool health_failure(std::string_view err) {
  constexpr std::string_view head = "wetdem: error: ";
  if (!err.starts_with(head) || err.find('\n') + 1 != err.size()) return false;
  err.remove_prefix(head.size());
  if (err.starts_with("deposition ")) err.remove_prefix(11);
  return err.starts_with("diverged: ") || err.starts_with("unstable: ") ||
         (err.starts_with("particle ") && err.find(" left the cell ") != std::string_view::npos);
}

[[noreturn]] inline void fail(const char* command, int rc, const std::string& err) {
  std::fprintf(stderr, "fuzz: an accepted scene: `wetdem %s` exited with %d: %s\n", command, rc,
               err.c_str());
  std::abort();
}

// `wetdem run SCENE --out DIR [--set ...] [--expect-id ID] --threads N` and `wetdem bench SCENE`
// for their first steps, checked as above.
inline void run_and_bench(const std::filesystem::path& scene, const std::vector<std::string>& sets,
                          const std::string& expect_id, int threads) {
  const std::filesystem::path out = scratch_dir() / "run";
  std::error_code ec;
  std::filesystem::remove_all(out, ec);

  cli::RunOptions r;
  r.scene = scene.string();
  r.out = out.string();
  r.threads = threads;
  r.sets = sets;
  r.quiet = true;
  r.checkpoint_every = 0;
  r.expect_id = expect_id;
  r.max_steps = kRunSteps;
  std::string err;
  int rc = captured([&] { return cli::run_command(r); }, err);
  if (rc != cli::kExitOk && !(rc == cli::kExitError && health_failure(err))) fail("run", rc, err);
  std::filesystem::remove_all(out, ec);

  cli::BenchOptions b;
  b.scene = scene.string();
  b.steps = kRunSteps / 2;
  b.warmup = 0;
  b.threads = threads;
  b.sets = sets;
  b.no_cache = true;
  b.max_steps = kRunSteps;
  rc = captured([&] { return cli::bench_command(b); }, err);
  if (rc != cli::kExitOk) fail("bench", rc, err);
}

}  // namespace wetdem::fuzz
