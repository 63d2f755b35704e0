// sltune-scanning-report's parts (main.cc describes the program): the rigs and
// settings of a run, what each step measures, and the functions of the steps,
// the pictures and the page.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "sltune/core/decoder.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/depth_score.h"
#include "require.h"
#include "sltune/scan/triangulation.h"

namespace sltune::scanning_report {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

inline constexpr int kPatterns = 4;
inline constexpr double kErrorScaleMm = 10.0;  // the error maps' colour scale, 0..10 mm
inline constexpr const char* kOwner = "scanning-report";
inline constexpr const char* kCommand =
    "./build/bin/sltune-scanning-report --out docs/scanning --page docs/scanning.md";

inline double SecondsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

using tools::Require;

struct RigNames {
  std::string key;    // "default", "real"
  std::string title;  // for the page
  std::string calib, board, objects;
};

struct Settings {
  int iterations = 1000;          // the tuning session's
  int decoder_iterations = 1000;  // TuneDecoder's for the fixed codes
  int alacarte_iterations = 300;  // MakeAlaCarte's
  int max_poses = 1000;           // calibration poses used (all scripted ones unless --quick)
  bool quick = false;
  // --codes-from DIR: the codes and decoders an earlier run tuned (its
  // --scratch DIR's codes/), instead of tuning them again; empty = tune.
  std::filesystem::path codes_from;
};

// ---- geometry: the scene's truth in OpenCV's convention (calibration.cc) ----

struct DeviceGeometry {
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// A rig's geometry: both devices' intrinsics, the projector's centre in the
// camera frame and its projector-to-camera rotation (the scene file's terms).
struct Geometry {
  DeviceGeometry camera, projector;
  cv::Vec3d position;  // m
  std::array<double, 3> rotation_deg{};
  cv::Matx33d R_cv;  // OpenCV's: X_p = R X_c + T
  cv::Vec3d T_cv;
};

// The angle (degrees) of the rotation from b to a.
double RotationAngleDeg(const cv::Matx33d& a, const cv::Matx33d& b);

// ---- step 1: calibration through the rig (calibration.cc) ------------------

struct CalibrationRun {
  scan::Calibration calibration;
  int poses_offered = 0;
  int poses_found = 0;               // CaptureCalibrationPose found every corner
  int poses_kept = 0;                // and scan::AssessPose found that they add something
  std::vector<std::string> refused;  // "pose 3: why", for poses not found or not kept
  double seconds = 0;
  Geometry truth, fitted;
  bool truth_matches_scan_rig = true;  // the calibration scene's devices are the scanned scene's
  json report;
};

// The calibration scene's scripted poses (the first `max_poses`) through the
// daemon's own loop; the truth is `scan_scene`'s, the scene the calibration is used on.
CalibrationRun CalibrateRig(const RigNames& names, int max_poses,
                            const devices::sim::Scene& scan_scene);

// ---- steps 2 and 3: codes, decoders and scans (runs.cc) --------------------

struct Code {
  std::string name;  // "auto-tuned", "MPS16", ...
  std::string file;  // for file names
  core::PatternSet patterns;
  core::Decoder nn;            // ZNCC-NN_5: tuned for the frozen patterns, or the session's own
  double tuning_seconds = 0;   // the session's (auto-tuned) or the pattern generator's
  double decoder_seconds = 0;  // TuneDecoder's (0 for the auto-tuned, trained jointly)
  json info;
};

struct ScanResult {
  std::string code, decoder;  // decoder: "zncc5", "zncc-nn5"
  scan::DepthScore score;
  scan::TriangulationCounts counts;
  long long within_1mm = 0, within_half_percent = 0;  // counts over the scored pixels
  // The refined column against the simulator's (scored pixels with a decoded
  // column): separates the decoding's error from the triangulation's.
  double median_column_error = 0;
  double within_1_column = 0;  // fraction of the scored pixels (undecided = not within)
  double seconds = 0, capture_s = 0, decode_s = 0, triangulate_s = 0, ply_s = 0;
  long long ply_bytes = 0;
  // The points more than 10 mm off: where they are and what they were
  // decoded to, for the page's account of them (OutlierFacts in runs.cc).
  struct Outliers {
    long long count = 0;
    long long in_patches = 0;        // with a 4-neighbour that is one too
    double point_depth_m = 0, true_depth_m = 0;  // medians
    int commonest_column = -1;       // the decoded column most of them share (rounded)
    long long at_commonest = 0;
  } outliers;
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

// Scans by code name, then by decoder ("zncc5", "zncc-nn5").
using Scans = std::map<std::string, std::map<std::string, ScanResult>>;

// A classic code at its own K (issue 30): Gray with and without inverses,
// Gray + phase shift decoded by its phase, scanned like the K = 4 codes.
struct ClassicScan {
  std::string code;     // "Gray", "Gray + phase shift"
  int num_patterns = 0;
  std::string decoder;  // "zncc", "zncc5", "own"
  ScanResult result;
};

struct RigRun {
  RigNames names;
  CalibrationRun calibration;
  std::vector<Code> codes;  // auto-tuned first
  Scans scans;
  std::vector<ClassicScan> classic;
  std::string codes_source;  // "tuned in this run" or "from DIR (tuned DATE)"
  std::string errors_png, clouds_png;  // file names in the out dir
  double seconds = 0;
  json floor;  // the simulator's columns triangulated: "fitted" and "truth" calibrations
  json j;
};

// Steps 1 to 4 on one rig: its pictures written into `out_dir`, its clouds into `scratch`.
RigRun RunRig(const RigNames& names, const Settings& settings, const std::filesystem::path& out_dir,
              const std::filesystem::path& scratch);

// ---- the codes of a run, kept for a later one (code_cache.cc) ---------------

// Writes `code` into dir/codes/ (a run's scratch folder, for --codes-from).
void SaveCode(const std::filesystem::path& dir, const Code& code);
// The code SaveCode wrote as `file` into dir/codes/; ends the program saying
// why when it cannot.
Code LoadCode(const std::filesystem::path& dir, const std::string& file);

// ---- step 4: the pictures (figures.cc) -------------------------------------

// "ZNCC_5", "ZNCC_1", "ZNCC-NN_5" for "zncc5", "zncc", "zncc-nn5"; "its own" for "own".
std::string DecoderLabel(const std::string& decoder);
// Rows = codes, columns = decoders; each cell the |depth error| per pixel of a w x h scan.
void WriteErrorGrid(const std::filesystem::path& path, const std::string& title,
                    const std::vector<Code>& codes, const Scans& scans,
                    const std::vector<std::string>& decoders, int w, int h);
// The cloud previews of each code with ZNCC-NN_5, 2 x 2.
void WritePreviewGrid(const std::filesystem::path& path, const std::string& title,
                      const std::vector<Code>& codes, const Scans& scans);
// Writes `bytes` to `path`, or ends the program saying why not.
void WriteOrExit(const std::filesystem::path& path, const std::string& bytes);

// ---- step 5: the page (page.cc) --------------------------------------------

// The page's facts about this run.
struct RunFacts {
  std::string invocation, date, cpu;
  int cores = 0;
  double total_seconds = 0;
};

// The page's markdown: prose, tables and pictures (in `out_dir`) of the runs.
std::string PageText(const std::filesystem::path& page, const std::filesystem::path& out_dir,
                     const std::vector<RigRun>& runs, const Settings& settings,
                     const RunFacts& facts);

}  // namespace sltune::scanning_report
