#include "sltune/core/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace sltune::core {
namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();
constexpr float kInff = std::numeric_limits<float>::infinity();

TEST(MetricsTest, HandMadeMap) {
  // pixel:           0     1     2     3     4      5     6     7     8      9
  // ground truth: 10.2  10.5  20.0  30.4  40.0  NaN   -1    50.0  60.6   inf
  // decoded:      10    11    19    32    -1    5     5     53    61     7
  // |d - round(g)|: 0   0     1     2     undec  -     -     3     0      -
  // |d - g|:       0.2  0.5   1.0   1.6   -      -     -     3.0   0.4    -
  const std::vector<int32_t> decoded = {10, 11, 19, 32, -1, 5, 5, 53, 61, 7};
  const std::vector<float> truth = {10.2f, 10.5f, 20.0f, 30.4f, 40.0f,
                                    kNaNf,  -1.0f, 50.0f, 60.6f, kInff};
  StatusOr<CorrespondenceMetrics> metrics = ComputeMetrics(decoded, truth);
  ASSERT_TRUE(metrics.ok()) << metrics.status().ToString();
  EXPECT_EQ(metrics->valid_pixels, 7);
  EXPECT_EQ(metrics->decided_pixels, 6);
  EXPECT_DOUBLE_EQ(metrics->exact, 3.0 / 7.0);  // pixels 0, 1 (10.5 rounds to 11), 8
  EXPECT_DOUBLE_EQ(metrics->within1, 4.0 / 7.0);
  EXPECT_DOUBLE_EQ(metrics->within2, 5.0 / 7.0);
  EXPECT_DOUBLE_EQ(metrics->undecided_fraction, 1.0 / 7.0);
  // Errors use the float ground truth exactly as stored.
  const std::vector<double> errors = {10.2f - 10.0, 11.0 - 10.5f, 20.0f - 19.0,
                                      32.0 - 30.4f, 53.0 - 50.0f, 61.0 - 60.6f};
  double sum = 0.0, sum_sq = 0.0;
  for (double e : errors) {
    sum += e;
    sum_sq += e * e;
  }
  EXPECT_NEAR(metrics->mean_abs_error, sum / 6.0, 1e-15);
  EXPECT_NEAR(metrics->mean_abs_error, (0.2 + 0.5 + 1.0 + 1.6 + 3.0 + 0.4) / 6.0, 1e-6);
  EXPECT_NEAR(metrics->rms_error, std::sqrt(sum_sq / 6.0), 1e-15);
}

TEST(MetricsTest, PerfectDecoding) {
  const std::vector<int32_t> decoded = {0, 1, 2, 3};
  const std::vector<float> truth = {0.0f, 1.0f, 2.0f, 3.0f};
  const CorrespondenceMetrics metrics = *ComputeMetrics(decoded, truth);
  EXPECT_EQ(metrics.valid_pixels, 4);
  EXPECT_EQ(metrics.decided_pixels, 4);
  EXPECT_EQ(metrics.exact, 1.0);
  EXPECT_EQ(metrics.within1, 1.0);
  EXPECT_EQ(metrics.within2, 1.0);
  EXPECT_EQ(metrics.mean_abs_error, 0.0);
  EXPECT_EQ(metrics.rms_error, 0.0);
  EXPECT_EQ(metrics.undecided_fraction, 0.0);
}

TEST(MetricsTest, RoundingOfGroundTruthIsHalfAwayFromZero) {
  // round(2.5) = 3: d = 3 is exact, d = 2 is off by one.
  const std::vector<float> truth = {2.5f, 2.5f, 2.49f};
  const CorrespondenceMetrics metrics = *ComputeMetrics(std::vector<int32_t>{3, 2, 2}, truth);
  EXPECT_DOUBLE_EQ(metrics.exact, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(metrics.within1, 1.0);
}

TEST(MetricsTest, NoValidPixelsGivesZerosAndSaysSo) {
  const std::vector<float> truth = {kNaNf, -0.5f, kInff, -kInff};
  const CorrespondenceMetrics metrics = *ComputeMetrics(std::vector<int32_t>{1, 2, 3, 4}, truth);
  EXPECT_EQ(metrics.valid_pixels, 0);
  EXPECT_EQ(metrics.decided_pixels, 0);
  EXPECT_EQ(metrics.exact, 0.0);
  EXPECT_EQ(metrics.within1, 0.0);
  EXPECT_EQ(metrics.within2, 0.0);
  EXPECT_EQ(metrics.mean_abs_error, 0.0);
  EXPECT_EQ(metrics.rms_error, 0.0);
  EXPECT_EQ(metrics.undecided_fraction, 0.0);

  const CorrespondenceMetrics empty = *ComputeMetrics({}, {});
  EXPECT_EQ(empty.valid_pixels, 0);
  EXPECT_EQ(empty.exact, 0.0);
}

TEST(MetricsTest, AllUndecided) {
  const std::vector<float> truth = {1.0f, 2.0f};
  const CorrespondenceMetrics metrics = *ComputeMetrics(std::vector<int32_t>{-1, -7}, truth);
  EXPECT_EQ(metrics.valid_pixels, 2);
  EXPECT_EQ(metrics.decided_pixels, 0);
  EXPECT_EQ(metrics.exact, 0.0);
  EXPECT_EQ(metrics.within2, 0.0);
  EXPECT_EQ(metrics.undecided_fraction, 1.0);
  EXPECT_EQ(metrics.mean_abs_error, 0.0);  // no decided pixel: 0, told by decided_pixels
  EXPECT_EQ(metrics.rms_error, 0.0);
}

TEST(MetricsTest, ExtremeValuesStayFinite) {
  const float huge = std::numeric_limits<float>::max();
  const std::vector<float> truth = {huge, 0.0f};
  const std::vector<int32_t> decoded = {0, std::numeric_limits<int32_t>::max()};
  const CorrespondenceMetrics metrics = *ComputeMetrics(decoded, truth);
  EXPECT_EQ(metrics.valid_pixels, 2);
  EXPECT_EQ(metrics.exact, 0.0);
  EXPECT_TRUE(std::isfinite(metrics.mean_abs_error));
  EXPECT_TRUE(std::isfinite(metrics.rms_error));
  EXPECT_NEAR(metrics.rms_error, huge / std::sqrt(2.0), 1e-6 * huge);
}

TEST(MetricsTest, SizeMismatchIsRefused) {
  StatusOr<CorrespondenceMetrics> metrics =
      ComputeMetrics(std::vector<int32_t>{1, 2, 3}, std::vector<float>{1.0f, 2.0f});
  ASSERT_FALSE(metrics.ok());
  EXPECT_EQ(metrics.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(metrics.status().message().find("decoded has 3 pixels but ground_truth has 2"),
            std::string::npos)
      << metrics.status().message();
}

}  // namespace
}  // namespace sltune::core
