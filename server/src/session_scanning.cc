// Calibrate and Scan: the rig's camera and projector calibrated from a
// chessboard, and depth from a pattern set through that calibration
// (rig_operations_impl.h; docs/calibration.md, docs/scanning.md).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

#include "rig_operations_impl.h"
#include "shown.h"
#include "sltune/core/decode.h"
#include "sltune/devices/calibration_capture.h"
#include "sltune/devices/frame_codec.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/calibration_json.h"
#include "sltune/scan/pose_plausibility.h"
#include "sltune/scan/triangulation.h"
#include "spec_convert.h"

namespace sltune::server {
namespace {

// Poses of one calibration, prior and new: more than any calibration needs
// (docs/calibration.md recommends 8-15) and a bound on the request.
constexpr int kMaxCalibrationPoses = 64;
constexpr double kMaxLiveIntervalS = 600;
// The client went away or the daemon stops: nobody reads the reason but the log.
constexpr const char* kCalibrationStopped = "calibration stopped: the client cancelled or the daemon is shutting down";

v1::CalibrationEvent ProgressEvent(int pose, int poses, std::string_view phase, double wait_s = 0) {
  v1::CalibrationEvent event;
  v1::CalibrationProgress* progress = event.mutable_progress();
  progress->set_pose(pose);
  progress->set_poses(poses);
  progress->set_phase(std::string(phase));
  progress->set_wait_s(wait_s);
  return event;
}

// The poses a Calibrate call captures: scripted indices, or live poses (-1).
core::StatusOr<std::vector<int>> PosesToCapture(const v1::CalibrateRequest& request, int scripted_poses) {
  if (request.live_poses() < 0 || request.live_poses() > kMaxCalibrationPoses)
    return core::InvalidArgument("live_poses must be in [0, " + std::to_string(kMaxCalibrationPoses) + "], got " +
                                 std::to_string(request.live_poses()));
  if (!(request.live_interval_s() >= 0 && request.live_interval_s() <= kMaxLiveIntervalS))
    return core::InvalidArgument("live_interval_s must be in [0, " + std::to_string(int(kMaxLiveIntervalS)) + "], got " +
                                 std::to_string(request.live_interval_s()));
  if (request.live_poses() > 0 && request.scripted_poses_size() > 0)
    return core::InvalidArgument("scripted_poses and live_poses exclude each other, got both");
  std::vector<int> poses;
  if (request.live_poses() > 0) return std::vector<int>(static_cast<std::size_t>(request.live_poses()), -1);
  if (scripted_poses == 0 && request.scripted_poses_size() > 0)
    return core::InvalidArgument(
        "scripted_poses must be empty: the rig has no scripted poses (only a virtual rig's "
        "scene scripts them; use live_poses), got " +
        std::to_string(request.scripted_poses_size()));
  if (request.scripted_poses_size() > kMaxCalibrationPoses)
    return core::InvalidArgument("scripted_poses: at most " + std::to_string(kMaxCalibrationPoses) + " poses, got " +
                                 std::to_string(request.scripted_poses_size()));
  for (int i = 0; i < request.scripted_poses_size(); ++i) {
    const int pose = request.scripted_poses(i);
    if (pose < 0 || pose >= scripted_poses)
      return core::InvalidArgument("scripted_poses[" + std::to_string(i) + "] must be in [0, " +
                                   std::to_string(scripted_poses - 1) + "] (the rig's scripted poses), got " +
                                   std::to_string(pose));
    poses.push_back(pose);
  }
  if (poses.empty()) {
    if (scripted_poses == 0)
      return core::InvalidArgument("live_poses must be in [1, " + std::to_string(kMaxCalibrationPoses) +
                                   "] for a rig without scripted poses, got 0");
    for (int pose = 0; pose < scripted_poses; ++pose) poses.push_back(pose);
  }
  return poses;
}

// Waits `seconds` for someone to move the board, in steps short enough to
// notice a cancelled call or a daemon that stops.
core::Status WaitForBoard(double seconds, const std::function<bool()>& stop) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (stop()) return core::FailedPrecondition(kCalibrationStopped);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return core::Status::Ok();
}

}  // namespace

