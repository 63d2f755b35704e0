// The RigAgent service (rig.proto) over one local rig, on gRPC's callback API.
//
// Threads: gRPC's callback threads run the handlers, which only look at the
// lease table and return; the rig's captures (which block for as long as the
// device takes) run on one worker thread of the service, which also expires
// leases on time. One worker suffices: one lease, one capture at a time.
#include "agent_service.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <functional>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <thread>

#include "sltune/devices/frame_codec.h"
#include "sltune/devices/setup_frame.h"
#include "remote_common.h"
#include "sltune/core/float_environment.h"
#include "sltune/core/shown.h"
#include "sltune/v1/rig.grpc.pb.h"
#include "sltune/version.h"

namespace sltune::devices::remote {
namespace {

using Clock = std::chrono::steady_clock;
namespace v1 = ::sltune::v1;

constexpr int kMaxHolderLength = 256;
constexpr std::size_t kMinTokenLength = 16;  // as sltuned's
constexpr int kMaxRememberedLeases = 16;     // ended leases kept for a precise NOT_FOUND message
constexpr const char* kServiceName = "sltune.v1.RigAgent";

std::string RandomHex(int bytes) {
  std::random_device device;
  std::ostringstream out;
  for (int i = 0; i < bytes; ++i) {
    char buffer[3];
    std::snprintf(buffer, sizeof buffer, "%02x", static_cast<unsigned>(device() & 0xff));
    out << buffer;
  }
  return out.str();
}

// Lease ids are capabilities: logs show only a prefix.
std::string ShortId(const std::string& lease_id) { return lease_id.substr(0, 8); }

double SecondsBetween(Clock::time_point from, Clock::time_point to) {
  return std::chrono::duration<double>(to - from).count();
}

std::int64_t UnixMicros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

grpc::Status ToGrpc(const core::Status& status) {
  switch (status.code()) {
    case core::StatusCode::kOk:
      return grpc::Status::OK;
    case core::StatusCode::kInvalidArgument:
      return {grpc::StatusCode::INVALID_ARGUMENT, status.message()};
    case core::StatusCode::kOutOfRange:
      return {grpc::StatusCode::OUT_OF_RANGE, status.message()};
    case core::StatusCode::kFailedPrecondition:
      return {grpc::StatusCode::FAILED_PRECONDITION, status.message()};
    case core::StatusCode::kNotFound:
      return {grpc::StatusCode::NOT_FOUND, status.message()};
    case core::StatusCode::kResourceExhausted:
      return {grpc::StatusCode::RESOURCE_EXHAUSTED, status.message()};
    case core::StatusCode::kInternal:
      break;
  }
  return {grpc::StatusCode::INTERNAL, status.message()};
}

bool ConstantTimeEquals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

bool IsUnixAddress(std::string_view address) { return address.starts_with("unix:"); }

// "HOST:PORT" or "[V6]:PORT" -> HOST / V6 ("" when there is no port).
std::string HostOf(std::string_view address) {
  if (address.starts_with("[")) {
    const auto close = address.find(']');
    return close == std::string_view::npos ? "" : std::string(address.substr(1, close - 1));
  }
  const auto colon = address.rfind(':');
  return colon == std::string_view::npos ? "" : std::string(address.substr(0, colon));
}

class CaptureReactor;

// One capture waiting for, or running on, the worker; or a set-up call
// (ShowFrame, GrabFrame, Exposure): `setup` runs there and fills the reply,
// and `unary` is finished with its status once the lease is free again.
struct CaptureJob {
  std::string lease_id;
  core::PatternSet patterns;
  CaptureOptions options;
  CaptureReactor* reactor = nullptr;
  std::function<grpc::Status()> setup;
  grpc::ServerUnaryReactor* unary = nullptr;
};

// Streams one Capture's frames: the worker hands it the images, then each
// OnWriteDone encodes and writes the next one, so only one encoded frame
// exists at a time.
class CaptureReactor final : public grpc::ServerWriteReactor<v1::CapturedFrame> {
 public:
  // On the worker thread, once, after the device returned.
  void Deliver(core::StatusOr<std::vector<CameraImage>> images, std::uint64_t first_sequence, std::int64_t unix_us,
               long long camera_reconnects) {
    if (!images.ok()) {
      Finish(ToGrpc(images.status()));
      return;
    }
    images_ = std::move(*images);
    first_sequence_ = first_sequence;
    timestamp_unix_us_ = unix_us;
    camera_reconnects_ = camera_reconnects;
    WriteNext();
  }

