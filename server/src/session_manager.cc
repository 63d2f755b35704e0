// The session manager: sessions as jobs on worker threads, their state
// directory, the rig pool and the watchers' queues (session_manager.h).
//
// Locking. One mutex (mutex_) guards every session's state, the rig pool and
// the session map; each session's event history and fan-out have their own
// mutex (events_mutex), always taken after mutex_ when both are held. Worker
// threads take mutex_ only briefly, once per iteration; checkpoints are
// serialised and written outside it. Opening a rig, restoring a job and
// evaluating happen outside mutex_ too.
//
// History after a resume. A session that resumes from checkpoint c repeats
// iterations c, c+1, ... that it may have run before (a crash loses at most
// checkpoint_interval of them). A state event RUNNING with the reason
// "resumed from checkpoint c-IIIIIIII at iteration c" marks the point; when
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
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <system_error>
#include <thread>

#include "event_queue.h"
#include "rig_pool.h"
#include "session_manager_testing.h"
#include "session_name.h"
#include "spec_convert.h"
#include "state_store.h"
#include "sltune/core/alacarte.h"
#include "sltune/core/codes.h"
#include "sltune/core/decode.h"
#include "sltune/core/evaluation.h"
#include "sltune/core/float_environment.h"
#include "sltune/core/ground_truth.h"
#include "sltune/core/range_check.h"
#include "sltune/devices/frame_codec.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::server {
namespace fs = std::filesystem;
namespace {

constexpr int kKeptCheckpoints = 3;
constexpr int kMaxImageSide = 16384;
constexpr std::size_t kMaxDecodeValues = std::size_t(1) << 28;  // 1 GiB of floats
constexpr const char* kShutdownReason = "daemon shutdown";

std::int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Started and not yet ended: the rig or a slot is (or will be) held.
bool IsActive(v1::SessionState state) {
  return state == v1::SESSION_STATE_QUEUED || state == v1::SESSION_STATE_RUNNING || state == v1::SESSION_STATE_PAUSED;
}

// Watch streams close at these.
bool IsEnded(v1::SessionState state) {
  return state == v1::SESSION_STATE_FINISHED || state == v1::SESSION_STATE_STOPPED || state == v1::SESSION_STATE_FAILED;
}

// core's view of a rig for reading a checkpoint without one: the geometry
// Restore checks, and no captures.
class OfflineSystem final : public core::ImagingSystem {
 public:
  OfflineSystem(int columns, int width, int height) : columns_(columns), width_(width), height_(height) {}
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

core::Status WithPrefix(const core::Status& status, const std::string& prefix) {
  return core::Status(status.code(), prefix + status.message());
}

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

  // Guarded by the manager's mutex_.
  v1::Session info;
  std::thread worker;
  bool worker_active = false;  // from launch until the worker's last locked section
  bool stop_requested = false;
  bool shutdown_requested = false;
  bool pause_requested = false;
  core::TuningJob* job = nullptr;  // the worker's job while it runs
  CaptureAccounting* capture_accounting = nullptr;  // the worker's, while it holds the rig
  std::optional<core::PatternSet> patterns;  // the newest patterns and decoder of this process's jobs
  std::optional<core::Decoder> decoder;
  int snapshot_iteration = 0;
  std::chrono::steady_clock::time_point last_tick;
  double seconds_per_iteration = 0.0;  // moving average, for the ETA

  // Guarded by events_mutex.
  std::mutex events_mutex;
  std::deque<HistoryEntry> history;
  std::int64_t next_sequence = 1;
  int max_recorded_iteration = -1;
  std::shared_ptr<EventFanout> fanout;  // made by the first Watch
};

// Appends to a session's history with the superseding rule of the file comment.
void Record(Session& s, HistoryEntry entry, int max_history) {
  const v1::SessionEvent& e = entry.event;
  if (e.has_iteration()) {
    const int i = e.iteration().iteration();
    if (i <= s.max_recorded_iteration) {
      std::erase_if(s.history, [i](const HistoryEntry& h) {
        return (h.event.has_iteration() && h.event.iteration().iteration() >= i) ||
               (h.event.has_metrics() && h.event.metrics().iteration() >= i) ||
               (h.event.has_checkpoint() && h.event.checkpoint().iteration() > i);
      });
    }
    s.max_recorded_iteration = i;
  } else if (e.has_metrics()) {
    const int i = e.metrics().iteration();
    std::erase_if(s.history, [i](const HistoryEntry& h) { return h.event.has_metrics() && h.event.metrics().iteration() >= i; });
  }
  s.history.push_back(std::move(entry));
  while (static_cast<int>(s.history.size()) > max_history) s.history.pop_front();
}

std::string NewSessionId() {
  static std::mt19937_64 rng(std::random_device{}());
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[64];
  std::snprintf(text, sizeof text, "s-%04d%02d%02d-%02d%02d%02d-%04x", utc.tm_year + 1900, utc.tm_mon + 1, utc.tm_mday,
                utc.tm_hour, utc.tm_min, utc.tm_sec, static_cast<unsigned>(rng() & 0xffff));
  return text;
}

v1::PatternSet PatternsToProto(const core::PatternSet& patterns) {
  v1::PatternSet out;
  out.set_num_patterns(patterns.num_patterns());
  out.set_num_columns(patterns.num_columns());
  out.mutable_values()->Assign(patterns.values().begin(), patterns.values().end());
  return out;
}

v1::FloatImage ToImage(int width, int height, const std::vector<float>& values) {
  v1::FloatImage image;
  image.set_width(width);
  image.set_height(height);
  image.mutable_values()->Assign(values.begin(), values.end());
  return image;
}

// Forwards to another system and sums the seconds spent capturing, so that
// Evaluate can report its decode time apart from its captures.
class CaptureTimer final : public core::ImagingSystem {
 public:
  explicit CaptureTimer(core::ImagingSystem& inner) : inner_(inner) {}
  int num_columns() const override { return inner_.num_columns(); }
  int width() const override { return inner_.width(); }
  int height() const override { return inner_.height(); }
  core::Status Capture(const core::PatternSet& patterns, std::vector<float>* images) override {
    const auto start = std::chrono::steady_clock::now();
    core::Status status = inner_.Capture(patterns, images);
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return status;
  }
  double seconds() const { return seconds_; }

 private:
  core::ImagingSystem& inner_;
  double seconds_ = 0;
};

// Runs `fn` when the scope ends (rig release on every path out of Evaluate).
class ScopeExit {
 public:
  explicit ScopeExit(std::function<void()> fn) : fn_(std::move(fn)) {}
  ~ScopeExit() {
    if (fn_) fn_();
  }
  ScopeExit(const ScopeExit&) = delete;
  ScopeExit& operator=(const ScopeExit&) = delete;

 private:
  std::function<void()> fn_;
};

class SessionManagerImpl final : public SessionManager {
 public:
  SessionManagerImpl(const DaemonOptions& options, RigFactory factory)
      : options_(options),
        factory_(std::move(factory)),
        pool_(options.rigs, options.exclusive_rigs, options.max_running_virtual) {}
  ~SessionManagerImpl() override { Shutdown(); }

  core::Status Load();

  void Shutdown() override;
  std::vector<v1::RigInfo> ListRigs() override;
  core::StatusOr<v1::RigInfo> GetRig(const std::string& spec) override;
  core::StatusOr<v1::Session> Create(const v1::CreateSessionRequest& request) override;
  core::StatusOr<v1::Session> Start(const std::string& id) override;
  core::StatusOr<v1::Session> Pause(const std::string& id) override;
  core::StatusOr<v1::Session> Resume(const std::string& id) override;
  core::StatusOr<v1::Session> Stop(const std::string& id) override;
  core::StatusOr<v1::Session> Get(const std::string& id) override;
  std::vector<v1::Session> List(const v1::ListSessionsRequest& request) override;
  core::Status Delete(const std::string& id) override;
  core::StatusOr<std::shared_ptr<WatcherQueue>> Watch(const v1::WatchSessionRequest& request) override;
  core::StatusOr<v1::PatternSet> GetPatterns(const v1::GetResultRequest& request) override;
  core::StatusOr<v1::DecoderWeights> GetDecoder(const v1::GetResultRequest& request) override;
  core::StatusOr<v1::ListCheckpointsResponse> ListCheckpoints(const std::string& id) override;
  core::StatusOr<v1::EvaluateResponse> Evaluate(const v1::EvaluateRequest& request) override;
  core::StatusOr<v1::DecodeResponse> Decode(const v1::DecodeRequest& request) override;
  core::StatusOr<v1::RigCheckReport> CheckRig(const v1::CheckRigRequest& request) override;

