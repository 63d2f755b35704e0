#include "sltune/testing/cli_process.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "sltune/client/process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/files.h"

namespace sltune::testing {

CliResult RunSltune(const std::filesystem::path& dir, const std::vector<std::string>& args,
                    double timeout_s) {
  static int counter = 0;
  const std::string tag = std::to_string(::getpid()) + "-" + std::to_string(++counter);
  const auto out = dir / ("cli-" + tag + ".out"), err = dir / ("cli-" + tag + ".err");
  std::vector<std::string> argv = {(BinDir() / "sltune").string()};
  argv.insert(argv.end(), args.begin(), args.end());
  auto child = client::Subprocess::Spawn(argv, out, err);
  CliResult result;
  const auto status = child->Wait(timeout_s);
  result.exit_code = status ? *status : -1;  // -1: timed out (the destructor kills it)
  child.reset();
  result.out = ReadText(out);
  result.err = ReadText(err);
  return result;
}

nlohmann::json JsonOut(const CliResult& result) {
  try {
    return nlohmann::json::parse(result.out);
  } catch (const nlohmann::json::exception& e) {
    ADD_FAILURE() << "not JSON (" << e.what() << "): " << result.out << "\nstderr: " << result.err;
    return nlohmann::json::object();
  }
}

}  // namespace sltune::testing
