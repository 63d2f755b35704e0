#include "command_suggestions.h"

#include <algorithm>
#include <cctype>

#include "sltune/core/closest_name.h"
#include "sltune/core/shown.h"

namespace sltune::client {

namespace {

// The deepest subcommand the parse entered, starting at `app`.
const CLI::App* DeepestParsed(const CLI::App& app) {
  const CLI::App* node = &app;
  for (bool deeper = true; deeper;) {
    deeper = false;
    for (const CLI::App* sub : node->get_subcommands()) {
      node = sub;
      deeper = true;
      break;
    }
  }
  return node;
}

// The options of `node` and its parents that take a value (their values are
// not commands: `sltune --server unix:/s lst`).
bool TakesValue(const CLI::App& node, const std::string& word) {
  for (const CLI::App* at = &node; at != nullptr; at = at->get_parent()) {
    for (const CLI::Option* option : at->get_options())
      if (option->get_type_size() != 0 && option->check_name(word)) return true;
  }
  return false;
}

// The first word of `args` after `node`'s own name (for the top level: after
// nothing) that is neither an option nor an option's value.
std::optional<std::string> WordInCommandsPlace(const CLI::App& node, const std::vector<std::string>& args) {
  std::size_t i = 0;
  // Skip to just after the words naming node and its parents, in order.
  std::vector<std::string> path;
  for (const CLI::App* at = &node; at->get_parent() != nullptr; at = at->get_parent()) path.push_back(at->get_name());
  std::reverse(path.begin(), path.end());
  for (const std::string& name : path) {
    while (i < args.size() && args[i] != name) ++i;
    if (i < args.size()) ++i;
  }
  for (; i < args.size(); ++i) {
    const std::string& word = args[i];
    if (word == "--") return std::nullopt;
    if (!word.empty() && word[0] == '-') {
      if (word.find('=') == std::string::npos && TakesValue(node, word)) ++i;  // its value follows
      continue;
    }
    return word;
  }
  return std::nullopt;
}

}  // namespace

std::optional<std::string> MissingCommandMessage(const CLI::App& app, const std::vector<std::string>& args) {
  const CLI::App* node = DeepestParsed(app);
  const std::vector<const CLI::App*> subcommands = node->get_subcommands([](const CLI::App*) { return true; });
  if (subcommands.empty() || node->get_require_subcommand_min() == 0) return std::nullopt;
  std::vector<std::string> names;
  for (const CLI::App* sub : subcommands) names.push_back(sub->get_name());
  const std::string where = node->get_parent() == nullptr ? "sltune" : "sltune " + node->get_name();
  std::string message;
  if (const std::optional<std::string> word = WordInCommandsPlace(*node, args)) {
    message = "unknown command " + core::Shown(*word) + " for " + where;
    if (const std::optional<std::string> closest = core::ClosestName(*word, names))
      message += " (did you mean '" + *closest + "'?)";
  } else {
    message = where + " needs a command";
  }
  message += "; the commands are:\n";
  std::size_t width = 0;
  for (const std::string& name : names) width = std::max(width, name.size());
  for (const CLI::App* sub : subcommands) {
    const std::string& name = sub->get_name();
    message += "  " + name + std::string(width - name.size() + 2, ' ') + sub->get_description() + "\n";
  }
  message += "(" + where + " COMMAND --help for one of them)";
  return message;
}

}  // namespace sltune::client
