// Sweep plans, slices and merging (sweep.h): pure functions of files and
// JSON, no daemon.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <optional>
#include <set>
#include <tuple>
#include <vector>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/spec.h"
#include "sltune/core/limits.h"
#include "sweep.h"

namespace sltune::client::sweep {
namespace {

using json = nlohmann::json;

[[noreturn]] void Invalid(const std::string& message) { throw CommandError(ExitCode::kInvalid, message); }

// Strict decimal integer: digits only (no sign, no spaces), at most 9 digits.
bool ParseCount(const std::string& text, int* value) {
  if (text.empty() || text.size() > 9) return false;
  for (char c : text)
    if (c < '0' || c > '9') return false;
  *value = std::stoi(text);
  return true;
}

bool ValidId(const std::string& id) {
  if (id.empty() || id.size() > 64 || id[0] == '.') return false;
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '=' || c == '+' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string Fnv1a64(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return buffer;
}

int ScaleCount(int value, double scale) {
  if (value <= 0 || scale == 1) return value;
  return std::max(1, static_cast<int>(std::lround(value * scale)));
}

void ScaleSpec(json& spec, double scale) {
  for (const char* key : {"iterations", "lr_decay_every", "refinement_iterations"})
    if (spec.contains(key) && spec[key].is_number_integer()) spec[key] = ScaleCount(spec[key].get<int>(), scale);
}

template <typename T>
T Get(const json& object, const std::string& key, const T& fallback, const std::string& where) {
  if (!object.contains(key)) return fallback;
  try {
    return object.at(key).get<T>();
  } catch (const json::exception&) {
    Invalid(where + "." + key + ": wrong type (" + object.at(key).dump() + ")");
  }
}

json ReadJsonFile(const std::filesystem::path& path) {
  return ParseJsonText(ReadFile(path), path.string());
}

json PointJson(const std::string& id, const std::string& factor, const json& value, const json& spec,
               const std::string& family = "paper") {
  return {{"id", id}, {"factor", factor}, {"family", family}, {"value", value}, {"spec", spec}};
}

// A point of the tuned schedule (issue 18): its own spec, not the paper's base.
json TunedPoint(const std::string& id, const std::string& factor, const json& value, const json& spec,
                int checkpoint = -1) {
  json point = PointJson(id, factor, value, spec, "tuned");
  point["use_base"] = false;
  if (checkpoint > 0) point["checkpoint"] = checkpoint;
  return point;
}

// {key: value}, or {} when value is the daemon's default (TuningSpec in
// tuner.proto): a point at the default is the base session itself, trained once.
json Override(const std::string& key, const json& value, const json& default_value) {
  if (value == default_value) return json::object();
  return {{key, value}};
}

}  // namespace

Slice ParseSlice(const std::string& text, const std::string& flag) {
  const auto slash = text.find('/');
  Slice slice;
  if (slash == std::string::npos || !ParseCount(text.substr(0, slash), &slice.index) ||
      !ParseCount(text.substr(slash + 1), &slice.count))
    throw CommandError(ExitCode::kUsage, flag + ": expected i/n, two integers with 0 <= i < n (e.g. 0/4), got \"" +
                                             text + "\"");
  if (slice.count < 1 || slice.count > 100000)
    throw CommandError(ExitCode::kUsage,
                       flag + ": " + text + ": n must be in [1, 100000], got " + std::to_string(slice.count));
  if (slice.index >= slice.count)
    throw CommandError(ExitCode::kUsage, flag + ": " + text + ": i must be in [0, " + std::to_string(slice.count - 1) +
                                             "], got " + std::to_string(slice.index));
  return slice;
}

bool ApiHasPresets() { return v1::TuningSpec::descriptor()->FindFieldByName("preset") != nullptr; }

json DefaultPlanJson(bool with_presets) {
  json plan = {
      {"format", kPlanFormat},
      {"version", 1},
      {"name", "default"},
      {"description",
       "Two schedule families. `paper`: one factor at a time around the paper's defaults (core::SessionSpec) "
       "shortened to 400 iterations, the iteration curve from checkpoints of one 1000-iteration session (the paper "
       "preset, which is the defaults), decode windows re-decoding the base session's patterns. `tuned` (issue 18): "
       "the presets "
       "fast, balanced and accurate, the iteration curve of the balanced settings, K, and a ladder of the changes "
       "from the paper's schedule to balanced, one at a time and cumulative, each 300 iterations. Tuned on "
       "sim:board, scored on sim:objects."},
      {"train_rig", "sim:board"},
      {"test_rig", "sim:objects"},
      {"capture_rate_hz", 15},
      {"checkpoint_interval", 50},
      {"base", {{"iterations", 400}}},
  };
  json points = json::array();
  for (int k = 3; k <= 8; ++k) points.push_back(PointJson("K=" + std::to_string(k), "num_patterns", k, Override("num_patterns", k, 4)));
  for (const char* decoder : {"zncc", "zncc3", "zncc5", "zncc7", "zncc-nn3", "zncc-nn5"})
    points.push_back(PointJson(std::string("decoder=") + decoder, "decoder", decoder, Override("decoder", decoder, "zncc-nn5")));
  // The iteration curve: 0 = the initial patterns (a session of 0 iterations,
  // same seed); the others are checkpoints of one 1000-iteration session, the
  // paper's schedule (so its end is also the paper preset).
  points.push_back(PointJson("iterations=0", "iterations", 0, {{"iterations", 0}}));
  for (int c : {100, 200, 300, 400, 700, 1000}) {
    json point = PointJson("iterations=" + std::to_string(c), "iterations", c, {{"iterations", 1000}});
    point["checkpoint"] = c;
    points.push_back(point);
  }
  for (int b : {4, 7, 10}) points.push_back(PointJson("B=" + std::to_string(b), "jacobian_stride", b, Override("jacobian_stride", b, 7)));
  for (int j : {5, 15, 45})
    points.push_back(PointJson("jacobian_interval=" + std::to_string(j), "jacobian_interval", j,
                           Override("jacobian_interval", j, 15)));
  for (int s : {1, 2, 4})
    points.push_back(PointJson("jacobian_samples=" + std::to_string(s), "jacobian_samples", s, Override("jacobian_samples", s, 1)));
  for (int g : {25, 50, 200})
    points.push_back(
        PointJson("ground_truth_interval=" + std::to_string(g), "ground_truth_interval", g,
              Override("ground_truth_interval", g, 50)));
  for (const auto& [id, fraction] : std::vector<std::pair<std::string, double>>{{"0.05", 0.05}, {"0.15", 0.15}, {"0.3", 0.3}})
    points.push_back(PointJson("minibatch=" + id, "minibatch_fraction", fraction,
                           Override("minibatch_fraction", fraction, 0.15)));
  // Decode windows of the base session's patterns: full search; the columns
  // sim:objects' pixels see (101 .. 1003 of N = 1024, measured by decoding a
  // 20-pattern Gray code: a working-range window that loses no pixel); then
  // the middle half and quarter of the projector, which lose the pixels
  // outside them.
  for (const auto& [lo, hi] : std::vector<std::pair<int, int>>{{-1, -1}, {96, 1007}, {256, 767}, {384, 639}}) {
    const bool full = lo < 0;
    const std::string value = full ? "full" : std::to_string(lo) + "-" + std::to_string(hi);
    json point = PointJson("window=" + value, "column_window", value, json::object());
    if (!full) {
      point["min_column"] = lo;
      point["max_column"] = hi;
    }
    points.push_back(point);
  }
  if (with_presets) {
    // The tuned presets differ only in their iterations, so accurate's session
    // (its 600 iterations stated, to allow checkpoints) is also the tuned
    // iteration curve; fast and balanced run as sessions of their own, which
    // must score as the curve's checkpoints at 150 and 300 do.
    const json curve = {{"preset", "accurate"}, {"iterations", 600}};
    for (const char* preset : {"fast", "balanced"})
      points.push_back(TunedPoint(std::string("preset=") + preset, "preset", preset, {{"preset", preset}}));
    points.push_back(TunedPoint("preset=accurate", "preset", "accurate", curve));
    // The paper preset is the defaults: the iteration curve's session.
    points.push_back(PointJson("preset=paper", "preset", "paper", {{"iterations", 1000}}));
    for (int c : {50, 100, 150, 200, 250, 300, 400, 500, 600})
      points.push_back(TunedPoint("tuned_iterations=" + std::to_string(c), "tuned_iterations", c, curve, c < 600 ? c : -1));
    for (int k : {6, 8})
      points.push_back(TunedPoint("tuned_K=" + std::to_string(k), "tuned_num_patterns", k,
                                  {{"preset", "balanced"}, {"num_patterns", k}}));
    // What each change bought: from the paper's schedule at 300 iterations
    // (the iteration curve's checkpoint) to balanced, cumulatively.
    json first = PointJson("ladder=0.paper", "ladder", "0 paper (RMSprop 1e-3, initial mean square 1)", {{"iterations", 1000}});
    first["checkpoint"] = 300;
    points.push_back(first);
    const json adam = "OPTIMIZER_KIND_ADAM";
    const std::vector<std::tuple<std::string, std::string, json>> ladder = {
        {"1.ms0", "1 + initial mean square 0", {{"iterations", 300}, {"rmsprop_initial_mean_square", 0}}},
        {"2.adam", "2 Adam instead (1e-3)", {{"iterations", 300}, {"optimizer", adam}}},
        {"3.lr3e-3", "3 + learning rate 3e-3", {{"iterations", 300}, {"optimizer", adam}, {"learning_rate", 0.003}}},
        {"4.lr1e-2", "4 + learning rate 1e-2", {{"iterations", 300}, {"optimizer", adam}, {"learning_rate", 0.01}}},
        {"5.balanced", "5 + Jacobian every 30, ground truth every 100 (= balanced)", {{"preset", "balanced"}}},
        {"6.minibatch", "6 + minibatch 0.3 (compute only)", {{"preset", "balanced"}, {"minibatch_fraction", 0.3}}},
        {"7.J60", "7 (5) + Jacobian every 60", {{"preset", "balanced"}, {"jacobian_interval", 60}}},
        {"8.adaptive", "8 (7) + also at RMS change 0.02 (adaptive probing)",
         {{"preset", "balanced"}, {"jacobian_interval", 60}, {"jacobian_change", 0.02}}},
        {"9.converged", "9 (5) up to 600 iterations, until converged",
         {{"preset", "balanced"}, {"iterations", 600}, {"until_converged", true}}},
    };
    for (const auto& [id, value, spec] : ladder) points.push_back(TunedPoint("ladder=" + id, "ladder", value, spec));
  }
  plan["points"] = points;
  return plan;
}

std::vector<int> Plan::PointsOf(const Slice& slice) const {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(points.size()); ++i)
    if (slice.Holds(points[static_cast<std::size_t>(i)].group)) out.push_back(i);
  return out;
}

int Plan::FindPoint(const std::string& id) const {
  for (int i = 0; i < static_cast<int>(points.size()); ++i)
    if (points[static_cast<std::size_t>(i)].id == id) return i;
  return -1;
}

Plan ParsePlan(const json& in, const std::string& source, double iterations_scale) {
  if (!in.is_object()) Invalid(source + ": a sweep plan must be a JSON object");
  if (!(iterations_scale > 0 && iterations_scale <= 100))
    Invalid(source + ": iterations scale must be in (0, 100], got " + std::to_string(iterations_scale));
  static const std::set<std::string> kPlanKeys = {"format", "version", "name", "description", "train_rig",
                                                  "test_rig", "capture_rate_hz", "checkpoint_interval",
                                                  "iterations_scale", "base", "points"};
  for (const auto& [key, unused] : in.items())
    if (!kPlanKeys.count(key)) Invalid(source + ": unknown field \"" + key + "\"");
  if (Get<std::string>(in, "format", "", source) != kPlanFormat)
    Invalid(source + ": format must be \"" + std::string(kPlanFormat) + "\"");
  if (Get<int>(in, "version", 0, source) != 1) Invalid(source + ": version must be 1");
  Plan plan;
  plan.name = Get<std::string>(in, "name", "sweep", source);
  plan.description = Get<std::string>(in, "description", "", source);
  plan.train_rig = Get<std::string>(in, "train_rig", plan.train_rig, source);
  plan.test_rig = Get<std::string>(in, "test_rig", plan.test_rig, source);
  plan.capture_rate_hz = Get<double>(in, "capture_rate_hz", plan.capture_rate_hz, source);
  plan.checkpoint_interval = ScaleCount(Get<int>(in, "checkpoint_interval", plan.checkpoint_interval, source), iterations_scale);
  plan.iterations_scale = Get<double>(in, "iterations_scale", 1.0, source) * iterations_scale;
  if (plan.train_rig.empty() || plan.test_rig.empty()) Invalid(source + ": train_rig and test_rig are required");
  if (!core::kCaptureRateRange.Contains(plan.capture_rate_hz))
    Invalid(source + ": capture_rate_hz must be in " + core::kCaptureRateRange.Text() + ", got " +
            core::FormatNumber(plan.capture_rate_hz));
  if (!core::kIntervalRange.Contains(plan.checkpoint_interval))
    Invalid(source + ": checkpoint_interval must be in " + core::kIntervalRange.Text() + ", got " +
            std::to_string(plan.checkpoint_interval));
  plan.base = Get<json>(in, "base", json::object(), source);
  if (!plan.base.is_object()) Invalid(source + ": base must be an object of TuningSpec fields");
  ScaleSpec(plan.base, iterations_scale);
  const json points = Get<json>(in, "points", json::array(), source);
  if (!points.is_array() || points.empty()) Invalid(source + ": points must be a non-empty array");
  std::map<std::string, int> group_of_key;
  std::set<std::string> ids;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::string where = source + ": points[" + std::to_string(i) + "]";
    const json& p = points[i];
    if (!p.is_object()) Invalid(where + ": must be an object");
    static const std::set<std::string> kPointKeys = {"id", "factor", "family", "value", "spec", "use_base",
                                                     "checkpoint", "min_column", "max_column"};
    for (const auto& [key, unused] : p.items())
      if (!kPointKeys.count(key)) Invalid(where + ": unknown field \"" + key + "\"");
    sweep::Point point;
    point.id = Get<std::string>(p, "id", "", where);
    if (!ValidId(point.id))
      Invalid(where + ".id: 1 to 64 of A-Z a-z 0-9 . _ = + -, not starting with '.', got \"" + point.id + "\"");
    if (!ids.insert(point.id).second) Invalid(where + ".id: \"" + point.id + "\" is used twice");
    point.factor = Get<std::string>(p, "factor", "", where);
    if (point.factor.empty()) Invalid(where + ".factor: required");
    point.family = Get<std::string>(p, "family", "", where);
    point.value = Get<json>(p, "value", json(), where);
    if (!point.value.is_number() && !point.value.is_string()) Invalid(where + ".value: a number or a string");
    point.spec = Get<json>(p, "spec", json::object(), where);
    if (!point.spec.is_object()) Invalid(where + ".spec: must be an object of TuningSpec fields");
    ScaleSpec(point.spec, iterations_scale);
    point.use_base = Get<bool>(p, "use_base", true, where);
    point.checkpoint = ScaleCount(Get<int>(p, "checkpoint", -1, where), iterations_scale);
    point.min_column = Get<int>(p, "min_column", -1, where);
    point.max_column = Get<int>(p, "max_column", -1, where);
    if (point.min_column < -1 || point.max_column < -1 ||
        (point.min_column >= 0 && point.max_column >= 0 && point.min_column > point.max_column))
      Invalid(where + ": min_column and max_column must be -1 (the projector's end) or columns with min <= max, got " +
              std::to_string(point.min_column) + " and " + std::to_string(point.max_column));
    point.effective_spec = point.use_base ? plan.base : json::object();
    for (const auto& [key, value] : point.spec.items()) point.effective_spec[key] = value;
    // The daemon checks ranges; here only that every field exists and has the right type.
    (void)ParseTuningSpecJson(point.effective_spec.dump(), where + ".spec");
    const std::string key = point.effective_spec.dump();
    auto [found, inserted] = group_of_key.emplace(key, static_cast<int>(plan.groups.size()));
    if (inserted) {
      Group group;
      group.spec = point.effective_spec;
      group.iterations = point.effective_spec.contains("iterations") ? point.effective_spec["iterations"].get<int>()
                         : point.effective_spec.contains("preset")    ? -1
                                                                      : 1000;
      plan.groups.push_back(group);
    }
    point.group = found->second;
    Group& group = plan.groups[static_cast<std::size_t>(point.group)];
    if (point.checkpoint >= 0) {
      if (group.iterations < 0)
        Invalid(where + ".checkpoint: needs the session's iterations in its spec (a preset sets its own)");
      if (point.checkpoint > group.iterations)
        Invalid(where + ".checkpoint must be in [1, " + std::to_string(group.iterations) + "] (the session's iterations), got " +
                std::to_string(point.checkpoint));
      if (point.checkpoint == group.iterations) {
        point.checkpoint = -1;  // the end
      } else if (point.checkpoint == 0) {
        Invalid(where + ".checkpoint: the daemon keeps no checkpoint at iteration 0; use a point whose spec has "
                        "iterations 0 (the initial patterns)");
      } else if (point.checkpoint % plan.checkpoint_interval != 0) {
        Invalid(where + ".checkpoint must be a multiple of checkpoint_interval " +
                std::to_string(plan.checkpoint_interval) + " or the session's iterations, got " +
                std::to_string(point.checkpoint));
      } else if (std::find(group.checkpoints.begin(), group.checkpoints.end(), point.checkpoint) ==
                 group.checkpoints.end()) {
        group.checkpoints.push_back(point.checkpoint);
      }
    }
    group.points.push_back(static_cast<int>(plan.points.size()));
    plan.points.push_back(std::move(point));
  }
  for (Group& group : plan.groups) std::sort(group.checkpoints.begin(), group.checkpoints.end());
  plan.hash = Fnv1a64(PlanToJson(plan).dump());
  return plan;
}

