// The Tuner gRPC service (proto/sltune/v1/tuner.proto) on gRPC's callback
// API. It checks every request's fields (request_checks.h), calls the
// SessionManager or its RigOperations (sltune/server/rig_operations.h) and maps
// core::Status to grpc::Status; grpc::Status exists only in this layer.
//
// Threads. Nothing blocks on a gRPC callback thread:
// - in-memory reads (GetVersion, ListRigs, GetSession, ListSessions) call
//   the manager inline;
// - calls that write the state directory (fsync), describe a virtual rig
//   (its scene file), wait for a job (StopSession: up to one iteration) or
//   read checkpoint files (GetPatterns, GetDecoder, ListCheckpoints) run on
//   the "io" pool; Evaluate and Decode (seconds of capture and compute) on the
//   "compute" pool, so that a long evaluation cannot hold up a StopSession;
// - calls that may open a rig that is not virtual (GetRig, CreateSession,
//   EstimateCost naming a remote:, v4l2:, ... spec), which may wait up to the
//   daemon's rig_open_timeout_s for an agent or a device, run on the small
//   "rig" pool, so that slow or unreachable rigs a client names never starve
//   the io pool. Its queue is bounded: a call that finds it full is refused at
//   once with RESOURCE_EXHAUSTED naming the limit;
// - at shutdown, a call still queued is not started but answered UNAVAILABLE,
//   and one that fails while the daemon stops (a rig open the shutdown
//   cancelled) is answered UNAVAILABLE too, so that the pools drain promptly
//   and a client can tell a daemon restart from an error of its own;
// - WatchSession is a write reactor with one write in flight, registered raw
//   (ByteBuffer) so that it sends the bytes the fan-out serialized once for
//   every watcher (event_queue.h). The queue's notify only signals it; the
//   reactor pops the next event when its write completes, or on the "stream"
//   thread when it was idle, where one task pumps every stream woken since the
//   last one (a batch per event, not a task per watcher): watch_reactor.h.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <functional>
#include <string>

#include "sltune/core/status.h"
#include "sltune/server/session_manager.h"
#include "sltune/v1/tuner.grpc.pb.h"
#include "watch_reactor.h"
#include "worker_pool.h"

namespace sltune::server {

// Longest status message a client gets. The message travels percent-encoded
// in a trailer (up to 3 bytes per byte), and a default client refuses
// metadata past 8 KiB with RESOURCE_EXHAUSTED instead of showing the error.
inline constexpr std::size_t kMaxStatusMessageBytes = 1024;
// A message cut to kMaxStatusMessageBytes at a character boundary, saying so.
std::string BoundedMessage(const std::string& message);
// core::StatusCode -> grpc::StatusCode, message kept (BoundedMessage).
grpc::Status ToGrpcStatus(const core::Status& status);

// The service's calls share these (tuner_service.cc, calibrate_stream.cc):
// `body`'s exceptions become INTERNAL, so a failure in our code fails the
// call, not the daemon;
core::Status Guarded(const char* rpc, const std::function<core::Status()>& body);
// the status a call ends with, INTERNAL ones logged as errors;
grpc::Status Logged(const char* rpc, const core::Status& status);
// and what a call gets once the daemon stops.
extern const grpc::Status kShuttingDown;

struct TunerServiceOptions {
  int io_threads = 4;       // [1, 64]
  int compute_threads = 2;  // [1, 64]
  // The rig pool: rig opens at once, and how many more calls may wait.
  int rig_threads = 2;
  int max_queued_rig_calls = 8;
  // Tests only (empty in the daemon): runs on the thread that owns a watch
  // stream when it found nothing to write and is about to let the stream go
  // idle, so that a test can land a cancel in that window (watch_stream_test).
  std::function<void()> watch_before_idle;
};

class TunerService final : public v1::Tuner::WithRawCallbackMethod_WatchSession<v1::Tuner::CallbackService> {
 public:
  // `manager` must outlive the service.
  explicit TunerService(SessionManager& manager, TunerServiceOptions options = {});
  ~TunerService() override;

  // WatchSession streams open now (their reactors alive): tests and the bench
  // see that a cancelled watcher is cleaned up.
  int open_watch_streams() const { return open_watch_streams_.load(); }

  // From now on new calls get UNAVAILABLE and watch streams that end finish
  // with UNAVAILABLE ("sltuned is shutting down") rather than OK, so that a
  // client can tell a daemon restart from the end of its session.
  void BeginShutdown();

  // Finishes the queued blocking calls and stops the pools. Call after the
  // server has shut down (its Shutdown waits for every RPC to finish).
  void StopWorkers();

