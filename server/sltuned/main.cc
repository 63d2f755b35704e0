// sltuned: the daemon. Configuration (defaults < --config FILE < flags),
// logging, the session manager, the gRPC server, and a clean shutdown on
// SIGTERM/SIGINT (docs/daemon.md).
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <sys/types.h>
#include <thread>

#include <CLI/CLI.hpp>
#include <grpc/support/log.h>
#include <nlohmann/json.hpp>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "auth.h"
#include "config.h"
#include "sltune/server/session_manager.h"
#include "sltune/server/version.h"
#include "tuner_server.h"
#include "sltune/core/float_environment.h"

namespace {

using sltune::server::ConfigOverrides;
using sltune::server::DaemonConfig;

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;  // could not start (state dir, socket, ...)
constexpr int kExitUsage = 2;    // bad flags or configuration

// How long after shutdown_timeout_s the daemon still waits for calls that
// gRPC has cancelled but whose handlers have not returned (see Run).
constexpr std::chrono::seconds kShutdownBackstop{3};

// ---- logging ---------------------------------------------------------------------

// "<N>" in front of each line: journald reads it as the line's priority
// (sd-daemon(3)), so `journalctl -p warning` works without a syslog library.
class JournalPriorityFlag final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& message, const std::tm& /*time*/, spdlog::memory_buf_t& out) override {
    std::string_view prefix;
    switch (message.level) {
      case spdlog::level::trace:
      case spdlog::level::debug: prefix = "<7>"; break;
      case spdlog::level::info: prefix = "<6>"; break;
      case spdlog::level::warn: prefix = "<4>"; break;
      case spdlog::level::err: prefix = "<3>"; break;
      case spdlog::level::critical: prefix = "<2>"; break;
      default: break;
    }
    out.append(prefix.data(), prefix.data() + prefix.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<JournalPriorityFlag>(); }
};

// systemd sets JOURNAL_STREAM=DEV:INODE when stderr is connected to the journal.
bool StderrIsJournal() {
  const char* stream = std::getenv("JOURNAL_STREAM");
  if (stream == nullptr) return false;
  struct stat info {};
  if (::fstat(STDERR_FILENO, &info) != 0) return false;
  return std::string(stream) ==
         std::to_string(static_cast<unsigned long long>(info.st_dev)) + ":" +
             std::to_string(static_cast<unsigned long long>(info.st_ino));
}

std::string ResolveLogFormat(const std::string& format) {
  if (format != "auto") return format;
  if (StderrIsJournal()) return "journald";
  return ::isatty(STDERR_FILENO) ? "color" : "plain";
}

// gRPC's own log lines go through spdlog too, so they share format and level.
void ForwardGrpcLog(gpr_log_func_args* args) {
  const auto level = args->severity == GPR_LOG_SEVERITY_ERROR  ? spdlog::level::err
                     : args->severity == GPR_LOG_SEVERITY_INFO ? spdlog::level::info
                                                               : spdlog::level::debug;
  spdlog::log(level, "grpc: {} ({}:{})", args->message, args->file, args->line);
}

void SetUpLogging(const DaemonConfig& config) {
  const std::string format = ResolveLogFormat(config.log_format);
  std::shared_ptr<spdlog::logger> logger;
  if (format == "color") {
    // Asked for explicitly: colour even when stderr is not a terminal.
    logger = std::make_shared<spdlog::logger>(
        "sltuned", std::make_shared<spdlog::sinks::stderr_color_sink_mt>(spdlog::color_mode::always));
    logger->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%-5l%$ %v");
  } else if (format == "journald") {
    // The journal adds time, host and unit itself.
    logger = std::make_shared<spdlog::logger>("sltuned", std::make_shared<spdlog::sinks::stderr_sink_mt>());
    auto formatter = std::make_unique<spdlog::pattern_formatter>();
    formatter->add_flag<JournalPriorityFlag>('*').set_pattern("%*%v");
    logger->set_formatter(std::move(formatter));
  } else {  // plain: no colour codes, for files and pipes
    logger = std::make_shared<spdlog::logger>("sltuned", std::make_shared<spdlog::sinks::stderr_sink_mt>());
    logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %l %v");
  }
  logger->set_level(spdlog::level::from_str(config.log_level));
  logger->flush_on(spdlog::level::trace);  // a daemon's log must survive a crash
  spdlog::set_default_logger(logger);
  gpr_set_log_function(ForwardGrpcLog);
}

// ---- ready file ------------------------------------------------------------------

