// The server's messages quote client values with core::Shown (sltune/core/shown.h).
#pragma once

#include <string>
#include <string_view>

#include "sltune/core/shown.h"
#include "sltune/core/status.h"

namespace sltune::server {

using core::kMaxShownBytes;
using core::Shown;

// A rig spec in a message: its first core::kMaxShownRigSpecBytes.
inline std::string ShownRigSpec(std::string_view spec) { return Shown(spec, core::kMaxShownRigSpecBytes); }
// "rig \"SPEC\": ", the start of a message about a rig.
inline std::string RigPrefix(std::string_view spec) { return "rig " + ShownRigSpec(spec) + ": "; }
// `status` with `prefix` before its message (OK stays OK).
inline core::Status WithPrefix(const core::Status& status, const std::string& prefix) {
  return core::Status(status.code(), prefix + status.message());
}

}  // namespace sltune::server
