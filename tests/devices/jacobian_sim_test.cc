// The optical Jacobian on the virtual rig, through the Rig interface only
// (devices::RigImagingSystem), checked against oracles measured by brute
// force, in groups of columns 32 apart (so no pixel ever sees two raised
// columns), on the same board with the camera noise switched off:
//  - "secant" oracle: the same step h = 0.1 and the same 8-bit quantisation as
//    the optical probes: what the strided probes must reproduce exactly;
//  - "derivative" oracle: 16-bit camera and projector, h = 0.005: the
//    simulator's Jacobian itself to within about 1%.
// Then the optics check of issue 4: the total pattern gradient with the image
// gradient chained through the optical Jacobian agrees with the one chained
// through the oracles (cosine similarity >= 0.95).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include "sltune/core/codes.h"
#include "sltune/core/decoder.h"
#include "sltune/core/ground_truth.h"
#include "sltune/core/jacobian.h"
#include "sltune/core/loss.h"
#include "sltune/core/penalty.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices {
namespace {

constexpr int kPatterns = 4;
constexpr int kOracleRadius = 6;                   // oracle window: round(truth) -+ 6
constexpr int kOracleWindow = 2 * kOracleRadius + 1;
constexpr int kOracleGroup = 32;                   // columns raised together are 32 apart

// The oracle, for the minibatch rows only: per row-local pixel, the first
// column of its window (round(true column) - 6, not clamped) and, per pattern,
// 13 forward differences (columns outside the projector stay 0).
struct Oracle {
  std::vector<int> first;      // [r][x], INT32_MIN = no truth
  std::vector<float> values;   // [k][r][x][13]
};

struct Board {
  std::unique_ptr<Rig> noisy, quiet, fine;
  std::unique_ptr<RigImagingSystem> noisy_system, quiet_system, fine_system;
  sim::SimTruth truth;
  core::GroundTruth gt;
  core::PatternSet patterns;
  std::vector<int> rows;  // the minibatch: 15% of the rows
  Oracle oracle;      // secant: h = 0.1, 8 bits
  Oracle derivative;  // h = 0.005, 16 bits
  int width = 0, height = 0, columns = 0;
};

// Brute force on the noise-free rig: the same forward difference (+h, or -h
// where c + h > 1) as the optical probes, but only every 32nd column at once,
// so no pixel ever sees two raised columns.
Oracle MeasureOracle(RigImagingSystem& system, const core::PatternSet& pats, const std::vector<float>& truth,
                     const std::vector<int>& rows, float h) {
  const int w = system.width(), n_count = system.num_columns();
  const std::size_t plane = static_cast<std::size_t>(w) * system.height();
  const std::size_t local = rows.size() * static_cast<std::size_t>(w);
  Oracle o;
  o.first.assign(local, INT32_MIN);
  o.values.assign(kPatterns * local * kOracleWindow, 0.0f);
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (int x = 0; x < w; ++x) {
      const float u = truth[static_cast<std::size_t>(rows[r]) * w + x];
      if (std::isfinite(u)) o.first[r * w + x] = static_cast<int>(std::lround(u)) - kOracleRadius;
    }
  std::vector<float> probe(pats.values().size()), delta(probe.size());
  for (std::size_t i = 0; i < probe.size(); ++i) {
    const float c = pats.values()[i];
    probe[i] = c + h <= 1.0f ? c + h : c - h;
    delta[i] = probe[i] - c;
  }
  std::vector<float> base;
  EXPECT_TRUE(system.Capture(pats, &base).ok());
  constexpr int kGroupsPerCapture = 4;
  for (int g0 = 0; g0 < kOracleGroup; g0 += kGroupsPerCapture) {
    core::PatternSet batch(kGroupsPerCapture * kPatterns, n_count);
    for (int q = 0; q < kGroupsPerCapture; ++q)
      for (int k = 0; k < kPatterns; ++k)
        for (int n = 0; n < n_count; ++n) {
          const std::size_t i = static_cast<std::size_t>(k) * n_count + n;
          batch.at(q * kPatterns + k, n) = n % kOracleGroup == g0 + q ? probe[i] : pats.values()[i];
        }
    std::vector<float> images;
    EXPECT_TRUE(system.Capture(batch, &images).ok());
    for (int q = 0; q < kGroupsPerCapture; ++q) {
      const int g = g0 + q;
      for (int k = 0; k < kPatterns; ++k)
        for (std::size_t r = 0; r < rows.size(); ++r)
          for (int x = 0; x < w; ++x) {
            const std::size_t l = r * w + x;
            if (o.first[l] == INT32_MIN) continue;
            const int offset = ((g - o.first[l]) % kOracleGroup + kOracleGroup) % kOracleGroup;
            const int n = o.first[l] + offset;
            if (offset >= kOracleWindow || n < 0 || n >= n_count) continue;
            const std::size_t m = static_cast<std::size_t>(rows[r]) * w + x;
            const float diff = images[(q * kPatterns + k) * plane + m] - base[k * plane + m];
            o.values[(k * local + l) * kOracleWindow + offset] = diff / delta[static_cast<std::size_t>(k) * n_count + n];
          }
    }
  }
  return o;
}

// Passes captures through, timing them (to split an acquisition's time).
class TimedSystem final : public core::ImagingSystem {
 public:
  explicit TimedSystem(core::ImagingSystem& inner) : inner_(inner) {}
  int num_columns() const override { return inner_.num_columns(); }
  int width() const override { return inner_.width(); }
  int height() const override { return inner_.height(); }
  core::Status Capture(const core::PatternSet& patterns, std::vector<float>* images) override {
    const auto t0 = std::chrono::steady_clock::now();
    core::Status st = inner_.Capture(patterns, images);
    capture_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return st;
  }
  double capture_ms = 0.0;

