// Patterns and decoders from their sources, and a call's reads of session
// results (result_source.h).
#include "result_source.h"

#include <algorithm>

#include "shown.h"
#include "sltune/core/alacarte.h"
#include "sltune/core/codes.h"
#include "sltune/core/limits.h"
#include "spec_convert.h"

namespace sltune::server {
v1::PatternSet PatternsOfResult(const v1::GetResultRequest& request, const SessionResult& result) {
  v1::PatternSet out = PatternsToProto(result.patterns);
  out.set_session_id(request.session_id());
  out.set_iteration(result.iteration);
  out.set_checkpoint_id(result.checkpoint_id);
  out.set_rig(result.rig);
  out.set_decoder(result.decoder.spec().ToString());
  return out;
}

v1::DecoderWeights DecoderOfResult(const v1::GetResultRequest& request,
                                   const SessionResult& result) {
  v1::DecoderWeights out = ToProto(result.decoder);
  out.set_session_id(request.session_id());
  out.set_iteration(result.iteration);
  return out;
}

// ---- ResultSource ----------------------------------------------------------

core::StatusOr<const SessionResult*> ResultSource::Load(const v1::GetResultRequest& request) {
  const auto key = std::make_pair(request.session_id(), request.checkpoint_id());
  if (auto found = loaded_.find(key); found != loaded_.end()) return &found->second;
  auto loaded = load_(request);
  if (!loaded.ok()) return loaded.status();
  return &loaded_.emplace(key, std::move(*loaded)).first->second;
}

core::StatusOr<v1::PatternSet> ResultSource::Patterns(const v1::GetResultRequest& request) {
  auto result = Load(request);
  if (!result.ok()) return result.status();
  return PatternsOfResult(request, **result);
}

core::StatusOr<v1::DecoderWeights> ResultSource::Decoder(const v1::GetResultRequest& request) {
  auto result = Load(request);
  if (!result.ok()) return result.status();
  return DecoderOfResult(request, **result);
}

// ---- sources ---------------------------------------------------------------

core::StatusOr<ResolvedPatterns> ResolvePatterns(const v1::PatternSource& source, int num_columns,
                                                 ResultSource& results) {
  ResolvedPatterns out;
  switch (source.source_case()) {
    case v1::PatternSource::kPatterns: {
      const v1::PatternSet& in = source.patterns();
      const int k = in.num_patterns(), n = in.num_columns();
      if (k < 2 || k > core::kMaxPatterns)
        return core::InvalidArgument("patterns.patterns.num_patterns must be in [2, " +
                                     std::to_string(core::kMaxPatterns) + "], got " +
                                     std::to_string(k));
      if (num_columns > 0 && n != num_columns)
        return core::InvalidArgument("patterns.patterns.num_columns must equal the rig's N = " +
                                     std::to_string(num_columns) + ", got " + std::to_string(n));
      if (n < core::kMinColumns || n > core::kMaxColumns)
        return core::InvalidArgument(
            "patterns.patterns.num_columns must be in [" + std::to_string(core::kMinColumns) +
            ", " + std::to_string(core::kMaxColumns) + "], got " + std::to_string(n));
      if (in.values_size() != k * n)
        return core::InvalidArgument(
            "patterns.patterns.values must hold K x N = " + std::to_string(k * n) +
            " values, got " + std::to_string(in.values_size()));
      for (int i = 0; i < in.values_size(); ++i) {
        const float v = in.values(i);
        if (!(v >= 0.0f && v <= 1.0f))
          return core::InvalidArgument("patterns.patterns.values[" + std::to_string(i) +
                                       "] must be in [0, 1], got " + core::FormatNumber(v));
      }
      out.patterns = core::PatternSet(k, n);
      std::copy(in.values().begin(), in.values().end(), out.patterns.values().begin());
      out.proto = in;
      break;
    }
    case v1::PatternSource::kSession: {
      auto patterns = results.Patterns(source.session());
      if (!patterns.ok()) return WithPrefix(patterns.status(), "patterns.session: ");
      if (num_columns > 0 && patterns->num_columns() != num_columns)
        return core::InvalidArgument("patterns.session: the session's patterns have N = " +
                                     std::to_string(patterns->num_columns()) +
                                     " columns, the rig " + std::to_string(num_columns));
      out.patterns = core::PatternSet(patterns->num_patterns(), patterns->num_columns());
      std::copy(patterns->values().begin(), patterns->values().end(),
                out.patterns.values().begin());
      out.proto = std::move(*patterns);
      break;
    }
    case v1::PatternSource::kCode: {
      const std::string& code = source.code();
      if (num_columns <= 0)
        return core::InvalidArgument(
            "patterns.code needs N: from the rig (Evaluate) or num_columns (Decode)");
      const int k = source.num_patterns() == 0 ? 4 : source.num_patterns();
      if (k < 2 || k > core::kMaxPatterns)
        return core::InvalidArgument("patterns.num_patterns must be in [2, " +
                                     std::to_string(core::kMaxPatterns) + "] (0 = 4), got " +
                                     std::to_string(source.num_patterns()));
      core::StatusOr<core::PatternSet> made = core::InvalidArgument("");
      if (code == "mps16") {
        if (k != 4)
          return core::InvalidArgument("patterns.num_patterns must be 4 for mps16, got " +
                                       std::to_string(k));
        made = core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Mps16(num_columns));
      } else if (code == "hamiltonian") {
        if (k < 3 || k > 5)
          return core::InvalidArgument(
              "patterns.num_patterns must be in [3, 5] for hamiltonian, got " + std::to_string(k));
        made = core::MakeHamiltonian({num_columns, k});
      } else if (code == "gray" || code == "gray-ps") {
        // Their K follows from N: 0 or the smaller K without inverses, the larger with.
        auto own = core::OwnCodeOfName(code, num_columns, source.num_patterns());
        if (!own.ok()) return WithPrefix(own.status(), "patterns.");
        made = core::MakeOwnCode(*own);
        out.own = std::move(*own);
      } else if (code == "alacarte") {
        core::AlaCarteSpec spec;
        spec.num_patterns = k;
        spec.num_columns = num_columns;
        made = core::MakeAlaCarte(spec);
      } else {
        return core::InvalidArgument(
            "patterns.code must be one of " + std::string(kPatternCodes) + ", got " + Shown(code));
      }
      if (!made.ok()) return WithPrefix(made.status(), "patterns.code " + code + ": ");
      out.patterns = std::move(*made);
      out.proto = PatternsToProto(out.patterns);
      break;
    }
    default:
      return core::InvalidArgument("patterns: one of patterns, session or code is required");
  }
  return out;
}

