#include "sltune/client/connection.h"

#include <cstdlib>
#include <filesystem>
#include <vector>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"

namespace sltune::client {
namespace {

std::string Trimmed(const std::string& text) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return "";
  const auto last = text.find_last_not_of(" \t\r\n");
  return text.substr(first, last - first + 1);
}

}  // namespace

std::string DefaultSocketAddress() {
  // The daemon's own order (server/src/config.h): systemd's RuntimeDirectory=,
  // the user's runtime dir, the system service's socket. The first socket that
  // exists wins, so a user's CLI also finds a system daemon.
  std::vector<std::string> candidates;
  if (const char* runtime = std::getenv("RUNTIME_DIRECTORY"); runtime && *runtime)
    candidates.push_back(std::string(runtime) + "/sltuned.sock");
  if (const char* xdg = std::getenv("XDG_RUNTIME_DIR"); xdg && *xdg)
    candidates.push_back(std::string(xdg) + "/sltune/sltuned.sock");
  candidates.push_back("/run/sltune/sltuned.sock");
  for (const std::string& path : candidates) {
    std::error_code error;
    if (std::filesystem::is_socket(path, error)) return "unix:" + path;
  }
  return "unix:" + candidates.front();
}

std::string ResolveServerAddress(const std::string& flag) {
  // A bare path is a Unix socket, as sltuned --listen takes it: gRPC would
  // read "/run/x.sock" as a host name and fail in DNS.
  const auto with_scheme = [](std::string address) {
    if (!address.empty() && (address[0] == '/' || address.rfind("./", 0) == 0 || address.rfind("../", 0) == 0))
      return "unix:" + address;
    return address;
  };
  if (!flag.empty()) return with_scheme(flag);
  const char* env = std::getenv("SLTUNE_SERVER");
  if (env && *env) return with_scheme(env);
  return DefaultSocketAddress();
}

bool IsUnixAddress(const std::string& address) { return address.rfind("unix:", 0) == 0; }

std::unique_ptr<Connection> Connection::Open(const ConnectionOptions& options) {
  std::unique_ptr<Connection> connection(new Connection());
  connection->address_ = options.server;
  std::string token_file = options.token_file;
  if (token_file.empty()) {
    const char* env = std::getenv("SLTUNE_TOKEN_FILE");
    if (env) token_file = env;
  }
  if (!token_file.empty()) connection->token_ = Trimmed(ReadFile(token_file));

  std::shared_ptr<grpc::ChannelCredentials> credentials;
  grpc::ChannelArguments arguments;
  if (IsUnixAddress(options.server)) {
    // The socket's file mode is the access control; nothing travels off the host.
    credentials = grpc::InsecureChannelCredentials();
  } else {
    grpc::SslCredentialsOptions tls;
    if (!options.tls_ca.empty()) tls.pem_root_certs = ReadFile(options.tls_ca);
    credentials = grpc::SslCredentials(tls);
    if (!options.tls_server_name.empty()) arguments.SetSslTargetNameOverride(options.tls_server_name);
  }
  // Large pattern sets, maps and uploaded frames exceed gRPC's 4 MB default.
  arguments.SetMaxReceiveMessageSize(256 << 20);
  arguments.SetMaxSendMessageSize(256 << 20);
  connection->channel_ = grpc::CreateCustomChannel(options.server, credentials, arguments);
  connection->stub_ = sltune::v1::Tuner::NewStub(connection->channel_);
  return connection;
}

std::unique_ptr<grpc::ClientContext> Connection::NewContext(double timeout_s) const {
  auto context = std::make_unique<grpc::ClientContext>();
  if (timeout_s > 0)
    context->set_deadline(std::chrono::system_clock::now() +
                          std::chrono::microseconds(static_cast<long long>(timeout_s * 1e6)));
  if (!token_.empty()) context->AddMetadata("authorization", "Bearer " + token_);
  return context;
}

void Connection::Check(const grpc::Status& status, const std::string& what) const {
  if (status.ok()) return;
  std::string message = what + ": " + StatusCodeName(status.error_code());
  if (!status.error_message().empty()) message += ": " + status.error_message();
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE)
    message += " (is sltuned running at " + address_ + "? see --server)";
  if (status.error_code() == grpc::StatusCode::UNAUTHENTICATED)
    message += " (give the daemon's bearer token with --token-file)";
  throw CommandError(ExitCodeForStatus(status.error_code()), message);
}

bool Connection::Ping(double timeout_s) {
  auto context = NewContext(timeout_s);
  context->set_wait_for_ready(false);
  sltune::v1::VersionInfo info;
  return stub_->GetVersion(context.get(), {}, &info).ok();
}

}  // namespace sltune::client
