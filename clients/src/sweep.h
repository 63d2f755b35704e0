// sltune sweep: one-factor-at-a-time sweeps of the tuning settings around a
// stated base, measuring accuracy (on the test rig) against cost (captures,
// rig time at a stated capture rate, compute time, decode time per frame).
//
// A sweep is a *plan*: a list of points, each a TuningSpec override of the
// base (or a spec of its own), optionally evaluated at a checkpoint of its
// session or with a decode column window. Points whose effective spec is the
// same share one training session (a *group*): the base appears in every
// factor's table but is trained once; decode-only points (column windows) and
// the iteration curve (checkpoints of one long session) cost an evaluation,
// not a training run. Slicing works on groups, so a session is never trained
// twice by two slices: slice i/n holds the groups g with g % n == i (groups
// numbered in the order their first point appears in the plan), and every
// point of those groups.
//
// On disk (`sweep run --out DIR`): DIR/plan.json (the effective plan),
// DIR/slice.json (which slice, which points, when), DIR/points/ID.json (one
// result per point, written when the point is done: a rerun skips it).
// `sweep merge` checks the slices against the plan and writes one results
// file; `sweep report` turns it into docs/tradeoffs.md and PNG plots.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

namespace sltune::client {

struct GlobalOptions;

namespace sweep {

inline constexpr const char* kPlanFormat = "sltune-sweep-plan";
inline constexpr const char* kResultsFormat = "sltune-sweep-results";

// Slice i of n: 0 <= i < n.
struct Slice {
  int index = 0;
  int count = 1;
  std::string ToString() const { return std::to_string(index) + "/" + std::to_string(count); }
  bool Holds(int group) const { return group % count == index; }
};

// "i/n" with integers 0 <= i < n <= 100000. Throws CommandError(kUsage) whose
// message names `flag` and the range, e.g. `--slice: 3/2: i must be in [0, 1]`.
Slice ParseSlice(const std::string& text, const std::string& flag = "--slice");

struct Point {
  std::string id;        // [A-Za-z0-9._=+-]{1,64}, unique; names its result file
  std::string factor;    // the table it belongs to, e.g. "num_patterns"
  // The schedule family it belongs to, e.g. "paper" or "tuned"; the report
  // draws each family's Pareto front on one plot. "" = none.
  std::string family;
  nlohmann::json value;  // the factor's value (number or string), as shown in tables
  nlohmann::json spec = nlohmann::json::object();  // TuningSpec fields (proto names), over the base
  bool use_base = true;  // false: `spec` alone (e.g. a preset)
  int checkpoint = -1;   // evaluate after this many iterations of its session; -1 = at the end
  int min_column = -1, max_column = -1;  // decode window; -1 = the projector's ends
  // Derived by ParsePlan.
  nlohmann::json effective_spec;
  int group = -1;
};

struct Group {
  nlohmann::json spec;        // the session's TuningSpec (JSON, proto names)
  int iterations = 1000;      // total iterations of the session (spec, else the daemon's default 1000)
  std::vector<int> points;    // indices into Plan::points
  std::vector<int> checkpoints;  // intermediate iterations to keep patterns of (0 < c < iterations), ascending
};

struct Plan {
  std::string name;
  std::string description;
  std::string train_rig = "sim:board";
  std::string test_rig = "sim:objects";
  double capture_rate_hz = 15;   // for "rig time": captures / rate
  int checkpoint_interval = 50;  // of every session
  double iterations_scale = 1;   // applied to every iteration count and checkpoint
  nlohmann::json base = nlohmann::json::object();
  std::vector<Point> points;
  // Derived.
  std::vector<Group> groups;
  std::string hash;  // "fnv1a64:HEX" of the canonical plan JSON

  std::vector<int> PointsOf(const Slice& slice) const;  // indices, plan order
  int FindPoint(const std::string& id) const;           // -1 when absent
};

// The built-in plan (docs/tradeoffs.md): the defaults with iterations = 400.
// With `with_presets`, three more points: TuningSpec.preset fast/balanced/accurate.
nlohmann::json DefaultPlanJson(bool with_presets);
// True when this client's API has TuningSpec.preset (the default plan then
// includes the presets).
bool ApiHasPresets();

// Validates a plan (throws CommandError(kInvalid) naming `source` and the
// field: "plan.json: points[3].checkpoint: ...") and derives groups and hash.
// `iterations_scale` (in (0, 100]) multiplies base and point iteration counts,
// lr_decay_every and checkpoints (rounded, at least 1 where nonzero), and
// becomes part of the plan (and its hash).
Plan ParsePlan(const nlohmann::json& json, const std::string& source, double iterations_scale = 1);
// The canonical JSON of a plan (what plan.json holds; ParsePlan reads it back
// to the same plan and hash).
nlohmann::json PlanToJson(const Plan& plan);

// Reads DIR/plan.json, DIR/slice.json and DIR/points/*.json of each slice
// directory and merges them: refuses (CommandError kInvalid) slices of
// different plans, a slice given twice, a point present in two directories,
// a result of another plan, and, unless allow_missing, points that no
// directory holds. The merged document: {"format", "version", "plan",
// "plan_hash", "slices": [...], "points": [results in plan order], "missing": [ids]}.
nlohmann::json MergeResults(const std::vector<std::filesystem::path>& dirs, bool allow_missing);

// Writes `doc` (markdown) and PNG plots plus results.json into `figures`.
// Returns the files written.
std::vector<std::filesystem::path> WriteReport(const nlohmann::json& merged, const std::filesystem::path& doc,
                                               const std::filesystem::path& figures);

struct RunOptions {
  std::string plan_file;            // "" = the built-in plan
  double iterations_scale = 1;
  std::string slice = "0/1";
  std::filesystem::path out = "sweep-out";
  int parallel = 2;                 // sessions in flight (and the private daemon's max_running_virtual)
  int decode_repeats = 1;           // evaluations per point; the decode time is their minimum
  // Point ids: run only the sessions holding them (in this order), e.g. a
  // long session started beside a running slice; slice.json is then left as
  // the slice's own run keeps it.
  std::vector<std::string> only;
};
// Runs the slice's points through the daemon at --server, or a private one.
void RunSweep(const GlobalOptions& globals, const RunOptions& options);

// The batch system this process runs under, from the variables it sets:
// {"name": "slurm", "job_id", "array_job_id", "array_task_id", "cluster",
// "node", "restarts", "version" (SLTUNE_SCHEDULER_VERSION, which sweep.sbatch
// exports)}, {"name": "kubernetes", "completion_index", "pod"}, or null.
// `sweep run` records it in slice.json ("scheduler").
nlohmann::json SchedulerFromEnvironment();
// The report's sentence on where the slices ran ("Slurm 22.05.8 (cluster c):
// slice 0/2 as job 7_0 on node vm and ..."); "" when no slice recorded one.
std::string SchedulersText(const nlohmann::json& slices);
// The most sessions in flight at once over the merged slices: the sum of the
// `parallel` of the slices running at the moment one of them started (slices
// on different machines count as if they shared one: a bound). At least the
// largest slice's own `parallel`.
int MostSessionsAtOnce(const nlohmann::json& slices);

// sweep plan | run | merge | report
void AddSweepCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals);

}  // namespace sweep
}  // namespace sltune::client
