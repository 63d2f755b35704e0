// The session manager: sessions as jobs on worker threads, their state
// directory, the rig pool's queue and the watchers' queues (session_manager.h).
//
// Locking. One mutex (mutex(), which is the rig lender's: rig_lender.h)
// guards every session's state, the rig pool and the session map; each
// session's event history and fan-out have their own mutex (events_mutex).
// The order, outermost first (a lock is only taken while holding ones above
// it, never below):
//   1. mutex()
//   2. a session's events_mutex
//   3. its SessionStore's mutex (AppendEvent, WriteStatus: state_store.h);
//      its EventFanout's deliver_mutex_, then that fan-out's pending_mutex_,
//      a WatcherQueue's mutex_ and the FanoutDispatcher's mutex_ (event_queue.h)
// A watcher's notify runs with none of them held. Clang checks the
// annotations (thread_annotations.h: GUARDED_BY on the guarded members,
// REQUIRES on the *Locked methods, EXCLUDES on what takes a lock itself) with
// -Wthread-safety as an error; the order itself only this comment states
// (clang checks ACQUIRED_AFTER only under -Wthread-safety-beta, and not
// between objects). Worker
// threads take mutex() only briefly, once per iteration; checkpoints are
// serialised and written outside it. Opening a rig, describing one from its
// scene file (ListRigs, GetRig), restoring a job and evaluating happen
// outside mutex() too.
//
// History after a resume. A session that resumes from checkpoint c repeats
// iterations c, c+1, ... that it may have run before (a crash loses at most
// checkpoint_interval of them). A state event RUNNING with the reason
// "resumed from checkpoint c-IIIIIIII at iteration c" (a warm start at 0:
// "started from its warm start (...)") marks the point; when
// the repeated iteration i is recorded, the in-memory history drops the
// superseded iteration and metrics events of iterations >= i and checkpoint
// events of checkpoints > i, so a watcher replaying history sees every
// iteration once, with the numbers that led to the current patterns.
// progress.jsonl stays append-only (it keeps the superseded lines too); loading
// it applies the same rule, so the replayed history is the same after a
// restart.
//
// Checkpoint retention: the newest kKeptCheckpoints (3) are kept, so that a
// corrupted newest one still leaves two to fall back to; older ones are
// deleted after each new checkpoint.
#include "sltune/server/session_manager.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <random>
#include <system_error>

#include "session_manager_impl.h"
#include "session_manager_testing.h"
#include "session_name.h"
#include "shown.h"
#include "sltune/core/range_check.h"
#include "spec_convert.h"

