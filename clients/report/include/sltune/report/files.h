// The files reports and results are written to and read from, with Status
// errors: a file that cannot be read is NOT_FOUND; one that cannot be written
// (or a folder that cannot be made) INTERNAL, RESOURCE_EXHAUSTED when the
// disk is full. Messages: "cannot read PATH: REASON", "cannot write PATH: REASON".
#pragma once

#include <filesystem>
#include <string>

#include "sltune/core/status.h"

namespace sltune::report {

core::StatusOr<std::string> ReadTextFile(const std::filesystem::path& path);
// Writes through a temporary file renamed into place: a reader never sees half a file.
core::Status WriteTextFile(const std::filesystem::path& path, const std::string& bytes);
core::Status MakeDirectories(const std::filesystem::path& dir);

}  // namespace sltune::report
