// The test support library: folders are removed with what is inside, files
// round-trip their bytes, the small board is the quarter-size preset, and a
// daemon that does not start says why.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "sltune/testing/cli_process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/end_to_end_test.h"
#include "sltune/testing/files.h"
#include "sltune/testing/small_board.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::testing {
namespace {

namespace fs = std::filesystem;

TEST(TempDirTest, IsAFreshFolderUnderTheTempRootRemovedWithWhatIsInside) {
  fs::path kept;
  {
    TempDir a("support-test"), b("support-test");
    ASSERT_TRUE(fs::is_directory(a.path()));
    EXPECT_NE(a.path(), b.path());
    EXPECT_EQ(a.path().parent_path(), TempRoot());
    EXPECT_EQ(a.path().filename().string().rfind("support-test-", 0), 0u) << a.path();
    fs::create_directories(a.path() / "sub" / "deeper");
    std::ofstream(a.path() / "sub" / "deeper" / "file.txt") << "inside";
    kept = a.path();
  }
  EXPECT_FALSE(fs::exists(kept));
}

TEST(TempDirTest, StaysWhenAskedToKeepTestFolders) {
  fs::path kept;
  ::setenv("SLTUNE_KEEP_TEST_DIR", "1", 1);
  {
    TempDir dir("support-test");
    kept = dir.path();
  }
  ::unsetenv("SLTUNE_KEEP_TEST_DIR");
  EXPECT_TRUE(fs::is_directory(kept));
  fs::remove_all(kept);
}

TEST(TempDirTest, NamesThePatternWhenTheFolderCannotBeMade) {
  try {
    TempDir dir("no/such/folder");
    ADD_FAILURE() << "made " << dir.path();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/tmp/no/such/folder-XXXXXX"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
  }
}

TEST(FilesTest, WriteAndReadRoundTripTheBytesWithTheMode) {
  TempDir dir("support-test");
  const std::string bytes("a\0b\r\n\xff", 6);
  WriteText(dir.path() / "f", bytes, 0640);
  EXPECT_EQ(ReadText(dir.path() / "f"), bytes);
  EXPECT_EQ(fs::status(dir.path() / "f").permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  WriteText(dir.path() / "f", "short");
  EXPECT_EQ(ReadText(dir.path() / "f"), "short");
  EXPECT_EQ(ReadText(dir.path() / "missing"), "");
}

TEST(SmallBoardTest, IsTheBoardPresetAtAQuarterOfItsSize) {
  const nlohmann::json scene = SmallBoardScene();
  EXPECT_EQ(scene["camera"]["width"], 160);
  EXPECT_EQ(scene["camera"]["height"], 120);
  EXPECT_EQ(scene["camera"]["fx"], 150);
  EXPECT_EQ(scene["projector"]["columns"], 256);
  EXPECT_EQ(scene["projector"]["rows"], 192);
  EXPECT_EQ(scene["projector"]["fy"], 212.5);
  // The rest is the preset's.
  EXPECT_EQ(scene["seed"], 1);
  EXPECT_EQ(scene["projector"]["defocus"], 0.6);
  EXPECT_EQ(scene["camera"]["read_noise"], 4.0);
  ASSERT_EQ(scene["objects"].size(), 1u);
  EXPECT_EQ(scene["objects"][0]["name"], "board");
}

TEST(SmallBoardTest, WriteSceneFileNamesTheFileAsASimRig) {
  TempDir dir("support-test");
  nlohmann::json blurred = SmallBoardScene();
  blurred["projector"]["defocus"] = 3.0;
  const std::string rig = WriteSceneFile(dir.path() / "blurred.json", blurred);
  EXPECT_EQ(rig, "sim:" + (dir.path() / "blurred.json").string());
  EXPECT_EQ(nlohmann::json::parse(ReadText(dir.path() / "blurred.json")), blurred);
  WriteSceneFile(dir.path() / "board.json");
  EXPECT_EQ(nlohmann::json::parse(ReadText(dir.path() / "board.json")), SmallBoardScene());
}

TEST(CliProcessTest, JsonOutFailsTheTestShowingWhatWasNotJson) {
  CliResult result;
  result.out = "{\"a\": 1}";
  EXPECT_EQ(JsonOut(result)["a"], 1);
  result.out = "plain words";
  result.err = "the stderr";
  nlohmann::json parsed;
  EXPECT_NONFATAL_FAILURE(parsed = JsonOut(result), "plain words\nstderr: the stderr");
  EXPECT_EQ(parsed, nlohmann::json::object());
}

// The daemon fixture on the real sltuned (skipped when it is not built).
class DaemonTest : public EndToEndTest {};

TEST_F(DaemonTest, ADaemonThatExitsAtOnceSaysSoWithItsLog) {
  Daemon daemon(dir_.path(), {"--no-such-flag"});
  std::string why;
  EXPECT_FALSE(daemon.Start(&why));
  EXPECT_NE(why.find("sltuned exited before it was ready; log:\n"), std::string::npos) << why;
  EXPECT_NE(why.find("--no-such-flag"), std::string::npos) << why;
}

TEST_F(DaemonTest, StartsAnswersTheCliAndStopsOnSigterm) {
  Daemon daemon(dir_.path());
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;
  EXPECT_FALSE(daemon.addresses().empty());
  const CliResult ls =
      RunSltune(dir_.path(), {"--server", daemon.socket_address(), "--json", "ls"});
  EXPECT_EQ(ls.exit_code, 0) << ls.err;
  EXPECT_EQ(daemon.Kill(SIGTERM), 0) << ReadText(daemon.log());
  EXPECT_EQ(daemon.Kill(SIGTERM), -1) << "not running any more";
}

}  // namespace
}  // namespace sltune::testing
