#include "sltune/core/optimizer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "numbers.h"  // core/src: kNaN, kInf

namespace sltune::core {
namespace {

using Kind = OptimizerOptions::Kind;

OptimizerOptions Options(Kind kind) {
  OptimizerOptions options;
  options.kind = kind;
  return options;
}

// Three steps of gradients shared by the hand-computed cases below.
const std::vector<std::vector<double>> kGrads = {
    {0.5, -1.0, 0.0}, {0.1, 2.0, -3.0}, {-4.0, 0.25, 1e-3}};
const std::vector<double> kStart = {1.0, -2.0, 0.5};

TEST(OptimizerOptionsTest, DefaultsAreThePapersSettings) {
  const OptimizerOptions options;
  EXPECT_TRUE(options.Check().ok());
  EXPECT_EQ(options.kind, Kind::kRmsprop);
  EXPECT_EQ(options.learning_rate, 1e-3);
  EXPECT_EQ(options.decay_every, 350);
  EXPECT_EQ(options.decay_factor, 0.5);
  EXPECT_EQ(options.rmsprop_decay, 0.9);
  EXPECT_EQ(options.epsilon, 1e-10);
  EXPECT_TRUE(Options(Kind::kAdam).Check().ok());
}

TEST(OptimizerOptionsTest, CheckRefusesEachBadFieldByName) {
  struct Case {
    const char* field;
    void (*spoil)(OptimizerOptions&);
  };
  const std::vector<Case> cases = {
      {"learning_rate must be in (0, 1]", [](OptimizerOptions& o) { o.learning_rate = 0; }},
      {"learning_rate must be in (0, 1]", [](OptimizerOptions& o) { o.learning_rate = kNaN; }},
      {"learning_rate must be in (0, 1]", [](OptimizerOptions& o) { o.learning_rate = 2; }},
      {"decay_every must be in [1, 2147483647], got 0", [](OptimizerOptions& o) { o.decay_every = 0; }},
      {"decay_factor must be in (0, 1]", [](OptimizerOptions& o) { o.decay_factor = 0; }},
      {"decay_factor must be in (0, 1]", [](OptimizerOptions& o) { o.decay_factor = 1.5; }},
      {"rmsprop_decay must be in [0, 1)", [](OptimizerOptions& o) { o.rmsprop_decay = 1; }},
      {"rmsprop_decay must be in [0, 1)", [](OptimizerOptions& o) { o.rmsprop_decay = -0.1; }},
      {"rmsprop_initial_mean_square",
       [](OptimizerOptions& o) { o.rmsprop_initial_mean_square = -1; }},
      {"rmsprop_initial_mean_square",
       [](OptimizerOptions& o) { o.rmsprop_initial_mean_square = kInf; }},
      {"beta1 must be in [0, 1)", [](OptimizerOptions& o) { o.beta1 = 1; }},
      {"beta2 must be in [0, 1)", [](OptimizerOptions& o) { o.beta2 = kNaN; }},
      {"epsilon must be in (0, 1]", [](OptimizerOptions& o) { o.epsilon = 0; }},
      {"kind must be rmsprop or adam", [](OptimizerOptions& o) { o.kind = static_cast<Kind>(7); }},
  };
  for (const Case& c : cases) {
    OptimizerOptions options;
    c.spoil(options);
    const Status status = options.Check();
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << c.field;
    EXPECT_NE(status.message().find(c.field), std::string::npos) << status.message();
  }
}

TEST(OptimizerOptionsTest, LearningRateHalvesEvery350Steps) {
  const OptimizerOptions options;
  EXPECT_EQ(options.LearningRateAt(0), 1e-3);
  EXPECT_EQ(options.LearningRateAt(349), 1e-3);
  EXPECT_EQ(options.LearningRateAt(350), 5e-4);
  EXPECT_EQ(options.LearningRateAt(699), 5e-4);
  EXPECT_EQ(options.LearningRateAt(700), 2.5e-4);
  EXPECT_EQ(options.LearningRateAt(1049), 2.5e-4);
  EXPECT_EQ(options.LearningRateAt(1050), 1.25e-4);
  EXPECT_EQ(options.LearningRateAt(-5), 1e-3);
  EXPECT_GE(options.LearningRateAt(std::numeric_limits<int64_t>::max()), 0.0);  // underflows to 0
}

TEST(OptimizerTest, RmspropMatchesHandComputedSteps) {
  // TF1 RMSprop, mean square starting at 1, lr 1e-3 halved every 2 steps:
  //   ms = 0.9 ms + 0.1 g^2;  p -= lr g / sqrt(ms + 1e-10).
  // Step 1, p0: ms = 0.925, p = 1 - 1e-3 * 0.5 / sqrt(0.925) = 0.999480124755118.
  OptimizerOptions options;
  options.decay_every = 2;
  OptimizerD optimizer(options, 3);
  std::vector<double> params = kStart;
  const std::vector<std::vector<double>> expected = {
      {0.999480124755118, -1.99900000000005, 0.5},
      {0.9993705911964318, -2.0007541160385967, 0.5022941573386386},
      {1.000675205706542, -2.000869371149981, 0.5022937542962905}};
  for (int step = 0; step < 3; ++step) {
    EXPECT_EQ(optimizer.current_learning_rate(), step < 2 ? 1e-3 : 5e-4);
    ASSERT_TRUE(optimizer.Step(params, kGrads[step]).ok());
    EXPECT_EQ(optimizer.step(), step + 1);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(params[i], expected[step][i], 1e-15) << "step " << step + 1 << " param " << i;
    }
  }
}

TEST(OptimizerTest, AdamMatchesHandComputedSteps) {
  // m = 0.9 m + 0.1 g; v = 0.999 v + 0.001 g^2; p -= lr m^ / (sqrt(v^) + 1e-10),
  // bias-corrected by 1 - beta^t. Step 1 moves every p by lr * sign(g).
  OptimizerOptions options = Options(Kind::kAdam);
  options.decay_every = 2;
  OptimizerD optimizer(options, 3);
  std::vector<double> params = kStart;
  const std::vector<std::vector<double>> expected = {
      {0.9990000000002, -1.9990000000001, 0.5},
      {0.9981969590219918, -1.9993661035271126, 0.5007441368235319},
      {0.9984745969001803, -1.9995422365520419, 0.5010316402459981}};
  for (int step = 0; step < 3; ++step) {
    ASSERT_TRUE(optimizer.Step(params, kGrads[step]).ok());
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(params[i], expected[step][i], 1e-15) << "step " << step + 1 << " param " << i;
    }
  }
}

