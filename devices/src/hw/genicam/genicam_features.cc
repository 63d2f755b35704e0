// GenICam features by name, with range checks against what the camera reports.
#include "genicam_features.h"

#include <cmath>

#include "sltune/core/format_number.h"
#include "sltune/core/shown.h"

namespace sltune::devices::hw::genicam {

std::string TakeError(GError* error) {
  if (error == nullptr) return "unknown error";
  std::string message = error->message != nullptr ? error->message : "unknown error";
  g_error_free(error);
  return message;
}

std::string JoinOrNone(const std::vector<std::string>& items) {
  if (items.empty()) return "none";
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : ", ") + item;
  return out;
}

core::Status Features::Failed(const std::string& what, GError* error) const {
  // A command that fails on a camera that answered before: it is gone or refuses; either way the caller stops.
  return core::FailedPrecondition(who_ + ": " + what + ": " + TakeError(error));
}

bool Features::Has(const char* feature) const {
  GError* error = nullptr;
  const gboolean available = arv_camera_is_feature_available(camera_, feature, &error);
  if (error != nullptr) {
    g_error_free(error);
    return false;
  }
  return available != FALSE;
}

std::string Features::FirstOf(const std::vector<const char*>& names) const {
  for (const char* name : names)
    if (Has(name)) return name;
  return "";
}

std::vector<std::string> Features::Entries(const char* feature) const {
  std::vector<std::string> out;
  if (!Has(feature)) return out;
  GError* error = nullptr;
  guint n = 0;
  const char** entries = arv_camera_dup_available_enumerations_as_strings(camera_, feature, &n, &error);
  if (error != nullptr) {
    g_error_free(error);
    return out;
  }
  for (guint i = 0; i < n; ++i)
    if (entries[i] != nullptr) out.emplace_back(entries[i]);
  g_free(entries);  // the strings belong to the camera's GenICam tree
  return out;
}

core::StatusOr<Features::Range> Features::NumberRange(const std::string& feature) const {
  ArvGcNode* node = arv_device_get_feature(arv_camera_get_device(camera_), feature.c_str());
  Range range;
  GError* error = nullptr;
  if (node != nullptr && ARV_IS_GC_FLOAT(node)) {
    arv_camera_get_float_bounds(camera_, feature.c_str(), &range.min, &range.max, &error);
    if (error == nullptr) range.value = arv_camera_get_float(camera_, feature.c_str(), &error);
  } else if (node != nullptr && ARV_IS_GC_INTEGER(node)) {
    gint64 min = 0, max = 0;
    range.integer = true;
    arv_camera_get_integer_bounds(camera_, feature.c_str(), &min, &max, &error);
    if (error == nullptr) range.value = static_cast<double>(arv_camera_get_integer(camera_, feature.c_str(), &error));
    range.min = static_cast<double>(min);
    range.max = static_cast<double>(max);
  } else {
    return core::InvalidArgument(who_ + ": " + feature + " is not a number feature on this camera");
  }
  if (error != nullptr) return Failed("reading " + feature, error);
  return range;
}

core::StatusOr<std::string> Features::SetNumber(const std::vector<const char*>& names, double value,
                                                const char* key) {
  std::vector<std::string> asked(names.begin(), names.end());
  const std::string feature = FirstOf(names);
  if (feature.empty())
    return core::InvalidArgument(who_ + ": " + key + "=" + core::FormatNumber(value) + ": the camera has no " +
                                 JoinOrNone(asked) + " feature");
  auto range = NumberRange(feature);
  if (!range.ok()) return range.status();
  // Appended piece by piece: GCC 12 warns (-Wrestrict, a false positive) on "[" + string.
  std::string interval = "[";
  interval += core::FormatNumber(range->min);
  interval += ", ";
  interval += core::FormatNumber(range->max);
  interval += "]";
  if (!std::isfinite(value) || value < range->min || value > range->max)
    return core::InvalidArgument(who_ + ": " + key + "=" + core::FormatNumber(value) + ": " + feature +
                                 " is outside the camera's range " + interval);
  GError* error = nullptr;
  if (range->integer) {
    if (value != std::floor(value))
      return core::InvalidArgument(who_ + ": " + key + "=" + core::FormatNumber(value) + ": " + feature +
                                   " takes whole numbers (the camera's range " + interval + ")");
    arv_camera_set_integer(camera_, feature.c_str(), static_cast<gint64>(value), &error);
  } else {
    arv_camera_set_float(camera_, feature.c_str(), value, &error);
  }
  if (error != nullptr) return Failed("setting " + feature + " to " + core::FormatNumber(value), error);
  return feature;
}

core::Status Features::SetEntry(const char* feature, const std::string& entry, const char* key) {
  const std::vector<std::string> entries = Entries(feature);
  if (entries.empty())
    return core::InvalidArgument(who_ + ": " + key + "=" + core::ShownBare(entry) + ": the camera has no " + feature +
                                 " feature");
  bool offered = false;
  for (const std::string& e : entries) offered = offered || e == entry;
  if (!offered)
    return core::InvalidArgument(who_ + ": " + key + "=" + core::ShownBare(entry) + ": " + feature +
                                 " offers " + JoinOrNone(entries));
  GError* error = nullptr;
  arv_camera_set_string(camera_, feature, entry.c_str(), &error);
  if (error != nullptr) return Failed(std::string("setting ") + feature + " to " + entry, error);
  return core::Status::Ok();
}

core::StatusOr<bool> Features::SetEntryIfOffered(const char* feature, const char* entry) {
  for (const std::string& e : Entries(feature)) {
    if (e != entry) continue;
    GError* error = nullptr;
    arv_camera_set_string(camera_, feature, entry, &error);
    if (error != nullptr) return Failed(std::string("setting ") + feature + " to " + entry, error);
    return true;
  }
  return false;
}

core::Status Features::SetBoolean(const char* feature, bool value) {
  GError* error = nullptr;
  arv_camera_set_boolean(camera_, feature, value ? TRUE : FALSE, &error);
  if (error != nullptr) return Failed(std::string("setting ") + feature, error);
  return core::Status::Ok();
}

core::Status Features::Execute(const char* feature) {
  GError* error = nullptr;
  arv_camera_execute_command(camera_, feature, &error);
  if (error != nullptr) return Failed(std::string("executing ") + feature, error);
  return core::Status::Ok();
}

}  // namespace sltune::devices::hw::genicam
