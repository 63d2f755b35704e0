#include "remote_rig.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "agent_client.h"
#include "remote_common.h"
#include "sltune/devices/setup_frame.h"
#include "rig_factories.h"
#include "sltune/core/shown.h"

namespace sltune::devices {
namespace remote {
namespace {

using Clock = std::chrono::steady_clock;

constexpr std::string_view kPrefix = "remote:";
constexpr const char* kAcceptedOptions =
    "token_file, ca, server_name, insecure_loopback, capture_timeout, retry_budget, backoff, max_backoff, "
    "connect_timeout, rpc_timeout";

Clock::duration Seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}
double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Specs come from clients: messages show a cut, escaped prefix.
std::string ShownSpec(std::string_view spec) { return core::Shown(spec, core::kMaxShownRigSpecBytes); }

bool IsUnixTarget(std::string_view target) { return target.starts_with("unix:"); }

// HOST of "HOST:PORT" / "[V6]:PORT"; validates the port.
core::StatusOr<std::string> HostOfTarget(std::string_view spec, std::string_view target) {
  std::string_view host, port;
  if (target.starts_with("[")) {
    const auto close = target.find(']');
    if (close == std::string_view::npos || close + 1 >= target.size() || target[close + 1] != ':')
      return core::InvalidArgument("rig spec " + ShownSpec(spec) + ": " + core::Shown(target) +
                                   " is not [IPV6]:PORT");
    host = target.substr(1, close - 1);
    port = target.substr(close + 2);
  } else {
    const auto colon = target.rfind(':');
    if (colon == std::string_view::npos)
      return core::InvalidArgument("rig spec " + ShownSpec(spec) +
                                   " names no port: use remote:HOST:PORT or remote:unix:PATH");
    host = target.substr(0, colon);
    port = target.substr(colon + 1);
  }
  int port_number = 0;
  const auto [end, error] = std::from_chars(port.data(), port.data() + port.size(), port_number);
  if (host.empty() || error != std::errc() || end != port.data() + port.size() || port_number < 1 ||
      port_number > 65535)
    return core::InvalidArgument("rig spec " + ShownSpec(spec) + ": " + core::Shown(target) +
                                 " needs a host and a port in [1, 65535]");
  return std::string(host);
}

core::Status ParseSeconds(std::string_view spec, std::string_view key, std::string_view text, double low, bool low_open,
                          double high, double* out) {
  double value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  const bool in_range = (low_open ? value > low : value >= low) && value <= high;
  if (error != std::errc() || end != text.data() + text.size() || !in_range)
    return core::InvalidArgument("rig spec " + ShownSpec(spec) + ": " + core::ShownBare(key) + " must be in " +
                                 (low_open ? "(" : "[") + core::FormatNumber(low) + ", " + core::FormatNumber(high) +
                                 "] seconds, got " + core::Shown(text));
  *out = value;
  return core::Status::Ok();
}

bool Retryable(RpcCode code) {
  switch (code) {
    case RpcCode::kUnavailable:         // agent down, restarting, network gone
    case RpcCode::kDeadlineExceeded:    // slow agent or network
    case RpcCode::kAborted:             // a timed-out capture still runs on the agent
    case RpcCode::kNotFound:            // lease lost (agent restarted, lease expired): re-acquire
    case RpcCode::kFailedPrecondition:  // leased by another holder, e.g. a stale lease about to expire
    case RpcCode::kResourceExhausted:
    case RpcCode::kCancelled:  // agent shutting down
    case RpcCode::kUnknown:    // transport errors gRPC reports as UNKNOWN
    case RpcCode::kInternal:   // a device error may pass (a camera timeout)
      return true;
    default:
      return false;  // bad token, bad request, protocol violation, unimplemented
  }
}

core::StatusCode CoreCodeOf(RpcCode code) {
  switch (code) {
    case RpcCode::kInvalidArgument:
      return core::StatusCode::kInvalidArgument;
    case RpcCode::kOutOfRange:
      return core::StatusCode::kOutOfRange;
    case RpcCode::kInternal:
    case RpcCode::kUnknown:
    case RpcCode::kDataLoss:
      return core::StatusCode::kInternal;
    default:
      // core has no UNAVAILABLE/DEADLINE_EXCEEDED/UNAUTHENTICATED: the rig is
      // not usable as things stand; the message keeps the gRPC code.
      return core::StatusCode::kFailedPrecondition;
  }
}

std::string HostName() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return "unknown-host";
  return name;
}

class RemoteRig final : public Rig {
 public:
  RemoteRig(std::string spec, RemoteRigOptions options, std::unique_ptr<AgentClient> client, const AgentInfo& info,
            std::shared_ptr<Cancellation> cancellation)
      : spec_(std::move(spec)),
        options_(std::move(options)),
        client_(std::move(client)),
        cancellation_(std::move(cancellation)),
        agent_spec_(info.rig.spec),
        agent_version_(info.agent_version),
        instance_id_(info.instance_id),
        ttl_s_(info.lease_ttl_s > 0 ? info.lease_ttl_s : 10.0),
        holder_suffix_(" on " + HostName() + " (pid " + std::to_string(::getpid()) + ")") {
    description_ = info.rig;
    description_.spec = spec_;
    description_.kind = "remote";
    description_.simulated = info.is_virtual;  // what the agent serves
    keeper_ = std::thread([this] { KeeperLoop(); });
  }

