// Ground truth through any rig: projects the two many-pattern schemes of
// core/ground_truth.h, decodes and cross-validates them. Works through the
// Rig interface only, so it is the same for the virtual rig and real devices.
#pragma once

#include <string_view>

#include "sltune/core/ground_truth.h"
#include "sltune/devices/rig.h"

namespace sltune::devices {

// The rig must be acquired by `owner`. Captures spec's primary and secondary
// pattern sets (in that order, with `options`) and returns the cross-validated
// truth. Along rows (options.axis kRows) spec is for projector_rows values
// (core::GroundTruthSpec::Default(projector_rows)) and GroundTruth::column
// holds each pixel's sub-row projector coordinate.
core::StatusOr<core::GroundTruth> AcquireGroundTruth(Rig& rig, std::string_view owner,
                                                     const core::GroundTruthSpec& spec,
                                                     const CaptureOptions& options = {});

}  // namespace sltune::devices
