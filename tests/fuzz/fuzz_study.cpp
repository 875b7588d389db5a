// libFuzzer target: the study reader (study/study_file.cpp) on arbitrary bytes, the enumeration
// of the runs of a study that reads (what `wetdem study plan` prints), and the start of its first
// run as the study manager starts it: the run's resolved scene written to a file and run by
// `wetdem run FILE --expect-id ID` (in this process) for its first steps, and benchmarked
// (fuzz_runner.hpp). The study is named as a file in configs/studies/ of the source tree, so
// that the shipped studies' bases ("../ci.toml") resolve. An input either resolves or is refused
// with an InputError of one line that names its place; a study whose runs all resolve must start;
// anything else is a bug. Lines after a line "#--set" are --set overrides (study or scene keys).
#include <cstdint>
#include <string>

#include "fuzz_input.hpp"
#include "fuzz_runner.hpp"
#include "study/study_file.hpp"

namespace {
// Enumeration resolves every run's scene (a cell each): enough runs to meet the collision
// checks, few enough that every input is quick.
constexpr double kMaxRuns = 8;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = WETDEM_SOURCE_DIR "/configs/studies/fuzz.toml";
  static const std::filesystem::path scene_file = wetdem::fuzz::scratch_dir() / "scene.toml";
  const wetdem::fuzz::Input in = wetdem::fuzz::split(data, size);
  std::vector<wetdem::RunPlan> runs;
  try {
    const wetdem::StudySpec spec =
        wetdem::parse_study(in.text, path, in.overrides, wetdem::fuzz::kLimits);
    if (wetdem::run_count(spec) <= kMaxRuns) runs = wetdem::enumerate_runs(spec);
  } catch (const wetdem::InputError& e) {
    wetdem::fuzz::check_message(e.what(), path);
  }
  if (runs.empty() ||
      static_cast<double>(runs.front().scene.particles.size()) > wetdem::fuzz::kRunMaxParticles)
    return 0;
  // As study/scheduler.cpp starts a run: its scene as resolved, no overrides, and its id.
  wetdem::fuzz::write_file(scene_file, runs.front().scene.text);
  wetdem::fuzz::run_and_bench(scene_file, {}, runs.front().id, 1);
  return 0;
}
