#include "sltune/report/canvas.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace sltune::report {

void Text(cv::Mat& canvas, const std::string& text, cv::Point at, double scale,
          const cv::Scalar& colour) {
  cv::putText(canvas, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

int TextWidth(const std::string& text, double scale) {
  int baseline = 0;
  return cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline).width;
}

cv::Mat Canvas(int width, int height, const std::string& title, cv::Point title_at,
               double title_scale) {
  cv::Mat canvas(height, width, CV_8UC3, kWhite);
  Text(canvas, title, title_at, title_scale);
  return canvas;
}

std::string EncodePng(const cv::Mat& image) {
  std::vector<unsigned char> bytes;
  cv::imencode(".png", image, bytes);
  return std::string(bytes.begin(), bytes.end());
}

}  // namespace sltune::report
