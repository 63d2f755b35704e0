// The canvas every picture is drawn on: one font (Hershey simplex, 1 px,
// anti-aliased), white BGR canvases with a title, the greys of frames and grid
// lines, and the encoding to PNG bytes.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace sltune::report {

inline const cv::Scalar kBlack(0, 0, 0), kWhite(255, 255, 255);
inline const cv::Scalar kFrameGrey(190, 190, 190);  // frames, the Pareto front
inline const cv::Scalar kGridGrey(235, 235, 235);   // grid lines at the ticks
inline const cv::Scalar kLabelGrey(70, 70, 70);     // labels of points
inline const cv::Scalar kNoValue(200, 200, 200);    // where a value is missing

// Text in the pictures' font, its baseline at `at`.
void Text(cv::Mat& canvas, const std::string& text, cv::Point at, double scale,
          const cv::Scalar& colour = kBlack);
// Width in pixels of `text` at `scale`.
int TextWidth(const std::string& text, double scale);
// A white BGR canvas with its title drawn at `title_at`.
cv::Mat Canvas(int width, int height, const std::string& title, cv::Point title_at,
               double title_scale);
// A BGR (or grey) image as PNG bytes.
std::string EncodePng(const cv::Mat& image);

}  // namespace sltune::report