// Written (atomically) once the server answers: a test or the CLI that spawned
// a private daemon waits for it instead of polling the socket.
bool WriteReadyFile(const std::string& path, const std::vector<std::string>& addresses) {
  const nlohmann::json ready = {{"pid", static_cast<long long>(::getpid())},
                                {"version", sltune::server::Version()},
                                {"addresses", addresses}};
  const std::string temporary = path + ".tmp";
  const std::string text = ready.dump() + "\n";
  // 0640 like the rest of the daemon's files, whatever the umask says wider.
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) return false;
  const bool written = ::fchmod(fd, 0640) == 0 &&
                       ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  if (::close(fd) != 0 || !written) {
    ::unlink(temporary.c_str());
    return false;
  }
  return std::rename(temporary.c_str(), path.c_str()) == 0;
}

// ---- one daemon per state directory ----------------------------------------------

// Two daemons on one state directory would both resume its sessions. An
// exclusive flock on STATE/sltuned.lock (held until the process ends, released
// by the kernel even after kill -9) keeps the second one out.
bool LockStateDir(const std::filesystem::path& state_dir, std::string* error) {
  std::error_code ignored;
  if (!std::filesystem::exists(state_dir, ignored)) {
    std::filesystem::create_directories(state_dir, ignored);
    ::chmod(state_dir.c_str(), 0750);  // as the session manager would make it
  }
  const std::filesystem::path lock_path = state_dir / "sltuned.lock";
  const int fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0640);
  if (fd < 0) {
    *error = "state dir " + state_dir.string() + ": cannot open " + lock_path.string() + ": " + std::strerror(errno);
    return false;
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    char holder[32] = {};
    const ssize_t length = ::pread(fd, holder, sizeof(holder) - 1, 0);
    const std::string pid = length > 0 ? std::string(holder, static_cast<std::size_t>(length)) : std::string("?");
    *error = "state dir " + state_dir.string() + " is in use by another sltuned (pid " +
             pid.substr(0, pid.find('\n')) + ")";
    ::close(fd);
    return false;
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) < 0) {
    // The lock holds without the pid in it; only the message above loses it.
  }
  return true;  // fd stays open for the life of the process
}

// ---- flags -----------------------------------------------------------------------

struct Flags {
  std::string config_file;
  std::string ready_file;
  bool print_config = false;
  ConfigOverrides overrides;
};

// Adds "--NAME VALUE" whose value lands in `target` only when given.
template <typename T>
CLI::Option* AddOverride(CLI::App& app, const std::string& name, std::optional<T>& target, const std::string& help) {
  return app.add_option_function<T>(name, [&target](const T& value) { target = value; }, help);
}

// `environment`: this process's (ConfigEnvironment::Current()), which the help
// shows the defaults of, as DefaultConfig then takes them.
void AddFlags(CLI::App& app, Flags& flags, const sltune::server::ConfigEnvironment& environment) {
  app.add_option("-c,--config", flags.config_file, "JSON configuration file (docs/daemon.md); flags override it")
      ->check(CLI::ExistingFile);
  // The defaults as this process takes them (config.h's rules, in this
  // environment), not as a rule to work out.
  AddOverride(app, "--state-dir", flags.overrides.state_dir,
              "Sessions and checkpoints (default here: " + sltune::server::DefaultStateDir(environment).string() +
                  "; the rules: docs/daemon.md)");
  AddOverride(app, "--listen", flags.overrides.listen,
              "Unix socket path (\"unix:\" prefix allowed; \"\" = none). Default here: " +
                  sltune::server::DefaultSocketPath(environment).string() + " (the rules: docs/daemon.md)");
  AddOverride(app, "--tcp", flags.overrides.tcp, "Also listen on HOST:PORT, with TLS and a bearer token");
  AddOverride(app, "--tls-cert", flags.overrides.tls_cert, "PEM certificate chain for --tcp");
  AddOverride(app, "--tls-key", flags.overrides.tls_key, "PEM private key for --tcp");
  AddOverride(app, "--token-file", flags.overrides.token_file,
              "File holding the bearer token TCP clients must send (never put a token on a command line)");
  AddOverride(app, "--max-running-virtual", flags.overrides.max_running_virtual,
              "Virtual-rig sessions running at once " + sltune::server::kMaxRunningVirtualRange.Text());
  app.add_flag_function(
      "--resume-interrupted,!--no-resume-interrupted",
      [&flags](std::int64_t count) { flags.overrides.resume_interrupted = count > 0; },
      "After a restart, resume sessions that were running (default yes)");
  AddOverride(app, "--checkpoint-interval", flags.overrides.checkpoint_interval,
              "Default iterations between checkpoints " + sltune::core::kIntervalRange.Text());
  AddOverride(app, "--rig-open-timeout", flags.overrides.rig_open_timeout_s,
              "Longest wait of a rig open, seconds " + sltune::server::kRigOpenTimeoutRange.Text() +
                  " (default 10): a remote agent's connect_timeout is cut to it");
  app.add_option_function<std::vector<std::string>>(
      "--rig", [&flags](const std::vector<std::string>& rigs) { flags.overrides.rigs = rigs; },
      "Physical rig spec to offer (repeatable; replaces the config's rigs)");
  app.add_option_function<std::vector<std::string>>(
      "--scene-dir", [&flags](const std::vector<std::string>& dirs) { flags.overrides.scene_dirs = dirs; },
      "Absolute folder whose scene files (sim:PATH) and replays (replay:PATH) clients may name (repeatable; "
      "replaces the config's scene_dirs)");
  AddOverride(app, "--log-level", flags.overrides.log_level, "trace, debug, info, warn, error, critical or off");
  AddOverride(app, "--log-format", flags.overrides.log_format,
              "auto (journald under systemd, color on a terminal, else plain), color, plain or journald");
  app.add_option("--ready-file", flags.ready_file,
                 "Write this file (JSON: pid, addresses) once serving; removed on exit");
  app.add_flag("--print-config", flags.print_config, "Print the effective configuration as JSON and exit");
}

