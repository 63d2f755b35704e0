// The name a user probably meant ("did you mean 'ls'?"): for messages about
// a misspelt command, preset or rig, in the CLI and the daemon alike.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace sltune::core {

// The candidate closest to `typed` by edit distance (insertions, deletions,
// substitutions and swaps of neighbours, case ignored) among those that are a
// slip (at most a third of the longer word away) or an abbreviation either
// way ("ls" for "list"); or the one candidate `typed` is a prefix of. nullopt
// when none is near enough (a suggestion must be a likely one).
std::optional<std::string> ClosestName(std::string_view typed, const std::vector<std::string>& candidates);

}  // namespace sltune::core
