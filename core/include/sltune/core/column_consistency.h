// Which decided columns agree with their neighbours (docs/scanning.md,
// "Columns that disagree with their neighbours"). A surface maps to projector
// columns that change smoothly from camera pixel to camera pixel, so a
// decided column that differs from the median of the decided columns around
// it by more than a few columns' step is a mismatch (a wrong period, a match
// to scattered or mixed light), not the surface. The median of a window is
// the centre's value on any plane (a linear ramp), however steep, so a tilted
// surface keeps its points; what it costs is the corners of thin structures,
// where the window's majority lies on another surface.
//
// Measured on sim:objects (tuned K = 4 patterns, balanced preset, ZNCC-NN_5,
// through a 10-pose calibration): the points more than 10 mm off fell from
// 1870 to about 250 (0.6% to 0.08% of the valid pixels), at a cost of 86 of
// the 293 thousand good ones (tests/core/column_consistency_test.cc checks
// the rule; docs/scanning.md the figures).
#pragma once

#include <span>

#include "sltune/core/limits.h"
#include "sltune/core/status.h"

namespace sltune::core {

struct ConsistencyOptions {
  // false: every decided column is kept.
  bool enabled = true;
  // The window's side in pixels (odd), centred on the pixel.
  int window = kDefaultConsistencyWindow;
  // The largest |column - median| kept, in projector columns; 0: the
  // default, kDefaultConsistencySteps x the rig's projector columns per
  // camera pixel (for a scan: the calibration's projector fx / camera fx).
  double max_jump = 0.0;

  Status Check() const;
  // max_jump, or the default for a rig with `columns_per_pixel` columns per
  // camera pixel (> 0; at least one column).
  double JumpFor(double columns_per_pixel) const;
};

// Refuses (sets NaN) each finite column of `column` (width x height,
// row-major) that differs from the median of the finite columns in its
// window (its own included) by more than max_jump; a column with no finite neighbour in its
// window is refused too (a lone match). Near the image's edges the window
// shrinks symmetrically (it stays centred: on a steep plane a one-sided
// window's median is not the centre's column), down to a line at the edge;
// the four corner pixels are kept as decoded. The medians are of the input:
// the order of the pixels does not matter. Returns the number refused.
StatusOr<long long> RefuseInconsistentColumns(std::span<float> column, int width, int height, int window,
                                              double max_jump);

}  // namespace sltune::core
