// The service's checks of a request's fields, made inline on the gRPC thread
// before any work is queued (tuner_service.cc, calibrate_stream.cc). Sizes and
// id formats are CheckRequestStrings' (request_limits.h), which run first;
// these add what the API's options cannot say. Values that need the rig, the
// patterns or the resolved spec are the manager's and the rig operations' to
// check. Messages are "FIELD: what is allowed, got VALUE" with FIELD the
// request's field path.
#pragma once

#include <string>

#include "sltune/core/status.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server {

// "FIELD: required" when `value` is empty.
core::Status Required(const std::string& field, const std::string& value);
core::Status CheckSessionId(const std::string& id);

// One per RPC whose request needs more than its strings checked.
core::Status CheckEvaluateRequest(const v1::EvaluateRequest& request);
core::Status CheckCalibrateRequest(const v1::CalibrateRequest& request);
core::Status CheckScanRequest(const v1::ScanRequest& request);
core::Status CheckDecodeRequest(const v1::DecodeRequest& request);
core::Status CheckCreateRequest(const v1::CreateSessionRequest& request);
// Its rig, warm start and penalty table as CheckCreateRequest checks them.
core::Status CheckEstimateCostRequest(const v1::EstimateCostRequest& request);
core::Status CheckListSessionsRequest(const v1::ListSessionsRequest& request);
core::Status CheckWatchRequest(const v1::WatchSessionRequest& request);
core::Status CheckRigCheckRequest(const v1::CheckRigRequest& request);
core::Status CheckShowOnRigRequest(const v1::ShowOnRigRequest& request);
core::Status CheckPreviewRigRequest(const v1::PreviewRigRequest& request);
core::Status CheckRigExposureRequest(const v1::RigExposureRequest& request);
// A TuningSpec's penalty table: at most one entry per column offset
// (CreateSession, EstimateCost).
core::Status CheckPenaltyTableSize(const v1::TuningSpec& spec);

}  // namespace sltune::server
