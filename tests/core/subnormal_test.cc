// No subnormal value reaches a hot loop (issue 13; docs/numerics.md, "Subnormals").
//
// Intel cores take a microcode assist for every float operation that reads or
// writes a subnormal, so a trained, sharp softmax made sessions 15-30x slower
// there; AMD Zen cores hardly notice, so a timing could not catch it on every
// machine. These tests count instead:
//   - the float kernels flush negligible terms themselves, with the hardware
//     modes off: a sharp row's probabilities, gradient terms and the products
//     of those terms with unit features hold no subnormal;
//   - at a state reached by a real tuning run, at tau 1000, no buffer that a
//     matrix product of the loss reads or writes holds a subnormal, and every
//     product ran with flush-to-zero and denormals-are-zero set, on every
//     thread that ran one;
//   - on a normal (not sharp) row, the flush changes nothing beyond float rounding.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <random>
#include <set>
#include <span>
#include <thread>
#include <vector>

#include "gemm.h"
#include "kernels.h"
#include "sltune/core/float_environment.h"
#include "sltune/core/loss.h"
#include "sltune/core/penalty.h"
#include "sltune/core/tuning.h"
#include "test_world.h"

namespace sltune {
namespace {

using namespace core::internal;

bool IsSubnormal(float v) { return std::fpclassify(v) == FP_SUBNORMAL; }

std::int64_t CountSubnormals(std::span<const float> v) {
  return std::count_if(v.begin(), v.end(), IsSubnormal);
}

// Turns the hardware modes off in this thread for a scope, so that what is
// counted is what the code itself produces.
class HardwareFlushOff {
 public:
  HardwareFlushOff() : was_on_(core::DenormalsFlushed()) { core::KeepDenormals(); }
  ~HardwareFlushOff() {
    if (was_on_)
      core::FlushDenormals();
    else
      core::KeepDenormals();  // also when the test turned them on
  }

