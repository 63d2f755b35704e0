// One scan through a rig (docs/scanning.md): the patterns captured through the
// rig with a black and a white frame, core::Decode on the pixels the
// projector lit (core::MeasureLit), core::RefineColumns and scan::Triangulate
// through a calibration, plus each pixel's mean intensity over the captures. The one
// home of that pipeline: the daemon's Scan and the doc generators
// (tools/scanning_report/) call it, so a page's numbers are the product's.
#pragma once

#include <string>
#include <vector>

#include "sltune/core/decode.h"
#include "sltune/core/imaging.h"
#include "sltune/core/lit_mask.h"
#include "sltune/core/status.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"

namespace sltune::devices {

struct ScanOptions {
  core::DecodeOptions decode;
  core::SubcolumnOptions subcolumn;
  scan::TriangulationOptions triangulation;
  // Which pixels count as lit (lit.enabled: two more captures, black and white).
  core::LitOptions lit;
  int camera_bits = 0;  // the camera's bit depth, for the noise's quantisation floor (0 = none)
  // Put before the errors of the capture (the rig's own), so that the caller's
  // messages name its rig, e.g. the daemon's `rig "sim:objects": `.
  std::string capture_error_prefix;
};

// Wall-clock seconds of each step.
struct ScanTimings {
  double capture_s = 0, decode_s = 0, refine_s = 0, triangulate_s = 0;
};

// What a scan gives, all row-major width x height (images: K such planes).
struct RigScan {
  int width = 0, height = 0, num_patterns = 0;
  std::vector<float> images;     // the captures, [k][y][x], in [0, 1]
  std::vector<float> column;     // the refined projector column, NaN = undecided
  std::vector<float> intensity;  // the mean of the K captures
  // With options.lit.enabled: the black and white frames and what they say
  // (else empty, and every pixel counts as lit).
  std::vector<float> black, white;
  core::LitMeasurement lit;
  scan::DepthMap depth;          // Triangulate's depth, points and counts (unlit included)
  ScanTimings timings;
};

// Scans with `patterns` (N = system.num_columns()) decoded by `decoder`,
// through `calibration`, whose camera must be the system's size. A pixel the
// lit mask refuses gets no column (NaN) and is counted unlit, not undecided.
// Errors: the capture's (after options.capture_error_prefix), and those of
// the lit mask, the decode, the refinement and the triangulation prefixed
// "lit: ", "decode: ", "sub-column refinement: " and "triangulation: ".
core::StatusOr<RigScan> ScanThroughRig(core::ImagingSystem& system,
                                       const core::PatternSet& patterns,
                                       const core::Decoder& decoder,
                                       const scan::Calibration& calibration,
                                       const ScanOptions& options = {});

// The mean over the K planes of `images` (K x plane values): each pixel's
// intensity in a scan's cloud.
std::vector<float> MeanIntensity(const std::vector<float>& images, int num_patterns,
                                 std::size_t plane);

// Refuses the pixels `lit` does not mark (column -1, score NaN): what a scan
// does between Decode and RefineColumns. lit.lit must be empty (no mask) or
// the map's size.
void KeepLitPixels(const core::LitMeasurement& lit, core::CorrespondenceMap* map);

}  // namespace sltune::devices
