// Issue 15, section 3: a failing disk is never silent. A checkpoint that
// cannot be written is a warning event and a Session field at once; three in
// a row pause the session; a final result that cannot be written fails it;
// CreateSession on a full disk answers RESOURCE_EXHAUSTED and leaves nothing.
// Issue 27, items 3 and 9: status.json and progress.jsonl failures count too,
// a pause or an end on a full disk is kept (the session's reserve), results
// never saved are not served, and the free-space margin follows the session.
#include <fcntl.h>
#include <sys/mount.h>
#include <sys/statvfs.h>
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

#include "event_queue.h"
#include "small_sessions.h"
#include "state_store.h"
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

  // A real small file system at root_, where root can mount one.
  bool MountTmpfs(const char* size) {
    if (::geteuid() != 0 || ::mount("tmpfs", root_.c_str(), "tmpfs", 0, size) != 0) return false;
    mounted_ = true;
    return true;
  }
  // Writes root_/filler until the disk refuses a block: 0 bytes free.
  void FillDisk() {
    const int fd = ::open((root_ / "filler").c_str(), O_WRONLY | O_CREAT | O_APPEND, 0600);
    ASSERT_GE(fd, 0);
    const std::string block(4096, 'x');
    while (::write(fd, block.data(), block.size()) > 0) {
    }
    ::close(fd);
    struct statvfs info {};
    ASSERT_EQ(::statvfs(root_.c_str(), &info), 0);
    ASSERT_EQ(info.f_bavail, 0u) << "the disk is not full";
  }
  void FreeDisk() { fs::remove(root_ / "filler"); }
  // A session whose checkpoint is small (a 48 x 36 camera: about 0.2 MB), so
  // that a 2 MiB disk holds several once there is room.
  v1::CreateSessionRequest SmallCheckpointRequest(int iterations, int checkpoint_interval) const {
    v1::CreateSessionRequest request = Request(iterations, checkpoint_interval);
    request.set_rig(TinyBoardSpec());
    return request;
  }
  static std::string TinyBoardSpec() {
    static const test_sessions::SmallBoardFile file{
        sltune::testing::TempRoot() / ("sltune-tiny-board-" + std::to_string(::getpid()) + ".json")};
    static const std::string spec = [] {
      nlohmann::json scene = sltune::testing::SmallBoardScene();
      scene["camera"]["width"] = 48;
      scene["camera"]["height"] = 36;
      scene["camera"]["fx"] = 45;
      scene["camera"]["fy"] = 45;
      return sltune::testing::WriteSceneFile(file.path, scene);
    }();
    return spec;
  }
  nlohmann::json StatusOnDisk(const std::string& id) const {
    std::ifstream in(root_ / "state" / "sessions" / id / "status.json");
    std::stringstream text;
    text << in.rdbuf();
    return nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  }

  testing::TempDir dir_;
  const fs::path root_ = dir_.path();
  bool mounted_ = false;
};

bool Ended(const v1::Session& s) {
  return s.state() == v1::SESSION_STATE_FINISHED || s.state() == v1::SESSION_STATE_FAILED ||
         s.state() == v1::SESSION_STATE_STOPPED;
}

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

