#include "private_daemon.h"

#include <stdlib.h>

#include <chrono>
#include <csignal>
#include <thread>

#include <nlohmann/json.hpp>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"

namespace sltune::client {

std::unique_ptr<PrivateDaemon> PrivateDaemon::Start(const std::string& name,
                                                    const std::vector<std::string>& extra_args, double timeout_s) {
  const std::filesystem::path sltuned = SelfExecutableDir() / "sltuned";
  if (!std::filesystem::exists(sltuned))
    throw CommandError(ExitCode::kUnreachable,
                       "no daemon answers and there is no " + sltuned.string() + " to start (build the sltuned target)");
  std::string dir_template = (std::filesystem::temp_directory_path() / ("sltune-" + name + "-XXXXXX")).string();
  if (!::mkdtemp(dir_template.data()))
    throw CommandError(ExitCode::kLocalIo, "cannot create a temporary directory for the daemon");
  std::unique_ptr<PrivateDaemon> daemon(new PrivateDaemon());
  daemon->dir_ = dir_template;
  const auto ready = daemon->dir_ / "ready.json";
  daemon->log_ = daemon->dir_ / "sltuned.log";
  std::vector<std::string> argv = {sltuned.string(),  "--listen",     (daemon->dir_ / "sltuned.sock").string(),
                                   "--state-dir",     (daemon->dir_ / "state").string(),
                                   "--ready-file",    ready.string(), "--log-format",
                                   "plain"};
  argv.insert(argv.end(), extra_args.begin(), extra_args.end());
  daemon->process_ = Subprocess::Spawn(argv, {}, daemon->log_);
  PrivateDaemon* raw = daemon.get();
  daemon->on_termination_ = std::make_unique<TerminationCleanup>([raw] { raw->StopOnce(); });
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!std::filesystem::exists(ready)) {
    if (!daemon->process_->Running())
      throw CommandError(ExitCode::kUnreachable, "the private sltuned exited at start; its log: " + daemon->log_.string());
    if (std::chrono::steady_clock::now() > deadline)
      throw CommandError(ExitCode::kUnreachable,
                         "the private sltuned did not become ready; its log: " + daemon->log_.string());
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  try {
    const nlohmann::json info = nlohmann::json::parse(ReadFile(ready));
    daemon->address_ = info.at("addresses").at(0).get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    throw CommandError(ExitCode::kUnreachable, "cannot read the daemon's ready file " + ready.string() + ": " + e.what());
  }
  return daemon;
}

PrivateDaemon::~PrivateDaemon() {
  StopOnce();
  on_termination_.reset();  // waits for a termination cleanup that is running
}

void PrivateDaemon::StopOnce() {
  std::call_once(stopped_, [this] {
    if (process_) {
      process_->Signal(SIGTERM);
      if (!process_->Wait(20)) process_->Signal(SIGKILL);
      process_->Wait(-1);
    }
    std::error_code ignored;
    std::filesystem::remove_all(dir_, ignored);
  });
}

namespace {

// The path of a rig spec that names one (sim:FILE.json, replay:FOLDER); "" otherwise.
std::string PathOf(const std::string& spec) {
  if (spec.rfind("replay:", 0) == 0) return spec.substr(7);
  if (spec.rfind("sim:", 0) != 0) return "";
  const std::string rest = spec.substr(4);
  // A preset is a bare name; a scene file has a folder or a .json ending (as the factory tells them apart).
  const bool file = rest.find('/') != std::string::npos || std::filesystem::path(rest).extension() == ".json";
  return file ? rest : "";
}

}  // namespace

std::string PrivateDaemon::AbsoluteRigSpec(const std::string& spec) {
  const std::string path = PathOf(spec);
  if (path.empty() || std::filesystem::path(path).is_absolute()) return spec;
  std::error_code error;
  const std::filesystem::path absolute = std::filesystem::absolute(path, error);
  if (error) return spec;
  return spec.substr(0, spec.find(':') + 1) + absolute.lexically_normal().string();
}

std::vector<std::string> PrivateDaemon::SceneDirFlags(const std::vector<std::string>& rig_specs) {
  std::vector<std::string> flags;
  for (const std::string& spec : rig_specs) {
    const std::string path = PathOf(AbsoluteRigSpec(spec));
    if (path.empty()) continue;
    flags.push_back("--scene-dir");
    flags.push_back(std::filesystem::path(path).parent_path().string());
  }
  return flags;
}

}  // namespace sltune::client
