#include "sltune/devices/scan_pipeline.h"

#include <chrono>

namespace sltune::devices {
namespace {

using ScanClock = std::chrono::steady_clock;

double ElapsedSeconds(ScanClock::time_point from, ScanClock::time_point to) {
  return std::chrono::duration<double>(to - from).count();
}

core::Status PrefixedStatus(const core::Status& status, const std::string& prefix) {
  return core::Status(status.code(), prefix + status.message());
}

// The black and white frames of the lit mask: one capture of two patterns.
core::Status CaptureLevels(core::ImagingSystem& system, std::vector<float>* black, std::vector<float>* white) {
  core::PatternSet levels(2, system.num_columns(), 0.0f);
  for (int c = 0; c < system.num_columns(); ++c) levels.at(1, c) = 1.0f;
  std::vector<float> frames;
  SLTUNE_RETURN_IF_ERROR(system.Capture(levels, &frames));
  const std::size_t plane = static_cast<std::size_t>(system.width()) * system.height();
  black->assign(frames.begin(), frames.begin() + static_cast<std::ptrdiff_t>(plane));
  white->assign(frames.begin() + static_cast<std::ptrdiff_t>(plane), frames.end());
  return core::Status::Ok();
}

}  // namespace

double ColumnsPerCameraPixel(const scan::Calibration& calibration) {
  return calibration.projector.fx() / calibration.camera.fx();
}

core::StatusOr<double> CheckColumnConsistency(const core::ConsistencyOptions& options,
                                              const scan::Calibration& calibration, int width, int height,
                                              std::span<float> column, long long* refused) {
  *refused = 0;
  if (!options.enabled) return 0.0;
  if (core::Status s = options.Check(); !s.ok()) return PrefixedStatus(s, "consistency: ");
  const double jump = options.JumpFor(ColumnsPerCameraPixel(calibration));
  auto count = core::RefuseInconsistentColumns(column, width, height, options.window, jump);
  if (!count.ok()) return PrefixedStatus(count.status(), "consistency: ");
  *refused = *count;
  return jump;
}

std::vector<float> ScanTexture(const std::vector<float>& white, const std::vector<float>& images,
                               int num_patterns, std::size_t plane) {
  return white.empty() ? MeanIntensity(images, num_patterns, plane) : white;
}

void CountRefusedPixels(long long unlit, long long inconsistent, scan::TriangulationCounts* counts) {
  counts->unlit = unlit;
  counts->inconsistent = inconsistent;
  counts->undecided -= unlit + inconsistent;
}

core::ColumnDecodeOptions LitDecodeOptions(const core::ColumnDecodeOptions& options,
                                           const core::LitOptions& lit_options,
                                           const core::LitMeasurement& lit) {
  core::ColumnDecodeOptions out = options;
  out.own = core::OwnCodeThresholds(lit.noise, lit_options.noise_sigmas, options.own);
  return out;
}

std::vector<float> MeanIntensity(const std::vector<float>& images, int num_patterns,
                                 std::size_t plane) {
  std::vector<float> intensity(plane, 0.0f);
  for (int i = 0; i < num_patterns; ++i)
    for (std::size_t p = 0; p < plane; ++p)
      intensity[p] += images[static_cast<std::size_t>(i) * plane + p] / num_patterns;
  return intensity;
}

core::StatusOr<RigScan> ScanThroughRig(core::ImagingSystem& system,
                                       const core::PatternSet& patterns,
                                       const core::ColumnDecoder& decoder,
                                       const scan::Calibration& calibration,
                                       const ScanOptions& options) {
  RigScan out;
  out.width = system.width();
  out.height = system.height();
  out.num_patterns = patterns.num_patterns();
  if (options.lit.enabled) SLTUNE_RETURN_IF_ERROR(options.lit.Check());  // before any capture
  if (options.consistency.enabled)
    if (core::Status s = options.consistency.Check(); !s.ok()) return PrefixedStatus(s, "consistency: ");
  if (core::Status s = options.decode.Check(patterns.num_columns()); !s.ok())
    return PrefixedStatus(s, "decode: ");  // before any capture too
  const auto capture_start = ScanClock::now();
  if (core::Status s = system.Capture(patterns, &out.images); !s.ok())
    return PrefixedStatus(s, options.capture_error_prefix);
  if (options.lit.enabled) {
    if (core::Status s = CaptureLevels(system, &out.black, &out.white); !s.ok())
      return PrefixedStatus(s, options.capture_error_prefix);
  }
  const auto decode_start = ScanClock::now();
  core::ColumnDecodeOptions decode = options.decode;
  if (options.lit.enabled) {
    auto lit = core::MeasureLit(out.black, out.white, out.width, out.height, options.camera_bits, options.lit);
    if (!lit.ok()) return PrefixedStatus(lit.status(), "lit: ");
    out.lit = std::move(*lit);
    decode = LitDecodeOptions(options.decode, options.lit, out.lit);
  }
  const core::ImageStack stack{out.num_patterns, out.height, out.width, out.images};
  auto columns = core::DecodeColumns(decoder, patterns, stack, decode, out.lit.lit);
  if (!columns.ok()) return columns.status();
  out.column = std::move(columns->column);
  // The neighbourhood check on a copy: `column` stays as decoded.
  std::vector<float> checked = out.column;
  long long inconsistent = 0;
  auto jump = CheckColumnConsistency(options.consistency, calibration, out.width, out.height, checked,
                                     &inconsistent);
  if (!jump.ok()) return jump.status();
  out.max_column_jump = *jump;
  const auto triangulate_start = ScanClock::now();
  auto depth = scan::Triangulate(calibration, checked, out.width, out.height, options.triangulation);
  if (!depth.ok()) return PrefixedStatus(depth.status(), "triangulation: ");
  out.depth = std::move(*depth);
  CountRefusedPixels(out.lit.unlit, inconsistent, &out.depth.counts);
  const auto end = ScanClock::now();
  out.intensity =
      ScanTexture(out.white, out.images, out.num_patterns, static_cast<std::size_t>(out.width) * out.height);
  out.timings = {ElapsedSeconds(capture_start, decode_start), ElapsedSeconds(decode_start, triangulate_start),
                 ElapsedSeconds(triangulate_start, end)};
  return out;
}

}  // namespace sltune::devices
