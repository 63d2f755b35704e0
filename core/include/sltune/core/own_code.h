// The classic codes a scan, an evaluation or a decode can decode with the
// code's own decoder (codes.h) instead of the ZNCC family (decode.h): Gray
// code, bit by bit, and Gray code + phase shifting, whose wrapped phase gives
// a sub-column estimate directly. The API names that choice decoder "own"
// (kOwnDecoderSpec) and the codes "gray" and "gray-ps" (OwnCodeOfName).
#pragma once

#include <string>
#include <string_view>

#include "sltune/core/codes.h"
#include "sltune/core/decode.h"
#include "sltune/core/limits.h"  // kOwnDecoderSpec, the API name of the own decoder
#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"

namespace sltune::core {

// Gray + phase shifting as a scan code: 8 steps of a 16-column period, the
// classic scanner's accurate mode and this project's ground-truth scheme
// (ground_truth.h); half-period stripes coded in Gray (7 bits for N = 1024).
inline constexpr double kGrayPhaseShiftScanPeriod = 16.0;
inline constexpr int kGrayPhaseShiftScanSteps = 8;

struct OwnCode {
  enum class Kind { kGray, kGrayPhaseShift };
  Kind kind = Kind::kGray;
  GrayCodeSpec gray;                          // kind kGray
  GrayPhaseShiftSpec gray_phase_shift;        // kind kGrayPhaseShift

  Status Check() const;
  int num_patterns() const;
  int num_columns() const;
  // "gray" or "gray-ps", the API's code names.
  std::string Name() const;
};

// The code `name` ("gray", "gray-ps") for N columns with K patterns: K = 0 is
// the form without inverse patterns (gray: B + 2, with a white and a black
// frame; gray-ps: 8 + B' with B' the stripes' bits), the other allowed K the
// form with inverses (gray: 2B; gray-ps: 8 + 2B'). For N = 1024: gray 12 or
// 20, gray-ps 15 or 22. kNotFound when `name` is no such code (the caller
// tries its other codes); kInvalidArgument, naming num_patterns and the
// allowed K, for a K the code does not have.
StatusOr<OwnCode> OwnCodeOfName(std::string_view name, int num_columns, int num_patterns);

StatusOr<PatternSet> MakeOwnCode(const OwnCode& code);
StatusOr<CodeDecode> DecodeOwnCode(const OwnCode& code, const ImageStack& images,
                                   const CodeDecodeOptions& options);

}  // namespace sltune::core
