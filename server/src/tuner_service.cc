#include "tuner_service.h"

#include "calibrate_stream.h"

#include <pthread.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <utility>

#include <spdlog/spdlog.h>

#include "event_queue.h"
#include "request_limits.h"
#include "rig_pool.h"
#include "session_name.h"
#include "shown.h"
#include "spec_convert.h"
#include "sltune/core/float_environment.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/penalty.h"
#include "sltune/devices/hw/rig_check.h"
#include "sltune/server/version.h"

namespace sltune::server {
namespace {

// ---- request checks --------------------------------------------------------
// Messages are "FIELD: what is allowed, got VALUE" with FIELD the request's
// field path, so a client can point at its own mistake.

// The watcher queue's own bounds, so the two layers cannot disagree.
constexpr int kMaxWatchQueue = WatcherQueue::kMaxMaxQueue;
constexpr int kDefaultWatchQueue = WatcherQueue::kDefaultMaxQueue;

core::Status Invalid(const std::string& field, const std::string& what) {
  return core::InvalidArgument(field + ": " + what);
}

// Sizes and id formats are CheckRequestStrings' (request_limits.h), which
// Serve runs first; these checks add what the API's options cannot say.
core::Status Required(const std::string& field, const std::string& value) {
  return value.empty() ? Invalid(field, "required") : core::Status::Ok();
}

core::Status CheckSessionId(const std::string& id) { return Required("session_id", id); }

core::Status CheckRange(const std::string& field, long long value, long long low, long long high) {
  if (value >= low && value <= high) return core::Status::Ok();
  return Invalid(field, "must be in [" + std::to_string(low) + ", " + std::to_string(high) + "], got " +
                            std::to_string(value));
}

core::Status CheckResultRequest(const std::string& field, const v1::GetResultRequest& request) {
  return Required(field + ".session_id", request.session_id());
}

// Evaluate and Decode: the manager checks the values against the rig and the
// patterns (K, N, frame sizes and formats, decode options, weight layout), so
// the service only checks what needs no such knowledge: that sources are
// given, and ids and texts well formed.
core::Status CheckPatternSource(const std::string& field, const v1::PatternSource& source) {
  switch (source.source_case()) {
    case v1::PatternSource::kPatterns: return core::Status::Ok();
    case v1::PatternSource::kSession: return CheckResultRequest(field + ".session", source.session());
    case v1::PatternSource::kCode: return Required(field + ".code", source.code());
    case v1::PatternSource::SOURCE_NOT_SET: break;
  }
  return Invalid(field, "required: one of patterns, session or code");
}

// The decoder rules are spec_convert's CheckDecoderRequest, which the
// manager applies too: the answer does not depend on the layer.
core::Status CheckDecoderSource(const std::string& field, const v1::DecoderSource& source, DecoderUse use) {
  SLTUNE_RETURN_IF_ERROR(CheckDecoderRequest(field, source, use));
  if (source.has_session()) return CheckResultRequest(field + ".session", source.session());
  if (source.source_case() == v1::DecoderSource::kSpec) return Required(field + ".spec", source.spec());
  return core::Status::Ok();
}

core::Status CheckEvaluateRequest(const v1::EvaluateRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  SLTUNE_RETURN_IF_ERROR(CheckPatternSource("patterns", request.patterns()));
  return CheckDecoderSource("decoder", request.decoder(), DecoderUse::kEvaluate);
}

// The board here, on the gRPC thread: a calibration worker flushes
// subnormals to zero, which would read a 5e-324 square as unset.
core::Status CheckCalibrateRequest(const v1::CalibrateRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  return BoardOfRequest(request.board()).status();
}

core::Status CheckScanRequest(const v1::ScanRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  SLTUNE_RETURN_IF_ERROR(CheckPatternSource("patterns", request.patterns()));
  if (request.has_decoder()) SLTUNE_RETURN_IF_ERROR(CheckDecoderSource("decoder", request.decoder(), DecoderUse::kScan));
  return core::Status::Ok();
}

core::Status CheckDecodeRequest(const v1::DecodeRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckPatternSource("patterns", request.patterns()));
  SLTUNE_RETURN_IF_ERROR(CheckDecoderSource("decoder", request.decoder(), DecoderUse::kDecode));
  if (request.images_size() == 0) return Invalid("images", "required: one frame per pattern");
  if (request.images_size() > core::kMaxPatterns) {
    return Invalid("images", "at most " + std::to_string(core::kMaxPatterns) + " frames (one per pattern), got " +
                                 std::to_string(request.images_size()));
  }
  return core::Status::Ok();
}

// A TuningSpec's penalty table, before anything reads it: at most one entry
// per column offset (its strings are CheckRequestStrings').
core::Status CheckPenaltyTableSize(const v1::TuningSpec& spec) {
  constexpr int kMaxTableEntries = 2 * core::kMaxPenaltyTableOffset + 1;
  const v1::PenaltyTable& table = spec.penalty_table();
  if (table.offsets_size() > kMaxTableEntries || table.values_size() > kMaxTableEntries)
    return Invalid("spec.penalty_table", "at most " + std::to_string(kMaxTableEntries) + " entries, got " +
                                             std::to_string(std::max(table.offsets_size(), table.values_size())));
  return core::Status::Ok();
}

// The request's shape only. Its values (checkpoint_interval, the spec, K
// against the rig) are the manager's to check, once: it resolves the spec.
core::Status CheckCreateRequest(const v1::CreateSessionRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckSessionName(request.name()));
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  if (request.warm_start().has_decoder())
    SLTUNE_RETURN_IF_ERROR(CheckDecoderSource("warm_start.decoder", request.warm_start().decoder(), DecoderUse::kWarmStart));
  return CheckPenaltyTableSize(request.spec());
}

