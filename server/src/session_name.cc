#include "session_name.h"

#include <algorithm>
#include <string>

namespace sltune::server {

std::size_t CountCharacters(std::string_view utf8) {
  return static_cast<std::size_t>(std::count_if(utf8.begin(), utf8.end(), [](char c) {
    return (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  }));
}

core::Status CheckSessionName(std::string_view name) {
  const std::size_t characters = CountCharacters(name);
  if (characters <= kMaxSessionNameCharacters) return core::Status::Ok();
  return core::InvalidArgument("name: at most " + std::to_string(kMaxSessionNameCharacters) +
                               " characters, got " + std::to_string(characters));
}

}  // namespace sltune::server
