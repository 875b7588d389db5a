// libFuzzer target: the study reader (study/study_file.cpp) on arbitrary bytes, and the
// enumeration of the runs of a study that reads. The study is named as a file in configs/studies/
// of the source tree, so that the shipped studies' bases ("../ci.toml") resolve. An input either
// resolves or is refused with an InputError of one line that names its place; anything else is a
// bug. Lines after a line "#--set" are --set overrides (study or scene keys).
#include <cstdint>
#include <string>

#include "fuzz_input.hpp"
#include "study/study_file.hpp"

namespace {
// Enumeration resolves every run's scene (a cell each): enough runs to meet the collision
// checks, few enough that every input is quick.
constexpr double kMaxRuns = 8;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = WETDEM_SOURCE_DIR "/configs/studies/fuzz.toml";
  const wetdem::fuzz::Input in = wetdem::fuzz::split(data, size);
  try {
    const wetdem::StudySpec spec =
        wetdem::parse_study(in.text, path, in.overrides, wetdem::fuzz::kLimits);
    if (wetdem::run_count(spec) <= kMaxRuns) wetdem::enumerate_runs(spec);
  } catch (const wetdem::InputError& e) {
    wetdem::fuzz::check_message(e.what(), path);
  }
  return 0;
}
