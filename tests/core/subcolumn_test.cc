// Sub-column refinement (RefineColumns, decode.h): accuracy against the
// sub-column truth of a plane rendered with linearly interpolated patterns,
// agreement with a naive reference of both methods, the edge rules, and the
// refusals. The accuracy test prints "[subcolumn]" lines with the measured
// medians and the pass's cost next to Decode's (docs/numerics.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "reference_decoder.h"
#include "sltune/core/codes.h"
#include "sltune/core/decode.h"
#include "test_world.h"

namespace sltune {
namespace subcolumn_test {

using core::CorrespondenceMap;
using core::DecodeOptions;
using core::Decoder;
using core::DecoderSpec;
using core::ImageStack;
using core::PatternSet;
using core::SubcolumnMethod;
using core::SubcolumnOptions;

// testing::PlaneSystem's sub-column at pixel (x, y): u = 0.6 + slope x + 0.37 y
// with the slope its constructor picks (test_world.h). If that formula ever
// changes, the integer decode stops matching round(u) and the exactness
// check below fails first.
double PlaneColumn(int width, int height, int columns, int x, int y) {
  const double slope = (columns - 2.5 - 0.37 * (height - 1)) / width;
  return 0.6 + slope * x + 0.37 * y;
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

template <typename F>
double MedianMilliseconds(int reps, F&& body) {
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto start = std::chrono::steady_clock::now();
    body();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  return Median(t);
}

struct Code {
  const char* name;
  PatternSet patterns;
};

std::vector<Code> Codes(int n_cols) {
  std::vector<Code> codes;
  codes.push_back({"mps16", core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Mps16(n_cols)).value()});
  codes.push_back({"hamiltonian", core::MakeHamiltonian(core::HamiltonianSpec{n_cols, 4}).value()});
  codes.push_back({"mps16-f6", core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Preset(n_cols, 16.0, 6)).value()});
  codes.push_back({"random-bl", core::MakeRandomBandLimited(core::RandomCodeSpec{8, n_cols, 0.5, 3}).value()});
  return codes;
}

struct Accuracy {
  int exact = 0, decided = 0;
  double integer = 0, parabola = 0, interpolated = 0;  // median |column - truth| over exact pixels
  double decode_ms = 0, parabola_ms = 0, interpolated_ms = 0;
};

Accuracy Measure(const PatternSet& pats, const Decoder& dec, int width, int height, double noise, int bits) {
  const int n_cols = pats.num_columns();
  testing::PlaneSystem plane(width, height, n_cols);
  plane.noise = noise;
  plane.bits = bits;
  std::vector<float> images;
  EXPECT_TRUE(plane.Capture(pats, &images).ok());
  const ImageStack stack{pats.num_patterns(), height, width, images};
  Accuracy a;
  core::StatusOr<CorrespondenceMap> map = core::InvalidArgument("not run");
  a.decode_ms = MedianMilliseconds(3, [&] { map = core::Decode(dec, pats, stack, DecodeOptions{}); });
  EXPECT_TRUE(map.ok()) << map.status().ToString();
  if (!map.ok()) return a;
  core::StatusOr<std::vector<float>> parabola = core::InvalidArgument("not run");
  core::StatusOr<std::vector<float>> interpolated = core::InvalidArgument("not run");
  a.parabola_ms = MedianMilliseconds(
      3, [&] { parabola = core::RefineColumns(dec, pats, stack, *map, {SubcolumnMethod::kParabola}); });
  a.interpolated_ms = MedianMilliseconds(
      3, [&] { interpolated = core::RefineColumns(dec, pats, stack, *map, {SubcolumnMethod::kInterpolated}); });
  EXPECT_TRUE(parabola.ok() && interpolated.ok());
  if (!parabola.ok() || !interpolated.ok()) return a;
  std::vector<double> e_int, e_par, e_lin;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      const int c = map->column[i];
      if (c < 0) continue;
      ++a.decided;
      const double truth = PlaneColumn(width, height, n_cols, x, y);
      if (std::abs(c - truth) > 0.5) continue;
      ++a.exact;
      e_int.push_back(std::abs(c - truth));
      e_par.push_back(std::abs((*parabola)[i] - truth));
      e_lin.push_back(std::abs((*interpolated)[i] - truth));
    }
  a.integer = Median(e_int);
  a.parabola = Median(e_par);
  a.interpolated = Median(e_lin);
  return a;
}

