// The state directory: atomic files, checksummed checkpoints refused with
// their path when corrupted, retention, and a progress log whose torn last
// line (kill -9 mid-write) is ignored and cut.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "sltune/testing/files.h"
#include "sltune/testing/temp_dir.h"
#include "state_store.h"

namespace sltune::server {
namespace {
namespace fs = std::filesystem;
using sltune::testing::ReadText;

class StateStoreTest : public ::testing::Test {
 protected:
  SessionMeta Meta() const {
    SessionMeta meta;
    meta.id = "s-test";
    meta.name = "a test";
    meta.rig = "sim:board";
    meta.spec.set_iterations(12);
    meta.spec.set_decoder("zncc");
    meta.checkpoint_interval = 5;
    meta.created_unix_ms = 1234;
    meta.wait_for_rig = false;
    meta.projector_columns = 256;
    meta.camera_width = 160;
    meta.camera_height = 120;
    return meta;
  }

  sltune::testing::TempDir dir_{"sltune-store"};
  const fs::path root_ = dir_.path();
};

TEST(StateStoreHelpers, Sha256AndCheckpointIds) {
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(CheckpointId(50), "c-00000050");
  EXPECT_EQ(ParseCheckpointId("c-00000050"), 50);
  EXPECT_FALSE(ParseCheckpointId("c-50"));
  EXPECT_FALSE(ParseCheckpointId("c-0000005x"));
  EXPECT_FALSE(ParseCheckpointId("../etc/pwd"));
}

TEST_F(StateStoreTest, AtomicWriteReplacesAndLeavesNoTemporary) {
  const fs::path file = root_ / "f.json";
  ASSERT_TRUE(WriteFileAtomically(file, "one").ok());
  ASSERT_TRUE(WriteFileAtomically(file, "two").ok());
  EXPECT_EQ(ReadText(file), "two");
  EXPECT_FALSE(fs::exists(root_ / "f.json.tmp"));
  EXPECT_FALSE(WriteFileAtomically(root_ / "no" / "such" / "dir" / "f", "x").ok());
}

TEST_F(StateStoreTest, SessionFolderRoundTrips) {
  const fs::path dir = root_ / "sessions" / "s-test";
  {
    auto store = SessionStore::Create(dir, Meta());
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    v1::Session status;
    status.set_id("s-test");
    status.set_state(v1::SESSION_STATE_RUNNING);
    status.set_iteration(7);
    status.mutable_spec()->set_iterations(12);
    ASSERT_TRUE((*store)->WriteStatus(status).ok());
    for (int i = 0; i < 3; ++i) {
      v1::SessionEvent event;
      event.set_sequence(i + 1);
      event.mutable_iteration()->set_iteration(i);
      ASSERT_TRUE((*store)->AppendEvent(event).ok());
    }
    EXPECT_FALSE(SessionStore::Create(dir, Meta()).ok()) << "a folder is never created twice";
  }
  SessionStore::Loaded loaded;
  auto store = SessionStore::Open(dir, &loaded);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  EXPECT_EQ(loaded.meta.name, "a test");
  EXPECT_EQ(loaded.meta.rig, "sim:board");
  EXPECT_EQ(loaded.meta.spec.iterations(), 12);
  EXPECT_EQ(loaded.meta.spec.decoder(), "zncc");
  EXPECT_FALSE(loaded.meta.spec.has_tau()) << "unset fields stay unset";
  EXPECT_EQ(loaded.meta.checkpoint_interval, 5);
  EXPECT_FALSE(loaded.meta.wait_for_rig);
  EXPECT_EQ(loaded.meta.camera_height, 120);
  ASSERT_TRUE(loaded.status.has_value());
  EXPECT_EQ(loaded.status->state(), v1::SESSION_STATE_RUNNING);
  EXPECT_EQ(loaded.status->iteration(), 7);
  EXPECT_FALSE(loaded.status->has_spec()) << "status.json leaves the spec to session.json";
  ASSERT_EQ(loaded.events.size(), 3u);
  EXPECT_EQ(loaded.events[2].iteration().iteration(), 2);
  EXPECT_TRUE(loaded.warnings.empty());
}

TEST_F(StateStoreTest, TornLastProgressLineIsIgnoredAndCut) {
  const fs::path dir = root_ / "s-test";
  {
    auto store = SessionStore::Create(dir, Meta());
    ASSERT_TRUE(store.ok());
    v1::SessionEvent event;
    event.set_sequence(1);
    event.mutable_iteration()->set_iteration(0);
    ASSERT_TRUE((*store)->AppendEvent(event).ok());
  }
  {
    std::ofstream out(dir / "progress.jsonl", std::ios::app);
    out << "{\"sequence\":\"2\",\"iterat";  // a write cut short by kill -9
  }
  SessionStore::Loaded loaded;
  auto store = SessionStore::Open(dir, &loaded);
  ASSERT_TRUE(store.ok());
  ASSERT_EQ(loaded.events.size(), 1u);
  ASSERT_EQ(loaded.warnings.size(), 1u);
  EXPECT_NE(loaded.warnings[0].find("torn"), std::string::npos) << loaded.warnings[0];
  v1::SessionEvent next;
  next.set_sequence(2);
  next.mutable_iteration()->set_iteration(1);
  ASSERT_TRUE((*store)->AppendEvent(next).ok());
  store->reset();
  SessionStore::Loaded again;
  ASSERT_TRUE(SessionStore::Open(dir, &again).ok());
  ASSERT_EQ(again.events.size(), 2u) << "the next append starts a line of its own";
  EXPECT_EQ(again.events[1].iteration().iteration(), 1);
  EXPECT_TRUE(again.warnings.empty());
}

// Issue 15: store failures and load warnings reach clients (Session.warning,
// a refused call) as they are, so they name the file within the session's
// folder and the cause, never the daemon host's path.
TEST_F(StateStoreTest, FailuresAndWarningsNameTheFileNotThePath) {
  const fs::path dir = root_ / "s-test";
  auto store = SessionStore::Create(dir, Meta());
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  fs::remove_all(dir / "checkpoints");
  std::ofstream(dir / "checkpoints") << "a file where the folder was";
  const auto written = (*store)->WriteCheckpoint(5, "checkpoint bytes");
  ASSERT_FALSE(written.ok());
  EXPECT_EQ(written.status().code(), core::StatusCode::kInternal);
  EXPECT_EQ(written.status().message(), "cannot create checkpoint file c-00000005.ckpt.tmp: Not a directory (errno 20)");

  std::ofstream(dir / "status.json") << "{not json";
  std::ofstream(dir / "progress.jsonl", std::ios::app) << "{\"sequence\":\"2\",\"iterat";  // torn by kill -9
  store->reset();
  fs::remove(dir / "checkpoints");
  SessionStore::Loaded loaded;
  ASSERT_TRUE(SessionStore::Open(dir, &loaded).ok());
  ASSERT_EQ(loaded.warnings.size(), 2u);
  EXPECT_NE(loaded.warnings[0].find("status.json unreadable"), std::string::npos) << loaded.warnings[0];
  EXPECT_NE(loaded.warnings[1].find("ignored the torn last line 1 of progress.jsonl"), std::string::npos)
      << loaded.warnings[1];
  for (const std::string& warning : loaded.warnings) EXPECT_EQ(warning.find(root_.string()), std::string::npos) << warning;
}

TEST_F(StateStoreTest, MissingSessionJsonIsAnErrorNamingThePath) {
  fs::create_directories(root_ / "broken");
  SessionStore::Loaded loaded;
  auto store = SessionStore::Open(root_ / "broken", &loaded);
  ASSERT_FALSE(store.ok());
  EXPECT_NE(store.status().message().find((root_ / "broken" / "session.json").string()), std::string::npos);
  std::ofstream(root_ / "broken" / "session.json") << "{not json";
  EXPECT_FALSE(SessionStore::Open(root_ / "broken", &loaded).ok());
}

// Found by fuzz_session_files: nlohmann's get<int64_t>() of 1.8e26 (a float
// where an integer belongs) is undefined behaviour (UBSan). Integers are
// checked, never converted.
TEST_F(StateStoreTest, SessionJsonIntegersMustBeIntegersInRange) {
  const std::string base = R"("id": "s-x", "rig": "sim:board", "spec": {})";
  const std::pair<std::string, std::string> cases[] = {
      {R"("checkpoint_interval": 1.79756e26)", "checkpoint_interval must be an integer in [1, 2147483647]"},
      {R"("checkpoint_interval": 0)", "checkpoint_interval must be an integer in [1, "},
      {R"("checkpoint_interval": 5, "created_unix_ms": 1e300)", "created_unix_ms must be an integer in [0, "},
      {R"("checkpoint_interval": 5, "camera_width": -3)", "camera_width must be an integer in [0, "},
      {R"("checkpoint_interval": 5, "projector_columns": 18446744073709551615)", "projector_columns must be an integer"},
      {R"("created_unix_ms": 5)", "checkpoint_interval is missing"},
  };
  const fs::path dir = root_ / "s-x";
  fs::create_directories(dir);
  for (const auto& [members, expected] : cases) {
    std::ofstream(dir / "session.json") << "{" << base << ", " << members << "}";
    SessionStore::Loaded loaded;
    auto store = SessionStore::Open(dir, &loaded);
    ASSERT_FALSE(store.ok()) << members;
    EXPECT_NE(store.status().message().find(expected), std::string::npos) << store.status().message();
  }
}

TEST_F(StateStoreTest, CheckpointsAreChecksummedAndACorruptOneIsRefusedWithItsPath) {
  auto store = SessionStore::Create(root_ / "s", Meta());
  ASSERT_TRUE(store.ok());
  auto info = (*store)->WriteCheckpoint(5, "checkpoint bytes");
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->checkpoint_id(), "c-00000005");
  EXPECT_EQ(info->size_bytes(), 16);
  EXPECT_EQ(info->checksum(), "sha256:" + Sha256Hex("checkpoint bytes"));
  const fs::path path = (*store)->CheckpointPath("c-00000005");
  EXPECT_EQ(ReadText(path.string() + ".sha256"), Sha256Hex("checkpoint bytes") + "  c-00000005.ckpt\n");
  auto bytes = (*store)->ReadCheckpoint("c-00000005");
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(*bytes, "checkpoint bytes");

