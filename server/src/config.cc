#include "config.h"

#include <pwd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <string_view>

#include <nlohmann/json.hpp>

#include "sltune/core/json_input.h"
#include "sltune/core/shown.h"

namespace sltune::server {
namespace {

using nlohmann::json;

std::string EnvOrEmpty(const char* name) {
  const char* value = std::getenv(name);
  return value != nullptr ? std::string(value) : std::string();
}

// systemd passes a colon-separated list when a unit names several directories.
std::string FirstOfList(const std::string& paths) { return paths.substr(0, paths.find(':')); }

// sun_path is 108 bytes including the terminating NUL.
constexpr std::size_t kMaxUnixPathBytes = 107;

const std::vector<std::string>& LogLevels() {
  static const std::vector<std::string> levels = {"trace", "debug", "info", "warn", "error", "critical", "off"};
  return levels;
}

const std::vector<std::string>& LogFormats() {
  static const std::vector<std::string> formats = {"auto", "color", "plain", "journald"};
  return formats;
}

std::string JoinQuoted(const std::vector<std::string>& words) {
  std::string out;
  for (const auto& word : words) {
    if (!out.empty()) out += ", ";
    out += '"' + word + '"';
  }
  return out;
}

// Levenshtein distance, to suggest the key a typo meant.
std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// The configuration file's "key: ..." form of core's range check.
core::Status CheckIntRange(const char* key, long long value, const core::IntRange& range) {
  if (range.Contains(value)) return core::Status::Ok();
  return core::InvalidArgument(std::string(key) + ": must be in " + range.Text() + ", got " + std::to_string(value));
}
core::Status CheckIntRange(const char* key, long long value, long long low, long long high) {
  return CheckIntRange(key, value, core::IntRange{low, high});
}

// "HOST:PORT", HOST may be "[v6]"; PORT in [0, 65535].
core::Status CheckHostPort(const std::string& address) {
  const std::string what = "tcp: must be HOST:PORT with PORT in [0, 65535] (e.g. \"0.0.0.0:50051\"), got " +
                           core::Shown(address);
  const auto colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == address.size()) return core::InvalidArgument(what);
  const std::string host = address.substr(0, colon);
  const std::string port = address.substr(colon + 1);
  if (host.find(':') != std::string::npos && !(host.front() == '[' && host.back() == ']')) {
    return core::InvalidArgument(what + " (write an IPv6 host as [ADDR])");
  }
  if (port.size() > 5 || !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return core::InvalidArgument(what);
  }
  if (std::stoi(port) > 65535) return core::InvalidArgument(what);
  return core::Status::Ok();
}

core::Status CheckSpecList(const char* key, const std::vector<std::string>& specs) {
  std::set<std::string> seen;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const std::string field = std::string(key) + "[" + std::to_string(i) + "]";
    if (specs[i].empty()) return core::InvalidArgument(field + ": must be a rig spec, got \"\"");
    if (!seen.insert(specs[i]).second) {
      return core::InvalidArgument(field + ": " + core::Shown(specs[i], core::kMaxShownRigSpecBytes) + " is listed twice");
    }
  }
  return core::Status::Ok();
}

// One config key: how to read it from JSON into the config. Reading checks
// the JSON type only; ranges are Check()'s job, so flags get the same checks.
struct KeyReader {
  const char* key;
  std::function<core::Status(const json& value, const std::string& where, DaemonConfig* config)> read;
};

core::Status TypeError(const std::string& where, const char* expected, const json& value) {
  return core::InvalidArgument(where + ": must be " + expected + ", got " + core::ShownJson(value));
}

KeyReader StringKey(const char* key, std::string DaemonConfig::*member) {
  return {key, [member](const json& value, const std::string& where, DaemonConfig* config) {
            if (!value.is_string()) return TypeError(where, "a string", value);
            config->*member = value.get<std::string>();
            return core::Status::Ok();
          }};
}