// The acceptance measurement: K = 4 (MPS16, Hamiltonian) and K = 8 (MPS with
// six frequencies, random band-limited), ZNCC_1, ZNCC_5 and an identity
// ZNCC-NN_5 (which must equal ZNCC_5), noiseless, with a 12-bit and with an
// 8-bit camera, on two planes: about one projector column per camera pixel,
// and 1.6 (the virtual rig's presets: 640 pixels across 1024 columns).
//
// Asserted where the integer decode's error is its rounding: every noiseless
// case, and K = 8 at every noise. Printed only: K = 4 with noise. A
// Hamiltonian K = 4 edge spans 1024 / 12 ~ 85 columns, so a column moves a
// code value by ~0.012: noise 0.002 is already ~0.2 column and 0.01 ~1
// column, and refinement removes the rounding, not the decode's own noise.
// MPS16 at K = 4 decodes exactly only near integer columns (its codes are
// ~1e-4 apart under ZNCC), a biased ~12% of the pixels, so only the
// interpolation's exactness is asserted there.
TEST(RefineColumns, BeatsTheIntegerDecodeOnLerpRenderedPlanes) {
  const int n_cols = 1024, height = 8;
  for (const int width : {1000, 640}) {
    for (const auto& code : Codes(n_cols)) {
      const int k = code.patterns.num_patterns();
      const bool structured = std::string(code.name) != "random-bl";
      for (const double noise : {0.0, 0.002, 0.01}) {
        const int bits = noise == 0 ? 0 : noise < 0.005 ? 12 : 8;
        Accuracy zncc5;
        for (const char* decoder : {"zncc", "zncc5", "zncc-nn5"}) {
          const auto dec = Decoder::Create(DecoderSpec::Parse(decoder).value(), k).value();
          const Accuracy a = Measure(code.patterns, dec, width, height, noise, bits);
          const double exact = static_cast<double>(a.exact) / (width * height);
          std::printf("[subcolumn] %.2f col/px %-11s K=%d %-8s noise %-5g (%2d bits) exact %5.1f%%  median |err| "
                      "integer %.3f parabola %.4f interpolated %.4f  decode %.2f ms, parabola %.2f ms (%.1f%%), "
                      "interpolated %.2f ms (%.1f%%)\n",
                      PlaneColumn(width, height, n_cols, 1, 0) - PlaneColumn(width, height, n_cols, 0, 0), code.name,
                      k, decoder, noise, bits, 100.0 * exact, a.integer, a.parabola, a.interpolated, a.decode_ms,
                      a.parabola_ms, 100.0 * a.parabola_ms / a.decode_ms, a.interpolated_ms,
                      100.0 * a.interpolated_ms / a.decode_ms);
          const std::string what = std::string(code.name) + " " + decoder + " noise " + std::to_string(noise) +
                                   " width " + std::to_string(width);
          const bool p1 = std::string(decoder) == "zncc";
          if (std::string(decoder) == "zncc5") zncc5 = a;
          if (std::string(decoder) == "zncc-nn5") {  // identity ZNCC-NN_5 = ZNCC_5, through the NN code path
            EXPECT_NEAR(a.exact, zncc5.exact, width * height / 500) << what;  // g(x) = x to float rounding
            EXPECT_NEAR(a.interpolated, zncc5.interpolated, 2e-3) << what;
            EXPECT_NEAR(a.parabola, zncc5.parabola, 2e-3) << what;
          }
          if (noise > 0 && k == 4) continue;
          EXPECT_GT(a.exact, width * height / 20) << what;  // enough pixels for a median
          // p = 1 on a linear, sharp rendering: the interpolation is the image's own model.
          if (p1) {
            EXPECT_LT(a.interpolated, 0.3 * a.integer) << what;
          }
          if (exact < 0.5) continue;
          // An unbiased set: the integer error is a uniform rounding's, and the
          // default method (the parabola) is well below it; random band-limited
          // patterns have components of 4-column period, which three samples
          // of the score resolve less well.
          EXPECT_NEAR(a.integer, 0.25, 0.05) << what;
          EXPECT_LT(a.parabola, (structured ? 0.4 : 0.75) * a.integer) << what;
        }
      }
    }
  }
}

