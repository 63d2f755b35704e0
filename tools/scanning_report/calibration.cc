// Step 1 of sltune-scanning-report: the rig calibrated through the daemon's
// own loop, and its error against the simulator's geometry (read only afterwards).
#include <algorithm>
#include <cmath>

#include "report.h"
#include "sltune/devices/calibration_loop.h"
#include "sltune/report/numbers.h"

namespace sltune::scanning_report {
namespace {

// The calibration targets of issue 16, section 2.
constexpr double kFocalTargetFraction = 0.005;
constexpr double kBaselineTargetMm = 1.0;
constexpr double kRmsTargetPx = 0.3;

cv::Matx33d RotationZyx(const std::array<double, 3>& deg) {
  const double d = M_PI / 180.0;
  const double rx = deg[0] * d, ry = deg[1] * d, rz = deg[2] * d;
  const cv::Matx33d Rx(1, 0, 0, 0, std::cos(rx), -std::sin(rx), 0, std::sin(rx), std::cos(rx));
  const cv::Matx33d Ry(std::cos(ry), 0, std::sin(ry), 0, 1, 0, -std::sin(ry), 0, std::cos(ry));
  const cv::Matx33d Rz(std::cos(rz), -std::sin(rz), 0, std::sin(rz), std::cos(rz), 0, 0, 0, 1);
  return Rz * Ry * Rx;
}

// The x, y, z angles (degrees) of R = Rz * Ry * Rx.
std::array<double, 3> AnglesZyx(const cv::Matx33d& R) {
  const double r = 180.0 / M_PI;
  return {std::atan2(R(2, 1), R(2, 2)) * r, std::asin(std::clamp(-R(2, 0), -1.0, 1.0)) * r,
          std::atan2(R(1, 0), R(0, 0)) * r};
}

Geometry TruthGeometry(const devices::sim::Scene& s) {
  Geometry g;
  g.camera = {s.camera.fx, s.camera.fy, s.camera.cx.value_or(0.5 * (s.camera.width - 1)),
              s.camera.cy.value_or(0.5 * (s.camera.height - 1))};
  g.projector = {s.projector.fx, s.projector.fy,
                 s.projector.cx.value_or(0.5 * (s.projector.columns - 1)),
                 s.projector.cy.value_or(0.5 * (s.projector.rows - 1))};
  g.position = {s.projector.position[0], s.projector.position[1], s.projector.position[2]};
  g.rotation_deg = s.projector.rotation_deg;
  const cv::Matx33d pc = RotationZyx(s.projector.rotation_deg);  // projector to camera
  g.R_cv = pc.t();
  g.T_cv = -(pc.t() * g.position);
  return g;
}

Geometry CalibratedGeometry(const scan::Calibration& c) {
  Geometry g;
  g.camera = {c.camera.fx(), c.camera.fy(), c.camera.cx(), c.camera.cy()};
  g.projector = {c.projector.fx(), c.projector.fy(), c.projector.cx(), c.projector.cy()};
  g.R_cv = c.R;
  g.T_cv = c.T;
  g.position = -(c.R.t() * c.T);
  g.rotation_deg = AnglesZyx(c.R.t());
  return g;
}

bool SameDevices(const devices::sim::Scene& a, const devices::sim::Scene& b) {
  const Geometry x = TruthGeometry(a), y = TruthGeometry(b);
  return x.camera.fx == y.camera.fx && x.camera.fy == y.camera.fy && x.camera.cx == y.camera.cx &&
         x.camera.cy == y.camera.cy && x.projector.fx == y.projector.fx &&
         x.projector.fy == y.projector.fy && x.projector.cx == y.projector.cx &&
         x.projector.cy == y.projector.cy && x.position == y.position &&
         x.rotation_deg == y.rotation_deg && a.camera.width == b.camera.width &&
         a.camera.height == b.camera.height && a.projector.columns == b.projector.columns &&
         a.projector.rows == b.projector.rows;
}

json GeometryJson(const Geometry& g) {
  auto dev = [](const DeviceGeometry& d) {
    return json{{"fx", d.fx}, {"fy", d.fy}, {"cx", d.cx}, {"cy", d.cy}};
  };
  json j = {{"camera", dev(g.camera)},
            {"projector", dev(g.projector)},
            {"position_m", {g.position[0], g.position[1], g.position[2]}},
            {"rotation_deg", {g.rotation_deg[0], g.rotation_deg[1], g.rotation_deg[2]}},
            {"baseline_m", cv::norm(g.T_cv)},
            {"T_m", {g.T_cv[0], g.T_cv[1], g.T_cv[2]}}};
  j["R"] = json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) j["R"].push_back(g.R_cv(r, c));
  return j;
}

json PoseJson(const devices::PoseOutcome& o) {
  auto finite_or_null = [](double v) { return std::isfinite(v) ? json(v) : json(); };
  json j = {{"pose", o.captured.scripted_pose},
            {"found", o.captured.found},
            {"failure", o.captured.failure},
            {"camera_corners", o.captured.camera_corners},
            {"decoded_pixels", o.captured.decoded_pixels},
            {"accepted", o.accepted},
            {"reason", o.reason}};
  if (o.assessment) {
    j["camera_rms_px"] = finite_or_null(o.assessment->camera_rms_px);
    j["projector_rms_px"] = finite_or_null(o.assessment->projector_rms_px);
    j["camera_coverage"] = o.assessment->camera_coverage;
    j["projector_coverage"] = o.assessment->projector_coverage;
  }
  return j;
}

// The calibration scene's scripted poses through the daemon's own loop
}  // namespace

