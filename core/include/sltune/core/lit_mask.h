// Which camera pixels the projector lit (docs/scanning.md, "Pixels the
// projector never lit"): from a black and a white frame captured with a scan,
// a pixel is lit when its white - black contrast clears a threshold set by
// the rig's own noise and levels, measured in those two frames:
//
//   threshold = max(noise_sigmas * sqrt(2) * noise, min_contrast_fraction * contrast)
//
// noise: the camera noise at the black level (measured from the black frame,
// or given, e.g. `sltune rig check`'s figure), never below the camera's
// quantisation (one level / sqrt(12)); contrast: the rig's lit contrast, the
// median white - black over the pixels above the noise term. The noise term
// rejects pixels with no light at all; the contrast term the pixels that only
// indirect light reaches (interreflections put a fraction of the nearby
// contrast into a shadow). A pixel that is not lit is never decided: the
// decoder would match its noise or its scattered light to some column.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "sltune/core/limits.h"
#include "sltune/core/status.h"

namespace sltune::core {

struct LitOptions {
  // false: no black and white frames are captured and every pixel counts as lit.
  bool enabled = true;
  // White - black must exceed this many standard deviations of a difference
  // of two noisy frames (sqrt(2) x the noise).
  double noise_sigmas = kDefaultLitNoiseSigmas;  // ranges and defaults: limits.h
  // ... and this fraction of the rig's lit contrast. 0.25: on the real-like
  // virtual rig (10 % of the light scattered) it leaves 2 in 10 of the
  // shadowed pixels, all at a shadow's blurred edge, and no lit one; on the
  // default rig it costs 0.5 % of the lit pixels (dark, grazing surfaces).
  double min_contrast_fraction = kDefaultLitContrastFraction;
  // The camera noise at the black level, [0, 1] units; 0: measured from the
  // black frame (robust spread of neighbouring pixels' differences).
  double noise = 0.0;

  Status Check() const;
};

// What MeasureLit found: the mask and the levels that set its threshold.
struct LitMeasurement {
  std::vector<std::uint8_t> lit;  // per pixel, row-major: 1 = lit
  double noise = 0;               // the noise used, [0, 1] units
  bool noise_measured = false;    // true: from the black frame, false: given
  double contrast = 0;            // the rig's lit contrast (median over the pixels above the noise term)
  double threshold = 0;           // the white - black a pixel had to exceed
  long long unlit = 0;            // pixels not lit (NaN frames included)
};

// `black` and `white`: width x height frames, row-major, in [0, 1] (NaN: not
// lit). camera_bits in [0, 32]: the camera's bit depth, for the quantisation
// floor of the noise (0 = no floor).
StatusOr<LitMeasurement> MeasureLit(std::span<const float> black, std::span<const float> white, int width,
                                    int height, int camera_bits, const LitOptions& options);

// The noise of a frame from its neighbouring pixels (horizontal pairs): 1.4826
// x the median absolute deviation of their differences, / sqrt(2). Texture
// raises it (a conservative threshold); NaN pixels are skipped; 0 for a
// frame with no finite pair.
double FrameNoise(std::span<const float> frame, int width, int height);

}  // namespace sltune::core