  ~RemoteRig() override {
    {
      std::lock_guard lock(keeper_mutex_);
      stopping_ = true;
    }
    keeper_cv_.notify_all();
    keeper_.join();
    std::lock_guard lock(lease_mutex_);
    ReleaseLeaseLocked("the rig is closed");
  }

 protected:
  RigDescription DoDescribe() const override { return description_; }

  // Takes the agent's lease for `owner` now, so that a rig another daemon
  // holds is refused here and not at the first capture. Reasons that can pass
  // are retried within the retry budget, as a capture's are; a lease held by
  // another holder is waited for at most about one lease TTL: a live holder
  // renews every TTL / 3, so a lease still held a whole TTL after the first
  // refusal is not a crashed daemon's.
  core::Status DoAcquire(std::string_view owner) override {
    const std::string rig_owner(owner);
    const Clock::time_point start = Clock::now();
    const Clock::time_point give_up = start + Seconds(options_.retry_budget_s);
    std::optional<Clock::time_point> refused_since;
    double backoff = options_.backoff_s;
    int attempts = 0;
    RpcStatus first_error, last_error;
    for (;;) {
      ++attempts;
      RpcStatus status;
      {
        std::lock_guard lock(lease_mutex_);
        std::string lease_id;
        status = EnsureLeaseLocked(rig_owner, &lease_id);
        if (status.ok()) {
          held_by_ = rig_owner;  // the keeper renews it from now on
          return core::Status::Ok();
        }
      }
      if (Cancelled()) return CancelledFailure("cannot take the agent's lease", attempts);
      if (first_error.ok()) first_error = status;
      last_error = status;
      Clock::time_point deadline = give_up;
      if (status.code == RpcCode::kFailedPrecondition) {
        if (!refused_since) refused_since = Clock::now();
        deadline = std::min(deadline, *refused_since + Seconds(1.25 * ttl_s_ + options_.backoff_s));
      }
      const bool retryable = Retryable(status.code);
      if (!retryable || Clock::now() >= deadline)
        return Failure("cannot take the agent's lease", attempts, start, first_error, last_error, retryable);
      Pause(std::min(Seconds(backoff), deadline - Clock::now()));
      backoff = std::min(2 * backoff, options_.max_backoff_s);
    }
  }

  void DoRelease(std::string_view /*owner*/) override {
    std::lock_guard lock(lease_mutex_);
    held_by_.clear();
    ReleaseLeaseLocked("the rig was released");
  }

  // Frames of failed attempts (thrown away) and the patterns captured again.
  CaptureStats DoCaptureStats(CaptureStats counted) const override {
    counted.dropped = dropped_frames_.load();
    counted.retried = retried_patterns_.load();
    counted.reconnects = camera_reconnects_.load();
    return counted;
  }

