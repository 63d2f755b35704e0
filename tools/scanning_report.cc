// sltune-scanning-report: regenerates docs/scanning.md and its pictures
// (issue 16, section 4): what the tuned patterns buy, in millimetres.
//
// For each rig (default: sim:calib, sim:board, sim:objects; real: their
// _real presets), in-process like sltune-fig9 (no daemon):
//  1. calibrates through the rig by the daemon's own loop
//     (devices::CalibrateThroughRig, as `sltune calibrate`): every scripted pose
//     of the calibration scene captured by devices::CaptureCalibrationPose
//     (lit image, Gray + phase shift along columns and rows, projector corners
//     by local homographies) and kept only if scan::AssessPose finds that it
//     adds something, then scan::Calibrate over the kept ones. Never the
//     simulator's geometry; that is only read afterwards to report the
//     calibration's error.
//  2. builds K = 4 codes: auto-tuned by optical SGD on the board (tol:0, with
//     its jointly trained ZNCC-NN_5), MPS16, Hamiltonian and a la carte, and
//     for each fixed code a ZNCC-NN_5 tuned on the board with the patterns
//     frozen, from the board's through-the-rig ground truth (as sltune-fig9);
//  3. scans the objects scene with every (code, decoder in {ZNCC_5,
//     ZNCC-NN_5}) by the daemon's own pipeline (devices::ScanThroughRig: K
//     captures, core::Decode, core::RefineColumns, scan::Triangulate through
//     the calibration of step 1), then scan::EncodePly and
//     cloud.ply written to a scratch directory, timed from the start of the
//     capture to the written file; scored by scan::ScoreDepth against the
//     simulator's depth over the pixels it marks valid;
//  4. draws the depth-error maps and the cloud previews (OpenCV only);
//  5. writes the page (prose below, figures formatted from the results) and
//     OUT/results.json with every number.
//
// Usage: sltune-scanning-report [--out DIR] [--page FILE] [--iterations N]
//                               [--quick] [--rig default|real|both]
//                               [--poses N] [--scratch DIR]
// --poses N: calibrate on the first N scripted poses only (default: all of
// them; --quick: 4). --scratch DIR: where the clouds are written (default: a
// temporary directory, removed at the end).
// The page's command: ./build/bin/sltune-scanning-report --out docs/scanning --page docs/scanning.md

#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sltune/core/alacarte.h"
#include "sltune/core/codes.h"
#include "sltune/core/decode.h"
#include "sltune/core/evaluation.h"
#include "sltune/core/float_environment.h"
#include "sltune/core/ground_truth.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/calibration_loop.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/scan_pipeline.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/depth_score.h"
#include "sltune/scan/scan_outputs.h"
#include "sltune/scan/triangulation.h"