namespace sltune::server::manager_internal {
namespace {

// Started and not yet ended: the rig or a slot is (or will be) held, except
// by a PAUSED session without a worker (kept across a restart until resumed).
bool IsActive(v1::SessionState state) {
  return state == v1::SESSION_STATE_QUEUED || state == v1::SESSION_STATE_RUNNING ||
         state == v1::SESSION_STATE_PAUSED;
}

std::string NewSessionId() {
  static std::mt19937_64 rng(std::random_device{}());
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[64];
  std::snprintf(text, sizeof text, "s-%04d%02d%02d-%02d%02d%02d-%04x", utc.tm_year + 1900,
                utc.tm_mon + 1, utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec,
                static_cast<unsigned>(rng() & 0xffff));
  return text;
}

}  // namespace

// ---------------------------------------------------------------------------
// Loading

core::Status SessionManagerImpl::Load() {
  const fs::path sessions_dir = options_.state_dir / "sessions";
  SLTUNE_RETURN_IF_ERROR(MakeDirectory(options_.state_dir));
  SLTUNE_RETURN_IF_ERROR(MakeDirectory(sessions_dir));
  std::error_code error;
  std::vector<fs::path> folders;
  for (auto it = fs::directory_iterator(sessions_dir, error);
       !error && it != fs::directory_iterator(); it.increment(error))
    if (std::error_code kind_error; it->is_directory(kind_error)) folders.push_back(it->path());
  if (error)
    return core::Internal("cannot list '" + sessions_dir.string() + "': " + error.message());
  std::sort(folders.begin(), folders.end());

  std::vector<Session*> to_resume;
  MutexLock lock(mutex());
  for (const fs::path& folder : folders) {
    SessionStore::Loaded loaded;
    auto store = SessionStore::Open(folder, &loaded);
    if (!store.ok()) {
      spdlog::error("skipping session folder '{}': {}", folder.string(), store.status().message());
      continue;
    }
    auto spec = ResolveStoredSpec(loaded.meta.spec, loaded.meta.rig, loaded.meta.projector_columns,
                                  loaded.meta.camera_width,
                                  loaded.meta.camera_height);  // presets, budget, cost
    if (!spec.ok()) {
      spdlog::error("skipping session folder '{}': its spec is refused: {}", folder.string(),
                    spec.status().message());
      continue;
    }
    auto s = std::make_unique<Session>();
    s->meta = loaded.meta;
    s->meta.id = folder.filename().string();  // the folder is the id
    s->spec = spec->spec;
    s->store = std::move(*store);
    if (loaded.status) s->info = *loaded.status;
    s->info.set_id(s->meta.id);
    s->info.set_name(s->meta.name);
    s->info.set_rig(s->meta.rig);
    *s->info.mutable_spec() = s->meta.spec;
    *s->info.mutable_resolved_spec() = ToProto(s->spec);
    *s->info.mutable_expected_cost() = spec->cost;
    s->info.set_total_iterations(s->spec.total_iterations());
    s->info.set_created_unix_ms(s->meta.created_unix_ms);
    s->info.set_checkpoint_interval(s->meta.checkpoint_interval);
    s->info.set_queue_position(0);
    if (s->info.state() == v1::SESSION_STATE_UNSPECIFIED)
      s->info.set_state(v1::SESSION_STATE_CREATED);
    const auto checkpoints = s->store->ListCheckpoints();
    s->info.set_last_checkpoint_iteration(checkpoints.empty() ? -1
                                                              : checkpoints.back().iteration());
    {
      MutexLock events_lock(s->events_mutex);
      int done = 0;
      for (v1::SessionEvent& event : loaded.events) {
        int iteration = done;
        if (event.has_iteration()) {
          iteration = event.iteration().iteration();
          done = iteration + 1;
        } else if (event.has_metrics()) {
          iteration = event.metrics().iteration();
        }
        s->next_sequence = std::max(s->next_sequence, event.sequence() + 1);
        event.set_live(false);
        Record(*s, HistoryEntry{iteration, std::move(event)}, options_.max_history_events);
      }
    }
    Session& session = *s;
    sessions_.emplace(s->meta.id, std::move(s));
    for (const std::string& warning : loaded.warnings) {
      spdlog::warn("session {}: {} (in {})", session.meta.id, warning, folder.string());
      EmitWarning(session, warning);
    }
    const v1::SessionState previous = session.info.state();
    // A pause is the user's (or a full disk's) and outlives the daemon: it
    // stays PAUSED, without a worker, until resumed.
    if (previous == v1::SESSION_STATE_QUEUED || previous == v1::SESSION_STATE_RUNNING) {
      SetStateLocked(
          session, v1::SESSION_STATE_INTERRUPTED,
          std::string("the daemon stopped while the session was ") + SessionStateName(previous));
    }
    spdlog::info("loaded session {} ({}, iteration {}, last checkpoint {})", session.meta.id,
                 SessionStateName(session.info.state()), session.info.iteration(),
                 session.info.last_checkpoint_iteration());
    if (session.info.state() == v1::SESSION_STATE_INTERRUPTED) to_resume.push_back(&session);
  }
  if (options_.resume_interrupted) {
    // Requeue in the order they last changed, so the FIFO resembles the old one.
    std::stable_sort(to_resume.begin(), to_resume.end(), [](const Session* a, const Session* b) {
      return a->info.updated_unix_ms() < b->info.updated_unix_ms();
    });
    for (Session* s : to_resume) {
      if (core::Status status = StartLocked(*s, /*check_rig_busy=*/false); !status.ok())
        spdlog::error("session {}: cannot resume: {}", s->meta.id, status.message());
    }
  }
  return core::Status::Ok();
}

// ---------------------------------------------------------------------------
// Lookups (events and state: session_state_writes.cc)

Session* SessionManagerImpl::FindLocked(const std::string& id) {
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second.get();
}

core::StatusOr<Session*> SessionManagerImpl::RequireLocked(const std::string& id) {
  if (id.empty()) return core::InvalidArgument("session_id is required");
  Session* s = FindLocked(id);
  if (!s) return core::NotFound("session " + Shown(id) + " not found");
  return s;
}

v1::Session SessionManagerImpl::SnapshotLocked(const Session& s) const {
  v1::Session out = s.info;
  out.set_queue_position(s.info.state() == v1::SESSION_STATE_QUEUED
                             ? std::max(0, lender_.pool().QueuePosition(s.meta.id))
                             : 0);
  return out;
}

// ---------------------------------------------------------------------------
// Rigs

std::vector<v1::RigInfo> SessionManagerImpl::ListRigs() {
  // Under the lock: the specs and the opened rigs' descriptions (no I/O).
  // Without it: the unopened ones, which may read a scene file. Under it
  // again: each rig's state, holder and queue as they are now.
  std::vector<std::string> specs;
  std::vector<std::optional<core::StatusOr<v1::RigInfo>>> described;
  {
    MutexLock lock(mutex());
    specs = lender_.pool().KnownSpecs();
    for (const auto& [id, s] : sessions_)
      if (IsActive(s->info.state()) &&
          std::find(specs.begin(), specs.end(), s->meta.rig) == specs.end())
        specs.push_back(s->meta.rig);
    described.resize(specs.size());
    for (std::size_t i = 0; i < specs.size(); ++i)
      if (const devices::Rig* opened = lender_.pool().OpenedRig(specs[i]))
        described[i] = DescribeSpec(specs[i], opened);
  }
  for (std::size_t i = 0; i < specs.size(); ++i)
    if (!described[i]) described[i] = DescribeUnopened(specs[i]);
  MutexLock lock(mutex());
  std::vector<v1::RigInfo> out;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const std::string& spec = specs[i];
    if (!described[i]->ok()) {
      // Listed anyway (it is configured), without its geometry.
      v1::RigInfo bare;
      bare.set_spec(spec);
      bare.set_kind(spec.substr(0, spec.find(':')));
      bare.set_is_virtual(RigPool::IsVirtualSpec(spec));
      out.push_back(lender_.WithStateLocked(bare));
      out.back().set_state(v1::RIG_STATE_UNSPECIFIED);
      continue;
    }
    out.push_back(lender_.WithStateLocked(**described[i]));
  }
  return out;
}

