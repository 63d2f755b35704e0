// The daemon's engine: sessions as jobs, their state directory, the rig pool
// and the per-watcher event queues. No gRPC here: the Tuner service
// (tuner_service.h) translates between RPCs and these calls, and core::Status
// into grpc::Status. The messages are the API's own (sltune/v1/tuner.pb.h), so
// nothing is described twice.
//
// Threads. Every running session has a worker thread that drives its
// core::TuningJob; all public methods are thread-safe and return promptly
// (Stop waits at most one iteration). The rig operations (rig_operations.h)
// compute on the caller's thread, so the service calls them off the gRPC
// callback threads.
//
// Rigs. A virtual rig ("sim:...") is created per session, so virtual sessions
// run concurrently, up to DaemonOptions::max_running_virtual. A physical rig
// (and any spec listed in DaemonOptions::exclusive_rigs, which tests use to
// stand a virtual rig in for one) is a single object held by one session at a
// time; the others wait in its FIFO queue. A one-off rig operation holds such
// a rig without queueing (FAILED_PRECONDITION naming the holder when busy).
//
// State directory (docs/state-directory.md):
//   STATE/sessions/ID/session.json       name, rig, spec, checkpoint interval, creation time (written once)
//   STATE/sessions/ID/status.json        state, iteration, error, ... (replaced atomically)
//   STATE/sessions/ID/progress.jsonl     one SessionEvent per line, append-only
//   STATE/sessions/ID/checkpoints/c-IIIIIIII.ckpt        core::TuningJob::Checkpoint() bytes
//   STATE/sessions/ID/checkpoints/c-IIIIIIII.ckpt.sha256 its checksum
// Every replaced file is written to a temporary, fsynced, renamed, and the
// directory fsynced. A checkpoint whose checksum does not match is refused
// (the log names its path) and never loaded.
//
// Ownership: the manager owns sessions, jobs and rigs (unique_ptr); a watcher's
// queue is shared by the session (producer) and the stream (consumer), the one
// place shared_ptr is used.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sltune/core/limits.h"
#include "sltune/core/status.h"
#include "sltune/core/tuning.h"
#include "sltune/server/rig_operations.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server {

// The daemon's own limits (its configuration file checks the same ones).
inline constexpr core::IntRange kMaxRunningVirtualRange{1, 64};
inline constexpr core::IntRange kMaxHistoryEventsRange{1000, 100000000};
inline constexpr core::IntRange kMaxCheckpointFailuresRange{1, 1000};
inline constexpr core::RealRange kRigOpenTimeoutRange = core::OpenClosed(0, 3600);  // seconds

struct DaemonOptions {
  std::filesystem::path state_dir;       // created when missing (mode 0750)
  int max_running_virtual = 2;           // virtual-rig sessions running at once, kMaxRunningVirtualRange
  bool resume_interrupted = true;        // after a restart, requeue INTERRUPTED sessions
  int default_checkpoint_interval = 50;  // iterations, core::kIntervalRange
  int max_history_events = 1000000;      // progress events kept in memory per session, kMaxHistoryEventsRange
  // Checkpoints in a row that may fail (a full or read-only disk) before the
  // session pauses: no rig time is spent on work that cannot be kept.
  int max_checkpoint_failures = 3;       // kMaxCheckpointFailuresRange
  std::vector<std::string> rigs;         // physical rig specs to list (opened on first use)
  std::vector<std::string> exclusive_rigs;  // extra specs treated as physical (one session at a time)
  // Folders whose scene files (sim:PATH) and replay folders (replay:PATH) a
  // client may name, by absolute path (server/src/rig_access.h). Empty: none.
  std::vector<std::filesystem::path> scene_dirs;
  // Longest a rig open may wait (for a remote agent, a device), whoever asked
  // for it: a remote spec's own connect_timeout is cut to this. Rig opens
  // still waiting at Shutdown() end at once. Seconds, kRigOpenTimeoutRange.
  double rig_open_timeout_s = 10;

  core::Status Check() const;
};

// One watcher's bounded event queue (server/src/event_queue.h, internal):
// the session pushes, never blocking; the stream pops.
class WatcherQueue;

class SessionManager {
 public:
  // Opens (or creates) the state directory, loads every session in it, marks
  // those that were running INTERRUPTED and, with resume_interrupted,
  // restarts them from their last checkpoint. A session folder that cannot be
  // read is skipped with a logged error naming its path (never fatal).
  static core::StatusOr<std::unique_ptr<SessionManager>> Open(const DaemonOptions& options);
  // Shutdown().
  virtual ~SessionManager() = default;

  // Running, paused and queued sessions write a checkpoint and stop, in state
  // INTERRUPTED with reason "daemon shutdown", so that the next Open resumes
  // them like sessions of a daemon that died (a SIGTERM from systemd during a
  // restart must not lose work). Watch streams end. First of all, every wait
  // for a rig ends (opens, remote leases and captures: devices::Cancellation),
  // so that none holds the shutdown up; a session whose iteration was cut
  // short that way is INTERRUPTED without a new checkpoint (it resumes from
  // its last one). Idempotent.
  virtual void Shutdown() = 0;

  virtual std::vector<v1::RigInfo> ListRigs() = 0;
  virtual core::StatusOr<v1::RigInfo> GetRig(const std::string& spec) = 0;

  virtual core::StatusOr<v1::Session> Create(const v1::CreateSessionRequest& request) = 0;
  // What Create with the same rig, spec and warm start would cost, checked as
  // Create checks them (the same resolution), without creating anything.
  virtual core::StatusOr<v1::EstimateCostResponse> EstimateCost(const v1::EstimateCostRequest& request) = 0;
  virtual core::StatusOr<v1::Session> Start(const std::string& id) = 0;
  virtual core::StatusOr<v1::Session> Pause(const std::string& id) = 0;
  virtual core::StatusOr<v1::Session> Resume(const std::string& id) = 0;
  virtual core::StatusOr<v1::Session> Stop(const std::string& id) = 0;
  virtual core::StatusOr<v1::Session> Get(const std::string& id) = 0;
  virtual std::vector<v1::Session> List(const v1::ListSessionsRequest& request) = 0;
  virtual core::Status Delete(const std::string& id) = 0;

  // History from `from_iteration` (-1: none), then live events.
  virtual core::StatusOr<std::shared_ptr<WatcherQueue>> Watch(const v1::WatchSessionRequest& request) = 0;

  virtual core::StatusOr<v1::PatternSet> GetPatterns(const v1::GetResultRequest& request) = 0;
  virtual core::StatusOr<v1::DecoderWeights> GetDecoder(const v1::GetResultRequest& request) = 0;
  virtual core::StatusOr<v1::ListCheckpointsResponse> ListCheckpoints(const std::string& id) = 0;

  // The one-off rig operations (Evaluate, Decode, CheckRig, Calibrate, Scan),
  // on the rigs this manager lends and its sessions' results; they live as
  // long as the manager.
  virtual RigOperations& rig_operations() = 0;

 protected:
  SessionManager() = default;
};

}  // namespace sltune::server