namespace {

using namespace sltune;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr int kPatterns = 4;
constexpr double kErrorScaleMm = 10.0;  // the error maps' colour scale, 0..10 mm
constexpr const char* kOwner = "scanning-report";
constexpr const char* kCommand = "./build/bin/sltune-scanning-report --out docs/scanning --page docs/scanning.md";

// The calibration targets of issue 16, section 2.
constexpr double kFocalTargetFraction = 0.005;
constexpr double kBaselineTargetMm = 1.0;
constexpr double kRmsTargetPx = 0.3;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

template <typename T>
T Require(core::StatusOr<T> v, const std::string& what) {
  if (!v.ok()) {
    std::cerr << what << ": " << v.status().ToString() << "\n";
    std::exit(1);
  }
  return std::move(*v);
}

void Require(const core::Status& s, const std::string& what) {
  if (!s.ok()) {
    std::cerr << what << ": " << s.ToString() << "\n";
    std::exit(1);
  }
}

std::string Format(const char* fmt, auto... args) {
  char buf[512];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

std::string Percent(double fraction) { return Format("%.1f%%", 100.0 * fraction); }

struct RigNames {
  std::string key;    // "default", "real"
  std::string title;  // for the page
  std::string calib, board, objects;
};

// A rig acquired for the whole run, with its adapter.
struct RigHandle {
  std::unique_ptr<devices::Rig> rig;
  std::unique_ptr<devices::RigImagingSystem> system;
};

RigHandle OpenPreset(const std::string& name) {
  RigHandle h;
  h.rig = Require(devices::CreateRig("sim:" + name), name);
  Require(h.rig->Acquire(kOwner), "acquire " + name);
  h.system = std::make_unique<devices::RigImagingSystem>(*h.rig, kOwner);
  return h;
}

// ---- geometry: the scene's truth in OpenCV's convention --------------------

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

double RotationAngleDeg(const cv::Matx33d& a, const cv::Matx33d& b) {
  const cv::Matx33d d = a * b.t();
  const double c = std::clamp((d(0, 0) + d(1, 1) + d(2, 2) - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

struct DeviceGeometry {
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// A rig's geometry: both devices' intrinsics, the projector's centre in the
// camera frame and its projector-to-camera rotation (the scene file's terms).
struct Geometry {
  DeviceGeometry camera, projector;
  cv::Vec3d position;                // m
  std::array<double, 3> rotation_deg{};
  cv::Matx33d R_cv;                  // OpenCV's: X_p = R X_c + T
  cv::Vec3d T_cv;
};

Geometry TruthGeometry(const devices::sim::Scene& s) {
  Geometry g;
  g.camera = {s.camera.fx, s.camera.fy, s.camera.cx.value_or(0.5 * (s.camera.width - 1)),
              s.camera.cy.value_or(0.5 * (s.camera.height - 1))};
  g.projector = {s.projector.fx, s.projector.fy, s.projector.cx.value_or(0.5 * (s.projector.columns - 1)),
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
         x.camera.cy == y.camera.cy && x.projector.fx == y.projector.fx && x.projector.fy == y.projector.fy &&
         x.projector.cx == y.projector.cx && x.projector.cy == y.projector.cy && x.position == y.position &&
         x.rotation_deg == y.rotation_deg && a.camera.width == b.camera.width && a.camera.height == b.camera.height &&
         a.projector.columns == b.projector.columns && a.projector.rows == b.projector.rows;
}

// ---- step 1: calibration through the rig -----------------------------------

struct CalibrationRun {
  scan::Calibration calibration;
  int poses_offered = 0;
  int poses_found = 0;                // CaptureCalibrationPose found every corner
  int poses_kept = 0;                 // and scan::AssessPose found that they add something
  std::vector<std::string> refused;   // "pose 3: why", for poses not found or not kept
  double seconds = 0;
  Geometry truth, fitted;
  bool truth_matches_scan_rig = true;  // the calibration scene's devices are the scanned scene's
  json report;
};

json GeometryJson(const Geometry& g) {
  auto dev = [](const DeviceGeometry& d) { return json{{"fx", d.fx}, {"fy", d.fy}, {"cx", d.cx}, {"cy", d.cy}}; };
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
  json j = {{"pose", o.captured.scripted_pose}, {"found", o.captured.found}, {"failure", o.captured.failure},
            {"camera_corners", o.captured.camera_corners}, {"decoded_pixels", o.captured.decoded_pixels},
            {"accepted", o.accepted}, {"reason", o.reason}};
  if (o.assessment) {
    j["camera_rms_px"] = finite_or_null(o.assessment->camera_rms_px);
    j["projector_rms_px"] = finite_or_null(o.assessment->projector_rms_px);
    j["camera_coverage"] = o.assessment->camera_coverage;
    j["projector_coverage"] = o.assessment->projector_coverage;
  }
  return j;
}

// The calibration scene's scripted poses through the daemon's own loop
// (AssessPose keeps a pose only if it adds something), with the defaults of
// `sltune calibrate` (its board, every scripted pose).
CalibrationRun CalibrateRig(const RigNames& names, int max_poses, const devices::sim::Scene& scan_scene) {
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
    std::printf("[%s] calibration pose %d: %s (%d camera corners, %lld decoded pixels, %.1f s)\n", names.key.c_str(),
                p, verdict.c_str(), o.captured.camera_corners, o.captured.decoded_pixels,
                Seconds(pose_start, Clock::now()));
    std::fflush(stdout);
    run.report["captured_poses"].push_back(PoseJson(o));
    run.poses_found += o.captured.found;
    run.poses_kept += o.accepted;
    if (!o.accepted) run.refused.push_back("pose " + std::to_string(p) + ": " + o.reason);
    pose_start = Clock::now();
  };
  const devices::CalibrationThroughRig calibrated =
      Require(devices::CalibrateThroughRig(*rig, kOwner, {}, options, callbacks), "calibrate " + names.calib);
  if (!calibrated.calibration) {
    std::cerr << "calibrate " << names.calib << ": only " << calibrated.poses.kept.size()
              << " poses kept, fewer than the fit needs\n";
    std::exit(1);
  }
  run.calibration = *calibrated.calibration;
  run.seconds = Seconds(t0, Clock::now());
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
  j["rms_px"] = {{"camera", c.camera.rms_px}, {"projector", c.projector.rms_px}, {"stereo", c.stereo_rms_px}};
  j["poses_offered"] = run.poses_offered;
  j["poses_found"] = run.poses_found;
  j["poses_kept"] = run.poses_kept;
  j["poses_used"] = c.poses_used;
  j["corners_used"] = c.corners_used;
  for (const scan::PoseReport& p : c.poses)
    j["calibrate_poses"].push_back({{"corners", p.corners},
                                    {"camera_rms_px", std::isfinite(p.camera_rms_px) ? json(p.camera_rms_px) : json()},
                                    {"projector_rms_px",
                                     std::isfinite(p.projector_rms_px) ? json(p.projector_rms_px) : json()},
                                    {"used", p.used},
                                    {"dropped_because", p.dropped_because}});
  const Geometry& t = run.truth;
  const Geometry& f = run.fitted;
  auto rel = [](double a, double b) { return std::abs(a - b) / std::abs(b); };
  const double baseline_err_mm = 1000.0 * std::abs(cv::norm(f.T_cv) - cv::norm(t.T_cv));
  const double focal_err = std::max({rel(f.camera.fx, t.camera.fx), rel(f.camera.fy, t.camera.fy),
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
  std::printf("[%s] calibration: %d of %d poses used, %d corners, RMS %.3f / %.3f / %.3f px; focal error %.3f%%, "
              "baseline error %.3f mm, rotation error %.3f deg (%.0f s)\n",
              names.key.c_str(), c.poses_used, run.poses_offered, c.corners_used, c.camera.rms_px, c.projector.rms_px,
              c.stereo_rms_px, 100 * focal_err, baseline_err_mm, RotationAngleDeg(f.R_cv, t.R_cv), run.seconds);
  if (focal_err > kFocalTargetFraction || baseline_err_mm > kBaselineTargetMm || rms >= kRmsTargetPx)
    std::printf("[%s] WARNING: the calibration misses a target of issue 16 (focal 0.5%%, baseline 1 mm, RMS 0.3 px)\n",
                names.key.c_str());
  if (!run.truth_matches_scan_rig)
    std::printf("[%s] WARNING: %s's devices differ from %s's: the calibration does not describe the scanned rig\n",
                names.key.c_str(), names.calib.c_str(), names.objects.c_str());
  return run;
}

// ---- step 2: codes and decoders --------------------------------------------

struct Code {
  std::string name;   // "auto-tuned", "MPS16", ...
  std::string file;   // for file names
  core::PatternSet patterns;
  core::Decoder nn;   // ZNCC-NN_5: tuned for the frozen patterns, or the session's own
  double tuning_seconds = 0;      // the session's (auto-tuned) or the pattern generator's
  double decoder_seconds = 0;     // TuneDecoder's (0 for the auto-tuned, trained jointly)
  json info;
};

struct Settings {
  int iterations = 1000;          // the tuning session's
  int decoder_iterations = 1000;  // TuneDecoder's for the fixed codes
  int alacarte_iterations = 300;  // MakeAlaCarte's
  int max_poses = 1000;           // calibration poses used (all scripted ones unless --quick)
  bool quick = false;
};

Code TuneSession(RigHandle& board, const Settings& settings, const std::string& rig_key) {
  core::SessionSpec spec;  // the paper's settings (SessionSpec defaults), as sltune-fig9
  spec.penalty = "tol:0";
  spec.iterations = settings.iterations;
  spec.eval_interval = std::max(1, settings.iterations / 20);
  auto job = Require(core::TuningJob::Create(spec, *board.system), "tuning job");
  Code code;
  code.name = "auto-tuned";
  code.file = "autotuned";
  json curve = json::array();
  const int report_every = std::max(1, settings.iterations / 10);
  const auto t0 = Clock::now();
  job->SetCallback([&](const core::IterationReport& r) {
    if (r.has_metrics)
      curve.push_back({{"iteration", r.iteration}, {"heldout_exact", r.heldout.exact},
                       {"heldout_mean_abs_error", r.heldout.mean_abs_error}});
    if ((r.iteration + 1) % report_every == 0) {
      std::printf("[%s] tuning: iteration %d / %d, loss %.4f (%.0f s)\n", rig_key.c_str(), r.iteration + 1,
                  settings.iterations, r.loss, Seconds(t0, Clock::now()));
      std::fflush(stdout);
    }
  });
  Require(job->Run(), "tuning session");
  code.tuning_seconds = Seconds(t0, Clock::now());
  code.patterns = job->patterns();
  code.nn = job->decoder();
  code.info = {{"penalty", spec.penalty}, {"iterations", spec.iterations}, {"seconds", code.tuning_seconds},
               {"captures", job->captures()}, {"heldout_curve", curve}};
  return code;
}

// ---- step 3: one scan ------------------------------------------------------

struct ScanResult {
  std::string code, decoder;  // decoder: "zncc5", "zncc-nn5"
  scan::DepthScore score;
  scan::TriangulationCounts counts;
  long long within_1mm = 0, within_half_percent = 0;  // counts over the scored pixels
  // The refined column against the simulator's (scored pixels with a decoded
  // column): separates the decoding's error from the triangulation's.
  double median_column_error = 0;
  double within_1_column = 0;  // fraction of the scored pixels (undecided = not within)
  double seconds = 0, capture_s = 0, decode_s = 0, refine_s = 0, triangulate_s = 0, ply_s = 0;
  long long ply_bytes = 0;
  std::vector<float> error_mm;       // |depth - truth| (mm) where both exist, NaN otherwise
  std::vector<std::uint8_t> scored;  // 1 where the simulator marks the pixel valid
  std::string preview_png;           // RenderCloudPreview, for ZNCC-NN_5 only

  // Fractions of the scored (valid) pixels: a pixel without a point counts as
  // not within.
  double within_1mm_of_valid() const {
    return score.valid_pixels ? static_cast<double>(within_1mm) / score.valid_pixels : 0.0;
  }
  double within_half_percent_of_valid() const {
    return score.valid_pixels ? static_cast<double>(within_half_percent) / score.valid_pixels : 0.0;
  }
};

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

ScanResult Scan(RigHandle& objects, const scan::Calibration& calibration, const Code& code, const std::string& dec_name,
                const core::Decoder& decoder, const std::vector<float>& truth_depth,
                const std::vector<float>& truth_column, const std::filesystem::path& scratch, bool preview) {
  ScanResult r;
  r.code = code.name;
  r.decoder = dec_name;
  const std::filesystem::path dir = scratch / (code.file + "_" + dec_name);
  std::filesystem::create_directories(dir);

  const auto t0 = Clock::now();
  // The daemon's Scan pipeline with its default options.
  const devices::RigScan scanned =
      Require(devices::ScanThroughRig(*objects.system, code.patterns, decoder, calibration), "scan " + code.name);
  const auto t4 = Clock::now();
  const scan::DepthMap& depth = scanned.depth;
  const std::vector<float>& columns = scanned.column;
  const std::string ply = Require(scan::EncodePly(depth, scanned.intensity), "encode PLY");
  {
    std::ofstream out(dir / "cloud.ply", std::ios::binary | std::ios::trunc);
    out.write(ply.data(), static_cast<std::streamsize>(ply.size()));
    out.close();
    if (!out) {
      std::cerr << "cannot write " << (dir / "cloud.ply") << "\n";
      std::exit(1);
    }
  }
  const auto t5 = Clock::now();
  r.capture_s = scanned.timings.capture_s;
  r.decode_s = scanned.timings.decode_s;
  r.refine_s = scanned.timings.refine_s;
  r.triangulate_s = scanned.timings.triangulate_s;
  r.ply_s = Seconds(t4, t5);
  r.seconds = Seconds(t0, t5);
  r.ply_bytes = static_cast<long long>(ply.size());
  r.counts = depth.counts;

  r.score = scan::ScoreDepth(depth.depth_m, truth_depth);
  r.error_mm.assign(truth_depth.size(), std::numeric_limits<float>::quiet_NaN());
  r.scored.assign(truth_depth.size(), 0);
  for (std::size_t i = 0; i < truth_depth.size(); ++i) {
    const double t = truth_depth[i];
    if (!std::isfinite(t)) continue;
    r.scored[i] = 1;
    const double z = depth.depth_m[i];
    if (!std::isfinite(z)) continue;
    const double e = std::abs(z - t);
    r.error_mm[i] = static_cast<float>(1000.0 * e);
    r.within_1mm += e <= 1e-3;
    r.within_half_percent += e <= 0.005 * t;
  }
  {
    std::vector<double> column_errors;
    long long within = 0, scored = 0;
    for (std::size_t i = 0; i < truth_depth.size(); ++i) {
      if (!std::isfinite(truth_depth[i]) || !std::isfinite(truth_column[i])) continue;
      ++scored;
      if (!std::isfinite(columns[i])) continue;
      const double e = std::abs(static_cast<double>(columns[i]) - truth_column[i]);
      column_errors.push_back(e);
      within += e <= 1.0;
    }
    r.median_column_error = Median(std::move(column_errors));
    r.within_1_column = scored ? static_cast<double>(within) / scored : 0.0;
  }
  if (preview) r.preview_png = Require(scan::RenderCloudPreview(depth, {480, 360}), "preview");
  std::printf("  %-12s %-9s median |error| %7.3f mm, within 1 mm %5.1f%%, within 0.5%% %5.1f%% (of valid), "
              "%lld points, %.2f s; median |column error| %.2f, within 1 column %.1f%%\n",
              code.name.c_str(), dec_name.c_str(), r.score.median_abs_error_mm, 100 * r.within_1mm_of_valid(),
              100 * r.within_half_percent_of_valid(), r.counts.points, r.seconds, r.median_column_error,
              100 * r.within_1_column);
  std::fflush(stdout);
  return r;
}

json ScanJson(const ScanResult& r) {
  const auto& c = r.counts;
  return {{"median_abs_error_mm", r.score.median_abs_error_mm},
          {"valid_pixels", r.score.valid_pixels},
          {"scanned_valid_pixels", r.score.scanned},
          {"within_1mm_of_valid", r.within_1mm_of_valid()},
          {"within_half_percent_of_valid", r.within_half_percent_of_valid()},
          {"within_1mm_of_scanned", r.score.within_1mm},
          {"within_half_percent_of_scanned", r.score.within_half_percent},
          {"points", c.points},
          {"median_abs_column_error", std::isfinite(r.median_column_error) ? json(r.median_column_error) : json()},
          {"within_1_column_of_valid", r.within_1_column},
          {"counts", {{"decoded", c.decoded}, {"points", c.points}, {"undecided", c.undecided},
                      {"grazing", c.grazing}, {"behind", c.behind}, {"out_of_range", c.out_of_range},
                      {"outside_projector", c.outside_projector}, {"unconverged", c.unconverged}}},
          {"seconds_capture_to_ply", r.seconds},
          {"phase_seconds", {{"capture", r.capture_s}, {"decode", r.decode_s}, {"refine", r.refine_s},
                             {"triangulate", r.triangulate_s}, {"encode_and_write_ply", r.ply_s}}},
          {"ply_bytes", r.ply_bytes}};
}

// ---- step 4: pictures ------------------------------------------------------

const cv::Scalar kNoPoint(170, 170, 170);    // scored pixel without a point
const cv::Scalar kNotScored(60, 60, 60);     // pixel the simulator does not mark valid
const cv::Scalar kInk(0, 0, 0), kPaper(255, 255, 255);

cv::Vec3b ErrorColour(double mm) {
  const int level = static_cast<int>(std::lround(std::clamp(mm / kErrorScaleMm, 0.0, 1.0) * 255.0));
  cv::Mat one(1, 1, CV_8U, cv::Scalar(level)), out;
  cv::applyColorMap(one, out, cv::COLORMAP_TURBO);
  return out.at<cv::Vec3b>(0, 0);
}

cv::Mat ErrorImage(const ScanResult& r, int w, int h) {
  std::array<cv::Vec3b, 256> lut;
  for (int i = 0; i < 256; ++i) lut[i] = ErrorColour(kErrorScaleMm * i / 255.0);
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      cv::Vec3b& px = img.at<cv::Vec3b>(y, x);
      if (!r.scored[i]) {
        px = cv::Vec3b(60, 60, 60);
      } else if (!std::isfinite(r.error_mm[i])) {
        px = cv::Vec3b(170, 170, 170);
      } else {
        px = lut[static_cast<std::size_t>(std::lround(std::clamp(r.error_mm[i] / kErrorScaleMm, 0.0, 1.0) * 255.0))];
      }
    }
  return img;
}

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.5, cv::Scalar colour = kInk,
          int thickness = 1) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv::LINE_AA);
}

std::string DecoderLabel(const std::string& d) { return d == "zncc5" ? "ZNCC_5" : "ZNCC-NN_5"; }

// Rows = codes, columns = decoders; each cell the |depth error| per pixel.
void WriteErrorGrid(const std::string& path, const std::string& title, const std::vector<Code>& codes,
                    const std::map<std::string, std::map<std::string, ScanResult>>& scans,
                    const std::vector<std::string>& decoders, int w, int h) {
  const int cw = w / 2, ch = h / 2, left = 130, top = 60, gap = 8, bar_w = 130, bottom = 60, caption = 20;
  const int width = left + static_cast<int>(decoders.size()) * (cw + gap) + bar_w;
  const int height = top + static_cast<int>(codes.size()) * (ch + caption + gap) + bottom;
  cv::Mat img(height, width, CV_8UC3, kPaper);
  Text(img, title, {10, 24}, 0.6, kInk, 1);
  for (std::size_t c = 0; c < decoders.size(); ++c)
    Text(img, DecoderLabel(decoders[c]), {left + static_cast<int>(c) * (cw + gap) + cw / 2 - 40, top - 10}, 0.55);
  for (std::size_t r = 0; r < codes.size(); ++r) {
    const int y0 = top + static_cast<int>(r) * (ch + caption + gap);
    Text(img, codes[r].name, {8, y0 + ch / 2 + 5}, 0.55);
    for (std::size_t c = 0; c < decoders.size(); ++c) {
      const ScanResult& s = scans.at(codes[r].name).at(decoders[c]);
      cv::Mat cell;
      cv::resize(ErrorImage(s, w, h), cell, cv::Size(cw, ch), 0, 0, cv::INTER_AREA);
      const int x0 = left + static_cast<int>(c) * (cw + gap);
      cell.copyTo(img(cv::Rect(x0, y0, cw, ch)));
      Text(img,
           Format("median %.2f mm, %.0f%% within 1 mm", s.score.median_abs_error_mm, 100 * s.within_1mm_of_valid()),
           {x0 + 2, y0 + ch + 15}, 0.42);
    }
  }
  // The colour bar.
  const int bx = width - bar_w + 15, by = top, bh = static_cast<int>(codes.size()) * (ch + caption + gap) - gap - 40;
  for (int y = 0; y < bh; ++y) {
    const double mm = kErrorScaleMm * (1.0 - static_cast<double>(y) / (bh - 1));
    const cv::Vec3b col = ErrorColour(mm);
    cv::line(img, {bx, by + y}, {bx + 20, by + y}, cv::Scalar(col[0], col[1], col[2]));
  }
  cv::rectangle(img, {bx, by}, {bx + 20, by + bh - 1}, kInk);
  for (int t = 0; t <= 5; ++t) {
    const double mm = kErrorScaleMm * t / 5.0;
    const int y = by + static_cast<int>(std::lround((1.0 - mm / kErrorScaleMm) * (bh - 1)));
    cv::line(img, {bx + 20, y}, {bx + 25, y}, kInk);
    Text(img, t == 5 ? Format(">=%.0f mm", mm) : Format("%.0f", mm), {bx + 28, y + 5}, 0.42);
  }
  Text(img, "|error|", {bx - 5, by + bh + 18}, 0.42);
  // The greys.
  const int ly = height - bottom + 25;
  cv::rectangle(img, {left, ly - 12}, {left + 14, ly + 2}, kNoPoint, cv::FILLED);
  Text(img, "valid pixel, no point", {left + 20, ly}, 0.45);
  cv::rectangle(img, {left + 230, ly - 12}, {left + 244, ly + 2}, kNotScored, cv::FILLED);
  Text(img, "not scored (not lit or not seen)", {left + 250, ly}, 0.45);
  cv::imwrite(path, img, {cv::IMWRITE_PNG_COMPRESSION, 9});
}

// The cloud previews of each code with ZNCC-NN_5, 2 x 2.
void WritePreviewGrid(const std::string& path, const std::string& title, const std::vector<Code>& codes,
                      const std::map<std::string, std::map<std::string, ScanResult>>& scans) {
  std::vector<cv::Mat> tiles;
  for (const Code& c : codes) {
    const std::string& png = scans.at(c.name).at("zncc-nn5").preview_png;
    cv::Mat tile = cv::imdecode(cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
                                cv::IMREAD_COLOR);
    if (tile.empty()) tile = cv::Mat(360, 480, CV_8UC3, cv::Scalar(0, 0, 0));
    tiles.push_back(tile);
  }
  const int tw = tiles[0].cols, th = tiles[0].rows, label = 26, top = 36, gap = 6, per_row = 2;
  const int rows = (static_cast<int>(tiles.size()) + per_row - 1) / per_row;
  cv::Mat img(top + rows * (th + label + gap), per_row * (tw + gap) + gap, CV_8UC3, kPaper);
  Text(img, title, {gap, 24}, 0.6);
  for (std::size_t i = 0; i < tiles.size(); ++i) {
    const int x0 = gap + static_cast<int>(i % per_row) * (tw + gap);
    const int y0 = top + static_cast<int>(i / per_row) * (th + label + gap);
    Text(img, codes[i].name + " + ZNCC-NN_5", {x0, y0 + 18}, 0.5);
    cv::Mat resized;
    cv::resize(tiles[i], resized, cv::Size(tw, th));
    resized.copyTo(img(cv::Rect(x0, y0 + label, tw, th)));
  }
  cv::imwrite(path, img, {cv::IMWRITE_PNG_COMPRESSION, 9});
}

// ---- the machine -----------------------------------------------------------

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) {
        std::string v = line.substr(colon + 1);
        v.erase(0, v.find_first_not_of(" \t"));
        return v;
      }
    }
  return "unknown";
}

int Nproc() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0) return CPU_COUNT(&set);
  return static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN));
}

