#include "sltune/scan/calibration_json.h"

#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "sltune/core/json_input.h"
#include "sltune/core/range_check.h"
#include "sltune/core/shown.h"

namespace sltune::scan {

namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

// baseline_m is redundant with T; it must agree to this relative difference.
constexpr double kBaselineTolerance = 1e-9;

// ---- writing ---------------------------------------------------------------

OrderedJson RmsValue(double rms) { return std::isnan(rms) ? OrderedJson(nullptr) : OrderedJson(rms); }

OrderedJson DeviceToJson(const DeviceIntrinsics& device) {
  OrderedJson j;
  j["width"] = device.width;
  j["height"] = device.height;
  j["fx"] = device.fx();
  j["fy"] = device.fy();
  j["cx"] = device.cx();
  j["cy"] = device.cy();
  j["distortion"] = OrderedJson::array();
  for (double k : device.distortion) j["distortion"].push_back(k);
  return j;
}

// ---- reading ---------------------------------------------------------------

// The fields of one JSON object, read by name: each read marks its key known,
// Done() refuses any other key and reports the first error.
class JsonFields {
 public:
  JsonFields(const Json& object, std::string path) : object_(object), path_(std::move(path)) {}

  std::string Name(std::string_view key) const { return path_.empty() ? std::string(key) : path_ + "." + std::string(key); }

  // The value of a required key, or nullptr (the error recorded).
  const Json* Required(std::string_view key) {
    known_.insert(std::string(key));
    if (!status_.ok()) return nullptr;
    const auto it = object_.find(key);
    if (it == object_.end()) {
      Fail(Name(key) + " is missing");
      return nullptr;
    }
    return &*it;
  }
  const Json* Optional(std::string_view key) {
    known_.insert(std::string(key));
    if (!status_.ok()) return nullptr;
    const auto it = object_.find(key);
    return it == object_.end() ? nullptr : &*it;
  }

  void Real(std::string_view key, const core::RealRange& range, double* out) {
    if (const Json* v = Required(key)) RealValue(Name(key), *v, range, out);
  }
  // A number, or null for NaN.
  void RealOrNull(std::string_view key, const core::RealRange& range, double* out) {
    const Json* v = Required(key);
    if (!v) return;
    if (v->is_null()) {
      *out = std::numeric_limits<double>::quiet_NaN();
      return;
    }
    RealValue(Name(key), *v, range, out);
  }
  void Int(std::string_view key, const core::IntRange& range, int* out) {
    const Json* v = Required(key);
    if (!v) return;
    if (!v->is_number_integer()) return Fail(Name(key) + " must be an integer, got " + core::ShownJson(*v));
    // Unsigned values beyond int64 read as huge: refused by the range.
    const long long x = v->is_number_unsigned() && v->get<std::uint64_t>() > INT64_MAX ? INT64_MAX : v->get<std::int64_t>();
    Merge(core::CheckInRange(Name(key), x, range));
    if (status_.ok()) *out = static_cast<int>(x);
  }
  void Bool(std::string_view key, bool* out) {
    const Json* v = Required(key);
    if (!v) return;
    if (!v->is_boolean()) return Fail(Name(key) + " must be true or false, got " + core::ShownJson(*v));
    *out = v->get<bool>();
  }
  void String(std::string_view key, std::size_t max_bytes, std::string* out) {
    const Json* v = Optional(key);
    if (!v) return;
    if (!v->is_string()) return Fail(Name(key) + " must be a string, got " + core::ShownJson(*v));
    const std::string& s = v->get_ref<const std::string&>();
    if (s.size() > max_bytes)
      return Fail(Name(key) + " must be at most " + std::to_string(max_bytes) + " bytes, got " + std::to_string(s.size()));
    *out = s;
  }
  // An array of exactly `count` numbers in `range`.
  void Reals(std::string_view key, std::size_t count, const core::RealRange& range, double* out) {
    const Json* v = Required(key);
    if (!v) return;
    if (!v->is_array() || v->size() != count)
      return Fail(Name(key) + " must be an array of " + std::to_string(count) + " numbers, got " + core::ShownJson(*v));
    for (std::size_t i = 0; i < count && status_.ok(); ++i)
      RealValue(Name(key) + "[" + std::to_string(i) + "]", (*v)[i], range, &out[i]);
  }
  const Json* Object(std::string_view key) {
    const Json* v = Required(key);
    if (v && !v->is_object()) {
      Fail(Name(key) + " must be an object {...}, got " + core::ShownJson(*v));
      return nullptr;
    }
    return v;
  }

