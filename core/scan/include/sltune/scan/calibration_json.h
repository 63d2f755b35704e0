// The calibration file (docs/calibration.md, "The calibration file"): the one
// home of its format, for every program that writes or reads a calibration.
#pragma once

#include <string>
#include <string_view>

#include "sltune/core/status.h"
#include "sltune/scan/calibration.h"

namespace sltune::scan {

// "sltune-calibration" version 1.
inline constexpr std::string_view kCalibrationFormat = "sltune-calibration";
inline constexpr int kCalibrationFormatVersion = 1;
// A file is read whole; a real one is a few kilobytes (1000 poses: ~200 KB).
inline constexpr std::size_t kMaxCalibrationFileBytes = 1 << 20;
// A dropped pose's reason, as stored.
inline constexpr std::size_t kMaxDroppedBecauseBytes = 512;

// Pretty-printed JSON (2-space indent, a final newline). Every double is
// written in the shortest form that reads back as the same double, so
// CalibrationFromJson(CalibrationToJson(c)) == c exactly. A NaN pose RMS (a
// pose never fitted) is written as null. `calibration` should pass Check();
// a calibration that does not still writes, but will not read back.
std::string CalibrationToJson(const Calibration& calibration);

// Strict: every field is required (but a dropped pose's RMS may be null and
// a used pose has no dropped_because), unknown keys are refused, every number
// is range-checked (sltune/scan/limits.h) and the whole must pass
// Calibration::Check(), including baseline_m == |T| (to 1e-9 relative).
// Errors are INVALID_ARGUMENT naming the key ("camera.fx must be in (0,
// 1e+06], got -1"); JSON syntax errors give only a position
// (core::JsonSyntaxErrorAt); a message quotes at most a short prefix of any
// value (core::ShownBare).
core::StatusOr<Calibration> CalibrationFromJson(std::string_view text);

}  // namespace sltune::scan
