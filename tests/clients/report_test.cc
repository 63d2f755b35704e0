// sltune::report: axes, ticks, ranges, the palette, markdown tables, numbers,
// machine facts, files, the line plot and the colour scale.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <vector>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sltune/report/axes.h"
#include "sltune/report/canvas.h"
#include "sltune/report/colour_scale.h"
#include "sltune/report/files.h"
#include "sltune/report/line_plot.h"
#include "sltune/report/machine.h"
#include "sltune/report/markdown.h"
#include "sltune/report/numbers.h"
#include "sltune/report/palette.h"
#include "sltune/report/spectrum.h"
#include "sltune/report/value_map.h"

namespace sltune::report {
namespace {

// A cosine of 8 cycles over 64 columns on an offset: all its energy in bin 8
// (|X_8| = N/2 of its amplitude), the offset removed, nothing elsewhere.
TEST(ReportSpectrumTest, ACosineIsOneBinAndTheMeanIsRemoved) {
  std::vector<float> pattern(64);
  for (int i = 0; i < 64; ++i)
    pattern[static_cast<std::size_t>(i)] = 0.5f + 0.25f * static_cast<float>(std::cos(2 * std::numbers::pi * 8 * i / 64));
  const std::vector<double> magnitude = MagnitudeSpectrum(pattern);
  ASSERT_EQ(magnitude.size(), 33u);
  for (std::size_t f = 0; f < magnitude.size(); ++f)
    EXPECT_NEAR(magnitude[f], f == 8 ? 0.25 * 32 : 0.0, 1e-5) << f;
  EXPECT_TRUE(MagnitudeSpectrum(std::vector<float>{}).empty());
  EXPECT_EQ(MagnitudeSpectrum(std::vector<float>{1.0f}), std::vector<double>{0.0});
}

// A map picture: its pixels 1:1 below the title in the scale's colours, no
// value in kNoValue, and a size that does not match its values refused.
TEST(ReportValueMapTest, PixelsInTheScalesColoursAndNoValueInItsOwn) {
  const int w = 40, h = 30;
  std::vector<float> values(static_cast<std::size_t>(w * h));
  for (int i = 0; i < w * h; ++i) values[static_cast<std::size_t>(i)] = static_cast<float>(i % w) / 4.0f;  // 0 .. 9.75
  values[0] = NAN;
  values[1] = INFINITY;
  values[2] = 25.0f;  // beyond the top: the top colour
  const ColourScale scale{0, 10, "columns", /*open_top=*/true};
  const auto png = ValueMapPng(values, w, h, scale, "error", "no value");
  ASSERT_TRUE(png.ok()) << png.status().ToString();
  const cv::Mat image = cv::imdecode(std::vector<unsigned char>(png->begin(), png->end()), cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  const auto pixel = [&](int x, int y) { return image.at<cv::Vec3b>(40 + y, 10 + x); };
  const cv::Vec3b grey(static_cast<uchar>(kNoValue[0]), static_cast<uchar>(kNoValue[1]), static_cast<uchar>(kNoValue[2]));
  EXPECT_EQ(pixel(0, 0), grey);
  EXPECT_EQ(pixel(1, 0), grey);
  EXPECT_EQ(pixel(2, 0), scale.ColourOf(10));
  EXPECT_EQ(pixel(20, 5), scale.ColourOf(5));
  EXPECT_EQ(pixel(39, 29), scale.ColourOf(9.75));
  EXPECT_NE(scale.ColourOf(0), grey);
  EXPECT_EQ(ValueMapPng(values, w, h + 1, scale, "error", "").status().message(),
            "map: 1200 values for 40 x 31 pixels");
  EXPECT_EQ(ValueMapPng(values, 0, h, scale, "error", "").status().message(),
            "map width must be in [1, 16384], got 0");
}

// Quantile ranges ignore non-finite values and a few outliers.
TEST(ReportValueMapTest, QuantileRangesIgnoreOutliersAndNonFiniteValues) {
  std::vector<float> values(1000);
  for (int i = 0; i < 1000; ++i) values[static_cast<std::size_t>(i)] = static_cast<float>(i % 100);
  values[5] = 1e6f;
  values[6] = -1e6f;
  values[7] = NAN;
  const auto [lo, hi] = QuantileRange(values, 0.01, 0.99);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(lo, 2.0);
  EXPECT_GE(hi, 97.0);
  EXPECT_LE(hi, 99.0);
  EXPECT_EQ(QuantileRange(std::vector<float>{NAN, INFINITY}, 0.01, 0.99), (std::pair<double, double>{0.0, 1.0}));
  const auto [one_lo, one_hi] = QuantileRange(std::vector<float>{3.0f, 3.0f}, 0.01, 0.99);
  EXPECT_LT(one_lo, 3.0);
  EXPECT_GT(one_hi, 3.0);
}

TEST(ReportMarkdownTest, PadsColumnsToTheWidestCell) {
  EXPECT_EQ(MarkdownTable({{"code", "exact"}, {"MPS16", "7.7%"}, {"auto-tuned", "92.4%"}}),
            "| code       | exact |\n"
            "| ---------- | ----- |\n"
            "| MPS16      | 7.7%  |\n"
            "| auto-tuned | 92.4% |\n");
  // Code points, not bytes; a short row is padded.
  EXPECT_EQ(MarkdownTable({{"a", "b"}, {"\xc3\xa9t\xc3\xa9"}}),
            "| a   | b   |\n| --- | --- |\n| \xc3\xa9t\xc3\xa9 |     |\n");
  EXPECT_EQ(DisplayWidth("\xe2\x80\xa6x"), 2);
}

TEST(ReportAxesTest, MapsDataToPixelsOnLinearAndLogAxes) {
  Axes axes;
  axes.area = {10, 20, 101, 51};
  axes.x_lo = 0, axes.x_hi = 10, axes.y_lo = 0, axes.y_hi = 5;
  EXPECT_EQ(axes.Map(0, 0), cv::Point(10, 70));    // bottom left
  EXPECT_EQ(axes.Map(10, 5), cv::Point(110, 20));  // top right
  EXPECT_EQ(axes.Map(5, 2.5), cv::Point(60, 45));
  EXPECT_EQ(axes.Map(20, -1), cv::Point(110, 70));  // clamped into the area
  axes.log_x = true;
  axes.x_lo = 1, axes.x_hi = 100;
  EXPECT_EQ(axes.Map(10, 0).x, 60);  // one decade of two
  EXPECT_EQ(axes.Map(0, 0).x, 10);   // <= 0 on a log axis: its low end
}

// The ticks equal `expected` to a relative 1e-9.
void ExpectTicks(const std::vector<double>& ticks, const std::vector<double>& expected) {
  ASSERT_EQ(ticks.size(), expected.size());
  for (std::size_t i = 0; i < ticks.size(); ++i)
    EXPECT_NEAR(ticks[i], expected[i], 1e-9 * std::fabs(expected[i])) << i;
}

TEST(ReportAxesTest, TicksAreRoundValues) {
  ExpectTicks(LinearTicks(0, 100), {0, 20, 40, 60, 80, 100});
  ExpectTicks(LinearTicks(0.3, 1.1), {0.4, 0.6, 0.8, 1.0});
  ExpectTicks(LogTicks(100, 5000), {100, 200, 500, 1000, 2000, 5000});
  ExpectTicks(LogTicks(1e-4, 10, 6), {1e-4, 1e-3, 1e-2, 1e-1, 1, 10});  // crowded: powers only
  EXPECT_EQ(TickText(0), "0");
  EXPECT_EQ(TickText(2.5), "2.5");
  EXPECT_EQ(TickText(20000), "2e+04");
  Axes tall;
  tall.area = {0, 0, 400, 40};
  tall.log_y = true, tall.y_lo = 1e-4, tall.y_hi = 1;
  ExpectTicks(tall.YTicks(), {1e-4, 1e-3, 1e-2, 1e-1, 1});  // 40 px: room for 2, powers only
}

TEST(ReportAxesTest, DataRangesIgnoreWhatTheAxisCannotShow) {
  EXPECT_EQ(DataRange({3, 1, NAN, 2}, false), std::make_pair(1.0, 3.0));
  EXPECT_EQ(DataRange({2, 2}, false), std::make_pair(2.0, 3.0));  // flat: one unit wide
  EXPECT_EQ(DataRange({}, false), std::make_pair(0.0, 1.0));
  const auto [lo, hi] =
      DataRange({-1, 0, 150, 900}, true);  // log: the positive values, quarter decades
  EXPECT_NEAR(lo, std::pow(10.0, 2.0), 1e-9);
  EXPECT_NEAR(hi, std::pow(10.0, 3.0), 1e-9);
  EXPECT_EQ(DataRange({}, true), std::make_pair(1.0, 10.0));
}

TEST(ReportPaletteTest, TenDistinctColoursThatRepeat) {
  for (std::size_t i = 0; i < kPaletteSize; ++i)
    for (std::size_t j = i + 1; j < kPaletteSize; ++j)
      EXPECT_NE(SeriesColour(i), SeriesColour(j)) << i << " " << j;
  EXPECT_EQ(SeriesColour(kPaletteSize + 3), SeriesColour(3));
  for (std::size_t i = 0; i < kPaletteSize; ++i) EXPECT_NE(SeriesColour(i), kNoValue) << i;
}

TEST(ReportNumbersTest, PercentSecondsAndLists) {
  EXPECT_EQ(Percent(0.925), "92.5%");
  EXPECT_EQ(Seconds(0.1234), "0.123 s");
  EXPECT_EQ(Seconds(12.34), "12.3 s");
  EXPECT_EQ(Seconds(270), "4.5 min");
  EXPECT_EQ(Seconds(7560), "2.10 h");
  EXPECT_EQ(Seconds(INFINITY), "-");
  EXPECT_EQ(JoinedWithAnd({}), "");
  EXPECT_EQ(JoinedWithAnd({"a"}), "a");
  EXPECT_EQ(JoinedWithAnd({"a", "b", "c"}), "a, b and c");
  EXPECT_EQ(UtcDate(0), "1970-01-01 00:00 UTC");
  EXPECT_EQ(Printed("%d-%s", 3, "x"), "3-x");
}

TEST(ReportMachineTest, CpuModelFromCpuinfo) {
  EXPECT_EQ(
      CpuModelOf("processor\t: 0\nmodel name\t: AMD EPYC 7763 64-Core Processor\nflags\t: x\n"),
      "AMD EPYC 7763 64-Core Processor");
  EXPECT_EQ(CpuModelOf("processor : 0\nHardware : BCM2835\n"), "unknown");
  EXPECT_FALSE(CpuModel().empty());
  EXPECT_GE(CoreCount(), 0u);
  EXPECT_GE(UsableCores(), 1);
  if (CoreCount() > 0) {
    EXPECT_LE(UsableCores(), static_cast<int>(CoreCount()));
  }
}

TEST(ReportFilesTest, WritesReadsAndSaysWhyNot) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("sltune-report-test-" + std::to_string(::getpid()));
  ASSERT_TRUE(MakeDirectories(dir / "a" / "b").ok());
  ASSERT_TRUE(WriteTextFile(dir / "a" / "b" / "page.md", "text").ok());
  EXPECT_EQ(ReadTextFile(dir / "a" / "b" / "page.md").value(), "text");
  EXPECT_FALSE(std::filesystem::exists(dir / "a" / "b" / "page.md.tmp"));
  const core::StatusOr<std::string> missing = ReadTextFile(dir / "none.md");
  EXPECT_EQ(missing.status().code(), core::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("cannot read " + (dir / "none.md").string()),
            std::string::npos);
  const core::Status unwritable = WriteTextFile(dir / "no" / "such" / "page.md", "x");
  EXPECT_EQ(unwritable.code(), core::StatusCode::kInternal);
  EXPECT_NE(unwritable.message().find("cannot write"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(ReportLinePlotTest, DrawsEachSeriesInItsPaletteColour) {
  LinePlot plot{"title",
                "iteration",
                "value (units)",
                false,
                {{"a", {0, 10}, {0, 1}}, {"b", {0, 10}, {1, 0}}}};
  const std::string png = LinePlotPng(plot);
  ASSERT_EQ(png.substr(1, 3), "PNG");
  const cv::Mat image =
      cv::imdecode(cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
                   cv::IMREAD_COLOR);
  ASSERT_EQ(image.cols, 900);
  int first = 0, second = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      first += cv::Scalar(p[0], p[1], p[2]) == SeriesColour(0);
      second += cv::Scalar(p[0], p[1], p[2]) == SeriesColour(1);
    }
  EXPECT_GT(first, 100);  // the two lines and their legend keys
  EXPECT_GT(second, 100);
  // No values at all: the picture says so in the no-value colour.
  const std::string empty = LinePlotPng(LinePlot{"empty", "x", "y", false, {}});
  EXPECT_EQ(empty.substr(1, 3), "PNG");
}

TEST(ReportColourScaleTest, MapsValuesToTurboLevelsClampedAtTheEnds) {
  const ColourScale scale{0, 10, "mm", true};
  cv::Mat ramp(1, 256, CV_8U), turbo;
  for (int i = 0; i < 256; ++i) ramp.at<unsigned char>(0, i) = static_cast<unsigned char>(i);
  cv::applyColorMap(ramp, turbo, cv::COLORMAP_TURBO);
  EXPECT_EQ(scale.ColourOf(0), turbo.at<cv::Vec3b>(0, 0));
  EXPECT_EQ(scale.ColourOf(5), turbo.at<cv::Vec3b>(0, 128));  // 127.5 rounds up
  EXPECT_EQ(scale.ColourOf(10), turbo.at<cv::Vec3b>(0, 255));
  EXPECT_EQ(scale.ColourOf(25), scale.ColourOf(10));  // above the scale: the top colour
  EXPECT_EQ(scale.ColourOf(-3), scale.ColourOf(0));
  const ColourScale shifted{100, 200, "", false};
  EXPECT_EQ(shifted.ColourOf(150), scale.ColourOf(5));
  EXPECT_NE(scale.ColourOf(0), scale.ColourOf(10));
}

TEST(ReportColourScaleTest, BarRunsFromTheTopColourDownToTheBottomOneWithTicks) {
  cv::Mat canvas(200, 160, CV_8UC3, kWhite);
  const ColourScale scale{0, 10, "mm", true};
  const cv::Rect bar(20, 10, 20, 101);
  DrawColourBar(canvas, scale, bar, "|error|");
  const auto at = [&](int x, int y) { return canvas.at<cv::Vec3b>(y, x); };
  EXPECT_EQ(at(30, 11), scale.ColourOf(10 * (1 - 1.0 / 100)));  // inside the frame, near the top
  EXPECT_EQ(at(30, 109), scale.ColourOf(10 * (1 - 99.0 / 100)));
  EXPECT_EQ(at(30, 60), scale.ColourOf(5));
  EXPECT_EQ(at(20, 60), cv::Vec3b(0, 0, 0));   // the frame
  EXPECT_EQ(at(42, 10), cv::Vec3b(0, 0, 0));   // the top tick
  EXPECT_EQ(at(42, 110), cv::Vec3b(0, 0, 0));  // the bottom tick
  // The tick labels (">=10 mm" the widest) are drawn right of the ticks.
  int ink = 0;
  for (int y = 0; y < 30; ++y)
    for (int x = 48; x < 48 + TextWidth(">=10 mm", 0.42); ++x)
      ink += at(x, y) != cv::Vec3b(255, 255, 255);
  EXPECT_GT(ink, 20);
  // A swatch is a filled square of its colour.
  DrawSwatch(canvas, {10, 190}, kNoValue, "no value");
  EXPECT_EQ(at(17, 183), cv::Vec3b(200, 200, 200));
}

}  // namespace
}  // namespace sltune::report
