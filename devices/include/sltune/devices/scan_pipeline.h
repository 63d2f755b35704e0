// One scan through a rig (docs/scanning.md): the patterns captured through the
// rig, core::Decode, core::RefineColumns and scan::Triangulate through a
// calibration, plus each pixel's mean intensity over the captures. The one
// home of that pipeline: the daemon's Scan and the doc generators
// (tools/scanning_report/) call it, so a page's numbers are the product's.
#pragma once

#include <string>
#include <vector>

#include "sltune/core/decode.h"
#include "sltune/core/imaging.h"
#include "sltune/core/status.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"

namespace sltune::devices {

struct ScanOptions {
  core::DecodeOptions decode;
  core::SubcolumnOptions subcolumn;
  scan::TriangulationOptions triangulation;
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
  scan::DepthMap depth;          // Triangulate's depth, points and counts
  ScanTimings timings;
};

// Scans with `patterns` (N = system.num_columns()) decoded by `decoder`,
// through `calibration`, whose camera must be the system's size. Errors: the
// capture's (after options.capture_error_prefix), and those of the decode,
// the refinement and the triangulation prefixed "decode: ", "sub-column
// refinement: " and "triangulation: ".
core::StatusOr<RigScan> ScanThroughRig(core::ImagingSystem& system,
                                       const core::PatternSet& patterns,
                                       const core::Decoder& decoder,
                                       const scan::Calibration& calibration,
                                       const ScanOptions& options = {});

// The mean over the K planes of `images` (K x plane values): each pixel's
// intensity in a scan's cloud.
std::vector<float> MeanIntensity(const std::vector<float>& images, int num_patterns,
                                 std::size_t plane);

}  // namespace sltune::devices
