// libFuzzer target: scenes past the reader. An input the scene reader (engine/scene_reader.cpp)
// refuses must be refused with an InputError of one line that names its place, as in fuzz_scene;
// one it accepts must run: `wetdem run` and `wetdem bench` (in this process) build its system,
// deposit a cell's bed and start shear, step it and sample the observers for the first
// fuzz::kRunSteps steps, and write the run file (fuzz_runner.hpp says how they may end). Any
// crash, sanitizer report or hang past the reader is a bug. Lines after a line "#--set" are --set
// overrides. The thread count (1, 2 or 3) follows from the input's length, so that the threaded
// step (per-thread domains) is fuzzed too. Built with -DWETDEM_FUZZ=ON (clang); run by
// scripts/run-fuzz.sh.
#include <cstdint>

#include "engine/scene.hpp"
#include "fuzz_input.hpp"
#include "fuzz_runner.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path file = wetdem::fuzz::scratch_dir() / "fuzz.toml";
  const wetdem::fuzz::Input in = wetdem::fuzz::split(data, size);
  try {
    wetdem::parse_scene(in.text, file.string(), in.overrides, {wetdem::fuzz::kRunMaxParticles});
  } catch (const wetdem::InputError& e) {
    wetdem::fuzz::check_message(e.what(), file.string());
    return 0;
  }
  wetdem::fuzz::write_file(file, in.text);
  wetdem::fuzz::run_and_bench(file, in.overrides, "", 1 + static_cast<int>(size % 3));
  return 0;
}
