// The exposure assistant (sltune/devices/exposure_search.h).
#include "sltune/devices/exposure_search.h"

#include <algorithm>
#include <cmath>

#include "sltune/core/format_number.h"
#include "sltune/core/range_check.h"
#include "sltune/devices/setup_frame.h"

namespace sltune::devices {

namespace {

constexpr double kMaxStepFactor = 4.0;  // per step, up or down
constexpr double kTargetMiddle = 0.5 * (core::kExposureTargetLow + core::kExposureTargetHigh);

std::string Percent(double fraction) { return core::FormatNumber(std::round(1000.0 * fraction) / 10.0) + " %"; }

}  // namespace

core::Status ExposureSearchOptions::Check() const {
  return core::CheckInRange("max_steps", static_cast<long long>(max_steps), core::kExposureStepsRange);
}

bool ExposureOnTarget(double white_level, double saturated_fraction) {
  return white_level >= core::kExposureTargetLow && white_level <= core::kExposureTargetHigh &&
         saturated_fraction < core::kExposureMaxSaturated;
}

core::StatusOr<ExposureSearchResult> FindExposure(Rig& rig, std::string_view owner,
                                                  const ExposureSearchOptions& options) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(rig.Show(owner, SetupFrame{}));  // white
  auto range = rig.Exposure(owner);
  if (!range.ok()) return range.status();
  const double lo_limit = range->min_us, hi_limit = range->max_us;
  double exposure = std::clamp(range->value_us, lo_limit, hi_limit);
  double too_dark = 0, too_bright = 0;  // the bracket: 0 = not found yet
  ExposureSearchResult result;
  for (int step = 0; step < options.max_steps; ++step) {
    SLTUNE_RETURN_IF_ERROR(rig.SetExposure(owner, exposure));
    auto image = rig.Grab(owner);
    if (!image.ok()) return image.status();
    auto stats = core::ComputeFrameStats(image->width, image->height, image->bit_depth, image->pixels);
    if (!stats.ok()) return stats.status();
    result.steps.push_back({exposure, stats->white_level, stats->saturated_fraction});
    result.stats = *stats;
    if (ExposureOnTarget(stats->white_level, stats->saturated_fraction)) {
      auto setting = rig.Exposure(owner);
      if (!setting.ok()) return setting.status();
      result.setting = *setting;
      return result;
    }
    const bool bright = stats->white_level > core::kExposureTargetHigh ||
                        stats->saturated_fraction >= core::kExposureMaxSaturated;
    double next;
    if (bright) {
      too_bright = too_bright > 0 ? std::min(too_bright, exposure) : exposure;
      if (exposure <= lo_limit)
        return core::FailedPrecondition(
            "exposure: even the shortest exposure the camera allows (" + core::FormatNumber(lo_limit) +
            " us) reads white at " + Percent(stats->white_level) + " of full scale with " +
            Percent(stats->saturated_fraction) + " saturated: lower the gain or the projector's brightness");
      // Saturated pixels hide how bright white really is: halve at least.
      const double factor = stats->saturated_fraction >= core::kExposureMaxSaturated
                                ? 0.5
                                : kTargetMiddle / std::max(stats->white_level, 1e-6);
      next = exposure * std::clamp(factor, 1.0 / kMaxStepFactor, 0.95);
    } else {
      too_dark = std::max(too_dark, exposure);
      if (exposure >= hi_limit)
        return core::FailedPrecondition(
            "exposure: even the longest exposure the camera allows (" + core::FormatNumber(hi_limit) +
            " us) reads white at only " + Percent(stats->white_level) +
            " of full scale: raise the gain or the projector's brightness");
      const double factor = kTargetMiddle / std::max(stats->white_level, 1.0 / kMaxStepFactor / kMaxStepFactor);
      next = exposure * std::clamp(factor, 1.0, kMaxStepFactor);
    }
    // A proposal outside the bracket (a non-linear camera): its geometric middle.
    if (too_dark > 0 && too_bright > 0 && !(next > too_dark && next < too_bright)) next = std::sqrt(too_dark * too_bright);
    // Whole microseconds (libcamera's ExposureTime is an integer; V4L2's unit is 100 us).
    exposure = std::clamp(std::max(1.0, std::round(next)), lo_limit, hi_limit);
  }
  const ExposureStep& last = result.steps.back();
  return core::FailedPrecondition("exposure: no exposure met the target (white at " +
                                  Percent(core::kExposureTargetLow) + " to " + Percent(core::kExposureTargetHigh) +
                                  ", under " + Percent(core::kExposureMaxSaturated) + " saturated) in " +
                                  std::to_string(options.max_steps) + " steps; the last, " +
                                  core::FormatNumber(last.exposure_us) + " us, read white at " +
                                  Percent(last.white_level) + " with " + Percent(last.saturated_fraction) +
                                  " saturated");
}

}  // namespace sltune::devices
