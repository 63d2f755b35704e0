// A session seed means the same run on every platform (issue 14): the tuning
// job and the decoder's initial weights draw through split_rng.h, never through
// the standard library's distributions, whose algorithms differ between
// implementations. The expected values below are fixed numbers: std::mt19937_64's
// output is specified by the C++ standard, and the draws on top of it are ours.
#include <gtest/gtest.h>

#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include "sltune/core/decoder.h"
#include "sltune/core/tuning.h"
#include "split_rng.h"
#include "test_world.h"

namespace sltune {
namespace {

using namespace core::internal;

TEST(PortableDraws, DrawsFromTheStandardEngineAreFixedNumbers) {
  std::mt19937_64 engine(1);
  std::vector<int> ints;
  for (int i = 0; i < 6; ++i) ints.push_back(UniformInt(engine, 0, 1023));
  EXPECT_EQ(ints, (std::vector<int>{137, 139, 462, 21, 359, 933}));
  EXPECT_EQ(UniformReal(engine, 0.45, 0.55), 0.49707521324902326);
  std::vector<int> order(10);
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 shuffler(42);
  Shuffle(order, shuffler);
  EXPECT_EQ(order, (std::vector<int>{3, 4, 1, 2, 9, 8, 0, 6, 5, 7}));
  for (int n : {1, 2, 7, 1024, 1 << 30}) {
    EXPECT_EQ(BelowFromBits(0, n), 0);
    EXPECT_EQ(BelowFromBits(~std::uint64_t{0}, n), n - 1);
  }
}

TEST(PortableDraws, TheDecodersInitialWeightsAreFixedNumbers) {
  auto decoder =
      core::Decoder::Create(core::DecoderSpec{core::DecoderKind::kZnccNN, 3}, 4, 1).value();
  const auto& l = decoder.layout();
  EXPECT_FLOAT_EQ(decoder.params()[l.pixel_w1], -0.0139895752f);
  EXPECT_FLOAT_EQ(decoder.params()[l.pixel_w1 + 1], -1.02064824f);
  EXPECT_FLOAT_EQ(decoder.params()[l.column_w1], 0.107126608f);
}

TEST(PortableDraws, TheTuningJobsShiftsAreFixedNumbers) {
  testing::PlaneSystem system(48, 8, 64);
  core::SessionSpec spec;
  spec.num_patterns = 4;
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZncc, 3};
  spec.iterations = 16;
  spec.shift_interval = 5;
  spec.ground_truth_interval = 100;
  spec.jacobian_interval = 100;
  spec.eval_interval = 0;
  spec.seed = 7;
  auto job = core::TuningJob::Create(spec, system).value();
  std::vector<int> shifts;
  job->SetCallback([&](const core::IterationReport& r) {
    if (r.iteration % 5 == 0) shifts.push_back(r.shift);
  });
  ASSERT_TRUE(job->Run().ok());
  EXPECT_EQ(shifts, (std::vector<int>{24, 63, 9, 37}));
}

}  // namespace
}  // namespace sltune
