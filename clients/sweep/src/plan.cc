// Sweep plans and slices (plan.h): parsing, validation, groups and the hash.
#include "sltune/sweep/plan.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <set>

#include "sltune/core/shown.h"

namespace sltune::sweep {
namespace {

using json = nlohmann::json;
using core::InvalidArgument;
using core::Status;

// Strict decimal integer: digits only (no sign, no spaces), at most 9 digits.
bool ParseCount(const std::string& text, int* value) {
  if (text.empty() || text.size() > 9) return false;
  for (char c : text)
    if (c < '0' || c > '9') return false;
  *value = std::stoi(text);
  return true;
}

bool ValidId(const std::string& id) {
  if (id.empty() || id.size() > static_cast<std::size_t>(kMaxIdLength) || id[0] == '.')
    return false;
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '=' || c == '+' || c == '-';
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
    if (spec.contains(key) && spec[key].is_number_integer())
      spec[key] = ScaleCount(spec[key].get<int>(), scale);
}

// Reads object[key] into *value when present (else leaves the default there).
template <typename T>
Status ReadKey(const json& object, const std::string& key, T* value, const std::string& where) {
  if (!object.contains(key)) return Status::Ok();
  try {
    *value = object.at(key).get<T>();
  } catch (const json::exception&) {
    return InvalidArgument(where + "." + key + ": wrong type (" + object.at(key).dump() + ")");
  }
  return Status::Ok();
}

Status CheckKeys(const json& object, const std::vector<KeySchema>& keys, const std::string& where) {
  for (const auto& item : object.items()) {
    const std::string& key = item.key();
    if (std::none_of(keys.begin(), keys.end(), [&](const KeySchema& k) { return k.name == key; }))
      return InvalidArgument(where + ": unknown field \"" + key + "\"");
  }
  return Status::Ok();
}

Status ReadPlanHeader(const json& in, const std::string& source, double iterations_scale,
                      Plan* plan) {
  if (!in.is_object()) return InvalidArgument(source + ": a sweep plan must be a JSON object");
  if (!kIterationsScaleRange.Contains(iterations_scale))
    return InvalidArgument(source + ": iterations_scale must be in " +
                           kIterationsScaleRange.Text() + ", got " +
                           core::FormatNumber(iterations_scale));
  SLTUNE_RETURN_IF_ERROR(CheckKeys(in, PlanKeys(), source));
  std::string format;
  int version = 0;
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "format", &format, source));
  if (format != kPlanFormat)
    return InvalidArgument(source + ": format must be \"" + std::string(kPlanFormat) + "\"");
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "version", &version, source));
  if (version != kPlanVersion)
    return InvalidArgument(source + ": version must be " + std::to_string(kPlanVersion));
  plan->name = kDefaultPlanName;
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "name", &plan->name, source));
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "description", &plan->description, source));
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "train_rig", &plan->train_rig, source));
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "test_rig", &plan->test_rig, source));
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "capture_rate_hz", &plan->capture_rate_hz, source));
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "checkpoint_interval", &plan->checkpoint_interval, source));
  plan->checkpoint_interval = ScaleCount(plan->checkpoint_interval, iterations_scale);
  double recorded_scale = 1;
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "iterations_scale", &recorded_scale, source));
  plan->iterations_scale = recorded_scale * iterations_scale;
  if (plan->train_rig.empty() || plan->test_rig.empty())
    return InvalidArgument(source + ": train_rig and test_rig are required");
  if (!core::kCaptureRateRange.Contains(plan->capture_rate_hz))
    return InvalidArgument(source + ": capture_rate_hz must be in " +
                           core::kCaptureRateRange.Text() + ", got " +
                           core::FormatNumber(plan->capture_rate_hz));
  if (!core::kIntervalRange.Contains(plan->checkpoint_interval))
    return InvalidArgument(source + ": checkpoint_interval must be in " +
                           core::kIntervalRange.Text() + ", got " +
                           std::to_string(plan->checkpoint_interval));
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "base", &plan->base, source));
  if (!plan->base.is_object())
    return InvalidArgument(source + ": base must be an object of TuningSpec fields");
  ScaleSpec(plan->base, iterations_scale);
  return Status::Ok();
}

