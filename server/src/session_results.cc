// A session's results: patterns, decoder weights and checkpoints (session_manager_impl.h).
#include "session_manager_impl.h"

#include <spdlog/spdlog.h>

#include "spec_convert.h"

namespace sltune::server::manager_internal {
// ---------------------------------------------------------------------------
// Results

core::StatusOr<OfflineJob> SessionManagerImpl::RestoreOffline(const SessionMeta& meta, const core::SessionSpec& spec,
                                                              const std::string& bytes) {
  OfflineJob offline;
  offline.system = std::make_unique<OfflineSystem>(meta.projector_columns, meta.camera_width, meta.camera_height);
  auto job = core::TuningJob::Restore(spec, *offline.system, bytes);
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
      last_error = core::FailedPrecondition("checkpoint " + id + " refused: " + offline.status().message());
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

}  // namespace sltune::server::manager_internal
