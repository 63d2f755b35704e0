// Set-up frames (sltune/devices/setup_frame.h).
#include "sltune/devices/setup_frame.h"

#include <algorithm>

#include "sltune/core/format_number.h"
#include "sltune/core/range_check.h"

namespace sltune::devices {

const char* SetupFrameKindName(SetupFrameKind kind) {
  switch (kind) {
    case SetupFrameKind::kWhite: return "white";
    case SetupFrameKind::kBlack: return "black";
    case SetupFrameKind::kGray: return "gray";
    case SetupFrameKind::kChecker: return "checker";
    case SetupFrameKind::kColumns: return "columns";
    case SetupFrameKind::kRows: return "rows";
    case SetupFrameKind::kPattern: return "pattern";
  }
  return "unknown";
}

std::optional<SetupFrameKind> ParseSetupFrameKind(std::string_view name) {
  for (SetupFrameKind kind : {SetupFrameKind::kWhite, SetupFrameKind::kBlack, SetupFrameKind::kGray,
                              SetupFrameKind::kChecker, SetupFrameKind::kColumns, SetupFrameKind::kRows,
                              SetupFrameKind::kPattern})
    if (name == SetupFrameKindName(kind)) return kind;
  if (name == "grey") return SetupFrameKind::kGray;
  return std::nullopt;
}

core::Status SetupFrame::Check(int columns, int rows) const {
  switch (kind) {
    case SetupFrameKind::kWhite:
    case SetupFrameKind::kBlack: return core::Status::Ok();
    case SetupFrameKind::kGray: return core::CheckInRange("frame.level", level, core::kSetupGrayLevelRange);
    case SetupFrameKind::kChecker: return core::CheckInRange("frame.square", static_cast<long long>(square), core::kCheckerSquareRange);
    case SetupFrameKind::kColumns:
    case SetupFrameKind::kRows: return core::CheckInRange("frame.stripes", static_cast<long long>(stripes), core::kStripeWidthRange);
    case SetupFrameKind::kPattern: {
      if (static_cast<int>(pattern.size()) != columns)
        return core::InvalidArgument("frame.pattern must have N = " + std::to_string(columns) +
                                     " values (the projector's columns), got " + std::to_string(pattern.size()));
      for (std::size_t n = 0; n < pattern.size(); ++n)
        if (!(pattern[n] >= 0.0f && pattern[n] <= 1.0f))
          return core::InvalidArgument("frame.pattern column " + std::to_string(n) + " is " +
                                       core::FormatNumber(pattern[n]) + "; values must be in [0, 1]");
      return core::Status::Ok();
    }
  }
  (void)rows;
  return core::InvalidArgument("frame.kind " + std::to_string(static_cast<int>(kind)) + " is not a set-up frame");
}

std::string SetupFrame::ToString() const {
  switch (kind) {
    case SetupFrameKind::kGray: return "gray " + core::FormatNumber(level);
    case SetupFrameKind::kChecker: return "checker of " + std::to_string(square) + " px squares";
    case SetupFrameKind::kColumns:
    case SetupFrameKind::kRows:
      return std::string(SetupFrameKindName(kind)) +
             (stripes == 0 ? std::string(" ramp") : " stripes " + std::to_string(stripes) + " px");
    case SetupFrameKind::kPattern: return "pattern (" + std::to_string(pattern.size()) + " values)";
    default: return SetupFrameKindName(kind);
  }
}

namespace {

// Value at position i of `length` along a ramp (0 -> 1) or stripes `stripes` wide.
float RampOrStripe(int i, int length, int stripes) {
  if (stripes > 0) return ((i / stripes) % 2 == 0) ? 1.0f : 0.0f;
  return length > 1 ? static_cast<float>(i) / static_cast<float>(length - 1) : 1.0f;
}

}  // namespace

std::optional<SetupFrameLine> SetupFrameAsLine(const SetupFrame& frame, int columns, int rows) {
  SetupFrameLine line;
  switch (frame.kind) {
    case SetupFrameKind::kChecker: return std::nullopt;
    case SetupFrameKind::kRows:
      line.axis = PatternAxis::kRows;
      line.values.resize(static_cast<std::size_t>(rows));
      for (int y = 0; y < rows; ++y) line.values[static_cast<std::size_t>(y)] = RampOrStripe(y, rows, frame.stripes);
      return line;
    case SetupFrameKind::kColumns:
      line.values.resize(static_cast<std::size_t>(columns));
      for (int x = 0; x < columns; ++x)
        line.values[static_cast<std::size_t>(x)] = RampOrStripe(x, columns, frame.stripes);
      return line;
    case SetupFrameKind::kPattern: line.values = frame.pattern; return line;
    case SetupFrameKind::kWhite: line.values.assign(static_cast<std::size_t>(columns), 1.0f); return line;
    case SetupFrameKind::kBlack: line.values.assign(static_cast<std::size_t>(columns), 0.0f); return line;
    case SetupFrameKind::kGray:
      line.values.assign(static_cast<std::size_t>(columns), static_cast<float>(frame.level));
      return line;
  }
  return std::nullopt;
}

std::vector<float> RenderSetupFrame(const SetupFrame& frame, int columns, int rows) {
  const std::size_t w = static_cast<std::size_t>(std::max(columns, 0));
  std::vector<float> image(w * static_cast<std::size_t>(std::max(rows, 0)), 0.0f);
  if (frame.kind == SetupFrameKind::kChecker) {
    const int side = std::max(frame.square, 1);
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < columns; ++x)
        image[static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x)] =
            ((x / side + y / side) % 2 == 0) ? 1.0f : 0.0f;
    return image;
  }
  const auto line = SetupFrameAsLine(frame, columns, rows);
  if (!line) return image;
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < columns; ++x) {
      const std::size_t i = line->axis == PatternAxis::kRows ? static_cast<std::size_t>(y) : static_cast<std::size_t>(x);
      if (i < line->values.size()) image[static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x)] = line->values[i];
    }
  return image;
}

}  // namespace sltune::devices