  void Merge(const core::Status& status) {
    if (status_.ok() && !status.ok()) status_ = status;
  }
  void Fail(const std::string& message) { Merge(core::InvalidArgument(message)); }
  bool ok() const { return status_.ok(); }

  // The first error, else the first unknown key.
  core::Status Done() {
    if (!status_.ok()) return status_;
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (known_.count(it.key())) continue;
      std::string list;
      for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
      return core::InvalidArgument(Name(core::ShownBare(it.key())) + " is not a field of " +
                                   (path_.empty() ? std::string("a calibration") : path_) + " (fields: " + list + ")");
    }
    return core::Status::Ok();
  }

 private:
  void RealValue(const std::string& name, const Json& v, const core::RealRange& range, double* out) {
    if (!v.is_number()) return Fail(name + " must be a number, got " + core::ShownJson(v));
    const double x = v.get<double>();
    Merge(core::CheckInRange(name, x, range));
    if (status_.ok()) *out = x;
  }

  const Json& object_;
  std::string path_;
  std::set<std::string> known_;
  core::Status status_;
};

core::Status ReadBoard(const Json& j, BoardSpec* board) {
  JsonFields fields(j, "board");
  fields.Int("inner_columns", kBoardInnerCornersRange, &board->inner_columns);
  fields.Int("inner_rows", kBoardInnerCornersRange, &board->inner_rows);
  fields.Real("square_m", kBoardSquareRange, &board->square_m);
  SLTUNE_RETURN_IF_ERROR(fields.Done());
  return board->Check();
}

core::Status ReadDevice(const Json& j, const std::string& name, DeviceIntrinsics* device) {
  JsonFields fields(j, name);
  fields.Int("width", kDeviceSideRange, &device->width);
  fields.Int("height", kDeviceSideRange, &device->height);
  double fx = 0, fy = 0, cx = 0, cy = 0;
  fields.Real("fx", kFocalRange, &fx);
  fields.Real("fy", kFocalRange, &fy);
  fields.Real("cx", kPrincipalPointRange, &cx);
  fields.Real("cy", kPrincipalPointRange, &cy);
  fields.Reals("distortion", 5, kDistortionRange, device->distortion.data());
  SLTUNE_RETURN_IF_ERROR(fields.Done());
  device->matrix = cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
  return core::Status::Ok();
}

core::Status ReadPose(const Json& j, const std::string& name, int max_corners, PoseReport* pose) {
  if (!j.is_object()) return core::InvalidArgument(name + " must be an object {...}, got " + core::ShownJson(j));
  JsonFields fields(j, name);
  fields.Int("corners", {0, max_corners}, &pose->corners);
  fields.RealOrNull("camera_rms_px", kRmsRange, &pose->camera_rms_px);
  fields.RealOrNull("projector_rms_px", kRmsRange, &pose->projector_rms_px);
  fields.Bool("used", &pose->used);
  fields.String("dropped_because", kMaxDroppedBecauseBytes, &pose->dropped_because);
  SLTUNE_RETURN_IF_ERROR(fields.Done());
  if (pose->used && (std::isnan(pose->camera_rms_px) || std::isnan(pose->projector_rms_px)))
    return core::InvalidArgument(name + ": a used pose's camera_rms_px and projector_rms_px must be numbers");
  if (pose->used != pose->dropped_because.empty())
    return core::InvalidArgument(name + ".dropped_because must be a non-empty string exactly when used is false");
  return core::Status::Ok();
}

}  // namespace

std::string CalibrationToJson(const Calibration& calibration) {
  OrderedJson j;
  j["format"] = std::string(kCalibrationFormat);
  j["version"] = kCalibrationFormatVersion;
  j["board"] = {{"inner_columns", calibration.board.inner_columns},
                {"inner_rows", calibration.board.inner_rows},
                {"square_m", calibration.board.square_m}};
  j["camera"] = DeviceToJson(calibration.camera);
  j["projector"] = DeviceToJson(calibration.projector);
  j["R"] = OrderedJson::array();
  for (int i = 0; i < 9; ++i) j["R"].push_back(calibration.R.val[i]);  // Matx is row-major
  j["T"] = {calibration.T[0], calibration.T[1], calibration.T[2]};
  j["baseline_m"] = calibration.baseline_m();
  j["rms"] = {{"camera", calibration.camera.rms_px},
              {"projector", calibration.projector.rms_px},
              {"stereo", calibration.stereo_rms_px}};
  j["poses"] = OrderedJson::array();
  for (const PoseReport& pose : calibration.poses) {
    OrderedJson p;
    p["corners"] = pose.corners;
    p["camera_rms_px"] = RmsValue(pose.camera_rms_px);
    p["projector_rms_px"] = RmsValue(pose.projector_rms_px);
    p["used"] = pose.used;
    if (!pose.used) p["dropped_because"] = pose.dropped_because;
    j["poses"].push_back(std::move(p));
  }
  j["poses_used"] = calibration.poses_used;
  j["corners_used"] = calibration.corners_used;
  // Invalid UTF-8 in a reason (it comes from our own messages, but) is replaced.
  return j.dump(2, ' ', false, OrderedJson::error_handler_t::replace) + "\n";
}

