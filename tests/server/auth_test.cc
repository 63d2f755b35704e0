// Access control: the token file, the bearer check, a TLS + token TCP
// listener (UNAUTHENTICATED without the right token, on every kind of call),
// and the unix socket's mode 0660 and its no-token rule.
#include "auth.h"

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstring>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr const char* kToken = "s3cret-Token_0123456789abcdef";

TEST(TokenFile, TrimsWhitespaceAndKeepsTheTokenOutOfMessages) {
  testing::TempDir dir;
  const auto path = dir.path() / "token";
  testing::WriteText(path, std::string("  ") + kToken + "\n\n", 0600);
  auto token = ReadTokenFile(path);
  ASSERT_TRUE(token.ok()) << token.status().ToString();
  EXPECT_EQ(token->value, kToken);
  EXPECT_EQ(token->warning, "");

  testing::WriteText(path, "short\n", 0600);
  auto too_short = ReadTokenFile(path);
  ASSERT_FALSE(too_short.ok());
  EXPECT_EQ(too_short.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_THAT(too_short.status().message(), HasSubstr(path.string()));
  EXPECT_THAT(too_short.status().message(), HasSubstr("at least 16 characters"));
  EXPECT_THAT(too_short.status().message(), Not(HasSubstr("short")));

  testing::WriteText(path, "0123456789 abcdefghij", 0600);
  auto spaced = ReadTokenFile(path);
  ASSERT_FALSE(spaced.ok());
  EXPECT_THAT(spaced.status().message(), HasSubstr("printable ASCII without spaces"));
  EXPECT_THAT(spaced.status().message(), Not(HasSubstr("0123456789")));
}

TEST(TokenFile, WarnsWhenOthersCanReadItAndNamesAMissingFile) {
  testing::TempDir dir;
  const auto path = dir.path() / "token";
  testing::WriteText(path, kToken, 0644);
  auto token = ReadTokenFile(path);
  ASSERT_TRUE(token.ok());
  EXPECT_THAT(token->warning, HasSubstr("mode 644"));
  EXPECT_THAT(token->warning, HasSubstr("chmod 600"));

  auto missing = ReadTokenFile(dir.path() / "absent");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), core::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("absent"));
}

TEST(BearerToken, OnlyTheExactHeaderMatches) {
  EXPECT_TRUE(BearerTokenMatches(std::string("Bearer ") + kToken, kToken));
  EXPECT_FALSE(BearerTokenMatches(kToken, kToken));
  EXPECT_FALSE(BearerTokenMatches(std::string("bearer ") + kToken, kToken));
  EXPECT_FALSE(BearerTokenMatches(std::string("Bearer  ") + kToken, kToken));
  EXPECT_FALSE(BearerTokenMatches(std::string("Bearer ") + kToken + "x", kToken));
  EXPECT_FALSE(BearerTokenMatches(std::string("Bearer ") + std::string(kToken).substr(1), kToken));
  std::string flipped = std::string("Bearer ") + kToken;
  flipped.back() ^= 1;
  EXPECT_FALSE(BearerTokenMatches(flipped, kToken));
  EXPECT_FALSE(BearerTokenMatches("", kToken));
}

