// The rig operations' messages <-> core's and scan's types (spec_convert.h,
// "Images, patterns, decode options and scan geometry"). Apart from
// spec_convert.cc, which holds the TuningSpec's.
#include <cmath>
#include <string>
#include <utility>

#include "shown.h"
#include "sltune/core/format_number.h"
#include "sltune/scan/calibration_json.h"
#include "sltune/scan/normals.h"
#include "spec_convert.h"

namespace sltune::server {
namespace {

// x y z of each vector, in order (ScanGeometry's points and normals).
void AppendXyz(const std::vector<cv::Point3f>& vectors, google::protobuf::RepeatedField<float>* out) {
  out->Reserve(out->size() + static_cast<int>(3 * vectors.size()));
  for (const cv::Point3f& v : vectors) {
    out->Add(v.x);
    out->Add(v.y);
    out->Add(v.z);
  }
}

}  // namespace

void AddDiscoveredCameras(const devices::hw::CameraDiscovery& found, v1::ListRigsResponse* response) {
  for (const devices::hw::DiscoveredCamera& camera : found.cameras) {
    v1::DiscoveredCamera* out = response->add_cameras();
    out->set_kind(camera.kind);
    out->set_id(camera.id);
    out->set_description(camera.description);
  }
  for (const std::string& note : found.notes) response->add_discovery_notes(note);
}

v1::FloatImage ToImage(int width, int height, const std::vector<float>& values) {
  v1::FloatImage image;
  image.set_width(width);
  image.set_height(height);
  image.mutable_values()->Assign(values.begin(), values.end());
  return image;
}

v1::PatternSet PatternsToProto(const core::PatternSet& patterns) {
  v1::PatternSet out;
  out.set_num_patterns(patterns.num_patterns());
  out.set_num_columns(patterns.num_columns());
  out.mutable_values()->Assign(patterns.values().begin(), patterns.values().end());
  return out;
}

core::StatusOr<core::DecodeOptions> ResolveOptions(bool present, const v1::DecodeOptions& in,
                                                   int num_columns) {
  core::DecodeOptions options;
  if (!present) return options;
  // The fields are proto3 `optional`: unset ones keep core's defaults.
  if (in.has_min_column()) options.min_column = in.min_column();
  if (in.has_max_column()) options.max_column = in.max_column();
  for (const auto& [name, value] :
       {std::pair{"min_column", options.min_column}, std::pair{"max_column", options.max_column}})
    if (value != -1 && (value < 0 || value >= num_columns))
      return core::InvalidArgument(
          std::string("options.") + name + " must be -1 (the projector's end) or in [0, " +
          std::to_string(num_columns - 1) + "], got " + std::to_string(value));
  if (options.min_column >= 0 && options.max_column >= 0 && options.min_column > options.max_column)
    return core::InvalidArgument("options.min_column must be <= options.max_column, got " +
                                 std::to_string(options.min_column) + " > " +
                                 std::to_string(options.max_column));
  if (in.has_min_feature_std()) {
    if (!(in.min_feature_std() > 0.0 && std::isfinite(in.min_feature_std())))
      return core::InvalidArgument(
          "options.min_feature_std must be finite and > 0 (default 1e-06), got " +
          core::FormatNumber(in.min_feature_std()));
    options.min_feature_std = in.min_feature_std();
  }
  if (in.has_min_score()) {
    if (!(in.min_score() >= -1.0 && in.min_score() <= 1.0))
      return core::InvalidArgument("options.min_score must be in [-1, 1], got " +
                                   core::FormatNumber(in.min_score()));
    options.min_score = in.min_score();
  }
  if (core::Status s = options.Check(num_columns); !s.ok())
    return core::InvalidArgument("options: " + s.message());
  return options;
}

core::StatusOr<std::vector<cv::Point2f>> PointsOf(const google::protobuf::RepeatedField<float>& xy,
                                                  std::size_t expected, const std::string& field) {
  if (static_cast<std::size_t>(xy.size()) != 2 * expected)
    return core::InvalidArgument(field + " must hold 2 x " + std::to_string(expected) +
                                 " values (x y per corner), got " + std::to_string(xy.size()));
  std::vector<cv::Point2f> points(expected);
  for (std::size_t i = 0; i < expected; ++i) {
    const float x = xy[static_cast<int>(2 * i)], y = xy[static_cast<int>(2 * i + 1)];
    if (!std::isfinite(x) || !std::isfinite(y) || std::abs(x) > 1e6f || std::abs(y) > 1e6f)
      return core::InvalidArgument(
          field + " must hold finite pixel coordinates within +-1e6, got corner " +
          std::to_string(i) + " = (" + std::to_string(x) + ", " + std::to_string(y) + ")");
    points[i] = {x, y};
  }
  return points;
}

v1::PoseCorners CornersToProto(const scan::PoseObservation& pose) {
  v1::PoseCorners out;
  for (const cv::Point2f& p : pose.camera) {
    out.add_camera(p.x);
    out.add_camera(p.y);
  }
  for (const cv::Point2f& p : pose.projector) {
    out.add_projector(p.x);
    out.add_projector(p.y);
  }
  return out;
}

core::StatusOr<scan::Calibration> CalibrationOfRequest(const std::string& json) {
  auto calibration = scan::CalibrationFromJson(json);
  if (!calibration.ok())
    return core::InvalidArgument("calibration_json: " + calibration.status().message());
  return calibration;
}

core::StatusOr<scan::TriangulationOptions> TriangulationOfRequest(
    const v1::TriangulationOptions& in) {
  scan::TriangulationOptions options;
  if (in.has_min_cos_incidence()) options.min_cos_incidence = in.min_cos_incidence();
  if (in.has_min_depth_m()) options.min_depth_m = in.min_depth_m();
  if (in.has_max_depth_m()) options.max_depth_m = in.max_depth_m();
  if (core::Status s = options.Check(); !s.ok())
    return core::InvalidArgument("triangulation." + s.message());
  return options;
}

v1::ScanGeometry ToProto(const scan::DepthMap& depth, const scan::Calibration& calibration,
                         int width, int height) {
  v1::ScanGeometry out;
  *out.mutable_depth() = ToImage(width, height, depth.depth_m);
  AppendXyz(depth.points, out.mutable_points());
  out.mutable_point_pixels()->Assign(depth.pixel_index.begin(), depth.pixel_index.end());
  // Triangulate's maps are consistent, so EstimateNormals does not refuse them.
  if (auto normals = scan::EstimateNormals(depth); normals.ok()) AppendXyz(*normals, out.mutable_normals());
  v1::ScanCounts* counts = out.mutable_counts();
  counts->set_pixels(static_cast<std::int64_t>(width) * height);
  counts->set_points(depth.counts.points);
  counts->set_undecided(depth.counts.undecided);
  counts->set_grazing(depth.counts.grazing);
  counts->set_behind(depth.counts.behind);
  counts->set_out_of_range(depth.counts.out_of_range);
  counts->set_outside_projector(depth.counts.outside_projector);
  counts->set_unconverged(depth.counts.unconverged);
  counts->set_unlit(depth.counts.unlit);
  counts->set_inconsistent(depth.counts.inconsistent);
  v1::CameraIntrinsics* camera = out.mutable_camera();
  camera->set_width(width);
  camera->set_height(height);
  camera->set_fx(calibration.camera.matrix(0, 0));
  camera->set_fy(calibration.camera.matrix(1, 1));
  camera->set_cx(calibration.camera.matrix(0, 2));
  camera->set_cy(calibration.camera.matrix(1, 2));
  return out;
}

core::StatusOr<core::LitOptions> LitOptionsOfRequest(const v1::LitOptions& in) {
  core::LitOptions options;
  if (in.has_disabled()) options.enabled = !in.disabled();
  if (in.has_noise_sigmas()) options.noise_sigmas = in.noise_sigmas();
  if (in.has_min_contrast_fraction()) options.min_contrast_fraction = in.min_contrast_fraction();
  if (in.has_noise()) options.noise = in.noise();
  SLTUNE_RETURN_IF_ERROR(options.Check());  // its messages name "lit.FIELD"
  return options;
}

core::StatusOr<core::ConsistencyOptions> ConsistencyOptionsOfRequest(const v1::ConsistencyOptions& in) {
  core::ConsistencyOptions options;
  if (in.has_disabled()) options.enabled = !in.disabled();
  if (in.has_window()) options.window = in.window();
  if (in.has_max_jump()) options.max_jump = in.max_jump();
  SLTUNE_RETURN_IF_ERROR(options.Check());  // its messages name "consistency.FIELD"
  return options;
}

v1::LitLevels ToProto(const core::LitMeasurement* lit) {
  v1::LitLevels out;
  if (lit == nullptr) return out;
  out.set_enabled(true);
  out.set_noise(lit->noise);
  out.set_noise_measured(lit->noise_measured);
  out.set_contrast(lit->contrast);
  out.set_threshold(lit->threshold);
  return out;
}

}  // namespace sltune::server
