// sltune-setup-preview: the preview figure of docs/hardware.md (set-up step 5):
// what `sltune rig preview` shows of the virtual rig `sim:board` under a
// checker of 32-pixel squares, at an exposure long enough that part of the
// board saturates. The same library calls as the daemon's PreviewRig
// (devices::Rig::Show/Grab, core::ComputeFrameStats, devices::PreviewPng),
// laid out with a title, the frame, its histogram and the colour key.
//
// Usage: sltune-setup-preview [--out PATH] (default docs/hardware/preview_sim_board.png)
#include <algorithm>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "require.h"
#include "sltune/core/frame_stats.h"
#include "sltune/core/setup_limits.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/setup_frame.h"
#include "sltune/devices/setup_preview.h"
#include "sltune/report/canvas.h"
#include "sltune/report/files.h"
#include "sltune/report/numbers.h"

namespace {

using namespace sltune;
using report::Printed;

constexpr double kExposureUs = 16000;  // 1.6 x the scene's: the brightest squares saturate
constexpr int kSquare = 32;

// The histogram: bars over [0, 1] of full scale, counts on a linear axis.
void DrawHistogram(cv::Mat& canvas, cv::Rect box, const core::FrameStats& stats) {
  cv::rectangle(canvas, box, report::kFrameGrey);
  const auto most = *std::max_element(stats.histogram.begin(), stats.histogram.end());
  const int bins = static_cast<int>(stats.histogram.size());
  for (int b = 0; b < bins; ++b) {
    const double h = most > 0 ? static_cast<double>(stats.histogram[b]) / static_cast<double>(most) : 0.0;
    const int x0 = box.x + b * box.width / bins, x1 = box.x + (b + 1) * box.width / bins - 1;
    const int top = box.y + box.height - static_cast<int>(h * (box.height - 2));
    const bool last = b == bins - 1;  // holds the saturated pixels
    cv::rectangle(canvas, cv::Point(x0, top), cv::Point(x1, box.y + box.height - 1),
                  last ? cv::Scalar(0, 0, 255) : cv::Scalar(90, 90, 90), cv::FILLED);
  }
  for (int pct = 0; pct <= 100; pct += 25) {
    const int x = box.x + pct * box.width / 100;
    cv::line(canvas, {x, box.y + box.height}, {x, box.y + box.height + 4}, report::kBlack);
    const std::string label = std::to_string(pct);
    report::Text(canvas, label, {x - report::TextWidth(label, 0.4) / 2, box.y + box.height + 18}, 0.4);
  }
  report::Text(canvas, "value, % of full scale", {box.x + box.width / 2 - 70, box.y + box.height + 36}, 0.45);
  report::Text(canvas, Printed("pixels per bin (%d bins), max %lld", bins, static_cast<long long>(most)),
               {box.x, box.y - 8}, 0.45);
  // The black and white levels as marks on the axis.
  for (const auto& [level, name] : {std::pair{stats.black_level, "black"}, std::pair{stats.white_level, "white"}}) {
    const int x = box.x + static_cast<int>(level * box.width);
    cv::line(canvas, {x, box.y}, {x, box.y + box.height}, cv::Scalar(200, 120, 0), 1);
    report::Text(canvas, name, {std::min(x + 3, box.x + box.width - 40), box.y + 14}, 0.4, cv::Scalar(200, 120, 0));
  }
}

// The colour key: the grey ramp of values and the two marker colours.
void DrawKey(cv::Mat& canvas, cv::Point at) {
  const int width = 200, height = 14;
  for (int x = 0; x < width; ++x) {
    const int g = x * 255 / (width - 1);
    cv::line(canvas, {at.x + x, at.y}, {at.x + x, at.y + height}, cv::Scalar(g, g, g));
  }
  cv::rectangle(canvas, cv::Rect(at.x, at.y, width, height + 1), report::kFrameGrey);
  report::Text(canvas, "0", {at.x - 4, at.y + height + 16}, 0.4);
  report::Text(canvas, "100 % of full scale", {at.x + width - 70, at.y + height + 16}, 0.4);
  cv::rectangle(canvas, cv::Rect(at.x, at.y + 40, 14, 14), cv::Scalar(0, 0, 255), cv::FILLED);
  report::Text(canvas, "saturated (at full scale)", {at.x + 22, at.y + 52}, 0.45);
  cv::rectangle(canvas, cv::Rect(at.x, at.y + 64, 14, 14), cv::Scalar(255, 0, 0), cv::FILLED);
  report::Text(canvas, "no value (not finite)", {at.x + 22, at.y + 76}, 0.45);
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "docs/hardware/preview_sim_board.png";
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
      out = argv[++i];
    } else {
      std::cerr << "usage: sltune-setup-preview [--out PATH]\n";
      return 1;
    }
  }
  auto rig = tools::Require(devices::CreateRig("sim:board"), "opening sim:board");
  tools::Require(rig->Acquire("setup-preview"), "acquiring the rig");
  devices::SetupFrame checker;
  checker.kind = devices::SetupFrameKind::kChecker;
  checker.square = kSquare;
  tools::Require(rig->SetExposure("setup-preview", kExposureUs), "setting the exposure");
  tools::Require(rig->Show("setup-preview", checker), "showing the checker");
  const devices::CameraImage image = tools::Require(rig->Grab("setup-preview"), "grabbing");
  const core::FrameStats stats =
      tools::Require(core::ComputeFrameStats(image.width, image.height, image.bit_depth, image.pixels), "statistics");
  const std::string png = tools::Require(devices::PreviewPng(image), "the preview PNG");
  const cv::Mat frame = cv::imdecode(std::vector<std::uint8_t>(png.begin(), png.end()), cv::IMREAD_COLOR);

  const int margin = 20, top = 70, panel = 360;
  cv::Mat canvas = report::Canvas(margin * 3 + frame.cols + panel, top + frame.rows + margin,
                                  "sltune rig preview sim:board: checker of 32 px squares, exposure " + report::Printed("%.0f", kExposureUs) + " us",
                                  {margin, 32}, 0.7);
  frame.copyTo(canvas(cv::Rect(margin, top, frame.cols, frame.rows)));
  report::Text(canvas, Printed("camera frame, %d x %d, %d bit", image.width, image.height, image.bit_depth),
               {margin, top - 6}, 0.45);
  const int px = margin * 2 + frame.cols;
  DrawHistogram(canvas, cv::Rect(px, top + 20, panel - 10, 150), stats);
  int y = top + 240;
  auto line = [&](const std::string& text) {
    report::Text(canvas, text, {px, y}, 0.45);
    y += 20;
  };
  line(Printed("black level %.1f %%, white level %.1f %%", 100 * stats.black_level, 100 * stats.white_level));
  line("(1st and 99th percentiles, % of full scale)");
  line(Printed("saturated %.2f %% of the pixels, lit %.1f %%", 100 * stats.saturated_fraction, 100 * stats.lit_fraction));
  line(Printed("focus %.4g (variance of the Laplacian", stats.focus));
  line("over the lit area, (full scale)^2)");
  DrawKey(canvas, {px, y + 10});
  tools::Require(report::WriteTextFile(out, report::EncodePng(canvas)), "writing " + out);
  std::cout << "wrote " << out << ": white " << stats.white_level << ", saturated " << stats.saturated_fraction
            << ", focus " << stats.focus << "\n";
  return 0;
}
