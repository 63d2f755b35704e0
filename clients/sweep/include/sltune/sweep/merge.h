// Merging the result directories of a sweep's slices (`sweep run --out DIR`):
// DIR/plan.json (the effective plan), DIR/slice.json (which slice, which
// points, when), DIR/points/ID.json (one result per point), DIR/references/ID.json
// (one per reference code, in slice 0's directory).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/sweep/plan.h"

namespace sltune::sweep {

// Reads and merges the slice directories: refuses (INVALID_ARGUMENT) slices
// of different plans, a slice given twice, a point present in two
// directories, a result of another plan, and, unless allow_missing, points
// that no directory holds (the same for reference codes). The merged document:
// {"format", "version", "plan", "plan_hash", "slices": [...], "points": [results
// in plan order], "missing": [ids], "references": [results in plan order],
// "missing_references": [ids]}.
core::StatusOr<nlohmann::json> MergeResults(const std::vector<std::filesystem::path>& dirs,
                                            bool allow_missing, const SpecCheck& check_spec = {});

}  // namespace sltune::sweep
