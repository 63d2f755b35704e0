// What a rig can do, measured through the Rig interface alone (the engine of
// `sltune rig check RIG`, docs/hardware.md): works for every rig.
#pragma once

#include <string>
#include <vector>

#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::hw {

// Ranges of RigCheckOptions, for callers that check requests before the engine does.
inline constexpr int kMinCheckNoiseFrames = 2;
inline constexpr int kMaxCheckNoiseFrames = core::kMaxPatterns;  // one capture of K = 32
inline constexpr int kMinCheckStride = 2;                        // core::JacobianSpec::stride's range
inline constexpr int kMaxCheckStride = 64;

struct RigCheckOptions {
  std::string owner = "rig-check";  // the rig is acquired under this name and released afterwards
  int noise_frames = 8;     // captures of a mid-grey frame for the noise estimate, [2, 32]
  int stride = 7;           // B the column support is judged against, [2, 64]
  double step = 0.1;        // Jacobian probe step h
  bool measure_support = true;  // false: skip ground truth + Jacobian (the slow part)
  // Ground-truth decoding treats samples at or above this as saturated (core's
  // CodeDecodeOptions::saturation_level); above 1 disables the test (a lossless
  // screen read-back reaches full scale by design).
  double saturation_level = 0.9999;
};

struct RigCheckReport {
  RigDescription description;   // resolution (camera_width x camera_height), bit depth, N
  // Capture rate: patterns per second inside the check's captures (the rig's
  // counters, Rig::capture_stats: the decoding between captures is not counted).
  double capture_rate_hz = 0;
  long long captures = 0;       // patterns captured by the check
  double seconds = 0;           // time inside those captures
  // Projector-camera rigs only (-1 otherwise): the latency measured at set-up.
  int latency_frames = -1;
  // The rig's capture counters over the check (Rig::capture_stats): frames
  // dropped (stale, torn, a failed remote attempt's) and patterns captured again.
  long long dropped_frames = 0;
  long long retried_frames = 0;
  // Levels of a black and a white frame, median over the image, [0, 1] (the
  // median: a projector-camera rig's frame-code strip is neither black nor white).
  double black_level = 0;
  double white_level = 0;
  double contrast = 0;           // white_level - black_level
  double lit_fraction = 0;       // pixels whose white - black exceeds 10% of the full scale
  double saturated_fraction = 0;  // pixels at full scale in the white frame
  // Temporal noise: per-pixel standard deviation over noise_frames captures of
  // mid-grey, median over the image (robust to the frame-code strip, whose
  // pixels change from frame to frame), in [0, 1] units and in camera counts.
  double noise = 0;
  double noise_counts = 0;
  // Strided Jacobian exactness (blur support against B): MeasureColumnSupport
  // of a Jacobian at mid-grey; exact when support < stride.
  bool support_measured = false;
  long long truth_pixels = 0;    // pixels with ground truth (the Jacobian's correspondences)
  int stride = 0;
  int column_support = 0;
  bool jacobian_exact = false;
  // A stride-B probe cannot see wider than B columns: a support that reaches
  // B is measured again with wider strides (core::AcquireJacobianAutoStride,
  // up to kMaxCheckStride). The stride it was finally measured at, and the
  // least stride above the support (0 when it reaches kMaxCheckStride).
  int support_stride = 0;
  int recommended_stride = 0;
  std::vector<std::string> warnings;  // plain-language findings (low contrast, saturation, ...)
  std::string ToString() const;       // a readable multi-line report
};

core::StatusOr<RigCheckReport> CheckRig(Rig& rig, const RigCheckOptions& options = {});

}  // namespace sltune::devices::hw