core::StatusOr<v1::RigInfo> SessionManagerImpl::GetRig(const std::string& spec) {
  if (spec.empty()) return core::InvalidArgument("spec is required (e.g. sim:board)");
  // A client's scene file is read here, through the checked descriptor.
  auto checked = lender_.CheckAllowed(spec);
  if (!checked.ok()) return checked.status();
  if (lender_.IsExclusive(spec) && !RigPool::IsVirtualSpec(spec)) {
    auto opened = lender_.OpenExclusive(spec);
    if (!opened.ok()) return opened.status();
  }
  {
    MutexLock lock(mutex());
    if (const devices::Rig* opened = lender_.pool().OpenedRig(spec)) {
      auto info = DescribeSpec(spec, opened);  // no I/O
      if (!info.ok()) return WithPrefix(info.status(), RigPrefix(spec));
      return lender_.WithStateLocked(*info);
    }
  }
  // Not under mutex(): describe_ may read a scene file.
  auto info = *checked ? DescribeSpec(spec, nullptr, checked->get()) : describe_(spec);
  if (!info.ok()) return WithPrefix(info.status(), RigPrefix(spec));
  MutexLock lock(mutex());
  return lender_.WithStateLocked(*info);
}

// ---------------------------------------------------------------------------
// Session lifecycle

core::StatusOr<SessionManagerImpl::PreparedSession> SessionManagerImpl::Prepare(
    const std::string& rig_spec, const v1::TuningSpec& spec, const v1::WarmStart* warm) {
  // The one resolution of the spec: rig-independent errors first.
  auto resolved = ResolveSpec(spec);
  if (!resolved.ok()) return resolved.status();
  auto rig = GetRig(rig_spec);
  if (!rig.ok()) return RigArgumentError(rig.status());
  if (rig->camera_width() < 1 || rig->camera_height() < 2)
    return core::InvalidArgument(RigPrefix(rig_spec) + "the camera must be at least 1 x 2 pixels");
  // The budget needs the rig's N; the cost is shown as expected_cost (spec_convert.h).
  auto for_rig = FitSpecToRig(*resolved, BudgetOf(spec), *rig);
  if (!for_rig.ok()) return for_rig.status();
  PreparedSession prepared{std::move(*rig), std::move(*for_rig), std::nullopt};
  if (warm) {
    auto made = MakeWarmStart(*warm, prepared.for_rig.spec, prepared.rig);
    if (!made.ok()) return made.status();
    prepared.warm = std::move(*made);
  }
  return prepared;
}

