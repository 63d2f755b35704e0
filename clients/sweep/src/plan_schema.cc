#include "sltune/sweep/plan_schema.h"

namespace sltune::sweep {

std::vector<KeySchema> PlanKeys() {
  using core::FormatNumber;
  return {
      {"format", "string", "required", std::string("\"") + kPlanFormat + "\""},
      {"version", "integer", "required", std::to_string(kPlanVersion)},
      {"name", "string", std::string("\"") + kDefaultPlanName + "\"", "any"},
      {"description", "string", "\"\"", "any"},
      {"train_rig", "string", std::string("\"") + kDefaultTrainRig + "\"",
       "a rig spec (`sltune rigs`), not empty"},
      {"test_rig", "string", std::string("\"") + kDefaultTestRig + "\"", "a rig spec, not empty"},
      {"capture_rate_hz", "number", FormatNumber(kDefaultCaptureRateHz),
       core::kCaptureRateRange.Text()},
      {"checkpoint_interval", "integer", std::to_string(kDefaultCheckpointInterval),
       core::kIntervalRange.Text()},
      {"iterations_scale", "number", "1",
       "any (a record: the product of the --iterations-scale applied)"},
      {"base", "object", "{}", "TuningSpec fields (proto names)"},
      {"points", "array", "required", "a non-empty array of points"},
      {"references", "array", "[]", "reference codes (ids unique among points and references)"},
  };
}

std::vector<KeySchema> PointKeys() {
  return {
      {"id", "string", "required",
       "1 to " + std::to_string(kMaxIdLength) + " of " + kIdCharacters +
           ", not starting with '.', unique"},
      {"factor", "string", "required", "not empty"},
      {"family", "string", "\"\"", "any"},
      {"value", "number or string", "required", "a number or a string"},
      {"spec", "object", "{}", "TuningSpec fields (proto names)"},
      {"use_base", "boolean", "true", "true or false"},
      {"checkpoint", "integer", "-1 (the end)",
       "-1, or [1, the session's iterations]: a multiple of checkpoint_interval or the iterations"},
      {"min_column", "integer", "-1 (column 0)", "-1 or a column; min_column <= max_column"},
      {"max_column", "integer", "-1 (the last column)", "-1 or a column"},
  };
}

std::vector<KeySchema> ReferenceKeys() {
  return {
      {"id", "string", "required",
       "1 to " + std::to_string(kMaxIdLength) + " of " + kIdCharacters +
           ", not starting with '.', unique"},
      {"code", "string", "required",
       "a PatternSource.code (`sltune eval --code`), not empty; the daemon checks it"},
      {"num_patterns", "integer", "0 (the code's own K)",
       kReferencePatternsRange.Text() + "; the daemon checks it against the code"},
      {"decoder", "string", "\"\" (the daemon's default)",
       "\"\" or a DecoderSource.spec: \"own\", \"zncc5\", ..."},
  };
}

}  // namespace sltune::sweep
