// ParallelFor: cv::parallel_for_ whose body runs with denormals flushed
// (float_environment.h) on whichever thread runs it: OpenCV's workers are not
// ours, so their start cannot be hooked, and a library call must not depend on
// how its caller's threads were made. Every parallel loop of core and devices
// goes through it. The cost is two MXCSR writes per chunk.
#pragma once

#include <opencv2/core/utility.hpp>
#include <utility>

#include "sltune/core/float_environment.h"

namespace sltune::core {

template <typename Body>
void ParallelFor(const cv::Range& range, Body&& body, double nstripes = -1.0) {
  cv::parallel_for_(
      range,
      [&body](const cv::Range& chunk) {
        const ScopedDenormalFlush flush;
        body(chunk);
      },
      nstripes);
}

}  // namespace sltune::core