double RotationAngleDeg(const cv::Matx33d& a, const cv::Matx33d& b) {
  const cv::Matx33d d = a * b.t();
  const double c = std::clamp((d(0, 0) + d(1, 1) + d(2, 2) - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

// (AssessPose keeps a pose only if it adds something), with the defaults of
// `sltune calibrate` (its board, every scripted pose).
CalibrationRun CalibrateRig(const RigNames& names, int max_poses,
                            const devices::sim::Scene& scan_scene) {
  CalibrationRun run;
  const auto t0 = Clock::now();
  auto rig = Require(devices::CreateRig("sim:" + names.calib), names.calib);
  Require(rig->Acquire(kOwner), "acquire " + names.calib);
  const devices::RigDescription d = rig->Describe();
  devices::CalibrationLoopOptions options;
  run.poses_offered = std::min(d.scripted_poses, max_poses);
  for (int p = 0; p < run.poses_offered; ++p) options.poses.push_back(p);
  devices::CalibrationLoopCallbacks callbacks;
  auto pose_start = Clock::now();
  callbacks.pose = [&](const devices::PoseOutcome& o) {
    const int p = o.captured.scripted_pose;
    const std::string verdict = !o.captured.found ? "not found: " + o.reason
                                : o.accepted      ? "kept: " + o.reason
                                                  : "refused: " + o.reason;
    std::printf("[%s] calibration pose %d: %s (%d camera corners, %lld decoded pixels, %.1f s)\n",
                names.key.c_str(), p, verdict.c_str(), o.captured.camera_corners,
                o.captured.decoded_pixels, SecondsBetween(pose_start, Clock::now()));
    std::fflush(stdout);
    run.report["captured_poses"].push_back(PoseJson(o));
    run.poses_found += o.captured.found;
    run.poses_kept += o.accepted;
    if (!o.accepted) run.refused.push_back("pose " + std::to_string(p) + ": " + o.reason);
    pose_start = Clock::now();
  };
  const devices::CalibrationThroughRig calibrated =
      Require(devices::CalibrateThroughRig(*rig, kOwner, {}, options, callbacks),
              "calibrate " + names.calib);
  if (!calibrated.calibration) {
    std::cerr << "calibrate " << names.calib << ": only " << calibrated.poses.kept.size()
              << " poses kept, fewer than the fit needs\n";
    std::exit(1);
  }
  run.calibration = *calibrated.calibration;
  run.seconds = SecondsBetween(t0, Clock::now());
  const auto calib_scene = Require(devices::sim::SceneOf(*rig), "scene of " + names.calib);
  Require(rig->Release(kOwner), "release " + names.calib);

  // The truth is the scanned scene's (the calibration is used on it); the
  // calibration scene must have the same devices.
  run.truth = TruthGeometry(scan_scene);
  run.truth_matches_scan_rig = SameDevices(calib_scene, scan_scene);
  run.fitted = CalibratedGeometry(run.calibration);

  const scan::Calibration& c = run.calibration;
  json& j = run.report;
  j["scene"] = names.calib;
  j["seconds"] = run.seconds;
  j["truth"] = GeometryJson(run.truth);
  j["calibrated"] = GeometryJson(run.fitted);
  j["calibrated"]["camera"]["distortion"] = c.camera.distortion;
  j["calibrated"]["projector"]["distortion"] = c.projector.distortion;
  j["truth_devices_equal_scanned_scene"] = run.truth_matches_scan_rig;
  j["rms_px"] = {
      {"camera", c.camera.rms_px}, {"projector", c.projector.rms_px}, {"stereo", c.stereo_rms_px}};
  j["poses_offered"] = run.poses_offered;
  j["poses_found"] = run.poses_found;
  j["poses_kept"] = run.poses_kept;
  j["poses_used"] = c.poses_used;
  j["corners_used"] = c.corners_used;
  for (const scan::PoseReport& p : c.poses)
    j["calibrate_poses"].push_back(
        {{"corners", p.corners},
         {"camera_rms_px", std::isfinite(p.camera_rms_px) ? json(p.camera_rms_px) : json()},
         {"projector_rms_px",
          std::isfinite(p.projector_rms_px) ? json(p.projector_rms_px) : json()},
         {"used", p.used},
         {"dropped_because", p.dropped_because}});
  const Geometry& t = run.truth;
  const Geometry& f = run.fitted;
  auto rel = [](double a, double b) { return std::abs(a - b) / std::abs(b); };
  const double baseline_err_mm = 1000.0 * std::abs(cv::norm(f.T_cv) - cv::norm(t.T_cv));
  const double focal_err =
      std::max({rel(f.camera.fx, t.camera.fx), rel(f.camera.fy, t.camera.fy),
                rel(f.projector.fx, t.projector.fx), rel(f.projector.fy, t.projector.fy)});
  const double rms = std::max({c.camera.rms_px, c.projector.rms_px, c.stereo_rms_px});
  j["errors"] = {{"max_focal_relative", focal_err},
                 {"baseline_mm", baseline_err_mm},
                 {"position_mm", 1000.0 * cv::norm(f.position - t.position)},
                 {"T_mm", 1000.0 * cv::norm(f.T_cv - t.T_cv)},
                 {"rotation_deg", RotationAngleDeg(f.R_cv, t.R_cv)}};
  j["targets"] = {{"focal_within_0.5%", focal_err <= kFocalTargetFraction},
                  {"baseline_within_1mm", baseline_err_mm <= kBaselineTargetMm},
                  {"rms_under_0.3px", rms < kRmsTargetPx}};
  std::printf(
      "[%s] calibration: %d of %d poses used, %d corners, RMS %.3f / %.3f / %.3f px; focal error "
      "%.3f%%, baseline error %.3f mm, rotation error %.3f deg (%.0f s)\n",
      names.key.c_str(), c.poses_used, run.poses_offered, c.corners_used, c.camera.rms_px,
      c.projector.rms_px, c.stereo_rms_px, 100 * focal_err, baseline_err_mm,
      RotationAngleDeg(f.R_cv, t.R_cv), run.seconds);
  if (focal_err > kFocalTargetFraction || baseline_err_mm > kBaselineTargetMm ||
      rms >= kRmsTargetPx)
    std::printf(
        "[%s] WARNING: the calibration misses a target of issue 16 (focal 0.5%%, baseline 1 mm, "
        "RMS 0.3 px)\n",
        names.key.c_str());
  if (!run.truth_matches_scan_rig)
    std::printf(
        "[%s] WARNING: %s's devices differ from %s's: the calibration does not describe the "
        "scanned rig\n",
        names.key.c_str(), names.calib.c_str(), names.objects.c_str());
  return run;
}

}  // namespace sltune::scanning_report