  // Options the agent would not understand are refused before anything is
  // sent: an agent without a capability ignores its request field (an old
  // agent would project columns when asked for rows).
  core::Status DoCheckCaptureOptions(const CaptureOptions& options) const override {
    const char* missing = nullptr;
    std::string what;
    if (options.axis == PatternAxis::kRows && !description_.supports_rows) {
      missing = kRowPatternsCapability;
      what = "row patterns (capture options: axis = rows; without it the agent would project columns)";
    } else if (options.pose != -1 && description_.scripted_poses == 0) {
      missing = kScriptedPosesCapability;
      what = "a scripted pose (capture options: pose = " + std::to_string(options.pose) + ")";
    }
    if (missing == nullptr) return core::Status::Ok();
    return core::FailedPrecondition("remote rig " + ShownSpec(spec_) + ": the agent at " + client_->target() +
                                    " (version " + core::Shown(agent_version_) + ", serving " +
                                    core::Shown(agent_spec_, core::kMaxShownRigSpecBytes) +
                                    ") lacks the capability '" + missing + "' for " + what +
                                    ": refused before sending, since an agent without it ignores that request field "
                                    "(an older agent: upgrade it)");
  }

  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& capture) override {
    const Clock::time_point start = Clock::now();
    const Clock::time_point give_up = start + Seconds(options_.retry_budget_s);
    const std::string rig_owner = owner();
    double backoff = options_.backoff_s;
    int attempts = 0;
    RpcStatus first_error, last_error;
    for (;;) {
      ++attempts;
      std::string lease_id;
      RpcStatus status;
      {
        std::lock_guard lock(lease_mutex_);
        status = EnsureLeaseLocked(rig_owner, &lease_id);
      }
      if (status.ok()) {
        std::vector<CameraImage> images;
        std::vector<FrameInfo> frames;
        status = client_->Capture(lease_id, patterns, capture, options_.capture_timeout_s, description_, &images,
                                  &frames);
        if (!status.ok()) dropped_frames_ += static_cast<long long>(frames.size());
        for (const FrameInfo& frame : frames) camera_reconnects_ += frame.camera_reconnects;
        if (status.ok()) {
          if (attempts > 1)
            spdlog::info("remote rig '{}': capture succeeded on attempt {} after {:.3g} s", spec_, attempts,
                         SecondsSince(start));
          return images;
        }
        if (status.code == RpcCode::kNotFound) {
          std::lock_guard lock(lease_mutex_);
          if (lease_ && lease_->lease_id == lease_id) lease_.reset();  // lost: the next attempt acquires anew
        }
        if (status.code == RpcCode::kDeadlineExceeded)
          status.message +=
              " (no complete reply within capture_timeout = " + core::FormatNumber(options_.capture_timeout_s) + " s)";
      }
      if (Cancelled()) return CancelledFailure("capture failed", attempts);
      if (first_error.ok()) first_error = status;
      last_error = status;
      const bool retryable = Retryable(status.code);
      if (!retryable || Clock::now() >= give_up)
        return Failure("capture failed", attempts, start, first_error, last_error, retryable);
      retried_patterns_ += patterns.num_patterns();
      spdlog::warn("remote rig '{}': capture attempt {} failed ({}); retrying", spec_, attempts, status.ToString());
      Pause(std::min(Seconds(backoff), give_up - Clock::now()));
      backoff = std::min(2 * backoff, options_.max_backoff_s);
    }
  }

  // Set-up calls go only to an agent that announced them (an older one
  // answers UNIMPLEMENTED): refused here, naming the agent and the capability.
  core::Status DoCheckSetup(bool exposure) const override {
    if (exposure ? description_.supports_exposure : description_.supports_setup_frames) return core::Status::Ok();
    return core::FailedPrecondition(
        "remote rig " + ShownSpec(spec_) + ": the agent at " + client_->target() + " (version " +
        core::Shown(agent_version_) + ", serving " + core::Shown(agent_spec_, core::kMaxShownRigSpecBytes) +
        ") lacks the capability '" + (exposure ? kExposureCapability : kSetupFramesCapability) + "' for " +
        (exposure ? "the camera's exposure" : "set-up frames (rig show, rig preview)") +
        ": an older agent, or a rig that cannot; upgrade the agent");
  }