 private:
  core::ImagingSystem& inner_;
};

Board& TheBoard() {
  static Board* board = [] {
    auto* b = new Board;
    auto scene = sim::LoadScene("board");
    EXPECT_TRUE(scene.ok()) << scene.status().ToString();
    sim::Scene quiet = *scene;
    quiet.camera.shot_noise = false;
    quiet.camera.read_noise = 0.0;
    sim::Scene fine = quiet;
    fine.camera.bits = 16;
    fine.projector.bits = 16;
    auto noisy_rig = sim::CreateVirtualRig(*scene);
    auto quiet_rig = sim::CreateVirtualRig(quiet);
    auto fine_rig = sim::CreateVirtualRig(fine);
    EXPECT_TRUE(noisy_rig.ok() && quiet_rig.ok() && fine_rig.ok());
    b->noisy = std::move(noisy_rig).value();
    b->quiet = std::move(quiet_rig).value();
    b->fine = std::move(fine_rig).value();
    for (Rig* rig : {b->noisy.get(), b->quiet.get(), b->fine.get()}) EXPECT_TRUE(rig->Acquire("jacobian-test").ok());
    b->noisy_system = std::make_unique<RigImagingSystem>(*b->noisy, "jacobian-test");
    b->quiet_system = std::make_unique<RigImagingSystem>(*b->quiet, "jacobian-test");
    b->fine_system = std::make_unique<RigImagingSystem>(*b->fine, "jacobian-test");
    b->width = b->noisy_system->width();
    b->height = b->noisy_system->height();
    b->columns = b->noisy_system->num_columns();
    b->truth = sim::TruthOf(*b->noisy).value();
    // Ground truth through the rig, as tuning has it.
    auto gt = core::AcquireGroundTruth(*b->noisy_system, core::GroundTruthSpec::Default(b->columns));
    EXPECT_TRUE(gt.ok()) << gt.status().ToString();
    b->gt = std::move(gt).value();
    core::RandomCodeSpec code;
    code.num_patterns = kPatterns;
    code.num_columns = b->columns;
    code.band_limit = 0.5;
    code.seed = 3;
    b->patterns = core::MakeRandomBandLimited(code).value();
    std::vector<int> all(b->height);
    for (int y = 0; y < b->height; ++y) all[y] = y;
    std::mt19937_64 rng(5);
    std::shuffle(all.begin(), all.end(), rng);
    b->rows.assign(all.begin(), all.begin() + static_cast<int>(std::lround(0.15 * b->height)));
    std::sort(b->rows.begin(), b->rows.end());
    b->oracle = MeasureOracle(*b->quiet_system, b->patterns, b->truth.column, b->rows, 0.1f);
    b->derivative = MeasureOracle(*b->fine_system, b->patterns, b->truth.column, b->rows, 0.005f);
    return b;
  }();
  return *board;
}

struct Agreement {
  double relative_error = 0.0;  // |J - oracle| / |oracle| over the window entries
  double missed_energy = 0.0;   // oracle energy outside the optical windows, fraction
  long long entries = 0;
};

Agreement Compare(const core::SparseJacobian& jac, const Board& b, const Oracle& oracle) {
  const int w = b.width;
  const std::size_t local = b.rows.size() * static_cast<std::size_t>(w);
  double err = 0.0, ref = 0.0, total = 0.0, inside = 0.0;
  Agreement a;
  for (int k = 0; k < kPatterns; ++k)
    for (std::size_t r = 0; r < b.rows.size(); ++r)
      for (int x = 0; x < w; ++x) {
        const std::size_t l = r * w + x;
        const std::size_t m = static_cast<std::size_t>(b.rows[r]) * w + x;
        const int of = oracle.first[l], f = jac.first[m];
        if (of == INT32_MIN || f < 0) continue;
        const float* ov = oracle.values.data() + (k * local + l) * kOracleWindow;
        for (int i = 0; i < kOracleWindow; ++i) {
          const double v = ov[i];
          total += v * v;
          const int n = of + i;
          if (n >= f && n < f + jac.stride) inside += v * v;
        }
        for (int bb = 0; bb < jac.stride; ++bb) {
          const int i = f + bb - of;
          const double o = i >= 0 && i < kOracleWindow ? ov[i] : 0.0;
          const double e = jac.at(k, m, bb) - o;
          err += e * e;
          ref += o * o;
          ++a.entries;
        }
      }
  a.relative_error = std::sqrt(err / std::max(ref, 1e-30));
  a.missed_energy = 1.0 - inside / std::max(total, 1e-30);
  return a;
}

TEST(JacobianOnTheVirtualRig, OpticalStridedAgreesWithTheBruteForceOracle) {
  Board& b = TheBoard();
  core::JacobianSpec spec;  // B = 7, h = 0.1, 1 sample
  // Same noise-free board: the strided probes reproduce the oracle.
  const long long before = b.quiet_system->captures();
  auto quiet = core::AcquireJacobian(*b.quiet_system, b.patterns, b.gt.column, spec);
  ASSERT_TRUE(quiet.ok()) << quiet.status().ToString();
  EXPECT_EQ(b.quiet_system->captures() - before, spec.CapturesFor(kPatterns));
  const Agreement aq = Compare(*quiet, b, b.oracle);
  // The noisy board (shot and read noise, 8 bits), plain and Hadamard.
  TimedSystem timed(*b.noisy_system);
  const auto t0 = std::chrono::steady_clock::now();
  auto noisy = core::AcquireJacobian(timed, b.patterns, b.gt.column, spec);
  const double acquire_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(noisy.ok()) << noisy.status().ToString();
  const Agreement an = Compare(*noisy, b, b.oracle);
  // Re-acquiring into the same object (what a tuning loop does every 15
  // iterations) reuses its memory.
  core::SparseJacobian again = *noisy;
  const auto t1 = std::chrono::steady_clock::now();
  ASSERT_TRUE(core::AcquireJacobianInto(timed, b.patterns, b.gt.column, spec, {}, &again).ok());
  const double reacquire_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
  core::JacobianSpec had = spec;
  had.hadamard = true;
  auto hadamard = core::AcquireJacobian(*b.noisy_system, b.patterns, b.gt.column, had);
  ASSERT_TRUE(hadamard.ok()) << hadamard.status().ToString();
  const Agreement ah = Compare(*hadamard, b, b.oracle);
  const Agreement ad = Compare(*quiet, b, b.derivative);
  const Agreement adn = Compare(*noisy, b, b.derivative);
  const int support = core::MeasureColumnSupport(*noisy);
  const int support_quiet = core::MeasureColumnSupport(*quiet);
  std::printf("[jacobian board] captures per acquisition %d (K = %d, B = %d; Hadamard %d), %.0f ms, again into the same object %.0f ms "
              "(captures %.0f ms of the two)\n",
              spec.CapturesFor(kPatterns), kPatterns, spec.stride, had.CapturesFor(kPatterns), acquire_ms, reacquire_ms,
              timed.capture_ms);
  std::printf("[jacobian board] vs oracle: noise-free rel. error %.2e, noisy plain %.3f, noisy Hadamard %.3f "
              "(%lld entries); oracle energy outside the B-window %.2e\n",
              aq.relative_error, an.relative_error, ah.relative_error, an.entries, an.missed_energy);
  std::printf("[jacobian board] vs the derivative oracle (16 bits, h = 0.005): noise-free rel. error %.3f, "
              "noisy %.3f\n", ad.relative_error, adn.relative_error);
  std::printf("[jacobian board] column support (99th percentile of 8x8 tiles): noise-free %d, noisy %d of B = %d\n",
              support_quiet, support, spec.stride);
  EXPECT_GT(aq.entries, 100000);
  EXPECT_LT(aq.relative_error, 0.01);
  EXPECT_LT(aq.missed_energy, 1e-3) << "a 7-column window holds the board's whole response";
  EXPECT_LT(an.relative_error, 0.5);
  EXPECT_LT(ah.relative_error, an.relative_error) << "Hadamard multiplexing lowers the noise";
  EXPECT_LT(support, spec.stride) << "the board's defocus (0.6 columns) is well inside B = 7";
  EXPECT_LT(support_quiet, spec.stride);
}

double Cosine(const std::vector<double>& a, const std::vector<double>& b) {
  double ab = 0, aa = 0, bb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ab += a[i] * b[i];
    aa += a[i] * a[i];
    bb += b[i] * b[i];
  }
  return ab / std::sqrt(std::max(aa * bb, 1e-300));
}

