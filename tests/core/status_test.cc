// StatusOr: reading the value of an error aborts with the status's message in
// every build type (this binary is built Release in CI's first tree and Debug
// with ASan in the second, so both are covered).
#include "sltune/core/status.h"

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <utility>

namespace sltune::core {
namespace {

StatusOr<std::string> Missing() { return InvalidArgument("tau must be in (0, 1e6], got -1"); }

class StatusOrDeathTest : public ::testing::Test {
 protected:
  // The binary's other tests start OpenCV's thread pool: fork-and-exec, not fork alone.
  void SetUp() override { GTEST_FLAG_SET(death_test_style, "threadsafe"); }
};

TEST_F(StatusOrDeathTest, ValueOfAnErrorAbortsWithTheStatusMessage) {
  const StatusOr<std::string> result = Missing();
  EXPECT_DEATH((void)result.value(),
               "StatusOr has no value: INVALID_ARGUMENT: tau must be in \\(0, 1e6\\], got -1");
}

TEST_F(StatusOrDeathTest, MovedValueOfAnErrorAborts) {
  EXPECT_DEATH((void)Missing().value(), "INVALID_ARGUMENT: tau must be in");
}

TEST_F(StatusOrDeathTest, DereferenceOfAnErrorAborts) {
  StatusOr<std::string> result = Missing();
  const StatusOr<std::string>& same = result;
  EXPECT_DEATH((void)*result, "StatusOr has no value: INVALID_ARGUMENT");
  EXPECT_DEATH((void)*same, "StatusOr has no value: INVALID_ARGUMENT");
  EXPECT_DEATH((void)result->size(), "StatusOr has no value: INVALID_ARGUMENT");
  EXPECT_DEATH((void)same->size(), "StatusOr has no value: INVALID_ARGUMENT");
}

TEST_F(StatusOrDeathTest, OtherCodesNameThemselves) {
  const StatusOr<int> result = NotFound("no session 's-7'");
  EXPECT_DEATH((void)result.value(), "NOT_FOUND: no session 's-7'");
}

TEST(StatusOrTest, ValueOfAResultIsReadAndMoved) {
  StatusOr<std::unique_ptr<int>> result = std::make_unique<int>(7);
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(**result, 7);
  EXPECT_EQ(*result.value(), 7);
  std::unique_ptr<int> taken = std::move(result).value();
  EXPECT_EQ(*taken, 7);
}

TEST(StatusOrTest, AnErrorKeepsItsStatus) {
  const StatusOr<std::string> result = Missing();
  EXPECT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(result.status().ToString(), "INVALID_ARGUMENT: tau must be in (0, 1e6], got -1");
}

}  // namespace
}  // namespace sltune::core