core::StatusOr<v1::EstimateCostResponse> SessionManagerImpl::EstimateCost(
    const v1::EstimateCostRequest& request) {
  if (request.rig().empty()) return core::InvalidArgument("rig is required (e.g. sim:board)");
  auto prepared =
      Prepare(request.rig(), request.spec(), request.has_warm_start() ? &request.warm_start() : nullptr);
  if (!prepared.ok()) return prepared.status();
  return EstimateCostResponseFor(prepared->for_rig, prepared->rig);
}

core::StatusOr<v1::Session> SessionManagerImpl::Create(const v1::CreateSessionRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckSessionName(request.name()));
  if (request.rig().empty()) return core::InvalidArgument("rig is required (e.g. sim:board)");
  int checkpoint_interval = options_.default_checkpoint_interval;
  if (request.has_checkpoint_interval()) {
    SLTUNE_RETURN_IF_ERROR(core::CheckInRange("checkpoint_interval", request.checkpoint_interval(),
                                              core::kIntervalRange));
    checkpoint_interval = request.checkpoint_interval();
  }
  auto prepared = Prepare(request.rig(), request.spec(),
                          request.has_warm_start() ? &request.warm_start() : nullptr);
  if (!prepared.ok()) return prepared.status();
  const v1::RigInfo* rig = &prepared->rig;
  const core::SessionSpec* spec = &prepared->for_rig.spec;
  const std::optional<WarmStartCheckpoint>& warm = prepared->warm;

  MutexLock lock(mutex());
  if (shutting_down_) return core::FailedPrecondition("the daemon is shutting down");
  if (request.start() && !request.wait_for_rig()) {
    if (std::string busy = lender_.BusyReasonLocked(request.rig()); !busy.empty())
      return core::FailedPrecondition(busy);
  }
  std::string id = NewSessionId();
  std::error_code exists_error;
  while (sessions_.count(id) || fs::exists(options_.state_dir / "sessions" / id, exists_error))
    id = NewSessionId();

  auto s = std::make_unique<Session>();
  s->meta.id = id;
  s->meta.name = request.name().empty() ? id : request.name();
  s->meta.rig = request.rig();
  s->meta.spec = request.spec();
  s->meta.checkpoint_interval = checkpoint_interval;
  s->meta.created_unix_ms = NowUnixMs();
  s->meta.wait_for_rig = request.wait_for_rig();
  s->meta.projector_columns = rig->projector_columns();
  s->meta.camera_width = rig->camera_width();
  s->meta.camera_height = rig->camera_height();
  if (warm) s->meta.warm_start = warm->source;
  s->spec = *spec;
  auto store = SessionStore::Create(options_.state_dir / "sessions" / id, s->meta);
  if (!store.ok()) {
    // The store removed what it had made; the client hears the cause without our paths.
    spdlog::error("CreateSession: session {}: {} (in {})", id, store.status().message(),
                  (options_.state_dir / "sessions" / id).string());
    return core::Status(
        store.status().code(),
        store.status().code() == core::StatusCode::kResourceExhausted
            ? "cannot create the session: the state directory's disk is full"
            : "cannot create the session: its folder in the state directory cannot be written (the "
              "daemon's log says why)");
  }
  s->store = std::move(*store);
  s->info.set_id(id);
  s->info.set_name(s->meta.name);
  s->info.set_rig(s->meta.rig);
  *s->info.mutable_spec() = s->meta.spec;
  *s->info.mutable_resolved_spec() = ToProto(s->spec);
  *s->info.mutable_expected_cost() = prepared->for_rig.cost;
  s->info.set_total_iterations(s->spec.total_iterations());
  s->info.set_created_unix_ms(s->meta.created_unix_ms);
  s->info.set_checkpoint_interval(checkpoint_interval);
  s->info.set_last_checkpoint_iteration(-1);
  // A spec that runs but cannot do what it asks is a warning, not a refusal.
  if (const std::string warning = s->spec.UntilConvergedWarning(); !warning.empty()) {
    spdlog::warn("session {}: {}", id, warning);
    s->info.set_warning(warning);
  }
  if (warm) {
    // Iteration 0 as a checkpoint: the worker restores it like any other, so
    // a restart before the first real checkpoint keeps the warm start.
    auto written = s->store->WriteCheckpoint(0, warm->bytes);
    if (!written.ok()) {
      LogStoreError(*s, written.status());
      (void)s->store->RemoveAll();  // best effort: the client hears the write error
      return core::Status(written.status().code(),
                          "cannot create the session: its warm start could not be written (the "
                          "daemon's log says why)");
    }
    s->info.set_last_checkpoint_iteration(0);
  }
  Session& session = *s;
  sessions_.emplace(id, std::move(s));
  SetStateLocked(session, v1::SESSION_STATE_CREATED,
                 "created on rig " + session.meta.rig +
                     (warm ? ", warm start from " + warm->source : std::string()));
  if (!session.info.warning().empty()) EmitWarning(session, session.info.warning());
  if (request.start()) {
    if (core::Status status = StartLocked(session, !request.wait_for_rig()); !status.ok())
      return status;
  }
  return SnapshotLocked(session);
}

