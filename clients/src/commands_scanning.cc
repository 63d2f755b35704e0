// calibrate, scan: the CLI's 3D scanning (docs/calibration.md, docs/scanning.md).

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "printed.h"
#include "result_options.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/scan_files.h"
#include "sltune/client/spec.h"
#include "sltune/client/terminal.h"
#include "sltune/scan/board.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/limits.h"

namespace sltune::client {
namespace {

struct CalibrateOptions {
  std::string rig, output = "calibration.json";
  scan::BoardSpec board;      // its defaults: 9 x 6 inner corners, 0.03 m squares
  int poses = 0;             // live: how many; scripted: the first N (0 = all)
  double interval_s = -1;    // live poses this far apart, unattended (< 0: interactive)
  bool live = false;         // a virtual rig's scene as it stands, not its scripted poses
};

// "pose 3/10", or an interactive calibration's "pose 3" (each Enter is a call
// of one pose: `number` counts them, open-ended).
std::string PoseLabel(int pose, int poses, int number) {
  return number > 0 ? Printed("pose %d", number) : Printed("pose %d/%d", pose + 1, poses);
}

void PrintPose(const v1::CalibrationPose& pose, int poses, int number) {
  std::string where = pose.scripted_pose() >= 0 ? Printed(" (scripted pose %d)", pose.scripted_pose()) : "";
  std::printf("%s%s: %d/%d corners, %lld pixels decoded", PoseLabel(pose.pose(), poses, number).c_str(), where.c_str(),
              pose.corners(), pose.expected_corners(), static_cast<long long>(pose.decoded_pixels()));
  if (pose.camera_rms_px() > 0)
    std::printf(", reprojection %.3f px camera, %.3f px projector", pose.camera_rms_px(), pose.projector_rms_px());
  if (pose.camera_coverage() > 0)
    std::printf(", coverage %.0f%% camera, %.0f%% projector", 100 * pose.camera_coverage(),
                100 * pose.projector_coverage());
  std::printf(pose.accepted() ? ": kept\n" : ": refused (%s)\n", pose.reason().c_str());
  std::fflush(stdout);
}

void PrintProgress(const v1::CalibrationProgress& progress, int number) {
  if (progress.phase() == "move the board") {
    std::printf("move the board: pose %d/%d is captured in %.0f s\n", progress.pose() + 1, progress.poses(),
                progress.wait_s());
  } else if (progress.phase() == "calibrating") {
    std::printf("calibrating ...\n");
  } else if (isatty(STDOUT_FILENO)) {
    std::printf("\r\033[K%s: %s ...", PoseLabel(progress.pose(), progress.poses(), number).c_str(),
                progress.phase().c_str());
  }
  std::fflush(stdout);
}

// One Calibrate call: its events printed as they come, the poses it kept
// appended to `kept`, its result (if any) returned. `number` > 0: the
// interactive pose's number (the call has one pose).
std::optional<v1::CalibrationResult> RunCalibrate(Connection& connection, const v1::CalibrateRequest& request,
                                                  std::vector<v1::PoseCorners>* kept, bool json, int number = 0) {
  auto context = connection.NewContext(0);  // as long as the poses take
  auto reader = connection.stub().Calibrate(context.get(), request);
  v1::CalibrationEvent event;
  std::optional<v1::CalibrationResult> result;
  int poses = request.live_poses() > 0 ? request.live_poses() : request.scripted_poses_size();
  while (reader->Read(&event)) {
    if (json) {
      std::printf("%s\n", ToJson(event).c_str());
      std::fflush(stdout);
    }
    switch (event.event_case()) {
      case v1::CalibrationEvent::kProgress:
        poses = event.progress().poses();
        if (!json) PrintProgress(event.progress(), number);
        break;
      case v1::CalibrationEvent::kPose:
        if (!json) {
          if (isatty(STDOUT_FILENO)) std::printf("\r\033[K");
          PrintPose(event.pose(), poses, number);
        }
        if (event.pose().accepted()) kept->push_back(event.pose().corners_xy());
        break;
      case v1::CalibrationEvent::kResult: result = event.result(); break;
      default: break;
    }
  }
  connection.Check(reader->Finish(), "Calibrate on " + request.rig());
  return result;
}

void PrintCalibration(const v1::CalibrationResult& result, const std::string& output) {
  std::printf("calibrated from %d poses (%d corners): reprojection RMS %.3f px camera, %.3f px projector, %.3f px "
              "stereo; baseline %.2f mm\nwrote %s\n",
              result.poses_used(), result.corners_used(), result.camera_rms_px(), result.projector_rms_px(),
              result.stereo_rms_px(), 1000 * result.baseline_m(), output.c_str());
}

// "move the board, press Enter; q to finish": one Calibrate call per pose,
// with the poses kept so far, until the user says q (or stdin ends).
// `kept` gathers the poses kept (the caller's count when no calibration comes of them).
std::optional<v1::CalibrationResult> CalibrateInteractively(Connection& connection, v1::CalibrateRequest request,
                                                            std::vector<v1::PoseCorners>* kept, bool json) {
  std::optional<v1::CalibrationResult> result;
  for (int number = 1;; ++number) {
    std::fprintf(stderr, "%zu poses kept. Move the board, press Enter; q to finish: ", kept->size());
    std::string line;
    if (!std::getline(std::cin, line) || line == "q" || line == "Q") break;
    request.clear_prior_poses();
    for (const v1::PoseCorners& pose : *kept) *request.add_prior_poses() = pose;
    request.set_live_poses(1);
    auto latest = RunCalibrate(connection, request, kept, json, number);
    if (latest) result = latest;
  }
  return result;
}

}  // namespace

void PrintScanCounts(const v1::ScanCounts& counts) {
  const double pixels = static_cast<double>(std::max<long long>(1, counts.pixels()));
  auto share = [&](long long n) { return Printed("%lld (%.1f%%)", n, 100.0 * static_cast<double>(n) / pixels); };
  std::printf("%s", RenderTable({{"points", share(counts.points())},
                                 {"unlit (no projector light)", share(counts.unlit())},
                                 {"inconsistent (not its neighbours' column)", share(counts.inconsistent())},
                                 {"undecided", share(counts.undecided())},
                                 {"grazing", share(counts.grazing())},
                                 {"behind", share(counts.behind())},
                                 {"out of range", share(counts.out_of_range())},
                                 {"outside the projector", share(counts.outside_projector())},
                                 {"unconverged", share(counts.unconverged())}})
                        .c_str());
}

void PrintConsistency(double max_column_jump) {
  if (max_column_jump <= 0)
    std::printf("consistency check off: every decided column kept\n");
  else
    std::printf("consistency: a column more than %.2f columns from its neighbours' median refused\n",
                max_column_jump);
}

void PrintLitLevels(const v1::LitLevels& lit) {
  if (!lit.enabled()) {
    std::printf("lit check off: every pixel decided, lit or not\n");
    return;
  }
  std::printf("lit: white - black above %.4f (noise %.4f%s, lit contrast %.4f)\n", lit.threshold(), lit.noise(),
              lit.noise_measured() ? " measured" : " given", lit.contrast());
}

void AddScanCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  // ---- calibrate ----
  auto calibrate_options = std::make_shared<CalibrateOptions>();
  CLI::App* calibrate = app.add_subcommand(
      "calibrate",
      "calibrate a rig's camera and projector from a chessboard in several poses (docs/calibration.md): a virtual "
      "rig's scripted poses unattended, else interactively (move the board, press Enter; q to finish)");
  calibrate->add_option("rig", calibrate_options->rig, "the rig, e.g. sim:calib or v4l2:/dev/video0")->required();
  calibrate->add_option("-o,--output", calibrate_options->output, "calibration file to write (default calibration.json)");
  const core::IntRange corners = scan::kBoardInnerCornersRange;
  const scan::BoardSpec& board = calibrate_options->board;
  calibrate->add_option("--board", calibrate_options->board.inner_columns,
                        Printed("inner corners along the board's rows (default %d)", board.inner_columns))
      ->check(CLI::Range(corners.lo, corners.hi));
  calibrate->add_option("--board-rows", calibrate_options->board.inner_rows,
                        Printed("inner corners along its columns (default %d)", board.inner_rows))
      ->check(CLI::Range(corners.lo, corners.hi));
  calibrate->add_option("--square", calibrate_options->board.square_m, Printed("square side, metres (default %g)", board.square_m))
      ->check(CLI::Range(scan::kBoardSquareRange.lo, scan::kBoardSquareRange.hi));
  calibrate->add_option("--poses", calibrate_options->poses,
                        "scripted: the first N poses (default all); with --interval: N live poses")
      ->check(CLI::Range(0, 64));
  calibrate->add_option("--interval", calibrate_options->interval_s,
                        "unattended live poses this many seconds apart (someone moves the board), instead of Enter")
      ->check(CLI::Range(0.0, 600.0));
  calibrate->add_flag("--live", calibrate_options->live, "a virtual rig: capture its scene as it stands, not its script");
  calibrate->callback([globals, calibrate_options] {
    const CalibrateOptions& o = *calibrate_options;
    auto connection = globals->Connect();
    v1::RigInfo rig;
    {
      auto context = connection->NewContext(kUnaryTimeoutS);
      v1::GetRigRequest request;
      request.set_spec(o.rig);
      connection->Check(connection->stub().GetRig(context.get(), request, &rig), "GetRig " + o.rig);
    }
    if (!rig.supports_rows())
      throw CommandError(ExitCode::kInvalid, "rig " + o.rig + " cannot project patterns along rows, which calibration "
                                             "needs (docs/calibration.md)");
    v1::CalibrateRequest request;
    request.set_rig(o.rig);
    request.mutable_board()->set_inner_columns(o.board.inner_columns);
    request.mutable_board()->set_inner_rows(o.board.inner_rows);
    request.mutable_board()->set_square_m(o.board.square_m);
    std::vector<v1::PoseCorners> kept;
    std::optional<v1::CalibrationResult> result;
    if (rig.scripted_poses() > 0 && !o.live && o.interval_s < 0) {
      const int count = o.poses > 0 ? std::min(o.poses, rig.scripted_poses()) : rig.scripted_poses();
      for (int pose = 0; pose < count; ++pose) request.add_scripted_poses(pose);
      result = RunCalibrate(*connection, request, &kept, globals->json);
    } else if (o.interval_s >= 0) {
      request.set_live_poses(o.poses > 0 ? o.poses : 10);
      request.set_live_interval_s(o.interval_s);
      result = RunCalibrate(*connection, request, &kept, globals->json);
    } else {
      result = CalibrateInteractively(*connection, request, &kept, globals->json);
    }
    if (!result)
      throw CommandError(ExitCode::kInvalid, Printed("%zu poses kept: a calibration needs at least %d (docs/calibration.md)",
                                                     kept.size(), scan::CalibrationOptions{}.min_poses));
    WriteFile(o.output, result->calibration_json());
    if (!globals->json) PrintCalibration(*result, o.output);
  });