// One entry of `points`, before it joins a group.
Status ReadPoint(const json& p, const std::string& where, double iterations_scale, Point* point) {
  if (!p.is_object()) return InvalidArgument(where + ": must be an object");
  SLTUNE_RETURN_IF_ERROR(CheckKeys(p, PointKeys(), where));
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "id", &point->id, where));
  if (!ValidId(point->id))
    return InvalidArgument(where + ".id: 1 to " + std::to_string(kMaxIdLength) + " of " +
                           kIdCharacters + ", not starting with '.', got \"" + point->id + "\"");
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "factor", &point->factor, where));
  if (point->factor.empty()) return InvalidArgument(where + ".factor: required");
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "family", &point->family, where));
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "value", &point->value, where));
  if (!point->value.is_number() && !point->value.is_string())
    return InvalidArgument(where + ".value: a number or a string");
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "spec", &point->spec, where));
  if (!point->spec.is_object())
    return InvalidArgument(where + ".spec: must be an object of TuningSpec fields");
  ScaleSpec(point->spec, iterations_scale);
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "use_base", &point->use_base, where));
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "checkpoint", &point->checkpoint, where));
  point->checkpoint = ScaleCount(point->checkpoint, iterations_scale);
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "min_column", &point->min_column, where));
  SLTUNE_RETURN_IF_ERROR(ReadKey(p, "max_column", &point->max_column, where));
  if (point->min_column < -1 || point->max_column < -1 ||
      (point->min_column >= 0 && point->max_column >= 0 && point->min_column > point->max_column))
    return InvalidArgument(
        where +
        ": min_column and max_column must be -1 (the projector's end) or columns with min <= max, "
        "got " +
        std::to_string(point->min_column) + " and " + std::to_string(point->max_column));
  return Status::Ok();
}

// One entry of `references`.
Status ReadReference(const json& r, const std::string& where, Reference* reference) {
  if (!r.is_object()) return InvalidArgument(where + ": must be an object");
  SLTUNE_RETURN_IF_ERROR(CheckKeys(r, ReferenceKeys(), where));
  SLTUNE_RETURN_IF_ERROR(ReadKey(r, "id", &reference->id, where));
  if (!ValidId(reference->id))
    return InvalidArgument(where + ".id: 1 to " + std::to_string(kMaxIdLength) + " of " +
                           kIdCharacters + ", not starting with '.', got " + core::Shown(reference->id));
  SLTUNE_RETURN_IF_ERROR(ReadKey(r, "code", &reference->code, where));
  if (reference->code.empty()) return InvalidArgument(where + ".code: required");
  SLTUNE_RETURN_IF_ERROR(ReadKey(r, "num_patterns", &reference->num_patterns, where));
  if (!kReferencePatternsRange.Contains(reference->num_patterns))
    return InvalidArgument(where + ".num_patterns must be in " + kReferencePatternsRange.Text() +
                           " (0 = the code's own K), got " +
                           std::to_string(reference->num_patterns));
  SLTUNE_RETURN_IF_ERROR(ReadKey(r, "decoder", &reference->decoder, where));
  return Status::Ok();
}

Status ReadReferences(const json& in, const std::string& source, Plan* plan) {
  json references = json::array();
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "references", &references, source));
  if (!references.is_array())
    return InvalidArgument(source + ": references must be an array of reference codes");
  for (std::size_t i = 0; i < references.size(); ++i) {
    const std::string where = source + ": references[" + std::to_string(i) + "]";
    Reference reference;
    SLTUNE_RETURN_IF_ERROR(ReadReference(references[i], where, &reference));
    if (plan->FindPoint(reference.id) >= 0 || plan->FindReference(reference.id) >= 0)
      return InvalidArgument(where + ".id: \"" + reference.id +
                             "\" is used twice (ids are unique among points and references)");
    plan->references.push_back(std::move(reference));
  }
  return Status::Ok();
}