core::Status SessionManagerImpl::StartLocked(Session& s, bool check_rig_busy) {
  if (shutting_down_) return core::FailedPrecondition("the daemon is shutting down");
  const v1::SessionState state = s.info.state();
  // A FAILED one too: a camera or an agent that was gone may be back, and
  // the session continues from its last checkpoint.
  if (state != v1::SESSION_STATE_CREATED && state != v1::SESSION_STATE_STOPPED &&
      state != v1::SESSION_STATE_INTERRUPTED && state != v1::SESSION_STATE_FAILED)
    return core::FailedPrecondition(
        "session " + s.meta.id + " is " + SessionStateName(state) +
        ": only CREATED, STOPPED, INTERRUPTED or FAILED sessions can be started");
  if (check_rig_busy) {
    if (std::string busy = lender_.BusyReasonLocked(s.meta.rig); !busy.empty())
      return core::FailedPrecondition(busy +
                                      " (the session asked not to wait: wait_for_rig = false)");
  }
  EnqueueLocked(s, state == v1::SESSION_STATE_CREATED
                       ? "started"
                       : "restarted from " + std::string(SessionStateName(state)));
  return core::Status::Ok();
}

void SessionManagerImpl::EnqueueLocked(Session& s, const std::string& reason) {
  JoinWorkerLocked(s);
  s.stop_requested = s.shutdown_requested = s.pause_requested = false;
  s.pending_pause_reason.clear();  // a new run pauses for its own failures only
  s.info.clear_error();
  lender_.pool().Enqueue(s.meta.id, s.meta.rig);
  SetStateLocked(s, v1::SESSION_STATE_QUEUED, reason);
  ScheduleLocked();
}

void SessionManagerImpl::JoinWorkerLocked(Session& s) {
  // Only after the worker's last locked section, so it never needs mutex() again.
  if (s.worker.joinable() && !s.worker_active) {
    if (s.worker.get_id() == std::this_thread::get_id())
      s.worker.detach();
    else
      s.worker.join();
  }
}

void SessionManagerImpl::ScheduleLocked() {
  if (shutting_down_) return;
  for (const std::string& id : lender_.pool().Grant()) {
    Session* s = FindLocked(id);
    if (!s || s->info.state() != v1::SESSION_STATE_QUEUED) {
      if (s) lender_.pool().Release(id, s->meta.rig);
      continue;
    }
    JoinWorkerLocked(*s);
    s->worker_active = true;
    // The device itself is opened and acquired by the worker next; if that
    // fails the session goes on to FAILED naming the device's error.
    SetStateLocked(*s, v1::SESSION_STATE_RUNNING,
                   lender_.pool().IsExclusive(s->meta.rig) ? "rig reserved for this session"
                                                           : "worker slot granted");
    try {
      s->worker = std::thread([this, s] { RunWorker(s); });
    } catch (
        const std::system_error& error) {  // out of threads: this session fails, the daemon goes on
      s->worker_active = false;
      lender_.pool().Release(id, s->meta.rig);
      SetStateLocked(*s, v1::SESSION_STATE_FAILED,
                     std::string("cannot start a worker thread: ") + error.what());
    }
  }
  // Queue positions moved.
  for (auto& [id, s] : sessions_)
    if (s->info.state() == v1::SESSION_STATE_QUEUED)
      s->info.set_queue_position(std::max(0, lender_.pool().QueuePosition(id)));
}

core::StatusOr<v1::Session> SessionManagerImpl::Start(const std::string& id) {
  MutexLock lock(mutex());
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  SLTUNE_RETURN_IF_ERROR(StartLocked(**s, !(*s)->meta.wait_for_rig));
  return SnapshotLocked(**s);
}

