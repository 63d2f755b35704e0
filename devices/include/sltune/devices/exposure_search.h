// The exposure assistant (RigExposure with find, `sltune rig exposure RIG
// --auto`): shows white and searches the camera's exposure until the
// projector's white reads kExposureTargetLow..High of full scale (the white
// level, core::FrameStats) with fewer than kExposureMaxSaturated of the
// pixels saturated (sltune/core/setup_limits.h).
//
// The search keeps a bracket: the longest exposure found too dark and the
// shortest found too bright; each step scales the exposure by target / white
// (a linear camera's answer; at most x4 or / 4 per step, and halved while
// saturated pixels hide the true white) and falls back to the bracket's
// geometric middle when that leaves the bracket (a non-linear camera).
#pragma once

#include <string_view>
#include <vector>

#include "sltune/core/frame_stats.h"
#include "sltune/core/status.h"
#include "sltune/devices/rig.h"

namespace sltune::devices {

struct ExposureSearchOptions {
  int max_steps = core::kDefaultExposureSteps;  // grabs, core::kExposureStepsRange
  core::Status Check() const;                   // INVALID_ARGUMENT naming max_steps
};

struct ExposureStep {
  double exposure_us = 0;
  double white_level = 0;
  double saturated_fraction = 0;
};

struct ExposureSearchResult {
  ExposureSetting setting;       // the exposure found, set on the rig, with how to keep it
  core::FrameStats stats;        // the last frame's, at that exposure
  std::vector<ExposureStep> steps;  // every exposure tried, in order
};

// Whether a frame's levels meet the target.
bool ExposureOnTarget(double white_level, double saturated_fraction);

// `rig` acquired by `owner`, with supports_setup_frames and
// supports_exposure. Leaves white shown and the exposure found set. When the
// target cannot be met (the camera's range ends first, or max_steps runs
// out), FAILED_PRECONDITION saying which and the last level read; the rig
// keeps the last exposure tried.
core::StatusOr<ExposureSearchResult> FindExposure(Rig& rig, std::string_view owner,
                                                  const ExposureSearchOptions& options = {});

}  // namespace sltune::devices
