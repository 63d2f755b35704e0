// Every limit of setting a rig up (issue 29: the frames a rig shows while
// someone aims, focuses and exposes it, the preview's statistics and the
// exposure search), each in one named constant. The device layer
// (sltune/devices/setup_frame.h, exposure_search.h), the daemon (ShowOnRig,
// PreviewRig, RigExposure) and the CLI's help text all read them here.
//
// Header-only, like limits.h: the clients include it through sltune::base.
#pragma once

#include "sltune/core/limits.h"

namespace sltune::core {

// ---- set-up frames (devices::SetupFrame) -------------------------------------
inline constexpr RealRange kSetupGrayLevelRange = Closed(0, 1);  // "gray LEVEL", of full scale
inline constexpr int kDefaultCheckerSquare = 64;                  // projector pixels
inline constexpr IntRange kCheckerSquareRange{2, 1024};
// Stripes of "columns"/"rows" frames, projector pixels wide; 0 = a ramp instead.
inline constexpr IntRange kStripeWidthRange{0, 1024};

// ---- holding a frame on a rig (ShowOnRig) ------------------------------------
inline constexpr double kDefaultShowTimeoutS = 600;  // a frame stays up this long unless stopped
inline constexpr RealRange kShowTimeoutRange = OpenClosed(0, 3600);
// Shows at once in one daemon (each holds a rig and a thread waiting for its end).
inline constexpr int kMaxConcurrentShows = 4;

// ---- preview statistics (core::FrameStats) -----------------------------------
inline constexpr int kFrameHistogramBins = 64;  // equal bins over [0, 1] of full scale
inline constexpr double kBlackPercentile = 0.01;  // black level: the 1st percentile
inline constexpr double kWhitePercentile = 0.99;  // white level: the 99th percentile
// A pixel is lit when it exceeds the black level by this fraction of
// (white - black); the focus measure is taken over the lit pixels and their
// neighbours (edges have a dark side).
inline constexpr double kLitThreshold = 0.1;

// ---- the exposure search (devices::FindExposure) -----------------------------
// The projector's white should read 80-90 % of full scale (white level, the
// 99th percentile) with under 0.1 % of the pixels saturated.
inline constexpr double kExposureTargetLow = 0.80;
inline constexpr double kExposureTargetHigh = 0.90;
inline constexpr double kExposureMaxSaturated = 0.001;
inline constexpr int kDefaultExposureSteps = 16;
inline constexpr IntRange kExposureStepsRange{1, 40};
// Any exposure a client sets: microseconds, positive and finite; the camera's
// own range is checked next (devices::Rig::SetExposure).
inline constexpr RealRange kExposureUsRange = OpenClosed(0, 1e9);

}  // namespace sltune::core