  void OnWriteDone(bool ok) override {
    if (!ok) {  // the client cancelled or went away: nothing more can be written
      Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client cancelled the capture"));
      return;
    }
    ++next_;
    WriteNext();
  }
  void OnDone() override { delete this; }

 private:
  void WriteNext() {
    if (next_ == images_.size()) {
      Finish(grpc::Status::OK);
      return;
    }
    CameraImage& image = images_[next_];
    EncodedFrame encoded = EncodeFrame(image);
    image = CameraImage{};  // written frames need no memory
    frame_.Clear();
    frame_.set_pattern_index(static_cast<int>(next_));
    frame_.set_sequence(first_sequence_ + next_);
    frame_.set_timestamp_unix_us(timestamp_unix_us_);
    frame_.set_width(encoded.width);
    frame_.set_height(encoded.height);
    frame_.set_bit_depth(encoded.bit_depth);
    frame_.set_format(static_cast<v1::FrameFormat>(encoded.format));
    frame_.set_data(std::move(encoded.data));
    if (next_ == 0) frame_.set_camera_reconnects(camera_reconnects_);
    StartWrite(&frame_);
  }

  std::vector<CameraImage> images_;
  std::size_t next_ = 0;
  std::uint64_t first_sequence_ = 0;
  std::int64_t timestamp_unix_us_ = 0;
  long long camera_reconnects_ = 0;
  v1::CapturedFrame frame_;
};

class RigAgentService final : public v1::RigAgent::CallbackService {
 public:
  RigAgentService(std::unique_ptr<Rig> rig, std::string token, double lease_ttl_s, std::string instance_id)
      : rig_(std::move(rig)),
        description_(rig_->Describe()),
        expected_authorization_(token.empty() ? "" : "Bearer " + token),
        lease_ttl_(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(lease_ttl_s))),
        lease_ttl_s_(lease_ttl_s),
        instance_id_(std::move(instance_id)),
        worker_([this] {
          core::FlushDenormals();  // the served rig renders on this thread
          WorkerLoop();
        }) {}

  ~RigAgentService() override {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    worker_.join();
    if (lease_) {
      (void)rig_->Release(lease_->id);  // best effort: the rig dies with us anyway
      spdlog::info("lease {} of '{}' ended: the agent is shutting down", ShortId(lease_->id), lease_->holder);
    }
  }

  grpc::ServerUnaryReactor* Describe(grpc::CallbackServerContext* context, const v1::DescribeRigRequest*,
                                     v1::RigDescription* reply) override {
    grpc::Status status = Authenticate(context);
    if (status.ok()) {
      reply->set_spec(description_.spec);
      reply->set_kind(description_.kind);
      reply->set_is_virtual(description_.simulated);
      reply->set_projector_columns(description_.projector_columns);
      reply->set_projector_rows(description_.projector_rows);
      reply->set_camera_width(description_.camera_width);
      reply->set_camera_height(description_.camera_height);
      reply->set_bit_depth(description_.bit_depth);
      reply->set_max_patterns(core::kMaxPatterns);
      reply->set_lease_ttl_s(lease_ttl_s_);
      reply->set_instance_id(instance_id_);
      reply->mutable_agent_version()->set_version(SLTUNE_VERSION);
      reply->mutable_agent_version()->set_api("sltune.v1");
      // Announced only when the rig can: a client then refuses such a request itself.
      if (description_.supports_rows) reply->add_capabilities(kRowPatternsCapability);
      if (description_.scripted_poses > 0) {
        reply->add_capabilities(kScriptedPosesCapability);
        reply->set_scripted_poses(description_.scripted_poses);
      }
      if (description_.supports_setup_frames) reply->add_capabilities(kSetupFramesCapability);
      if (description_.supports_exposure) reply->add_capabilities(kExposureCapability);
      std::lock_guard lock(mutex_);
      ExpireLocked(Clock::now());
      if (lease_ && !lease_->released) reply->set_holder(lease_->holder);
    }
    return Reply(context, status);
  }