  grpc::ServerUnaryReactor* GetVersion(grpc::CallbackServerContext* context, const v1::GetVersionRequest* request,
                                       v1::VersionInfo* response) override;
  grpc::ServerUnaryReactor* ListRigs(grpc::CallbackServerContext* context, const v1::ListRigsRequest* request,
                                     v1::ListRigsResponse* response) override;
  grpc::ServerUnaryReactor* GetRig(grpc::CallbackServerContext* context, const v1::GetRigRequest* request,
                                   v1::RigInfo* response) override;
  grpc::ServerUnaryReactor* CheckRig(grpc::CallbackServerContext* context, const v1::CheckRigRequest* request,
                                     v1::RigCheckReport* response) override;
  grpc::ServerUnaryReactor* CreateSession(grpc::CallbackServerContext* context,
                                          const v1::CreateSessionRequest* request, v1::Session* response) override;
  grpc::ServerUnaryReactor* StartSession(grpc::CallbackServerContext* context, const v1::SessionRequest* request,
                                         v1::Session* response) override;
  grpc::ServerUnaryReactor* PauseSession(grpc::CallbackServerContext* context, const v1::SessionRequest* request,
                                         v1::Session* response) override;
  grpc::ServerUnaryReactor* ResumeSession(grpc::CallbackServerContext* context, const v1::SessionRequest* request,
                                          v1::Session* response) override;
  grpc::ServerUnaryReactor* StopSession(grpc::CallbackServerContext* context, const v1::SessionRequest* request,
                                        v1::Session* response) override;
  grpc::ServerUnaryReactor* GetSession(grpc::CallbackServerContext* context, const v1::SessionRequest* request,
                                       v1::Session* response) override;
  grpc::ServerUnaryReactor* ListSessions(grpc::CallbackServerContext* context,
                                         const v1::ListSessionsRequest* request,
                                         v1::ListSessionsResponse* response) override;
  grpc::ServerUnaryReactor* DeleteSession(grpc::CallbackServerContext* context, const v1::SessionRequest* request,
                                          v1::DeleteSessionResponse* response) override;
  // Raw: the request is a serialized WatchSessionRequest, the events are sent as bytes.
  grpc::ServerWriteReactor<grpc::ByteBuffer>* WatchSession(grpc::CallbackServerContext* context,
                                                           const grpc::ByteBuffer* request) override;
  grpc::ServerUnaryReactor* GetPatterns(grpc::CallbackServerContext* context, const v1::GetResultRequest* request,
                                        v1::PatternSet* response) override;
  grpc::ServerUnaryReactor* GetDecoder(grpc::CallbackServerContext* context, const v1::GetResultRequest* request,
                                       v1::DecoderWeights* response) override;
  grpc::ServerUnaryReactor* ListCheckpoints(grpc::CallbackServerContext* context, const v1::SessionRequest* request,
                                            v1::ListCheckpointsResponse* response) override;
  grpc::ServerUnaryReactor* Evaluate(grpc::CallbackServerContext* context, const v1::EvaluateRequest* request,
                                     v1::EvaluateResponse* response) override;
  grpc::ServerUnaryReactor* Decode(grpc::CallbackServerContext* context, const v1::DecodeRequest* request,
                                   v1::DecodeResponse* response) override;
  grpc::ServerUnaryReactor* EstimateCost(grpc::CallbackServerContext* context, const v1::EstimateCostRequest* request,
                                         v1::EstimateCostResponse* response) override;
  // A write reactor fed by the calibration job (calibrate_stream.h).
  grpc::ServerWriteReactor<v1::CalibrationEvent>* Calibrate(grpc::CallbackServerContext* context,
                                                            const v1::CalibrateRequest* request) override;
  grpc::ServerUnaryReactor* Scan(grpc::CallbackServerContext* context, const v1::ScanRequest* request,
                                 v1::ScanResponse* response) override;
  // A write reactor whose job holds the rig until the client cancels (show_stream.h).
  grpc::ServerWriteReactor<v1::ShowOnRigEvent>* ShowOnRig(grpc::CallbackServerContext* context,
                                                          const v1::ShowOnRigRequest* request) override;
  grpc::ServerUnaryReactor* PreviewRig(grpc::CallbackServerContext* context, const v1::PreviewRigRequest* request,
                                       v1::PreviewRigResponse* response) override;
  grpc::ServerUnaryReactor* RigExposure(grpc::CallbackServerContext* context, const v1::RigExposureRequest* request,
                                        v1::RigExposureResponse* response) override;

 private:
  enum class Where { kInline, kIo, kRig, kCompute };
  // kRig for a spec that may open a device or wait for an agent, else kIo.
  static Where ForRig(const std::string& spec);

  // Checks the request's strings (CheckRequestStrings) and then `check`,
  // inline, then runs `work` where told and finishes the RPC with its
  // status. Exceptions become INTERNAL.
  grpc::ServerUnaryReactor* Serve(grpc::CallbackServerContext* context, const char* rpc,
                                  const google::protobuf::Message& request, Where where,
                                  const std::function<core::Status()>& check, std::function<core::Status()> work);

  SessionManager& manager_;
  RigOperations& rig_operations_;  // the manager's
  const TunerServiceOptions options_;
  WorkerPool io_pool_;
  WorkerPool rig_pool_;
  WorkerPool compute_pool_;
  WatchPumps watch_pumps_;  // the stream thread
  // Calibrations hold a rig for tens of seconds to minutes: one at a time, one waiting.
  WorkerPool calibration_pool_;
  // Shows wait for their end on a thread each: at most core::kMaxConcurrentShows.
  WorkerPool show_pool_;
  std::atomic<int> open_shows_{0};
  std::atomic<int> open_watch_streams_{0};
  std::atomic<bool> shutting_down_{false};
  const WatchReactor::Host watch_host_;  // what the watch streams use of the service
};

}  // namespace sltune::server
