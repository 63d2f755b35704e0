// A session's results: patterns, decoder weights and checkpoints (session_manager_impl.h).
#include <spdlog/spdlog.h>

#include "session_manager_impl.h"
#include "shown.h"
#include "spec_convert.h"

namespace sltune::server::manager_internal {
// ---------------------------------------------------------------------------
// Results

core::StatusOr<OfflineJob> SessionManagerImpl::RestoreOffline(const SessionMeta& meta,
                                                              const core::SessionSpec& spec,
                                                              const std::string& bytes) {
  OfflineJob offline;
  offline.system = std::make_unique<OfflineSystem>(meta.projector_columns, meta.camera_width,
                                                   meta.camera_height);
  auto job = core::TuningJob::Restore(spec, *offline.system, bytes);
  if (!job.ok()) return job.status();
  offline.job = std::move(*job);
  return offline;
}

core::StatusOr<SessionResult> SessionManagerImpl::LoadResult(const v1::GetResultRequest& request) {
  SessionMeta meta;
  core::SessionSpec spec;
  std::vector<v1::CheckpointInfo> checkpoints;
  fs::path dir;
  {
    MutexLock lock(mutex());
    auto found = RequireLocked(request.session_id());
    if (!found.ok()) return found.status();
    const Session& s = **found;
    if (request.checkpoint_id().empty() && s.patterns && s.decoder)
      return SessionResult{*s.patterns, *s.decoder, s.snapshot_iteration, "", s.meta.rig};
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
    for (auto it = checkpoints.rbegin(); it != checkpoints.rend(); ++it)
      candidates.push_back(it->checkpoint_id());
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
      last_error =
          core::FailedPrecondition("checkpoint " + id + " refused: " + offline.status().message());
      if (!request.checkpoint_id().empty()) return last_error;
      continue;
    }
    return SessionResult{offline->job->patterns(), offline->job->decoder(),
                         offline->job->iteration(), id, meta.rig};
  }
  return last_error.ok()
             ? core::FailedPrecondition("session " + meta.id + " has no readable checkpoint")
             : last_error;
}

core::StatusOr<v1::PatternSet> SessionManagerImpl::GetPatterns(
    const v1::GetResultRequest& request) {
  auto result = LoadResult(request);
  if (!result.ok()) return result.status();
  return PatternsOfResult(request, *result);
}

core::StatusOr<v1::DecoderWeights> SessionManagerImpl::GetDecoder(
    const v1::GetResultRequest& request) {
  auto result = LoadResult(request);
  if (!result.ok()) return result.status();
  return DecoderOfResult(request, *result);
}

core::StatusOr<v1::ListCheckpointsResponse> SessionManagerImpl::ListCheckpoints(
    const std::string& id) {
  MutexLock lock(mutex());
  auto found = RequireLocked(id);
  if (!found.ok()) return found.status();
  v1::ListCheckpointsResponse out;
  for (auto& info : (*found)->store->ListCheckpoints()) *out.add_checkpoints() = std::move(info);
  return out;
}

// ---------------------------------------------------------------------------
// Warm starts

core::StatusOr<SessionManagerImpl::WarmStartCheckpoint> SessionManagerImpl::MakeWarmStart(
    const v1::WarmStart& warm, const core::SessionSpec& spec, const v1::RigInfo& rig) {
  if (warm.has_decoder())
    SLTUNE_RETURN_IF_ERROR(
        CheckDecoderRequest("warm_start.decoder", warm.decoder(), DecoderUse::kWarmStart));
  const v1::PatternSource& from = warm.patterns();
  if (from.source_case() == v1::PatternSource::SOURCE_NOT_SET)
    return core::InvalidArgument(
        "warm_start.patterns: one of patterns, session or code is required");
  // The patterns' session and its decoder: one read of its result.
  ResultSource results([this](const v1::GetResultRequest& request) { return LoadResult(request); });
  auto patterns = ResolvePatterns(from, rig.projector_columns(), results);
  if (!patterns.ok()) return WithPrefix(patterns.status(), "warm_start.");
  const int k = patterns->patterns.num_patterns();
  if (k != spec.num_patterns)
    return core::InvalidArgument("warm_start.patterns: they are K = " + std::to_string(k) +
                                 " patterns, but spec.num_patterns is " +
                                 std::to_string(spec.num_patterns) +
                                 " (4 unless set): give spec.num_patterns = " + std::to_string(k));
  std::string source = from.has_session()
                           ? "session " + from.session().session_id() +
                                 (from.session().checkpoint_id().empty()
                                      ? ""
                                      : " checkpoint " + from.session().checkpoint_id())
                       : from.has_code() ? "code " + from.code()
                                         : std::string("a pattern set sent by value");
  // The decoder: given, else the patterns' session's own, else untrained.
  std::vector<float> params;
  const std::string wanted = spec.decoder.ToString();
  auto take = [&](core::StatusOr<core::Decoder> decoder, const std::string& what) -> core::Status {
    if (!decoder.ok()) return decoder.status();
    if (decoder->spec().ToString() != wanted)
      return core::InvalidArgument(what + " is " + decoder->spec().ToString() +
                                   ", but spec.decoder is " + wanted +
                                   ": set spec.decoder to it, or give another warm_start.decoder");
    params.assign(decoder->params().begin(), decoder->params().end());
    return core::Status::Ok();
  };
  if (warm.has_decoder()) {
    auto decoder = ResolveDecoder(warm.decoder(), k, results);
    if (!decoder.ok()) return WithPrefix(decoder.status(), "warm_start.");
    SLTUNE_RETURN_IF_ERROR(take(std::move(decoder), "warm_start.decoder"));
  } else if (from.has_session()) {
    auto weights = results.Decoder(from.session());
    if (!weights.ok()) return WithPrefix(weights.status(), "warm_start.patterns.session: ");
    SLTUNE_RETURN_IF_ERROR(
        take(FromProto(*weights, k, "warm_start.patterns.session"),
             "warm_start: session " + Shown(from.session().session_id()) + "'s decoder"));
    source += " with its decoder";
  }
  OfflineSystem system(rig.projector_columns(), rig.camera_width(), rig.camera_height());
  auto job = core::TuningJob::Create(spec, system);
  if (!job.ok()) return job.status();
  SLTUNE_RETURN_IF_ERROR((*job)->StartFrom(patterns->patterns, params));
  return WarmStartCheckpoint{(*job)->Checkpoint(), source};
}

}  // namespace sltune::server::manager_internal