TEST(JacobianOnTheVirtualRig, OpticalGradientAgreesWithTheOracleGradient) {
  Board& b = TheBoard();
  const int w = b.width, n_count = b.columns;
  const std::size_t plane = static_cast<std::size_t>(w) * b.height;
  const std::size_t local = b.rows.size() * static_cast<std::size_t>(w);
  // One tuning iteration's data: capture, minibatch, loss and its gradients.
  std::vector<float> images;
  ASSERT_TRUE(b.noisy_system->Capture(b.patterns, &images).ok());
  std::vector<float> batch_images(kPatterns * local), batch_truth(local);
  for (int k = 0; k < kPatterns; ++k)
    for (std::size_t r = 0; r < b.rows.size(); ++r)
      std::copy_n(images.begin() + static_cast<std::ptrdiff_t>(k * plane + static_cast<std::size_t>(b.rows[r]) * w),
                  w, batch_images.begin() + static_cast<std::ptrdiff_t>((k * b.rows.size() + r) * w));
  for (std::size_t r = 0; r < b.rows.size(); ++r)
    std::copy_n(b.gt.column.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(b.rows[r]) * w), w,
                batch_truth.begin() + static_cast<std::ptrdiff_t>(r * w));
  core::TrainingBatch batch{kPatterns, static_cast<int>(b.rows.size()), w, batch_images, batch_truth};
  core::DecoderSpec dspec;
  dspec.kind = core::DecoderKind::kZnccNN;
  dspec.neighborhood = 5;
  auto decoder = core::Decoder::Create(dspec, kPatterns, 1);
  ASSERT_TRUE(decoder.ok());
  auto grads = core::ComputeLossAndGradients(*decoder, b.patterns, core::Penalty::Tolerance(0), batch,
                                             core::LossOptions{});
  ASSERT_TRUE(grads.ok()) << grads.status().ToString();

  // The optical Jacobian on the noisy board, reusing the iteration's capture as
  // its base, chained through ChainImageGradient.
  core::JacobianSpec spec;
  auto jac = core::AcquireJacobian(*b.noisy_system, b.patterns, b.gt.column, spec, images);
  ASSERT_TRUE(jac.ok()) << jac.status().ToString();
  std::vector<float> optical(grads->d_patterns.begin(), grads->d_patterns.end());
  ASSERT_TRUE(core::ChainImageGradient(*jac, b.rows, grads->d_images, 0, optical).ok());
  std::vector<float> chained_only(optical.size(), 0.0f);
  ASSERT_TRUE(core::ChainImageGradient(*jac, b.rows, grads->d_images, 0, chained_only).ok());

  // The oracles' chained gradients, summed here independently.
  const std::vector<double> direct(grads->d_patterns.begin(), grads->d_patterns.end());
  auto chain_oracle = [&](const Oracle& oracle) {
    std::vector<double> chain(static_cast<std::size_t>(kPatterns) * n_count, 0.0);
    for (int k = 0; k < kPatterns; ++k)
      for (std::size_t l = 0; l < local; ++l) {
        const int of = oracle.first[l];
        if (of == INT32_MIN) continue;
        const double g = grads->d_images[k * local + l];
        for (int i = 0; i < kOracleWindow; ++i) {
          const int n = of + i;
          if (n >= 0 && n < n_count)
            chain[static_cast<std::size_t>(k) * n_count + n] += g * oracle.values[(k * local + l) * kOracleWindow + i];
        }
      }
    return chain;
  };
  auto plus_direct = [&](std::vector<double> chain) {
    for (std::size_t i = 0; i < chain.size(); ++i) chain[i] += direct[i];
    return chain;
  };
  const std::vector<double> total_optical(optical.begin(), optical.end());
  const std::vector<double> chain_optical(chained_only.begin(), chained_only.end());
  const std::vector<double> chain_secant = chain_oracle(b.oracle), chain_derivative = chain_oracle(b.derivative);
  double norm_direct = 0, norm_chain = 0;
  for (std::size_t i = 0; i < direct.size(); ++i) {
    norm_direct += direct[i] * direct[i];
    norm_chain += chain_derivative[i] * chain_derivative[i];
  }
  const double cos_total = Cosine(total_optical, plus_direct(chain_secant));
  const double cos_chain = Cosine(chain_optical, chain_secant);
  const double cos_total_d = Cosine(total_optical, plus_direct(chain_derivative));
  const double cos_chain_d = Cosine(chain_optical, chain_derivative);
  std::printf("[optics check board] ZNCC-NN_5, K = %d, %zu rows, loss %.4f over %lld pixels, "
              "|chained| / |through column features| %.2f\n",
              kPatterns, b.rows.size(), grads->loss, static_cast<long long>(grads->valid_pixels),
              std::sqrt(norm_chain / std::max(norm_direct, 1e-300)));
  std::printf("[optics check board] cosine(total gradient): vs secant oracle %.4f, vs derivative oracle %.4f; "
              "cosine(chained part): %.4f, %.4f\n",
              cos_total, cos_total_d, cos_chain, cos_chain_d);
  EXPECT_GE(cos_total, 0.95);
  EXPECT_GE(cos_total_d, 0.95);
  EXPECT_GE(cos_chain, 0.9);
  EXPECT_GE(cos_chain_d, 0.9);
}