// Both methods against a naive double-precision reference (reference_decoder.h,
// which shares no code with core) for a ZNCC-NN decoder away from identity:
// the parabola through the reference's three scores, and the interpolated
// maximum found by a fine scan of t over [c - 0.5, c + 0.5].
TEST(RefineColumns, MatchesANaiveReferenceOfBothMethods) {
  // Smooth patterns, so that scores peak between columns (between white-noise
  // columns the interpolated score has its cusp at c and nothing moves).
  const int n_cols = 64, width = 40, height = 3;
  const auto pats = core::MakeRandomBandLimited(core::RandomCodeSpec{4, n_cols, 0.3, 21}).value();
  testing::PlaneSystem plane(width, height, n_cols);
  plane.noise = 0.01;
  std::vector<float> images;
  ASSERT_TRUE(plane.Capture(pats, &images).ok());
  for (const char* s : {"zncc3", "zncc-nn3"}) {
    const auto spec = DecoderSpec::Parse(s).value();
    // A quarter of the way from identity to PerturbedDecoder: every block
    // matters, yet scores still peak between columns (the full perturbation
    // gives most pixels a cusp at c, where nothing would be tested).
    core::DecoderD dec_d = core::DecoderD::Create(spec, 4, 7).value();
    if (dec_d.learnable()) {
      const core::DecoderD far = testing::PerturbedDecoder(spec, 4, 7);
      std::vector<double> mild(dec_d.params().begin(), dec_d.params().end());
      for (std::size_t i = 0; i < mild.size(); ++i) mild[i] += 0.25 * (far.params()[i] - mild[i]);
      ASSERT_TRUE(dec_d.SetParams(mild).ok());
    }
    const Decoder dec = dec_d.Cast<float>();
    core::PatternSetD pats_d(4, n_cols);
    for (std::size_t i = 0; i < pats.values().size(); ++i) pats_d.values()[i] = pats.values()[i];
    const testing::Reference ref(dec_d, pats_d);
    std::vector<double> images_d(images.begin(), images.end());
    const core::TrainingBatchT<double> view{4, height, width, images_d, {}};
    const ImageStack stack{4, height, width, images};
    const auto map = core::Decode(dec, pats, stack, DecodeOptions{}).value();
    const auto par = core::RefineColumns(dec, pats, stack, map, {SubcolumnMethod::kParabola}).value();
    const auto lin = core::RefineColumns(dec, pats, stack, map, {SubcolumnMethod::kInterpolated}).value();
    // Transformed column features before centring and normalisation (y of decoder.h).
    auto transformed = [&](int n) {
      auto f = ref.ColumnFeature(n);
      if (dec_d.learnable()) {
        for (double& v : f) v = ref.Response(v, nullptr);
        f = ref.Residual(f, false, nullptr);
      }
      return f;
    };
    auto dot = [](const std::vector<double>& a, const std::vector<double>& b) {
      double d = 0;
      for (std::size_t i = 0; i < a.size(); ++i) d += a[i] * b[i];
      return d;
    };
    int moved = 0;
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * width + x;
        const int c = map.column[i];
        ASSERT_GE(c, 0);
        const auto u = ref.PixelVector(view, y, x, nullptr);
        auto score_at = [&](double t) {  // score against features interpolated at t
          const int n0 = std::clamp(static_cast<int>(std::floor(t)), 0, n_cols - 2);
          const double f = t - n0;
          auto a0 = transformed(n0), a1 = transformed(n0 + 1);
          for (std::size_t j = 0; j < a0.size(); ++j) a0[j] = (1 - f) * a0[j] + f * a1[j];
          return dot(u, testing::Reference::Normalize(a0));
        };
        if (c > 0 && c + 1 < n_cols) {
          const double zm = score_at(c - 1), z0 = score_at(c), zp = score_at(c + 1);
          const double curvature = zm - 2 * z0 + zp;
          const double want = curvature < 0 ? c + std::clamp(0.5 * (zm - zp) / curvature, -0.5, 0.5) : c;
          EXPECT_NEAR(par[i], want, 2e-4) << s << " parabola at " << x << "," << y;
        }
        double best_t = c, best = score_at(c);
        for (int step = -500; step <= 500; ++step) {
          const double t = c + step * 1e-3;
          if (t < 0 || t > n_cols - 1) continue;
          const double z = score_at(t);
          if (z > best) {
            best = z;
            best_t = t;
          }
        }
        // The scan's grid is 1e-3; its maximum and ours must score alike.
        EXPECT_NEAR(lin[i], best_t, 2e-3) << s << " interpolated at " << x << "," << y;
        EXPECT_GE(score_at(lin[i]), best - 1e-6) << s << " interpolated at " << x << "," << y;
        moved += lin[i] != static_cast<float>(c);
      }
    EXPECT_GT(moved, width * height / 4) << s;  // the check is not empty (120 and 45 of 120 moved)
  }
}

