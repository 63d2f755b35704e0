// Issue 15, section 1: a client names a scene file or a replay folder only by
// an absolute path inside the daemon's scene_dirs; nothing else is opened, and
// a refusal says the same whether the path exists or not.
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "rig_access.h"
#include "small_sessions.h"
#include "tuner_service_test_util.h"
#include "sltune/server/session_manager.h"

namespace sltune::server {
namespace rig_access_test {

namespace fs = std::filesystem;

class RigAccessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    allowed_ = root_ / "scenes";
    outside_ = root_ / "private";
    fs::create_directories(allowed_);
    fs::create_directories(outside_);
    std::ofstream(allowed_ / "board.json") << test_sessions::QuarterBoardScene().dump();
    std::ofstream(outside_ / "secret.json") << "TOP-SECRET-CONTENT";
    fs::create_directories(allowed_ / "replay");
  }
  core::Status Check(const std::string& spec, std::vector<std::string> configured = {}) const {
    return CheckRigSpecAllowed(spec, configured, {allowed_});
  }

  testing::TempDir dir_;
  const fs::path root_ = dir_.path();
  fs::path allowed_, outside_;
};

TEST_F(RigAccessTest, PresetsDevicesAndConfiguredSpecsPass) {
  EXPECT_TRUE(Check("sim:board").ok());
  EXPECT_TRUE(Check("sim:objects_real").ok());
  EXPECT_TRUE(Check("v4l2:/dev/null").ok()) << "a character device (the factory then finds it is no camera)";
  EXPECT_TRUE(Check("v4l2:0").ok()) << "an index names no path";
  EXPECT_TRUE(Check("remote:127.0.0.1:7000").ok());
  EXPECT_TRUE(Check("sim:" + (outside_ / "secret.json").string(), {"sim:" + (outside_ / "secret.json").string()}).ok())
      << "the administrator's own rig list";
}

// remote:...?token_file=PATH&ca=PATH would have the daemon read a file the
// client names (the helper's review of issue 15): only a configured spec may.
TEST_F(RigAccessTest, RemoteSpecsNameFilesOnlyWhenConfigured) {
  const std::string secret = (outside_ / "secret.json").string();
  for (const std::string& spec : {"remote:10.0.0.2:7000?token_file=" + secret,
                                  "remote:10.0.0.2:7000?capture_timeout=3&ca=" + secret,
                                  std::string("remote:10.0.0.2:7000?token_file")}) {
    const core::Status status = Check(spec);
    ASSERT_FALSE(status.ok()) << spec;
    EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find("names a file on the daemon host, which only a configured rig may"),
              std::string::npos)
        << status.message();
    EXPECT_TRUE(Check(spec, {spec}).ok()) << "the administrator's own rig list";
  }
  EXPECT_TRUE(Check("remote:10.0.0.2:7000?capture_timeout=3&server_name=pi").ok());
}

TEST_F(RigAccessTest, FilesInsideTheSceneDirsPass) {
  EXPECT_TRUE(Check("sim:" + (allowed_ / "board.json").string()).ok());
  EXPECT_TRUE(Check("replay:" + (allowed_ / "replay").string()).ok());
  // Wrong kinds inside: said plainly (the folder is the daemon's to show).
  EXPECT_NE(Check("sim:" + (allowed_ / "replay").string()).message().find("no such scene file"), std::string::npos);
  EXPECT_NE(Check("replay:" + (allowed_ / "board.json").string()).message().find("no such replay folder"),
            std::string::npos);
}

TEST_F(RigAccessTest, EverythingElseIsRefusedAlikeAndNothingIsOpened) {
  ASSERT_EQ(::mkfifo((allowed_ / "fifo.json").c_str(), 0600), 0);
  fs::create_symlink(outside_ / "secret.json", allowed_ / "link.json");
  const std::vector<std::string> refused = {
      "sim:" + (outside_ / "secret.json").string(),                  // exists, outside
      "sim:" + (outside_ / "missing.json").string(),                 // does not exist, outside
      "sim:" + (allowed_ / ".." / "private" / "secret.json").string(),  // .. escape
      "sim:" + (allowed_ / "link.json").string(),                    // symlink escape
      "sim:relative/board.json",                                     // relative: the daemon's cwd
      "sim:/etc/shadow",
      "sim:/dev/zero",
      "sim:/proc/self/environ",
      "replay:" + outside_.string(),
      "replay:/nonexistent",
  };
  std::string first_refusal;
  for (const std::string& spec : refused) {
    const core::Status status = Check(spec);
    ASSERT_FALSE(status.ok()) << spec;
    EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find("only by an absolute path inside one of its scene_dirs"), std::string::npos)
        << status.message();
    EXPECT_EQ(status.message().find("TOP-SECRET"), std::string::npos);
    EXPECT_EQ(status.message().find(allowed_.string() + "\""), std::string::npos) << "shows a scene dir";
  }
  // v4l2: a path that is no character device, existing or not, is refused alike.
  const std::string v4l2_refusal = "is a character device such as /dev/video0";
  EXPECT_NE(Check("v4l2:" + (allowed_ / "fifo.json").string()).message().find(v4l2_refusal), std::string::npos);
  EXPECT_NE(Check("v4l2:" + (outside_ / "secret.json").string() + "?width=640").message().find(v4l2_refusal),
            std::string::npos);
  EXPECT_NE(Check("v4l2:/dev/no-such-video").message().find(v4l2_refusal), std::string::npos);
  // The FIFO inside is refused without being opened (opening one blocks).
  const auto start = std::chrono::steady_clock::now();
  EXPECT_NE(Check("sim:" + (allowed_ / "fifo.json").string()).message().find("no such scene file"), std::string::npos);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  // No scene dirs at all: every path is refused.
  EXPECT_FALSE(CheckRigSpecAllowed("sim:" + (allowed_ / "board.json").string(), {}, {}).ok());
  // A long spec is echoed by a prefix.
  EXPECT_LT(Check("sim:/" + std::string(100000, 'a')).message().size(), 600u);
}

// Through the engine: GetRig and Create refuse before any file is read.
TEST_F(RigAccessTest, TheManagerAppliesTheRule) {
  DaemonOptions options;
  options.state_dir = root_ / "state";
  options.scene_dirs = {allowed_};
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  EXPECT_TRUE((*manager)->GetRig("sim:" + (allowed_ / "board.json").string()).ok());
  const auto refused = (*manager)->GetRig("sim:" + (outside_ / "secret.json").string());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message().find("TOP-SECRET"), std::string::npos);
  v1::CreateSessionRequest request;
  request.set_rig("sim:" + (outside_ / "secret.json").string());
  const auto created = (*manager)->Create(request);
  ASSERT_FALSE(created.ok());
  EXPECT_EQ(created.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(created.status().message().find("scene_dirs"), std::string::npos) << created.status().message();
  (*manager)->Shutdown();
}

}  // namespace rig_access_test
}  // namespace sltune::server