// Issue 27, item 3: a disk at 0 bytes when the session starts. Its first
// writes (status.json, then the progress log once its last block is full)
// fail: each is counted, the first of each file is a warning, and at
// max_checkpoint_failures the session pauses within a few iterations; the pause is in status.json
// (the session's reserve) and after a shutdown, freeing space and a restart it is still PAUSED,
// resumes, and finishes with its result saved.
TEST_F(FailingDiskTest, ADiskFullFromTheStartPausesTheSessionAndThePauseOutlivesARestart) {
  if (!MountTmpfs("size=2m"))
    GTEST_SKIP() << "cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)";
  std::string id;
  {
    auto manager = SessionManager::Open(Options());
    ASSERT_TRUE(manager.ok()) << manager.status().ToString();
    auto created = (*manager)->Create(SmallCheckpointRequest(300, 1000));
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    id = created->id();
    FillDisk();
    ASSERT_TRUE((*manager)->Start(id).ok());
    const v1::Session paused = WaitForSession(
        **manager, id,
        [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_PAUSED || Ended(s); },
        "PAUSED or an end");
    EXPECT_EQ(paused.state(), v1::SESSION_STATE_PAUSED) << paused.state_reason();
    // Iterations run only while the progress log's last block still takes lines (a few KiB).
    EXPECT_LT(paused.iteration(), 30) << "rig time went to work that cannot be kept";
    EXPECT_GE(paused.checkpoint_failures(), 3);
    EXPECT_NE(paused.state_reason().find("writes of its state failed"), std::string::npos)
        << paused.state_reason();
    EXPECT_NE(paused.state_reason().find("the disk is full"), std::string::npos)
        << paused.state_reason();
    EXPECT_EQ(paused.state_reason().find("not saved"), std::string::npos)
        << "the reserve keeps it: " << paused.state_reason();
    // The warnings: the first failure of each file, not one per event.
    v1::WatchSessionRequest watch;
    watch.set_session_id(id);
    watch.set_from_iteration(0);
    auto history = (*manager)->Watch(watch);
    ASSERT_TRUE(history.ok());
    int status_warnings = 0, progress_warnings = 0;
    v1::SessionEvent event;
    while ((*history)->TryPop(&event)) {
      if (!event.has_warning()) continue;
      EXPECT_EQ(event.warning().find(root_.string()), std::string::npos)
          << "a daemon path: " << event.warning();
      status_warnings += event.warning().find("status.json in sessions/" + id) != std::string::npos;
      progress_warnings +=
          event.warning().find("progress.jsonl in sessions/" + id) != std::string::npos;
    }
    EXPECT_EQ(status_warnings, 1);
    EXPECT_EQ(progress_warnings, 1);
    const nlohmann::json on_disk = StatusOnDisk(id);
    EXPECT_EQ(on_disk.value("state", ""), "SESSION_STATE_PAUSED") << on_disk.dump();
    (*manager)->Shutdown();  // as on SIGTERM
  }
  EXPECT_EQ(StatusOnDisk(id).value("state", ""), "SESSION_STATE_PAUSED") << StatusOnDisk(id).dump();
  FreeDisk();
  auto manager = SessionManager::Open(Options());
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ((*manager)->Get(id)->state(), v1::SESSION_STATE_PAUSED)
      << (*manager)->Get(id)->state_reason();
  ASSERT_TRUE((*manager)->Resume(id).ok());
  const v1::Session finished = WaitForSession(**manager, id, Ended, "the end");
  EXPECT_EQ(finished.state(), v1::SESSION_STATE_FINISHED) << finished.state_reason();
  EXPECT_EQ(finished.iteration(), 300);
  v1::GetResultRequest result;
  result.set_session_id(id);
  (*manager)->Shutdown();
  auto reopened = SessionManager::Open(Options());
  ASSERT_TRUE(reopened.ok());
  auto patterns = (*reopened)->GetPatterns(result);
  ASSERT_TRUE(patterns.ok()) << patterns.status().ToString();
  EXPECT_EQ(patterns->iteration(), 300);
}

