// Where a JSON text stops parsing, said without its bytes: errors about files
// a client may name (scenes in the daemon's scene_dirs, penalty tables) must
// never quote what the file holds (docs/daemon.md, "What a client may name").
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace sltune::core {

// "not valid JSON at line L, column C" for the parser's 1-based byte
// position `byte` in `text` (nlohmann's parse_error::byte; clamped to the
// text's end). Line and column count bytes from 1.
std::string JsonSyntaxErrorAt(std::string_view text, std::size_t byte);

}  // namespace sltune::core