 private:
  bool was_on_;
};

TEST(FloatEnvironment, ScopedFlushSetsBothModesAndGivesThePreviousOnesBack) {
  if (!core::CanFlushDenormals()) GTEST_SKIP() << "this platform has no flush-to-zero mode";
  const HardwareFlushOff off;
  ASSERT_FALSE(core::DenormalsFlushed());
  volatile float tiny = 1e-39f;  // subnormal
  {
    const core::ScopedDenormalFlush flush;
    EXPECT_TRUE(core::DenormalsFlushed());
    EXPECT_EQ(tiny * 1.0f, 0.0f);  // DAZ: read as 0
    volatile float small = 1e-30f;
    EXPECT_EQ(small * 1e-9f, 0.0f);  // FTZ: a subnormal result is 0
    {
      const core::ScopedDenormalFlush nested;
      EXPECT_TRUE(core::DenormalsFlushed());
    }
    EXPECT_TRUE(core::DenormalsFlushed());  // the nested scope keeps the outer one's modes
  }
  EXPECT_FALSE(core::DenormalsFlushed());
  EXPECT_TRUE(IsSubnormal(tiny * 1.0f));
  core::FlushDenormals();
  EXPECT_TRUE(core::DenormalsFlushed());
  std::thread([] {
    EXPECT_TRUE(core::DenormalsFlushed()) << "a new thread inherits the modes";
  }).join();
}

TEST(Subnormals, ExpIsExactlyZeroBelowTheThresholdAndNeverSubnormal) {
  const HardwareFlushOff off;
  EXPECT_EQ(ExpNonPositive(0.0f), 1.0f);
  EXPECT_GE(ExpNonPositive(kExpFlushBelow), 0.99f * kNegligibleTerm);
  EXPECT_LT(ExpNonPositive(kExpFlushBelow), 1.01f * kNegligibleTerm);
  for (float x : {std::nextafter(kExpFlushBelow, -100.0f), -50.0f, -87.0f, -88.0f, -1e4f, -1e30f,
                  -std::numeric_limits<float>::infinity()})
    EXPECT_EQ(ExpNonPositive(x), 0.0f) << x;
  for (int i = 0; i <= 200000; ++i) {
    const float x = -100.0f * static_cast<float>(i) / 200000.0f;
    ASSERT_FALSE(IsSubnormal(ExpNonPositive(x))) << x;
  }
}

// Rows as a trained decoder scores them at tau 1000: one column near 1, a few
// neighbours close to it, the rest of the ZNCC range far below.
std::vector<float> SharpRow(int n, int best, std::mt19937& rng) {
  std::uniform_real_distribution<float> far(-1.0f, 0.8f), near(0.95f, 0.999f);
  std::vector<float> s(n);
  for (int i = 0; i < n; ++i) s[i] = std::abs(i - best) <= 2 ? near(rng) : far(rng);
  s[best] = 1.0f;
  return s;
}

std::vector<float> UnitRows(int rows, int dim, std::mt19937& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> v(static_cast<std::size_t>(rows) * dim);
  for (int r = 0; r < rows; ++r) {
    float norm = 0;
    for (int d = 0; d < dim; ++d) norm += (v[r * dim + d] = g(rng)) * v[r * dim + d];
    for (int d = 0; d < dim; ++d) v[r * dim + d] /= std::sqrt(norm);
  }
  return v;
}

TEST(Subnormals, SharpRowsAndTheirProductsHoldNoSubnormalWithoutHardwareFlushing) {
  const HardwareFlushOff off;
  const int n = 1024, dim = 20, tile = 64;
  const float weight = 1.0f / 46080.0f;  // one valid pixel of the benchmark's minibatch
  std::mt19937 rng(7);
  const core::Penalty l1 = core::Penalty::L1();
  std::vector<float> scores, r(n);
  std::int64_t below_old_floor = 0;
  for (int i = 0; i < tile; ++i) {
    const int best = (i * 37) % n;
    std::vector<float> row = SharpRow(n, best, rng);
    for (float s : row) below_old_floor += (s - 1.0f) * 1000.0f < -87.0f;
    l1.Fill(best + 0.3f, 0, n, r.data());
    SoftmaxPenaltyRow(row.data(), r.data(), n, 1000.0f, weight);
    scores.insert(scores.end(), row.begin(), row.end());
  }
  // The old kernel clamped these to exp(-87) ~ 1.6e-38, and every product of
  // them with a factor below 0.7 was subnormal.
  ASSERT_GT(below_old_floor, tile * n / 2);
  EXPECT_EQ(CountSubnormals(scores), 0);
  // The two products of the backward pass, in this thread, hardware modes off.
  const std::vector<float> u = UnitRows(tile, dim, rng), v = UnitRows(n, dim, rng);
  std::vector<float> du(static_cast<std::size_t>(tile) * dim),
      dvt(static_cast<std::size_t>(dim) * n, 0.0f);
  Gemm(false, false, tile, dim, n, 1.0f, scores.data(), n, v.data(), dim, 0.0f, du.data(), dim);
  Gemm(true, false, dim, n, tile, 1.0f, u.data(), dim, scores.data(), n, 1.0f, dvt.data(), n);
  EXPECT_EQ(CountSubnormals(du), 0);
  EXPECT_EQ(CountSubnormals(dvt), 0);
}

// The flush only drops terms below 2^-64 of a row's largest probability: on a
// normal row (scores spread as random patterns give them, tau 200) the loss
// and the gradient equal those of the unflushed formula (libm's exp, every
// term kept) to float rounding.
TEST(Subnormals, TheFlushChangesNothingBeyondFloatRoundingOnANormalRow) {
  const HardwareFlushOff off;
  const int n = 1024;
  const float tau = 200.0f, weight = 1.0f / 46080.0f;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-0.3f, 0.3f);
  const core::Penalty l1 = core::Penalty::L1();
  double worst_loss = 0, worst_gradient = 0;
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<float> s(n), r(n);
    for (float& v : s) v = u(rng);
    l1.Fill(trial * 20.5f, 0, n, r.data());
    std::vector<double> ref(n);
    const float smax = *std::max_element(s.begin(), s.end());
    double z = 0, l = 0;
    for (int i = 0; i < n; ++i) {
      ref[i] = std::exp(static_cast<double>(static_cast<float>((s[i] - smax) * tau)));
      z += ref[i];
      l += ref[i] * r[i];
    }
    const double expected = l / z;
    double norm = 0;
    for (int i = 0; i < n; ++i) {
      ref[i] = tau * weight / z * ref[i] * (r[i] - expected);
      norm += ref[i] * ref[i];
    }
    const float got = SoftmaxPenaltyRow(s.data(), r.data(), n, tau, weight);
    worst_loss = std::max(worst_loss, std::abs(got - expected) / expected);
    double diff = 0;
    for (int i = 0; i < n; ++i) diff += (s[i] - ref[i]) * (s[i] - ref[i]);
    worst_gradient = std::max(worst_gradient, std::sqrt(diff / norm));
  }
  EXPECT_LT(worst_loss, 1e-6);
  EXPECT_LT(worst_gradient, 1e-6);
}

// ---- A trained state, the whole loss and gradient step ----------------------

// What the probe saw (it is a plain function: state in statics).
struct ProbeCounts {
  std::atomic<std::int64_t> calls{0}, subnormal_inputs{0}, subnormal_outputs{0}, unflushed_calls{0};
  std::atomic<std::int64_t> score_entries{0}, below_old_floor{0};
  std::mutex mutex;
  std::set<std::thread::id> threads;
};
ProbeCounts* probe_counts = nullptr;
int probe_columns = 0;

std::int64_t CountIn(const float* p, int rows, int cols, int ld) {
  std::int64_t c = 0;
  for (int r = 0; r < rows; ++r)
    c += CountSubnormals({p + static_cast<std::size_t>(r) * ld, static_cast<std::size_t>(cols)});
  return c;
}

