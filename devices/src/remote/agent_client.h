// A client of one agent's RigAgent service (rig.proto): one call per method,
// each with its own deadline, no retries (RemoteRig decides those). The
// outcome keeps the gRPC status code, which core::Status has no room for, so
// that the caller can tell "agent gone" from "lease lost" from "bad request".
// gRPC-free header (pimpl).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"
#include "sltune/devices/cancellation.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::remote {

// gRPC's status codes, same numbers.
enum class RpcCode {
  kOk = 0,
  kCancelled = 1,
  kUnknown = 2,
  kInvalidArgument = 3,
  kDeadlineExceeded = 4,
  kNotFound = 5,
  kAlreadyExists = 6,
  kPermissionDenied = 7,
  kResourceExhausted = 8,
  kFailedPrecondition = 9,
  kAborted = 10,
  kOutOfRange = 11,
  kUnimplemented = 12,
  kInternal = 13,
  kUnavailable = 14,
  kDataLoss = 15,
  kUnauthenticated = 16,
};
const char* RpcCodeName(RpcCode code);  // "UNAVAILABLE"

struct RpcStatus {
  RpcCode code = RpcCode::kOk;
  std::string message;
  bool ok() const { return code == RpcCode::kOk; }
  std::string ToString() const;  // "UNAVAILABLE: failed to connect to all addresses"
};

struct ChannelSettings {
  std::string target;                    // "unix:/path" or "HOST:PORT"
  std::string token;                     // bearer token, "" = none
  bool tls = true;                       // false: plaintext (unix sockets, loopback tests)
  std::string tls_root_pem;              // "" = the system roots
  std::string tls_server_name;           // "" = the target's host
  double max_reconnect_backoff_s = 1.0;  // how soon a restarted agent is noticed
  // When cancelled, every call in progress or to come but Release (which
  // returns a lease, briefly) ends at once with kCancelled. Null: never.
  std::shared_ptr<Cancellation> cancellation;
};

struct AgentInfo {
  // As the agent describes its rig (spec is the agent's local spec);
  // supports_rows and scripted_poses as its capabilities allow.
  RigDescription rig;
  std::vector<std::string> capabilities;  // RigDescription.capabilities, as sent
  bool is_virtual = false;
  int max_patterns = 0;
  double lease_ttl_s = 0.0;
  std::string holder;  // "" = free
  std::string instance_id;
  std::string agent_version;
};

struct LeaseGrant {
  std::string lease_id;
  std::string holder;
  double ttl_s = 0.0;
  std::string instance_id;
};

struct FrameInfo {
  int pattern_index = 0;
  std::uint64_t sequence = 0;
  std::int64_t timestamp_unix_us = 0;
  int format = 0;  // FrameFormat number
  long long camera_reconnects = 0;  // the agent's camera opened again during the capture (frame 0)
};

class AgentClient {
 public:
  explicit AgentClient(const ChannelSettings& settings);
  ~AgentClient();
  AgentClient(const AgentClient&) = delete;
  AgentClient& operator=(const AgentClient&) = delete;

  const std::string& target() const;

  // wait_for_ready: wait (up to the timeout) for the agent to come up instead
  // of failing at once when it is not reachable.
  RpcStatus Describe(double timeout_s, bool wait_for_ready, AgentInfo* info);
  RpcStatus Acquire(std::string_view holder, double timeout_s, LeaseGrant* lease);
  RpcStatus Renew(std::string_view lease_id, double timeout_s, LeaseGrant* lease);
  RpcStatus Release(std::string_view lease_id, double timeout_s);
  // One Capture call: K frames, checked against `expected` (size, order,
  // count) and decoded. A frame that breaks the protocol is kDataLoss, naming
  // what was wrong. `frames` (optional) receives each frame's metadata.
  // `options` go on the wire as they are (axis; pose only when >= 0): that
  // the agent has the capabilities they need is the caller's check.
  RpcStatus Capture(std::string_view lease_id, const core::PatternSet& patterns, const CaptureOptions& options,
                    double timeout_s, const RigDescription& expected, std::vector<CameraImage>* images,
                    std::vector<FrameInfo>* frames = nullptr);
  // Set-up calls (the "setup_frames" and "exposure" capabilities; that the
  // agent has them is the caller's check). GrabFrame checks the frame's size
  // against `expected` (kDataLoss otherwise); Exposure sets `set_us` first
  // when it is >= 0.
  RpcStatus ShowFrame(std::string_view lease_id, const SetupFrame& frame, double timeout_s);
  RpcStatus GrabFrame(std::string_view lease_id, double timeout_s, const RigDescription& expected,
                      CameraImage* image);
  RpcStatus Exposure(std::string_view lease_id, double set_us, double timeout_s, ExposureSetting* setting);
  // grpc.health.v1.Health/Check for `service` ("" = the whole server).
  RpcStatus CheckHealth(std::string_view service, double timeout_s, bool* serving);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sltune::devices::remote
