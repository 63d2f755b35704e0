// Issue 15, section 3: a failing disk is never silent. A checkpoint that
// cannot be written is a warning event and a Session field at once; three in
// a row pause the session; a final result that cannot be written fails it;
// CreateSession on a full disk answers RESOURCE_EXHAUSTED and leaves nothing.
#include <sys/mount.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "small_sessions.h"
#include "tuner_service_test_util.h"
#include "sltune/server/session_manager.h"

namespace sltune::server {
namespace failing_disk_test {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using test_sessions::WaitForSession;

class FailingDiskTest : public ::testing::Test {
 protected:
  // Before dir_ removes the folder.
  void TearDown() override {
    if (mounted_) ::umount(root_.c_str());
  }

  DaemonOptions Options() const {
    DaemonOptions options;
    options.state_dir = root_ / "state";
    options.scene_dirs = test_sessions::TestSceneDirs();
    options.max_checkpoint_failures = 3;
    return options;
  }
  v1::CreateSessionRequest Request(int iterations, int checkpoint_interval) const {
    v1::CreateSessionRequest request;
    request.set_rig(test_sessions::SmallBoardSpec());
    *request.mutable_spec() = test_sessions::TinyManagerSpec(iterations);
    request.set_checkpoint_interval(checkpoint_interval);
    return request;
  }
  // The session's checkpoints/ made unwritable: a regular file takes its place
  // (chmod would not stop root). Undone by Repair.
  void Break(const std::string& id) {
    const fs::path dir = root_ / "state" / "sessions" / id / "checkpoints";
    fs::rename(dir, fs::path(dir.string() + ".saved"));
    std::ofstream(dir) << "not a folder";
  }
  void Repair(const std::string& id) {
    const fs::path dir = root_ / "state" / "sessions" / id / "checkpoints";
    fs::remove(dir);
    fs::rename(fs::path(dir.string() + ".saved"), dir);
  }

