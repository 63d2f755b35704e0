// A session's events and state, and what is done when they cannot be written
// (session_manager_impl.h). The rule: a state a client is told about is on
// disk first (status.json, then the state event), or the report says it is
// not; a failed write of status.json or progress.jsonl is as loud as a failed
// checkpoint and counts with them towards max_checkpoint_failures.
#include <spdlog/spdlog.h>

#include <algorithm>

#include "session_manager_impl.h"
#include "spec_convert.h"

namespace sltune::server::manager_internal {
std::string WhyNotWritten(const core::Status& failure) {
  return failure.code() == core::StatusCode::kResourceExhausted ? "the disk is full"
                                                                : "it cannot be written";
}

namespace {

// A state a restart must find: the reserve may be spent on it (state_store.h).
bool MayUseReserve(v1::SessionState state) {
  return state == v1::SESSION_STATE_PAUSED || state == v1::SESSION_STATE_INTERRUPTED ||
         IsEnded(state);
}

}  // namespace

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
    std::erase_if(s.history, [i](const HistoryEntry& h) {
      return h.event.has_metrics() && h.event.metrics().iteration() >= i;
    });
  }
  s.history.push_back(std::move(entry));
  while (static_cast<int>(s.history.size()) > max_history) s.history.pop_front();
}

void LogStoreError(const Session& s, const core::Status& status) {
  spdlog::error("session {}: {} (in {})", s.meta.id, status.message(), s.store->dir().string());
}

void SessionManagerImpl::Emit(Session& s, v1::SessionEvent event) {
  core::Status appended;
  {
    MutexLock lock(s.events_mutex);
    event.set_sequence(s.next_sequence++);
    event.set_unix_ms(NowUnixMs());
    event.set_live(true);
    int iteration = s.info.iteration();
    if (event.has_iteration()) iteration = event.iteration().iteration();
    if (event.has_metrics()) iteration = event.metrics().iteration();
    appended = s.store->AppendEvent(event);
    const bool ends = event.has_state() && IsEnded(event.state().state());
    // O(1) here: the fan-out thread hands the event to every watcher.
    if (s.fanout) s.fanout->Publish(event, ends);
    Record(s, HistoryEntry{iteration, std::move(event)}, options_.max_history_events);
  }
  NoteStateFileWriteLocked(s, StateFile::kProgress,
                           appended);  // after events_mutex: it may emit a warning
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

core::Status SessionManagerImpl::WriteStatusLocked(Session& s, bool may_use_reserve) {
  s.info.set_updated_unix_ms(NowUnixMs());
  bool used_reserve = false;
  core::Status written = s.store->WriteStatus(SnapshotLocked(s), may_use_reserve, &used_reserve);
  NoteStateFileWriteLocked(s, StateFile::kStatus, written);
  if (used_reserve) {
    const std::string warning =
        "the disk is full: status.json (" + std::string(SessionStateName(s.info.state())) +
        ") was written in the session's reserve; free space in the state directory";
    spdlog::warn("session {}: {} (in {})", s.meta.id, warning, s.store->dir().string());
    s.info.set_warning(warning);
    EmitWarning(s, warning);
  }
  return written;
}

void SessionManagerImpl::SetStateLocked(Session& s, v1::SessionState state,
                                        const std::string& reason) {
  s.info.set_state(state);
  s.info.set_state_reason(reason);
  if (state == v1::SESSION_STATE_FAILED) s.info.set_error(reason);
  // An ended session has nothing left to run: no ETA (0), in every answer and
  // in status.json, so that no client shows one (`sltune ls`).
  if (state == v1::SESSION_STATE_FINISHED || state == v1::SESSION_STATE_STOPPED ||
      state == v1::SESSION_STATE_FAILED || state == v1::SESSION_STATE_INTERRUPTED)
    s.info.set_eta_s(0);
  // On disk before anyone hears of it; when it cannot be, the report says
  // so, since a restart will act on the state status.json still holds.
  std::string reported = reason;
  if (core::Status written = WriteStatusLocked(s, MayUseReserve(state)); !written.ok()) {
    reported += " (not saved: status.json could not be written, " + WhyNotWritten(written) +
                "; a restart will not know this state)";
    s.info.set_state_reason(reported);
    if (state == v1::SESSION_STATE_FAILED) s.info.set_error(reported);
  }
  EmitState(s, state, reported);
  NoteStateFileWriteLocked(s, StateFile::kProgress, s.store->SyncProgress());
  spdlog::info("session {}: {}{}{}", s.meta.id, SessionStateName(state),
               reported.empty() ? "" : ": ", reported);
}

// Loud like a failed checkpoint (NoteCheckpointFailureLocked) and counted
// with them in Session.checkpoint_failures until the next good checkpoint.
// The first failure of a file in a row is a warning event and
// Session.warning, and one log line; the rest of the row is only counted (a
// full disk fails every event's line: a warning each would flood history and
// log). A warning's own line failing is not counted again. The pause at
// max_checkpoint_failures waits for the worker's next safe point
// (PauseForStateWritesLocked): this may run inside a state change.
void SessionManagerImpl::NoteStateFileWriteLocked(Session& s, StateFile file,
                                                  const core::Status& written) {
  const char* name = file == StateFile::kStatus ? "status.json" : "progress.jsonl";
  int& in_a_row =
      file == StateFile::kStatus ? s.status_failures_in_a_row : s.progress_failures_in_a_row;
  if (written.ok()) {
    if (in_a_row > 0)
      spdlog::info("session {}: {} written again after {} failed write(s)", s.meta.id, name,
                   in_a_row);
    in_a_row = 0;
    return;
  }
  if (s.noting_state_write)
    return;  // the warning below could not be written either: it is in memory
  ++in_a_row;
  ++s.state_file_failures_since_checkpoint;
  const int failures = s.info.checkpoint_failures() + 1;
  s.info.set_checkpoint_failures(failures);
  const std::string where = "sessions/" + s.meta.id;
  if (failures >= options_.max_checkpoint_failures)
    s.pending_pause_reason =
        "paused: " + std::to_string(failures) +
        " writes of its state failed since its last good checkpoint, the last of " + name + " in " +
        where + " in the state directory (" + WhyNotWritten(written) + "); free space, then resume";
  if (in_a_row > 1) return;
  LogStoreError(s, written);
  const std::string warning = std::string("cannot save the session's state: ") + name + " in " +
                              where + " in the state directory cannot be written (" +
                              WhyNotWritten(written) + "; " + std::to_string(failures) +
                              " failed writes since the last good checkpoint; " +
                              written.message() + ")";
  s.noting_state_write = true;
  s.info.set_warning(warning);
  EmitWarning(s, warning);
  s.noting_state_write = false;
}

void SessionManagerImpl::PauseForStateWritesLocked(Session& s, core::TuningJob& job) {
  if (s.pending_pause_reason.empty()) return;
  const std::string reason = std::move(s.pending_pause_reason);
  s.pending_pause_reason.clear();
  if (s.info.state() != v1::SESSION_STATE_RUNNING || s.stop_requested || s.shutdown_requested)
    return;
  s.pause_requested = true;
  job.Pause();
  SetStateLocked(s, v1::SESSION_STATE_PAUSED, reason);
}

}  // namespace sltune::server::manager_internal
