// Outside text inside a message: quoted, cut after `max_bytes`, control bytes
// escaped, so that an error never echoes more than a short, printable prefix
// of what it was given (a client's spec, a file's key). The one home of that
// rule for core, the devices and the server.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace sltune::core {

inline constexpr std::size_t kMaxShownBytes = 64;
// A rig spec ("remote:HOST:PORT?OPTIONS", "sim:/srv/scenes/x.json") is shown
// longer: its options are what a message is about.
inline constexpr std::size_t kMaxShownRigSpecBytes = 200;

// "\"abc\"", "\"a\\x1bb\"", "\"aaaa...\" (70000 bytes)" for a value cut short.
std::string Shown(std::string_view value, std::size_t max_bytes = kMaxShownBytes);
// The same without the quotes, for text that carries its own (a JSON value's
// dump) or reads as part of a name (an unknown key): "abc", "aaaa... (70000 bytes)".
std::string ShownBare(std::string_view value, std::size_t max_bytes = kMaxShownBytes);

}  // namespace sltune::core
