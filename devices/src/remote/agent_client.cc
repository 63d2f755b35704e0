#include "agent_client.h"

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <future>
#include <optional>

#include "remote_common.h"
#include "sltune/devices/frame_codec.h"
#include "sltune/devices/setup_frame.h"
#include "sltune/v1/rig.grpc.pb.h"

namespace sltune::devices::remote {
namespace {

namespace v1 = ::sltune::v1;

RpcStatus FromGrpc(const grpc::Status& status) {
  return {static_cast<RpcCode>(status.error_code()), status.error_message()};
}

std::chrono::system_clock::time_point DeadlineIn(double seconds) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(std::chrono::duration<double>(seconds));
}

void FillLease(const v1::RigLease& reply, LeaseGrant* lease) {
  lease->lease_id = reply.lease_id();
  lease->holder = reply.holder();
  lease->ttl_s = reply.ttl_s();
  lease->instance_id = reply.instance_id();
}

// grpc.health.v1 messages by hand (one string field in, one enum field out):
// not worth generating health.proto for.
std::string EncodeHealthCheckRequest(std::string_view service) {
  std::string bytes;
  if (service.empty()) return bytes;
  bytes.push_back(0x0a);  // field 1, length-delimited
  std::size_t length = service.size();
  while (length >= 0x80) {
    bytes.push_back(static_cast<char>((length & 0x7f) | 0x80));
    length >>= 7;
  }
  bytes.push_back(static_cast<char>(length));
  bytes.append(service);
  return bytes;
}

}  // namespace

const char* RpcCodeName(RpcCode code) {
  switch (code) {
    case RpcCode::kOk:
      return "OK";
    case RpcCode::kCancelled:
      return "CANCELLED";
    case RpcCode::kUnknown:
      return "UNKNOWN";
    case RpcCode::kInvalidArgument:
      return "INVALID_ARGUMENT";
    case RpcCode::kDeadlineExceeded:
      return "DEADLINE_EXCEEDED";
    case RpcCode::kNotFound:
      return "NOT_FOUND";
    case RpcCode::kAlreadyExists:
      return "ALREADY_EXISTS";
    case RpcCode::kPermissionDenied:
      return "PERMISSION_DENIED";
    case RpcCode::kResourceExhausted:
      return "RESOURCE_EXHAUSTED";
    case RpcCode::kFailedPrecondition:
      return "FAILED_PRECONDITION";
    case RpcCode::kAborted:
      return "ABORTED";
    case RpcCode::kOutOfRange:
      return "OUT_OF_RANGE";
    case RpcCode::kUnimplemented:
      return "UNIMPLEMENTED";
    case RpcCode::kInternal:
      return "INTERNAL";
    case RpcCode::kUnavailable:
      return "UNAVAILABLE";
    case RpcCode::kDataLoss:
      return "DATA_LOSS";
    case RpcCode::kUnauthenticated:
      return "UNAUTHENTICATED";
  }
  return "UNKNOWN_CODE";
}

std::string RpcStatus::ToString() const {
  std::string text = RpcCodeName(code);
  if (!message.empty()) text += ": " + message;
  return text;
}

struct AgentClient::Impl {
  std::string target;
  std::string authorization;  // "Bearer TOKEN" or ""
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::RigAgent::Stub> stub;
  std::shared_ptr<Cancellation> cancellation;

  std::unique_ptr<grpc::ClientContext> NewContext(double timeout_s, bool wait_for_ready = false) const {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(DeadlineIn(timeout_s));
    context->set_wait_for_ready(wait_for_ready);
    if (!authorization.empty()) context->AddMetadata("authorization", authorization);
    return context;
  }
};

namespace {

// While it lives, cancels the call of `context` when the client's
// cancellation happens (before the call starts: gRPC then cancels it as it
// starts). Declared after the context, so it goes first.
class CancelWhenCancelled {
 public:
  CancelWhenCancelled(const std::shared_ptr<Cancellation>& cancellation, grpc::ClientContext& context) {
    if (cancellation) watch_.emplace(*cancellation, [&context] { context.TryCancel(); });
  }

