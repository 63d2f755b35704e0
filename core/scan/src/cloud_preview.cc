// RenderCloudPreview: an oblique, depth-coloured, z-buffered view of a cloud.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "depth_map_check.h"
#include "sltune/core/quantile.h"
#include "sltune/core/range_check.h"
#include "sltune/scan/scan_outputs.h"

namespace sltune::scan {

namespace {

const cv::Scalar kPreviewBackground(24, 24, 24);
const cv::Scalar kPreviewText(235, 235, 235);

// The value at fraction `q` of `values` (reordered).
float Percentile(std::vector<float>& values, double q) { return core::QuantileInPlace(std::span<float>(values), q); }

core::StatusOr<std::string> EncodePreviewPng(const cv::Mat& image) {
  std::vector<unsigned char> bytes;
  try {
    if (!cv::imencode(".png", image, bytes)) return core::Internal("PNG encoding of the preview failed");
  } catch (const cv::Exception& e) {
    return core::Internal(std::string("PNG encoding of the preview failed: ") + e.what());
  }
  return std::string(bytes.begin(), bytes.end());
}

void PutLabel(cv::Mat* image, const std::string& text, int line) {
  cv::putText(*image, text, cv::Point(8, 18 + 18 * line), cv::FONT_HERSHEY_SIMPLEX, 0.45, kPreviewText, 1, cv::LINE_AA);
}

std::string Metres(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3f", value);
  return buffer;
}

// Where the cloud, the labels and the colour bar go. A preview large enough
// for them keeps a band on top for the labels and a margin on the right for
// the bar, so that no point covers them; a small one (a thumbnail) is all cloud.
struct PreviewLayout {
  cv::Rect cloud;
  bool decorated = false;
  cv::Rect bar;  // the colour bar, near (red) at the top
};

PreviewLayout LayOutPreview(cv::Size size) {
  constexpr int kBand = 44, kMargin = 92, kBarWidth = 14;
  PreviewLayout layout;
  layout.decorated = size.width >= 4 * kMargin && size.height >= 3 * kBand;
  if (!layout.decorated) {
    layout.cloud = cv::Rect(0, 0, size.width, size.height);
    return layout;
  }
  layout.cloud = cv::Rect(0, kBand, size.width - kMargin, size.height - kBand);
  layout.bar = cv::Rect(size.width - kMargin + 10, kBand + 16, kBarWidth, size.height - kBand - 32);
  return layout;
}

// The colour bar: TURBO from near (top, red) to far (bottom, blue), its ends
// and middle labelled in metres; colours beyond the ends are clipped to them.
void DrawDepthBar(cv::Mat* image, const cv::Rect& bar, const cv::Mat& lut, float near_z, float far_z) {
  for (int y = 0; y < bar.height; ++y) {
    const double shade = 1.0 - static_cast<double>(y) / std::max(1, bar.height - 1);
    const cv::Vec3b colour = lut.at<cv::Vec3b>(0, static_cast<int>(std::lround(shade * 255.0)));
    cv::line(*image, {bar.x, bar.y + y}, {bar.x + bar.width - 1, bar.y + y}, cv::Scalar(colour[0], colour[1], colour[2]));
  }
  cv::rectangle(*image, bar, kPreviewText, 1);
  const auto label = [&](const std::string& text, int y) {
    cv::putText(*image, text, cv::Point(bar.x + bar.width + 4, y), cv::FONT_HERSHEY_SIMPLEX, 0.4, kPreviewText, 1,
                cv::LINE_AA);
  };
  cv::putText(*image, "z (m)", cv::Point(bar.x - 6, bar.y - 6), cv::FONT_HERSHEY_SIMPLEX, 0.4, kPreviewText, 1,
              cv::LINE_AA);
  label(Metres(near_z), bar.y + 5);
  label(Metres(0.5 * (near_z + far_z)), bar.y + bar.height / 2 + 4);
  label(Metres(far_z), bar.y + bar.height);
}

}  // namespace

core::StatusOr<std::string> RenderCloudPreview(const DepthMap& map, cv::Size size) {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("preview width", size.width, kPreviewSideRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("preview height", size.height, kPreviewSideRange));
  SLTUNE_RETURN_IF_ERROR(internal::CheckDepthMap(map));
  cv::Mat image(size, CV_8UC3, kPreviewBackground);
  const PreviewLayout layout = LayOutPreview(size);
  const cv::Rect& area = layout.cloud;
  const std::size_t n = map.points.size();
  if (n == 0) {
    PutLabel(&image, "no points", 0);
    return EncodePreviewPng(image);
  }

  // Orbit about the median point (per axis: robust to stray points).
  std::vector<float> scratch(n);
  float median[3];
  for (int axis = 0; axis < 3; ++axis) {
    for (std::size_t i = 0; i < n; ++i)
      scratch[i] = axis == 0 ? map.points[i].x : axis == 1 ? map.points[i].y : map.points[i].z;
    median[axis] = Percentile(scratch, 0.5);
  }
  const double yaw = kPreviewYawDeg * std::numbers::pi / 180.0;
  const double pitch = kPreviewPitchDeg * std::numbers::pi / 180.0;
  const cv::Matx33d about_y(std::cos(yaw), 0, std::sin(yaw), 0, 1, 0, -std::sin(yaw), 0, std::cos(yaw));
  const cv::Matx33d about_x(1, 0, 0, 0, std::cos(pitch), -std::sin(pitch), 0, std::sin(pitch), std::cos(pitch));
  const cv::Matx33d view = about_x * about_y;
  std::vector<cv::Vec3f> viewed(n);
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Vec3d p(map.points[i].x - median[0], map.points[i].y - median[1], map.points[i].z - median[2]);
    viewed[i] = cv::Vec3f(view * p);
  }