core::Status CheckListSessionsRequest(const v1::ListSessionsRequest& request) {
  for (int i = 0; i < request.states_size(); ++i) {
    const int state = request.states(i);
    if (state == v1::SESSION_STATE_UNSPECIFIED || !v1::SessionState_IsValid(state)) {
      return Invalid("states[" + std::to_string(i) + "]",
                     "must be a SessionState in [1, 8] (SESSION_STATE_CREATED .. SESSION_STATE_INTERRUPTED), got " +
                         std::to_string(state));
    }
  }
  return core::Status::Ok();
}

core::Status CheckWatchRequest(const v1::WatchSessionRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckSessionId(request.session_id()));
  if (request.from_iteration() < -1) {
    return Invalid("from_iteration", "must be -1 (live events only) or an iteration >= 0, got " +
                                         std::to_string(request.from_iteration()));
  }
  if (request.max_queue() != 0) {  // 0: unset, the default
    SLTUNE_RETURN_IF_ERROR(CheckRange("max_queue", request.max_queue(), 1, kMaxWatchQueue));
  }
  if (request.has_max_iteration_rate_hz()) {
    const double rate = request.max_iteration_rate_hz();
    // Written so that NaN fails too.
    if (rate != 0 && !(rate >= WatcherQueue::kMinMaxIterationRateHz && rate <= WatcherQueue::kMaxMaxIterationRateHz)) {
      return Invalid("max_iteration_rate_hz",
                     "must be 0 (every iteration) or in [" + core::FormatNumber(WatcherQueue::kMinMaxIterationRateHz) +
                         ", " + core::FormatNumber(WatcherQueue::kMaxMaxIterationRateHz) + "] Hz (unset: " +
                         core::FormatNumber(WatcherQueue::kDefaultMaxIterationRateHz) + "), got " +
                         core::FormatNumber(rate));
    }
  }
  return core::Status::Ok();
}

// CheckRig: the options' ranges are the check engine's (devices/hw/rig_check.h).
core::Status CheckRigCheckRequest(const v1::CheckRigRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("spec", request.spec()));
  if (request.has_noise_frames()) {
    SLTUNE_RETURN_IF_ERROR(CheckRange("noise_frames", request.noise_frames(), devices::hw::kMinCheckNoiseFrames,
                                      devices::hw::kMaxCheckNoiseFrames));
  }
  if (request.has_stride()) {
    SLTUNE_RETURN_IF_ERROR(
        CheckRange("stride", request.stride(), devices::hw::kMinCheckStride, devices::hw::kMaxCheckStride));
  }
  return core::Status::Ok();
}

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

