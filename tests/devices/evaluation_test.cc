// Evaluation of pattern sets and decoders through a rig, decoder-only tuning
// for fixed patterns (core/evaluation.h), and map images (devices/map_images.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <span>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "sltune/core/codes.h"
#include "sltune/core/evaluation.h"
#include "sltune/core/ground_truth.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/map_images.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::devices {
namespace {

// The simulator's truth as a column map with NaN where a pixel is not lit.
std::vector<float> SimTruthColumns(const Rig& rig) {
  auto truth = sim::ValidTruthOf(rig);
  EXPECT_TRUE(truth.ok()) << truth.status().ToString();
  return truth.ok() ? truth->column : std::vector<float>{};
}

std::vector<int> EveryNthRow(int height, int step, int offset) {
  std::vector<int> rows;
  for (int y = offset; y < height; y += step) rows.push_back(y);
  return rows;
}

// The board without camera noise ("noiseless-ish": 8-bit quantisation stays).
class EvaluateOnQuietBoard : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto scene = sim::LoadScene("board");
    ASSERT_TRUE(scene.ok()) << scene.status().ToString();
    scene->camera.shot_noise = false;
    scene->camera.read_noise = 0.0;
    auto rig = sim::CreateVirtualRig(*scene);
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    rig_ = std::move(rig).value().release();
    ASSERT_TRUE(rig_->Acquire("eval-test").ok());
    system_ = new RigImagingSystem(*rig_, "eval-test");
    truth_ = new std::vector<float>(SimTruthColumns(*rig_));
  }
  static void TearDownTestSuite() {
    delete truth_;
    delete system_;
    delete rig_;
    truth_ = nullptr;
    system_ = nullptr;
    rig_ = nullptr;
  }
  static Rig* rig_;
  static RigImagingSystem* system_;
  static std::vector<float>* truth_;
};
Rig* EvaluateOnQuietBoard::rig_ = nullptr;
RigImagingSystem* EvaluateOnQuietBoard::system_ = nullptr;
std::vector<float>* EvaluateOnQuietBoard::truth_ = nullptr;

TEST_F(EvaluateOnQuietBoard, GrayPhaseShiftDecodesToTheSimulatorsTruth) {
  const int n = system_->num_columns(), w = system_->width(), h = system_->height();
  auto pats = core::MakeGrayPhaseShift(core::GrayPhaseShiftSpec{n, 16.0, 8, true});
  ASSERT_TRUE(pats.ok());
  auto decoder = core::Decoder::Create(core::DecoderSpec{}, pats->num_patterns());
  ASSERT_TRUE(decoder.ok());
  const std::vector<int> rows = EveryNthRow(h, 6, 2);
  auto result = core::Evaluate(*system_, *pats, *decoder, *truth_, {}, rows);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  const core::CorrespondenceMetrics& m = result->metrics;
  std::printf("[evaluate] gray+ps%d zncc on quiet board, %zu rows: valid %lld, exact %.3f, within1 %.3f, mean %.3f\n",
              pats->num_patterns(), rows.size(), static_cast<long long>(m.valid_pixels), m.exact, m.within1,
              m.mean_abs_error);
  EXPECT_GT(m.valid_pixels, static_cast<std::int64_t>(0.8 * rows.size() * w));
  EXPECT_GE(m.within1, 0.95);
  EXPECT_LT(m.mean_abs_error, 1.0);
  EXPECT_EQ(result->rows, rows);

  // Maps: full frame; NaN exactly where undecided, no truth, or not evaluated.
  ASSERT_EQ(result->decoded.width, w);
  ASSERT_EQ(result->decoded.height, h);
  ASSERT_EQ(result->error.size(), static_cast<std::size_t>(w) * h);
  ASSERT_EQ(result->disparity.size(), result->error.size());
  std::vector<char> evaluated(h, 0);
  for (int y : rows) evaluated[y] = 1;
  std::int64_t decided = 0, scored = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      const std::int32_t d = result->decoded.column[i];
      if (!evaluated[y]) {
        ASSERT_EQ(d, -1) << "row " << y << " was not evaluated";
        ASSERT_TRUE(std::isnan(result->disparity[i]));
        ASSERT_TRUE(std::isnan(result->error[i]));
        continue;
      }
      ASSERT_EQ(std::isnan(result->disparity[i]), d < 0) << i;
      ASSERT_EQ(std::isnan(result->error[i]), d < 0 || std::isnan((*truth_)[i])) << i;
      if (d >= 0) {
        ++decided;
        ASSERT_FLOAT_EQ(result->disparity[i], static_cast<float>(d - x));
        if (!std::isnan((*truth_)[i])) {
          ++scored;
          ASSERT_NEAR(result->error[i], std::abs(d - (*truth_)[i]), 1e-4f);
        }
      }
    }
  EXPECT_EQ(scored, m.decided_pixels);
  EXPECT_GT(decided, 0);
}