json PlanToJson(const Plan& plan) {
  json out = {{"format", kPlanFormat},
              {"version", 1},
              {"name", plan.name},
              {"description", plan.description},
              {"train_rig", plan.train_rig},
              {"test_rig", plan.test_rig},
              {"capture_rate_hz", plan.capture_rate_hz},
              {"checkpoint_interval", plan.checkpoint_interval},
              {"iterations_scale", plan.iterations_scale},
              {"base", plan.base}};
  json points = json::array();
  for (const sweep::Point& p : plan.points) {
    json point = {{"id", p.id}, {"factor", p.factor}, {"value", p.value}, {"spec", p.spec}};
    if (!p.use_base) point["use_base"] = false;
    if (!p.family.empty()) point["family"] = p.family;
    if (p.checkpoint >= 0) point["checkpoint"] = p.checkpoint;
    if (p.min_column >= 0) point["min_column"] = p.min_column;
    if (p.max_column >= 0) point["max_column"] = p.max_column;
    points.push_back(point);
  }
  out["points"] = points;
  return out;
}

json MergeResults(const std::vector<std::filesystem::path>& dirs, bool allow_missing) {
  if (dirs.empty()) Invalid("sweep merge: no slice directories given");
  std::optional<Plan> plan;
  std::string first_dir;
  std::map<std::string, std::string> slice_dir;  // "i/n" -> dir
  std::map<std::string, std::string> point_dir;  // point id -> dir
  std::map<std::string, json> results;
  json slices = json::array();
  for (const auto& dir : dirs) {
    const std::string name = dir.string();
    if (!std::filesystem::is_directory(dir)) Invalid(name + ": not a directory (give the --out of sweep run)");
    const Plan this_plan = ParsePlan(ReadJsonFile(dir / "plan.json"), (dir / "plan.json").string());
    if (!plan) {
      plan = this_plan;
      first_dir = name;
    } else if (this_plan.hash != plan->hash) {
      Invalid(name + ": its plan (" + this_plan.name + ", " + this_plan.hash + ") differs from " + first_dir + "'s (" +
              plan->name + ", " + plan->hash + "): slices of different plans cannot be merged");
    }
    const json slice = ReadJsonFile(dir / "slice.json");
    const std::string label = Get<std::string>(slice, "slice", "", name + "/slice.json");
    if (Get<std::string>(slice, "plan_hash", "", name + "/slice.json") != plan->hash)
      Invalid(name + "/slice.json: made for another plan (" + slice.value("plan_hash", "") + ")");
    if (auto [it, inserted] = slice_dir.emplace(label, name); !inserted)
      Invalid("slice " + label + " is given twice: " + it->second + " and " + name);
    const Slice parsed = ParseSlice(label, name + "/slice.json: slice");
    slices.push_back(slice);
    const auto points_dir = dir / "points";
    if (!std::filesystem::is_directory(points_dir)) continue;
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(points_dir))
      if (entry.path().extension() == ".json") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    for (const auto& file : files) {
      json result = ReadJsonFile(file);
      const std::string id = Get<std::string>(result, "id", "", file.string());
      const int index = plan->FindPoint(id);
      if (index < 0) Invalid(file.string() + ": point \"" + id + "\" is not in the plan");
      if (Get<std::string>(result, "plan_hash", "", file.string()) != plan->hash)
        Invalid(file.string() + ": a result of another plan (" + result.value("plan_hash", "") + ")");
      if (!parsed.Holds(plan->points[static_cast<std::size_t>(index)].group))
        Invalid(file.string() + ": point \"" + id + "\" does not belong to slice " + label);
      if (auto [it, inserted] = point_dir.emplace(id, name); !inserted)
        Invalid("point \"" + id + "\" is in two slice directories: " + it->second + " and " + name +
                " (overlapping slices)");
      results[id] = std::move(result);
    }
  }
  json merged = {{"format", kResultsFormat}, {"version", 1}, {"plan", PlanToJson(*plan)}, {"plan_hash", plan->hash},
                 {"slices", slices}};
  json points = json::array(), missing = json::array();
  for (const sweep::Point& p : plan->points) {
    if (auto it = results.find(p.id); it != results.end())
      points.push_back(it->second);
    else
      missing.push_back(p.id);
  }
  if (!missing.empty() && !allow_missing) {
    std::string list;
    for (std::size_t i = 0; i < missing.size() && i < 8; ++i) list += (i ? ", " : "") + missing[i].get<std::string>();
    if (missing.size() > 8) list += ", ...";
    Invalid("sweep merge: " + std::to_string(missing.size()) + " of " + std::to_string(plan->points.size()) +
            " points have no result (" + list + "): run the slices that hold them, or give --allow-missing");
  }
  merged["points"] = points;
  merged["missing"] = missing;
  return merged;
}

}  // namespace sltune::client::sweep