KeyReader IntKey(const char* key, int DaemonConfig::*member) {
  return {key, [member](const json& value, const std::string& where, DaemonConfig* config) {
            if (!value.is_number_integer()) return TypeError(where, "an integer", value);
            // Out of int's range reads as the nearest bound, which Check() then refuses by name.
            const auto wide = value.is_number_unsigned() ? static_cast<long long>(std::min<std::uint64_t>(
                                                               value.get<std::uint64_t>(), 1ULL << 40))
                                                         : value.get<long long>();
            config->*member = static_cast<int>(std::clamp<long long>(wide, -(1LL << 31), (1LL << 31) - 1));
            return core::Status::Ok();
          }};
}

KeyReader StringListKey(const char* key, std::vector<std::string> DaemonConfig::*member) {
  return {key, [member](const json& value, const std::string& where, DaemonConfig* config) {
            if (!value.is_array()) return TypeError(where, "an array of strings", value);
            std::vector<std::string> items;
            for (std::size_t i = 0; i < value.size(); ++i) {
              if (!value[i].is_string()) {
                return TypeError(where + "[" + std::to_string(i) + "]", "a string", value[i]);
              }
              items.push_back(value[i].get<std::string>());
            }
            config->*member = std::move(items);
            return core::Status::Ok();
          }};
}

const std::vector<KeyReader>& KeyReaders() {
  static const std::vector<KeyReader> readers = {
      {"state_dir",
       [](const json& value, const std::string& where, DaemonConfig* config) {
         if (!value.is_string()) return TypeError(where, "a string", value);
         config->state_dir = value.get<std::string>();
         return core::Status::Ok();
       }},
      IntKey("max_running_virtual", &DaemonConfig::max_running_virtual),
      {"resume_interrupted",
       [](const json& value, const std::string& where, DaemonConfig* config) {
         if (!value.is_boolean()) return TypeError(where, "true or false", value);
         config->resume_interrupted = value.get<bool>();
         return core::Status::Ok();
       }},
      IntKey("checkpoint_interval", &DaemonConfig::checkpoint_interval),
      IntKey("max_history_events", &DaemonConfig::max_history_events),
      IntKey("max_checkpoint_failures", &DaemonConfig::max_checkpoint_failures),
      StringListKey("rigs", &DaemonConfig::rigs),
      StringListKey("exclusive_rigs", &DaemonConfig::exclusive_rigs),
      StringListKey("scene_dirs", &DaemonConfig::scene_dirs),
      {"listen",
       [](const json& value, const std::string& where, DaemonConfig* config) {
         if (!value.is_string()) return TypeError(where, "a string", value);
         config->listen = StripUnixScheme(value.get<std::string>());
         return core::Status::Ok();
       }},
      StringKey("tcp", &DaemonConfig::tcp),
      StringKey("tls_cert", &DaemonConfig::tls_cert),
      StringKey("tls_key", &DaemonConfig::tls_key),
      StringKey("token_file", &DaemonConfig::token_file),
      IntKey("max_message_mb", &DaemonConfig::max_message_mb),
      IntKey("io_threads", &DaemonConfig::io_threads),
      IntKey("compute_threads", &DaemonConfig::compute_threads),
      {"shutdown_timeout_s",
       [](const json& value, const std::string& where, DaemonConfig* config) {
         if (!value.is_number()) return TypeError(where, "a number of seconds", value);
         config->shutdown_timeout_s = value.get<double>();
         return core::Status::Ok();
       }},
      {"rig_open_timeout_s",
       [](const json& value, const std::string& where, DaemonConfig* config) {
         if (!value.is_number()) return TypeError(where, "a number of seconds", value);
         config->rig_open_timeout_s = value.get<double>();
         return core::Status::Ok();
       }},
      StringKey("log_level", &DaemonConfig::log_level),
      StringKey("log_format", &DaemonConfig::log_format),
  };
  return readers;
}

