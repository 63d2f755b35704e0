#include "sltune/server/version.h"

#include "sltune/version.h"

namespace sltune::server {

std::string Version() { return SLTUNE_VERSION; }

std::string ApiName() { return "sltune.v1"; }

sltune::v1::VersionInfo MakeVersionInfo() {
  sltune::v1::VersionInfo info;
  info.set_version(Version());
  info.set_api(ApiName());
  return info;
}

}  // namespace sltune::server