TEST(OptimizerTest, EpsilonIsInsideTheRootForRmspropAndOutsideForAdam) {
  // A large epsilon makes the placement visible: g = 1, lr = 0.1, eps = 0.5.
  OptimizerOptions rms;
  rms.learning_rate = 0.1;
  rms.epsilon = 0.5;
  rms.rmsprop_initial_mean_square = 0.0;
  OptimizerD rms_optimizer(rms, 1);
  std::vector<double> p = {0.0};
  ASSERT_TRUE(rms_optimizer.Step(p, std::vector<double>{1.0}).ok());
  EXPECT_NEAR(p[0], -0.1 / std::sqrt(0.1 + 0.5), 1e-16);

  OptimizerOptions adam = Options(Kind::kAdam);
  adam.learning_rate = 0.1;
  adam.epsilon = 0.5;
  OptimizerD adam_optimizer(adam, 1);
  p = {0.0};
  ASSERT_TRUE(adam_optimizer.Step(p, std::vector<double>{1.0}).ok());
  EXPECT_NEAR(p[0], -0.1 / (1.0 + 0.5), 1e-16);
}

TEST(OptimizerTest, RmspropWithZeroInitialMeanSquareTakesSignSizedFirstSteps) {
  OptimizerOptions options;
  options.rmsprop_initial_mean_square = 0.0;  // Keras / TF2 convention
  OptimizerD optimizer(options, 2);
  std::vector<double> p = {0.0, 0.0};
  ASSERT_TRUE(optimizer.Step(p, std::vector<double>{1e-4, -50.0}).ok());
  EXPECT_NEAR(p[0], -1e-3 * 1e-4 / std::sqrt(0.1 * 1e-8 + 1e-10), 1e-15);
  EXPECT_NEAR(p[1], 1e-3 / std::sqrt(0.1), 1e-15);
}

TEST(OptimizerTest, FloatTracksDouble) {
  for (Kind kind : {Kind::kRmsprop, Kind::kAdam}) {
    Optimizer optimizer_f(Options(kind), 3);
    OptimizerD optimizer_d(Options(kind), 3);
    std::vector<float> pf = {1.0f, -2.0f, 0.5f};
    std::vector<double> pd = kStart;
    for (const auto& g : kGrads) {
      const std::vector<float> gf(g.begin(), g.end());
      ASSERT_TRUE(optimizer_f.Step(pf, gf).ok());
      ASSERT_TRUE(optimizer_d.Step(pd, g).ok());
    }
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(pf[i], pd[i], 1e-6) << i;
  }
}