// ---------------------------------------------------------------------------
// Calibrate

core::Status RigOperationsImpl::Calibrate(const v1::CalibrateRequest& request,
                                          const CalibrationSink& emit,
                                          const std::function<bool()>& cancelled) {
  const std::string& spec = request.rig();
  if (spec.empty()) return core::InvalidArgument("rig is required (e.g. sim:calib)");
  auto board = BoardOfRequest(request.board());
  if (!board.ok()) return board.status();
  const std::size_t corners = static_cast<std::size_t>(board->inner_columns) * board->inner_rows;
  std::vector<scan::PoseObservation> kept;
  for (int i = 0; i < request.prior_poses_size(); ++i) {
    const std::string field = "prior_poses[" + std::to_string(i) + "]";
    scan::PoseObservation pose;
    auto camera = PointsOf(request.prior_poses(i).camera(), corners, field + ".camera");
    if (!camera.ok()) return camera.status();
    auto projector = PointsOf(request.prior_poses(i).projector(), corners, field + ".projector");
    if (!projector.ok()) return projector.status();
    pose.camera = std::move(*camera);
    pose.projector = std::move(*projector);
    kept.push_back(std::move(pose));
  }

  auto held = lender_.Hold(spec, "calibrate");  // released and let go on every path out
  if (!held.ok()) return held.status();
  devices::Rig* rig = &held->rig();
  const std::string& owner = held->owner();
  const devices::RigDescription described = rig->Describe();
  auto poses = PosesToCapture(request, described.scripted_poses);
  if (!poses.ok()) return poses.status();
  const cv::Size camera_size(described.camera_width, described.camera_height);
  const cv::Size projector_size(described.projector_columns, described.projector_rows);
  // A client's poses are views of this rig, or the fit that trusts them is junk.
  SLTUNE_RETURN_IF_ERROR(
      scan::CheckPosesPlausible(kept, *board, camera_size, projector_size, "prior_poses"));
  if (kept.size() + poses->size() > static_cast<std::size_t>(kMaxCalibrationPoses))
    return core::InvalidArgument("prior_poses and the poses to capture: at most " + std::to_string(kMaxCalibrationPoses) +
                                 " together, got " + std::to_string(kept.size() + poses->size()));
  SLTUNE_RETURN_IF_ERROR(held->Acquire());

  auto stop = [&] { return lender_.cancelled() || cancelled(); };
  devices::CalibrationCaptureOptions capture;
  capture.board = *board;
  const int total = static_cast<int>(poses->size());
  for (int i = 0; i < total; ++i) {
    const int scripted = (*poses)[static_cast<std::size_t>(i)];
    if (scripted < 0 && i > 0 && request.live_interval_s() > 0) {
      emit(ProgressEvent(i, total, "move the board", request.live_interval_s()));
      SLTUNE_RETURN_IF_ERROR(WaitForBoard(request.live_interval_s(), stop));
    }
    auto captured = devices::CaptureCalibrationPose(*rig, owner, scripted, capture, [&](std::string_view phase) {
      if (stop()) return core::FailedPrecondition(kCalibrationStopped);
      emit(ProgressEvent(i, total, phase));
      return core::Status::Ok();
    });
    if (!captured.ok()) return WithPrefix(captured.status(), RigPrefix(spec));
    v1::CalibrationEvent event;
    v1::CalibrationPose* pose = event.mutable_pose();
    pose->set_pose(i);
    pose->set_scripted_pose(scripted);
    pose->set_corners(captured->camera_corners);
    pose->set_expected_corners(static_cast<int>(corners));
    pose->set_decoded_pixels(captured->decoded_pixels);
    if (!captured->found) {
      pose->set_accepted(false);
      pose->set_reason(captured->failure);
    } else {
      auto assessed = scan::AssessPose(kept, captured->observation, *board, camera_size, projector_size);
      if (!assessed.ok()) {
        pose->set_accepted(false);
        pose->set_reason(assessed.status().message());
      } else {
        auto finite_or_zero = [](double v) { return std::isfinite(v) ? v : 0.0; };
        pose->set_accepted(!assessed->adds_nothing);
        pose->set_reason(assessed->why);
        pose->set_camera_rms_px(finite_or_zero(assessed->camera_rms_px));
        pose->set_projector_rms_px(finite_or_zero(assessed->projector_rms_px));
        pose->set_camera_coverage(assessed->camera_coverage);
        pose->set_projector_coverage(assessed->projector_coverage);
        if (!assessed->adds_nothing) kept.push_back(captured->observation);
      }
      *pose->mutable_corners_xy() = CornersToProto(captured->observation);
    }
    emit(event);
  }
  held->Return();  // the rig is free while the calibration computes

  if (static_cast<int>(kept.size()) < scan::CalibrationOptions{}.min_poses) return core::Status::Ok();
  if (stop()) return core::FailedPrecondition(kCalibrationStopped);
  emit(ProgressEvent(total, total, "calibrating"));
  auto calibration = scan::Calibrate(kept, *board, camera_size, projector_size, scan::CalibrationOptions{});
  if (!calibration.ok()) return WithPrefix(calibration.status(), "calibration: ");
  v1::CalibrationEvent event;
  v1::CalibrationResult* result = event.mutable_result();
  result->set_calibration_json(scan::CalibrationToJson(*calibration));
  result->set_camera_rms_px(calibration->camera.rms_px);
  result->set_projector_rms_px(calibration->projector.rms_px);
  result->set_stereo_rms_px(calibration->stereo_rms_px);
  result->set_baseline_m(calibration->baseline_m());
  result->set_poses_used(calibration->poses_used);
  result->set_corners_used(calibration->corners_used);
  emit(event);
  return core::Status::Ok();
}

