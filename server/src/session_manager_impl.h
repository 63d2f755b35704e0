// The session manager's internals (session_manager.h is its contract): the
// Session record and the SessionManagerImpl class, whose methods live in
//   session_manager.cc     loading, rigs, lifecycle, watching
//   session_state_writes.cc  events and state, and failed writes of them
//   session_worker.cc      the worker thread of one run, in named phases
//   session_results.cc     patterns, decoders and checkpoints of a session
// Its rigs are lent by a RigLender (rig_lender.h), which the one-off rig
// operations (rig_operations_impl.h) borrow from too.
// Locking, history and checkpoint rules: session_manager.cc's file comment.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "event_queue.h"
#include "result_source.h"
#include "rig_access.h"
#include "rig_lender.h"
#include "rig_operations_impl.h"
#include "rig_pool.h"
#include "shown.h"
#include "sltune/core/decode.h"
#include "sltune/core/decoder.h"
#include "sltune/core/eta.h"
#include "sltune/core/imaging.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/cancellation.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"
#include "sltune/server/session_manager.h"
#include "spec_convert.h"
#include "state_store.h"
#include "thread_annotations.h"

// A named namespace, not an anonymous one: four files share these.
namespace sltune::server::manager_internal {

namespace fs = std::filesystem;

inline constexpr const char* kShutdownReason = "daemon shutdown";
// PauseSession waits this long for the iteration in flight, below the
// clients' 30 s unary deadline (kUnaryTimeoutS, UNARY_TIMEOUT_S).
inline constexpr std::chrono::seconds kPauseReplyWait{20};

// Watch streams close at these.
inline bool IsEnded(v1::SessionState state) {
  return state == v1::SESSION_STATE_FINISHED || state == v1::SESSION_STATE_STOPPED ||
         state == v1::SESSION_STATE_FAILED;
}

inline std::int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// core's view of a rig for reading a checkpoint without one: the geometry
// Restore checks, and no captures.
class OfflineSystem final : public core::ImagingSystem {
 public:
  OfflineSystem(int columns, int width, int height)
      : columns_(columns), width_(width), height_(height) {}
  int num_columns() const override { return columns_; }
  int width() const override { return width_; }
  int height() const override { return height_; }
  core::Status Capture(const core::PatternSet&, std::vector<float>*) override {
    return core::FailedPrecondition("an offline checkpoint reader cannot capture");
  }

 private:
  int columns_, width_, height_;
};

struct OfflineJob {
  std::unique_ptr<OfflineSystem> system;
  std::unique_ptr<core::TuningJob> job;
};

// One history record: the event and the iteration it belongs to (iteration
// and metrics events: theirs; others: the iterations done when it happened),
// which WatchSessionRequest.from_iteration selects on.
struct HistoryEntry {
  int iteration = 0;
  v1::SessionEvent event;
};

struct Session {
  SessionMeta meta;
  core::SessionSpec spec;
  std::unique_ptr<SessionStore> store;

  // Guarded by the manager's mutex() (the analysis cannot say so here: a
  // Session does not know its manager; the *Locked functions REQUIRE it).
  v1::Session info;
  std::thread worker;
  bool worker_active = false;  // from launch until the worker's last locked section
  bool stop_requested = false;
  bool shutdown_requested = false;
  bool pause_requested = false;
  core::TuningJob* job = nullptr;                   // the worker's job while it runs
  CaptureAccounting* capture_accounting = nullptr;  // the worker's, while it holds the rig
  std::optional<core::PatternSet>
      patterns;  // the newest patterns and decoder of this process's jobs
  std::optional<core::Decoder> decoder;
  int snapshot_iteration = 0;
  // The last iteration's end, or the start of the run (MakeJob) or of a resume.
  std::chrono::steady_clock::time_point last_tick;
  std::optional<core::EtaEstimator> eta;  // this run's (MakeJob), for both eta_s fields
  // Failed writes of status.json and progress.jsonl (session_state_writes.cc).
  int status_failures_in_a_row = 0;
  int progress_failures_in_a_row = 0;
  int state_file_failures_since_checkpoint = 0;  // of those, counted in info.checkpoint_failures
  bool noting_state_write = false;               // a failure's warning is being emitted
  std::string
      pending_pause_reason;  // max_checkpoint_failures reached: the worker pauses at a safe point

