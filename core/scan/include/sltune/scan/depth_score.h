// A scan's depth scored against a true depth (the virtual rig's,
// sim::TruthOf(rig).depth where it marks the pixel valid): the figures of
// docs/scanning.md and `sltune scan --score`.
#pragma once

#include <vector>

namespace sltune::scan {

struct DepthScore {
  long long valid_pixels = 0;        // with a true depth (finite)
  long long scanned = 0;             // of those, with a scanned depth (finite)
  double median_abs_error_mm = 0;    // over `scanned`; 0 when none
  double within_1mm = 0;             // fraction of `scanned` with |error| <= 1 mm
  double within_half_percent = 0;    // fraction of `scanned` with |error| <= 0.5% of the true depth
  long long beyond_10mm = 0;         // of `scanned`, with |error| > 10 mm
  // Pixels with a scanned depth but no true one: on the virtual rig, points
  // on pixels the projector never lit (shadows, outside its frame).
  long long points_off_truth = 0;
};

// `depth` and `truth` in metres, one per pixel, NaN = none; sizes must match
// (else an empty score).
DepthScore ScoreDepth(const std::vector<float>& depth, const std::vector<float>& truth);

}  // namespace sltune::scan