  // ---- scan ----
  struct ScanOptions {
    std::string rig, calibration, decoder, out = "scan";
    bool score = false, save_images = false;
    PatternChoice patterns;
    DecodeFlags decode;
    TriangulationFlags triangulation;
    LitFlags lit;
    ConsistencyFlags consistency;
  };
  auto scan_options = std::make_shared<ScanOptions>();
  CLI::App* scan = app.add_subcommand(
      "scan", "scan: K captures, decode, triangulate through a calibration; writes cloud.ply, depth.png, depth.npy, "
              "intrinsics.json and cloud.png (docs/scanning.md)");
  scan->add_option("rig", scan_options->rig, "the rig, e.g. sim:objects")->required();
  scan->add_option("--calibration", scan_options->calibration, "the calibration file (sltune calibrate)")
      ->required()
      ->check(CLI::ExistingFile);
  scan_options->patterns.AddOptions(scan);
  scan->add_option("--decoder", scan_options->decoder, DecoderHelp(false));
  scan->add_option("-o,--out", scan_options->out, "directory to write into (default scan)");
  scan->add_flag("--score", scan_options->score,
                 "a virtual rig: score the depth against the simulator's (median error, within 1 mm and 0.5%)");
  scan->add_flag("--save-images", scan_options->save_images,
                 "also write the K captures as capture_K.png (8-bit, or 16-bit with the camera's levels), and the "
                 "lit check's black.png and white.png, which `sltune decode --calibration` reads back");
  scan_options->decode.AddOptions(scan);
  scan_options->lit.AddOptions(scan);
  scan_options->consistency.AddOptions(scan);
  scan_options->triangulation.AddOptions(scan);
  scan->callback([globals, scan_options] {
    const ScanOptions& o = *scan_options;
    v1::ScanRequest request;
    request.set_rig(o.rig);
    *request.mutable_patterns() = o.patterns.ToProto();
    *request.mutable_decoder() = DecoderFrom(o.decoder, o.patterns, 0);
    *request.mutable_options() = o.decode.ToProto();
    request.set_calibration_json(ReadFile(o.calibration));
    *request.mutable_triangulation() = o.triangulation.ToProto();
    *request.mutable_lit() = o.lit.ToProto();
    *request.mutable_consistency() = o.consistency.ToProto();
    request.set_return_truth(o.score);
    request.set_return_images(o.save_images);
    auto connection = globals->Connect();
    const auto start = std::chrono::steady_clock::now();
    auto context = connection->NewContext(0);
    v1::ScanResponse response;
    connection->Check(connection->stub().Scan(context.get(), request, &response), "Scan on " + o.rig);
    std::vector<std::filesystem::path> written = WriteScanFiles(o.out, response.geometry(), response.intensity());
    const double total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    for (int i = 0; i < response.images_size(); ++i) {
      written.push_back(std::filesystem::path(o.out) / Printed("capture_%02d.png", i));
      WriteFile(written.back(), FrameToPng(response.images(i)));
    }
    if (response.has_black_image()) {
      for (const auto& [name, frame] : {std::pair{"black.png", &response.black_image()},
                                        std::pair{"white.png", &response.white_image()}}) {
        written.push_back(std::filesystem::path(o.out) / name);
        WriteFile(written.back(), FrameToPng(*frame));
      }
    }
    const scan::DepthScore score = o.score ? ScoreDepth(response.geometry().depth(), response.truth_depth()) : scan::DepthScore{};
    if (globals->json) {
      std::printf("{\"counts\": %s, \"num_patterns\": %d, \"decoder\": %s, \"capture_s\": %.4f, "
                  "\"decode_s\": %.4f, \"triangulate_s\": %.4f, \"capture_to_ply_s\": %.4f",
                  ToJson(response.geometry().counts()).c_str(), response.patterns().num_patterns(),
                  nlohmann::json(response.decoder().kind()).dump().c_str(), response.capture_s(), response.decode_s(),
                  response.triangulate_s(), total_s);
      std::printf(", \"lit\": %s, \"max_column_jump\": %.4f", ToJson(response.lit()).c_str(),
                  response.max_column_jump());
      if (o.score)
        std::printf(", \"score\": {\"valid_pixels\": %lld, \"scanned\": %lld, \"median_abs_error_mm\": %.4f, "
                    "\"within_1mm\": %.4f, \"within_half_percent\": %.4f, \"beyond_10mm\": %lld, "
                    "\"points_off_truth\": %lld}",
                    score.valid_pixels, score.scanned, score.median_abs_error_mm, score.within_1mm,
                    score.within_half_percent, score.beyond_10mm, score.points_off_truth);
      std::printf(", \"out\": \"%s\"}\n", o.out.c_str());
      return;
    }
    std::printf("scanned %s: K = %d, decoder %s; capture %.2f s, decode %.2f s, triangulate %.2f s, capture to "
                "written PLY %.2f s\n",
                o.rig.c_str(), response.patterns().num_patterns(), response.decoder().kind().c_str(),
                response.capture_s(), response.decode_s(), response.triangulate_s(), total_s);
    PrintLitLevels(response.lit());
    PrintConsistency(response.max_column_jump());
    PrintScanCounts(response.geometry().counts());
    if (o.score)
      std::printf("against the simulator's depth (%lld valid pixels, %lld scanned): median error %.2f mm, %.1f%% "
                  "within 1 mm, %.1f%% within 0.5%% of the depth, %lld more than 10 mm off; %lld points on pixels "
                  "the simulator marks not lit\n",
                  score.valid_pixels, score.scanned, score.median_abs_error_mm, 100 * score.within_1mm,
                  100 * score.within_half_percent, score.beyond_10mm, score.points_off_truth);
    for (const auto& path : written) std::printf("wrote %s\n", path.string().c_str());
  });
}

}  // namespace sltune::client
