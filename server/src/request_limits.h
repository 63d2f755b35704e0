// The bounds of a request's strings, read from the API itself
// (proto/sltune/v1/field_limits.proto): the one home of "how long may this
// field be" and "is this an id" for every Tuner RPC, checked before any other
// check reads the request.
#pragma once

#include <google/protobuf/message.h>

#include <cstddef>
#include <string>
#include <string_view>

#include "sltune/core/status.h"

namespace sltune::server {

// A string field without (max_bytes): rig specs, decoder specs, code names.
inline constexpr std::size_t kDefaultMaxStringBytes = 4096;
inline constexpr std::size_t kMaxIdBytes = 128;

// OK, or INVALID_ARGUMENT "FIELD: must be an id of 1 to 128 letters, ..."
// (the rule of field_limits.proto's `id`). `id` must not be empty.
core::Status CheckIdFormat(const std::string& field, std::string_view id);

// Walks every set string field of `request` (nested messages, repeated
// fields and map entries included; iteratively, with an explicit stack) and
// returns INVALID_ARGUMENT for the first one longer than its max_bytes, or a
// malformed non-empty id, naming its path ("warm_start.patterns.session.
// session_id", "prior_poses[2]..."). Walks only what is set, so its cost is
// the request's size.
core::Status CheckRequestStrings(const google::protobuf::Message& request);

}  // namespace sltune::server
