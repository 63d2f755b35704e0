// The one-off rig operations (rig_operations_impl.h): Evaluate and Decode,
// patterns and a decoder scored on a rig or applied to a client's images, and
// CheckRig. Calibrate and Scan: rig_scanning.cc.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include "rig_operations_impl.h"
#include "shown.h"
#include "sltune/core/decode.h"
#include "sltune/core/evaluation.h"
#include "sltune/core/ground_truth.h"
#include "sltune/devices/frame_codec.h"
#include "sltune/devices/hw/rig_check.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/scan_pipeline.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "spec_convert.h"

namespace sltune::server {
namespace {

constexpr int kMaxImageSide = 16384;
constexpr std::size_t kMaxDecodeValues = std::size_t(1) << 28;  // 1 GiB of floats

// Forwards to another system and sums the seconds spent capturing, so that
// Evaluate can report its decode time apart from its captures.
class CaptureTimer final : public core::ImagingSystem {
 public:
  explicit CaptureTimer(core::ImagingSystem& inner) : inner_(inner) {}
  int num_columns() const override { return inner_.num_columns(); }
  int width() const override { return inner_.width(); }
  int height() const override { return inner_.height(); }
  core::Status Capture(const core::PatternSet& patterns, std::vector<float>* images) override {
    const auto start = std::chrono::steady_clock::now();
    core::Status status = inner_.Capture(patterns, images);
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return status;
  }
  double seconds() const { return seconds_; }

