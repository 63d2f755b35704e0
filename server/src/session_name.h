// Session names (CreateSessionRequest.name): the one rule that the Tuner
// service and the session manager both apply.
#pragma once

#include <cstddef>
#include <string_view>

#include "sltune/core/status.h"

namespace sltune::server {

// tuner.proto: "free text for people, up to 128 characters". Characters are
// Unicode code points (protobuf has refused invalid UTF-8 before we see it).
inline constexpr std::size_t kMaxSessionNameCharacters = 128;

// Code points of UTF-8 text: the bytes that are not continuation bytes (10xxxxxx).
std::size_t CountCharacters(std::string_view utf8);

// "name: at most 128 characters, got 129" when too long; a control character
// (C0, DEL, C1: escape sequences for a terminal that prints the name) is
// refused too, naming its code point and position.
core::Status CheckSessionName(std::string_view name);

}  // namespace sltune::server