  grpc::ServerUnaryReactor* Acquire(grpc::CallbackServerContext* context, const v1::AcquireRigRequest* request,
                                    v1::RigLease* reply) override {
    grpc::Status status = Authenticate(context);
    if (status.ok()) status = AcquireLease(request->holder(), reply);
    return Reply(context, status);
  }

  grpc::ServerUnaryReactor* Renew(grpc::CallbackServerContext* context, const v1::RenewLeaseRequest* request,
                                  v1::RigLease* reply) override {
    grpc::Status status = Authenticate(context);
    if (status.ok()) {
      std::lock_guard lock(mutex_);
      const Clock::time_point now = Clock::now();
      ExpireLocked(now);
      status = FindLiveLeaseLocked(request->lease_id());
      if (status.ok()) {
        lease_->expires = now + lease_ttl_;
        FillLease(*lease_, reply);
      }
    }
    return Reply(context, status);
  }

  grpc::ServerUnaryReactor* Release(grpc::CallbackServerContext* context, const v1::ReleaseRigRequest* request,
                                    v1::ReleaseRigResponse*) override {
    grpc::Status status = Authenticate(context);
    if (status.ok()) {
      std::lock_guard lock(mutex_);
      ExpireLocked(Clock::now());
      status = FindLiveLeaseLocked(request->lease_id());
      if (status.ok()) {
        if (lease_->capturing) {
          // The device cannot be interrupted: the worker ends the lease when the capture returns.
          lease_->released = true;
          spdlog::info("lease {} of '{}' released; it ends when the running capture returns", ShortId(lease_->id),
                       lease_->holder);
        } else {
          EndLeaseLocked("released by its holder");
        }
      }
    }
    return Reply(context, status);
  }

  grpc::ServerWriteReactor<v1::CapturedFrame>* Capture(grpc::CallbackServerContext* context,
                                                       const v1::RigCaptureRequest* request) override {
    auto* reactor = new CaptureReactor();
    grpc::Status status = Authenticate(context);
    core::PatternSet patterns;
    CaptureOptions options;
    if (status.ok()) status = OptionsOf(*request, &options);
    if (status.ok()) status = PatternsOf(*request, options, &patterns);
    if (status.ok()) {
      std::lock_guard lock(mutex_);
      ExpireLocked(Clock::now());
      status = FindLiveLeaseLocked(request->lease_id());
      if (status.ok() && lease_->capturing)
        status = grpc::Status(grpc::StatusCode::ABORTED,
                              "a capture on this lease is still running (a previous call timed out?); retry when it "
                              "has finished");
      if (status.ok()) {
        lease_->capturing = true;
        jobs_.push_back({lease_->id, std::move(patterns), options, reactor, {}, nullptr});
        cv_.notify_all();
      }
    }
    if (!status.ok()) reactor->Finish(status);
    return reactor;
  }

  // Set-up calls run on the worker, like captures (a grab blocks on the
  // device), one at a time per lease; the local rig checks frames and values.
  grpc::ServerUnaryReactor* ShowFrame(grpc::CallbackServerContext* context, const v1::ShowFrameRequest* request,
                                      v1::ShowFrameResponse*) override {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    grpc::Status status = Authenticate(context);
    SetupFrame frame;
    if (status.ok()) status = FrameOf(request->frame(), &frame);
    const std::string lease_id = request->lease_id();
    if (status.ok())
      status = QueueSetup(lease_id, reactor, [this, lease_id, frame] { return ToGrpc(rig_->Show(lease_id, frame)); });
    if (!status.ok()) reactor->Finish(status);
    return reactor;
  }