void CountingProbe(const GemmCall& call) {
  ProbeCounts& pc = *probe_counts;
  ++pc.calls;
  if (!core::DenormalsFlushed()) ++pc.unflushed_calls;
  {
    std::lock_guard lock(pc.mutex);
    pc.threads.insert(std::this_thread::get_id());
  }
  pc.subnormal_inputs +=
      CountIn(call.a, call.trans_a ? call.k : call.m, call.trans_a ? call.m : call.k, call.lda) +
      CountIn(call.b, call.trans_b ? call.n : call.k, call.trans_b ? call.k : call.n, call.ldb);
  pc.subnormal_outputs += CountIn(call.c, call.m, call.n, call.ldc);
  // The score product (pixels x N): how sharp is the softmax it feeds at tau 1000?
  if (call.trans_b && call.n == probe_columns) {
    for (int r = 0; r < call.m; ++r) {
      const float* row = call.c + static_cast<std::size_t>(r) * call.ldc;
      const float best = *std::max_element(row, row + call.n);
      for (int i = 0; i < call.n; ++i) pc.below_old_floor += (row[i] - best) * 1000.0f < -87.0f;
      pc.score_entries += call.n;
    }
  }
}

TEST(Subnormals,
     ATrainedSharpStateAtTau1000LeavesNoSubnormalInAnyProductAndEveryProductRanFlushed) {
  if (!core::CanFlushDenormals()) GTEST_SKIP() << "this platform has no flush-to-zero mode";
  const HardwareFlushOff
      off;  // the library must set the modes itself, on every thread it computes on
  const int width = 160, height = 24, columns = 128;
  testing::PlaneSystem system(width, height, columns);
  system.noise = 0.005;  // so the decoder has something to learn
  core::SessionSpec spec;
  spec.num_patterns = 4;
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZnccNN, 5};
  spec.optimizer.learning_rate = 0.01;
  spec.iterations = 100;
  spec.ground_truth_interval = 1000;
  spec.jacobian_interval = 20;
  spec.eval_interval = 0;
  spec.minibatch_fraction = 0.5;
  auto job = core::TuningJob::Create(spec, system).value();
  // The same step at the job's initial state, for comparison.
  std::vector<float> initial_images;
  ASSERT_TRUE(system.Capture(job->patterns(), &initial_images).ok());
  const core::PatternSet initial_patterns = job->patterns();
  const core::Decoder initial_decoder = job->decoder();
  ASSERT_TRUE(job->Run().ok());
  EXPECT_FALSE(core::DenormalsFlushed()) << "the job gives the caller's thread its modes back";

  std::vector<float> images;
  ASSERT_TRUE(system.Capture(job->patterns(), &images).ok());
  const core::TrainingBatch batch{4, height, width, images, job->ground_truth().column};
  core::LossOptions options;
  options.tau = 1000.0;
  const core::Penalty penalty = core::ParsePenalty(spec.penalty).value();  // the session's, tol:0

  ProbeCounts counts;
  probe_counts = &counts;
  probe_columns = columns;
  SetGemmProbe(&CountingProbe);
  const auto step =
      core::ComputeLossAndGradients(job->decoder(), job->patterns(), penalty, batch, options);
  SetGemmProbe(nullptr);
  probe_counts = nullptr;
  ASSERT_TRUE(step.ok()) << step.status().ToString();

  // The state is trained and sharp: most of each row's exponents are below
  // the old kernel's floor (its products were subnormal).
  ASSERT_GT(counts.score_entries.load(), 0);
  const double sharp =
      static_cast<double>(counts.below_old_floor) / static_cast<double>(counts.score_entries);
  EXPECT_GT(sharp, 0.5) << "not a sharp state: " << sharp;
  const auto initial = core::ComputeLossAndGradients(
      initial_decoder, initial_patterns, penalty,
      core::TrainingBatch{4, height, width, initial_images, job->ground_truth().column}, options);
  ASSERT_TRUE(initial.ok());
  EXPECT_LT(step->loss, 0.5 * initial->loss)
      << "not a trained state (expected tol:0 penalty: the fraction of pixels off)";
  EXPECT_GT(counts.calls.load(), 3);
  EXPECT_EQ(counts.subnormal_inputs.load(), 0);
  EXPECT_EQ(counts.subnormal_outputs.load(), 0);
  EXPECT_EQ(counts.unflushed_calls.load(), 0)
      << "products ran without flush-to-zero and denormals-are-zero";
  EXPECT_FALSE(core::DenormalsFlushed()) << "the step gives the caller's thread its modes back";
  for (std::span<const float> g :
       {std::span<const float>(step->d_patterns), std::span<const float>(step->d_images),
        std::span<const float>(step->d_params)})
    EXPECT_EQ(CountSubnormals(g), 0);
  RecordProperty("sharp_fraction", std::to_string(sharp));
  RecordProperty("threads", std::to_string(counts.threads.size()));
  std::printf(
      "trained state: %.1f%% of exponents below -87, %lld products on %zu thread(s), loss %.4f "
      "(initial state %.4f)\n",
      100 * sharp, static_cast<long long>(counts.calls.load()), counts.threads.size(), step->loss,
      initial->loss);
}

}  // namespace
}  // namespace sltune