  // One attempt each: a person is watching, and tries again.
  core::Status DoShow(const SetupFrame& frame) override {
    return SetupCall("showing a set-up frame failed", [&](const std::string& lease_id) {
      return client_->ShowFrame(lease_id, frame, options_.rpc_timeout_s);
    });
  }
  core::StatusOr<CameraImage> DoGrab() override {
    CameraImage image;
    SLTUNE_RETURN_IF_ERROR(SetupCall("grabbing a preview frame failed", [&](const std::string& lease_id) {
      return client_->GrabFrame(lease_id, options_.capture_timeout_s, description_, &image);
    }));
    return image;
  }
  core::StatusOr<ExposureSetting> DoExposure() override {
    ExposureSetting setting;
    SLTUNE_RETURN_IF_ERROR(SetupCall("reading the exposure failed", [&](const std::string& lease_id) {
      return client_->Exposure(lease_id, -1, options_.rpc_timeout_s, &setting);
    }));
    return setting;
  }
  core::Status DoSetExposure(double exposure_us) override {
    ExposureSetting setting;
    return SetupCall("setting the exposure failed", [&](const std::string& lease_id) {
      return client_->Exposure(lease_id, exposure_us, options_.rpc_timeout_s, &setting);
    });
  }

 private:
  bool Cancelled() const { return cancellation_ && cancellation_->cancelled(); }
  // A back-off pause, cut short when the rig's waits are cancelled.
  void Pause(Clock::duration duration) {
    if (cancellation_)
      (void)cancellation_->SleepFor(duration);
    else
      std::this_thread::sleep_for(duration);
  }
  core::Status CancelledFailure(const char* what, int attempts) const {
    return core::FailedPrecondition("remote rig " + ShownSpec(spec_) + " (agent at " + client_->target() + "): " + what +
                                    " after " + std::to_string(attempts) + " attempt" + (attempts == 1 ? "" : "s") +
                                    ": the wait was cancelled (" + cancellation_->reason() + ")");
  }

  core::Status Failure(const char* what, int attempts, Clock::time_point start, const RpcStatus& first_error,
                       const RpcStatus& last_error, bool retryable) const {
    std::string message =
        "remote rig " + ShownSpec(spec_) + " (agent at " + client_->target() + " serving '" + agent_spec_ + "'): " + what;
    if (retryable)
      message += " after " + std::to_string(attempts) + " attempt" + (attempts == 1 ? "" : "s") + " in " +
                 core::FormatNumber(std::round(SecondsSince(start) * 1000) / 1000) +
                 " s (retry_budget = " + core::FormatNumber(options_.retry_budget_s) + " s)";
    message += ": " + last_error.ToString();
    if (last_error.code == RpcCode::kUnavailable)
      message += " (is sltune-agent running and reachable at " + client_->target() + "?)";
    if (last_error.code == RpcCode::kFailedPrecondition && last_error.message.find("leased by") != std::string::npos)
      message += " (a live holder keeps renewing its lease; a crashed one's expires within the agent's lease TTL = " +
                 core::FormatNumber(ttl_s_) + " s)";
    if (last_error.code == RpcCode::kUnauthenticated)
      message += " (give the agent's bearer token with token_file=PATH in the rig spec)";
    if (first_error.code != last_error.code) message += "; first error: " + first_error.ToString();
    return core::Status(CoreCodeOf(last_error.code), message);
  }

  // A set-up call on the lease of the rig's owner, once.
  template <typename Call>
  core::Status SetupCall(const char* what, const Call& call) {
    const Clock::time_point start = Clock::now();
    std::string lease_id;
    RpcStatus status;
    {
      std::lock_guard lock(lease_mutex_);
      status = EnsureLeaseLocked(owner(), &lease_id);
    }
    if (status.ok()) status = call(lease_id);
    if (status.ok()) return core::Status::Ok();
    if (status.code == RpcCode::kNotFound) {
      std::lock_guard lock(lease_mutex_);
      if (lease_ && lease_->lease_id == lease_id) lease_.reset();  // lost: the next call acquires anew
    }
    return Failure(what, 1, start, status, status, /*retryable=*/false);
  }

