#include "sltune/core/own_code.h"

namespace sltune::core {
namespace {

GrayPhaseShiftSpec GrayPhaseShiftScan(int num_columns, bool inverse) {
  GrayPhaseShiftSpec spec;
  spec.num_columns = num_columns;
  spec.period = kGrayPhaseShiftScanPeriod;
  spec.steps = kGrayPhaseShiftScanSteps;
  spec.inverse = inverse;
  return spec;
}

}  // namespace

Status OwnCode::Check() const {
  return kind == Kind::kGray ? gray.Check() : gray_phase_shift.Check();
}

int OwnCode::num_patterns() const {
  return kind == Kind::kGray ? gray.num_patterns() : gray_phase_shift.num_patterns();
}

int OwnCode::num_columns() const {
  return kind == Kind::kGray ? gray.num_columns : gray_phase_shift.num_columns;
}

std::string OwnCode::Name() const { return kind == Kind::kGray ? "gray" : "gray-ps"; }

StatusOr<OwnCode> OwnCodeOfName(std::string_view name, int num_columns, int num_patterns) {
  OwnCode plain, inverse;
  if (name == "gray") {
    plain.gray = {num_columns, false};
    inverse.gray = {num_columns, true};
  } else if (name == "gray-ps") {
    plain.kind = inverse.kind = OwnCode::Kind::kGrayPhaseShift;
    plain.gray_phase_shift = GrayPhaseShiftScan(num_columns, false);
    inverse.gray_phase_shift = GrayPhaseShiftScan(num_columns, true);
  } else {
    return NotFound("no code with its own decoder is named " + std::string(name.substr(0, 32)));
  }
  SLTUNE_RETURN_IF_ERROR(plain.Check());
  if (num_patterns == 0 || num_patterns == plain.num_patterns()) return plain;
  const bool has_inverse = inverse.Check().ok();  // 2B may exceed kMaxPatterns
  if (has_inverse && num_patterns == inverse.num_patterns()) return inverse;
  return InvalidArgument(
      "num_patterns for " + std::string(name) + " with N = " + std::to_string(num_columns) + " must be 0 or " +
      std::to_string(plain.num_patterns()) + " (no inverses)" +
      (has_inverse ? " or " + std::to_string(inverse.num_patterns()) + " (with inverses)" : std::string()) +
      ", got " + std::to_string(num_patterns));
}

StatusOr<PatternSet> MakeOwnCode(const OwnCode& code) {
  return code.kind == OwnCode::Kind::kGray ? MakeGrayCode(code.gray) : MakeGrayPhaseShift(code.gray_phase_shift);
}

StatusOr<CodeDecode> DecodeOwnCode(const OwnCode& code, const ImageStack& images,
                                   const CodeDecodeOptions& options) {
  return code.kind == OwnCode::Kind::kGray ? DecodeGrayCode(code.gray, images, options)
                                           : DecodeGrayPhaseShift(code.gray_phase_shift, images, options);
}

}  // namespace sltune::core
