#include "sltune/core/closest_name.h"

#include <algorithm>
#include <cctype>

namespace sltune::core {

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

}  // namespace sltune::core