  // Takes the lease for `rig_owner` unless it is held already. Called with
  // lease_mutex_ held, so the keeper and a capture never Acquire twice.
  RpcStatus EnsureLeaseLocked(const std::string& rig_owner, std::string* lease_id) {
    if (lease_ && lease_owner_ == rig_owner) {
      *lease_id = lease_->lease_id;
      return {};
    }
    if (lease_) ReleaseLeaseLocked("the rig changed hands");
    LeaseGrant grant;
    RpcStatus status = client_->Acquire(rig_owner + holder_suffix_, options_.rpc_timeout_s, &grant);
    if (!status.ok()) return status;
    if (grant.instance_id != instance_id_) {
      // The agent restarted since we described it: make sure it still serves the same rig.
      AgentInfo info;
      status = client_->Describe(options_.rpc_timeout_s, false, &info);
      const RigDescription& now = info.rig;
      // Capabilities too: a restart into an older agent must not turn a rows capture into columns.
      if (status.ok() &&
          (now.projector_columns != description_.projector_columns ||
           now.projector_rows != description_.projector_rows || now.camera_width != description_.camera_width ||
           now.camera_height != description_.camera_height || now.supports_rows != description_.supports_rows ||
           now.scripted_poses != description_.scripted_poses))
        status = {RpcCode::kFailedPrecondition,
                  "the agent restarted and now serves a different rig ('" + now.spec + "', N = " +
                      std::to_string(now.projector_columns) + ", " + std::to_string(now.projector_rows) + " rows, " +
                      std::to_string(now.camera_width) + "x" + std::to_string(now.camera_height) +
                      (now.supports_rows ? ", row patterns" : ", no row patterns") + ", " +
                      std::to_string(now.scripted_poses) + " scripted poses)"};
      if (!status.ok()) {
        (void)client_->Release(grant.lease_id, options_.rpc_timeout_s);
        return status;
      }
      spdlog::warn("remote rig '{}': the agent restarted (instance {} -> {}); lease re-acquired", spec_, instance_id_,
                   grant.instance_id);
      instance_id_ = grant.instance_id;
    }
    if (grant.ttl_s > 0) ttl_s_ = grant.ttl_s;
    lease_ = grant;
    lease_owner_ = rig_owner;
    renew_due_ = Clock::now() + Seconds(ttl_s_ / 3);
    *lease_id = grant.lease_id;
    return {};
  }

  void ReleaseLeaseLocked(const char* why) {
    if (!lease_) return;
    const RpcStatus status = client_->Release(lease_->lease_id, std::min(options_.rpc_timeout_s, 1.0));
    if (!status.ok() && status.code != RpcCode::kNotFound)
      spdlog::warn("remote rig '{}': releasing the agent's lease ({}) failed: {}; it expires within {} s", spec_, why,
                   status.ToString(), core::FormatNumber(ttl_s_));
    lease_.reset();
  }

  // Follows Acquire/Release (held_by_): renews the lease while the rig is
  // held, takes it again when it was lost, releases a lease nobody holds.
  void KeeperLoop() {
    double retry_backoff = options_.backoff_s;
    Clock::time_point retry_at = Clock::now();
    std::unique_lock keeper_lock(keeper_mutex_);
    while (!stopping_) {
      const double tick_s = std::clamp(ttl_s_ / 6, 0.01, 0.1);
      keeper_cv_.wait_for(keeper_lock, Seconds(tick_s));
      if (stopping_) break;
      keeper_lock.unlock();
      {
        std::lock_guard lock(lease_mutex_);
        const Clock::time_point now = Clock::now();
        const std::string rig_owner = held_by_;
        if (rig_owner.empty()) {
          ReleaseLeaseLocked("the rig was released");
        } else if (!lease_ || lease_owner_ != rig_owner) {
          if (now >= retry_at) {
            std::string lease_id;
            const RpcStatus status = EnsureLeaseLocked(rig_owner, &lease_id);
            if (status.ok()) {
              retry_backoff = options_.backoff_s;
            } else {
              retry_at = now + Seconds(retry_backoff);
              retry_backoff = std::min(2 * retry_backoff, options_.max_backoff_s);
            }
          }
        } else if (now >= renew_due_) {
          LeaseGrant grant;
          const RpcStatus status =
              client_->Renew(lease_->lease_id, std::min(options_.rpc_timeout_s, std::max(ttl_s_ / 3, 0.05)), &grant);
          if (status.ok()) {
            renew_due_ = now + Seconds(ttl_s_ / 3);
          } else if (status.code == RpcCode::kNotFound) {
            spdlog::warn("remote rig '{}': the agent's lease was lost ({}); acquiring again", spec_, status.message);
            lease_.reset();
            retry_at = now;
          } else {
            renew_due_ = now + Seconds(tick_s);  // try again before it expires
          }
        }
      }
      keeper_lock.lock();
    }
  }

  const std::string spec_;
  const RemoteRigOptions options_;
  const std::unique_ptr<AgentClient> client_;
  const std::shared_ptr<Cancellation> cancellation_;  // ends every wait when cancelled (may be null)
  const std::string agent_spec_;
  const std::string agent_version_;  // the agent's release, as it described itself
  RigDescription description_;

