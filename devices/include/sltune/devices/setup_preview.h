// The preview of a rig being set up (PreviewRig, `sltune rig preview`): a
// camera frame as a PNG a person can read, saturated pixels marked.
#pragma once

#include <string>

#include "sltune/core/status.h"
#include "sltune/devices/rig.h"

namespace sltune::devices {

// The frame as an 8-bit RGB PNG, one pixel per camera pixel: grey = the
// value (linear, 0 black, full scale white), saturated pixels
// (core::IsSaturated) pure red, pixels with no value (not finite, outside
// [0, 1]) pure blue. INTERNAL if encoding fails; INVALID_ARGUMENT for an
// image whose pixels do not match its size.
core::StatusOr<std::string> PreviewPng(const CameraImage& image);

}  // namespace sltune::devices
