#pragma once
// The message of the std::invalid_argument a call throws, for tests of the analysis' bad input.
#include <functional>
#include <stdexcept>
#include <string>

namespace wetdem::test {

// "" if `f` throws nothing.
inline std::string invalid_argument_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace wetdem::test