 private:
  // All *Locked methods need mutex_ held.
  Session* FindLocked(const std::string& id);
  core::StatusOr<Session*> RequireLocked(const std::string& id);
  v1::Session SnapshotLocked(const Session& s) const;
  v1::RigInfo RigStateLocked(v1::RigInfo info) const;
  void Emit(Session& s, v1::SessionEvent event);
  void EmitState(Session& s, v1::SessionState state, const std::string& reason);
  void EmitWarning(Session& s, const std::string& warning);
  void SetStateLocked(Session& s, v1::SessionState state, const std::string& reason);
  void WriteStatusLocked(Session& s);
  core::Status StartLocked(Session& s, bool check_rig_busy);
  std::string BusyReasonLocked(const std::string& spec) const;
  void ScheduleLocked();
  void JoinWorkerLocked(Session& s);

  // The worker thread of one run of a session.
  void RunWorker(Session* s);
  void OnIteration(Session& s, core::TuningJob& job, const core::IterationReport& report);
  void WriteCheckpoint(Session& s, core::TuningJob& job);
  core::StatusOr<std::unique_ptr<devices::Rig>> OpenRig(const std::string& spec);
  // A rig for a one-off use by `owner` (CheckRig): the pool's exclusive rig,
  // held through the pool (FAILED_PRECONDITION naming its holder when busy;
  // LetGoOfRig gives it back), or a fresh virtual one, owned by *own_rig.
  core::StatusOr<devices::Rig*> HoldRig(const std::string& spec, const std::string& owner,
                                        std::unique_ptr<devices::Rig>* own_rig);
  void LetGoOfRig(const std::string& spec, const std::string& owner);

  // Results.
  static core::StatusOr<OfflineJob> RestoreOffline(const SessionMeta& meta, const core::SessionSpec& spec,
                                                   const std::string& bytes);
  struct Result {
    core::PatternSet patterns;
    core::Decoder decoder;
    int iteration = 0;
    std::string checkpoint_id;
    std::string rig;
  };
  core::StatusOr<Result> LoadResult(const v1::GetResultRequest& request);

  // Evaluation and decoding inputs. num_columns 0 = no rig to take N from.
  struct ResolvedPatterns {
    core::PatternSet patterns;
    v1::PatternSet proto;
  };
  core::StatusOr<ResolvedPatterns> ResolvePatterns(const v1::PatternSource& source, int num_columns);
  core::StatusOr<core::Decoder> ResolveDecoder(const v1::DecoderSource& source, int num_patterns);
  static core::StatusOr<core::DecodeOptions> ResolveOptions(bool present, const v1::DecodeOptions& options,
                                                            int num_columns);

