// The CLI's connection to sltuned: address resolution (--server, SLTUNE_SERVER,
// the default unix socket), transport security (a unix socket is plain; TCP is
// TLS with a bearer token) and turning a failed call into a CommandError.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "sltune/v1/tuner.grpc.pb.h"

namespace sltune::client {

// The daemon's default socket, found as sltuned places it: the first that
// exists of $RUNTIME_DIRECTORY/sltuned.sock, $XDG_RUNTIME_DIR/sltune/sltuned.sock
// and /run/sltune/sltuned.sock; when none exists, the first of them.
std::string DefaultSocketAddress();
// --server when given, else $SLTUNE_SERVER, else DefaultSocketAddress(); a
// bare path ("/run/x.sock", "./x.sock") is a Unix socket: "unix:" + path.
std::string ResolveServerAddress(const std::string& flag);
// "unix:/path" or "unix:///path".
bool IsUnixAddress(const std::string& address);

struct ConnectionOptions {
  std::string server;           // resolved address
  std::string token_file;       // bearer token (TCP); "" = $SLTUNE_TOKEN_FILE, or none
  std::string tls_ca;           // PEM roots for TCP; "" = the system roots
  std::string tls_server_name;  // overrides the name checked in the certificate
};

class Connection {
 public:
  // Never contacts the server (a call does): throws CommandError(kLocalIo)
  // for an unreadable token or CA file.
  static std::unique_ptr<Connection> Open(const ConnectionOptions& options);

  sltune::v1::Tuner::Stub& stub() { return *stub_; }
  const std::string& address() const { return address_; }
  // A context for one call, with the token attached and a deadline
  // (timeout_s <= 0: none, for long calls and streams).
  std::unique_ptr<grpc::ClientContext> NewContext(double timeout_s) const;
  // Throws CommandError (ExitCodeForStatus) unless `status` is OK; `what`
  // says which call ("GetSession s-...").
  void Check(const grpc::Status& status, const std::string& what) const;
  // True when GetVersion answers within timeout_s.
  bool Ping(double timeout_s);

 private:
  Connection() = default;
  std::string address_;
  std::string token_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<sltune::v1::Tuner::Stub> stub_;
};

// Default deadline of unary calls that return at once (seconds).
inline constexpr double kUnaryTimeoutS = 30.0;

}  // namespace sltune::client