// ---- WorkerPool ----------------------------------------------------------------

WorkerPool::WorkerPool(int threads, std::string name) : WorkerPool(threads, std::move(name), 0) {}

WorkerPool::WorkerPool(int threads, std::string name, std::size_t max_queued) : max_queued_(max_queued) {
  threads_.reserve(static_cast<std::size_t>(threads));
  for (int i = 0; i < threads; ++i) {
    threads_.emplace_back([this] { Loop(); });
    // Named so that top -H and gdb show which pool is busy (15 characters at most).
    const std::string thread_name = (name + "-" + std::to_string(i)).substr(0, 15);
    pthread_setname_np(threads_.back().native_handle(), thread_name.c_str());
  }
}

WorkerPool::~WorkerPool() { Stop(); }

void WorkerPool::Post(std::function<void()> task) { (void)Enqueue(std::move(task), /*bounded=*/false); }

bool WorkerPool::TryPost(std::function<void()> task) { return Enqueue(std::move(task), /*bounded=*/true); }

bool WorkerPool::Enqueue(std::function<void()> task, bool bounded) {
  {
    std::lock_guard lock(mutex_);
    if (!stopping_) {
      if (bounded && max_queued_ > 0 && tasks_.size() >= max_queued_) return false;
      tasks_.push_back(std::move(task));
      wake_.notify_one();
      return true;
    }
  }
  task();
  return true;
}

void WorkerPool::Stop() {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  wake_.notify_all();
  for (auto& thread : threads_) thread.join();
}

void WorkerPool::Loop() {
  core::FlushDenormals();  // decode and evaluation requests compute here
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !tasks_.empty(); });
      if (tasks_.empty()) return;  // stopping, and nothing left to run
      task = std::move(tasks_.front());
      tasks_.pop_front();
    }
    task();
  }
}

// ---- WatchSession --------------------------------------------------------------

// One stream. Exactly one party at a time may touch the writer: whoever set
// `busy_` (the initial Watch call, a pump, or the write in flight). The queue's
// notify (on the fan-out's thread, or on whichever thread popped) never
// writes: when the stream is busy it only leaves a note (`notified_`) for the
// current owner; when idle it claims the stream and hands it to the stream
// thread. Finish is called once, by the owner, or by OnCancel when nobody owns
// the stream.
class TunerService::WatchReactor final : public grpc::ServerWriteReactor<grpc::ByteBuffer> {
 public:
  WatchReactor(TunerService& service, const v1::WatchSessionRequest& request)
      : service_(service), request_(request), wake_(std::make_shared<Wake>()) {
    wake_->reactor = this;
    if (request_.max_queue() == 0) request_.set_max_queue(kDefaultWatchQueue);
    ++service_.open_watch_streams_;
  }

  // On the io pool: Watch() copies the history asked for, which can be long.
  void Begin() {
    if (IsCancelled()) return FinishAsOwner(grpc::Status::CANCELLED);
    auto queue = [&]() -> core::StatusOr<std::shared_ptr<WatcherQueue>> {
      try {
        return service_.manager_.Watch(request_);
      } catch (const std::exception& error) {
        return core::Internal(std::string("WatchSession: internal error: ") + error.what());
      }
    }();
    if (!queue.ok()) return FinishAsOwner(Logged("WatchSession", queue.status()));
    {
      std::lock_guard lock(wake_->mutex);
      queue_ = *queue;
    }
    queue_->SetNotify([wake = wake_] { OnQueueNotify(*wake); });
    // Headers now, before any event: a client that waits for them knows the
    // watch is registered and no later event will be missed.
    StartSendInitialMetadata();
    Pump();
  }

  void OnWriteDone(bool ok) override {
    // Not ok: the stream broke (client gone); OnCancel follows or has run.
    if (!ok) return FinishAsOwner(grpc::Status::CANCELLED);
    Pump();
  }

  void OnCancel() override {
    std::shared_ptr<WatcherQueue> queue;
    bool finish_now = false;
    {
      std::lock_guard lock(wake_->mutex);
      cancelled_ = true;
      queue = queue_;
      if (!busy_ && !finished_) {
        busy_ = true;
        finish_now = true;
      }
    }
    // The session stops feeding this queue now, not when the last write drains.
    if (queue) queue->Cancel();
    if (finish_now) FinishAsOwner(grpc::Status::CANCELLED);
  }

