// The magnitude spectrum a figure of patterns plots (sltune patterns plot's
// spectra, fig9's mean spectrum): one home for the DFT both draw.
#pragma once

#include <span>
#include <vector>

namespace sltune::report {

// |X_f| for f = 0 .. N/2 of one pattern's N values, mean removed (so X_0 is
// 0 up to rounding). Empty for an empty pattern.
std::vector<double> MagnitudeSpectrum(std::span<const float> pattern);

}  // namespace sltune::report
