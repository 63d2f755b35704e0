#include "tuner_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <utility>

#include "calibrate_stream.h"
#include "event_queue.h"
#include "request_checks.h"
#include "request_limits.h"
#include "rig_pool.h"
#include "show_stream.h"
#include "shown.h"
#include "sltune/core/setup_limits.h"
#include "sltune/devices/hw/discovery.h"
#include "sltune/server/version.h"
#include "spec_convert.h"
#include "watch_reactor.h"

namespace sltune::server {
namespace {

template <typename T>
core::Status Reply(core::StatusOr<T> result, T* response) {
  if (!result.ok()) return result.status();
  *response = std::move(result).value();
  return core::Status::Ok();
}

// A call that failed while the daemon stops: most likely because it stops (a
// rig open it cancelled), and the client may call the restarted daemon.
grpc::Status CutShortByShutdown(const char* rpc, const core::Status& status) {
  spdlog::debug("{}: during shutdown: {}", rpc, status.ToString());
  return {grpc::StatusCode::UNAVAILABLE, BoundedMessage("sltuned is shutting down (" + status.message() + ")")};
}

// A job stream's admission (Calibrate, ShowOnRig): while the daemon stops, or
// when the request's strings or `check` refuse it, the stream finishes with
// that status and false is returned; true: the caller posts the job.
template <typename Reactor, typename Request, typename Check>
bool AdmitJobStream(Reactor* reactor, const char* rpc, const Request& request, Check check, bool shutting_down) {
  if (shutting_down) {
    reactor->Finish(kShuttingDown);
    return false;
  }
  if (core::Status invalid = Guarded(rpc, [&] {
        SLTUNE_RETURN_IF_ERROR(CheckRequestStrings(request));
        return check(request);
      });
      !invalid.ok()) {
    reactor->Finish(Logged(rpc, invalid));
    return false;
  }
  return true;
}

}  // namespace

// A failure in our code must fail the call, not the daemon.
core::Status Guarded(const char* rpc, const std::function<core::Status()>& body) {
  // Logged() writes the INTERNAL status to the log.
  try {
    return body();
  } catch (const std::exception& error) {
    return core::Internal(std::string(rpc) + ": internal error (exception: " + error.what() + ")");
  } catch (...) {
    return core::Internal(std::string(rpc) + ": internal error (unknown exception)");
  }
}

grpc::Status Logged(const char* rpc, const core::Status& status) {
  if (status.code() == core::StatusCode::kInternal) {
    spdlog::error("{}: {}", rpc, status.ToString());
  } else if (!status.ok()) {
    spdlog::debug("{}: {}", rpc, status.ToString());
  }
  return ToGrpcStatus(status);
}

const grpc::Status kShuttingDown(grpc::StatusCode::UNAVAILABLE, "sltuned is shutting down");

std::string BoundedMessage(const std::string& message) {
  if (message.size() <= kMaxStatusMessageBytes) return message;
  std::size_t cut = kMaxStatusMessageBytes - 64;
  while (cut > 0 && (static_cast<unsigned char>(message[cut]) & 0xC0) == 0x80) --cut;  // a whole UTF-8 character
  return message.substr(0, cut) + "... (message cut at " + std::to_string(cut) + " of " +
         std::to_string(message.size()) + " bytes)";
}

grpc::Status ToGrpcStatus(const core::Status& status) {
  const std::string message = BoundedMessage(status.message());
  switch (status.code()) {
    case core::StatusCode::kOk: return grpc::Status::OK;
    case core::StatusCode::kInvalidArgument: return {grpc::StatusCode::INVALID_ARGUMENT, message};
    case core::StatusCode::kOutOfRange: return {grpc::StatusCode::OUT_OF_RANGE, message};
    case core::StatusCode::kFailedPrecondition: return {grpc::StatusCode::FAILED_PRECONDITION, message};
    case core::StatusCode::kNotFound: return {grpc::StatusCode::NOT_FOUND, message};
    case core::StatusCode::kInternal: return {grpc::StatusCode::INTERNAL, message};
    case core::StatusCode::kResourceExhausted: return {grpc::StatusCode::RESOURCE_EXHAUSTED, message};
  }
  return {grpc::StatusCode::UNKNOWN, message};
}

// ---- TunerService --------------------------------------------------------------

TunerService::TunerService(SessionManager& manager, TunerServiceOptions options)
    : manager_(manager),
      rig_operations_(manager.rig_operations()),
      options_(options),
      io_pool_(options.io_threads, "rpc-io"),
      rig_pool_(options.rig_threads, "rpc-rig",
                static_cast<std::size_t>(std::max(1, options.max_queued_rig_calls))),
      compute_pool_(options.compute_threads, "rpc-compute"),
      calibration_pool_(1, "rpc-calibrate", 1),
      show_pool_(core::kMaxConcurrentShows, "rpc-show"),
      watch_host_{manager, watch_pumps_, open_watch_streams_,
                  [this] { return shutting_down_.load(); }, options_.watch_before_idle} {}

TunerService::~TunerService() { StopWorkers(); }

void TunerService::BeginShutdown() { shutting_down_ = true; }

void TunerService::StopWorkers() {
  io_pool_.Stop();
  rig_pool_.Stop();
  compute_pool_.Stop();
  watch_pumps_.Stop();
  calibration_pool_.Stop();
  show_pool_.Stop();
}

grpc::ServerUnaryReactor* TunerService::Serve(grpc::CallbackServerContext* context, const char* rpc,
                                              const google::protobuf::Message& request, Where where,
                                              const std::function<core::Status()>& check,
                                              std::function<core::Status()> work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  if (shutting_down_.load()) {
    reactor->Finish(kShuttingDown);
    return reactor;
  }
  const core::Status invalid = Guarded(rpc, [&] {
    SLTUNE_RETURN_IF_ERROR(CheckRequestStrings(request));
    return check ? check() : core::Status::Ok();
  });
  if (!invalid.ok()) {
    reactor->Finish(Logged(rpc, invalid));
    return reactor;
  }
  auto run = [this, reactor, context, rpc, where, work = std::move(work)] {
    // Not started once the daemon stops: the shutdown would wait for it.
    if (shutting_down_.load()) {
      reactor->Finish(kShuttingDown);
      return;
    }
    // Pure computation for a client that has gone is wasted: skip it. Calls
    // that change state run even so: the request was sent.
    if (where == Where::kCompute && context->IsCancelled()) {
      reactor->Finish(grpc::Status::CANCELLED);
      return;
    }
    const core::Status status = Guarded(rpc, work);
    reactor->Finish(!status.ok() && shutting_down_.load() ? CutShortByShutdown(rpc, status) : Logged(rpc, status));
  };
  switch (where) {
    case Where::kInline: run(); break;
    case Where::kIo: io_pool_.Post(std::move(run)); break;
    case Where::kRig:
      if (!rig_pool_.TryPost(std::move(run))) {
        reactor->Finish(Logged(
            rpc, core::ResourceExhausted("too many calls are opening rigs: " + std::to_string(options_.rig_threads) +
                                         " at a time and " + std::to_string(options_.max_queued_rig_calls) +
                                         " waiting, the daemon's limit; try again later")));
      }
      break;
    case Where::kCompute: compute_pool_.Post(std::move(run)); break;
  }
  return reactor;
}

TunerService::Where TunerService::ForRig(const std::string& spec) {
  return RigPool::IsVirtualSpec(spec) ? Where::kIo : Where::kRig;
}

grpc::ServerUnaryReactor* TunerService::GetVersion(grpc::CallbackServerContext* context,
                                                   const v1::GetVersionRequest* request,
                                                   v1::VersionInfo* response) {
  return Serve(context, "GetVersion", *request, Where::kInline, nullptr, [response] {
    *response = MakeVersionInfo();
    return core::Status::Ok();
  });
}

grpc::ServerUnaryReactor* TunerService::ListRigs(grpc::CallbackServerContext* context,
                                                 const v1::ListRigsRequest* request,
                                                 v1::ListRigsResponse* response) {
  // The io pool: describing a rig may read its scene file. Discovering
  // cameras blocks for a second or so: the rig pool, as opening a device.
  const bool discover = request->discover_cameras();
  return Serve(context, "ListRigs", *request, discover ? Where::kRig : Where::kIo, nullptr,
               [this, response, discover] {
                 for (auto& rig : manager_.ListRigs()) *response->add_rigs() = std::move(rig);
                 if (discover) AddDiscoveredCameras(devices::hw::DiscoverCameras(), response);
                 return core::Status::Ok();
               });
}

grpc::ServerUnaryReactor* TunerService::GetRig(grpc::CallbackServerContext* context, const v1::GetRigRequest* request,
                                               v1::RigInfo* response) {
  // May open the rig (a device, a remote agent: the rig pool) or read a scene file (the io pool).
  return Serve(
      context, "GetRig", *request, ForRig(request->spec()), [request] { return Required("spec", request->spec()); },
      [this, request, response] { return Reply(manager_.GetRig(request->spec()), response); });
}

grpc::ServerUnaryReactor* TunerService::CheckRig(grpc::CallbackServerContext* context,
                                                 const v1::CheckRigRequest* request, v1::RigCheckReport* response) {
  // Seconds of captures and a ground truth: the compute pool, like Evaluate.
  return Serve(
      context, "CheckRig", *request, Where::kCompute,
      [request] { return CheckRigCheckRequest(*request); },
      [this, request, response] { return Reply(rig_operations_.CheckRig(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::CreateSession(grpc::CallbackServerContext* context,
                                                      const v1::CreateSessionRequest* request,
                                                      v1::Session* response) {
  // Looking the rig up may open it (a device, a remote agent: the rig pool).
  return Serve(
      context, "CreateSession", *request, ForRig(request->rig()), [request] { return CheckCreateRequest(*request); },
      [this, request, response] { return Reply(manager_.Create(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::StartSession(grpc::CallbackServerContext* context,
                                                     const v1::SessionRequest* request, v1::Session* response) {
  return Serve(
      context, "StartSession", *request, Where::kIo, [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.Start(request->session_id()), response); });
}

grpc::ServerUnaryReactor* TunerService::PauseSession(grpc::CallbackServerContext* context,
                                                     const v1::SessionRequest* request, v1::Session* response) {
  return Serve(
      context, "PauseSession", *request, Where::kIo, [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.Pause(request->session_id()), response); });
}

grpc::ServerUnaryReactor* TunerService::ResumeSession(grpc::CallbackServerContext* context,
                                                      const v1::SessionRequest* request, v1::Session* response) {
  return Serve(
      context, "ResumeSession", *request, Where::kIo, [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.Resume(request->session_id()), response); });
}

grpc::ServerUnaryReactor* TunerService::StopSession(grpc::CallbackServerContext* context,
                                                    const v1::SessionRequest* request, v1::Session* response) {
  // Waits for the job to reach the end of its iteration.
  return Serve(
      context, "StopSession", *request, Where::kIo, [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.Stop(request->session_id()), response); });
}

grpc::ServerUnaryReactor* TunerService::GetSession(grpc::CallbackServerContext* context,
                                                   const v1::SessionRequest* request, v1::Session* response) {
  return Serve(
      context, "GetSession", *request, Where::kInline, [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.Get(request->session_id()), response); });
}

grpc::ServerUnaryReactor* TunerService::ListSessions(grpc::CallbackServerContext* context,
                                                     const v1::ListSessionsRequest* request,
                                                     v1::ListSessionsResponse* response) {
  return Serve(
      context, "ListSessions", *request, Where::kInline, [request] { return CheckListSessionsRequest(*request); },
      [this, request, response] {
        for (auto& session : manager_.List(*request)) *response->add_sessions() = std::move(session);
        return core::Status::Ok();
      });
}

grpc::ServerUnaryReactor* TunerService::DeleteSession(grpc::CallbackServerContext* context,
                                                      const v1::SessionRequest* request,
                                                      v1::DeleteSessionResponse* /*response*/) {
  return Serve(
      context, "DeleteSession", *request, Where::kIo, [request] { return CheckSessionId(request->session_id()); },
      [this, request] { return manager_.Delete(request->session_id()); });
}

grpc::ServerWriteReactor<grpc::ByteBuffer>* TunerService::WatchSession(grpc::CallbackServerContext* /*context*/,
                                                                       const grpc::ByteBuffer* raw_request) {
  v1::WatchSessionRequest parsed;
  grpc::ByteBuffer copy(*raw_request);  // Deserialize consumes its buffer
  const bool parsed_ok = grpc::SerializationTraits<v1::WatchSessionRequest>::Deserialize(&copy, &parsed).ok();
  const v1::WatchSessionRequest* request = &parsed;
  auto* reactor = new WatchReactor(watch_host_, *request);
  if (shutting_down_.load()) {
    reactor->Finish(kShuttingDown);
    return reactor;
  }
  if (!parsed_ok) {
    reactor->Finish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "WatchSessionRequest: not a valid message"));
    return reactor;
  }
  if (core::Status invalid = Guarded("WatchSession", [request] {
        SLTUNE_RETURN_IF_ERROR(CheckRequestStrings(*request));
        return CheckWatchRequest(*request);
      });
      !invalid.ok()) {
    reactor->Finish(Logged("WatchSession", invalid));
    return reactor;
  }
  io_pool_.Post([reactor] { reactor->Begin(); });
  return reactor;
}

grpc::ServerUnaryReactor* TunerService::GetPatterns(grpc::CallbackServerContext* context,
                                                    const v1::GetResultRequest* request, v1::PatternSet* response) {
  // Reads and restores a checkpoint file when asked for one, or when the
  // session has none in memory (a session of an earlier daemon run).
  return Serve(
      context, "GetPatterns", *request, Where::kIo,
      [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.GetPatterns(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::GetDecoder(grpc::CallbackServerContext* context,
                                                   const v1::GetResultRequest* request, v1::DecoderWeights* response) {
  return Serve(
      context, "GetDecoder", *request, Where::kIo,
      [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.GetDecoder(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::ListCheckpoints(grpc::CallbackServerContext* context,
                                                        const v1::SessionRequest* request,
                                                        v1::ListCheckpointsResponse* response) {
  return Serve(
      // Lists the session's checkpoint folder.
      context, "ListCheckpoints", *request, Where::kIo, [request] { return CheckSessionId(request->session_id()); },
      [this, request, response] { return Reply(manager_.ListCheckpoints(request->session_id()), response); });
}

grpc::ServerUnaryReactor* TunerService::Evaluate(grpc::CallbackServerContext* context,
                                                 const v1::EvaluateRequest* request, v1::EvaluateResponse* response) {
  return Serve(
      context, "Evaluate", *request, Where::kCompute,
      [request] { return CheckEvaluateRequest(*request); },
      [this, request, response] { return Reply(rig_operations_.Evaluate(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::Decode(grpc::CallbackServerContext* context, const v1::DecodeRequest* request,
                                               v1::DecodeResponse* response) {
  return Serve(
      context, "Decode", *request, Where::kCompute,
      [request] { return CheckDecodeRequest(*request); },
      [this, request, response] { return Reply(rig_operations_.Decode(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::EstimateCost(grpc::CallbackServerContext* context,
                                                     const v1::EstimateCostRequest* request,
                                                     v1::EstimateCostResponse* response) {
  // Looking the rig up may open it (a device, a remote agent: the rig pool).
  return Serve(
      context, "EstimateCost", *request, ForRig(request->rig()),
      [request] { return CheckEstimateCostRequest(*request); },
      [this, request, response] { return Reply(manager_.EstimateCost(*request), response); });
}

grpc::ServerWriteReactor<v1::CalibrationEvent>* TunerService::Calibrate(grpc::CallbackServerContext* /*context*/,
                                                                        const v1::CalibrateRequest* request) {
  auto* reactor =
      new CalibrateReactor(rig_operations_, *request, [this] { return shutting_down_.load(); });
  if (!AdmitJobStream(reactor, "Calibrate", *request, CheckCalibrateRequest, shutting_down_.load()))
    return reactor;
  if (!calibration_pool_.TryPost([reactor] { reactor->Run(); })) {
    reactor->Finish(Logged("Calibrate", core::ResourceExhausted("a calibration is running and another waits (the "
                                                                "daemon runs one at a time); try again later")));
  }
  return reactor;
}

grpc::ServerUnaryReactor* TunerService::Scan(grpc::CallbackServerContext* context, const v1::ScanRequest* request,
                                             v1::ScanResponse* response) {
  return Serve(
      context, "Scan", *request, Where::kCompute, [request] { return CheckScanRequest(*request); },
      [this, request, response] { return Reply(rig_operations_.Scan(*request), response); });
}

grpc::ServerWriteReactor<v1::ShowOnRigEvent>* TunerService::ShowOnRig(grpc::CallbackServerContext* /*context*/,
                                                                        const v1::ShowOnRigRequest* request) {
  // Counted from here to the reactor's OnDone: a show that is refused counts until it is done too.
  const int open = ++open_shows_;
  auto* reactor = new ShowReactor(
      rig_operations_, *request, [this] { return shutting_down_.load(); }, [this] { --open_shows_; });
  if (!AdmitJobStream(reactor, "ShowOnRig", *request, CheckShowOnRigRequest, shutting_down_.load()))
    return reactor;
  if (open > core::kMaxConcurrentShows) {
    reactor->Finish(Logged("ShowOnRig", core::ResourceExhausted(
                                            std::to_string(core::kMaxConcurrentShows) +
                                            " rig shows are running (the daemon's limit); stop one first")));
    return reactor;
  }
  // Each show waits for its end on a thread of its own (at most kMaxConcurrentShows).
  show_pool_.Post([reactor] { reactor->Run(); });
  return reactor;
}

grpc::ServerUnaryReactor* TunerService::PreviewRig(grpc::CallbackServerContext* context,
                                                   const v1::PreviewRigRequest* request,
                                                   v1::PreviewRigResponse* response) {
  // A grab: a device or an agent may take a while (the rig pool), a virtual rig does not.
  return Serve(
      context, "PreviewRig", *request, ForRig(request->rig()), [request] { return CheckPreviewRigRequest(*request); },
      [this, request, response] { return Reply(rig_operations_.PreviewRig(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::RigExposure(grpc::CallbackServerContext* context,
                                                    const v1::RigExposureRequest* request,
                                                    v1::RigExposureResponse* response) {
  // The exposure search grabs up to max_steps frames: compute pool, like CheckRig's captures.
  return Serve(
      context, "RigExposure", *request, request->find() ? Where::kCompute : ForRig(request->rig()),
      [request] { return CheckRigExposureRequest(*request); },
      [this, request, response] { return Reply(rig_operations_.RigExposure(*request), response); });
}

}  // namespace sltune::server