  void OnDone() override {
    std::shared_ptr<WatcherQueue> queue;
    {
      std::lock_guard lock(wake_->mutex);
      wake_->reactor = nullptr;  // a late notify finds nobody
      queue = queue_;
    }
    if (queue) queue->Cancel();
    --service_.open_watch_streams_;
    delete this;
  }

 private:
  // Shared with the queue's notify, which may run after the reactor is gone.
  struct Wake {
    std::mutex mutex;
    WatchReactor* reactor = nullptr;
  };

  // On the fan-out's thread (or a popping one): must not block and never writes.
  static void OnQueueNotify(Wake& wake) {
    WatchReactor* reactor = nullptr;
    {
      std::lock_guard lock(wake.mutex);
      if (wake.reactor == nullptr || wake.reactor->finished_) return;
      if (wake.reactor->busy_) {
        wake.reactor->notified_ = true;  // the owner pops again before letting go
        return;
      }
      wake.reactor->busy_ = true;
      reactor = wake.reactor;
    }
    // Alive until it finishes, and only its owner (now this pump) can finish it.
    reactor->service_.SchedulePump(reactor);
  }

  bool IsCancelled() {
    std::lock_guard lock(wake_->mutex);
    return cancelled_;
  }

 public:
  // Called by the owner of the stream: writes the next event, finishes, or
  // lets go of the stream when the queue is empty.
  void Pump() {
    for (;;) {
      {
        std::lock_guard lock(wake_->mutex);
        notified_ = false;
        if (cancelled_) break;
      }
      if (PopNext()) {
        StartWrite(&write_);  // OnWriteDone continues, on a gRPC thread
        return;
      }
      if (queue_->Done()) {
        // The session ended (or the daemon is stopping, which a client
        // should tell apart: it may reconnect to the restarted daemon).
        return FinishAsOwner(service_.shutting_down_.load() ? kShuttingDown : grpc::Status::OK);
      }
      std::lock_guard lock(wake_->mutex);
      if (!notified_) {
        busy_ = false;
        return;
      }
    }
    FinishAsOwner(grpc::Status::CANCELLED);
  }

 private:
  // The next event into write_: the fan-out's bytes when they are this
  // watcher's event exactly (the usual case), else serialized here (history,
  // coalesced iterations). False when none is queued.
  bool PopNext() {
    WatcherEvent popped;
    if (!queue_->TryPop(&popped)) return false;
    if (popped.wire_is_exact()) {
      // Copied into a slice of our own: events are small, and the slice then
      // needs no tie to the shared event's lifetime.
      grpc::Slice bytes(popped.shared->wire);
      write_ = grpc::ByteBuffer(&bytes, 1);
      return true;
    }
    popped.CopyTo(&event_);
    bool own_buffer = false;
    write_.Clear();  // Serialize wants an empty buffer
    return grpc::SerializationTraits<v1::SessionEvent>::Serialize(event_, &write_, &own_buffer).ok();
  }

  void FinishAsOwner(const grpc::Status& status) {
    {
      std::lock_guard lock(wake_->mutex);
      if (finished_) return;
      finished_ = true;
    }
    Finish(status);
  }

  TunerService& service_;
  v1::WatchSessionRequest request_;
  std::shared_ptr<Wake> wake_;
  std::shared_ptr<WatcherQueue> queue_;          // set once by Begin, under wake_->mutex
  v1::SessionEvent event_;                       // scratch for events serialized here
  grpc::ByteBuffer write_;                       // the write in flight
  // Under wake_->mutex.
  bool busy_ = true;  // Begin owns the stream first
  bool notified_ = false;
  bool cancelled_ = false;
  bool finished_ = false;
};

// ---- TunerService --------------------------------------------------------------

TunerService::TunerService(SessionManager& manager, TunerServiceOptions options)
    : manager_(manager),
      options_(options),
      io_pool_(options.io_threads, "rpc-io"),
      rig_pool_(options.rig_threads, "rpc-rig", static_cast<std::size_t>(std::max(1, options.max_queued_rig_calls))),
      compute_pool_(options.compute_threads, "rpc-compute"),
      stream_pool_(1, "rpc-stream"),
      calibration_pool_(1, "rpc-calibrate", 1) {}

