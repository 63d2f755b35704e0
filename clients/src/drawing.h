// Drawing helpers of the CLI's pictures: the session figures (figures.cc) and
// the sweep report's plots (sweep_report.cc) draw with these, so both look alike
// and the font, canvas and PNG encoding are written once.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace sltune::client::drawing {

inline const cv::Scalar kBlack(0, 0, 0), kWhite(255, 255, 255);

// Text in the pictures' font (Hershey simplex, 1 px, anti-aliased), its baseline at `at`.
inline void Text(cv::Mat& canvas, const std::string& text, cv::Point at, double scale,
                 const cv::Scalar& colour = kBlack) {
  cv::putText(canvas, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

// A white BGR canvas with its title drawn at `title_at`.
inline cv::Mat Canvas(int width, int height, const std::string& title, cv::Point title_at,
                      double title_scale) {
  cv::Mat canvas(height, width, CV_8UC3, kWhite);
  Text(canvas, title, title_at, title_scale);
  return canvas;
}

// A BGR image as PNG bytes.
inline std::string EncodePng(const cv::Mat& image) {
  std::vector<unsigned char> bytes;
  cv::imencode(".png", image, bytes);
  return std::string(bytes.begin(), bytes.end());
}

}  // namespace sltune::client::drawing
