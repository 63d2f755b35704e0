// Merging the slices of a sweep (merge.h): pure but for reading the slices' files.
#include "sltune/sweep/merge.h"

#include <algorithm>
#include <map>
#include <optional>
#include <string>

#include "sltune/sweep/files.h"

namespace sltune::sweep {
namespace {

using json = nlohmann::json;
using core::InvalidArgument;
using core::Status;

// object[key] as a string ("" when absent); INVALID_ARGUMENT naming `where` when it is not one.
core::StatusOr<std::string> StringField(const json& object, const std::string& key,
                                        const std::string& where) {
  if (!object.is_object() || !object.contains(key)) return std::string();
  if (!object.at(key).is_string())
    return InvalidArgument(where + "." + key + ": wrong type (" + object.at(key).dump() + ")");
  return object.at(key).get<std::string>();
}

// What the slices hold so far, and where each of it came from.
struct Merging {
  std::optional<Plan> plan;
  std::string first_dir;
  std::map<std::string, std::string> slice_dir;  // "i/n" -> dir
  std::map<std::string, std::string> point_dir;  // point id -> dir
  std::map<std::string, json> results;
  std::map<std::string, std::string> reference_dir;  // reference id -> dir
  std::map<std::string, json> reference_results;
  json slices = json::array();
};

core::StatusOr<std::vector<std::filesystem::path>> ResultFiles(
    const std::filesystem::path& points_dir) {
  std::vector<std::filesystem::path> files;
  std::error_code error;
  for (auto it = std::filesystem::directory_iterator(points_dir, error);
       !error && it != std::filesystem::directory_iterator(); it.increment(error))
    if (it->path().extension() == ".json") files.push_back(it->path());
  if (error) return core::NotFound("cannot read " + points_dir.string() + ": " + error.message());
  std::sort(files.begin(), files.end());
  return files;
}

Status AddResult(const std::filesystem::path& file, const std::string& dir_name,
                 const std::string& label, const Slice& slice, Merging* merging) {
  core::StatusOr<json> result = ReadJsonFile(file);
  if (!result.ok()) return result.status();
  const Plan& plan = *merging->plan;
  core::StatusOr<std::string> id = StringField(*result, "id", file.string());
  if (!id.ok()) return id.status();
  const int index = plan.FindPoint(*id);
  if (index < 0)
    return InvalidArgument(file.string() + ": point \"" + *id + "\" is not in the plan");
  core::StatusOr<std::string> hash = StringField(*result, "plan_hash", file.string());
  if (!hash.ok()) return hash.status();
  if (*hash != plan.hash)
    return InvalidArgument(file.string() + ": a result of another plan (" + *hash + ")");
  if (!slice.Holds(plan.points[static_cast<std::size_t>(index)].group))
    return InvalidArgument(file.string() + ": point \"" + *id + "\" does not belong to slice " +
                           label);
  if (auto [it, inserted] = merging->point_dir.emplace(*id, dir_name); !inserted)
    return InvalidArgument("point \"" + *id + "\" is in two slice directories: " + it->second +
                           " and " + dir_name + " (overlapping slices)");
  merging->results[*id] = std::move(*result);
  return Status::Ok();
}

// A reference code's result (DIR/references/ID.json): of the plan, of slice kReferenceSlice.
Status AddReference(const std::filesystem::path& file, const std::string& dir_name,
                    const std::string& label, const Slice& slice, Merging* merging) {
  core::StatusOr<json> result = ReadJsonFile(file);
  if (!result.ok()) return result.status();
  const Plan& plan = *merging->plan;
  core::StatusOr<std::string> id = StringField(*result, "id", file.string());
  if (!id.ok()) return id.status();
  if (plan.FindReference(*id) < 0)
    return InvalidArgument(file.string() + ": reference \"" + *id + "\" is not in the plan");
  core::StatusOr<std::string> hash = StringField(*result, "plan_hash", file.string());
  if (!hash.ok()) return hash.status();
  if (*hash != plan.hash)
    return InvalidArgument(file.string() + ": a result of another plan (" + *hash + ")");
  if (slice.index != kReferenceSlice)
    return InvalidArgument(file.string() + ": reference \"" + *id + "\" belongs to slice " +
                           std::to_string(kReferenceSlice) + "/n, not " + label);
  if (auto [it, inserted] = merging->reference_dir.emplace(*id, dir_name); !inserted)
    return InvalidArgument("reference \"" + *id + "\" is in two slice directories: " +
                           it->second + " and " + dir_name);
  merging->reference_results[*id] = std::move(*result);
  return Status::Ok();
}

Status AddSlice(const std::filesystem::path& dir, const SpecCheck& check_spec, Merging* merging) {
  const std::string name = dir.string();
  if (!std::filesystem::is_directory(dir))
    return InvalidArgument(name + ": not a directory (give the --out of sweep run)");
  core::StatusOr<json> plan_json = ReadJsonFile(dir / "plan.json");
  if (!plan_json.ok()) return plan_json.status();
  core::StatusOr<Plan> plan = ParsePlan(*plan_json, (dir / "plan.json").string(), 1, check_spec);
  if (!plan.ok()) return plan.status();
  if (!merging->plan) {
    merging->plan = *plan;
    merging->first_dir = name;
  } else if (plan->hash != merging->plan->hash) {
    return InvalidArgument(name + ": its plan (" + plan->name + ", " + plan->hash +
                           ") differs from " + merging->first_dir + "'s (" + merging->plan->name +
                           ", " + merging->plan->hash +
                           "): slices of different plans cannot be merged");
  }
  core::StatusOr<json> slice = ReadJsonFile(dir / "slice.json");
  if (!slice.ok()) return slice.status();
  const std::string where = name + "/slice.json";
  core::StatusOr<std::string> label = StringField(*slice, "slice", where);
  if (!label.ok()) return label.status();
  core::StatusOr<std::string> hash = StringField(*slice, "plan_hash", where);
  if (!hash.ok()) return hash.status();
  if (*hash != merging->plan->hash)
    return InvalidArgument(where + ": made for another plan (" + *hash + ")");
  if (auto [it, inserted] = merging->slice_dir.emplace(*label, name); !inserted)
    return InvalidArgument("slice " + *label + " is given twice: " + it->second + " and " + name);
  core::StatusOr<Slice> parsed = ParseSlice(*label, where + ": slice");
  if (!parsed.ok()) return parsed.status();
  merging->slices.push_back(*slice);
  if (const auto references_dir = dir / kReferencesDir; std::filesystem::is_directory(references_dir)) {
    core::StatusOr<std::vector<std::filesystem::path>> files = ResultFiles(references_dir);
    if (!files.ok()) return files.status();
    for (const auto& file : *files)
      SLTUNE_RETURN_IF_ERROR(AddReference(file, name, *label, *parsed, merging));
  }
  const auto points_dir = dir / kPointsDir;
  if (!std::filesystem::is_directory(points_dir)) return Status::Ok();
  core::StatusOr<std::vector<std::filesystem::path>> files = ResultFiles(points_dir);
  if (!files.ok()) return files.status();
  for (const auto& file : *files)
    SLTUNE_RETURN_IF_ERROR(AddResult(file, name, *label, *parsed, merging));
  return Status::Ok();
}

// "a, b, c" of the first eight ids, then "...".
// The results of `items` (the plan's points or references) in plan order,
// and the ids of those without one.
template <typename Item>
void InPlanOrder(const std::vector<Item>& items, const std::map<std::string, json>& results, json* found,
                 json* missing) {
  *found = json::array();
  *missing = json::array();
  for (const Item& item : items) {
    if (auto it = results.find(item.id); it != results.end())
      found->push_back(it->second);
    else
      missing->push_back(item.id);
  }
}

std::string FirstIds(const json& ids) {
  std::string list;
  for (std::size_t i = 0; i < ids.size() && i < 8; ++i)
    list += (i ? ", " : "") + ids[i].get<std::string>();
  if (ids.size() > 8) list += ", ...";
  return list;
}

}  // namespace

core::StatusOr<json> MergeResults(const std::vector<std::filesystem::path>& dirs,
                                  bool allow_missing, const SpecCheck& check_spec) {
  if (dirs.empty()) return InvalidArgument("sweep merge: no slice directories given");
  Merging merging;
  for (const auto& dir : dirs) SLTUNE_RETURN_IF_ERROR(AddSlice(dir, check_spec, &merging));
  const Plan& plan = *merging.plan;
  json merged = {{"format", kResultsFormat},
                 {"version", 1},
                 {"plan", PlanToJson(plan)},
                 {"plan_hash", plan.hash},
                 {"slices", merging.slices}};
  json points, missing;
  InPlanOrder(plan.points, merging.results, &points, &missing);
  if (!missing.empty() && !allow_missing)
    return InvalidArgument("sweep merge: " + std::to_string(missing.size()) + " of " +
                           std::to_string(plan.points.size()) + " points have no result (" +
                           FirstIds(missing) +
                           "): run the slices that hold them, or give --allow-missing");
  json references, missing_references;
  InPlanOrder(plan.references, merging.reference_results, &references, &missing_references);
  if (!missing_references.empty() && !allow_missing)
    return InvalidArgument("sweep merge: " + std::to_string(missing_references.size()) + " of " +
                           std::to_string(plan.references.size()) +
                           " reference codes have no result (" + FirstIds(missing_references) +
                           "): run slice " + std::to_string(kReferenceSlice) +
                           "/n, or give --allow-missing");
  merged["points"] = points;
  merged["missing"] = missing;
  merged["references"] = references;
  merged["missing_references"] = missing_references;
  return merged;
}

}  // namespace sltune::sweep