std::string UtcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M UTC", &tm);
  return buf;
}

// ---- one rig ---------------------------------------------------------------

struct RigRun {
  RigNames names;
  CalibrationRun calibration;
  std::vector<Code> codes;  // auto-tuned first
  std::map<std::string, std::map<std::string, ScanResult>> scans;
  std::string errors_png, clouds_png;  // file names in the out dir
  double seconds = 0;
  json floor;  // the simulator's columns triangulated: "fitted" and "truth" calibrations
  json j;
};

RigRun RunRig(const RigNames& names, const Settings& settings, const std::filesystem::path& out_dir,
              const std::filesystem::path& scratch) {
  RigRun run;
  run.names = names;
  const auto t0 = Clock::now();
  RigHandle objects = OpenPreset(names.objects);
  const auto objects_scene = Require(devices::sim::SceneOf(*objects.rig), "scene of " + names.objects);

  // 1. Calibration through the rig.
  run.calibration = CalibrateRig(names, settings.max_poses, objects_scene);

  // 2. The codes and their decoders, tuned on the board.
  RigHandle board = OpenPreset(names.board);
  const int n_cols = board.system->num_columns();
  const auto board_gt =
      Require(core::AcquireGroundTruth(*board.system, core::GroundTruthSpec::Default(n_cols)), "board ground truth");
  run.codes.push_back(TuneSession(board, settings, names.key));
  {
    auto t = Clock::now();
    Code mps{"MPS16", "mps16", Require(core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Mps16(n_cols)), "MPS16"),
             core::Decoder{}, 0, 0, {}};
    mps.tuning_seconds = Seconds(t, Clock::now());
    t = Clock::now();
    Code ham{"Hamiltonian", "hamiltonian", Require(core::MakeHamiltonian({n_cols, kPatterns}), "Hamiltonian"),
             core::Decoder{}, 0, 0, {}};
    ham.tuning_seconds = Seconds(t, Clock::now());
    core::AlaCarteSpec alc;
    alc.num_patterns = kPatterns;
    alc.num_columns = n_cols;
    alc.iterations = settings.alacarte_iterations;
    t = Clock::now();
    Code alacarte{"a la carte", "alacarte", Require(core::MakeAlaCarte(alc), "a la carte"), core::Decoder{}, 0, 0, {}};
    alacarte.tuning_seconds = Seconds(t, Clock::now());
    alacarte.info = {{"iterations", alc.iterations}};
    for (Code* c : {&mps, &ham, &alacarte}) {
      if (c->patterns.num_patterns() != kPatterns) {
        std::cerr << c->name << " has K = " << c->patterns.num_patterns() << ", not " << kPatterns << "\n";
        std::exit(1);
      }
      core::DecoderTuningSpec dts;  // ZNCC-NN_5, tol:0, the paper's RMSprop (as sltune-fig9)
      dts.iterations = settings.decoder_iterations;
      t = Clock::now();
      c->nn = Require(core::TuneDecoder(*board.system, c->patterns, board_gt.column, dts), "tune decoder " + c->name);
      c->decoder_seconds = Seconds(t, Clock::now());
      c->info["decoder_iterations"] = dts.iterations;
      c->info["decoder_seconds"] = c->decoder_seconds;
      std::printf("[%s] %s: ZNCC-NN_5 tuned in %.1f s\n", names.key.c_str(), c->name.c_str(), c->decoder_seconds);
      std::fflush(stdout);
      run.codes.push_back(std::move(*c));
    }
  }
  Require(board.rig->Release(kOwner), "release " + names.board);

  // 3. Scans of the objects scene.
  const auto truth = Require(devices::sim::ValidTruthOf(*objects.rig), "truth of " + names.objects);
  const std::vector<float>& truth_depth = truth.depth;
  const core::Decoder zncc5 = Require(core::Decoder::Create(Require(core::DecoderSpec::Parse("zncc5"), "zncc5"),
                                                            kPatterns), "zncc5");
  const std::vector<float>& truth_column = truth.column;
  // The floor the calibration sets: the simulator's own columns (no decoding
  // error) triangulated through the fitted calibration, and through the true
  // geometry (the triangulation's own error).
  {
    const int w = objects.system->width(), h = objects.system->height();
    const scan::Calibration truth_cal = devices::sim::TrueCalibration(objects_scene, run.calibration.calibration.board);
    for (const auto& [key, cal] : {std::pair<std::string, const scan::Calibration*>{"fitted", &run.calibration.calibration},
                                   std::pair<std::string, const scan::Calibration*>{"truth", &truth_cal}}) {
      const scan::DepthMap m = Require(scan::Triangulate(*cal, truth_column, w, h), "triangulate the true columns");
      const scan::DepthScore sc = scan::ScoreDepth(m.depth_m, truth_depth);
      long long within = 0;
      for (std::size_t i = 0; i < truth_depth.size(); ++i)
        within += std::isfinite(truth_depth[i]) && std::isfinite(m.depth_m[i]) &&
                  std::abs(m.depth_m[i] - truth_depth[i]) <= 1e-3;
      run.floor[key] = {{"median_abs_error_mm", sc.median_abs_error_mm}, {"scanned_valid_pixels", sc.scanned},
                        {"valid_pixels", sc.valid_pixels},
                        {"within_1mm_of_valid", sc.valid_pixels ? static_cast<double>(within) / sc.valid_pixels : 0.0}};
      std::printf("[%s] the simulator's columns through the %s calibration: median |error| %.3f mm, within 1 mm %.1f%%\n",
                  names.key.c_str(), key.c_str(), sc.median_abs_error_mm,
                  100.0 * run.floor[key]["within_1mm_of_valid"].get<double>());
    }
  }
  run.calibration.report["true_columns_triangulated"] = run.floor;
  std::printf("[%s] scanning %s\n", names.key.c_str(), names.objects.c_str());
  for (const Code& c : run.codes) {
    run.scans[c.name]["zncc5"] = Scan(objects, run.calibration.calibration, c, "zncc5", zncc5, truth_depth,
                                      truth_column, scratch / names.key, false);
    run.scans[c.name]["zncc-nn5"] = Scan(objects, run.calibration.calibration, c, "zncc-nn5", c.nn, truth_depth,
                                         truth_column, scratch / names.key, true);
  }
  Require(objects.rig->Release(kOwner), "release " + names.objects);

  // 4. Pictures.
  const int w = objects.system->width(), h = objects.system->height();
  run.errors_png = "errors_" + names.key + ".png";
  run.clouds_png = "clouds_" + names.key + ".png";
  WriteErrorGrid((out_dir / run.errors_png).string(),
                 "|depth error| on " + names.objects + " (calibrated through the rig; K = 4)", run.codes, run.scans,
                 {"zncc5", "zncc-nn5"}, w, h);
  WritePreviewGrid((out_dir / run.clouds_png).string(), "point clouds of " + names.objects + ", ZNCC-NN_5", run.codes,
                   run.scans);
  run.seconds = Seconds(t0, Clock::now());

  json& j = run.j;
  j["scenes"] = {{"calibration", names.calib}, {"tuning", names.board}, {"scanned", names.objects}};
  j["calibration"] = run.calibration.report;
  j["scored_pixels"] = run.scans.begin()->second.begin()->second.score.valid_pixels;
  j["board_ground_truth_valid_pixels"] = board_gt.valid_pixels;
  for (const Code& c : run.codes) {
    j["codes"][c.name] = c.info;
    j["codes"][c.name]["pattern_seconds"] = c.tuning_seconds;
    for (const auto& [d, s] : run.scans[c.name]) j["scans"][c.name][d] = ScanJson(s);
  }
  j["pictures"] = {{"depth_errors", run.errors_png}, {"clouds", run.clouds_png}};
  j["seconds"] = run.seconds;
  return run;
}

