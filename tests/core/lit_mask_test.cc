// The lit mask (core/lit_mask.h): the threshold from the frames' own noise
// and lit contrast, the quantisation floor, NaN and saturated pixels, and the
// options' checks naming the field and its range.
#include "sltune/core/lit_mask.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace sltune::core {
namespace {

constexpr int kWidth = 64, kHeight = 32;

// Left half lit (white = black + contrast), right half in shadow (white =
// black + a share of that contrast), Gaussian noise of `sigma` on both frames.
struct Frames {
  std::vector<float> black, white;
};
Frames HalfLit(double contrast, double shadow_share, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Frames f;
  f.black.resize(kWidth * kHeight);
  f.white.resize(kWidth * kHeight);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * kWidth + x;
      const double base = 0.05;
      f.black[i] = static_cast<float>(base + noise(rng));
      f.white[i] = static_cast<float>(base + (x < kWidth / 2 ? contrast : shadow_share * contrast) + noise(rng));
    }
  return f;
}

long long LitIn(const LitMeasurement& m, bool left) {
  long long lit = 0;
  for (int y = 0; y < kHeight; ++y)
    for (int x = left ? 0 : kWidth / 2; x < (left ? kWidth / 2 : kWidth); ++x)
      lit += m.lit[static_cast<std::size_t>(y) * kWidth + x];
  return lit;
}

TEST(LitMaskTest, NoiseAloneInTheShadowIsNotLit) {
  const Frames f = HalfLit(0.4, 0.0, 0.01, 1);
  auto m = MeasureLit(f.black, f.white, kWidth, kHeight, 0, LitOptions{});
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_NEAR(m->noise, 0.01, 0.002) << "the black frame's noise, measured";
  EXPECT_TRUE(m->noise_measured);
  EXPECT_NEAR(m->contrast, 0.4, 0.01);
  EXPECT_EQ(LitIn(*m, true), kWidth / 2 * kHeight);
  EXPECT_EQ(LitIn(*m, false), 0);
  EXPECT_EQ(m->unlit, kWidth / 2 * kHeight);
}

TEST(LitMaskTest, ScatteredLightInAShadowIsNotLitUnlessTheFractionAllowsIt) {
  // 15% of the lit contrast scattered into the shadow: far above the noise.
  const Frames f = HalfLit(0.4, 0.15, 0.002, 2);
  auto strict = MeasureLit(f.black, f.white, kWidth, kHeight, 0, LitOptions{});
  ASSERT_TRUE(strict.ok());
  EXPECT_NEAR(strict->threshold, kDefaultLitContrastFraction * strict->contrast, 1e-9);
  EXPECT_EQ(LitIn(*strict, false), 0);
  EXPECT_EQ(LitIn(*strict, true), kWidth / 2 * kHeight);
  LitOptions loose;
  loose.min_contrast_fraction = 0.05;  // the noise term alone then decides
  auto loosened = MeasureLit(f.black, f.white, kWidth, kHeight, 0, loose);
  ASSERT_TRUE(loosened.ok());
  EXPECT_EQ(LitIn(*loosened, false), kWidth / 2 * kHeight);
}

TEST(LitMaskTest, QuantisationFloorsTheNoiseAndAGivenNoiseIsUsed) {
  const Frames f = HalfLit(0.4, 0.0, 0.0, 3);  // noiseless frames
  auto floored = MeasureLit(f.black, f.white, kWidth, kHeight, 8, LitOptions{});
  ASSERT_TRUE(floored.ok());
  EXPECT_NEAR(floored->noise, 1.0 / 255.0 / std::sqrt(12.0), 1e-12);
  LitOptions given;
  given.noise = 0.05;
  auto told = MeasureLit(f.black, f.white, kWidth, kHeight, 8, given);
  ASSERT_TRUE(told.ok());
  EXPECT_FALSE(told->noise_measured);
  EXPECT_DOUBLE_EQ(told->noise, 0.05);
  EXPECT_NEAR(told->threshold, std::max(5 * std::sqrt(2.0) * 0.05, kDefaultLitContrastFraction * 0.4), 1e-6);
}

TEST(LitMaskTest, NanSaturatedAndAllDarkFramesAreNotLit) {
  Frames f = HalfLit(0.4, 0.0, 0.005, 4);
  f.white[0] = std::numeric_limits<float>::quiet_NaN();
  f.black[1] = 1.0f;  // saturated even under black: no contrast
  f.white[1] = 1.0f;
  auto m = MeasureLit(f.black, f.white, kWidth, kHeight, 0, LitOptions{});
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->lit[0], 0);
  EXPECT_EQ(m->lit[1], 0);
  const std::vector<float> dark(kWidth * kHeight, 0.0f);
  auto none = MeasureLit(dark, dark, kWidth, kHeight, 8, LitOptions{});
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->unlit, kWidth * kHeight);
  EXPECT_EQ(none->contrast, 0.0);
}

TEST(LitMaskTest, BadOptionsAndSizesNameTheField) {
  const std::vector<float> frame(kWidth * kHeight, 0.1f);
  LitOptions o;
  o.min_contrast_fraction = 2;
  auto bad = MeasureLit(frame, frame, kWidth, kHeight, 8, o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("lit.min_contrast_fraction"), std::string::npos) << bad.status().message();
  EXPECT_NE(bad.status().message().find("[0, 1]"), std::string::npos) << bad.status().message();
  o = {};
  o.noise_sigmas = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.Check().ok());
  o = {};
  o.noise = -1;
  EXPECT_NE(o.Check().message().find("lit.noise"), std::string::npos);
  auto short_frame = MeasureLit(std::vector<float>(3, 0.0f), frame, kWidth, kHeight, 8, LitOptions{});
  EXPECT_FALSE(short_frame.ok());
}

}  // namespace
}  // namespace sltune::core