// A server with a unix socket and a TLS + token TCP listener on 127.0.0.1:0.
class SecuredServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!testing::HaveOpenssl()) {
      GTEST_SKIP() << "the openssl CLI is missing (apt-get install openssl); needed to make a test certificate";
    }
    ASSERT_TRUE(testing::MakeSelfSignedCert(dir_.path())) << "openssl req failed";
    options_.unix_socket = (dir_.path() / "sltuned.sock").string();
    options_.tcp_address = "127.0.0.1:0";
    options_.tls_cert_file = (dir_.path() / "cert.pem").string();
    options_.tls_key_file = (dir_.path() / "key.pem").string();
    options_.bearer_token = kToken;
    auto server = TunerServer::Start(manager_, options_);
    ASSERT_TRUE(server.ok()) << server.status().ToString();
    server_ = std::move(*server);
    ASSERT_GT(server_->tcp_port(), 0);
  }

  std::shared_ptr<grpc::Channel> TlsChannel() {
    grpc::SslCredentialsOptions tls;
    tls.pem_root_certs = testing::ReadText(dir_.path() / "cert.pem");
    grpc::ChannelArguments arguments;
    arguments.SetSslTargetNameOverride("localhost");
    return grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(server_->tcp_port()),
                                     grpc::SslCredentials(tls), arguments);
  }

  std::shared_ptr<grpc::Channel> UnixChannel() {
    return grpc::CreateChannel("unix:" + options_.unix_socket, grpc::InsecureChannelCredentials());
  }

  static grpc::Status CallGetVersion(const std::shared_ptr<grpc::Channel>& channel, const std::string& authorization) {
    auto stub = v1::Tuner::NewStub(channel);
    grpc::ClientContext context;
    if (!authorization.empty()) context.AddMetadata("authorization", authorization);
    v1::VersionInfo version;
    return stub->GetVersion(&context, v1::GetVersionRequest(), &version);
  }

  testing::TempDir dir_;
  testing::FakeSessionManager manager_;
  ServerOptions options_;
  std::unique_ptr<TunerServer> server_;
};

TEST_F(SecuredServerTest, TcpCallsWithoutTheRightTokenAreUnauthenticated) {
  auto channel = TlsChannel();
  const grpc::Status none = CallGetVersion(channel, "");
  EXPECT_EQ(none.error_code(), grpc::StatusCode::UNAUTHENTICATED) << none.error_message();
  EXPECT_THAT(none.error_message(), HasSubstr("authorization"));

  const grpc::Status wrong = CallGetVersion(channel, "Bearer not-the-token-0123456789");
  EXPECT_EQ(wrong.error_code(), grpc::StatusCode::UNAUTHENTICATED) << wrong.error_message();
  const grpc::Status no_scheme = CallGetVersion(channel, kToken);
  EXPECT_EQ(no_scheme.error_code(), grpc::StatusCode::UNAUTHENTICATED) << no_scheme.error_message();

  const grpc::Status right = CallGetVersion(channel, std::string("Bearer ") + kToken);
  EXPECT_TRUE(right.ok()) << right.error_code() << " " << right.error_message();
}

TEST_F(SecuredServerTest, TheTokenGuardsStreamsHealthAndReflectionToo) {
  auto channel = TlsChannel();
  auto stub = v1::Tuner::NewStub(channel);
  {
    grpc::ClientContext context;
    v1::WatchSessionRequest request;
    request.set_session_id("s-fake-1");
    auto reader = stub->WatchSession(&context, request);
    v1::SessionEvent event;
    EXPECT_FALSE(reader->Read(&event));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  EXPECT_EQ(testing::HealthStatus(channel, ""), -1);  // refused before the health service
  EXPECT_TRUE(testing::ReflectionServices(channel).empty());
  EXPECT_EQ(manager_.Calls(), 0);  // nothing reached the service

  // With per-call credentials (what a client using AccessTokenCredentials sends).
  grpc::ClientContext context;
  context.set_credentials(grpc::AccessTokenCredentials(kToken));
  v1::VersionInfo version;
  const grpc::Status status = stub->GetVersion(&context, v1::GetVersionRequest(), &version);
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(version.api(), "sltune.v1");
}

TEST_F(SecuredServerTest, UnixSocketIsMode0660AndNeedsNoToken) {
  struct stat info {};
  ASSERT_EQ(::stat(options_.unix_socket.c_str(), &info), 0);
  EXPECT_TRUE(S_ISSOCK(info.st_mode));
  EXPECT_EQ(info.st_mode & 07777, 0660u) << std::oct << (info.st_mode & 07777);

  const grpc::Status status = CallGetVersion(UnixChannel(), "");
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(server_->addresses().front(), "unix:" + options_.unix_socket);
  EXPECT_EQ(server_->addresses().back(), "127.0.0.1:" + std::to_string(server_->tcp_port()));
}

TEST_F(SecuredServerTest, PlaintextClientsCannotTalkToTheTlsPort) {
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->tcp_port()),
                                     grpc::InsecureChannelCredentials());
  auto stub = v1::Tuner::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  context.AddMetadata("authorization", std::string("Bearer ") + kToken);
  v1::VersionInfo version;
  EXPECT_FALSE(stub->GetVersion(&context, v1::GetVersionRequest(), &version).ok());
}

