// Exit codes: the gRPC status and session state mappings, and the codes the
// CLI returns for usage errors and an unreachable server (no daemon needed).
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "sltune/client/cli.h"
#include "sltune/client/connection.h"
#include "sltune/client/exit_codes.h"

namespace sltune::client {
namespace {

TEST(ExitCodeTest, StatusCodes) {
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::OK), ExitCode::kOk);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::UNAVAILABLE), ExitCode::kUnreachable);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::NOT_FOUND), ExitCode::kNotFound);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::INVALID_ARGUMENT), ExitCode::kInvalid);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::FAILED_PRECONDITION), ExitCode::kInvalid);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::OUT_OF_RANGE), ExitCode::kInvalid);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::ALREADY_EXISTS), ExitCode::kInvalid);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::UNAUTHENTICATED), ExitCode::kUnauthenticated);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::PERMISSION_DENIED), ExitCode::kUnauthenticated);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::DEADLINE_EXCEEDED), ExitCode::kCancelled);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::CANCELLED), ExitCode::kCancelled);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::INTERNAL), ExitCode::kServerError);
  EXPECT_EQ(ExitCodeForStatus(grpc::StatusCode::UNIMPLEMENTED), ExitCode::kServerError);
}

TEST(ExitCodeTest, DocumentedNumbersNeverChange) {
  EXPECT_EQ(ToInt(ExitCode::kOk), 0);
  EXPECT_EQ(ToInt(ExitCode::kUsage), 1);
  EXPECT_EQ(ToInt(ExitCode::kUnreachable), 2);
  EXPECT_EQ(ToInt(ExitCode::kNotFound), 3);
  EXPECT_EQ(ToInt(ExitCode::kInvalid), 4);
  EXPECT_EQ(ToInt(ExitCode::kSessionFailed), 5);
  EXPECT_EQ(ToInt(ExitCode::kSessionStopped), 6);
  EXPECT_EQ(ToInt(ExitCode::kUnauthenticated), 7);
  EXPECT_EQ(ToInt(ExitCode::kLocalIo), 8);
  EXPECT_EQ(ToInt(ExitCode::kServerError), 9);
  EXPECT_EQ(ToInt(ExitCode::kCancelled), 10);
}

TEST(ExitCodeTest, SessionOutcomes) {
  EXPECT_EQ(ExitCodeForSessionState(v1::SESSION_STATE_FINISHED), ExitCode::kOk);
  EXPECT_EQ(ExitCodeForSessionState(v1::SESSION_STATE_FAILED), ExitCode::kSessionFailed);
  EXPECT_EQ(ExitCodeForSessionState(v1::SESSION_STATE_STOPPED), ExitCode::kSessionStopped);
  EXPECT_EQ(ExitCodeForSessionState(v1::SESSION_STATE_INTERRUPTED), ExitCode::kSessionStopped);
}

TEST(ExitCodeTest, StatusNames) {
  EXPECT_EQ(StatusCodeName(grpc::StatusCode::UNAUTHENTICATED), "UNAUTHENTICATED");
  EXPECT_EQ(StatusCodeName(grpc::StatusCode::NOT_FOUND), "NOT_FOUND");
}

// ---- the CLI in-process, without a daemon ------------------------------------------

// A socket path where nothing listens.
const std::string kNoServer = "unix:/nonexistent-sltune-test-dir/sltuned.sock";

TEST(CliExitTest, HelpIsOk) {
  EXPECT_EQ(RunCli({"sltune", "--help"}), 0);
  EXPECT_EQ(RunCli({"sltune", "start", "--help"}), 0);
  EXPECT_EQ(RunCli({"sltune", "patterns", "get", "--help"}), 0);
}

TEST(CliExitTest, UsageErrors) {
  EXPECT_EQ(RunCli({"sltune"}), 1);                                 // no subcommand
  EXPECT_EQ(RunCli({"sltune", "no-such-command"}), 1);
  EXPECT_EQ(RunCli({"sltune", "status"}), 1);                       // id missing
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "start"}), 1);  // --rig missing
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "start", "--rig", "sim:board", "--iterations", "12abc"}), 1);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "start", "--rig", "sim:board", "--optimizer", "sgd"}), 1);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "start", "s-1", "--rig", "sim:board"}), 1);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "patterns", "get", "s-1", "--format", "npy"}), 1);  // needs -o
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "patterns", "get", "s-1", "--format", "tiff"}), 1);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "eval", "--code", "mps16", "--session", "s-1"}), 1);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "eval"}), 1);  // no pattern source
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "ls", "--state", "sleeping"}), 1);
}

TEST(CliExitTest, UnreachableServer) {
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "ls"}), 2);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "status", "s-1", "--json"}), 2);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "start", "--rig", "sim:board", "--iterations", "10"}), 2);
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "watch", "s-1"}), 2);
}

// A bare path is a Unix socket (as sltuned --listen takes it), not a host
// name that gRPC would send to DNS (issue 33).
TEST(CliExitTest, ABarePathIsAUnixSocket) {
  EXPECT_EQ(ResolveServerAddress("/run/x/sltuned.sock"), "unix:/run/x/sltuned.sock");
  EXPECT_EQ(ResolveServerAddress("./sltuned.sock"), "unix:./sltuned.sock");
  EXPECT_EQ(ResolveServerAddress("unix:/run/x.sock"), "unix:/run/x.sock");
  EXPECT_EQ(ResolveServerAddress("pi.lab:50051"), "pi.lab:50051");
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunCli({"sltune", "--server", "/nonexistent/sltuned.sock", "ls"}), 2);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("unix:/nonexistent/sltuned.sock"), std::string::npos) << err;
  EXPECT_EQ(err.find("DNS"), std::string::npos) << err;
}

TEST(CliExitTest, BadSpecFileIsInvalidArgument) {
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("sltune-spec-test-" + std::to_string(::getpid()) + ".json");
  std::ofstream(file) << R"({"learning_rat": 0.01})";
  EXPECT_EQ(RunCli({"sltune", "--server", kNoServer, "start", "--rig", "sim:board", "--spec", file.string()}), 4);
  std::filesystem::remove(file);
}

TEST(CliExitTest, UnreadableTokenFileIsLocalIo) {
  EXPECT_EQ(RunCli({"sltune", "--server", "localhost:1", "--token-file", "/nonexistent/token", "ls"}), 8);
}

}  // namespace
}  // namespace sltune::client
