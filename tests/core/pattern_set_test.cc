#include "sltune/core/pattern_set.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "numbers.h"  // core/src: kNaN, kInf

namespace sltune::core {
namespace {

// Reference DFT, independent of OpenCV, normalised by N so that bins of
// patterns in [0, 1] are at most 1. Twiddles are indexed by (k n) mod N to
// keep them exact to the last bit for any N.
std::vector<std::complex<double>> NormalisedDft(std::span<const double> x) {
  const std::size_t n = x.size();
  std::vector<std::complex<double>> twiddle(n);
  for (std::size_t j = 0; j < n; ++j) {
    const double angle = -2.0 * std::numbers::pi * static_cast<double>(j) / static_cast<double>(n);
    twiddle[j] = {std::cos(angle), std::sin(angle)};
  }
  std::vector<std::complex<double>> bins(n);
  for (std::size_t k = 0; k < n; ++k) {
    std::complex<double> sum = 0.0;
    for (std::size_t j = 0; j < n; ++j) sum += x[j] * twiddle[(k * j) % n];
    bins[k] = sum / static_cast<double>(n);
  }
  return bins;
}

PatternSetD RandomPatterns(int num_patterns, int num_columns, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  PatternSetD patterns(num_patterns, num_columns);
  for (double& v : patterns.values()) v = uniform(rng);
  return patterns;
}

int Frequency(int k, int n) { return std::min(k, n - k); }

TEST(PatternSetTest, CheckAcceptsTheLimits) {
  EXPECT_TRUE(PatternSet::Check(kMinPatterns, kMinColumns).ok());
  EXPECT_TRUE(PatternSet::Check(kMaxPatterns, kMaxColumns).ok());
  EXPECT_TRUE(PatternSetD::Check(4, 3840).ok());
}

TEST(PatternSetTest, CheckRefusesOutOfRangeSizesNamingTheField) {
  for (int k : {0, -1, kMaxPatterns + 1}) {
    const Status status = PatternSet::Check(k, 64);
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find("num_patterns must be in [1, 32]"), std::string::npos)
        << status.message();
  }
  for (int n : {0, kMinColumns - 1, kMaxColumns + 1}) {
    const Status status = PatternSetD::Check(4, n);
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find("num_columns must be in [8, 8192]"), std::string::npos)
        << status.message();
  }
}

TEST(PatternSetTest, AccessorsAreRowMajor) {
  PatternSet patterns(3, 10, 0.25f);
  EXPECT_EQ(patterns.values().size(), 30u);
  patterns.at(2, 7) = 0.75f;
  EXPECT_EQ(patterns.values()[2 * 10 + 7], 0.75f);
  EXPECT_EQ(patterns.pattern(2)[7], 0.75f);
  EXPECT_EQ(patterns.pattern(1)[7], 0.25f);
}

TEST(PatternConstraintsTest, CheckBandLimitRange) {
  for (double ok : {1.0, 0.5, 1e-9}) EXPECT_TRUE(PatternConstraints{ok}.Check().ok()) << ok;
  for (double bad : {0.0, -0.5, 1.0000001, 2.0, kNaN, kInf}) {
    const Status status = PatternConstraints{bad}.Check();
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(status.message().find("band_limit must be in (0, 1]"), std::string::npos)
        << status.message();
  }
}

// The core property: bins above the cut-off vanish, all others are kept.
void ExpectExactBandLimit(int num_columns, double band_limit) {
  SCOPED_TRACE(::testing::Message() << "N = " << num_columns << ", band_limit = " << band_limit);
  const PatternSetD before = RandomPatterns(2, num_columns, 1000 + num_columns);
  PatternSetD after = before;
  ASSERT_TRUE(BandLimit(after, band_limit).ok());
  // The test's band limits give products well away from integers.
  const int cutoff = static_cast<int>(std::floor(band_limit * num_columns / 2.0));
  for (int k = 0; k < 2; ++k) {
    const auto spectrum_before = NormalisedDft(before.pattern(k));
    const auto spectrum_after = NormalisedDft(after.pattern(k));
    int kept = 0, removed = 0;
    for (int bin = 0; bin < num_columns; ++bin) {
      if (Frequency(bin, num_columns) <= cutoff) {
        // Complex equality: magnitude and phase are both preserved.
        EXPECT_NEAR(std::abs(spectrum_after[bin] - spectrum_before[bin]), 0.0, 1e-12) << bin;
        EXPECT_NEAR(std::abs(spectrum_after[bin]), std::abs(spectrum_before[bin]), 1e-12) << bin;
        ++kept;
      } else {
        EXPECT_NEAR(std::abs(spectrum_after[bin]), 0.0, 1e-12) << bin;
        // A random pattern has energy there, so the test would notice a no-op.
        EXPECT_GT(std::abs(spectrum_before[bin]), 1e-6) << bin;
        ++removed;
      }
    }
    EXPECT_EQ(kept, 2 * cutoff + 1);
    EXPECT_EQ(kept + removed, num_columns);
  }
}