TEST_F(EvaluateOnQuietBoard, MicroPhaseShiftWithNeighbourhoodsAndAllRows) {
  const int n = system_->num_columns(), h = system_->height();
  auto pats = core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Mps16(n));
  ASSERT_TRUE(pats.ok());
  auto z1 = core::Decoder::Create(core::DecoderSpec{core::DecoderKind::kZncc, 1}, 4);
  auto z5 = core::Decoder::Create(core::DecoderSpec{core::DecoderKind::kZncc, 5}, 4);
  ASSERT_TRUE(z1.ok() && z5.ok());
  const std::vector<int> rows = EveryNthRow(h, 12, 5);
  auto r1 = core::Evaluate(*system_, *pats, *z1, *truth_, {}, rows);
  auto r5 = core::Evaluate(*system_, *pats, *z5, *truth_, {}, rows);
  ASSERT_TRUE(r1.ok() && r5.ok());
  std::printf("[evaluate] mps16 on quiet board: zncc exact %.3f mean %.2f; zncc5 exact %.3f mean %.2f\n",
              r1->metrics.exact, r1->metrics.mean_abs_error, r5->metrics.exact, r5->metrics.mean_abs_error);
  EXPECT_GT(r5->metrics.exact, r1->metrics.exact) << "neighbourhoods should help MPS";

  // Empty rows = every row.
  auto all = core::Evaluate(*system_, *pats, *z1, *truth_);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(static_cast<int>(all->rows.size()), h);
  EXPECT_GT(all->metrics.valid_pixels, r1->metrics.valid_pixels * 6);
}

TEST_F(EvaluateOnQuietBoard, RefusesMismatchedInput) {
  const int n = system_->num_columns();
  auto pats = core::MakeHamiltonian(core::HamiltonianSpec{n, 4});
  ASSERT_TRUE(pats.ok());
  auto decoder = core::Decoder::Create(core::DecoderSpec{}, 4);
  ASSERT_TRUE(decoder.ok());
  auto expect_refused = [](const core::StatusOr<core::EvaluationResult>& r, const std::string& words) {
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find(words), std::string::npos) << r.status().message();
  };
  const std::vector<int> out_of_range = {0, 480};
  expect_refused(core::Evaluate(*system_, *pats, *decoder, *truth_, {}, out_of_range), "rows[1]");
  const std::vector<int> duplicate = {3, 7, 3};
  expect_refused(core::Evaluate(*system_, *pats, *decoder, *truth_, {}, duplicate), "distinct");
  const std::vector<float> short_truth(10, 1.0f);
  expect_refused(core::Evaluate(*system_, *pats, *decoder, short_truth), "truth_column");
  core::PatternSet narrow(4, n / 2);
  expect_refused(core::Evaluate(*system_, narrow, *decoder, *truth_), "columns");
  auto k3 = core::Decoder::Create(core::DecoderSpec{}, 3);
  ASSERT_TRUE(k3.ok());
  expect_refused(core::Evaluate(*system_, *pats, *k3, *truth_), "K = 3");
}

// Decoder-only tuning on the ordinary (noisy) board, trained against the
// through-the-rig ground truth only, scored on held-out rows against the
// simulator's truth.
TEST(TuneDecoder, LearnsAZnccNnDecoderForHamiltonianCodes) {
  auto rig = CreateRig("sim:board");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  ASSERT_TRUE((*rig)->Acquire("tune-test").ok());
  RigImagingSystem system(**rig, "tune-test");
  const int n = system.num_columns(), h = system.height();
  auto gt = core::AcquireGroundTruth(system, core::GroundTruthSpec::Default(n));
  ASSERT_TRUE(gt.ok()) << gt.status().ToString();
  const std::vector<float> sim_truth = SimTruthColumns(**rig);

  auto pats = core::MakeHamiltonian(core::HamiltonianSpec{n, 4});
  ASSERT_TRUE(pats.ok());
  core::DecoderTuningSpec spec;  // ZNCC-NN_5
  // A faster schedule than the default (paper's) one, on 6 rows per
  // iteration (the loss dominates the test's time, ~100x slower under ASan).
  // Measured for seeds 1 to 3: exact 0.11 to 0.18 on the held-out rows; with
  // 180 iterations (lr 3e-2 halved every 60) only 0.04 to 0.09.
  spec.iterations = 300;
  spec.optimizer.learning_rate = 2e-2;
  spec.optimizer.decay_every = 100;
  spec.minibatch_fraction = 0.05;
  spec.train_rows = EveryNthRow(h, 4, 0);
  const std::vector<int> held_out = EveryNthRow(h, 8, 3);
  std::vector<double> losses;
  auto tuned = core::TuneDecoder(system, *pats, gt->column, spec, [&](int, double loss) { losses.push_back(loss); });
  ASSERT_TRUE(tuned.ok()) << tuned.status().ToString();
  ASSERT_EQ(static_cast<int>(losses.size()), spec.iterations);
  EXPECT_EQ(tuned->spec().ToString(), "zncc-nn5");

  auto identity = core::Decoder::Create(spec.decoder, 4, spec.seed);
  ASSERT_TRUE(identity.ok());
  auto before = core::Evaluate(system, *pats, *identity, sim_truth, {}, held_out);
  auto after = core::Evaluate(system, *pats, *tuned, sim_truth, {}, held_out);
  ASSERT_TRUE(before.ok() && after.ok());
  std::printf("[tune-decoder] hamiltonian4 zncc-nn5 on held-out board rows: exact %.3f -> %.3f, within1 %.3f -> %.3f, "
              "mean error %.2f -> %.2f\n",
              before->metrics.exact, after->metrics.exact, before->metrics.within1, after->metrics.within1,
              before->metrics.mean_abs_error, after->metrics.mean_abs_error);
  EXPECT_GE(after->metrics.exact, before->metrics.exact + 0.05);
  EXPECT_GE(after->metrics.within1, before->metrics.within1 + 0.1);
  EXPECT_LT(after->metrics.mean_abs_error, 0.6 * before->metrics.mean_abs_error);
}

