// The sweep's JSON files: read with Status errors (report/files.h's for the
// file; bad JSON is INVALID_ARGUMENT naming the file).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "sltune/core/status.h"

namespace sltune::sweep {

core::StatusOr<nlohmann::json> ReadJsonFile(const std::filesystem::path& path);
// Parses `text` (core::ParseJsonInput's limits); errors start with `source`.
core::StatusOr<nlohmann::json> ParseJson(const std::string& text, const std::string& source);

}  // namespace sltune::sweep
