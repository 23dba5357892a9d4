#pragma once
// Whole-file reads with a size limit, and atomic writes: every file the core touches goes
// through here.
#include <cstddef>
#include <string>
#include <string_view>

namespace drape {

// Throws drape::Error "<path>: no such file" / "... larger than <limit_text>" / read failures.
std::string read_file(const std::string& path, std::size_t max_bytes, const std::string& limit_text);

// Writes beside the target, then renames, so a failure never leaves a half-written file and
// an existing file stays as it was.
void write_file_atomically(const std::string& path, std::string_view bytes);

}  // namespace drape
