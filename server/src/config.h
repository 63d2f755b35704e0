// sltuned's configuration: defaults, a JSON file, then command-line flags
// (docs/daemon.md lists every key). No gRPC and no CLI11 here: main.cc turns
// flags into ConfigOverrides, so the precedence rules are unit-testable.
//
// Defaults (the CLI looks for the socket the same way, clients/src/connection.cc):
//   state dir: $STATE_DIRECTORY (systemd's StateDirectory=), else /var/lib/sltune
//              as root, else $XDG_STATE_HOME/sltune or ~/.local/state/sltune;
//   socket:    $RUNTIME_DIRECTORY/sltuned.sock (systemd's RuntimeDirectory=),
//              else $XDG_RUNTIME_DIR/sltune/sltuned.sock, else /run/sltune/sltuned.sock.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/server/session_manager.h"

namespace sltune::server {

// What the defaults are derived from (the process's environment, or a test's).
struct ConfigEnvironment {
  bool is_root = false;
  std::string home;               // $HOME, else the passwd entry
  std::string xdg_state_home;     // "" when unset
  std::string xdg_runtime_dir;    // "" when unset
  std::string state_directory;    // systemd's $STATE_DIRECTORY, "" when unset
  std::string runtime_directory;  // systemd's $RUNTIME_DIRECTORY, "" when unset

  static ConfigEnvironment Current();
};

std::filesystem::path DefaultStateDir(const ConfigEnvironment& env);
std::filesystem::path DefaultSocketPath(const ConfigEnvironment& env);

struct DaemonConfig {
  // Engine (DaemonOptions).
  std::filesystem::path state_dir;
  int max_running_virtual = 2;           // kMaxRunningVirtualRange (session_manager.h)
  bool resume_interrupted = true;
  int checkpoint_interval = 50;          // iterations, core::kIntervalRange
  int max_history_events = 1000000;      // per session, kMaxHistoryEventsRange
  int max_checkpoint_failures = 3;       // in a row before a session pauses, kMaxCheckpointFailuresRange
  std::vector<std::string> rigs;         // physical rig specs to list
  std::vector<std::string> exclusive_rigs;
  std::vector<std::string> scene_dirs;   // folders of scene files and replays clients may name (rig_access.h)

  // Listening.
  std::string listen;       // unix socket path ("unix:" prefix accepted); "" = no unix socket
  std::string tcp;          // "HOST:PORT" (port 0 = any free port); "" = no TCP
  std::string tls_cert;     // PEM certificate chain file, required with tcp
  std::string tls_key;      // PEM private key file, required with tcp
  std::string token_file;   // file holding the bearer token, required with tcp
  int max_message_mb = 64;  // largest request/response, MiB, [1, 2047]

  // Threads for RPCs that block (disk writes, Stop) and for Evaluate/Decode.
  int io_threads = 4;       // [1, 64]
  int compute_threads = 2;  // [1, 64]

  double shutdown_timeout_s = 10;  // grace for open RPCs at shutdown, (0, 3600]
  double rig_open_timeout_s = 10;  // longest wait of a rig open, kRigOpenTimeoutRange (session_manager.h)

  // Logging.
  std::string log_level = "info";   // trace, debug, info, warn, error, critical, off
  std::string log_format = "auto";  // auto, color, plain, journald

  // Every value in range and consistent (TCP needs TLS and a token);
  // INVALID_ARGUMENT names the key and its allowed values.
  core::Status Check() const;

  DaemonOptions ToDaemonOptions() const;
};

DaemonConfig DefaultConfig(const ConfigEnvironment& env);

// Applies a JSON object (text of a config file) on top of `base`. Unknown keys,
// wrong types and broken JSON are refused; `origin` (the file's path) starts
// every message. Values are not range-checked here: call Check() once every
// source is applied.
core::StatusOr<DaemonConfig> ApplyConfigJson(const std::string& text, const std::string& origin,
                                             DaemonConfig base);
// Reads `path` and applies it (NOT_FOUND naming the path when unreadable).
core::StatusOr<DaemonConfig> ApplyConfigFile(const std::filesystem::path& path, DaemonConfig base);

// Command-line values: set only the ones the user gave, so that a flag
// overrides the file and an absent flag does not.
struct ConfigOverrides {
  std::optional<std::string> state_dir;
  std::optional<std::string> listen;
  std::optional<std::string> tcp;
  std::optional<std::string> tls_cert;
  std::optional<std::string> tls_key;
  std::optional<std::string> token_file;
  std::optional<int> max_running_virtual;
  std::optional<bool> resume_interrupted;
  std::optional<int> checkpoint_interval;
  std::optional<double> rig_open_timeout_s;
  std::optional<std::string> log_level;
  std::optional<std::string> log_format;
  std::optional<std::vector<std::string>> rigs;
  std::optional<std::vector<std::string>> scene_dirs;
};

void ApplyOverrides(const ConfigOverrides& overrides, DaemonConfig* config);

// The config as JSON text (every key), for --print-config and the docs.
std::string ConfigToJson(const DaemonConfig& config);

// "unix:/a/b" or "/a/b" -> "/a/b".
std::string StripUnixScheme(const std::string& listen);

}  // namespace sltune::server
