// The preview PNG of a set-up frame (sltune/devices/setup_preview.h).
#include "sltune/devices/setup_preview.h"

#include <cmath>
#include <exception>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "sltune/core/frame_stats.h"

namespace sltune::devices {

core::StatusOr<std::string> PreviewPng(const CameraImage& image) {
  if (image.width < 1 || image.height < 1 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height))
    return core::InvalidArgument("preview: " + std::to_string(image.pixels.size()) + " pixels for a " +
                                 std::to_string(image.width) + " x " + std::to_string(image.height) + " frame");
  try {
    cv::Mat bgr(image.height, image.width, CV_8UC3);
    for (int y = 0; y < image.height; ++y) {
      auto* row = bgr.ptr<cv::Vec3b>(y);
      for (int x = 0; x < image.width; ++x) {
        const float v = image.pixels[static_cast<std::size_t>(y) * image.width + x];
        if (!(v >= 0.0f && v <= 1.0f)) {
          row[x] = cv::Vec3b(255, 0, 0);  // no value: blue (OpenCV's order is B, G, R)
        } else if (core::IsSaturated(v, image.bit_depth)) {
          row[x] = cv::Vec3b(0, 0, 255);  // saturated: red
        } else {
          const auto g = static_cast<std::uint8_t>(std::lround(v * 255.0f));
          row[x] = cv::Vec3b(g, g, g);
        }
      }
    }
    std::vector<std::uint8_t> bytes;
    if (!cv::imencode(".png", bgr, bytes)) return core::Internal("preview: PNG encoding failed");
    return std::string(bytes.begin(), bytes.end());
  } catch (const std::exception& e) {  // OpenCV or allocation failures
    return core::Internal(std::string("preview: PNG encoding failed: ") + e.what());
  }
}

}  // namespace sltune::devices
