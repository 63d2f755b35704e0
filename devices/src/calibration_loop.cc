#include "sltune/devices/calibration_loop.h"

#include <algorithm>
#include <chrono>
#include <thread>
#include <utility>

#include "sltune/scan/calibration.h"

namespace sltune::devices {
namespace {

bool StopAsked(const CalibrationLoopCallbacks& callbacks) {
  return callbacks.stop && callbacks.stop();
}

void ReportProgress(const CalibrationLoopCallbacks& callbacks, int pose, int poses,
                    std::string_view phase, double wait_s = 0) {
  if (callbacks.progress) callbacks.progress(pose, poses, phase, wait_s);
}

// Waits `seconds` for someone to move the board, in steps short enough to
// notice a stop.
core::Status WaitForTheBoard(double seconds, const CalibrationLoopCallbacks& callbacks) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (StopAsked(callbacks)) return core::FailedPrecondition(callbacks.stopped_message);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return core::Status::Ok();
}

// AssessPose's verdict on a found pose, against the poses kept so far. A
// scripted pose that adds nothing is kept all the same (docs/calibration.md,
// step 4): the scene chose it and an unattended run cannot move the board
// elsewhere, so refusing it only throws away views that average the corners'
// noise; the rule is for live poses, where a person repeats a view by
// accident. The same scripted pose twice (`repeat`) is still refused.
void JudgePose(const std::vector<scan::PoseObservation>& kept,
               const CalibrationLoopOptions& options, const CalibrationPoses& poses, bool repeat,
               PoseOutcome& outcome) {
  auto assessed = scan::AssessPose(kept, outcome.captured.observation, options.capture.board,
                                   poses.camera_size, poses.projector_size, options.contribution);
  if (!assessed.ok()) {
    outcome.accepted = false;
    outcome.reason = assessed.status().message();
    return;
  }
  const bool scripted = outcome.captured.scripted_pose >= 0;
  outcome.accepted = !assessed->adds_nothing || (scripted && !repeat);
  outcome.reason = assessed->adds_nothing && outcome.accepted
                       ? "kept as a scripted pose although it " + assessed->why
                       : assessed->why;
  outcome.assessment = std::move(*assessed);
}

}  // namespace

core::StatusOr<CalibrationPoses> CaptureCalibrationPoses(
    Rig& rig, std::string_view owner, std::vector<scan::PoseObservation> prior,
    const CalibrationLoopOptions& options, const CalibrationLoopCallbacks& callbacks) {
  // The capture checks its own options; bad contribution options would refuse every pose.
  if (core::Status s = options.contribution.Check(); !s.ok())
    return core::InvalidArgument("contribution: " + s.message());
  CalibrationPoses out;
  out.kept = std::move(prior);
  const RigDescription described = rig.Describe();
  out.camera_size = cv::Size(described.camera_width, described.camera_height);
  out.projector_size = cv::Size(described.projector_columns, described.projector_rows);
  const int total = static_cast<int>(options.poses.size());
  std::vector<int> kept_scripted;  // scripted poses kept so far
  for (int i = 0; i < total; ++i) {
    const int scripted = options.poses[static_cast<std::size_t>(i)];
    if (scripted < 0 && i > 0 && options.live_interval_s > 0) {
      ReportProgress(callbacks, i, total, "move the board", options.live_interval_s);
      if (core::Status s = WaitForTheBoard(options.live_interval_s, callbacks); !s.ok()) return s;
    }
    auto captured =
        CaptureCalibrationPose(rig, owner, scripted, options.capture, [&](std::string_view phase) {
          if (StopAsked(callbacks)) return core::FailedPrecondition(callbacks.stopped_message);
          ReportProgress(callbacks, i, total, phase);
          return core::Status::Ok();
        });
    if (!captured.ok())
      return core::Status(captured.status().code(),
                          options.capture_error_prefix + captured.status().message());
    PoseOutcome outcome;
    outcome.index = i;
    outcome.captured = std::move(*captured);
    if (!outcome.captured.found)
      outcome.reason = outcome.captured.failure;
    else
      JudgePose(out.kept, options, out,
                std::find(kept_scripted.begin(), kept_scripted.end(), scripted) != kept_scripted.end(), outcome);
    if (outcome.accepted) {
      out.kept.push_back(outcome.captured.observation);
      if (scripted >= 0) kept_scripted.push_back(scripted);
    }
    if (callbacks.pose) callbacks.pose(outcome);
    out.outcomes.push_back(std::move(outcome));
  }
  return out;
}

core::StatusOr<std::optional<scan::Calibration>> FitCalibration(
    const CalibrationPoses& poses, const CalibrationLoopOptions& options,
    const CalibrationLoopCallbacks& callbacks) {
  if (static_cast<int>(poses.kept.size()) < options.calibration.min_poses)
    return std::optional<scan::Calibration>();
  if (StopAsked(callbacks)) return core::FailedPrecondition(callbacks.stopped_message);
  const int total = static_cast<int>(options.poses.size());
  ReportProgress(callbacks, total, total, "calibrating");
  auto calibration = scan::Calibrate(poses.kept, options.capture.board, poses.camera_size,
                                     poses.projector_size, options.calibration);
  if (!calibration.ok())
    return core::Status(calibration.status().code(),
                        "calibration: " + calibration.status().message());
  return std::optional<scan::Calibration>(std::move(*calibration));
}

core::StatusOr<CalibrationThroughRig> CalibrateThroughRig(
    Rig& rig, std::string_view owner, std::vector<scan::PoseObservation> prior,
    const CalibrationLoopOptions& options, const CalibrationLoopCallbacks& callbacks) {
  CalibrationThroughRig out;
  auto poses = CaptureCalibrationPoses(rig, owner, std::move(prior), options, callbacks);
  if (!poses.ok()) return poses.status();
  out.poses = std::move(*poses);
  auto calibration = FitCalibration(out.poses, options, callbacks);
  if (!calibration.ok()) return calibration.status();
  out.calibration = std::move(*calibration);
  return out;
}

}  // namespace sltune::devices
