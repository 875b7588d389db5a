#pragma once
// What the fuzz targets share: the input split into a file's text and --set overrides, the
// limits that keep each input quick, and the check of an InputError's message.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "engine/scene.hpp"

namespace wetdem::fuzz {

// A cell larger than this is refused as "too large" instead of generated: valid input that takes
// long is not what the fuzzer looks for (the CI cell has about 1,300 particles).
inline const SceneLimits kLimits{5000};

struct Input {
  std::string text;
  std::vector<std::string> overrides;
};

// "TEXT\n#--set\nEXPR\nEXPR...": the text of the file, then one override a line.
inline Input split(const std::uint8_t* data, std::size_t size) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  constexpr std::string_view mark = "\n#--set\n";
  Input in;
  const auto at = all.find(mark);
  in.text = all.substr(0, at);
  if (at == std::string::npos) return in;
  for (std::size_t b = at + mark.size(); b <= all.size();) {
    const auto e = std::min(all.find('\n', b), all.size());
    if (e > b) in.overrides.push_back(all.substr(b, e - b));
    b = e + 1;
  }
  return in;
}

// One line, starting with the file's name or the --set expression it is about.
inline void check_message(const std::string& what, const std::string& file) {
  const bool one_line = what.find('\n') == std::string::npos;
  const bool placed = what.starts_with(file) || what.starts_with("--set ");
  if (one_line && placed) return;
  std::fprintf(stderr, "fuzz: bad InputError message (%s): %s\n",
               one_line ? "names no place" : "not one line", what.c_str());
  std::abort();
}

}  // namespace wetdem::fuzz