  const DaemonOptions options_;
  const RigFactory factory_;
  std::mutex mutex_;
  std::condition_variable worker_ended_;
  RigPool pool_;
  FanoutDispatcher fanout_dispatcher_;  // before sessions_: their fan-outs may use it until they go
  std::map<std::string, std::unique_ptr<Session>> sessions_;
  bool shutting_down_ = false;
  bool shut_down_ = false;
  std::atomic<long long> evaluation_counter_{0};
};

// ---------------------------------------------------------------------------
// Loading

core::Status SessionManagerImpl::Load() {
  const fs::path sessions_dir = options_.state_dir / "sessions";
  SLTUNE_RETURN_IF_ERROR(MakeDirectory(options_.state_dir));
  SLTUNE_RETURN_IF_ERROR(MakeDirectory(sessions_dir));
  std::error_code error;
  std::vector<fs::path> folders;
  for (auto it = fs::directory_iterator(sessions_dir, error); !error && it != fs::directory_iterator(); it.increment(error))
    if (std::error_code kind_error; it->is_directory(kind_error)) folders.push_back(it->path());
  if (error) return core::Internal("cannot list '" + sessions_dir.string() + "': " + error.message());
  std::sort(folders.begin(), folders.end());

  std::vector<Session*> to_resume;
  std::lock_guard lock(mutex_);
  for (const fs::path& folder : folders) {
    SessionStore::Loaded loaded;
    auto store = SessionStore::Open(folder, &loaded);
    if (!store.ok()) {
      spdlog::error("skipping session folder '{}': {}", folder.string(), store.status().message());
      continue;
    }
    auto spec = ResolveStoredSpec(loaded.meta.spec, loaded.meta.rig, loaded.meta.projector_columns,
                                  loaded.meta.camera_width, loaded.meta.camera_height);  // presets, budget, cost
    if (!spec.ok()) {
      spdlog::error("skipping session folder '{}': its spec is refused: {}", folder.string(), spec.status().message());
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
    if (s->info.state() == v1::SESSION_STATE_UNSPECIFIED) s->info.set_state(v1::SESSION_STATE_CREATED);
    const auto checkpoints = s->store->ListCheckpoints();
    s->info.set_last_checkpoint_iteration(checkpoints.empty() ? -1 : checkpoints.back().iteration());
    {
      std::lock_guard events_lock(s->events_mutex);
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
      spdlog::warn("session {}: {}", session.meta.id, warning);
      EmitWarning(session, warning);
    }
    const v1::SessionState previous = session.info.state();
    if (IsActive(previous)) {
      SetStateLocked(session, v1::SESSION_STATE_INTERRUPTED,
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
// Events and state

void SessionManagerImpl::Emit(Session& s, v1::SessionEvent event) {
  std::lock_guard lock(s.events_mutex);
  event.set_sequence(s.next_sequence++);
  event.set_unix_ms(NowUnixMs());
  event.set_live(true);
  int iteration = s.info.iteration();
  if (event.has_iteration()) iteration = event.iteration().iteration();
  if (event.has_metrics()) iteration = event.metrics().iteration();
  if (core::Status status = s.store->AppendEvent(event); !status.ok())
    spdlog::error("session {}: {}", s.meta.id, status.message());
  const bool ends = event.has_state() && IsEnded(event.state().state());
  // O(1) here: the fan-out thread hands the event to every watcher.
  if (s.fanout) s.fanout->Publish(event, ends);
  Record(s, HistoryEntry{iteration, std::move(event)}, options_.max_history_events);
}

void SessionManagerImpl::EmitState(Session& s, v1::SessionState state, const std::string& reason) {
  v1::SessionEvent event;
  event.mutable_state()->set_state(state);
  event.mutable_state()->set_reason(reason);
  Emit(s, std::move(event));
}

void SessionManagerImpl::EmitWarning(Session& s, const std::string& warning) {
  v1::SessionEvent event;
  event.set_warning(warning);
  Emit(s, std::move(event));
}

void SessionManagerImpl::WriteStatusLocked(Session& s) {
  s.info.set_updated_unix_ms(NowUnixMs());
  if (core::Status status = s.store->WriteStatus(SnapshotLocked(s)); !status.ok())
    spdlog::error("session {}: {}", s.meta.id, status.message());
}

void SessionManagerImpl::SetStateLocked(Session& s, v1::SessionState state, const std::string& reason) {
  s.info.set_state(state);
  s.info.set_state_reason(reason);
  if (state == v1::SESSION_STATE_FAILED) s.info.set_error(reason);
  WriteStatusLocked(s);
  EmitState(s, state, reason);
  if (core::Status status = s.store->SyncProgress(); !status.ok()) spdlog::error("session {}: {}", s.meta.id, status.message());
  spdlog::info("session {}: {}{}{}", s.meta.id, SessionStateName(state), reason.empty() ? "" : ": ", reason);
}

Session* SessionManagerImpl::FindLocked(const std::string& id) {
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second.get();
}

core::StatusOr<Session*> SessionManagerImpl::RequireLocked(const std::string& id) {
  if (id.empty()) return core::InvalidArgument("session_id is required");
  Session* s = FindLocked(id);
  if (!s) return core::NotFound("session '" + id + "' not found");
  return s;
}

v1::Session SessionManagerImpl::SnapshotLocked(const Session& s) const {
  v1::Session out = s.info;
  out.set_queue_position(s.info.state() == v1::SESSION_STATE_QUEUED ? std::max(0, pool_.QueuePosition(s.meta.id)) : 0);
  return out;
}

// ---------------------------------------------------------------------------
// Rigs

v1::RigInfo SessionManagerImpl::RigStateLocked(v1::RigInfo info) const {
  const std::string& spec = info.spec();
  info.set_state(v1::RIG_STATE_AVAILABLE);
  if (pool_.IsExclusive(spec)) {
    info.set_is_virtual(false);  // stands in for a physical rig
    info.set_holder(pool_.Holder(spec));
    if (!info.holder().empty()) {
      const devices::Rig* rig = pool_.OpenedRig(spec);
      info.set_state(rig && rig->state() == devices::RigState::kCapturing ? v1::RIG_STATE_CAPTURING
                                                                          : v1::RIG_STATE_ACQUIRED);
    }
  }
  for (const std::string& id : pool_.Queued(spec)) info.add_queued_sessions(id);
  return info;
}

std::vector<v1::RigInfo> SessionManagerImpl::ListRigs() {
  std::lock_guard lock(mutex_);
  std::vector<std::string> specs = pool_.KnownSpecs();
  for (const auto& [id, s] : sessions_)
    if (IsActive(s->info.state()) && std::find(specs.begin(), specs.end(), s->meta.rig) == specs.end())
      specs.push_back(s->meta.rig);
  std::vector<v1::RigInfo> out;
  for (const std::string& spec : specs) {
    auto info = DescribeSpec(spec, pool_.OpenedRig(spec));
    if (!info.ok()) {
      // Listed anyway (it is configured), without its geometry.
      v1::RigInfo bare;
      bare.set_spec(spec);
      bare.set_kind(spec.substr(0, spec.find(':')));
      bare.set_is_virtual(RigPool::IsVirtualSpec(spec));
      out.push_back(RigStateLocked(bare));
      out.back().set_state(v1::RIG_STATE_UNSPECIFIED);
      continue;
    }
    out.push_back(RigStateLocked(*info));
  }
  return out;
}

core::StatusOr<std::unique_ptr<devices::Rig>> SessionManagerImpl::OpenRig(const std::string& spec) {
  auto rig = factory_(spec);
  if (!rig.ok()) return WithPrefix(rig.status(), "rig '" + spec + "': ");
  return std::move(*rig);
}

core::StatusOr<v1::RigInfo> SessionManagerImpl::GetRig(const std::string& spec) {
  if (spec.empty()) return core::InvalidArgument("spec is required (e.g. sim:board)");
  if (pool_.IsExclusive(spec) && !RigPool::IsVirtualSpec(spec)) {
    bool opened = false;
    {
      std::lock_guard lock(mutex_);
      opened = pool_.OpenedRig(spec) != nullptr;
    }
    if (!opened) {
      auto rig = OpenRig(spec);
      if (!rig.ok()) return rig.status();
      std::lock_guard lock(mutex_);
      if (!pool_.OpenedRig(spec)) pool_.SetOpenedRig(spec, std::move(*rig));
    }
  }
  std::lock_guard lock(mutex_);
  auto info = DescribeSpec(spec, pool_.OpenedRig(spec));
  if (!info.ok()) return WithPrefix(info.status(), "rig '" + spec + "': ");
  return RigStateLocked(*info);
}

core::StatusOr<devices::Rig*> SessionManagerImpl::HoldRig(const std::string& spec, const std::string& owner,
                                                           std::unique_ptr<devices::Rig>* own_rig) {
  if (!pool_.IsExclusive(spec)) {
    auto opened = OpenRig(spec);
    if (!opened.ok()) return opened.status();
    *own_rig = std::move(*opened);
    return own_rig->get();
  }
  devices::Rig* rig = nullptr;
  {
    std::lock_guard lock(mutex_);
    if (shutting_down_) return core::FailedPrecondition("the daemon is shutting down");
    if (!pool_.TryHold(owner, spec)) return core::FailedPrecondition(BusyReasonLocked(spec));
    rig = pool_.OpenedRig(spec);
  }
  if (rig) return rig;
  auto opened = OpenRig(spec);
  std::lock_guard lock(mutex_);
  if (!opened.ok()) {
    pool_.Release(owner, spec);
    ScheduleLocked();
    return opened.status();
  }
  rig = opened->get();
  pool_.SetOpenedRig(spec, std::move(*opened));
  return rig;
}

void SessionManagerImpl::LetGoOfRig(const std::string& spec, const std::string& owner) {
  if (!pool_.IsExclusive(spec)) return;
  std::lock_guard lock(mutex_);
  pool_.Release(owner, spec);
  ScheduleLocked();  // sessions waiting for the rig
}

core::StatusOr<v1::RigCheckReport> SessionManagerImpl::CheckRig(const v1::CheckRigRequest& request) {
  const std::string& spec = request.spec();
  if (spec.empty()) return core::InvalidArgument("spec is required (e.g. sim:board)");
  const std::string owner = "rig-check-" + std::to_string(++evaluation_counter_);
  std::unique_ptr<devices::Rig> own_rig;
  auto rig = HoldRig(spec, owner, &own_rig);
  if (!rig.ok()) return rig.status();
  ScopeExit let_go([&] { LetGoOfRig(spec, owner); });  // on every path (LetGoOfRig is idempotent)
  auto report = devices::hw::CheckRig(**rig, ToCheckOptions(request, owner));
  if (!report.ok()) return WithPrefix(report.status(), "rig '" + spec + "': ");
  auto info = DescribeSpec(spec, *rig);
  if (!info.ok()) return WithPrefix(info.status(), "rig '" + spec + "': ");
  LetGoOfRig(spec, owner);  // first, so that the state reported is the rig's after the check
  v1::RigInfo described;
  {
    std::lock_guard lock(mutex_);
    described = RigStateLocked(*info);  // an exclusive virtual rig stands in for a physical one
  }
  return ToProto(*report, std::move(described));
}

// ---------------------------------------------------------------------------
// Session lifecycle

core::StatusOr<v1::Session> SessionManagerImpl::Create(const v1::CreateSessionRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckSessionName(request.name()));
  if (request.rig().empty()) return core::InvalidArgument("rig is required (e.g. sim:board)");
  int checkpoint_interval = options_.default_checkpoint_interval;
  if (request.has_checkpoint_interval()) {
    SLTUNE_RETURN_IF_ERROR(core::CheckInRange("checkpoint_interval", request.checkpoint_interval(), core::kIntervalRange));
    checkpoint_interval = request.checkpoint_interval();
  }
  // The one resolution of the spec (it may read a penalty table).
  auto resolved = ResolveSpec(request.spec());
  if (!resolved.ok()) return resolved.status();
  auto rig = GetRig(request.rig());
  if (!rig.ok()) return RigArgumentError(rig.status());
  if (rig->camera_width() < 1 || rig->camera_height() < 2)
    return core::InvalidArgument("rig '" + request.rig() + "': the camera must be at least 1 x 2 pixels");
  // The budget needs the rig's N; the cost is shown as expected_cost (spec_convert.h).
  auto for_rig = FitSpecToRig(*resolved, BudgetOf(request.spec()), *rig);
  if (!for_rig.ok()) return for_rig.status();
  const core::SessionSpec* spec = &for_rig->spec;

  std::lock_guard lock(mutex_);
  if (shutting_down_) return core::FailedPrecondition("the daemon is shutting down");
  if (request.start() && !request.wait_for_rig()) {
    if (std::string busy = BusyReasonLocked(request.rig()); !busy.empty()) return core::FailedPrecondition(busy);
  }
  std::string id = NewSessionId();
  std::error_code exists_error;
  while (sessions_.count(id) || fs::exists(options_.state_dir / "sessions" / id, exists_error)) id = NewSessionId();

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
  s->spec = *spec;
  auto store = SessionStore::Create(options_.state_dir / "sessions" / id, s->meta);
  if (!store.ok()) return store.status();
  s->store = std::move(*store);
  s->info.set_id(id);
  s->info.set_name(s->meta.name);
  s->info.set_rig(s->meta.rig);
  *s->info.mutable_spec() = s->meta.spec;
  *s->info.mutable_resolved_spec() = ToProto(s->spec);
  *s->info.mutable_expected_cost() = for_rig->cost;
  s->info.set_total_iterations(s->spec.total_iterations());
  s->info.set_created_unix_ms(s->meta.created_unix_ms);
  s->info.set_checkpoint_interval(checkpoint_interval);
  s->info.set_last_checkpoint_iteration(-1);
  Session& session = *s;
  sessions_.emplace(id, std::move(s));
  SetStateLocked(session, v1::SESSION_STATE_CREATED, "created on rig " + session.meta.rig);
  if (request.start()) {
    if (core::Status status = StartLocked(session, !request.wait_for_rig()); !status.ok()) return status;
  }
  return SnapshotLocked(session);
}

std::string SessionManagerImpl::BusyReasonLocked(const std::string& spec) const {
  if (!pool_.IsExclusive(spec)) return "";
  const std::string holder = pool_.Holder(spec);
  if (!holder.empty()) return "rig '" + spec + "' is held by " + (holder.rfind("evaluate-", 0) == 0 ? "an evaluation (" + holder + ")" : holder.rfind("rig-check-", 0) == 0 ? "a rig check (" + holder + ")" : "session " + holder);
  const auto queued = pool_.Queued(spec);
  if (!queued.empty()) return "rig '" + spec + "' has " + std::to_string(queued.size()) + " session(s) waiting, first " + queued.front();
  return "";
}

core::Status SessionManagerImpl::StartLocked(Session& s, bool check_rig_busy) {
  if (shutting_down_) return core::FailedPrecondition("the daemon is shutting down");
  const v1::SessionState state = s.info.state();
  if (state != v1::SESSION_STATE_CREATED && state != v1::SESSION_STATE_STOPPED && state != v1::SESSION_STATE_INTERRUPTED)
    return core::FailedPrecondition("session " + s.meta.id + " is " + SessionStateName(state) +
                                    ": only CREATED, STOPPED or INTERRUPTED sessions can be started");
  if (check_rig_busy) {
    if (std::string busy = BusyReasonLocked(s.meta.rig); !busy.empty())
      return core::FailedPrecondition(busy + " (the session asked not to wait: wait_for_rig = false)");
  }
  JoinWorkerLocked(s);
  s.stop_requested = s.shutdown_requested = s.pause_requested = false;
  s.info.clear_error();
  pool_.Enqueue(s.meta.id, s.meta.rig);
  SetStateLocked(s, v1::SESSION_STATE_QUEUED, state == v1::SESSION_STATE_CREATED ? "started" : "restarted from " + std::string(SessionStateName(state)));
  ScheduleLocked();
  return core::Status::Ok();
}

void SessionManagerImpl::JoinWorkerLocked(Session& s) {
  // Only after the worker's last locked section, so it never needs mutex_ again.
  if (s.worker.joinable() && !s.worker_active) {
    if (s.worker.get_id() == std::this_thread::get_id())
      s.worker.detach();
    else
      s.worker.join();
  }
}

void SessionManagerImpl::ScheduleLocked() {
  if (shutting_down_) return;
  for (const std::string& id : pool_.Grant()) {
    Session* s = FindLocked(id);
    if (!s || s->info.state() != v1::SESSION_STATE_QUEUED) {
      if (s) pool_.Release(id, s->meta.rig);
      continue;
    }
    JoinWorkerLocked(*s);
    s->worker_active = true;
    // The device itself is opened and acquired by the worker next; if that
    // fails the session goes on to FAILED naming the device's error.
    SetStateLocked(*s, v1::SESSION_STATE_RUNNING,
                   pool_.IsExclusive(s->meta.rig) ? "rig reserved for this session" : "worker slot granted");
    try {
      s->worker = std::thread([this, s] { RunWorker(s); });
    } catch (const std::system_error& error) {  // out of threads: this session fails, the daemon goes on
      s->worker_active = false;
      pool_.Release(id, s->meta.rig);
      SetStateLocked(*s, v1::SESSION_STATE_FAILED, std::string("cannot start a worker thread: ") + error.what());
    }
  }
  // Queue positions moved.
  for (auto& [id, s] : sessions_)
    if (s->info.state() == v1::SESSION_STATE_QUEUED) s->info.set_queue_position(std::max(0, pool_.QueuePosition(id)));
}

core::StatusOr<v1::Session> SessionManagerImpl::Start(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  SLTUNE_RETURN_IF_ERROR(StartLocked(**s, !(*s)->meta.wait_for_rig));
  return SnapshotLocked(**s);
}

core::StatusOr<v1::Session> SessionManagerImpl::Pause(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  Session& session = **s;
  if (session.info.state() != v1::SESSION_STATE_RUNNING)
    return core::FailedPrecondition("session " + id + " is " + SessionStateName(session.info.state()) +
                                    ": only a RUNNING session can be paused");
  session.pause_requested = true;
  if (session.job) session.job->Pause();
  SetStateLocked(session, v1::SESSION_STATE_PAUSED, "paused by a client");
  return SnapshotLocked(session);
}

core::StatusOr<v1::Session> SessionManagerImpl::Resume(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  Session& session = **s;
  if (session.info.state() != v1::SESSION_STATE_PAUSED)
    return core::FailedPrecondition("session " + id + " is " + SessionStateName(session.info.state()) +
                                    ": only a PAUSED session can be resumed");
  session.pause_requested = false;
  session.last_tick = std::chrono::steady_clock::now();  // the pause is not running time
  if (session.job) session.job->Resume();
  SetStateLocked(session, v1::SESSION_STATE_RUNNING, "resumed by a client");
  return SnapshotLocked(session);
}

core::StatusOr<v1::Session> SessionManagerImpl::Stop(const std::string& id) {
  std::unique_lock lock(mutex_);
  auto found = RequireLocked(id);
  if (!found.ok()) return found.status();
  Session& s = **found;
  const v1::SessionState state = s.info.state();
  if (!IsActive(state))
    return core::FailedPrecondition("session " + id + " is " + SessionStateName(state) +
                                    ": only QUEUED, RUNNING or PAUSED sessions can be stopped");
  if (state == v1::SESSION_STATE_QUEUED && !s.worker_active) {
    pool_.Dequeue(id);
    SetStateLocked(s, v1::SESSION_STATE_STOPPED, "stopped by a client while queued");
    ScheduleLocked();
    return SnapshotLocked(s);
  }
  s.stop_requested = true;
  if (s.job) s.job->Stop();
  // The worker writes a checkpoint and ends within an iteration.
  worker_ended_.wait(lock, [&] { return !s.worker_active; });
  JoinWorkerLocked(s);
  return SnapshotLocked(s);
}

core::StatusOr<v1::Session> SessionManagerImpl::Get(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto s = RequireLocked(id);
  if (!s.ok()) return s.status();
  return SnapshotLocked(**s);
}

std::vector<v1::Session> SessionManagerImpl::List(const v1::ListSessionsRequest& request) {
  std::lock_guard lock(mutex_);
  std::vector<v1::Session> out;
  for (const auto& [id, s] : sessions_) {
    if (request.states_size() > 0 &&
        std::find(request.states().begin(), request.states().end(), s->info.state()) == request.states().end())
      continue;
    out.push_back(SnapshotLocked(*s));
  }
  std::sort(out.begin(), out.end(), [](const v1::Session& a, const v1::Session& b) {
    if (a.created_unix_ms() != b.created_unix_ms()) return a.created_unix_ms() > b.created_unix_ms();
    return a.id() > b.id();
  });
  return out;
}

core::Status SessionManagerImpl::Delete(const std::string& id) {
  std::unique_ptr<Session> removed;
  {
    std::lock_guard lock(mutex_);
    auto found = RequireLocked(id);
    if (!found.ok()) return found.status();
    Session& s = **found;
    if (IsActive(s.info.state()) || s.worker_active)
      return core::FailedPrecondition("session " + id + " is " + SessionStateName(s.info.state()) + ": stop it first");
    JoinWorkerLocked(s);
    {
      std::lock_guard events_lock(s.events_mutex);
      if (s.fanout) s.fanout->FinishAll();
    }
    SLTUNE_RETURN_IF_ERROR(s.store->RemoveAll());
    removed = std::move(sessions_.at(id));
    sessions_.erase(id);
  }
  spdlog::info("session {} deleted", id);
  return core::Status::Ok();
}

void SessionManagerImpl::Shutdown() {
  std::unique_lock lock(mutex_);
  if (shut_down_) return;
  shutting_down_ = true;
  for (auto& [id, s] : sessions_) {
    if (s->info.state() == v1::SESSION_STATE_QUEUED && !s->worker_active) {
      pool_.Dequeue(id);
      SetStateLocked(*s, v1::SESSION_STATE_INTERRUPTED, kShutdownReason);
    } else if (s->worker_active) {
      s->shutdown_requested = true;
      if (s->job) s->job->Stop();
    }
  }
  worker_ended_.wait(lock, [&] {
    return std::none_of(sessions_.begin(), sessions_.end(), [](const auto& entry) { return entry.second->worker_active; });
  });
  for (auto& [id, s] : sessions_) {
    JoinWorkerLocked(*s);
    std::lock_guard events_lock(s->events_mutex);
    if (s->fanout) s->fanout->FinishAll();
  }
  fanout_dispatcher_.Stop();
  shut_down_ = true;
  spdlog::info("session manager shut down");
}

// ---------------------------------------------------------------------------
// The worker

void SessionManagerImpl::RunWorker(Session* s) {
  core::FlushDenormals();  // this thread renders, probes and trains (float_environment.h)
  const std::string id = s->meta.id;
  const std::string rig_spec = s->meta.rig;
  const bool exclusive = pool_.IsExclusive(rig_spec);  // fixed at construction: no lock needed
  std::unique_ptr<devices::Rig> own_rig;
  devices::Rig* rig = nullptr;
  std::string failure;

  // 1. The rig: a fresh virtual one, or the pool's exclusive one (which this
  // session holds, so nobody else touches it).
  if (exclusive) {
    {
      std::lock_guard lock(mutex_);
      rig = pool_.OpenedRig(rig_spec);
    }
    if (!rig) {
      auto opened = OpenRig(rig_spec);
      if (opened.ok()) {
        std::lock_guard lock(mutex_);
        rig = opened->get();
        pool_.SetOpenedRig(rig_spec, std::move(*opened));
      } else {
        failure = opened.status().message();
      }
    }
  } else {
    auto opened = OpenRig(rig_spec);
    if (opened.ok())
      own_rig = std::move(*opened), rig = own_rig.get();
    else
      failure = opened.status().message();
  }
  bool acquired = false;
  if (rig) {
    if (core::Status status = rig->Acquire(id); status.ok())
      acquired = true;
    else
      failure = "rig '" + rig_spec + "': " + status.message();
  }
  std::optional<CaptureAccounting> capture_accounting;  // the rig's counters for Session and PhaseTimes
  if (acquired) {
    std::lock_guard lock(mutex_);
    capture_accounting.emplace(*rig, s->info);
    s->capture_accounting = &*capture_accounting;
  }

  // 2. The job: restored from the newest good checkpoint, else fresh.
  std::unique_ptr<devices::RigImagingSystem> system;
  std::unique_ptr<core::TuningJob> job;
  if (acquired) {
    system = std::make_unique<devices::RigImagingSystem>(*rig, id);
    auto checkpoints = s->store->ListCheckpoints();
    std::string restored_from;
    for (auto it = checkpoints.rbegin(); it != checkpoints.rend() && !job; ++it) {
      auto bytes = s->store->ReadCheckpoint(it->checkpoint_id());
      core::Status refused = bytes.status();
      if (bytes.ok()) {
        auto restored = core::TuningJob::Restore(s->spec, *system, *bytes, DaemonFileReader());
        if (restored.ok()) {
          job = std::move(*restored);
          restored_from = it->checkpoint_id();
          break;
        }
        refused = WithPrefix(restored.status(), "checkpoint '" + s->store->CheckpointPath(it->checkpoint_id()).string() + "': ");
      }
      const bool older = std::next(it) != checkpoints.rend();
      const std::string warning = refused.message() + (older ? "; falling back to the previous checkpoint " + std::next(it)->checkpoint_id()
                                                             : "; no older checkpoint: starting from iteration 0");
      spdlog::warn("session {}: {}", id, warning);
      std::lock_guard lock(mutex_);
      s->info.set_warning(warning);
      EmitWarning(*s, warning);
    }
    if (!job && checkpoints.empty()) {
      std::lock_guard lock(mutex_);
      if (s->info.iteration() > 0) {
        // E.g. a crash before the first checkpoint.
        const std::string warning = "no checkpoint to resume iteration " + std::to_string(s->info.iteration()) +
                                    " from: starting from iteration 0";
        spdlog::warn("session {}: {}", id, warning);
        s->info.set_warning(warning);
        EmitWarning(*s, warning);
      }
    }
    if (!job) {
      auto created = core::TuningJob::Create(s->spec, *system, DaemonFileReader());
      if (created.ok())
        job = std::move(*created);
      else
        failure = created.status().message();
    }
    if (job) {
      std::lock_guard lock(mutex_);
      s->info.set_iteration(job->iteration());
      s->info.set_captures(job->captures());
      s->patterns = job->patterns();
      s->decoder = job->decoder();
      s->snapshot_iteration = job->iteration();
      if (!restored_from.empty())
        EmitState(*s, s->info.state(), "resumed from checkpoint " + restored_from + " at iteration " + std::to_string(job->iteration()));
      s->job = job.get();
      s->last_tick = std::chrono::steady_clock::now();
      if (s->stop_requested || s->shutdown_requested) job->Stop();
      if (s->pause_requested) job->Pause();
    }
  }

  // 3. Run.
  core::Status run_status = core::Status::Ok();
  if (job) {
    core::TuningJob& job_ref = *job;
    job->SetCallback([this, s, &job_ref](const core::IterationReport& report) { OnIteration(*s, job_ref, report); });
    try {
      run_status = job->Run();
    } catch (const std::exception& error) {  // e.g. out of memory: this session fails, the daemon goes on
      run_status = core::Internal(std::string("internal error: ") + error.what());
    }
    if (!run_status.ok()) failure = run_status.message();
  }

  // 4. End: checkpoint unless failed, let go of the rig, record the outcome.
  bool stop = false, shutdown = false;
  {
    std::lock_guard lock(mutex_);
    s->job = nullptr;
    stop = s->stop_requested;
    shutdown = s->shutdown_requested;
  }
  v1::SessionState outcome = v1::SESSION_STATE_FAILED;
  std::string reason = failure;
  if (failure.empty() && job) {
    if (job->finished()) {
      outcome = v1::SESSION_STATE_FINISHED;
      reason = "all " + std::to_string(s->spec.total_iterations()) + " iterations done";
    } else if (shutdown) {
      outcome = v1::SESSION_STATE_INTERRUPTED;
      reason = kShutdownReason;
    } else {
      outcome = v1::SESSION_STATE_STOPPED;
      reason = stop ? "stopped by a client" : "stopped";
    }
    int last_checkpoint = -1;
    {
      std::lock_guard lock(mutex_);
      last_checkpoint = s->info.last_checkpoint_iteration();
    }
    // Iteration 0 has nothing worth keeping.
    if (job->iteration() != last_checkpoint && job->iteration() > 0) WriteCheckpoint(*s, *job);
  }
  job.reset();
  system.reset();
  if (capture_accounting) {
    std::lock_guard lock(mutex_);
    capture_accounting->Update(&s->info, nullptr);
    s->capture_accounting = nullptr;
  }
  if (acquired) (void)rig->Release(id);
  own_rig.reset();

  std::lock_guard lock(mutex_);
  pool_.Release(id, rig_spec);
  s->worker_active = false;
  s->pause_requested = false;
  SetStateLocked(*s, outcome, reason);
  if (outcome == v1::SESSION_STATE_FAILED) spdlog::error("session {} failed: {}", id, reason);
  ScheduleLocked();
  worker_ended_.notify_all();
}

void SessionManagerImpl::WriteCheckpoint(Session& s, core::TuningJob& job) {
  const int iteration = job.iteration();
  auto info = s.store->WriteCheckpoint(iteration, job.Checkpoint());
  std::lock_guard lock(mutex_);
  if (!info.ok()) {
    spdlog::error("session {}: checkpoint at iteration {} failed: {}", s.meta.id, iteration, info.status().message());
    EmitWarning(s, "checkpoint at iteration " + std::to_string(iteration) + " failed: " + info.status().message());
    return;
  }
  s.store->PruneCheckpoints(kKeptCheckpoints);
  s.info.set_last_checkpoint_iteration(iteration);
  v1::SessionEvent event;
  event.mutable_checkpoint()->set_iteration(iteration);
  event.mutable_checkpoint()->set_checkpoint_id(info->checkpoint_id());
  Emit(s, std::move(event));
  WriteStatusLocked(s);
  if (core::Status status = s.store->SyncProgress(); !status.ok()) spdlog::error("session {}: {}", s.meta.id, status.message());
}

void SessionManagerImpl::OnIteration(Session& s, core::TuningJob& job, const core::IterationReport& report) {
  {
    std::lock_guard lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    const double seconds = std::chrono::duration<double>(now - s.last_tick).count();
    s.last_tick = now;
    s.seconds_per_iteration = s.seconds_per_iteration <= 0 ? seconds : 0.8 * s.seconds_per_iteration + 0.2 * seconds;
    s.info.set_elapsed_s(s.info.elapsed_s() + seconds);
    s.info.set_iteration(job.iteration());
    s.info.set_last_loss(report.loss);
    s.info.set_captures(report.captures);
    s.info.set_eta_s(s.seconds_per_iteration * std::max(0, s.spec.total_iterations() - job.iteration()));
    s.info.set_updated_unix_ms(NowUnixMs());
    s.patterns = job.patterns();
    s.decoder = job.decoder();
    s.snapshot_iteration = job.iteration();
    v1::SessionEvent iteration_event;
    *iteration_event.mutable_iteration() = ToIterationEvent(report);
    if (s.capture_accounting) s.capture_accounting->Update(&s.info, iteration_event.mutable_iteration()->mutable_times());
    Emit(s, std::move(iteration_event));
    if (report.has_metrics) {
      *s.info.mutable_last_metrics() = ToProto(report.heldout);
      v1::SessionEvent metrics_event;
      metrics_event.mutable_metrics()->set_iteration(report.iteration);
      *metrics_event.mutable_metrics()->mutable_heldout() = ToProto(report.heldout);
      Emit(s, std::move(metrics_event));
    }
    if (!report.warning.empty()) {
      s.info.set_warning(report.warning);
      EmitWarning(s, report.warning);
    }
  }
  if (job.iteration() % s.meta.checkpoint_interval == 0) WriteCheckpoint(s, job);
}

// ---------------------------------------------------------------------------
// Watching

core::StatusOr<std::shared_ptr<WatcherQueue>> SessionManagerImpl::Watch(const v1::WatchSessionRequest& request) {
  int max_queue = request.max_queue() == 0 ? WatcherQueue::kDefaultMaxQueue : request.max_queue();
  if (max_queue < 1 || max_queue > WatcherQueue::kMaxMaxQueue)
    return core::InvalidArgument("max_queue must be in [1, " + std::to_string(WatcherQueue::kMaxMaxQueue) +
                                 "] (0 = default " + std::to_string(WatcherQueue::kDefaultMaxQueue) + "), got " +
                                 std::to_string(request.max_queue()));
  if (request.from_iteration() < -1)
    return core::InvalidArgument("from_iteration must be -1 (live only) or >= 0, got " + std::to_string(request.from_iteration()));
  const double rate_hz =
      request.has_max_iteration_rate_hz() ? request.max_iteration_rate_hz() : WatcherQueue::kDefaultMaxIterationRateHz;
  if (rate_hz != 0 && !(rate_hz >= WatcherQueue::kMinMaxIterationRateHz && rate_hz <= WatcherQueue::kMaxMaxIterationRateHz))
    return core::InvalidArgument("max_iteration_rate_hz must be 0 (every iteration) or in [" +
                                 core::FormatNumber(WatcherQueue::kMinMaxIterationRateHz) + ", " +
                                 core::FormatNumber(WatcherQueue::kMaxMaxIterationRateHz) + "] Hz, got " +
                                 core::FormatNumber(rate_hz));
  const auto min_interval = rate_hz == 0 ? WatcherQueue::Clock::duration::zero()
                                         : std::chrono::duration_cast<WatcherQueue::Clock::duration>(
                                               std::chrono::duration<double>(1.0 / rate_hz));
  std::lock_guard lock(mutex_);
  auto found = RequireLocked(request.session_id());
  if (!found.ok()) return found.status();
  Session& s = **found;
  auto queue = std::make_shared<WatcherQueue>(max_queue, min_interval);
  std::lock_guard events_lock(s.events_mutex);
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

// ---------------------------------------------------------------------------
// Results

core::StatusOr<OfflineJob> SessionManagerImpl::RestoreOffline(const SessionMeta& meta, const core::SessionSpec& spec,
                                                              const std::string& bytes) {
  OfflineJob offline;
  offline.system = std::make_unique<OfflineSystem>(meta.projector_columns, meta.camera_width, meta.camera_height);
  auto job = core::TuningJob::Restore(spec, *offline.system, bytes, DaemonFileReader());
  if (!job.ok()) return job.status();
  offline.job = std::move(*job);
  return offline;
}

core::StatusOr<SessionManagerImpl::Result> SessionManagerImpl::LoadResult(const v1::GetResultRequest& request) {
  SessionMeta meta;
  core::SessionSpec spec;
  std::vector<v1::CheckpointInfo> checkpoints;
  fs::path dir;
  {
    std::lock_guard lock(mutex_);
    auto found = RequireLocked(request.session_id());
    if (!found.ok()) return found.status();
    const Session& s = **found;
    if (request.checkpoint_id().empty() && s.patterns && s.decoder)
      return Result{*s.patterns, *s.decoder, s.snapshot_iteration, "", s.meta.rig};
    checkpoints = s.store->ListCheckpoints();
    if (request.checkpoint_id().empty() && checkpoints.empty())
      return core::FailedPrecondition("session " + s.meta.id + " has no patterns yet (it is " +
                                      SessionStateName(s.info.state()) + " with no checkpoint)");
    meta = s.meta;
    spec = s.spec;
    dir = s.store->dir();
  }
  // Read and restore outside the lock (a checkpoint can be tens of MB); a
  // session deleted meanwhile fails the read with NOT_FOUND.
  std::vector<std::string> candidates;
  if (!request.checkpoint_id().empty()) {
    candidates.push_back(request.checkpoint_id());
  } else {
    for (auto it = checkpoints.rbegin(); it != checkpoints.rend(); ++it) candidates.push_back(it->checkpoint_id());
  }
  core::Status last_error = core::Status::Ok();
  for (const std::string& id : candidates) {
    auto bytes = ReadCheckpointFile(dir, id);
    if (!bytes.ok()) {
      last_error = bytes.status();
      if (!request.checkpoint_id().empty()) return last_error;
      spdlog::warn("session {}: {}; trying an older checkpoint", meta.id, last_error.message());
      continue;
    }
    auto offline = RestoreOffline(meta, spec, *bytes);
    if (!offline.ok()) {
      last_error = core::FailedPrecondition("checkpoint '" + (dir / "checkpoints" / (id + ".ckpt")).string() +
                                            "' refused: " + offline.status().message());
      if (!request.checkpoint_id().empty()) return last_error;
      continue;
    }
    return Result{offline->job->patterns(), offline->job->decoder(), offline->job->iteration(), id, meta.rig};
  }
  return last_error.ok() ? core::FailedPrecondition("session " + meta.id + " has no readable checkpoint") : last_error;
}

core::StatusOr<v1::PatternSet> SessionManagerImpl::GetPatterns(const v1::GetResultRequest& request) {
  auto result = LoadResult(request);
  if (!result.ok()) return result.status();
  v1::PatternSet out = PatternsToProto(result->patterns);
  out.set_session_id(request.session_id());
  out.set_iteration(result->iteration);
  out.set_checkpoint_id(result->checkpoint_id);
  out.set_rig(result->rig);
  out.set_decoder(result->decoder.spec().ToString());
  return out;
}

core::StatusOr<v1::DecoderWeights> SessionManagerImpl::GetDecoder(const v1::GetResultRequest& request) {
  auto result = LoadResult(request);
  if (!result.ok()) return result.status();
  v1::DecoderWeights out = ToProto(result->decoder);
  out.set_session_id(request.session_id());
  out.set_iteration(result->iteration);
  return out;
}

core::StatusOr<v1::ListCheckpointsResponse> SessionManagerImpl::ListCheckpoints(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto found = RequireLocked(id);
  if (!found.ok()) return found.status();
  v1::ListCheckpointsResponse out;
  for (auto& info : (*found)->store->ListCheckpoints()) *out.add_checkpoints() = std::move(info);
  return out;
}

// ---------------------------------------------------------------------------
// Evaluation and decoding

core::StatusOr<SessionManagerImpl::ResolvedPatterns> SessionManagerImpl::ResolvePatterns(const v1::PatternSource& source,
                                                                                         int num_columns) {
  ResolvedPatterns out;
  switch (source.source_case()) {
    case v1::PatternSource::kPatterns: {
      const v1::PatternSet& in = source.patterns();
      const int k = in.num_patterns(), n = in.num_columns();
      if (k < 2 || k > core::kMaxPatterns)
        return core::InvalidArgument("patterns.patterns.num_patterns must be in [2, " + std::to_string(core::kMaxPatterns) +
                                     "], got " + std::to_string(k));
      if (num_columns > 0 && n != num_columns)
        return core::InvalidArgument("patterns.patterns.num_columns must equal the rig's N = " + std::to_string(num_columns) +
                                     ", got " + std::to_string(n));
      if (n < core::kMinColumns || n > core::kMaxColumns)
        return core::InvalidArgument("patterns.patterns.num_columns must be in [" + std::to_string(core::kMinColumns) +
                                     ", " + std::to_string(core::kMaxColumns) + "], got " + std::to_string(n));
      if (in.values_size() != k * n)
        return core::InvalidArgument("patterns.patterns.values must hold K x N = " + std::to_string(k * n) +
                                     " values, got " + std::to_string(in.values_size()));
      for (int i = 0; i < in.values_size(); ++i) {
        const float v = in.values(i);
        if (!(v >= 0.0f && v <= 1.0f))
          return core::InvalidArgument("patterns.patterns.values[" + std::to_string(i) + "] must be in [0, 1], got " +
                                       core::FormatNumber(v));
      }
      out.patterns = core::PatternSet(k, n);
      std::copy(in.values().begin(), in.values().end(), out.patterns.values().begin());
      out.proto = in;
      break;
    }
    case v1::PatternSource::kSession: {
      auto patterns = GetPatterns(source.session());
      if (!patterns.ok()) return WithPrefix(patterns.status(), "patterns.session: ");
      if (num_columns > 0 && patterns->num_columns() != num_columns)
        return core::InvalidArgument("patterns.session: the session's patterns have N = " +
                                     std::to_string(patterns->num_columns()) + " columns, the rig " +
                                     std::to_string(num_columns));
      out.patterns = core::PatternSet(patterns->num_patterns(), patterns->num_columns());
      std::copy(patterns->values().begin(), patterns->values().end(), out.patterns.values().begin());
      out.proto = std::move(*patterns);
      break;
    }
    case v1::PatternSource::kCode: {
      const std::string& code = source.code();
      if (num_columns <= 0)
        return core::InvalidArgument("patterns.code needs N: from the rig (Evaluate) or num_columns (Decode)");
      const int k = source.num_patterns() == 0 ? 4 : source.num_patterns();
      if (k < 2 || k > core::kMaxPatterns)
        return core::InvalidArgument("patterns.num_patterns must be in [2, " + std::to_string(core::kMaxPatterns) +
                                     "] (0 = 4), got " + std::to_string(source.num_patterns()));
      core::StatusOr<core::PatternSet> made = core::InvalidArgument("");
      if (code == "mps16") {
        if (k != 4) return core::InvalidArgument("patterns.num_patterns must be 4 for mps16, got " + std::to_string(k));
        made = core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Mps16(num_columns));
      } else if (code == "hamiltonian") {
        if (k < 3 || k > 5)
          return core::InvalidArgument("patterns.num_patterns must be in [3, 5] for hamiltonian, got " + std::to_string(k));
        made = core::MakeHamiltonian({num_columns, k});
      } else if (code == "gray") {
        // A Gray code's K follows from N: without inverses B + 2, with 2B.
        core::GrayCodeSpec plain{num_columns, false}, inverse{num_columns, true};
        if (source.num_patterns() == 0 || k == plain.num_patterns()) {
          made = core::MakeGrayCode(plain);
        } else if (k == inverse.num_patterns()) {
          made = core::MakeGrayCode(inverse);
        } else {
          return core::InvalidArgument("patterns.num_patterns for gray with N = " + std::to_string(num_columns) +
                                       " must be 0 or " + std::to_string(plain.num_patterns()) + " (no inverses) or " +
                                       std::to_string(inverse.num_patterns()) + " (with inverses), got " + std::to_string(k));
        }
      } else if (code == "alacarte") {
        core::AlaCarteSpec spec;
        spec.num_patterns = k;
        spec.num_columns = num_columns;
        made = core::MakeAlaCarte(spec);
      } else {
        return core::InvalidArgument("patterns.code must be one of mps16, hamiltonian, gray, alacarte, got '" + code + "'");
      }
      if (!made.ok()) return WithPrefix(made.status(), "patterns.code " + code + ": ");
      out.patterns = std::move(*made);
      out.proto = PatternsToProto(out.patterns);
      break;
    }
    default:
      return core::InvalidArgument("patterns: one of patterns, session or code is required");
  }
  return out;
}

core::StatusOr<core::Decoder> SessionManagerImpl::ResolveDecoder(const v1::DecoderSource& source, int num_patterns) {
  switch (source.source_case()) {
    case v1::DecoderSource::kWeights:
      return FromProto(source.weights(), num_patterns, "decoder.weights");
    case v1::DecoderSource::kSession: {
      auto weights = GetDecoder(source.session());
      if (!weights.ok()) return WithPrefix(weights.status(), "decoder.session: ");
      return FromProto(*weights, num_patterns, "decoder.session");
    }
    case v1::DecoderSource::kSpec: {
      auto spec = core::DecoderSpec::Parse(source.spec());
      if (!spec.ok()) return core::InvalidArgument("decoder.spec: " + spec.status().message());
      auto decoder = core::Decoder::Create(*spec, num_patterns);
      if (!decoder.ok()) return core::InvalidArgument("decoder.spec: " + decoder.status().message());
      return decoder;
    }
    default:
      return core::InvalidArgument("decoder: one of weights, session or spec is required");
  }
}

core::StatusOr<core::DecodeOptions> SessionManagerImpl::ResolveOptions(bool present, const v1::DecodeOptions& in,
                                                                       int num_columns) {
  core::DecodeOptions options;
  if (!present) return options;
  // The fields are proto3 `optional`: unset ones keep core's defaults.
  if (in.has_min_column()) options.min_column = in.min_column();
  if (in.has_max_column()) options.max_column = in.max_column();
  for (const auto& [name, value] : {std::pair{"min_column", options.min_column}, std::pair{"max_column", options.max_column}})
    if (value != -1 && (value < 0 || value >= num_columns))
      return core::InvalidArgument(std::string("options.") + name + " must be -1 (the projector's end) or in [0, " +
                                   std::to_string(num_columns - 1) + "], got " + std::to_string(value));
  if (options.min_column >= 0 && options.max_column >= 0 && options.min_column > options.max_column)
    return core::InvalidArgument("options.min_column must be <= options.max_column, got " +
                                 std::to_string(options.min_column) + " > " + std::to_string(options.max_column));
  if (in.has_min_feature_std()) {
    if (!(in.min_feature_std() > 0.0 && std::isfinite(in.min_feature_std())))
      return core::InvalidArgument("options.min_feature_std must be finite and > 0 (default 1e-06), got " +
                                   core::FormatNumber(in.min_feature_std()));
    options.min_feature_std = in.min_feature_std();
  }
  if (in.has_min_score()) {
    if (!(in.min_score() >= -1.0 && in.min_score() <= 1.0))
      return core::InvalidArgument("options.min_score must be in [-1, 1], got " + core::FormatNumber(in.min_score()));
    options.min_score = in.min_score();
  }
  if (core::Status s = options.Check(num_columns); !s.ok()) return core::InvalidArgument("options: " + s.message());
  return options;
}

core::StatusOr<v1::EvaluateResponse> SessionManagerImpl::Evaluate(const v1::EvaluateRequest& request) {
  const std::string& spec = request.rig();
  if (spec.empty()) return core::InvalidArgument("rig is required (e.g. sim:board)");
  const int tune_iterations = request.decoder().tune_iterations();
  if (tune_iterations < 0 || tune_iterations > kMaxTuneIterations)
    return core::InvalidArgument("decoder.tune_iterations must be in [0, " + std::to_string(kMaxTuneIterations) + "], got " +
                                 std::to_string(tune_iterations));
  const std::string owner = "evaluate-" + std::to_string(++evaluation_counter_);
  std::unique_ptr<devices::Rig> own_rig;
  auto held = HoldRig(spec, owner, &own_rig);
  if (!held.ok()) return held.status();
  devices::Rig* rig = *held;
  ScopeExit let_go([&] { LetGoOfRig(spec, owner); });  // sessions waiting for the rig go on
  SLTUNE_RETURN_IF_ERROR(WithPrefix(rig->Acquire(owner), "rig '" + spec + "': "));
  ScopeExit release_rig([&] { (void)rig->Release(owner); });
  devices::RigImagingSystem system(*rig, owner);
  const int n = system.num_columns();

  auto patterns = ResolvePatterns(request.patterns(), n);
  if (!patterns.ok()) return patterns.status();
  const int k = patterns->patterns.num_patterns();
  auto decoder = ResolveDecoder(request.decoder(), k);
  if (!decoder.ok()) return decoder.status();
  auto options = ResolveOptions(request.has_options(), request.options(), n);
  if (!options.ok()) return options.status();

  std::optional<core::GroundTruth> rig_truth;
  auto acquire_truth = [&]() -> core::Status {
    if (rig_truth) return core::Status::Ok();
    auto truth = core::AcquireGroundTruth(system, core::GroundTruthSpec::Default(n));
    if (!truth.ok()) return WithPrefix(truth.status(), "ground truth through rig '" + spec + "': ");
    rig_truth = std::move(*truth);
    return core::Status::Ok();
  };
  if (tune_iterations > 0) {
    if (!decoder->learnable())
      return core::InvalidArgument("decoder.tune_iterations needs a zncc-nn decoder, got " + decoder->spec().ToString());
    SLTUNE_RETURN_IF_ERROR(acquire_truth());
    core::DecoderTuningSpec tuning;
    tuning.decoder = decoder->spec();
    tuning.iterations = tune_iterations;
    auto tuned = core::TuneDecoder(system, patterns->patterns, rig_truth->column, tuning);
    if (!tuned.ok()) return WithPrefix(tuned.status(), "decoder tuning: ");
    decoder = std::move(*tuned);
  }

  v1::EvaluateResponse response;
  std::vector<float> truth_column;
  if (auto sim_truth = devices::sim::TruthOf(*rig); sim_truth.ok()) {
    truth_column = sim_truth->column;
    for (std::size_t i = 0; i < truth_column.size(); ++i)
      if (!sim_truth->valid[i]) truth_column[i] = std::numeric_limits<float>::quiet_NaN();
    response.set_truth("simulator");
  } else {
    SLTUNE_RETURN_IF_ERROR(acquire_truth());
    truth_column = rig_truth->column;
    response.set_truth("through-the-rig");
  }
  CaptureTimer timed(system);
  const auto evaluate_start = std::chrono::steady_clock::now();
  auto result = core::Evaluate(timed, patterns->patterns, *decoder, truth_column, *options);
  if (!result.ok()) return WithPrefix(result.status(), "evaluation: ");
  const double evaluate_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - evaluate_start).count();
  response.set_capture_s(timed.seconds());
  response.set_decode_s(std::max(0.0, evaluate_s - timed.seconds()));
  *response.mutable_metrics() = ToProto(result->metrics);
  if (request.return_maps()) {
    *response.mutable_error() = ToImage(system.width(), system.height(), result->error);
    *response.mutable_disparity() = ToImage(system.width(), system.height(), result->disparity);
  }
  v1::PatternSet projected = patterns->proto;
  projected.set_rig(spec);
  projected.set_decoder(decoder->spec().ToString());
  *response.mutable_patterns() = std::move(projected);
  *response.mutable_decoder() = ToProto(*decoder);
  return response;
}

core::StatusOr<v1::DecodeResponse> SessionManagerImpl::Decode(const v1::DecodeRequest& request) {
  if (request.decoder().tune_iterations() != 0)
    return core::InvalidArgument("decoder.tune_iterations must be 0 for Decode (tuning needs a rig: use Evaluate), got " +
                                 std::to_string(request.decoder().tune_iterations()));
  // A named code needs N, which a Decode request (no rig) states in num_columns.
  const bool from_code = request.patterns().source_case() == v1::PatternSource::kCode;
  if (from_code && (request.num_columns() < core::kMinColumns || request.num_columns() > core::kMaxColumns))
    return core::InvalidArgument("num_columns must be in [" + std::to_string(core::kMinColumns) + ", " +
                                 std::to_string(core::kMaxColumns) + "] when patterns.code is given, got " +
                                 std::to_string(request.num_columns()));
  auto patterns = ResolvePatterns(request.patterns(), from_code ? request.num_columns() : 0);
  if (!patterns.ok()) return patterns.status();
  const int k = patterns->patterns.num_patterns(), n = patterns->patterns.num_columns();
  auto decoder = ResolveDecoder(request.decoder(), k);
  if (!decoder.ok()) return decoder.status();
  auto options = ResolveOptions(request.has_options(), request.options(), n);
  if (!options.ok()) return options.status();
  if (request.images_size() != k)
    return core::InvalidArgument("images must hold K = " + std::to_string(k) + " frames (one per pattern), got " +
                                 std::to_string(request.images_size()));
  const int width = request.images(0).width(), height = request.images(0).height();
  if (width < 1 || width > kMaxImageSide || height < 1 || height > kMaxImageSide)
    return core::InvalidArgument("images[0] must be 1 to " + std::to_string(kMaxImageSide) + " pixels on each side, got " +
                                 std::to_string(width) + " x " + std::to_string(height));
  const std::size_t plane = static_cast<std::size_t>(width) * height;
  if (plane * k > kMaxDecodeValues)
    return core::InvalidArgument("images: K x width x height must be at most " + std::to_string(kMaxDecodeValues) +
                                 " values, got " + std::to_string(plane * k));
  std::vector<float> data(plane * k);
  for (int i = 0; i < k; ++i) {
    const v1::Frame& frame = request.images(i);
    const std::string field = "images[" + std::to_string(i) + "]";
    if (frame.width() != width || frame.height() != height)
      return core::InvalidArgument(field + " must be " + std::to_string(width) + " x " + std::to_string(height) +
                                   " like images[0], got " + std::to_string(frame.width()) + " x " + std::to_string(frame.height()));
    // The API's own rules first (bit_depth 0 = the format's width, GRAY16 uses
    // at least 8 bits, tuner.proto), then the one frame codec, which checks the
    // size and every value (levels within 2^bit_depth - 1, floats in [0, 1]).
    int bits = frame.bit_depth();
    switch (frame.format()) {
      case v1::PIXEL_FORMAT_GRAY8:
        if (bits == 0) bits = 8;
        if (bits < 1 || bits > 8)
          return core::InvalidArgument(field + ".bit_depth must be in [1, 8] for GRAY8 (0 = 8), got " + std::to_string(frame.bit_depth()));
        break;
      case v1::PIXEL_FORMAT_GRAY16_LE:
        if (bits == 0) bits = 16;
        if (bits < 8 || bits > 16)
          return core::InvalidArgument(field + ".bit_depth must be in [8, 16] for GRAY16_LE (0 = 16), got " +
                                       std::to_string(frame.bit_depth()));
        break;
      case v1::PIXEL_FORMAT_GRAY32F_LE: bits = 32; break;  // ignored for float (tuner.proto)
      default:
        return core::InvalidArgument(field + ".format must be PIXEL_FORMAT_GRAY8, PIXEL_FORMAT_GRAY16_LE or "
                                     "PIXEL_FORMAT_GRAY32F_LE, got " + std::to_string(static_cast<int>(frame.format())));
    }
    const auto format = static_cast<devices::FrameFormat>(frame.format());
    const std::size_t bytes_per_pixel = static_cast<std::size_t>(devices::BytesPerPixel(format));
    if (frame.data().size() != plane * bytes_per_pixel)
      return core::InvalidArgument(field + ".data must hold width x height x " + std::to_string(bytes_per_pixel) + " = " +
                                   std::to_string(plane * bytes_per_pixel) + " bytes, got " + std::to_string(frame.data().size()));
    auto image = devices::DecodeFrame(format, width, height, bits, frame.data());
    if (!image.ok()) return WithPrefix(image.status(), field + ".data: ");
    std::copy(image->pixels.begin(), image->pixels.end(), data.begin() + static_cast<std::ptrdiff_t>(plane * i));
  }
  auto map = core::Decode(*decoder, patterns->patterns, core::ImageStack{k, height, width, data}, *options);
  if (!map.ok()) return WithPrefix(map.status(), "decode: ");
  v1::DecodeResponse response;
  response.set_width(width);
  response.set_height(height);
  response.mutable_column()->Assign(map->column.begin(), map->column.end());
  std::vector<float> disparity(plane, std::numeric_limits<float>::quiet_NaN());
  std::int64_t decided = 0;
  for (std::size_t p = 0; p < plane; ++p) {
    if (map->column[p] < 0) continue;
    ++decided;
    disparity[p] = static_cast<float>(map->column[p] - static_cast<int>(p % width));
  }
  *response.mutable_score() = ToImage(width, height, map->score);
  *response.mutable_disparity() = ToImage(width, height, disparity);
  response.set_decided_pixels(decided);
  return response;
}

}  // namespace

core::Status DaemonOptions::Check() const {
  if (state_dir.empty()) return core::InvalidArgument("state_dir is required");
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("max_running_virtual", max_running_virtual, kMaxRunningVirtualRange));
  SLTUNE_RETURN_IF_ERROR(
      core::CheckInRange("default_checkpoint_interval", default_checkpoint_interval, core::kIntervalRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("max_history_events", max_history_events, kMaxHistoryEventsRange));
  for (std::size_t i = 0; i < rigs.size(); ++i)
    if (rigs[i].empty()) return core::InvalidArgument("rigs[" + std::to_string(i) + "] is empty");
  for (std::size_t i = 0; i < exclusive_rigs.size(); ++i)
    if (exclusive_rigs[i].empty()) return core::InvalidArgument("exclusive_rigs[" + std::to_string(i) + "] is empty");
  return core::Status::Ok();
}

core::StatusOr<std::unique_ptr<SessionManager>> OpenSessionManagerWithRigFactory(const DaemonOptions& options,
                                                                                 RigFactory factory) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  auto manager = std::make_unique<SessionManagerImpl>(options, std::move(factory));
  SLTUNE_RETURN_IF_ERROR(manager->Load());
  return std::unique_ptr<SessionManager>(std::move(manager));
}

core::StatusOr<std::unique_ptr<SessionManager>> SessionManager::Open(const DaemonOptions& options) {
  return OpenSessionManagerWithRigFactory(options, [](const std::string& spec) { return devices::CreateRig(spec); });
}

}  // namespace sltune::server
