// Calibration on the virtual rig, whose geometry is known (issue 16): the
// scripted chessboard poses of sim:calib and sim:calib_real captured through
// the Rig interface (devices/calibration_capture.h), calibrated with OpenCV
// (scan/calibration.h), and compared with the scene file's camera and
// projector. Targets: focal lengths within 0.5%, baseline within 1 mm,
// reprojection RMS under 0.3 px, with at most 10 poses.
// And no bias (issue 30, docs/calibration.md "Corner bias"): every pose's
// camera corners against the board's true projection, their mean signed error
// under 0.01 px (a saturated lit image and SB's own corners were off by up to
// 0.04 px per pose), the focal lengths within 0.03% (were +0.10%) and the
// calibration's share of a scan's depth error (the simulator's own columns of
// the objects scene triangulated through the fit) under 0.3 mm (was 1.6 mm).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <opencv2/core.hpp>
#include <optional>
#include <random>

#include "sltune/devices/calibration_capture.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/calibration_json.h"
#include "sltune/scan/depth_score.h"
#include "sltune/scan/triangulation.h"

namespace sltune::devices {
namespace {

// The scene's projector in OpenCV's stereo convention: X_p = R X_c + T, where
// the scene gives the projector-to-camera rotation R_pc = Rz Ry Rx and the
// projector's centre p in the camera frame, so R = R_pc^T and T = -R_pc^T p.
struct TrueGeometry {
  cv::Matx33d camera, projector, R;
  cv::Vec3d T;
};

cv::Matx33d Rotation(const sim::Vec3& degrees) {
  const double x = degrees[0] * CV_PI / 180, y = degrees[1] * CV_PI / 180,
               z = degrees[2] * CV_PI / 180;
  const cv::Matx33d rx(1, 0, 0, 0, std::cos(x), -std::sin(x), 0, std::sin(x), std::cos(x));
  const cv::Matx33d ry(std::cos(y), 0, std::sin(y), 0, 1, 0, -std::sin(y), 0, std::cos(y));
  const cv::Matx33d rz(std::cos(z), -std::sin(z), 0, std::sin(z), std::cos(z), 0, 0, 0, 1);
  return rz * ry * rx;
}

TrueGeometry TruthOfScene(const sim::Scene& scene) {
  const sim::CameraModel& c = scene.camera;
  const sim::ProjectorModel& p = scene.projector;
  TrueGeometry truth;
  truth.camera = cv::Matx33d(c.fx, 0, c.cx.value_or((c.width - 1) / 2.0), 0, c.fy,
                             c.cy.value_or((c.height - 1) / 2.0), 0, 0, 1);
  truth.projector = cv::Matx33d(p.fx, 0, p.cx.value_or((p.columns - 1) / 2.0), 0, p.fy,
                                p.cy.value_or((p.rows - 1) / 2.0), 0, 0, 1);
  const cv::Matx33d r_pc = Rotation(p.rotation_deg);
  truth.R = r_pc.t();
  truth.T = -(r_pc.t() * cv::Vec3d(p.position[0], p.position[1], p.position[2]));
  return truth;
}

double RotationErrorDeg(const cv::Matx33d& a, const cv::Matx33d& b) {
  const cv::Matx33d d = a * b.t();
  const double c = std::clamp((cv::trace(d) - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / CV_PI;
}

// The board's inner corners at scripted pose `pose` in the camera frame (m),
// in the texture's order (x fastest).
std::vector<cv::Vec3d> BoardCornersInCamera(const sim::Scene& scene, int pose) {
  const sim::Object& board = scene.objects.at(0);
  const sim::Texture& chess = board.material.albedo;
  const sim::ObjectPose& placed = board.poses.at(static_cast<std::size_t>(pose));
  const cv::Matx33d r = Rotation(placed.rotation_deg);
  std::vector<cv::Vec3d> corners;
  for (int j = 1; j < chess.squares[1]; ++j)
    for (int i = 1; i < chess.squares[0]; ++i)
      corners.push_back(r * cv::Vec3d((i - 0.5 * chess.squares[0]) * chess.square,
                                      (j - 0.5 * chess.squares[1]) * chess.square, 0.0) +
                        cv::Vec3d(placed.center[0], placed.center[1], placed.center[2]));
  return corners;
}

// Those corners projected through the scene's camera.
std::vector<cv::Point2d> TrueCameraCorners(const sim::Scene& scene, int pose) {
  const sim::CameraModel& c = scene.camera;
  std::vector<cv::Point2d> corners;
  for (const cv::Vec3d& p : BoardCornersInCamera(scene, pose))
    corners.emplace_back(c.fx * p[0] / p[2] + c.cx.value_or((c.width - 1) / 2.0),
                         c.fy * p[1] / p[2] + c.cy.value_or((c.height - 1) / 2.0));
  return corners;
}

// The mean signed error of `found` against the nearest true corner, and its RMS.
struct CornerBias {
  cv::Point2d mean;
  double rms = 0;
};

CornerBias BiasOf(const std::vector<cv::Point2f>& found, const std::vector<cv::Point2d>& truth) {
  CornerBias bias;
  for (const cv::Point2f& corner : found) {
    cv::Point2d nearest = truth.front();
    for (const cv::Point2d& t : truth)
      if (cv::norm(cv::Point2d(corner) - t) < cv::norm(cv::Point2d(corner) - nearest)) nearest = t;
    const cv::Point2d error = cv::Point2d(corner) - nearest;
    bias.mean += error;
    bias.rms += error.dot(error);
  }
  bias.mean *= 1.0 / static_cast<double>(found.size());
  bias.rms = std::sqrt(bias.rms / static_cast<double>(found.size()));
  return bias;
}

// The calibration's share of a scan's error: the simulator's own columns of
// `objects` (no decoding error) triangulated through `calibration`, median
// |depth error| in mm (as sltune-scanning-report's "calibration's share").
double DepthShareMm(const scan::Calibration& calibration, const std::string& objects) {
  auto rig = CreateRig("sim:" + objects);
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  if (!rig.ok()) return 1e9;
  auto truth = sim::ValidTruthOf(**rig);
  EXPECT_TRUE(truth.ok()) << truth.status().ToString();
  if (!truth.ok()) return 1e9;
  auto depth = scan::Triangulate(calibration, truth->column, truth->width, truth->height);
  EXPECT_TRUE(depth.ok()) << depth.status().ToString();
  if (!depth.ok()) return 1e9;
  return scan::ScoreDepth(depth->depth_m, truth->depth).median_abs_error_mm;
}

void CalibratesWithinTargets(const std::string& preset, const std::string& objects) {
  auto rig = CreateRig("sim:" + preset);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const RigDescription d = (*rig)->Describe();
  ASSERT_TRUE(d.supports_rows);
  ASSERT_GE(d.scripted_poses, 1);
  ASSERT_LE(d.scripted_poses, 10) << "the target is 10 poses or fewer";
  ASSERT_TRUE((*rig)->Acquire("test").ok());
  auto scene = sim::SceneOf(**rig);
  ASSERT_TRUE(scene.ok());
  CalibrationCaptureOptions options;
  std::vector<scan::PoseObservation> poses;
  for (int pose = 0; pose < d.scripted_poses; ++pose) {
    auto captured = CaptureCalibrationPose(**rig, "test", pose, options);
    ASSERT_TRUE(captured.ok()) << captured.status().ToString();
    ASSERT_TRUE(captured->found) << preset << " pose " << pose << ": " << captured->failure;
    EXPECT_EQ(captured->camera_corners, options.board.corner_count());
    EXPECT_EQ(captured->lit_saturated_pixels, 0)
        << "pose " << pose << ": the lit image clips the board";
    const CornerBias bias = BiasOf(captured->observation.camera, TrueCameraCorners(*scene, pose));
    std::printf(
        "[ %s pose %d ] lit level %.3f; camera corners' mean error (%+.4f, %+.4f) px, rms %.4f "
        "px\n",
        preset.c_str(), pose, captured->lit_level, bias.mean.x, bias.mean.y, bias.rms);
    EXPECT_LT(std::abs(bias.mean.x), 0.01) << "pose " << pose;
    EXPECT_LT(std::abs(bias.mean.y), 0.01) << "pose " << pose;
    EXPECT_LT(bias.rms, 0.02) << "pose " << pose;
    poses.push_back(captured->observation);
  }
  auto calibration = scan::Calibrate(poses, options.board, {d.camera_width, d.camera_height},
                                     {d.projector_columns, d.projector_rows});
  ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
  const TrueGeometry truth = TruthOfScene(*scene);
  const scan::DeviceIntrinsics& camera = calibration->camera;
  const scan::DeviceIntrinsics& projector = calibration->projector;
  const double true_baseline = cv::norm(truth.T);
  std::printf(
      "[ %s ] %d poses, %d corners; camera fx %.3f fy %.3f cx %.3f cy %.3f (true %.1f %.1f %.2f "
      "%.2f), rms "
      "%.3f px; projector fx %.3f fy %.3f cx %.3f cy %.3f (true %.1f %.1f %.2f %.2f), rms %.3f px; "
      "stereo rms "
      "%.3f px; baseline %.3f mm (true %.3f); R off by %.4f deg\n",
      preset.c_str(), calibration->poses_used, calibration->corners_used, camera.fx(), camera.fy(),
      camera.cx(), camera.cy(), truth.camera(0, 0), truth.camera(1, 1), truth.camera(0, 2),
      truth.camera(1, 2), camera.rms_px, projector.fx(), projector.fy(), projector.cx(),
      projector.cy(), truth.projector(0, 0), truth.projector(1, 1), truth.projector(0, 2),
      truth.projector(1, 2), projector.rms_px, calibration->stereo_rms_px,
      1000 * calibration->baseline_m(), 1000 * true_baseline,
      RotationErrorDeg(calibration->R, truth.R));
  EXPECT_LE(calibration->poses_used, 10);
  EXPECT_NEAR(camera.fx(), truth.camera(0, 0), 0.005 * truth.camera(0, 0));
  EXPECT_NEAR(camera.fy(), truth.camera(1, 1), 0.005 * truth.camera(1, 1));
  EXPECT_NEAR(projector.fx(), truth.projector(0, 0), 0.005 * truth.projector(0, 0));
  EXPECT_NEAR(projector.fy(), truth.projector(1, 1), 0.005 * truth.projector(1, 1));
  EXPECT_NEAR(calibration->baseline_m(), true_baseline, 1e-3);
  // No bias: the noise of these corners (about 0.005 px) leaves the focal
  // lengths within about 0.02% and the principal points within 0.3 px.
  EXPECT_NEAR(camera.fx(), truth.camera(0, 0), 3e-4 * truth.camera(0, 0));
  EXPECT_NEAR(camera.fy(), truth.camera(1, 1), 3e-4 * truth.camera(1, 1));
  EXPECT_NEAR(projector.fx(), truth.projector(0, 0), 3e-4 * truth.projector(0, 0));
  EXPECT_NEAR(projector.fy(), truth.projector(1, 1), 3e-4 * truth.projector(1, 1));
  EXPECT_NEAR(camera.cx(), truth.camera(0, 2), 0.5);
  EXPECT_NEAR(camera.cy(), truth.camera(1, 2), 0.5);
  EXPECT_NEAR(projector.cx(), truth.projector(0, 2), 0.5);
  EXPECT_NEAR(projector.cy(), truth.projector(1, 2), 0.5);
  const double share_mm = DepthShareMm(*calibration, objects);
  std::printf("[ %s ] the calibration's share of %s's depth error: median %.3f mm\n",
              preset.c_str(), objects.c_str(), share_mm);
  EXPECT_LT(share_mm, 0.3) << "issue 30's goal on the default rig";
  EXPECT_LT(camera.rms_px, 0.3);
  EXPECT_LT(projector.rms_px, 0.3);
  EXPECT_LT(calibration->stereo_rms_px, 0.3);
  // The file round trip keeps it all.
  auto reread = scan::CalibrationFromJson(scan::CalibrationToJson(*calibration));
  ASSERT_TRUE(reread.ok()) << reread.status().ToString();
  EXPECT_EQ(reread->camera.fx(), camera.fx());
  EXPECT_EQ(reread->T, calibration->T);
}

// ---- the sign of the error over pose sets (issue 30) ----------------------

// A board pose like a person holding the board in front of the rig: 0.72-1.0
// m away, tilted 20-38 degrees about both axes (either way), turned up to 15
// degrees in plane; redrawn until the whole board is in the image.
sim::ObjectPose RandomBoardPose(const sim::Scene& scene, std::mt19937_64& random) {
  std::uniform_real_distribution<double> x(-0.28, 0.28), y(-0.21, 0.21), z(0.72, 1.0), tilt(20, 38),
      turn(-15, 15);
  std::bernoulli_distribution flip(0.5);
  const sim::Object& board = scene.objects.at(0);
  const sim::CameraModel& c = scene.camera;
  for (;;) {
    sim::ObjectPose pose;
    pose.center = {x(random), y(random), z(random)};
    pose.rotation_deg = {(flip(random) ? -1 : 1) * tilt(random),
                         (flip(random) ? -1 : 1) * tilt(random), turn(random)};
    const cv::Matx33d r = Rotation(pose.rotation_deg);
    bool inside = true;
    for (int sx : {-1, 1})
      for (int sy : {-1, 1}) {
        const cv::Vec3d p = r * cv::Vec3d(sx * board.size[0] / 2, sy * board.size[1] / 2, 0) +
                            cv::Vec3d(pose.center[0], pose.center[1], pose.center[2]);
        const double u = c.fx * p[0] / p[2] + (c.width - 1) / 2.0,
                     v = c.fy * p[1] / p[2] + (c.height - 1) / 2.0;
        inside = inside && u > 4 && v > 4 && u < c.width - 5 && v < c.height - 5;
      }
    if (inside) return pose;
  }
}

// The same corners seen by the scene's projector (its frame: X_p = R X_c +
// T): exact projector corners.
std::vector<cv::Point2f> TrueProjectorCorners(const sim::Scene& scene, int pose,
                                              const TrueGeometry& truth) {
  std::vector<cv::Point2f> corners;
  for (const cv::Vec3d& camera : BoardCornersInCamera(scene, pose)) {
    const cv::Vec3d p = truth.projector * (truth.R * camera + truth.T);
    corners.emplace_back(static_cast<float>(p[0] / p[2]), static_cast<float>(p[1] / p[2]));
  }
  return corners;
}

// A fit's errors against the truth: each device's principal point (px) and
// its radial distortion's displacement (px) at the image's corner, the
// farthest point it is fitted for. The calib scene's lenses have none, so
// that is the fitted k1 and k2's (k3 is fixed at 0) whole error; the two
// trade off against each other, their displacement is what a scan sees.
struct IntrinsicErrors {
  std::array<double, 6> values;  // camera cx, cy, radial; projector cx, cy, radial
};
constexpr std::array<const char*, 6> kIntrinsicErrorNames = {
    "camera cx", "camera cy", "camera radial", "projector cx", "projector cy", "projector radial"};

double RadialDisplacementAtCornerPx(const scan::DeviceIntrinsics& fit, const cv::Matx33d& truth,
                                    cv::Size size) {
  const double x = std::max(truth(0, 2), size.width - 1 - truth(0, 2)) / truth(0, 0);
  const double y = std::max(truth(1, 2), size.height - 1 - truth(1, 2)) / truth(1, 1);
  const double r2 = x * x + y * y;
  return truth(0, 0) * std::sqrt(r2) * (fit.distortion[0] * r2 + fit.distortion[1] * r2 * r2);
}

IntrinsicErrors ErrorsOf(const scan::Calibration& fit, const TrueGeometry& truth,
                         const RigDescription& d) {
  return {
      {fit.camera.cx() - truth.camera(0, 2), fit.camera.cy() - truth.camera(1, 2),
       RadialDisplacementAtCornerPx(fit.camera, truth.camera, {d.camera_width, d.camera_height}),
       fit.projector.cx() - truth.projector(0, 2), fit.projector.cy() - truth.projector(1, 2),
       RadialDisplacementAtCornerPx(fit.projector, truth.projector,
                                    {d.projector_columns, d.projector_rows})}};
}

// Both signs of each chosen error over a run of fits, and the largest |error|.
struct SignCount {
  std::array<int, 6> positive{}, negative{};
  std::array<double, 6> largest{};
  void Add(const IntrinsicErrors& errors) {
    for (std::size_t i = 0; i < errors.values.size(); ++i) {
      (errors.values[i] > 0 ? positive : negative)[i] += 1;
      largest[i] = std::max(largest[i], std::abs(errors.values[i]));
    }
  }
  bool BothSigns(std::size_t i) const { return positive[i] > 0 && negative[i] > 0; }
};

void PrintErrors(const char* what, int set, const IntrinsicErrors& e) {
  std::printf(
      "[ set %2d, %s ] camera cx %+.3f cy %+.3f radial %+.3f px; projector cx %+.3f cy %+.3f "
      "radial %+.3f px\n",
      set, what, e.values[0], e.values[1], e.values[2], e.values[3], e.values[4], e.values[5]);
}

// The principal points' error on sim:calib repeats its sign over noise seeds
// (camera cx +0.07 to +0.22 px with the preset's ten poses, docs/calibration.md
// "What limits the principal point and the distortion"). A bias of the
// pipeline (a half-pixel convention, the homographies, the model) would shift
// every calibration the same way; the corners' residual error on particular
// poses would not. Twenty random poses are captured once, and twelve ten-pose
// calibrations drawn from them are fitted three ways:
//  - exact corners (the board projected through the scene's devices): exact,
//    so the pipeline from the corners on adds nothing;
//  - exact corners with independent noise (0.02 px, three times the found
//    corners' RMS): every error takes both signs;
//  - the corners CaptureCalibrationPose found: the principal points' errors
//    take both signs in each device and axis (what issue 30 asks). Their
//    radial distortion leans barrel (printed; both devices' found corners
//    contribute) and is bounded here, not removed: the page says so.
TEST(CalibrationSimTest, TheSignOfThePrincipalPointsErrorChangesWithThePoses) {
  auto preset = sim::LoadScene("calib");
  ASSERT_TRUE(preset.ok()) << preset.status().ToString();
  sim::Scene scene = *preset;
  scene.seed = 11;
  std::mt19937_64 random(11);
  std::vector<sim::ObjectPose> pool;
  for (int i = 0; i < 20; ++i) pool.push_back(RandomBoardPose(scene, random));
  scene.objects.at(0).poses = pool;
  auto rig = sim::CreateVirtualRig(scene, "sim:calib-random-poses");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  ASSERT_TRUE((*rig)->Acquire("test").ok());
  const RigDescription d = (*rig)->Describe();
  const TrueGeometry truth = TruthOfScene(scene);
  CalibrationCaptureOptions options;
  std::vector<scan::PoseObservation> found, exact;
  for (int pose = 0; pose < static_cast<int>(pool.size()); ++pose) {
    auto captured = CaptureCalibrationPose(**rig, "test", pose, options);
    ASSERT_TRUE(captured.ok()) << captured.status().ToString();
    ASSERT_TRUE(captured->found) << "pose " << pose << ": " << captured->failure;
    found.push_back(captured->observation);
    scan::PoseObservation truth_seen;
    for (const cv::Point2d& corner : TrueCameraCorners(scene, pose))
      truth_seen.camera.emplace_back(corner);
    truth_seen.projector = TrueProjectorCorners(scene, pose, truth);
    exact.push_back(truth_seen);
  }
  auto fit_errors =
      [&](const std::vector<scan::PoseObservation>& poses) -> std::optional<IntrinsicErrors> {
    auto fit = scan::Calibrate(poses, options.board, {d.camera_width, d.camera_height},
                               {d.projector_columns, d.projector_rows});
    EXPECT_TRUE(fit.ok()) << fit.status().ToString();
    if (!fit.ok()) return std::nullopt;
    EXPECT_EQ(fit->poses_used, static_cast<int>(poses.size()));
    return ErrorsOf(*fit, truth, d);
  };
  constexpr int kSets = 12, kPosesPerSet = 10;
  constexpr double kNoisePx = 0.02;
  std::normal_distribution<double> noise(0.0, kNoisePx);
  SignCount with_found, with_noise;
  double exact_largest = 0.0;
  std::vector<int> order(pool.size());
  for (int set = 0; set < kSets; ++set) {
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), random);
    std::vector<scan::PoseObservation> chosen, chosen_exact;
    for (int k = 0; k < kPosesPerSet; ++k) {
      chosen.push_back(found[static_cast<std::size_t>(order[k])]);
      chosen_exact.push_back(exact[static_cast<std::size_t>(order[k])]);
    }
    std::vector<scan::PoseObservation> noisy = chosen_exact;
    for (scan::PoseObservation& pose : noisy)
      for (std::vector<cv::Point2f>* points : {&pose.camera, &pose.projector})
        for (cv::Point2f& point : *points)
          point +=
              cv::Point2f(static_cast<float>(noise(random)), static_cast<float>(noise(random)));
    const auto errors = fit_errors(chosen), exact_errors = fit_errors(chosen_exact),
               noisy_errors = fit_errors(noisy);
    ASSERT_TRUE(errors && exact_errors && noisy_errors);
    PrintErrors("found corners", set, *errors);
    PrintErrors("exact + noise", set, *noisy_errors);
    with_found.Add(*errors);
    with_noise.Add(*noisy_errors);
    for (double e : exact_errors->values) exact_largest = std::max(exact_largest, std::abs(e));
  }
  std::printf(
      "[ %d sets ] exact corners: largest error %.4f px; found corners: camera radial %d+ %d- "
      "(largest %.3f "
      "px), projector radial %d+ %d- (largest %.3f px)\n",
      kSets, exact_largest, with_found.positive[2], with_found.negative[2], with_found.largest[2],
      with_found.positive[5], with_found.negative[5], with_found.largest[5]);
  EXPECT_LT(exact_largest, 0.005) << "exact corners must calibrate exactly";
  for (std::size_t i = 0; i < kIntrinsicErrorNames.size(); ++i)
    EXPECT_TRUE(with_noise.BothSigns(i))
        << kIntrinsicErrorNames[i] << " with independent noise: one sign in " << kSets << " sets";
  for (std::size_t i : {0, 1, 3, 4}) {
    EXPECT_TRUE(with_found.BothSigns(i))
        << kIntrinsicErrorNames[i] << ": one sign in " << kSets << " pose sets, a bias";
    EXPECT_LT(with_found.largest[i], 0.5) << kIntrinsicErrorNames[i];
  }
  EXPECT_LT(with_found.largest[2], 0.15) << "camera radial distortion at the image's corner";
  EXPECT_LT(with_found.largest[5], 0.5) << "projector radial distortion at the image's corner";
}

TEST(CalibrationSimTest, CalibMeetsTheTargets) { CalibratesWithinTargets("calib", "objects"); }
TEST(CalibrationSimTest, CalibRealMeetsTheTargets) {
  CalibratesWithinTargets("calib_real", "objects_real");
}

TEST(CalibrationSimTest, NoBoardIsARefusedPoseNotAnError) {
  auto rig = CreateRig("sim:objects");
  ASSERT_TRUE(rig.ok());
  ASSERT_TRUE((*rig)->Acquire("test").ok());
  int steps = 0;
  auto captured =
      CaptureCalibrationPose(**rig, "test", -1, CalibrationCaptureOptions{}, [&](std::string_view) {
        ++steps;
        return core::Status::Ok();
      });
  ASSERT_TRUE(captured.ok()) << captured.status().ToString();
  EXPECT_FALSE(captured->found);
  EXPECT_NE(captured->failure.find("corner"), std::string::npos) << captured->failure;
  EXPECT_EQ(steps, 1) << "no ground truth is captured without a board";
}

TEST(CalibrationSimTest, ProgressCanStopIt) {
  auto rig = CreateRig("sim:calib");
  ASSERT_TRUE(rig.ok());
  ASSERT_TRUE((*rig)->Acquire("test").ok());
  auto captured = CaptureCalibrationPose(
      **rig, "test", 0, CalibrationCaptureOptions{}, [&](std::string_view phase) {
        return phase == "rows" ? core::FailedPrecondition("stop here") : core::Status::Ok();
      });
  ASSERT_FALSE(captured.ok());
  EXPECT_EQ(captured.status().message(), "stop here");
}

}  // namespace
}  // namespace sltune::devices
