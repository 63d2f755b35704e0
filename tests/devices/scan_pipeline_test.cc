// One scan through the virtual rig (devices/scan_pipeline.h) scored against
// the simulator's masked truth (devices/sim/evaluation_truth.h), through the
// scene's own geometry, so that the depth checks the pipeline, not a fit.
#include "sltune/devices/scan_pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "sltune/core/codes.h"
#include "sltune/core/own_code.h"
#include "sltune/core/decoder.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/scan/depth_score.h"
#include "sltune/scan/triangulation.h"

namespace sltune::devices {
namespace {

constexpr const char* kScanOwner = "scan-pipeline-test";

struct ObjectsRig {
  std::unique_ptr<Rig> rig;
  scan::Calibration calibration;  // the scene's own geometry
};

ObjectsRig OpenObjects(const std::string& spec = "sim:objects") {
  ObjectsRig out;
  auto rig = CreateRig(spec);
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  if (!rig.ok()) return out;
  out.rig = std::move(*rig);
  auto scene = sim::SceneOf(*out.rig);
  EXPECT_TRUE(scene.ok()) << scene.status().ToString();
  if (scene.ok()) out.calibration = sim::TrueCalibration(*scene);
  return out;
}

core::Decoder ZnccDecoder(int num_patterns) {
  auto spec = core::DecoderSpec::Parse("zncc");
  EXPECT_TRUE(spec.ok());
  auto decoder = core::Decoder::Create(*spec, num_patterns);
  EXPECT_TRUE(decoder.ok()) << decoder.status().ToString();
  return std::move(*decoder);
}

TEST(ScanPipelineTest, GrayThroughTheTrueGeometryMatchesTheMaskedTruth) {
  ObjectsRig objects = OpenObjects();
  ASSERT_NE(objects.rig, nullptr);
  ASSERT_TRUE(objects.calibration.Check().ok()) << objects.calibration.Check().ToString();
  ASSERT_TRUE(objects.rig->Acquire(kScanOwner).ok());
  RigImagingSystem system(*objects.rig, kScanOwner);
  core::GrayCodeSpec gray;
  gray.num_columns = system.num_columns();
  auto patterns = core::MakeGrayCode(gray);
  ASSERT_TRUE(patterns.ok()) << patterns.status().ToString();
  const int k = patterns->num_patterns();
  auto scanned = ScanThroughRig(system, *patterns, ZnccDecoder(k), objects.calibration);
  ASSERT_TRUE(scanned.ok()) << scanned.status().ToString();

  const std::size_t plane = static_cast<std::size_t>(system.width()) * system.height();
  ASSERT_EQ(scanned->width, system.width());
  ASSERT_EQ(scanned->num_patterns, k);
  ASSERT_EQ(scanned->images.size(), k * plane);
  ASSERT_EQ(scanned->column.size(), plane);
  ASSERT_EQ(scanned->depth.depth_m.size(), plane);
  // The texture is the lit check's white frame: the scene lit, no pattern on it.
  EXPECT_EQ(scanned->intensity, scanned->white);
  EXPECT_GE(scanned->timings.capture_s, 0);
  EXPECT_GT(scanned->timings.capture_s + scanned->timings.decode_s + scanned->timings.triangulate_s,
            0);
  const scan::TriangulationCounts& counts = scanned->depth.counts;
  EXPECT_EQ(counts.points + counts.unlit + counts.inconsistent + counts.undecided + counts.grazing + counts.behind +
                counts.out_of_range + counts.outside_projector + counts.unconverged,
            static_cast<long long>(plane));
  EXPECT_GT(counts.points, static_cast<long long>(plane / 2));

  // The tolerance of the daemon's scan test (tests/clients/scan_e2e_test.cc),
  // there through a fitted calibration: here through the scene's geometry.
  auto truth = sim::ValidTruthOf(*objects.rig);
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  const scan::DepthScore score = scan::ScoreDepth(scanned->depth.depth_m, truth->depth);
  EXPECT_GT(score.valid_pixels, static_cast<long long>(plane / 2));
  EXPECT_GT(score.scanned, score.valid_pixels * 9 / 10);
  EXPECT_LT(score.median_abs_error_mm, 3.0);
  EXPECT_GT(score.within_half_percent, 0.95);
}

// Points on pixels the projector never lit, and the valid pixels that got a
// point, of one scan scored against the simulator's valid mask.
struct ShadowScore {
  long long points_off_truth = 0, scanned = 0, unlit = 0;
};
ShadowScore ScanShadows(const std::string& spec, bool lit_check) {
  ShadowScore out;
  ObjectsRig objects = OpenObjects(spec);
  EXPECT_NE(objects.rig, nullptr);
  if (objects.rig == nullptr) return out;
  EXPECT_TRUE(objects.rig->Acquire(kScanOwner).ok());
  RigImagingSystem system(*objects.rig, kScanOwner);
  core::HamiltonianSpec hamiltonian;
  hamiltonian.num_columns = system.num_columns();
  hamiltonian.num_patterns = 4;
  auto patterns = core::MakeHamiltonian(hamiltonian);
  EXPECT_TRUE(patterns.ok()) << patterns.status().ToString();
  if (!patterns.ok()) return out;
  ScanOptions options;
  options.lit.enabled = lit_check;
  options.consistency.enabled = false;  // the lit check alone: the neighbourhood check removes some shadow points too
  options.camera_bits = objects.rig->Describe().bit_depth;
  auto scanned = ScanThroughRig(system, *patterns, ZnccDecoder(4), objects.calibration, options);
  EXPECT_TRUE(scanned.ok()) << scanned.status().ToString();
  if (!scanned.ok()) return out;
  auto truth = sim::ValidTruthOf(*objects.rig);
  EXPECT_TRUE(truth.ok());
  if (!truth.ok()) return out;
  const scan::DepthScore score = scan::ScoreDepth(scanned->depth.depth_m, truth->depth);
  const scan::TriangulationCounts& c = scanned->depth.counts;
  EXPECT_EQ(c.points + c.unlit + c.inconsistent + c.undecided + c.grazing + c.behind + c.out_of_range + c.outside_projector +
                c.unconverged,
            static_cast<long long>(scanned->width) * scanned->height);
  EXPECT_EQ(c.unlit, scanned->lit.unlit);
  EXPECT_EQ(scanned->black.empty(), !lit_check);
  return {score.points_off_truth, score.scanned, c.unlit};
}

// Issue 30: a scan decided every pixel, so the projector's shadows became
// points (about 6000 on sim:objects with this code). With the lit check (the
// default) none is left, and at least 99% of the valid pixels keep a point.
TEST(ScanPipelineTest, NoPointsWhereTheProjectorNeverShone) {
  const ShadowScore before = ScanShadows("sim:objects", false);
  const ShadowScore after = ScanShadows("sim:objects", true);
  EXPECT_GT(before.points_off_truth, 1000) << "the scene has shadows: the check must matter";
  EXPECT_EQ(before.unlit, 0);
  EXPECT_EQ(after.points_off_truth, 0);
  EXPECT_GT(after.unlit, before.points_off_truth);
  EXPECT_GE(after.scanned, before.scanned * 99 / 100) << before.scanned << " valid pixels with a point before";
}

// The real-like rig scatters 10% of the light into the shadows and blurs
// their edges: most of the shadows' points go, at no cost to the lit pixels
// (measured: 9358 points on never-lit pixels before, about 1900 after, all
// within two pixels of a lit one; docs/scanning.md).
TEST(ScanPipelineTest, MostShadowPointsGoOnTheRealLikeRig) {
  const ShadowScore before = ScanShadows("sim:objects_real", false);
  const ShadowScore after = ScanShadows("sim:objects_real", true);
  EXPECT_GT(before.points_off_truth, 5000);
  EXPECT_LT(after.points_off_truth, before.points_off_truth / 3);
  EXPECT_GE(after.scanned, before.scanned * 99 / 100);
}

// What a scan's column map scores against the simulator's: the median
// |column error| over the valid pixels with a column, those without one, and
// the depth's score through the scene's own geometry.
struct ColumnScore {
  double median_column_error = std::numeric_limits<double>::quiet_NaN();
  long long valid_without_column = 0;
  scan::DepthScore depth;
};
ColumnScore ScanColumns(const core::PatternSet& patterns, const core::ColumnDecoder& decoder) {
  ColumnScore out;
  ObjectsRig objects = OpenObjects();
  EXPECT_NE(objects.rig, nullptr);
  if (objects.rig == nullptr) return out;
  EXPECT_TRUE(objects.rig->Acquire(kScanOwner).ok());
  RigImagingSystem system(*objects.rig, kScanOwner);
  ScanOptions options;
  options.camera_bits = objects.rig->Describe().bit_depth;
  auto scanned = ScanThroughRig(system, patterns, decoder, objects.calibration, options);
  EXPECT_TRUE(scanned.ok()) << scanned.status().ToString();
  auto truth = sim::ValidTruthOf(*objects.rig);
  EXPECT_TRUE(truth.ok());
  if (!scanned.ok() || !truth.ok()) return out;
  std::vector<double> errors;
  for (std::size_t p = 0; p < truth->column.size(); ++p) {
    if (!std::isfinite(truth->column[p])) continue;
    if (!std::isfinite(scanned->column[p])) {
      ++out.valid_without_column;
      continue;
    }
    errors.push_back(std::abs(scanned->column[p] - truth->column[p]));
  }
  if (!errors.empty()) {
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    out.median_column_error = errors[errors.size() / 2];
  }
  out.depth = scan::ScoreDepth(scanned->depth.depth_m, truth->depth);
  return out;
}

// Issue 30: Gray + phase shift decoded by its own decoder (the phase is the
// sub-column) against the 12-image Gray code matched by ZNCC and refined by
// the parabola, both through the scene's own geometry on sim:objects:
// measured 0.023 columns of median error against 0.057, 0.46 mm of depth
// against 1.09 mm, and 1.3% of the valid pixels without a column (against
// 0.5%: 0.8% have a sample at the 8-bit camera's full scale, which would
// bend the phase, and are left undecided).
TEST(ScanPipelineTest, GrayPhaseShiftByItsOwnDecoderIsTheAccurateCode) {
  const int n = 1024;
  auto gray_ps = core::OwnCodeOfName("gray-ps", n, 0);
  ASSERT_TRUE(gray_ps.ok()) << gray_ps.status().ToString();
  EXPECT_EQ(gray_ps->num_patterns(), 15);  // 8 steps + 7 bits of 128 half-period stripes
  auto gray_ps_patterns = core::MakeOwnCode(*gray_ps);
  ASSERT_TRUE(gray_ps_patterns.ok()) << gray_ps_patterns.status().ToString();
  core::GrayCodeSpec gray{n, false};
  auto gray_patterns = core::MakeGrayCode(gray);
  ASSERT_TRUE(gray_patterns.ok());

  const ColumnScore phase = ScanColumns(*gray_ps_patterns, core::ColumnDecoder(*gray_ps));
  const ColumnScore bits = ScanColumns(*gray_patterns, ZnccDecoder(gray.num_patterns()));
  EXPECT_LT(phase.median_column_error, 0.04);
  EXPECT_LT(phase.median_column_error, 0.6 * bits.median_column_error) << bits.median_column_error;
  EXPECT_LT(phase.depth.median_abs_error_mm, 0.6 * bits.depth.median_abs_error_mm)
      << bits.depth.median_abs_error_mm;
  EXPECT_EQ(phase.depth.points_off_truth, 0);
  EXPECT_LT(phase.valid_without_column, phase.depth.valid_pixels / 50) << "at most 2% of the valid pixels left out";
}

TEST(ScanPipelineTest, ErrorsSayWhichStepFailed) {
  ObjectsRig objects = OpenObjects();
  ASSERT_NE(objects.rig, nullptr);
  core::GrayCodeSpec gray;
  gray.num_columns = objects.rig->Describe().projector_columns;
  auto patterns = core::MakeGrayCode(gray);
  ASSERT_TRUE(patterns.ok());
  const core::Decoder decoder = ZnccDecoder(patterns->num_patterns());

  // Not acquired: the rig's own error, after the caller's prefix.
  RigImagingSystem unheld(*objects.rig, kScanOwner);
  ScanOptions options;
  options.capture_error_prefix = "rig \"sim:objects\": ";
  auto refused = ScanThroughRig(unheld, *patterns, decoder, objects.calibration, options);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message().rfind(options.capture_error_prefix, 0), 0u)
      << refused.status().message();