  std::mutex lease_mutex_;  // held across lease RPCs
  std::optional<LeaseGrant> lease_;
  std::string held_by_;        // the owner a successful DoAcquire took the rig for, until DoRelease
  std::string lease_owner_;    // the rig owner the lease was taken for
  std::string instance_id_;    // the agent run we last saw
  std::atomic<double> ttl_s_;  // the agent's lease TTL (the keeper's tick reads it unlocked)
  Clock::time_point renew_due_;
  const std::string holder_suffix_;
  std::atomic<long long> dropped_frames_{0};
  std::atomic<long long> retried_patterns_{0};
  std::atomic<long long> camera_reconnects_{0};  // the agent's (CapturedFrame.camera_reconnects)

  std::mutex keeper_mutex_;
  std::condition_variable keeper_cv_;
  bool stopping_ = false;
  std::thread keeper_;  // last: starts when everything it uses exists
};

}  // namespace

core::StatusOr<RemoteRigOptions> ParseRemoteRigSpec(std::string_view spec) {
  if (!spec.starts_with(kPrefix))
    return core::InvalidArgument("rig spec " + ShownSpec(spec) + " is not remote:...");
  std::string_view rest = spec.substr(kPrefix.size());
  std::string_view query;
  if (const auto mark = rest.find('?'); mark != std::string_view::npos) {
    query = rest.substr(mark + 1);
    rest = rest.substr(0, mark);
  }
  RemoteRigOptions options;
  options.target = std::string(rest);
  if (rest.empty())
    return core::InvalidArgument("rig spec " + ShownSpec(spec) +
                                 " names no agent: use remote:HOST:PORT or "
                                 "remote:unix:PATH");
  std::string host;
  if (IsUnixTarget(rest)) {
    if (rest.size() == std::string_view("unix:").size())
      return core::InvalidArgument("rig spec " + ShownSpec(spec) + " names no socket path after unix:");
  } else {
    auto parsed = HostOfTarget(spec, rest);
    if (!parsed.ok()) return parsed.status();
    host = *parsed;
  }
  while (!query.empty()) {
    const auto amp = query.find('&');
    const std::string_view item = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    if (item.empty()) continue;
    const auto equals = item.find('=');
    const std::string_view key = item.substr(0, equals);
    const std::string_view value = equals == std::string_view::npos ? std::string_view() : item.substr(equals + 1);
    if (key == "token_file")
      options.token_file = value;
    else if (key == "ca")
      options.ca_file = value;
    else if (key == "server_name")
      options.server_name = value;
    else if (key == "insecure_loopback") {
      if (value != "1" && value != "true" && value != "0" && value != "false")
        return core::InvalidArgument("rig spec " + ShownSpec(spec) + ": insecure_loopback must be 1 or 0, got " +
                                     core::Shown(value));
      options.insecure_loopback = value == "1" || value == "true";
    } else if (key == "capture_timeout") {
      SLTUNE_RETURN_IF_ERROR(ParseSeconds(spec, key, value, 0, true, 3600, &options.capture_timeout_s));
    } else if (key == "retry_budget") {
      SLTUNE_RETURN_IF_ERROR(ParseSeconds(spec, key, value, 0, false, 86400, &options.retry_budget_s));
    } else if (key == "backoff") {
      SLTUNE_RETURN_IF_ERROR(ParseSeconds(spec, key, value, 0, true, 60, &options.backoff_s));
    } else if (key == "max_backoff") {
      SLTUNE_RETURN_IF_ERROR(ParseSeconds(spec, key, value, 0, true, 600, &options.max_backoff_s));
    } else if (key == "connect_timeout") {
      SLTUNE_RETURN_IF_ERROR(ParseSeconds(spec, key, value, 0, true, 3600, &options.connect_timeout_s));
    } else if (key == "rpc_timeout") {
      SLTUNE_RETURN_IF_ERROR(ParseSeconds(spec, key, value, 0, true, 3600, &options.rpc_timeout_s));
    } else {
      return core::InvalidArgument("rig spec " + ShownSpec(spec) + ": unknown option " + core::Shown(key) +
                                   "; accepted: " + kAcceptedOptions);
    }
  }
  if (options.max_backoff_s < options.backoff_s)
    return core::InvalidArgument("rig spec " + ShownSpec(spec) + ": max_backoff (" +
                                 core::FormatNumber(options.max_backoff_s) + " s) must be >= backoff (" +
                                 core::FormatNumber(options.backoff_s) + " s)");
  if (options.insecure_loopback && !IsUnixTarget(rest) && !IsLoopbackHost(host))
    return core::InvalidArgument("rig spec " + ShownSpec(spec) +
                                 ": insecure_loopback is only for loopback hosts "
                                 "(127.0.0.1, ::1, localhost), not " +
                                 core::Shown(host) + "; use TLS (ca=PATH)");
  return options;
}

