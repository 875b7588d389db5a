#pragma once
#include <string>

namespace wetdem {

// `text` written to path + ".tmp" and renamed to `path`: a reader sees the old file or the new
// one, never a part. Throws std::runtime_error ("PATH.tmp: cannot write") or
// std::filesystem::filesystem_error.
void write_file_atomic(const std::string& path, const std::string& text);

}  // namespace wetdem
