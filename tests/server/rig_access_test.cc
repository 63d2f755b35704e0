// Issue 15, section 1: a client names a scene file or a replay folder only by
// an absolute path inside the daemon's scene_dirs; nothing else is opened, and
// a refusal says the same whether the path exists or not.
#include "rig_access.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "sltune/devices/hw/camera.h"
#include "sltune/server/session_manager.h"
#include "small_sessions.h"
#include "tuner_service_test_util.h"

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
    std::ofstream(allowed_ / "board.json") << sltune::testing::SmallBoardScene().dump();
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

// A word after sim: that is no preset is a misspelt preset: NOT_FOUND (an
// unknown rig), with the closest preset when there is one (issue 33).
TEST_F(RigAccessTest, AMisspeltPresetIsUnknownAndNamesTheClosest) {
  const core::Status bord = Check("sim:bord");
  EXPECT_EQ(bord.code(), core::StatusCode::kNotFound);
  EXPECT_NE(bord.message().find("no such preset (did you mean sim:board?); presets: board, objects"), std::string::npos)
      << bord.message();
  EXPECT_NE(Check("sim:Objects_Real").message().find("did you mean sim:objects_real?"), std::string::npos);
  const core::Status far = Check("sim:xyzzy");
  EXPECT_EQ(far.code(), core::StatusCode::kNotFound);
  EXPECT_EQ(far.message().find("did you mean"), std::string::npos) << far.message();
  // A path (a '/' or a '.') stays a file the daemon may not open.
  EXPECT_EQ(Check("sim:bord.json").code(), core::StatusCode::kInvalidArgument);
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

// Issue 27, item 9: remote:unix:PATH had the daemon dial any unix socket a
// client named (the answer tells a gRPC server apart): only a configured spec may.
TEST_F(RigAccessTest, RemoteUnixSocketsOnlyWhenConfigured) {
  for (const std::string& spec :
       {std::string("remote:unix:/run/sltune/other.sock"),
        std::string("remote:unix:///run/x.sock?capture_timeout=3"),
        std::string("remote:UNIX:/run/x.sock"), std::string("remote:unix-abstract:grpc:1")}) {
    const core::Status status = Check(spec);
    ASSERT_FALSE(status.ok()) << spec;
    EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find(
                  "a unix socket is on the daemon host, which only a configured rig may name"),
              std::string::npos)
        << status.message();
    EXPECT_TRUE(Check(spec, {spec}).ok()) << "the administrator's own rig list";
  }
  EXPECT_TRUE(Check("remote:unixhost:7000").ok()) << "a host named unix...";
}

// Issue 27, item 5: replay:FOLDER?columns=128 was refused as if the options
// were part of the folder. The rule reads the folder as the factory does.
TEST_F(RigAccessTest, ReplayOptionsAreNotPartOfTheFolder) {
  const std::string folder = (allowed_ / "replay").string();
  EXPECT_TRUE(Check("replay:" + folder + "?columns=128").ok())
      << Check("replay:" + folder + "?columns=128").ToString();
  EXPECT_TRUE(Check("replay:" + folder + "?columns=128&bits=12&loop=1").ok());
  // Options change nothing about where the folder is.
  const core::Status outside = Check("replay:" + outside_.string() + "?columns=128");
  EXPECT_NE(outside.message().find("only by an absolute path inside one of its scene_dirs"),
            std::string::npos)
      << outside.message();
  EXPECT_NE(Check("replay:" + (allowed_ / "board.json").string() + "?loop=1")
                .message()
                .find("no such replay folder"),
            std::string::npos);
  // Bad options are the parser's refusal, before any file is touched.
  const core::Status bad = Check("replay:" + folder + "?display=:0");
  EXPECT_EQ(bad.code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("field 'display': unknown for replay rigs"), std::string::npos)
      << bad.message();
}