  // A calibration for another camera: the triangulation refuses it.
  ASSERT_TRUE(objects.rig->Acquire(kScanOwner).ok());
  RigImagingSystem system(*objects.rig, kScanOwner);
  scan::Calibration other = objects.calibration;
  other.camera.width /= 2;
  auto mismatched = ScanThroughRig(system, *patterns, decoder, other, options);
  ASSERT_FALSE(mismatched.ok());
  EXPECT_EQ(mismatched.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(mismatched.status().message().rfind("triangulation: ", 0), 0u)
      << mismatched.status().message();
}

TEST(ScanPipelineTest, MeanIntensityAveragesThePlanes) {
  const std::vector<float> images = {0.0f, 1.0f, 0.5f,
                                     1.0f, 1.0f, 0.5f};  // K = 2 planes of 3 pixels
  EXPECT_EQ(MeanIntensity(images, 2, 3), (std::vector<float>{0.5f, 1.0f, 0.5f}));
}

TEST(EvaluationTruthTest, MaskedToValidLeavesOnlyValidPixels) {
  sim::SimTruth truth;
  truth.width = 3;
  truth.height = 1;
  truth.column = {10.0f, 20.0f, 30.0f};
  truth.row = {1.0f, 2.0f, 3.0f};
  truth.depth = {0.5f, 0.6f, 0.7f};
  truth.valid = {1, 0, 1};
  const sim::SimTruth masked = sim::MaskedToValid(truth);
  EXPECT_EQ(masked.column[0], 10.0f);
  EXPECT_EQ(masked.depth[2], 0.7f);
  EXPECT_TRUE(std::isnan(masked.column[1]));
  EXPECT_TRUE(std::isnan(masked.row[1]));
  EXPECT_TRUE(std::isnan(masked.depth[1]));
  EXPECT_EQ(masked.valid, truth.valid);
}

TEST(EvaluationTruthTest, ValidTruthOfAVirtualRigMasksItsTruth) {
  ObjectsRig objects = OpenObjects();
  ASSERT_NE(objects.rig, nullptr);
  auto raw = sim::TruthOf(*objects.rig);
  auto valid = sim::ValidTruthOf(*objects.rig);
  ASSERT_TRUE(raw.ok() && valid.ok());
  long long invalid_with_depth = 0;
  for (std::size_t i = 0; i < raw->valid.size(); ++i) {
    if (raw->valid[i]) {
      ASSERT_EQ(valid->depth[i], raw->depth[i]) << i;
      ASSERT_EQ(valid->column[i], raw->column[i]) << i;
    } else {
      invalid_with_depth += std::isfinite(raw->depth[i]);
      ASSERT_TRUE(std::isnan(valid->depth[i]) && std::isnan(valid->column[i])) << i;
    }
  }
  // Shadows: surfaces the camera sees that the projector does not light.
  EXPECT_GT(invalid_with_depth, 0) << "the objects scene has shadows: the mask must matter";
}

TEST(EvaluationTruthTest, TheTrueColumnsThroughTheTrueCalibrationGiveTheTrueDepth) {
  ObjectsRig objects = OpenObjects();
  ASSERT_NE(objects.rig, nullptr);
  const scan::Calibration& c = objects.calibration;
  ASSERT_TRUE(c.Check().ok()) << c.Check().ToString();
  auto scene = sim::SceneOf(*objects.rig);
  ASSERT_TRUE(scene.ok());
  const sim::Vec3& q = scene->projector.position;
  EXPECT_NEAR(c.baseline_m(), std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]), 1e-12);
  auto truth = sim::ValidTruthOf(*objects.rig);
  ASSERT_TRUE(truth.ok());
  auto depth = scan::Triangulate(c, truth->column, truth->width, truth->height);
  ASSERT_TRUE(depth.ok()) << depth.status().ToString();
  const scan::DepthScore score = scan::ScoreDepth(depth->depth_m, truth->depth);
  EXPECT_GT(score.scanned, score.valid_pixels * 9 / 10);
  EXPECT_LT(score.median_abs_error_mm, 0.01) << "a wrong rotation or baseline costs millimetres";
}

}  // namespace
}  // namespace sltune::devices