 private:
  std::optional<Cancellation::Watch> watch_;
};

}  // namespace

AgentClient::AgentClient(const ChannelSettings& settings) : impl_(std::make_unique<Impl>()) {
  impl_->target = settings.target;
  impl_->cancellation = settings.cancellation;
  if (!settings.token.empty()) impl_->authorization = "Bearer " + settings.token;
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  grpc::ChannelArguments arguments;
  if (settings.tls) {
    grpc::SslCredentialsOptions tls;
    tls.pem_root_certs = settings.tls_root_pem;
    credentials = grpc::SslCredentials(tls);
    if (!settings.tls_server_name.empty()) arguments.SetSslTargetNameOverride(settings.tls_server_name);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  // Frames of big cameras exceed gRPC's 4 MB default (a 12 MP float frame is 48 MB).
  arguments.SetMaxReceiveMessageSize(256 << 20);
  arguments.SetMaxSendMessageSize(64 << 20);
  // gRPC's default reconnect back-off grows to 120 s: a restarted agent would
  // go unnoticed for longer than any retry budget. RemoteRig paces the retries.
  const int max_backoff_ms = std::max(100, static_cast<int>(settings.max_reconnect_backoff_s * 1000));
  arguments.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, std::min(100, max_backoff_ms));
  arguments.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, std::min(100, max_backoff_ms));
  arguments.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, max_backoff_ms);
  // A separate connection per client: two RemoteRigs in one process (tests,
  // a daemon with two remote rigs on one agent) must not share a subchannel's
  // back-off state.
  arguments.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  impl_->channel = grpc::CreateCustomChannel(settings.target, credentials, arguments);
  impl_->stub = v1::RigAgent::NewStub(impl_->channel);
}

AgentClient::~AgentClient() = default;

const std::string& AgentClient::target() const { return impl_->target; }

RpcStatus AgentClient::Describe(double timeout_s, bool wait_for_ready, AgentInfo* info) {
  auto context = impl_->NewContext(timeout_s, wait_for_ready);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  v1::RigDescription reply;
  const grpc::Status status = impl_->stub->Describe(context.get(), v1::DescribeRigRequest(), &reply);
  if (!status.ok()) return FromGrpc(status);
  info->rig.spec = reply.spec();
  info->rig.kind = reply.kind();
  info->rig.projector_columns = reply.projector_columns();
  info->rig.projector_rows = reply.projector_rows();
  info->rig.camera_width = reply.camera_width();
  info->rig.camera_height = reply.camera_height();
  info->rig.bit_depth = reply.bit_depth();
  info->is_virtual = reply.is_virtual();
  info->max_patterns = reply.max_patterns();
  info->lease_ttl_s = reply.lease_ttl_s();
  info->holder = reply.holder();
  info->instance_id = reply.instance_id();
  info->agent_version = reply.agent_version().version();
  info->capabilities.assign(reply.capabilities().begin(), reply.capabilities().end());
  auto has = [&](std::string_view capability) {
    return std::find(info->capabilities.begin(), info->capabilities.end(), capability) != info->capabilities.end();
  };
  // Without the capability the field means nothing (an older agent never sends it).
  info->rig.supports_rows = has(kRowPatternsCapability);
  info->rig.scripted_poses = has(kScriptedPosesCapability) ? std::max(0, reply.scripted_poses()) : 0;
  info->rig.supports_setup_frames = has(kSetupFramesCapability);
  info->rig.supports_exposure = has(kExposureCapability);
  return {};
}

RpcStatus AgentClient::Acquire(std::string_view holder, double timeout_s, LeaseGrant* lease) {
  auto context = impl_->NewContext(timeout_s);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  v1::AcquireRigRequest request;
  request.set_holder(std::string(holder));
  v1::RigLease reply;
  const grpc::Status status = impl_->stub->Acquire(context.get(), request, &reply);
  if (!status.ok()) return FromGrpc(status);
  FillLease(reply, lease);
  return {};
}