  grpc::ServerUnaryReactor* GrabFrame(grpc::CallbackServerContext* context, const v1::GrabFrameRequest* request,
                                      v1::CapturedFrame* reply) override {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    grpc::Status status = Authenticate(context);
    const std::string lease_id = request->lease_id();
    if (status.ok())
      status = QueueSetup(lease_id, reactor, [this, reply, lease_id] {
        auto image = rig_->Grab(lease_id);
        if (!image.ok()) return ToGrpc(image.status());
        EncodedFrame encoded = EncodeFrame(*image);
        reply->set_timestamp_unix_us(UnixMicros());
        reply->set_width(encoded.width);
        reply->set_height(encoded.height);
        reply->set_bit_depth(encoded.bit_depth);
        reply->set_format(static_cast<v1::FrameFormat>(encoded.format));
        reply->set_data(std::move(encoded.data));
        return grpc::Status::OK;
      });
    if (!status.ok()) reactor->Finish(status);
    return reactor;
  }

  grpc::ServerUnaryReactor* Exposure(grpc::CallbackServerContext* context, const v1::ExposureRequest* request,
                                     v1::ExposureReply* reply) override {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    grpc::Status status = Authenticate(context);
    const std::string lease_id = request->lease_id();
    const std::optional<double> set =
        request->has_exposure_us() ? std::optional<double>(request->exposure_us()) : std::nullopt;
    if (status.ok())
      status = QueueSetup(lease_id, reactor, [this, reply, lease_id, set] {
        if (set) {
          if (core::Status done = rig_->SetExposure(lease_id, *set); !done.ok()) return ToGrpc(done);
        }
        auto now = rig_->Exposure(lease_id);
        if (!now.ok()) return ToGrpc(now.status());
        reply->set_exposure_us(now->value_us);
        reply->set_min_us(now->min_us);
        reply->set_max_us(now->max_us);
        reply->set_keep(now->keep);
        return grpc::Status::OK;
      });
    if (!status.ok()) reactor->Finish(status);
    return reactor;
  }

 private:
  struct Lease {
    std::string id;
    std::string holder;
    Clock::time_point expires;
    bool capturing = false;  // never expires while true
    bool released = false;   // Release arrived during a capture: ends when it returns
  };

  static grpc::ServerUnaryReactor* Reply(grpc::CallbackServerContext* context, const grpc::Status& status) {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    reactor->Finish(status);
    return reactor;
  }

  grpc::Status Authenticate(const grpc::CallbackServerContext* context) const {
    if (expected_authorization_.empty()) return grpc::Status::OK;
    const auto& metadata = context->client_metadata();
    const auto [first, last] = metadata.equal_range("authorization");
    for (auto it = first; it != last; ++it)
      if (ConstantTimeEquals(std::string_view(it->second.data(), it->second.size()), expected_authorization_))
        return grpc::Status::OK;
    spdlog::warn("refused a call from {}: {} bearer token", context->peer(), first == last ? "no" : "wrong");
    return {grpc::StatusCode::UNAUTHENTICATED,
            "this agent needs the metadata 'authorization: Bearer TOKEN' with its token (--token-file)"};
  }

  // The axis and the pose, checked against what this agent announced.
  grpc::Status OptionsOf(const v1::RigCaptureRequest& request, CaptureOptions* options) const {
    switch (request.axis()) {
      case v1::PATTERN_AXIS_COLUMNS: options->axis = PatternAxis::kColumns; break;
      case v1::PATTERN_AXIS_ROWS: options->axis = PatternAxis::kRows; break;
      default:
        return {grpc::StatusCode::INVALID_ARGUMENT, "axis must be PATTERN_AXIS_COLUMNS (0) or PATTERN_AXIS_ROWS (1), got " +
                                                        std::to_string(static_cast<int>(request.axis()))};
    }
    if (options->axis == PatternAxis::kRows && !description_.supports_rows)
      return {grpc::StatusCode::FAILED_PRECONDITION,
              "rig '" + description_.spec + "' cannot project row patterns (this agent does not announce '" +
                  kRowPatternsCapability + "')"};
    if (request.has_pose()) {
      if (description_.scripted_poses == 0)
        return {grpc::StatusCode::FAILED_PRECONDITION,
                "rig '" + description_.spec + "' has no scripted poses (this agent does not announce '" +
                    kScriptedPosesCapability + "'); leave pose out"};
      if (request.pose() < 0 || request.pose() >= description_.scripted_poses)
        return {grpc::StatusCode::INVALID_ARGUMENT, "pose must be in [0, " +
                                                        std::to_string(description_.scripted_poses - 1) +
                                                        "] (absent = the scene as it stands), got " +
                                                        std::to_string(request.pose())};
      options->pose = request.pose();
    }
    return grpc::Status::OK;
  }