// Issue 31: the column-support check must not chase noise. The board with a
// 10-bit camera and 70 electrons of read noise (about 7 counts, as the rig of
// issue 31 had); its true support is what the same measurement gives on the
// same board without noise (4 columns). The plain 5% rule reads the noise as
// support (6 at B = 7, 21 at B = 31); the significance test
// (kColumnSupportSignificance standard errors over each 8 x 8 tile) gives the
// noise-free support back at both strides.
TEST(JacobianOnTheVirtualRig, ColumnSupportIsNotTheNoiseOfALoudCamera) {
  auto scene = sim::LoadScene("board");
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  sim::Scene loud = *scene, quiet = *scene;
  loud.camera.bits = quiet.camera.bits = 10;
  loud.camera.read_noise = 70.0;
  quiet.camera.shot_noise = false;
  quiet.camera.read_noise = 0.0;
  auto loud_rig = sim::CreateVirtualRig(loud);
  auto quiet_rig = sim::CreateVirtualRig(quiet);
  ASSERT_TRUE(loud_rig.ok() && quiet_rig.ok());
  ASSERT_TRUE((*loud_rig)->Acquire("support-test").ok() && (*quiet_rig)->Acquire("support-test").ok());
  RigImagingSystem loud_system(**loud_rig, "support-test"), quiet_system(**quiet_rig, "support-test");
  auto gt = core::AcquireGroundTruth(quiet_system, core::GroundTruthSpec::Default(quiet_system.num_columns()));
  ASSERT_TRUE(gt.ok()) << gt.status().ToString();
  core::RandomCodeSpec code;
  code.num_patterns = kPatterns;
  code.num_columns = quiet_system.num_columns();
  code.band_limit = 0.5;
  code.seed = 3;
  const core::PatternSet patterns = core::MakeRandomBandLimited(code).value();
  for (int stride : {7, 31}) {
    core::JacobianSpec spec;
    spec.stride = stride;
    auto noise_free = core::AcquireJacobian(quiet_system, patterns, gt->column, spec);
    auto noisy = core::AcquireJacobian(loud_system, patterns, gt->column, spec);
    ASSERT_TRUE(noise_free.ok() && noisy.ok());
    const int truth = core::MeasureColumnSupport(*noise_free);
    const int plain_rule = core::MeasureColumnSupport(*noisy, 0.05, 8, 0.0);
    const int tested = core::MeasureColumnSupport(*noisy);
    std::printf("[support, B = %d] noise-free %d (plain rule %d); 7-count noise: plain 5%% rule %d, with the "
                "significance test %d\n",
                stride, truth, core::MeasureColumnSupport(*noise_free, 0.05, 8, 0.0), plain_rule, tested);
    EXPECT_LT(truth, 7) << "the board's defocus is well inside B = 7";
    // The plain rule reads the noise as support: two columns more at B = 7,
    // most of the window at B = 31 (rig check would advise a stride of 22).
    EXPECT_GE(plain_rule, stride == 7 ? truth + 2 : 15) << "the plain rule reads this noise as support";
    EXPECT_LE(std::abs(tested - truth), 1) << "the test gives the noise-free support back";
    EXPECT_LT(tested, 7);
  }
}

}  // namespace
}  // namespace sltune::devices