std::string UnknownKeyMessage(const std::string& origin, const std::string& key) {
  std::string nearest;
  std::size_t best = std::string::npos;
  std::vector<std::string> known;
  for (const auto& reader : KeyReaders()) {
    known.push_back(reader.key);
    const std::size_t distance = EditDistance(key, reader.key);
    if (distance < best) {
      best = distance;
      nearest = reader.key;
    }
  }
  std::string message = origin + ": unknown key " + core::Shown(key);
  // A suggestion only when it is plausibly a typo (a third of the key or less changed).
  if (best <= std::max<std::size_t>(2, key.size() / 3)) message += " (did you mean \"" + nearest + "\"?)";
  std::sort(known.begin(), known.end());
  return message + "; known keys: " + JoinQuoted(known);
}

}  // namespace

ConfigEnvironment ConfigEnvironment::Current() {
  ConfigEnvironment env;
  env.is_root = ::geteuid() == 0;
  env.home = EnvOrEmpty("HOME");
  if (env.home.empty()) {
    if (const passwd* entry = ::getpwuid(::geteuid()); entry != nullptr && entry->pw_dir != nullptr) {
      env.home = entry->pw_dir;
    }
  }
  env.xdg_state_home = EnvOrEmpty("XDG_STATE_HOME");
  env.xdg_runtime_dir = EnvOrEmpty("XDG_RUNTIME_DIR");
  env.state_directory = FirstOfList(EnvOrEmpty("STATE_DIRECTORY"));
  env.runtime_directory = FirstOfList(EnvOrEmpty("RUNTIME_DIRECTORY"));
  return env;
}

std::filesystem::path DefaultStateDir(const ConfigEnvironment& env) {
  if (!env.state_directory.empty()) return env.state_directory;
  if (env.is_root) return "/var/lib/sltune";
  // The XDG spec ignores relative values.
  if (!env.xdg_state_home.empty() && env.xdg_state_home.front() == '/') {
    return std::filesystem::path(env.xdg_state_home) / "sltune";
  }
  return std::filesystem::path(env.home.empty() ? "/" : env.home) / ".local/state/sltune";
}

std::filesystem::path DefaultSocketPath(const ConfigEnvironment& env) {
  if (!env.runtime_directory.empty()) return std::filesystem::path(env.runtime_directory) / "sltuned.sock";
  if (!env.xdg_runtime_dir.empty() && env.xdg_runtime_dir.front() == '/') {
    return std::filesystem::path(env.xdg_runtime_dir) / "sltune/sltuned.sock";
  }
  // The system service's socket (no login session: a daemon run by systemd).
  return "/run/sltune/sltuned.sock";
}

DaemonConfig DefaultConfig(const ConfigEnvironment& env) {
  DaemonConfig config;
  config.state_dir = DefaultStateDir(env);
  config.listen = DefaultSocketPath(env).string();
  return config;
}

std::string StripUnixScheme(const std::string& listen) {
  constexpr std::string_view kScheme = "unix:";
  if (listen.rfind(kScheme, 0) == 0) return listen.substr(kScheme.size());
  return listen;
}