  grpc::Status PatternsOf(const v1::RigCaptureRequest& request, const CaptureOptions& options,
                          core::PatternSet* patterns) const {
    const int k = request.num_patterns(), n = request.num_columns();
    if (k < 1 || k > core::kMaxPatterns)
      return {grpc::StatusCode::INVALID_ARGUMENT,
              "num_patterns must be in [1, " + std::to_string(core::kMaxPatterns) + "], got " + std::to_string(k)};
    const bool rows = options.axis == PatternAxis::kRows;
    const int length = rows ? description_.projector_rows : description_.projector_columns;
    if (n != length)
      return {grpc::StatusCode::INVALID_ARGUMENT, std::string("num_columns must be this rig's ") +
                                                      (rows ? "projector_rows (along rows, " : "projector_columns (") +
                                                      std::to_string(length) + "), got " + std::to_string(n)};
    if (const core::Status shape = core::PatternSet::Check(k, n); !shape.ok())
      return {grpc::StatusCode::INVALID_ARGUMENT, shape.message()};
    if (static_cast<long long>(request.values_size()) != static_cast<long long>(k) * n)
      return {grpc::StatusCode::INVALID_ARGUMENT,
              "values must hold num_patterns x num_columns = " + std::to_string(static_cast<long long>(k) * n) +
                  " floats, got " + std::to_string(request.values_size())};
    *patterns = core::PatternSet(k, n);
    for (int p = 0; p < k; ++p)
      for (int c = 0; c < n; ++c) {
        const float v = request.values(p * n + c);
        if (!(v >= 0.0f && v <= 1.0f))
          return {grpc::StatusCode::INVALID_ARGUMENT, "values of pattern " + std::to_string(p) +
                                                          (rows ? " row " : " column ") +
                                                          std::to_string(c) + " is " + core::FormatNumber(v) +
                                                          "; values must be in [0, 1]"};
        patterns->at(p, c) = v;
      }
    return grpc::Status::OK;
  }

  grpc::Status FrameOf(const v1::ProjectorFrame& wire, SetupFrame* frame) const {
    const auto kind = ParseSetupFrameKind(wire.kind());
    if (!kind)
      return {grpc::StatusCode::INVALID_ARGUMENT,
              "frame.kind must be white, black, gray, checker, columns, rows or pattern, got '" +
                  core::Shown(wire.kind()) + "'"};
    frame->kind = *kind;
    frame->level = wire.level();
    frame->square = wire.square() == 0 ? core::kDefaultCheckerSquare : wire.square();
    frame->stripes = wire.stripes();
    frame->pattern.assign(wire.pattern().begin(), wire.pattern().end());
    return grpc::Status::OK;
  }

  // Queues a set-up call for the live lease `lease_id` (one call at a time per lease, as captures).
  grpc::Status QueueSetup(const std::string& lease_id, grpc::ServerUnaryReactor* unary,
                          std::function<grpc::Status()> run) {
    std::lock_guard lock(mutex_);
    ExpireLocked(Clock::now());
    grpc::Status status = FindLiveLeaseLocked(lease_id);
    if (status.ok() && lease_->capturing)
      status = grpc::Status(grpc::StatusCode::ABORTED, "a call on this lease is still running; retry when it has finished");
    if (!status.ok()) return status;
    lease_->capturing = true;
    CaptureJob job;
    job.lease_id = lease_->id;
    job.setup = std::move(run);
    job.unary = unary;
    jobs_.push_back(std::move(job));
    cv_.notify_all();
    return grpc::Status::OK;
  }