 private:
  core::ImagingSystem& inner_;
  double seconds_ = 0;
};

// One frame of a Decode request as [0, 1] values, checked against the API's
// rules and the size of images[0] (`field` names it in the errors); its
// significant bits (32 for float) into *bits_used when given.
core::StatusOr<std::vector<float>> FrameValues(const v1::Frame& frame, const std::string& field, int width,
                                               int height, int* bits_used = nullptr) {
  const std::size_t plane = static_cast<std::size_t>(width) * height;
  if (frame.width() != width || frame.height() != height)
    return core::InvalidArgument(field + " must be " + std::to_string(width) + " x " +
                                 std::to_string(height) + " like images[0], got " +
                                 std::to_string(frame.width()) + " x " +
                                 std::to_string(frame.height()));
  // The API's own rules first (bit_depth 0 = the format's width, GRAY16 uses
  // at least 8 bits, tuner.proto), then the one frame codec, which checks the
  // size and every value (levels within 2^bit_depth - 1, floats in [0, 1]).
  int bits = frame.bit_depth();
  switch (frame.format()) {
    case v1::PIXEL_FORMAT_GRAY8:
      if (bits == 0) bits = 8;
      if (bits < 1 || bits > 8)
        return core::InvalidArgument(field +
                                     ".bit_depth must be in [1, 8] for GRAY8 (0 = 8), got " +
                                     std::to_string(frame.bit_depth()));
      break;
    case v1::PIXEL_FORMAT_GRAY16_LE:
      if (bits == 0) bits = 16;
      if (bits < 8 || bits > 16)
        return core::InvalidArgument(
            field + ".bit_depth must be in [8, 16] for GRAY16_LE (0 = 16), got " +
            std::to_string(frame.bit_depth()));
      break;
    case v1::PIXEL_FORMAT_GRAY32F_LE:
      bits = 32;
      break;  // ignored for float (tuner.proto)
    default:
      return core::InvalidArgument(
          field +
          ".format must be PIXEL_FORMAT_GRAY8, PIXEL_FORMAT_GRAY16_LE or "
          "PIXEL_FORMAT_GRAY32F_LE, got " +
          std::to_string(static_cast<int>(frame.format())));
  }
  const auto format = static_cast<devices::FrameFormat>(frame.format());
  const std::size_t bytes_per_pixel = static_cast<std::size_t>(devices::BytesPerPixel(format));
  if (frame.data().size() != plane * bytes_per_pixel)
    return core::InvalidArgument(field + ".data must hold width x height x " +
                                 std::to_string(bytes_per_pixel) + " = " +
                                 std::to_string(plane * bytes_per_pixel) + " bytes, got " +
                                 std::to_string(frame.data().size()));
  auto image = devices::DecodeFrame(format, width, height, bits, frame.data());
  if (!image.ok()) return WithPrefix(image.status(), field + ".data: ");
  if (bits_used) *bits_used = bits;
  return std::move(image->pixels);
}

}  // namespace

core::StatusOr<v1::EvaluateResponse> RigOperationsImpl::Evaluate(
    const v1::EvaluateRequest& request) {
  const std::string& spec = request.rig();
  if (spec.empty()) return core::InvalidArgument("rig is required (e.g. sim:board)");
  SLTUNE_RETURN_IF_ERROR(CheckDecoderRequest("decoder", request.decoder(), DecoderUse::kEvaluate));
  const int tune_iterations = request.decoder().tune_iterations();
  // Released and let go on every path out: sessions waiting for the rig go on.
  auto held = lender_.Hold(spec, "evaluate");
  if (!held.ok()) return held.status();
  SLTUNE_RETURN_IF_ERROR(held->Acquire());
  devices::Rig* rig = &held->rig();
  devices::RigImagingSystem system(*rig, held->owner());
  const int n = system.num_columns();

  ResultSource results = Results();
  auto patterns = ResolvePatterns(request.patterns(), n, results);
  if (!patterns.ok()) return patterns.status();
  auto decoder = ResolveColumnDecoder(DecoderOrDefault(request.decoder(), request.patterns()), *patterns, results);
  if (!decoder.ok()) return decoder.status();
  auto options = ResolveOptions(request.has_options(), request.options(), n);
  if (!options.ok()) return options.status();

  std::optional<core::GroundTruth> rig_truth;
  auto acquire_truth = [&]() -> core::Status {
    if (rig_truth) return core::Status::Ok();
    auto truth = core::AcquireGroundTruth(system, core::GroundTruthSpec::Default(n));
    if (!truth.ok()) return WithPrefix(truth.status(), "ground truth through " + RigPrefix(spec));
    rig_truth = std::move(*truth);
    return core::Status::Ok();
  };
  if (tune_iterations > 0) {
    const core::Decoder* zncc = decoder->zncc();
    if (zncc == nullptr || !zncc->learnable())
      return core::InvalidArgument("decoder.tune_iterations needs a zncc-nn decoder, got " + decoder->Name());
    SLTUNE_RETURN_IF_ERROR(acquire_truth());
    core::DecoderTuningSpec tuning;
    tuning.decoder = zncc->spec();
    tuning.iterations = tune_iterations;
    auto tuned = core::TuneDecoder(system, patterns->patterns, rig_truth->column, tuning);
    if (!tuned.ok()) return WithPrefix(tuned.status(), "decoder tuning: ");
    decoder = core::ColumnDecoder(std::move(*tuned));
  }

  v1::EvaluateResponse response;
  std::vector<float> truth_column;
  if (auto sim_truth = devices::sim::ValidTruthOf(*rig); sim_truth.ok()) {
    truth_column = std::move(sim_truth->column);
    response.set_truth("simulator");
  } else {
    SLTUNE_RETURN_IF_ERROR(acquire_truth());
    truth_column = rig_truth->column;
    response.set_truth("through-the-rig");
  }
  CaptureTimer timed(system);
  const auto evaluate_start = std::chrono::steady_clock::now();
  core::ColumnDecodeOptions column_options;
  column_options.decode = *options;
  auto result = core::Evaluate(timed, patterns->patterns, *decoder, truth_column, column_options);
  if (!result.ok()) return WithPrefix(result.status(), "evaluation: ");
  const double evaluate_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - evaluate_start).count();
  response.set_capture_s(timed.seconds());
  response.set_decode_s(std::max(0.0, evaluate_s - timed.seconds()));
  *response.mutable_metrics() = ToProto(result->metrics);
  if (request.return_maps()) {
    *response.mutable_error() = ToImage(system.width(), system.height(), result->error);
    *response.mutable_disparity() = ToImage(system.width(), system.height(), result->disparity);
  }
  v1::PatternSet projected = patterns->proto;
  projected.set_rig(spec);
  projected.set_decoder(decoder->Name());
  *response.mutable_patterns() = std::move(projected);
  *response.mutable_decoder() = ToProto(*decoder);
  return response;
}