RpcStatus AgentClient::Renew(std::string_view lease_id, double timeout_s, LeaseGrant* lease) {
  auto context = impl_->NewContext(timeout_s);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  v1::RenewLeaseRequest request;
  request.set_lease_id(std::string(lease_id));
  v1::RigLease reply;
  const grpc::Status status = impl_->stub->Renew(context.get(), request, &reply);
  if (!status.ok()) return FromGrpc(status);
  FillLease(reply, lease);
  return {};
}

RpcStatus AgentClient::Release(std::string_view lease_id, double timeout_s) {
  auto context = impl_->NewContext(timeout_s);
  v1::ReleaseRigRequest request;
  request.set_lease_id(std::string(lease_id));
  v1::ReleaseRigResponse reply;
  return FromGrpc(impl_->stub->Release(context.get(), request, &reply));
}

RpcStatus AgentClient::Capture(std::string_view lease_id, const core::PatternSet& patterns,
                               const CaptureOptions& options, double timeout_s, const RigDescription& expected,
                               std::vector<CameraImage>* images, std::vector<FrameInfo>* frames) {
  auto context = impl_->NewContext(timeout_s);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  v1::RigCaptureRequest request;
  request.set_lease_id(std::string(lease_id));
  request.set_num_patterns(patterns.num_patterns());
  request.set_num_columns(patterns.num_columns());
  request.set_axis(options.axis == PatternAxis::kRows ? v1::PATTERN_AXIS_ROWS : v1::PATTERN_AXIS_COLUMNS);
  if (options.pose >= 0) request.set_pose(options.pose);
  request.mutable_values()->Add(patterns.values().begin(), patterns.values().end());
  images->clear();
  if (frames) frames->clear();

  auto reader = impl_->stub->Capture(context.get(), request);
  v1::CapturedFrame frame;
  RpcStatus violation;
  while (violation.ok() && reader->Read(&frame)) {
    const int k = static_cast<int>(images->size());
    const std::string where = "frame " + std::to_string(k) + " of " + std::to_string(patterns.num_patterns());
    if (k >= patterns.num_patterns()) {
      violation = {RpcCode::kDataLoss, "the agent sent more than " + std::to_string(patterns.num_patterns()) +
                                           " frames for " + std::to_string(patterns.num_patterns()) + " patterns"};
    } else if (frame.pattern_index() != k) {
      violation = {RpcCode::kDataLoss, where + " says it shows pattern " + std::to_string(frame.pattern_index())};
    } else if (frame.width() != expected.camera_width || frame.height() != expected.camera_height) {
      violation = {RpcCode::kDataLoss, where + " is " + std::to_string(frame.width()) + "x" +
                                           std::to_string(frame.height()) + "; the agent described its camera as " +
                                           std::to_string(expected.camera_width) + "x" +
                                           std::to_string(expected.camera_height)};
    } else {
      auto image = DecodeFrame(static_cast<FrameFormat>(frame.format()), frame.width(), frame.height(),
                               frame.bit_depth(), frame.data());
      if (!image.ok()) {
        violation = {RpcCode::kDataLoss, where + ": " + image.status().message()};
      } else {
        images->push_back(std::move(*image));
        if (frames)
          frames->push_back({frame.pattern_index(), frame.sequence(), frame.timestamp_unix_us(), frame.format(),
                             frame.camera_reconnects()});
      }
    }
  }
  if (!violation.ok()) {
    context->TryCancel();  // stop the rest of the stream; Finish then reports CANCELLED, which we ignore
    (void)reader->Finish();
    images->clear();
    return violation;
  }
  const grpc::Status status = reader->Finish();
  if (!status.ok()) {
    images->clear();
    return FromGrpc(status);
  }
  if (static_cast<int>(images->size()) != patterns.num_patterns()) {
    const std::size_t got = images->size();
    images->clear();
    return {RpcCode::kDataLoss, "the agent sent " + std::to_string(got) + " frames for " +
                                    std::to_string(patterns.num_patterns()) + " patterns"};
  }
  return {};
}