  grpc::Status AcquireLease(const std::string& holder, v1::RigLease* reply) {
    if (holder.empty() || holder.size() > kMaxHolderLength)
      return {grpc::StatusCode::INVALID_ARGUMENT, "holder must be 1 to " + std::to_string(kMaxHolderLength) +
                                                      " characters, got " + std::to_string(holder.size())};
    std::lock_guard lock(mutex_);
    const Clock::time_point now = Clock::now();
    ExpireLocked(now);
    if (lease_ && lease_->released)
      return {grpc::StatusCode::FAILED_PRECONDITION,
              "the rig is finishing a capture for '" + lease_->holder + "', whose lease was released; retry shortly"};
    if (lease_) {
      const double left_s = std::round(SecondsBetween(now, lease_->expires) * 1000) / 1000;
      const std::string expiry = lease_->capturing
                                     ? "it is capturing now"
                                     : "it expires in " + core::FormatNumber(left_s) + " s unless renewed";
      return {grpc::StatusCode::FAILED_PRECONDITION, "the rig is leased by '" + lease_->holder + "' (" + expiry + ")"};
    }
    Lease lease{RandomHex(16), holder, now + lease_ttl_};
    const core::Status acquired = rig_->Acquire(lease.id);
    if (!acquired.ok()) return {grpc::StatusCode::INTERNAL, "the local rig refused: " + acquired.message()};
    lease_ = std::move(lease);
    FillLease(*lease_, reply);
    spdlog::info("lease {} granted to '{}' (TTL {} s)", ShortId(lease_->id), holder, lease_ttl_s_);
    cv_.notify_all();  // the worker's next expiry time changed
    return grpc::Status::OK;
  }

  void FillLease(const Lease& lease, v1::RigLease* reply) const {
    reply->set_lease_id(lease.id);
    reply->set_holder(lease.holder);
    reply->set_ttl_s(lease_ttl_s_);
    reply->set_instance_id(instance_id_);
  }

  grpc::Status FindLiveLeaseLocked(const std::string& lease_id) const {
    if (lease_id.empty()) return {grpc::StatusCode::INVALID_ARGUMENT, "lease_id is empty: Acquire the rig first"};
    if (lease_ && !lease_->released && ConstantTimeEquals(lease_->id, lease_id)) return grpc::Status::OK;
    for (const auto& [id, why] : ended_leases_)
      if (id == lease_id)
        return {grpc::StatusCode::NOT_FOUND, "lease " + ShortId(id) + "... " + why + "; Acquire again"};
    return {grpc::StatusCode::NOT_FOUND,
            "lease " + ShortId(lease_id) + "... is unknown to this agent (instance " + instance_id_ +
                "): it was granted by an earlier run of the agent, or never; Acquire again"};
  }

  void EndLeaseLocked(const std::string& why) {
    (void)rig_->Release(lease_->id);  // cannot fail: the rig is acquired by this id and not capturing
    spdlog::info("lease {} of '{}' ended: {}", ShortId(lease_->id), lease_->holder, why);
    ended_leases_.emplace_back(lease_->id, "ended: " + why);
    if (ended_leases_.size() > kMaxRememberedLeases) ended_leases_.pop_front();
    lease_.reset();
  }

  void ExpireLocked(Clock::time_point now) {
    if (lease_ && !lease_->capturing && now >= lease_->expires)
      EndLeaseLocked("expired (not renewed within its TTL of " + core::FormatNumber(lease_ttl_s_) + " s)");
  }

