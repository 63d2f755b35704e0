// Pictures the CLI writes (`sltune plot`, `sltune demo`), drawn with OpenCV
// and returned as PNG bytes (8-bit colour): the loss curve, the patterns, and
// their magnitude spectra. Only drawing: the numbers come from the daemon.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "sltune/v1/tuner.pb.h"

namespace sltune::client {

// (iteration, value) points, iteration increasing.
using Curve = std::vector<std::pair<int, double>>;

// Training loss against iteration (and, when given, held-out exact fraction
// on a second axis 0..1).
std::string LossCurvePng(const Curve& loss, const Curve& heldout_exact, const std::string& title);
// One panel per pattern: intensity (0..1) against projector column.
std::string PatternsPlotPng(const v1::PatternSet& patterns, const std::string& title);
// One panel per pattern: |DFT| (log scale, DC removed) against frequency in
// cycles per column, 0 .. 0.5 (Nyquist).
std::string SpectraPng(const v1::PatternSet& patterns, const std::string& title);

}  // namespace sltune::client