  const auto listed = (*store)->ListCheckpoints();
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed[0].checksum(), info->checksum());

  std::ofstream(path, std::ios::binary | std::ios::trunc) << "checkpoint bytez";
  auto refused = (*store)->ReadCheckpoint("c-00000005");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), core::StatusCode::kFailedPrecondition);
  // Clients see the checkpoint's id, never the state directory's path or the checksums (issue 15).
  EXPECT_EQ(refused.status().message(), "checkpoint c-00000005 refused: checksum mismatch (the file is corrupted)");
  EXPECT_EQ(refused.status().message().find(Sha256Hex("checkpoint bytes")), std::string::npos);

  fs::remove(path.string() + ".sha256");
  EXPECT_EQ((*store)->ReadCheckpoint("c-00000005").status().code(), core::StatusCode::kFailedPrecondition);
  const auto unknown = (*store)->ReadCheckpoint("c-00000006");
  EXPECT_EQ(unknown.status().code(), core::StatusCode::kNotFound);
  EXPECT_EQ(unknown.status().message(), "checkpoint c-00000006 not found");
  EXPECT_EQ((*store)->ReadCheckpoint("../../x").status().code(), core::StatusCode::kInvalidArgument);
}

TEST_F(StateStoreTest, PruningKeepsTheNewest) {
  auto store = SessionStore::Create(root_ / "s", Meta());
  ASSERT_TRUE(store.ok());
  for (int i : {5, 10, 15, 20, 25}) {
    std::string bytes = "c";
    bytes += std::to_string(i);  // not "c" + to_string(i): GCC 12's false -Wrestrict
    ASSERT_TRUE((*store)->WriteCheckpoint(i, bytes).ok());
  }
  (*store)->PruneCheckpoints(3);
  const auto listed = (*store)->ListCheckpoints();
  ASSERT_EQ(listed.size(), 3u);
  EXPECT_EQ(listed[0].iteration(), 15);
  EXPECT_EQ(listed[2].iteration(), 25);
  EXPECT_FALSE(fs::exists((*store)->CheckpointPath("c-00000005").string() + ".sha256"));
}

}  // namespace
}  // namespace sltune::server