RpcStatus AgentClient::ShowFrame(std::string_view lease_id, const SetupFrame& frame, double timeout_s) {
  auto context = impl_->NewContext(timeout_s);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  v1::ShowFrameRequest request;
  request.set_lease_id(std::string(lease_id));
  v1::ProjectorFrame* wire = request.mutable_frame();
  wire->set_kind(SetupFrameKindName(frame.kind));
  wire->set_level(frame.level);
  wire->set_square(frame.square);
  wire->set_stripes(frame.stripes);
  wire->mutable_pattern()->Add(frame.pattern.begin(), frame.pattern.end());
  v1::ShowFrameResponse reply;
  return FromGrpc(impl_->stub->ShowFrame(context.get(), request, &reply));
}

RpcStatus AgentClient::GrabFrame(std::string_view lease_id, double timeout_s, const RigDescription& expected,
                                 CameraImage* image) {
  auto context = impl_->NewContext(timeout_s);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  v1::GrabFrameRequest request;
  request.set_lease_id(std::string(lease_id));
  v1::CapturedFrame frame;
  const grpc::Status status = impl_->stub->GrabFrame(context.get(), request, &frame);
  if (!status.ok()) return FromGrpc(status);
  if (frame.width() != expected.camera_width || frame.height() != expected.camera_height)
    return {RpcCode::kDataLoss, "the grabbed frame is " + std::to_string(frame.width()) + "x" +
                                    std::to_string(frame.height()) + "; the agent described its camera as " +
                                    std::to_string(expected.camera_width) + "x" +
                                    std::to_string(expected.camera_height)};
  auto decoded = DecodeFrame(static_cast<FrameFormat>(frame.format()), frame.width(), frame.height(),
                             frame.bit_depth(), frame.data());
  if (!decoded.ok()) return {RpcCode::kDataLoss, "the grabbed frame: " + decoded.status().message()};
  *image = std::move(*decoded);
  return {};
}

RpcStatus AgentClient::Exposure(std::string_view lease_id, double set_us, double timeout_s,
                                ExposureSetting* setting) {
  auto context = impl_->NewContext(timeout_s);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  v1::ExposureRequest request;
  request.set_lease_id(std::string(lease_id));
  if (set_us >= 0) request.set_exposure_us(set_us);
  v1::ExposureReply reply;
  const grpc::Status status = impl_->stub->Exposure(context.get(), request, &reply);
  if (!status.ok()) return FromGrpc(status);
  setting->value_us = reply.exposure_us();
  setting->min_us = reply.min_us();
  setting->max_us = reply.max_us();
  setting->keep = "on the agent (" + impl_->target + "): " + reply.keep();
  return {};
}

RpcStatus AgentClient::CheckHealth(std::string_view service, double timeout_s, bool* serving) {
  auto context = impl_->NewContext(timeout_s);
  const CancelWhenCancelled cancel_call(impl_->cancellation, *context);
  grpc::GenericStub generic(impl_->channel);
  const std::string request_bytes = EncodeHealthCheckRequest(service);
  grpc::Slice slice(request_bytes);
  const grpc::ByteBuffer request(&slice, 1);
  grpc::ByteBuffer response;
  std::promise<grpc::Status> done;
  generic.UnaryCall(context.get(), "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                    [&done](grpc::Status status) { done.set_value(std::move(status)); });
  const grpc::Status status = done.get_future().get();
  if (!status.ok()) return FromGrpc(status);
  std::vector<grpc::Slice> slices;
  (void)response.Dump(&slices);
  std::string bytes;
  for (const grpc::Slice& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  // HealthCheckResponse { ServingStatus status = 1; }: SERVING = 1.
  *serving = bytes.size() == 2 && bytes[0] == 0x08 && bytes[1] == 0x01;
  return {};
}

}  // namespace sltune::devices::remote
