// Internal to the GenICam backend: GenICam features of one Aravis camera,
// read and written by name with the errors sltune promises (a feature the
// camera lacks, a value outside the range the camera reports: named, with
// that range), and the GLib ownership helpers the backend shares.
#pragma once

#include <arv.h>

#include <memory>
#include <string>
#include <vector>

#include "sltune/core/status.h"

namespace sltune::devices::hw::genicam {

struct GObjectUnref {
  void operator()(gpointer object) const {
    if (object != nullptr) g_object_unref(object);
  }
};
template <typename T>
using GPtr = std::unique_ptr<T, GObjectUnref>;

// A GError's message (the error is freed); "unknown error" for null.
std::string TakeError(GError* error);

// One camera's features. `who` names the camera in every message
// ("genicam:Aravis-Fake-GV01").
class Features {
 public:
  Features(ArvCamera* camera, std::string who) : camera_(camera), who_(std::move(who)) {}

  const std::string& who() const { return who_; }
  bool Has(const char* feature) const;
  // The first of `names` the camera has, or "" (e.g. {"ExposureTime", "ExposureTimeAbs"}).
  std::string FirstOf(const std::vector<const char*>& names) const;
  // Entries of an enumeration that are available now (empty when it is not one).
  std::vector<std::string> Entries(const char* feature) const;

  // A Float or Integer feature: its value and range. INVALID_ARGUMENT
  // naming it when it is neither.
  struct Range {
    double value = 0, min = 0, max = 0;
    bool integer = false;
  };
  core::StatusOr<Range> NumberRange(const std::string& feature) const;
  // Sets the first of `names` the camera has to `value` after checking it
  // against the camera's range (an Integer feature takes whole numbers only).
  // The camera lacking all of them, or the value outside: INVALID_ARGUMENT
  // naming `key` (the spec's field), the feature, the value and the range.
  // Returns the feature set.
  core::StatusOr<std::string> SetNumber(const std::vector<const char*>& names, double value, const char* key);
  // Sets an enumeration to `entry`; an entry the camera does not offer is
  // INVALID_ARGUMENT listing the ones it does.
  core::Status SetEntry(const char* feature, const std::string& entry, const char* key);
  // Where the camera has `feature` and it offers `entry`: sets it, returns
  // true. Otherwise false (nothing to switch off).
  core::StatusOr<bool> SetEntryIfOffered(const char* feature, const char* entry);
  core::Status SetBoolean(const char* feature, bool value);
  core::Status Execute(const char* feature);

 private:
  core::Status Failed(const std::string& what, GError* error) const;

  ArvCamera* camera_;
  std::string who_;
};

// "a, b, c" ("none" when empty).
std::string JoinOrNone(const std::vector<std::string>& items);

}  // namespace sltune::devices::hw::genicam
