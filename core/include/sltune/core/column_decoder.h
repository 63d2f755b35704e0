// What a scan, an evaluation or a decode turns K camera images into projector
// columns with: a ZNCC-family decoder (decode.h: Decode, then RefineColumns)
// or a classic code's own decoder (own_code.h: Gray bit by bit, Gray + phase
// shift's phase). DecodeColumns is the one home of that step, with the lit
// mask applied between deciding and refining, so the daemon's Scan and
// Decode and the doc generators decode alike.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "sltune/core/codes.h"
#include "sltune/core/decode.h"
#include "sltune/core/decoder.h"
#include "sltune/core/own_code.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"

namespace sltune::core {

class ColumnDecoder {
 public:
  ColumnDecoder(Decoder zncc) : decoder_(std::move(zncc)) {}  // NOLINT: implicit, a Decoder is one
  ColumnDecoder(OwnCode own) : decoder_(std::move(own)) {}    // NOLINT

  // Exactly one is non-null.
  const Decoder* zncc() const { return std::get_if<Decoder>(&decoder_); }
  const OwnCode* own() const { return std::get_if<OwnCode>(&decoder_); }
  int num_patterns() const;
  // The decoder's spec as the API names it: "zncc5", "zncc-nn5", "own".
  std::string Name() const;

 private:
  std::variant<Decoder, OwnCode> decoder_;
};

struct ColumnDecodeOptions {
  // The ZNCC decode's window and thresholds. The own decoders decide every
  // column and then refuse a pixel whose column lies outside its window
  // (min_column, max_column, band); min_feature_std and min_score are the
  // ZNCC family's alone.
  DecodeOptions decode;
  SubcolumnOptions subcolumn;  // ZNCC family only: the own decoders' columns are sub-column already
  // The own decoders' thresholds (codes.h). A scan sets min_contrast and
  // min_modulation from the rig's measured noise (OwnCodeThresholds).
  CodeDecodeOptions own;

  Status Check(int num_columns) const;
};

// The own decoders' thresholds for a rig whose camera noise at the black
// level is `noise` ([0, 1] units, e.g. core::LitMeasurement::noise): a Gray
// bit's contrast and a sinusoid's modulation must clear noise_sigmas x
// sqrt(2) x noise, the noise of a difference of two frames, and at least
// kOwnCodeMinThreshold (a camera without measurable noise still cannot split
// a bit that reads the same in both frames). `base` gives the other fields.
inline constexpr double kOwnCodeMinThreshold = 1e-4;
CodeDecodeOptions OwnCodeThresholds(double noise, double noise_sigmas, CodeDecodeOptions base = {});

struct ColumnMap {
  // The decided integer columns (round of the own decoder's column) and the
  // ZNCC score (NaN for the own decoders, which have none), -1 / NaN where
  // undecided or not lit.
  CorrespondenceMap map;
  // The sub-column per pixel, NaN where undecided or not lit.
  std::vector<float> column;
};

// Decodes `images` (K = patterns' K planes) with `decoder`. `lit`: empty, or
// one flag per pixel (row-major, 1 = lit); a pixel not lit is never decided.
// Errors: the options' and the decode's prefixed "decode: ", the refinement's
// "sub-column refinement: "; a K or N that does not fit, unprefixed.
StatusOr<ColumnMap> DecodeColumns(const ColumnDecoder& decoder, const PatternSet& patterns,
                                  const ImageStack& images, const ColumnDecodeOptions& options,
                                  std::span<const std::uint8_t> lit = {});

}  // namespace sltune::core
