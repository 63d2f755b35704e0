// sltune sweep plan | run | merge | report (sweep.h, docs/cli.md, docs/sweep-plans.md):
// the options, and the sweep library's calls with their errors as exit codes.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "commands.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/spec.h"
#include "sltune/sweep/merge.h"
#include "sltune/sweep/report.h"
#include "sweep.h"

namespace sltune::client::sweep {
namespace {

using json = nlohmann::json;

json ReadJson(const std::string& path) { return ParseJsonText(ReadFile(path), path); }

struct PlanOptions {
  std::string plan_file, out, slice;
  double iterations_scale = 1;
};

void PrintPlan(const PlanOptions& options) {
  const Plan plan = LoadPlan(options.plan_file, options.iterations_scale);
  json out = sltune::sweep::PlanToJson(plan);
  out["hash"] = plan.hash;
  out["sessions"] = plan.groups.size();
  // Each point's session (group) and, with --slice, only that slice's points.
  json points = json::array();
  std::optional<Slice> slice;
  if (!options.slice.empty()) {
    slice = ParseSliceFlag(options.slice);
    out["slice"] = slice->ToString();
  }
  for (std::size_t i = 0; i < plan.points.size(); ++i) {
    if (slice && !slice->Holds(plan.points[i].group)) continue;
    json point = out["points"][i];
    point["group"] = plan.points[i].group;
    point["effective_spec"] = plan.points[i].effective_spec;
    points.push_back(point);
  }
  out["points"] = points;
  // The reference codes belong to slice 0 (each evaluated once, no session).
  if (slice && slice->index != sltune::sweep::kReferenceSlice) out.erase("references");
  const std::string text = out.dump(2) + "\n";
  if (options.out.empty())
    std::fputs(text.c_str(), stdout);
  else
    WriteFile(options.out, text);
}

struct ReportOptions {
  std::string merged;
  std::string doc = sltune::sweep::DefaultReportPlaces().doc.string();
  std::string figures;  // "" = the doc's folder
};

void WriteSweepReport(const ReportOptions& options) {
  const json merged = ReadJson(options.merged);
  sltune::sweep::ReportPlaces places{options.doc, options.figures};
  if (places.figures.empty())
    places.figures = places.doc.parent_path().empty() ? "." : places.doc.parent_path();
  for (const auto& path : ValueOrThrow(sltune::sweep::WriteReport(merged, places)))
    std::printf("wrote %s\n", path.c_str());
}

}  // namespace

ExitCode ExitCodeForSweepStatus(const core::Status& status) {
  switch (status.code()) {
    case core::StatusCode::kOk:
      return ExitCode::kOk;
    case core::StatusCode::kNotFound:
    case core::StatusCode::kInternal:
    case core::StatusCode::kResourceExhausted:
      return ExitCode::kLocalIo;
    default:
      return ExitCode::kInvalid;
  }
}

void ThrowIfError(const core::Status& status, std::optional<ExitCode> code) {
  if (!status.ok())
    throw CommandError(code.value_or(ExitCodeForSweepStatus(status)), status.message());
}

sltune::sweep::SpecCheck ApiSpecCheck() {
  return [](const json& spec, const std::string& where) -> core::Status {
    try {
      (void)ParseTuningSpecJson(spec.dump(), where);
    } catch (const CommandError& e) {
      return core::InvalidArgument(e.what());
    }
    return core::Status::Ok();
  };
}

bool ApiHasPresets() { return v1::TuningSpec::descriptor()->FindFieldByName("preset") != nullptr; }

Plan LoadPlan(const std::string& plan_file, double iterations_scale) {
  const json in =
      plan_file.empty() ? sltune::sweep::DefaultPlanJson(ApiHasPresets()) : ReadJson(plan_file);
  return ValueOrThrow(sltune::sweep::ParsePlan(
      in, plan_file.empty() ? "the built-in plan" : plan_file, iterations_scale, ApiSpecCheck()));
}

Slice ParseSliceFlag(const std::string& text) {
  return ValueOrThrow(sltune::sweep::ParseSlice(text), ExitCode::kUsage);
}

void AddSweepCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  CLI::App* sweep = app.add_subcommand("sweep",
                                       "one-factor-at-a-time sweeps of the tuning settings: "
                                       "accuracy against cost (docs/tradeoffs.md)");
  sweep->require_subcommand(1);