  void WorkerLoop() {
    std::unique_lock lock(mutex_);
    for (;;) {
      ExpireLocked(Clock::now());
      if (!jobs_.empty()) {
        CaptureJob job = std::move(jobs_.front());
        jobs_.pop_front();
        lock.unlock();
        if (job.setup) {
          const grpc::Status status = job.setup();
          lock.lock();
          if (lease_ && lease_->id == job.lease_id) {
            lease_->capturing = false;
            lease_->expires = Clock::now() + lease_ttl_;
            if (lease_->released) EndLeaseLocked("released by its holder during a set-up call");
          }
          lock.unlock();
          job.unary->Finish(status);  // once the lease takes the next call
          lock.lock();
          continue;
        }
        const long long reconnects_before = rig_->capture_stats().reconnects;
        auto images = rig_->Capture(job.lease_id, job.patterns, job.options);
        const long long camera_reconnects = rig_->capture_stats().reconnects - reconnects_before;
        const std::int64_t unix_us = UnixMicros();
        lock.lock();
        const std::uint64_t first_sequence = next_sequence_;
        if (images.ok()) next_sequence_ += images->size();
        if (lease_ && lease_->id == job.lease_id) {
          lease_->capturing = false;
          lease_->expires = Clock::now() + lease_ttl_;  // the TTL restarts when a capture ends
          if (lease_->released) EndLeaseLocked("released by its holder during a capture");
        }
        if (!images.ok())
          spdlog::warn("capture of {} patterns failed: {}", job.patterns.num_patterns(), images.status().ToString());
        else
          spdlog::debug("captured {} frames (sequence {}..)", images->size(), first_sequence);
        lock.unlock();
        job.reactor->Deliver(std::move(images), first_sequence, unix_us,
                             camera_reconnects);  // outside the lock: it writes
        lock.lock();
        continue;
      }
      if (stop_) return;
      if (lease_ && !lease_->capturing)
        cv_.wait_until(lock, lease_->expires);
      else
        cv_.wait(lock);
    }
  }

  const std::unique_ptr<Rig> rig_;
  const RigDescription description_;
  const std::string expected_authorization_;  // "" = no token needed
  const Clock::duration lease_ttl_;
  const double lease_ttl_s_;
  const std::string instance_id_;

  std::mutex mutex_;
  std::condition_variable cv_;
  std::optional<Lease> lease_;                                    // at most one, by design
  std::deque<std::pair<std::string, std::string>> ended_leases_;  // id, why it ended
  std::deque<CaptureJob> jobs_;
  std::uint64_t next_sequence_ = 0;
  bool stop_ = false;
  std::thread worker_;  // last: starts after everything it uses exists
};

}  // namespace

core::Status CheckAgentOptions(const AgentOptions& options) {
  if (!(options.lease_ttl_s >= 0.05 && options.lease_ttl_s <= 3600))
    return core::InvalidArgument("lease TTL must be in [0.05, 3600] s, got " + core::FormatNumber(options.lease_ttl_s));
  if (options.listen.empty()) return core::InvalidArgument("listen address is empty: use unix:PATH or HOST:PORT");
  // The daemon's rules (server/src/auth.h): long enough not to be guessed, and
  // sendable as an HTTP/2 header value.
  if (!options.token.empty() && options.token.size() < kMinTokenLength)
    return core::InvalidArgument("the bearer token must be at least " + std::to_string(kMinTokenLength) +
                                 " characters, got " + std::to_string(options.token.size()) +
                                 " (make one with: head -c 32 /dev/urandom | base64)");
  for (const char c : options.token)
    if (c < 0x21 || c > 0x7e)
      return core::InvalidArgument("the bearer token must be printable ASCII without spaces (it is sent as a header)");
  const bool tls = !options.tls_cert_file.empty() || !options.tls_key_file.empty();
  if (tls && (options.tls_cert_file.empty() || options.tls_key_file.empty()))
    return core::InvalidArgument("TLS needs both a certificate (--tls-cert) and its private key (--tls-key)");
  if (IsUnixAddress(options.listen)) {
    if (tls)
      return core::InvalidArgument("TLS is for TCP listeners; unix socket '" + options.listen + "' is plaintext");
    return core::Status::Ok();
  }
  const std::string host = HostOf(options.listen);
  if (host.empty())
    return core::InvalidArgument("listen address '" + options.listen + "' is not HOST:PORT or unix:PATH");
  if (tls) {
    if (options.insecure_loopback) return core::InvalidArgument("--insecure-loopback and TLS exclude each other");
    if (options.token.empty())
      return core::InvalidArgument("a TLS listener needs a bearer token (--token-file): anyone who reaches '" +
                                   options.listen + "' could drive the rig otherwise");
    return core::Status::Ok();
  }
  if (!options.insecure_loopback)
    return core::InvalidArgument("TCP listener '" + options.listen +
                                 "' needs TLS (--tls-cert, --tls-key and --token-file); plaintext TCP is only allowed "
                                 "on a loopback address with --insecure-loopback");
  if (!IsLoopbackHost(host))
    return core::InvalidArgument("--insecure-loopback only listens on loopback (127.0.0.1, ::1, localhost), not '" +
                                 host + "'");
  return core::Status::Ok();
}