TEST(OptimizerTest, RefusesSizeMismatchAndNonFiniteInputWithoutChangingAnything) {
  for (Kind kind : {Kind::kRmsprop, Kind::kAdam}) {
    Optimizer optimizer(Options(kind), 3);
    std::vector<float> params = {0.1f, 0.2f, 0.3f};
    ASSERT_TRUE(optimizer.Step(params, std::vector<float>{1, 2, 3}).ok());
    const std::vector<float> params_before = params;
    const std::string state_before = optimizer.SerializeState();

    const std::vector<std::vector<float>> bad_grads = {
        {1, 2},
        {1, 2, 3, 4},
        {1, std::numeric_limits<float>::quiet_NaN(), 3},
        {std::numeric_limits<float>::infinity(), 0, 0},
        {0, 0, -std::numeric_limits<float>::infinity()}};
    for (const auto& grads : bad_grads) {
      const Status status = optimizer.Step(params, grads);
      EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
      EXPECT_NE(status.message().find(grads.size() == 3 ? "grads[" : "num_params = 3"),
                std::string::npos)
          << status.message();
      EXPECT_EQ(params, params_before);
      EXPECT_EQ(optimizer.SerializeState(), state_before);
      EXPECT_EQ(optimizer.step(), 1);
    }
    std::vector<float> short_params = {0.1f};
    EXPECT_FALSE(optimizer.Step(short_params, std::vector<float>{1}).ok());
    std::vector<float> nan_params = {0.1f, std::numeric_limits<float>::quiet_NaN(), 0.3f};
    const Status status = optimizer.Step(nan_params, std::vector<float>{1, 2, 3});
    EXPECT_NE(status.message().find("params[1]"), std::string::npos) << status.message();
    EXPECT_EQ(optimizer.SerializeState(), state_before);
  }
}

TEST(OptimizerTest, RefusesInvalidOptions) {
  OptimizerOptions options;
  options.learning_rate = -1;
  Optimizer optimizer(options, 1);
  std::vector<float> p = {0.5f};
  const Status status = optimizer.Step(p, std::vector<float>{1});
  EXPECT_NE(status.message().find("learning_rate"), std::string::npos);
  EXPECT_EQ(p[0], 0.5f);
}

TEST(OptimizerTest, HugeFiniteGradientsKeepEverythingFinite) {
  for (Kind kind : {Kind::kRmsprop, Kind::kAdam}) {
    Optimizer optimizer(Options(kind), 2);
    std::vector<float> p = {0.5f, 0.5f};
    const float huge = std::numeric_limits<float>::max();
    for (int step = 0; step < 5; ++step) {
      ASSERT_TRUE(optimizer.Step(p, std::vector<float>{huge, -huge}).ok());
      ASSERT_TRUE(std::isfinite(p[0]) && std::isfinite(p[1]));
    }
    // Normal gradients afterwards still move the parameters and stay finite.
    ASSERT_TRUE(optimizer.Step(p, std::vector<float>{1.0f, 1.0f}).ok());
    EXPECT_TRUE(std::isfinite(p[0]) && std::isfinite(p[1]));
    Optimizer restored(Options(kind), 2);
    EXPECT_TRUE(restored.RestoreState(optimizer.SerializeState()).ok());
  }
}

template <typename T>
void ExpectRestoreContinuesBitIdentically(Kind kind) {
  SCOPED_TRACE(::testing::Message() << OptimizerKindName(kind) << " sizeof(T)=" << sizeof(T));
  constexpr std::size_t kParams = 257;
  std::mt19937_64 rng(42);
  std::normal_distribution<double> normal(0.0, 1.0);
  auto random_grads = [&] {
    std::vector<T> g(kParams);
    for (T& v : g) v = static_cast<T>(normal(rng));
    return g;
  };
  OptimizerOptions options = Options(kind);
  options.decay_every = 3;  // the schedule must resume at the right point too
  OptimizerT<T> original(options, kParams);
  std::vector<T> params(kParams, T(0.5));
  for (int step = 0; step < 5; ++step) ASSERT_TRUE(original.Step(params, random_grads()).ok());

  const std::string state = original.SerializeState();
  OptimizerT<T> restored(options, kParams);
  ASSERT_TRUE(restored.RestoreState(state).ok());
  EXPECT_EQ(restored.step(), 5);
  EXPECT_EQ(restored.current_learning_rate(), original.current_learning_rate());
  EXPECT_EQ(restored.SerializeState(), state);

  std::vector<T> params_restored = params;
  for (int step = 0; step < 7; ++step) {
    const std::vector<T> grads = random_grads();
    ASSERT_TRUE(original.Step(params, grads).ok());
    ASSERT_TRUE(restored.Step(params_restored, grads).ok());
  }
  EXPECT_EQ(std::memcmp(params.data(), params_restored.data(), kParams * sizeof(T)), 0);
  EXPECT_EQ(original.SerializeState(), restored.SerializeState());
}

