#include "private_daemon.h"

#include <stdlib.h>
#include <sys/un.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "printed.h"

namespace sltune::client {

namespace {

// A fresh directory PARENT/PREFIX-XXXXXX (mode 0700); throws kLocalIo naming what it was for.
std::filesystem::path MakeTemporaryDirectory(const std::filesystem::path& parent, const std::string& prefix,
                                             const std::string& what) {
  std::string path = (parent / (prefix + "-XXXXXX")).string();
  if (!::mkdtemp(path.data()))
    throw CommandError(ExitCode::kLocalIo, "cannot create a temporary directory for " + what + " in " +
                                               parent.string() + ": " + std::strerror(errno));
  return path;
}

// The last lines of the daemon's log (at most max_bytes of them): the error
// quotes them, because the folder holding the log is removed with the daemon.
std::string LogTail(const std::filesystem::path& log, std::size_t max_bytes) {
  std::ifstream in(log, std::ios::binary);
  if (!in) return "(no log)";
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  const std::streamoff start = std::max<std::streamoff>(0, size - static_cast<std::streamoff>(max_bytes));
  in.seekg(start);
  std::string tail(static_cast<std::size_t>(size - start), '\0');
  in.read(tail.data(), static_cast<std::streamsize>(tail.size()));
  if (start > 0) tail = "..." + tail.substr(std::min(tail.size(), tail.find('\n') + 1));
  while (!tail.empty() && (tail.back() == '\n' || tail.back() == '\r')) tail.pop_back();
  return tail.empty() ? "(empty log)" : tail;
}

}  // namespace

std::unique_ptr<PrivateDaemon> PrivateDaemon::Start(const std::string& name,
                                                    const std::vector<std::string>& extra_args, double timeout_s) {
  const std::filesystem::path sltuned = SelfExecutableDir() / "sltuned";
  if (!std::filesystem::exists(sltuned))
    throw CommandError(ExitCode::kUnreachable,
                       "no daemon answers and there is no " + sltuned.string() + " to start (build the sltuned target)");
  std::unique_ptr<PrivateDaemon> daemon(new PrivateDaemon());
  daemon->dir_ = MakeTemporaryDirectory(std::filesystem::temp_directory_path(), "sltune-" + name, "the daemon");
  // A unix socket's path has at most sizeof(sun_path) - 1 bytes. TMPDIR can be
  // deeper than that (a cluster's per-job scratch, e.g. Slurm's TaskProlog):
  // then only the socket goes to a short folder of its own in /tmp.
  std::filesystem::path socket = daemon->dir_ / "sltuned.sock";
  if (socket.string().size() >= sizeof(sockaddr_un::sun_path)) {
    daemon->socket_dir_ = MakeTemporaryDirectory("/tmp", "sltune-" + name + "-socket", "the daemon's socket");
    socket = daemon->socket_dir_ / "sltuned.sock";
  }
  const auto ready = daemon->dir_ / "ready.json";
  daemon->log_ = daemon->dir_ / "sltuned.log";
  std::vector<std::string> argv = {sltuned.string(),  "--listen",     socket.string(),
                                   "--state-dir",     (daemon->dir_ / "state").string(),
                                   "--ready-file",    ready.string(), "--log-format",
                                   "plain"};
  argv.insert(argv.end(), extra_args.begin(), extra_args.end());
  daemon->process_ = Subprocess::Spawn(argv, {}, daemon->log_);
  PrivateDaemon* raw = daemon.get();
  daemon->on_termination_ = std::make_unique<TerminationCleanup>([raw] { raw->StopOnce(); });
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  constexpr std::size_t kQuotedLogBytes = 2000;
  while (!std::filesystem::exists(ready)) {
    if (!daemon->process_->Running())
      throw CommandError(ExitCode::kUnreachable,
                         "the private sltuned exited at start; its log:\n" + LogTail(daemon->log_, kQuotedLogBytes));
    if (std::chrono::steady_clock::now() > deadline)
      throw CommandError(ExitCode::kUnreachable, "the private sltuned did not become ready within " +
                                                     Printed("%g", timeout_s) + " s; its log:\n" +
                                                     LogTail(daemon->log_, kQuotedLogBytes));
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
    if (!socket_dir_.empty()) std::filesystem::remove_all(socket_dir_, ignored);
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