core::StatusOr<std::unique_ptr<Rig>> CreateRemoteRig(std::string_view spec, const RigOpenOptions& open) {
  auto options = ParseRemoteRigSpec(spec);
  if (!options.ok()) return options.status();
  const std::string where = "rig spec " + ShownSpec(spec) + ": ";
  if (open.cancellation && open.cancellation->cancelled())
    return core::FailedPrecondition(where + "not opened: " + open.cancellation->reason());
  ChannelSettings settings;
  settings.target = options->target;
  settings.tls = !IsUnixTarget(options->target) && !options->insecure_loopback;
  settings.tls_server_name = options->server_name;
  settings.max_reconnect_backoff_s = options->max_backoff_s;
  settings.cancellation = open.cancellation;
  if (!options->token_file.empty()) {
    auto token = ReadWholeFile(options->token_file, "token file");
    if (!token.ok()) return core::NotFound(where + token.status().message());
    settings.token = Trimmed(*token);
    if (settings.token.empty())
      return core::InvalidArgument(where + "token file '" + options->token_file + "' is empty");
  }
  if (!options->ca_file.empty()) {
    if (!settings.tls) return core::InvalidArgument(where + "ca is for TLS; this agent connection is plaintext");
    auto roots = ReadWholeFile(options->ca_file, "CA file");
    if (!roots.ok()) return core::NotFound(where + roots.status().message());
    settings.tls_root_pem = *roots;
  }
  auto client = std::make_unique<AgentClient>(settings);
  AgentInfo info;
  // The opener's bound cuts the spec's connect_timeout; a cancellation ends the wait.
  const bool capped = open.max_wait_s > 0 && open.max_wait_s < options->connect_timeout_s;
  const double wait_s = capped ? open.max_wait_s : options->connect_timeout_s;
  const RpcStatus status = client->Describe(wait_s, /*wait_for_ready=*/true, &info);
  if (!status.ok()) {
    std::string message = where + "the agent at " + options->target + " did not describe its rig: " + status.ToString();
    if (open.cancellation && open.cancellation->cancelled())
      message += " (the wait was cancelled: " + open.cancellation->reason() + ")";
    else if (status.code == RpcCode::kDeadlineExceeded || status.code == RpcCode::kUnavailable)
      message += " (is sltune-agent running there? waited " +
                 (capped ? core::FormatNumber(wait_s) + " s, " + open.max_wait_name + ", which cuts connect_timeout = " +
                               core::FormatNumber(options->connect_timeout_s) + " s)"
                         : "connect_timeout = " + core::FormatNumber(options->connect_timeout_s) + " s)");
    if (status.code == RpcCode::kUnauthenticated) message += " (add token_file=PATH to the rig spec)";
    return core::Status(CoreCodeOf(status.code), message);
  }
  const RigDescription& rig = info.rig;
  if (rig.projector_columns < core::kMinColumns || rig.projector_columns > core::kMaxColumns || rig.camera_width < 1 ||
      rig.camera_height < 1)
    return core::Internal(where + "the agent describes an unusable rig (N = " + std::to_string(rig.projector_columns) +
                          ", camera " + std::to_string(rig.camera_width) + "x" + std::to_string(rig.camera_height) +
                          ")");
  return std::unique_ptr<Rig>(
      new RemoteRig(std::string(spec), std::move(*options), std::move(client), info, open.cancellation));
}

}  // namespace remote

namespace internal {

core::StatusOr<std::unique_ptr<Rig>> CreateRemoteRig(std::string_view spec, const RigOpenOptions& options) {
  return remote::CreateRemoteRig(spec, options);
}

}  // namespace internal
}  // namespace sltune::devices