// ---- signals ---------------------------------------------------------------------

sigset_t ShutdownSignals() {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  return signals;
}

// Not every thread blocks the signals: OpenBLAS starts its threads when the
// library is loaded, before main, with nothing blocked. A process-directed
// signal that the kernel hands to one of them would take its default action
// (death by SIGTERM: 143) unless it has a handler; these are those handlers.
// Async-signal-safe: pthread_kill, write(2) and _exit(2) only.
pthread_t g_main_thread;

// Before the first signal: to the main thread, whose sigwait takes it.
void ForwardToMain(int signal_number) { ::pthread_kill(g_main_thread, signal_number); }

// After it: a second signal exits 1 at once, as documented.
void ExitAtOnce(int /*signal_number*/) {
  static constexpr char kMessage[] = "sltuned: signal again: exiting without waiting\n";
  (void)!::write(STDERR_FILENO, kMessage, sizeof kMessage - 1);
  ::_exit(kExitFailure);
}

void HandleShutdownSignals(void (*handler)(int)) {
  struct sigaction action {};
  action.sa_handler = handler;
  sigfillset(&action.sa_mask);
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
}

int Run(const DaemonConfig& config, const Flags& flags) {
  // Blocked before any thread exists, so that every thread inherits the mask
  // and the signals reach only the sigwait below: no work in a signal handler.
  const sigset_t signals = ShutdownSignals();
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  g_main_thread = ::pthread_self();
  HandleShutdownSignals(ForwardToMain);  // for the threads that were there before this mask
  std::signal(SIGPIPE, SIG_IGN);

  sltune::server::ServerOptions server_options;
  server_options.unix_socket = config.listen;
  server_options.tcp_address = config.tcp;
  server_options.tls_cert_file = config.tls_cert;
  server_options.tls_key_file = config.tls_key;
  server_options.max_message_bytes = config.max_message_mb * (1 << 20);
  server_options.service.io_threads = config.io_threads;
  server_options.service.compute_threads = config.compute_threads;
  if (!config.tcp.empty()) {
    auto token = sltune::server::ReadTokenFile(config.token_file);
    if (!token.ok()) {
      spdlog::critical("{}", token.status().message());
      return kExitUsage;
    }
    if (!token->warning.empty()) spdlog::warn("{}", token->warning);
    server_options.bearer_token = token->value;
  }

  // Refuse early, before touching the state directory: a daemon already
  // serving this socket or this state directory wins.
  if (!config.listen.empty()) {
    if (auto in_use = sltune::server::PrepareUnixSocketPath(config.listen); !in_use.ok()) {
      spdlog::critical("{}", in_use.message());
      return kExitFailure;
    }
  }
  if (std::string error; !LockStateDir(config.state_dir, &error)) {
    spdlog::critical("{}", error);
    return kExitFailure;
  }

  auto manager = sltune::server::SessionManager::Open(config.ToDaemonOptions());
  if (!manager.ok()) {
    spdlog::critical("state dir {}: {}", config.state_dir.string(), manager.status().message());
    return kExitFailure;
  }
  auto server = sltune::server::TunerServer::Start(**manager, server_options);
  if (!server.ok()) {
    spdlog::critical("{}", server.status().message());
    (*manager)->Shutdown();
    return kExitFailure;
  }
  std::string listening;
  for (const auto& address : (*server)->addresses()) listening += (listening.empty() ? "" : ", ") + address;
  spdlog::info("sltuned {} serving {} on {} (state dir {})", sltune::server::Version(), sltune::server::ApiName(),
               listening, config.state_dir.string());
  if (!flags.ready_file.empty() && !WriteReadyFile(flags.ready_file, (*server)->addresses())) {
    spdlog::error("--ready-file {}: cannot write it: {}", flags.ready_file, std::strerror(errno));
  }

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  HandleShutdownSignals(ExitAtOnce);  // first: the main thread waits for no signal from now on
  spdlog::info("{}: shutting down (sessions checkpoint and become INTERRUPTED)", strsignal(signal_number));
  // A second signal means "now": for a shutdown stuck in a long Evaluate.
  // This thread takes it where it is blocked; ExitAtOnce where it is not.
  std::thread([signals] {
    int again = 0;
    sigwait(&signals, &again);
    spdlog::warn("{} again: exiting without waiting", strsignal(again));
    std::_Exit(kExitFailure);
  }).detach();

  const auto timeout = std::chrono::milliseconds(static_cast<long long>(config.shutdown_timeout_s * 1000));
  const auto deadline = std::chrono::system_clock::now() + timeout;
  // The backstop. Rig waits end at once (SessionManager::Shutdown), queued
  // calls are answered UNAVAILABLE, and at the deadline gRPC cancels the
  // calls still open; but a handler that cannot be interrupted (an Evaluate
  // computing for minutes) would still hold Server::Shutdown up. Once the
  // deadline is kShutdownBackstop past, the daemon exits without it: status 0
  // when the sessions were stopped and checkpointed by then, else 1.
  std::mutex shutdown_mutex;
  std::condition_variable shutdown_done;
  bool stopped = false, sessions_stopped = false;
  std::thread backstop([&, give_up = std::chrono::steady_clock::now() + timeout + kShutdownBackstop] {
    std::unique_lock lock(shutdown_mutex);
    if (shutdown_done.wait_until(lock, give_up, [&] { return stopped; })) return;
    spdlog::warn("calls still running {} s after shutdown_timeout_s = {} s: exiting without them",
                 kShutdownBackstop.count(), config.shutdown_timeout_s);
    if (!config.listen.empty()) ::unlink(config.listen.c_str());
    if (!flags.ready_file.empty()) ::unlink(flags.ready_file.c_str());
    std::_Exit(sessions_stopped ? kExitOk : kExitFailure);
  });
  (*server)->BeginShutdown();
  (*manager)->Shutdown();  // ends rig waits; checkpoints; ends watch streams
  {
    std::lock_guard lock(shutdown_mutex);
    sessions_stopped = true;
  }
  (*server)->Shutdown(deadline);
  {
    std::lock_guard lock(shutdown_mutex);
    stopped = true;
  }
  shutdown_done.notify_all();
  backstop.join();
  server->reset();
  manager->reset();
  if (!flags.ready_file.empty()) std::filesystem::remove(flags.ready_file);
  spdlog::info("stopped");
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  CLI::App app{"sltuned: the sltune daemon. Runs tuning sessions as jobs and serves the sltune.v1.Tuner gRPC API."};
  app.set_version_flag("--version", "sltuned " + sltune::server::Version() + " (api " + sltune::server::ApiName() + ")");
  const auto environment = sltune::server::ConfigEnvironment::Current();
  Flags flags;
  AddFlags(app, flags, environment);
  CLI11_PARSE(app, argc, argv);

  DaemonConfig config = sltune::server::DefaultConfig(environment);
  if (!flags.config_file.empty()) {
    auto from_file = sltune::server::ApplyConfigFile(flags.config_file, config);
    if (!from_file.ok()) {
      std::cerr << "sltuned: " << from_file.status().message() << "\n";
      return kExitUsage;
    }
    config = std::move(*from_file);
  }
  sltune::server::ApplyOverrides(flags.overrides, &config);
  if (auto invalid = config.Check(); !invalid.ok()) {
    std::cerr << "sltuned: configuration: " << invalid.message() << "\n";
    return kExitUsage;
  }
  if (flags.print_config) {
    std::cout << sltune::server::ConfigToJson(config) << "\n";
    return kExitOk;
  }
  SetUpLogging(config);
  return Run(config, flags);
}