TEST(BandLimitTest, RemovesExactlyTheBinsAboveTheCutoffEvenN) {
  ExpectExactBandLimit(8, 0.5);
  ExpectExactBandLimit(16, 0.5);
  ExpectExactBandLimit(64, 0.3);
  ExpectExactBandLimit(1024, 0.5);
}

TEST(BandLimitTest, RemovesExactlyTheBinsAboveTheCutoffOddN) {
  ExpectExactBandLimit(9, 0.5);
  ExpectExactBandLimit(15, 0.5);
  ExpectExactBandLimit(101, 0.25);
  ExpectExactBandLimit(1001, 0.9);
}

TEST(BandLimitTest, RemovesExactlyTheBinsAboveTheCutoffAt3840Columns) {
  ExpectExactBandLimit(3840, 0.5);  // the paper's setting: half Nyquist, cut-off 960
}

TEST(BandLimitTest, CutoffIsFloorOfBandLimitTimesHalfN) {
  // N = 15, band_limit 0.5: floor(3.75) = 3, so a cosine at f = 3 stays and f = 4 goes.
  for (int f : {3, 4}) {
    PatternSetD patterns(1, 15);
    for (int n = 0; n < 15; ++n) {
      patterns.at(0, n) = 0.5 + 0.25 * std::cos(2.0 * std::numbers::pi * ((f * n) % 15) / 15.0);
    }
    const PatternSetD original = patterns;
    ASSERT_TRUE(BandLimit(patterns, 0.5).ok());
    for (int n = 0; n < 15; ++n) {
      EXPECT_NEAR(patterns.at(0, n), f == 3 ? original.at(0, n) : 0.5, 1e-14) << "f=" << f;
    }
  }
  // Even N: the Nyquist bin (alternating pattern) is removed below band_limit 1.
  PatternSetD alternating(1, 8);
  for (int n = 0; n < 8; ++n) alternating.at(0, n) = n % 2 ? 1.0 : 0.0;
  ASSERT_TRUE(BandLimit(alternating, 0.99).ok());
  for (int n = 0; n < 8; ++n) EXPECT_NEAR(alternating.at(0, n), 0.5, 1e-15);
  // A decimal band limit whose exact product is an integer keeps that bin, although
  // 0.58 * 100 / 2 evaluates to 28.999999999999996 in double.
  PatternSetD cosine29(1, 100);
  for (int n = 0; n < 100; ++n) {
    cosine29.at(0, n) = std::cos(2.0 * std::numbers::pi * ((29 * n) % 100) / 100.0);
  }
  const PatternSetD cosine29_original = cosine29;
  ASSERT_TRUE(BandLimit(cosine29, 0.58).ok());
  for (int n = 0; n < 100; ++n) {
    EXPECT_NEAR(cosine29.at(0, n), cosine29_original.at(0, n), 1e-13) << n;
  }
}

TEST(BandLimitTest, IsIdempotent) {
  for (int n : {15, 16, 3840}) {
    PatternSetD once = RandomPatterns(3, n, 7);
    ASSERT_TRUE(BandLimit(once, 0.5).ok());
    PatternSetD twice = once;
    ASSERT_TRUE(BandLimit(twice, 0.5).ok());
    for (std::size_t i = 0; i < once.values().size(); ++i) {
      EXPECT_NEAR(twice.values()[i], once.values()[i], 1e-12) << "N=" << n << " i=" << i;
    }
  }
}

TEST(BandLimitTest, BandLimitOneIsABitExactNoOp) {
  PatternSetD patterns = RandomPatterns(2, 17, 3);
  const PatternSetD original = patterns;
  ASSERT_TRUE(BandLimit(patterns, 1.0).ok());
  for (std::size_t i = 0; i < original.values().size(); ++i) {
    EXPECT_EQ(patterns.values()[i], original.values()[i]);
  }
}

TEST(BandLimitTest, PatternsAreIndependentAndConstantsSurvive) {
  PatternSetD patterns = RandomPatterns(3, 32, 11);
  for (int n = 0; n < 32; ++n) patterns.at(1, n) = 0.3;
  PatternSetD single(1, 32);
  for (int n = 0; n < 32; ++n) single.at(0, n) = patterns.at(2, n);
  ASSERT_TRUE(BandLimit(patterns, 0.25).ok());
  ASSERT_TRUE(BandLimit(single, 0.25).ok());
  for (int n = 0; n < 32; ++n) {
    EXPECT_NEAR(patterns.at(1, n), 0.3, 1e-15);
    EXPECT_NEAR(patterns.at(2, n), single.at(0, n), 1e-15);
  }
}