// ---- step 5: the page ------------------------------------------------------

constexpr const char* kIntro = R"(# Scanning: what the tuned patterns buy, in millimetres

This page is written by `sltune-scanning-report` (`tools/scanning_report.cc`); do
not edit it by hand. Regenerate it and its pictures (in `docs/scanning/`) with one command,
from the README's build:

```sh
)";

constexpr const char* kMethod = R"(
## What was measured, and how

Everything runs in one process on the virtual rig, through the ordinary `Rig` interface
(no daemon), for each rig below:

1. **Calibration through the rig, not from the simulator's truth.** The calibration scene
   (a 9 x 6 inner-corner chessboard of 3 cm squares at its scripted poses) is captured
   pose by pose by the loop `sltune calibrate` runs in the daemon
   (`devices::CalibrateThroughRig`; [calibration.md](calibration.md), "The procedure"): a
   lit image for the camera's corners, Gray + phase-shift codes along the projector's
   columns and along its rows, the projector's corners by local homographies
   (`devices::CaptureCalibrationPose`); a pose is kept only if `scan::AssessPose` finds
   that it adds a new tilt or new image area to the poses kept before it; then
   `scan::Calibrate` over the kept poses (OpenCV's `calibrateCamera` for each device, then
   `stereoCalibrate`). The simulator's geometry is
   read only afterwards, to report the calibration's error in the table below. The
   calibration scene has the same camera and projector as the scanned scene.
2. **Codes, K = 4 images each**: *auto-tuned*, optical SGD on the board scene with the
   paper's settings and a 0-tolerance penalty (`core::TuningJob`, as `sltune-fig9` runs
   it), which trains its own ZNCC-NN_5 decoder jointly with the patterns; *MPS16*,
   *Hamiltonian* and *a la carte* (model-based numerical SGD), built as in
   [results.md](results.md). Two decoders for each: ZNCC_5 without weights, and a
   ZNCC-NN_5 (for the fixed codes: weights tuned on the board with the patterns frozen,
   `core::TuneDecoder`, from the board's ground truth through the rig; for the
   auto-tuned code: its own). No optimiser sees the scanned scene.
3. **Scan** of the objects scene (shapes at 0.9-1.5 m with occlusions and shadows) with
   every code and decoder by the pipeline of the daemon's `Scan` (`devices::ScanThroughRig`):
   K captures, `core::Decode`, sub-column refinement (`core::RefineColumns`, default:
   parabola), `scan::Triangulate` (camera ray against the decoded column's plane, default
   options) through the calibration of step 1; then `scan::EncodePly` and `cloud.ply` written to a scratch directory. The time is from the
   start of the first capture to the written PLY, on the machine below.
4. **Score**: `scan::ScoreDepth` of the scan's camera-frame z against the simulator's depth
   (`sim::TruthOf`), over the pixels the simulator marks valid (a surface seen by the
   camera and lit by the projector: not in shadow, inside its frame). *Median |error|* is
   over the valid pixels that got a point; *within 1 mm* and *within 0.5%* (of the true
   depth) are fractions of **all** valid pixels, so a valid pixel without a point counts
   as a miss; *points* counts every triangulated point, including those on pixels that
   are not scored. The pixels left out by the triangulation are counted by kind
   (undecided: no decoded column; grazing; outside the projector's rows; other).
)";

constexpr const char* kCalibrationIntro = R"(
## Calibration

Truth: the scene file's camera and projector (projector position = the baseline vector
in the camera frame; rotation projector-to-camera, R = Rz Ry Rx, degrees). Calibrated:
`scan::Calibrate`'s file, with the projector's position = -R^T T and its rotation = R^T
in the same convention (R, T OpenCV's: X_p = R X_c + T). Targets (issue 16, section 2):
focal lengths within 0.5%, baseline within 1 mm, reprojection RMS under 0.3 px.
)";

constexpr const char* kResultsIntro = R"(
## Results

Each table: the objects scene scanned with each code and decoder (K = 4), through the
calibration above. *Left out* counts the camera pixels without a point by the
triangulation's reason (*other*: behind a device, out of the depth range, or Newton
unconverged; a grossly mis-decoded column mostly lands behind). The last column,
*median |column error|*, is the refined projector column against the simulator's, over
the valid pixels with a decoded column: the decoding's share of the error, before the
calibration's (one column is about 10 mm of depth at 1 m on these rigs: z^2 / (f_p b)
with f_p = 850 px and b = 0.12 m). At K = 4 the MPS16 code is fragile under noise
whatever the decoder ([codes.md](codes.md), "Accuracy under noise"; the paper's own
Fig. 9 has it at 137.6 columns of mean error on a real rig). Pictures: the |depth error| of every pixel, 0-10 mm (10 mm and more
the top colour), light grey where a valid pixel got no point, dark grey where the
pixel is not scored; and the point clouds of each code with ZNCC-NN_5
(`scan::RenderCloudPreview`: an oblique view, coloured by depth).
)";

constexpr const char* kTimeNote = R"(
Times are wall-clock on a shared machine while the rest of the run (and possibly other
work) competes for its cores; read them as the cost's order of magnitude. The parts of each
scan (capture, decode, refine, triangulate, PLY) are in `results.json`.
)";

std::string Fixed(double v, int digits) { return Format("%.*f", digits, v); }

// The figures of the page before issue 28 (2026-12-18, 1000 iterations), whose
// calibration kept every pose the capture found (no scan::AssessPose): the
// note "What changed" compares this run with them.
struct EarlierPage {
  const char* rig_key;
  int poses_used;
  double baseline_error_mm, max_focal_error_percent, floor_median_mm, tuned_median_mm, tuned_within_1mm_percent;
};
constexpr EarlierPage kEarlierPages[] = {{"default", 10, 0.004, 0.106, 1.59, 1.65, 29.9},
                                         {"real", 10, 0.073, 0.030, 1.04, 2.47, 23.6}};

// Since issue 28 the page calibrates and scans by the daemon's own functions;
// what that changed in the numbers, rig by rig, from this run's figures.
std::string WhatChangedNote(const std::vector<RigRun>& runs) {
  std::ostringstream s;
  s << "\n## What changed with issue 28\n\n"
       "Until issue 28 this page calibrated on every pose whose corners the capture found, while `sltune "
       "calibrate` keeps a pose only if `scan::AssessPose` finds that it adds something, so the page's claim to "
       "calibrate as `sltune calibrate` does was not true. Now both run one loop (`devices::CalibrateThroughRig`) "
       "and one scan pipeline (`devices::ScanThroughRig`), and the page's numbers are the product's. Against the "
       "page of 2026-12-18:";
  for (const RigRun& r : runs)
    for (const EarlierPage& before : kEarlierPages) {
      if (r.names.key != before.rig_key) continue;
      const CalibrationRun& c = r.calibration;
      const json& errors = c.report["errors"];
      const ScanResult& tuned = r.scans.at("auto-tuned").at("zncc-nn5");
      s << " **" << r.names.title << "**: " << c.poses_kept << " of " << c.poses_found << " found poses kept by "
        << "`scan::AssessPose`";
      if (c.poses_kept < c.poses_found) s << " (not kept: no new tilt or image area; listed above)";
      s << ", " << c.calibration.poses_used << " used by the fit (before: " << before.poses_used << "); baseline error "
        << Format("%.3f", errors["baseline_mm"].get<double>()) << " mm (before " << Format("%.3f", before.baseline_error_mm)
        << "), largest focal error " << Format("%.3f%%", 100 * errors["max_focal_relative"].get<double>())
        << " (before " << Format("%.3f%%", before.max_focal_error_percent) << "); the calibration's own share of "
        << "the depth error " << Fixed(c.report["true_columns_triangulated"]["fitted"]["median_abs_error_mm"].get<double>(), 2)
        << " mm (before " << Fixed(before.floor_median_mm, 2) << "); the auto-tuned patterns with their ZNCC-NN_5 "
        << Fixed(tuned.score.median_abs_error_mm, 2) << " mm median |error| and " << Percent(tuned.within_1mm_of_valid())
        << " within 1 mm (before " << Fixed(before.tuned_median_mm, 2) << " mm, "
        << Format("%.1f%%", before.tuned_within_1mm_percent) << ").";
    }
  s << " The scan's steps are the ones the page ran before, so its figures move only with the calibration, "
       "with anything else that changed in the product since that run, and with the times of a shared machine.\n";
  return s.str();
}

