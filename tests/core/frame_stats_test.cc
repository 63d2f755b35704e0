// Frame statistics for setting a rig up (sltune/core/frame_stats.h): levels
// and histogram on black, saturated and partly invalid frames, and a focus
// measure that rises with sharpness.
#include "sltune/core/frame_stats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

namespace sltune::core {
namespace frame_stats_test {
namespace {

constexpr int kW = 64, kH = 48;

// A checkerboard of 8-pixel squares, levels 0.1 and 0.8, blurred by a
// Gaussian of `sigma` pixels (0 = sharp): what a camera sees as the focus ring turns.
std::vector<float> Checker(double sigma) {
  std::vector<float> sharp(kW * kH);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) sharp[y * kW + x] = ((x / 8 + y / 8) % 2 == 0) ? 0.8f : 0.1f;
  if (sigma <= 0) return sharp;
  const int r = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> k(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = std::exp(-0.5 * i * i / (sigma * sigma));
  auto blur = [&](const std::vector<float>& in, bool along_x) {
    std::vector<float> out(in.size());
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        double acc = 0;
        for (int i = -r; i <= r; ++i) {
          const int xx = along_x ? std::clamp(x + i, 0, kW - 1) : x, yy = along_x ? y : std::clamp(y + i, 0, kH - 1);
          acc += k[i + r] * in[yy * kW + xx];
        }
        out[y * kW + x] = static_cast<float>(acc / sum);
      }
    return out;
  };
  return blur(blur(sharp, true), false);
}

TEST(FrameStatsTest, FocusRisesWithSharpness) {
  double previous = std::numeric_limits<double>::infinity();
  for (double sigma : {0.0, 0.7, 1.5, 3.0}) {
    auto stats = ComputeFrameStats(kW, kH, 8, Checker(sigma));
    ASSERT_TRUE(stats.ok()) << stats.status().ToString();
    EXPECT_GT(stats->focus, 0.0) << "sigma " << sigma;
    EXPECT_LT(stats->focus, previous) << "sigma " << sigma << ": blurrier must score lower";
    previous = stats->focus;
  }
}

TEST(FrameStatsTest, ABlackFrameHasNothingLitAndNoFocus) {
  const std::vector<float> black(kW * kH, 0.0f);
  auto stats = ComputeFrameStats(kW, kH, 8, black);
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->black_level, 0.0);
  EXPECT_EQ(stats->white_level, 0.0);
  EXPECT_EQ(stats->saturated_fraction, 0.0);
  EXPECT_EQ(stats->lit_fraction, 0.0);
  EXPECT_EQ(stats->focus, 0.0);
  EXPECT_EQ(stats->histogram.size(), static_cast<std::size_t>(kFrameHistogramBins));
  EXPECT_EQ(stats->histogram[0], kW * kH);
}

TEST(FrameStatsTest, ASaturatedFrameIsAllSaturatedInTheLastBin) {
  const std::vector<float> white(kW * kH, 1.0f);
  auto stats = ComputeFrameStats(kW, kH, 12, white);
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->saturated_fraction, 1.0);
  EXPECT_EQ(stats->white_level, 1.0);
  EXPECT_EQ(stats->black_level, 1.0);
  EXPECT_EQ(stats->focus, 0.0);
  EXPECT_EQ(stats->histogram.back(), kW * kH);
  // Half a count below full scale at 8 bits is still saturated; one count below is not.
  EXPECT_TRUE(IsSaturated(1.0f - 0.4f / 255.0f, 8));
  EXPECT_FALSE(IsSaturated(254.0f / 255.0f, 8));
}

TEST(FrameStatsTest, LevelsArePercentilesAndInvalidPixelsAreLeftOut) {
  std::vector<float> pixels(100);
  for (int i = 0; i < 100; ++i) pixels[i] = static_cast<float>(i) / 99.0f;  // 0 .. 1 evenly
  pixels[50] = std::numeric_limits<float>::quiet_NaN();
  pixels[51] = 1.5f;
  pixels[52] = -0.1f;
  auto stats = ComputeFrameStats(10, 10, 16, pixels);
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->invalid_pixels, 3);
  EXPECT_EQ(stats->valid_pixels, 97);
  EXPECT_NEAR(stats->black_level, 1.0 / 99.0, 1e-6);  // rank 0.96 of 97 values rounds to the second
  EXPECT_NEAR(stats->white_level, 98.0 / 99.0, 1e-6);
  EXPECT_TRUE(std::isfinite(stats->mean) && std::isfinite(stats->focus));
  EXPECT_EQ(std::accumulate(stats->histogram.begin(), stats->histogram.end(), std::int64_t{0}), 97);
  const std::vector<float> nothing(4, std::numeric_limits<float>::quiet_NaN());
  auto empty = ComputeFrameStats(2, 2, 8, nothing);
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(empty->valid_pixels, 0);
  EXPECT_EQ(empty->white_level, 0.0);
  EXPECT_EQ(empty->focus, 0.0);
}

TEST(FrameStatsTest, RefusesAFrameThatIsNotItsSize) {
  const std::vector<float> pixels(10, 0.5f);
  EXPECT_EQ(ComputeFrameStats(4, 4, 8, pixels).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ComputeFrameStats(0, 10, 8, pixels).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ComputeFrameStats(10, 1, 0, pixels).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace frame_stats_test
}  // namespace sltune::core