int SessionIterations(const json& spec) {
  if (spec.contains("iterations")) return spec["iterations"].get<int>();
  return spec.contains("preset") ? -1 : kDaemonDefaultIterations;
}

// The point's checkpoint against its session: kept as a checkpoint of the
// group, or turned into the end (-1) when it is the session's last iteration.
// `scaled`: the plan's counts were scaled (--iterations-scale), so that a
// checkpoint that was a multiple of the interval may no longer be one of the
// scaled interval: it is rounded to the nearest multiple (at least one), and
// becomes the end when that reaches the session's iterations.
Status PlaceCheckpoint(const std::string& where, int checkpoint_interval, bool scaled, Point* point,
                       Group* group) {
  if (point->checkpoint < 0) return Status::Ok();
  if (group->iterations < 0)
    return InvalidArgument(
        where + ".checkpoint: needs the session's iterations in its spec (a preset sets its own)");
  if (scaled && point->checkpoint > 0 && point->checkpoint < group->iterations &&
      point->checkpoint % checkpoint_interval != 0) {
    const long multiple = std::max(1L, std::lround(static_cast<double>(point->checkpoint) / checkpoint_interval));
    point->checkpoint = static_cast<int>(std::min<long>(multiple * checkpoint_interval, group->iterations));
  }
  if (point->checkpoint > group->iterations)
    return InvalidArgument(
        where + ".checkpoint must be in [1, " + std::to_string(group->iterations) +
        "] (the session's iterations), got " + std::to_string(point->checkpoint));
  if (point->checkpoint == group->iterations) {
    point->checkpoint = -1;  // the end
  } else if (point->checkpoint == 0) {
    return InvalidArgument(
        where +
        ".checkpoint: the daemon keeps no checkpoint at iteration 0; use a point whose spec has "
        "iterations 0 (the initial patterns)");
  } else if (point->checkpoint % checkpoint_interval != 0) {
    return InvalidArgument(where + ".checkpoint must be a multiple of checkpoint_interval " +
                           std::to_string(checkpoint_interval) +
                           " or the session's iterations, got " +
                           std::to_string(point->checkpoint));
  } else if (std::find(group->checkpoints.begin(), group->checkpoints.end(), point->checkpoint) ==
             group->checkpoints.end()) {
    group->checkpoints.push_back(point->checkpoint);
  }
  return Status::Ok();
}

}  // namespace

core::StatusOr<Slice> ParseSlice(const std::string& text, const std::string& flag) {
  const auto slash = text.find('/');
  Slice slice;
  if (slash == std::string::npos || !ParseCount(text.substr(0, slash), &slice.index) ||
      !ParseCount(text.substr(slash + 1), &slice.count))
    return InvalidArgument(
        flag + ": expected i/n, two integers with 0 <= i < n (e.g. 0/4), got \"" + text + "\"");
  if (!kSliceCountRange.Contains(slice.count))
    return InvalidArgument(flag + ": " + text + ": n must be in " + kSliceCountRange.Text() +
                           ", got " + std::to_string(slice.count));
  if (slice.index >= slice.count)
    return InvalidArgument(flag + ": " + text + ": i must be in [0, " +
                           std::to_string(slice.count - 1) + "], got " +
                           std::to_string(slice.index));
  return slice;
}

std::vector<int> Plan::PointsOf(const Slice& slice) const {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(points.size()); ++i)
    if (slice.Holds(points[static_cast<std::size_t>(i)].group)) out.push_back(i);
  return out;
}

int Plan::FindReference(const std::string& id) const {
  for (int i = 0; i < static_cast<int>(references.size()); ++i)
    if (references[static_cast<std::size_t>(i)].id == id) return i;
  return -1;
}

int Plan::FindPoint(const std::string& id) const {
  for (int i = 0; i < static_cast<int>(points.size()); ++i)
    if (points[static_cast<std::size_t>(i)].id == id) return i;
  return -1;
}