v1::DecoderSource DecoderOrDefault(const v1::DecoderSource& given, const v1::PatternSource& patterns) {
  if (given.source_case() != v1::DecoderSource::SOURCE_NOT_SET) return given;
  v1::DecoderSource chosen = given;  // keeps tune_iterations
  if (patterns.source_case() == v1::PatternSource::kSession)
    *chosen.mutable_session() = patterns.session();
  else if (patterns.source_case() == v1::PatternSource::kCode && patterns.code() == "gray-ps" &&
           given.tune_iterations() == 0)
    chosen.set_spec(core::kOwnDecoderSpec);  // its phase is its sub-column: no ZNCC decodes it better
  else
    chosen.set_spec(given.tune_iterations() > 0 ? core::kDefaultTunedDecoderSpec : core::kDefaultDecoderSpec);
  return chosen;
}

core::StatusOr<core::Decoder> ResolveDecoder(const v1::DecoderSource& source, int num_patterns,
                                             ResultSource& results) {
  switch (source.source_case()) {
    case v1::DecoderSource::kWeights:
      return FromProto(source.weights(), num_patterns, "decoder.weights");
    case v1::DecoderSource::kSession: {
      auto weights = results.Decoder(source.session());
      if (!weights.ok()) return WithPrefix(weights.status(), "decoder.session: ");
      return FromProto(*weights, num_patterns, "decoder.session");
    }
    case v1::DecoderSource::kSpec: {
      auto spec = core::DecoderSpec::Parse(source.spec());
      if (!spec.ok()) return core::InvalidArgument("decoder.spec: " + spec.status().message());
      auto decoder = core::Decoder::Create(*spec, num_patterns);
      if (!decoder.ok())
        return core::InvalidArgument("decoder.spec: " + decoder.status().message());
      return decoder;
    }
    default:
      return core::InvalidArgument("decoder: one of weights, session or spec is required");
  }
}

core::StatusOr<core::ColumnDecoder> ResolveColumnDecoder(const v1::DecoderSource& source,
                                                         const ResolvedPatterns& patterns,
                                                         ResultSource& results) {
  if (source.source_case() == v1::DecoderSource::kSpec && source.spec() == core::kOwnDecoderSpec) {
    if (!patterns.own)
      return core::InvalidArgument(std::string("decoder.spec ") + core::kOwnDecoderSpec +
                                   " (a code's own decoder) needs patterns.code gray or gray-ps; "
                                   "other patterns take a ZNCC decoder (zncc5, zncc-nn5, ...)");
    return core::ColumnDecoder(*patterns.own);
  }
  auto decoder = ResolveDecoder(source, patterns.patterns.num_patterns(), results);
  if (!decoder.ok()) return decoder.status();
  return core::ColumnDecoder(std::move(*decoder));
}

}  // namespace sltune::server