std::string CalibrationTable(const CalibrationRun& c) {
  std::ostringstream s;
  const Geometry& t = c.truth;
  const Geometry& f = c.fitted;
  s << "| quantity | truth | calibrated | error |\n|---|---|---|---|\n";
  auto row = [&](const std::string& name, double truth, double fitted, int digits, bool relative) {
    s << "| " << name << " | " << Fixed(truth, digits) << " | " << Fixed(fitted, digits) << " | ";
    if (relative)
      s << Format("%+.3f%%", 100.0 * (fitted - truth) / truth);
    else
      s << Format("%+.*f", digits, fitted - truth);
    s << " |\n";
  };
  row("camera fx (px)", t.camera.fx, f.camera.fx, 2, true);
  row("camera fy (px)", t.camera.fy, f.camera.fy, 2, true);
  row("camera cx (px)", t.camera.cx, f.camera.cx, 2, false);
  row("camera cy (px)", t.camera.cy, f.camera.cy, 2, false);
  row("projector fx (px)", t.projector.fx, f.projector.fx, 2, true);
  row("projector fy (px)", t.projector.fy, f.projector.fy, 2, true);
  row("projector cx (px)", t.projector.cx, f.projector.cx, 2, false);
  row("projector cy (px)", t.projector.cy, f.projector.cy, 2, false);
  const char* axes[] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i)
    row(std::string("projector position ") + axes[i] + " (mm)", 1000 * t.position[i], 1000 * f.position[i], 2, false);
  row("baseline \\|T\\| (mm)", 1000 * cv::norm(t.T_cv), 1000 * cv::norm(f.T_cv), 3, false);
  for (int i = 0; i < 3; ++i)
    row(std::string("rotation about ") + axes[i] + " (deg)", t.rotation_deg[i], f.rotation_deg[i], 3, false);
  s << "| rotation, angle between truth and calibrated (deg) | | | "
    << Fixed(RotationAngleDeg(f.R_cv, t.R_cv), 3) << " |\n";
  const auto& cal = c.calibration;
  s << "\nReprojection RMS: camera " << Fixed(cal.camera.rms_px, 3) << " px, projector "
    << Fixed(cal.projector.rms_px, 3) << " px, stereo " << Fixed(cal.stereo_rms_px, 3) << " px. Poses: "
    << c.poses_offered << " captured, " << c.poses_found << " with every corner found in both devices, "
    << c.poses_kept << " kept by `scan::AssessPose`, " << cal.poses_used << " used by the fit; " << cal.corners_used << " corners used. Calibration time "
    << Fixed(c.seconds, 0) << " s.";
  for (const std::string& r : c.refused) s << " Not kept: " << r << ".";
  for (std::size_t i = 0; i < cal.poses.size(); ++i)
    if (!cal.poses[i].used) s << " Dropped by the fit: pose " << i << " (" << cal.poses[i].dropped_because << ").";
  const json& tg = c.report["targets"];
  const bool all = tg["focal_within_0.5%"].get<bool>() && tg["baseline_within_1mm"].get<bool>() &&
                   tg["rms_under_0.3px"].get<bool>();
  s << " Targets: " << (all ? "all met" : "NOT all met") << " (largest focal error "
    << Format("%.3f%%", 100 * c.report["errors"]["max_focal_relative"].get<double>()) << ", baseline error "
    << Format("%.3f mm", c.report["errors"]["baseline_mm"].get<double>()) << ", largest RMS "
    << Format("%.3f px", std::max({cal.camera.rms_px, cal.projector.rms_px, cal.stereo_rms_px})) << ").";
  if (c.report.contains("true_columns_triangulated")) {
    const json& fl = c.report["true_columns_triangulated"];
    s << " **What this calibration costs in depth**: the simulator's own columns (no decoding error) triangulated "
         "through it give a median |error| of "
      << Format("%.2f mm", fl["fitted"]["median_abs_error_mm"].get<double>()) << " with "
      << Percent(fl["fitted"]["within_1mm_of_valid"].get<double>())
      << " of the valid pixels within 1 mm (through the true geometry: "
      << Format("%.4f mm", fl["truth"]["median_abs_error_mm"].get<double>()) << ", "
      << Percent(fl["truth"]["within_1mm_of_valid"].get<double>())
      << "). That error is the calibration's share of every scan below, and it is systematic (the same geometry "
         "error under every scan), so a scan's median |error| does not fall much below it; its fraction within 1 mm can exceed "
         "it, where decoding errors happen to offset it.";
  }
  if (!c.truth_matches_scan_rig)
    s << " **The calibration scene's devices differ from the scanned scene's; the truth column is the scanned "
         "scene's.**";
  s << "\n";
  return s.str();
}

