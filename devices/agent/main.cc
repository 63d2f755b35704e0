// sltune-agent: serves one rig of this host (a camera and projector, or a
// virtual rig) over the RigAgent protocol, so that sltuned on another host
// can tune it as "remote:HOST:PORT" (docs/remote-rigs.md).
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "remote/agent_service.h"
#include "remote/remote_common.h"
#include "sltune/core/float_environment.h"
#include "sltune/devices/rig.h"
#include "sltune/version.h"

namespace {

// Threads a library started before main() (OpenBLAS's pool) do not have the
// stop signals blocked: one the kernel hands to them would kill the agent
// without its orderly stop. Their handler passes it on to the main thread's
// sigwait (as sltuned does). Async-signal-safe: pthread_kill only.
pthread_t g_main_thread;
void ForwardToMain(int signal_number) { ::pthread_kill(g_main_thread, signal_number); }

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  namespace remote = sltune::devices::remote;
  CLI::App app{
      "sltune-agent: serves a projector-camera rig of this host to sltuned on another (RigAgent protocol, "
      "proto/sltune/v1/rig.proto)"};
  std::string rig_spec = "sim:board";
  remote::AgentOptions options;
  std::string token_file;
  std::string log_level = "info";
  app.add_option("--rig", rig_spec, "the rig to serve: sim:PRESET, sim:SCENE.json, libcamera:..., v4l2:..., replay:...")
      ->capture_default_str();
  app.add_option("--listen", options.listen,
                 "unix:PATH, or HOST:PORT (TCP needs --tls-cert, --tls-key and --token-file, or --insecure-loopback)")
      ->required();
  app.add_option("--tls-cert", options.tls_cert_file, "PEM certificate chain of this agent (TCP)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", options.tls_key_file, "PEM private key of --tls-cert")->check(CLI::ExistingFile);
  app.add_option("--token-file", token_file,
                 "file whose first line is the bearer token every call must carry (authorization: Bearer TOKEN)")
      ->check(CLI::ExistingFile);
  app.add_flag("--insecure-loopback", options.insecure_loopback,
               "allow plaintext TCP on a loopback address (127.0.0.1, ::1): tests and SSH tunnels only");
  app.add_option("--lease-ttl", options.lease_ttl_s,
                 "seconds a lease lives without renewal; a vanished daemon frees the rig after this long")
      ->check(CLI::Range(0.05, 3600.0))
      ->capture_default_str();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, critical, off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}))
      ->capture_default_str();
  app.set_version_flag("--version", SLTUNE_VERSION);
  CLI11_PARSE(app, argc, argv);

  spdlog::set_default_logger(spdlog::stderr_color_mt("sltune-agent"));
  spdlog::set_level(spdlog::level::from_str(log_level));

  if (!token_file.empty()) {
    std::ifstream in(token_file);
    std::ostringstream text;
    text << in.rdbuf();
    options.token = remote::Trimmed(text.str());
    if (options.token.empty()) {
      spdlog::critical("token file '{}' is empty", token_file);
      return 2;
    }
    struct stat info {};
    if (::stat(token_file.c_str(), &info) == 0 && (info.st_mode & (S_IRWXG | S_IRWXO)) != 0)
      spdlog::warn("token file '{}' is accessible by group or others; chmod 600 it", token_file);
  }
  if (const auto checked = remote::CheckAgentOptions(options); !checked.ok()) {
    spdlog::critical("{}", checked.message());
    return 2;
  }

  // SIGTERM and SIGINT are taken by sigwait below, on this thread only: block
  // them before any other thread (gRPC's, the rig's) exists so all inherit the mask.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  g_main_thread = ::pthread_self();
  struct sigaction forward {};
  forward.sa_handler = ForwardToMain;
  sigfillset(&forward.sa_mask);
  sigaction(SIGTERM, &forward, nullptr);
  sigaction(SIGINT, &forward, nullptr);
  std::signal(SIGPIPE, SIG_IGN);  // a client that vanishes mid-write must not kill the agent

  auto rig = sltune::devices::CreateRig(rig_spec);
  if (!rig.ok()) {
    spdlog::critical("cannot open rig '{}': {}", rig_spec, rig.status().ToString());
    return 3;
  }
  const sltune::devices::RigDescription description = (*rig)->Describe();
  auto server = remote::AgentServer::Start(std::move(*rig), options);
  if (!server.ok()) {
    spdlog::critical("{}", server.status().message());
    return 3;
  }
  const char* security = !options.tls_cert_file.empty()        ? "TLS"
                         : options.listen.starts_with("unix:") ? "unix socket"
                                                               : "plaintext loopback";
  spdlog::info("serving '{}' ({}x{} camera, {} bits, N = {} columns, {} rows{}, {} scripted poses) on {} ({}, {}), "
               "lease TTL {} s",
               description.spec, description.camera_width, description.camera_height, description.bit_depth,
               description.projector_columns, description.projector_rows,
               description.supports_rows ? ", row patterns" : "", description.scripted_poses, (*server)->address(),
               security, options.token.empty() ? "no token" : "bearer token", options.lease_ttl_s);
  // One line on stdout for scripts and tests that asked for port 0.
  std::printf("listening on %s\n", (*server)->address().c_str());
  std::fflush(stdout);

  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  spdlog::info("{}: shutting down (calls in flight get 5 s)", signal_number == SIGTERM ? "SIGTERM" : "SIGINT");
  (*server)->Shutdown(5.0);
  spdlog::info("stopped");
  return 0;
}