core::StatusOr<Plan> ParsePlan(const json& in, const std::string& source, double iterations_scale,
                               const SpecCheck& check_spec) {
  Plan plan;
  SLTUNE_RETURN_IF_ERROR(ReadPlanHeader(in, source, iterations_scale, &plan));
  json points = json::array();
  SLTUNE_RETURN_IF_ERROR(ReadKey(in, "points", &points, source));
  if (!points.is_array() || points.empty())
    return InvalidArgument(source + ": points must be a non-empty array");
  std::map<std::string, int> group_of_spec;
  std::set<std::string> ids;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::string where = source + ": points[" + std::to_string(i) + "]";
    Point point;
    SLTUNE_RETURN_IF_ERROR(ReadPoint(points[i], where, iterations_scale, &point));
    if (!ids.insert(point.id).second)
      return InvalidArgument(where + ".id: \"" + point.id + "\" is used twice");
    point.effective_spec = point.use_base ? plan.base : json::object();
    for (const auto& [key, value] : point.spec.items()) point.effective_spec[key] = value;
    if (check_spec) SLTUNE_RETURN_IF_ERROR(check_spec(point.effective_spec, where + ".spec"));
    if (point.effective_spec.contains("iterations") &&
        !point.effective_spec["iterations"].is_number())
      return InvalidArgument(where + ".spec.iterations: wrong type (" +
                             point.effective_spec["iterations"].dump() + ")");
    const auto [found, inserted] =
        group_of_spec.emplace(point.effective_spec.dump(), static_cast<int>(plan.groups.size()));
    if (inserted) {
      Group group;
      group.spec = point.effective_spec;
      group.iterations = SessionIterations(point.effective_spec);
      plan.groups.push_back(group);
    }
    point.group = found->second;
    Group& group = plan.groups[static_cast<std::size_t>(point.group)];
    SLTUNE_RETURN_IF_ERROR(
        PlaceCheckpoint(where, plan.checkpoint_interval, iterations_scale != 1, &point, &group));
    group.points.push_back(static_cast<int>(plan.points.size()));
    plan.points.push_back(std::move(point));
  }
  for (Group& group : plan.groups) std::sort(group.checkpoints.begin(), group.checkpoints.end());
  SLTUNE_RETURN_IF_ERROR(ReadReferences(in, source, &plan));
  plan.hash = Fnv1a64(PlanToJson(plan).dump());
  return plan;
}

json PlanToJson(const Plan& plan) {
  json out = {{"format", kPlanFormat},
              {"version", kPlanVersion},
              {"name", plan.name},
              {"description", plan.description},
              {"train_rig", plan.train_rig},
              {"test_rig", plan.test_rig},
              {"capture_rate_hz", plan.capture_rate_hz},
              {"checkpoint_interval", plan.checkpoint_interval},
              {"iterations_scale", plan.iterations_scale},
              {"base", plan.base}};
  json points = json::array();
  for (const Point& p : plan.points) {
    json point = {{"id", p.id}, {"factor", p.factor}, {"value", p.value}, {"spec", p.spec}};
    if (!p.use_base) point["use_base"] = false;
    if (!p.family.empty()) point["family"] = p.family;
    if (p.checkpoint >= 0) point["checkpoint"] = p.checkpoint;
    if (p.min_column >= 0) point["min_column"] = p.min_column;
    if (p.max_column >= 0) point["max_column"] = p.max_column;
    points.push_back(point);
  }
  out["points"] = points;
  // Only when there are any: a plan without references keeps the hash it had before they existed.
  if (!plan.references.empty()) {
    json references = json::array();
    for (const Reference& r : plan.references)
      references.push_back({{"id", r.id},
                            {"code", r.code},
                            {"num_patterns", r.num_patterns},
                            {"decoder", r.decoder}});
    out["references"] = references;
  }
  return out;
}

}  // namespace sltune::sweep
