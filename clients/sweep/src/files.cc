#include "sltune/sweep/files.h"

#include "sltune/core/json_input.h"
#include "sltune/report/files.h"

namespace sltune::sweep {

core::StatusOr<nlohmann::json> ReadJsonFile(const std::filesystem::path& path) {
  core::StatusOr<std::string> text = report::ReadTextFile(path);
  if (!text.ok()) return text.status();
  return core::ParseJsonInputFrom(*text, path.string());
}

}  // namespace sltune::sweep
