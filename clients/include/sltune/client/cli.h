// The sltune command line: subcommands over the Tuner API (docs/cli.md).
#pragma once

#include <string>
#include <vector>

namespace sltune::client {

// Parses and runs one command; returns the exit code (exit_codes.h). Messages
// go to stderr, results to stdout.
int RunCli(int argc, const char* const* argv);
int RunCli(const std::vector<std::string>& args);  // args[0] is the program name

// First in main(), before any thread: on SIGINT, SIGTERM or SIGHUP the CLI
// stops what it started (a private daemon, its temporary folder) and then
// ends as the signal says (clients/src/termination.h).
void InstallTerminationHandler();

}  // namespace sltune::client