TunerService::~TunerService() { StopWorkers(); }

void TunerService::BeginShutdown() { shutting_down_ = true; }

void TunerService::SchedulePump(WatchReactor* reactor) {
  bool post = false;
  {
    std::lock_guard lock(pumps_mutex_);
    pumps_.push_back(reactor);
    post = !pumps_posted_;
    pumps_posted_ = true;
  }
  // One task for every stream woken until it runs: one event wakes all the
  // watchers of a session at once.
  if (post) stream_pool_.Post([this] { RunPumps(); });
}

void TunerService::RunPumps() {
  for (;;) {
    std::vector<WatchReactor*> batch;
    {
      std::lock_guard lock(pumps_mutex_);
      batch.swap(pumps_);
      if (batch.empty()) {
        pumps_posted_ = false;
        return;
      }
    }
    for (WatchReactor* reactor : batch) reactor->Pump();
  }
}

void TunerService::StopWorkers() {
  io_pool_.Stop();
  rig_pool_.Stop();
  compute_pool_.Stop();
  stream_pool_.Stop();
  calibration_pool_.Stop();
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
  // The io pool: describing a rig may read its scene file.
  return Serve(context, "ListRigs", *request, Where::kIo, nullptr, [this, response] {
    for (auto& rig : manager_.ListRigs()) *response->add_rigs() = std::move(rig);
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
      context, "CheckRig", *request, Where::kCompute, [request] { return CheckRigCheckRequest(*request); },
      [this, request, response] { return Reply(manager_.CheckRig(*request), response); });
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
  auto* reactor = new WatchReactor(*this, *request);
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
      context, "Evaluate", *request, Where::kCompute, [request] { return CheckEvaluateRequest(*request); },
      [this, request, response] { return Reply(manager_.Evaluate(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::Decode(grpc::CallbackServerContext* context, const v1::DecodeRequest* request,
                                               v1::DecodeResponse* response) {
  return Serve(
      context, "Decode", *request, Where::kCompute, [request] { return CheckDecodeRequest(*request); },
      [this, request, response] { return Reply(manager_.Decode(*request), response); });
}

grpc::ServerUnaryReactor* TunerService::EstimateCost(grpc::CallbackServerContext* context,
                                                     const v1::EstimateCostRequest* request,
                                                     v1::EstimateCostResponse* response) {
  // Looking the rig up may open it (a device, a remote agent: the rig pool).
  return Serve(
      context, "EstimateCost", *request, ForRig(request->rig()),
      [request] {
        SLTUNE_RETURN_IF_ERROR(Required("rig", request->rig()));
        return CheckPenaltyTableSize(request->spec());
      },
      [this, request, response] {
        // As CreateSession: the rig-independent errors first, one resolution.
        auto spec = ResolveSpec(request->spec());
        if (!spec.ok()) return spec.status();
        auto rig = manager_.GetRig(request->rig());
        if (!rig.ok()) return RigArgumentError(rig.status());
        auto fitted = FitSpecToRig(*spec, BudgetOf(request->spec()), *rig);
        if (!fitted.ok()) return fitted.status();
        *response = EstimateCostResponseFor(*fitted, *rig);
        return core::Status::Ok();
      });
}

grpc::ServerWriteReactor<v1::CalibrationEvent>* TunerService::Calibrate(grpc::CallbackServerContext* /*context*/,
                                                                        const v1::CalibrateRequest* request) {
  auto* reactor = new CalibrateReactor(manager_, *request, [this] { return shutting_down_.load(); });
  if (shutting_down_.load()) {
    reactor->Finish(kShuttingDown);
    return reactor;
  }
  if (core::Status invalid = Guarded("Calibrate", [request] {
        SLTUNE_RETURN_IF_ERROR(CheckRequestStrings(*request));
        return CheckCalibrateRequest(*request);
      });
      !invalid.ok()) {
    reactor->Finish(Logged("Calibrate", invalid));
    return reactor;
  }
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
      [this, request, response] { return Reply(manager_.Scan(*request), response); });
}

}  // namespace sltune::server
