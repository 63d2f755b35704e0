// A daemon of our own, for `sltune demo` and `sltune sweep run` when no sltuned
// answers: the sltuned beside this executable, on a temporary socket and state
// directory that live as long as the object.
#pragma once

#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "sltune/client/process.h"
#include "termination.h"

namespace sltune::client {

class PrivateDaemon {
 public:
  // `name` names the temporary directory ($TMPDIR/sltune-NAME-XXXXXX, /tmp
  // without TMPDIR), which holds the state, the log and the socket; when
  // TMPDIR is too deep for a unix socket's path, the socket alone goes to
  // /tmp/sltune-NAME-socket-XXXXXX. extra_args go to sltuned after the socket
  // and state flags. Throws CommandError (kUnreachable, kLocalIo) quoting the
  // end of the daemon's log when it does not come up within timeout_s.
  static std::unique_ptr<PrivateDaemon> Start(const std::string& name, const std::vector<std::string>& extra_args,
                                              double timeout_s);
  // SIGTERM lets it checkpoint and stop; SIGKILL if it hangs. Then its
  // directories are removed.
  ~PrivateDaemon();
  PrivateDaemon(const PrivateDaemon&) = delete;
  PrivateDaemon& operator=(const PrivateDaemon&) = delete;

  // The client's own rigs for its own daemon: a sim:PATH or replay:PATH with
  // a relative PATH made absolute (the daemon opens files only by absolute
  // path), and the --scene-dir flags that let a private daemon open them.
  static std::string AbsoluteRigSpec(const std::string& spec);
  static std::vector<std::string> SceneDirFlags(const std::vector<std::string>& rig_specs);

  const std::string& address() const { return address_; }
  const std::filesystem::path& log() const { return log_; }

 private:
  PrivateDaemon() = default;
  // Stops the daemon (SIGTERM: it checkpoints; SIGKILL if it hangs) and
  // removes the folder, once, whoever calls first: the destructor or the
  // termination handler (the other waits for it).
  void StopOnce();

  std::filesystem::path dir_, socket_dir_, log_;  // socket_dir_: empty unless TMPDIR is too deep
  std::string address_;
  std::unique_ptr<Subprocess> process_;
  std::once_flag stopped_;
  std::unique_ptr<TerminationCleanup> on_termination_;  // last: unregistered before the rest goes
};

}  // namespace sltune::client