// Noiseless, p = 1: the pixel reads albedo * lerp(patterns, u) + ambient, an
// affine image of the interpolated column feature, so kInterpolated recovers u
// to float rounding wherever the integer decode is right.
TEST(RefineColumns, InterpolationIsExactOnNoiselessLinearRendering) {
  const int n_cols = 256, width = 240, height = 4;
  const auto pats = core::MakeRandomBandLimited(core::RandomCodeSpec{6, n_cols, 0.3, 9}).value();
  testing::PlaneSystem plane(width, height, n_cols);
  std::vector<float> images;
  ASSERT_TRUE(plane.Capture(pats, &images).ok());
  const ImageStack stack{6, height, width, images};
  const auto dec = Decoder::Create(DecoderSpec::Parse("zncc").value(), 6).value();
  const auto map = core::Decode(dec, pats, stack, DecodeOptions{}).value();
  const auto lin = core::RefineColumns(dec, pats, stack, map, {SubcolumnMethod::kInterpolated}).value();
  double worst = 0;
  int checked = 0;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      const double truth = PlaneColumn(width, height, n_cols, x, y);
      if (map.column[i] < 0 || std::abs(map.column[i] - truth) > 0.5) continue;
      worst = std::max(worst, std::abs(lin[i] - truth));
      ++checked;
    }
  EXPECT_GT(checked, width * height * 85 / 100);
  EXPECT_LT(worst, 2e-3);
}