core::StatusOr<v1::DecodeResponse> RigOperationsImpl::Decode(const v1::DecodeRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckDecoderRequest("decoder", request.decoder(), DecoderUse::kDecode));
  // A named code needs N, which a Decode request (no rig) states in num_columns.
  const bool from_code = request.patterns().source_case() == v1::PatternSource::kCode;
  if (from_code &&
      (request.num_columns() < core::kMinColumns || request.num_columns() > core::kMaxColumns))
    return core::InvalidArgument("num_columns must be in [" + std::to_string(core::kMinColumns) +
                                 ", " + std::to_string(core::kMaxColumns) +
                                 "] when patterns.code is given, got " +
                                 std::to_string(request.num_columns()));
  ResultSource results = Results();
  auto patterns =
      ResolvePatterns(request.patterns(), from_code ? request.num_columns() : 0, results);
  if (!patterns.ok()) return patterns.status();
  const int k = patterns->patterns.num_patterns(), n = patterns->patterns.num_columns();
  auto decoder = ResolveColumnDecoder(DecoderOrDefault(request.decoder(), request.patterns()), *patterns, results);
  if (!decoder.ok()) return decoder.status();
  auto options = ResolveOptions(request.has_options(), request.options(), n);
  if (!options.ok()) return options.status();
  if (request.images_size() != k)
    return core::InvalidArgument("images must hold K = " + std::to_string(k) +
                                 " frames (one per pattern), got " +
                                 std::to_string(request.images_size()));
  const int width = request.images(0).width(), height = request.images(0).height();
  if (width < 1 || width > kMaxImageSide || height < 1 || height > kMaxImageSide)
    return core::InvalidArgument("images[0] must be 1 to " + std::to_string(kMaxImageSide) +
                                 " pixels on each side, got " + std::to_string(width) + " x " +
                                 std::to_string(height));
  const std::size_t plane = static_cast<std::size_t>(width) * height;
  if (plane * k > kMaxDecodeValues)
    return core::InvalidArgument("images: K x width x height must be at most " +
                                 std::to_string(kMaxDecodeValues) + " values, got " +
                                 std::to_string(plane * k));
  std::vector<float> data(plane * k);
  for (int i = 0; i < k; ++i) {
    auto values = FrameValues(request.images(i), "images[" + std::to_string(i) + "]", width, height);
    if (!values.ok()) return values.status();
    std::copy(values->begin(), values->end(), data.begin() + static_cast<std::ptrdiff_t>(plane * i));
  }
  // The lit mask's frames, both or neither.
  if (request.has_black_image() != request.has_white_image())
    return core::InvalidArgument("black_image and white_image: give both or neither, got only " +
                                 std::string(request.has_black_image() ? "black_image" : "white_image"));
  std::optional<core::LitMeasurement> lit;
  core::LitOptions lit_used;
  std::vector<float> white_frame;  // the texture when given (devices::ScanTexture)
  if (request.has_black_image()) {
    int bits = 0;
    auto black = FrameValues(request.black_image(), "black_image", width, height, &bits);
    if (!black.ok()) return black.status();
    auto white = FrameValues(request.white_image(), "white_image", width, height);
    if (!white.ok()) return white.status();
    auto lit_options = LitOptionsOfRequest(request.lit());
    if (!lit_options.ok()) return lit_options.status();
    lit_options->enabled = true;  // the frames are the request to use them
    auto measured = core::MeasureLit(*black, *white, width, height, bits, *lit_options);
    if (!measured.ok()) return WithPrefix(measured.status(), "lit: ");
    lit = std::move(*measured);
    lit_used = *lit_options;
    white_frame = std::move(*white);
  }
  // The calibration before the work: a bad file costs the client nothing.
  auto consistency = ConsistencyOptionsOfRequest(request.consistency());
  if (!consistency.ok()) return consistency.status();
  std::optional<scan::Calibration> calibration;
  std::optional<scan::TriangulationOptions> triangulation;
  if (!request.calibration_json().empty()) {
    auto parsed = CalibrationOfRequest(request.calibration_json());
    if (!parsed.ok()) return parsed.status();
    calibration = std::move(*parsed);
    auto options_parsed = TriangulationOfRequest(request.triangulation());
    if (!options_parsed.ok()) return options_parsed.status();
    triangulation = *options_parsed;
  }
  const core::ImageStack stack{k, height, width, data};
  core::ColumnDecodeOptions column_options;
  column_options.decode = *options;
  if (lit) column_options = devices::LitDecodeOptions(column_options, lit_used, *lit);
  auto decoded = core::DecodeColumns(*decoder, patterns->patterns, stack, column_options,
                                     lit ? std::span<const std::uint8_t>(lit->lit) : std::span<const std::uint8_t>());
  if (!decoded.ok()) return decoded.status();
  const core::CorrespondenceMap* map = &decoded->map;
  const std::vector<float>* subcolumn = &decoded->column;
  // With a calibration, the scan's neighbourhood check, so that a scan's
  // frames give its points (the column map stays as decoded).
  long long inconsistent = 0;
  double jump = 0;
  std::vector<float> checked;
  if (calibration) {
    checked = *subcolumn;
    auto used = devices::CheckColumnConsistency(*consistency, *calibration, width, height, checked, &inconsistent);
    if (!used.ok()) return used.status();
    jump = *used;
  }
  v1::DecodeResponse response;
  response.set_width(width);
  response.set_height(height);
  response.mutable_column()->Assign(map->column.begin(), map->column.end());
  std::vector<float> disparity(plane, std::numeric_limits<float>::quiet_NaN());
  std::int64_t decided = 0;
  for (std::size_t p = 0; p < plane; ++p) {
    if (map->column[p] < 0) continue;
    ++decided;
    disparity[p] = static_cast<float>(map->column[p] - static_cast<int>(p % width));
  }
  *response.mutable_score() = ToImage(width, height, map->score);
  *response.mutable_disparity() = ToImage(width, height, disparity);
  response.set_decided_pixels(decided);
  if (lit) {
    *response.mutable_lit() = ToProto(&*lit);
    response.set_unlit_pixels(lit->unlit);
  }
  *response.mutable_subcolumn() = ToImage(width, height, *subcolumn);
  if (calibration) {
    auto geometry = TriangulatedGeometry(*calibration, checked, width, height, *triangulation,
                                         lit ? lit->unlit : 0, inconsistent);
    if (!geometry.ok()) return geometry.status();
    *response.mutable_geometry() = std::move(*geometry);
    response.set_max_column_jump(jump);
    *response.mutable_intensity() = ToImage(width, height, devices::ScanTexture(white_frame, data, k, plane));
  }
  return response;
}

core::StatusOr<v1::RigCheckReport> RigOperationsImpl::CheckRig(const v1::CheckRigRequest& request) {
  const std::string& spec = request.spec();
  if (spec.empty()) return core::InvalidArgument("spec is required (e.g. sim:board)");
  auto held = lender_.Hold(spec, "rig-check");  // let go on every path out
  if (!held.ok()) return held.status();
  // The check acquires the rig itself, for the owner.
  auto report = devices::hw::CheckRig(held->rig(), ToCheckOptions(request, held->owner()));
  if (!report.ok()) return WithPrefix(report.status(), RigPrefix(spec));
  auto info = DescribeSpec(spec, &held->rig());
  if (!info.ok()) return WithPrefix(info.status(), RigPrefix(spec));
  held->Return();  // first, so that the state reported is the rig's after the check
  // An exclusive virtual rig stands in for a physical one.
  return ToProto(*report, lender_.WithState(*info));
}

}  // namespace sltune::server
