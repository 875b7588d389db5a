#pragma once
// Times in UTC as text.
#include <ctime>
#include <string>

namespace wetdem {

// `t` in UTC formatted by strftime's `format`.
std::string format_utc(std::time_t t, const char* format);
// Now, "2026-01-31T12:34:56Z".
std::string utc_now();
// Now, "20260131T123456Z" (for file names).
std::string utc_now_compact();

}  // namespace wetdem
