// sltune sweep: the CLI over the sweep library (sltune/sweep/*.h, which holds
// plans, slices, merging and the report). Here: the options, running a slice
// through the daemon, and a Status of the library as an exit code.
//
// On disk (`sweep run --out DIR`): DIR/plan.json (the effective plan),
// DIR/slice.json (which slice, which points, when), DIR/points/ID.json (one
// result per point, written when the point is done: a rerun skips it).
// `sweep merge` checks the slices against the plan and writes one results
// file; `sweep report` turns it into a page and PNG plots (./sweep-report/ by
// default; docs/tradeoffs.md when it is named).
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sltune/client/exit_codes.h"
#include "sltune/core/status.h"
#include "sltune/sweep/plan.h"

namespace CLI {
class App;
}

namespace sltune::client {

struct GlobalOptions;

namespace sweep {

using sltune::sweep::Plan;
using sltune::sweep::Slice;

// The exit code of a sweep library error: INVALID_ARGUMENT (and
// FAILED_PRECONDITION, OUT_OF_RANGE) -> kInvalid; a file that cannot be read
// or written (NOT_FOUND, INTERNAL, RESOURCE_EXHAUSTED) -> kLocalIo.
ExitCode ExitCodeForSweepStatus(const core::Status& status);
// Throws CommandError(`code`, or ExitCodeForSweepStatus) when `status` is an error.
void ThrowIfError(const core::Status& status, std::optional<ExitCode> code = std::nullopt);
template <typename T>
T ValueOrThrow(core::StatusOr<T> value, std::optional<ExitCode> code = std::nullopt) {
  ThrowIfError(value.status(), code);
  return std::move(value).value();
}

// The plan's TuningSpec fields checked against this client's API (the daemon checks ranges).
sltune::sweep::SpecCheck ApiSpecCheck();
// True when this client's API has TuningSpec.preset (the default plan then
// includes the presets).
bool ApiHasPresets();
// A plan file ("" = the built-in plan), parsed and checked; throws CommandError.
Plan LoadPlan(const std::string& plan_file, double iterations_scale);
// A --slice flag; throws CommandError(kUsage).
Slice ParseSliceFlag(const std::string& text);

struct RunOptions {
  std::string plan_file;  // "" = the built-in plan
  double iterations_scale = 1;
  std::string slice = "0/1";
  std::filesystem::path out = "sweep-out";
  int parallel = 2;        // sessions in flight (and the private daemon's max_running_virtual)
  int decode_repeats = 1;  // evaluations per point; the decode time is their minimum
  // Point ids: run only the sessions holding them (in this order), e.g. a
  // long session started beside a running slice; slice.json is then left as
  // the slice's own run keeps it.
  std::vector<std::string> only;
};
// Runs the slice's points through the daemon at --server, or a private one.
void RunSweep(const GlobalOptions& globals, const RunOptions& options);

// sweep plan | run | merge | report
void AddSweepCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals);

}  // namespace sweep
}  // namespace sltune::client