TEST(BandLimitTest, FloatMatchesDoubleToFloatPrecision) {
  const PatternSetD reference_input = RandomPatterns(2, 3840, 5);
  PatternSet patterns(2, 3840);
  for (std::size_t i = 0; i < patterns.values().size(); ++i) {
    patterns.values()[i] = static_cast<float>(reference_input.values()[i]);
  }
  PatternSetD reference(2, 3840);
  for (std::size_t i = 0; i < patterns.values().size(); ++i) {
    reference.values()[i] = patterns.values()[i];
  }
  ASSERT_TRUE(BandLimit(patterns, 0.5).ok());
  ASSERT_TRUE(BandLimit(reference, 0.5).ok());
  for (std::size_t i = 0; i < patterns.values().size(); ++i) {
    // The only difference is the final rounding to float.
    EXPECT_EQ(patterns.values()[i], static_cast<float>(reference.values()[i])) << i;
  }
}

TEST(BandLimitTest, RefusesBadBandLimitWithoutChangingPatterns) {
  for (double bad : {0.0, -1.0, 1.5, kNaN}) {
    PatternSetD patterns = RandomPatterns(1, 16, 2);
    const PatternSetD original = patterns;
    const Status status = BandLimit(patterns, bad);
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find("band_limit"), std::string::npos) << status.message();
    for (std::size_t i = 0; i < original.values().size(); ++i) {
      EXPECT_EQ(patterns.values()[i], original.values()[i]);
    }
  }
}

TEST(BandLimitTest, RefusesNonFiniteValuesWithoutChangingPatterns) {
  for (double bad : {kNaN, kInf, -kInf}) {
    PatternSetD patterns = RandomPatterns(2, 16, 2);
    patterns.at(1, 5) = bad;
    const PatternSetD original = patterns;
    const Status status = BandLimit(patterns, 0.5);
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find("pattern 1 column 5"), std::string::npos) << status.message();
    for (std::size_t i = 0; i < original.values().size(); ++i) {
      if (i == 16 + 5 && std::isnan(bad)) continue;
      EXPECT_EQ(patterns.values()[i], original.values()[i]);
    }
    EXPECT_TRUE(std::isnan(bad) ? std::isnan(patterns.at(1, 5)) : patterns.at(1, 5) == bad);
  }
}

TEST(BandLimitTest, SurvivesValuesNearTheTopOfTheDoubleRange) {
  // Without rescaling, the DC sum of these would overflow to infinity.
  const PatternSetD unit = RandomPatterns(1, 64, 9);
  PatternSetD huge = unit;
  PatternSetD unit_limited = unit;
  const double scale = 0x1p1020;  // ~1e307
  for (double& v : huge.values()) v *= scale;
  ASSERT_TRUE(BandLimit(huge, 0.5).ok());
  ASSERT_TRUE(BandLimit(unit_limited, 0.5).ok());
  for (int n = 0; n < 64; ++n) {
    ASSERT_TRUE(std::isfinite(huge.at(0, n)));
    // Power-of-two scaling is exact, so the results agree bit for bit.
    EXPECT_EQ(huge.at(0, n) / scale, unit_limited.at(0, n)) << n;
  }
  PatternSetD extreme(1, 16, std::numeric_limits<double>::max());
  ASSERT_TRUE(BandLimit(extreme, 0.5).ok());
  for (int n = 0; n < 16; ++n) {
    EXPECT_NEAR(extreme.at(0, n) / std::numeric_limits<double>::max(), 1.0, 1e-12);
  }
}

TEST(BandLimitTest, ZeroPatternsStayZero) {
  PatternSet patterns(2, 33, 0.0f);
  ASSERT_TRUE(BandLimit(patterns, 0.5).ok());
  for (float v : patterns.values()) EXPECT_EQ(v, 0.0f);
}

TEST(ClampPatternsTest, ClampsToUnitIntervalAndNaNToHalf) {
  const std::vector<double> input = {-1.0, -0.0, 0.0,   0.3,   1.0,     1.0000001, 2.0,
                                     kNaN, kInf, -kInf, 1e300, -1e-300, 0.999};
  const std::vector<double> expected = {0.0, 0.0, 0.0, 0.3, 1.0, 1.0,  1.0,
                                        0.5, 1.0, 0.0, 1.0, 0.0, 0.999};
  PatternSetD patterns(1, static_cast<int>(input.size()));
  PatternSet patterns_f(1, static_cast<int>(input.size()));
  for (std::size_t i = 0; i < input.size(); ++i) {
    patterns.values()[i] = input[i];
    patterns_f.values()[i] = static_cast<float>(input[i]);
  }
  ClampPatterns(patterns);
  ClampPatterns(patterns_f);
  for (std::size_t i = 0; i < input.size(); ++i) {
    EXPECT_EQ(patterns.values()[i], expected[i]) << "input " << input[i];
    EXPECT_EQ(patterns_f.values()[i], static_cast<float>(expected[i])) << "input " << input[i];
  }
}