core::StatusOr<v1::Session> SessionManagerImpl::Pause(const std::string& id) {
  MutexLock lock(mutex());
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  Session& session = **s;
  if (session.info.state() != v1::SESSION_STATE_RUNNING)
    return core::FailedPrecondition("session " + id + " is " +
                                    SessionStateName(session.info.state()) +
                                    ": only a RUNNING session can be paused");
  if (!session.pause_requested) {
    session.pause_requested = true;
    if (session.job) session.job->Pause();  // else MakeJob passes it on
  }
  // The iteration in flight finishes first; the worker turns the session
  // PAUSED there (OnPausePoint), so the reply's iteration is the one it
  // resumes at. A longer iteration (a Jacobian on a slow rig) is answered
  // RUNNING with its pause still pending.
  // Looked up again after every wake: once its worker has ended, a client's
  // Delete may have removed the session while this call waited for the lock.
  const auto deadline = std::chrono::steady_clock::now() + kPauseReplyWait;
  pause_point_.WaitUntil(lock, deadline, [&]() SLTUNE_REQUIRES(mutex()) {
    const Session* now = FindLocked(id);
    return now == nullptr || now->info.state() != v1::SESSION_STATE_RUNNING || !now->worker_active;
  });
  const Session* now = FindLocked(id);
  if (now == nullptr) return core::NotFound("session " + id + " was deleted before it reached a pause point");
  const v1::SessionState state = now->info.state();
  if (state != v1::SESSION_STATE_RUNNING && state != v1::SESSION_STATE_PAUSED)
    return core::FailedPrecondition("session " + id + " ended " + SessionStateName(state) +
                                    " before it reached a pause point: " + now->info.state_reason());
  return SnapshotLocked(*now);
}

void SessionManagerImpl::OnPausePoint(Session& s) {
  MutexLock lock(mutex());
  // A pause for failed state writes is PAUSED already (PauseForStateWritesLocked).
  if (s.info.state() == v1::SESSION_STATE_RUNNING && s.pause_requested && !s.stop_requested &&
      !s.shutdown_requested)
    SetStateLocked(s, v1::SESSION_STATE_PAUSED, "paused by a client");
  pause_point_.NotifyAll();
}

core::StatusOr<v1::Session> SessionManagerImpl::Resume(const std::string& id) {
  MutexLock lock(mutex());
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  Session& session = **s;
  if (session.info.state() != v1::SESSION_STATE_PAUSED)
    return core::FailedPrecondition(
        "session " + id + " is " + SessionStateName(session.info.state()) +
        (session.info.state() == v1::SESSION_STATE_RUNNING && session.pause_requested
             ? " with a pause pending (it takes effect when the iteration in flight ends)"
             : "") +
        ": only a PAUSED session can be resumed");
  if (!session.worker_active) {
    // Paused before a restart: its worker is gone; it resumes from its last checkpoint.
    if (shutting_down_) return core::FailedPrecondition("the daemon is shutting down");
    EnqueueLocked(session, "resumed by a client");
    return SnapshotLocked(session);
  }
  session.pause_requested = false;
  session.pending_pause_reason.clear();
  session.last_tick = std::chrono::steady_clock::now();  // the pause is not running time
  if (session.job) session.job->Resume();
  SetStateLocked(session, v1::SESSION_STATE_RUNNING, "resumed by a client");
  return SnapshotLocked(session);
}

core::StatusOr<v1::Session> SessionManagerImpl::Stop(const std::string& id) {
  MutexLock lock(mutex());
  auto found = RequireLocked(id);
  if (!found.ok()) return found.status();
  Session& s = **found;
  const v1::SessionState state = s.info.state();
  if (!IsActive(state))
    return core::FailedPrecondition("session " + id + " is " + SessionStateName(state) +
                                    ": only QUEUED, RUNNING or PAUSED sessions can be stopped");
  if (!s.worker_active) {  // QUEUED, or PAUSED across a restart
    if (state == v1::SESSION_STATE_QUEUED) lender_.pool().Dequeue(id);
    SetStateLocked(s, v1::SESSION_STATE_STOPPED,
                   std::string("stopped by a client while ") +
                       (state == v1::SESSION_STATE_QUEUED ? "queued" : "paused"));
    ScheduleLocked();
    return SnapshotLocked(s);
  }
  s.stop_requested = true;
  if (s.job) s.job->Stop();
  // The worker writes a checkpoint and ends within an iteration. Looked up
  // again after every wake, as in Pause: a Delete may come once it has ended.
  worker_ended_.Wait(lock, [&]() SLTUNE_REQUIRES(mutex()) {
    const Session* now = FindLocked(id);
    return now == nullptr || !now->worker_active;
  });
  Session* now = FindLocked(id);
  if (now == nullptr) return core::NotFound("session " + id + " was deleted while it stopped");
  JoinWorkerLocked(*now);
  return SnapshotLocked(*now);
}