struct AgentServer::Impl {
  std::unique_ptr<RigAgentService> service;
  std::unique_ptr<grpc::Server> server;
  std::string address;
  std::string instance_id;
  std::mutex shutdown_mutex;
  bool shut_down = false;
};

AgentServer::AgentServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

AgentServer::~AgentServer() { Shutdown(1.0); }

const std::string& AgentServer::address() const { return impl_->address; }
const std::string& AgentServer::instance_id() const { return impl_->instance_id; }

core::StatusOr<std::unique_ptr<AgentServer>> AgentServer::Start(std::unique_ptr<Rig> rig, const AgentOptions& options) {
  if (!rig) return core::InvalidArgument("no rig to serve");
  SLTUNE_RETURN_IF_ERROR(CheckAgentOptions(options));
  if (rig->state() != RigState::kAvailable)
    return core::FailedPrecondition("rig '" + rig->Describe().spec + "' is " + RigStateName(rig->state()) + " by '" +
                                    rig->owner() + "'; the agent needs it available");

  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (!options.tls_cert_file.empty()) {
    auto cert = ReadWholeFile(options.tls_cert_file, "TLS certificate");
    if (!cert.ok()) return cert.status();
    auto key = ReadWholeFile(options.tls_key_file, "TLS private key");
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions tls;
    tls.pem_key_cert_pairs.push_back({*key, *cert});
    credentials = grpc::SslServerCredentials(tls);
  } else {
    credentials = grpc::InsecureServerCredentials();  // unix socket, or loopback by CheckAgentOptions
  }

  auto impl = std::make_unique<Impl>();
  impl->instance_id = RandomHex(8);
  impl->service =
      std::make_unique<RigAgentService>(std::move(rig), options.token, options.lease_ttl_s, impl->instance_id);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int bound_port = 0;
  builder.AddListeningPort(options.listen, credentials, &bound_port);
  builder.RegisterService(impl->service.get());
  builder.SetMaxReceiveMessageSize(64 << 20);  // K x N floats are at most 1 MB; headroom for other clients
  impl->server = builder.BuildAndStart();
  if (!impl->server || bound_port == 0)
    return core::FailedPrecondition("cannot listen on '" + options.listen +
                                    "' (address in use, no permission, or an unknown host)");
  impl->address = options.listen;
  if (IsUnixAddress(options.listen)) {
    // Like sltuned's socket: owner and group only.
    const std::string path = options.listen.substr(std::string_view("unix:").size());
    ::chmod(path.c_str(), 0660);
  } else if (options.listen.ends_with(":0")) {
    impl->address = options.listen.substr(0, options.listen.size() - 1) + std::to_string(bound_port);
  }
  if (auto* health = impl->server->GetHealthCheckService()) {
    health->SetServingStatus("", true);
    health->SetServingStatus(kServiceName, true);
  }
  return std::unique_ptr<AgentServer>(new AgentServer(std::move(impl)));
}

void AgentServer::Shutdown(double grace_s) {
  std::lock_guard lock(impl_->shutdown_mutex);
  if (impl_->shut_down) return;
  impl_->shut_down = true;
  if (auto* health = impl_->server->GetHealthCheckService()) health->Shutdown();  // NOT_SERVING from now on
  impl_->server->Shutdown(std::chrono::system_clock::now() +
                          std::chrono::duration_cast<std::chrono::system_clock::duration>(
                              std::chrono::duration<double>(std::max(0.0, grace_s))));
  impl_->server->Wait();
  impl_->service.reset();  // joins the worker, releases the rig
}

}  // namespace sltune::devices::remote
