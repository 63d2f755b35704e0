// The virtual rig along rows and at scripted poses (issue 16, section 1): the
// sub-row coordinate against the analytic projection, row patterns read at it,
// ground truth along rows and columns through the rig, scripted poses (their
// own placement, truth and determinism), the scene fields and the chessboard
// texture. The calibration presets are checked in calib_presets_test.cc.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sltune/devices/ground_truth.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices::sim {
namespace rows_poses_test {
namespace {

using core::PatternSet;
using core::StatusCode;

constexpr int kWidth = 160, kHeight = 120, kColumns = 256, kRows = 192;

// A small, noiseless, linear rig looking at a fronto-parallel plane at z; the
// projector is translated along x only, so its rows follow analytically.
Scene FlatScene(double z = 1.0) {
  Scene s;
  s.name = "rows plane";
  s.seed = 5;
  s.camera.width = kWidth;
  s.camera.height = kHeight;
  s.camera.fx = s.camera.fy = 150.0;
  s.camera.bits = 16;
  s.projector.columns = kColumns;
  s.projector.rows = kRows;
  s.projector.fx = s.projector.fy = 212.5;
  s.projector.position = {0.1, 0.0, 0.0};
  s.projector.rotation_deg = {0.0, 0.0, 0.0};
  s.projector.cx = 0.5 * (kColumns - 1) + 21.25;
  s.projector.bits = 16;
  s.projector.power = 0.8;
  Object plane;
  plane.kind = Object::Kind::kPlane;
  plane.center = {0.0, 0.0, z};
  plane.material.albedo.kind = Texture::Kind::kRandom;
  plane.material.albedo.low = 0.4;
  plane.material.albedo.high = 0.9;
  s.objects.push_back(plane);
  return s;
}

std::unique_ptr<Rig> AcquiredRig(const Scene& scene) {
  auto rig = CreateVirtualRig(scene, "sim:rows-test");
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  if (!rig.ok()) return nullptr;
  EXPECT_TRUE((*rig)->Acquire("t").ok());
  return std::move(*rig);
}

std::vector<CameraImage> CaptureOrFail(Rig& rig, const PatternSet& patterns, const CaptureOptions& options = {}) {
  auto images = rig.Capture("t", patterns, options);
  EXPECT_TRUE(images.ok()) << images.status().ToString();
  return images.ok() ? std::move(*images) : std::vector<CameraImage>{};
}

SimTruth TruthOrFail(const Rig& rig, int pose = -1) {
  auto truth = TruthOf(rig, pose);
  EXPECT_TRUE(truth.ok()) << truth.status().ToString();
  return truth.ok() ? *truth : SimTruth{};
}

// Equal element by element, NaN equal to NaN (what "the same truth" means).
bool SameValues(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(a[i] == b[i] || (std::isnan(a[i]) && std::isnan(b[i])))) return false;
  return true;
}

double Median(std::vector<double> values) {
  if (values.empty()) return std::nan("");
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// ---------------------------------------------------------------- rows

TEST(SimRows, TheSubRowIsTheAnalyticProjection) {
  const Scene s = FlatScene(1.0);
  auto rig = AcquiredRig(s);
  ASSERT_NE(rig, nullptr);
  const RigDescription d = rig->Describe();
  EXPECT_TRUE(d.supports_rows);
  EXPECT_EQ(d.scripted_poses, 0);
  const SimTruth t = TruthOrFail(*rig);
  ASSERT_EQ(t.row.size(), t.column.size());
  int checked = 0;
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * kWidth + x;
      ASSERT_EQ(std::isnan(t.row[i]), std::isnan(t.column[i])) << "pixel " << x << ", " << y;
      if (std::isnan(t.row[i])) continue;
      // Y = (y - cy) / fy at z = 1; v = fy_p * Y + cy_p (the projector is not rotated).
      const double v = 212.5 * (y - 0.5 * (kHeight - 1)) / 150.0 + 0.5 * (kRows - 1);
      ASSERT_NEAR(t.row[i], v, 1e-3) << "pixel " << x << ", " << y;
      ++checked;
    }
  EXPECT_GT(checked, kWidth * kHeight / 2);
}

TEST(SimRows, APixelReadsTheRowPatternAtItsSubRow) {
  auto rig = AcquiredRig(FlatScene(1.0));
  ASSERT_NE(rig, nullptr);
  const SimTruth t = TruthOrFail(*rig);
  const auto white = CaptureOrFail(*rig, PatternSet(1, kColumns, 1.0f));
  const auto black = CaptureOrFail(*rig, PatternSet(1, kColumns, 0.0f));
  // A uniform frame is the same whichever way it runs.
  const auto white_rows = CaptureOrFail(*rig, PatternSet(1, kRows, 1.0f), {PatternAxis::kRows, -1});
  ASSERT_FALSE(white.empty() || black.empty() || white_rows.empty());
  EXPECT_EQ(white_rows[0].pixels, white[0].pixels);

  PatternSet ramp(1, kRows);
  for (int r = 0; r < kRows; ++r) ramp.at(0, r) = static_cast<float>(r) / (kRows - 1);
  const auto along_rows = CaptureOrFail(*rig, ramp, {PatternAxis::kRows, -1});
  ASSERT_FALSE(along_rows.empty());
  int checked = 0;
  for (std::size_t i = 0; i < t.valid.size(); ++i) {
    if (!t.valid[i]) continue;
    const double lit = white[0].pixels[i] - black[0].pixels[i];
    if (lit < 0.05) continue;
    const double read = (along_rows[0].pixels[i] - black[0].pixels[i]) / lit;  // linear rig: the ramp's value
    const double expected = std::clamp(static_cast<double>(t.row[i]), 0.0, kRows - 1.0) / (kRows - 1);
    ASSERT_NEAR(read, expected, 2e-3) << "pixel " << i << ", row " << t.row[i];
    ++checked;
  }
  EXPECT_GT(checked, 10000);
}

TEST(SimRows, DefocusBlursRowPatternsToo) {
  PatternSet stripes(1, kRows);
  for (int r = 0; r < kRows; ++r) stripes.at(0, r) = (r / 2) % 2 ? 1.0f : 0.0f;  // period 4 rows
  // The range of the profile each lit pixel reads (its image over a white one's).
  auto profile_range = [&](double defocus) {
    Scene s = FlatScene(1.0);
    s.projector.defocus = defocus;
    auto rig = AcquiredRig(s);
    const auto read = CaptureOrFail(*rig, stripes, {PatternAxis::kRows, -1});
    const auto white = CaptureOrFail(*rig, PatternSet(1, kRows, 1.0f), {PatternAxis::kRows, -1});
    const SimTruth t = TruthOrFail(*rig);
    double lo = 1e9, hi = -1e9;
    for (std::size_t i = 0; i < t.valid.size(); ++i) {
      if (!t.valid[i] || white[0].pixels[i] < 0.05f) continue;
      const double value = read[0].pixels[i] / white[0].pixels[i];
      lo = std::min(lo, value);
      hi = std::max(hi, value);
    }
    return hi - lo;
  };
  EXPECT_GT(profile_range(0.0), 0.9);
  EXPECT_LT(profile_range(3.0), 0.02);  // sigma 3 rows leaves ~1e-5 of a period-4 square wave
}

// Ground truth (Gray + phase shift, cross-validated) through the rig interface
// only, along rows and along columns, against the simulator's own coordinates.
class GroundTruthAlongBothAxes : public ::testing::TestWithParam<std::string> {};

TEST_P(GroundTruthAlongBothAxes, MatchesTheSimulatorsRowAndColumn) {
  auto rig = CreateRig("sim:" + GetParam());
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  ASSERT_TRUE((*rig)->Acquire("t").ok());
  const RigDescription d = (*rig)->Describe();
  const SimTruth truth = TruthOrFail(**rig);
  for (const PatternAxis axis : {PatternAxis::kRows, PatternAxis::kColumns}) {
    const bool rows = axis == PatternAxis::kRows;
    const int length = rows ? d.projector_rows : d.projector_columns;
    auto gt = AcquireGroundTruth(**rig, "t", core::GroundTruthSpec::Default(length), {axis, -1});
    ASSERT_TRUE(gt.ok()) << gt.status().ToString();
    const std::vector<float>& expected = rows ? truth.row : truth.column;
    std::vector<double> errors;
    std::int64_t lit = 0, within = 0;
    for (std::size_t i = 0; i < gt->valid.size(); ++i) {
      lit += truth.valid[i];
      if (!gt->valid[i]) continue;
      ASSERT_TRUE(std::isfinite(expected[i])) << "ground truth where the simulator has none, pixel " << i;
      const double error = std::abs(gt->column[i] - expected[i]);
      errors.push_back(error);
      within += error <= 0.5;
    }
    const double median = Median(errors);
    std::printf("[gt %s along %s] %zu of %lld lit pixels, median error %.4f, within 0.5: %.3f%%\n",
                GetParam().c_str(), PatternAxisName(axis), errors.size(), static_cast<long long>(lit), median,
                100.0 * within / std::max<std::size_t>(errors.size(), 1));
    EXPECT_GT(static_cast<double>(errors.size()), 0.8 * lit);
    EXPECT_LT(median, 0.05) << PatternAxisName(axis);
    EXPECT_GE(within, 0.99 * static_cast<double>(errors.size())) << PatternAxisName(axis);
  }
}

INSTANTIATE_TEST_SUITE_P(Presets, GroundTruthAlongBothAxes, ::testing::Values("board", "objects"),
                         [](const auto& test_info) { return test_info.param; });

// ---------------------------------------------------------------- scripted poses

// The flat scene with a finite board at three scripted poses, and read noise
// (so that equal captures also mean equal noise seeds).
Scene PosedScene() {
  Scene s = FlatScene(1.0);
  s.camera.read_noise = 20.0;
  s.objects[0].size = {0.4, 0.3, 0.0};
  s.objects[0].poses = {{{0.0, 0.0, 0.9}, {0.0, 0.0, 0.0}},
                        {{0.05, -0.02, 1.1}, {20.0, -25.0, 5.0}},
                        {{-0.04, 0.03, 1.0}, {-30.0, 15.0, 0.0}}};
  return s;
}

TEST(SimPoses, EachPoseRendersItsOwnPlacementWithItsOwnTruth) {
  const Scene s = PosedScene();
  auto rig = AcquiredRig(s);
  ASSERT_NE(rig, nullptr);
  EXPECT_EQ(rig->Describe().scripted_poses, 3);
  // Pose -1 is the scene as written (the board at z = 1, unrotated).
  const SimTruth as_written = TruthOrFail(*rig, -1);
  EXPECT_TRUE(SameValues(as_written.depth, TruthOrFail(*rig).depth));
  const std::size_t centre = static_cast<std::size_t>(kHeight / 2) * kWidth + kWidth / 2;
  EXPECT_NEAR(as_written.depth[centre], 1.0, 1e-4);
  EXPECT_NEAR(TruthOrFail(*rig, 0).depth[centre], 0.9, 1e-4);

  PatternSet patterns(2, kColumns, 0.0f);
  for (int c = 0; c < kColumns; ++c) patterns.at(1, c) = static_cast<float>(c) / (kColumns - 1);
  std::vector<std::vector<CameraImage>> captured;
  for (int pose = 0; pose < 3; ++pose) {
    SCOPED_TRACE(pose);
    const SimTruth truth = TruthOrFail(*rig, pose);
    EXPECT_FALSE(SameValues(truth.depth, as_written.depth));
    captured.push_back(CaptureOrFail(*rig, patterns, {PatternAxis::kColumns, pose}));
    ASSERT_EQ(captured.back().size(), 2u);
    // The capture at a pose is that of the scene moved there, with the same noise seeds.
    auto moved = AcquiredRig(s.AtPose(pose));
    for (int skip = 0; skip < pose; ++skip) (void)CaptureOrFail(*moved, patterns);  // the same capture number
    const auto reference = CaptureOrFail(*moved, patterns);
    ASSERT_EQ(reference.size(), 2u);
    EXPECT_EQ(captured.back()[1].pixels, reference[1].pixels);
    EXPECT_TRUE(SameValues(truth.column, TruthOrFail(*moved).column));
    EXPECT_TRUE(SameValues(truth.row, TruthOrFail(*moved).row));
    EXPECT_TRUE(SameValues(truth.depth, TruthOrFail(*moved).depth));
    EXPECT_EQ(truth.valid, TruthOrFail(*moved).valid);
  }
  EXPECT_NE(captured[0][1].pixels, captured[1][1].pixels);
  EXPECT_NE(captured[1][1].pixels, captured[2][1].pixels);
  // Rows at a pose.
  const auto rows_at_pose = CaptureOrFail(*rig, PatternSet(1, kRows, 0.5f), {PatternAxis::kRows, 2});
  EXPECT_EQ(rows_at_pose.size(), 1u);

  // Out of range: the rig (INVALID_ARGUMENT naming pose and its range) and TruthOf alike.
  for (int pose : {-2, 3}) {
    auto refused = rig->Capture("t", patterns, {PatternAxis::kColumns, pose});
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find("pose must be in [-1, 2]"), std::string::npos)
        << refused.status().message();
    auto truth = TruthOf(*rig, pose);
    ASSERT_FALSE(truth.ok());
    EXPECT_EQ(truth.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(truth.status().message().find("pose must be in [-1, 2]"), std::string::npos)
        << truth.status().message();
  }
}

TEST(SimPoses, DefaultCapturesAreThoseOfTheSceneAsWritten) {
  // Poses leave the default capture alone: bit for bit the scene without poses.
  Scene without = PosedScene();
  without.objects[0].poses.clear();
  auto posed = AcquiredRig(PosedScene());
  auto plain = AcquiredRig(without);
  ASSERT_TRUE(posed && plain);
  PatternSet patterns(3, kColumns, 0.25f);
  for (int c = 0; c < kColumns; ++c) patterns.at(2, c) = (c / 8) % 2 ? 1.0f : 0.0f;
  const auto a = CaptureOrFail(*posed, patterns);
  const auto b = CaptureOrFail(*plain, patterns, {PatternAxis::kColumns, -1});
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(a[k].pixels, b[k].pixels);
}

TEST(SimPoses, SceneFilesRefuseBadPosesNamingTheField) {
  auto parse = [](const std::string& objects) {
    return ParseScene("{\"objects\": [" + objects + "]}", "scene file 'poses.json'");
  };
  const std::string plane = R"({"type": "plane", "size": [0.3, 0.2], "center": [0, 0, 1])";
  auto good = parse(plane + R"(, "poses": [{"center": [0, 0, 0.8]}, {"rotation_deg": [10, 0, 0]}]})");
  ASSERT_TRUE(good.ok()) << good.status().ToString();
  EXPECT_EQ(good->scripted_poses(), 2);
  // A field a pose leaves out is the object's own.
  EXPECT_EQ(good->objects[0].poses[1].center, (Vec3{0, 0, 1}));
  EXPECT_EQ(good->objects[0].poses[0].rotation_deg, (Vec3{0, 0, 0}));
  EXPECT_EQ(good->AtPose(1).objects[0].rotation_deg, (Vec3{10, 0, 0}));
  EXPECT_TRUE(good->AtPose(1).objects[0].poses.empty());

  std::string many;
  for (int i = 0; i < 65; ++i) many += std::string(i ? ", " : "") + "{}";
  const struct {
    std::string objects, expected;
  } cases[] = {
      {plane + R"(, "poses": []})", "objects[0].poses must be an array of 1 to 64 poses"},
      {plane + R"(, "poses": [)" + many + "]}", "objects[0].poses must be an array of 1 to 64 poses"},
      {plane + R"(, "poses": {"center": [0, 0, 1]}})", "objects[0].poses must be an array"},
      {plane + R"(, "poses": [{"centre": [0, 0, 1]}]})", "objects[0].poses[0].centre is not a field of a pose"},
      {plane + R"(, "poses": [{"center": [0, 0]}]})", "objects[0].poses[0].center must be an array of 3 numbers"},
      {plane + R"(, "poses": [3]})", "objects[0].poses[0] must be an object"},
      {plane + R"(, "poses": [{}, {}]}, )" + plane + R"(, "poses": [{}]})",
       "objects[1].poses lists 1 poses, objects[0].poses 2: every object with poses must have the same number"},
  };
  for (const auto& c : cases) {
    auto scene = parse(c.objects);
    ASSERT_FALSE(scene.ok()) << c.objects;
    EXPECT_EQ(scene.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(scene.status().message().find(c.expected), std::string::npos) << scene.status().message();
    EXPECT_NE(scene.status().message().find("poses.json"), std::string::npos) << scene.status().message();
  }
  // Scene::Check guards scenes built in code too.
  Scene s = PosedScene();
  s.objects[0].poses[1].center[2] = std::nan("");
  EXPECT_NE(s.Check().message().find("objects[0].poses[1].center[2] must be finite"), std::string::npos)
      << s.Check().message();
  s = PosedScene();
  s.objects[0].poses.resize(kMaxScriptedPoses + 1);
  EXPECT_NE(s.Check().message().find("objects[0].poses must list 1 to 64 poses, got 65"), std::string::npos)
      << s.Check().message();
}

// ---------------------------------------------------------------- chessboard

// The chessboard through a rig that shows albedo itself: ambient light only
// (projector power 0), a linear 16-bit camera without noise, a fronto-parallel
// board at 1 m (pixel (x, y) sees local ((x - cx) / 150, (y - cy) / 150)).
Scene AlbedoScene(const Texture& texture) {
  Scene s = FlatScene(1.0);
  s.projector.power = 0.0;
  s.ambient = 1.0;
  s.objects[0].material.albedo = texture;
  return s;
}

// The board as printed (hard edges), for the box-filtered reference below.
double HardChessboard(const Texture& t, double x, double y) {
  const double half_x = 0.5 * t.squares[0] * t.square, half_y = 0.5 * t.squares[1] * t.square;
  if (x < -half_x || x >= half_x || y < -half_y || y >= half_y) return t.high;
  const auto i = static_cast<long long>(std::floor((x + half_x) / t.square));
  const auto j = static_cast<long long>(std::floor((y + half_y) / t.square));
  return (i + j) % 2 == 0 ? t.low : t.high;  // the first square (most negative x, y) is dark
}

// The printed board averaged over an edge x edge box: what the texture's ramps must equal.
double BoxFilteredChessboard(const Texture& t, double x, double y) {
  const double e = t.chessboard_edge();
  constexpr int kSteps = 128;
  double sum = 0;
  for (int a = 0; a < kSteps; ++a)
    for (int b = 0; b < kSteps; ++b)
      sum += HardChessboard(t, x + e * ((a + 0.5) / kSteps - 0.5), y + e * ((b + 0.5) / kSteps - 0.5));
  return sum / (kSteps * kSteps);
}

TEST(SimChessboard, SquaresMarginAndRampsAreTheBoxFilteredPrint) {
  Texture t;
  t.kind = Texture::Kind::kChessboard;
  t.squares = {6, 4};
  t.square = 0.05;  // 7.5 pixels at 1 m
  t.low = 0.15;
  t.high = 0.9;
  EXPECT_DOUBLE_EQ(t.chessboard_edge(), 0.05 / 40);  // the default
  t.edge = 0.02;                                      // 3 pixels: every ramp is sampled
  auto rig = AcquiredRig(AlbedoScene(t));
  ASSERT_NE(rig, nullptr);
  const auto image = CaptureOrFail(*rig, PatternSet(1, kColumns, 0.0f));
  ASSERT_EQ(image.size(), 1u);
  const double cx = 0.5 * (kWidth - 1), cy = 0.5 * (kHeight - 1);
  double worst = 0;
  for (int y = 0; y < kHeight; y += 3)
    for (int x = 0; x < kWidth; ++x) {
      const double expected = BoxFilteredChessboard(t, (x - cx) / 150.0, (y - cy) / 150.0);
      worst = std::max(worst, std::abs(image[0].pixels[static_cast<std::size_t>(y) * kWidth + x] - expected));
    }
  EXPECT_LT(worst, 0.01);  // the reference's own sampling error is below (high - low) / 128 per axis
  // The first square is dark, the margin bright.
  auto at = [&](double lx, double ly) {
    const int x = static_cast<int>(std::lround(lx * 150.0 + cx)), y = static_cast<int>(std::lround(ly * 150.0 + cy));
    return image[0].pixels[static_cast<std::size_t>(y) * kWidth + x];
  };
  EXPECT_NEAR(at(-0.125, -0.075), 0.15, 1e-4);
  EXPECT_NEAR(at(-0.075, -0.075), 0.9, 1e-4);
  EXPECT_NEAR(at(-0.2, 0.0), 0.9, 1e-4);  // outside the 0.3 x 0.2 m of squares
}

TEST(SimChessboard, SceneFilesReadItAndRefuseBadFields) {
  auto parse = [](const std::string& albedo) {
    return ParseScene(R"({"objects": [{"type": "plane", "size": [0.4, 0.3], "material": {"albedo": )" + albedo +
                          "}}]}",
                      "scene file 'board.json'");
  };
  auto good = parse(R"({"type": "chessboard", "squares": [10, 7], "square": 0.03, "low": 0.15, "high": 0.9})");
  ASSERT_TRUE(good.ok()) << good.status().ToString();
  const Texture& t = good->objects[0].material.albedo;
  EXPECT_EQ(t.kind, Texture::Kind::kChessboard);
  EXPECT_EQ(t.squares, (std::array<int, 2>{10, 7}));
  EXPECT_DOUBLE_EQ(t.chessboard_edge(), 0.03 / 40);
  const struct {
    std::string albedo, expected;
  } cases[] = {
      {R"({"type": "chessboard", "squares": [1, 7]})", "material.albedo.squares[0] must be in [2, 32], got 1"},
      {R"({"type": "chessboard", "squares": [10, 33]})", "material.albedo.squares[1] must be in [2, 32], got 33"},
      {R"({"type": "chessboard", "square": 0})", "material.albedo.square must be in (0, 100], got 0"},
      {R"({"type": "chessboard", "square": 0.03, "edge": 0.02})", "material.albedo.edge must be in [0, 0.015], got 0.02"},
      {R"({"type": "chessboard", "cell": 0.03})", "material.albedo.cell is not a field of a chessboard texture"},
      {R"({"type": "chess"})", "must be \"constant\", \"checker\", \"random\" or \"chessboard\""},
  };
  for (const auto& c : cases) {
    auto scene = parse(c.albedo);
    ASSERT_FALSE(scene.ok()) << c.albedo;
    EXPECT_NE(scene.status().message().find(c.expected), std::string::npos) << scene.status().message();
  }
}

}  // namespace
}  // namespace rows_poses_test
}  // namespace sltune::devices::sim
