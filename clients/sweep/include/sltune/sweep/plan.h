// Sweep plans and slices: one-factor-at-a-time sweeps of the tuning settings
// around a stated base, measuring accuracy (on the test rig) against cost.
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
// point of those groups. docs/sweep-plans.md describes the file.
//
// Pure functions of JSON: errors are Status (INVALID_ARGUMENT, the message
// naming the source and the field), nothing is thrown for bad input.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/sweep/plan_schema.h"

namespace sltune::sweep {

// Slice i of n: 0 <= i < n.
struct Slice {
  int index = 0;
  int count = 1;
  std::string ToString() const { return std::to_string(index) + "/" + std::to_string(count); }
  bool Holds(int group) const { return group % count == index; }
};

// "i/n" with integers 0 <= i < n <= 100000. The error's message names `flag`
// and the range, e.g. `--slice: 3/2: i must be in [0, 1]`.
core::StatusOr<Slice> ParseSlice(const std::string& text, const std::string& flag = "--slice");

struct Point {
  std::string id;      // [A-Za-z0-9._=+-]{1,64}, unique; names its result file
  std::string factor;  // the table it belongs to, e.g. "num_patterns"
  // The schedule family it belongs to, e.g. "paper" or "tuned"; the report
  // draws each family's Pareto front on one plot. "" = none.
  std::string family;
  nlohmann::json value;  // the factor's value (number or string), as shown in tables
  nlohmann::json spec = nlohmann::json::object();  // TuningSpec fields (proto names), over the base
  bool use_base = true;                            // false: `spec` alone (e.g. a preset)
  int checkpoint = -1;  // evaluate after this many iterations of its session; -1 = at the end
  int min_column = -1, max_column = -1;  // decode window; -1 = the projector's ends
  // Derived by ParsePlan.
  nlohmann::json effective_spec;
  int group = -1;
};

// A reference: a classic code evaluated as it is on the test rig (Evaluate with
// PatternSource.code; no session, no training), once, by slice kReferenceSlice.
struct Reference {
  std::string id;        // as a point's; names DIR/references/ID.json
  std::string code;      // PatternSource.code: "gray", "gray-ps", "mps16", ...
  int num_patterns = 0;  // K; 0 = the code's own (gray, gray-ps) or the daemon's default
  std::string decoder;   // DecoderSource.spec; "" = the daemon's default for the code
};

struct Group {
  nlohmann::json spec;  // the session's TuningSpec (JSON, proto names)
  // Total iterations of the session (its spec, else the daemon's default);
  // -1 when a preset sets them.
  int iterations = kDaemonDefaultIterations;
  std::vector<int> points;  // indices into Plan::points
  std::vector<int>
      checkpoints;  // intermediate iterations to keep patterns of (0 < c < iterations), ascending
};

struct Plan {
  std::string name;
  std::string description;
  std::string train_rig = kDefaultTrainRig;
  std::string test_rig = kDefaultTestRig;
  double capture_rate_hz = kDefaultCaptureRateHz;        // for "rig time": captures / rate
  int checkpoint_interval = kDefaultCheckpointInterval;  // of every session
  double iterations_scale = 1;  // applied to every iteration count and checkpoint
  nlohmann::json base = nlohmann::json::object();
  std::vector<Point> points;
  std::vector<Reference> references;
  // Derived.
  std::vector<Group> groups;
  std::string hash;  // "fnv1a64:HEX" of the canonical plan JSON

  std::vector<int> PointsOf(const Slice& slice) const;  // indices, plan order
  int FindPoint(const std::string& id) const;           // -1 when absent
  int FindReference(const std::string& id) const;       // -1 when absent
};

// Checks that a point's effective spec is a TuningSpec (every field exists and
// has the right type; the daemon checks ranges). `where` names the point,
// e.g. "plan.json: points[3].spec". The CLI checks against its API.
using SpecCheck = std::function<core::Status(const nlohmann::json& spec, const std::string& where)>;

// The built-in plan (docs/tradeoffs.md): the defaults with iterations = 400.
// With `with_presets`, the `tuned` family: TuningSpec.preset fast, balanced,
// accurate, their iteration curve and the ladder from the paper's schedule.
nlohmann::json DefaultPlanJson(bool with_presets);

// Validates a plan (errors name `source` and the field: "plan.json:
// points[3].checkpoint: ...") and derives groups and hash. `iterations_scale`
// (in (0, 100]) multiplies base and point iteration counts, lr_decay_every
// and checkpoints (rounded, at least 1 where nonzero; a checkpoint then also to
// the nearest multiple of the scaled checkpoint_interval, or the session's end
// when that reaches it, so that any scale in the range works), and becomes
// part of the plan (and its hash). `check_spec`, when given, checks every effective spec.
core::StatusOr<Plan> ParsePlan(const nlohmann::json& json, const std::string& source,
                               double iterations_scale = 1, const SpecCheck& check_spec = {});
// The canonical JSON of a plan (what plan.json holds; ParsePlan reads it back
// to the same plan and hash).
nlohmann::json PlanToJson(const Plan& plan);

}  // namespace sltune::sweep
