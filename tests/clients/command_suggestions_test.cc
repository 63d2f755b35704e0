// A missing or misspelt command is named, with the closest command and the
// list of commands, and exits 1 (issue 33).
#include "command_suggestions.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "sltune/client/cli.h"
#include "sltune/core/closest_name.h"

namespace sltune::client {
namespace {

const std::vector<std::string> kTop = {"version", "rigs", "start", "status", "pause", "resume", "stop",
                                       "rm",      "ls",   "watch", "plot",   "eval",  "rig",    "scan"};

TEST(CommandSuggestions, SlipsAbbreviationsAndPrefixesFindTheirCommand) {
  EXPECT_EQ(core::ClosestName("lst", kTop), "ls");
  EXPECT_EQ(core::ClosestName("list", kTop), "ls");
  EXPECT_EQ(core::ClosestName("statsu", kTop), "status");
  EXPECT_EQ(core::ClosestName("STOP", kTop), "stop");
  EXPECT_EQ(core::ClosestName("wat", kTop), "watch");  // the one command it begins
  EXPECT_EQ(core::ClosestName("remove", kTop), "rm");
  EXPECT_EQ(core::ClosestName("calibrate", kTop), std::nullopt);
  EXPECT_EQ(core::ClosestName("", kTop), std::nullopt);
}

// What the user sees, through the CLI's own entry point (no daemon needed).
std::string StderrOf(const std::vector<std::string>& args, int* code) {
  ::testing::internal::CaptureStderr();
  *code = RunCli(args);
  return ::testing::internal::GetCapturedStderr();
}

TEST(CommandSuggestions, TheCliNamesTheWordTheClosestCommandAndTheList) {
  int code = 0;
  std::string err = StderrOf({"sltune", "list"}, &code);
  EXPECT_EQ(code, 1);
  EXPECT_EQ(err.rfind("sltune: unknown command \"list\" for sltune (did you mean 'ls'?); the commands are:\n", 0), 0u)
      << err;
  EXPECT_NE(err.find("\n  ls "), std::string::npos);
  EXPECT_NE(err.find("\n  calibrate "), std::string::npos);

  err = StderrOf({"sltune", "--server", "unix:/nowhere", "statsu", "x"}, &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("unknown command \"statsu\" for sltune (did you mean 'status'?)"), std::string::npos) << err;

  err = StderrOf({"sltune"}, &code);
  EXPECT_EQ(code, 1);
  EXPECT_EQ(err.rfind("sltune: sltune needs a command; the commands are:\n", 0), 0u) << err;

  err = StderrOf({"sltune", "rig", "chek", "sim:board"}, &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("unknown command \"chek\" for sltune rig (did you mean 'check'?)"), std::string::npos) << err;
  EXPECT_NE(err.find("\n  check "), std::string::npos);
}

}  // namespace
}  // namespace sltune::client