std::string ResultsTable(const RigRun& r) {
  std::ostringstream s;
  s << "| code | decoder | median \\|error\\| (mm) | within 1 mm | within 0.5% | points | left out: undecided / "
       "grazing / outside projector / other | capture to PLY (s) | median \\|column error\\| |\n"
       "|---|---|---|---|---|---|---|---|---|\n";
  for (const Code& c : r.codes)
    for (const char* d : {"zncc5", "zncc-nn5"}) {
      const ScanResult& x = r.scans.at(c.name).at(d);
      const auto& n = x.counts;
      std::string dec = DecoderLabel(d);
      if (std::string(d) == "zncc-nn5") dec += c.name == "auto-tuned" ? " (its own)" : " (tuned)";
      s << "| " << c.name << " | " << dec << " | " << Fixed(x.score.median_abs_error_mm, 2) << " | "
        << Percent(x.within_1mm_of_valid()) << " | " << Percent(x.within_half_percent_of_valid()) << " | "
        << n.points << " | " << n.undecided << " / " << n.grazing << " / " << n.outside_projector << " / "
        << (n.behind + n.out_of_range + n.unconverged) << " | " << Fixed(x.seconds, 2) << " | "
        << Fixed(x.median_column_error, 2) << " |\n";
    }
  const ScanResult& any = r.scans.begin()->second.begin()->second;
  s << "\nScored pixels (valid in the simulator): " << any.score.valid_pixels << " of "
    << any.error_mm.size() << ".\n";
  return s.str();
}

