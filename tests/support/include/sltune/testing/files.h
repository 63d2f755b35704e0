// Whole-file reads and writes for tests.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <string>

namespace sltune::testing {

// The bytes of `path`; empty when it cannot be read (tests compare contents,
// and a missing file then shows as an empty one in the failure).
std::string ReadText(const std::filesystem::path& path);

// Writes `text` to `path` (created or truncated) with permissions `mode`.
void WriteText(const std::filesystem::path& path, const std::string& text, mode_t mode = 0600);

}  // namespace sltune::testing