// The same through the engine: the options take effect (a 4 x 2 PNG folder).
TEST_F(RigAccessTest, GetRigOpensAReplayFolderWithOptions) {
  static const char kPng[] =
      "\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x04\x00\x00\x00"
      "\x02\x08"
      "\x00\x00\x00\x00\x5a\xc3\x22\xbf\x00\x00\x00\x0e\x49\x44\x41\x54\x78\x9c\x63\x30\x02\x02\x06"
      "\x10\x01"
      "\x00\x07\xda\x01\x91\x6c\x5b\xc5\xfb\x00\x00\x00\x00\x49\x45\x4e\x44\xae\x42\x60\x82";
  std::ofstream(allowed_ / "replay" / "frame_000.png", std::ios::binary)
      .write(kPng, sizeof kPng - 1);
  DaemonOptions options;
  options.state_dir = root_ / "state";
  options.scene_dirs = {allowed_};
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  const auto rig =
      (*manager)->GetRig("replay:" + (allowed_ / "replay").string() + "?columns=128&rows=64");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_EQ(rig->projector_columns(), 128);
  EXPECT_EQ(rig->projector_rows(), 64);
  EXPECT_EQ(rig->camera_width(), 4);
  (*manager)->Shutdown();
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
  // v4l2: a path that is no character device, existing or not, is refused alike,
  // NOT_FOUND, and as v4l2:N is when there is no such camera (one message).
  const std::string v4l2_refusal = "is a character device such as /dev/video0";
  const core::Status by_path = Check("v4l2:/dev/no-such-video");
  EXPECT_EQ(by_path.code(), core::StatusCode::kNotFound);
  EXPECT_NE(by_path.message().find("v4l2: no camera at '/dev/no-such-video' (a V4L2 camera is a character device "
                                   "such as /dev/video0; found: "),
            std::string::npos)
      << by_path.message();
  auto by_index = devices::hw::OpenV4l2Camera("987");
  ASSERT_FALSE(by_index.ok());
  EXPECT_EQ(by_index.status().code(), core::StatusCode::kNotFound);
  EXPECT_NE(by_index.status().message().find("v4l2: no camera at '/dev/video987' (a V4L2 camera is a character "
                                             "device such as /dev/video0; found: "),
            std::string::npos)
      << by_index.status().message();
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

// Issue 27, item 2, every file the rule admits: the meshes of a scene a client
// named were opened wherever the scene said; now only inside the scene_dirs.
TEST_F(RigAccessTest, AClientsSceneReadsMeshesOnlyInsideTheSceneDirs) {
  const std::string quad =
      "v -0.5 -0.5 0\nv 0.5 -0.5 0\nv 0.5 0.5 0\nv -0.5 0.5 0\nf 1 2 3\nf 1 3 4\n";
  std::ofstream(allowed_ / "quad.obj") << quad;
  std::ofstream(outside_ / "quad.obj") << quad;
  auto scene_with = [](const std::string& mesh) {
    nlohmann::json scene = sltune::testing::SmallBoardScene();
    scene["objects"].push_back(
        {{"type", "mesh"}, {"path", mesh}, {"center", {0, 0, 0.9}}, {"fit_size", 0.2}});
    return scene.dump();
  };
  std::ofstream(allowed_ / "in.json") << scene_with("quad.obj");
  std::ofstream(allowed_ / "out.json") << scene_with((outside_ / "quad.obj").string());
  DaemonOptions options;
  options.state_dir = root_ / "state";
  options.scene_dirs = {allowed_};
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  v1::CheckRigRequest check;  // opens the rig, which loads its meshes
  check.set_spec("sim:" + (allowed_ / "in.json").string());
  check.set_noise_frames(2);
  check.set_measure_support(false);
  const auto inside = (*manager)->rig_operations().CheckRig(check);
  EXPECT_TRUE(inside.ok()) << inside.status().ToString();
  check.set_spec("sim:" + (allowed_ / "out.json").string());
  const auto outside = (*manager)->rig_operations().CheckRig(check);
  ASSERT_FALSE(outside.ok()) << "loaded a mesh outside the scene_dirs";
  EXPECT_EQ(outside.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(outside.status().message().find("meshes only inside the daemon's scene_dirs"),
            std::string::npos)
      << outside.status().message();
  (*manager)->Shutdown();
}

// Issue 27, item 2: a symlink in a scene dir flipped by rename(2) between a
// good scene and outside files while GetRig names it. Checked, then reopened
// by name, the outside file was loaded in 53 of 3000 calls, and one past the
// 16 MiB cap was read whole. Read through the checked descriptor, never.
TEST_F(RigAccessTest, ASymlinkFlippedDuringGetRigNeverLoadsAnOutsideFile) {
  nlohmann::json scene = sltune::testing::SmallBoardScene();
  std::ofstream(allowed_ / "good.json") << scene.dump();  // 256 columns
  scene["projector"]["columns"] = 334;
  std::ofstream(outside_ / "small.json") << scene.dump();
  scene["projector"]["columns"] = 333;  // and past the cap: only loaded if read whole
  std::ofstream(outside_ / "big.json")
      << scene.dump() << std::string((kMaxSceneFileBytes >> 20) * 3 / 2 << 20, ' ');
  const fs::path race = allowed_ / "race.json", temp = allowed_ / "race.tmp";
  fs::create_symlink(allowed_ / "good.json", race);

  std::atomic<bool> stop{false};
  std::thread flipper([&] {
    const fs::path targets[] = {allowed_ / "good.json", outside_ / "small.json",
                                allowed_ / "good.json", outside_ / "big.json"};
    for (std::size_t i = 0; !stop.load(std::memory_order_relaxed); ++i) {
      if (::symlink(targets[i % 4].c_str(), temp.c_str()) == 0)
        std::rename(temp.c_str(), race.c_str());  // atomic: race.json always exists
    }
  });
  DaemonOptions options;
  options.state_dir = root_ / "state";
  options.scene_dirs = {allowed_};
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  int calls = 0, good = 0, outside_small = 0, outside_big = 0;
  // Bounded in time: as many calls as 3 s allow (each window is a few
  // microseconds, and on a busy machine the two threads seldom run at once).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  for (; calls < 100000 && std::chrono::steady_clock::now() < deadline; ++calls) {
    const auto rig = (*manager)->GetRig("sim:" + race.string());
    if (!rig.ok()) continue;  // refused: the link pointed outside when checked
    good += rig->projector_columns() == 256;
    outside_small += rig->projector_columns() == 334;
    outside_big += rig->projector_columns() == 333;
  }
  stop = true;
  flipper.join();
  (*manager)->Shutdown();
  EXPECT_EQ(outside_small, 0) << "outside loads in " << calls << " calls";
  EXPECT_EQ(outside_big, 0) << "reads past the cap in " << calls << " calls";
  EXPECT_GT(good, 0) << "the good scene loads through the link (" << calls << " calls)";
  std::printf("race: %d calls, %d good, %d outside, %d past the cap\n", calls, good, outside_small,
              outside_big);
}

}  // namespace rig_access_test
}  // namespace sltune::server
