// The virtual rig at a camera's frame rate (issue 31): sim:SCENE?rate_hz=R
// takes a capture of F frames in at least F / R seconds, rendering inside that
// time; the spec's options are parsed once (sim::ParseSimSpec) and refused
// naming the field; a cancellation ends the wait.
#include <gtest/gtest.h>

#include <chrono>
#include <future>
#include <memory>
#include <string>

#include "sltune/devices/cancellation.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

TEST(SimRate, ACaptureTakesItsFramesAtTheRate) {
  auto rig = CreateRig("sim:board?rate_hz=40");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_EQ((*rig)->Describe().spec, "sim:board?rate_hz=40");
  ASSERT_TRUE((*rig)->Acquire("rate-test").ok());
  const core::PatternSet patterns(6, (*rig)->Describe().projector_columns, 0.5f);
  const auto start = Clock::now();
  auto images = (*rig)->Capture("rate-test", patterns);
  const double took = SecondsSince(start);
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  EXPECT_EQ(images->size(), 6u);
  EXPECT_GE(took, 6 / 40.0) << "six frames at 40 Hz take at least 0.15 s";

  // The same scene without a rate renders the same images (the rate only waits).
  auto plain = CreateRig("sim:board");
  ASSERT_TRUE(plain.ok());
  ASSERT_TRUE((*plain)->Acquire("rate-test").ok());
  auto same = (*plain)->Capture("rate-test", patterns);
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->front().pixels, images->front().pixels);
}

TEST(SimRate, TheSpecsOptionsAreParsedOnceAndBadOnesNamed) {
  auto parsed = sim::ParseSimSpec("sim:/scenes/a.json?rate_hz=60");
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_EQ(parsed->scene, "/scenes/a.json");
  EXPECT_EQ(parsed->rate_hz, 60.0);
  parsed = sim::ParseSimSpec("sim:board");
  ASSERT_TRUE(parsed.ok());
  EXPECT_EQ(parsed->scene, "board");
  EXPECT_EQ(parsed->rate_hz, 0.0);

  auto message = [](const std::string& spec) {
    auto rig = CreateRig(spec);
    EXPECT_FALSE(rig.ok()) << spec;
    EXPECT_EQ(rig.status().code(), core::StatusCode::kInvalidArgument) << spec;
    return rig.status().message();
  };
  EXPECT_NE(message("sim:board?rate=60")
                .find("field 'rate' is not an option of a virtual rig; its options: rate_hz"),
            std::string::npos);
  EXPECT_NE(message("sim:board?rate_hz=0").find("field 'rate_hz' must be in [0.1, 1000], got 0"),
            std::string::npos)
      << message("sim:board?rate_hz=0");
  EXPECT_NE(message("sim:board?rate_hz=1e9").find("[0.1, 1000]"), std::string::npos);
  EXPECT_NE(message("sim:board?rate_hz=fast").find("field 'rate_hz': 'fast' is not a number"),
            std::string::npos);
  EXPECT_NE(message("sim:board?rate_hz=nan").find("rate_hz"), std::string::npos);
  EXPECT_NE(message("sim:?rate_hz=60").find("names no scene"), std::string::npos);
  // A long option is shown cut, not echoed whole.
  const std::string long_key(5000, 'k');
  EXPECT_LT(message("sim:board?" + long_key + "=1").size(), 600u);
}

TEST(SimRate, ACancellationEndsTheWait) {
  auto cancellation = std::make_shared<Cancellation>();
  RigOpenOptions options;
  options.cancellation = cancellation;
  auto rig = CreateRig("sim:board?rate_hz=1", options);  // 20 frames: 20 s unless cancelled
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  ASSERT_TRUE((*rig)->Acquire("rate-test").ok());
  const core::PatternSet patterns(20, (*rig)->Describe().projector_columns, 0.5f);
  const auto start = Clock::now();
  auto capture =
      std::async(std::launch::async, [&] { return (*rig)->Capture("rate-test", patterns); });
  cancellation->Cancel("the daemon is shutting down");
  auto result = capture.get();
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(result.status().message().find("the daemon is shutting down"), std::string::npos)
      << result.status().message();
  EXPECT_LT(SecondsSince(start), 10.0)
      << "the wait ended with the cancellation, not after its 20 frames";
}

}  // namespace
}  // namespace sltune::devices
