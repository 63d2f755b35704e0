// The state directory: atomic files, checksummed checkpoints refused with
// their path when corrupted, retention, and a progress log whose torn last
// line (kill -9 mid-write) is ignored and cut.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "state_store.h"

namespace sltune::server {
namespace {
namespace fs = std::filesystem;

class StateStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("sltune-store-" + std::to_string(::getpid()) + "-" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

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

  static std::string Read(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
  }

  fs::path root_;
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
  EXPECT_EQ(Read(file), "two");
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

TEST_F(StateStoreTest, MissingSessionJsonIsAnErrorNamingThePath) {
  fs::create_directories(root_ / "broken");
  SessionStore::Loaded loaded;
  auto store = SessionStore::Open(root_ / "broken", &loaded);
  ASSERT_FALSE(store.ok());
  EXPECT_NE(store.status().message().find((root_ / "broken" / "session.json").string()), std::string::npos);
  std::ofstream(root_ / "broken" / "session.json") << "{not json";
  EXPECT_FALSE(SessionStore::Open(root_ / "broken", &loaded).ok());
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
  EXPECT_EQ(Read(path.string() + ".sha256"), Sha256Hex("checkpoint bytes") + "  c-00000005.ckpt\n");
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