// Issue 27, item 3: with max_checkpoint_failures out of reach the session
// runs to its end on the full disk and FAILs (its final checkpoint cannot be
// written). That FAILED is on disk, so the restart says FAILED too, not
// CREATED; and GetPatterns serves nothing, before the restart as after,
// since no result of it was saved.
TEST_F(FailingDiskTest, AFailedEndOnAFullDiskIsKeptAndItsUnsavedPatternsAreNotServed) {
  if (!MountTmpfs("size=2m"))
    GTEST_SKIP() << "cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)";
  DaemonOptions options = Options();
  options.max_checkpoint_failures = 1000;
  std::string id;
  v1::GetResultRequest result;
  {
    auto manager = SessionManager::Open(options);
    ASSERT_TRUE(manager.ok()) << manager.status().ToString();
    auto created = (*manager)->Create(SmallCheckpointRequest(300, 1000));
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    id = created->id();
    result.set_session_id(id);
    FillDisk();
    ASSERT_TRUE((*manager)->Start(id).ok());
    const v1::Session failed = WaitForSession(**manager, id, Ended, "the end");
    ASSERT_EQ(failed.state(), v1::SESSION_STATE_FAILED) << failed.state_reason();
    EXPECT_EQ(failed.iteration(), 300);
    EXPECT_NE(failed.error().find(
                  "all iterations done, but its checkpoint at iteration 300 could not be written"),
              std::string::npos)
        << failed.error();
    EXPECT_GT(failed.checkpoint_failures(), 300) << "every failed write counts";
    auto patterns = (*manager)->GetPatterns(result);
    EXPECT_EQ(patterns.status().code(), core::StatusCode::kFailedPrecondition)
        << "served patterns that were never saved: iteration "
        << (patterns.ok() ? patterns->iteration() : -1);
    EXPECT_EQ(StatusOnDisk(id).value("state", ""), "SESSION_STATE_FAILED")
        << StatusOnDisk(id).dump();
    (*manager)->Shutdown();
  }
  FreeDisk();
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  const v1::Session after = *(*manager)->Get(id);
  EXPECT_EQ(after.state(), v1::SESSION_STATE_FAILED) << after.state_reason();
  EXPECT_NE(after.error().find("could not be written"), std::string::npos) << after.error();
  EXPECT_EQ((*manager)->GetPatterns(result).status().code(), core::StatusCode::kFailedPrecondition);
}

// Issue 27, item 9: the room a checkpoint must leave follows the session's
// own writes, not a fixed 1 MiB, which on a 2 MiB disk refused the third
// checkpoint of 400 KB. Here checkpoints of 400 KB go on, three kept, while
// the margin stays far below 1 MiB and grows with the progress log.
TEST_F(FailingDiskTest, TheFreeSpaceMarginFollowsTheSessionNotAFixedMebibyte) {
  if (!MountTmpfs("size=2m"))
    GTEST_SKIP() << "cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)";
  SessionMeta meta;
  meta.id = "s-20270101-000000-abcd";
  meta.rig = "sim:board";
  auto store = SessionStore::Create(root_ / "sessions" / meta.id, meta);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  const std::string checkpoint(400 << 10, 'c');
  for (int i = 1; i <= 6; ++i) {
    auto written = (*store)->WriteCheckpoint(i * 10, checkpoint);
    ASSERT_TRUE(written.ok()) << "checkpoint " << i << ": " << written.status().ToString()
                              << "; margin " << (*store)->CheckpointSpaceMargin() << ", free "
                              << (*store)->FreeBytes();
    (*store)->PruneCheckpoints(3);
  }
  const std::int64_t quiet = (*store)->CheckpointSpaceMargin();
  EXPECT_LT(quiet, 256 << 10);
  // A chatty interval (100 KB of events) asks for room for twice as much.
  v1::SessionEvent event;
  event.set_warning(std::string(1000, 'w'));
  for (int i = 0; i < 100; ++i) ASSERT_TRUE((*store)->AppendEvent(event).ok());
  ASSERT_TRUE((*store)->WriteCheckpoint(70, checkpoint).ok());
  EXPECT_GE((*store)->CheckpointSpaceMargin(), quiet + 200000) << quiet;
  // And a disk that cannot hold the next one still refuses it before writing.
  const std::string too_big(static_cast<std::size_t>((*store)->FreeBytes()), 'c');
  auto refused = (*store)->WriteCheckpoint(80, too_big);
  EXPECT_EQ(refused.status().code(), core::StatusCode::kResourceExhausted)
      << refused.status().ToString();
  EXPECT_FALSE(fs::exists(root_ / "sessions" / meta.id / "checkpoints" / "c-00000080.ckpt.tmp"));
}

}  // namespace failing_disk_test
}  // namespace sltune::server