  // Taken after the manager's mutex() when both are held (never before).
  Mutex events_mutex;
  std::deque<HistoryEntry> history SLTUNE_GUARDED_BY(events_mutex);
  std::int64_t next_sequence SLTUNE_GUARDED_BY(events_mutex) = 1;
  int max_recorded_iteration SLTUNE_GUARDED_BY(events_mutex) = -1;
  std::shared_ptr<EventFanout> fanout SLTUNE_GUARDED_BY(events_mutex);  // made by the first Watch
};

// A failure of the session's store in the daemon's log: the message names
// the file (state_store.h), the line adds the session's folder.
void LogStoreError(const Session& s, const core::Status& status);
// Appends to a session's history with the superseding rule of session_manager.cc's file comment.
void Record(Session& s, HistoryEntry entry, int max_history) SLTUNE_REQUIRES(s.events_mutex);
// Why a file of a session's store was not written, in a message: "the disk
// is full" (ENOSPC, EDQUOT: RESOURCE_EXHAUSTED from state_store.cc) or "it
// cannot be written".
std::string WhyNotWritten(const core::Status& failure);

class SessionManagerImpl final : public SessionManager {
 public:
  SessionManagerImpl(const DaemonOptions& options, RigFactory factory, SpecDescriber describe)
      : options_(options),
        describe_(describe ? std::move(describe) : SpecDescriber([](const std::string& spec) {
          return DescribeSpec(spec, nullptr);
        })),
        lender_(options_, std::move(factory),
                [this]() SLTUNE_REQUIRES(mutex()) { ScheduleLocked(); }),
        rig_operations_(
            lender_, [this](const v1::GetResultRequest& request) { return LoadResult(request); }) {}
  ~SessionManagerImpl() override { Shutdown(); }

  core::Status Load() SLTUNE_EXCLUDES(mutex());

  void Shutdown() override SLTUNE_EXCLUDES(mutex());
  std::vector<v1::RigInfo> ListRigs() override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::RigInfo> GetRig(const std::string& spec) override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::Session> Create(const v1::CreateSessionRequest& request) override
      SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::EstimateCostResponse> EstimateCost(const v1::EstimateCostRequest& request)
      override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::Session> Start(const std::string& id) override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::Session> Pause(const std::string& id) override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::Session> Resume(const std::string& id) override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::Session> Stop(const std::string& id) override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::Session> Get(const std::string& id) override SLTUNE_EXCLUDES(mutex());
  std::vector<v1::Session> List(const v1::ListSessionsRequest& request) override
      SLTUNE_EXCLUDES(mutex());
  core::Status Delete(const std::string& id) override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<std::shared_ptr<WatcherQueue>> Watch(
      const v1::WatchSessionRequest& request) override SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::PatternSet> GetPatterns(const v1::GetResultRequest& request) override
      SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::DecoderWeights> GetDecoder(const v1::GetResultRequest& request) override
      SLTUNE_EXCLUDES(mutex());
  core::StatusOr<v1::ListCheckpointsResponse> ListCheckpoints(const std::string& id) override
      SLTUNE_EXCLUDES(mutex());
  RigOperations& rig_operations() override { return rig_operations_; }

 private:
  // Locking (session_manager.cc's file comment). The one mutex is the rig
  // lender's (rig_lender.h): it guards the pool the sessions queue in, so a
  // grant and a state change stay one step. Order: mutex(), then a session's
  // events_mutex; never the other way. The *Locked methods need mutex() held
  // (SLTUNE_REQUIRES, checked by clang's -Wthread-safety).
  Mutex& mutex() const SLTUNE_RETURN_CAPABILITY(lender_.mutex()) { return lender_.mutex(); }
  Session* FindLocked(const std::string& id) SLTUNE_REQUIRES(mutex());
  core::StatusOr<Session*> RequireLocked(const std::string& id) SLTUNE_REQUIRES(mutex());
  v1::Session SnapshotLocked(const Session& s) const SLTUNE_REQUIRES(mutex());
  // With mutex() held; they take s.events_mutex.
  void Emit(Session& s, v1::SessionEvent event) SLTUNE_REQUIRES(mutex())
      SLTUNE_EXCLUDES(s.events_mutex);
  void EmitState(Session& s, v1::SessionState state, const std::string& reason)
      SLTUNE_REQUIRES(mutex()) SLTUNE_EXCLUDES(s.events_mutex);
  void EmitWarning(Session& s, const std::string& warning) SLTUNE_REQUIRES(mutex())
      SLTUNE_EXCLUDES(s.events_mutex);
  // Writes status.json first; when it cannot, the state's reason says so.
  void SetStateLocked(Session& s, v1::SessionState state, const std::string& reason)
      SLTUNE_REQUIRES(mutex());
  core::Status WriteStatusLocked(Session& s, bool may_use_reserve = false) SLTUNE_REQUIRES(mutex());
  enum class StateFile { kStatus, kProgress };
  void NoteStateFileWriteLocked(Session& s, StateFile file, const core::Status& written)
      SLTUNE_REQUIRES(mutex());
  // The pause NoteStateFileWriteLocked or NoteCheckpointFailureLocked asked for, between
  // iterations.
  void PauseForStateWritesLocked(Session& s, core::TuningJob& job) SLTUNE_REQUIRES(mutex());
  // QUEUED, for a start or for resuming a pause the worker no longer holds.
  void EnqueueLocked(Session& s, const std::string& reason) SLTUNE_REQUIRES(mutex());
  core::Status StartLocked(Session& s, bool check_rig_busy) SLTUNE_REQUIRES(mutex());
  void ScheduleLocked() SLTUNE_REQUIRES(mutex());
  void JoinWorkerLocked(Session& s) SLTUNE_REQUIRES(mutex());

