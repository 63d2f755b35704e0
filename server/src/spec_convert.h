// Conversions between the API's messages and core's types (internal to the
// server): tuning specs, metrics and decoder weights (spec_convert.cc); the
// rig operations' images, patterns, decode options and scan geometry
// (spec_convert_rig.cc).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "sltune/core/cost.h"
#include "sltune/core/decode.h"
#include "sltune/core/lit_mask.h"
#include "sltune/core/column_consistency.h"
#include "sltune/core/column_decoder.h"
#include "sltune/core/decoder.h"
#include "sltune/core/metrics.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/penalty.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/hw/discovery.h"
#include "sltune/scan/board.h"
#include "sltune/scan/calibration.h"
#include "sltune/scan/triangulation.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server {

// TuningSpec (all fields optional) -> core::SessionSpec with defaults filled,
// checked: INVALID_ARGUMENT names the field ("spec.learning_rate") and range.
core::StatusOr<core::SessionSpec> ResolveSpec(const v1::TuningSpec& spec);
// core::SessionSpec -> TuningSpec with every field set.
v1::TuningSpec ToProto(const core::SessionSpec& spec);

// DecoderSource.tune_iterations at most: one limit for the service's checks
// and the manager's.
inline constexpr int kMaxTuneIterations = 100000;

// Where a DecoderSource is used. Only Evaluate tunes (tuning needs a rig and
// its ground truth); a warm start takes weights as they are.
enum class DecoderUse { kEvaluate, kDecode, kScan, kWarmStart };
// The one check of a DecoderSource's request fields that needs neither the
// rig nor the patterns: a source given ("FIELD: one of ... is required"), and
// tune_iterations 0 except for Evaluate, where it is in [0,
// kMaxTuneIterations] ("FIELD.tune_iterations must be 0 for Scan (...), got
// -1"). The manager calls it for Evaluate, Decode, Scan and
// CreateSession's warm_start.decoder; the service's request checks should
// call it too, so the answer does not depend on the layer.
core::Status CheckDecoderRequest(const std::string& field, const v1::DecoderSource& source,
                                 DecoderUse use);

// CalibrateRequest.board -> the board, checked (scan::BoardSpec::Check, whose
// messages name board.FIELD). A field is unset when it holds +0.0's bits:
// compared with == 0, a subnormal square_m would read as unset on a thread
// that treats denormals as zero (a worker: float_environment.h) and the
// calibration would run with the default 3 cm squares. Set, it must be a
// normal positive number in kBoardSquareRange, which no subnormal, zero or
// negative value is. Its verdict holds on any thread, but there a refused
// subnormal prints as 0: call it on the gRPC thread (CalibrateReactor's
// constructor does; the service's CheckCalibrateRequest should, so that a bad
// board never queues).
core::StatusOr<scan::BoardSpec> BoardOfRequest(const v1::CalibrationBoard& board);

// A spec fitted to a rig: a resolved spec (ResolveSpec), then the budget,
// which needs the rig's N (the ground-truth pattern count depends on it), and
// the predicted cost of the result. CreateSession, session loading and
// EstimateCost each resolve once and fit through here, so they agree.
struct SpecForRig {
  core::SessionSpec spec;
  v1::CostEstimate cost;
};
// Errors (INVALID_ARGUMENT): K that the rig's N cannot take
// (spec.num_patterns); a budget below the minimal schedule names the binding
// field (spec.max_captures or spec.max_rig_minutes) and states the minimum; a
// rig whose N no session can use.
core::StatusOr<SpecForRig> FitSpecToRig(const core::SessionSpec& resolved, const core::CaptureBudget& budget,
                                        const v1::RigInfo& rig);
// EstimateCost's answer: the fitted spec's cost, the resolved spec and the rig.
v1::EstimateCostResponse EstimateCostResponseFor(const SpecForRig& fitted, const v1::RigInfo& rig);
// A rig lookup's failure as the error of a request that names the rig:
// INVALID_ARGUMENT (an unusable spec), except NOT_FOUND (no such rig: a
// misspelt preset, the CLI's exit 3) and FAILED_PRECONDITION (the rig exists
// but cannot serve now), which stay. OK stays OK.
core::Status RigArgumentError(const core::Status& lookup);

