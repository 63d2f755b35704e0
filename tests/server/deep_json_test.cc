// JSON nested 10^5 and 10^6 levels deep at every reader of the daemon
// (issue 27): its config, a session's files in the state directory, and a
// scene file a client names by GetRig. Each is refused (or, for a session's
// status, set aside with a warning), with a bounded message, and nothing
// recurses over the levels.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "config.h"
#include "state_store.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;

std::string Levels(std::size_t levels) {
  return std::string(levels, '[') + std::string(levels, ']');
}

const std::size_t kDepths[] = {100000, 1000000};

TEST(DeepJson, DaemonConfigIsRefusedNamingTheFile) {
  ConfigEnvironment env;
  env.home = "/home/ada";
  for (const std::size_t levels : kDepths) {
    for (const std::string& text : {Levels(levels), R"({"rigs": )" + Levels(levels) + "}"}) {
      auto config = ApplyConfigJson(text, "/etc/sltune/sltuned.json", DefaultConfig(env));
      ASSERT_FALSE(config.ok());
      EXPECT_THAT(config.status().message(),
                  HasSubstr("/etc/sltune/sltuned.json: not valid JSON at line 1"));
      EXPECT_THAT(config.status().message(), HasSubstr("nested deeper than 64 levels"));
    }
  }
}

TEST(DeepJson, SessionFilesAreRefusedOrSetAside) {
  testing::TempDir root;
  const auto dir = root.path() / "s-deep";
  std::filesystem::create_directories(dir / "checkpoints");
  const std::string meta = R"({"format": "sltune-session", "id": "s-deep", "rig": "sim:board", )"
                           R"("checkpoint_interval": 5, "spec": )";
  for (const std::size_t levels : kDepths) {
    for (const std::string& session_json : {Levels(levels), meta + Levels(levels) + "}"}) {
      testing::WriteText(dir / "session.json", session_json);
      SessionStore::Loaded loaded;
      auto store = SessionStore::Open(dir, &loaded);
      ASSERT_FALSE(store.ok());
      EXPECT_THAT(store.status().message(), HasSubstr("nested deeper than 64 levels"));
      EXPECT_LT(store.status().message().size(), 400u);
    }
    // A good session.json with a deep status.json and progress line: set aside, as a torn file is.
    testing::WriteText(dir / "session.json", meta + "{}}");
    testing::WriteText(dir / "status.json", "{\"id\": " + Levels(levels) + "}");
    testing::WriteText(dir / "progress.jsonl", Levels(levels) + "\n");
    SessionStore::Loaded loaded;
    auto store = SessionStore::Open(dir, &loaded);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    EXPECT_FALSE(loaded.status.has_value());
    EXPECT_TRUE(loaded.events.empty());
    EXPECT_FALSE(loaded.warnings.empty());
  }
}

TEST(DeepJson, ASceneFileNamedByGetRigIsRefusedAndTheDaemonLives) {
  testing::TempDir dir;
  const auto scenes = dir.path() / "scenes";
  std::filesystem::create_directories(scenes);
  DaemonOptions options;
  options.state_dir = dir.path() / "state";
  options.scene_dirs = {scenes};
  std::unique_ptr<SessionManager> manager;
  std::unique_ptr<TunerServer> server;
  StartRealDaemon(dir.path(), options, &manager, &server);
  ASSERT_FALSE(::testing::Test::HasFatalFailure());
  auto stub = v1::Tuner::NewStub(
      grpc::CreateChannel(server->addresses().front(), grpc::InsecureChannelCredentials()));
  for (const std::size_t levels : kDepths) {
    for (const std::string& text : {Levels(levels), R"({"camera": )" + Levels(levels) + "}"}) {
      testing::WriteText(scenes / "deep.json", text, 0644);
      v1::GetRigRequest request;
      request.set_spec("sim:" + (scenes / "deep.json").string());
      v1::RigInfo rig;
      const grpc::Status status = Call(*stub, &v1::Tuner::Stub::GetRig, request, &rig);
      EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
      EXPECT_THAT(status.error_message(), HasSubstr("nested deeper than 64 levels"));
      v1::VersionInfo version;
      EXPECT_TRUE(
          Call(*stub, &v1::Tuner::Stub::GetVersion, v1::GetVersionRequest(), &version).ok());
    }
  }
  StopRealDaemon(manager, server);
}

}  // namespace
}  // namespace sltune::server