TEST(ServerStart, TcpNeedsTlsFilesThatMatchAndAToken) {
  if (!testing::HaveOpenssl()) GTEST_SKIP() << "the openssl CLI is missing";
  testing::TempDir dir;
  ASSERT_TRUE(testing::MakeSelfSignedCert(dir.path()));
  ASSERT_TRUE(testing::MakeSelfSignedCert(dir.path(), "other-"));
  testing::FakeSessionManager manager;
  ServerOptions options;
  options.tcp_address = "127.0.0.1:0";
  options.bearer_token = kToken;

  auto no_tls = TunerServer::Start(manager, options);
  ASSERT_FALSE(no_tls.ok());
  EXPECT_THAT(no_tls.status().message(), HasSubstr("TLS"));

  options.tls_cert_file = (dir.path() / "cert.pem").string();
  options.tls_key_file = (dir.path() / "other-key.pem").string();
  auto mismatch = TunerServer::Start(manager, options);
  ASSERT_FALSE(mismatch.ok());
  EXPECT_THAT(mismatch.status().message(), HasSubstr("does not match the certificate"));

  options.tls_key_file = (dir.path() / "missing.pem").string();
  auto missing = TunerServer::Start(manager, options);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.status().message(), HasSubstr("missing.pem"));

  options.tls_key_file = (dir.path() / "key.pem").string();
  options.bearer_token = "";
  auto no_token = TunerServer::Start(manager, options);
  ASSERT_FALSE(no_token.ok());
  EXPECT_THAT(no_token.status().message(), HasSubstr("token"));
}

TEST(ServerStart, SocketPathThatIsInUseOrNotASocketIsRefusedAndAStaleOneReplaced) {
  testing::TempDir dir;
  testing::FakeSessionManager manager;
  ServerOptions options;
  options.unix_socket = (dir.path() / "run" / "sltuned.sock").string();  // "run" is created

  auto first = TunerServer::Start(manager, options);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  struct stat directory {};
  ASSERT_EQ(::stat((dir.path() / "run").c_str(), &directory), 0);
  EXPECT_EQ(directory.st_mode & 0777, 0750u);

  auto second = TunerServer::Start(manager, options);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_THAT(second.status().message(), HasSubstr("another server"));
  first->reset();

  // A socket nobody listens on (a daemon killed with -9 leaves one).
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strncpy(address.sun_path, options.unix_socket.c_str(), sizeof(address.sun_path) - 1);
  ::unlink(options.unix_socket.c_str());
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
  ::close(fd);
  auto after_crash = TunerServer::Start(manager, options);
  ASSERT_TRUE(after_crash.ok()) << after_crash.status().ToString();
  after_crash->reset();

  const std::string regular = (dir.path() / "notes.txt").string();
  testing::WriteText(regular, "keep me");
  options.unix_socket = regular;
  auto not_socket = TunerServer::Start(manager, options);
  ASSERT_FALSE(not_socket.ok());
  EXPECT_THAT(not_socket.status().message(), HasSubstr("is not a socket"));
  EXPECT_EQ(testing::ReadText(regular), "keep me");
}

}  // namespace
}  // namespace sltune::server
