#include "sltune/client/cli.h"

#include <algorithm>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "command_suggestions.h"
#include "commands.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/terminal.h"
#include "sltune/version.h"
#include "sweep.h"

namespace sltune::client {

ConnectionOptions GlobalOptions::ToConnectionOptions() const {
  ConnectionOptions options;
  options.server = ResolveServerAddress(server);
  options.token_file = token_file;
  options.tls_ca = tls_ca;
  options.tls_server_name = tls_server_name;
  return options;
}

std::unique_ptr<Connection> GlobalOptions::Connect() const { return Connection::Open(ToConnectionOptions()); }

int RunCli(int argc, const char* const* argv) {
  CLI::App app{"sltune: control sltuned, the structured-light pattern tuner (docs/cli.md)", "sltune"};
  app.require_subcommand(1);
  // Global options may come before or after the subcommand.
  app.fallthrough();
  auto globals = std::make_shared<GlobalOptions>();
  app.add_option("--server", globals->server,
                 "sltuned's address: unix:/path/sltuned.sock (or the bare path) or HOST:PORT (TLS); default $SLTUNE_SERVER, else the "
                 "daemon's default socket (" + DefaultSocketAddress() + ")");
  app.add_option("--token-file", globals->token_file,
                 "file with the bearer token for a TCP server (default $SLTUNE_TOKEN_FILE)");
  app.add_option("--tls-ca", globals->tls_ca, "PEM file of the CA that signed a TCP server's certificate");
  app.add_option("--tls-server-name", globals->tls_server_name, "name to check in the server's certificate");
  app.add_flag("--json", globals->json, "machine-readable JSON on stdout (proto3 JSON mapping, proto field names)");
  app.set_version_flag("--version", "sltune client " SLTUNE_VERSION " (api sltune.v1)");

  AddSessionCommands(app, globals);
  AddResultCommands(app, globals);
  AddRigCommands(app, globals);
  AddScanCommands(app, globals);
  AddDemoCommand(app, globals);
  sweep::AddSweepCommand(app, globals);

  try {
    app.parse(argc, argv);
  } catch (const CLI::RequiredError& e) {
    // A missing or misspelt command: say which, and what the commands are.
    const std::vector<std::string> args(argv + std::min(argc, 1), argv + argc);
    if (const std::optional<std::string> message = MissingCommandMessage(app, args)) {
      std::fprintf(stderr, "sltune: %s\n", TerminalSafe(*message).c_str());
      return ToInt(ExitCode::kUsage);
    }
    app.exit(e);
    return ToInt(ExitCode::kUsage);
  } catch (const CLI::ParseError& e) {
    const int printed = app.exit(e);  // prints help or the parse error
    return printed == 0 ? ToInt(ExitCode::kOk) : ToInt(ExitCode::kUsage);
  } catch (const CommandError& e) {
    std::fflush(stdout);
    std::fprintf(stderr, "sltune: %s\n", TerminalSafe(e.what()).c_str());
    return ToInt(e.code());
  }
  return ToInt(ExitCode::kOk);
}

int RunCli(const std::vector<std::string>& args) {
  std::vector<const char*> argv;
  for (const std::string& arg : args) argv.push_back(arg.c_str());
  return RunCli(static_cast<int>(argv.size()), argv.data());
}

}  // namespace sltune::client