core::StatusOr<Calibration> CalibrationFromJson(std::string_view text) {
  if (text.size() > kMaxCalibrationFileBytes)
    return core::InvalidArgument("a calibration file must be at most " + std::to_string(kMaxCalibrationFileBytes) +
                                 " bytes, got " + std::to_string(text.size()));
  auto parsed = core::ParseJsonInput(text);
  if (!parsed.ok()) return core::InvalidArgument("calibration: " + parsed.status().message());
  const Json& doc = *parsed;
  if (!doc.is_object())
    return core::InvalidArgument("a calibration must be a JSON object {...}, got " + core::ShownJson(doc));

  Calibration calibration;
  JsonFields fields(doc, "");
  if (const Json* format = fields.Required("format")) {
    if (!format->is_string() || format->get_ref<const std::string&>() != kCalibrationFormat)
      fields.Fail("format must be \"" + std::string(kCalibrationFormat) + "\", got " + core::ShownJson(*format));
  }
  if (const Json* version = fields.Required("version")) {
    if (!version->is_number_integer() || version->get<std::int64_t>() != kCalibrationFormatVersion)
      fields.Fail("version must be " + std::to_string(kCalibrationFormatVersion) +
                  " (the version this program reads), got " + core::ShownJson(*version));
  }
  if (const Json* board = fields.Object("board")) fields.Merge(ReadBoard(*board, &calibration.board));
  if (const Json* camera = fields.Object("camera")) fields.Merge(ReadDevice(*camera, "camera", &calibration.camera));
  if (const Json* projector = fields.Object("projector"))
    fields.Merge(ReadDevice(*projector, "projector", &calibration.projector));
  fields.Reals("R", 9, core::Closed(-1, 1), calibration.R.val);
  fields.Reals("T", 3, kTranslationRange, calibration.T.val);
  double baseline = 0.0;
  fields.Real("baseline_m", core::Closed(0, 2e3), &baseline);
  if (const Json* rms = fields.Object("rms")) {
    JsonFields rms_fields(*rms, "rms");
    rms_fields.Real("camera", kRmsRange, &calibration.camera.rms_px);
    rms_fields.Real("projector", kRmsRange, &calibration.projector.rms_px);
    rms_fields.Real("stereo", kRmsRange, &calibration.stereo_rms_px);
    fields.Merge(rms_fields.Done());
  }
  if (const Json* poses = fields.Required("poses")) {
    if (!poses->is_array() || poses->size() > static_cast<std::size_t>(kPosesRange.hi)) {
      fields.Fail("poses must be an array of at most " + std::to_string(kPosesRange.hi) + " poses, got " +
                  core::ShownJson(*poses));
    } else {
      for (std::size_t i = 0; i < poses->size() && fields.ok(); ++i) {
        PoseReport pose;
        fields.Merge(ReadPose((*poses)[i], "poses[" + std::to_string(i) + "]", calibration.board.corner_count(), &pose));
        calibration.poses.push_back(std::move(pose));
      }
    }
  }
  fields.Int("poses_used", {0, kPosesRange.hi}, &calibration.poses_used);
  fields.Int("corners_used", {0, kPosesRange.hi * kBoardInnerCornersRange.hi * kBoardInnerCornersRange.hi},
             &calibration.corners_used);
  SLTUNE_RETURN_IF_ERROR(fields.Done());
  SLTUNE_RETURN_IF_ERROR(calibration.Check());
  if (!(std::abs(baseline - calibration.baseline_m()) <= kBaselineTolerance * calibration.baseline_m()))
    return core::InvalidArgument("baseline_m must be |T| = " + core::FormatNumber(calibration.baseline_m()) + ", got " +
                                 core::FormatNumber(baseline));
  return calibration;
}

}  // namespace sltune::scan
