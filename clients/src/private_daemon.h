// A daemon of our own, for `sltune demo` and `sltune sweep run` when no sltuned
// answers: the sltuned beside this executable, on a temporary socket and state
// directory that live as long as the object.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "sltune/client/process.h"

namespace sltune::client {

class PrivateDaemon {
 public:
  // `name` names the temporary directory (/tmp/sltune-NAME-XXXXXX); extra_args
  // go to sltuned after the socket and state flags. Throws CommandError
  // (kUnreachable, kLocalIo) naming the daemon's log when it does not come up
  // within timeout_s.
  static std::unique_ptr<PrivateDaemon> Start(const std::string& name, const std::vector<std::string>& extra_args,
                                              double timeout_s);
  // SIGTERM lets it checkpoint and stop; SIGKILL if it hangs. Then the
  // directory is removed.
  ~PrivateDaemon();
  PrivateDaemon(const PrivateDaemon&) = delete;
  PrivateDaemon& operator=(const PrivateDaemon&) = delete;

  const std::string& address() const { return address_; }
  const std::filesystem::path& log() const { return log_; }

 private:
  PrivateDaemon() = default;
  std::filesystem::path dir_, log_;
  std::string address_;
  std::unique_ptr<Subprocess> process_;
};

}  // namespace sltune::client