TEST(TuneDecoder, RefusesBadSpecsNamingTheField) {
  struct Case {
    const char* field;
    void (*edit)(core::DecoderTuningSpec&);
  } cases[] = {
      {"decoder", [](core::DecoderTuningSpec& s) { s.decoder = core::DecoderSpec{core::DecoderKind::kZncc, 5}; }},
      {"penalty", [](core::DecoderTuningSpec& s) { s.penalty = "l3"; }},
      {"tau", [](core::DecoderTuningSpec& s) { s.tau = 0; }},
      {"iterations", [](core::DecoderTuningSpec& s) { s.iterations = 0; }},
      {"minibatch_fraction", [](core::DecoderTuningSpec& s) { s.minibatch_fraction = 1.5; }},
      {"learning_rate", [](core::DecoderTuningSpec& s) { s.optimizer.learning_rate = 0; }},
      {"num_captures", [](core::DecoderTuningSpec& s) { s.num_captures = 0; }},
      {"train_rows[1]", [](core::DecoderTuningSpec& s) { s.train_rows = {0, -2}; }},
  };
  for (const Case& c : cases) {
    core::DecoderTuningSpec spec;
    c.edit(spec);
    const core::Status s = spec.Check();
    ASSERT_FALSE(s.ok()) << c.field;
    EXPECT_NE(s.message().find(c.field), std::string::npos) << c.field << ": " << s.message();
  }
  EXPECT_TRUE(core::DecoderTuningSpec{}.Check().ok());

  // Through a rig: rows beyond the camera, and truth with nothing valid.
  auto rig = CreateRig("sim:board");
  ASSERT_TRUE(rig.ok());
  ASSERT_TRUE((*rig)->Acquire("t").ok());
  RigImagingSystem system(**rig, "t");
  auto pats = core::MakeHamiltonian(core::HamiltonianSpec{system.num_columns(), 4});
  ASSERT_TRUE(pats.ok());
  core::DecoderTuningSpec spec;
  spec.iterations = 1;
  spec.train_rows = {system.height()};
  std::vector<float> truth(static_cast<std::size_t>(system.width()) * system.height(), 10.0f);
  auto r = core::TuneDecoder(system, *pats, truth, spec);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("train_rows[0]"), std::string::npos) << r.status().message();
  spec.train_rows = {};
  std::fill(truth.begin(), truth.end(), std::numeric_limits<float>::quiet_NaN());
  r = core::TuneDecoder(system, *pats, truth, spec);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), core::StatusCode::kFailedPrecondition);
}

TEST(MapImages, WritesAReadablePngAndRefusesAnUnwritablePath) {
  const int w = 40, h = 30;
  std::vector<float> values(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) values[static_cast<std::size_t>(y) * w + x] = static_cast<float>(x);
  values[5] = std::numeric_limits<float>::quiet_NaN();
  const sltune::testing::TempDir dir("sltune_map_images_test");
  const std::string path = (dir.path() / "map.png").string();
  ASSERT_TRUE(WriteMapPng(path, w, h, values, 0.0f, static_cast<float>(w - 1)).ok());
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, w);
  EXPECT_EQ(img.rows, h);
  EXPECT_EQ(img.at<cv::Vec3b>(0, 5), cv::Vec3b(0, 0, 0)) << "NaN must be black";
  EXPECT_NE(img.at<cv::Vec3b>(1, 0), img.at<cv::Vec3b>(1, w - 1)) << "the ends of the range differ in colour";

  const std::string bad = "/nonexistent-sltune-dir/sub/map.png";
  const core::Status s = WriteMapPng(bad, w, h, values, 0.0f, 1.0f);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find(bad), std::string::npos) << s.message();
  EXPECT_FALSE(WriteMapPng(path, w, h, std::span<const float>(values).first(10), 0.0f, 1.0f).ok());
  EXPECT_FALSE(WriteMapPng(path, w, h, values, 1.0f, 1.0f).ok());
}

}  // namespace
}  // namespace sltune::devices
