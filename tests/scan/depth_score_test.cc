// scan::ScoreDepth (scan/depth_score.h): what it counts, including the points
// on pixels without a true depth and the points more than 10 mm off.
#include "sltune/scan/depth_score.h"

#include <gtest/gtest.h>

#include <limits>
#include <vector>

namespace sltune::scan {
namespace {

constexpr float kNone = std::numeric_limits<float>::quiet_NaN();

TEST(DepthScoreTest, CountsPointsOffTheTruthAndFarOff) {
  // Truth at 1 m on four pixels, none on two; the scan: exact, 0.8 mm off,
  // 20 mm off, missing, and two points where there is no truth.
  const std::vector<float> truth = {1.0f, 1.0f, 1.0f, 1.0f, kNone, kNone};
  const std::vector<float> depth = {1.0f, 1.0008f, 1.02f, kNone, 0.5f, 2.0f};
  const DepthScore s = ScoreDepth(depth, truth);
  EXPECT_EQ(s.valid_pixels, 4);
  EXPECT_EQ(s.scanned, 3);
  EXPECT_EQ(s.points_off_truth, 2);
  EXPECT_EQ(s.beyond_10mm, 1);
  EXPECT_NEAR(s.median_abs_error_mm, 0.8, 1e-3);
  EXPECT_NEAR(s.within_1mm, 2.0 / 3.0, 1e-12);
}

TEST(DepthScoreTest, MismatchedSizesGiveAnEmptyScore) {
  const DepthScore s = ScoreDepth({1.0f}, {1.0f, 1.0f});
  EXPECT_EQ(s.valid_pixels, 0);
  EXPECT_EQ(s.points_off_truth, 0);
}

}  // namespace
}  // namespace sltune::scan
