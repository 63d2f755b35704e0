// Step 4 of sltune-scanning-report: the depth-error maps of every code and
// decoder, and the cloud previews (sltune::report's canvas, colour scale and swatches).
#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "report.h"
#include "sltune/report/canvas.h"
#include "sltune/report/colour_scale.h"
#include "sltune/report/files.h"
#include "sltune/report/numbers.h"

namespace sltune::scanning_report {
namespace {

// A pixel the simulator does not mark valid (not lit or not seen): darker than
// report::kNoValue, which marks a valid pixel that got no point.
const cv::Scalar kNotScored(60, 60, 60);

const report::ColourScale& ErrorScale() {
  static const report::ColourScale scale{0, kErrorScaleMm, "mm", /*open_top=*/true};
  return scale;
}

cv::Vec3b AsPixel(const cv::Scalar& colour) {
  return cv::Vec3b(static_cast<unsigned char>(colour[0]), static_cast<unsigned char>(colour[1]),
                   static_cast<unsigned char>(colour[2]));
}

// The |depth error| of every pixel of a w x h scan in the error scale's colours.
cv::Mat ErrorImage(const ScanResult& r, int w, int h) {
  const cv::Vec3b not_scored = AsPixel(kNotScored), no_point = AsPixel(report::kNoValue);
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      cv::Vec3b& px = img.at<cv::Vec3b>(y, x);
      if (!r.scored[i])
        px = not_scored;
      else if (!std::isfinite(r.error_mm[i]))
        px = no_point;
      else
        px = ErrorScale().ColourOf(r.error_mm[i]);
    }
  return img;
}

cv::Mat DecodedPng(const std::string& png) {
  return cv::imdecode(
      cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
      cv::IMREAD_COLOR);
}

}  // namespace

void WriteOrExit(const std::filesystem::path& path, const std::string& bytes) {
  Require(report::WriteTextFile(path, bytes), "write");
}

std::string DecoderLabel(const std::string& decoder) {
  if (decoder == "own") return "its own";
  auto spec = core::DecoderSpec::Parse(decoder);  // "zncc" -> ZNCC_1, "zncc-nn5" -> ZNCC-NN_5
  if (!spec.ok()) return decoder;
  return std::string(spec->kind == core::DecoderKind::kZnccNN ? "ZNCC-NN_" : "ZNCC_") +
         std::to_string(spec->neighborhood);
}

void WriteErrorGrid(const std::filesystem::path& path, const std::string& title,
                    const std::vector<Code>& codes, const Scans& scans,
                    const std::vector<std::string>& decoders, int w, int h) {
  const int cw = w / 2, ch = h / 2, left = 130, top = 60, gap = 8, bar_w = 130, bottom = 60,
            caption = 20;
  const int width = left + static_cast<int>(decoders.size()) * (cw + gap) + bar_w;
  const int height = top + static_cast<int>(codes.size()) * (ch + caption + gap) + bottom;
  cv::Mat img = report::Canvas(width, height, title, {10, 24}, 0.6);
  for (std::size_t c = 0; c < decoders.size(); ++c)
    report::Text(img, DecoderLabel(decoders[c]),
                 {left + static_cast<int>(c) * (cw + gap) + cw / 2 - 40, top - 10}, 0.55);
  for (std::size_t r = 0; r < codes.size(); ++r) {
    const int y0 = top + static_cast<int>(r) * (ch + caption + gap);
    report::Text(img, codes[r].name, {8, y0 + ch / 2 + 5}, 0.55);
    for (std::size_t c = 0; c < decoders.size(); ++c) {
      const ScanResult& s = scans.at(codes[r].name).at(decoders[c]);
      cv::Mat cell;
      cv::resize(ErrorImage(s, w, h), cell, cv::Size(cw, ch), 0, 0, cv::INTER_AREA);
      const int x0 = left + static_cast<int>(c) * (cw + gap);
      cell.copyTo(img(cv::Rect(x0, y0, cw, ch)));
      report::Text(img,
                   report::Printed("median %.2f mm, %.0f%% within 1 mm",
                                   s.score.median_abs_error_mm, 100 * s.within_1mm_of_valid()),
                   {x0 + 2, y0 + ch + 15}, 0.42);
    }
  }
  const int bar_height = static_cast<int>(codes.size()) * (ch + caption + gap) - gap - 40;
  report::DrawColourBar(img, ErrorScale(), cv::Rect(width - bar_w + 15, top, 20, bar_height),
                        "|error|");
  const int legend_y = height - bottom + 27;
  report::DrawSwatch(img, {left, legend_y}, report::kNoValue, "valid pixel, no point");
  report::DrawSwatch(img, {left + 230, legend_y}, kNotScored, "not scored (not lit or not seen)");
  WriteOrExit(path, report::EncodePng(img));
}

void WritePreviewGrid(const std::filesystem::path& path, const std::string& title,
                      const std::vector<Code>& codes, const Scans& scans) {
  std::vector<cv::Mat> tiles;
  for (const Code& c : codes) {
    cv::Mat tile = DecodedPng(scans.at(c.name).at("zncc-nn5").preview_png);
    if (tile.empty()) tile = cv::Mat(360, 480, CV_8UC3, cv::Scalar(0, 0, 0));
    tiles.push_back(tile);
  }
  const int tw = tiles[0].cols, th = tiles[0].rows, label = 26, top = 36, gap = 6, per_row = 2;
  const int rows = (static_cast<int>(tiles.size()) + per_row - 1) / per_row;
  cv::Mat img = report::Canvas(per_row * (tw + gap) + gap, top + rows * (th + label + gap), title,
                               {gap, 24}, 0.6);
  for (std::size_t i = 0; i < tiles.size(); ++i) {
    const int x0 = gap + static_cast<int>(i % per_row) * (tw + gap);
    const int y0 = top + static_cast<int>(i / per_row) * (th + label + gap);
    report::Text(img, codes[i].name + " + ZNCC-NN_5", {x0, y0 + 18}, 0.5);
    cv::Mat resized;
    cv::resize(tiles[i], resized, cv::Size(tw, th));
    resized.copyTo(img(cv::Rect(x0, y0 + label, tw, th)));
  }
  WriteOrExit(path, report::EncodePng(img));
}

}  // namespace sltune::scanning_report