core::StatusOr<v1::Session> SessionManagerImpl::Get(const std::string& id) {
  MutexLock lock(mutex());
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  return SnapshotLocked(**s);
}

std::vector<v1::Session> SessionManagerImpl::List(const v1::ListSessionsRequest& request) {
  MutexLock lock(mutex());
  std::vector<v1::Session> out;
  for (const auto& [id, s] : sessions_) {
    if (request.states_size() > 0 && std::find(request.states().begin(), request.states().end(),
                                               s->info.state()) == request.states().end())
      continue;
    out.push_back(SnapshotLocked(*s));
  }
  std::sort(out.begin(), out.end(), [](const v1::Session& a, const v1::Session& b) {
    if (a.created_unix_ms() != b.created_unix_ms())
      return a.created_unix_ms() > b.created_unix_ms();
    return a.id() > b.id();
  });
  return out;
}

core::Status SessionManagerImpl::Delete(const std::string& id) {
  std::unique_ptr<Session> removed;
  {
    MutexLock lock(mutex());
    auto found = RequireLocked(id);
    if (!found.ok()) return found.status();
    Session& s = **found;
    if (IsActive(s.info.state()) || s.worker_active)
      return core::FailedPrecondition("session " + id + " is " + SessionStateName(s.info.state()) +
                                      ": stop it first");
    JoinWorkerLocked(s);
    {
      MutexLock events_lock(s.events_mutex);
      if (s.fanout) s.fanout->FinishAll();
    }
    if (core::Status removed_all = s.store->RemoveAll(); !removed_all.ok()) {
      LogStoreError(s, removed_all);
      return removed_all;
    }
    removed = std::move(sessions_.at(id));
    sessions_.erase(id);
  }
  spdlog::info("session {} deleted", id);
  return core::Status::Ok();
}

void SessionManagerImpl::Shutdown() {
  // First: rig opens, remote leases and captures in progress end now, so that
  // no wait a client started holds up the workers below or an RPC.
  lender_.Cancel();
  MutexLock lock(mutex());
  if (shut_down_) return;
  shutting_down_ = true;
  for (auto& [id, s] : sessions_) {
    if (s->info.state() == v1::SESSION_STATE_QUEUED && !s->worker_active) {
      lender_.pool().Dequeue(id);
      SetStateLocked(*s, v1::SESSION_STATE_INTERRUPTED, kShutdownReason);
    } else if (s->worker_active) {
      s->shutdown_requested = true;
      if (s->job) s->job->Stop();
    }
  }
  worker_ended_.Wait(lock, [&]() SLTUNE_REQUIRES(mutex()) {
    return std::none_of(sessions_.begin(), sessions_.end(),
                        [](const auto& entry) { return entry.second->worker_active; });
  });
  for (auto& [id, s] : sessions_) {
    JoinWorkerLocked(*s);
    MutexLock events_lock(s->events_mutex);
    if (s->fanout) s->fanout->FinishAll();
  }
  fanout_dispatcher_.Stop();
  shut_down_ = true;
  spdlog::info("session manager shut down");
}

// ---------------------------------------------------------------------------
// Watching