  // The worker thread of one run of a session (session_worker.cc), in phases.
  struct WorkerRun;
  void RunWorker(Session* s) SLTUNE_EXCLUDES(mutex());
  bool TakeRig(WorkerRun& run) SLTUNE_EXCLUDES(mutex());
  bool MakeJob(WorkerRun& run) SLTUNE_EXCLUDES(mutex());
  std::string RestoreNewestCheckpoint(WorkerRun& run) SLTUNE_EXCLUDES(mutex());
  void RunJob(WorkerRun& run) SLTUNE_EXCLUDES(mutex());
  void EndRun(WorkerRun& run) SLTUNE_EXCLUDES(mutex());
  void OnIteration(Session& s, core::TuningJob& job, const core::IterationReport& report)
      SLTUNE_EXCLUDES(mutex());
  // The job stopped at a pause point (TuningJob::SetPausedCallback): PAUSED now.
  void OnPausePoint(Session& s) SLTUNE_EXCLUDES(mutex());
  core::Status WriteCheckpoint(Session& s, core::TuningJob& job) SLTUNE_EXCLUDES(mutex());
  void NoteCheckpointFailureLocked(Session& s, int iteration, const core::Status& failure)
      SLTUNE_REQUIRES(mutex());
  // An unopened rig's RigInfo, without mutex() (it may read a scene file).
  core::StatusOr<v1::RigInfo> DescribeUnopened(const std::string& spec) const
      SLTUNE_EXCLUDES(mutex()) {
    auto checked = lender_.CheckAllowed(spec);
    if (!checked.ok()) return checked.status();
    return *checked ? DescribeSpec(spec, nullptr, checked->get()) : describe_(spec);
  }
  // Results.
  static core::StatusOr<OfflineJob> RestoreOffline(const SessionMeta& meta,
                                                   const core::SessionSpec& spec,
                                                   const std::string& bytes);
  core::StatusOr<SessionResult> LoadResult(const v1::GetResultRequest& request)
      SLTUNE_EXCLUDES(mutex());

  // CreateSessionRequest.warm_start: the checkpoint at iteration 0 of a job
  // started from those patterns (and decoder), and where they came from.
  struct WarmStartCheckpoint {
    std::string bytes;
    // "session s-...", "session s-... checkpoint c-...", "a pattern set", "code mps16"
    std::string source;
  };
  core::StatusOr<WarmStartCheckpoint> MakeWarmStart(const v1::WarmStart& warm,
                                                    const core::SessionSpec& spec,
                                                    const v1::RigInfo& rig)
      SLTUNE_EXCLUDES(mutex());
  // What Create and EstimateCost share, in this order: the spec resolved, the
  // rig looked up, the spec fitted to it (budget, cost), the warm start made.
  struct PreparedSession {
    v1::RigInfo rig;
    SpecForRig for_rig;
    std::optional<WarmStartCheckpoint> warm;
  };
  core::StatusOr<PreparedSession> Prepare(const std::string& rig, const v1::TuningSpec& spec,
                                          const v1::WarmStart* warm) SLTUNE_EXCLUDES(mutex());

  const DaemonOptions options_;
  const SpecDescriber describe_;  // unopened specs, without mutex() (it may read a scene file)
  CondVar worker_ended_;          // with mutex(): a worker's last locked section is done
  CondVar pause_point_;           // with mutex(): a worker reached a pause point (OnPausePoint)
  // The rig pool (under mutex()), opens and their cancellation at Shutdown;
  // its mutex is mutex().
  RigLender lender_;
  RigOperationsImpl rig_operations_;
  FanoutDispatcher fanout_dispatcher_;  // before sessions_: their fan-outs may use it until they go
  std::map<std::string, std::unique_ptr<Session>> sessions_ SLTUNE_GUARDED_BY(mutex());
  bool shutting_down_ SLTUNE_GUARDED_BY(mutex()) = false;
  bool shut_down_ SLTUNE_GUARDED_BY(mutex()) = false;
};

}  // namespace sltune::server::manager_internal
