#include "sltune/sweep/files.h"

#include "sltune/core/json_input.h"
#include "sltune/report/files.h"

namespace sltune::sweep {

core::StatusOr<nlohmann::json> ParseJson(const std::string& text, const std::string& source) {
  auto parsed = core::ParseJsonInput(text);
  if (!parsed.ok()) return core::InvalidArgument(source + ": " + parsed.status().message());
  return std::move(*parsed);
}

core::StatusOr<nlohmann::json> ReadJsonFile(const std::filesystem::path& path) {
  core::StatusOr<std::string> text = report::ReadTextFile(path);
  if (!text.ok()) return text.status();
  return ParseJson(*text, path.string());
}

}  // namespace sltune::sweep
