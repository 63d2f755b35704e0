// Where the rig operations and warm starts take patterns and a decoder from:
// given by value, a named code, or a session's result (its newest patterns
// and decoder, or a checkpoint's). A call reads each session result it names
// once (ResultSource), so that patterns and decoder named from the same
// session come from one snapshot and one checkpoint read.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>

#include "sltune/core/column_decoder.h"
#include "sltune/core/decoder.h"
#include "sltune/core/own_code.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server {

// A session's patterns and decoder, from memory or restored from a checkpoint.
struct SessionResult {
  core::PatternSet patterns;
  core::Decoder decoder;
  int iteration = 0;
  std::string checkpoint_id;  // "" when taken from memory
  std::string rig;
};
// Loads a session's result (the session manager's LoadResult).
using ResultLoader =
    std::function<core::StatusOr<SessionResult>(const v1::GetResultRequest& request)>;

// GetPatterns' and GetDecoder's answers from a result loaded for `request`.
v1::PatternSet PatternsOfResult(const v1::GetResultRequest& request, const SessionResult& result);
v1::DecoderWeights DecoderOfResult(const v1::GetResultRequest& request,
                                   const SessionResult& result);

// One call's reads of session results: each (session, checkpoint) is loaded
// once, however often the call names it. Not thread-safe: one per call.
class ResultSource {
 public:
  explicit ResultSource(ResultLoader load) : load_(std::move(load)) {}

  core::StatusOr<v1::PatternSet> Patterns(const v1::GetResultRequest& request);
  core::StatusOr<v1::DecoderWeights> Decoder(const v1::GetResultRequest& request);

 private:
  core::StatusOr<const SessionResult*> Load(const v1::GetResultRequest& request);

  ResultLoader load_;
  std::map<std::pair<std::string, std::string>, SessionResult>
      loaded_;  // by (session_id, checkpoint_id)
};

// The codes PatternSource.code names, as its error lists them.
inline constexpr char kPatternCodes[] = "mps16, hamiltonian, gray, gray-ps, alacarte";

// A PatternSource resolved: the patterns, and as the API shows them.
struct ResolvedPatterns {
  core::PatternSet patterns;
  v1::PatternSet proto;
  std::optional<core::OwnCode> own;  // a code with its own decoder (gray, gray-ps)
};
// num_columns 0 = no rig to take N from (Decode without a code). Errors name
// the request's fields ("patterns.patterns.num_columns must ...").
core::StatusOr<ResolvedPatterns> ResolvePatterns(const v1::PatternSource& source, int num_columns,
                                                 ResultSource& results);
core::StatusOr<core::Decoder> ResolveDecoder(const v1::DecoderSource& source, int num_patterns,
                                             ResultSource& results);
// The decoder of Evaluate, Decode and Scan: decoder.spec "own"
// (core::kOwnDecoderSpec) is the code's own decoder, for patterns from a code
// that has one; any other source is ResolveDecoder's.
core::StatusOr<core::ColumnDecoder> ResolveColumnDecoder(const v1::DecoderSource& source,
                                                         const ResolvedPatterns& patterns,
                                                         ResultSource& results);
// The decoder of a request that names none (Evaluate, Decode, Scan): the
// patterns' session's own when they come from a session, else
// core::kDefaultTunedDecoderSpec when it is to be tuned (tune_iterations > 0),
// else "own" for gray-ps (its phase is its sub-column), else
// core::kDefaultDecoderSpec. `given` when it names one. The CLI and the
// Python client leave the decoder unset to get this.
v1::DecoderSource DecoderOrDefault(const v1::DecoderSource& given, const v1::PatternSource& patterns);

}  // namespace sltune::server