TEST(RefineColumns, UndecidedIsNanAndEndsAndFlatScoresKeepTheColumn) {
  const int n_cols = 32, width = 6;
  const auto pats = testing::RandomPatterns<float>(4, n_cols, 4);
  // Row 0: pixels observing columns 0, 31 (the ends), a constant pixel, an
  // undecided pixel, a pixel half-way between 10 and 11, a NaN pixel.
  std::vector<float> img(4 * width);
  for (int k = 0; k < 4; ++k) {
    img[k * width + 0] = pats.at(k, 0);
    img[k * width + 1] = pats.at(k, n_cols - 1);
    img[k * width + 2] = 0.5f;
    img[k * width + 3] = pats.at(k, 5);
    img[k * width + 4] = 0.5f * (pats.at(k, 10) + pats.at(k, 11));
    img[k * width + 5] = k == 2 ? std::numeric_limits<float>::quiet_NaN() : 0.3f;
  }
  const ImageStack stack{4, 1, width, img};
  const auto dec = Decoder::Create(DecoderSpec::Parse("zncc").value(), 4).value();
  // A map as a caller might hand it over: every pixel decided but pixel 3;
  // the constant and NaN pixels (which Decode would leave undecided) too.
  CorrespondenceMap map{1, width, {0, n_cols - 1, 7, -1, 10, 12}, {}};
  for (const auto method : {SubcolumnMethod::kParabola, SubcolumnMethod::kInterpolated}) {
    const auto r = core::RefineColumns(dec, pats, stack, map, {method}).value();
    ASSERT_EQ(r.size(), static_cast<std::size_t>(width));
    EXPECT_TRUE(std::isnan(r[3]));
    EXPECT_EQ(r[2], 7.0f);   // zero-variance pixel: every score 0, flat
    EXPECT_EQ(r[5], 12.0f);  // non-finite feature zeroed as in Decode: flat
    // Between white-noise columns the parabola has no model to fit: only its
    // bound is checked (below); the interpolation is exact.
    if (method == SubcolumnMethod::kInterpolated) {
      EXPECT_NEAR(r[4], 10.5, 1e-4);
    }
    if (method == SubcolumnMethod::kParabola) {
      EXPECT_EQ(r[0], 0.0f);
      EXPECT_EQ(r[1], static_cast<float>(n_cols - 1));
    } else {  // one side only, and the pixel sits on its column
      EXPECT_NEAR(r[0], 0.0f, 1e-4);
      EXPECT_NEAR(r[1], n_cols - 1, 1e-4);
    }
    for (int x = 0; x < width; ++x) {
      if (map.column[x] >= 0) {
        EXPECT_LE(std::abs(r[x] - map.column[x]), 0.5f) << x;
      }
    }
  }
}

TEST(RefineColumns, BadInputsAreRefusedWithTheField) {
  const auto pats = testing::RandomPatterns<float>(4, 16, 2);
  const std::vector<float> img(4 * 2 * 3, 0.5f);
  const ImageStack stack{4, 2, 3, img};
  const auto dec = Decoder::Create(DecoderSpec::Parse("zncc").value(), 4).value();
  const CorrespondenceMap good{2, 3, std::vector<std::int32_t>(6, 3), {}};
  auto message = [&](const CorrespondenceMap& map, const SubcolumnOptions& opt, const Decoder& d) {
    const auto r = core::RefineColumns(d, pats, stack, map, opt);
    EXPECT_FALSE(r.ok());
    return r.ok() ? std::string() : r.status().ToString();
  };
  EXPECT_TRUE(core::RefineColumns(dec, pats, stack, good).ok());
  SubcolumnOptions tile0;
  tile0.tile_pixels = 0;
  EXPECT_NE(message(good, tile0, dec).find("tile_pixels must be in [1, 65536], got 0"), std::string::npos);
  SubcolumnOptions bad_method;
  bad_method.method = static_cast<SubcolumnMethod>(7);
  EXPECT_NE(message(good, bad_method, dec).find("method"), std::string::npos);
  const CorrespondenceMap small{1, 3, std::vector<std::int32_t>(3, 3), {}};
  EXPECT_NE(message(small, {}, dec).find("map must be images' height x width = 2 x 3"), std::string::npos);
  CorrespondenceMap out = good;
  out.column[4] = 16;
  EXPECT_NE(message(out, {}, dec).find("map.column at x=1, y=1 must be -1 (undecided) or in [0, 15], got 16"),
            std::string::npos);
  out.column[4] = -2;
  EXPECT_NE(message(out, {}, dec).find("got -2"), std::string::npos);
  const auto dec6 = Decoder::Create(DecoderSpec::Parse("zncc").value(), 6).value();
  EXPECT_NE(message(good, {}, dec6).find("num_patterns mismatch"), std::string::npos);
}

}  // namespace subcolumn_test
}  // namespace sltune
