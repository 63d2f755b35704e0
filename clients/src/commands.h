// Internal to the CLI: the options every command shares and the functions that
// add each group of subcommands to the app.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "sltune/client/connection.h"
#include "sltune/client/figures.h"

namespace sltune::client {

struct GlobalOptions {
  std::string server;           // --server ("" = SLTUNE_SERVER or the default socket)
  std::string token_file;       // --token-file
  std::string tls_ca;           // --tls-ca
  std::string tls_server_name;  // --tls-server-name
  bool json = false;            // --json: machine-readable output on stdout

  ConnectionOptions ToConnectionOptions() const;
  std::unique_ptr<Connection> Connect() const;
};

// The session `id` as GetSession, StartSession, PauseSession, ResumeSession or
// StopSession (`rpc`) returns it; throws CommandError with the call's status.
v1::Session CallSession(Connection& connection, const std::string& rpc, const std::string& id);

// Results of a session (current, or a checkpoint's when checkpoint_id is set).
v1::PatternSet FetchPatterns(Connection& connection, const std::string& session_id, const std::string& checkpoint_id);
v1::DecoderWeights FetchDecoder(Connection& connection, const std::string& session_id, const std::string& checkpoint_id);

// loss.png, patterns.png, patterns_bands.png (16-bit), spectra.png in `dir`
// (created); returns the paths written.
std::vector<std::filesystem::path> WriteSessionFigures(const std::filesystem::path& dir, const std::string& title,
                                                       const v1::PatternSet& patterns, const Curve& loss,
                                                       const Curve& heldout_exact);
// PREFIXerror.{png,npy} and PREFIXdisparity.{png,npy} of an evaluation with maps.
std::vector<std::filesystem::path> WriteEvaluationMaps(const std::filesystem::path& dir, const std::string& prefix,
                                                       const v1::EvaluateResponse& response);
// Creates `dir` (and parents) or throws CommandError(kLocalIo).
void MakeDirectory(const std::filesystem::path& dir);

// rigs, start, ls, status, watch, pause, resume, stop, rm, checkpoints, version
void AddSessionCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals);
// patterns get, decoder get, plot, eval, decode
void AddResultCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals);
// rig check (commands_rigs.cc)
void AddRigCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals);
// rig show, rig preview, rig exposure (commands_rig_setup.cc), under `rig`
void AddRigSetupCommands(CLI::App& rig, const std::shared_ptr<GlobalOptions>& globals);
// calibrate, scan (commands_scanning.cc)
void AddScanCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals);
// The table of what became of a scan's pixels.
void PrintScanCounts(const v1::ScanCounts& counts);
// The levels a lit mask was set from, one line.
void PrintLitLevels(const v1::LitLevels& lit);
// The neighbourhood check's line: its jump, or that it was off (0).
void PrintConsistency(double max_column_jump);
// demo
void AddDemoCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals);

}  // namespace sltune::client