  // Orthographic fit of the 1st-99th percentiles into 90% of the image.
  float low[2], high[2];
  for (int axis = 0; axis < 2; ++axis) {
    for (std::size_t i = 0; i < n; ++i) scratch[i] = viewed[i][axis];
    low[axis] = Percentile(scratch, 0.01);
    high[axis] = Percentile(scratch, 0.99);
  }
  const double extent_x = std::max<double>(high[0] - low[0], 1e-6);
  const double extent_y = std::max<double>(high[1] - low[1], 1e-6);
  const double scale = 0.9 * std::min(area.width / extent_x, area.height / extent_y);
  const double centre_x = 0.5 * (low[0] + high[0]), centre_y = 0.5 * (low[1] + high[1]);
  // Splats about as wide as the points' spacing on screen, so surfaces close.
  const double spacing = std::sqrt(extent_x * extent_y * scale * scale / static_cast<double>(n));
  const int half = std::clamp(static_cast<int>(std::lround(0.5 * spacing)), 0, 3);

  // Colour: camera z over its 2nd-98th percentiles, near = red (TURBO's top).
  for (std::size_t i = 0; i < n; ++i) scratch[i] = map.points[i].z;
  const float near_z = Percentile(scratch, 0.02), far_z = Percentile(scratch, 0.98);
  cv::Mat ramp(1, 256, CV_8UC1), lut;
  for (int i = 0; i < 256; ++i) ramp.at<uchar>(0, i) = static_cast<uchar>(i);
  cv::applyColorMap(ramp, lut, cv::COLORMAP_TURBO);
  const double z_span = std::max<double>(far_z - near_z, 1e-9);

  // Screen coordinates are the cloud area's; nothing is drawn outside it.
  cv::Mat cloud_image = image(area);
  cv::Mat depth_buffer(area.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  for (std::size_t i = 0; i < n; ++i) {
    const double screen_x = (viewed[i][0] - centre_x) * scale + 0.5 * area.width;
    const double screen_y = (viewed[i][1] - centre_y) * scale + 0.5 * area.height;
    // Far outliers (beyond the percentiles) may land anywhere: skip those off
    // screen before the integer conversion could overflow.
    if (!(screen_x > -1.0 - half && screen_x < area.width + half && screen_y > -1.0 - half &&
          screen_y < area.height + half))
      continue;
    const int cx = static_cast<int>(std::lround(screen_x)), cy = static_cast<int>(std::lround(screen_y));
    const double shade = std::clamp((far_z - map.points[i].z) / z_span, 0.0, 1.0);
    const cv::Vec3b colour = lut.at<cv::Vec3b>(0, static_cast<int>(std::lround(shade * 255.0)));
    for (int y = std::max(0, cy - half); y <= std::min(area.height - 1, cy + half); ++y) {
      float* depth_row = depth_buffer.ptr<float>(y);
      cv::Vec3b* image_row = cloud_image.ptr<cv::Vec3b>(y);
      for (int x = std::max(0, cx - half); x <= std::min(area.width - 1, cx + half); ++x) {
        if (viewed[i][2] >= depth_row[x]) continue;  // something nearer is there
        depth_row[x] = viewed[i][2];
        image_row[x] = colour;
      }
    }
  }
  PutLabel(&image, std::to_string(n) + " points", 0);
  if (layout.decorated) {
    PutLabel(&image, "colour: camera z, " + Metres(near_z) + " - " + Metres(far_z) + " m (2-98 %, clipped)", 1);
    DrawDepthBar(&image, layout.bar, lut, near_z, far_z);
  } else {
    PutLabel(&image, "z " + Metres(near_z) + " (red) - " + Metres(far_z) + " m (blue)", 1);
  }
  return EncodePreviewPng(image);
}

}  // namespace sltune::scan