core::StatusOr<std::shared_ptr<WatcherQueue>> SessionManagerImpl::Watch(
    const v1::WatchSessionRequest& request) {
  int max_queue = request.max_queue() == 0 ? WatcherQueue::kDefaultMaxQueue : request.max_queue();
  if (max_queue < 1 || max_queue > WatcherQueue::kMaxMaxQueue)
    return core::InvalidArgument("max_queue must be in [1, " +
                                 std::to_string(WatcherQueue::kMaxMaxQueue) + "] (0 = default " +
                                 std::to_string(WatcherQueue::kDefaultMaxQueue) + "), got " +
                                 std::to_string(request.max_queue()));
  if (request.from_iteration() < -1)
    return core::InvalidArgument("from_iteration must be -1 (live only) or >= 0, got " +
                                 std::to_string(request.from_iteration()));
  const double rate_hz = request.has_max_iteration_rate_hz()
                             ? request.max_iteration_rate_hz()
                             : WatcherQueue::kDefaultMaxIterationRateHz;
  if (rate_hz != 0 && !(rate_hz >= WatcherQueue::kMinMaxIterationRateHz &&
                        rate_hz <= WatcherQueue::kMaxMaxIterationRateHz))
    return core::InvalidArgument("max_iteration_rate_hz must be 0 (every iteration) or in [" +
                                 core::FormatNumber(WatcherQueue::kMinMaxIterationRateHz) + ", " +
                                 core::FormatNumber(WatcherQueue::kMaxMaxIterationRateHz) +
                                 "] Hz, got " + core::FormatNumber(rate_hz));
  const auto min_interval = rate_hz == 0
                                ? WatcherQueue::Clock::duration::zero()
                                : std::chrono::duration_cast<WatcherQueue::Clock::duration>(
                                      std::chrono::duration<double>(1.0 / rate_hz));
  MutexLock lock(mutex());
  auto found = RequireLocked(request.session_id());
  if (!found.ok()) return found.status();
  Session& s = **found;
  auto queue = std::make_shared<WatcherQueue>(max_queue, min_interval);
  MutexLock events_lock(s.events_mutex);
  if (request.from_iteration() >= 0) {
    for (const HistoryEntry& entry : s.history) {
      if (entry.iteration < request.from_iteration()) continue;
      v1::SessionEvent event = entry.event;
      event.set_live(false);
      queue->Push(event);
    }
  }
  if (IsEnded(s.info.state()) || shut_down_) {
    queue->Finish();
  } else {
    if (!s.fanout) s.fanout = std::make_shared<EventFanout>(&fanout_dispatcher_);
    s.fanout->Add(queue);
  }
  return queue;
}

}  // namespace sltune::server::manager_internal

namespace sltune::server {

using manager_internal::SessionManagerImpl;

core::Status DaemonOptions::Check() const {
  if (state_dir.empty()) return core::InvalidArgument("state_dir is required");
  SLTUNE_RETURN_IF_ERROR(
      core::CheckInRange("max_running_virtual", max_running_virtual, kMaxRunningVirtualRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("default_checkpoint_interval",
                                            default_checkpoint_interval, core::kIntervalRange));
  SLTUNE_RETURN_IF_ERROR(
      core::CheckInRange("max_history_events", max_history_events, kMaxHistoryEventsRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("max_checkpoint_failures", max_checkpoint_failures,
                                            kMaxCheckpointFailuresRange));
  SLTUNE_RETURN_IF_ERROR(
      core::CheckInRange("rig_open_timeout_s", rig_open_timeout_s, kRigOpenTimeoutRange));
  for (std::size_t i = 0; i < rigs.size(); ++i)
    if (rigs[i].empty()) return core::InvalidArgument("rigs[" + std::to_string(i) + "] is empty");
  for (std::size_t i = 0; i < exclusive_rigs.size(); ++i)
    if (exclusive_rigs[i].empty())
      return core::InvalidArgument("exclusive_rigs[" + std::to_string(i) + "] is empty");
  for (std::size_t i = 0; i < scene_dirs.size(); ++i)
    if (!scene_dirs[i].is_absolute())
      return core::InvalidArgument("scene_dirs[" + std::to_string(i) +
                                   "] must be an absolute folder, got '" + scene_dirs[i].string() +
                                   "'");
  return core::Status::Ok();
}

core::StatusOr<std::unique_ptr<SessionManager>> OpenSessionManagerWithRigFactory(
    const DaemonOptions& options, RigFactory factory, SpecDescriber describe) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  auto manager =
      std::make_unique<SessionManagerImpl>(options, std::move(factory), std::move(describe));
  SLTUNE_RETURN_IF_ERROR(manager->Load());
  return std::unique_ptr<SessionManager>(std::move(manager));
}

core::StatusOr<std::unique_ptr<SessionManager>> SessionManager::Open(const DaemonOptions& options) {
  return OpenSessionManagerWithRigFactory(
      options, [](const std::string& spec, const devices::RigOpenOptions& limits) {
        return devices::CreateRig(spec, limits);
      });
}

}  // namespace sltune::server
