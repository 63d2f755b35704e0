// The sweep's JSON files: read with Status errors (report/files.h's for the
// file; bad JSON is INVALID_ARGUMENT naming the file).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "sltune/core/status.h"

namespace sltune::sweep {

core::StatusOr<nlohmann::json> ReadJsonFile(const std::filesystem::path& path);
// Text from elsewhere is parsed with core::ParseJsonInputFrom (json_input.h).

}  // namespace sltune::sweep
