#include "sltune/report/spectrum.h"

#include <cmath>
#include <opencv2/core.hpp>

namespace sltune::report {

std::vector<double> MagnitudeSpectrum(std::span<const float> pattern) {
  const int n = static_cast<int>(pattern.size());
  if (n == 0) return {};
  double mean = 0;
  for (float v : pattern) mean += v;
  mean /= n;
  cv::Mat signal(1, n, CV_64F);
  for (int i = 0; i < n; ++i) signal.at<double>(0, i) = pattern[static_cast<std::size_t>(i)] - mean;
  cv::Mat spectrum;
  cv::dft(signal, spectrum, cv::DFT_COMPLEX_OUTPUT);
  std::vector<double> magnitude(static_cast<std::size_t>(n / 2 + 1));
  for (int f = 0; f <= n / 2; ++f) {
    const cv::Vec2d c = spectrum.at<cv::Vec2d>(0, f);
    magnitude[static_cast<std::size_t>(f)] = std::hypot(c[0], c[1]);
  }
  return magnitude;
}

}  // namespace sltune::report
