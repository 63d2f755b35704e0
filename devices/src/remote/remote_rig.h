// RemoteRig: a Rig served by sltune-agent (or any RigAgent implementation) on
// another host, named "remote:HOST:PORT[?OPTIONS]" or "remote:unix:PATH[?OPTIONS]".
//
// Leases. Acquire takes the agent's lease (Rig::DoAcquire): a rig another
// holder leases is refused there, FAILED_PRECONDITION naming the holder, once
// the lease has outlived one TTL (a crashed holder's lease expires first). A
// keeper thread renews the lease every TTL/3 while the rig is held and takes
// it again if it was lost; Release returns it (Rig::DoRelease). A capture
// never waits for the keeper: it takes the lease itself when there is none
// (docs/remote-rigs.md).
//
// Failures. A capture that fails for a reason that can pass (agent
// unreachable, killed or restarted, lease lost, a capture over its deadline,
// the rig held by a stale lease) is retried with exponential back-off until
// the retry budget is spent; then, or at once for a reason that cannot pass
// (bad token, bad request, a device error, a protocol violation), it returns
// an error naming the agent, the attempts and the reason. The rig stays
// usable: the next capture starts a fresh budget.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "sltune/core/status.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::remote {

struct RemoteRigOptions {
  std::string target;              // "HOST:PORT", "[V6]:PORT" or "unix:PATH"
  std::string token_file;          // token_file=PATH: bearer token, first line (whitespace trimmed)
  std::string ca_file;             // ca=PATH: PEM roots to verify the agent's certificate ("" = system roots)
  std::string server_name;         // server_name=NAME: the name the certificate must carry ("" = HOST)
  bool insecure_loopback = false;  // insecure_loopback=1: plaintext TCP, loopback hosts only
  double capture_timeout_s = 30;   // capture_timeout=S: deadline of one Capture call, (0, 3600]
  double retry_budget_s = 30;      // retry_budget=S: time a failing capture keeps retrying, [0, 86400]
  double backoff_s = 0.2;          // backoff=S: first pause between attempts, doubling, (0, 60]
  double max_backoff_s = 5;        // max_backoff=S: longest pause, [backoff, 600]
  double connect_timeout_s = 5;    // connect_timeout=S: for the agent to answer at creation, (0, 3600]
  double rpc_timeout_s = 5;        // rpc_timeout=S: deadline of Acquire, Renew, Release, (0, 3600]
};

// Parses "remote:..." (the whole spec). INVALID_ARGUMENT names the option and its range.
core::StatusOr<RemoteRigOptions> ParseRemoteRigSpec(std::string_view spec);

// Connects (waiting up to connect_timeout for the agent, or `open.max_wait_s`
// when that is shorter) and describes the rig; the rig's Describe() is the
// agent's description with spec = `spec` and kind = "remote". Once
// `open.cancellation` is cancelled, every wait of the rig (this one, lease
// calls and their retries, captures and their retries) ends at once, and
// Acquire and Capture fail naming the reason.
core::StatusOr<std::unique_ptr<Rig>> CreateRemoteRig(std::string_view spec, const RigOpenOptions& open = {});

}  // namespace sltune::devices::remote