core::Status DaemonConfig::Check() const {
  if (state_dir.empty()) return core::InvalidArgument("state_dir: required (a directory path), got \"\"");
  SLTUNE_RETURN_IF_ERROR(CheckIntRange("max_running_virtual", max_running_virtual, kMaxRunningVirtualRange));
  SLTUNE_RETURN_IF_ERROR(CheckIntRange("checkpoint_interval", checkpoint_interval, core::kIntervalRange));
  SLTUNE_RETURN_IF_ERROR(CheckIntRange("max_history_events", max_history_events, kMaxHistoryEventsRange));
  SLTUNE_RETURN_IF_ERROR(
      CheckIntRange("max_checkpoint_failures", max_checkpoint_failures, kMaxCheckpointFailuresRange));
  SLTUNE_RETURN_IF_ERROR(CheckSpecList("rigs", rigs));
  SLTUNE_RETURN_IF_ERROR(CheckSpecList("exclusive_rigs", exclusive_rigs));
  SLTUNE_RETURN_IF_ERROR(CheckIntRange("max_message_mb", max_message_mb, 1, 2047));
  SLTUNE_RETURN_IF_ERROR(CheckIntRange("io_threads", io_threads, 1, 64));
  SLTUNE_RETURN_IF_ERROR(CheckIntRange("compute_threads", compute_threads, 1, 64));
  if (!(shutdown_timeout_s > 0 && shutdown_timeout_s <= 3600)) {
    return core::InvalidArgument("shutdown_timeout_s: must be in (0, 3600] seconds, got " +
                                 core::FormatNumber(shutdown_timeout_s));
  }
  if (!kRigOpenTimeoutRange.Contains(rig_open_timeout_s)) {
    return core::InvalidArgument("rig_open_timeout_s: must be in " + kRigOpenTimeoutRange.Text() + " seconds, got " +
                                 core::FormatNumber(rig_open_timeout_s));
  }
  if (std::find(LogLevels().begin(), LogLevels().end(), log_level) == LogLevels().end()) {
    return core::InvalidArgument("log_level: must be one of " + JoinQuoted(LogLevels()) + ", got " + core::Shown(log_level));
  }
  if (std::find(LogFormats().begin(), LogFormats().end(), log_format) == LogFormats().end()) {
    return core::InvalidArgument("log_format: must be one of " + JoinQuoted(LogFormats()) + ", got " + core::Shown(log_format));
  }

  if (listen.empty() && tcp.empty()) {
    return core::InvalidArgument("listen, tcp: at least one listener is required (both are \"\")");
  }
  if (!listen.empty() && listen.size() > kMaxUnixPathBytes) {
    return core::InvalidArgument("listen: a unix socket path is at most " + std::to_string(kMaxUnixPathBytes) +
                                 " bytes, got " + std::to_string(listen.size()) + " (" + core::Shown(listen, 200) + ")");
  }
  if (!listen.empty() && listen.back() == '/') {
    return core::InvalidArgument("listen: must be a socket file path, got the directory " + core::Shown(listen, 200));
  }
  if (!tcp.empty()) {
    SLTUNE_RETURN_IF_ERROR(CheckHostPort(tcp));
    // TCP is reachable from other hosts: never without TLS and a token.
    if (tls_cert.empty()) return core::InvalidArgument("tls_cert: required when tcp is set (TCP is served only with TLS)");
    if (tls_key.empty()) return core::InvalidArgument("tls_key: required when tcp is set (TCP is served only with TLS)");
    if (token_file.empty()) {
      return core::InvalidArgument("token_file: required when tcp is set (TCP calls need a bearer token)");
    }
  } else {
    // Set without tcp they would do nothing: most likely a mistake.
    if (!tls_cert.empty()) return core::InvalidArgument("tls_cert: only used with tcp, which is not set");
    if (!tls_key.empty()) return core::InvalidArgument("tls_key: only used with tcp, which is not set");
    if (!token_file.empty()) return core::InvalidArgument("token_file: only used with tcp, which is not set");
  }
  return ToDaemonOptions().Check();
}

DaemonOptions DaemonConfig::ToDaemonOptions() const {
  DaemonOptions options;
  options.state_dir = state_dir;
  options.max_running_virtual = max_running_virtual;
  options.resume_interrupted = resume_interrupted;
  options.default_checkpoint_interval = checkpoint_interval;
  options.max_history_events = max_history_events;
  options.max_checkpoint_failures = max_checkpoint_failures;
  options.rigs = rigs;
  options.exclusive_rigs = exclusive_rigs;
  options.scene_dirs.assign(scene_dirs.begin(), scene_dirs.end());
  options.rig_open_timeout_s = rig_open_timeout_s;
  return options;
}

