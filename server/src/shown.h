// A client's value inside a message (internal to the server): quoted, cut
// after `max_bytes`, control bytes escaped, so that an error never echoes
// more than a short, printable prefix of what it was given.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace sltune::server {

inline constexpr std::size_t kMaxShownBytes = 64;

// "\"abc\"", "\"a\\x1bb\"", "\"aaaa...\" (70000 bytes)" for a value cut short.
std::string Shown(std::string_view value, std::size_t max_bytes = kMaxShownBytes);

}  // namespace sltune::server
