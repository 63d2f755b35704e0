// The worker thread of one run of a session (session_manager_impl.h).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <optional>

#include "session_manager_impl.h"
#include "sltune/core/float_environment.h"
#include "sltune/devices/imaging_adapter.h"
#include "spec_convert.h"

namespace sltune::server::manager_internal {
namespace {

constexpr int kKeptCheckpoints = 3;

// Where a run starts: a warm start's iteration-0 checkpoint is named by where
// its patterns came from, not by its own id.
std::string RestoredReason(const SessionMeta& meta, const std::string& checkpoint_id, int iteration) {
  if (iteration == 0 && !meta.warm_start.empty())
    return "started from its warm start (" + meta.warm_start + ") at iteration 0";
  return "resumed from checkpoint " + checkpoint_id + " at iteration " + std::to_string(iteration);
}

}  // namespace

// ---------------------------------------------------------------------------
// The worker

// What one run's phases share. Destroyed in EndRun's order: the job, its
// imaging system, the capture counters, then the rig.
struct SessionManagerImpl::WorkerRun {
  Session* s = nullptr;
  std::string id, rig_spec;
  std::unique_ptr<devices::Rig> own_rig;  // a virtual rig of this run's own
  devices::Rig* rig = nullptr;            // own_rig's, or the pool's exclusive one
  bool acquired = false;
  std::optional<CaptureAccounting>
      capture_accounting;  // the rig's counters for Session and PhaseTimes
  std::unique_ptr<devices::RigImagingSystem> system;
  std::unique_ptr<core::TuningJob> job;
  std::string failure;  // "" while nothing failed
};

void SessionManagerImpl::RunWorker(Session* s) {
  core::FlushDenormals();  // this thread renders, probes and trains (float_environment.h)
  WorkerRun run;
  run.s = s;
  run.id = s->meta.id;
  run.rig_spec = s->meta.rig;
  if (TakeRig(run) && MakeJob(run)) RunJob(run);
  EndRun(run);
}

// 1. The rig: a fresh virtual one, or the pool's exclusive one (which this
// session holds, so nobody else touches it), acquired for the session.
bool SessionManagerImpl::TakeRig(WorkerRun& run) {
  auto rig = lender_.OpenForHolder(run.rig_spec, &run.own_rig);
  if (!rig.ok()) {
    run.failure = rig.status().message();
    return false;
  }
  run.rig = *rig;
  if (core::Status status = run.rig->Acquire(run.id); !status.ok()) {
    run.failure = RigPrefix(run.rig_spec) + status.message();
    return false;
  }
  run.acquired = true;
  MutexLock lock(mutex());
  run.capture_accounting.emplace(*run.rig, run.s->info);
  run.s->capture_accounting = &*run.capture_accounting;
  return true;
}

// 2. The job: restored from the newest good checkpoint, else fresh.
bool SessionManagerImpl::MakeJob(WorkerRun& run) {
  Session* s = run.s;
  run.system = std::make_unique<devices::RigImagingSystem>(*run.rig, run.id);
  const std::string restored_from = RestoreNewestCheckpoint(run);
  if (!run.job) {
    auto created = core::TuningJob::Create(s->spec, *run.system);
    if (!created.ok()) {
      run.failure = created.status().message();
      return false;
    }
    run.job = std::move(*created);
  }
  core::TuningJob& job = *run.job;
  MutexLock lock(mutex());
  s->info.set_iteration(job.iteration());
  s->info.set_captures(job.captures());
  s->patterns = job.patterns();
  s->decoder = job.decoder();
  s->snapshot_iteration = job.iteration();
  if (!restored_from.empty())
    EmitState(*s, s->info.state(), RestoredReason(s->meta, restored_from, job.iteration()));
  s->job = &job;
  // A run's clock starts here: taking the rig and restoring are not iterations.
  s->last_tick = std::chrono::steady_clock::now();
  s->eta.emplace(core::EtaSchedule{s->spec.jacobian_interval, s->spec.ground_truth_interval,
                                   s->spec.eval_interval, s->meta.checkpoint_interval,
                                   s->spec.total_iterations()});
  if (s->stop_requested || s->shutdown_requested) job.Stop();
  if (s->pause_requested) job.Pause();
  PauseForStateWritesLocked(*s, job);  // e.g. a disk full since the start: before any rig time
  return true;
}

// Sets run.job from the newest checkpoint that restores, warning about each
// one refused; returns its id ("" when none did).
std::string SessionManagerImpl::RestoreNewestCheckpoint(WorkerRun& run) {
  Session* s = run.s;
  auto checkpoints = s->store->ListCheckpoints();
  for (auto it = checkpoints.rbegin(); it != checkpoints.rend(); ++it) {
    auto bytes = s->store->ReadCheckpoint(it->checkpoint_id());
    core::Status refused = bytes.status();
    if (bytes.ok()) {
      auto restored = core::TuningJob::Restore(s->spec, *run.system, *bytes);
      if (restored.ok()) {
        run.job = std::move(*restored);
        return it->checkpoint_id();
      }
      refused = WithPrefix(restored.status(), "checkpoint " + it->checkpoint_id() + ": ");
    }
    const bool older = std::next(it) != checkpoints.rend();
    const std::string warning =
        refused.message() +
        (older ? "; falling back to the previous checkpoint " + std::next(it)->checkpoint_id()
               : "; no older checkpoint: starting from iteration 0");
    spdlog::warn("session {}: {}", run.id, warning);
    MutexLock lock(mutex());
    s->info.set_warning(warning);
    EmitWarning(*s, warning);
  }
  if (checkpoints.empty()) {
    MutexLock lock(mutex());
    if (s->info.iteration() > 0) {
      // E.g. a crash before the first checkpoint.
      const std::string warning = "no checkpoint to resume iteration " +
                                  std::to_string(s->info.iteration()) +
                                  " from: starting from iteration 0";
      spdlog::warn("session {}: {}", run.id, warning);
      s->info.set_warning(warning);
      EmitWarning(*s, warning);
    }
  }
  return "";
}

// 3. Run, until finished, stopped, or an error.
void SessionManagerImpl::RunJob(WorkerRun& run) {
  core::TuningJob& job = *run.job;
  Session* s = run.s;
  job.SetCallback(
      [this, s, &job](const core::IterationReport& report) { OnIteration(*s, job, report); });
  job.SetPausedCallback([this, s](int /*iteration*/) { OnPausePoint(*s); });
  core::Status run_status;
  try {
    run_status = job.Run();
  } catch (
      const std::exception& error) {  // e.g. out of memory: this session fails, the daemon goes on
    run_status = core::Internal(std::string("internal error: ") + error.what());
  }
  if (!run_status.ok()) run.failure = run_status.message();
}

// 4. End: checkpoint unless failed, let go of the rig, record the outcome.
void SessionManagerImpl::EndRun(WorkerRun& run) {
  Session* s = run.s;
  bool stop = false, shutdown = false, paused = false;
  std::string pause_reason;
  {
    MutexLock lock(mutex());
    s->job = nullptr;
    stop = s->stop_requested;
    // Shutdown cancels rig waits before it takes mutex() to mark the
    // sessions, so a capture it cut short can end the run before
    // shutdown_requested is set: that run is the shutdown's too, not a
    // FAILED session that a restart would never resume.
    shutdown = s->shutdown_requested || lender_.cancelled();
    paused = s->info.state() == v1::SESSION_STATE_PAUSED;
    pause_reason = s->info.state_reason();
  }
  v1::SessionState outcome = v1::SESSION_STATE_FAILED;
  std::string reason = run.failure;
  if (!run.failure.empty() && shutdown) {
    // The shutdown cut the run short (it cancels rig opens and remote
    // captures): no checkpoint of a half-done iteration; the next start
    // resumes from the last one.
    outcome = v1::SESSION_STATE_INTERRUPTED;
    reason = std::string(kShutdownReason) + " (cut short: " + run.failure + ")";
  } else if (run.failure.empty() && run.job) {
    if (run.job->finished()) {
      outcome = v1::SESSION_STATE_FINISHED;
      reason = run.job->converged()
                   ? run.job->converged_reason() + "; stopped after " +
                         std::to_string(run.job->iteration()) + " of " +
                         std::to_string(s->spec.total_iterations()) +
                         " iterations (until_converged)"
                   : "all " + std::to_string(s->spec.total_iterations()) + " iterations done";
    } else if (shutdown && paused) {
      // A pause outlives the daemon: the next start keeps it PAUSED.
      outcome = v1::SESSION_STATE_PAUSED;
      reason = pause_reason + " (kept across a daemon shutdown)";
    } else if (shutdown) {
      outcome = v1::SESSION_STATE_INTERRUPTED;
      reason = kShutdownReason;
    } else {
      outcome = v1::SESSION_STATE_STOPPED;
      reason = stop ? "stopped by a client" : "stopped";
    }
    int last_checkpoint = -1;
    {
      MutexLock lock(mutex());
      last_checkpoint = s->info.last_checkpoint_iteration();
    }
    // Iteration 0 has nothing worth keeping, unless it is the result: a
    // session of 0 iterations FINISHes with its initial patterns, which are
    // served only from disk once the run ends.
    const bool worth_keeping = run.job->iteration() > 0 || outcome == v1::SESSION_STATE_FINISHED;
    if (run.job->iteration() != last_checkpoint && worth_keeping) {
      // The result must be on disk (written and fsynced) before FINISHED is reported.
      if (core::Status written = WriteCheckpoint(*s, *run.job); !written.ok()) {
        const std::string lost =
            "its checkpoint at iteration " + std::to_string(run.job->iteration()) +
            " could not be written (" +
            (written.code() == core::StatusCode::kResourceExhausted ? "the disk is full"
                                                                    : "see the warning") +
            ")" +
            (last_checkpoint >= 0
                 ? "; the last one kept is at iteration " + std::to_string(last_checkpoint)
                 : std::string("; no checkpoint of it is kept"));
        if (outcome == v1::SESSION_STATE_FINISHED) {
          outcome = v1::SESSION_STATE_FAILED;
          reason = "all iterations done, but " + lost;
        } else {
          reason += "; " + lost;
        }
      }
    }
  }
  run.job.reset();
  run.system.reset();
  if (run.capture_accounting) {
    MutexLock lock(mutex());
    run.capture_accounting->Update(&s->info, nullptr);
    s->capture_accounting = nullptr;
  }
  if (run.acquired) (void)run.rig->Release(run.id);
  run.own_rig.reset();

  MutexLock lock(mutex());
  lender_.pool().Release(run.id, run.rig_spec);
  s->worker_active = false;
  s->pause_requested = false;
  s->pending_pause_reason.clear();
  // Results never saved are not served as if they were: without a worker,
  // GetPatterns reads the newest checkpoint, as after a restart.
  if (s->snapshot_iteration != s->info.last_checkpoint_iteration()) {
    s->patterns.reset();
    s->decoder.reset();
  }
  SetStateLocked(*s, outcome, reason);
  if (outcome == v1::SESSION_STATE_FAILED) spdlog::error("session {} failed: {}", run.id, reason);
  ScheduleLocked();
  worker_ended_.NotifyAll();
  pause_point_.NotifyAll();  // a pause that never came: PauseSession answers now
}

core::Status SessionManagerImpl::WriteCheckpoint(Session& s, core::TuningJob& job) {
  const int iteration = job.iteration();
  auto info = s.store->WriteCheckpoint(iteration, job.Checkpoint());
  const std::int64_t free_bytes = s.store->FreeBytes();  // on this thread: GetSession does no I/O
  MutexLock lock(mutex());
  s.info.set_state_dir_free_bytes(free_bytes);
  if (!info.ok()) {
    NoteCheckpointFailureLocked(s, iteration, info.status());
    return info.status();
  }
  s.info.set_checkpoint_failures(0);
  s.state_file_failures_since_checkpoint = 0;
  s.pending_pause_reason.clear();
  s.store->PruneCheckpoints(kKeptCheckpoints);
  s.info.set_last_checkpoint_iteration(iteration);
  v1::SessionEvent event;
  event.mutable_checkpoint()->set_iteration(iteration);
  event.mutable_checkpoint()->set_checkpoint_id(info->checkpoint_id());
  Emit(s, std::move(event));
  (void)WriteStatusLocked(s);  // a failure counts and warns (NoteStateFileWriteLocked)
  NoteStateFileWriteLocked(s, StateFile::kProgress, s.store->SyncProgress());
  return core::Status::Ok();
}

// A failed checkpoint is loud: a warning event and Session.warning at once,
// counted in Session.checkpoint_failures (with failed writes of status.json and
// progress.jsonl); at max_checkpoint_failures in a row the running session
// pauses, so no rig time goes to work that cannot be kept. The message names
// the session's folder relative to the state directory.
void SessionManagerImpl::NoteCheckpointFailureLocked(Session& s, int iteration,
                                                     const core::Status& failure) {
  // The log has the folder's path; the message (also the client's) names the file without it.
  spdlog::error("session {}: checkpoint at iteration {} failed: {} (in {})", s.meta.id, iteration,
                failure.message(), s.store->dir().string());
  const int failures = s.info.checkpoint_failures() + 1;
  s.info.set_checkpoint_failures(failures);
  const std::string where = "sessions/" + s.meta.id + "/checkpoints";
  const std::string why = WhyNotWritten(failure);
  const std::string warning = "checkpoint at iteration " + std::to_string(iteration) +
                              " failed: " + why + " (" + where + " in the state directory; " +
                              std::to_string(failures) + " in a row; " + failure.message() + ")";
  s.info.set_warning(warning);
  EmitWarning(s, warning);
  if (failures >= options_.max_checkpoint_failures) {
    const int others = s.state_file_failures_since_checkpoint;
    s.pending_pause_reason = "paused: " + std::to_string(failures - others) +
                             " checkpoints in a row could not be written to " + where +
                             (others > 0 ? " (and " + std::to_string(others) +
                                               " writes of status.json or progress.jsonl failed)"
                                         : "") +
                             " in the state directory (" + why + "); free space, then resume";
  }
}

void SessionManagerImpl::OnIteration(Session& s, core::TuningJob& job,
                                     const core::IterationReport& report) {
  {
    MutexLock lock(mutex());
    const auto now = std::chrono::steady_clock::now();
    // Since the previous iteration ended, with the checkpoint written after it
    // (Resume and MakeJob restart the tick: a pause is not running time).
    const double seconds = std::chrono::duration<double>(now - s.last_tick).count();
    s.last_tick = now;
    double eta_s = 0;  // the one ETA (core/eta.h); clients show it
    if (s.eta) {
      s.eta->Add(report.iteration, seconds, report.times.jacobian, report.times.ground_truth);
      eta_s = s.eta->SecondsLeft();
    }
    s.info.set_elapsed_s(s.info.elapsed_s() + seconds);
    s.info.set_iteration(job.iteration());
    s.info.set_last_loss(report.loss);
    s.info.set_captures(report.captures);
    s.info.set_eta_s(eta_s);
    s.info.set_updated_unix_ms(NowUnixMs());
    s.patterns = job.patterns();
    s.decoder = job.decoder();
    s.snapshot_iteration = job.iteration();
    v1::SessionEvent iteration_event;
    *iteration_event.mutable_iteration() = ToIterationEvent(report);
    iteration_event.mutable_iteration()->set_eta_s(eta_s);
    const std::int64_t reconnects_before = s.info.camera_reconnects();
    if (s.capture_accounting)
      s.capture_accounting->Update(&s.info, iteration_event.mutable_iteration()->mutable_times());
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
    if (s.info.camera_reconnects() > reconnects_before) {
      // Loud, though the session went on: the daemon's log says when and why.
      const std::string warning = "iteration " + std::to_string(report.iteration) +
                                  ": the camera stopped answering and was opened again (" +
                                  std::to_string(s.info.camera_reconnects()) +
                                  " time(s) in this session; the daemon's log says when and why)";
      s.info.set_warning(warning);
      EmitWarning(s, warning);
    }
    PauseForStateWritesLocked(s, job);
  }
  if (job.iteration() % s.meta.checkpoint_interval == 0) {
    (void)WriteCheckpoint(s, job);  // failures: NoteCheckpointFailureLocked
    MutexLock lock(mutex());
    PauseForStateWritesLocked(s, job);
  }
}

}  // namespace sltune::server::manager_internal
