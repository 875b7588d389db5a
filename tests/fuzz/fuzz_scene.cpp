// libFuzzer target: the scene reader (engine/scene_reader.cpp) on arbitrary bytes. An input either
// resolves to a scene or is refused with an InputError of one line that names its place (the
// file or a --set expression); anything else (another exception, a crash, a sanitizer report, a
// hang) is a bug. Lines after a line "#--set" are --set overrides, so that those are fuzzed too.
// Built with -DWETDEM_FUZZ=ON (clang); run by scripts/run-fuzz.sh.
#include <cstdint>

#include "engine/scene.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const wetdem::fuzz::Input in = wetdem::fuzz::split(data, size);
  try {
    wetdem::parse_scene(in.text, "fuzz.toml", in.overrides, wetdem::fuzz::kLimits);
  } catch (const wetdem::InputError& e) {
    wetdem::fuzz::check_message(e.what(), "fuzz.toml");
  }
  return 0;
}
