#pragma once
#include <string>

namespace wetdem {

// This machine's host name, or "unknown".
std::string host_name();

}  // namespace wetdem
