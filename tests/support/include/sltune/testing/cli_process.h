// The sltune CLI run as a child process of a test.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace sltune::testing {

struct CliResult {
  int exit_code = -1;  // -1: killed after the timeout
  std::string out, err;
};

// Runs build/bin/sltune with `args` and waits, killing it after timeout_s. Its
// stdout and stderr go through files in `dir` (kept there, one pair per run).
CliResult RunSltune(const std::filesystem::path& dir, const std::vector<std::string>& args,
                    double timeout_s = 120);

// The run's stdout as JSON; an empty object, and a test failure showing the
// output, when it is not JSON.
nlohmann::json JsonOut(const CliResult& result);

}  // namespace sltune::testing
