// White-box tests of the vectorised per-row kernels (core/src/kernels.h).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "kernels.h"

namespace sltune {
namespace {

using namespace core::internal;

TEST(Kernels, ExpNonPositiveIsAccurateOverItsDomain) {
  double worst = 0;
  for (int i = 0; i <= 1000000; ++i) {
    const float x = kExpFlushBelow * static_cast<float>(i) / 1000000.0f;
    const double ref = std::exp(static_cast<double>(x));
    worst = std::max(worst, std::abs(ExpNonPositive(x) - ref) / ref);
  }
  EXPECT_LT(worst, 2e-7);
  EXPECT_EQ(ExpNonPositive(0.0f), 1.0f);
  // Below the domain: exactly 0 (never NaN or subnormal; subnormal_test.cc).
  for (float x : {-45.0f, -88.0f, -1e4f, -1e30f, -std::numeric_limits<float>::infinity()})
    EXPECT_EQ(ExpNonPositive(x), 0.0f);
  EXPECT_TRUE(std::isnan(ExpNonPositive(std::numeric_limits<float>::quiet_NaN())));
}

TEST(Kernels, ArgmaxFindsTheFirstMaximumForEveryLengthAndPosition) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int n = 1; n <= 41; ++n)
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<float> s(n);
      for (float& v : s) v = u(rng);
      if (trial % 3 == 0) {  // ties: the first occurrence wins
        const int a = trial % n, b = (trial * 7 + 3) % n;
        s[a] = s[b] = 2.0f;
      }
      int want = 0;
      for (int i = 1; i < n; ++i)
        if (s[i] > s[want]) want = i;
      float best = 0;
      EXPECT_EQ(RowArgmax(s.data(), n, &best), want) << "n=" << n << " trial=" << trial;
      EXPECT_EQ(best, s[want]);
      EXPECT_EQ(RowMax(s.data(), n), s[want]);
    }
}

TEST(Kernels, SoftmaxPenaltyRowMatchesDoublePrecision) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int n : {1, 7, 8, 9, 64, 1027})
    for (float tau : {1.0f, 200.0f, 1e4f}) {
      std::vector<float> s(n), r(n);
      for (int i = 0; i < n; ++i) {
        s[i] = u(rng);
        r[i] = std::abs(u(rng)) * 5;
      }
      std::vector<double> sd(s.begin(), s.end()), rd(r.begin(), r.end());
      const float lf = SoftmaxPenaltyRow(s.data(), r.data(), n, tau, 0.5f);
      const double ld = SoftmaxPenaltyRow(sd.data(), rd.data(), n, static_cast<double>(tau), 0.5);
      EXPECT_NEAR(lf, ld, (1e-5 + 5e-7 * tau) * std::max(1.0, ld)) << n << " " << tau;
      // float's exponent tau * (s - max) carries an absolute rounding error of
      // ~2.5e-7 tau (one ulp of s - max, times tau), so the attainable relative accuracy degrades with tau
      // (5e-3 at tau = 1e4); gradients are compared on the row's own scale.
      double gmax = 0, rmax = 0;
      for (double g : sd) gmax = std::max(gmax, std::abs(g));
      for (double v : rd) rmax = std::max(rmax, v);
      const double scale = std::max(gmax, 1e-6 * tau * 0.5 * rmax);
      for (int i = 0; i < n; ++i) {
        ASSERT_TRUE(std::isfinite(s[i]));
        EXPECT_NEAR(s[i], sd[i], (1e-4 + 5e-7 * tau) * scale) << n << " " << tau << " " << i;
      }
    }
}

}  // namespace
}  // namespace sltune