// ListRigs with discover_cameras: what devices::hw::DiscoverCameras found.
void AddDiscoveredCameras(const devices::hw::CameraDiscovery& found, v1::ListRigsResponse* response);
// A stored session's spec (session.json) with the rig shape recorded at
// creation. Folders written before the shape was recorded (N = 0) resolve
// without rig (no budget, an empty cost) unless they name a budget.
core::StatusOr<SpecForRig> ResolveStoredSpec(const v1::TuningSpec& spec, const std::string& rig, int projector_columns,
                                             int camera_width, int camera_height);
// The budget fields of a TuningSpec (unset = no limit, 15 Hz), with the
// intervals given explicitly marked fixed.
core::CaptureBudget BudgetOf(const v1::TuningSpec& spec);

v1::Metrics ToProto(const core::CorrespondenceMetrics& metrics);
v1::IterationEvent ToIterationEvent(const core::IterationReport& report);

// A decoder's kind and weights with their block layout.
v1::DecoderWeights ToProto(const core::Decoder& decoder);
// kind "own" for a code's own decoder (no params).
v1::DecoderWeights ToProto(const core::ColumnDecoder& decoder);
// DecoderWeights -> a decoder for `num_patterns` patterns. `field` prefixes
// error messages ("decoder.weights").
core::StatusOr<core::Decoder> FromProto(const v1::DecoderWeights& weights, int num_patterns, const std::string& field);

const char* SessionStateName(v1::SessionState state);

// ---- Images, patterns, decode options and scan geometry (spec_convert_rig.cc)
// The rig operations' messages (Evaluate, Decode, Calibrate, Scan).

// A row-major width x height float map as a FloatImage.
v1::FloatImage ToImage(int width, int height, const std::vector<float>& values);
// The patterns' shape and values (no session, iteration or rig).
v1::PatternSet PatternsToProto(const core::PatternSet& patterns);
// DecodeOptions (proto3 optional fields, unset: core's defaults) -> core's,
// checked against the projector's N; `present` false: the defaults.
// INVALID_ARGUMENT names "options.FIELD".
core::StatusOr<core::DecodeOptions> ResolveOptions(bool present, const v1::DecodeOptions& options,
                                                   int num_columns);
// x0 y0 x1 y1 ... -> `expected` points, refusing odd, non-finite or
// mismatched lists; `field` prefixes the message.
core::StatusOr<std::vector<cv::Point2f>> PointsOf(const google::protobuf::RepeatedField<float>& xy,
                                                  std::size_t expected, const std::string& field);
// A pose's camera and projector corners as x y lists.
v1::PoseCorners CornersToProto(const scan::PoseObservation& pose);
// A client's calibration file content (calibration_json), and triangulation
// options (unset: scan's defaults), checked.
core::StatusOr<scan::Calibration> CalibrationOfRequest(const std::string& json);
core::StatusOr<scan::TriangulationOptions> TriangulationOfRequest(
    const v1::TriangulationOptions& options);
// A depth map of a width x height camera as the API's ScanGeometry: depth,
// points and their pixels, the counts, and the camera's intrinsics.
v1::ScanGeometry ToProto(const scan::DepthMap& depth, const scan::Calibration& calibration,
                         int width, int height);
// LitOptions (unset: core's defaults), checked: INVALID_ARGUMENT names "lit.FIELD".
core::StatusOr<core::LitOptions> LitOptionsOfRequest(const v1::LitOptions& options);
core::StatusOr<core::ConsistencyOptions> ConsistencyOptionsOfRequest(const v1::ConsistencyOptions& options);
// What set a lit mask (zero and enabled = false when `lit` is null).
v1::LitLevels ToProto(const core::LitMeasurement* lit);

}  // namespace sltune::server