  auto plan_options = std::make_shared<PlanOptions>();
  CLI::App* plan = sweep->add_subcommand(
      "plan", "print the sweep's points (JSON): id, factor, value, spec, session");
  plan->add_option("--plan", plan_options->plan_file,
                   "a plan file (default: the built-in plan; docs/sweep-plans.md)");
  plan->add_option(
      "--iterations-scale", plan_options->iterations_scale,
      "multiply every iteration count and checkpoint (e.g. 0.1 for a quick look), (0, 100]");
  plan->add_option("--slice", plan_options->slice, "only the points of slice i/n");
  plan->add_option("-o,--out", plan_options->out, "write to FILE instead of stdout");
  plan->callback([plan_options] { PrintPlan(*plan_options); });

  auto run_options = std::make_shared<RunOptions>();
  CLI::App* run = sweep->add_subcommand(
      "run",
      "run a slice of the sweep through the daemon (a private one when none answers); resumable");
  run->add_option("--plan", run_options->plan_file,
                  "a plan file (default: the built-in plan; docs/sweep-plans.md)");
  run->add_option("--iterations-scale", run_options->iterations_scale,
                  "multiply every iteration count and checkpoint, (0, 100] (part of the plan: "
                  "slices must agree)");
  run->add_option(
      "--slice", run_options->slice,
      "i/n: run the sessions g with g % n == i (and all their points); default 0/1 = everything");
  run->add_option("-o,--out", run_options->out,
                  "directory for plan.json, slice.json, points/*.json, references/*.json "
                  "(default ./sweep-out)");
  run->add_option("--parallel", run_options->parallel,
                  "sessions in flight at once, [1, 64] (a private daemon gets it as "
                  "max_running_virtual); default 2");
  run->add_option("--decode-repeats", run_options->decode_repeats,
                  "evaluations per point, the decode time being their minimum, [1, 20]; default 1");
  run->add_option("--only", run_options->only,
                  "point or reference ids: run only the sessions holding those points and those "
                  "references, in this order (slice.json is left to the slice's own run)")
      ->delimiter(',');
  run->callback([globals, run_options] { RunSweep(*globals, *run_options); });

  auto merge_dirs = std::make_shared<std::vector<std::string>>();
  auto merge_out = std::make_shared<std::string>("sweep-merged.json");
  auto allow_missing = std::make_shared<bool>(false);
  CLI::App* merge = sweep->add_subcommand(
      "merge", "merge the result directories of a sweep's slices, checking them against the plan");
  merge->add_option("dirs", *merge_dirs, "the slices' --out directories")->required();
  merge->add_option("-o,--out", *merge_out, "merged results file (default ./sweep-merged.json)");
  merge->add_flag("--allow-missing", *allow_missing,
                  "write the merge even when some points have no result yet");
  merge->callback([merge_dirs, merge_out, allow_missing] {
    std::vector<std::filesystem::path> dirs(merge_dirs->begin(), merge_dirs->end());
    const json merged =
        ValueOrThrow(sltune::sweep::MergeResults(dirs, *allow_missing, ApiSpecCheck()));
    if (const auto parent = std::filesystem::path(*merge_out).parent_path(); !parent.empty())
      MakeDirectory(parent);
    WriteFile(*merge_out, merged.dump(2) + "\n");
    std::printf("Merged %zu slice(s): %zu points, %zu missing; %zu reference codes, %zu missing -> %s\n",
                merged["slices"].size(), merged["points"].size(), merged["missing"].size(),
                merged["references"].size(), merged["missing_references"].size(),
                merge_out->c_str());
  });

  auto report_options = std::make_shared<ReportOptions>();
  CLI::App* report = sweep->add_subcommand(
      "report", "write the trade-off page (markdown tables) and its PNG plots from merged results");
  report->add_option("merged", report_options->merged, "the file of sweep merge")->required();
  report->add_option("--doc", report_options->doc,
                     "markdown file to write (default sweep-report/report.md; the project's page: "
                     "docs/tradeoffs.md)");
  report->add_option("--figures", report_options->figures,
                     "directory for the PNGs and results.json (default: the --doc's folder)");
  report->callback([report_options] { WriteSweepReport(*report_options); });
}

}  // namespace sltune::client::sweep
