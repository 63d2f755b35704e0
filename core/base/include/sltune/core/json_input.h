// JSON from outside (a client's calibration, a scene file, a config, a
// penalty table, a session's files, a spec): its nesting is bounded before
// anything walks it, and no error quotes more than a short prefix of it.
//
// Why a depth bound: nlohmann's parser is iterative, but dump(), comparison
// and copies recurse once per level, so a 200 KB text of "[[[[...]]]]" once
// ended sltuned with a stack overflow (issue 27). No file or message of ours
// nests deeper than a handful of levels; kMaxJsonDepth leaves ample room.
// The one home of that rule for every JSON reader of the project.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "sltune/core/json_position.h"
#include "sltune/core/shown.h"
#include "sltune/core/status.h"

namespace sltune::core {

// Arrays and objects nested in one another, counted from 1 at the outermost.
inline constexpr int kMaxJsonDepth = 64;

// OK, or INVALID_ARGUMENT "not valid JSON at line L, column C: nested deeper
// than 64 levels" at the first bracket past `max_depth`. One linear pass, no recursion:
// brackets inside strings (with their escapes) and, when `comments` is set,
// inside // and /* */ comments do not count. It judges nesting only; syntax
// is the parser's.
Status CheckJsonNesting(std::string_view text, bool comments = false,
                        int max_depth = kMaxJsonDepth);

// Parses outside JSON text: CheckJsonNesting first, then nlohmann's parser.
// Errors name a position, never the bytes: "not valid JSON at line L, column
// C", "not valid JSON: a number is out of range". `comments` allows // and
// /* */ (the daemon's config file).
template <typename JsonT = nlohmann::json>
StatusOr<JsonT> ParseJsonInput(std::string_view text, bool comments = false) {
  SLTUNE_RETURN_IF_ERROR(CheckJsonNesting(text, comments));
  try {
    return JsonT::parse(text.begin(), text.end(), /*cb=*/nullptr, /*allow_exceptions=*/true,
                        comments);
  } catch (const typename JsonT::parse_error& e) {
    return InvalidArgument(JsonSyntaxErrorAt(text, e.byte));
  } catch (const typename JsonT::exception&) {  // out_of_range: a number beyond double's range
    return InvalidArgument("not valid JSON: a number is out of range");
  }
}

// ParseJsonInput of text read from `source` (a file's path, "the plan"):
// every error message starts with "<source>: ", so that the reader of a
// message knows which of several inputs it is about.
template <typename JsonT = nlohmann::json>
StatusOr<JsonT> ParseJsonInputFrom(std::string_view text, std::string_view source,
                                   bool comments = false) {
  StatusOr<JsonT> parsed = ParseJsonInput<JsonT>(text, comments);
  if (!parsed.ok())
    return Status(parsed.status().code(), std::string(source) + ": " + parsed.status().message());
  return parsed;
}

// A JSON value in a message: a scalar as its short, escaped prefix
// (ShownBare of its text); an array or object by its kind and size only, so
// that a refusal never serialises a large value to show 64 bytes of it.
template <typename JsonT>
std::string ShownJson(const JsonT& value) {
  if (value.is_array()) return "an array of " + std::to_string(value.size()) + " items";
  if (value.is_object()) return "an object of " + std::to_string(value.size()) + " keys";
  if (value.is_string()) {
    const auto& text = value.template get_ref<const typename JsonT::string_t&>();
    return Shown(text);
  }
  return ShownBare(value.dump(-1, ' ', false, JsonT::error_handler_t::replace));
}

}  // namespace sltune::core