TEST(OptimizerStateTest, RestoreContinuesBitIdentically) {
  ExpectRestoreContinuesBitIdentically<float>(Kind::kRmsprop);
  ExpectRestoreContinuesBitIdentically<float>(Kind::kAdam);
  ExpectRestoreContinuesBitIdentically<double>(Kind::kRmsprop);
  ExpectRestoreContinuesBitIdentically<double>(Kind::kAdam);
}

TEST(OptimizerStateTest, LayoutIsLittleEndianWithMagicAndSizes) {
  Optimizer optimizer(Options(Kind::kAdam), 2);
  std::vector<float> p = {0.0f, 0.0f};
  ASSERT_TRUE(optimizer.Step(p, std::vector<float>{1.0f, -1.0f}).ok());
  const std::string state = optimizer.SerializeState();
  ASSERT_EQ(state.size(), 40u + 2 * 2 * 4 + 8);
  EXPECT_EQ(state.substr(0, 8), "SLTOPTST");
  auto byte = [&](std::size_t i) { return static_cast<unsigned char>(state[i]); };
  EXPECT_EQ(byte(8), 1);   // version
  EXPECT_EQ(byte(12), 1);  // kind: adam
  EXPECT_EQ(byte(16), 4);  // float
  EXPECT_EQ(byte(20), 2);  // two moment vectors
  EXPECT_EQ(byte(24), 2);  // num_params
  EXPECT_EQ(byte(32), 1);  // step
  // m[0] = 0.1f, stored as its IEEE bits, least significant byte first.
  uint32_t bits = 0;
  for (int i = 0; i < 4; ++i) bits |= static_cast<uint32_t>(byte(40 + i)) << (8 * i);
  float m0 = 0;
  std::memcpy(&m0, &bits, 4);
  EXPECT_EQ(m0, static_cast<float>((1.0 - 0.9) * 1.0));
}

TEST(OptimizerStateTest, RefusesCorruptOrMismatchedStatesWithoutChangingState) {
  Optimizer source(Options(Kind::kRmsprop), 4);
  std::vector<float> p = {0.1f, 0.2f, 0.3f, 0.4f};
  ASSERT_TRUE(source.Step(p, std::vector<float>{1, -1, 2, 0}).ok());
  const std::string good = source.SerializeState();

  Optimizer target(Options(Kind::kRmsprop), 4);
  const std::string target_before = target.SerializeState();
  auto expect_refused = [&](const std::string& bytes, const std::string& fragment) {
    const Status status = target.RestoreState(bytes);
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << fragment;
    EXPECT_NE(status.message().find(fragment), std::string::npos) << status.message();
    EXPECT_EQ(target.SerializeState(), target_before);
  };

  expect_refused("", "only 0 bytes");
  expect_refused(good.substr(0, 20), "only 20 bytes");
  std::string bad_magic = good;
  bad_magic[0] = 'X';
  expect_refused(bad_magic, "bad magic");
  // Flipping any single bit after the magic is caught (checksum, or version first).
  for (std::size_t i = 8; i < good.size(); ++i) {
    std::string flipped = good;
    flipped[i] = static_cast<char>(flipped[i] ^ 0x10);
    const Status status = target.RestoreState(flipped);
    EXPECT_FALSE(status.ok()) << "byte " << i;
    EXPECT_EQ(target.SerializeState(), target_before);
  }
  std::string flipped_payload = good;
  flipped_payload[45] = static_cast<char>(flipped_payload[45] ^ 1);
  expect_refused(flipped_payload, "checksum mismatch");
  expect_refused(good + "x", "checksum mismatch");
  expect_refused(good.substr(0, good.size() - 1), "checksum mismatch");

  // Well-formed states that do not fit this optimizer.
  Optimizer adam(Options(Kind::kAdam), 4);
  expect_refused(adam.SerializeState(), "kind is adam (1), but this optimizer is rmsprop");
  Optimizer other_size(Options(Kind::kRmsprop), 5);
  expect_refused(other_size.SerializeState(), "has 5 parameters, but this optimizer has 4");
  OptimizerD other_type(Options(Kind::kRmsprop), 4);
  expect_refused(other_type.SerializeState(),
                 "holds 8-byte values, but this optimizer uses 4-byte");

  // The good state still restores after all that.
  EXPECT_TRUE(target.RestoreState(good).ok());
  EXPECT_EQ(target.SerializeState(), good);
}

}  // namespace
}  // namespace sltune::core
