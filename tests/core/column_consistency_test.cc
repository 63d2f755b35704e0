// core::RefuseInconsistentColumns (column_consistency.h): a column map of
// planes keeps every column, however steep, and loses its mismatches; the
// medians are of the input; a lone match goes; bad arguments name the field.
#include "sltune/core/column_consistency.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace sltune::core {
namespace {

constexpr float kNoColumn = std::numeric_limits<float>::quiet_NaN();
constexpr int kMapWidth = 40, kMapHeight = 30;

// A plane seen by the camera: its column is affine in (x, y), `slope`
// columns per pixel along x.
std::vector<float> Plane(double slope) {
  std::vector<float> column;
  for (int y = 0; y < kMapHeight; ++y)
    for (int x = 0; x < kMapWidth; ++x) column.push_back(static_cast<float>(100.0 + slope * x + 0.3 * y));
  return column;
}

TEST(ColumnConsistencyTest, APlaneKeepsEveryColumnHoweverSteep) {
  for (double slope : {0.0, 1.6, 12.0, -7.0}) {
    std::vector<float> column = Plane(slope);
    const std::vector<float> before = column;
    auto refused = RefuseInconsistentColumns(column, kMapWidth, kMapHeight, 5, 4.0);
    ASSERT_TRUE(refused.ok()) << refused.status().ToString();
    EXPECT_EQ(*refused, 0) << "slope " << slope;
    EXPECT_EQ(column, before);
  }
}

TEST(ColumnConsistencyTest, MismatchesGoAndTheirNeighboursStay) {
  std::vector<float> column = Plane(1.6);
  const std::vector<float> plane = column;
  // A wrong period, a stray match two columns off the limit, and a pair of
  // neighbouring mismatches (each other's neighbour: the window's median
  // still lies on the plane).
  column[5 * kMapWidth + 7] += 16.0f;
  column[12 * kMapWidth + 20] -= 300.0f;
  column[20 * kMapWidth + 30] += 50.0f;
  column[20 * kMapWidth + 31] += 50.0f;
  column[25 * kMapWidth + 3] += 3.0f;  // within 4 columns: kept
  auto refused = RefuseInconsistentColumns(column, kMapWidth, kMapHeight, 5, 4.0);
  ASSERT_TRUE(refused.ok());
  EXPECT_EQ(*refused, 4);
  for (std::size_t p : {std::size_t{5 * kMapWidth + 7}, std::size_t{12 * kMapWidth + 20}, std::size_t{20 * kMapWidth + 30},
                        std::size_t{20 * kMapWidth + 31}})
    EXPECT_TRUE(std::isnan(column[p])) << p;
  EXPECT_FLOAT_EQ(column[25 * kMapWidth + 3], plane[25 * kMapWidth + 3] + 3.0f);
  EXPECT_FLOAT_EQ(column[5 * kMapWidth + 8], plane[5 * kMapWidth + 8]);  // the mismatch's neighbour
}

TEST(ColumnConsistencyTest, ALoneMatchGoesAndUndecidedPixelsStayUndecided) {
  std::vector<float> column(kMapWidth * kMapHeight, kNoColumn);
  column[10 * kMapWidth + 10] = 500.0f;  // no decided neighbour in its window
  column[0] = 7.0f;                   // a corner pixel: no window, kept
  column[2] = 7.5f;                   // on the edge: its window is its row, 7.0 two pixels away
  auto refused = RefuseInconsistentColumns(column, kMapWidth, kMapHeight, 5, 4.0);
  ASSERT_TRUE(refused.ok());
  EXPECT_EQ(*refused, 1);
  EXPECT_TRUE(std::isnan(column[10 * kMapWidth + 10]));
  EXPECT_EQ(column[0], 7.0f);
  EXPECT_EQ(column[2], 7.5f);
  for (std::size_t p = 3; p < column.size(); ++p) {
    ASSERT_TRUE(std::isnan(column[p])) << p;
  }
}

TEST(ColumnConsistencyTest, TheDefaultJumpIsThreeColumnStepsAndAtLeastThree) {
  ConsistencyOptions options;
  EXPECT_TRUE(options.Check().ok());
  EXPECT_DOUBLE_EQ(options.JumpFor(850.0 / 600.0), 3.0 * 850.0 / 600.0);
  EXPECT_DOUBLE_EQ(options.JumpFor(0.5), 3.0);  // a step below one column: one column's
  EXPECT_DOUBLE_EQ(options.JumpFor(std::nan("")), 3.0);
  options.max_jump = 2.5;
  EXPECT_DOUBLE_EQ(options.JumpFor(850.0 / 600.0), 2.5);
}

TEST(ColumnConsistencyTest, BadArgumentsNameTheField) {
  ConsistencyOptions options;
  options.window = 4;
  EXPECT_EQ(options.Check().message(), "consistency.window must be odd, got 4");
  options.window = 17;
  EXPECT_NE(options.Check().message().find("consistency.window must be in [3, 15]"), std::string::npos)
      << options.Check().message();
  options.window = 5;
  options.max_jump = -1;
  EXPECT_NE(options.Check().message().find("consistency.max_jump"), std::string::npos);
  std::vector<float> column(6, 1.0f);
  EXPECT_FALSE(RefuseInconsistentColumns(column, 2, 2, 5, 4.0).ok());
  EXPECT_FALSE(RefuseInconsistentColumns(column, 3, 2, 5, 0.0).ok());
  EXPECT_FALSE(RefuseInconsistentColumns(column, 3, 2, 5, std::nan("")).ok());
}

}  // namespace
}  // namespace sltune::core