core::StatusOr<DaemonConfig> ApplyConfigJson(const std::string& text, const std::string& origin, DaemonConfig base) {
  // Comments are allowed: config files get annotated.
  auto parsed = core::ParseJsonInput(text, /*comments=*/true);
  if (!parsed.ok()) return core::InvalidArgument(origin + ": " + parsed.status().message());
  const json& document = *parsed;
  if (!document.is_object()) {
    return core::InvalidArgument(origin + ": must be a JSON object of settings, got " +
                                 std::string(document.type_name()));
  }
  for (const auto& [key, value] : document.items()) {
    const auto& readers = KeyReaders();
    const auto reader = std::find_if(readers.begin(), readers.end(),
                                     [&key = key](const KeyReader& candidate) { return key == candidate.key; });
    if (reader == readers.end()) return core::InvalidArgument(UnknownKeyMessage(origin, key));
    SLTUNE_RETURN_IF_ERROR(reader->read(value, origin + ": " + key, &base));
  }
  return base;
}

core::StatusOr<DaemonConfig> ApplyConfigFile(const std::filesystem::path& path, DaemonConfig base) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return core::NotFound("config file " + path.string() + ": cannot be read (" + std::strerror(errno) + ")");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return core::Internal("config file " + path.string() + ": read error");
  return ApplyConfigJson(text.str(), path.string(), std::move(base));
}

void ApplyOverrides(const ConfigOverrides& overrides, DaemonConfig* config) {
  if (overrides.state_dir) config->state_dir = *overrides.state_dir;
  if (overrides.listen) config->listen = StripUnixScheme(*overrides.listen);
  if (overrides.tcp) config->tcp = *overrides.tcp;
  if (overrides.tls_cert) config->tls_cert = *overrides.tls_cert;
  if (overrides.tls_key) config->tls_key = *overrides.tls_key;
  if (overrides.token_file) config->token_file = *overrides.token_file;
  if (overrides.max_running_virtual) config->max_running_virtual = *overrides.max_running_virtual;
  if (overrides.resume_interrupted) config->resume_interrupted = *overrides.resume_interrupted;
  if (overrides.checkpoint_interval) config->checkpoint_interval = *overrides.checkpoint_interval;
  if (overrides.rig_open_timeout_s) config->rig_open_timeout_s = *overrides.rig_open_timeout_s;
  if (overrides.log_level) config->log_level = *overrides.log_level;
  if (overrides.log_format) config->log_format = *overrides.log_format;
  if (overrides.rigs) config->rigs = *overrides.rigs;
  if (overrides.scene_dirs) config->scene_dirs = *overrides.scene_dirs;
}

std::string ConfigToJson(const DaemonConfig& config) {
  const json document = {
      {"state_dir", config.state_dir.string()},
      {"max_running_virtual", config.max_running_virtual},
      {"resume_interrupted", config.resume_interrupted},
      {"checkpoint_interval", config.checkpoint_interval},
      {"max_history_events", config.max_history_events},
      {"max_checkpoint_failures", config.max_checkpoint_failures},
      {"rigs", config.rigs},
      {"exclusive_rigs", config.exclusive_rigs},
      {"scene_dirs", config.scene_dirs},
      {"listen", config.listen},
      {"tcp", config.tcp},
      {"tls_cert", config.tls_cert},
      {"tls_key", config.tls_key},
      {"token_file", config.token_file},
      {"max_message_mb", config.max_message_mb},
      {"io_threads", config.io_threads},
      {"compute_threads", config.compute_threads},
      {"shutdown_timeout_s", config.shutdown_timeout_s},
      {"rig_open_timeout_s", config.rig_open_timeout_s},
      {"log_level", config.log_level},
      {"log_format", config.log_format},
  };
  return document.dump(2);
}

}  // namespace sltune::server
