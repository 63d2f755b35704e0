// The keys of a sweep plan file, their types, defaults and allowed values: the
// one place the parser (plan.cc) takes its defaults and limits from and that
// docs/sweep-plans.md shows (tests/clients/sweep_schema_test.cc compares the
// page's tables with PlanKeys(), PointKeys() and ReferenceKeys()).
#pragma once

#include <string>
#include <vector>

#include "sltune/core/limits.h"

namespace sltune::sweep {

inline constexpr const char* kPlanFormat = "sltune-sweep-plan";
inline constexpr const char* kResultsFormat = "sltune-sweep-results";
inline constexpr int kPlanVersion = 1;

inline constexpr const char* kDefaultPlanName = "sweep";
inline constexpr const char* kDefaultTrainRig = "sim:board";
inline constexpr const char* kDefaultTestRig = "sim:objects";
inline constexpr double kDefaultCaptureRateHz = 15;
inline constexpr int kDefaultCheckpointInterval = 50;
// A session whose spec states no iterations runs the daemon's default.
inline constexpr int kDaemonDefaultIterations = 1000;

// --iterations-scale: (0, 100].
inline constexpr core::RealRange kIterationsScaleRange = core::OpenClosed(0, 100);
// Slices i/n: n in [1, 100000], i in [0, n - 1].
inline constexpr core::IntRange kSliceCountRange{1, 100000};
// A point's id names its result file: 1 to 64 of these characters, not starting with '.'.
inline constexpr int kMaxIdLength = 64;
inline constexpr const char* kIdCharacters = "A-Z a-z 0-9 . _ = + -";
// A reference's num_patterns: 0 (the code's own K, the daemon's default) or a K.
inline constexpr core::IntRange kReferencePatternsRange{0, core::kMaxPatterns};
// Reference codes run in this slice only (any --slice i/n with i = 0), once.
inline constexpr int kReferenceSlice = 0;
// Where `sweep run` writes a point's and a reference's result: DIR/SUBDIR/ID.json.
inline constexpr const char* kPointsDir = "points";
inline constexpr const char* kReferencesDir = "references";

// One key of the file: what docs/sweep-plans.md's tables list.
struct KeySchema {
  std::string name;
  std::string type;      // "string", "integer", "number", "object", ...
  std::string fallback;  // the default when absent, "required" when it must be given
  std::string allowed;   // the values the parser accepts
};

// The plan's top-level keys, in the order of the page.
std::vector<KeySchema> PlanKeys();
// The keys of one entry of `points`.
std::vector<KeySchema> PointKeys();
// The keys of one entry of `references`: a classic code evaluated as it is.
std::vector<KeySchema> ReferenceKeys();

}  // namespace sltune::sweep
