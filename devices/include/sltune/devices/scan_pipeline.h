// One scan through a rig (docs/scanning.md): the patterns captured through the
// rig with a black and a white frame, the pixels the projector lit
// (core::MeasureLit) decoded to sub-columns (core::DecodeColumns: a ZNCC
// decoder and its refinement, or a code's own decoder) and scan::Triangulate
// through a calibration, plus each pixel's texture. The one home of that
// pipeline: the daemon's Scan and the doc generators (tools/scanning_report/)
// call it, so a page's numbers are the product's.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "sltune/core/column_consistency.h"
#include "sltune/core/column_decoder.h"
#include "sltune/core/imaging.h"
#include "sltune/core/lit_mask.h"
#include "sltune/core/status.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"

namespace sltune::devices {

struct ScanOptions {
  // The decode's window and thresholds; with the lit check on, the own
  // decoders' contrast and modulation thresholds come from the measured
  // noise (core::OwnCodeThresholds with lit.noise_sigmas) instead of
  // decode.own's.
  core::ColumnDecodeOptions decode;
  scan::TriangulationOptions triangulation;
  // Which pixels count as lit (lit.enabled: two more captures, black and white).
  core::LitOptions lit;
  // The neighbourhood check of the decided columns (consistency.enabled);
  // its default jump is from the calibration (ColumnsPerCameraPixel).
  core::ConsistencyOptions consistency;
  int camera_bits = 0;  // the camera's bit depth, for the noise's quantisation floor (0 = none)
  // Put before the errors of the capture (the rig's own), so that the caller's
  // messages name its rig, e.g. the daemon's `rig "sim:objects": `.
  std::string capture_error_prefix;
};

// Wall-clock seconds of each step (decode_s: deciding and refining columns).
struct ScanTimings {
  double capture_s = 0, decode_s = 0, triangulate_s = 0;
};

// What a scan gives, all row-major width x height (images: K such planes).
struct RigScan {
  int width = 0, height = 0, num_patterns = 0;
  std::vector<float> images;     // the captures, [k][y][x], in [0, 1]
  // The refined projector column as decoded, NaN = undecided or not lit (the
  // neighbourhood check refuses columns for the triangulation only).
  std::vector<float> column;
  // The texture: the white frame where the lit check captured one (a lit,
  // pattern-free image of the scene), else the mean of the K captures.
  std::vector<float> intensity;
  // With options.lit.enabled: the black and white frames and what they say
  // (else empty, and every pixel counts as lit).
  std::vector<float> black, white;
  core::LitMeasurement lit;
  double max_column_jump = 0;    // the neighbourhood check's jump (0 = no check)
  scan::DepthMap depth;          // Triangulate's depth, points and counts (unlit included)
  ScanTimings timings;
};

// Scans with `patterns` (N = system.num_columns()) decoded by `decoder`,
// through `calibration`, whose camera must be the system's size. A pixel the
// lit mask refuses gets no column (NaN) and is counted unlit, not undecided;
// one the neighbourhood check refuses, inconsistent.
// Errors: the capture's (after options.capture_error_prefix), and those of
// the lit mask, the decode, the refinement, the neighbourhood check and the
// triangulation prefixed "lit: ", "decode: ", "sub-column refinement: ",
// "consistency: " and "triangulation: ".
core::StatusOr<RigScan> ScanThroughRig(core::ImagingSystem& system,
                                       const core::PatternSet& patterns,
                                       const core::ColumnDecoder& decoder,
                                       const scan::Calibration& calibration,
                                       const ScanOptions& options = {});

// The mean over the K planes of `images` (K x plane values).
std::vector<float> MeanIntensity(const std::vector<float>& images, int num_patterns,
                                 std::size_t plane);

// A scan's texture, the points' grey: its white frame when the lit check took
// one (non-empty), else the mean of its K captures.
std::vector<float> ScanTexture(const std::vector<float>& white, const std::vector<float>& images,
                               int num_patterns, std::size_t plane);

// Triangulate counts every NaN column undecided: moves the pixels the lit
// mask (`unlit`) and the neighbourhood check (`inconsistent`) refused into
// their own counts.
void CountRefusedPixels(long long unlit, long long inconsistent, scan::TriangulationCounts* counts);

// A rig's projector columns per camera pixel, as its calibration has it: the
// projector's fx over the camera's (the column step between neighbouring
// camera pixels on a surface facing both, at equal distance).
double ColumnsPerCameraPixel(const scan::Calibration& calibration);

// The neighbourhood check of a scan's columns (core::RefuseInconsistentColumns
// with options.JumpFor the calibration): refuses in `column`, counts the
// refused pixels inconsistent (not undecided) in `counts` when given, and
// returns the jump used (0 when options.enabled is false).
core::StatusOr<double> CheckColumnConsistency(const core::ConsistencyOptions& options,
                                              const scan::Calibration& calibration, int width, int height,
                                              std::span<float> column, long long* refused);

// The decode options of a scan whose lit check measured `lit`: `options`
// with the own decoders' thresholds set from lit.noise (see ScanOptions).
core::ColumnDecodeOptions LitDecodeOptions(const core::ColumnDecodeOptions& options,
                                           const core::LitOptions& lit_options,
                                           const core::LitMeasurement& lit);

}  // namespace sltune::devices