// What the tuned patterns buy, computed from the table.
std::string BuyParagraph(const RigRun& r) {
  const ScanResult& tuned = r.scans.at("auto-tuned").at("zncc-nn5");
  const ScanResult* best = nullptr;
  std::string best_code, best_dec;
  const ScanResult* best_within = nullptr;
  std::string bw_code, bw_dec;
  for (const Code& c : r.codes) {
    if (c.name == "auto-tuned") continue;
    for (const char* d : {"zncc5", "zncc-nn5"}) {
      const ScanResult& x = r.scans.at(c.name).at(d);
      if (!best || x.score.median_abs_error_mm < best->score.median_abs_error_mm) best = &x, best_code = c.name, best_dec = d;
      if (!best_within || x.within_1mm_of_valid() > best_within->within_1mm_of_valid())
        best_within = &x, bw_code = c.name, bw_dec = d;
    }
  }
  std::ostringstream s;
  const double a = tuned.score.median_abs_error_mm, b = best->score.median_abs_error_mm;
  s << "**What the tuned patterns buy (" << r.names.title << ").** With their own ZNCC-NN_5 decoder, the auto-tuned "
    << "patterns give a median |error| of " << Fixed(a, 2) << " mm; the best other code and decoder by that "
    << "measure, " << best_code << " with " << DecoderLabel(best_dec) << ", gives " << Fixed(b, 2) << " mm: ";
  if (a < b)
    s << Fixed(b - a, 2) << " mm less (" << Format("%.2f", b / a) << " times lower) for the same K = 4 images. ";
  else if (a > b)
    s << Fixed(a - b, 2) << " mm more: on this measure the tuned patterns do not win here. ";
  else
    s << "the same. ";
  const double wa = tuned.within_1mm_of_valid(), wb = best_within->within_1mm_of_valid();
  s << "Within 1 mm of the true depth: " << Percent(wa) << " of the valid pixels against " << Percent(wb) << " for "
    << "the best other (" << bw_code << " with " << DecoderLabel(bw_dec) << "), "
    << Format("%+.1f", 100.0 * (wa - wb)) << " points. ";
  // Per fixed code, with the same kind of decoder (ZNCC-NN_5).
  s << "Against each fixed code with its tuned ZNCC-NN_5, the median |error| of the auto-tuned one is";
  bool first = true;
  for (const Code& c : r.codes) {
    if (c.name == "auto-tuned") continue;
    const double m = r.scans.at(c.name).at("zncc-nn5").score.median_abs_error_mm;
    s << (first ? " " : ", ") << Format("%+.2f", a - m) << " mm against " << c.name << " (" << Fixed(m, 2) << " mm)";
    first = false;
  }
  s << ". ";
  // The same two rows within 0.5% of the depth and in columns, where the calibration plays no part.
  s << "Within 0.5% of the depth: " << Percent(tuned.within_half_percent_of_valid()) << " against "
    << Percent(best->within_half_percent_of_valid()) << " (" << best_code << " with " << DecoderLabel(best_dec)
    << "). In projector columns, before any calibration, their median |column error| is "
    << Fixed(tuned.median_column_error, 3) << " against " << Fixed(best->median_column_error, 3) << ". ";
  const double floor_mm =
      r.calibration.report["true_columns_triangulated"]["fitted"]["median_abs_error_mm"].get<double>();
  s << "The calibration alone (the simulator's columns through it) gives " << Fixed(floor_mm, 2)
    << " mm, so of these medians " << Fixed(a - floor_mm, 2) << " mm (auto-tuned) and " << Fixed(b - floor_mm, 2)
    << " mm (" << best_code << ") lie above what the calibration costs (medians do not add exactly; a "
    << "difference, not a decomposition). ";
  const ScanResult& tuned5 = r.scans.at("auto-tuned").at("zncc5");
  const double a5 = tuned5.score.median_abs_error_mm;
  s << "Decoded with ZNCC_5 (no weights), the auto-tuned patterns give " << Fixed(a5, 2) << " mm and "
    << Percent(tuned5.within_1mm_of_valid()) << " within 1 mm";
  if (a5 > a)
    s << ": their jointly trained decoder takes " << Fixed(a5 - a, 2) << " mm off the median.";
  else
    s << ": here their trained decoder does not lower the median.";
  s << "\n";
  return s.str();
}

std::string RelativePath(const std::filesystem::path& from_dir, const std::filesystem::path& to) {
  std::error_code ec;
  auto rel = std::filesystem::relative(std::filesystem::absolute(to), std::filesystem::absolute(from_dir), ec);
  return ec ? to.string() : rel.generic_string();
}

