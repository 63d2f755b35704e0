// The frames a rig shows while someone sets it up (docs/devices.md, "Set-up
// frames"): white, black, a grey level, a checkerboard, ramps or stripes
// along columns or rows, or one pattern of a pattern set along columns. A
// SetupFrame is a small description; every rig renders it the same way
// (RenderSetupFrame), so that a remote agent is sent the description, not
// the pixels. Its limits are in sltune/core/setup_limits.h.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/setup_limits.h"
#include "sltune/core/status.h"
#include "sltune/devices/rig.h"

namespace sltune::devices {

enum class SetupFrameKind { kWhite, kBlack, kGray, kChecker, kColumns, kRows, kPattern };
// "white", "black", "gray", "checker", "columns", "rows", "pattern".
const char* SetupFrameKindName(SetupFrameKind kind);
// The kind named by SetupFrameKindName (also "grey"); nullopt otherwise.
std::optional<SetupFrameKind> ParseSetupFrameKind(std::string_view name);

struct SetupFrame {
  SetupFrameKind kind = SetupFrameKind::kWhite;
  double level = 0.5;                          // kGray: core::kSetupGrayLevelRange
  int square = core::kDefaultCheckerSquare;    // kChecker: side in projector pixels, core::kCheckerSquareRange
  int stripes = 0;                             // kColumns, kRows: 0 = a ramp 0 -> 1, else stripes this wide
  std::vector<float> pattern;                  // kPattern: projector_columns values in [0, 1]

  // INVALID_ARGUMENT naming the field ("frame.level", "frame.square",
  // "frame.stripes", "frame.pattern") and its range, for a projector of
  // `columns` x `rows` pixels.
  core::Status Check(int columns, int rows) const;
  // "white", "gray 0.5", "checker of 64 px squares", "columns ramp",
  // "rows stripes 8 px", "pattern (1024 values)".
  std::string ToString() const;
};

// The frame as projector values in [0, 1], row-major, rows x columns
// (`frame` must pass Check(columns, rows)). Checker squares start white at
// the top left; a ramp runs from 0 at the first column (row) to 1 at the last;
// stripes alternate white and black, the first white.
std::vector<float> RenderSetupFrame(const SetupFrame& frame, int columns, int rows);

// Frames constant down each column (everything but rows and checker) or along
// each row (rows) as one line of values along `*axis`: what a projector that
// draws 1-D frames shows. nullopt for the checker, which is neither.
struct SetupFrameLine {
  PatternAxis axis = PatternAxis::kColumns;
  std::vector<float> values;  // columns or rows values
};
std::optional<SetupFrameLine> SetupFrameAsLine(const SetupFrame& frame, int columns, int rows);

}  // namespace sltune::devices
