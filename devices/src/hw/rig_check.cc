// CheckRig: measures a rig through the Rig interface (the engine of
// `sltune rig check`).
#include "sltune/devices/hw/rig_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "sltune/core/jacobian.h"
#include "sltune/core/quantile.h"
#include "sltune/devices/ground_truth.h"
#include "sltune/devices/hw/projector_camera_rig.h"
#include "sltune/devices/imaging_adapter.h"

namespace sltune::devices::hw {

namespace {

// Releases the rig however the check ends.
class ScopedRelease {
 public:
  ScopedRelease(Rig& rig, std::string owner) : rig_(rig), owner_(std::move(owner)) {}
  ~ScopedRelease() { (void)rig_.Release(owner_); }
  ScopedRelease(const ScopedRelease&) = delete;
  ScopedRelease& operator=(const ScopedRelease&) = delete;

 private:
  Rig& rig_;
  std::string owner_;
};

double Median(std::vector<float> values) { return core::QuantileInPlace(std::span<float>(values), 0.5); }

}  // namespace

std::string RigCheckReport::ToString() const {
  std::string out;
  char line[256];
  auto add = [&](const char* format, auto... values) {
    std::snprintf(line, sizeof line, format, values...);
    out += line;
    out += '\n';
  };
  add("rig            %s (%s)", description.spec.c_str(), description.kind.c_str());
  add("camera         %d x %d, %d bit", description.camera_width, description.camera_height, description.bit_depth);
  add("projector      N = %d columns, %d rows", description.projector_columns, description.projector_rows);
  add("capture rate   %.2f patterns/s (%lld patterns in %.2f s)", capture_rate_hz, captures, seconds);
  if (latency_frames >= 0) add("latency        %d frames", latency_frames);
  add("dropped frames %lld dropped, %lld patterns captured again", dropped_frames, retried_frames);
  add("levels         black %.4f, white %.4f, contrast %.4f", black_level, white_level, contrast);
  add("lit pixels     %.1f %% (white - black > 10 %% of full scale); saturated %.2f %%", 100 * lit_fraction,
      100 * saturated_fraction);
  add("noise          %.5f (%.2f counts) per pixel, median", noise, noise_counts);
  if (support_measured)
    add("column support %d columns (measured with B = %d) against stride B = %d: strided Jacobian %s (%lld pixels "
        "with ground truth)",
        column_support, support_stride, stride, jacobian_exact ? "exact" : "NOT exact", truth_pixels);
  else
    out += "column support not measured\n";
  for (const std::string& warning : warnings) out += "warning: " + warning + "\n";
  return out;
}

core::StatusOr<RigCheckReport> CheckRig(Rig& rig, const RigCheckOptions& options) {
  if (options.noise_frames < kMinCheckNoiseFrames || options.noise_frames > kMaxCheckNoiseFrames)
    return core::InvalidArgument("noise_frames " + std::to_string(options.noise_frames) + " is outside [" +
                                 std::to_string(kMinCheckNoiseFrames) + ", " + std::to_string(kMaxCheckNoiseFrames) +
                                 "]");
  core::JacobianSpec jacobian_spec;
  jacobian_spec.stride = options.stride;
  jacobian_spec.step = options.step;
  SLTUNE_RETURN_IF_ERROR(jacobian_spec.Check());

  RigCheckReport report;
  report.description = rig.Describe();
  const int n = report.description.projector_columns;
  SLTUNE_RETURN_IF_ERROR(rig.Acquire(options.owner));
  ScopedRelease release(rig, options.owner);
  const CaptureStats before = rig.capture_stats();

  // The capture rate comes from the rig's own counters (time inside captures
  // only, not the decoding in between).
  auto timed_capture = [&](const core::PatternSet& patterns) { return rig.Capture(options.owner, patterns); };

  // Levels: one black and one white frame.
  core::PatternSet levels(2, n, 0.0f);
  for (int c = 0; c < n; ++c) levels.at(1, c) = 1.0f;
  auto level_images = timed_capture(levels);
  if (!level_images.ok()) return level_images.status();
  const std::vector<float>& black = (*level_images)[0].pixels;
  const std::vector<float>& white = (*level_images)[1].pixels;
  const std::size_t count = black.size();
  long long lit = 0, saturated = 0;
  for (std::size_t i = 0; i < count; ++i) {
    if (white[i] - black[i] > 0.1f) ++lit;
    if (white[i] >= 1.0f) ++saturated;
  }
  const double pixels = count == 0 ? 1.0 : static_cast<double>(count);
  report.black_level = Median(black);
  report.white_level = Median(white);
  report.contrast = report.white_level - report.black_level;
  report.lit_fraction = static_cast<double>(lit) / pixels;
  report.saturated_fraction = static_cast<double>(saturated) / pixels;

  // Temporal noise at mid-grey: per-pixel standard deviation over the frames (two-pass, in double).
  auto grey = timed_capture(core::PatternSet(options.noise_frames, n, 0.5f));
  if (!grey.ok()) return grey.status();
  std::vector<float> deviation(count);
  for (std::size_t i = 0; i < count; ++i) {
    double mean = 0;
    for (const CameraImage& image : *grey) mean += image.pixels[i];
    mean /= options.noise_frames;
    double squares = 0;
    for (const CameraImage& image : *grey) squares += (image.pixels[i] - mean) * (image.pixels[i] - mean);
    deviation[i] = static_cast<float>(std::sqrt(squares / (options.noise_frames - 1)));
  }
  report.noise = Median(deviation);
  report.noise_counts = report.noise * static_cast<double>((1u << report.description.bit_depth) - 1u);

  // Column support of the Jacobian at mid-grey, at the ground truth's correspondences.
  if (options.measure_support) {
    RigImagingSystem system(rig, options.owner);
    core::GroundTruthSpec truth_spec = core::GroundTruthSpec::Default(n);
    truth_spec.decode.saturation_level = options.saturation_level;
    auto truth = AcquireGroundTruth(rig, options.owner, truth_spec);
    if (!truth.ok()) return truth.status();
    report.truth_pixels = truth->valid_pixels;
    report.stride = options.stride;
    if (truth->valid_pixels == 0) {
      report.warnings.push_back("no pixel has ground truth: the column support could not be measured");
    } else {
      auto measured = core::AcquireJacobianAutoStride(system, core::PatternSet(1, n, 0.5f), truth->column, jacobian_spec,
                                                      kMaxCheckStride);
      if (!measured.ok()) return measured.status();
      report.support_measured = true;
      report.column_support = measured->support;
      report.support_stride = measured->stride;
      report.jacobian_exact = report.column_support < options.stride;
      report.recommended_stride = measured->exact ? std::max(options.stride, measured->support + 1) : 0;
    }
  }

  auto stats = ProjectorCameraRigStatsOf(rig);
  if (stats.ok()) report.latency_frames = stats->latency_frames;
  const CaptureStats during = rig.capture_stats().Since(before);
  report.captures = during.frames;
  report.seconds = during.seconds;
  report.capture_rate_hz = during.rate_hz();
  report.dropped_frames = during.dropped;
  report.retried_frames = during.retried;

  if (report.contrast < 0.1)
    report.warnings.push_back("low contrast (" + core::FormatNumber(report.contrast) +
                              "): raise projector brightness, exposure or gain, or darken the room");
  if (report.saturated_fraction > 0.01)
    report.warnings.push_back("saturation: " + core::FormatNumber(100 * report.saturated_fraction) +
                              " % of pixels at full scale under white: lower exposure or gain");
  if (report.black_level > 0.2)
    report.warnings.push_back("bright black level (" + core::FormatNumber(report.black_level) +
                              "): ambient light or projector black; darken the room");
  if (report.support_measured && !report.jacobian_exact)
    report.warnings.push_back(
        "column support " + std::to_string(report.column_support) + " reaches stride B = " + std::to_string(report.stride) +
        (report.recommended_stride > 0
             ? " (measured with B = " + std::to_string(report.support_stride) + "): refocus, or tune with --jacobian-stride " +
                   std::to_string(report.recommended_stride) + " or more"
             : ": it reaches " + std::to_string(kMaxCheckStride) +
                   " columns, the widest stride, so no stride makes the Jacobian exact (strong blur or indirect light); "
                   "refocus, or tune with an approximate Jacobian"));
  return report;
}

}  // namespace sltune::devices::hw
