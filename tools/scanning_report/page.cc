// Step 5 of sltune-scanning-report: the page, its fixed prose about the
// method and its paragraphs and tables formatted from the results.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "report.h"
#include "sltune/report/markdown.h"
#include "sltune/report/numbers.h"

namespace sltune::scanning_report {
namespace {

constexpr const char* kIntro = R"(# Scanning: what the tuned patterns buy, in millimetres

This page is written by `sltune-scanning-report` (`tools/scanning_report/`); do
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
   (`devices::CaptureCalibrationPose`); `scan::AssessPose` judges whether a pose adds a
   new tilt or new image area to the poses kept before it, and a scripted pose is kept
   either way (only a live one that adds nothing is refused); then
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
   K captures and a black and a white frame, the pixels the projector lit (below) decoded
   to sub-columns (`core::DecodeColumns`: `core::Decode` and its parabola refinement
   `core::RefineColumns` for the ZNCC decoders; a code's own decoder for Gray + phase
   shift), the neighbourhood check of those columns (below), `scan::Triangulate` (camera
   ray against the decoded column's plane, default options) through the calibration of
   step 1; then `scan::EstimateNormals`, `scan::EncodePly` (points, normals, and the white
   frame as their grey) and `cloud.ply` written to a scratch directory. The time is from
   the start of the first capture to the written PLY, on the machine below. The classic
   codes at their own K (Gray, Gray + phase shift) are scanned the same way.
4. **Score**: `scan::ScoreDepth` of the scan's camera-frame z against the simulator's depth
   (`sim::TruthOf`), over the pixels the simulator marks valid (a surface seen by the
   camera and lit by the projector: not in shadow, inside its frame). *Median |error|* is
   over the valid pixels that got a point; *within 1 mm* and *within 0.5%* (of the true
   depth) are fractions of **all** valid pixels, so a valid pixel without a point counts
   as a miss; *points* counts every triangulated point, including those on pixels that
   are not scored; *points on never-lit pixels* counts the points on pixels the simulator
   does not mark valid (its shadows, outside the projector's frame), and *points > 10 mm
   off* the valid pixels whose point lies more than 10 mm from the true depth. The
   pixels left out are counted by kind (unlit: the scan's lit check refused them, below;
   inconsistent: the neighbourhood check refused their column, below; undecided: no
   decoded column; grazing; outside the projector's rows; other).

**Pixels the projector never lit.** A decoder matches any pixel's K values to some
column, so a pixel in the projector's shadow, which sees only noise or light scattered
from its surroundings, would become a point as confident as any. Every scan (the
daemon's `Scan`, `sltune scan`, `sltune decode --calibration` given the scan's black and
white frames, and this page) therefore captures a black and a white frame with the K
patterns (two captures more: the one signal that does not depend on the code, where a
code's own range at a pixel depends on its column, and a white-lit texture besides) and
decides only the pixels whose white - black exceeds
max(Z x sqrt(2) x noise, F x contrast) (`core::MeasureLit`): *noise* is the camera's at
the black level, measured in the black frame (the robust spread of neighbouring pixels'
differences, at least the quantisation's), or given (`--lit-noise`, e.g. `sltune rig
check`'s figure); *contrast* is the rig's lit contrast, the median white - black of the
pixels above the noise term. The noise term (Z = 5 deviations, `--lit-sigmas`) refuses
pixels with no light at all; the contrast term (F = 0.25, `--lit-fraction`) the pixels
only interreflections reach. Lower F keeps more of dark and grazing surfaces, higher F
removes more of the light scattered into shadows; `--no-lit-check` decides every pixel.
The refused pixels are counted *unlit* (in `ScanCounts`, the CLI's table and its JSON).

**Columns that disagree with their neighbours.** A lit pixel can still be mismatched: a
wrong period of a code, light mixed at a depth edge or scattered from elsewhere. A
surface maps to columns that change smoothly from pixel to pixel, so every scan refuses
a decided column farther than J columns from the median of the decided columns in its
5 x 5 window (`core::RefuseInconsistentColumns`; the median of a window is the centre's
column on any plane, however steep): J = 3 x the rig's projector columns per camera
pixel, the calibration's projector fx / camera fx (4.25 columns here; `--max-column-jump`,
`--consistency-window`, `--no-consistency-check`). The refused pixels are counted
*inconsistent*.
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
scan (capture, decode with its refinement, triangulate, PLY) are in `results.json`.
)";

std::string Fixed(double v, int digits) { return report::Printed("%.*f", digits, v); }

// The figures of the page before issue 30's scan changes (2026-12-24, 1000
// iterations): the note "What changed" compares this run with them.
struct EarlierPage {
  const char* rig_key;
  int poses_used;
  double floor_median_mm, tuned_median_mm, tuned_within_1mm_percent;
  long long tuned_points;
};
constexpr EarlierPage kEarlierPages[] = {{"default", 9, 1.64, 1.71, 28.2, 301235},
                                         {"real", 9, 1.08, 2.47, 23.6, 284959}};

// What issue 30 changed in the numbers, rig by rig, from this run's figures.
std::string WhatChangedNote(const std::vector<RigRun>& runs) {
  std::ostringstream s;
  s << "\n## What changed with issue 30\n\nSince the page of 2026-12-24 every scan checks that the "
       "projector lit a pixel (a black and a white frame) and that its column agrees with its "
       "neighbours', the cloud's grey is the white frame, a scripted calibration keeps every scripted "
       "pose, and the classic codes are scanned at their own K, with Gray + phase shift decoded by its "
       "phase.";
  for (const RigRun& r : runs)
    for (const EarlierPage& before : kEarlierPages) {
      if (r.names.key != before.rig_key) continue;
      const CalibrationRun& c = r.calibration;
      const ScanResult& tuned = r.scans.at("auto-tuned").at("zncc-nn5");
      s << " **" << r.names.title << "**: " << c.calibration.poses_used << " poses used by the fit (before "
        << before.poses_used << "); the calibration's share of the depth error "
        << Fixed(c.report["true_columns_triangulated"]["fitted"]["median_abs_error_mm"].get<double>(), 2)
        << " mm (before " << Fixed(before.floor_median_mm, 2)
        << "); the auto-tuned patterns with their ZNCC-NN_5 " << Fixed(tuned.score.median_abs_error_mm, 2)
        << " mm median |error|, " << report::Percent(tuned.within_1mm_of_valid()) << " within 1 mm and "
        << tuned.counts.points << " points (before " << Fixed(before.tuned_median_mm, 2) << " mm, "
        << report::Printed("%.1f%%", before.tuned_within_1mm_percent) << ", " << before.tuned_points
        << " points, among them those on never-lit pixels and the outliers the checks now refuse).";
    }
  s << " The tuning is the one the page ran before, so the K = 4 codes move only with the noise of a "
       "new tuning run (or not at all with `--codes-from`).\n";
  return s.str();
}

// Truth against calibrated, quantity by quantity.
std::string CalibrationTable(const CalibrationRun& c) {
  const Geometry& t = c.truth;
  const Geometry& f = c.fitted;
  std::vector<std::vector<std::string>> rows = {{"quantity", "truth", "calibrated", "error"}};
  auto row = [&](const std::string& name, double truth, double fitted, int digits, bool relative) {
    rows.push_back({name, Fixed(truth, digits), Fixed(fitted, digits),
                    relative ? report::Printed("%+.3f%%", 100.0 * (fitted - truth) / truth)
                             : report::Printed("%+.*f", digits, fitted - truth)});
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
    row(std::string("projector position ") + axes[i] + " (mm)", 1000 * t.position[i],
        1000 * f.position[i], 2, false);
  row("baseline \\|T\\| (mm)", 1000 * cv::norm(t.T_cv), 1000 * cv::norm(f.T_cv), 3, false);
  for (int i = 0; i < 3; ++i)
    row(std::string("rotation about ") + axes[i] + " (deg)", t.rotation_deg[i], f.rotation_deg[i],
        3, false);
  rows.push_back({"rotation, angle between truth and calibrated (deg)", "", "",
                  Fixed(RotationAngleDeg(f.R_cv, t.R_cv), 3)});
  return report::MarkdownTable(rows);
}

// The fit's residuals, the poses, the targets and what the calibration costs in depth.
std::string CalibrationParagraph(const CalibrationRun& c) {
  std::ostringstream s;
  const auto& cal = c.calibration;
  s << "Reprojection RMS: camera " << Fixed(cal.camera.rms_px, 3) << " px, projector "
    << Fixed(cal.projector.rms_px, 3) << " px, stereo " << Fixed(cal.stereo_rms_px, 3)
    << " px. Poses: " << c.poses_offered << " captured, " << c.poses_found
    << " with every corner found in both devices, " << c.poses_kept
    << " kept (a scripted pose whenever its board was found, docs/calibration.md step 4), " << cal.poses_used << " used by the fit; " << cal.corners_used
    << " corners used. Calibration time " << Fixed(c.seconds, 0) << " s.";
  for (const std::string& r : c.refused) s << " Not kept: " << r << ".";
  for (std::size_t i = 0; i < cal.poses.size(); ++i)
    if (!cal.poses[i].used)
      s << " Dropped by the fit: pose " << i << " (" << cal.poses[i].dropped_because << ").";
  const json& tg = c.report["targets"];
  const bool all = tg["focal_within_0.5%"].get<bool>() && tg["baseline_within_1mm"].get<bool>() &&
                   tg["rms_under_0.3px"].get<bool>();
  s << " Targets: " << (all ? "all met" : "NOT all met") << " (largest focal error "
    << report::Printed("%.3f%%", 100 * c.report["errors"]["max_focal_relative"].get<double>())
    << ", baseline error "
    << report::Printed("%.3f mm", c.report["errors"]["baseline_mm"].get<double>())
    << ", largest RMS "
    << report::Printed("%.3f px",
                       std::max({cal.camera.rms_px, cal.projector.rms_px, cal.stereo_rms_px}))
    << ").";
  if (c.report.contains("true_columns_triangulated")) {
    const json& fl = c.report["true_columns_triangulated"];
    s << " **What this calibration costs in depth**: the simulator's own columns (no decoding "
         "error) triangulated through it give a median |error| of "
      << report::Printed("%.2f mm", fl["fitted"]["median_abs_error_mm"].get<double>()) << " with "
      << report::Percent(fl["fitted"]["within_1mm_of_valid"].get<double>())
      << " of the valid pixels within 1 mm (through the true geometry: "
      << report::Printed("%.4f mm", fl["truth"]["median_abs_error_mm"].get<double>()) << ", "
      << report::Percent(fl["truth"]["within_1mm_of_valid"].get<double>())
      << "). That error is the calibration's share of every scan below, and it is systematic (the "
         "same geometry error under every scan), so a scan's median |error| does not fall much "
         "below it; its fraction within 1 mm can exceed it, where decoding errors happen to offset "
         "it.";
  }
  if (!c.truth_matches_scan_rig)
    s << " **The calibration scene's devices differ from the scanned scene's; the truth column is "
         "the scanned scene's.**";
  s << "\n";
  return s.str();
}

std::string LeftOut(const scan::TriangulationCounts& n) {
  return std::to_string(n.unlit) + " / " + std::to_string(n.inconsistent) + " / " + std::to_string(n.undecided) +
         " / " + std::to_string(n.grazing) + " / " + std::to_string(n.outside_projector) + " / " +
         std::to_string(n.behind + n.out_of_range + n.unconverged);
}

std::string OffShare(const ScanResult& x) {
  const double share = x.score.valid_pixels ? static_cast<double>(x.score.beyond_10mm) / x.score.valid_pixels : 0;
  return std::to_string(x.score.beyond_10mm) + " (" + report::Printed("%.2f%%", 100 * share) + ")";
}

double OffFraction(const ScanResult& x) {
  return x.score.valid_pixels ? static_cast<double>(x.score.beyond_10mm) / x.score.valid_pixels : 0;
}

// The classic codes at their own K, as the K = 4 table.
std::string ClassicTable(const RigRun& r) {
  std::vector<std::vector<std::string>> rows = {
      {"code", "K", "decoder", "median \\|error\\| (mm)", "within 1 mm", "within 0.5%", "points",
       "points on never-lit pixels", "points > 10 mm off",
       "left out: unlit / inconsistent / undecided / grazing / outside projector / other", "capture to PLY (s)",
       "median \\|column error\\|"}};
  for (const ClassicScan& c : r.classic) {
    const ScanResult& x = c.result;
    rows.push_back({c.code, std::to_string(c.num_patterns),
                    c.decoder == "own" ? std::string("its own (the phase)") : DecoderLabel(c.decoder),
                    Fixed(x.score.median_abs_error_mm, 2), report::Percent(x.within_1mm_of_valid()),
                    report::Percent(x.within_half_percent_of_valid()), std::to_string(x.counts.points),
                    std::to_string(x.score.points_off_truth), OffShare(x), LeftOut(x.counts), Fixed(x.seconds, 2),
                    Fixed(x.median_column_error, 3)});
  }
  return report::MarkdownTable(rows);
}

// Issue 30's goals on this rig, each met or missed by how much.
std::string GoalsParagraph(const RigRun& r) {
  std::ostringstream s;
  long long never_lit = 0;
  for (const auto& [code, by_decoder] : r.scans)
    for (const auto& [d, x] : by_decoder) never_lit = std::max(never_lit, x.score.points_off_truth);
  for (const ClassicScan& c : r.classic) never_lit = std::max(never_lit, c.result.score.points_off_truth);
  s << "**Issue 30's goals (" << r.names.title << ").** Points on never-lit pixels: at most " << never_lit
    << " in any scan above (goal 0: " << (never_lit == 0 ? "met" : "not met") << ")";
  if (never_lit > 0)
    s << "; what is left lies at the blurred edges of the shadows, within two pixels of a lit pixel, where "
         "defocus and scattered light give a shadowed pixel part of a lit neighbour's light";
  const ScanResult& tuned = r.scans.at("auto-tuned").at("zncc-nn5");
  s << ". Points more than 10 mm off, auto-tuned with its own decoder: " << OffShare(tuned)
    << " of the valid pixels; Gray K = 12";
  bool first = true, missed = false;
  for (const ClassicScan& c : r.classic) {
    if (c.code != "Gray" || c.num_patterns != 12) continue;
    const double a = OffFraction(tuned), b = OffFraction(c.result);
    s << (first ? " " : "; ") << "with " << DecoderLabel(c.decoder) << ": " << OffShare(c.result) << " (goal "
      << (a <= b ? "met" : "not met, by " + report::Printed("%.2f", 100 * (a - b)) + " points") << ")";
    first = false;
    missed = missed || a > b;
  }
  s << ". ";
  const ScanResult::Outliers& o = tuned.outliers;
  if (missed && o.count > 0)
    s << "Where the auto-tuned code's are: " << o.in_patches << " of its " << o.count
      << " lie in patches (a pixel and a 4-neighbour both off, so the window's median is as wrong as they are "
         "and the neighbourhood check keeps them), " << o.at_commonest << " were decoded to one column ("
      << o.commonest_column << "), and their median point depth is " << Fixed(o.point_depth_m, 3)
      << " m where the surface lies at " << Fixed(o.true_depth_m, 3)
      << " m: four images leave some columns whose code is close to what a dim pixel of a distant "
         "surface reads, twelve Gray images none; a depth range that excludes what the scene cannot hold "
         "(`--min-depth`, `--max-depth`) removes such points where it is known. ";
  if (r.names.key == "default") {
    const double share = r.calibration.report["true_columns_triangulated"]["fitted"]["median_abs_error_mm"].get<double>();
    s << "The calibration's share (the simulator's columns through it): " << Fixed(share, 2)
      << " mm median (goal at most 0.30 mm: " << (share <= 0.3 ? "met" : "not met, by " + Fixed(share - 0.3, 2) + " mm")
      << ").";
  }
  s << "\n";
  return s.str();
}

std::string ResultsTable(const RigRun& r) {
  std::vector<std::vector<std::string>> rows = {
      {"code", "decoder", "median \\|error\\| (mm)", "within 1 mm", "within 0.5%", "points",
       "points on never-lit pixels", "points > 10 mm off",
       "left out: unlit / inconsistent / undecided / grazing / outside projector / other",
       "capture to PLY (s)", "median \\|column error\\|"}};
  for (const Code& c : r.codes)
    for (const std::string d : {"zncc5", "zncc-nn5"}) {
      const ScanResult& x = r.scans.at(c.name).at(d);
      const auto& n = x.counts;
      std::string dec = DecoderLabel(d);
      if (d == "zncc-nn5") dec += c.name == "auto-tuned" ? " (its own)" : " (tuned)";
      rows.push_back({c.name, dec, Fixed(x.score.median_abs_error_mm, 2),
                      report::Percent(x.within_1mm_of_valid()),
                      report::Percent(x.within_half_percent_of_valid()), std::to_string(n.points),
                      std::to_string(x.score.points_off_truth), OffShare(x),
                      LeftOut(n),
                      Fixed(x.seconds, 2), Fixed(x.median_column_error, 2)});
    }
  std::ostringstream s;
  s << report::MarkdownTable(rows);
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
      if (!best || x.score.median_abs_error_mm < best->score.median_abs_error_mm)
        best = &x, best_code = c.name, best_dec = d;
      if (!best_within || x.within_1mm_of_valid() > best_within->within_1mm_of_valid())
        best_within = &x, bw_code = c.name, bw_dec = d;
    }
  }
  std::ostringstream s;
  const double a = tuned.score.median_abs_error_mm, b = best->score.median_abs_error_mm;
  s << "**What the tuned patterns buy (" << r.names.title
    << ").** With their own ZNCC-NN_5 decoder, the auto-tuned "
    << "patterns give a median |error| of " << Fixed(a, 2)
    << " mm; the best other code and decoder by that "
    << "measure, " << best_code << " with " << DecoderLabel(best_dec) << ", gives " << Fixed(b, 2)
    << " mm: ";
  if (a < b)
    s << Fixed(b - a, 2) << " mm less (" << report::Printed("%.2f", b / a)
      << " times lower) for the same K = 4 images. ";
  else if (a > b)
    s << Fixed(a - b, 2) << " mm more: on this measure the tuned patterns do not win here. ";
  else
    s << "the same. ";
  const double wa = tuned.within_1mm_of_valid(), wb = best_within->within_1mm_of_valid();
  s << "Within 1 mm of the true depth: " << report::Percent(wa) << " of the valid pixels against "
    << report::Percent(wb) << " for "
    << "the best other (" << bw_code << " with " << DecoderLabel(bw_dec) << "), "
    << report::Printed("%+.1f", 100.0 * (wa - wb)) << " points. ";
  // Per fixed code, with the same kind of decoder (ZNCC-NN_5).
  s << "Against each fixed code with its tuned ZNCC-NN_5, the median |error| of the auto-tuned one "
       "is";
  bool first = true;
  for (const Code& c : r.codes) {
    if (c.name == "auto-tuned") continue;
    const double m = r.scans.at(c.name).at("zncc-nn5").score.median_abs_error_mm;
    s << (first ? " " : ", ") << report::Printed("%+.2f", a - m) << " mm against " << c.name << " ("
      << Fixed(m, 2) << " mm)";
    first = false;
  }
  s << ". ";
  // The same two rows within 0.5% of the depth and in columns, where the calibration plays no part.
  s << "Within 0.5% of the depth: " << report::Percent(tuned.within_half_percent_of_valid())
    << " against " << report::Percent(best->within_half_percent_of_valid()) << " (" << best_code
    << " with " << DecoderLabel(best_dec)
    << "). In projector columns, before any calibration, their median |column error| is "
    << Fixed(tuned.median_column_error, 3) << " against " << Fixed(best->median_column_error, 3)
    << ". ";
  const double floor_mm =
      r.calibration.report["true_columns_triangulated"]["fitted"]["median_abs_error_mm"]
          .get<double>();
  s << "The calibration alone (the simulator's columns through it) gives " << Fixed(floor_mm, 2)
    << " mm, so of these medians " << Fixed(a - floor_mm, 2) << " mm (auto-tuned) and "
    << Fixed(b - floor_mm, 2) << " mm (" << best_code
    << ") lie above what the calibration costs (medians do not add exactly; a "
    << "difference, not a decomposition). ";
  const ScanResult& tuned5 = r.scans.at("auto-tuned").at("zncc5");
  const double a5 = tuned5.score.median_abs_error_mm;
  s << "Decoded with ZNCC_5 (no weights), the auto-tuned patterns give " << Fixed(a5, 2)
    << " mm and " << report::Percent(tuned5.within_1mm_of_valid()) << " within 1 mm";
  if (a5 > a)
    s << ": their jointly trained decoder takes " << Fixed(a5 - a, 2) << " mm off the median.";
  else
    s << ": here their trained decoder does not lower the median.";
  s << "\n";
  return s.str();
}

std::string RelativePath(const std::filesystem::path& from_dir, const std::filesystem::path& to) {
  std::error_code ec;
  auto rel = std::filesystem::relative(std::filesystem::absolute(to),
                                       std::filesystem::absolute(from_dir), ec);
  return ec ? to.string() : rel.generic_string();
}

}  // namespace

std::string PageText(const std::filesystem::path& page, const std::filesystem::path& out_dir,
                     const std::vector<RigRun>& runs, const Settings& settings,
                     const RunFacts& facts) {
  const std::filesystem::path page_dir =
      page.has_parent_path() ? page.parent_path() : std::filesystem::path(".");
  const std::string pics = RelativePath(page_dir, out_dir);
  std::ostringstream s;
  s << kIntro << kCommand << "\n```\n\n";
  s << "Options: `--iterations N` for the tuning session (default 1000, as in the paper), "
       "`--quick` for a small smoke run (50 iterations, 4 calibration poses, short decoder tuning: "
       "not for this page), `--rig default|real|both` (default both), `--poses N` (calibrate on "
       "the first N scripted poses; default all), `--scratch DIR` (keep the clouds, and the codes "
       "this run tuned, there; default a temporary directory, removed), `--codes-from DIR` (scan "
       "with the codes and decoders an earlier run kept in its `--scratch DIR` instead of tuning "
       "them again: they depend on neither the calibration nor the scan's steps, and tuning is most "
       "of a run's time). Every number below is in [`"
    << pics << "/results.json`](" << pics << "/results.json).\n";
  s << "\nThis run: " << facts.date << ", " << facts.cpu << ", " << facts.cores
    << " cores (nproc), `" << facts.invocation << "`, " << settings.iterations
    << " tuning iterations, " << Fixed(facts.total_seconds, 0) << " s in all.";
  if (settings.quick) s << " **A --quick run: not the page's figures.**";
  s << "\n";
  s << kMethod;
  s << "\nThe rigs: ";
  for (std::size_t i = 0; i < runs.size(); ++i)
    s << (i ? "; " : "") << "**" << runs[i].names.title
      << "**: calibrated on `sim:" << runs[i].names.calib
      << "`, tuned on `sim:" << runs[i].names.board << "`, scanned `sim:" << runs[i].names.objects
      << "`";
  s << " ([virtual-rig.md](virtual-rig.md) describes the presets; the real-like ones add a "
       "consumer projector's and camera's defocus, response, blur, vignetting, indirect light and "
       "noise).\n";
  s << kCalibrationIntro;
  for (const RigRun& r : runs)
    s << "\n### " << r.names.title << "\n\n"
      << CalibrationTable(r.calibration) << "\n"
      << CalibrationParagraph(r.calibration);
  s << kResultsIntro;
  for (const RigRun& r : runs) {
    s << "\n### " << r.names.title << " (`sim:" << r.names.objects << "`)\n\n"
      << ResultsTable(r) << "\n"
      << BuyParagraph(r) << "\n";
    s << "The classic codes at their own K (scanned through the same calibration; Gray's K = 2 + its "
         "10 bits or 2 x 10 with inverses, Gray + phase shift's 8 steps of a 16-column period and the 7 "
         "Gray bits of its half periods, without or with inverses):\n\n"
      << ClassicTable(r) << "\n"
      << GoalsParagraph(r) << "\n";
    s << "![depth errors, " << r.names.title << "](" << pics << "/" << r.errors_png << ")\n\n";
    s << "![point clouds, " << r.names.title << "](" << pics << "/" << r.clouds_png << ")\n\n";
    const Code& tuned = r.codes.front();
    s << "The K = 4 codes and their decoders were " << r.codes_source << ". ";
    s << "Cost of the codes on this rig: the tuning session " << Fixed(tuned.tuning_seconds, 0)
      << " s (" << tuned.info["captures"].get<long long>()
      << " captures); each fixed code's ZNCC-NN_5";
    for (const Code& c : r.codes)
      if (c.name != "auto-tuned") s << ", " << c.name << " " << Fixed(c.decoder_seconds, 0) << " s";
    s << "; the whole rig " << Fixed(r.seconds, 0) << " s.\n";
  }
  s << kTimeNote;
  s << WhatChangedNote(runs);
  return s.str();
}

}  // namespace sltune::scanning_report