void WritePage(const std::filesystem::path& page, const std::filesystem::path& out_dir, const std::vector<RigRun>& runs,
               const Settings& settings, const std::string& invocation, const std::string& date,
               const std::string& cpu, int nproc, double total_seconds) {
  const std::filesystem::path page_dir = page.has_parent_path() ? page.parent_path() : std::filesystem::path(".");
  const std::string pics = RelativePath(page_dir, out_dir);
  std::ostringstream s;
  s << kIntro << kCommand << "\n```\n\n";
  s << "Options: `--iterations N` for the tuning session (default 1000, as in the paper), `--quick` for a small "
       "smoke run (50 iterations, 4 calibration poses, short decoder tuning: not for this page), `--rig "
       "default|real|both` (default both), `--poses N` (calibrate on the first N scripted poses; default all), "
       "`--scratch DIR` (keep the clouds there; default a temporary directory, removed). Every number below is in [`"
    << pics << "/results.json`](" << pics << "/results.json).\n";
  s << "\nThis run: " << date << ", " << cpu << ", " << nproc << " cores (nproc), `" << invocation << "`, "
    << settings.iterations << " tuning iterations, " << Fixed(total_seconds, 0) << " s in all.";
  if (settings.quick) s << " **A --quick run: not the page's figures.**";
  s << "\n";
  s << kMethod;
  s << "\nThe rigs: ";
  for (std::size_t i = 0; i < runs.size(); ++i)
    s << (i ? "; " : "") << "**" << runs[i].names.title << "**: calibrated on `sim:" << runs[i].names.calib
      << "`, tuned on `sim:" << runs[i].names.board << "`, scanned `sim:" << runs[i].names.objects << "`";
  s << " ([virtual-rig.md](virtual-rig.md) describes the presets; the real-like ones add a consumer "
       "projector's and camera's defocus, response, blur, vignetting, indirect light and noise).\n";
  s << kCalibrationIntro;
  for (const RigRun& r : runs) s << "\n### " << r.names.title << "\n\n" << CalibrationTable(r.calibration);
  s << kResultsIntro;
  for (const RigRun& r : runs) {
    s << "\n### " << r.names.title << " (`sim:" << r.names.objects << "`)\n\n" << ResultsTable(r) << "\n"
      << BuyParagraph(r) << "\n";
    s << "![depth errors, " << r.names.title << "](" << pics << "/" << r.errors_png << ")\n\n";
    s << "![point clouds, " << r.names.title << "](" << pics << "/" << r.clouds_png << ")\n\n";
    const Code& tuned = r.codes.front();
    s << "Cost of the codes on this rig: the tuning session " << Fixed(tuned.tuning_seconds, 0) << " s ("
      << tuned.info["captures"].get<long long>() << " captures); each fixed code's ZNCC-NN_5";
    for (const Code& c : r.codes)
      if (c.name != "auto-tuned") s << ", " << c.name << " " << Fixed(c.decoder_seconds, 0) << " s";
    s << "; the whole rig " << Fixed(r.seconds, 0) << " s.\n";
  }
  s << kTimeNote;
  s << WhatChangedNote(runs);
  std::ofstream out(page, std::ios::trunc);
  out << s.str();
  if (!out) {
    std::cerr << "cannot write " << page << "\n";
    std::exit(1);
  }
}

void Usage() {
  std::cerr << "usage: sltune-scanning-report [--out DIR] [--page FILE] [--iterations N (1..100000)] [--quick] "
               "[--rig default|real|both] [--poses N] [--scratch DIR]\n";
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  Settings settings;
  std::string out_dir = "scanning-report-out", page, rig = "both", scratch_arg;
  bool iterations_given = false;
  int poses_arg = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--iterations") && i + 1 < argc) {
      settings.iterations = std::atoi(argv[++i]);
      iterations_given = true;
    } else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) {
      out_dir = argv[++i];
    } else if (!std::strcmp(argv[i], "--page") && i + 1 < argc) {
      page = argv[++i];
    } else if (!std::strcmp(argv[i], "--rig") && i + 1 < argc) {
      rig = argv[++i];
    } else if (!std::strcmp(argv[i], "--scratch") && i + 1 < argc) {
      scratch_arg = argv[++i];
    } else if (!std::strcmp(argv[i], "--poses") && i + 1 < argc) {
      poses_arg = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--quick")) {
      settings.quick = true;
    } else {
      Usage();
      return 2;
    }
  }
  if (rig != "default" && rig != "real" && rig != "both") {
    std::cerr << "--rig must be default, real or both, got " << rig << "\n";
    return 2;
  }
  if (settings.quick) {
    if (!iterations_given) settings.iterations = 50;
    settings.decoder_iterations = 50;
    settings.alacarte_iterations = 50;
    settings.max_poses = 4;
  }
  if (poses_arg != 0) {
    if (poses_arg < 3 || poses_arg > 1000) {
      std::cerr << "--poses must be in [3, 1000], got " << poses_arg << "\n";
      return 2;
    }
    settings.max_poses = poses_arg;
  }
  if (settings.iterations < 1 || settings.iterations > 100000) {
    std::cerr << "--iterations must be in [1, 100000], got " << settings.iterations << "\n";
    return 2;
  }
  if (page.empty()) page = (std::filesystem::path(out_dir) / "scanning.md").string();
  std::string invocation = "sltune-scanning-report";
  for (int i = 1; i < argc; ++i) invocation += std::string(" ") + argv[i];

  std::filesystem::create_directories(out_dir);
  if (std::filesystem::path(page).has_parent_path()) std::filesystem::create_directories(std::filesystem::path(page).parent_path());
  std::filesystem::path scratch;
  const bool own_scratch = scratch_arg.empty();
  if (own_scratch) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "sltune-scanning-report-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) {
      std::perror("mkdtemp");
      return 1;
    }
    scratch = tmpl;
  } else {
    scratch = scratch_arg;
    std::filesystem::create_directories(scratch);
  }

  const auto t_all = Clock::now();
  const std::string date = UtcNow(), cpu = CpuModel();
  const int nproc = Nproc();
  std::vector<RigNames> rigs;
  if (rig != "real") rigs.push_back({"default", "default rig", "calib", "board", "objects"});
  if (rig != "default") rigs.push_back({"real", "real-like rig", "calib_real", "board_real", "objects_real"});
  std::vector<RigRun> runs;
  json results;
  for (const RigNames& names : rigs) {
    runs.push_back(RunRig(names, settings, out_dir, scratch));
    results["rigs"][names.key] = runs.back().j;
  }
  const double total = Seconds(t_all, Clock::now());
  results["settings"] = {{"K", kPatterns},
                         {"penalty", "tol:0"},
                         {"iterations", settings.iterations},
                         {"decoder_iterations", settings.decoder_iterations},
                         {"alacarte_iterations", settings.alacarte_iterations},
                         {"max_calibration_poses", settings.max_poses},
                         {"quick", settings.quick},
                         {"error_map_scale_mm", kErrorScaleMm},
                         {"subcolumn", "parabola (core::SubcolumnOptions default)"},
                         {"triangulation", {{"min_cos_incidence", scan::TriangulationOptions{}.min_cos_incidence},
                                            {"newton_steps", scan::TriangulationOptions{}.newton_steps},
                                            {"min_depth_m", scan::TriangulationOptions{}.min_depth_m},
                                            {"max_depth_m", scan::TriangulationOptions{}.max_depth_m}}}};
  results["machine"] = {{"cpu", cpu}, {"nproc", nproc}};
  results["date"] = date;
  results["command"] = invocation;
  results["total_seconds"] = total;
  std::ofstream(std::filesystem::path(out_dir) / "results.json") << results.dump(2) << "\n";
  WritePage(page, out_dir, runs, settings, invocation, date, cpu, nproc, total);
  if (own_scratch) std::filesystem::remove_all(scratch);
  std::printf("\nwrote %s, %s/results.json and pictures (total %.0f s)\n", page.c_str(), out_dir.c_str(), total);
  return 0;
}
