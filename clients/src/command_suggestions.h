// What the CLI says when a command line names no command, or one it does not
// have: "unknown command 'list' (did you mean 'ls'?)" and the commands there
// are, instead of CLI11's "A subcommand is required".
#pragma once

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace sltune::client {

// After a parse that ended in CLI11's RequiredError on a missing subcommand:
// the message for the deepest command that was parsed, naming the word the
// user typed in a command's place (if any) and the closest command, then the
// commands that can follow, one per line with their descriptions. `args`:
// argv without the program's name. nullopt when the error was something else.
std::optional<std::string> MissingCommandMessage(const CLI::App& app, const std::vector<std::string>& args);

}  // namespace sltune::client