// ---------------------------------------------------------------------------
// Scan, and the triangulation Decode shares with it

core::StatusOr<v1::ScanGeometry> TriangulatedGeometry(const scan::Calibration& calibration,
                                                      const std::vector<float>& column, int width, int height,
                                                      const scan::TriangulationOptions& options) {
  if (calibration.camera.width != width || calibration.camera.height != height)
    return core::InvalidArgument("calibration_json is for a " + std::to_string(calibration.camera.width) + " x " +
                                 std::to_string(calibration.camera.height) + " camera, the images are " +
                                 std::to_string(width) + " x " + std::to_string(height));
  auto depth = scan::Triangulate(calibration, column, width, height, options);
  if (!depth.ok()) return WithPrefix(depth.status(), "triangulation: ");
  return ToProto(*depth, calibration, width, height);
}

core::StatusOr<v1::ScanResponse> RigOperationsImpl::Scan(const v1::ScanRequest& request) {
  const std::string& spec = request.rig();
  if (spec.empty()) return core::InvalidArgument("rig is required (e.g. sim:objects)");
  if (request.has_decoder())
    SLTUNE_RETURN_IF_ERROR(CheckDecoderRequest("decoder", request.decoder(), DecoderUse::kScan));
  if (request.calibration_json().empty()) return core::InvalidArgument("calibration_json is required (the calibration file)");
  auto calibration = CalibrationOfRequest(request.calibration_json());
  if (!calibration.ok()) return calibration.status();
  auto triangulation = TriangulationOfRequest(request.triangulation());
  if (!triangulation.ok()) return triangulation.status();

  auto held = lender_.Hold(spec, "scan");  // released and let go on every path out
  if (!held.ok()) return held.status();
  devices::Rig* rig = &held->rig();
  const std::string& owner = held->owner();
  const devices::RigDescription d = rig->Describe();
  if (calibration->projector.width != d.projector_columns || calibration->projector.height != d.projector_rows)
    return core::InvalidArgument("calibration_json is for a " + std::to_string(calibration->projector.width) + " x " +
                                 std::to_string(calibration->projector.height) + " projector; " + RigPrefix(spec) +
                                 "has " + std::to_string(d.projector_columns) + " x " + std::to_string(d.projector_rows));
  SLTUNE_RETURN_IF_ERROR(held->Acquire());
  devices::RigImagingSystem system(*rig, owner);
  const int n = system.num_columns(), width = system.width(), height = system.height();
  ResultSource results = Results();  // patterns and decoder of one session: one read
  auto patterns = ResolvePatterns(request.patterns(), n, results);
  if (!patterns.ok()) return patterns.status();
  const int k = patterns->patterns.num_patterns();
  v1::DecoderSource decoder_source = request.decoder();
  if (decoder_source.source_case() == v1::DecoderSource::SOURCE_NOT_SET) {
    if (request.patterns().source_case() == v1::PatternSource::kSession)
      *decoder_source.mutable_session() = request.patterns().session();
    else
      decoder_source.set_spec("zncc5");
  }
  auto decoder = ResolveDecoder(decoder_source, k, results);
  if (!decoder.ok()) return decoder.status();
  auto options = ResolveOptions(request.has_options(), request.options(), n);
  if (!options.ok()) return options.status();

  const auto capture_start = std::chrono::steady_clock::now();
  std::vector<float> images;
  SLTUNE_RETURN_IF_ERROR(WithPrefix(system.Capture(patterns->patterns, &images), RigPrefix(spec)));
  const auto decode_start = std::chrono::steady_clock::now();
  const core::ImageStack stack{k, height, width, images};
  auto map = core::Decode(*decoder, patterns->patterns, stack, *options);
  if (!map.ok()) return WithPrefix(map.status(), "decode: ");
  auto column = core::RefineColumns(*decoder, patterns->patterns, stack, *map, core::SubcolumnOptions{});
  if (!column.ok()) return WithPrefix(column.status(), "sub-column refinement: ");
  const auto triangulate_start = std::chrono::steady_clock::now();
  auto geometry = TriangulatedGeometry(*calibration, *column, width, height, *triangulation);
  if (!geometry.ok()) return geometry.status();
  const auto end = std::chrono::steady_clock::now();

  const std::size_t plane = static_cast<std::size_t>(width) * height;
  std::vector<float> intensity(plane, 0.0f);
  for (int i = 0; i < k; ++i)
    for (std::size_t p = 0; p < plane; ++p) intensity[p] += images[static_cast<std::size_t>(i) * plane + p] / k;

  v1::ScanResponse response;
  *response.mutable_geometry() = std::move(*geometry);
  *response.mutable_intensity() = ToImage(width, height, intensity);
  *response.mutable_column() = ToImage(width, height, *column);
  using Seconds = std::chrono::duration<double>;
  response.set_capture_s(Seconds(decode_start - capture_start).count());
  response.set_decode_s(Seconds(triangulate_start - decode_start).count());
  response.set_triangulate_s(Seconds(end - triangulate_start).count());
  v1::PatternSet projected = patterns->proto;
  projected.set_rig(spec);
  projected.set_decoder(decoder->spec().ToString());
  *response.mutable_patterns() = std::move(projected);
  *response.mutable_decoder() = ToProto(*decoder);
  if (request.return_images()) {
    for (int i = 0; i < k; ++i) {
      devices::CameraImage image;
      image.width = width;
      image.height = height;
      image.bit_depth = d.bit_depth;
      const auto first = images.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(i) * plane);
      image.pixels.assign(first, first + static_cast<std::ptrdiff_t>(plane));
      const devices::EncodedFrame encoded = devices::EncodeFrame(image);
      v1::Frame* frame = response.add_images();
      frame->set_width(encoded.width);
      frame->set_height(encoded.height);
      frame->set_bit_depth(encoded.bit_depth);
      frame->set_format(static_cast<v1::PixelFormat>(encoded.format));
      frame->set_data(encoded.data);
    }
  }
  if (request.return_truth()) {
    auto truth = devices::sim::TruthOf(*rig);
    if (!truth.ok())
      return core::InvalidArgument("return_truth needs a virtual rig; " + RigPrefix(spec) + "is not one");
    std::vector<float> truth_depth = truth->depth;
    for (std::size_t p = 0; p < plane; ++p)
      if (!truth->valid[p]) truth_depth[p] = std::numeric_limits<float>::quiet_NaN();
    *response.mutable_truth_depth() = ToImage(width, height, truth_depth);
  }
  return response;
}

}  // namespace sltune::server