TEST(ApplyConstraintsTest, BandLimitsThenClamps) {
  PatternSetD patterns = RandomPatterns(2, 40, 21);
  for (double& v : patterns.values()) v = 3.0 * v - 1.0;  // well outside [0, 1]
  PatternSetD expected = patterns;
  ASSERT_TRUE(BandLimit(expected, 0.5).ok());
  ClampPatterns(expected);
  ASSERT_TRUE(ApplyConstraints(patterns, PatternConstraints{0.5}).ok());
  bool some_clamped = false;
  for (std::size_t i = 0; i < patterns.values().size(); ++i) {
    EXPECT_EQ(patterns.values()[i], expected.values()[i]);
    EXPECT_GE(patterns.values()[i], 0.0);
    EXPECT_LE(patterns.values()[i], 1.0);
    some_clamped |= patterns.values()[i] == 0.0 || patterns.values()[i] == 1.0;
  }
  EXPECT_TRUE(some_clamped);
}

TEST(ApplyConstraintsTest, NonFiniteValuesNeverEscape) {
  PatternSet patterns(1, 16, 0.5f);
  patterns.at(0, 3) = std::numeric_limits<float>::quiet_NaN();
  patterns.at(0, 4) = std::numeric_limits<float>::infinity();
  patterns.at(0, 5) = -std::numeric_limits<float>::infinity();
  ASSERT_TRUE(ApplyConstraints(patterns, PatternConstraints{0.5}).ok());
  for (float v : patterns.values()) {
    EXPECT_TRUE(std::isfinite(v));
    EXPECT_GE(v, 0.0f);
    EXPECT_LE(v, 1.0f);
  }
  // NaN -> 0.5, +inf -> 1, -inf -> 0 before band-limiting: the mean stays 0.5.
  double mean = 0.0;
  for (float v : patterns.values()) mean += v / 16.0;
  EXPECT_NEAR(mean, 0.5, 1e-6);
}

TEST(ApplyConstraintsTest, RefusesBadConstraints) {
  PatternSetD patterns(1, 16, 0.25);
  const Status status = ApplyConstraints(patterns, PatternConstraints{0.0});
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("band_limit"), std::string::npos);
  for (double v : patterns.values()) EXPECT_EQ(v, 0.25);
}

}  // namespace
}  // namespace sltune::core

TEST(CircularShift, ProjectedColumnShowsPatternColumnMinusShift) {
  sltune::core::PatternSet p(2, 10);
  for (int k = 0; k < 2; ++k)
    for (int n = 0; n < 10; ++n) p.at(k, n) = static_cast<float>(k * 100 + n);
  for (int shift : {0, 3, 9, 10, 13, -4}) {
    const auto q = sltune::core::CircularlyShifted(p, shift);
    for (int k = 0; k < 2; ++k)
      for (int n = 0; n < 10; ++n) EXPECT_EQ(q.at(k, n), p.at(k, (((n - shift) % 10) + 10) % 10)) << shift;
  }
  // A pixel that sees projected column g sees pattern column (g - shift) mod N.
  using sltune::core::ShiftedCorrespondence;
  EXPECT_FLOAT_EQ(ShiftedCorrespondence(7.25f, 3, 10), 4.25f);
  EXPECT_FLOAT_EQ(ShiftedCorrespondence(1.0f, 3, 10), 8.0f);
  EXPECT_FLOAT_EQ(ShiftedCorrespondence(2.6f, 3, 10), -0.4f);    // stays in [-0.5, N - 0.5) ...
  EXPECT_FLOAT_EQ(ShiftedCorrespondence(2.4f, 3, 10), 9.4f);     // ... or wraps into it
  EXPECT_FLOAT_EQ(ShiftedCorrespondence(3.4f, 3, 10), 0.4f);
  EXPECT_FLOAT_EQ(ShiftedCorrespondence(2.5f, 3, 10), -0.5f);    // ... with -0.5 inside
  EXPECT_TRUE(std::isnan(ShiftedCorrespondence(std::nanf(""), 3, 10)));
  // Shifting a pattern and its correspondence together is the identity.
  const auto q = sltune::core::CircularlyShifted(p, 4);
  for (int g = 0; g < 10; ++g) EXPECT_EQ(q.at(1, g), p.at(1, static_cast<int>(std::lround(ShiftedCorrespondence(g, 4, 10)))));
}
