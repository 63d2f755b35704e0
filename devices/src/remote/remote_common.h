// Internal helpers shared by the agent (agent_service.cc, devices/agent/main.cc)
// and the remote rig (remote_rig.cc).
#pragma once

#include <fstream>
#include <sstream>
#include <string>
#include <string_view>

#include "sltune/core/status.h"

namespace sltune::devices::remote {

// RigDescription.capabilities (rig.proto): what an agent understands beyond
// the first sltune.v1; a request needing one goes only to an agent that has it.
inline constexpr const char* kRowPatternsCapability = "row_patterns";      // RigCaptureRequest.axis = ROWS
inline constexpr const char* kScriptedPosesCapability = "scripted_poses";  // RigCaptureRequest.pose
inline constexpr const char* kSetupFramesCapability = "setup_frames";      // ShowFrame, GrabFrame
inline constexpr const char* kExposureCapability = "exposure";             // Exposure

// True for names that reach only this host: localhost, ::1 and 127.0.0.0/8.
inline bool IsLoopbackHost(std::string_view host) {
  return host == "localhost" || host == "::1" || host.starts_with("127.");
}

// `text` without leading and trailing blanks (spaces, tabs, CR, LF): a token file's content.
inline std::string Trimmed(const std::string& text) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return "";
  const auto last = text.find_last_not_of(" \t\r\n");
  return text.substr(first, last - first + 1);
}

// A whole file (a token, a certificate, a key); NOT_FOUND naming `what` and the path.
inline core::StatusOr<std::string> ReadWholeFile(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return core::NotFound(what + " '" + path + "' cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace sltune::devices::remote