  testing::TempDir dir_;
  const fs::path root_ = dir_.path();
  bool mounted_ = false;
};

TEST_F(FailingDiskTest, FailedCheckpointsWarnThenPauseTheSessionAndResumeRecovers) {
  auto manager = SessionManager::Open(Options());
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  auto created = (*manager)->Create(Request(100000, 2));
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  Break(id);
  ASSERT_TRUE((*manager)->Start(id).ok());
  const v1::Session paused =
      WaitForSession(**manager, id, [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_PAUSED; }, "PAUSED");
  EXPECT_EQ(paused.checkpoint_failures(), 3);
  EXPECT_NE(paused.state_reason().find("3 checkpoints in a row could not be written to sessions/" + id + "/checkpoints"),
            std::string::npos)
      << paused.state_reason();
  EXPECT_NE(paused.warning().find("checkpoint at iteration"), std::string::npos) << paused.warning();
  EXPECT_NE(paused.warning().find("errno 20"), std::string::npos) << "ENOTDIR: " << paused.warning();
  EXPECT_EQ(paused.warning().find(root_.string()), std::string::npos) << "no daemon path: " << paused.warning();
  EXPECT_GT(paused.state_dir_free_bytes(), 0);
  const int iteration_at_pause = paused.iteration();
  std::this_thread::sleep_for(300ms);
  EXPECT_LE((*manager)->Get(id)->iteration(), iteration_at_pause + 1) << "a paused session spends no rig time";

  Repair(id);
  ASSERT_TRUE((*manager)->Resume(id).ok());
  const v1::Session recovered = WaitForSession(
      **manager, id, [&](const v1::Session& s) { return s.checkpoint_failures() == 0 && s.last_checkpoint_iteration() > 0; },
      "a good checkpoint");
  EXPECT_EQ(recovered.state(), v1::SESSION_STATE_RUNNING);
  ASSERT_TRUE((*manager)->Stop(id).ok());
  (*manager)->Shutdown();
}

TEST_F(FailingDiskTest, AFinalResultThatCannotBeWrittenFailsTheSession) {
  DaemonOptions options = Options();
  options.max_checkpoint_failures = 1000;
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  auto created = (*manager)->Create(Request(6, 1000));  // no checkpoint but the final one
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  Break(id);
  ASSERT_TRUE((*manager)->Start(id).ok());
  const v1::Session ended = WaitForSession(
      **manager, id,
      [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FAILED || s.state() == v1::SESSION_STATE_FINISHED; },
      "the end");
  EXPECT_EQ(ended.state(), v1::SESSION_STATE_FAILED) << "FINISHED with nothing on disk";
  EXPECT_NE(ended.error().find("all iterations done, but its checkpoint at iteration 6 could not be written"),
            std::string::npos)
      << ended.error() << " / " << ended.state_reason();
  (*manager)->Shutdown();
}

// The client's warning names the file and the cause, never a path of the
// daemon host; the daemon's log has the session folder's path too.
TEST_F(FailingDiskTest, TheWarningNamesTheFileAndOnlyTheLogHasThePath) {
  std::ostringstream log;
  struct LogTo {
    explicit LogTo(std::ostringstream& out) : previous(spdlog::default_logger()) {
      spdlog::set_default_logger(
          std::make_shared<spdlog::logger>("failing-disk-test", std::make_shared<spdlog::sinks::ostream_sink_mt>(out)));
    }
    ~LogTo() { spdlog::set_default_logger(previous); }
    std::shared_ptr<spdlog::logger> previous;
  };
  std::string id;
  v1::Session failed;
  {
    const LogTo capture(log);
    auto manager = SessionManager::Open(Options());
    ASSERT_TRUE(manager.ok()) << manager.status().ToString();
    auto created = (*manager)->Create(Request(100000, 2));
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    id = created->id();
    Break(id);
    ASSERT_TRUE((*manager)->Start(id).ok());
    failed = WaitForSession(**manager, id, [](const v1::Session& s) { return s.checkpoint_failures() >= 1; },
                            "a failed checkpoint");
    (*manager)->Shutdown();  // nothing logs after this
  }
  EXPECT_NE(failed.warning().find("cannot create checkpoint file c-"), std::string::npos) << failed.warning();
  EXPECT_NE(failed.warning().find(".ckpt.tmp: Not a directory (errno 20)"), std::string::npos) << failed.warning();
  EXPECT_EQ(failed.warning().find(root_.string()), std::string::npos) << "a daemon path: " << failed.warning();
  const std::string logged = log.str();
  EXPECT_NE(logged.find("cannot create checkpoint file c-"), std::string::npos) << logged;
  EXPECT_NE(logged.find((root_ / "state" / "sessions" / id).string()), std::string::npos)
      << "the log does not say where: " << logged;
}

// A real full file system: a small tmpfs, where root can mount one.
TEST_F(FailingDiskTest, AFullDiskRefusesCheckpointsBeforeWritingAndCreateCleansUp) {
  if (::geteuid() != 0 || ::mount("tmpfs", root_.c_str(), "tmpfs", 0, "size=1536k") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)";
  mounted_ = true;
  auto manager = SessionManager::Open(Options());
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  // A checkpoint of this session is ~2 MB: more than the disk holds.
  auto created = (*manager)->Create(Request(100000, 2));
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  ASSERT_TRUE((*manager)->Start(id).ok());
  const v1::Session paused =
      WaitForSession(**manager, id, [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_PAUSED; }, "PAUSED");
  EXPECT_NE(paused.warning().find("the disk is full"), std::string::npos) << paused.warning();
  EXPECT_NE(paused.state_reason().find("the disk is full"), std::string::npos) << paused.state_reason();
  EXPECT_TRUE(fs::is_empty(root_ / "state" / "sessions" / id / "checkpoints")) << "nothing half-written";
  ASSERT_TRUE((*manager)->Stop(id).ok());
  WaitForSession(**manager, id, [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_STOPPED; }, "STOPPED");

  // Fill the rest; CreateSession then fails loudly and leaves no folder behind.
  {
    std::ofstream filler(root_ / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    for (int i = 0; i < 1024 && filler; ++i) filler.write(block.data(), block.size());
  }
  const auto before = std::distance(fs::directory_iterator(root_ / "state" / "sessions"), fs::directory_iterator());
  auto refused = (*manager)->Create(Request(10, 5));
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), core::StatusCode::kResourceExhausted) << refused.status().ToString();
  EXPECT_EQ(refused.status().message(), "cannot create the session: the state directory's disk is full");
  const auto after = std::distance(fs::directory_iterator(root_ / "state" / "sessions"), fs::directory_iterator());
  EXPECT_EQ(after, before) << "a half-made session folder was left";
  (*manager)->Shutdown();
}

}  // namespace failing_disk_test
}  // namespace sltune::server
