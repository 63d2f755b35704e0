#include "command_suggestions.h"

#include <algorithm>
#include <cctype>

#include "sltune/core/shown.h"

namespace sltune::client {

namespace {

std::string Lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
  return out;
}

// Optimal string alignment distance (Damerau-Levenshtein without repeated edits).
std::size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i)
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

// `short_word` is `long_word` with letters left out, first letter kept
// ("ls" of "list", "rm" of "remove"): how commands get abbreviated.
bool IsAbbreviationOf(const std::string& short_word, const std::string& long_word) {
  if (short_word.size() < 2 || short_word.size() >= long_word.size() || short_word[0] != long_word[0]) return false;
  std::size_t at = 0;
  for (char c : long_word)
    if (at < short_word.size() && c == short_word[at]) ++at;
  return at == short_word.size();
}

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

std::optional<std::string> ClosestName(std::string_view typed, const std::vector<std::string>& candidates) {
  const std::string word = Lower(typed);
  if (word.empty()) return std::nullopt;
  std::vector<std::string> prefixed;
  for (const std::string& c : candidates)
    if (Lower(c).rfind(word, 0) == 0) prefixed.push_back(c);
  if (prefixed.size() == 1) return prefixed.front();
  std::optional<std::string> best;
  std::size_t best_distance = 0;
  for (const std::string& c : candidates) {
    const std::string name = Lower(c);
    const std::size_t distance = EditDistance(word, name);
    const bool slip = 3 * distance <= std::max(word.size(), name.size()) + 1;
    if (!slip && !IsAbbreviationOf(name, word) && !IsAbbreviationOf(word, name)) continue;
    if (!best || distance < best_distance) best = c, best_distance = distance;
  }
  return best;
}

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
    if (const std::optional<std::string> closest = ClosestName(*word, names))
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
